"""Dead zone: the nonlinearity, its inverses, describing functions, loops and limit cycles.

This package covers section 2.2 (eqs. 2.33-2.39), Chapter 3 (eqs. 3.2-3.4), Appendix A and
the describing-function analysis of Test case IV (section 4.2.4) of the dissertation, with the
corrections of ERRATA E3, E5-E8 and E12-E16. Every public name is importable from here
(``from receptance.control.nonlinear import analyze_limit_cycles``).

Conventions
-----------
* Break points are non-negative **magnitudes** per input: ``right = b_r >= 0`` and
  ``left = b_l >= 0``; the dead band is ``-b_l <= u <= b_r`` (eq. 2.33, ERRATA E3).
* The virtual control is ``v = F x' + G x`` (positive feedback sign). The loop seen by the
  dead zone is written so that harmonic balance reads ``N(A) L(j omega) = -1`` (eq. 2.38);
  for the delay-free receptance loop ``L(j omega) = -(j omega F + G) H(j omega) B`` (eq. 2.39).
* ``A`` is the amplitude of the sinusoid at the dead-zone **input** (the signal ``v``),
  ``omega`` is in rad/s, also for sampled loops (``z = exp(j omega Ts)``).

Layout (each module imports only those above it)
------------------------------------------------
:mod:`~receptance.control.nonlinear.describing`
    :func:`describing_function` (2.37 and its asymmetric form),
    :func:`dead_zone_harmonics` (closed form with a bias),
    :func:`first_harmonic` (numerical Fourier integral, any static map),
    :func:`negative_inverse_describing_function`,
    ``DeadZoneNonlinearity`` (python-control subclass, imported lazily)
:mod:`~receptance.control.nonlinear.actuators`
    :func:`saturation`, :class:`Saturation`, :func:`backlash`, :class:`Backlash` (play
    operator), :class:`DeadZoneSchedule` (drifting break points) -- issue 14
:mod:`~receptance.control.nonlinear.chains`
    :class:`ActuatorChain` (dead zone -> saturation -> backlash, its harmonics),
    :func:`saturation_describing_function`, :func:`backlash_describing_function`,
    :func:`predict_chain_limit_cycles` (complex harmonic balance, every loop kind) -- issue 14
:mod:`~receptance.control.nonlinear.cfsp_loop`
    :func:`continuous_predictor_loop` (the continuous FSP's loop, model driven by ``v``)
:mod:`~receptance.control.nonlinear.deadzone`
    :func:`dead_zone`, :class:`DeadZone`; :func:`exact_inverse` (3.2),
    :func:`smooth_inverse` (3.3-3.4), :func:`compensation_error`,
    :func:`compensation_error_bound`
:mod:`~receptance.control.nonlinear.loops`
    :class:`Loop`, :func:`delay_free_loop`, :func:`sampled_loop`,
    :func:`predictor_loop` (ERRATA E16), :func:`loop_from_callable`,
    :func:`nyquist_unstable_count`
:mod:`~receptance.control.nonlinear.limit_cycles`
    :func:`predict_limit_cycles`, :func:`analyze_limit_cycles`,
    :class:`LimitCycle`, :class:`LimitCycleAnalysis`
"""

from __future__ import annotations

from typing import Any

from receptance.control.nonlinear import describing as _describing
from receptance.control.nonlinear.actuators import (
    Backlash,
    DeadZoneSchedule,
    Saturation,
    backlash,
    saturation,
)
from receptance.control.nonlinear.cfsp_loop import continuous_predictor_loop
from receptance.control.nonlinear.chains import (
    ActuatorChain,
    ChainLimitCycle,
    ChainLimitCycles,
    backlash_describing_function,
    predict_chain_limit_cycles,
    saturation_describing_function,
)
from receptance.control.nonlinear.deadzone import (
    CompensationErrorBound,
    DeadZone,
    compensation_error,
    compensation_error_bound,
    dead_zone,
    exact_inverse,
    smooth_inverse,
)
from receptance.control.nonlinear.describing import (
    FirstHarmonic,
    dead_zone_harmonics,
    describing_function,
    first_harmonic,
    negative_inverse_describing_function,
)
from receptance.control.nonlinear.limit_cycles import (
    LOOP_KINDS,
    LimitCycle,
    LimitCycleAnalysis,
    analyze_limit_cycles,
    predict_limit_cycles,
)
from receptance.control.nonlinear.loops import (
    Loop,
    delay_free_loop,
    loop_from_callable,
    nyquist_unstable_count,
    predictor_loop,
    sampled_loop,
)

__all__ = [
    "ActuatorChain",
    "Backlash",
    "ChainLimitCycle",
    "ChainLimitCycles",
    "CompensationErrorBound",
    "DeadZone",
    "DeadZoneNonlinearity",  # noqa: F822 - built lazily by __getattr__
    "DeadZoneSchedule",
    "FirstHarmonic",
    "LimitCycle",
    "LimitCycleAnalysis",
    "Loop",
    "LOOP_KINDS",
    "Saturation",
    "analyze_limit_cycles",
    "backlash",
    "backlash_describing_function",
    "compensation_error",
    "compensation_error_bound",
    "continuous_predictor_loop",
    "dead_zone",
    "dead_zone_harmonics",
    "delay_free_loop",
    "describing_function",
    "exact_inverse",
    "first_harmonic",
    "loop_from_callable",
    "negative_inverse_describing_function",
    "nyquist_unstable_count",
    "predict_chain_limit_cycles",
    "predict_limit_cycles",
    "predictor_loop",
    "sampled_loop",
    "saturation",
    "saturation_describing_function",
    "smooth_inverse",
]


def __getattr__(name: str) -> Any:
    """``DeadZoneNonlinearity``: built on first access by :mod:`.describing` (PEP 562)."""
    if name == "DeadZoneNonlinearity":
        return _describing.DeadZoneNonlinearity
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
