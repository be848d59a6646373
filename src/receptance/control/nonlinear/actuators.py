"""Actuator nonlinearities beyond the static dead zone (issue 14): the numpy reference maps.

- :func:`saturation`, :class:`Saturation` -- asymmetric saturation ``clip(u, lower, upper)``,
  ``lower < 0 < upper`` (signed limits; ``+-inf`` means no limit on that side);
- :func:`backlash`, :func:`backlash_step`, :class:`Backlash` -- the play operator (backlash of
  Tao & Kokotovic's form with unit slope), asymmetric widths ``right, left >= 0``;
- :class:`DeadZoneSchedule` -- break points ``b_r(t), b_l(t)`` of a drifting dead zone: a step,
  a ramp, a sinusoid or a user table of ``(t, b_r, b_l)``.

Backlash model (play operator, rate independent)::

    y(t) = u(t) - b_r   while u increases and pushes (u - y >= b_r),
    y(t) = u(t) + b_l   while u decreases and pulls (y - u >= b_l),
    y(t) = y(t-)        otherwise (inside the gap);

on samples ``y_k = max(u_k - b_r, min(u_k + b_l, y_{k-1}))``, which is exact for a
piecewise-constant (zero-order-held) input. The total play is ``b_r + b_l``; the symmetric
backlash of python-control's ``friction_backlash_nonlinearity(b)`` is ``b_r = b_l = b/2``.
**Initial state**: the output before the first sample is ``y_{-1} = initial`` (default ``0``,
the gear centred in its gap when ``b_r = b_l`` and ``u(0) = 0``); the first output is
``max(u_0 - b_r, min(u_0 + b_l, initial))``.

All break points and widths are non-negative magnitudes, as for the dead zone
(:mod:`~receptance.control.nonlinear.deadzone`). Parameters broadcast against ``u`` of shape
``(..., m)`` (one value per input, or one per scenario and input).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.control.nonlinear._checks import _break_points
from receptance.errors import ModelError

__all__ = [
    "SCHEDULE_KINDS",
    "Backlash",
    "DeadZoneSchedule",
    "Saturation",
    "backlash",
    "backlash_step",
    "saturation",
    "saturation_limits",
]


# ======================================================================== saturation
def saturation_limits(upper: Any, lower: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate signed saturation limits: ``lower < 0 < upper`` elementwise (inf allowed).

    Raises
    ------
    ModelError
        NaN, or limits that do not bracket zero (``upper <= 0`` or ``lower >= 0``).
    """
    try:
        up = np.asarray(upper, dtype=float)
        lo = np.asarray(lower, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"saturation limits must be real numbers or arrays ({exc})") from None
    if np.any(np.isnan(up)) or np.any(np.isnan(lo)):
        raise ModelError("saturation limits contain NaN; give finite limits (or +-inf for none)")
    if np.any(up <= 0):
        raise ModelError(
            f"saturation upper limit {up.min():.6g} must be > 0: the limits are signed and must "
            "bracket zero (lower < 0 < upper)"
        )
    if np.any(lo >= 0):
        raise ModelError(
            f"saturation lower limit {lo.max():.6g} must be < 0: the limits are signed and must "
            "bracket zero (lower < 0 < upper); give the lower limit with its minus sign"
        )
    return up, lo


def saturation(u: Any, upper: Any, lower: Any, *, check: bool = True) -> np.ndarray:
    """Asymmetric saturation ``sat(u) = clip(u, lower, upper)``, broadcasting.

    Parameters
    ----------
    u : array_like, shape (..., m)
        Input.
    upper, lower : array_like
        Signed limits, ``lower < 0 < upper`` (``+-inf``: no limit on that side).
    check : bool, optional
        Validate the limits (default).

    Returns
    -------
    ndarray
        ``min(max(u, lower), upper)``.
    """
    u = np.asarray(u, dtype=float)
    if check:
        upper, lower = saturation_limits(upper, lower)
    return np.minimum(np.maximum(u, lower), upper)


@dataclass(frozen=True, init=False)
class Saturation:
    """Asymmetric saturation per input with validated signed limits ``lower < 0 < upper``.

    Parameters
    ----------
    upper : float or array_like, shape (m,)
        Upper limits ``> 0``.
    lower : float or array_like, shape (m,), optional
        Lower limits ``< 0``; default ``-upper`` (symmetric).
    """

    upper: np.ndarray
    lower: np.ndarray

    def __init__(self, upper: Any, lower: Any = None) -> None:
        up = np.atleast_1d(np.asarray(upper, dtype=float))
        lo = -up if lower is None else np.atleast_1d(np.asarray(lower, dtype=float))
        up, lo = saturation_limits(up, lo)
        up, lo = _per_input(up, lo, "upper", "lower")
        object.__setattr__(self, "upper", up)
        object.__setattr__(self, "lower", lo)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.upper.size)

    def apply(self, u: Any) -> np.ndarray:
        """``sat(u)`` for ``u`` of shape ``(..., m)``."""
        return saturation(u, self.upper, self.lower, check=False)

    __call__ = apply


