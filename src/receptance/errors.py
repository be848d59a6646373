"""Exception hierarchy of receptance.

Every error the library raises on bad input is a :class:`ReceptanceError`;
messages say what was wrong and what to change.
"""

from __future__ import annotations

import os
from typing import Any

__all__ = [
    "ReceptanceError",
    "ModelError",
    "DesignError",
    "CaseFileError",
    "SimulationError",
    "DataError",
    "check_memory",
    "numeric",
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


def _machine_memory() -> int | None:
    """Physical memory of this machine in bytes (``None`` where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _size(nbytes: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if nbytes < 1024 or unit == "EiB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1024
    raise AssertionError  # pragma: no cover


def check_memory(nbytes: float, what: str, advice: str,
                 error: type[ReceptanceError] = ReceptanceError) -> None:
    """Refuse work whose arrays would not fit in this machine's memory.

    Parameters
    ----------
    nbytes : float
        Estimated size of the arrays the work allocates [bytes] (may be huge or inf).
    what : str
        What needs the memory, e.g. ``"the delay line of 1e+11 steps"``.
    advice : str
        What to change, e.g. ``"shorten plant.delay or lengthen the step"``.
    error : type
        The :class:`ReceptanceError` subclass to raise.

    Raises
    ------
    ReceptanceError
        (``error``) When ``nbytes`` exceeds 80 % of the machine's physical memory, with both
        figures in the message.
    """
    total = _machine_memory()
    if total is None or not nbytes > 0.8 * total:
        return
    raise error(f"{what} would need about {_size(nbytes)} of memory; this machine has "
                f"{_size(total)}: {advice}")


def numeric(value: Any, name: str, error: type[ReceptanceError] = ReceptanceError,
            dtype: Any = float) -> Any:
    """``value`` as a numpy array of ``dtype`` (a 0-d array for a scalar), or ``error``.

    Parameters
    ----------
    value : Any
        A number or an array-like of numbers.
    name : str
        The argument's name, for the message.
    error : type
        The :class:`ReceptanceError` subclass to raise.
    dtype : numpy dtype
        ``float`` (default) or ``complex``.

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    ReceptanceError
        (``error``) ``value`` is not numeric (``None``, a word, ragged lists).
    """
    import numpy as np

    try:
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        kind = "complex numbers" if dtype is complex else "numbers"
        raise error(f"{name} must be {kind}, got {value!r:.80}") from None
