"""Specialised closed-loop kernels: the loop of
:func:`receptance.simulation.kernel.run_loop` written out as straight-line code for one
controller structure.

Floor 3 helper of :mod:`receptance.simulation.simulate`. The generic kernel reads every size and
sparsity pattern at run time and sweeps each matrix entry over a row of scenarios, so
its cost is dominated by loop overhead and traffic between the state rows and the cache.
Here the structure of a packed controller (sizes, block kinds, the nonzero patterns of
the predictor matrices) is turned into Python source with one statement per matrix
entry and every state in a local variable, compiled once by numba and cached on disk
(keyed by the structure, so gains, models and delays change without recompiling):

- a scenario runs its steps with the whole state in registers; ``W`` scenarios are
  written side by side, statement by statement, so LLVM's SLP vectoriser (switched on
  while these functions compile, :meth:`Specialised.prepare`) packs them into SIMD lanes
  (per-scenario branches are written as selects);
- every expression has the operands and the order of the generic kernel (the same
  entries, summed in the same order), so both give the same numbers bit for bit; the
  tests compare them.

:func:`specialised_loop` returns the driver, or ``None`` when the structure is too large
to write out (then the generic kernel runs); :func:`receptance.simulation.simulate.simulate` decides
which kernel runs (``engine``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from receptance.control import compiled as K

__all__ = ["specialised_loop", "cache_dir"]

#: scenarios written side by side (SIMD lanes) for batches
WIDTH = 4
#: the most matrix-entry statements a generated step may have (beyond it: generic kernel)
MAX_TERMS = 3000
#: scenario-steps from which ``engine="auto"`` compiles a new structure rather than run the
#: generic kernel (10-15 s of generic kernel time on this project's 2-core machine)
SPECIALISE_MIN_WORK = 500_000_000
_VERSION = "1"
_lock = threading.Lock()
_loaded: dict[str, Any] = {}
_sources: dict[tuple, tuple[str, str]] = {}


def cache_dir() -> Path:
    """Where generated kernels are written (``$RECEPTANCE_KERNEL_CACHE`` or the user cache)."""
    env = os.environ.get("RECEPTANCE_KERNEL_CACHE")
    if env:
        return Path(env)
    home = os.path.expanduser("~")
    if home.startswith("~"):  # no home folder: the temporary folder
        return Path(tempfile.gettempdir()) / "receptance-kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    return Path(base) / "receptance" / "kernels"


# =============================================================================
# structure of a pack
# =============================================================================
def _structure(pack: K.ControllerPack, shared: bool, has_noise: bool) -> dict[str, Any]:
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
    }


# =============================================================================
# code generation
# =============================================================================
class _Src:
    """Lines of generated source at an indentation level (``with src.block():`` indents)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.ind = 0

    def __call__(self, text: str) -> None:
        self.lines.append("    " * self.ind + text)

    @contextmanager
    def block(self) -> Iterator[None]:
        self.ind += 1
        try:
            yield
        finally:
            self.ind -= 1


def _rows_of(entries: tuple) -> list[list[tuple]]:
    """COO entries grouped into rows: a row starts at each entry flagged ``first``."""
    out: list[list[tuple]] = []
    for e in entries:
        if e[2] or not out:
            out.append([e])
        else:
            out[-1].append(e)
    return out


def _carried(st: dict[str, Any], w: int) -> list[tuple[str, str]]:
    """(local, array element) of every state that lane ``w`` carries from step to step."""
    n, m, nz, nlu = st["n"], st["m"], st["nz"], st["nlu"]
    N = 2 * n
    pkind = st["pkind"]

    def row(r: str) -> str:
        return f"S[np.uint64({r}), b_{w}]"

    out = [(f"x{i}_{w}", f"xi[{i}, b_{w}]") for i in range(N)]
    for i in range(m):
        out += [(f"{v}{i}_{w}", row(f"o_{o} + {i}")) for v, o in (
            ("hv", "hv"), ("hu", "hu"), ("ubr", "ubar"), ("r", "r"), ("l", "l"), ("om", "om"),
            ("ar", "ar"), ("al", "al"))]
        out.append((f"uh{i}_{w}", f"uhat[{i}, b_{w}]"))
    out += [(f"hxf{i}_{w}", row(f"o_hxf + {i}")) for i in range(n)]
    out += [(f"hxdf{i}_{w}", row(f"o_hxdf + {i}")) for i in range(n)]
    if pkind == K.P_CFSP:
        out += [(f"xh{i}_{w}", row(f"o_xhat + par * {N} + {i}")) for i in range(N)]
    if pkind != K.P_NONE:
        out += [(f"z{i}_{w}", row(f"o_z + par * {nz} + {i}")) for i in range(nz)]
    if pkind == K.P_LTI:
        out += [(f"lu{i}_{w}", row(f"o_lu + {i}")) for i in range(nlu)]
    if st["ekind"] == K.E_UIO:
        out += [(f"xp{i}_{w}", row(f"o_xip + {i}")) for i in range(N)]
    return out


