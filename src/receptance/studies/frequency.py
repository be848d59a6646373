"""The frequency views of a case (``receptance bode``): receptance, loops, S and T, filter.

:func:`case_frequency` evaluates, on one grid, the model's receptance ``H(jw)`` and the loop
broken at the plant input in up to three forms: delay-free (the design's ideal loop),
delayed without predictor, and with the case's predictor (continuous FSP with its model
``H_delta``, or the discrete FSP), each with ``S``, ``T`` and its margins, plus the
predictor's filter. A sampled design (``design.domain = "sampled"``) or a discrete
predictor gives sampled loops (ZOH at ``Ts``, up to ``pi / Ts``). The figures are drawn
by :mod:`receptance.plots.bode` (``plot_case_frequency(view, kind)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from receptance.control import frequency as fr
from receptance.errors import CaseFileError, DesignError
from receptance.studies.cases import Case
from receptance.studies.design import design_filter, design_gains, realised_delay
from receptance.studies.units import case_units

__all__ = ["LOOPS", "CaseFrequency", "LoopView", "case_frequency"]

#: The loops a case can show, in drawing order.
LOOPS = ("delay-free", "delayed", "predictor")


@dataclass(frozen=True)
class LoopView:
    """One loop of a case: ``L``, ``S``, ``T`` and the margins of each input.

    Attributes
    ----------
    name : str
        ``"delay-free"``, ``"delayed"`` or ``"predictor"``.
    loop, S, T : FrequencyResponse
    margins : list of Margins
        One per input (loop at a time when there are several).
    stable : bool or None
        Whether the closed loop is stable.
    basis : str
        How ``stable`` was decided.
    """

    name: str
    loop: fr.FrequencyResponse
    S: fr.FrequencyResponse
    T: fr.FrequencyResponse
    margins: list[fr.Margins]
    stable: bool | None
    basis: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: label, stability, margins per input (no curves)."""
        return {"label": self.loop.label, "closed_loop_stable": self.stable,
                "stability_basis": self.basis,
                "margins": [m.to_dict() for m in self.margins]}


@dataclass(frozen=True)
class CaseFrequency:
    """The frequency views of a case (:func:`case_frequency`).

    Attributes
    ----------
    case : str
        Its name.
    receptance : FrequencyResponse
        ``H(jw)`` of the controller's model, shape (F, n, n).
    loops : dict
        Name -> :class:`LoopView`, in the order of :data:`LOOPS`.
    filter : tuple of FrequencyResponse or None
        ``phi`` and ``1 - phi e^{-s tau}`` of the predictor (None without one).
    Ts : float or None
        Sample time of the loops when sampled.
    delay : float
        The case's input delay [s].
    units : Units
    notes : list of str
        What the reader should know (a delay rounded to whole samples, loop-at-a-time).
    """

    case: str
    receptance: fr.FrequencyResponse
    loops: dict[str, LoopView]
    filter: tuple[fr.FrequencyResponse, fr.FrequencyResponse] | None
    Ts: float | None
    delay: float
    units: Any = None
    notes: list[str] = field(default_factory=list)

    def plot(self, kind: str = "open_loop", *, path: Any = None, **kwargs: Any) -> Any:
        """One of the case's frequency figures (what ``receptance bode --figure`` draws).

        The drawing code is :func:`receptance.plots.bode.plot_case_frequency`, imported here
        so that importing this module does not import matplotlib.

        Parameters
        ----------
        kind : str
            ``"receptance"``, ``"open_loop"``, ``"sensitivity"``, ``"filter"`` or
            ``"nyquist"`` (the keys of ``receptance.plots.bode.FREQUENCY_FIGURES``).
        path : path-like, optional
            Also save the figure there (format from the suffix).
        **kwargs
            Passed to the drawer (``title``; ``input_index`` for the loop figures).

        Returns
        -------
        matplotlib.figure.Figure or None
            None for ``"filter"`` without a predictor.

        Raises
        ------
        ValueError
            An unknown kind (the message lists the known ones).
        """
        from receptance.plots.bode import plot_case_frequency

        fig = plot_case_frequency(self, kind, **kwargs)
        if fig is not None and path is not None:
            fig.savefig(path)
        return fig

    def to_dict(self, *, curves: bool = False) -> dict[str, Any]:
        """JSON-ready: margins and stability per loop; the curves too when ``curves``."""
        out: dict[str, Any] = {
            "case": self.case, "delay_s": self.delay, "Ts": self.Ts,
            "omega_range_rad_s": [float(self.receptance.omega[0]),
                                  float(self.receptance.omega[-1])],
            "loops": {k: v.to_dict() for k, v in self.loops.items()},
            "notes": list(self.notes),
        }
        if curves:
            out["curves"] = {"H": self.receptance.to_dict(),
                             **{f"{k}: {r.name}": r.to_dict() for k, v in self.loops.items()
                                for r in (v.loop, v.S, v.T)}}
            if self.filter is not None:
                out["curves"].update({r.name: r.to_dict() for r in self.filter})
        return out


