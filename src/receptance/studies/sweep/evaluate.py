"""Evaluators for sweeps: one batch of scenarios in, one row of metrics per scenario out.

Floor 4. An evaluator has

- ``name`` (str) and ``batch_keys`` (the case keys it takes per scenario in one batch;
  other swept keys make separate batches with their own controller);
- ``columns(case) -> list[str]``: the metric columns it returns;
- ``evaluate(case, overrides, batch) -> dict[str, ndarray]``: ``overrides`` maps each
  batch key to one value per scenario (``(batch,)`` or ``(batch, m)``);
- optionally ``check(case, overrides, batch)``: raise the error ``evaluate`` would raise on
  these scenarios, without running them (a sweep calls it on every scenario before it
  writes its first row).

:class:`SimulationEvaluator` runs :func:`receptance.studies.build.simulate_case` (the exact
sampled-data closed loop, dead zone and compensation included) and reduces each run to
metrics; :class:`TheoryEvaluator` decides stability of the linear loop from its
characteristic multipliers (:mod:`receptance.studies.sweep.theory`), with no time stepping.
Evaluators must be picklable (they travel to worker processes and Dask workers).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from receptance.errors import CaseFileError
from receptance.simulation.simulate import steps_of
from receptance.studies.build import (
    BATCH_KEYS,
    build_controller,
    build_plant,
    controller_period,
    simulate_case,
)
from receptance.studies.cases import Case
from receptance.studies.sweep.theory import LinearLoop, unstable_count

__all__ = [
    "SimulationEvaluator",
    "TheoryEvaluator",
    "get_evaluator",
    "run_metrics",
]

_MODEL_ERROR_KEYS = tuple(
    f"simulation.model_error.{k}" for k in ("alpha_M", "alpha_C", "alpha_K", "alpha_tau")
)


def _trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoidal integral of ``y`` (T, B) over ``t`` along axis 0."""
    dt = np.diff(t)[:, None]
    return np.sum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)


def _estimate_columns(m: int) -> list[str]:
    return [f"err_right_{i + 1}" for i in range(m)] + [f"err_left_{i + 1}" for i in range(m)]