# ========================================================================== backlash
def backlash_step(u: Any, y_prev: Any, right: Any, left: Any) -> np.ndarray:
    """One sample of the play operator: ``max(u - b_r, min(u + b_l, y_prev))`` (no checks)."""
    u = np.asarray(u, dtype=float)
    return np.maximum(u - right, np.minimum(u + left, y_prev))


def backlash(
    u: Any, right: Any, left: Any = None, *, initial: Any = 0.0, check: bool = True
) -> np.ndarray:
    """Backlash (play operator) of a sampled input sequence, time along axis 0.

    Parameters
    ----------
    u : array_like, shape (N, ...)
        Input samples ``u_0 .. u_{N-1}`` (held between samples).
    right, left : array_like
        Widths ``b_r >= 0`` and ``b_l >= 0`` (``left`` defaults to ``right``), broadcasting
        against ``u[0]``; the total play is ``b_r + b_l``.
    initial : array_like, optional
        Output before the first sample, ``y_{-1}`` (default 0).
    check : bool, optional
        Validate the widths (default).

    Returns
    -------
    ndarray, shape of ``u``
        ``y_k = max(u_k - b_r, min(u_k + b_l, y_{k-1}))``.

    Raises
    ------
    ModelError
        A negative, NaN or infinite width.
    """
    u = np.asarray(u, dtype=float)
    if left is None:
        left = right
    if check:
        right = _widths(right, "backlash right width")
        left = _widths(left, "backlash left width")
    y = np.empty(np.broadcast_shapes(u.shape, (1,) + np.shape(right), (1,) + np.shape(left)))
    prev = np.broadcast_to(np.asarray(initial, dtype=float), y.shape[1:])
    for k in range(u.shape[0]):
        prev = backlash_step(u[k], prev, right, left)
        y[k] = prev
    return y


@dataclass(frozen=True, init=False)
class Backlash:
    """Backlash (play operator) per input: widths ``b_r, b_l >= 0`` and the initial output.

    Parameters
    ----------
    right : float or array_like, shape (m,)
        Width on the pushing side, ``b_r >= 0`` (``y = u - b_r`` while ``u`` increases).
    left : float or array_like, shape (m,), optional
        Width on the pulling side, ``b_l >= 0``; default ``right`` (symmetric).
    initial : float or array_like, shape (m,), optional
        The output before the first sample (default 0).
    """

    right: np.ndarray
    left: np.ndarray
    initial: np.ndarray

    def __init__(self, right: Any, left: Any = None, initial: Any = 0.0) -> None:
        r = np.atleast_1d(_widths(right, "backlash right width")).astype(float)
        l_ = r.copy() if left is None else np.atleast_1d(_widths(left, "backlash left width"))
        r, l_ = _per_input(r, l_.astype(float), "right", "left")
        y0 = np.atleast_1d(np.asarray(initial, dtype=float))
        if not np.all(np.isfinite(y0)):
            raise ModelError("backlash initial output must be finite")
        y0 = np.array(np.broadcast_to(y0, r.shape)) if y0.size in (1, r.size) else None
        if y0 is None:
            raise ModelError(f"backlash initial output needs 1 or {r.size} entries")
        y0.setflags(write=False)
        object.__setattr__(self, "right", r)
        object.__setattr__(self, "left", l_)
        object.__setattr__(self, "initial", y0)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.right.size)

    @property
    def width(self) -> np.ndarray:
        """Total play ``b_r + b_l`` per input."""
        return self.right + self.left

    def apply(self, u: Any) -> np.ndarray:
        """The output sequence for samples ``u`` of shape ``(N, m)`` from the initial state."""
        return backlash(u, self.right, self.left, initial=self.initial, check=False)

    __call__ = apply


# ============================================================ drifting dead zone
SCHEDULE_KINDS = ("constant", "step", "ramp", "sinusoid", "table")


