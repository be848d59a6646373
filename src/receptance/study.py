"""Run a case end to end: its design, its studies (every figure of Chapter 4), a report.

Floor 4: turns a :class:`~receptance.cases.Case` into designs, controllers and runs.

* :func:`design_case`, :func:`design_gains`, :func:`design_filter` -- the design.
* :func:`list_studies` / :func:`run_study` -- a *study* is a small list of scenarios (the
  same case with some keys changed), simulated as one vectorised batch where the changed
  keys allow it, with the figures that show its finding. The built-in cases carry the
  studies of §4.2 (Figures 4.2-4.29 and 4.31-4.48); a user's case runs the studies that
  make sense for it (nominal run, without compensation, without predictor, initial
  estimates).
* :func:`case_summary` -- model, gains, poles, filter, observer, Appendix C check,
  predicted limit cycles; :func:`compare_printed` -- printed against computed values.
* :func:`run_cases` -- all of it for several cases: PNG figures, ``report.html`` and
  ``summary.json`` in one folder (what ``receptance run`` writes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from receptance.assign import (
    DelayedRoot,
    Design,
    closed_loop_poles,
    delayed_loop_roots,
    full_assignment,
    partial_assignment,
    sampled_closed_loop_poles,
)
from receptance.cases import Case
from receptance.errors import CaseFileError, DesignError
from receptance.system import SecondOrderSystem

__all__ = [
    "CaseDesign",
    "CaseRun",
    "FigureFile",
    "FigureSpec",
    "RunSummary",
    "Scenario",
    "ScenarioRun",
    "Study",
    "StudyResult",
    "case_summary",
    "case_units",
    "compare_printed",
    "derive_case",
    "design_case",
    "design_filter",
    "design_gains",
    "get_study",
    "list_studies",
    "run_cases",
    "run_study",
    "studies_for",
]


def _pairs(values: np.ndarray) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(values).ravel()]


def design_gains(case: Case, system: SecondOrderSystem | None = None) -> Design:
    """The feedback gains ``F``, ``G`` that ``case`` asks for.

    Parameters
    ----------
    case : Case
    system : SecondOrderSystem, optional
        Receptance model to design from (default: the case's nominal plant).
    """
    sys_ = case.design_model if system is None else system
    d = case["design"]
    delay = case.delay if d["delay_aware"] else 0.0
    method = d["method"]
    if method == "given":
        F = np.asarray(d["F"], dtype=float)
        G = np.asarray(d["G"], dtype=float)
        return Design(
            F=F,
            G=G,
            method="given",
            domain=d["domain"],
            targets=np.zeros(0, dtype=complex),
            moved=np.zeros(0, dtype=complex),
            kept=np.zeros(0, dtype=complex),
            delay=0.0,
            Ts=d["Ts"] if d["domain"] == "sampled" else None,
        )
    if method == "full":
        if d["domain"] == "sampled":
            raise CaseFileError(
                "design.method = 'full' is continuous-time only; use domain = 'continuous' "
                "or a partial sampled design"
            )
        return full_assignment(sys_, d["poles"], alpha=d["alpha"], delay=delay)
    move = d["move"]
    if case.measured_model is not None and system is None:
        move = _snap_to_poles(move, sys_.eig().values)
    return partial_assignment(
        sys_,
        move,
        d["to"],
        alpha=d["alpha"],
        delay=delay,
        domain=d["domain"],
        Ts=d["Ts"],
    )


def _snap_to_poles(values: np.ndarray, poles: np.ndarray, rtol: float = 0.05) -> np.ndarray:
    """Replace each value by the nearest identified pole (measured models: poles are estimates)."""
    out = []
    for v in values:
        k = int(np.argmin(np.abs(poles - v)))
        if abs(poles[k] - v) > rtol * max(1.0, abs(v)):
            raise DesignError(
                f"design.move {v:.6g} is not within {rtol:.0%} of an identified pole; "
                f"the identified poles are {', '.join(f'{p:.6g}' for p in poles)}"
            )
        out.append(poles[k])
    return np.asarray(out)


def design_filter(case: Case, system: Any = None) -> Any:
    """The FSP filter of ``[predictor]``: ``phi(s)`` (Appendix B.1), ``phi(z)`` (B.2), or None.

    The discrete filter cancels every plant pole with ``Re >= 0`` (mapped to ``exp(lambda Ts)``).
    """
    from receptance import predictor as pr

    p = case["predictor"]
    model = case.design_model if system is None else system
    if p["kind"] == "continuous":
        return pr.design_continuous_filter(case.delay, p["tau_f"], p["resonances"])
    if p["kind"] == "discrete":
        Ts = float(p["Ts"])
        steps = pr.delay_steps(case.delay, Ts, "plant.delay", "predictor.Ts")
        return pr.design_discrete_filter(pr.poles_to_cancel(model, Ts), steps, p["a"], Ts=Ts)
    return None


@dataclass(frozen=True)
class CaseDesign:
    """A case's design with the poles that check it.

    Attributes
    ----------
    design : Design
    open_loop_poles : ndarray
    closed_loop_poles : ndarray
        Delay-free continuous closed loop ``M s^2 + (C - BF)s + K - BG``.
    discrete_closed_loop_poles : ndarray or None
        For a sampled design, the z-plane poles of ``Ad + Bd [G F]``.
    delayed_roots : list of DelayedRoot
        Rightmost roots of the delayed loop *without* predictor (delay > 0).
    extras : dict
        Further JSON-ready entries (e.g. the predictor filter).
    """

    design: Design
    open_loop_poles: np.ndarray
    closed_loop_poles: np.ndarray
    discrete_closed_loop_poles: np.ndarray | None
    delayed_roots: list[DelayedRoot]
    extras: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; complex numbers as ``[re, im]``."""
        out = self.design.to_dict()
        out["open_loop_poles"] = _pairs(self.open_loop_poles)
        out["closed_loop_poles"] = _pairs(self.closed_loop_poles)
        if self.discrete_closed_loop_poles is not None:
            out["discrete_closed_loop_poles"] = _pairs(self.discrete_closed_loop_poles)
        if self.delayed_roots:
            out["delayed_rightmost_roots"] = _pairs(np.array([r.s for r in self.delayed_roots]))
            out["delayed_root_residuals"] = [r.residual for r in self.delayed_roots]
        out.update(self.extras)
        return out


def design_case(case: Case, *, roots: int = 6) -> CaseDesign:
    """Design the gains of ``case`` and check them (poles, delayed-loop roots).

    Parameters
    ----------
    case : Case
    roots : int
        How many rightmost delayed-loop roots to report.
    """
    system = case.system
    design = design_gains(case, system)
    cl = closed_loop_poles(system, design.F, design.G)
    dcl = None
    if design.domain == "sampled" and design.Ts is not None:
        dcl = sampled_closed_loop_poles(system, design.F, design.G, design.Ts)
    delayed: list[DelayedRoot] = []
    if case.delay > 0:
        try:
            delayed = delayed_loop_roots(system, design.F, design.G, case.delay, count=roots)
        except DesignError:
            delayed = []
    extras: dict[str, Any] = {}
    filt = design_filter(case)
    if filt is not None:
        extras["predictor"] = filt.to_dict()
    return CaseDesign(
        design=design,
        open_loop_poles=system.poles,
        closed_loop_poles=cl,
        discrete_closed_loop_poles=dcl,
        delayed_roots=delayed,
        extras=extras,
    )


# =====================================================================================
# Studies: scenarios of a case, simulated in batches, with the figures that show them
# =====================================================================================

#: Most recorded instants per run (the recording period is a whole multiple of ``Ts``).
MAX_POINTS = 12000


@dataclass(frozen=True)
class Scenario:
    """One run of a study: the case with some keys changed.

    Attributes
    ----------
    label : str
        Legend / panel title.
    changes : dict
        Dotted case keys and their new values (``{"compensation.kind": "none"}``); ``None``
        removes a key or table (``{"plant.dead_zone": None}``). Scenarios with the same
        changes run as one batch.
    batch : dict
        Values of :data:`receptance.build.BATCH_KEYS` for this scenario
        (``{"simulation.model_error.alpha_M": 0.2}``).
    """

    label: str
    changes: dict[str, Any] = field(default_factory=dict)
    batch: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FigureSpec:
    """A figure of a study.

    Attributes
    ----------
    key : str
        File stem inside the case's folder (``"fig4_06"``).
    figure : str
        The dissertation's figure number (``"4.6"``), or ``""`` for a figure of our own.
    kind : str
        ``"states"`` (x and x'), ``"displacements"``, ``"velocities"``, ``"phase"``,
        ``"control"``, ``"estimates"``, ``"omega"``, ``"response_control"``,
        ``"control_omega"``, ``"noise"``, ``"nyquist"``, ``"limit_cycle"``.
    scenarios : tuple of int or None
        Indices of the study's scenarios drawn (None: all).
    layout : str
        ``"overlay"`` or ``"panels"`` (time responses).
    caption : str
    """

    key: str
    figure: str
    kind: str
    scenarios: tuple[int, ...] | None = None
    layout: str = "overlay"
    caption: str = ""


@dataclass(frozen=True)
class Study:
    """A named set of scenarios of one case and its figures.

    Attributes
    ----------
    name : str
    title : str
    claim : str
        What the dissertation says this study shows (empty for a user's case).
    scenarios : tuple of Scenario
    figures : tuple of FigureSpec
    changes : dict
        Changes applied to every scenario (before each scenario's own).
    t_final, quick_t_final : float or None
        Horizon of a full and of a quick run [s] (None: the case's ``simulation.t_final``;
        quick: a quarter of the full horizon).
    analysis : bool
        Also predict the dead-zone limit cycles by describing function (single input).
    """

    name: str
    title: str
    scenarios: tuple[Scenario, ...]
    figures: tuple[FigureSpec, ...] = ()
    claim: str = ""
    changes: dict[str, Any] = field(default_factory=dict)
    t_final: float | None = None
    quick_t_final: float | None = None
    analysis: bool = False

    def horizon(self, case: Case, quick: bool) -> float:
        """The horizon [s] of a full or quick run of this study on ``case``."""
        full = float(case["simulation"]["t_final"]) if self.t_final is None else self.t_final
        if not quick:
            return full
        q = full / 4 if self.quick_t_final is None else self.quick_t_final
        return min(full, q)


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
        return {"label": self.label, "changes": _jsonable(self.changes),
                "batch": _jsonable(self.batch), "metrics": self.metrics}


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
        Loop name -> :class:`~receptance.deadzone.LimitCycleAnalysis` (``analysis`` studies).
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


def _jsonable(obj: Any) -> Any:
    """Numbers, lists and dicts only (numpy arrays and scalars converted, non-finite None)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [_jsonable(obj.real), _jsonable(obj.imag)]
    if isinstance(obj, Path):
        return obj.as_posix()
    return obj


# ------------------------------------------------------------------ deriving cases
def derive_case(case: Case, changes: dict[str, Any]) -> Case:
    """``case`` with dotted keys changed (``None`` removes a key or a whole table).

    Parameters
    ----------
    case : Case
    changes : dict
        ``{"plant.delay": 0.0, "compensation.kind": "none", "plant.dead_zone": None}``.

    Returns
    -------
    Case
        Validated like a case file; same name and source (relative FRF paths still work).

    Raises
    ------
    CaseFileError
        A change makes the case invalid.
    """
    return case.with_changes(changes)


# ------------------------------------------------------------------------- units
def case_units(case: Case) -> Any:
    """Axis units of a case: the built-ins' own, SI (m, N) or the case's ``plant.units``.

    Parameters
    ----------
    case : Case

    Returns
    -------
    receptance.plots.study.Units
    """
    from receptance.plots.study import Units

    n = case.n
    if _is_builtin(case):
        if case.name == "case3":
            return Units(dof=["rad"] * n, control="N·m")
        if case.name == "case4":
            return Units(dof=["in"] + ["rad"] * (n - 1), control="pdl")
        return Units(dof=["m"] * n, control="N")
    units = str(case["plant"]["units"])
    if units.strip().upper() == "SI":
        return Units(dof=["m"] * n, control="N")
    return Units(dof=[""] * n, control="", note=units)


def _is_builtin(case: Case) -> bool:
    from receptance.cases import builtin_names

    return case.source in builtin_names() and case.name == case.source


# ------------------------------------------------------------------ the catalogue
def _alphas(value: float, keys: str = "MCK") -> dict[str, Any]:
    names = {"M": "alpha_M", "C": "alpha_C", "K": "alpha_K", "t": "alpha_tau"}
    return {f"simulation.model_error.{names[k]}": value for k in keys}


_NOISE = {"simulation.noise.power": 1e-3, "simulation.noise.sample_time": 0.1,
          "simulation.noise.seed": 1}


def _case1_studies() -> list[Study]:
    no_delay = {"plant.delay": 0.0, "predictor.kind": "none"}
    initial = [0.0, 1.4, 2.0]
    fsp_uio = "FSP + UIO"
    delay_aware = {"design.delay_aware": True, "predictor.kind": "none"}
    exact = {"compensation.initial_right": [0.9], "compensation.initial_left": [0.75]}
    return [
        Study(
            "dead_zone_no_delay", "Dead zone without delay, no compensation",
            (Scenario("dead zone, no delay, no compensation"),),
            (FigureSpec("fig4_02", "4.2", "states"),),
            claim="Fig. 4.2: the dead zone leaves a bounded disturbance in steady state.",
            changes={**no_delay, "compensation.kind": "none"}, t_final=100.0,
            quick_t_final=50.0),
        Study(
            "compensation_no_delay", "UIO against the scheme of [15], no delay",
            (Scenario("(A) UIO", {"compensation.kind": "uio"}),
             Scenario("(B) reference [15]", {"compensation.kind": "reference15"})),
            (FigureSpec("fig4_03", "4.3", "displacements", layout="panels"),
             FigureSpec("compensation_no_delay_estimates", "", "estimates",
                        caption="our addition: the estimates of both schemes")),
            claim="Fig. 4.3: both adaptive schemes mitigate the dead-zone effect.",
            changes=no_delay, t_final=200.0, quick_t_final=100.0),
        Study(
            "delay_no_compensation", "Delay tau = 5 s without delay compensation",
            (Scenario("F1, G1, no predictor, no dead zone"),),
            (FigureSpec("fig4_04", "4.4", "states"),),
            claim="Fig. 4.4: unstable because of the delay.",
            changes={"predictor.kind": "none", "compensation.kind": "none",
                     "plant.dead_zone": None},
            t_final=100.0, quick_t_final=100.0),
        Study(
            "delay_aware_vs_fsp", "F2, G2 of [32] against the FSP, both with [15]",
            (Scenario("(A) F2, G2 (delay-aware [32]) + [15]", delay_aware),
             Scenario("(B) FSP + [15]", {}),
             Scenario("(C) F2, G2 + [15], initial estimates = true", delay_aware, exact),
             Scenario("(D) FSP + [15], initial estimates = true", {}, exact)),
            (FigureSpec("fig4_05", "4.5", "displacements", scenarios=(0, 1), layout="panels"),
             FigureSpec("delay_aware_vs_fsp_exact", "", "displacements", scenarios=(2, 3),
                        layout="panels",
                        caption="our addition: both started from the true break points, so "
                                "that the adaptation transient does not mask the slow mode "
                                "of the delay-aware design")),
            claim="Fig. 4.5: the delay-dependent design degrades the response; the FSP keeps "
                  "the delay-free poles.",
            changes={"compensation.kind": "reference15"}, quick_t_final=100.0),
        Study(
            "initial_estimates", "FSP + UIO from three initial estimates",
            tuple(Scenario(f"initial b_r = b_l = {b:g}",
                           batch={"compensation.initial_right": [b],
                                  "compensation.initial_left": [b]}) for b in initial),
            (FigureSpec("fig4_06", "4.6", "displacements"),
             FigureSpec("fig4_07", "4.7", "velocities"),
             FigureSpec("fig4_08", "4.8", "estimates")),
            claim="Figs. 4.6-4.8: the steady state does not depend on the initial estimates; "
                  "the estimates converge to b_r = 0.9, b_l = 0.75.",
            quick_t_final=100.0),
        Study(
            "control_effort", "Control effort without and with compensation",
            (Scenario("(A) FSP, dead zone, no compensation", {"compensation.kind": "none"}),
             Scenario(f"(B) {fsp_uio}", {})),
            (FigureSpec("fig4_09", "4.9", "omega", scenarios=(1,)),
             FigureSpec("fig4_10", "4.10", "control")),
            claim="Figs. 4.9-4.10: omega switches until the dead zone is compensated, then "
                  "u_bar - v -> 0.",
            quick_t_final=100.0),
        Study(
            "model_error", "Modelling error alpha = +0.05 on M, C, K and tau",
            (Scenario("alpha_M = alpha_C = alpha_K = alpha_tau = +0.05"),),
            (FigureSpec("fig4_11", "4.11", "states"),),
            claim="Fig. 4.11: the states still converge to the origin.",
            changes=_alphas(0.05, "MCKt"), quick_t_final=100.0),
        _ranges_study(
            "Figs. 4.12-4.15: the approach tolerates these errors (larger ones give a larger "
            "transient).",
            [("M", -0.20, 0.20, "4.12"), ("C", -0.25, 0.25, "4.13"), ("K", -0.25, 0.25, "4.14"),
             ("tau", -0.08, 0.08, "4.15")], "displacements", quick=100.0),
        Study(
            "noise", "Sensor noise (power 1e-3, sample time 0.1 s) with alpha = +0.05",
            (Scenario("noise + alpha = +0.05"),),
            (FigureSpec("fig4_16", "4.16", "noise"),
             FigureSpec("fig4_17", "4.17", "states"),
             FigureSpec("fig4_18", "4.18", "estimates")),
            claim="Figs. 4.16-4.18: the responses are minimally affected by the noise and the "
                  "estimates stay good.",
            changes={**_NOISE, **_alphas(0.05, "MCKt")}, quick_t_final=100.0),
    ]


def _ranges_study(claim: str, ranges: list[tuple[str, float, float, str]], kind: str, *,
                  quick: float | None = None, t_final: float | None = None,
                  extra: list[Scenario] | None = None,
                  extra_figures: tuple[FigureSpec, ...] = ()) -> Study:
    """One-at-a-time model-error ranges, one batch; one (A)/(B) figure per parameter."""
    keys = {"M": "alpha_M", "C": "alpha_C", "K": "alpha_K", "tau": "alpha_tau",
            "MCK": None}
    scenarios: list[Scenario] = []
    figures: list[FigureSpec] = []
    for name, lo, hi, fig in ranges:
        idx = []
        for val in (lo, hi):
            if name == "MCK":
                batch = {f"simulation.model_error.alpha_{p}": val for p in "MCK"}
                label = f"alpha_M = alpha_C = alpha_K = {val:+g}"
            else:
                batch = {f"simulation.model_error.{keys[name]}": val}
                label = f"{keys[name]} = {val:+g}"
            idx.append(len(scenarios))
            scenarios.append(Scenario(label, batch=batch))
        key = "fig" + fig.replace(".", "_")
        figures.append(FigureSpec(key, fig, kind, scenarios=tuple(idx), layout="panels"))
    scenarios += extra or []
    return Study("model_error_ranges", "Modelling-error ranges, one parameter at a time",
                 tuple(scenarios), tuple(figures) + extra_figures, claim=claim,
                 quick_t_final=quick, t_final=t_final)


def _case2_studies() -> list[Study]:
    return [
        Study(
            "dead_zone", "Dead zone with FSP, no compensation",
            (Scenario("FSP, dead zone, no compensation"),),
            (FigureSpec("fig4_19", "4.19", "states"), FigureSpec("fig4_20", "4.20", "phase")),
            claim="Figs. 4.19-4.20: the dead zone leaves a cyclic steady state.",
            changes={"compensation.kind": "none"}, quick_t_final=100.0),
        Study(
            "nominal", "FSP + UIO on both inputs",
            (Scenario("FSP + UIO"),),
            (FigureSpec("fig4_21", "4.21", "estimates"), FigureSpec("fig4_22", "4.22", "states"),
             FigureSpec("fig4_23", "4.23", "phase"), FigureSpec("fig4_24", "4.24", "control"),
             FigureSpec("fig4_25", "4.25", "omega")),
            claim="Figs. 4.21-4.25: all four break points are estimated, the states converge, "
                  "v and u_bar -> 0, omega -> 0.",
            quick_t_final=100.0),
        Study(
            "initial_estimates", "FSP + UIO from three initial estimates",
            tuple(Scenario(f"initial b_r = b_l = {b:g}",
                           batch={"compensation.initial_right": [b, b],
                                  "compensation.initial_left": [b, b]})
                  for b in (0.8, 1.7, 2.5)),
            (FigureSpec("fig4_26", "4.26", "displacements"),
             FigureSpec("fig4_27", "4.27", "velocities"),
             FigureSpec("initial_estimates_estimates", "", "estimates",
                        caption="our addition: the estimates from the three initial sets")),
            claim="Figs. 4.26-4.27: the steady state does not depend on the initial estimates.",
            quick_t_final=100.0),
        Study(
            "model_error_noise", "Modelling error and sensor noise",
            (Scenario("alpha_M = -0.05, alpha_C = +0.07, alpha_K = -0.05, alpha_tau = -0.02, "
                      "noise"),),
            (FigureSpec("fig4_28", "4.28", "states"),
             FigureSpec("fig4_29", "4.29", "estimates")),
            claim="Figs. 4.28-4.29: responses and estimates are minimally affected.",
            changes={**_NOISE, "simulation.model_error.alpha_M": -0.05,
                     "simulation.model_error.alpha_C": 0.07,
                     "simulation.model_error.alpha_K": -0.05,
                     "simulation.model_error.alpha_tau": -0.02},
            quick_t_final=100.0),
    ]


def _case3_studies() -> list[Study]:
    return [
        Study(
            "no_excitation", "FSP + UIO without persistent excitation",
            (Scenario("no excitation"),),
            (FigureSpec("fig4_31", "4.31", "response_control"),
             FigureSpec("fig4_32", "4.32", "estimates")),
            claim="Figs. 4.31-4.32: no switching, so the left estimate stays near its initial "
                  "value (polarisation) while b_r is estimated.",
            changes={"compensation.excitation": None}, quick_t_final=15.0),
        Study(
            "excitation_2s", "Square-wave excitation (0.01, 1 Hz) for 2 s",
            (Scenario("excitation for 2 s"),),
            (FigureSpec("fig4_33", "4.33", "estimates"),
             FigureSpec("fig4_34", "4.34", "response_control")),
            claim="Figs. 4.33-4.34: 2 s of excitation improve the b_l estimate.",
            changes={"compensation.excitation.duration": 2.0}, quick_t_final=15.0),
        Study(
            "excitation_30s", "Square-wave excitation for 30 s",
            (Scenario("excitation for 30 s"),),
            (FigureSpec("fig4_35", "4.35", "response_control"),
             FigureSpec("fig4_36", "4.36", "estimates")),
            claim="Figs. 4.35-4.36: with 30 s of excitation both break points are accurate.",
            changes={"compensation.excitation.duration": 30.0}, quick_t_final=40.0),
        Study(
            "model_error", "Modelling error +0.07 on M, C, K, alpha_tau = +0.10, 15 s excitation",
            (Scenario("alpha_M = alpha_C = alpha_K = +0.07, alpha_tau = +0.10"),),
            (FigureSpec("fig4_37", "4.37", "states"),
             FigureSpec("model_error_estimates", "", "estimates",
                        caption="our addition: the estimates of this run")),
            claim="Fig. 4.37: steady-state convergence similar to the nominal case.",
            changes={**_alphas(0.07), "simulation.model_error.alpha_tau": 0.10,
                     "compensation.excitation.duration": 15.0}, quick_t_final=25.0),
        _ranges_study(
            "Fig. 4.38: convergence like the nominal case for +-0.25 on M, C, K. Fig. 4.39: the "
            "delay-error limits alpha_tau = -0.19 / +0.20 'can lead to an unstable condition'.",
            [("MCK", -0.25, 0.25, "4.38"), ("tau", -0.19, 0.20, "4.39")], "displacements",
            quick=40.0,
            extra=[Scenario("alpha_tau = +0.25 (ours)",
                            batch={"simulation.model_error.alpha_tau": 0.25})],
            extra_figures=(FigureSpec("alpha_tau_boundary", "", "displacements",
                                      scenarios=(3, 4), layout="panels",
                                      caption="our addition: alpha_tau = +0.20 against +0.25"),)),
    ]


def _case4_studies() -> list[Study]:
    return [
        Study(
            "limit_cycle", "Dead zone without compensation: describing-function limit cycle",
            (Scenario("discrete FSP, dead zone, no compensation"),),
            (FigureSpec("fig4_40", "4.40", "nyquist"),
             FigureSpec("fig4_41", "4.41", "limit_cycle")),
            claim="Figs. 4.40-4.41: the Nyquist curve meets -1/N(A) at -10.6, w = 2.53 rad/s, "
                  "N(A) = 0.094, A = 0.615, about the amplitude of v in steady state.",
            changes={"compensation.kind": "none"}, analysis=True, quick_t_final=60.0),
        Study(
            "nominal", "Discrete FSP + UIO",
            (Scenario("discrete FSP + UIO"),),
            (FigureSpec("fig4_42", "4.42", "estimates"), FigureSpec("fig4_43", "4.43", "states")),
            claim="Figs. 4.42-4.43: accurate estimates; the open-loop unstable plant is "
                  "stabilised.",
            quick_t_final=60.0),
        Study(
            "model_error", "Modelling error 0.08 on M, C, K",
            (Scenario("alpha_M = alpha_C = alpha_K = +0.08"),),
            (FigureSpec("fig4_44", "4.44", "states"),
             FigureSpec("fig4_45", "4.45", "control_omega")),
            claim="Figs. 4.44-4.45: the states converge to the origin; v, u_bar and omega "
                  "vanish.",
            changes=_alphas(0.08), quick_t_final=60.0),
        _ranges_study(
            "Figs. 4.46-4.48: convergence in steady state at both ends of every range.",
            [("M", -0.10, 0.20, "4.46"), ("C", -0.25, 0.25, "4.47"), ("K", -0.15, 0.15, "4.48")],
            "displacements", quick=60.0),
    ]


def _fix_range_kinds(studies: list[Study], kinds: dict[str, str]) -> list[Study]:
    """Set the kind of some range figures (Fig. 4.46 shows control effort, 4.48 both)."""
    import dataclasses

    out = []
    for st in studies:
        figs = tuple(dataclasses.replace(f, kind=kinds.get(f.figure, f.kind)) for f in st.figures)
        out.append(dataclasses.replace(st, figures=figs))
    return out


def _generic_studies(case: Case) -> list[Study]:
    """The studies that make sense for a user's case."""
    c = case["compensation"]
    has_dz = case.has("plant.dead_zone")
    compensating = c["kind"] != "none"
    figs = [FigureSpec("nominal_states", "", "states"),
            FigureSpec("nominal_phase", "", "phase"),
            FigureSpec("nominal_control", "", "control")]
    if compensating:
        figs += [FigureSpec("nominal_estimates", "", "estimates"),
                 FigureSpec("nominal_omega", "", "omega")]
    out = [Study("nominal", "Nominal run of the case file", (Scenario("as in the case file"),),
                 tuple(figs), analysis=has_dz and case.m == 1)]
    if compensating and has_dz:
        out.append(Study(
            "no_compensation", "Without dead-zone compensation",
            (Scenario("(A) as in the case file"),
             Scenario("(B) no compensation", {"compensation.kind": "none"})),
            (FigureSpec("no_compensation_displacements", "", "displacements", layout="panels"),
             FigureSpec("no_compensation_control", "", "control"))))
    if case.delay > 0 and case["predictor"]["kind"] != "none":
        out.append(Study(
            "no_predictor", "Without the predictor",
            (Scenario("(A) with the predictor"),
             Scenario("(B) no predictor", {"predictor.kind": "none"})),
            (FigureSpec("no_predictor_displacements", "", "displacements", layout="panels"),)))
    if c["kind"] in ("uio", "reference15") and has_dz:
        dz = case["plant.dead_zone"]
        top = 2.0 * float(max(np.max(dz["right"]), np.max(dz["left"]), 1e-12))
        r0 = np.zeros(case.m) if c["initial_right"] is None else np.asarray(c["initial_right"])
        l0 = np.zeros(case.m) if c["initial_left"] is None else np.asarray(c["initial_left"])
        sets = [("0", np.zeros(case.m), np.zeros(case.m)), ("case file", r0, l0),
                (f"{top:g} (twice the largest true)", np.full(case.m, top), np.full(case.m, top))]
        out.append(Study(
            "initial_estimates", "Initial break-point estimates",
            tuple(Scenario(f"initial {lab}", batch={"compensation.initial_right": list(r),
                                                     "compensation.initial_left": list(l_)})
                  for lab, r, l_ in sets),
            (FigureSpec("initial_estimates_displacements", "", "displacements"),
             FigureSpec("initial_estimates_estimates", "", "estimates"))))
    return out


def studies_for(case: Case) -> list[Study]:
    """The studies of ``case``: §4.2's for the built-ins, the generic ones otherwise.

    Parameters
    ----------
    case : Case
        A built-in (loaded by name, possibly with overrides) gets the studies of its test
        case; a case file gets the nominal run and the comparisons that make sense for it.
    """
    if _is_builtin(case):
        if case.name == "case1":
            return _case1_studies()
        if case.name == "case2":
            return _case2_studies()
        if case.name == "case3":
            return _case3_studies()
        return _fix_range_kinds(_case4_studies(), {"4.46": "control", "4.48": "states"})
    return _generic_studies(case)


def _as_case(case: Case | str | Path) -> Case:
    if isinstance(case, Case):
        return case
    from receptance.cases import load_case

    return load_case(case)


def list_studies(case: Case | str | Path) -> list[str]:
    """Names of the studies of a case.

    Parameters
    ----------
    case : Case, str or Path
        A case, a built-in name or a case-file path.
    """
    return [s.name for s in studies_for(_as_case(case))]


def get_study(case: Case | str | Path, name: str) -> Study:
    """The study ``name`` of a case.

    Parameters
    ----------
    case : Case, str or Path
    name : str

    Raises
    ------
    CaseFileError
        No such study (the message lists the case's studies).
    """
    studies = studies_for(_as_case(case))
    for s in studies:
        if s.name == name:
            return s
    raise CaseFileError(f"case has no study {name!r}; its studies are "
                        f"{', '.join(s.name for s in studies)}")


# -------------------------------------------------------------------- running
def _batch_default(case: Case, key: str) -> Any:
    """The value a batch key has in ``case`` (for scenarios that do not change it)."""
    section, _, name = key.rpartition(".")
    if section == "plant.dead_zone":
        return case[section][name] if case.has(section) else np.zeros(case.m)
    if section == "compensation":
        v = case[section][name]
        return np.zeros(case.m) if v is None else v
    if section == "simulation.noise":
        return case[section][name]
    if section == "simulation":
        v = case[section][name]
        return np.zeros(case.n) if v is None else v
    return case[section][name]


def _record_every(case: Case, t_final: float) -> float:
    from receptance.build import controller_period

    Ts = controller_period(case)
    k = max(1, int(np.ceil(t_final / Ts / MAX_POINTS)))
    return k * Ts


def _oscillation(t: np.ndarray, y: np.ndarray, tail: float = 0.2) -> dict[str, Any]:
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
    m["true_right"] = _jsonable(r.true_right[0])
    m["true_left"] = _jsonable(r.true_left[0])
    m["delay_steps"] = int(r.delay_steps[0])
    if not r.diverged[0]:
        m["v_oscillation"] = [_oscillation(r.t, r.v[:, 0, i]) for i in range(r.m)]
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
    er, el = m["final_estimates"]["right"], m["final_estimates"]["left"]
    if any(abs(x) > 0 for x in list(er) + list(el)):
        est = ", ".join(f"b_r{i + 1} = {er[i]:.4g} (true {tr[i]:g}), b_l{i + 1} = {el[i]:.4g} "
                        f"(true {tl[i]:g})" for i in range(len(er)))
        parts.append(f"final estimates {est}")
    return "; ".join(parts)


def _group(case: Case, study: Study) -> list[tuple[Case, list[int], dict[str, Any]]]:
    """Scenarios with the same changes: (variant case, scenario indices, batch overrides)."""
    import json

    groups: dict[str, list[int]] = {}
    for k, sc in enumerate(study.scenarios):
        key = json.dumps(_jsonable({**study.changes, **sc.changes}), sort_keys=True)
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


def _analyses(case: Case, design: Any) -> dict[str, Any]:
    """Describing-function limit cycles of the (single) dead zone: delay-free (the
    dissertation's), and the discrete-FSP loop the controller really closes (E16)."""
    from receptance.deadzone import analyze_limit_cycles

    if case.m != 1 or not case.has("plant.dead_zone"):
        return {}
    dz = case["plant.dead_zone"]
    sys_ = case.system
    out = {"delay-free": analyze_limit_cycles(sys_, design.F, design.G, dz["right"], dz["left"],
                                              delay=case.delay, loop="delay-free")}
    p = case["predictor"]
    if p["kind"] == "discrete" and case.delay > 0:
        out["predictor"] = analyze_limit_cycles(
            sys_, design.F, design.G, dz["right"], dz["left"], delay=case.delay,
            loop="predictor", Ts=float(p["Ts"]), filter=design_filter(case))
    return out


def run_study(
    case: Case | str | Path,
    study_name: str,
    *,
    quick: bool = False,
    out_dir: str | Path | None = None,
    formats: tuple[str, ...] = ("png",),
    progress: bool = False,
) -> StudyResult:
    """Simulate one study of a case and (with ``out_dir``) draw its figures.

    Parameters
    ----------
    case : Case, str or Path
        The case (or a built-in name / path).
    study_name : str
        One of :func:`list_studies`.
    quick : bool
        Shorter horizons for a fast look (each study's ``quick_t_final``).
    out_dir : path-like, optional
        Folder for the figures (``<key>.png``); without it no figure is drawn.
    formats : tuple of str
        Figure formats (``"png"``, ``"svg"``).
    progress : bool
        Show the simulation progress bar.

    Returns
    -------
    StudyResult
        Metrics per scenario, figure paths, limit-cycle analyses.
    """
    import time

    from receptance.build import simulate_case

    t0 = time.perf_counter()
    case = _as_case(case)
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
            analyses = _analyses(derive_case(case, study.changes), design_gains(case))
        except ImportError:  # pragma: no cover - deadzone analysis not installed
            analyses = {}
    figures: list[FigureFile] = []
    if out_dir is not None:
        figures = _draw_study(case, study, done, analyses, Path(out_dir), formats)
    return StudyResult(case=case.name, name=study.name, title=study.title, claim=study.claim,
                       scenarios=done, figures=figures, analyses=analyses, horizon=horizon,
                       quick=quick, wall_time=time.perf_counter() - t0)


# ---------------------------------------------------------------------- figures
def _noise_signals(case: Case, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    from receptance.simulate import NoiseSpec

    nz = case["simulation.noise"]
    T = float(nz["sample_time"])
    count = int(np.floor(horizon / T + 1e-9)) + 1
    spec = NoiseSpec(nz["power"], T, np.int64(nz["seed"]))
    return np.arange(count) * T, spec.samples(count, 2 * case.n, 1)[:, 0, :]


def _draw_study(case: Case, study: Study, runs: list[ScenarioRun], analyses: dict[str, Any],
                out_dir: Path, formats: tuple[str, ...]) -> list[FigureFile]:
    from receptance.plots import study as ps

    units = case_units(case)
    files: list[FigureFile] = []
    for spec in study.figures:
        chosen = range(len(runs)) if spec.scenarios is None else spec.scenarios
        sel = [runs[k] for k in chosen]
        results = [r.result for r in sel]
        labels = [r.label for r in sel]
        head = f"Fig. {spec.figure}" if spec.figure else "Extra"
        title = f"{case.name} - {head}: {study.title}"
        kind = spec.kind
        fig = None
        if kind in ("states", "displacements", "velocities"):
            signals = {"states": ("x", "xdot"), "displacements": ("x",),
                       "velocities": ("xdot",)}[kind]
            fig = ps.plot_time_comparison(results, labels, signals=signals, layout=spec.layout,
                                          units=units, title=title)
        elif kind == "phase":
            fig = ps.plot_phase_portrait(results, labels, units=units, title=title)
        elif kind == "control":
            fig = ps.plot_control_effort(results, labels, units=units, title=title)
        elif kind == "estimates":
            fig = ps.plot_estimates(results, labels, units=units, title=title)
        elif kind == "omega":
            fig = ps.plot_omega(results, labels, units=units, title=title)
        elif kind == "response_control":
            fig = ps.plot_response_and_control(results[0], labels[0], units=units, title=title)
        elif kind == "control_omega":
            fig = ps.plot_control_and_omega(results[0], labels[0], units=units, title=title)
        elif kind == "noise":
            t, noise = _noise_signals(derive_case(case, study.changes), float(results[0].t[-1]))
            fig = ps.plot_noise(t, noise, units=units, title=title)
        elif kind == "nyquist" and analyses:
            fig = ps.plot_nyquist_pair(list(analyses.values()), title=title)
        elif kind == "limit_cycle" and analyses:
            fig = ps.plot_limit_cycle_run(results[0], list(analyses.values()),
                                          [f"{k} loop" for k in analyses], units=units,
                                          title=title)
        elif kind not in ("nyquist", "limit_cycle"):
            raise ValueError(f"unknown figure kind {kind!r}")
        if fig is None:
            continue
        paths = ps.save_figure(fig, out_dir / spec.key, formats=formats)
        what = "; ".join(labels) if kind not in ("nyquist", "noise") else ""
        caption = f"{head} ({case.name}, our run): {study.title}" + (f" - {what}" if what else "")
        if spec.caption:
            caption += f" ({spec.caption})"
        files.append(FigureFile(paths[0], spec.figure, caption, spec.key))
    return files


# ----------------------------------------------------------------- case summary
def _observer(case: Case) -> dict[str, Any] | None:
    from receptance.build import controller_period

    c = case["compensation"]
    if c["kind"] == "none":
        return None
    Ts = controller_period(case)
    out: dict[str, Any] = {"kind": c["kind"], "Ts": Ts, "beta": c["beta"],
                           "gain_right": c["gain_right"], "gain_left": c["gain_left"],
                           "initial_right": c["initial_right"], "initial_left": c["initial_left"]}
    if c["kind"] == "uio":
        d = case.delay / Ts
        zoh = case.system.zoh(Ts)
        whole = abs(d - round(d)) <= 1e-9 * max(1.0, d)
        out.update({"delay_steps": int(round(d)) if whole else None, "Ad": zoh.Ad,
                    "Bd": zoh.Bd, "Bd_pinv": zoh.Bd_pinv})
    return _jsonable(out)


def _appendix_c(case: Case) -> list[Any]:
    from receptance.adaptive import small_gain_check
    from receptance.build import controller_period

    c = case["compensation"]
    if c["kind"] not in ("uio", "reference15") or c["gain_right"] is None:
        return []
    Ts = controller_period(case)
    d = case.delay / Ts if c["kind"] == "uio" else 0.0
    if abs(d - round(d)) > 1e-9 * max(1.0, d):
        return []  # the observer cannot be built (the studies report why)
    d = int(round(d))
    reports = []
    for side in ("right", "left"):
        for i, g in enumerate(np.atleast_1d(c[f"gain_{side}"])):
            rep = small_gain_check(float(g), Ts, d)
            import dataclasses

            reports.append(dataclasses.replace(rep, label=f"K_{side[0]}{i + 1}"))
    return reports


def case_summary(case: Case | str | Path) -> dict[str, Any]:
    """Everything designed for a case, JSON-ready.

    Parameters
    ----------
    case : Case, str or Path
        The case (or a built-in name / path).

    Returns
    -------
    dict
        ``name``, ``description``, ``source``, ``model`` (M, C, K, B, delay, units, true
        dead zone), ``design`` (:meth:`CaseDesign.to_dict`: gains, poles, delayed-loop
        roots, FSP filter), ``observer`` (Ts, d, gains, Ad, Bd, Bd^+), ``appendix_c`` (the
        small-gain check per adaptation gain), ``limit_cycles`` (describing-function
        predictions per loop, single-input dead zones), ``printed_vs_computed`` (built-ins,
        see :func:`compare_printed`).
    """
    from receptance.errors import ReceptanceError

    case = _as_case(case)
    p = case["plant"]
    sys_ = case.system
    dz = None
    if case.has("plant.dead_zone"):
        dz = {"right": case["plant.dead_zone"]["right"], "left": case["plant.dead_zone"]["left"]}
    cd = design_case(case)
    out: dict[str, Any] = {
        "name": case.name,
        "description": case.description,
        "source": str(case.source),
        "model": {"M": sys_.M, "C": sys_.C, "K": sys_.K, "B": sys_.B, "delay": case.delay,
                  "units": p["units"], "dead_zone": dz},
        "design": cd.to_dict(),
        "observer": _observer(case),
        "appendix_c": [r.to_dict() for r in _appendix_c(case)],
    }
    try:
        out["limit_cycles"] = {k: a.to_dict() for k, a in _analyses(case, cd.design).items()}
    except (ImportError, ReceptanceError) as exc:
        out["limit_cycles"] = {"error": str(exc)}
    out["printed_vs_computed"] = compare_printed(case)
    return _jsonable(out)


# --------------------------------------------------------- printed vs computed
def _decimals(text: str) -> int:
    t = text.strip().lstrip("+-")
    return len(t.split(".")[1]) if "." in t else 0


def _row(quantity: str, printed: list[str], computed: Any, note: str = "",
         source: str = "") -> dict[str, Any]:
    """Compare computed numbers with printed ones to the printed precision (half a unit in
    the last printed digit)."""
    c = np.asarray(computed, dtype=float).ravel()
    pv = np.array([float(x) for x in printed])
    if c.size != pv.size:
        raise ValueError(f"{quantity}: {pv.size} printed values, {c.size} computed")
    tol = np.array([0.5 * 10.0 ** -_decimals(x) for x in printed]) * (1 + 1e-9) + 1e-12
    diff = np.abs(c - pv)
    digits = max(_decimals(x) for x in printed) + 2
    return {
        "quantity": quantity,
        "printed": " ".join(printed),
        "computed": " ".join(f"{v:.{digits}f}" for v in c),
        "max_abs_difference": float(np.max(diff)),
        "agree": bool(np.all(diff <= tol)),
        "note": note,
        "source": source,
    }


def _eig_parts(system: SecondOrderSystem, printed: list[tuple[str, str]]) -> np.ndarray:
    poles = system.poles
    out = []
    for re_, im_ in printed:
        target = complex(float(re_), float(im_))
        k = int(np.argmin(np.abs(poles - target)))
        out += [poles[k].real, poles[k].imag]
    return np.array(out)


def _eig_rows(case: Case, printed: list[tuple[str, str]],
              notes: dict[int, str] | None = None) -> list[dict[str, Any]]:
    """One row per printed eigenvalue pair (re, im of the upper member)."""
    notes = notes or {}
    rows = []
    for k, pair in enumerate(printed):
        rows.append(_row(f"open-loop eigenvalue pair {2 * k + 1},{2 * k + 2} (re, im)",
                         list(pair), _eig_parts(case.system, [pair]), notes.get(k, ""),
                         "SecondOrderSystem.poles"))
    return rows


def compare_printed(case: Case | str | Path, studies: dict[str, StudyResult] | None = None
                    ) -> list[dict[str, Any]]:
    """Numbers printed in §4.2 against the ones our code computes now, for a built-in case.

    Parameters
    ----------
    case : Case, str or Path
    studies : dict of StudyResult, optional
        Results by study name; with Test case IV's ``limit_cycle`` study the simulated
        limit-cycle amplitude and frequency are compared as well.

    Returns
    -------
    list of dict
        One row per quantity: ``quantity``, ``printed``, ``computed``,
        ``max_abs_difference``, ``agree`` (within half a unit of the last printed digit),
        ``note`` (the ERRATA entry that explains a difference), ``source`` (what computed
        it). Empty for a user's case.
    """
    case = _as_case(case)
    if not _is_builtin(case):
        return []
    rows: list[dict[str, Any]] = []
    d = design_gains(case)
    filt = design_filter(case)
    if case.name in ("case1", "case2"):
        rows += _eig_rows(case, [("0", "1"), ("-1", "2")])
    if case.name == "case1":
        rows.append(_row("F1 (delay-free design)", ["-2", "-2"], d.F, source="design_gains"))
        rows.append(_row("G1", ["-1", "-1"], d.G, source="design_gains"))
        d2 = design_gains(derive_case(case, {"design.delay_aware": True}))
        rows.append(_row("F2 (delay-aware design of [32], tau = 5 s)", ["-0.0103", "-0.0103"],
                         d2.F, "E25", "design_gains, design.delay_aware = true"))
        rows.append(_row("G2", ["-0.0213", "-0.0213"], d2.G, "E25", "same"))
        rows.append(_row("phi(s) numerator", ["-0.3894", "0.1503", "1"], filt.num,
                         source="design_filter"))
        rows.append(_row("phi(s) denominator (0.5 s + 1)^3, expanded",
                         ["0.125", "0.75", "1.5", "1"], filt.den, source="design_filter"))
        zoh = case.system.zoh(float(case["compensation"]["Ts"]))
        ad = ["0.9858", "0.0092", "0.0949", "0.0050", "0.0092", "0.9858", "0.0050", "0.0949",
              "-0.2746", "0.1748", "0.8960", "0.0990", "0.1748", "-0.2746", "0.0990", "0.8960"]
        rows.append(_row("Ad (Ts = 0.1 s, 16 entries by rows)", ad, zoh.Ad,
                         source="SecondOrderSystem.zoh"))
        rows.append(_row("Bd", ["0.0048", "0.00016", "0.0949", "0.0050"], zoh.Bd,
                         "E43: 0.00016 is 0.000166 truncated", "SecondOrderSystem.zoh"))
        rows.append(_row("Bd^+", ["0.5339", "0.0184", "10.4861", "0.5501"], zoh.Bd_pinv,
                         source="SecondOrderSystem.zoh"))
    elif case.name == "case2":
        rows.append(_row("F (alpha = [1 0.5])", ["-0.5714", "-0.5714", "-0.2857", "-0.2857"],
                         d.F, "E23", "design_gains"))
        rows.append(_row("G", ["-0.2857", "-0.2857", "-0.1429", "-0.1429"], d.G, "E23",
                         "design_gains"))
    elif case.name == "case3":
        e38 = ("E38: M11 = 0.00474 (printed 0.047); the other entries are rounded too, "
               "agreement 1e-4 relative")
        rows += _eig_rows(case, [("-1.0382", "38.2093"), ("-1.1966", "7.3248")],
                          {0: e38, 1: e38})
        rows.append(_row("F", ["-0.0279", "0.0297"], d.F, "E38", "design_gains"))
        rows.append(_row("G", ["1.5767", "-1.5038"], d.G,
                         "E38: 0.05 % off, rounding of the printed M, C, K", "design_gains"))
        rows.append(_row("phi(s) numerator", ["-0.0005130", "-0.02523", "1"], filt.num,
                         "E39: a2 = -0.0005103 (digits transposed)", "design_filter"))
    elif case.name == "case4":
        rows += _eig_rows(case, [("-0.8848", "8.4415"), ("0.0947", "2.5229"),
                                 ("-0.9180", "1.7660")], {2: "E40: 1.7660 is 1.7606 transposed"})
        rows.append(_row("F (sampled design, Ts = 0.1 s)", ["-40.025", "-3.9307", "-7.0637"],
                         d.F, "E19, E42: -40.0245 rounds to -40.024", "design_gains"))
        rows.append(_row("G", ["-3.8827", "7.1916", "0.5330"], d.G,
                         "E19; G1 = -3.882756 rounds to -3.8828: the text truncated it (new, "
                         "like E43)", "design_gains"))
        rows.append(_row("phi(z) numerator", ["1", "-1.273", "-0.6766", "1.011"], filt.num,
                         "E41: a = e^-0.5 (0.6065 gives -0.6776)", "design_filter"))
        rows.append(_row("phi(z) denominator", ["1", "-1.82", "1.104", "-0.2231"], filt.den,
                         "E41", "design_filter"))
        try:
            lc = _analyses(case, d)["delay-free"].limit_cycles
        except ImportError:  # pragma: no cover
            lc = []
        if lc:
            a = lc[0]
            src = "deadzone.analyze_limit_cycles (delay-free loop)"
            rows.append(_row("Nyquist crossing of -1/N(A)", ["-10.6"], [a.crossing.real],
                             "E15: exact -10.652", src))
            rows.append(_row("limit-cycle frequency [rad/s]", ["2.53"], [a.omega], source=src))
            rows.append(_row("N(A) at the crossing", ["0.094"], [a.describing_function],
                             source=src))
            rows.append(_row("DF amplitude A of v [pdl]", ["0.615"], [a.amplitude], source=src))
        if studies and "limit_cycle" in studies:
            m = studies["limit_cycle"].scenarios[0].metrics
            osc = (m.get("v_oscillation") or [{}])[0]
            if osc.get("amplitude") is not None:
                rows.append(_row("simulated steady amplitude of v [pdl] (Fig. 4.41 A)",
                                 ["0.615"], [osc["amplitude"]],
                                 "E16: the DF uses the delay-free loop; the discrete FSP loop "
                                 "(model driven by v) oscillates at a larger amplitude",
                                 "run_study(case4, 'limit_cycle')"))
            if osc.get("omega") is not None:
                rows.append(_row("simulated limit-cycle frequency [rad/s]", ["2.53"],
                                 [osc["omega"]], "E16", "run_study(case4, 'limit_cycle')"))
    return rows


# -------------------------------------------------------------- the whole run
@dataclass
class CaseRun:
    """One case of :func:`run_cases`: its summary, studies and errors."""

    name: str
    folder: str
    summary: dict[str, Any]
    studies: dict[str, StudyResult]
    errors: list[str]


@dataclass
class RunSummary:
    """What :func:`run_cases` wrote.

    Attributes
    ----------
    out_dir, report, summary : Path
        The folder, its ``report.html`` and ``summary.json``.
    figures : list of Path
        Every figure file written.
    cases : list of CaseRun
    wall_time : float
        Seconds for the whole run.
    quick : bool
    errors : list of str
        Studies that could not run (``"case: study: message"``); empty when all ran.
    """

    out_dir: Path
    report: Path
    summary: Path
    figures: list[Path]
    cases: list[CaseRun]
    wall_time: float
    quick: bool
    errors: list[str]

    @property
    def studies(self) -> int:
        """Number of studies run."""
        return sum(len(c.studies) for c in self.cases)

    def line(self) -> str:
        """The closing line of ``receptance run``."""
        errs = f", {len(self.errors)} failed" if self.errors else ""
        return (f"{len(self.cases)} case(s), {self.studies} studies{errs}, "
                f"{len(self.figures)} figures in {self.wall_time:.1f} s"
                f"{' (quick)' if self.quick else ''}; report: {self.report}")


def _folder(name: str, taken: set[str]) -> str:
    import re

    base = re.sub(r"[^A-Za-z0-9_.-]", "_", name).strip(".") or "case"
    out, k = base, 2
    while out in taken:
        out, k = f"{base}-{k}", k + 1
    taken.add(out)
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float, np.floating, np.integer)):
        return f"{float(v):.4g}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + " ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _mat(a: Any) -> str:
    a = np.atleast_2d(np.asarray(a, dtype=float))
    return "[" + "; ".join(" ".join(f"{x:.6g}" for x in row) for row in a) + "]"


