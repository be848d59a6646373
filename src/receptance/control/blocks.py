"""The controller's equations, written once: predictor, estimator, feedback, inverse.

One controller call (``Controller.step``) on the packed state of
:mod:`receptance.control.compiled`, for one structure (:func:`structure`) and ``W``
scenarios side by side, in the language of :mod:`receptance.control.codegen`. The
simulation loop (:mod:`receptance.simulation.loop`) writes this call into its step; every
rendering (numba, numpy) comes from here.

Names of the values (lane ``w``): ``me{i}_{w}`` the measurement ``[x; x']``, ``pr{i}_{w}``
the predicted state, ``xh{i}_{w}`` the FSP model state, ``z{i}_{w}`` the filter (or
discrete FSP) state, ``r``/``l`` the break-point estimates, ``om`` the observer signal,
``ar``/``al`` the adaptation gates, ``hv``/``hu`` the held ``v`` and ``u_hat``,
``hxf``/``hxdf`` the held predicted state, ``ubr{i}_{w}`` the measured dead-zone output
(reference [15]). Uniform counters: ``kn`` (call number), ``kq`` (``kn mod ratio``),
``sq`` (sample number), ``kd`` (``kn mod d``, the delay-line slot).
"""

from __future__ import annotations

from typing import Any

from receptance.control import compiled as K
from receptance.control.codegen import Src, rows_of

__all__ = ["carried", "controller_call", "layout", "parameters", "structure"]


def structure(pack: K.ControllerPack, shared: bool = True,
              has_noise: bool = False) -> dict[str, Any]:
    """The structure of a packed controller: sizes, block kinds, nonzero patterns.

    Parameters
    ----------
    pack : ControllerPack
        The packed controller.
    shared : bool
        One plant for every scenario (the simulation loop's concern).
    has_noise : bool
        Sensor noise is added (the simulation loop's concern).
    """
    I = pack.I
    ptr = int(I[K.H_PTR])
    p = [int(v) for v in I[ptr : ptr + 6]]
    oR, oC, oF = int(I[K.H_ROWS]), int(I[K.H_COLS]), int(I[K.H_FIRST])
    coo = tuple(tuple((int(I[oR + q]), int(I[oC + q]), int(I[oF + q]), q)
                      for q in range(a, b)) for a, b in zip(p[:-1], p[1:], strict=True))
    return {
        "n": int(I[K.H_N]), "m": int(I[K.H_M]), "pkind": int(I[K.H_PKIND]),
        "ekind": int(I[K.H_EKIND]), "mode": int(I[K.H_MODE]),
        "project": int(I[K.H_PROJECT]), "nz": int(I[K.H_NZ]), "nlu": int(I[K.H_NLU]),
        "coo": coo, "shared": bool(shared), "noise": bool(has_noise),
        "track": int(I[K.H_TRACK]), "bl": int(I[K.H_BL]), "sat": int(I[K.H_SAT]),
    }


def _coo_lines(s: Src, blk: tuple, src: str, dst: str, assign: bool, W: int) -> None:
    """``dst_r (+)= sum v_q src_c`` over the COO entries, each row summed in entry order."""
    for run in rows_of(blk):
        r = run[0][0]
        terms = [f"v_{q} * {src}{c}_{{w}}" for (_, c, _, q) in run]
        for w in range(W):
            t = " + ".join(terms).format(w=w)
            if assign:
                s(f"{dst}{r}_{w} = {t}")
            else:
                s(f"{dst}{r}_{w} = {dst}{r}_{w} + {t}")


def _store_estimates(s: Src, i: int, w: int, project: int) -> None:
    """The new estimates ``tr_``, ``tl_`` (projected to >= 0) into input ``i`` of lane ``w``."""
    if project:
        s(f"tr_ = {s.fl.sel('tr_ < 0.0', '0.0', 'tr_')}")
        s(f"tl_ = {s.fl.sel('tl_ < 0.0', '0.0', 'tl_')}")
    s(f"r{i}_{w} = tr_")
    s(f"l{i}_{w} = tl_")