def _step_source(st: dict[str, Any], W: int, name: str) -> str:
    """Source of ``name(b0, ...)``: scenarios ``b0 .. b0 + W - 1`` over steps ``j0:j1``."""
    s = _Src()
    s(f"def {name}(b0, j0, j1, total, c_steps, rec_steps, h, limit, xi, uhat, tline, D, "
      "right, left, PAd, PBu, noise, nidx, sidx, exc_tab, div, div_at, div_step, "
      "rx, rxd, rv, ru, rub, rxf, rxdf, rr_, rl_, rom, S, P, I, calls0):")
    with s.block():
        _prologue(s, st, W)
        s("for j in range(j0, j1):")
        with s.block():
            _step(s, st, W)
        _epilogue(s, st, W)
    return "\n".join(s.lines)


def _prologue(s: _Src, st: dict[str, Any], W: int) -> None:
    """Layout offsets, parameters, per-scenario plant data and the state into locals."""
    n, m = st["n"], st["m"]
    N = 2 * n
    pkind, ekind = st["pkind"], st["ekind"]
    lanes = range(W)
    # ---- layout and parameters (loaded once per call)
    for f in ("S_HV", "S_HU", "S_HXF", "S_HXDF", "S_XHAT", "S_LINE", "S_Z", "S_LU", "S_R",
              "S_L", "S_OM", "S_AR", "S_AL", "S_VH", "S_XIP", "S_UBAR"):
        s(f"o_{f[2:].lower()} = I[{getattr(K, f)}]")
    s(f"ratio = I[{K.H_RATIO}]")
    s(f"dd = I[{K.H_D}]")
    s(f"nh = I[{K.H_NH}]")
    s("L = tline.shape[0]")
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
    s(f"beta = P[I[{K.P_BETA}]]")
    s(f"sign = P[I[{K.P_SIGN}]]")
    for w in lanes:
        s(f"b_{w} = np.uint64(b0 + {w})")
    # ---- per-scenario plant data
    for w in lanes:
        pb = "np.uint64(0)" if st["shared"] else f"b_{w}"
        for i in range(N):
            for jj in range(N):
                s(f"a{i}_{jj}_{w} = PAd[{i}, {jj}, {pb}]")
            for jj in range(m):
                s(f"g{i}_{jj}_{w} = PBu[{i}, {jj}, {pb}]")
        for i in range(m):
            s(f"rt{i}_{w} = right[{i}, b_{w}]")
            s(f"lt{i}_{w} = left[{i}, b_{w}]")
        s(f"dl_{w} = D[b_{w}]")
        s(f"dv_{w} = div[b_{w}]")
        s(f"ds_{w} = div_step[b_{w}]")
        if st["noise"]:
            s(f"si_{w} = sidx[b_{w}]")
    # ---- counters and the state into locals
    s("kn = calls0")  # controller calls made so far (the next call's k)
    s("par = kn & 1")
    for w in lanes:
        for var, place in _carried(st, w):
            s(f"{var} = {place}")
    s("cc = j0 % c_steps")
    s("rc = j0 % rec_steps")
    s("pos = j0 % L")
    s("kd = kn % dd")
    s("kq = kn % ratio")
    s("sq = kn // ratio")


