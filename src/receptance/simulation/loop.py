"""The closed loop, written once: sensors, controller, dead zone, delay line, plant.

One base step ``h`` of the loop for one structure, in the language of
:mod:`receptance.control.codegen` (the controller call is
:func:`receptance.control.blocks.controller_call`), rendered two ways:

- **compiled** (:func:`compiled_loop`): numba; every state in a local variable, one
  statement per matrix entry, ``W`` scenarios side by side (SIMD lanes through LLVM's SLP
  pass); compiled once per structure and cached on disk. Values stay in the packed
  arrays, so new gains, models, delays or break points never recompile;
- **interpreted** (:func:`interpreted_loop`): the same statements run by Python, scenario
  by scenario for small batches (Python floats) or on vectors over all scenarios (numpy);
  no compilation. It also runs what numba cannot: a controller object of the user's
  (:func:`opaque_structure`), and the reference plant integrated by ``solve_ivp``.

Both evaluate the same operations in the same order and give the same numbers.
:func:`receptance.simulation.simulate.simulate` decides which runs (``engine``).

Per step: sensors (+ noise, + output disturbance), the controller every ``c_steps`` base
steps, the true dead zone of the command, recording every ``rec_steps``, the true delay
line (``D`` steps per scenario), the exact ZOH plant step
``xi <- Ad xi + Bu ubar_delayed (+ Bd d)`` and divergence detection (a scenario whose
state leaves ``|xi| <= limit`` is frozen and marked).

The driver of a rendering is ``run(b_start, b_end, counts, h, limit, state, plant,
sensors, ctl, rec, flags, hooks)``:

==========  ==========================================================================
counts      ``(j0, j1, total, c_steps, rec_steps)``: steps ``j0 <= j < j1`` of ``total``
state       ``(xi (2n, B), uhat (m, B), tline (L, m, B))``
plant       ``(PAd (2n, 2n, B|1), PBu (2n, m, B|1), PBp (2n, m, B|1), PBd (2n, n, B|1),
            D (B,), right (m, B), left (m, B))``: ``PBp`` the input matrix of the
            command one step older (a true delay ``(D + eps) h``, see
            ``TruePlant.zoh_split``)
sensors     ``(noise (K, B, 2n), nidx (steps,), sidx (B,), dout (chunk, 2n, B),
            din (chunk, n, B))`` (disturbances of this chunk, row ``j - j0``)
ctl         ``(S, P, I, exc_tab)``: the packed controller, the excitation per sample
rec         ``(x, xdot, v, u_hat, u_bar, x_f, xdot_f, right, left, omega)``, (k, B, w)
flags       ``(div (B,), div_at (B,), div_step (B,))``
hooks       interpreted only: ``(controller, reference_step)`` callables or ``None``
==========  ==========================================================================
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from receptance.control import blocks
from receptance.control import compiled as K
from receptance.control.codegen import (
    NUMBA,
    NUMPY,
    Flavor,
    Src,
    compiled_before,
    interpreted,
    load_module,
    numba_module,
    slp_vectorize,
    write_module,
)

__all__ = ["WIDTH", "compiled_loop", "interpreted_loop", "loaded_loop", "loop_file",
           "module_source", "opaque_structure"]

#: scenarios written side by side (SIMD lanes) for batches of 8 or more
WIDTH = 4
#: the most matrix-entry statements a compiled step may have (beyond it: interpreted)
MAX_TERMS = 3000
#: scenarios from which the interpreted loop runs on numpy vectors rather than per scenario
VECTOR_FROM = 8
#: a controller object the loop calls (interpreted only)
P_OPAQUE = -1
_VERSION = "4"


def opaque_structure(n: int, m: int, *, shared: bool, has_noise: bool, estimates: bool,
                     omega: bool, dout: bool, din: bool, reference: bool,
                     frac: bool = False, psat: bool = False, pbl: bool = False,
                     pdzs: bool = False, tv: int = 0) -> dict[str, Any]:
    """The structure of a loop around a controller object the loop calls back."""
    return {"n": n, "m": m, "pkind": P_OPAQUE, "ekind": K.E_FIXED if estimates else K.E_NONE,
            "mode": 2, "project": 0, "nz": 0, "nlu": 0, "coo": ((),) * 5,
            "shared": bool(shared), "noise": bool(has_noise), "omega": bool(omega),
            "dout": bool(dout), "din": bool(din), "reference": bool(reference),
            "frac": bool(frac), "psat": bool(psat), "pbl": bool(pbl), "pdzs": bool(pdzs),
            "tv": int(tv)}


def structure(pack: K.ControllerPack, *, shared: bool, has_noise: bool, dout: bool = False,
              din: bool = False, reference: bool = False, frac: bool = False,
              psat: bool = False, pbl: bool = False, pdzs: bool = False,
              tv: int = 0) -> dict[str, Any]:
    """The structure of a loop around a packed controller.

    ``psat``, ``pbl``, ``pdzs``: the plant actuator's saturation, backlash and drifting
    dead zone (issue 14; :func:`_actuator`); all off writes today's loop, character for character.
    ``tv``: pieces per step of a time-varying true delay (issue 15; 0: a constant delay).
    """
    st = blocks.structure(pack)
    st.update(shared=bool(shared), noise=bool(has_noise),
              omega=st["ekind"] in (K.E_UIO, K.E_REF15), dout=bool(dout), din=bool(din),
              reference=bool(reference), frac=bool(frac), psat=bool(psat),
              pbl=bool(pbl), pdzs=bool(pdzs), tv=int(tv))
    return st


def _actuated(st: dict[str, Any]) -> bool:
    """Whether the loop has an actuator block beyond the static dead zone (issue 14)."""
    return bool(st.get("psat") or st.get("pbl") or st.get("pdzs"))


# =============================================================================
# the loop, written once
# =============================================================================
def _carried(st: dict[str, Any], w: int) -> list[tuple[str, str]]:
    """(local, array element) of every state that lane ``w`` carries from step to step."""
    n, m = st["n"], st["m"]
    N = 2 * n
    plant = [(f"x{i}_{w}", f"xi[{i}, b_{w}]") for i in range(N)]

    def uh(i: int) -> list[tuple[str, str]]:
        return [(f"uh{i}_{w}", f"uhat[{i}, b_{w}]")]

    if st.get("pbl"):  # the backlash output, held between steps
        plant += [(f"aby{i}_{w}", f"act_by[{i}, b_{w}]") for i in range(m)]
    if st["pkind"] == P_OPAQUE:  # the controller's outputs, kept in the hook's rows
        out = []
        for i in range(m):
            out += [(f"{v}{i}_{w}", f"hk_[{k}][{i}, b_{w}]")
                    for k, v in enumerate(("hv", "hu", "ubr", "r", "l", "om"))]
            out += uh(i)
        out += [(f"hxf{i}_{w}", f"hk_[6][{i}, b_{w}]") for i in range(n)]
        out += [(f"hxdf{i}_{w}", f"hk_[7][{i}, b_{w}]") for i in range(n)]
        return plant + out
    return plant + blocks.carried(st, w, uh)


def _step_source(st: dict[str, Any], W: int, name: str, fl: Flavor) -> str:
    """Source of ``name``: its scenarios over the steps ``j0:j1``."""
    s = Src(fl)
    first = "b0, b1" if fl.vector else "b0"
    s(f"def {name}({first}, {_flat(st)}):")
    with s.block():
        _prologue(s, st, W)
        s("for j in range(j0, j1):")
        with s.block():
            _step(s, st, W)
        _epilogue(s, st, W)
    return s.text()


def _prologue(s: Src, st: dict[str, Any], W: int) -> None:
    """Unpack the arguments; layout, parameters, plant data and the state into locals."""
    n, m = st["n"], st["m"]
    N = 2 * n
    fl = s.fl
    lanes = range(W)
    s("L = tline.shape[0]")
    if st["pkind"] == P_OPAQUE:
        s("hook_, ref_ = hooks")
        s("hk_ = hook_.rows")
    else:
        blocks.layout(s)
        blocks.parameters(s, st)
        if st["reference"]:
            s("hook_, ref_ = hooks")
    for w in lanes:
        if fl.vector:
            s(f"b_{w} = slice(b0, b1)")
            s(f"ix_{w} = np.arange(b0, b1)")
        else:
            s(f"b_{w} = np.uint64(b0 + {w})")
    # ---- per-scenario plant data
    for w in lanes:
        pb = "np.uint64(0)" if st["shared"] else f"b_{w}"
        for i in range(N):
            for jj in range(N):
                s(f"a{i}_{jj}_{w} = PAd[{i}, {jj}, {pb}]")
            for jj in range(m):
                s(f"g{i}_{jj}_{w} = PBu[{i}, {jj}, {pb}]")
            if st["frac"]:
                for jj in range(m):
                    s(f"gp{i}_{jj}_{w} = PBp[{i}, {jj}, {pb}]")
            if st["din"]:
                for jj in range(n):
                    s(f"gd{i}_{jj}_{w} = PBd[{i}, {jj}, {pb}]")
        for i in range(m):
            s(f"rt{i}_{w} = right[{i}, b_{w}]")
            s(f"lt{i}_{w} = left[{i}, b_{w}]")
            if st.get("psat"):
                s(f"ash{i}_{w} = act_hi[{i}, b_{w}]")
                s(f"asl{i}_{w} = act_lo[{i}, b_{w}]")
            if st.get("pbl"):
                s(f"abr{i}_{w} = act_br[{i}, b_{w}]")
                s(f"abl{i}_{w} = act_bl[{i}, b_{w}]")
        s(f"dl_{w} = D[b_{w}]")
        s(f"dv_{w} = {fl.load(f'div[b_{w}]')}")
        s(f"ds_{w} = {fl.load(f'div_step[b_{w}]')}")
        if st["noise"]:
            s(f"si_{w} = sidx[b_{w}]")
    # ---- counters and the state into locals
    s("kn = (j0 + c_steps - 1) // c_steps")  # controller calls made so far (the next call's k)
    s("par = kn & 1")
    for w in lanes:
        for var, place in _carried(st, w):
            s(f"{var} = {fl.load(place)}")
    s("cc = j0 % c_steps")
    s("rc = j0 % rec_steps")
    s("pos = j0 % L")
    if st["pkind"] != P_OPAQUE:
        s("kd = kn % dd")
        s("kq = kn % ratio")
        s("sq = kn // ratio")


def _opaque_call(s: Src, st: dict[str, Any]) -> None:
    """The controller object called back with the measurement (vectors over scenarios)."""
    n, m = st["n"], st["m"]
    N = 2 * n
    me = ", ".join(f"me{i}_0" for i in range(N))
    ub = ", ".join(f"ubr{i}_0" for i in range(m))
    s(f"out_ = hook_(kn, ({me},), ({ub},))")
    for k, v in enumerate(("hu", "hv", "r", "l", "om")):
        for i in range(m):
            s(f"{v}{i}_0 = out_[{k}][{i}]")
    for i in range(n):
        s(f"hxf{i}_0 = out_[5][{i}]")
        s(f"hxdf{i}_0 = out_[6][{i}]")


def _step(s: Src, st: dict[str, Any], W: int) -> None:
    """One base step: sensors, controller call, dead zone, record, delay line, plant."""
    n, m = st["n"], st["m"]
    N = 2 * n
    fl = s.fl
    lanes = range(W)
    # ---- sensors
    if st["noise"]:
        s("qn = nidx[j]")
    for w in lanes:
        for i in range(N):
            t = f"x{i}_{w}"
            if st["noise"]:
                t += f" + noise[qn, si_{w}, {i}]"
            if st["dout"]:
                t += f" + dout[j - j0, {i}, b_{w}]"
            s(f"me{i}_{w} = {t}")
    s("if cc == 0:")
    with s.block():
        if st["pkind"] == P_OPAQUE:
            _opaque_call(s, st)
        else:
            blocks.controller_call(s, st, W)
        # the true dead zone of the command (a non-finite command applies nothing)
        for i in range(m):
            for w in lanes:
                s(f"u_ = hu{i}_{w}")
                s(f"u_ = {fl.sel('(u_ - u_) == 0.0', 'u_', '0.0')}")
                s(f"uh{i}_{w} = u_")
                if not _actuated(st):
                    s(f"c_ = {fl.sel(f'u_ < -lt{i}_{w}', f'-lt{i}_{w}', 'u_')}")
                    s(f"c_ = {fl.sel(f'c_ > rt{i}_{w}', f'rt{i}_{w}', 'c_')}")
                    s(f"ubr{i}_{w} = u_ - c_")
        s("kn += 1")
        if st["pkind"] != P_OPAQUE:
            s("kd = kd + 1 if kd + 1 < dd else 0")
            s("if kq + 1 < ratio:")
            with s.block():
                s("kq += 1")
            s("else:")
            with s.block():
                s("kq = 0")
                s("sq += 1")
    if _actuated(st):
        _actuator(s, st, W)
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
                if st["ekind"] != K.E_NONE:
                    s(f"rr_[kr_, b_{w}, {i}] = r{i}_{w}")
                    s(f"rl_[kr_, b_{w}, {i}] = l{i}_{w}")
                if st["omega"]:
                    s(f"rom[kr_, b_{w}, {i}] = om{i}_{w}")
    s("if j == total:")
    with s.block():
        s("break")
    s("cc = cc + 1 if cc + 1 < c_steps else 0")
    s("rc = rc + 1 if rc + 1 < rec_steps else 0")
    s("if j > j0:")
    with s.block():
        s("pos = pos + 1 if pos + 1 < L else 0")
    # ---- true delay line and the plant step (a select per scenario)
    tv = st.get("tv", 0)
    for w in lanes:
        if tv:  # a time-varying delay: per step, tv pieces read from the line (delay.py)
            for i in range(m):
                s(f"tline[pos, {i}, b_{w}] = ubr{i}_{w}")
            for p in range(tv):
                s(f"q_ = pos - dq[j - j0, {p}, b_{w}]")
                s(f"q_ = {fl.sel('q_ < 0', 'q_ + L', 'q_')}")
                for i in range(m):
                    s(f"at{p}_{i}_{w} = tline[q_, {i}, {fl.index(w)}]")
            continue
        s(f"q_ = pos - dl_{w}")
        s(f"q_ = {fl.sel('q_ < 0', 'q_ + L', 'q_')}")
        if st["frac"]:  # the command one step older, applied for the first eps h
            s("q2_ = q_ - 1")
            s(f"q2_ = {fl.sel('q2_ < 0', 'q2_ + L', 'q2_')}")
        for i in range(m):
            s(f"tline[pos, {i}, b_{w}] = ubr{i}_{w}")
            s(f"ap{i}_{w} = tline[q_, {i}, {fl.index(w)}]")
            if st["frac"]:
                s(f"app{i}_{w} = tline[q2_, {i}, {fl.index(w)}]")
    for w in lanes:
        if st["din"]:
            for i in range(n):
                s(f"di{i}_{w} = din[j - j0, {i}, b_{w}]")
        if st["reference"]:  # the reference plant: solve_ivp over the step (interpreted)
            xs = ", ".join(f"x{i}_{w}" for i in range(N))
            us = ", ".join(f"ap{i}_{w}" for i in range(m))
            ds = "".join(f"di{i}_{w}, " for i in range(n)) if st["din"] else ""
            ups = "".join(f"app{i}_{w}, " for i in range(m)) if st["frac"] else ""
            s(f"xr_ = ref_(({xs},), ({us},), ({ds}), ({ups}))")
            for i in range(N):
                s(f"xn{i}_{w} = xr_[{i}]")
        else:  # the exact ZOH step
            for i in range(N):
                a = " + ".join(f"a{i}_{jj}_{w} * x{jj}_{w}" for jj in range(N))
                g = " + ".join(f"g{i}_{jj}_{w} * ap{jj}_{w}" for jj in range(m))
                if tv:  # the pieces' matrices of this step
                    g = " + ".join(f"dg[j - j0, {p}, {i}, {jj}, b_{w}] * at{p}_{jj}_{w}"
                                   for p in range(tv) for jj in range(m))
                t = f"(0.0 + {a}) + (0.0 + {g})"
                if st["frac"]:
                    gp = " + ".join(f"gp{i}_{jj}_{w} * app{jj}_{w}" for jj in range(m))
                    t = f"({t}) + (0.0 + {gp})"
                if st["din"]:
                    d = " + ".join(f"gd{i}_{jj}_{w} * di{jj}_{w}" for jj in range(n))
                    t = f"({t}) + (0.0 + {d})"
                s(f"xn{i}_{w} = {t}")
        ok = " & ".join(f"(abs(xn{i}_{w}) <= limit)" for i in range(N))
        s(f"ok_ = {ok}")
        s(f"nd_ = {fl.lnot('ok_')} & {fl.lnot(f'dv_{w}')}")
        s(f"ds_{w} = {fl.sel('nd_', 'j', f'ds_{w}')}")
        s(f"keep_ = ok_ & {fl.lnot(f'dv_{w}')}")
        s(f"dv_{w} = dv_{w} | nd_")
        for i in range(N):
            s(f"x{i}_{w} = {fl.sel('keep_', f'xn{i}_{w}', f'x{i}_{w}')}")


def _actuator(s: Src, st: dict[str, Any], W: int) -> None:
    """The true actuator of the held command, every base step (issue 14).

    In series per input: dead zone (break points ``rt``, ``lt``; from the schedule
    ``act_dzr``, ``act_dzl`` of this step when it drifts) -> saturation ``min(max(.,
    act_lo), act_hi)`` -> backlash (play operator ``aby <- max(y - act_br, min(y + act_bl,
    aby))``). Names carry an ``a`` prefix: the controller's blocks own the others.
    Evaluated each base step on the held ``uh`` (so a drifting dead zone acts between
    controller calls too); saturation and backlash of a held input change only at a call.
    Reference maps: :mod:`receptance.control.nonlinear.actuators`.
    """
    fl = s.fl
    for i in range(st["m"]):
        for w in range(W):
            if st.get("pdzs"):
                s(f"rt{i}_{w} = act_dzr[j - j0, {i}, b_{w}]")
                s(f"lt{i}_{w} = act_dzl[j - j0, {i}, b_{w}]")
            s(f"u_ = uh{i}_{w}")
            s(f"c_ = {fl.sel(f'u_ < -lt{i}_{w}', f'-lt{i}_{w}', 'u_')}")
            s(f"c_ = {fl.sel(f'c_ > rt{i}_{w}', f'rt{i}_{w}', 'c_')}")
            s("ay_ = u_ - c_")
            if st.get("psat"):
                s(f"ay_ = {fl.sel(f'ay_ > ash{i}_{w}', f'ash{i}_{w}', 'ay_')}")
                s(f"ay_ = {fl.sel(f'ay_ < asl{i}_{w}', f'asl{i}_{w}', 'ay_')}")
            if st.get("pbl"):
                hi, lo, y = f"ay_ + abl{i}_{w}", f"ay_ - abr{i}_{w}", f"aby{i}_{w}"
                s(f"ap_ = {fl.sel(f'{hi} < {y}', hi, y)}")
                s(f"ap_ = {fl.sel(f'{lo} > ap_', lo, 'ap_')}")
                s(f"{y} = ap_")
                s("ay_ = ap_")
            s(f"ubr{i}_{w} = ay_")


def _epilogue(s: Src, st: dict[str, Any], W: int) -> None:
    """The state back into the arrays; newly diverged scenarios marked."""
    fl = s.fl
    s("par = kn & 1")
    for w in range(W):
        for var, place in _carried(st, w):
            s(f"{place} = {var}")
        if fl.vector:
            s(f"new_ = dv_{w} & (~div[b_{w}])")
            s(f"div_step[b_{w}] = np.where(new_, ds_{w}, div_step[b_{w}])")
            s(f"div_at[b_{w}] = np.where(new_, ds_{w} * h + h, div_at[b_{w}])")
            s(f"div[b_{w}] = div[b_{w}] | new_")
        else:
            s(f"if dv_{w} and not div[b_{w}]:")
            with s.block():
                s(f"div[b_{w}] = True")
                s(f"div_step[b_{w}] = ds_{w}")
                s(f"div_at[b_{w}] = ds_{w} * h + h")


_HEAD = """# generated by receptance.simulation.loop (version {version}); do not edit
import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")
"""

_HEAD_NUMPY = """# generated by receptance.simulation.loop (version {version}, numpy); do not edit
import numpy as np
"""

_ARGS = "counts, h, limit, state, plant, sensors, ctl, rec, flags, hooks"
#: the step functions take the arrays one by one (measured: arrays read out of tuples
#: inside the step ran the 4-lane loop ~15 % slower)
_FLAT = ("j0, j1, total, c_steps, rec_steps, h, limit, xi, uhat, tline, PAd, PBu, PBp, PBd, D, "
         "right, left, noise, nidx, sidx, dout, din, S, P, I, exc_tab, rx, rxd, rv, ru, rub, "
         "rxf, rxdf, rr_, rl_, rom, div, div_at, div_step, hooks")
_UNPACK = """    j0, j1, total, c_steps, rec_steps = counts
    xi, uhat, tline = state
    PAd, PBu, PBp, PBd, D, right, left = plant
    noise, nidx, sidx, dout, din = sensors
    S, P, I, exc_tab = ctl
    rx, rxd, rv, ru, rub, rxf, rxdf, rr_, rl_, rom = rec
    div, div_at, div_step = flags