def _predict(s: Src, st: dict[str, Any], W: int) -> None:
    """The predicted state ``pr`` (every call; the filter output at sample instants)."""
    n, m = st["n"], st["m"]
    N = 2 * n
    cA, cB, cC, cD, cG = st["coo"]
    lanes = range(W)
    has_filter = len(cA) + len(cB) + len(cC) + len(cD) > 0
    if st["pkind"] == K.P_NONE:
        for w in lanes:
            for i in range(N):
                s(f"pr{i}_{w} = me{i}_{w}")
    elif st["pkind"] == K.P_CFSP:
        # continuous FSP: e = xi - (model state d calls ago), x_f = xhat + C z + D e
        s(f"slot = np.uint64(o_line + kd * {N})")
        for w in lanes:
            for i in range(N):
                s(f"e{i}_{w} = me{i}_{w} - S[slot + np.uint64({i}), b_{w}]")
        if cG:  # first-order hold: the filter starts from zero continuous state
            s("if kn == 0:")
            with s.block():
                _coo_lines(s, cG, "e", "t", True, W)
                for w in lanes:
                    for i in range(st["nz"]):
                        s(f"z{i}_{w} = 0.0 - t{i}_{w}")
        s("if kq == 0:")
        with s.block():
            if has_filter:
                _coo_lines(s, cC, "z", "pr", True, W)
                _coo_lines(s, cD, "e", "pr", False, W)
            else:
                for w in lanes:
                    for i in range(N):
                        s(f"pr{i}_{w} = e{i}_{w}")
            for w in lanes:
                for i in range(N):
                    s(f"pr{i}_{w} = pr{i}_{w} + xh{i}_{w}")
    else:  # discrete FSP (stable form 2.58): inputs [v; xi], output C z + D [v; xi]
        for w in lanes:
            for i in range(N):
                s(f"lu{m + i}_{w} = me{i}_{w}")
        s("if kq == 0:")
        with s.block():
            _coo_lines(s, cC, "z", "pr", True, W)
            _coo_lines(s, cD, "lu", "pr", False, W)


def _estimate(s: Src, st: dict[str, Any], W: int) -> None:
    """The break-point estimates at a sample instant: UIO (eqs. 4.11-4.17, E1-E3) or [15]."""
    n, m = st["n"], st["m"]
    N = 2 * n
    project = st["project"]
    fl = s.fl
    lanes = range(W)
    if st["ekind"] == K.E_UIO:
        s(f"vpos = np.uint64(o_vh + (sq % nh) * {m})")
        s("if sq > 0:")
        with s.block():
            for w in lanes:
                for i in range(m):
                    # omega = Bd^+ xi[k] - (Bd^+ Ad) xi[k-1] - v[k-d-1]
                    ta = " + ".join(f"pPINVT_{j * m + i} * me{j}_{w}" for j in range(N))
                    tb = " + ".join(f"pPADT_{j * m + i} * xp{j}_{w}" for j in range(N))
                    s(f"vd_ = {fl.load(f'S[vpos + np.uint64({i}), b_{w}]')}")
                    s(f"w_ = ({ta}) - ({tb})")
                    s("w_ = w_ - sign * vd_")
                    s(f"om{i}_{w} = w_")
                    sg_ = "vd_"
                    if st["bl"]:  # the dead-zone inverse acted on w = v -+ c (k-d-1)
                        s(f"dh_ = {fl.load(f'S[pdh + np.uint64({i}), b_{w}]')}")
                        s(f"rb_ = {fl.load(f'S[pqr + np.uint64({i}), b_{w}]')}")
                        s(f"lb_ = {fl.load(f'S[pql + np.uint64({i}), b_{w}]')}")
                        s(f"wd_ = vd_ + ({fl.sel('dh_ > 0.0', 'rb_', '0.0')}) - "
                          f"({fl.sel('dh_ < 0.0', 'lb_', '0.0')})")
                        sg_ = "wd_"
                    s(f"fr_ = {fl.sel(f'{sg_} > 0.0', '1.0', '0.0')}")
                    s(f"fl_ = {fl.sel(f'{sg_} < 0.0', '1.0', '0.0')}")
                    if st["sat"]:  # a command clipped by an adapting limit: the limit's
                        s(f"cd_ = {fl.load(f'S[pch + np.uint64({i}), b_{w}]')}")
                        s(f"nc_ = {fl.sel('cd_ == 0.0', '1.0', '0.0')}")
                        s(f"nc_ = {fl.sel(f'gs_{i} > 0.0', 'nc_', '1.0')}")
                        s("fr_ = fr_ * nc_")
                        s("fl_ = fl_ * nc_")
                    s(f"ar{i}_{w} = fr_")
                    s(f"al{i}_{w} = fl_")
                    if st["track"]:  # b <- b + (1 - lambda)(b_meas - b), b_meas = b_used -+ w
                        s(f"rd_ = {fl.load(f'S[prh + np.uint64({i}), b_{w}]')}")
                        s(f"ld_ = {fl.load(f'S[plh + np.uint64({i}), b_{w}]')}")
                        s(f"tr_ = r{i}_{w} - kr_{i} * ((r{i}_{w} - rd_ + w_) * fr_)")
                        s(f"tl_ = l{i}_{w} + kl_{i} * ((ld_ + w_ - l{i}_{w}) * fl_)")
                    else:
                        s(f"tr_ = r{i}_{w} - kr_{i} * (w_ * fr_)")
                        s(f"tl_ = l{i}_{w} + kl_{i} * (w_ * fl_)")
                    _store_estimates(s, i, w, project)
                    _adapt_compensation(s, st, i, w)
        for w in lanes:
            for i in range(N):
                s(f"xp{i}_{w} = me{i}_{w}")
    elif st["ekind"] == K.E_REF15:
        # e = ubar[k-1] - v[k-1] (the dead-zone output measured at the actuator)
        for w in lanes:
            for i in range(m):
                s(f"vp_ = {fl.load(f'S[np.uint64(o_vh + {i}), b_{w}]')}")
                s(f"ee_ = ubr{i}_{w} - vp_")
                s(f"om{i}_{w} = ee_")
                s(f"ar{i}_{w} = {fl.sel('vp_ > 0.0', '1.0', '0.0')}")
                s(f"al{i}_{w} = {fl.sel('vp_ < 0.0', '1.0', '0.0')}")
                s(f"tr_ = {fl.sel('vp_ > 0.0', f'r{i}_{w} - kr_{i} * ee_', f'r{i}_{w}')}")
                s(f"tl_ = {fl.sel('vp_ < 0.0', f'l{i}_{w} + kl_{i} * ee_', f'l{i}_{w}')}")
                _store_estimates(s, i, w, project)


