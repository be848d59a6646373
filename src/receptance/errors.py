"""Exception hierarchy of receptance.

Every error the library raises on bad input is a :class:`ReceptanceError`;
messages say what was wrong and what to change.
"""

from __future__ import annotations

__all__ = [
    "ReceptanceError",
    "ModelError",
    "DesignError",
    "CaseFileError",
    "SimulationError",
    "DataError",
]


class ReceptanceError(Exception):
    """Base class of every error raised by receptance on bad input."""


class ModelError(ReceptanceError, ValueError):
    """A system model is malformed (shapes, non-finite values, M not positive definite)."""


class DesignError(ReceptanceError, ValueError):
    """A design problem has no (well-conditioned) solution."""


class CaseFileError(ReceptanceError, ValueError):
    """A case file or a ``--set`` override is malformed."""


class SimulationError(ReceptanceError, ValueError):
    """A simulation is set up inconsistently (step sizes, delays, initial state)."""


class DataError(ReceptanceError, ValueError):
    """Measured data (FRF files) are malformed or incomplete."""
