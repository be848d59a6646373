"""Input disturbances: rejection by the predictor's filter, bias of the estimates (issue 15).

Floor 4. Two studies of a force ``B w(t)`` through the actuator's channel
(:class:`receptance.simulation.disturbance.InputDisturbance`), numbers only
(:mod:`receptance.plots.delay` draws them):

- :func:`rejection_ratio`: for each filter design, the RMS of ``|x|`` in the closed loop
  over the RMS without control (the plant's forced response ``|H(i w) B a| / sqrt(2)``),
  against the disturbance frequency. The case's linear loop (no dead zone, no
  compensation) from rest; the RMS over the last third of the run.
- :func:`estimate_bias`: the break-point estimates at the end of the run against the
  amplitude of an input disturbance. An unknown-input observer attributes every input-side
  discrepancy to the dead zone: ``omega`` estimates ``Bd^+ (xi[k] - Ad xi[k-1]) - v``, and a
  disturbance ``w`` enters it exactly like a dead-zone error, so the estimates move by
  about ``w`` where the command sits beyond a break point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, ModelError
from receptance.studies.build import simulate_case
from receptance.studies.cases import Case, load_case
from receptance.studies.delay import linear_case

__all__ = ["BiasStudy", "RejectionStudy", "estimate_bias", "rejection_ratio"]


@dataclass
class RejectionStudy:
    """RMS of ``|x|`` with the loop closed over without control, per design and frequency.

    Attributes
    ----------
    case : str
    frequency : ndarray (F,)
        [Hz].
    designs : list of str
        Labels of the filter designs.
    ratio : ndarray (len(designs), F)
        ``rms_closed / rms_open`` (below 1: the loop rejects the disturbance; 0 at an
        undamped natural frequency, where the plant's forced response is unbounded).
    rms_closed : ndarray (len(designs), F)
    rms_open : ndarray (F,)
    info : dict
    """

    case: str
    frequency: np.ndarray
    designs: list[str]
    ratio: np.ndarray
    rms_closed: np.ndarray
    rms_open: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


def _case(case: Case | str) -> Case:
    return load_case(case) if isinstance(case, str) else case


def rejection_ratio(case: Case | str, frequency: Any,
                    designs: dict[str, dict[str, Any]] | None = None, *,
                    amplitude: float = 1.0, t_final: float | None = None,
                    engine: str = "auto") -> RejectionStudy:
    """Disturbance rejection of the linear loop against frequency, per filter design.

    Parameters
    ----------
    case : Case or str
    frequency : array_like
        Sinusoidal disturbance frequencies [Hz] (> 0).
    designs : dict, optional
        Label -> case changes (``{"tau_f = 2 s": {"predictor.tau_f": 2.0}}``); default the
        case as it is.
    amplitude : float
        Disturbance amplitude on every input (the command's units).
    t_final : float, optional
        Run length [s] (default: the case's); the RMS is over its last third.
    engine : str
        See :func:`receptance.simulation.simulate.simulate`.

    Returns
    -------
    RejectionStudy
    """
    case = _case(case)
    f = np.asarray(frequency, dtype=float)
    if f.ndim != 1 or np.any(f <= 0):
        raise CaseFileError("the disturbance frequencies must be > 0 Hz")
    designs = designs or {"as designed": {}}
    m, n = case.system.m, case.system.n
    base = linear_case(case).with_changes({
        "simulation.input_disturbance": {"kind": "sine", "amplitude": [amplitude] * m},
        "simulation.x0": [0.0] * n, "simulation.xdot0": [0.0] * n})
    B = case.system.B
    a = np.full(m, float(amplitude))
    rms_open = np.array([_forced(case, fi, B @ a) for fi in f]) / np.sqrt(2.0)
    closed = []
    for changes in designs.values():
        c = base.with_changes(changes) if changes else base
        r = simulate_case(c, batch_overrides={"simulation.input_disturbance.frequency": f},
                          t_final=t_final, engine=engine)
        late = r.t >= r.t[-1] * 2.0 / 3.0
        norm2 = np.sum(r.x[late] ** 2, axis=2)  # (T, F)
        closed.append(np.where(r.diverged, np.inf, np.sqrt(np.mean(norm2, axis=0))))
    rms_closed = np.array(closed)
    return RejectionStudy(case.name, f, list(designs), rms_closed / rms_open[None, :],
                          rms_closed, rms_open,
                          {"amplitude": float(amplitude), "t_final": float(r.t[-1])})


def _forced(case: Case, f: float, force: np.ndarray) -> float:
    """``|H(i 2 pi f) B a|``; infinite at an undamped natural frequency."""
    try:
        return float(np.linalg.norm(case.system.receptance(2j * np.pi * f) @ force))
    except ModelError:
        return float("inf")


@dataclass
class BiasStudy:
    """Break-point estimates at the end of a run against the disturbance amplitude.

    Attributes
    ----------
    case : str
    amplitude : ndarray (A,)
        Input disturbance amplitudes (one value on every input).
    kind : str
        ``"step"`` or ``"sine"``.
    right, left : ndarray (A, m)
        Final estimates.
    true_right, true_left : ndarray (m,)
    info : dict
    """

    case: str
    amplitude: np.ndarray
    kind: str
    right: np.ndarray
    left: np.ndarray
    true_right: np.ndarray
    true_left: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def bias(self) -> np.ndarray:
        """``(right - true_right, left - true_left)``: (2, A, m)."""
        return np.stack([self.right - self.true_right, self.left - self.true_left])


def estimate_bias(case: Case | str, amplitude: Any, *, kind: str = "step",
                  frequency: float = 0.1, time: float = 0.0,
                  t_final: float | None = None, engine: str = "auto") -> BiasStudy:
    """Final break-point estimates of the case's estimator under an input disturbance.

    Parameters
    ----------
    case : Case or str
        With a dead zone and an estimating compensation (``uio`` or ``reference15``).
    amplitude : array_like
        Disturbance amplitudes, one scenario each (the same on every input).
    kind : {"step", "sine"}
    frequency : float
        [Hz], for a sine.
    time : float
        When the disturbance starts [s].
    t_final : float, optional
    engine : str

    Returns
    -------
    BiasStudy
    """
    case = _case(case)
    dz = case.plant.dead_zone
    if dz is None or case.compensation.kind not in ("uio", "reference15"):
        raise CaseFileError(f"case {case.name!r} estimates no break points (it needs a dead "
                            "zone and compensation.kind = 'uio' or 'reference15')")
    A = np.asarray(amplitude, dtype=float)
    m = case.system.m
    c = case.with_changes({"simulation.input_disturbance": {
        "kind": kind, "amplitude": [1.0] * m, "frequency": float(frequency),
        "time": float(time)}})
    r = simulate_case(c, batch_overrides={
        "simulation.input_disturbance.amplitude": np.repeat(A[:, None], m, axis=1)},
        t_final=t_final, engine=engine)
    return BiasStudy(case.name, A, kind, np.array(r.right[-1]), np.array(r.left[-1]),
                     np.array(dz.right, dtype=float), np.array(dz.left, dtype=float),
                     {"frequency": float(frequency), "time": float(time),
                      "t_final": float(r.t[-1]), "compensation": case.compensation.kind})