def _adapt_compensation(s: Src, st: dict[str, Any], i: int, w: int) -> None:
    """Saturation limits and backlash widths adapted from the UIO's ``w_`` (input ``i``).

    The limit of a side adapts when the command of ``k-d-1`` was clipped on that side,
    towards the output the actuator applied then, ``y = v[k-d-1] + omega`` (``s <- s +
    gs (y -+ c - s)``, ``c`` the backlash width that follows); the backlash widths when
    it moved up or down and was not clipped, towards the width measured then (``c_r <- c_r
    + gb (c_r_used - omega - c_r)``, ``c_l <- c_l + gb (c_l_used + omega - c_l)``, the
    ``*_used`` from the rings). Widths stay ``>= 0``, the upper limit ``>= 0`` and the
    lower ``<= 0``.
    """
    fl = s.fl
    if st["sat"]:
        u_, l_ = f"ssu{i}_{w}", f"ssl{i}_{w}"
        s(f"ct_ = {fl.sel('cd_ > 0.0', '1.0', '0.0')}")
        s(f"cb_ = {fl.sel('cd_ < 0.0', '1.0', '0.0')}")
        s("y_ = w_ + sign * vd_")
        hi, lo = ((f"y_ + bcr{i}_{w}", f"y_ - bcl{i}_{w}") if st["bl"] else ("y_", "y_"))
        s(f"{u_} = {u_} + gs_{i} * (({hi} - {u_}) * ct_)")
        s(f"{l_} = {l_} + gs_{i} * (({lo} - {l_}) * cb_)")
        s(f"{u_} = {fl.sel(f'{u_} < 0.0', '0.0', u_)}")
        s(f"{l_} = {fl.sel(f'{l_} > 0.0', '0.0', l_)}")
    if st["bl"]:
        r_, l_ = f"bcr{i}_{w}", f"bcl{i}_{w}"  # (dh_, rb_, lb_ loaded by _estimate)
        s(f"bu_ = {fl.sel('dh_ > 0.0', '1.0', '0.0')}")
        s(f"bd_ = {fl.sel('dh_ < 0.0', '1.0', '0.0')}")
        if st["sat"]:
            s("bu_ = bu_ * nc_")
            s("bd_ = bd_ * nc_")
        s(f"{r_} = {r_} + gb_{i} * ((rb_ - w_ - {r_}) * bu_)")
        s(f"{l_} = {l_} + gb_{i} * ((lb_ + w_ - {l_}) * bd_)")
        s(f"{r_} = {fl.sel(f'{r_} < 0.0', '0.0', r_)}")
        s(f"{l_} = {fl.sel(f'{l_} < 0.0', '0.0', l_)}")


