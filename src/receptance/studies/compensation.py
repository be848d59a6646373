"""Beyond the dead zone (issue 14): the compensated loops, handled against not.

Each study runs a case's loop (Test case I by default) with an actuator chain in the true
plant (dead zone -> saturation -> backlash, or a drifting dead zone) and the controller's
compensation blocks of ``control/adaptive.py`` (saturation handling, backlash inverse, the
forgetting-factor tracking law) on and off, through :func:`~receptance.simulation.simulate`,
(the tracking map: one batch per law, the drift frequencies side by side).

- :func:`saturation_study` -- unhandled, limits fixed at the truth, limits adapted from above;
- :func:`backlash_study` -- no inverse, the exact inverse, widths adapted from zero;
- :func:`saturation_sweep` -- the same over the actuator's limit (one batch per controller:
  the plant's limit differs per scenario);
- :func:`tracking_map` -- RMS error and lag of the break-point estimates against the drift
  frequency of a sinusoidal dead zone, for the dissertation's law and forgetting factors.

The numbers are those of docs/nonlinearities.md ("Compensation and adaptation").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.control.adaptive import BacklashInverse, SaturationHandling
from receptance.control.controller import Controller
from receptance.control.nonlinear.actuators import DeadZoneSchedule
from receptance.errors import CaseFileError
from receptance.simulation.result import Result
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import build_controller
from receptance.studies.cases import Case, load_case

__all__ = [
    "CompensationRun",
    "CompensationStudy",
    "SaturationSweep",
    "TrackingMap",
    "backlash_study",
    "saturation_study",
    "saturation_sweep",
    "tracking_map",
]

#: The break points held at the truth (a dead zone known from a test): no adaptation.
_KNOWN = ("compensation.gain_right=[1e-12]", "compensation.gain_left=[1e-12]")
_NONE = 1e308  # a limit that never clips (the no-op of the saturation handling)


@dataclass(frozen=True)
class CompensationRun:
    """One scenario of a compensation study (input 0).

    Attributes
    ----------
    label : str
    t : ndarray, shape (T,)
        Recorded times [s].
    x1, v, u_bar : ndarray, shape (T,)
        First displacement, virtual control and the command the plant received.
    right, left : ndarray, shape (T,)
        Break-point estimates.
    final : dict
        Final adapted values: ``right``, ``left`` and, where the block is present,
        ``upper``, ``lower`` (saturation handling) and ``width_right``, ``width_left``.
    tail : float
        ``max |x1|`` after the study's ``settle`` time (the limit cycle's size; ~0: settled).
    diverged : bool
    """

    label: str
    t: np.ndarray
    x1: np.ndarray
    v: np.ndarray
    u_bar: np.ndarray
    right: np.ndarray
    left: np.ndarray
    final: dict[str, float]
    tail: float
    diverged: bool


@dataclass(frozen=True)
class CompensationStudy:
    """Handled against unhandled runs of one actuator block.

    Attributes
    ----------
    kind : {"saturation", "backlash"}
    case : str
    truth : dict
        The true plant's values (``right``, ``left`` break points and ``upper``, ``lower``
        or ``width_right``, ``width_left``).
    settle : float
        Time from which ``tail`` is measured [s].
    runs : list of CompensationRun
    """

    kind: str
    case: str
    truth: dict[str, float]
    settle: float
    runs: list[CompensationRun] = field(default_factory=list)

    def run(self, label: str) -> CompensationRun:
        """The run called ``label``.

        Parameters
        ----------
        label : str

        Returns
        -------
        CompensationRun
        """
        for r in self.runs:
            if r.label == label:
                return r
        raise KeyError(f"no run {label!r}; the runs are {[r.label for r in self.runs]}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready metrics (no time series).

        Returns
        -------
        dict
        """
        return {"kind": self.kind, "case": self.case, "truth": dict(self.truth),
                "settle": self.settle,
                "runs": [{"label": r.label, "final": dict(r.final), "tail": r.tail,
                          "diverged": r.diverged} for r in self.runs]}


def _case(case: Case | str, changes: list[str]) -> Case:
    if isinstance(case, str):
        return load_case(case, changes)
    if changes:
        raise CaseFileError("give the case by name to apply compensation changes to it")
    return case


