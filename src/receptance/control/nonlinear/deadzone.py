"""The dead zone and its inverses (eqs. 2.33-2.35, 3.2-3.4; ERRATA E3, E5-E8).

Break points are non-negative **magnitudes** per input: ``right = b_r >= 0`` and
``left = b_l >= 0``; the dead band is ``-b_l <= u <= b_r`` (eq. 2.33, ERRATA E3).

- :func:`dead_zone`, :class:`DeadZone` -- the nonlinearity ``rho(u)``;
- :func:`exact_inverse` (3.2), :func:`smooth_inverse` (3.3-3.4) -- the compensators;
- :func:`compensation_error`, :func:`compensation_error_bound`,
  :class:`CompensationErrorBound` -- what the smooth inverse leaves (eq. 3.4 and after).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.control.nonlinear._checks import _break_points, _positive_scalar
from receptance.control.nonlinear.describing import (
    FirstHarmonic,
    dead_zone_harmonics,
    describing_function,
)
from receptance.errors import ModelError, numeric

__all__ = [
    "CompensationErrorBound",
    "DeadZone",
    "compensation_error",
    "compensation_error_bound",
    "dead_zone",
    "exact_inverse",
    "smooth_inverse",
]


def dead_zone(u: Any, right: Any, left: Any, *, check: bool = True) -> np.ndarray:
    """Dead-zone nonlinearity ``rho(u)`` of eq. (2.33), broadcasting.

    ``rho(u) = u - b_r`` for ``u > b_r``, ``0`` for ``-b_l <= u <= b_r`` and ``u + b_l`` for
    ``u < -b_l``; computed as ``u - clip(u, -b_l, b_r)``.

    Parameters
    ----------
    u : array_like, shape (..., m)
        Input before the dead zone (``u_hat``).
    right, left : array_like
        Break-point magnitudes ``b_r >= 0`` and ``b_l >= 0``, shape ``(m,)`` or anything that
        broadcasts against ``u`` (e.g. ``(batch, m)`` for one true dead zone per scenario).
    check : bool, optional
        Validate the break points (default). Pass ``False`` in a hot loop once they are known
        to be valid.

    Returns
    -------
    ndarray
        ``rho(u)``, the broadcast shape of ``u``, ``right`` and ``left``.

    Raises
    ------
    ModelError
        Negative or non-finite break points (when ``check`` is true).
    """
    u = numeric(u, "u", ModelError)
    if check:
        right = _break_points(right, "right")
        left = _break_points(left, "left")
    return u - np.clip(u, -np.asarray(left), np.asarray(right))


@dataclass(frozen=True, init=False)
class DeadZone:
    """A dead zone per input with validated break-point magnitudes.

    Parameters
    ----------
    right : float or array_like, shape (m,)
        Right break points ``b_r >= 0``.
    left : float or array_like, shape (m,), optional
        Left break-point **magnitudes** ``b_l >= 0``; defaults to ``right`` (symmetric).

    Raises
    ------
    ModelError
        Negative, NaN or infinite break points, or shapes that differ.
    """

    right: np.ndarray
    left: np.ndarray

    def __init__(self, right: Any, left: Any = None) -> None:
        r = np.atleast_1d(_break_points(right, "right")).astype(float)
        l_ = r.copy() if left is None else np.atleast_1d(_break_points(left, "left")).astype(float)
        if r.ndim != 1 or l_.ndim != 1:
            raise ModelError("right and left must be scalars or 1-D arrays (one per input)")
        if r.shape != l_.shape:
            if r.size == 1:
                r = np.full(l_.shape, r[0])
            elif l_.size == 1:
                l_ = np.full(r.shape, l_[0])
            else:
                raise ModelError(
                    f"right has {r.size} entries and left {l_.size}; give one per input"
                )
        r.setflags(write=False)
        l_.setflags(write=False)
        object.__setattr__(self, "right", r)
        object.__setattr__(self, "left", l_)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.right.size)

    @property
    def is_symmetric(self) -> bool:
        """True when ``b_r == b_l`` for every input."""
        return bool(np.all(self.right == self.left))

    def channel(self, index: int) -> DeadZone:
        """The single-input dead zone of input ``index``."""
        if not 0 <= index < self.m:
            raise ModelError(f"input index {index} out of range for a dead zone with m={self.m}")
        return DeadZone(self.right[index], self.left[index])

    def apply(self, u: Any) -> np.ndarray:
        """``rho(u)`` for ``u`` of shape ``(..., m)`` (no re-validation; hot-loop safe)."""
        u = np.asarray(u, dtype=float)
        return u - np.clip(u, -self.left, self.right)

    __call__ = apply

    def exact_inverse(self, v: Any) -> np.ndarray:
        """Exact inverse (eq. 3.2) with these break points as the estimates."""
        return exact_inverse(v, self.right, self.left, check=False)

    def smooth_inverse(self, v: Any, beta: float) -> np.ndarray:
        """Anti-chattering inverse (eqs. 3.3-3.4) with these break points as the estimates."""
        return smooth_inverse(v, self.right, self.left, beta, check=False)

    def harmonics(self, A: Any, bias: Any = 0.0, index: int = 0) -> FirstHarmonic:
        """Closed-form first harmonic and mean of input ``index`` (:func:`dead_zone_harmonics`)."""
        ch = self.channel(index)
        return dead_zone_harmonics(A, ch.right[0], ch.left[0], bias=bias)

    def describing_function(self, A: Any, index: int = 0) -> np.ndarray:
        """``N(A)`` of input ``index`` with zero bias (:func:`describing_function`)."""
        ch = self.channel(index)
        return describing_function(A, ch.right[0], ch.left[0])


# ========================================================================== inverses
def exact_inverse(v: Any, right: Any, left: Any, *, check: bool = True) -> np.ndarray:
    """Exact dead-zone inverse ``gamma_tilde(v)`` of eq. (3.2), broadcasting.

    ``v + b_r`` for ``v > 0``, ``0`` at ``v = 0`` and ``v - b_l`` for ``v < 0``, with the
    (changeable) estimates ``b_r``, ``b_l`` given as arguments.

    Parameters
    ----------
    v : array_like, shape (..., m)
        Virtual (desired) control.
    right, left : array_like
        Estimated break-point magnitudes, broadcastable against ``v``.
    check : bool, optional
        Validate the estimates (default).

    Returns
    -------
    ndarray
        ``u_hat``; ``dead_zone(exact_inverse(v, b_r, b_l), b_r, b_l) == v`` up to one rounding
        of ``v + b`` (exactly when ``v + b`` is representable).
    """
    v = numeric(v, "v", ModelError)
    if check:
        right = _break_points(right, "right")
        left = _break_points(left, "left")
    return v + np.where(v > 0, right, 0.0) - np.where(v < 0, left, 0.0)


def smooth_inverse(
    v: Any, right: Any, left: Any, beta: float, *, check: bool = True
) -> np.ndarray:
    """Anti-chattering inverse ``gamma(v) = v + sat(beta v)`` (eqs. 3.3-3.4, ERRATA E6).

    ``sat`` clips ``beta v`` to ``[-b_l, b_r]``.

    Parameters
    ----------
    v : array_like, shape (..., m)
        Virtual control.
    right, left : array_like
        Estimated break-point magnitudes, broadcastable against ``v``.
    beta : float
        Slope of the saturation, ``beta > 0`` (the dissertation uses ``beta = 1e6``).
    check : bool, optional
        Validate the estimates and ``beta`` (default).

    Returns
    -------
    ndarray
        ``u_hat = gamma(v)``.
    """
    v = np.asarray(v, dtype=float)
    if check:
        right = _break_points(right, "right")
        left = _break_points(left, "left")
        beta = _positive_scalar(beta, "beta")
    return v + np.clip(beta * v, -np.asarray(left), np.asarray(right))


def compensation_error(
    v: Any,
    right: Any,
    left: Any,
    beta: float,
    *,
    right_hat: Any = None,
    left_hat: Any = None,
) -> np.ndarray:
    """Compensation error ``eps = rho(gamma(v)) - v`` of the anti-chattering inverse (eq. 3.6).

    Parameters
    ----------
    v : array_like
        Virtual control.
    right, left : array_like
        True break-point magnitudes (those of ``rho``).
    beta : float
        Saturation slope of ``gamma``.
    right_hat, left_hat : array_like, optional
        Estimates used by ``gamma``; default: the true values.

    Returns
    -------
    ndarray
        ``eps(v)``; its closed form and bound are given by :func:`compensation_error_bound`.
    """
    right = _break_points(right, "right")
    left = _break_points(left, "left")
    rh = right if right_hat is None else _break_points(right_hat, "right_hat")
    lh = left if left_hat is None else _break_points(left_hat, "left_hat")
    u_hat = smooth_inverse(v, rh, lh, beta)
    return dead_zone(u_hat, right, left, check=False) - np.asarray(v, dtype=float)


@dataclass(frozen=True)
class CompensationErrorBound:
    """Closed form and bound of ``eps = rho(gamma(v)) - v`` (derivation in docs/deadzone.md).

    With ``beta > 0`` and true (estimated) break points ``b`` (``b_hat``), for ``v > 0``::

        eps(v) = max(min(beta v, b_r_hat) - b_r, -v)

    and for ``v < 0``: ``eps(v) = min(max(beta v, -b_l_hat) + b_l, -v)``; ``eps(0) = 0``.
    Hence ``|eps| <= max(|b_hat - b|, b / (1 + beta))`` on each side (both terms are attained),
    and for ``v >= max(b_r_hat/beta, b_r - b_r_hat)`` the error is the constant
    ``b_r_hat - b_r`` (zero for exact estimates: ``v >= b_r/beta``). ERRATA E8's
    ``eps = beta v - b_r`` holds on ``b_r/(1+beta) <= v < b_r/beta``; below that ``eps = -v``
    (ERRATA E5).

    Attributes
    ----------
    sup_right, sup_left : ndarray
        ``sup |eps|`` over ``v > 0`` and over ``v < 0``.
    v_right, v_left : ndarray
        ``eps`` equals ``offset_right`` for ``v >= v_right`` and ``offset_left`` for
        ``v <= -v_left``.
    offset_right, offset_left : ndarray
        Large-signal errors ``b_r_hat - b_r`` and ``b_l - b_l_hat``.
    """

    right: np.ndarray
    left: np.ndarray
    right_hat: np.ndarray
    left_hat: np.ndarray
    beta: float
    sup_right: np.ndarray
    sup_left: np.ndarray
    v_right: np.ndarray
    v_left: np.ndarray
    offset_right: np.ndarray
    offset_left: np.ndarray

    @property
    def sup(self) -> np.ndarray:
        """``sup |eps|`` over all ``v``."""
        return np.maximum(self.sup_right, self.sup_left)

    def error(self, v: Any) -> np.ndarray:
        """The closed form of ``eps(v)`` (equals :func:`compensation_error` up to rounding)."""
        v = np.asarray(v, dtype=float)
        b = self.beta
        pos = np.maximum(np.minimum(b * v, self.right_hat) - self.right, -v)
        neg = np.minimum(np.maximum(b * v, -self.left_hat) + self.left, -v)
        return np.where(v > 0, pos, np.where(v < 0, neg, 0.0))


def compensation_error_bound(
    right: Any,
    left: Any,
    beta: float,
    *,
    right_hat: Any = None,
    left_hat: Any = None,
) -> CompensationErrorBound:
    """Bound of the anti-chattering compensation error as a function of ``beta``.

    Parameters
    ----------
    right, left : array_like
        True break-point magnitudes.
    beta : float
        Saturation slope, ``beta > 0``.
    right_hat, left_hat : array_like, optional
        Estimates used by ``gamma``; default: exact.

    Returns
    -------
    CompensationErrorBound
        With exact estimates ``sup |eps| = b / (1 + beta)`` and ``eps = 0`` for
        ``|v| >= b / beta`` (per side).
    """
    r = _break_points(right, "right")
    l_ = _break_points(left, "left")
    beta = _positive_scalar(beta, "beta")
    rh = r if right_hat is None else _break_points(right_hat, "right_hat")
    lh = l_ if left_hat is None else _break_points(left_hat, "left_hat")
    r, l_, rh, lh = np.broadcast_arrays(r, l_, rh, lh)
    r, l_, rh, lh = (np.array(x, dtype=float) for x in (r, l_, rh, lh))
    return CompensationErrorBound(
        right=r,
        left=l_,
        right_hat=rh,
        left_hat=lh,
        beta=beta,
        sup_right=np.maximum(np.abs(rh - r), r / (1 + beta)),
        sup_left=np.maximum(np.abs(lh - l_), l_ / (1 + beta)),
        v_right=np.maximum(rh / beta, r - rh),
        v_left=np.maximum(lh / beta, l_ - lh),
        offset_right=rh - r,
        offset_left=l_ - lh,
    )