def _limit_backlash(s: Src, st: dict[str, Any], i: int, w: int) -> None:
    """The saturation handling and the backlash inverse of ``vv_`` (input ``i``).

    ``vv_`` is clipped to ``[s_l, s_u]`` (``cf`` records the side) and held as ``v``: the
    predictor's model and the UIO see the command the actuator can apply (anti-windup for
    the FSP). With a backlash after the saturation (the plant's order: dead zone,
    saturation, backlash) the range of its output, ``[s_l + c_l, s_u - c_r]``, is used, so
    the backlash inverse's output stays within ``[s_l, s_u]``. The backlash inverse then
    adds ``c_r`` after a rise of ``v`` and subtracts ``c_l`` after a fall (the direction is
    kept while ``v`` stays); the dead-zone inverse follows.
    """
    fl = s.fl
    if st["sat"]:
        u_, l_, c_ = f"ssu{i}_{w}", f"ssl{i}_{w}", f"cf{i}_{w}"
        if st["bl"]:  # the play follows the saturation: the output's range is narrower
            s(f"hi_ = {u_} - bcr{i}_{w}")
            s(f"lo_ = {l_} + bcl{i}_{w}")
            u_, l_ = "hi_", "lo_"
        s(f"{c_} = {fl.sel(f'vv_ < {l_}', '-1.0', '0.0')}")
        s(f"{c_} = {fl.sel(f'vv_ > {u_}', '1.0', c_)}")
        s(f"vv_ = {fl.sel(f'vv_ > {u_}', u_, 'vv_')}")
        s(f"vv_ = {fl.sel(f'vv_ < {l_}', l_, 'vv_')}")
    if st["bl"]:
        d_ = f"bdn{i}_{w}"
        s(f"{d_} = {fl.sel(f'vv_ < hv{i}_{w}', '-1.0', d_)}")
        s(f"{d_} = {fl.sel(f'vv_ > hv{i}_{w}', '1.0', d_)}")
        if st["sat"]:  # held at a limit: pushing towards it, however the limit moves
            s(f"{d_} = {fl.sel(f'cf{i}_{w} < 0.0', '-1.0', d_)}")
            s(f"{d_} = {fl.sel(f'cf{i}_{w} > 0.0', '1.0', d_)}")
    s(f"hv{i}_{w} = vv_")
    if st["bl"]:
        d_ = f"bdn{i}_{w}"
        s(f"vv_ = vv_ + ({fl.sel(f'{d_} > 0.0', f'bcr{i}_{w}', '0.0')}) - "
          f"({fl.sel(f'{d_} < 0.0', f'bcl{i}_{w}', '0.0')})")


def _feedback_inverse(s: Src, st: dict[str, Any], W: int, exc: str | None) -> None:
    """``v = F x_f' + G x_f`` (+ excitation), held; ``u_hat`` by the dead-zone inverse."""
    n, m, mode = st["n"], st["m"], st["mode"]
    fl = s.fl
    if exc is None:  # the excitation of this sample from the table
        s("exc = exc_tab[sq]")
    for w in range(W):
        for i in range(m):
            ta = " + ".join(f"pFT_{j * m + i} * pr{n + j}_{w}" for j in range(n))
            tb = " + ".join(f"pGT_{j * m + i} * pr{j}_{w}" for j in range(n))
            s(f"vv_ = ({ta}) + ({tb})")
            s("vv_ = vv_ + exc")
            _limit_backlash(s, st, i, w)
            r, l = f"r{i}_{w}", f"l{i}_{w}"
            if mode == 0:  # smooth inverse: u = v + sat(beta v) in [-l, r]
                s("sat_ = beta * vv_")
                s(f"sat_ = {fl.sel(f'sat_ < -{l}', f'-{l}', 'sat_')}")
                s(f"sat_ = {fl.sel(f'sat_ > {r}', r, 'sat_')}")
                s(f"hu{i}_{w} = vv_ + sat_")
            elif mode == 1:  # exact inverse
                s(f"hu{i}_{w} = vv_ + ({fl.sel('vv_ > 0.0', r, '0.0')}) - "
                  f"({fl.sel('vv_ < 0.0', l, '0.0')})")
            else:
                s(f"hu{i}_{w} = vv_")