def _step(s: _Src, st: dict[str, Any], W: int) -> None:
    """One base step: sensors, controller call, dead zone, record, delay line, plant."""
    n, m = st["n"], st["m"]
    N = 2 * n
    ekind = st["ekind"]
    lanes = range(W)
    # ---- sensors
    if st["noise"]:
        s("qn = nidx[j]")
    for w in lanes:
        for i in range(N):
            if st["noise"]:
                s(f"me{i}_{w} = x{i}_{w} + noise[qn, si_{w}, {i}]")
            else:
                s(f"me{i}_{w} = x{i}_{w}")
    s("if cc == 0:")
    with s.block():
        _controller(s, st, W)
        # dead zone of the command
        for i in range(m):
            for w in lanes:
                s(f"u_ = hu{i}_{w}")
                s("u_ = u_ if (u_ - u_) == 0.0 else 0.0")
                s(f"uh{i}_{w} = u_")
                s(f"c_ = -lt{i}_{w} if u_ < -lt{i}_{w} else u_")
                s(f"c_ = rt{i}_{w} if c_ > rt{i}_{w} else c_")
                s(f"ubr{i}_{w} = u_ - c_")
        s("kn += 1")
        s("kd = kd + 1 if kd + 1 < dd else 0")
        s("if kq + 1 < ratio:")
        with s.block():
            s("kq += 1")
        s("else:")
        with s.block():
            s("kq = 0")
            s("sq += 1")
    # ---- record
    s("if rc == 0:")
    with s.block():
        s("kr_ = j // rec_steps")
        for w in lanes:
            for i in range(n):
                s(f"rx[kr_, b_{w}, {i}] = x{i}_{w}")
                s(f"rxd[kr_, b_{w}, {i}] = x{n + i}_{w}")
                s(f"rxf[kr_, b_{w}, {i}] = hxf{i}_{w}")
                s(f"rxdf[kr_, b_{w}, {i}] = hxdf{i}_{w}")
            for i in range(m):
                s(f"rv[kr_, b_{w}, {i}] = hv{i}_{w}")
                s(f"ru[kr_, b_{w}, {i}] = uh{i}_{w}")
                s(f"rub[kr_, b_{w}, {i}] = ubr{i}_{w}")
                if ekind != K.E_NONE:
                    s(f"rr_[kr_, b_{w}, {i}] = r{i}_{w}")
                    s(f"rl_[kr_, b_{w}, {i}] = l{i}_{w}")
                if ekind in (K.E_UIO, K.E_REF15):
                    s(f"rom[kr_, b_{w}, {i}] = om{i}_{w}")
    s("if j == total:")
    with s.block():
        s("break")
    s("cc = cc + 1 if cc + 1 < c_steps else 0")
    s("rc = rc + 1 if rc + 1 < rec_steps else 0")
    s("if j > j0:")
    with s.block():
        s("pos = pos + 1 if pos + 1 < L else 0")
    # ---- true delay line and the exact plant step (a select per scenario)
    for w in lanes:
        s(f"q_ = pos - dl_{w}")
        s("q_ = q_ + L if q_ < 0 else q_")
        for i in range(m):
            s(f"tline[pos, {i}, b_{w}] = ubr{i}_{w}")
            s(f"ap{i}_{w} = tline[q_, {i}, b_{w}]")
    for w in lanes:
        for i in range(N):
            a = " + ".join(f"a{i}_{jj}_{w} * x{jj}_{w}" for jj in range(N))
            g = " + ".join(f"g{i}_{jj}_{w} * ap{jj}_{w}" for jj in range(m))
            s(f"xn{i}_{w} = (0.0 + {a}) + (0.0 + {g})")
        ok = " & ".join(f"(abs(xn{i}_{w}) <= limit)" for i in range(N))
        s(f"ok_ = {ok}")
        s(f"nd_ = (not ok_) & (not dv_{w})")
        s(f"ds_{w} = j if nd_ else ds_{w}")
        s(f"keep_ = ok_ & (not dv_{w})")
        s(f"dv_{w} = dv_{w} | nd_")
        for i in range(N):
            s(f"x{i}_{w} = xn{i}_{w} if keep_ else x{i}_{w}")


def _epilogue(s: _Src, st: dict[str, Any], W: int) -> None:
    """The state back into the arrays; newly diverged scenarios marked."""
    s("par = kn & 1")
    for w in range(W):
        for var, place in _carried(st, w):
            s(f"{place} = {var}")
        s(f"if dv_{w} and not div[b_{w}]:")
        with s.block():
            s(f"div[b_{w}] = True")
            s(f"div_step[b_{w}] = ds_{w}")
            s(f"div_at[b_{w}] = ds_{w} * h + h")