def _receptance_unit(units: Any, n: int) -> str:
    dofs = {units.x(i) for i in range(n)}
    if len(dofs) == 1 and "" not in dofs and units.control:
        return f"{dofs.pop()}/{units.control}"
    return ""


def case_frequency(
    case: Case,
    *,
    loops: tuple[str, ...] | list[str] | None = None,
    lo: float | None = None,
    hi: float | None = None,
    points: int = 1200,
) -> CaseFrequency:
    """Evaluate the frequency views of ``case`` on one grid.

    Parameters
    ----------
    case : Case
    loops : sequence of str, optional
        Which of :data:`LOOPS` to evaluate (default: those that exist for the case: the
        delayed and predictor loops need a delay, the predictor loop a predictor).
    lo, hi : float, optional
        Band [rad/s] (default: a decade below the lowest and above the highest natural
        frequency; at most ``pi / Ts`` for sampled loops).
    points : int
        Log-spaced points (the grid is refined at lightly damped modes).

    Returns
    -------
    CaseFrequency

    Raises
    ------
    CaseFileError
        An unknown loop name, or a loop the case does not have.
    """
    system = case.controller_model
    d = design_gains(case)
    p = case.predictor
    has_pred = p.kind != "none" and case.delay > 0
    # a continuous FSP beside a sampled design: the loop would mix s and z; not drawn
    mixed = has_pred and p.kind == "continuous" and d.domain == "sampled"
    available = [k for k in LOOPS if k == "delay-free" or (case.delay > 0 and
                 (k == "delayed" or (has_pred and not mixed)))]
    chosen = list(available if loops is None else loops)
    for k in chosen:
        if k not in LOOPS:
            raise CaseFileError(f"unknown loop {k!r}; choose from {', '.join(LOOPS)}")
        if k not in available:
            why = ("no delay" if case.delay == 0 else
                   "a continuous predictor with a sampled design: set predictor.kind = "
                   "'discrete' or design.domain = 'continuous'" if mixed else
                   "no predictor ([predictor] kind = 'none')")
            raise CaseFileError(f"case {case.name!r} has no {k} loop ({why}); choose from "
                                f"{', '.join(available)}")
    Ts = None
    if d.domain == "sampled" and d.Ts is not None:
        Ts = float(d.Ts)
    elif has_pred and p.kind == "discrete":
        Ts = float(p.Ts)
    units = case_units(case)
    notes: list[str] = []
    if mixed:
        notes.append("no predictor loop: the continuous predictor and the sampled design "
                     "would mix s and z")
        has_pred = False
    tau = float(case.delay)
    if Ts is not None:
        tau_l = realised_delay(case, Ts)
        if tau_l != tau:
            notes.append(f"the delay {tau:g} s is taken as {tau_l:g} s, whole samples of "
                         f"Ts = {Ts:g} s")
        tau = tau_l
    w = fr.frequency_grid(system, Ts=Ts, delay=tau, lo=lo, hi=hi, points=points)
    H = fr.receptance_response(system, w, unit=_receptance_unit(units, case.n))
    views: dict[str, LoopView] = {}
    filt = design_filter(case) if has_pred else None
    for k in (k for k in LOOPS if k in chosen):
        if k == "predictor":
            model = None
            if p.kind == "continuous" and p.delta:
                model = system.with_changes(delta=float(p.delta))
            ptau = realised_delay(case, float(case.simulation.step)) if Ts is None else tau
            L = fr.predictor_open_loop(system, d.F, d.G, w, delay=ptau, filt=filt,
                                       model=model, Ts=Ts,
                                       label=f"{'discrete' if Ts else 'continuous'} FSP, "
                                             f"delay {ptau:g} s")
            stable = fr.closed_loop_stable(system, d.F, d.G, Ts=Ts)
            basis = ("nominal FSP: the closed loop has the delay-free poles and the "
                     "filter's (model = plant" +
                     (f" up to the predictor's added damping delta = {p.delta:g})"
                      if model is not None else ")"))
        else:
            kt = 0.0 if k == "delay-free" else tau
            L = fr.open_loop(system, d.F, d.G, w, delay=kt, Ts=Ts)
            basis = ("eigenvalues" if kt == 0 else
                     "rightmost root of the delay equation" if Ts is None else
                     "eigenvalues with the delay line")
            try:
                stable: bool | None = fr.closed_loop_stable(system, d.F, d.G, delay=kt, Ts=Ts)
            except DesignError as exc:
                stable, basis = None, f"not decided: {exc}"
        S, T = fr.sensitivities(L)
        ms = [fr.margins(fr.loop_at_a_time(L, i), closed_loop_stable=stable)
              for i in range(case.m)]
        views[k] = LoopView(k, L, S, T, ms, stable, basis)
    ftr = None
    if filt is not None:
        ftr = fr.filter_response(filt, w)
    if case.m > 1:
        notes.append("margins are loop-at-a-time: one input broken, the others closed")
    return CaseFrequency(case.name, H, views, ftr, Ts, float(case.delay), units, notes)