@dataclass(frozen=True, init=False)
class DeadZoneSchedule:
    """Break points ``b_r(t), b_l(t) >= 0`` of a time-varying dead zone, per input.

    Build with :meth:`step`, :meth:`ramp`, :meth:`sinusoid`, :meth:`table` or
    :meth:`constant`; evaluate with :meth:`at` (any array of times).

    - ``step``: ``b = b0`` for ``t < t_step``, ``b1`` from ``t_step`` on;
    - ``ramp``: ``b0`` until ``t0``, linear to ``b1`` at ``t1``, ``b1`` after;
    - ``sinusoid``: ``b = b0 + a sin(2 pi f t + phase)`` with ``0 <= a <= b0`` (never negative);
    - ``table``: rows ``(t, b_r, b_l)`` with ``t`` strictly increasing, linear between rows,
      held constant before the first and after the last row.

    Attributes
    ----------
    kind : str
        One of :data:`SCHEDULE_KINDS`.
    times : ndarray, shape (k,)
        Knot times (``step``: ``[t_step]``, ``ramp``: ``[t0, t1]``, ``table``: the rows';
        ``sinusoid``: ``[frequency_hz, phase_rad]``; ``constant``: empty).
    right, left : ndarray, shape (k', m)
        Values at the knots (``step``/``ramp``: rows ``b0, b1``; ``sinusoid``: rows
        ``b0, a``; ``constant``: one row).
    """

    kind: str
    times: np.ndarray
    right: np.ndarray
    left: np.ndarray

    def __init__(self, kind: str, times: Any, right: Any, left: Any) -> None:
        if kind not in SCHEDULE_KINDS:
            raise ModelError(
                f"dead-zone schedule kind {kind!r} is unknown; use one of "
                f"{', '.join(SCHEDULE_KINDS)}"
            )
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ModelError("dead-zone schedule times must be a finite 1-D sequence")
        r = np.asarray(right, dtype=float)
        l_ = np.asarray(left, dtype=float)
        r = r.reshape(r.shape[0], -1) if r.ndim else r.reshape(1, 1)
        l_ = l_.reshape(l_.shape[0], -1) if l_.ndim else l_.reshape(1, 1)
        if r.shape[0] != l_.shape[0]:
            raise ModelError("dead-zone schedule: right and left need the same number of rows")
        r, l_ = np.broadcast_arrays(r, l_)
        r, l_ = np.array(r), np.array(l_)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(l_))):
            raise ModelError("dead-zone schedule break points must be finite")
        if kind == "sinusoid":
            if t.size != 2 or t[0] <= 0:
                raise ModelError("sinusoid schedule: give a frequency > 0 (Hz) and a phase (rad)")
            if np.any(r[1] < 0) or np.any(l_[1] < 0):
                raise ModelError("sinusoid schedule: the amplitude must be >= 0")
            if np.any(r[1] > r[0]) or np.any(l_[1] > l_[0]):
                raise ModelError(
                    "sinusoid schedule: the amplitude exceeds the mean break point, so b(t) "
                    "would turn negative; give amplitude <= mean"
                )
        _break_points(r, "dead-zone schedule right break points")
        _break_points(l_, "dead-zone schedule left break points")
        rows = {"constant": (0, 1), "step": (1, 2), "ramp": (2, 2)}
        if kind in rows and (t.size, r.shape[0]) != rows[kind]:
            raise ModelError(f"{kind} schedule: wrong number of times or values")
        if kind == "ramp" and not t[1] > t[0]:
            raise ModelError(f"ramp schedule: the end time {t[1]:g} must exceed the start {t[0]:g}")
        if kind == "table":
            if t.size < 1 or r.shape[0] != t.size:
                raise ModelError("table schedule: give one (b_r, b_l) row per time")
            bad = np.flatnonzero(np.diff(t) <= 0)
            if bad.size:
                i = int(bad[0])
                raise ModelError(
                    f"dead-zone schedule table: times must be strictly increasing, but row {i + 1} "
                    f"(t={t[i + 1]:g}) does not follow row {i} (t={t[i]:g})"
                )
        for a in (t, r, l_):
            a.setflags(write=False)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "right", r)
        object.__setattr__(self, "left", l_)

    # ------------------------------------------------------------------ builders
    @classmethod
    def constant(cls, right: Any, left: Any = None) -> DeadZoneSchedule:
        """A constant dead zone (today's model)."""
        left = right if left is None else left
        return cls("constant", [], [np.atleast_1d(right)], [np.atleast_1d(left)])

    @classmethod
    def step(
        cls, t_step: float, right0: Any, right1: Any, left0: Any = None, left1: Any = None
    ) -> DeadZoneSchedule:
        """Break points jump from ``(right0, left0)`` to ``(right1, left1)`` at ``t_step``."""
        left0 = right0 if left0 is None else left0
        left1 = right1 if left1 is None else left1
        return cls("step", [t_step], _rows(right0, right1), _rows(left0, left1))

    @classmethod
    def ramp(
        cls,
        t0: float,
        t1: float,
        right0: Any,
        right1: Any,
        left0: Any = None,
        left1: Any = None,
    ) -> DeadZoneSchedule:
        """Break points move linearly from the ``*0`` values at ``t0`` to the ``*1`` at ``t1``."""
        left0 = right0 if left0 is None else left0
        left1 = right1 if left1 is None else left1
        return cls("ramp", [t0, t1], _rows(right0, right1), _rows(left0, left1))

    @classmethod
    def sinusoid(
        cls,
        frequency: float,
        right_mean: Any,
        right_amplitude: Any,
        left_mean: Any = None,
        left_amplitude: Any = None,
        phase: float = 0.0,
    ) -> DeadZoneSchedule:
        """``b(t) = mean + amplitude sin(2 pi frequency t + phase)``; frequency in Hz."""
        left_mean = right_mean if left_mean is None else left_mean
        left_amplitude = right_amplitude if left_amplitude is None else left_amplitude
        return cls(
            "sinusoid",
            [frequency, phase],
            _rows(right_mean, right_amplitude),
            _rows(left_mean, left_amplitude),
        )

    @classmethod
    def table(cls, times: Any, right: Any, left: Any = None) -> DeadZoneSchedule:
        """Rows ``(t_i, b_r_i, b_l_i)``, ``t`` strictly increasing; linear in between."""
        return cls("table", times, right, right if left is None else left)

    # ---------------------------------------------------------------- evaluation
    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.right.shape[1])

    def at(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """Break points at times ``t`` (any shape): ``(right, left)``, each ``t.shape + (m,)``."""
        t = np.asarray(t, dtype=float)
        return self._one(t, self.right), self._one(t, self.left)

    def _one(self, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        tt = t[..., None]
        if self.kind == "constant":
            return np.broadcast_to(v[0], t.shape + v.shape[1:]).copy()
        if self.kind == "step":
            return np.where(tt < self.times[0], v[0], v[1])
        if self.kind == "ramp":
            t0, t1 = self.times
            frac = np.clip((tt - t0) / (t1 - t0), 0.0, 1.0)
            return v[0] + frac * (v[1] - v[0])
        if self.kind == "sinusoid":
            f, ph = self.times
            return v[0] + v[1] * np.sin(2 * np.pi * f * tt + ph)
        out = np.empty(t.shape + v.shape[1:])
        for j in range(v.shape[1]):
            out[..., j] = np.interp(t, self.times, v[:, j])
        return out

    @property
    def extremes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(right_min, right_max, left_min, left_max)`` over all time, per input."""
        def span(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if self.kind == "sinusoid":
                return v[0] - v[1], v[0] + v[1]
            return v.min(axis=0), v.max(axis=0)

        r0, r1 = span(self.right)
        l0, l1 = span(self.left)
        return r0, r1, l0, l1


# ========================================================================== helpers
def _widths(value: Any, name: str) -> np.ndarray:
    """Non-negative finite backlash widths as a float array."""
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a real number or array ({exc})") from None
    if not np.all(np.isfinite(w)):
        raise ModelError(f"{name} contains NaN or inf; give a finite width")
    if np.any(w < 0):
        raise ModelError(
            f"{name} is negative ({w.min():.6g}); widths are magnitudes >= 0 "
            "(the gap is b_r + b_l)"
        )
    return w


def _rows(a: Any, b: Any) -> np.ndarray:
    a, b = np.broadcast_arrays(np.atleast_1d(np.asarray(a, dtype=float)),
                               np.atleast_1d(np.asarray(b, dtype=float)))
    return np.stack([a, b])


def _per_input(a: np.ndarray, b: np.ndarray, na: str, nb: str) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast two per-input 1-D arrays to one length; read-only copies."""
    if a.ndim != 1 or b.ndim != 1:
        raise ModelError(f"{na} and {nb} must be scalars or 1-D arrays (one per input)")
    if a.shape != b.shape and 1 not in (a.size, b.size):
        raise ModelError(f"{na} has {a.size} entries and {nb} {b.size}; give one per input")
    a, b = (np.array(x, dtype=float) for x in np.broadcast_arrays(a, b))
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b
