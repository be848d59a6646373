"""Argument checks shared by the dead-zone modules (break points, positive scalars, amplitudes)."""

from __future__ import annotations

from typing import Any

import numpy as np

from receptance.errors import ModelError


def _break_points(value: Any, name: str) -> np.ndarray:
    """Return break-point magnitudes as a float array; raise ModelError if negative or NaN."""
    try:
        b = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a real number or array ({exc})") from None
    if not np.all(np.isfinite(b)):
        raise ModelError(f"{name} contains NaN or inf; give finite break-point magnitudes")
    if np.any(b < 0):
        raise ModelError(
            f"{name} has a negative entry ({b.min():.6g}); break points are magnitudes >= 0 "
            "(the dead band is -left <= u <= right); give the left break point without its sign"
        )
    return b


def _positive_scalar(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a real number, got {value!r}") from None
    if not np.isfinite(x) or x <= 0:
        raise ModelError(f"{name} must be a positive finite number, got {value!r}")
    return x


def _amplitudes(A: Any) -> np.ndarray:
    try:
        a = np.asarray(A, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"amplitude A must be real, got {A!r}") from None
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ModelError(
            "amplitude A must be finite and > 0 (it is the amplitude of the sinusoid at the "
            "dead-zone input)"
        )
    return a