def run_metrics(
    t: np.ndarray,
    x: np.ndarray,
    xdot: np.ndarray,
    u_hat: np.ndarray,
    diverged: np.ndarray,
    diverged_at: np.ndarray,
    *,
    growth_tol: float = 1e-3,
    settle_fraction: float = 0.02,
    bounded_ratio: float = 1.25,
) -> dict[str, np.ndarray]:
    """Reduce recorded runs ``(T, batch, width)`` to per-scenario metrics.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Recorded times [s].
    x, xdot, u_hat : ndarray, shape (T, batch, width)
        Recorded displacements, velocities and controls.
    diverged, diverged_at : ndarray, shape (batch,)
        Divergence flags and times (NaN when not diverged).
    growth_tol : float
        Largest tail growth rate [1/s] still counted as stable.
    settle_fraction : float
        Band (fraction of the peak) for the settling time.
    bounded_ratio : float
        Tail-to-earlier amplitude ratio above which a run counts as growing.

    Returns
    -------
    dict
        ``stable`` (bool: not diverged and ``growth_rate <= growth_tol``: every mode
        decays), ``bounded`` (not diverged and the last-10 % peak at most ``bounded_ratio``
        times the peak of the 10 % before: a limit cycle is bounded, not stable),
        ``diverged``,
        ``diverged_at`` [s], ``growth_rate`` [1/s] (``ln`` of the ratio of the largest
        ``|[x; x']|`` over the last 10 % of the run to that over the 10 % before it,
        divided by the window length), ``iae_x`` (integral of ``sum_i |x_i|`` [m s],
        ``nan`` if diverged), ``settling_time`` [s] (from which ``max_i |x_i|`` stays
        within ``settle_fraction`` of its peak; ``nan`` if never), ``peak_u_hat``
        (largest ``|u_hat|``), ``x_tail_max`` (largest ``|x_i|`` over the last 10 %).
    """
    t = np.asarray(t, dtype=float)
    B = x.shape[1]
    ax = np.max(np.abs(x), axis=2)  # (T, B)
    state = np.maximum(ax, np.max(np.abs(xdot), axis=2))
    out: dict[str, np.ndarray] = {}
    diverged = np.asarray(diverged, dtype=bool).copy()
    if t.size >= 2:
        T = t[-1] - t[0]
        last = t >= t[0] + 0.9 * T
        prev = (t >= t[0] + 0.8 * T) & ~last
        a2 = np.max(state[last], axis=0) if last.any() else np.zeros(B)
        a1 = np.max(state[prev], axis=0) if prev.any() else a2
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.log(a2 / a1) / (0.1 * T)
        g = np.where((a1 == 0) & (a2 == 0), -np.inf, g)
        iae = _trapezoid(np.sum(np.abs(x), axis=2), t)
        peak = np.max(ax, axis=0)
        inside = ax <= settle_fraction * peak[None, :]
        # first index from which every later sample is inside the band
        rev = np.cumprod(inside[::-1], axis=0)[::-1].astype(bool)
        first = np.argmax(rev, axis=0)
        settled = rev[-1]
        settling = np.where(settled, t[first], np.nan)
        tail = np.max(ax[last], axis=0) if last.any() else ax[-1]
    else:
        g = np.zeros(B)
        iae = np.zeros(B)
        settling = np.full(B, np.nan)
        tail = ax[-1] if ax.size else np.zeros(B)
    g = np.where(diverged, np.inf, g)
    out["stable"] = ~diverged & (g <= growth_tol)
    T_win = 0.1 * (t[-1] - t[0]) if t.size >= 2 else 1.0
    out["bounded"] = ~diverged & (g * T_win <= np.log(bounded_ratio))
    out["diverged"] = diverged
    out["diverged_at"] = np.asarray(diverged_at, dtype=float)
    out["growth_rate"] = g
    out["iae_x"] = np.where(diverged, np.nan, iae)
    out["settling_time"] = np.where(diverged, np.nan, settling)
    out["peak_u_hat"] = np.max(np.abs(u_hat), axis=(0, 2)) if u_hat.size else np.zeros(B)
    out["x_tail_max"] = np.where(diverged, np.nan, tail)
    return out


_RUN_COLUMNS = [
    "stable", "bounded", "diverged", "diverged_at", "growth_rate", "iae_x", "settling_time",
    "peak_u_hat", "x_tail_max",
]


def _replicate(case: Case, overrides: dict[str, np.ndarray], batch: int) -> dict[str, Any]:
    """Give the engine a per-scenario key when no batch key varies (identical scenarios)."""
    if overrides:
        return overrides
    key = "simulation.model_error.alpha_M"
    return {key: np.full(batch, case.simulation.model_error.alpha_M)}