def _controller(case: Case, *, saturation: Any = None, backlash: Any = None) -> Controller:
    """The case's controller with the given compensation blocks in place of its own."""
    ref = build_controller(case)
    return Controller(ref.F, ref.G, ref.Ts, predictor=ref.predictor, estimator=ref.estimator,
                      inverse=ref.inverse, beta=ref.beta, excitation=ref.excitation,
                      saturation=saturation, backlash=backlash)


def _runs(r: Result, ctl: Controller, labels: list[str], settle: float) -> list[CompensationRun]:
    st = ctl.state()
    T = r.t.size
    x = r.x.reshape(T, r.batch, -1)
    out = []
    for b, label in enumerate(labels):
        final = {"right": float(st["estimator.right"][b, 0]),
                 "left": float(st["estimator.left"][b, 0])}
        if ctl.saturation is not None:
            final.update(upper=float(st["saturation.upper"][b, 0]),
                         lower=float(st["saturation.lower"][b, 0]))
        if ctl.backlash is not None:
            final.update(width_right=float(st["backlash.right"][b, 0]),
                         width_left=float(st["backlash.left"][b, 0]))
        x1 = x[:, b, 0]
        late = x1[r.t > settle]
        out.append(CompensationRun(
            label=label, t=r.t, x1=x1, v=r.v[:, b, 0], u_bar=r.u_bar[:, b, 0],
            right=r.right[:, b, 0], left=r.left[:, b, 0], final=final,
            tail=float(np.max(np.abs(late))) if late.size else float("nan"),
            diverged=bool(r.diverged[b])))
    return out


def _simulate(case: Case, plant: TruePlant, ctl: Controller, batch: int, t_final: float,
              engine: str, record_every: float) -> Result:
    s = case.simulation
    return simulate(plant, ctl, t_final=t_final, h=s.step, x0=s.x0, xdot0=s.xdot0, batch=batch,
                    record_every=record_every, engine=engine)  # type: ignore[arg-type]


def saturation_study(
    case: Case | str = "case1",
    *,
    limits: tuple[float, float] = (0.15, -0.15),
    dead_zone: tuple[float, float] = (0.9, 0.75),
    start: tuple[float, float] = (1.0, -1.0),
    gain: float = 1.0,
    t_final: float = 300.0,
    settle: float = 240.0,
    engine: str = "auto",
    record_every: float = 0.1,
) -> CompensationStudy:
    """A saturating actuator after the dead zone: the UIO alone against saturation handling.

    Runs ``"unhandled"`` (no clipping in the controller: the UIO reads the clipping as dead
    zone), ``"fixed"`` (limits fixed at the truth) and ``"adapted"`` (limits adapted from
    ``start`` with ``gain``); the first two share one batch (the limits per scenario;
    the gain is per input, not per scenario, so the adapted run is a second simulation).

    Parameters
    ----------
    case : Case or str
        The loop (its dead-zone estimator and gains); default Test case I.
    limits : (upper, lower)
        The true actuator's signed limits.
    dead_zone : (right, left)
        The true dead zone's break points.
    start : (upper, lower)
        Initial limits of the adapted run (at or above the rating).
    gain : float
        Adaptation gain of the limits [1/s] (``gain Ts <= 1``).
    t_final, settle : float
        Simulated time and the start of the window of ``tail`` [s].
    engine : str
        Engine of :func:`~receptance.simulation.simulate`.
    record_every : float
        Recording interval [s].

    Returns
    -------
    CompensationStudy
    """
    c = _case(case, [])
    name = c.name
    up, lo = float(limits[0]), float(limits[1])
    runs = []
    plant = TruePlant(c.system, c.delay, [dead_zone[0]] * c.m, [dead_zone[1]] * c.m,
                      saturation=([up] * c.m, [lo] * c.m))
    # one batch per gain (the gain is per input): the limits are per scenario, one row each
    for group, g in (((("unhandled", _NONE, -_NONE), ("fixed", up, lo)), 0.0),
                     ((("adapted", start[0], start[1]),), gain)):
        ctl = _controller(c, saturation=SaturationHandling(
            [[u0] * c.m for _, u0, _ in group], [[l0] * c.m for *_, l0 in group], gain=g))
        r = _simulate(c, plant, ctl, len(group), t_final, engine, record_every)
        runs += _runs(r, ctl, [label for label, *_ in group], settle)
    truth = {"right": dead_zone[0], "left": dead_zone[1], "upper": up, "lower": lo}
    return CompensationStudy("saturation", name, truth, settle, runs)


