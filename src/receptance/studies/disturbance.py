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
from receptance.simulation.disturbance import InputDisturbance
from receptance.simulation.simulate import simulate
from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import Case, load_case
from receptance.studies.delay import linear_case

__all__ = ["BiasStudy", "OmegaFeedForward", "RejectionStudy", "estimate_bias",
           "feedforward_bias", "feedforward_rejection", "rejection_ratio"]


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


# ------------------------------------------------------------------ feed-forward experiment
class OmegaFeedForward:
    """The case's controller plus feed-forward of an input-disturbance estimate (experiment).

    A disturbance observer at ``Ts`` on the nominal ZOH model ``(Ad, Bd)`` with the nominal
    delay of ``d = tau / Ts`` samples: ``w_hat[j] = Bd^+ (xi[j] - Ad xi[j-1]) - u[j-1-d]``
    (``u`` the command this object sent, feed-forward included: the observer's ``omega``
    with the total command), low-passed by ``q[j] = a q[j-1] + (1 - a) w_hat[j]``
    (``a = exp(-Ts / tau_q)``) and subtracted: ``u[j] = u_fb[j] - q[j]``, which reaches the
    plant through the same delay. A user controller object: the interpreted (numpy) loop
    calls it back.

    Parameters
    ----------
    inner : Controller
        The case's controller (:func:`receptance.studies.build.build_controller`).
    case : Case
        Gives the nominal model and delay.
    tau_q : float
        Time constant [s] of the estimate's low-pass filter (0: none).
    """

    def __init__(self, inner: Any, case: Case, tau_q: float = 0.0) -> None:
        self.inner = inner
        self.dt, self.Ts = inner.dt, inner.Ts
        self.ratio = int(round(self.Ts / self.dt))
        z = case.system.zoh(self.Ts)
        self.Ad, self.Bd = np.array(z.Ad), np.array(z.Bd)
        self.Bp = np.linalg.pinv(self.Bd)
        self.d = int(round(case.delay / self.Ts))
        self.a = float(np.exp(-self.Ts / tau_q)) if tau_q > 0 else 0.0
        self.needs_ubar = inner.needs_ubar

    def reset(self, batch: int = 1) -> None:
        """Start again for ``batch`` scenarios."""
        self.inner.reset(batch)
        m, N = self.Bd.shape[1], self.Ad.shape[0]
        self._k = 0
        self._xi = None
        self._sent = np.zeros((self.d + 1, batch, m))  # u[j-1-d] .. u[j-1], oldest first
        self._q = np.zeros((batch, m))
        self._u = np.zeros((batch, m))
        self._N = N

    def step(self, x: np.ndarray, xdot: np.ndarray, ubar: np.ndarray | None = None
             ) -> np.ndarray:
        """The inner command plus the feed-forward, ``(batch, m)``."""
        u_fb = np.asarray(self.inner.step(x, xdot, ubar), dtype=float)
        if self._k % self.ratio == 0:
            xi = np.hstack([x, xdot])
            if self._xi is not None:
                w = (xi - self._xi @ self.Ad.T) @ self.Bp.T - self._sent[0]
                self._q = self.a * self._q + (1.0 - self.a) * w
            self._xi = xi
            self._u = u_fb - self._q
            self._sent = np.concatenate([self._sent[1:], self._u[None]])
        self._k += 1
        return self._u

    @property
    def v(self) -> np.ndarray:
        """The inner controller's ``v``."""
        return self.inner.v

    @property
    def predicted_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The inner predictor's state."""
        return self.inner.predicted_state

    @property
    def estimates(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The inner estimator's break points."""
        return self.inner.estimates

    @property
    def omega(self) -> np.ndarray | None:
        """The inner estimator's ``omega``."""
        return self.inner.omega


def _ff_run(case: Case, dist: InputDisturbance, batch: int, tau_q: float | None,
            t_final: float | None) -> Any:
    h = float(case.simulation.step)
    inner = build_controller(case, h=h, compiled=False)
    ctl = inner if tau_q is None else OmegaFeedForward(inner, case, tau_q)
    s = case.simulation
    n = case.n
    return simulate(build_plant(case), ctl, h=h,
                    t_final=float(s.t_final if t_final is None else t_final),
                    x0=s.x0 if s.x0 is not None else np.zeros(n),
                    xdot0=s.xdot0 if s.xdot0 is not None else np.zeros(n), batch=batch,
                    input_disturbance=dist.force(case.system.B, batch), engine="numpy")


def feedforward_rejection(case: Case | str, frequency: Any, tau_q: Any = (0.0,), *,
                          amplitude: float = 1.0, t_final: float | None = None
                          ) -> RejectionStudy:
    """:func:`rejection_ratio` of the linear loop without and with :class:`OmegaFeedForward`.

    Parameters
    ----------
    case : Case or str
    frequency : array_like
        Sinusoidal disturbance frequencies [Hz] (> 0).
    tau_q : sequence of float
        Low-pass time constants [s] of the feed-forward, one design each.
    amplitude : float
    t_final : float, optional

    Returns
    -------
    RejectionStudy
        Designs ``"without"`` and ``"feed-forward, tau_q = ..."``; numpy engine.
    """
    case = _case(case)
    f = np.asarray(frequency, dtype=float)
    if f.ndim != 1 or np.any(f <= 0):
        raise CaseFileError("the disturbance frequencies must be > 0 Hz")
    m, n = case.system.m, case.system.n
    base = linear_case(case).with_changes({"simulation.x0": [0.0] * n,
                                           "simulation.xdot0": [0.0] * n})
    dist = InputDisturbance("sine", amplitude=[amplitude] * m, frequency=f)
    rms_open = np.array([_forced(case, fi, case.system.B @ np.full(m, amplitude))
                         for fi in f]) / np.sqrt(2.0)
    labels, closed = [], []
    for tq in (None, *tau_q):
        r = _ff_run(base, dist, f.size, None if tq is None else float(tq), t_final)
        late = r.t >= r.t[-1] * 2.0 / 3.0
        norm2 = np.sum(r.x[late] ** 2, axis=2)
        closed.append(np.where(r.diverged, np.inf, np.sqrt(np.mean(norm2, axis=0))))
        labels.append("without" if tq is None else f"feed-forward, tau_q = {float(tq):g} s")
    rms_closed = np.array(closed)
    return RejectionStudy(case.name, f, labels, rms_closed / rms_open[None, :], rms_closed,
                          rms_open, {"amplitude": float(amplitude), "t_final": float(r.t[-1]),
                                     "engine": "numpy"})


def feedforward_bias(case: Case | str, amplitude: Any, tau_q: float = 0.0, *,
                     t_final: float | None = None) -> tuple[BiasStudy, BiasStudy]:
    """:func:`estimate_bias` under a step input disturbance, without and with feed-forward.

    Parameters
    ----------
    case : Case or str
        With a dead zone and the ``uio`` compensation.
    amplitude : array_like
        Step amplitudes (one scenario each).
    tau_q : float
        Low-pass time constant [s] of the feed-forward.
    t_final : float, optional

    Returns
    -------
    (BiasStudy, BiasStudy)
        Without, with; numpy engine.
    """
    case = _case(case)
    dz = case.plant.dead_zone
    if dz is None or case.compensation.kind != "uio":
        raise CaseFileError(f"case {case.name!r} needs a dead zone and compensation.kind = "
                            "'uio' for the feed-forward bias study")
    A = np.asarray(amplitude, dtype=float)
    m = case.system.m
    dist = InputDisturbance("step", amplitude=np.repeat(A[:, None], m, axis=1))
    out = []
    for tq in (None, float(tau_q)):
        r = _ff_run(case, dist, A.size, tq, t_final)
        out.append(BiasStudy(case.name, A, "step", np.array(r.right[-1]), np.array(r.left[-1]),
                             np.array(dz.right, dtype=float), np.array(dz.left, dtype=float),
                             {"t_final": float(r.t[-1]), "feedforward": tq is not None,
                              "tau_q": tq}))
    return out[0], out[1]