def _coo_lines(s: _Src, blk: tuple, src: str, dst: str, assign: bool, W: int) -> None:
    """``dst_r (+)= sum v_q src_c`` over the entries, as :func:`kernel._coo` sums them."""
    for run in _rows_of(blk):
        r = run[0][0]
        terms = [f"v_{q} * {src}{c}_{{w}}" for (_, c, _, q) in run]
        for w in range(W):
            t = " + ".join(terms).format(w=w)
            if assign:
                s(f"{dst}{r}_{w} = {t}")
            else:
                s(f"{dst}{r}_{w} = {dst}{r}_{w} + {t}")


def _store_estimates(s: _Src, i: int, w: int, project: int) -> None:
    """The new estimates ``tr_``, ``tl_`` (projected to >= 0) into input ``i`` of lane ``w``."""
    if project:
        s("tr_ = 0.0 if tr_ < 0.0 else tr_")
        s("tl_ = 0.0 if tl_ < 0.0 else tl_")
    s(f"r{i}_{w} = tr_")
    s(f"l{i}_{w} = tl_")


def _controller(s: _Src, st: dict[str, Any], W: int) -> None:
    """One controller call (:func:`kernel._ctl`) on the locals; ``kn`` is its ``k``."""
    n, m, nz = st["n"], st["m"], st["nz"]
    N = 2 * n
    pkind, ekind, mode, project = st["pkind"], st["ekind"], st["mode"], st["project"]
    cA, cB, cC, cD, cG = st["coo"]
    lanes = range(W)
    has_filter = len(cA) + len(cB) + len(cC) + len(cD) > 0
    # ---------------------------------------------------------------- predict
    if pkind == K.P_NONE:
        for w in lanes:
            for i in range(N):
                s(f"pr{i}_{w} = me{i}_{w}")
    elif pkind == K.P_CFSP:
        s(f"slot = np.uint64(o_line + kd * {N})")
        for w in lanes:
            for i in range(N):
                s(f"e{i}_{w} = me{i}_{w} - S[slot + np.uint64({i}), b_{w}]")
        if cG:
            s("if kn == 0:")
            with s.block():
                _coo_lines(s, cG, "e", "t", True, W)
                for w in lanes:
                    for i in range(nz):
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
    else:
        for w in lanes:
            for i in range(N):
                s(f"lu{m + i}_{w} = me{i}_{w}")
        s("if kq == 0:")
        with s.block():
            _coo_lines(s, cC, "z", "pr", True, W)
            _coo_lines(s, cD, "lu", "pr", False, W)
    # ---------------------------------------------------------- sample instant
    s("if kq == 0:")
    with s.block():
        if ekind == K.E_UIO:
            s(f"vpos = np.uint64(o_vh + (sq % nh) * {m})")
            s("if sq > 0:")
            with s.block():
                for w in lanes:
                    for i in range(m):
                        ta = " + ".join(f"pPINVT_{j * m + i} * me{j}_{w}" for j in range(N))
                        tb = " + ".join(f"pPADT_{j * m + i} * xp{j}_{w}" for j in range(N))
                        s(f"vd_ = S[vpos + np.uint64({i}), b_{w}]")
                        s(f"w_ = ({ta}) - ({tb})")
                        s("w_ = w_ - sign * vd_")
                        s(f"om{i}_{w} = w_")
                        s("fr_ = 1.0 if vd_ > 0.0 else 0.0")
                        s("fl_ = 1.0 if vd_ < 0.0 else 0.0")
                        s(f"ar{i}_{w} = fr_")
                        s(f"al{i}_{w} = fl_")
                        s(f"tr_ = r{i}_{w} - kr_{i} * (w_ * fr_)")
                        s(f"tl_ = l{i}_{w} + kl_{i} * (w_ * fl_)")
                        _store_estimates(s, i, w, project)
            for w in lanes:
                for i in range(N):
                    s(f"xp{i}_{w} = me{i}_{w}")
        elif ekind == K.E_REF15:
            for w in lanes:
                for i in range(m):
                    s(f"vp_ = S[np.uint64(o_vh + {i}), b_{w}]")
                    s(f"ee_ = ubr{i}_{w} - vp_")
                    s(f"om{i}_{w} = ee_")
                    s(f"ar{i}_{w} = 1.0 if vp_ > 0.0 else 0.0")
                    s(f"al{i}_{w} = 1.0 if vp_ < 0.0 else 0.0")
                    s(f"tr_ = r{i}_{w} - kr_{i} * ee_ if vp_ > 0.0 else r{i}_{w}")
                    s(f"tl_ = l{i}_{w} + kl_{i} * ee_ if vp_ < 0.0 else l{i}_{w}")
                    _store_estimates(s, i, w, project)
        s("exc = exc_tab[sq]")
        for w in lanes:
            for i in range(m):
                ta = " + ".join(f"pFT_{j * m + i} * pr{n + j}_{w}" for j in range(n))
                tb = " + ".join(f"pGT_{j * m + i} * pr{j}_{w}" for j in range(n))
                s(f"vv_ = ({ta}) + ({tb})")
                s("vv_ = vv_ + exc")
                s(f"hv{i}_{w} = vv_")
                if mode == 0:
                    s("sat_ = beta * vv_")
                    s(f"sat_ = -l{i}_{w} if sat_ < -l{i}_{w} else sat_")
                    s(f"sat_ = r{i}_{w} if sat_ > r{i}_{w} else sat_")
                    s(f"hu{i}_{w} = vv_ + sat_")
                elif mode == 1:
                    s(f"hu{i}_{w} = vv_ + (r{i}_{w} if vv_ > 0.0 else 0.0) - "
                      f"(l{i}_{w} if vv_ < 0.0 else 0.0)")
                else:
                    s(f"hu{i}_{w} = vv_")
        if ekind == K.E_UIO:
            for w in lanes:
                for i in range(m):
                    s(f"S[vpos + np.uint64({i}), b_{w}] = hv{i}_{w}")
        elif ekind == K.E_REF15:
            for w in lanes:
                for i in range(m):
                    s(f"S[np.uint64(o_vh + {i}), b_{w}] = hv{i}_{w}")
        for w in lanes:
            for i in range(n):
                s(f"hxf{i}_{w} = pr{i}_{w}")
                s(f"hxdf{i}_{w} = pr{n + i}_{w}")
    # ----------------------------------------------------------------- update
    if pkind == K.P_CFSP:
        if has_filter:
            _coo_lines(s, cA, "z", "zn", True, W)
            _coo_lines(s, cB, "e", "zn", False, W)
            for w in lanes:
                for i in range(nz):
                    s(f"z{i}_{w} = zn{i}_{w}")
        for w in lanes:
            for i in range(N):
                s(f"S[slot + np.uint64({i}), b_{w}] = xh{i}_{w}")
        for w in lanes:
            for i in range(N):
                a = " + ".join(f"pAD_{i * N + j} * xh{j}_{w}" for j in range(N))
                s(f"xn{i}_{w} = {a}")
            for i in range(N):
                g = " + ".join(f"pBD_{i * m + j} * hv{j}_{w}" for j in range(m))
                s(f"xn{i}_{w} = xn{i}_{w} + {g}")
            for i in range(N):
                s(f"xh{i}_{w} = xn{i}_{w}")
    elif pkind == K.P_LTI:
        for w in lanes:
            for i in range(m):
                s(f"lu{i}_{w} = hv{i}_{w}")
        _coo_lines(s, cA, "z", "zn", True, W)
        _coo_lines(s, cB, "lu", "zn", False, W)
        for w in lanes:
            for i in range(nz):
                s(f"z{i}_{w} = zn{i}_{w}")


