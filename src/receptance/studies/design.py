"""The design of a case: gains ``F``, ``G`` (partial or full assignment), the predictor's
filter, the delayed-loop roots (:func:`design_case`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.control import predictor as pr
from receptance.control.assign import Design, full_assignment, partial_assignment
from receptance.control.roots import (
    DelayedRoot,
    closed_loop_poles,
    delayed_loop_roots,
    sampled_closed_loop_poles,
)
from receptance.errors import CaseFileError, DesignError
from receptance.models.system import SecondOrderSystem
from receptance.studies.cases import Case

__all__ = [
    "CaseDesign",
    "design_case",
    "design_filter",
    "design_gains",
    "realised_delay",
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
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    sys_ = case.design_model if system is None else system
    d = case.design
    delay = case.delay if d.delay_aware else 0.0
    method = d.method
    if method == "given":
        F = np.array(d.F, dtype=float)
        G = np.array(d.G, dtype=float)
        return Design(
            F=F,
            G=G,
            method="given",
            domain=d.domain,
            targets=np.zeros(0, dtype=complex),
            moved=np.zeros(0, dtype=complex),
            kept=np.zeros(0, dtype=complex),
            delay=0.0,
            Ts=d.Ts if d.domain == "sampled" else None,
        )
    if method == "full":
        if d.domain == "sampled":
            raise CaseFileError(
                "design.method = 'full' is continuous-time only; use domain = 'continuous' "
                "or a partial sampled design"
            )
        return full_assignment(sys_, d.poles, alpha=d.alpha, delay=delay)
    move = d.move
    if case.measured_model is not None and system is None:
        move = _snap_to_poles(move, sys_.eig().values)
    return partial_assignment(
        sys_,
        move,
        d.to,
        alpha=d.alpha,
        delay=delay,
        domain=d.domain,
        Ts=d.Ts,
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


def realised_delay(case: Case, step: float) -> float:
    """The nominal delay as a block of the controller realises it: whole steps of ``step``.

    The controller's delay lines count whole steps (the continuous FSP's of ``h``, the
    discrete FSP's and the UIO's of ``Ts``), so a nominal delay that is not a multiple of
    the block's step is rounded to the nearest one (half a step at most; the true plant
    keeps the exact delay, so the difference acts as a delay error ``alpha_tau``).

    Parameters
    ----------
    case : Case
    step : float
        The block's step [s].

    Returns
    -------
    float
        ``round(delay / step) * step`` [s] (the delay itself when it is a multiple).
    """
    tau = float(case.delay)
    if not math.isfinite(tau / step):
        raise CaseFileError(f"plant.delay = {tau:.6g} s is beyond any count of {step:g} s steps "
                            "(the ratio overflows); give a realistic delay")
    steps = round(tau / step)
    if abs(tau / step - steps) < 1e-9 * max(1.0, abs(tau / step)):
        return tau
    return steps * float(step)


def design_filter(case: Case, system: Any = None, h: float | None = None) -> Any:
    """The FSP filter of ``[predictor]``: ``phi(s)`` (Appendix B.1), ``phi(z)`` (B.2), or None.

    The discrete filter cancels every plant pole with ``Re >= 0`` (mapped to ``exp(lambda Ts)``).
    Both are designed for the delay the predictor realises (:func:`realised_delay`).

    Parameters
    ----------
    case : Case
    system : ReceptanceModel, optional
        The model the filter cancels poles of (default: the case's design model).
    h : float, optional
        The continuous FSP's step (default ``simulation.step``): its delay line realises
        whole steps of ``h`` (the discrete FSP's: of ``predictor.Ts``).
    """
    p = case.predictor
    model = case.design_model if system is None else system
    if p.kind == "continuous":
        h = float(case.simulation.step) if h is None else float(h)
        return pr.design_continuous_filter(realised_delay(case, h), p.tau_f, p.resonances)
    if p.kind == "discrete":
        Ts = float(p.Ts)
        steps = pr.delay_steps(realised_delay(case, Ts), Ts, "plant.delay", "predictor.Ts")
        return pr.design_discrete_filter(pr.poles_to_cancel(model, Ts), steps, p.a, Ts=Ts)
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
        if self.design.method == "given":  # strict JSON: null with the reason, never NaN
            out["condition_number"] = out["solve_residual"] = None
            out["no_design_system"] = "design.method = 'given': the gains were not solved for"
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

    The gains are :func:`design_gains` ``(case)``, the ones the controller runs (so
    ``receptance design``, ``simulate``, ``run`` and ``sweep`` agree). They are designed from
    :attr:`Case.design_model`: the model identified from ``plant.frf`` when the case has one
    (its ``M, C, K``, if given as well, are the true plant only), else the plant. The poles
    are checked on that model's ``M, C, K`` (:attr:`Case.controller_model`); with both
    ``plant.frf`` and ``M, C, K``, ``extras["true_plant"]`` gives the closed loop on the
    true plant as well.

    Parameters
    ----------
    case : Case
    roots : int
        How many rightmost delayed-loop roots to report.
    """
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    system = case.controller_model
    design = design_gains(case)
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
    measured = case.measured_model is not None
    extras: dict[str, Any] = {"design_model": "plant.frf" if measured else "plant"}
    if measured and case.plant.M is not None:
        true = case.system
        extras["true_plant"] = {
            "open_loop_poles": _pairs(true.poles),
            "closed_loop_poles": _pairs(closed_loop_poles(true, design.F, design.G)),
        }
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
