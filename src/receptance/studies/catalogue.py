"""The study catalogue: the scenarios of each Chapter-4 study of the built-in cases (and the
generic studies of a user's case), with the figures that show them.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError
from receptance.studies.cases import Case, load_case
from receptance.studies.units import is_builtin

__all__ = [
    "FREQUENCY_FIGURES",
    "MAX_POINTS",
    "REFERENCES",
    "FigureSpec",
    "Scenario",
    "Study",
    "as_case",
    "derive_case",
    "figure_stem",
    "get_study",
    "list_studies",
    "studies_for",
]


# =====================================================================================
# Studies: scenarios of a case, simulated in batches, with the figures that show them
# =====================================================================================

#: Most recorded instants per run (the recording period is a whole multiple of ``Ts``).
MAX_POINTS = 12000

#: The works of the dissertation's bibliography a study compares with, by its reference
#: number: titles and legends name them in words, the captions cite them.
REFERENCES = {
    "15": "the adaptive dead-zone compensation that measures the dead-zone output u_bar",
    "32": "the delay-aware receptance pole placement (gains F2, G2 designed for the delay)",
}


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
        Values of :data:`receptance.studies.build.BATCH_KEYS` for this scenario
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
        ``"control_omega"``, ``"noise"``, ``"nyquist"``, ``"limit_cycle"``; the frequency
        views of the case's design ``"bode_open_loop"``, ``"bode_sensitivity"``,
        ``"bode_receptance"``, ``"bode_filter"`` (:data:`FREQUENCY_FIGURES`).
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
    cites : tuple of str
        Numbers of the dissertation's references (:data:`REFERENCES`) the study compares
        with; its title and labels say them in words, the figure captions cite them.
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
    cites: tuple[str, ...] = ()

    def citation(self) -> str:
        """``"[15]: ...; [32]: ... (references of Duarte, 2022)"``, or ``""`` when none."""
        if not self.cites:
            return ""
        return "; ".join(f"[{c}]: {REFERENCES[c]}" for c in self.cites) + \
            " (references of Duarte, 2022)"

    def horizon(self, case: Case, quick: bool) -> float:
        """The horizon [s] of a full or quick run of this study on ``case``."""
        full = float(case.simulation.t_final) if self.t_final is None else self.t_final
        if not quick:
            return full
        q = full / 4 if self.quick_t_final is None else self.quick_t_final
        return min(full, q)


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
            "compensation_no_delay", "UIO against the measured-u_bar adaptive scheme, no delay",
            (Scenario("(A) UIO", {"compensation.kind": "uio"}),
             Scenario("(B) measured-u_bar scheme", {"compensation.kind": "reference15"})),
            (FigureSpec("fig4_03", "4.3", "displacements", layout="panels"),
             FigureSpec("compensation_no_delay_estimates", "", "estimates",
                        caption="our addition: the estimates of both schemes")),
            claim="Fig. 4.3: both adaptive schemes mitigate the dead-zone effect.",
            changes=no_delay, t_final=200.0, quick_t_final=100.0, cites=("15",)),
        Study(
            "delay_no_compensation", "Delay tau = 5 s without delay compensation",
            (Scenario("F1, G1, no predictor, no dead zone"),),
            (FigureSpec("fig4_04", "4.4", "states"),),
            claim="Fig. 4.4: unstable because of the delay.",
            changes={"predictor.kind": "none", "compensation.kind": "none",
                     "plant.dead_zone": None},
            t_final=100.0, quick_t_final=100.0),
        Study(
            "delay_aware_vs_fsp",
            "Delay-aware gains F2, G2 against the FSP, both with the measured-u_bar scheme",
            (Scenario("(A) delay-aware F2, G2 + measured-u_bar scheme", delay_aware),
             Scenario("(B) FSP + measured-u_bar scheme", {}),
             Scenario("(C) delay-aware F2, G2, initial estimates = true", delay_aware, exact),
             Scenario("(D) FSP, initial estimates = true", {}, exact)),
            (FigureSpec("fig4_05", "4.5", "displacements", scenarios=(0, 1), layout="panels"),
             FigureSpec("delay_aware_vs_fsp_exact", "", "displacements", scenarios=(2, 3),
                        layout="panels",
                        caption="our addition: both started from the true break points, so "
                                "that the adaptation transient does not mask the slow mode "
                                "of the delay-aware design")),
            claim="Fig. 4.5: the delay-dependent design degrades the response; the FSP keeps "
                  "the delay-free poles.",
            changes={"compensation.kind": "reference15"}, quick_t_final=100.0,
            cites=("32", "15")),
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

    out = []
    for st in studies:
        figs = tuple(dataclasses.replace(f, kind=kinds.get(f.figure, f.kind)) for f in st.figures)
        out.append(dataclasses.replace(st, figures=figs))
    return out


def _generic_studies(case: Case) -> list[Study]:
    """The studies that make sense for a user's case."""
    c = case.compensation
    dz = case.plant.dead_zone
    has_dz = dz is not None
    compensating = c.kind != "none"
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
    if case.delay > 0 and case.predictor.kind != "none":
        out.append(Study(
            "no_predictor", "Without the predictor",
            (Scenario("(A) with the predictor"),
             Scenario("(B) no predictor", {"predictor.kind": "none"})),
            (FigureSpec("no_predictor_displacements", "", "displacements", layout="panels"),)))
    if c.kind in ("uio", "reference15") and dz is not None:
        top = 2.0 * float(max(np.max(dz.right), np.max(dz.left), 1e-12))
        r0 = np.zeros(case.m) if c.initial_right is None else np.asarray(c.initial_right)
        l0 = np.zeros(case.m) if c.initial_left is None else np.asarray(c.initial_left)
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
    if is_builtin(case):
        if case.name == "case1":
            out = _case1_studies()
        elif case.name == "case2":
            out = _case2_studies()
        elif case.name == "case3":
            out = _case3_studies()
        else:
            out = _fix_range_kinds(_case4_studies(), {"4.46": "control", "4.48": "states"})
    else:
        out = _generic_studies(case)
    return _with_frequency_views(out + _actuator_studies(case), case)


