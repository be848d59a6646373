"""receptance: receptance-based vibration control with input delay and dead-zone compensation."""

from receptance.errors import (
    CaseFileError,
    DataError,
    DesignError,
    ModelError,
    ReceptanceError,
    SimulationError,
)
from receptance.system import Eigen, SecondOrderSystem, ZOHModel

__version__ = "0.1.0"

__all__ = [
    "CaseFileError",
    "DataError",
    "DesignError",
    "Eigen",
    "ModelError",
    "ReceptanceError",
    "SecondOrderSystem",
    "SimulationError",
    "ZOHModel",
    "__version__",
]
