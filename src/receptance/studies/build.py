"""From a case to a closed-loop run: true plant, controller, simulation settings.

Floor 4. :func:`build_plant` and :func:`build_controller` turn a
:class:`~receptance.studies.cases.Case` into the objects of floors 2-3; :func:`simulate_case`
runs it (optionally many scenarios at once) and returns a
:class:`~receptance.simulation.result.Result`, whose ``metrics()`` is what
``receptance simulate CASE --json`` prints.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from receptance.control import predictor as pr
from receptance.control.adaptive import (
    FixedBreakPoints,
    Reference15Estimator,
    SquareWave,
    UIOEstimator,
)
from receptance.control.controller import Controller
from receptance.errors import CaseFileError, SimulationError
from receptance.simulation.result import Result
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate, steps_of
from receptance.studies.cases import Case
from receptance.studies.design import design_filter, design_gains, realised_delay

__all__ = [
    "export_case",
    "BATCH_KEYS",
    "build_controller",
    "build_plant",
    "build_predictor",
    "controller_period",
    "simulate_case",
]

#: Keys :func:`simulate_case` accepts in ``batch_overrides`` (one value per scenario).
BATCH_KEYS = (
    "plant.dead_zone.right",
    "plant.dead_zone.left",
    "compensation.initial_right",
    "compensation.initial_left",
    "simulation.model_error.alpha_M",
    "simulation.model_error.alpha_C",
    "simulation.model_error.alpha_K",
    "simulation.model_error.alpha_tau",
    "simulation.noise.seed",
    "simulation.x0",
    "simulation.xdot0",
    "plant.delay_variation.amplitude",
    "plant.delay_variation.frequency",
    "plant.delay_variation.seed",
    "simulation.input_disturbance.frequency",
    "simulation.input_disturbance.amplitude",
    "plant.saturation.upper",
    "plant.saturation.lower",
    "plant.backlash.right",
    "plant.backlash.left",
    "plant.backlash.initial",
)


def controller_period(case: Case) -> float:
    """Feedback sample period ``Ts``: compensation, predictor or design ``Ts``, else ``h``."""
    for Ts in (case.compensation.Ts, case.predictor.Ts, case.design.Ts):
        if Ts is not None:
            return float(Ts)
    return float(case.simulation.step)


def build_predictor(case: Case, *, h: float | None = None) -> Any:
    """The runtime predictor a case asks for (``None`` for kind ``"none"`` or no delay).

    Parameters
    ----------
    case : Case
    h : float, optional
        Base step for the continuous FSP (default ``simulation.step``).
    """
    p = case.predictor
    kind = p.kind
    system = case.controller_model
    if kind == "none" or case.delay == 0:
        return None
    h = float(case.simulation.step) if h is None else float(h)
    filt = design_filter(case, h=h)
    if kind == "continuous":
        # phi is discretised with a first-order hold: with the default zero-order hold the
        # cancellation 1 - phi e^{-s tau} = 0 at the undamped resonance is only O(h) exact,
        # which leaves a persistent oscillation of amplitude ~h (0.01 in Test case I at
        # h = 0.01 s; 5e-5 with the first-order hold).
        return pr.ContinuousFSP(system, realised_delay(case, h), filt, p.delta, h, hold="foh")
    if kind == "discrete":
        return pr.DiscreteFSP(system, realised_delay(case, float(p.Ts)), filt, float(p.Ts))
    raise CaseFileError(f"unknown predictor kind {kind!r}")  # pragma: no cover


def build_estimator(case: Case, Ts: float, *, initial: dict[str, Any] | None = None) -> Any:
    """The break-point estimator of ``[compensation]`` (``None`` for kind ``"none"``)."""
    c = case.compensation
    kind = c.kind
    m = case.m
    initial = initial or {}
    r0 = initial.get("right", c.initial_right)
    l0 = initial.get("left", c.initial_left)
    if kind == "none":
        return None
    if kind == "inverse":
        dz = case.plant.dead_zone
        if r0 is None and dz is not None:
            r0, l0 = dz.right, dz.left
        return FixedBreakPoints(r0, l0)
    r0 = np.zeros(m) if r0 is None else r0
    l0 = np.zeros(m) if l0 is None else l0
    if kind == "uio":
        return UIOEstimator.from_system(
            case.controller_model, realised_delay(case, Ts), Ts, c.gain_right, c.gain_left,
            r0, l0, forgetting=c.forgetting
        )
    if kind == "reference15":
        return Reference15Estimator(Ts, c.gain_right, c.gain_left, r0, l0)
    raise CaseFileError(f"unknown compensation kind {kind!r}")  # pragma: no cover


def build_controller(
    case: Case,
    design: Any = None,
    *,
    h: float | None = None,
    initial: dict[str, Any] | None = None,
    compiled: bool | None = None,
) -> Controller:
    """The controller of ``case``: predictor, gains, excitation, inverse and estimator.

    Parameters
    ----------
    case : Case
    design : Design, optional
        Gains ``F``, ``G`` (default: :func:`receptance.studies.design.design_gains`).
    h : float, optional
        Base step (default ``simulation.step``).
    initial : dict, optional
        ``{"right": ..., "left": ...}`` initial estimates overriding the case (may be
        ``(batch, m)`` arrays, one row per scenario).
    compiled : bool, optional
        Compiled (numba) controller step; default (None): compiled (see
        :class:`~receptance.control.controller.Controller`).
    """
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    if design is None:
        design = design_gains(case)
    Ts = controller_period(case)
    predictor = build_predictor(case, h=h)
    estimator = build_estimator(case, Ts, initial=initial)
    c = case.compensation
    inverse = "none" if estimator is None else "smooth"
    e = c.excitation
    excitation = None if e is None else SquareWave(e.amplitude, e.frequency, e.duration)
    return Controller(
        design.F,
        design.G,
        Ts,
        predictor=predictor,
        estimator=estimator,
        inverse=inverse,
        beta=c.beta,
        excitation=excitation,
        compiled=compiled,
        saturation=None if c.saturation is None else c.saturation.block(),
        backlash=None if c.backlash is None else c.backlash.block(),
    )


def build_plant(case: Case, overrides: dict[str, Any] | None = None) -> TruePlant:
    """The true plant: nominal model, model error, delay, true dead zone and actuator blocks.

    Parameters
    ----------
    case : Case
    overrides : dict, optional
        Per-scenario values for ``plant.dead_zone.right``/``left`` ((batch, m)),
        ``simulation.model_error.alpha_*`` ((batch,)) and the actuator keys
        ``plant.saturation.upper``/``lower``, ``plant.backlash.right``/``left``/``initial``
        ((batch, m), or (batch,) / (batch, 1) for one value on every input).

    Notes
    -----
    ``[plant.saturation]``, ``[plant.backlash]`` and ``[plant.dead_zone_schedule]`` (issue 14)
    reach the plant here; a schedule replaces the constant break points (it starts from them:
    one schedule per scenario where the dead zone's break points are overridden).
    """
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    o = overrides or {}
    me = case.simulation.model_error
    dz = case.plant.dead_zone
    right = o.get("plant.dead_zone.right", None if dz is None else dz.right)
    left = o.get("plant.dead_zone.left", None if dz is None else dz.left)
    alphas = {
        "alpha_M": o.get("simulation.model_error.alpha_M", me.alpha_M),
        "alpha_C": o.get("simulation.model_error.alpha_C", me.alpha_C),
        "alpha_K": o.get("simulation.model_error.alpha_K", me.alpha_K),
        "alpha_tau": o.get("simulation.model_error.alpha_tau", me.alpha_tau),
    }
    actuators = _actuators(case, o, right, left)
    if "deadzone_schedule" in actuators:
        right = left = None
    return TruePlant(case.system, case.delay, right, left, **alphas, **actuators,
                     delay_variation=_delay_variation(case, o))


def _actuators(case: Case, o: dict[str, Any], right: Any, left: Any) -> dict[str, Any]:
    """``TruePlant``'s ``saturation``, ``backlash``, ``deadzone_schedule`` with the overrides."""
    kw = case.plant.actuator_kwargs()
    m = case.m

    def per(key: str, value: Any) -> Any:
        if key not in o:
            return value
        a = np.asarray(o[key], dtype=float)
        if a.ndim == 1:  # one value per scenario, on every input
            a = a[:, None]
        return np.broadcast_to(a, (a.shape[0], m)) if a.ndim == 2 and a.shape[1] == 1 else a

    sat = kw.get("saturation")
    if sat is not None:
        kw["saturation"] = (per("plant.saturation.upper", sat[0]),
                            per("plant.saturation.lower", sat[1]))
    bl = kw.get("backlash")
    if bl is not None:
        br = per("plant.backlash.right", bl[0])
        # a backlash without its own left width takes the right one, per scenario too
        bl_ = per("plant.backlash.left", br if case.plant.backlash.left is None else bl[1])
        kw["backlash"] = (br, bl_, per("plant.backlash.initial", bl[2]))
    spec = case.plant.dead_zone_schedule
    if "deadzone_schedule" in kw and ("plant.dead_zone.right" in o or "plant.dead_zone.left" in o):
        r, lf = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (right, left))
        shape = (max(r.shape[0], lf.shape[0]), m)
        r, lf = np.broadcast_to(r, shape), np.broadcast_to(lf, shape)
        kw["deadzone_schedule"] = [spec.schedule(r[b], lf[b]) for b in range(r.shape[0])]
    return kw