def _cplx(pairs: Any) -> str:
    out = []
    for re_, im_ in pairs:
        tiny = 1e-12 * max(1.0, abs(complex(re_, im_)))
        re_ = 0.0 if abs(re_) < tiny else re_
        out.append(f"{re_:.6g}" if abs(im_) < tiny else f"{re_:.6g}{im_:+.6g}j")
    return ", ".join(out)


def _case_tables(summary: dict[str, Any]) -> list[Any]:
    from receptance.report import Table

    md = summary["model"]
    dz = md["dead_zone"]
    tables = [Table("Model (nominal; the controller sees only this)", ["quantity", "value"], [
        ["M", _mat(md["M"])], ["C", _mat(md["C"])], ["K", _mat(md["K"])], ["B", _mat(md["B"])],
        ["input delay tau [s]", md["delay"]], ["units", md["units"]],
        ["true dead zone b_r / b_l (magnitudes)",
         "none" if dz is None else f"{_fmt(dz['right'])} / {_fmt(dz['left'])}"],
    ])]
    d = summary["design"]
    rows = [["method, domain", f"{d['method']}, {d['domain']}"
             + (f", Ts = {d['Ts']:g} s" if d.get("Ts") else "")],
            ["F", _mat(d["F"])], ["G", _mat(d["G"])],
            ["moved poles", _cplx(d["moved"])], ["targets", _cplx(d["targets"])],
            ["open-loop poles", _cplx(d["open_loop_poles"])],
            ["closed-loop poles (no delay)", _cplx(d["closed_loop_poles"])],
            ["condition number, solve residual",
             f"{d['condition_number']:.3g}, {d['solve_residual']:.2g}"]]
    if "delayed_rightmost_roots" in d:
        rows.append(["rightmost roots with the delay and no predictor",
                     _cplx(d["delayed_rightmost_roots"][:4])])
    tables.append(Table("Design of F, G (v = F x' + G x)", ["quantity", "value"], rows))
    if "predictor" in d:
        f = d["predictor"]
        var = "s" if f["domain"] == "s" else "z"
        rows = [[f"phi({var}) numerator (highest power first)", _fmt(f["num"])],
                [f"phi({var}) denominator", _fmt(f["den"])],
                ["interpolation residuals", _fmt(f["residuals"]["interpolation"])]]
        if var == "s":
            rows.insert(0, ["tau_f [s], resonances [rad/s]",
                            f"{f['tau_f']:g}, {_fmt(f['resonances'])}"])
        else:
            rows.insert(0, ["a, Ts [s], delay steps", f"{f['a']:.6g}, {f['Ts']:g}, "
                                                      f"{f['delay_steps']}"])
            rows.append(["cancelled poles (z)", ", ".join(f["poles"])])
        tables.append(Table("Filtered Smith predictor filter (Appendix B)", ["quantity",
                                                                              "value"], rows))
    ob = summary["observer"]
    if ob:
        rows = [["kind, Ts [s], beta", f"{ob['kind']}, {ob['Ts']:g}, {ob['beta']:g}"],
                ["gains K_r, K_l", f"{_fmt(ob['gain_right'])}, {_fmt(ob['gain_left'])}"],
                ["initial estimates b_r, b_l",
                 f"{_fmt(ob['initial_right'])}, {_fmt(ob['initial_left'])}"]]
        if "Ad" in ob:
            rows += [["delay in samples d", _fmt(ob["delay_steps"])], ["Ad", _mat(ob["Ad"])],
                     ["Bd", _mat(ob["Bd"])], ["Bd^+", _mat(ob["Bd_pinv"])]]
        tables.append(Table("Dead-zone compensation and observer (UIO, eqs. 4.8-4.17)",
                            ["quantity", "value"], rows))
    if summary["appendix_c"]:
        tables.append(Table(
            "Appendix C check: P(z) = z^-1 / (1 - z^-1 + K Ts z^(-d-1))",
            ["gain", "K Ts", "d", "spectral radius", "P(z) stable", "||P(z)(1 - z^-1)||_inf d",
             "small-gain condition met"],
            [[r["label"], r["gain"] * r["Ts"], r["delay_steps"], r["spectral_radius"],
              r["stable"], r["norm_times_d"], r["satisfied"]] for r in summary["appendix_c"]],
            note="The small-gain condition is sufficient only (ERRATA E11); convergence is "
                 "checked in the simulations below."))
    lcs = summary.get("limit_cycles") or {}
    if lcs and "error" not in lcs:
        rows = []
        for loop, a in lcs.items():
            if not a["limit_cycles"]:
                rows.append([loop, "-", "-", "-", "-", "-", a["note"]])
            for lc in a["limit_cycles"]:
                rows.append([loop, lc["omega"], lc["amplitude"], lc["describing_function"],
                             lc["crossing"][0], lc["stable"], lc["stability_method"]])
        tables.append(Table("Predicted dead-zone limit cycles (describing function, no "
                            "compensation)", ["loop", "omega [rad/s]", "amplitude A of v",
                                              "N(A)", "crossing Re L", "stable", "how"], rows,
                            note="delay-free: the dissertation's loop L(s) = -(sF + G)H(s)B; "
                                 "predictor: the discrete FSP loop the controller closes "
                                 "(ERRATA E16)."))
    return tables


