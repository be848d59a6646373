"""receptance: receptance-based vibration control with input delay and dead-zone compensation.

The public API is importable from here (``from receptance import partial_assignment``);
names load their floor on first use, so ``import receptance`` stays light and importing
the design and simulation floors never imports matplotlib. The floors, bottom up:

- :mod:`receptance.models` -- second-order systems, LTI blocks, measured FRFs;
- :mod:`receptance.control` -- pole assignment, predictors, dead zone, adaptive laws,
  the controller;
- :mod:`receptance.simulation` -- the true plant and the closed loop; results;
- :mod:`receptance.studies` -- case files, the design of a case, studies, sweeps;
- the interface -- :mod:`receptance.plots`, :mod:`receptance.report`,
  :mod:`receptance.pipeline`, :mod:`receptance.cli`.
"""

from __future__ import annotations

import importlib
from typing import Any

from receptance.errors import CaseFileError as CaseFileError
from receptance.errors import DataError as DataError
from receptance.errors import DesignError as DesignError
from receptance.errors import ModelError as ModelError
from receptance.errors import ReceptanceError as ReceptanceError
from receptance.errors import SimulationError as SimulationError

__version__ = "0.1.0"

#: public name -> the module that defines it
_WHERE: dict[str, str] = {
    **dict.fromkeys(["Eigen", "SecondOrderSystem", "ZOHModel"], "models.system"),
    **dict.fromkeys(["DelayLine", "DiscreteStateSpace", "discretize"], "models.lti"),
    **dict.fromkeys(["FRFData", "ModalModel", "identify", "read_frf", "synthetic_frf",
                     "stabilisation_diagram"], "models.frf.identify"),
    **dict.fromkeys(["CallableReceptance", "Design", "full_assignment", "partial_assignment"],
                    "control.assign"),
    **dict.fromkeys(["DelayedRoot", "closed_loop_poles", "delayed_loop_roots",
                     "sampled_closed_loop_poles"], "control.roots"),
    **dict.fromkeys(["ContinuousFilter", "DiscreteFilter", "design_continuous_filter",
                     "design_discrete_filter", "poles_to_cancel"], "control.predictor.filters"),
    **dict.fromkeys(["ContinuousFSP", "DiscreteFSP", "NoPredictor", "is_internally_stable"],
                    "control.predictor.runtime"),
    **dict.fromkeys(["DeadZone", "dead_zone", "exact_inverse", "smooth_inverse"],
                    "control.nonlinear.deadzone"),
    "describing_function": "control.nonlinear.describing",
    **dict.fromkeys(["LimitCycleAnalysis", "analyze_limit_cycles"],
                    "control.nonlinear.limit_cycles"),
    **dict.fromkeys(["FixedBreakPoints", "Reference15Estimator", "SquareWave", "UIOEstimator",
                     "small_gain_check"], "control.adaptive"),
    "Controller": "control.controller",
    **dict.fromkeys(["NoiseSpec", "TruePlant", "simulate"], "simulation.simulate"),
    "Result": "simulation.result",
    **dict.fromkeys(["Case", "builtin_names", "load_case"], "studies.cases"),
    **dict.fromkeys(["build_controller", "build_plant", "simulate_case"], "studies.build"),
    **dict.fromkeys(["design_case", "design_gains"], "studies.design"),
    **dict.fromkeys(["list_studies", "get_study"], "studies.catalogue"),
    "run_study": "studies.runner",
    "case_summary": "studies.summary",
    "compare_printed": "studies.printed",
    "analyze_case": "studies.analysis",
    "run_sweep": "studies.sweep.run",
    "run_cases": "pipeline",
}

__all__ = sorted(["CaseFileError", "DataError", "DesignError", "ModelError", "ReceptanceError",
                  "SimulationError", "__version__", *_WHERE])


def __getattr__(name: str) -> Any:
    """Load a public name's module on first use (PEP 562)."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'receptance' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"receptance.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