def _delay_variation(case: Case, o: dict[str, Any]) -> Any:
    """``plant.delay_variation`` with its per-scenario overrides (``None`` without it)."""
    dv = case.plant.delay_variation
    if dv is None:
        return None
    per = {k: o[f"plant.delay_variation.{k}"] for k in ("amplitude", "frequency", "seed")
           if f"plant.delay_variation.{k}" in o}
    if "seed" in per:
        per["seed"] = np.asarray(per["seed"]).astype(np.int64)
    return dataclasses.replace(dv.variation(), **per)


def _input_disturbance(case: Case, o: dict[str, Any], batch: int) -> Any:
    """``t -> B w(t)`` of ``simulation.input_disturbance`` (``None`` without it)."""
    dist = case.simulation.input_disturbance
    if dist is None:
        return None
    w = dist.disturbance()
    per = {k: o[f"simulation.input_disturbance.{k}"] for k in ("frequency", "amplitude")
           if f"simulation.input_disturbance.{k}" in o}
    if per:
        w = dataclasses.replace(w, **per)
    return w.force(case.system.B, batch)


def _overrides(case: Case, batch_overrides: dict[str, Any] | None) -> tuple[dict, int]:
    out: dict[str, Any] = {}
    sizes = set()
    for key, value in (batch_overrides or {}).items():
        if key not in BATCH_KEYS:
            raise SimulationError(
                f"batch override {key!r} is not supported; use one of {', '.join(BATCH_KEYS)}"
            )
        a = np.asarray(value, dtype=float)
        vector_key = (key.endswith(("right", "left", "x0", "xdot0", "upper", "lower", ".initial"))
                      or key == "simulation.input_disturbance.amplitude")
        if vector_key and a.ndim == 1:
            a = a[:, None]
        if a.ndim == 0:
            a = a[None]
        out[key] = a
        sizes.add(a.shape[0])
    if len(sizes) > 1:
        raise SimulationError(f"batch overrides give different scenario counts: {sorted(sizes)}")
    return out, (sizes.pop() if sizes else 1)