def _actuator_studies(case: Case) -> list[Study]:
    """Issue 14: the case's saturation / backlash, predicted beside simulated cycles."""
    if case.plant.saturation is None and case.plant.backlash is None:
        return []
    scen = [Scenario("(A) as in the case file")]
    if case.compensation.kind != "none":
        scen.append(Scenario("(B) no compensation", {"compensation.kind": "none"}))
    return [Study(
        "actuator_chain", "Beyond the dissertation: the actuator's saturation and backlash",
        tuple(scen),
        (FigureSpec("actuator_chain_limit_cycle", "", "actuator_limit_cycle",
                    scenarios=(len(scen) - 1,),
                    caption="our addition (issue 14): harmonic balance of the uncompensated "
                            "loop with the case's actuator chain, beside the simulated v"),
         FigureSpec("actuator_chain_displacements", "", "displacements", layout="panels"),
         FigureSpec("actuator_chain_describing_function", "", "actuator_describing_function",
                    caption="our addition (issue 14): describing function of the chain")))]


#: The frequency views drawn for every case (the design's loops, not a study's runs).
FREQUENCY_FIGURES = (
    FigureSpec("open_loop_bode", "", "bode_open_loop",
               caption="our addition: the loop at the plant input of the case's design, "
                       "delay-free, delayed and with the predictor; margins in the legend"),
    FigureSpec("sensitivity_bode", "", "bode_sensitivity",
               caption="our addition: |S| and |T| of the same loops"),
)
#: The study of each built-in case its frequency views go with (the delay's effect).
_FREQUENCY_HOME = {"case1": "delay_no_compensation", "case3": "no_excitation",
                   "case4": "limit_cycle"}


def _with_frequency_views(studies: list[Study], case: Case) -> list[Study]:
    """Append :data:`FREQUENCY_FIGURES` to the study that shows the delay's effect."""
    home = _FREQUENCY_HOME.get(case.name, "nominal") if is_builtin(case) else "nominal"
    return [dataclasses.replace(st, figures=st.figures + FREQUENCY_FIGURES)
            if st.name == home else st for st in studies]


def as_case(case: Case | str | Path) -> Case:
    """A :class:`Case` as it is, or loaded from a built-in name or a case-file path."""
    if isinstance(case, Case):
        return case

    return load_case(case)


def list_studies(case: Case | str | Path) -> list[str]:
    """Names of the studies of a case.

    Parameters
    ----------
    case : Case, str or Path
        A case, a built-in name or a case-file path.
    """
    return [s.name for s in studies_for(as_case(case))]


def figure_stem(study: Study, spec: FigureSpec) -> str:
    """The descriptive file name (no suffix) of a figure of ``study``.

    ``<study>_<kind>``, e.g. ``initial_estimates_velocities`` (Fig. 4.7), with the swept
    parameter appended where the study draws one kind several times
    (``model_error_ranges_displacements_alpha_tau``, Fig. 4.15); an extra figure (no
    dissertation number) keeps its key, which already says what it is. The pipeline also
    writes the figure under its key (``fig4_07``) as an alias.

    Parameters
    ----------
    study : Study
    spec : FigureSpec
        One of ``study.figures``.

    Returns
    -------
    str
    """
    if not spec.figure:
        return spec.key
    stem = study.name if study.name.endswith(spec.kind) else f"{study.name}_{spec.kind}"
    if sum(1 for f in study.figures if f.figure and f.kind == spec.kind) > 1:
        chosen = range(len(study.scenarios)) if spec.scenarios is None else spec.scenarios
        label = study.scenarios[next(iter(chosen))].label
        # the parameters set, without their value: "alpha_M = alpha_C = -0.25" -> both
        head = re.split(r"\s*=\s*[-+]?[0-9.]", re.sub(r"^\([A-Z]\)\s*", "", label))[0]
        stem += "_" + re.sub(r"[^a-z0-9]+", "_", head.lower()).strip("_")
    return stem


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
    studies = studies_for(as_case(case))
    for s in studies:
        if s.name == name:
            return s
    raise CaseFileError(f"case has no study {name!r}; its studies are "
                        f"{', '.join(s.name for s in studies)}")
