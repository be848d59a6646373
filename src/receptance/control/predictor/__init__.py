"""Filtered Smith predictors (FSP) from receptances: filter design and runtime.

Every public name is importable from here (``from receptance.control.predictor import
ContinuousFSP``). Sign convention: ``v = F x_f' + G x_f`` (closed loop ``M s^2 + (C - B F) s
+ (K - B G)``), ``xi = [x; x']``.

Layout (each module imports only those above it)
------------------------------------------------
:mod:`~receptance.control.predictor.filters`
    Design (pure functions, Appendix B with ERRATA E31-E37):
    :func:`design_continuous_filter` (B.1-B.6), :func:`design_discrete_filter`
    (B.7-B.11), :class:`ContinuousFilter`, :class:`DiscreteFilter`,
    :func:`poles_to_cancel`, :func:`check_interpolation`, :func:`delay_steps`.
:mod:`~receptance.control.predictor.runtime`
    Runtime (discrete-time state machines over a leading batch axis, the
    :class:`Predictor` protocol): :class:`NoPredictor`, :class:`ContinuousFSP`
    (eqs. 2.46-2.49), :class:`DiscreteFSP` (eqs. 2.51-2.62 in the stable form 2.58),
    :func:`is_internally_stable`.
:mod:`~receptance.control.predictor.loop`
    :func:`linear_loop`, a small exact sampled-data loop (linear plant, input delay, state
    feedback through a predictor) used to check the Smith-predictor property.
"""

from receptance.control.predictor.filters import (
    ContinuousFilter,
    DiscreteFilter,
    check_interpolation,
    delay_steps,
    design_continuous_filter,
    design_discrete_filter,
    poles_to_cancel,
)
from receptance.control.predictor.loop import LoopResponse, linear_loop
from receptance.control.predictor.runtime import (
    ContinuousFSP,
    ContinuousFSPMatrices,
    DiscreteFSP,
    DiscreteFSPMatrices,
    InternalStability,
    NoPredictor,
    Predictor,
    is_internally_stable,
)

__all__ = [
    "ContinuousFSP",
    "ContinuousFSPMatrices",
    "ContinuousFilter",
    "DiscreteFSP",
    "DiscreteFSPMatrices",
    "DiscreteFilter",
    "InternalStability",
    "LoopResponse",
    "NoPredictor",
    "Predictor",
    "check_interpolation",
    "delay_steps",
    "design_continuous_filter",
    "design_discrete_filter",
    "is_internally_stable",
    "linear_loop",
    "poles_to_cancel",
]
