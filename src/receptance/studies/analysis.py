"""Limit-cycle analysis of a case (floor 4): the case's gains, dead zone and loop.

``receptance analyze CASE`` calls :func:`analyze_case`.
"""

from __future__ import annotations

from typing import Any

from receptance.control.nonlinear import LOOP_KINDS, LimitCycleAnalysis, analyze_limit_cycles
from receptance.errors import CaseFileError
from receptance.studies.cases import Case
from receptance.studies.design import design_filter, design_gains

__all__ = ["LOOP_KINDS", "analyze_case"]


def analyze_case(case: Case, loop: str = "delay-free", input_index: int = 0) -> LimitCycleAnalysis:
    """Predict the dead-zone limit cycles of ``case`` by harmonic balance.

    Parameters
    ----------
    case : Case
        Needs ``[plant.dead_zone]`` (the true dead zone, uncompensated).
    loop : {"delay-free", "delayed", "sampled", "predictor"}
        ``"delay-free"`` is the dissertation's analysis (eq. 2.39); ``"predictor"`` is the
        loop that runs with the discrete FSP (ERRATA E16), which needs
        ``predictor.kind = "discrete"``; ``"sampled"`` uses ``design.Ts`` or ``compensation.Ts``.
    input_index : int
        Which input's dead zone is analysed (the others are taken as linear).
    """
    from receptance.studies.cases.loader import require_case

    case = require_case(case)
    if loop not in LOOP_KINDS:
        raise CaseFileError(f"loop must be one of {', '.join(LOOP_KINDS)}, got {loop!r}")
    dz = case.plant.dead_zone
    if dz is None:
        raise CaseFileError("the case has no [plant.dead_zone]: there is no dead zone to analyse")
    design = design_gains(case)
    kwargs: dict[str, Any] = {}
    if loop == "predictor":
        if case.predictor.kind != "discrete":
            raise CaseFileError(
                "--loop predictor analyses the discrete FSP loop; this case's predictor is "
                f"{case.predictor.kind!r}: use --loop delay-free or delayed"
            )
        filt = design_filter(case)
        kwargs.update(Ts=float(case.predictor.Ts), filter=filt)
    elif loop == "sampled":
        Ts = case.design.Ts or case.compensation.Ts or case.predictor.Ts
        if Ts is None:
            raise CaseFileError("--loop sampled needs a sample time (design.Ts or compensation.Ts)")
        kwargs.update(Ts=float(Ts))
    return analyze_limit_cycles(
        case.system,
        design.F,
        design.G,
        dz.right,
        dz.left,
        delay=case.delay,
        loop=loop,
        input_index=input_index,
        **kwargs,
    )