def simulate_case(
    case: Case,
    *,
    batch_overrides: dict[str, Any] | None = None,
    progress: bool = False,
    design: Any = None,
    t_final: float | None = None,
    record_every: float | None = None,
    method: str = "exact",
    engine: str = "auto",
) -> Result:
    """Simulate ``case``; every value in ``batch_overrides`` gives one scenario per row.

    Parameters
    ----------
    case : Case
    batch_overrides : dict, optional
        Key (see :data:`BATCH_KEYS`) -> values, one per scenario (e.g.
        ``{"compensation.initial_right": [[0.0], [1.4], [2.0]]}``).
    progress : bool
        Show a progress bar.
    design : Design, optional
        Gains to use instead of designing them.
    t_final, record_every : float, optional
        Override ``simulation.t_final`` and the recording period.
    method : {"exact", "reference"}
    engine : {"auto", "numpy", "compiled", "specialised"}
        See :func:`receptance.simulation.simulate.simulate`.

    Returns
    -------
    Result
        ``result.metrics()`` is JSON-ready.
    """
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    o, batch = _overrides(case, batch_overrides)
    s = case.simulation
    h = float(s.step)
    initial = {}
    if "compensation.initial_right" in o:
        initial["right"] = o["compensation.initial_right"]
    if "compensation.initial_left" in o:
        initial["left"] = o["compensation.initial_left"]
    controller = build_controller(case, design, h=h, initial=initial)
    plant = build_plant(case, o)
    steps_of(controller.Ts, h, "the controller sample time Ts")
    n = case.n
    x0 = o.get("simulation.x0", s.x0 if s.x0 is not None else np.zeros(n))
    xdot0 = o.get("simulation.xdot0", s.xdot0 if s.xdot0 is not None else np.zeros(n))
    noise = None
    nz = s.noise
    if nz is not None:
        seed = o.get("simulation.noise.seed", nz.seed)
        noise = NoiseSpec(nz.power, nz.sample_time, np.asarray(seed).astype(np.int64))
    horizon = float(s.t_final if t_final is None else t_final)
    if not np.isfinite(horizon) or horizon < h * (1 - 1e-9):
        raise SimulationError(
            f"t_final = {horizon:.12g} s is shorter than one base step h = {h:.12g} s; "
            "nothing would be simulated"
        )
    return simulate(
        plant,
        controller,
        t_final=horizon,
        h=h,
        x0=x0,
        xdot0=xdot0,
        batch=batch,
        noise=noise,
        input_disturbance=_input_disturbance(case, o, batch),
        record_every=record_every,
        method=method,  # type: ignore[arg-type]
        progress=progress,
        info={"case": case.name, "estimator": case.compensation.kind != "none"},
        engine=engine,  # type: ignore[arg-type]
    )