_HEAD = """# generated by receptance.simulation.kernel_gen (version {version}); do not edit
import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")
"""

_ARGS = ("j0, j1, total, c_steps, rec_steps, h, limit, xi, uhat, tline, D, right, left, PAd, "
         "PBu, noise, nidx, sidx, exc_tab, div, div_at, div_step, rx, rxd, rv, ru, rub, rxf, "
         "rxdf, rr_, rl_, rom, S, P, I, calls0")

_DRIVER = """
@nb.njit(**_JIT)
def run(b_start, b_end, j0, j1, total, c_steps, rec_steps, h, limit, xi, xnew, uhat, tline,
        app, gtmp, okr, D, right, left, PAd, PBu, shared, noise, nidx, sidx, exc_tab, div,
        div_at, div_step, rx, rxd, rv, ru, rub, rxf, rxdf, rr_, rl_, rom, S, P, I):
    calls0 = (j0 + c_steps - 1) // c_steps
    b = b_start
{wide}    while b < b_end:
        step_1(b, {args})
        b += 1
"""

_WIDE = """    while b + {W} <= b_end:
        step_w(b, {args})
        b += {W}
"""


def _terms(st: dict[str, Any]) -> int:
    """Matrix-entry statements of one scenario-step (the size of the generated code)."""
    n, m = st["n"], st["m"]
    N = 2 * n
    coo = sum(len(c) for c in st["coo"])
    return coo + (N * N + N * m if st["pkind"] == K.P_CFSP else 0) + N * (N + m) + 4 * N * m


