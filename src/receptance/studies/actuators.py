"""Beyond the dead zone (issue 14): limit cycles of saturation, backlash and their series.

For a case run without compensation, each actuator chain (dead zone -> saturation ->
backlash, :class:`~receptance.control.nonlinear.chains.ActuatorChain`) is put in the true
plant, the loop is simulated, and the limit cycle of ``v`` (amplitude of its first harmonic,
frequency) is measured and set beside the harmonic-balance prediction of the loop the
controller closes (:func:`case_loop`).

- :func:`case_loop` -- the loop seen by input ``input_index``'s actuator;
- :func:`actuated_plant` -- the case's true plant with saturation / backlash / a drifting
  dead zone (the ``[plant.saturation]``, ``[plant.backlash]`` and
  ``[plant.dead_zone_schedule]`` tables, or values given here);
- :func:`measure_cycle` -- amplitude, mean and frequency of a recorded oscillation;
- :func:`analyze_actuator` -- the harmonic balance of the case's own chain;
- :func:`limit_cycle_study` -- predicted against simulated, one row per chain.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from receptance.control.nonlinear import delay_free_loop, predictor_loop, sampled_loop
from receptance.control.nonlinear.cfsp_loop import continuous_predictor_loop
from receptance.control.nonlinear.chains import (
    ActuatorChain,
    ChainLimitCycles,
    predict_chain_limit_cycles,
)
from receptance.control.nonlinear.loops import Loop, _delay_steps
from receptance.errors import CaseFileError
from receptance.simulation.result import Result
from receptance.simulation.simulate import TruePlant, simulate
from receptance.studies.build import build_controller, build_plant, build_predictor
from receptance.studies.cases import Case
from receptance.studies.design import design_filter, design_gains

__all__ = ["actuated_plant", "analyze_actuator", "case_chain", "case_loop", "limit_cycle_study",
           "measure_cycle"]


def case_loop(case: Case, loop: str = "auto", input_index: int = 0) -> Loop:
    """The linear loop seen by the actuator of ``case`` (uncompensated).

    Parameters
    ----------
    case : Case
    loop : {"auto", "delay-free", "delayed", "sampled", "predictor", "continuous-predictor"}
        ``"auto"``: ``"predictor"`` for a discrete FSP (ERRATA E16: its model is driven by
        ``v``), ``"continuous-predictor"`` for a continuous one
        (:func:`~receptance.control.nonlinear.cfsp_loop.continuous_predictor_loop`), else
        ``"delayed"`` for a delay without a predictor, else ``"delay-free"``.
    input_index : int

    Returns
    -------
    Loop
    """
    d = design_gains(case)
    if loop == "auto":
        loop = {"discrete": "predictor", "continuous": "continuous-predictor"}.get(
            case.predictor.kind, "delayed" if case.delay > 0 else "delay-free")
    if loop == "continuous-predictor":
        if case.predictor.kind != "continuous" or case.m != 1:
            raise CaseFileError("the continuous-predictor loop needs predictor.kind = "
                                "'continuous' and one input")
        filt = design_filter(case)
        return continuous_predictor_loop(case.system, d.F, d.G, case.delay, filt.num, filt.den,
                                         delta=float(case.predictor.delta or 0.0))
    if loop == "delay-free":
        return delay_free_loop(case.system, d.F, d.G, input_index=input_index)
    if loop == "delayed":
        return delay_free_loop(case.system, d.F, d.G, delay=case.delay, input_index=input_index)
    if loop == "sampled":
        Ts = case.design.Ts or case.compensation.Ts or case.predictor.Ts
        if Ts is None:
            raise CaseFileError("the sampled loop needs design.Ts or compensation.Ts")
        return sampled_loop(case.system, d.F, d.G, float(Ts), input_index=input_index)
    if loop == "predictor":
        if case.predictor.kind != "discrete":
            raise CaseFileError("the predictor loop needs predictor.kind = 'discrete'")
        Ts = float(case.predictor.Ts)
        return predictor_loop(case.system, d.F, d.G, Ts, _delay_steps(case.delay, Ts),
                              filter=build_predictor(case).filt, input_index=input_index)
    raise CaseFileError("loop must be auto, delay-free, delayed, sampled, predictor or "
                        "continuous-predictor, "
                        f"got {loop!r}")


def case_chain(case: Case, saturation: Any = None, backlash: Any = None,
               input_index: int = 0) -> ActuatorChain:
    """The chain of input ``input_index``: the case's dead zone, then the given blocks.

    Parameters
    ----------
    case : Case
    saturation : (upper, lower), optional
        Per input or scalars; default the case's ``[plant.saturation]``.
    backlash : (right, left), optional
        Per input or scalars; default the case's ``[plant.backlash]``.
    input_index : int, optional

    Returns
    -------
    ActuatorChain
    """
    dz = case.plant.dead_zone
    sat = saturation if saturation is not None else _table(case, "saturation")
    bl = backlash if backlash is not None else _table(case, "backlash")
    i = input_index

    def pick(pair: Any) -> tuple[float, float] | None:
        if pair is None:
            return None
        a, b = (np.atleast_1d(np.asarray(x, dtype=float)) for x in pair[:2])
        return float(a[min(i, a.size - 1)]), float(b[min(i, b.size - 1)])

    return ActuatorChain(dead_zone=None if dz is None else pick((dz.right, dz.left)),
                         saturation=pick(sat), backlash=pick(bl))


def analyze_actuator(case: Case, loop: str = "auto", input_index: int = 0) -> ChainLimitCycles:
    """Harmonic balance of the case's true actuator chain (``receptance analyze``'s issue-14 twin).

    Parameters
    ----------
    case : Case
        Its ``[plant.dead_zone]``, ``[plant.saturation]``, ``[plant.backlash]`` make the chain.
    loop : str
        See :func:`case_loop`.
    input_index : int

    Returns
    -------
    ChainLimitCycles
        ``.to_dict()`` is JSON-ready.

    Raises
    ------
    CaseFileError
        The case has no actuator nonlinearity, or ``input_index`` names no input.
    """
    if not 0 <= input_index < case.m:
        raise CaseFileError(f"input {input_index} does not exist: the case has {case.m} "
                            f"input(s), give 0 to {case.m - 1}")
    chain = case_chain(case, input_index=input_index)
    if chain.dead_zone is None and chain.saturation is None and chain.backlash is None:
        raise CaseFileError("the case has no [plant.dead_zone], [plant.saturation] or "
                            "[plant.backlash]: no actuator nonlinearity to analyse")
    return predict_chain_limit_cycles(case_loop(case, loop, input_index), chain)


def _table(case: Case, name: str) -> Any:
    spec = getattr(case.plant, name, None)
    if spec is None:
        return None
    if name == "saturation":
        return spec.upper, spec.lower
    return spec.right, spec.right if spec.left is None else spec.left


def actuated_plant(case: Case, saturation: Any = None, backlash: Any = None,
                   schedule: Any = None, overrides: dict[str, Any] | None = None) -> TruePlant:
    """The case's true plant with the actuator blocks of issue 14.

    Parameters
    ----------
    case : Case
    saturation, backlash, schedule : optional
        As :class:`~receptance.simulation.simulate.TruePlant` takes them; ``None``: the case's
        ``[plant.saturation]``, ``[plant.backlash]``, ``[plant.dead_zone_schedule]``.
    overrides : dict, optional
        Per-scenario values, as :func:`~receptance.studies.build.build_plant`.
    """
    base = build_plant(case, overrides)  # the case's own blocks: build_plant's
    if saturation is None and backlash is None and schedule is None:
        return base
    kw = {"saturation": base.saturation if saturation is None else saturation,
          "backlash": base.backlash if backlash is None else backlash,
          "deadzone_schedule": base.schedule if schedule is None else schedule}
    right, left = (base.right, base.left) if base.has_dead_zone else (None, None)
    if kw["deadzone_schedule"] is not None:
        right = left = None
    return TruePlant(base.system, base.delay, right, left, **base.alpha, **kw,
                     delay_variation=base.delay_variation)


def measure_cycle(t: np.ndarray, v: np.ndarray, t_from: float) -> dict[str, float]:
    """Amplitude (half peak to peak), mean and frequency (mean crossings) of ``v`` after ``t_from``.

    Parameters
    ----------
    t, v : ndarray
        Times [s] and the signal.
    t_from : float
        Start of the window measured [s].

    Returns
    -------
    dict
        ``amplitude``, ``first_harmonic`` (amplitude of the first harmonic at the measured
        frequency, whole periods), ``bias``, ``omega`` [rad/s] (NaN without two upward
        crossings).
    """
    sel = (t >= t_from) & np.isfinite(v)
    t, v = t[sel], v[sel]
    if t.size < 4:
        return {"amplitude": float("nan"), "bias": float("nan"), "omega": float("nan"),
                "first_harmonic": float("nan")}
    mean = float(np.mean(v))
    up = np.flatnonzero((v[:-1] < mean) & (v[1:] >= mean))
    out = {"amplitude": 0.5 * float(np.ptp(v)), "bias": mean, "omega": float("nan"),
           "first_harmonic": float("nan")}
    if up.size < 3:
        return out
    # crossing times by linear interpolation
    tc = t[up] + (mean - v[up]) / (v[up + 1] - v[up]) * (t[up + 1] - t[up])
    period = float(np.mean(np.diff(tc)))
    w = 2 * np.pi / period
    a, b = up[0], up[-1]
    tt, vv = t[a:b], v[a:b] - mean
    c = np.trapezoid(vv * np.exp(-1j * w * tt), tt) * 2 / (tt[-1] - tt[0])
    out.update(omega=w, first_harmonic=float(abs(c)))
    return out


def limit_cycle_study(
    case: Case,
    chains: dict[str, dict[str, Any]],
    *,
    loop: str = "auto",
    t_final: float = 300.0,
    settle: float = 200.0,
    engine: str = "auto",
) -> list[dict[str, Any]]:
    """Predicted against simulated limit cycles of ``v``, uncompensated, one row per chain.

    Parameters
    ----------
    case : Case
        Its compensation is switched off (``u_hat = v``); its dead zone stays in every chain.
    chains : dict
        Label -> ``{"saturation": (upper, lower), "backlash": (right, left)}`` (either may be
        left out: the case's table, or none). All run in one batch (one compiled loop).
    loop : str
        See :func:`case_loop`.
    t_final, settle : float
        Simulated time and the time from which the cycle is measured [s].
    engine : str
        Engine of :func:`~receptance.simulation.simulate.simulate`.

    Returns
    -------
    list of dict
        ``label``, ``diverged``, ``predicted`` (every harmonic-balance solution), ``best``
        (the stable prediction nearest the simulated frequency, or None), ``simulated``
        (:func:`measure_cycle`), ``amplitude_error`` and ``omega_error`` (relative).
    """
    off = dataclasses.replace(case, compensation=dataclasses.replace(case.compensation,
                                                                     kind="none"))
    lp = case_loop(off, loop)
    s = off.simulation
    m, i = off.m, lp.input_index
    labels = list(chains)
    # one batch, one compiled loop: a chain without a block gets its no-op (infinite limits,
    # zero play), which leaves the loop's numbers unchanged (test_actuators_engines.py)
    up, low = np.full((len(labels), m), np.inf), np.full((len(labels), m), -np.inf)
    br, bl_ = np.zeros((len(labels), m)), np.zeros((len(labels), m))
    chain_of = {}
    for b, label in enumerate(labels):
        sat = chains[label].get("saturation", _table(off, "saturation"))
        bl = chains[label].get("backlash", _table(off, "backlash"))
        chain_of[label] = case_chain(off, sat, bl, i)
        if sat is not None:
            up[b], low[b] = sat[0], sat[1]
        if bl is not None:
            br[b], bl_[b] = bl[0], bl[1]
    plant = actuated_plant(off, (up, low), (br, bl_))
    r: Result = simulate(plant, build_controller(off), t_final=t_final, h=s.step, x0=s.x0,
                         xdot0=s.xdot0, batch=len(labels),
                         engine=engine)  # type: ignore[arg-type]
    rows = []
    for b, label in enumerate(labels):
        chain = chain_of[label]
        pred = predict_chain_limit_cycles(lp, chain)
        v = r.v[:, b, i]
        meas = measure_cycle(r.t, v, settle)
        stable = pred.stable
        best = None
        if stable and np.isfinite(meas["omega"]):
            best = min(stable, key=lambda c: abs(c.omega - meas["omega"]))
        row: dict[str, Any] = {"label": label, "chain": chain, "predicted": pred.limit_cycles,
                               "best": best, "simulated": meas, "t": r.t, "v": v,
                               "loop": lp.name, "loop_object": lp,
                               "diverged": bool(r.diverged[b]),
                               "amplitude_error": float("nan"), "omega_error": float("nan")}
        if best is not None:
            row["amplitude_error"] = abs(best.amplitude - meas["first_harmonic"]) / best.amplitude
            row["omega_error"] = abs(best.omega - meas["omega"]) / best.omega
        rows.append(row)
    return rows