def export_case(case: Case, out_dir: Any, fmt: str = "c", *, name: str = "ctrl",
                precision: str = "double") -> list[Any]:
    """Export the controller a case builds (C, JSON or MAT) with where it came from.

    Parameters
    ----------
    case : Case
        Its controller must be sampled: ``compensation.Ts``, ``predictor.Ts`` or
        ``design.Ts`` gives the period.
    out_dir : path-like
    fmt : {"c", "json", "mat"}
    name : str
        File stem (a C identifier).
    precision : {"double", "float"}
        C only.

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    CaseFileError
        The case's controller is not sampled.
    """
    if all(Ts is None for Ts in (case.compensation.Ts, case.predictor.Ts, case.design.Ts)):
        raise CaseFileError(
            "this case's controller is not sampled (no compensation.Ts, predictor.Ts or "
            "design.Ts): give the controller's sample period to export it")
    ctl = build_controller(case)
    meta = {"case": case.name, "source": str(case.source), "description": case.description,
            "dof_units": ", ".join(case.dof_units), "input_units": ", ".join(case.input_units),
            "h": float(case.simulation.step), "delay": float(case.delay),
            "predictor": case.predictor.kind, "compensation": case.compensation.kind,
            "design": case.design.method, "design_delay_aware": bool(case.design.delay_aware)}
    return ctl.export(out_dir, fmt, name=name, precision=precision, meta=meta)