"""

#: the actuator's arrays (issue 14), only in a loop that has one (:func:`_actuated`)
_ACT = "act_hi, act_lo, act_br, act_bl, act_by, act_dzr, act_dzl"


#: a time-varying delay's per-step line offsets and piece matrices (issue 15), only in a
#: loop that has one (``st["tv"]``)
_DLY = "dq, dg"


def _flat(st: dict[str, Any]) -> str:
    flat = f"{_FLAT}, {_ACT}" if _actuated(st) else _FLAT
    return f"{flat}, {_DLY}" if st.get("tv") else flat


def _run_args(st: dict[str, Any]) -> str:
    args = f"{_ARGS}, act" if _actuated(st) else _ARGS
    return f"{args}, dly" if st.get("tv") else args


def _run_unpack(st: dict[str, Any]) -> str:
    unpack = f"{_UNPACK}    {_ACT} = act\n" if _actuated(st) else _UNPACK
    return f"{unpack}    {_DLY} = dly\n" if st.get("tv") else unpack


_DRIVER = """
@nb.njit(**_JIT)
def run(b_start, b_end, {args}):
{unpack}    b = b_start
{wide}    while b < b_end:
        step_1(b, {flat})
        b += 1
"""

_WIDE = """    while b + {W} <= b_end:
        step_w(b, {flat})
        b += {W}