def _update(s: Src, st: dict[str, Any], W: int) -> None:
    """The predictor advanced with the held ``v``."""
    n, m, nz = st["n"], st["m"], st["nz"]
    N = 2 * n
    cA, cB, cC, cD, _ = st["coo"]
    lanes = range(W)
    if st["pkind"] == K.P_CFSP:
        if len(cA) + len(cB) + len(cC) + len(cD) > 0:  # z <- A z + B e
            _coo_lines(s, cA, "z", "zn", True, W)
            _coo_lines(s, cB, "e", "zn", False, W)
            for w in lanes:
                for i in range(nz):
                    s(f"z{i}_{w} = zn{i}_{w}")
        for w in lanes:  # the delay line keeps the model state of this call
            for i in range(N):
                s(f"S[slot + np.uint64({i}), b_{w}] = xh{i}_{w}")
        for w in lanes:  # xhat <- Ad xhat + Bd v
            for i in range(N):
                a = " + ".join(f"pAD_{i * N + j} * xh{j}_{w}" for j in range(N))
                s(f"xn{i}_{w} = {a}")
            for i in range(N):
                g = " + ".join(f"pBD_{i * m + j} * hv{j}_{w}" for j in range(m))
                s(f"xn{i}_{w} = xn{i}_{w} + {g}")
            for i in range(N):
                s(f"xh{i}_{w} = xn{i}_{w}")
    elif st["pkind"] == K.P_LTI:  # z <- A z + B [v; xi]
        for w in lanes:
            for i in range(m):
                s(f"lu{i}_{w} = hv{i}_{w}")
        _coo_lines(s, cA, "z", "zn", True, W)
        _coo_lines(s, cB, "lu", "zn", False, W)
        for w in lanes:
            for i in range(nz):
                s(f"z{i}_{w} = zn{i}_{w}")


def controller_call(s: Src, st: dict[str, Any], W: int, exc: str | None = None) -> None:
    """One controller call: predict; at a sample instant estimate, feed back, invert, hold;
    then advance the predictor.

    Parameters
    ----------
    s : Src
        Where the statements go (its flavor: numba or numpy).
    st : dict
        The structure (:func:`structure`).
    W : int
        Scenarios side by side (lanes ``_0`` .. ``_{W-1}``).
    exc : str, optional
        The name of a value holding this sample's excitation (default: ``exc_tab[sq]``,
        the loop's table). ``kn`` is the call's number.
    """
    n, m = st["n"], st["m"]
    lanes = range(W)
    _predict(s, st, W)
    rings = [(f, o) for f, o, on in (("prh", "rh", st["track"]), ("plh", "lh", st["track"]),
                                     ("pdh", "dh", st["bl"]), ("pch", "ch", st["sat"]),
                                     ("pqr", "crh", st["bl"]), ("pql", "clh", st["bl"])) if on]
    s("if kq == 0:")
    with s.block():
        for f, o in rings:  # the slot of sample k-d-1 (read), then of sample k (written)
            s(f"{f} = np.uint64(I[{getattr(K, 'S_' + o.upper())}] + (sq % nh) * {m})")
        _estimate(s, st, W)
        _feedback_inverse(s, st, W, exc)
        if st["ekind"] == K.E_UIO:  # the v history of the UIO
            for w in lanes:
                for i in range(m):
                    s(f"S[vpos + np.uint64({i}), b_{w}] = hv{i}_{w}")
        elif st["ekind"] == K.E_REF15:
            for w in lanes:
                for i in range(m):
                    s(f"S[np.uint64(o_vh + {i}), b_{w}] = hv{i}_{w}")
        held = {"prh": "r", "plh": "l", "pdh": "bdn", "pch": "cf", "pqr": "bcr", "pql": "bcl"}
        for f, _ in rings:
            for w in lanes:
                for i in range(m):
                    s(f"S[{f} + np.uint64({i}), b_{w}] = {held[f]}{i}_{w}")
        for w in lanes:
            for i in range(n):
                s(f"hxf{i}_{w} = pr{i}_{w}")
                s(f"hxdf{i}_{w} = pr{n + i}_{w}")
    _update(s, st, W)


