"""Run a study: its scenarios simulated in batches, metrics and findings per scenario.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from receptance.control.nonlinear import analyze_limit_cycles
from receptance.jsonable import jsonable
from receptance.studies.build import controller_period, simulate_case
from receptance.studies.cases import SCHEMA, Case
from receptance.studies.catalogue import MAX_POINTS, Study, as_case, derive_case, get_study
from receptance.studies.design import design_filter, design_gains

__all__ = [
    "FigureFile",
    "ScenarioRun",
    "StudyResult",
    "limit_cycle_analyses",
    "oscillation",
    "run_study",
]


@dataclass
class ScenarioRun:
    """A simulated scenario: its run (a batch of one) and metrics."""

    label: str
    changes: dict[str, Any]
    batch: dict[str, Any]
    result: Any
    metrics: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: label, changes, batch values and metrics."""
        return {"label": self.label, "changes": jsonable(self.changes),
                "batch": jsonable(self.batch), "metrics": self.metrics}


@dataclass(frozen=True)
class FigureFile:
    """A figure written by a study."""

    path: Path
    figure: str
    caption: str
    key: str

    def to_dict(self, root: Path | None = None) -> dict[str, Any]:
        """JSON-ready (``path`` relative to ``root`` when given)."""
        p = self.path.relative_to(root) if root is not None else self.path
        return {"path": p.as_posix(), "figure": self.figure, "caption": self.caption}


@dataclass
class StudyResult:
    """What :func:`run_study` returns.

    Attributes
    ----------
    case, name, title, claim : str
    scenarios : list of ScenarioRun
    figures : list of FigureFile
        Empty when no output folder was given.
    analyses : dict
        Loop name -> :class:`~receptance.control.nonlinear.LimitCycleAnalysis`
        (``analysis`` studies).
    horizon : float
        Simulated horizon [s].
    quick : bool
    wall_time : float
        Seconds spent (simulation and figures).
    """

    case: str
    name: str
    title: str
    claim: str
    scenarios: list[ScenarioRun]
    figures: list[FigureFile]
    analyses: dict[str, Any]
    horizon: float
    quick: bool
    wall_time: float

    def metrics(self) -> dict[str, dict[str, Any]]:
        """Scenario label -> metrics."""
        return {s.label: s.metrics for s in self.scenarios}

    def scenario(self, label: str) -> ScenarioRun:
        """The scenario with this label."""
        for s in self.scenarios:
            if s.label == label:
                return s
        raise KeyError(f"no scenario {label!r} in study {self.name!r}; have "
                       f"{', '.join(s.label for s in self.scenarios)}")

    def findings(self) -> list[str]:
        """One computed sentence per scenario (divergence, residual, estimates)."""
        return [f"{s.label}: {_finding(s.metrics)}" for s in self.scenarios]

    def to_dict(self, root: Path | None = None) -> dict[str, Any]:
        """JSON-ready (figure paths relative to ``root`` when given)."""
        out: dict[str, Any] = {
            "title": self.title,
            "claim": self.claim,
            "horizon": self.horizon,
            "quick": self.quick,
            "wall_time_s": self.wall_time,
            "scenarios": [s.to_dict() for s in self.scenarios],
            "findings": self.findings(),
            "figures": [f.to_dict(root) for f in self.figures],
        }
        if self.analyses:
            out["limit_cycles"] = {k: a.to_dict() for k, a in self.analyses.items()}
        return out



# -------------------------------------------------------------------- running
def _batch_default(case: Case, key: str) -> Any:
    """The value a batch key has in ``case`` (for scenarios that do not change it)."""
    section, _, name = key.rpartition(".")
    v = case.value(key)  # a key of the study's batch (data), not one this code knows
    if v is not None:
        return v
    if section in ("plant.dead_zone", "compensation"):
        return np.zeros(case.m)
    if section == "simulation":
        return np.zeros(case.n)
    return SCHEMA[section][name][2]  # an absent optional table: the key's default


def _record_every(case: Case, t_final: float) -> float:

    Ts = controller_period(case)
    k = max(1, int(np.ceil(t_final / Ts / MAX_POINTS)))
    return k * Ts


def oscillation(t: np.ndarray, y: np.ndarray, tail: float = 0.2) -> dict[str, Any]:
    """Amplitude, mean and frequency of ``y`` over the last ``tail`` of the run."""
    if t.size < 8:
        return {"amplitude": None, "mean": None, "omega": None}
    sel = t >= t[0] + (1 - tail) * (t[-1] - t[0])
    tt, yy = t[sel], y[sel]
    mean = float(np.mean(yy))
    amp = float(0.5 * (np.max(yy) - np.min(yy)))
    s = np.sign(yy - mean)
    up = np.nonzero((s[:-1] < 0) & (s[1:] >= 0))[0]
    omega = None
    if up.size >= 3 and amp > 0:
        # interpolated upward crossings
        tc = tt[up] + (tt[up + 1] - tt[up]) * (mean - yy[up]) / (yy[up + 1] - yy[up])
        omega = float(2 * np.pi * (up.size - 1) / (tc[-1] - tc[0]))
    return {"amplitude": amp, "mean": mean, "omega": omega}