"""

_DRIVER_NUMPY = """

def run(b_start, b_end, {args}):
{unpack}    if b_end > b_start:
        with np.errstate(all="ignore"):
            step(b_start, b_end, {flat})
"""


def terms(st: dict[str, Any]) -> int:
    """Matrix-entry statements of one scenario-step (the size of the generated code)."""
    n, m = st["n"], st["m"]
    N = 2 * n
    coo = sum(len(c) for c in st["coo"])
    return (coo + (N * N + N * m if st["pkind"] == K.P_CFSP else 0) + N * (N + m) + 4 * N * m
            + st.get("tv", 0) * N * m)


def module_source(st: dict[str, Any], width: int, flavor: Flavor = NUMBA) -> str:
    """The generated module for a loop structure.

    Parameters
    ----------
    st : dict
        The structure (:func:`structure` or :func:`opaque_structure`).
    width : int
        Scenarios side by side in the numba rendering (1 or :data:`WIDTH`).
    flavor : Flavor
        ``NUMBA``: ``run``, ``step_1`` and (``width > 1``) ``step_w``; ``NUMPY``: ``run``
        and ``step`` (one lane holds every scenario; ``width`` is ignored).

    Returns
    -------
    str
        Python source.
    """
    args, unpack, flat = _run_args(st), _run_unpack(st), _flat(st)
    if flavor.vector:
        return "".join([_HEAD_NUMPY.format(version=_VERSION), "\n\n",
                        _step_source(st, 1, "step", NUMPY), "\n",
                        _DRIVER_NUMPY.format(args=args, unpack=unpack, flat=flat)])
    parts = [_HEAD.format(version=_VERSION)]
    if width > 1:
        parts += ["@nb.njit(**_JIT)\n" + _step_source(st, width, "step_w", NUMBA), "\n\n\n"]
    parts += ["@nb.njit(**_JIT)\n" + _step_source(st, 1, "step_1", NUMBA), "\n\n"]
    wide = _WIDE.format(W=width, flat=flat) if width > 1 else ""
    parts.append(_DRIVER.format(wide=wide, args=args, unpack=unpack, flat=flat))
    return "".join(parts)


_sources: dict[tuple, str] = {}


def _source(st: dict[str, Any], width: int, flavor: Flavor) -> str:
    """The module source of a structure, written once per process."""
    key = (tuple(st.items()), width, flavor.name)
    src = _sources.get(key)
    if src is None:
        src = _sources[key] = module_source(st, width, flavor)
    return src


class Loop:
    """A rendered loop: ``loop(b_start, b_end, *args)`` advances those scenarios.

    Attributes
    ----------
    kind : str
        ``"compiled"`` (numba) or ``"interpreted"``.
    vector : bool
        Interpreted on numpy vectors over all scenarios (one call for a whole block).
    path : str
        Where the numba module was written (compiled) or ``"<interpreted>"``.
    lanes : int
        Scenarios written side by side (compiled: 1 or :data:`WIDTH`; interpreted: 1).
    """

    def __init__(self, run: Any, kind: str, vector: bool = False, path: str = "",
                 lanes: int = 1) -> None:
        self.run, self.kind, self.vector, self.lanes = run, kind, vector, lanes
        self.path = path or "<interpreted>"

    def prepare(self, *args: Any) -> None:
        """Compile (or load) the numba rendering for these argument types."""
        if self.kind == "compiled":
            with slp_vectorize():
                self.run(0, 0, *args)

    def __call__(self, *args: Any) -> None:
        self.run(*args)


def compiled_loop(st: dict[str, Any], *, batch: int, compile_new: bool = True) -> Loop | None:
    """The numba rendering of a loop structure (``None``: not available).

    Written to :func:`receptance.control.codegen.cache_dir` once per structure (the file
    named after a hash of its source) and compiled by numba on first use
    (:meth:`Loop.prepare`), its machine code cached beside it.

    Parameters
    ----------
    st : dict
        The structure (:func:`structure`); opaque controllers and the reference plant
        cannot be compiled.
    batch : int
        Scenarios: 8 or more run :data:`WIDTH` of them side by side.
    compile_new : bool
        Write and compile a structure not compiled before; ``False``: ``None`` for it.

    Returns
    -------
    Loop or None
        ``None`` when the step is too large to write out (:data:`MAX_TERMS`), no folder
        is writable, or (``compile_new=False``) the structure is new.
    """
    src = _compilable(st, batch)
    if src is None or (not compile_new and not compiled_before(src, "receptance_loop")):
        return None
    mod = numba_module(src, "receptance_loop")
    if mod is None:
        return None
    return Loop(mod.run, "compiled", path=str(mod.__file__), lanes=_lanes(batch))


def loop_file(st: dict[str, Any], *, batch: int) -> Path | None:
    """Write the numba rendering of a structure without importing or compiling it (for a
    compile in another process, :mod:`receptance.simulation.background`).

    Returns
    -------
    Path or None
        The module's file; ``None`` where :func:`compiled_loop` would give ``None``.
    """
    src = _compilable(st, batch)
    return None if src is None else write_module(src, "receptance_loop")


def loaded_loop(path: str | Path) -> Loop:
    """The compiled :class:`Loop` of a module file written by :func:`loop_file`."""
    mod = load_module(Path(path))
    return Loop(mod.run, "compiled", path=str(mod.__file__))


def _lanes(batch: int) -> int:
    return WIDTH if batch >= 8 else 1


def _compilable(st: dict[str, Any], batch: int) -> str | None:
    """The numba source of a structure; ``None`` where it cannot be compiled (an opaque
    controller, the reference plant, a step over :data:`MAX_TERMS`)."""
    if st["pkind"] == P_OPAQUE or st["reference"] or terms(st) > MAX_TERMS:
        return None
    return _source(st, _lanes(batch), NUMBA)


def interpreted_loop(st: dict[str, Any], *, batch: int) -> Loop:
    """The loop run by Python: per scenario for small batches, on numpy vectors otherwise.

    Both run the statements of the compiled rendering in the same order (so the same
    numbers); an opaque controller or the reference plant always runs on vectors.
    """
    vector = batch >= VECTOR_FROM or st["pkind"] == P_OPAQUE or st["reference"]
    src = _source(st, 1, NUMPY if vector else NUMBA)
    return Loop(interpreted(src)["run"], "interpreted", vector=vector)