def carried(st: dict[str, Any], w: int,
            per_input: Any = None) -> list[tuple[str, str]]:
    """(value, packed place) of every controller state lane ``w`` carries between calls.

    ``per_input(i)``: more (value, place) pairs of the caller's, listed after input ``i``'s.
    """
    n, m, nz, nlu = st["n"], st["m"], st["nz"], st["nlu"]
    N = 2 * n

    def row(r: str) -> str:
        return f"S[np.uint64({r}), b_{w}]"

    out: list[tuple[str, str]] = []
    for i in range(m):
        out += [(f"{v}{i}_{w}", row(f"o_{o} + {i}")) for v, o in (
            ("hv", "hv"), ("hu", "hu"), ("ubr", "ubar"), ("r", "r"), ("l", "l"), ("om", "om"),
            ("ar", "ar"), ("al", "al"))]
        # the compensation blocks' offsets are read from I where used (the layout of a
        # controller without them is unchanged)
        if st["bl"]:
            out += [(f"{v}{i}_{w}", row(f"I[{f}] + {i}")) for v, f in (
                ("bcr", K.S_CR), ("bcl", K.S_CL), ("bdn", K.S_DIR))]
        if st["sat"]:
            out += [(f"{v}{i}_{w}", row(f"I[{f}] + {i}")) for v, f in (("ssu", K.S_SU),
                                                                      ("ssl", K.S_SL))]
        if per_input is not None:
            out += per_input(i)
    out += [(f"hxf{i}_{w}", row(f"o_hxf + {i}")) for i in range(n)]
    out += [(f"hxdf{i}_{w}", row(f"o_hxdf + {i}")) for i in range(n)]
    if st["pkind"] == K.P_CFSP:
        out += [(f"xh{i}_{w}", row(f"o_xhat + par * {N} + {i}")) for i in range(N)]
    if st["pkind"] != K.P_NONE:
        out += [(f"z{i}_{w}", row(f"o_z + par * {nz} + {i}")) for i in range(nz)]
    if st["pkind"] == K.P_LTI:
        out += [(f"lu{i}_{w}", row(f"o_lu + {i}")) for i in range(nlu)]
    if st["ekind"] == K.E_UIO:
        out += [(f"xp{i}_{w}", row(f"o_xip + {i}")) for i in range(N)]
    return out


def layout(s: Src) -> None:
    """Offsets of the packed state rows and the sizes of the rings into locals."""
    for f in ("S_HV", "S_HU", "S_HXF", "S_HXDF", "S_XHAT", "S_LINE", "S_Z", "S_LU", "S_R",
              "S_L", "S_OM", "S_AR", "S_AL", "S_VH", "S_XIP", "S_UBAR"):
        s(f"o_{f[2:].lower()} = I[{getattr(K, f)}]")
    s(f"ratio = I[{K.H_RATIO}]")
    s(f"dd = I[{K.H_D}]")
    s(f"nh = I[{K.H_NH}]")


def parameters(s: Src, st: dict[str, Any]) -> None:
    """The controller's parameters (gains, matrices, filter entries) into locals."""
    n, m = st["n"], st["m"]
    N = 2 * n
    pkind, ekind = st["pkind"], st["ekind"]
    s(f"oV = I[{K.P_VALS}]")
    for (nm, rows, cols) in (("FT", n, m), ("GT", n, m), ("AD", N, N), ("BD", N, m),
                             ("PINVT", N, m), ("PADT", N, m)):
        s(f"o{nm} = I[{getattr(K, 'P_' + nm)}]")
        if nm in ("AD", "BD") and pkind != K.P_CFSP:
            continue
        if nm in ("PINVT", "PADT") and ekind != K.E_UIO:
            continue
        for q in range(rows * cols):
            s(f"p{nm}_{q} = P[o{nm} + {q}]")
    for blk in st["coo"]:
        for (_, _, _, q) in blk:
            s(f"v_{q} = P[oV + {q}]")
    for i in range(m):
        s(f"kr_{i} = P[I[{K.P_KR}] + {i}]")
        s(f"kl_{i} = P[I[{K.P_KL}] + {i}]")
        if st["bl"]:
            s(f"gb_{i} = P[I[{K.P_GB}] + {i}]")
        if st["sat"]:
            s(f"gs_{i} = P[I[{K.P_GS}] + {i}]")
    s(f"beta = P[I[{K.P_BETA}]]")
    s(f"sign = P[I[{K.P_SIGN}]]")