def _scenario_metrics(r: Any) -> dict[str, Any]:
    m = r.metrics()
    valid = r.t <= r.diverged_at[0] if r.diverged[0] else np.ones(r.t.shape, dtype=bool)
    m["peak_abs_x"] = float(np.max(np.abs(r.x[valid]))) if valid.any() else None
    m["true_right"] = jsonable(r.true_right[0])
    m["true_left"] = jsonable(r.true_left[0])
    m["delay_steps"] = int(r.delay_steps[0])
    if not r.diverged[0]:
        m["v_oscillation"] = [oscillation(r.t, r.v[:, 0, i]) for i in range(r.m)]
    return m


def _finding(m: dict[str, Any]) -> str:
    if m.get("diverged"):
        return f"diverged at t = {m['diverged_at']:.4g} s"
    parts = [f"bounded; max |x| over the last 10 % = {m['max_abs_x_last10']:.3g} "
             f"(peak {m['peak_abs_x']:.3g})"]
    if m.get("settling_time_5pct") is not None:
        parts.append("max |x| stays within 5 % of its peak from "
                     f"t = {m['settling_time_5pct']:.4g} s")
    tr, tl = m.get("true_right") or [], m.get("true_left") or []
    er = m["final_estimates"]["right"] or []  # None: no estimator
    el = m["final_estimates"]["left"] or []
    if any(abs(x) > 0 for x in list(er) + list(el)):
        est = ", ".join(f"b_r{i + 1} = {er[i]:.4g} (true {tr[i]:g}), b_l{i + 1} = {el[i]:.4g} "
                        f"(true {tl[i]:g})" for i in range(len(er)))
        parts.append(f"final estimates {est}")
    return "; ".join(parts)


def _group(case: Case, study: Study) -> list[tuple[Case, list[int], dict[str, Any]]]:
    """Scenarios with the same changes: (variant case, scenario indices, batch overrides)."""

    groups: dict[str, list[int]] = {}
    for k, sc in enumerate(study.scenarios):
        key = json.dumps(jsonable({**study.changes, **sc.changes}), sort_keys=True)
        groups.setdefault(key, []).append(k)
    out = []
    for idx in groups.values():
        changes = {**study.changes, **study.scenarios[idx[0]].changes}
        variant = derive_case(case, changes)
        keys = sorted({key for k in idx for key in study.scenarios[k].batch})
        batch = {}
        for key in keys:
            default = _batch_default(variant, key)
            batch[key] = [study.scenarios[k].batch.get(key, default) for k in idx]
        out.append((variant, idx, batch))
    return out


def limit_cycle_analyses(case: Case, design: Any) -> dict[str, Any]:
    """Describing-function limit cycles of the (single) dead zone: delay-free (the
    dissertation's), and the discrete-FSP loop the controller really closes (E16)."""

    dz = case.plant.dead_zone
    if case.m != 1 or dz is None:
        return {}
    sys_ = case.system
    out = {"delay-free": analyze_limit_cycles(sys_, design.F, design.G, dz.right, dz.left,
                                              delay=case.delay, loop="delay-free")}
    p = case.predictor
    if p.kind == "discrete" and case.delay > 0:
        out["predictor"] = analyze_limit_cycles(
            sys_, design.F, design.G, dz.right, dz.left, delay=case.delay,
            loop="predictor", Ts=float(p.Ts), filter=design_filter(case))
    return out


def run_study(
    case: Case | str | Path,
    study_name: str,
    *,
    quick: bool = False,
    progress: bool = False,
) -> StudyResult:
    """Simulate one study of a case (:func:`receptance.pipeline.draw_study` draws it).

    Parameters
    ----------
    case : Case, str or Path
        The case (or a built-in name / path).
    study_name : str
        One of :func:`list_studies`.
    quick : bool
        Shorter horizons for a fast look (each study's ``quick_t_final``).
    progress : bool
        Show the simulation progress bar.

    Returns
    -------
    StudyResult
        Metrics per scenario, figure paths, limit-cycle analyses.
    """


    t0 = time.perf_counter()
    case = as_case(case)
    study = get_study(case, study_name)
    horizon = study.horizon(case, quick)
    runs: list[ScenarioRun | None] = [None] * len(study.scenarios)
    for variant, idx, batch in _group(case, study):
        res = simulate_case(variant, batch_overrides=batch or None, t_final=horizon,
                            record_every=_record_every(variant, horizon), progress=progress)
        for b, k in enumerate(idx):
            sc = study.scenarios[k]
            one = res.scenario(b) if res.batch > 1 else res
            runs[k] = ScenarioRun(sc.label, {**study.changes, **sc.changes}, dict(sc.batch),
                                  one, _scenario_metrics(one))
    done = [r for r in runs if r is not None]
    analyses: dict[str, Any] = {}
    if study.analysis:
        try:
            analyses = limit_cycle_analyses(derive_case(case, study.changes), design_gains(case))
        except ImportError:  # pragma: no cover - deadzone analysis not installed
            analyses = {}
    return StudyResult(case=case.name, name=study.name, title=study.title, claim=study.claim,
                       scenarios=done, figures=[], analyses=analyses, horizon=horizon,
                       quick=quick, wall_time=time.perf_counter() - t0)