def _comparison_table(rows: list[dict[str, Any]]) -> Any:
    from receptance.report import Table

    return Table("Printed in the dissertation vs computed here (live)",
                 ["quantity", "printed", "computed", "max |difference|", "agree", "note"],
                 [[r["quantity"], r["printed"], r["computed"], r["max_abs_difference"],
                   r["agree"], r["note"]] for r in rows],
                 note="agree: within half a unit of the last printed digit. Notes name the "
                      "ERRATA entry that explains a difference.")


def _metrics_table(st: StudyResult) -> Any:
    from receptance.report import Table

    rows = []
    for s in st.scenarios:
        m = s.metrics
        tr, tl = m["time_to_2pct"]["right"], m["time_to_2pct"]["left"]
        osc = m.get("v_oscillation") or [{}]
        rows.append([
            s.label, m["diverged_at"] if m["diverged"] else "no",
            m["max_abs_x_last10"], m["rms_x_last10"], m["peak_abs_x"],
            _fmt(m["settling_time_5pct"]), _fmt(m["final_estimates"]["right"]),
            _fmt(m["final_estimates"]["left"]), f"{_fmt(tr)} / {_fmt(tl)}",
            _fmt(osc[0].get("amplitude")), m["control_effort"],
        ])
    return Table(f"Metrics ({'quick' if st.quick else 'full'} run, t = 0-{st.horizon:g} s)",
                 ["scenario", "diverged at [s]", "max |x| last 10 %", "RMS x last 10 %",
                  "peak |x|", "settling 5 % [s]", "final b_r", "final b_l",
                  "2 % reached b_r / b_l [s]", "amplitude of v1 (last 20 %)",
                  "int u_bar^2 dt"], rows)


