"""Robustness of the predictor to the true delay: constant mismatch, variation (issue 15).

Floor 4. Two theories for the *linear* loop of a case (no dead zone, no compensation; the
loop :mod:`receptance.studies.sweep.theory` analyses), beside simulated stability maps:

**Constant mismatch, exact.** :func:`linear_loop` is the sweep's lifted loop with the true
delay ``tau (1 + alpha_tau) = (D + eps) h`` not rounded to a whole step: the plant state
is augmented with the command one step older, ``[xi; p]+ = [[Ad, G1], [0, 0]] [xi; p] +
[[G0], [I]] u[j - D]`` (``G0``, ``G1``: the two sub-interval matrices of
:meth:`~receptance.simulation.simulate.TruePlant.zoh_split`), which is exactly the plant
the simulator steps. :func:`constant_stable` counts its unstable multipliers (argument
principle): the stability boundary along ``alpha_tau`` is exact and continuous.

**Time-varying delay, sufficient (small gain).** The loop runs at a mean delay ``tau0``
(any constant, exact as above) and the true delay of packet ``k`` is ``tau0 + d_k``,
``|d_k| <= A``, varying arbitrarily (step, ramp, sine, jitter; newest-wins or FIFO). With
``Delta v_k = v_k - v_(k-1)``, the input error is ``e(t) = sum_k Delta v_k s_k(t)`` where
``s_k = +-1`` between the nominal switch time ``k Ts + tau0`` and the true one (both
orders keep the true switch within ``A`` of it); at most ``n_w = floor(2A/Ts) + 1``
intervals overlap, so by Cauchy-Schwarz ``||e||_2^2 <= n_w A ||Delta v||_2^2``.
Represented as a held perturbation ``eta`` of the command (``||eta||^2 Ts = ||e||^2``) the
loop from ``eta`` to ``Delta v`` is ``(1 - z^-1) T(z)``, ``T = (1 - L)^-1 L_p`` (``L`` the
lifted loop broken at ``v``, ``L_p`` its part through the true plant). The loop stays
stable if

``sqrt(n_w(A) A / Ts) * max_theta |(1 - e^-i theta) T(e^i theta)| < 1``

(:func:`variation_gain`, :func:`guaranteed_amplitude`). The held representation of the
sub-step error is the one approximation (its energy is exact, its shape within a period
is not); the maps check that no simulated instability falls inside the region it
guarantees. Single-input cases (``m = 1``).

Studies: :func:`delay_error_map` (mean delay error x variation amplitude) and
:func:`amplitude_frequency_map` (sinusoidal variation: amplitude x frequency) return
numbers only; :mod:`receptance.plots.delay` draws them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, DesignError
from receptance.models.lti import DiscreteStateSpace
from receptance.simulation.simulate import TruePlant
from receptance.studies.build import simulate_case
from receptance.studies.cases import Case, load_case
from receptance.studies.sweep.evaluate import run_metrics
from receptance.studies.sweep.theory import LinearLoop, unstable_count

__all__ = [
    "DelayMap",
    "amplitude_frequency_map",
    "constant_stable",
    "delay_error_map",
    "guaranteed_amplitude",
    "linear_case",
    "linear_loop",
    "overlap",
    "variation_gain",
]


def linear_case(case: Case | str) -> Case:
    """``case`` without its dead zone, compensation, delay variation and disturbance."""
    if isinstance(case, str):
        case = load_case(case)
    return case.with_changes({"plant.dead_zone": None, "compensation.kind": "none",
                              "plant.delay_variation": None,
                              "simulation.input_disturbance": None,
                              "compensation.excitation": None, "simulation.noise": None})


def linear_loop(case: Case, alpha_tau: float = 0.0,
                overrides: dict[str, Any] | None = None) -> LinearLoop:
    """The lifted linear loop with the true delay ``tau (1 + alpha_tau)`` exactly.

    Parameters
    ----------
    case : Case
        Its dead zone and compensation are ignored (:meth:`LinearLoop.from_case`).
    alpha_tau : float
        Relative delay error; any value ``>= -1`` (not rounded to the base step).
    overrides : dict, optional
        Other ``simulation.model_error.*`` values.

    Returns
    -------
    LinearLoop
        Whole-step delays: the sweep's loop unchanged. Otherwise its plant is augmented
        with the older command (module docstring).
    """
    o = {k: v for k, v in (overrides or {}).items()
         if k != "simulation.model_error.alpha_tau"}
    loop = LinearLoop.from_case(case, {**o, "simulation.model_error.alpha_tau": 0.0})
    me = case.simulation.model_error
    alphas = {a: float(o.get(f"simulation.model_error.{a}", getattr(me, a)))
              for a in ("alpha_M", "alpha_C", "alpha_K")}
    if alpha_tau < -1:
        raise DesignError(f"alpha_tau must be >= -1 (the delay cannot be negative), "
                          f"got {alpha_tau}")
    plant = TruePlant(case.system, case.delay, **alphas, alpha_tau=float(alpha_tau))
    D, eps = plant.delay_split(loop.h, 1)
    if eps[0] == 0.0:
        return dataclasses.replace(loop, D=int(D[0]))
    m = loop.K.shape[0]
    G0, G1 = plant.zoh_split(loop.h, eps)
    N2 = loop.Ap.shape[0]
    Ap = np.zeros((N2 + m, N2 + m))
    Ap[:N2, :N2], Ap[:N2, N2:] = loop.Ap, G1[0]
    Bp = np.vstack([G0[0], np.eye(m)])
    K = np.hstack([loop.K, np.zeros((m, m))])
    new = dataclasses.replace(loop, K=K, Ap=Ap, Bp=Bp, D=int(D[0]))
    if loop.kind == "continuous":
        Am = np.zeros_like(Ap)
        Am[:N2, :N2] = loop.Am
        new.Am, new.Bm = Am, np.vstack([loop.Bm, np.zeros((m, m))])
    elif loop.kind == "discrete":
        P = loop.pred
        S = P.A.shape[0]
        q = P.C.shape[0]
        new.pred = DiscreteStateSpace(P.A, np.hstack([P.B, np.zeros((S, m))]), P.C,
                                      np.hstack([P.D, np.zeros((q, m))]), P.dt)
    return new


def _count(loop: LinearLoop, sigma_tol: float) -> int:
    """:func:`unstable_count`, moving the contour a little where a multiplier lies on it
    (at a stability boundary the winding number is not an integer)."""
    for f in (1.0, 1.05, 0.95, 1.2):
        try:
            return unstable_count(loop, sigma_tol * f)
        except DesignError:
            continue
    return unstable_count(loop, sigma_tol * 1.5)


def constant_stable(case: Case | str, alpha_tau: Any, *, sigma_tol: float = 1e-3,
                    overrides: dict[str, Any] | None = None) -> np.ndarray:
    """Exact stability of the linear loop at each constant delay error ``alpha_tau``.

    Parameters
    ----------
    case : Case or str
    alpha_tau : array_like
        Relative delay errors.
    sigma_tol : float
        Growth rate [1/s] counted as unstable (the sweep's).
    overrides : dict, optional
        Other ``simulation.model_error.*`` values.

    Returns
    -------
    ndarray of bool, the shape of ``alpha_tau``
    """
    case = linear_case(case)
    a = np.asarray(alpha_tau, dtype=float)
    out = np.array([_count(linear_loop(case, float(v), overrides), sigma_tol) == 0
                    for v in a.ravel()], dtype=bool)
    return out.reshape(a.shape)


def _single(loop: LinearLoop) -> None:
    if loop.K.shape[0] != 1:
        raise DesignError("the delay-variation bound is written for one input (m = 1); "
                          f"this case has {loop.K.shape[0]}")


def variation_gain(loop: LinearLoop, points: int = 8192) -> float:
    """``max_theta |(1 - e^-i theta) T(e^i theta)|`` of the loop (module docstring).

    Parameters
    ----------
    loop : LinearLoop
        A stable single-input loop (:func:`linear_loop`).
    points : int
        Frequencies on ``(0, pi]``, refined around the peak.

    Returns
    -------
    float
        The gain from a held command perturbation to the command's increments.
    """
    _single(loop)
    cut = dataclasses.replace(loop, Bp=np.zeros_like(loop.Bp))

    def gain(theta: np.ndarray) -> np.ndarray:
        z = np.exp(1j * theta)
        L = 1.0 - loop.return_difference(z)
        Lp = L - (1.0 - cut.return_difference(z))
        return np.abs((1.0 - 1.0 / z) * Lp / (1.0 - L))

    th = np.linspace(0.0, np.pi, points + 1)[1:]
    g = gain(th)
    k = int(np.argmax(g))
    lo, hi = th[max(k - 1, 0)], th[min(k + 1, th.size - 1)]
    fine = np.linspace(lo, hi, 257)
    return float(max(g.max(), gain(fine).max()))


def overlap(amplitude: Any, Ts: float) -> np.ndarray:
    """``sqrt(n_w A / Ts)``, the bound on the variation's gain, ``n_w = floor(2A/Ts) + 1``.

    Parameters
    ----------
    amplitude : array_like
        Largest deviation ``A`` of the delay from its mean [s].
    Ts : float
        Controller period [s].

    Returns
    -------
    ndarray
    """
    A = np.asarray(amplitude, dtype=float)
    return np.sqrt((np.floor(2.0 * A / Ts) + 1.0) * A / Ts)


def guaranteed_amplitude(case: Case | str, alpha_tau: float = 0.0, *,
                         overrides: dict[str, Any] | None = None,
                         sigma_tol: float = 1e-3) -> float:
    """The largest variation amplitude ``A`` [s] the small-gain condition guarantees.

    Parameters
    ----------
    case : Case or str
    alpha_tau : float
        Mean delay error: the loop varies around ``tau (1 + alpha_tau)``.
    overrides : dict, optional
        Other ``simulation.model_error.*`` values.
    sigma_tol : float
        Growth rate [1/s] beyond which the loop at the mean delay counts as unstable.

    Returns
    -------
    float
        ``sup {A : overlap(A) * gain < 1}``; ``0`` where the loop at the mean delay is
        unstable.
    """
    case = linear_case(case)
    loop = linear_loop(case, alpha_tau, overrides)
    if _count(loop, sigma_tol) != 0:
        return 0.0
    g = variation_gain(loop)
    Ts = loop.Ts
    # overlap() increases with A: bisect on [0, tau0] (the delay stays >= 0)
    lo, hi = 0.0, case.delay * (1.0 + alpha_tau)
    if overlap(hi, Ts) * g < 1.0:
        return float(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if overlap(mid, Ts) * g < 1.0 else (lo, mid)
    return float(lo)


@dataclass
class DelayMap:
    """A simulated stability map over two delay parameters, with its theories.

    Attributes
    ----------
    case : str
    x_key, y_key : str
        What the axes vary (``"alpha_tau"``, ``"amplitude"`` [s], ``"frequency"`` [Hz]).
    x, y : ndarray
        Axis values.
    stable : ndarray of bool (len(y), len(x))
        Simulated: no divergence and tail growth rate ``<= growth_tol``.
    growth_rate : ndarray (len(y), len(x))
        [1/s].
    exact : ndarray of bool or None
        The exact constant-delay theory at each ``x`` (``amplitude = 0``), where it applies.
    guaranteed : ndarray or None
        The small-gain amplitude at each ``x`` [s] (or one value for all).
    kind : str
        The variation's profile.
    info : dict
    """

    case: str
    x_key: str
    y_key: str
    x: np.ndarray
    y: np.ndarray
    stable: np.ndarray
    growth_rate: np.ndarray
    exact: np.ndarray | None = None
    guaranteed: np.ndarray | None = None
    kind: str = "jitter"
    info: dict[str, Any] = field(default_factory=dict)

    def violations(self) -> int:
        """Simulated instabilities inside the region the small-gain bound guarantees."""
        if self.guaranteed is None:
            return 0
        g = np.broadcast_to(np.asarray(self.guaranteed, dtype=float), self.x.shape)
        if self.y_key == "amplitude":
            inside = self.y[:, None] < g[None, :]
        else:  # amplitude on x
            inside = np.broadcast_to(self.x[None, :] < g[None, :], self.stable.shape)
        return int(np.sum(inside & ~self.stable))

    def exact_disagreement(self) -> int:
        """Cells of the ``amplitude = 0`` row where simulation and exact theory differ."""
        if self.exact is None or self.y_key != "amplitude" or self.y[0] != 0.0:
            return 0
        return int(np.sum(self.exact != self.stable[0]))


def _simulate_map(case: Case, variation: dict[str, Any], over: dict[str, np.ndarray],
                  t_final: float | None, growth_tol: float,
                  engine: str) -> tuple[np.ndarray, np.ndarray]:
    base = linear_case(case).with_changes({"plant.delay_variation": variation})
    r = simulate_case(base, batch_overrides=over, t_final=t_final, engine=engine)
    met = run_metrics(r.t, r.x, r.xdot, r.u_hat, r.diverged, r.diverged_at,
                      growth_tol=growth_tol)
    return met["stable"], met["growth_rate"]


def delay_error_map(case: Case | str, alpha_tau: Any, amplitude: Any, *,
                    kind: str = "jitter", frequency: float = 0.0, seed: int = 1,
                    order: str = "newest", t_final: float | None = None,
                    growth_tol: float = 1e-3, engine: str = "auto",
                    theory: bool = True) -> DelayMap:
    """Stability over (mean delay error ``alpha_tau`` x variation amplitude ``A`` [s]).

    Parameters
    ----------
    case : Case or str
        Simulated as its linear loop (:func:`linear_case`).
    alpha_tau, amplitude : array_like
        The axes; ``amplitude`` ascending, its first value ``0`` for the exact row.
    kind : {"jitter", "sine"}
        The variation (per-packet uniform jitter in ``[-A, A]``, or a sinusoid).
    frequency : float
        [Hz], for ``kind = "sine"``.
    seed : int
        Jitter draws (the same for every cell).
    order : {"newest", "fifo"}
    t_final : float, optional
        Simulated time (default: the case's).
    growth_tol : float
        Tail growth rate [1/s] above which a run is unstable.
    engine : str
        See :func:`receptance.simulation.simulate.simulate`.
    theory : bool
        Evaluate the exact and small-gain theories (``False``: the simulated map only,
        ``exact`` and ``guaranteed`` None).

    Returns
    -------
    DelayMap
    """
    if isinstance(case, str):
        case = load_case(case)
    x = np.asarray(alpha_tau, dtype=float)
    y = np.asarray(amplitude, dtype=float)
    if np.any(np.diff(y) <= 0) or np.any(y < 0):
        raise CaseFileError("the amplitudes must be >= 0 and increasing")
    X, Y = np.meshgrid(x, y)
    over = {"simulation.model_error.alpha_tau": X.ravel(),
            "plant.delay_variation.amplitude": Y.ravel()}
    var = {"kind": kind, "frequency": float(frequency), "seed": int(seed), "order": order}
    stable, g = _simulate_map(case, var, over, t_final, growth_tol, engine)
    exact = constant_stable(case, x) if theory and y[0] == 0.0 else None
    guaranteed = (np.array([guaranteed_amplitude(case, float(a)) for a in x]) if theory
                  else None)
    return DelayMap(case.name, "alpha_tau", "amplitude", x, y, stable.reshape(X.shape),
                    g.reshape(X.shape), exact, guaranteed, kind,
                    {"delay": case.delay, "order": order, "frequency": float(frequency),
                     "seed": int(seed)})


def amplitude_frequency_map(case: Case | str, amplitude: Any, frequency: Any, *,
                            alpha_tau: float = 0.0, order: str = "newest",
                            t_final: float | None = None, growth_tol: float = 1e-3,
                            engine: str = "auto") -> DelayMap:
    """Stability of a sinusoidal delay over (amplitude [s] x frequency [Hz]).

    Parameters
    ----------
    case : Case or str
    amplitude, frequency : array_like
        The axes (``x``: amplitude, ``y``: frequency).
    alpha_tau : float
        Mean delay error.
    order : {"newest", "fifo"}
    t_final : float, optional
    growth_tol : float
    engine : str

    Returns
    -------
    DelayMap
        ``guaranteed``: the small-gain amplitude (for every frequency); ``exact``: the
        frozen-delay check at each amplitude (every constant delay in ``tau0 +- A``
        stable: what a slow variation needs, neither necessary nor sufficient otherwise).
    """
    if isinstance(case, str):
        case = load_case(case)
    x = np.asarray(amplitude, dtype=float)
    y = np.asarray(frequency, dtype=float)
    X, Y = np.meshgrid(x, y)
    over = {"plant.delay_variation.amplitude": X.ravel(),
            "plant.delay_variation.frequency": Y.ravel(),
            "simulation.model_error.alpha_tau": np.full(X.size, float(alpha_tau))}
    var = {"kind": "sine", "order": order}
    stable, g = _simulate_map(case, var, over, t_final, growth_tol, engine)
    tau0 = case.delay * (1.0 + alpha_tau)
    frozen = []
    for A in x:
        ends = np.linspace(tau0 - A, tau0 + A, 9) / case.delay - 1.0
        frozen.append(bool(np.all(constant_stable(case, ends))))
    guaranteed = np.array(guaranteed_amplitude(case, alpha_tau))
    return DelayMap(case.name, "amplitude", "frequency", x, y, stable.reshape(X.shape),
                    g.reshape(X.shape), np.array(frozen), guaranteed, "sine",
                    {"delay": case.delay, "alpha_tau": float(alpha_tau), "order": order})