@dataclass(frozen=True)
class SaturationSweep:
    """Unhandled against handled loops over the actuator's (symmetric) limit.

    Attributes
    ----------
    case : str
    limits : ndarray, shape (S,)
        The true actuator's limits ``+-s`` [input units].
    labels : list of str
        ``"unhandled"``, ``"adapted"``.
    tail : ndarray, shape (2, S)
        ``max |x1|`` after ``settle``.
    right : ndarray, shape (2, S)
        Final right break-point estimate (true: ``dead_zone[0]``).
    upper : ndarray, shape (S,)
        Final adapted upper limit of the handled runs.
    settle : float
    """

    case: str
    limits: np.ndarray
    labels: list[str]
    tail: np.ndarray
    right: np.ndarray
    upper: np.ndarray
    settle: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values.

        Returns
        -------
        dict
        """
        return {"case": self.case, "limits": self.limits.tolist(), "labels": self.labels,
                "tail": self.tail.tolist(), "right": self.right.tolist(),
                "upper": self.upper.tolist(), "settle": self.settle}


def saturation_sweep(
    case: Case | str = "case1",
    limits: Any = (0.1, 0.15, 0.3, 0.6),
    *,
    dead_zone: tuple[float, float] = (0.9, 0.75),
    start: float = 1.0,
    gain: float = 1.0,
    t_final: float = 300.0,
    settle: float = 240.0,
    engine: str = "auto",
) -> SaturationSweep:
    """Unhandled against handled (limits adapted from ``+-start``) over the true limit.

    Each controller runs once, the limits side by side in one batch (the true plant's
    saturation is per scenario; the controller's start and gain are the same for all).

    Parameters
    ----------
    case : Case or str
        Default Test case I.
    limits : sequence of float
        True symmetric limits ``s > 0`` (the actuator saturates at ``+-s``).
    dead_zone : (right, left)
    start : float
        Initial limits ``+-start`` of the handled runs (at or above every ``s``).
    gain : float
        Adaptation gain of the limits [1/s].
    t_final, settle : float
    engine : str

    Returns
    -------
    SaturationSweep
    """
    c = _case(case, [])
    s = np.atleast_1d(np.asarray(limits, dtype=float))
    if s.ndim != 1 or s.size == 0 or np.any(~(s > 0)) or np.any(s > start):
        raise CaseFileError("saturation_sweep: give limits > 0 and at most start "
                            f"({start:g}), got {s.tolist()}")
    B = s.size
    plant = TruePlant(c.system, c.delay, np.full((B, c.m), dead_zone[0]),
                      np.full((B, c.m), dead_zone[1]),
                      saturation=(np.repeat(s[:, None], c.m, 1), np.repeat(-s[:, None], c.m, 1)))
    tail, right, upper = np.empty((2, B)), np.empty((2, B)), np.empty(B)
    for i, (u0, g) in enumerate(((_NONE, 0.0), (float(start), gain))):
        ctl = _controller(c, saturation=SaturationHandling([u0] * c.m, [-u0] * c.m, gain=g))
        r = _simulate(c, plant, ctl, B, t_final, engine, 0.1)
        for run, b in zip(_runs(r, ctl, [f"{x:g}" for x in s], settle), range(B), strict=True):
            tail[i, b], right[i, b] = run.tail, run.final["right"]
            if i == 1:
                upper[b] = run.final["upper"]
    return SaturationSweep(c.name, s, ["unhandled", "adapted"], tail, right, upper, settle)


def backlash_study(
    case: str = "case1",
    *,
    widths: tuple[float, float] = (0.3, 0.3),
    dead_zone: tuple[float, float] = (0.9, 0.75),
    gain: float = 0.5,
    t_final: float = 300.0,
    settle: float = 240.0,
    engine: str = "auto",
    record_every: float = 0.1,
) -> CompensationStudy:
    """A backlash after the dead zone: no inverse against its inverse.

    With the dead zone known to the controller: ``"no inverse"`` (zero widths: the no-op),
    ``"exact"`` (the inverse with the true widths), ``"adapted"`` (widths adapted from zero
    with ``gain``); and ``"exact, dead zone adapted"`` (the true widths, the break points
    adapted by the case's UIO from its initial values). The first two share one batch
    (the widths per scenario); the others differ in gain or case changes, one simulation each.

    Parameters
    ----------
    case : str
        A built-in case's name (in the first three runs its break points are held at the
        truth by the changes ``compensation.initial_* = dead_zone``, gains 1e-12).
    widths : (right, left)
        The true play.
    dead_zone : (right, left)
        The true dead zone's break points.
    gain : float
        Adaptation gain of the widths [1/s].
    t_final, settle : float
        Simulated time and the start of the window of ``tail`` [s].
    engine : str
    record_every : float

    Returns
    -------
    CompensationStudy
    """
    known = [*_KNOWN, f"compensation.initial_right=[{dead_zone[0]}]",
             f"compensation.initial_left=[{dead_zone[1]}]"]
    cr, cl = float(widths[0]), float(widths[1])
    runs = []
    c = _case(case, [])
    plant = TruePlant(c.system, c.delay, [dead_zone[0]] * c.m, [dead_zone[1]] * c.m,
                      backlash=([cr] * c.m, [cl] * c.m))
    # one batch per controller (case changes and gain): the widths are per scenario
    for group, changes, g in (
            ((("no inverse", 0.0, 0.0), ("exact", cr, cl)), known, 0.0),
            ((("adapted", 0.0, 0.0),), known, gain),
            ((("exact, dead zone adapted", cr, cl),), [], 0.0)):
        c = _case(case, list(changes))
        ctl = _controller(c, backlash=BacklashInverse(
            [[r0] * c.m for _, r0, _ in group], [[l0] * c.m for *_, l0 in group], gain=g))
        r = _simulate(c, plant, ctl, len(group), t_final, engine, record_every)
        runs += _runs(r, ctl, [label for label, *_ in group], settle)
    truth = {"right": dead_zone[0], "left": dead_zone[1], "width_right": cr, "width_left": cl}
    return CompensationStudy("backlash", case, truth, settle, runs)


@dataclass(frozen=True)
class TrackingMap:
    """Tracking of a sinusoidally drifting dead zone: error and lag per law and frequency.

    Attributes
    ----------
    case : str
    frequencies : ndarray, shape (F,)
        Drift frequencies [Hz].
    laws : list of str
        ``"default"`` (the dissertation's law) or ``"lambda=<value>"``.
    forgetting : list of float or None
        The forgetting factor of each law (None: the default law).
    rms : ndarray, shape (L, F)
        RMS error of the right break-point estimate after ``t_from`` [input units].
    rms_left : ndarray, shape (L, F)
        The same for the left break point.
    lag : ndarray, shape (L, F)
        Lag of the right estimate's first harmonic behind the truth's [s] (NaN where the
        estimate's harmonic is below a tenth of the drift's: it no longer follows).
    gain_ratio : ndarray, shape (L, F)
        Amplitude of the estimate's first harmonic over the drift's.
    amplitude : float
        The drift's amplitude (right) [input units].
    t_from : float
        Start of the measured window [s].
    noise_rms : ndarray, shape (L,) or None
        With ``noise`` given: RMS error of the right estimate on the constant dead zone
        (the drift's mean) with that sensor noise, the price of following.
    """

    case: str
    frequencies: np.ndarray
    laws: list[str]
    forgetting: list[float | None]
    rms: np.ndarray
    rms_left: np.ndarray
    lag: np.ndarray
    gain_ratio: np.ndarray
    amplitude: float
    t_from: float
    noise_rms: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values.

        Returns
        -------
        dict
        """
        return {"case": self.case, "frequencies": self.frequencies.tolist(), "laws": self.laws,
                "forgetting": self.forgetting, "rms": self.rms.tolist(),
                "rms_left": self.rms_left.tolist(),
                "lag": [[None if not np.isfinite(x) else float(x) for x in row]
                        for row in self.lag],
                "gain_ratio": self.gain_ratio.tolist(), "amplitude": self.amplitude,
                "t_from": self.t_from,
                "noise_rms": None if self.noise_rms is None else self.noise_rms.tolist()}


def _harmonic(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    """Phasor of ``y``'s component at ``f`` [Hz]: a least-squares fit of ``a + Re(c e^{j w t})``
    (exact for a sinusoid over any window, whole periods or not)."""
    w = 2 * np.pi * f
    A = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    return complex(coef[1], -coef[2])


def tracking_map(
    case: str = "case1",
    *,
    frequencies: Any = (0.002, 0.005, 0.01, 0.02),
    forgetting: Any = (None, 0.99, 0.95, 0.8),
    mean: tuple[float, float] = (0.9, 0.75),
    amplitude: tuple[float, float] = (0.3, 0.25),
    excitation: tuple[float, float] = (0.5, 0.05),
    t_final: float = 300.0,
    t_from: float = 150.0,
    noise: float | None = None,
    engine: str = "auto",
    record_every: float = 0.1,
) -> TrackingMap:
    """RMS error and lag of the break-point estimates against the drift frequency.

    The true dead zone is ``b_r = mean_r + amplitude_r sin(2 pi f t)`` (left alike); a
    square-wave excitation keeps both sides measured. One batch per law (the forgetting
    factor is a structure of the estimator), one scenario per frequency.

    Parameters
    ----------
    case : str
        A built-in case's name.
    frequencies : sequence of float
        Drift frequencies [Hz].
    forgetting : sequence of (float or None)
        ``None``: the dissertation's law (the case's gains); else ``0 < lambda < 1``.
    mean, amplitude : (right, left)
        The drift's mean and amplitude.
    excitation : (amplitude, frequency [Hz])
        The square wave added to ``v``.
    t_final, t_from : float
        Simulated time and the start of the measured window [s].
    noise : float, optional
        Sensor-noise power (hold 0.01 s, seed 0): one more run per law on the constant dead
        zone ``mean`` (:attr:`TrackingMap.noise_rms`).
    engine : str
    record_every : float

    Returns
    -------
    TrackingMap
    """
    f = np.atleast_1d(np.asarray(frequencies, dtype=float))
    if f.ndim != 1 or f.size == 0 or np.any(f <= 0):
        raise CaseFileError("tracking_map: give drift frequencies > 0 [Hz]")
    laws = list(forgetting)
    exc = f"compensation.excitation={{amplitude={excitation[0]},frequency={excitation[1]}}}"
    rms = np.full((len(laws), f.size), np.nan)
    rms_l, lag, ratio = rms.copy(), rms.copy(), rms.copy()
    names = []
    steady = np.full(len(laws), np.nan)
    for i, lam in enumerate(laws):
        changes = [exc] + ([] if lam is None else [f"compensation.forgetting={float(lam)!r}"])
        names.append("default" if lam is None else f"lambda={float(lam):g}")
        c = _case(case, changes)
        sched = [DeadZoneSchedule.sinusoid(float(fk), [mean[0]] * c.m, [amplitude[0]] * c.m,
                                           [mean[1]] * c.m, [amplitude[1]] * c.m) for fk in f]
        plant = TruePlant(c.system, c.delay, deadzone_schedule=sched)
        ctl = build_controller(c)
        r = _simulate(c, plant, ctl, f.size, t_final, engine, record_every)
        tail = r.t > t_from
        for j, sc in enumerate(sched):
            br, bl = (np.asarray(a)[:, 0] for a in sc.at(r.t))
            er, el = r.right[:, j, 0], r.left[:, j, 0]
            rms[i, j] = float(np.sqrt(np.mean((er[tail] - br[tail]) ** 2)))
            rms_l[i, j] = float(np.sqrt(np.mean((el[tail] - bl[tail]) ** 2)))
            ct, ce = _harmonic(r.t[tail], br[tail], f[j]), _harmonic(r.t[tail], er[tail], f[j])
            ratio[i, j] = abs(ce) / abs(ct)
            if ratio[i, j] > 0.1:
                dphi = np.angle(ct) - np.angle(ce)
                lag[i, j] = float(np.mod(dphi, 2 * np.pi) / (2 * np.pi * f[j]))
        if noise is not None:
            s = c.simulation
            plant = TruePlant(c.system, c.delay, [mean[0]] * c.m, [mean[1]] * c.m)
            r = simulate(plant, build_controller(c), t_final=t_final, h=s.step, x0=s.x0,
                         xdot0=s.xdot0, record_every=record_every,
                         noise=NoiseSpec(float(noise), 0.01, seed=0),
                         engine=engine)  # type: ignore[arg-type]
            tail = r.t > t_from
            steady[i] = float(np.sqrt(np.mean((r.right[tail, 0, 0] - mean[0]) ** 2)))
    return TrackingMap(case, f, names, [None if x is None else float(x) for x in laws], rms,
                       rms_l, lag, ratio, float(amplitude[0]), t_from,
                       None if noise is None else steady)