def module_source(st: dict[str, Any], width: int) -> str:
    """The generated module for a structure: ``run``, ``step_1`` and (``width > 1``) ``step_w``."""
    parts = [_HEAD.format(version=_VERSION)]
    if width > 1:
        parts += ["@nb.njit(**_JIT)\n" + _step_source(st, width, "step_w"), "\n\n\n"]
    parts += ["@nb.njit(**_JIT)\n" + _step_source(st, 1, "step_1"), "\n\n"]
    wide = _WIDE.format(W=width, args=_ARGS) if width > 1 else ""
    parts.append(_DRIVER.format(wide=wide, args=_ARGS))
    return "".join(parts)


class Specialised:
    """A generated loop, ``loop(b_start, b_end, *args)`` (see :func:`specialised_loop`)."""

    def __init__(self, path: Path, name: str) -> None:
        self.path, self.name = path, name
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
        self.run = mod.run

    def prepare(self, *args: Any) -> None:
        """Compile (or load) for these argument types, with numba's SLP vectoriser on.

        The ``W`` side-by-side copies of each statement become SIMD instructions only
        with LLVM's SLP pass, which numba leaves off by default; it changes no result
        (no reassociation, the lanes are independent).
        """
        from numba.core import config

        with _lock:
            old = config.SLP_VECTORIZE
            config.SLP_VECTORIZE = True
            try:
                self.run(0, 0, *args)
            finally:
                config.SLP_VECTORIZE = old

    def __call__(self, *args: Any) -> None:
        self.run(*args)


def specialised_loop(pack: K.ControllerPack, *, shared: bool, has_noise: bool,
                     batch: int, compile_new: bool = True) -> Specialised | None:
    """The generated loop for the structure of ``pack`` (``None``: use the generic kernel).

    The driver ``run(b_start, b_end, *args)`` takes the arguments of
    :func:`receptance.simulation.kernel.run_loop` after its block arguments and advances scenarios
    ``b_start:b_end``. The module is written to :func:`cache_dir` once per structure
    (file name: a hash of its source) and compiled by numba on first use
    (:meth:`Specialised.prepare`), its machine code cached beside it.

    Parameters
    ----------
    pack : ControllerPack
        The packed controller (:func:`receptance.simulation.kernel.pack_controller`).
    shared : bool
        One plant for every scenario (else per-scenario ZOH matrices).
    has_noise : bool
        Sensor noise is added.
    batch : int
        Scenarios: 8 or more run :data:`WIDTH` of them side by side.
    compile_new : bool
        Write and compile a structure not compiled before; ``False``: return ``None``
        for it.

    Returns
    -------
    Specialised or None
        ``None`` when the step is too large to write out (:data:`MAX_TERMS`), no folder
        is writable, or (``compile_new=False``) the structure is new.
    """
    st = _structure(pack, shared, has_noise)
    if _terms(st) > MAX_TERMS:
        return None
    width = WIDTH if batch >= 8 else 1
    # writing the source costs milliseconds: once per structure in this process
    skey = (tuple(st.items()), width)
    with _lock:
        if skey not in _sources:
            src = module_source(st, width)
            _sources[skey] = (src, hashlib.sha256(src.encode()).hexdigest()[:16])
        src, key = _sources[skey]
    name = f"receptance_kernel_{key}"
    roots: tuple[Path, ...] = (cache_dir(),)
    if not os.environ.get("RECEPTANCE_KERNEL_CACHE"):  # the user cache, else the temporary one
        roots += (Path(tempfile.gettempdir()) / "receptance-kernels",)
    with _lock:
        if key in _loaded:
            return _loaded[key]
        if not compile_new and not any(
                any((r / "__pycache__").glob(f"{name}.run-*.nbi")) for r in roots):
            return None
        for root in roots:
            try:
                root.mkdir(parents=True, exist_ok=True)
                path = root / f"{name}.py"
                if not path.exists() or path.read_text() != src:
                    tmp = root / f".{name}.{os.getpid()}.tmp"
                    tmp.write_text(src)
                    os.replace(tmp, path)
                break
            except OSError:
                continue
        else:
            return None
        loop = Specialised(path, name)
        _loaded[key] = loop
        return loop