def _report_sections(runs: list[CaseRun], root: Path) -> list[Any]:
    from receptance.report import FigureRef, Section

    sections = []
    for cr in runs:
        s = cr.summary
        children = []
        for st in cr.studies.values():
            paras = []
            if st.claim:
                paras.append(f"The dissertation: {st.claim}")
            paras += [f"Our run - {f}" for f in st.findings()]
            children.append(Section(
                title=f"{st.name}: {st.title}", paragraphs=paras, tables=[_metrics_table(st)],
                figures=[FigureRef(f.path.relative_to(root).as_posix(), f.caption)
                         for f in st.figures],
                anchor=f"{cr.folder}-{st.name}"))
        tables = _case_tables(s)
        if s["printed_vs_computed"]:
            tables.append(_comparison_table(s["printed_vs_computed"]))
        paras = [s["description"] or "(no description)", f"source: {s['source']}"]
        paras += [f"ERROR {e}" for e in cr.errors]
        sections.append(Section(title=f"{cr.name}: {s['description']}".rstrip(": "),
                                paragraphs=paras, tables=tables, children=children,
                                anchor=cr.folder))
    return sections


def run_cases(
    case_specs: Any = None,
    out_dir: str | Path = "receptance-results",
    *,
    quick: bool = False,
    progress: bool = True,
    formats: tuple[str, ...] = ("png",),
) -> RunSummary:
    """Run every study of every case; write figures, ``report.html`` and ``summary.json``.

    Parameters
    ----------
    case_specs : sequence of (Case, str or Path), optional
        Cases, built-in names or case-file paths; default (None or empty): the four
        built-ins.
    out_dir : path-like
        Output folder (created); one sub-folder of figures per case.
    quick : bool
        Shorter horizons (see :meth:`Study.horizon`).
    progress : bool
        Show a progress bar over the studies (rich).
    formats : tuple of str
        Figure formats; the report uses the first (PNG by default), e.g. ``("png", "svg")``.

    Returns
    -------
    RunSummary
        Paths of the report, the summary and the figures; ``line()`` is the closing line.

    Raises
    ------
    ReceptanceError
        A case cannot be loaded or designed (studies that fail are reported instead).
    """
    import json
    import time

    from receptance import __version__
    from receptance.cases import builtin_names
    from receptance.errors import ReceptanceError
    from receptance.report import write_report

    t0 = time.perf_counter()
    specs = list(case_specs) if case_specs else builtin_names()
    cases = [_as_case(c) for c in specs]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    taken: set[str] = set()
    plan = [(c, _folder(c.name, taken), studies_for(c)) for c in cases]
    total = sum(len(st) for _, _, st in plan)
    bar = task = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        bar = Progress(TextColumn("{task.description:<40}"), BarColumn(),
                       TextColumn("{task.completed}/{task.total} studies"), TimeElapsedColumn())
        bar.start()
        task = bar.add_task("receptance run", total=total)
    runs: list[CaseRun] = []
    figures: list[Path] = []
    errors: list[str] = []
    try:
        for case, folder, studies in plan:
            summary = case_summary(case)
            results: dict[str, StudyResult] = {}
            case_errors: list[str] = []
            for st in studies:
                if bar is not None:
                    bar.update(task, description=f"{case.name}: {st.name}")
                try:
                    res = run_study(case, st.name, quick=quick, out_dir=out / folder,
                                    formats=formats)
                except ReceptanceError as exc:
                    msg = f"{case.name}: {st.name}: {exc}"
                    case_errors.append(msg)
                    errors.append(msg)
                else:
                    results[st.name] = res
                    for f in res.figures:
                        figures += [f.path.with_suffix(f".{fmt}") for fmt in formats]
                if bar is not None:
                    bar.advance(task)
            if _is_builtin(case) and "limit_cycle" in results:
                summary["printed_vs_computed"] = _jsonable(compare_printed(case, results))
            runs.append(CaseRun(case.name, folder, summary, results, case_errors))
    finally:
        if bar is not None:
            bar.stop()
    wall = time.perf_counter() - t0
    report = write_report(
        out / "report.html", "receptance: Chapter 4 test cases, end to end",
        _report_sections(runs, out),
        intro=(f"{len(runs)} case(s), {'quick' if quick else 'full'} run, "
               f"{wall:.1f} s of computation. Every number below was computed by receptance "
               f"{__version__} for this report; 'printed' values are quoted from Duarte (2022) "
               "and compared with them."))
    data = {
        "generator": f"receptance {__version__}",
        "quick": quick,
        "wall_time_s": wall,
        "errors": errors,
        "cases": {cr.folder: {"summary": cr.summary, "errors": cr.errors,
                              "studies": {k: v.to_dict(out) for k, v in cr.studies.items()}}
                  for cr in runs},
    }
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(_jsonable(data), indent=1) + "\n", encoding="utf-8")
    return RunSummary(out_dir=out, report=report, summary=summary_path, figures=figures,
                      cases=runs, wall_time=time.perf_counter() - t0, quick=quick,
                      errors=errors)