class SimulationEvaluator:
    """Exact sampled-data simulation of each scenario.

    Runs :func:`receptance.studies.build.simulate_case`.

    Parameters
    ----------
    growth_tol : float
        Growth rate [1/s] above which a run that has not diverged counts as unstable.
    t_final : float, optional
        Horizon [s] (default: ``simulation.t_final`` of the case).
    """

    name = "simulate"

    def __init__(self, growth_tol: float = 1e-3, t_final: float | None = None) -> None:
        self.growth_tol = float(growth_tol)
        self.t_final = t_final

    @property
    def batch_keys(self) -> tuple[str, ...]:
        """Keys the engine takes per scenario (``receptance.studies.build.BATCH_KEYS``)."""
        return tuple(BATCH_KEYS)

    def columns(self, case: Case) -> list[str]:
        """Metric columns."""
        return _RUN_COLUMNS + _estimate_columns(case.m)

    def check(self, case: Case, overrides: dict[str, np.ndarray], batch: int) -> None:
        """Build what :meth:`evaluate` builds (controller, design, true plant); run nothing.

        Raises
        ------
        ReceptanceError
            The error the simulation of these scenarios would raise before its first step.
        """
        h = float(case.simulation.step)
        o = {k: np.asarray(v, dtype=float) for k, v in _replicate(case, overrides, batch).items()}
        initial = {}
        for side in ("right", "left"):
            key = f"compensation.initial_{side}"
            if key in o:
                initial[side] = o[key] if o[key].ndim == 2 else o[key][:, None]
        controller = build_controller(case, h=h, initial=initial)
        steps_of(controller.Ts, h, "the controller sample time Ts")
        build_plant(case, {k: (v[:, None] if v.ndim == 1 and k.endswith(("right", "left"))
                               else v) for k, v in o.items()})
        if self.t_final is not None:
            steps_of(float(self.t_final), h, "t_final")

    def evaluate(self, case: Case, overrides: dict[str, np.ndarray], batch: int) -> dict:
        """Simulate ``batch`` scenarios in one vectorised run and reduce them."""
        res = simulate_case(case, batch_overrides=_replicate(case, overrides, batch),
                            t_final=self.t_final)
        out = run_metrics(res.t, res.x, res.xdot, res.u_hat, res.diverged, res.diverged_at,
                          growth_tol=self.growth_tol)
        m = case.m
        if case.compensation.kind == "none" or res.t.size == 0:
            er = el = np.full((batch, m), np.nan)
        else:
            er, el = res.estimate_errors()
        for i in range(m):
            out[f"err_right_{i + 1}"] = np.asarray(er)[:, i]
            out[f"err_left_{i + 1}"] = np.asarray(el)[:, i]
        return out

    def __repr__(self) -> str:
        return f"SimulationEvaluator(growth_tol={self.growth_tol}, t_final={self.t_final})"


class TheoryEvaluator:
    """Stability of the sampled linear loop from its characteristic multipliers.

    No dead zone, no compensation (:mod:`receptance.studies.sweep.theory`); per scenario only
    ``simulation.model_error.*``. Columns: ``stable``, ``unstable_modes`` (multipliers
    with growth rate above ``sigma_tol``).

    Parameters
    ----------
    sigma_tol : float
        Growth rate [1/s] counted as unstable.
    """

    name = "theory"
    batch_keys = _MODEL_ERROR_KEYS

    def __init__(self, sigma_tol: float = 1e-3) -> None:
        self.sigma_tol = float(sigma_tol)

    def columns(self, case: Case) -> list[str]:
        """Metric columns."""
        return ["stable", "unstable_modes"]

    def check(self, case: Case, overrides: dict[str, np.ndarray], batch: int) -> None:
        """Build the loop of the first scenario (design, filter) and check every model error.

        Raises
        ------
        ReceptanceError
            The error :meth:`evaluate` would raise on these scenarios.
        """
        if batch < 1:
            return
        LinearLoop.from_case(case, {k: float(np.ravel(v[0])[0]) for k, v in overrides.items()})
        build_plant(case, {k: np.asarray(v, dtype=float).ravel() for k, v in overrides.items()})
        controller_period(case)

    def evaluate(self, case: Case, overrides: dict[str, np.ndarray], batch: int) -> dict:
        """Count unstable multipliers of each scenario's linear loop."""
        counts = np.empty(batch, dtype=float)
        for b in range(batch):
            o = {k: float(np.ravel(v[b])[0]) for k, v in overrides.items()}
            counts[b] = unstable_count(LinearLoop.from_case(case, o), self.sigma_tol)
        return {"stable": counts == 0, "unstable_modes": counts}

    def __repr__(self) -> str:
        return f"TheoryEvaluator(sigma_tol={self.sigma_tol})"


def get_evaluator(spec: Any) -> Any:
    """An evaluator from a name (``"simulate"``, ``"theory"``) or an evaluator object."""
    if isinstance(spec, str):
        if spec in ("simulate", "simulation"):
            return SimulationEvaluator()
        if spec == "theory":
            return TheoryEvaluator()
        raise CaseFileError(f"unknown evaluator {spec!r}; use 'simulate' or 'theory'")
    for attr in ("evaluate", "columns", "batch_keys", "name"):
        if not hasattr(spec, attr):
            raise TypeError(f"an evaluator needs {attr!r}; got {type(spec).__name__}")
    return spec
