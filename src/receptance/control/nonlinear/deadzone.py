"""Dead zone: the nonlinearity, its inverses, describing functions and limit cycles.

This module covers section 2.2 (eqs. 2.33-2.39), Chapter 3 (eqs. 3.2-3.4), Appendix A and
the describing-function analysis of Test case IV (section 4.2.4) of the dissertation, with the
corrections of ERRATA E3, E5-E8 and E12-E16.

Conventions
-----------
* Break points are non-negative **magnitudes** per input: ``right = b_r >= 0`` and
  ``left = b_l >= 0``; the dead band is ``-b_l <= u <= b_r`` (eq. 2.33, ERRATA E3).
* The virtual control is ``v = F x' + G x`` (positive feedback sign). The loop seen by the
  dead zone is written so that harmonic balance reads ``N(A) L(j omega) = -1`` (eq. 2.38);
  for the delay-free receptance loop ``L(j omega) = -(j omega F + G) H(j omega) B`` (eq. 2.39).
* ``A`` is the amplitude of the sinusoid at the dead-zone **input** (the signal ``v``),
  ``omega`` is in rad/s, also for sampled loops (``z = exp(j omega Ts)``).

Layout
------
nonlinearity        :func:`dead_zone`, :class:`DeadZone`
inverses            :func:`exact_inverse` (3.2), :func:`smooth_inverse` (3.3-3.4),
                    :func:`compensation_error`, :func:`compensation_error_bound`
describing function :func:`describing_function` (2.37 and its asymmetric form),
                    :func:`dead_zone_harmonics` (closed form with a bias),
                    :func:`first_harmonic` (numerical Fourier integral, any static map),
                    :func:`negative_inverse_describing_function`,
                    ``DeadZoneNonlinearity`` (python-control subclass, imported lazily)
loops               :class:`Loop`, :func:`delay_free_loop`, :func:`sampled_loop`,
                    :func:`predictor_loop` (ERRATA E16), :func:`loop_from_callable`
limit cycles        :func:`predict_limit_cycles`, :func:`analyze_limit_cycles`,
                    :class:`LimitCycle`, :class:`LimitCycleAnalysis`
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import quad_vec
from scipy.optimize import brentq

from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem, as_matrix

__all__ = [
    "CompensationErrorBound",
    "DeadZone",
    "DeadZoneNonlinearity",  # noqa: F822 - built lazily by __getattr__
    "FirstHarmonic",
    "LimitCycle",
    "LimitCycleAnalysis",
    "Loop",
    "LOOP_KINDS",
    "analyze_limit_cycles",
    "compensation_error",
    "compensation_error_bound",
    "dead_zone",
    "dead_zone_harmonics",
    "delay_free_loop",
    "describing_function",
    "exact_inverse",
    "first_harmonic",
    "loop_from_callable",
    "negative_inverse_describing_function",
    "nyquist_unstable_count",
    "predict_limit_cycles",
    "predictor_loop",
    "sampled_loop",
    "smooth_inverse",
]

#: Loop names understood by :func:`analyze_limit_cycles`.
LOOP_KINDS = ("delay-free", "delayed", "sampled", "predictor")


# =============================================================== validation helpers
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


# ====================================================================== nonlinearity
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
    u = np.asarray(u, dtype=float)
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
    v = np.asarray(v, dtype=float)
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


# =============================================================== describing functions
@dataclass(frozen=True)
class FirstHarmonic:
    """Fourier coefficients of ``f(bias + A sin(theta))`` (eqs. A.1-A.4, ERRATA E12/E14).

    Attributes
    ----------
    A : ndarray
        Amplitudes of the input sinusoid.
    bias : ndarray
        Constant offset of the input.
    a0 : ndarray
        ``(1/pi) int f d theta``; the output mean is ``a0 / 2``.
    a1, b1 : ndarray
        ``(1/pi) int f cos(theta)`` and ``(1/pi) int f sin(theta)``.
    """

    A: np.ndarray
    bias: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    b1: np.ndarray

    @property
    def N(self) -> np.ndarray:
        """Describing function ``(b1 + j a1) / A`` (eq. 2.35 / A.8)."""
        return (self.b1 + 1j * self.a1) / self.A

    @property
    def mean(self) -> np.ndarray:
        """Output mean ``a0 / 2`` (the bias term)."""
        return self.a0 / 2


def describing_function(A: Any, right: float, left: float | None = None) -> np.ndarray:
    """Closed-form describing function of a dead zone with a zero-mean sinusoidal input.

    Symmetric (``left`` omitted or equal), eq. (2.37)::

        N(A) = 1 - (2/pi) [asin(d/A) + (d/A) sqrt(1 - (d/A)^2)],   A > d;   0 for A <= d.

    Asymmetric: each half wave sees one break point, so ``N(A) = (N_d=b_r(A) + N_d=b_l(A))/2``
    (the output then also has a mean, see :func:`dead_zone_harmonics`).

    Parameters
    ----------
    A : array_like
        Amplitudes, > 0.
    right : float
        ``b_r >= 0``.
    left : float, optional
        ``b_l >= 0``; defaults to ``right``.

    Returns
    -------
    ndarray
        Real ``N(A)`` in ``[0, 1)``, shape of ``A``.

    Raises
    ------
    ModelError
        ``A <= 0`` or NaN, negative break points.
    """
    a = _amplitudes(A)
    r = float(_break_points(right, "right"))
    l_ = r if left is None else float(_break_points(left, "left"))

    def half(d: float) -> np.ndarray:
        x = np.clip(d / a, 0.0, 1.0)
        # N lies in [0, 1]; the clip removes the rounding of 1 - (2/pi)(pi/2) = -1e-16 at A = d
        return np.clip(1.0 - (2.0 / np.pi) * (np.arcsin(x) + x * np.sqrt(1.0 - x * x)), 0.0, 1.0)

    if r == l_:
        return half(r)
    return 0.5 * (half(r) + half(l_))


def negative_inverse_describing_function(
    A: Any, right: float, left: float | None = None
) -> np.ndarray:
    """The locus ``-1/N(A)``: real, ``-inf`` where ``N(A) = 0``, tends to ``-1`` as ``A -> inf``."""
    N = describing_function(A, right, left)
    with np.errstate(divide="ignore"):
        return np.where(N > 0, -1.0 / np.where(N > 0, N, 1.0), -np.inf)


def dead_zone_harmonics(
    A: Any, right: float, left: float | None = None, bias: Any = 0.0
) -> FirstHarmonic:
    """Closed-form first harmonic and mean of ``rho(bias + A sin(theta))`` (dual-input DF).

    With ``rho(u) = u - clip(u, -b_l, b_r)``, ``alpha = clip((b_r - B)/A, -1, 1)`` and
    ``beta = clip((-b_l - B)/A, -1, 1)``, ``c_x = sqrt(1 - x^2)``::

        b1 = A - (2/pi) [b_r c_a + B (c_b - c_a) + (A/2)(asin a - a c_a - asin b + b c_b) + b_l c_b]
        mean = B - (1/pi) [b_r (pi/2 - asin a) + B (asin a - asin b) + A (c_b - c_a)
                           - b_l (asin b + pi/2)]

    and ``a1 = 0`` (single-valued static map). For ``B = 0`` and ``b_r = b_l`` this is (2.36).

    Parameters
    ----------
    A : array_like
        Amplitudes, > 0.
    right : float
        ``b_r >= 0``.
    left : float, optional
        ``b_l >= 0``; defaults to ``right``.
    bias : array_like, optional
        Input offset ``B`` (broadcast against ``A``).

    Returns
    -------
    FirstHarmonic
    """
    a = _amplitudes(A)
    r = float(_break_points(right, "right"))
    l_ = r if left is None else float(_break_points(left, "left"))
    B = np.asarray(bias, dtype=float)
    if not np.all(np.isfinite(B)):
        raise ModelError("bias must be finite")
    a, B = np.broadcast_arrays(a, B)
    al = np.clip((r - B) / a, -1.0, 1.0)
    be = np.clip((-l_ - B) / a, -1.0, 1.0)
    ca = np.sqrt(1.0 - al * al)
    cb = np.sqrt(1.0 - be * be)
    asa, asb = np.arcsin(al), np.arcsin(be)
    b1_clip = (2.0 / np.pi) * (
        r * ca + B * (cb - ca) + 0.5 * a * ((asa - al * ca) - (asb - be * cb)) + l_ * cb
    )
    mean_clip = (1.0 / np.pi) * (
        r * (np.pi / 2 - asa) + B * (asa - asb) + a * (cb - ca) - l_ * (asb + np.pi / 2)
    )
    return FirstHarmonic(
        A=np.array(a, dtype=float),
        bias=np.array(B, dtype=float),
        a0=2.0 * (B - mean_clip),
        a1=np.zeros_like(a, dtype=float),
        b1=a - b1_clip,
    )


def _vectorised(f: Callable[[Any], Any]) -> Callable[[np.ndarray], np.ndarray]:
    """Wrap ``f`` so it maps arrays elementwise (calls it once on an array if it can)."""
    probe = np.array([[0.25, -0.5], [1.5, -2.0]])
    try:
        out = np.asarray(f(probe), dtype=float)
        if out.shape == probe.shape:
            return lambda x: np.asarray(f(x), dtype=float)
    except Exception:  # noqa: BLE001 - any failure means: call it element by element
        pass
    vf = np.vectorize(lambda x: float(np.squeeze(f(float(x)))), otypes=[float])
    return lambda x: vf(x)


def first_harmonic(
    f: Callable[[Any], Any],
    A: Any,
    *,
    bias: float = 0.0,
    breakpoints: Sequence[float] | None = None,
    nodes: int = 32,
) -> FirstHarmonic:
    """First-harmonic Fourier coefficients of a static nonlinearity, numerically (Appendix A).

    Computes ``a0``, ``a1``, ``b1`` of ``f(bias + A sin(theta))`` over one period.

    Parameters
    ----------
    f : callable
        Static map ``u -> f(u)`` (vectorised or scalar; e.g. a :class:`DeadZone`).
    A : array_like
        Amplitudes, > 0.
    bias : float, optional
        Input offset.
    breakpoints : sequence of float, optional
        Inputs where ``f`` has a kink or jump (for a dead zone ``(b_r, -b_l)``). The period
        is split at the angles where the input crosses them and each piece is integrated by
        Gauss-Legendre quadrature (``nodes`` points), which is exact to rounding for piecewise
        smooth maps. Without them an adaptive quadrature (``scipy.integrate.quad_vec``) is used.
    nodes : int, optional
        Gauss-Legendre points per smooth piece.

    Returns
    -------
    FirstHarmonic
        ``.N`` is the describing function, ``.mean`` the output bias.
    """
    a = np.atleast_1d(_amplitudes(A)).astype(float)
    shape = np.shape(A)
    bias = float(bias)
    if not np.isfinite(bias):
        raise ModelError("bias must be finite")
    fv = _vectorised(f)
    if breakpoints is not None:
        bps = np.asarray(list(breakpoints), dtype=float).ravel()
        angles = [np.zeros_like(a), np.full_like(a, 2 * np.pi)]
        for bp in bps:
            s = (bp - bias) / a
            inside = np.abs(s) < 1.0
            t1 = np.mod(np.arcsin(np.clip(s, -1, 1)), 2 * np.pi)
            t2 = np.mod(np.pi - np.arcsin(np.clip(s, -1, 1)), 2 * np.pi)
            angles.append(np.where(inside, t1, 0.0))
            angles.append(np.where(inside, t2, 0.0))
        edges = np.sort(np.stack(angles, axis=-1), axis=-1)  # (nA, nseg+1)
        x, w = np.polynomial.legendre.leggauss(int(nodes))
        lo, hi = edges[:, :-1], edges[:, 1:]
        half = 0.5 * (hi - lo)
        theta = (0.5 * (hi + lo))[..., None] + half[..., None] * x  # (nA, nseg, nodes)
        weights = half[..., None] * w
        vals = fv(bias + a[:, None, None] * np.sin(theta))
        a0 = np.sum(weights * vals, axis=(1, 2)) / np.pi
        a1 = np.sum(weights * vals * np.cos(theta), axis=(1, 2)) / np.pi
        b1 = np.sum(weights * vals * np.sin(theta), axis=(1, 2)) / np.pi
    else:

        def integrand(t: float) -> np.ndarray:
            y = fv(bias + a * np.sin(t))
            return np.stack([y, y * np.cos(t), y * np.sin(t)])

        res, _ = quad_vec(integrand, 0.0, 2 * np.pi, epsabs=1e-13, epsrel=1e-12, limit=2000)
        a0, a1, b1 = res / np.pi
    return FirstHarmonic(
        A=a.reshape(shape),
        bias=np.full(shape, bias),
        a0=np.asarray(a0).reshape(shape),
        a1=np.asarray(a1).reshape(shape),
        b1=np.asarray(b1).reshape(shape),
    )


# -------------------------------------------------------------- python-control interop
_CONTROL_CLASS: type | None = None


def _make_control_class() -> type:
    """Build the python-control subclass on first use (python-control is slow to import)."""
    import control

    class DeadZoneNonlinearity(control.DescribingFunctionNonlinearity):
        """Single-input dead zone for ``control.describing_function(_response)``.

        Parameters
        ----------
        right : float
            ``b_r >= 0``.
        left : float, optional
            ``b_l >= 0`` (magnitude); defaults to ``right``.
        """

        def __init__(self, right: float, left: float | None = None) -> None:
            super().__init__()
            self.right = float(_break_points(right, "right"))
            self.left = self.right if left is None else float(_break_points(left, "left"))

        def __call__(self, x: Any) -> Any:
            y = dead_zone(x, self.right, self.left, check=False)
            return float(y) if np.ndim(y) == 0 else y

        def describing_function(self, A: float) -> complex:
            """Closed form (2.37) / its asymmetric form; ``0`` at ``A = 0`` (the limit)."""
            if A < 0:
                raise ModelError("cannot evaluate the describing function for A < 0")
            if A == 0:
                return 0.0
            return float(describing_function(A, self.right, self.left))

        def _isstatic(self) -> bool:
            return True

    DeadZoneNonlinearity.__module__ = __name__
    return DeadZoneNonlinearity


def __getattr__(name: str) -> Any:
    global _CONTROL_CLASS
    if name == "DeadZoneNonlinearity":
        if _CONTROL_CLASS is None:
            _CONTROL_CLASS = _make_control_class()
        return _CONTROL_CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ============================================================================= loops
@dataclass(frozen=True)
class Loop:
    """The linear part seen by one dead zone, so that harmonic balance reads ``N(A) L = -1``.

    Attributes
    ----------
    response : callable
        ``omega -> L`` (complex, vectorised over an array of ``omega`` in rad/s). For a sampled
        loop it is ``L(exp(j omega Ts))``.
    name : str
        Short name (``"delay-free"``, ``"predictor"``, ...).
    Ts : float or None
        Sample time of a sampled loop; ``None`` for continuous time.
    omega : ndarray or None
        Frequency grid on which crossings are searched (rad/s).
    unstable_count : callable or None
        ``k -> number of unstable closed-loop poles`` when the dead zone is replaced by the gain
        ``k`` (exact, from a state-space or polynomial form); used to decide limit-cycle stability.
    open_loop_unstable : int or None
        Unstable poles of ``L`` (right half plane / outside the unit circle), for a Nyquist count.
    input_index : int
        The input whose dead zone is analysed (the others are taken as linear, unit gain).
    description : str
        What the loop is, for reports.
    """

    response: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"
    Ts: float | None = None
    omega: np.ndarray | None = None
    unstable_count: Callable[[float], int] | None = None
    open_loop_unstable: int | None = None
    input_index: int = 0
    description: str = ""

    def __call__(self, omega: Any) -> np.ndarray:
        """``L`` at the frequencies ``omega`` [rad/s]."""
        return np.asarray(self.response(np.asarray(omega, dtype=float)), dtype=complex)

    @property
    def is_discrete(self) -> bool:
        """True for a sampled loop."""
        return self.Ts is not None

    def grid(self) -> np.ndarray:
        """The frequency grid used for the crossing search [rad/s]."""
        if self.omega is not None:
            return np.asarray(self.omega, dtype=float)
        if self.Ts is not None:
            wn = np.pi / self.Ts
            return np.linspace(wn * 1e-5, wn * (1 - 1e-9), 20001)
        return np.logspace(-3, 3, 20001)


def _gains(system: SecondOrderSystem, F: Any, G: Any) -> tuple[np.ndarray, np.ndarray]:
    n, m = system.n, system.m
    if np.ndim(F) == 1 and m == 1:
        F = np.asarray(F)[None, :]
    if np.ndim(G) == 1 and m == 1:
        G = np.asarray(G)[None, :]
    return as_matrix(F, "F", (m, n)), as_matrix(G, "G", (m, n))


def _check_index(system: SecondOrderSystem, input_index: int) -> int:
    i = int(input_index)
    if not 0 <= i < system.m:
        raise ModelError(f"input_index {input_index} out of range: the system has m={system.m}")
    return i


def _reduce(T: np.ndarray, i: int) -> np.ndarray:
    """Loop of input ``i`` with the other inputs linear: ``e_i^T (I - T E)^-1 T e_i``.

    ``T`` is the map ``u_bar -> v`` (shape ``(..., m, m)``); ``E`` zeroes column ``i``.
    """
    m = T.shape[-1]
    if m == 1:
        return T[..., 0, 0]
    E = np.eye(m)
    E[i, i] = 0.0
    rhs = T[..., :, i : i + 1]
    sol = np.linalg.solve(np.eye(m) - T @ E, rhs)
    return sol[..., i, 0]


def _continuous_grid(system: SecondOrderSystem, delay: float = 0.0) -> np.ndarray:
    lam = system.poles
    wn = np.abs(lam)
    lo = max(1e-4, 0.01 * float(np.min(wn[wn > 0]))) if np.any(wn > 0) else 1e-3
    hi = 50.0 * max(1.0, float(np.max(wn)))
    parts = [np.logspace(np.log10(lo), np.log10(hi), 8001)]
    for z in lam:
        wd, sig = abs(z.imag), max(abs(z.real), 1e-6 * max(abs(z), 1e-9))
        if wd > 0:
            parts.append(np.linspace(max(lo, wd - 20 * sig), wd + 20 * sig, 801))
    if delay > 0:
        parts.append(np.arange(lo, hi, np.pi / (16 * delay)))
    return np.unique(np.concatenate(parts))


def delay_free_loop(
    system: SecondOrderSystem, F: Any, G: Any, *, delay: float = 0.0, input_index: int = 0
) -> Loop:
    """Continuous receptance loop ``L(j omega) = -(j omega F + G) H(j omega) B e^{-j omega tau}``.

    With ``delay = 0`` this is eq. (2.39), the loop of an ideal predictor. For ``m > 1`` the
    loop of input ``input_index`` is returned with the other inputs linear (their dead zones
    replaced by unit gain): ``L_i = -e_i^T (I - T E_i)^-1 T e_i`` with ``T = (sF + G) H B``.

    Parameters
    ----------
    system : SecondOrderSystem
        The plant.
    F, G : array_like, shape (m, n) (or (n,) for m = 1)
        Gains of ``v = F x' + G x``.
    delay : float, optional
        Input delay ``tau`` [s] with no predictor (``"delayed"`` loop); default 0.
    input_index : int, optional
        Input whose dead zone is analysed.

    Returns
    -------
    Loop
        With an exact closed-loop pole count (eigenvalues of ``M s^2 + (C - B D_k F) s +
        K - B D_k G``) when ``delay = 0``, else a Nyquist count (``m = 1``).
    """
    F, G = _gains(system, F, G)
    i = _check_index(system, input_index)
    tau = float(delay)
    if not np.isfinite(tau) or tau < 0:
        raise ModelError(f"delay must be finite and >= 0, got {delay}")

    def response(omega: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(omega, dtype=float)
        HB = system.receptance_input(s)  # (..., n, m)
        T = (s[..., None, None] * F + G) @ HB  # (..., m, m)
        if tau > 0:
            T = T * np.exp(-s * tau)[..., None, None]
        return -_reduce(T, i)

    unstable_count = None
    open_unstable = None
    if tau == 0:

        def unstable_count(k: float) -> int:
            d = np.ones(system.m)
            d[i] = k
            BD = system.B * d
            cl = SecondOrderSystem(system.M, system.C - BD @ F, system.K - BD @ G, system.B)
            A_, _ = cl.first_order()
            return int(np.sum(np.linalg.eigvals(A_).real > 0))

    elif system.m == 1:
        open_unstable = int(np.sum(system.poles.real > 0))
    name = "delay-free" if tau == 0 else "delayed"
    desc = (
        "continuous loop L(jw) = -(jwF + G) H(jw) B (eq. 2.39)"
        if tau == 0
        else f"continuous loop L(jw) = -(jwF + G) H(jw) B exp(-jw {tau:g}) (delay, no predictor)"
    )
    if system.m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name=name,
        omega=_continuous_grid(system, tau),
        unstable_count=unstable_count,
        open_loop_unstable=open_unstable,
        input_index=i,
        description=desc,
    )


def _delay_steps(delay: float, Ts: float) -> int:
    Ts = _positive_scalar(Ts, "Ts")
    d = float(delay)
    if not np.isfinite(d) or d < 0:
        raise ModelError(f"delay must be finite and >= 0, got {delay}")
    ell = d / Ts
    if abs(ell - round(ell)) > 1e-9 * max(1.0, ell):
        raise DesignError(
            f"delay {d:g} s is not a whole multiple of Ts = {Ts:g} s; the sampled loop needs "
            "tau = l Ts (change Ts or the delay)"
        )
    return int(round(ell))


def _discrete_parts(
    system: SecondOrderSystem, F: Any, G: Any, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    F, G = _gains(system, F, G)
    z = system.zoh(_positive_scalar(Ts, "Ts"))
    Kx = np.hstack([G, F])  # v = G x + F x' = [G F] xi
    return z.Ad, z.Bd, Kx


def _P_of_z(Ad: np.ndarray, Bd: np.ndarray, Kx: np.ndarray, zz: np.ndarray) -> np.ndarray:
    """``P(z) = [G F] (zI - Ad)^-1 Bd`` at the points ``zz``, shape ``zz.shape + (m, m)``."""
    N = Ad.shape[0]
    Zm = zz[..., None, None] * np.eye(N) - Ad
    X = np.linalg.solve(Zm, np.broadcast_to(Bd.astype(complex), zz.shape + Bd.shape))
    return Kx @ X


def _discrete_grid(Ts: float, Ad: np.ndarray) -> np.ndarray:
    wn = np.pi / Ts
    parts = [np.linspace(wn * 1e-5, wn * (1 - 1e-9), 20001)]
    for p in np.linalg.eigvals(Ad):
        wd = abs(np.angle(p)) / Ts
        sig = max(abs(np.log(abs(p))) / Ts, 1e-6)
        if 0 < wd < wn:
            parts.append(np.linspace(max(wn * 1e-5, wd - 20 * sig), min(wd + 20 * sig, wn), 801))
    return np.unique(np.concatenate(parts))


def _count_outside(poly: np.ndarray) -> int:
    roots = np.roots(np.trim_zeros(np.asarray(poly, dtype=float), "f"))
    return int(np.sum(np.abs(roots) > 1.0))


def _scalar_tf(Ad: np.ndarray, Bd: np.ndarray, Kx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P(z) = n(z)/d(z)`` for m = 1: ``d = det(zI - Ad)``, ``n = d - det(zI - Ad - Bd K)``."""
    d = np.poly(Ad)
    n = d - np.poly(Ad + Bd @ Kx)
    return n, d


def sampled_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    Ts: float,
    *,
    delay_steps: int = 0,
    input_index: int = 0,
) -> Loop:
    """Sampled-data loop with ZOH and ``l`` samples of delay, no predictor.

    ``L(z) = -z^-l P(z)`` with ``P(z) = [G F] (zI - Ad)^-1 Bd`` (the exact ZOH model of
    ``xi = [x; x']``). With ``l = 0`` it is the loop of the sampled controller with an ideal
    predictor, the same as the predictor scheme when its model is driven by ``u_bar``
    (ERRATA E16).

    Parameters
    ----------
    system : SecondOrderSystem
    F, G : array_like
        Gains of ``v = F x' + G x``.
    Ts : float
        Sample time [s].
    delay_steps : int, optional
        Delay ``l`` in samples.
    input_index : int, optional
        Input analysed (others linear) when ``m > 1``.

    Returns
    -------
    Loop
        Discrete; exact pole count (``m = 1``) from ``z^l d(z) - k n(z)``.
    """
    Ad, Bd, Kx = _discrete_parts(system, F, G, Ts)
    i = _check_index(system, input_index)
    ell = int(delay_steps)
    if ell < 0:
        raise ModelError(f"delay_steps must be >= 0, got {delay_steps}")
    Ts = float(Ts)

    def response(omega: np.ndarray) -> np.ndarray:
        zz = np.exp(1j * np.asarray(omega, dtype=float) * Ts)
        T = _P_of_z(Ad, Bd, Kx, zz) * (zz ** (-ell))[..., None, None]
        return -_reduce(T, i)

    unstable_count = None
    if system.m == 1:
        n, d = _scalar_tf(Ad, Bd, Kx)
        zl = np.zeros(ell + 1)
        zl[0] = 1.0

        def unstable_count(k: float) -> int:
            return _count_outside(np.polyadd(np.polymul(zl, d), -k * n))

    desc = f"sampled loop L(z) = -z^-{ell} [G F](zI - Ad)^-1 Bd, Ts = {Ts:g} s (ZOH)"
    if system.m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name="sampled",
        Ts=Ts,
        omega=_discrete_grid(Ts, Ad),
        unstable_count=unstable_count,
        input_index=i,
        description=desc,
    )


def _filter_arrays(
    filter_num: Any, filter_den: Any, filt: Any
) -> tuple[np.ndarray, np.ndarray]:
    if filt is not None:
        if filter_num is not None or filter_den is not None:
            raise DesignError("give either filter=... or filter_num/filter_den, not both")
        filter_num, filter_den = getattr(filt, "num", None), getattr(filt, "den", None)
    if filter_num is None or filter_den is None:
        raise DesignError(
            "the predictor loop needs the FSP filter phi(z): pass filter_num and filter_den "
            "(coefficients, highest power of z first) or filter= an object with .num/.den"
        )
    num = np.atleast_1d(np.asarray(filter_num, dtype=float)).ravel()
    den = np.atleast_1d(np.asarray(filter_den, dtype=float)).ravel()
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or not np.any(den):
        raise DesignError("filter coefficients must be finite and the denominator nonzero")
    num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
    if num.size > den.size:
        raise DesignError("phi(z) must be proper (numerator degree <= denominator degree)")
    if np.any(np.abs(np.roots(den)) >= 1.0):
        raise DesignError("phi(z) must be stable: its poles must lie inside the unit circle")
    return num, den


def predictor_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    Ts: float,
    delay_steps: int,
    filter_num: Any = None,
    filter_den: Any = None,
    *,
    filter: Any = None,  # noqa: A002 - matches the predictor module's name
    input_index: int = 0,
) -> Loop:
    """Loop seen by the dead zone in the discrete filtered Smith predictor (ERRATA E16).

    Scheme of eqs. (2.51)-(2.62), model driven by ``v``: with ``P(z) = [G F](zI - Ad)^-1 Bd``,
    ``V = (1 - z^-l phi) P V + phi [G F] Xi`` and the plant ``[G F] Xi = z^-l P U_bar``, so

        V = T(z) U_bar,   T = phi z^-l P / (1 - (1 - z^-l phi) P),   L = -T.

    ``T`` is not ``P``: the dead-zone error passes through ``phi z^-l`` while the model
    assumes it absent. With ``phi(z) = n_phi/d_phi`` and ``P = n/d`` the closed loop with the
    dead zone replaced by the gain ``k`` has the characteristic polynomial
    ``z^l d_phi (d - n) + (1 - k) n_phi n`` (used for the exact stability count, ``m = 1``).

    Parameters
    ----------
    system : SecondOrderSystem
        Nominal model (= plant here).
    F, G : array_like
        Gains of ``v = F x' + G x``.
    Ts : float
        Sample time [s].
    delay_steps : int
        ``l`` with ``tau = l Ts``.
    filter_num, filter_den : array_like, optional
        ``phi(z)`` coefficients, highest power of ``z`` first.
    filter : object, optional
        Anything with ``.num`` and ``.den`` (e.g. the predictor module's ``DiscreteFilter``).
    input_index : int, optional
        Input analysed (others linear) when ``m > 1``.

    Returns
    -------
    Loop
    """
    num_phi, den_phi = _filter_arrays(filter_num, filter_den, filter)
    Ad, Bd, Kx = _discrete_parts(system, F, G, Ts)
    i = _check_index(system, input_index)
    ell = int(delay_steps)
    if ell < 0:
        raise ModelError(f"delay_steps must be >= 0, got {delay_steps}")
    Ts = float(Ts)
    m = system.m

    def response(omega: np.ndarray) -> np.ndarray:
        zz = np.exp(1j * np.asarray(omega, dtype=float) * Ts)
        P = _P_of_z(Ad, Bd, Kx, zz)
        phi = np.polyval(num_phi, zz) / np.polyval(den_phi, zz)
        g = (phi * zz ** (-ell))[..., None, None]
        T = np.linalg.solve(np.eye(m) - (1.0 - g) * P, g * P)
        return -_reduce(T, i)

    unstable_count = None
    if m == 1:
        n, d = _scalar_tf(Ad, Bd, Kx)
        zl = np.zeros(ell + 1)
        zl[0] = 1.0
        base = np.polymul(np.polymul(zl, den_phi), np.polysub(d, n))
        cross = np.polymul(num_phi, n)

        def unstable_count(k: float) -> int:
            return _count_outside(np.polyadd(base, (1.0 - k) * cross))

    desc = (
        f"discrete FSP loop L(z) = -phi z^-{ell} P / (1 - (1 - z^-{ell} phi) P), "
        f"P = [G F](zI - Ad)^-1 Bd, Ts = {Ts:g} s (ERRATA E16)"
    )
    if m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name="predictor",
        Ts=Ts,
        omega=_discrete_grid(Ts, Ad),
        unstable_count=unstable_count,
        input_index=i,
        description=desc,
    )


def loop_from_callable(
    func: Callable[[Any], Any],
    *,
    Ts: float | None = None,
    omega: Any = None,
    open_loop_unstable: int | None = None,
    unstable_count: Callable[[float], int] | None = None,
    name: str = "custom",
    description: str = "",
) -> Loop:
    """Wrap a general loop ``L(omega) -> complex`` (e.g. one with a predictor in it).

    Parameters
    ----------
    func : callable
        ``omega -> L`` with the convention ``N(A) L = -1``; called with an array if it can.
    Ts : float, optional
        Sample time when ``func`` is ``L(exp(j omega Ts))``.
    omega : array_like, optional
        Search grid [rad/s]; default: 20001 points up to ``pi/Ts`` or on ``[1e-3, 1e3]``.
    open_loop_unstable : int, optional
        Unstable poles of ``L``; enables the Nyquist stability count.
    unstable_count : callable, optional
        Exact ``k -> unstable closed-loop poles``, if known.
    name, description : str, optional

    Returns
    -------
    Loop
    """
    probe = np.array([0.5, 1.0])
    try:
        out = np.asarray(func(probe), dtype=complex)
        vec = out.shape == probe.shape
    except Exception:  # noqa: BLE001 - fall back to element-wise calls
        vec = False
    if vec:
        response = func
    else:
        vf = np.vectorize(lambda w: complex(func(float(w))), otypes=[complex])
        response = vf  # type: ignore[assignment]
    if Ts is not None:
        Ts = _positive_scalar(Ts, "Ts")
    grid = None if omega is None else np.asarray(omega, dtype=float)
    if grid is not None and (grid.ndim != 1 or grid.size < 3 or not np.all(np.isfinite(grid))):
        raise ModelError("omega must be a 1-D finite grid with at least 3 frequencies")
    return Loop(
        response=response,
        name=name,
        Ts=Ts,
        omega=None if grid is None else np.sort(grid),
        unstable_count=unstable_count,
        open_loop_unstable=open_loop_unstable,
        description=description or "user-supplied loop",
    )


# ===================================================================== Nyquist count
def nyquist_unstable_count(
    loop: Loop, k: float, *, open_loop_unstable: int | None = None, max_refine: int = 40
) -> int:
    """Unstable closed-loop poles of ``1 + k L = 0`` by the Nyquist criterion.

    ``Z = P + N_cw`` where ``N_cw`` counts clockwise encirclements of ``-1/k`` by ``L`` along
    the imaginary axis (continuous) or the unit circle (sampled). The phase of ``L + 1/k`` is
    tracked on a grid refined until no step exceeds 0.3 rad; conjugate symmetry doubles the
    half contour. For a continuous loop the grid must end where ``|L| < 1/(2k)`` (``L``
    strictly proper, decaying beyond the grid).

    Parameters
    ----------
    loop : Loop
    k : float
        Gain replacing the nonlinearity, > 0.
    open_loop_unstable : int, optional
        ``P``; default ``loop.open_loop_unstable``.
    max_refine : int, optional
        Refinement rounds.

    Returns
    -------
    int

    Raises
    ------
    DesignError
        ``P`` unknown, the loop passes through ``-1/k``, or the count is not an integer
        (a pole on the contour or a grid too coarse).
    """
    P = loop.open_loop_unstable if open_loop_unstable is None else open_loop_unstable
    if P is None:
        raise DesignError("the Nyquist count needs the number of unstable open-loop poles of L")
    k = _positive_scalar(k, "k")
    p = -1.0 / k
    if loop.is_discrete:
        w = np.linspace(0.0, np.pi / loop.Ts, 4001)
    else:
        w = np.concatenate([[0.0], loop.grid()])
        w = np.unique(w[w >= 0])
    vals = loop(w) - p
    for _ in range(max_refine):
        if not np.all(np.isfinite(vals)):
            raise DesignError("L is not finite on the contour (a pole on it); no Nyquist count")
        dphi = np.abs(np.angle(vals[1:] / vals[:-1]))
        bad = np.flatnonzero(dphi > 0.3)
        if bad.size == 0:
            break
        mids = 0.5 * (w[bad] + w[bad + 1])
        w = np.insert(w, bad + 1, mids)
        vals = np.insert(vals, bad + 1, loop(mids) - p)
    else:
        raise DesignError("Nyquist count did not converge (L too sharp near -1/k); refine omega")
    if np.min(np.abs(vals)) < 1e-12 * abs(p):
        raise DesignError("L passes through -1/k; the closed loop is marginal at this gain")
    total = float(np.sum(np.angle(vals[1:] / vals[:-1])))
    if not loop.is_discrete:
        if abs(vals[-1] + p) > 0.5 * abs(p):
            raise DesignError(
                "the frequency grid ends before |L| has decayed below 1/(2k); extend omega"
            )
        total += float(np.angle((0.0 - p) / vals[-1]))  # tail to L(inf) = 0
    n_ccw = 2.0 * total / (2 * np.pi)
    if abs(n_ccw - round(n_ccw)) > 0.05:
        raise DesignError(f"Nyquist winding {n_ccw:.3f} is not an integer; refine omega")
    Z = int(P - round(n_ccw))
    if Z < 0:
        raise DesignError(f"Nyquist count gave {Z} unstable poles; check open_loop_unstable={P}")
    return Z


# ====================================================================== limit cycles
@dataclass(frozen=True)
class LimitCycle:
    """One limit cycle predicted by harmonic balance ``N(A) L(j omega) = -1``.

    Attributes
    ----------
    omega : float
        Frequency [rad/s].
    amplitude : float
        Amplitude ``A`` of the sinusoid at the dead-zone input ``v``.
    describing_function : float
        ``N(A)`` at the solution (``= -1/crossing``).
    crossing : complex
        ``L(j omega)`` where it meets the negative real axis.
    stable : bool or None
        Whether a small amplitude perturbation returns (``None`` if it could not be decided).
    locally_stable : bool
        Loeb's local criterion: the oscillating pole pair moves into the stable region as the
        amplitude grows (``Im dL/domega * dN/dA < 0``). Necessary, not sufficient.
    stability_method : str
        ``"closed-loop poles"`` (exact count with the dead zone replaced by ``N(A)``),
        ``"nyquist"`` (winding count) or ``"loeb"`` (local criterion only).
    unstable_poles : tuple
        Unstable closed-loop poles with the nonlinearity replaced by its gain ``N`` at an
        amplitude just below and just above ``A`` (``None`` when unknown). A stable limit cycle
        has ``(2, 0)``: smaller oscillations grow, larger ones decay.
    bias : float
        Mean of ``v`` (nonzero for an asymmetric dead zone; dual-input DF).
    input_index : int
        Input whose dead zone oscillates.
    """

    omega: float
    amplitude: float
    describing_function: float
    crossing: complex
    stable: bool | None
    locally_stable: bool
    stability_method: str
    unstable_poles: tuple[int | None, int | None] = (None, None)
    bias: float = 0.0
    input_index: int = 0

    @property
    def period(self) -> float:
        """Period ``2 pi / omega`` [s]."""
        return 2 * np.pi / self.omega

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "omega": float(self.omega),
            "amplitude": float(self.amplitude),
            "describing_function": float(self.describing_function),
            "crossing": [float(self.crossing.real), float(self.crossing.imag)],
            "stable": None if self.stable is None else bool(self.stable),
            "locally_stable": bool(self.locally_stable),
            "stability_method": self.stability_method,
            "unstable_poles": [None if z is None else int(z) for z in self.unstable_poles],
            "bias": float(self.bias),
            "input": int(self.input_index),
            "period": float(self.period),
        }


@dataclass(frozen=True)
class LimitCycleAnalysis:
    """Result of :func:`analyze_limit_cycles` / :func:`predict_limit_cycles`.

    Attributes
    ----------
    loop : Loop
        The loop analysed (callable, for plots).
    nonlinearity : DeadZone or object
        The nonlinearity (a single-input :class:`DeadZone` for dead zones).
    limit_cycles : list of LimitCycle
        Sorted by frequency; empty when harmonic balance has no solution.
    note : str
        How the result was obtained, or why the list is empty.
    other_crossings : list of (float, complex)
        Crossings ``(omega, L)`` of the negative real axis that ``-1/N(A)`` does not cover.
    unstable_poles_small, unstable_poles_linear : int or None
        Unstable closed-loop poles with the nonlinearity replaced by the gain ``N -> 0``
        (small amplitudes) and ``N = 1`` (large amplitudes; the linear design).
    """

    loop: Loop
    nonlinearity: Any
    limit_cycles: list[LimitCycle]
    note: str
    other_crossings: list[tuple[float, complex]] = field(default_factory=list)
    unstable_poles_small: int | None = None
    unstable_poles_linear: int | None = None

    def __len__(self) -> int:
        return len(self.limit_cycles)

    def __iter__(self):  # noqa: ANN204 - plain iterator
        return iter(self.limit_cycles)

    @property
    def stable(self) -> list[LimitCycle]:
        """The limit cycles judged stable."""
        return [lc for lc in self.limit_cycles if lc.stable]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary ``{"loop", "limit_cycles", "note", ...}``."""
        out: dict[str, Any] = {
            "loop": self.loop.name,
            "loop_description": self.loop.description,
            "limit_cycles": [lc.to_dict() for lc in self.limit_cycles],
            "note": self.note,
            "other_crossings": [
                {"omega": float(w), "crossing": [float(c.real), float(c.imag)]}
                for w, c in self.other_crossings
            ],
            "unstable_poles_small_amplitude": self.unstable_poles_small,
            "unstable_poles_linear": self.unstable_poles_linear,
        }
        if self.loop.Ts is not None:
            out["Ts"] = float(self.loop.Ts)
        if isinstance(self.nonlinearity, DeadZone):
            out["dead_zone"] = {
                "right": [float(x) for x in self.nonlinearity.right],
                "left": [float(x) for x in self.nonlinearity.left],
            }
        return out

    #: Columns of :meth:`to_pandas`, in order.
    COLUMNS = ("loop", "omega", "amplitude", "describing_function", "crossing_re",
               "crossing_im", "stable", "locally_stable", "stability_method", "unstable_below",
               "unstable_above", "bias", "input", "period")

    def plot(
        self,
        kind: str = "both",
        *,
        ax: Any = None,
        path: Any = None,
        amplitude_unit: str = "",
    ) -> Any:
        """Draw the analysis: Nyquist curve with ``-1/N(A)``, ``N(A)``, or both.

        The drawing code is :mod:`receptance.plots.deadzone`, imported here so that
        importing this module does not import matplotlib.

        Parameters
        ----------
        kind : {"both", "nyquist", "describing_function"}
            ``"both"``: the two side by side (Figs. 4.40 and 4.41 B,
            :func:`~receptance.plots.deadzone.plot_limit_cycles`); ``"describing_function"``
            needs a single-input :class:`DeadZone`.
        ax : matplotlib.axes.Axes, optional
            Draw into these axes (``"nyquist"`` and ``"describing_function"`` only).
        path : path-like, optional
            Save the figure as PNG.
        amplitude_unit : str, optional
            Unit of ``v`` for the amplitude axis.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            An unknown ``kind``, or ``ax`` with ``kind="both"``.
        """
        from receptance.plots import deadzone as pdz

        if kind == "nyquist":
            return pdz.plot_nyquist(self, ax=ax, path=path)
        if kind == "describing_function":
            return pdz.plot_describing_function(self, ax=ax, path=path,
                                                amplitude_unit=amplitude_unit)
        if kind == "both":
            if ax is not None:
                raise ValueError("kind='both' draws a figure of two axes; ax is for one panel")
            return pdz.plot_limit_cycles(self, path=path, amplitude_unit=amplitude_unit)
        raise ValueError(
            f"kind must be 'both', 'nyquist' or 'describing_function', got {kind!r}"
        )

    def to_pandas(self) -> Any:
        """The predicted limit cycles as a data frame, one row each (sorted by frequency).

        Columns (:attr:`COLUMNS`): ``loop`` (its name), ``omega`` [rad/s], ``amplitude``
        (of ``v``), ``describing_function`` (``N(A)``), ``crossing_re``/``crossing_im``
        (``L(j omega)``), ``stable`` (None: undecided), ``locally_stable``,
        ``stability_method``, ``unstable_below``/``unstable_above`` (closed-loop poles just
        below/above ``A``), ``bias``, ``input`` (0-based), ``period`` [s]. No limit cycle:
        no rows, the same columns. Needs pandas (the ``data`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        rows = [
            (self.loop.name, float(lc.omega), float(lc.amplitude),
             float(lc.describing_function), float(lc.crossing.real), float(lc.crossing.imag),
             lc.stable, bool(lc.locally_stable), lc.stability_method, lc.unstable_poles[0],
             lc.unstable_poles[1], float(lc.bias), int(lc.input_index), float(lc.period))
            for lc in self.limit_cycles
        ]
        frame = pd.DataFrame(rows, columns=list(self.COLUMNS))
        return frame.astype({"stable": object, "unstable_below": object,
                             "unstable_above": object})


def _real_axis_crossings(loop: Loop, omega: np.ndarray) -> list[tuple[float, complex]]:
    """All ``omega`` where ``Im L = 0`` with ``Re L < 0`` (sign changes refined by brentq)."""
    w = np.asarray(omega, dtype=float)
    vals = loop(w)
    finite = np.isfinite(vals)
    sign = np.sign(vals.imag)
    ok = finite[:-1] & finite[1:]
    zero = np.flatnonzero(ok & (sign[:-1] == 0))
    change = np.flatnonzero(ok & (sign[:-1] * sign[1:] < 0))
    out: list[tuple[float, complex]] = []
    for j in np.union1d(zero, change):
        if sign[j] == 0:
            cand = float(w[j])
        else:
            cand = brentq(
                lambda x: float(loop(np.array([x]))[0].imag), w[j], w[j + 1], xtol=1e-14,
                rtol=4 * np.finfo(float).eps, maxiter=200,
            )
        c = complex(loop(np.array([cand]))[0])
        if not np.isfinite(c) or abs(c.imag) > 1e-6 * max(abs(c), 1e-300) or c.real >= 0:
            continue  # a pole (Im jumps through infinity) or the positive real axis
        if out and abs(out[-1][0] - cand) <= 1e-12 * max(1.0, cand):
            continue
        out.append((cand, c))
    return out


def _panel_describing_function(
    fv: Callable[[np.ndarray], np.ndarray], A: np.ndarray, panels: int = 256, nodes: int = 6
) -> np.ndarray:
    """``b1 / A`` by a composite Gauss-Legendre rule (for scanning only, ~1e-6 at kinks)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    h = 2 * np.pi / panels
    theta = (np.arange(panels)[:, None] + 0.5 * (x + 1)) * h
    weights = np.broadcast_to(0.5 * h * w, theta.shape).ravel()
    st = np.sin(theta.ravel())
    vals = fv(np.asarray(A, dtype=float)[:, None] * st)
    return (vals * st) @ weights / np.pi / np.asarray(A, dtype=float)


class _DFModel:
    """Describing function ``N(A)`` (real), its range and an optional bias balance."""

    def __init__(self, nonlinearity: Any, loop: Loop, amplitude_range: tuple[float, float] | None):
        self.dead_zone: DeadZone | None = None
        self.bias_gain: float | None = None  # L(0) for the bias balance
        if isinstance(nonlinearity, DeadZone):
            dz = nonlinearity.channel(loop.input_index) if nonlinearity.m > 1 else nonlinearity
            self.dead_zone = dz
            r, l_ = float(dz.right[0]), float(dz.left[0])
            self.r, self.l = r, l_
            lo = max(min(r, l_), 1e-12 * max(r, l_, 1.0))
            self.range = (lo, max(r, l_, lo) * 1e8)
            if r != l_:
                L0 = complex(loop(np.array([0.0]))[0])
                self.bias_gain = L0.real if np.isfinite(L0) else np.inf
        else:
            if amplitude_range is None:
                raise DesignError(
                    "give amplitude_range=(A_min, A_max) for a nonlinearity other than DeadZone"
                )
            self.range = (float(amplitude_range[0]), float(amplitude_range[1]))
            if hasattr(nonlinearity, "describing_function"):
                self._df = lambda A: np.asarray(
                    np.vectorize(nonlinearity.describing_function, otypes=[complex])(A)
                )
            elif callable(nonlinearity):
                self._df = lambda A: first_harmonic(nonlinearity, A).N
                fv = _vectorised(nonlinearity)
                self._scan = lambda A: _panel_describing_function(fv, A)
            else:
                raise DesignError("nonlinearity must be a DeadZone, have describing_function, "
                                  "or be a callable u -> f(u)")
        lo, hi = self.range
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise DesignError(f"amplitude range must satisfy 0 < A_min < A_max, got {self.range}")

    def bias(self, A: Any) -> np.ndarray:
        """Mean of ``v`` solving ``B = -L(0) mean(rho(B + A sin))`` (0 if symmetric).

        Vectorised over ``A``; among several solutions the one nearest zero is taken, NaN
        where there is none.
        """
        A = np.atleast_1d(np.asarray(A, dtype=float))
        if self.bias_gain is None or self.bias_gain == 0:
            return np.zeros_like(A)
        L0 = self.bias_gain
        r, l_ = self.r, self.l

        def g(a: np.ndarray, B: np.ndarray) -> np.ndarray:
            mean = dead_zone_harmonics(a, r, l_, bias=B).mean
            return mean if not np.isfinite(L0) else B + L0 * mean

        span = 10.0 * (A + r + l_) * (max(1.0, abs(L0)) if np.isfinite(L0) else 1.0)
        Bg = span[:, None] * np.linspace(-1.0, 1.0, 401)
        vals = g(A[:, None], Bg)
        sg = np.sign(vals)
        bracket = sg[:, :-1] * sg[:, 1:] <= 0
        score = np.where(bracket, np.abs(Bg[:, :-1] + Bg[:, 1:]), np.inf)
        j = np.argmin(score, axis=1)
        rows = np.arange(A.size)
        has = np.isfinite(score[rows, j])
        lo, hi = Bg[rows, j], Bg[rows, j + 1]
        glo = vals[rows, j]
        for _ in range(80):  # vectorised bisection
            mid = 0.5 * (lo + hi)
            gm = g(A, mid)
            same = (np.sign(gm) == np.sign(glo)) & (glo != 0)
            lo = np.where(same, mid, lo)
            glo = np.where(same, gm, glo)
            hi = np.where(same, hi, mid)
        root = np.where(glo == 0, lo, 0.5 * (lo + hi))
        return np.where(has, root, np.nan)

    def N(self, A: Any) -> np.ndarray:
        """Real describing function at ``A`` (with the balanced bias for a dead zone)."""
        A = np.atleast_1d(np.asarray(A, dtype=float))
        if self.dead_zone is not None:
            if self.r == self.l:
                return describing_function(A, self.r)
            B = self.bias(A)
            out = np.full(A.shape, np.nan)
            ok = np.isfinite(B)
            if np.any(ok):
                out[ok] = dead_zone_harmonics(A[ok], self.r, self.l, bias=B[ok]).N.real
            return out
        val = np.asarray(self._df(A), dtype=complex).reshape(A.shape)
        if np.any(np.abs(val.imag) > 1e-9 * np.maximum(1.0, np.abs(val))):
            raise DesignError(
                "the describing function is complex (a nonlinearity with memory); only real "
                "describing functions are handled (harmonic balance on the real axis)"
            )
        return val.real

    def solve(self, k0: float) -> list[float]:
        """Amplitudes with ``N(A) = k0`` (bounded root finding on a bracketing grid)."""
        lo, hi = self.range

        def f(a: float) -> float:
            return float(self.N(a)[0]) - k0

        if self.dead_zone is not None and self.r == self.l:
            d = self.r  # N is monotone on (d, inf): one root
            if d == 0 or not (0 < k0 < 1):
                return []
            a_hi = 2.0 * d
            while f(a_hi) < 0:
                a_hi *= 2.0
            return [brentq(f, d, a_hi, xtol=1e-15 * a_hi, rtol=4 * np.finfo(float).eps)]
        grid = np.geomspace(lo * (1 + 1e-12), hi, 1201)
        # a static map without known kinks: scan with a fixed panel rule, refine adaptively
        scan = getattr(self, "_scan", None)
        vals = (scan(grid) if scan is not None else self.N(grid)) - k0
        roots = []
        ok = np.isfinite(vals[:-1]) & np.isfinite(vals[1:])
        for j in np.flatnonzero(ok & ((vals[:-1] == 0) | (vals[:-1] * vals[1:] < 0))):
            if vals[j] == 0:
                roots.append(float(grid[j]))
            else:
                roots.append(brentq(f, grid[j], grid[j + 1], xtol=1e-14 * grid[j + 1]))
        return roots


def predict_limit_cycles(
    loop: Loop,
    nonlinearity: Any,
    *,
    omega: Any = None,
    amplitude_range: tuple[float, float] | None = None,
) -> LimitCycleAnalysis:
    """Limit cycles by harmonic balance ``N(A) L(j omega) = -1`` (eqs. 2.38-2.39).

    Every crossing of ``L`` with the negative real axis is found on the frequency grid (sign
    changes of ``Im L`` refined with ``brentq``); where the locus ``-1/N(A)`` covers it
    (``(-inf, -1)`` for a dead zone) the amplitude is solved with a bounded root finder on
    ``N(A) = -1/L``. Stability (section 2.2.1): the dead zone is replaced by the gain ``N`` just
    above and below ``N(A0)``; the limit cycle is stable when the loop with the gain of a
    slightly larger amplitude has no unstable pole (counted exactly when the loop provides it,
    else by the Nyquist criterion, else only Loeb's local criterion is reported).

    For an asymmetric dead zone the mean of ``v`` is balanced too (dual-input describing
    function, ``B = -L(0) mean(rho(B + A sin))``); the frequency is unchanged because ``N`` is
    real.

    Parameters
    ----------
    loop : Loop
        From :func:`delay_free_loop`, :func:`sampled_loop`, :func:`predictor_loop` or
        :func:`loop_from_callable`.
    nonlinearity : DeadZone or object
        A :class:`DeadZone` (for ``m > 1`` the channel ``loop.input_index`` is used), an
        object with a real ``describing_function(A)``, or a static map ``u -> f(u)``.
    omega : array_like, optional
        Frequency grid [rad/s]; default ``loop.grid()``.
    amplitude_range : tuple of float, optional
        Amplitudes searched for a nonlinearity other than a dead zone.

    Returns
    -------
    LimitCycleAnalysis
    """
    model = _DFModel(nonlinearity, loop, amplitude_range)
    grid = loop.grid() if omega is None else np.sort(np.asarray(omega, dtype=float))
    if loop.is_discrete:
        grid = grid[(grid > 0) & (grid < np.pi / loop.Ts)]
    else:
        grid = grid[grid > 0]
    if grid.size < 3:
        raise DesignError("the frequency grid needs at least 3 positive frequencies")
    crossings = _real_axis_crossings(loop, grid)
    cycles: list[LimitCycle] = []
    others: list[tuple[float, complex]] = []
    for w0, c in crossings:
        k0 = -1.0 / c.real
        amps = model.solve(k0)
        if not amps:
            others.append((w0, c))
            continue
        for A0 in amps:
            cycles.append(_classify(loop, model, w0, c, k0, A0))
    cycles.sort(key=lambda lc: lc.omega)
    span = f"omega in [{grid[0]:.4g}, {grid[-1]:.4g}] rad/s"
    z_small, z_linear = _count_or_none(loop, 1e-9), _count_or_none(loop, 1.0)
    if cycles:
        note = (
            f"harmonic balance N(A) L(jw) = -1 on the {loop.name} loop ({loop.description}); "
            f"{len(cycles)} solution(s) for {span}"
        )
        if model.dead_zone is not None and model.r != model.l:
            note += "; asymmetric dead zone: bias of v balanced with the dual-input DF"
    else:
        if not crossings:
            why = f"L never crosses the negative real axis for {span}"
        else:
            shown = sorted(crossings, key=lambda wc: wc[1].real)[:3]
            where = ", ".join(f"{c.real:.4g} at {w:.4g} rad/s" for w, c in shown)
            more = f" (and {len(crossings) - 3} more nearer 0)" if len(crossings) > 3 else ""
            locus = " = (-inf, -1) of a dead zone" if model.dead_zone is not None else ""
            why = (
                f"L crosses the negative real axis only at {where}{more}, outside the "
                f"locus -1/N(A){locus}"
            )
        note = f"no limit cycle predicted on the {loop.name} loop: {why}"
    if z_linear is not None and z_small is not None:
        note += (
            f"; closed loop with the nonlinearity replaced by the gain N = 1: {z_linear} unstable "
            f"pole(s), by N -> 0 (small amplitudes): {z_small}"
        )
        if not cycles and z_linear > 0:
            note += " (the loop is unstable for large amplitudes too: expect divergence)"
    return LimitCycleAnalysis(
        loop=loop,
        nonlinearity=model.dead_zone if model.dead_zone is not None else nonlinearity,
        limit_cycles=cycles,
        note=note,
        other_crossings=others,
        unstable_poles_small=z_small,
        unstable_poles_linear=z_linear,
    )


def _count_or_none(loop: Loop, k: float) -> int | None:
    """Unstable closed-loop poles with the nonlinearity replaced by ``k`` (None if unknown)."""
    try:
        if loop.unstable_count is not None:
            return int(loop.unstable_count(k))
        if loop.open_loop_unstable is not None:
            return nyquist_unstable_count(loop, k)
    except DesignError:
        return None
    return None


def _classify(
    loop: Loop, model: _DFModel, w0: float, c: complex, k0: float, A0: float
) -> LimitCycle:
    """Stability of the harmonic-balance solution (``w0``, ``A0``)."""
    hA = 1e-6 * A0
    Nm, Np = model.N(np.array([A0 - hA, A0 + hA]))
    dN = float(Np - Nm) / (2 * hA)
    hw = 1e-6 * max(1.0, w0)
    if loop.is_discrete:
        hw = min(hw, 0.5 * (np.pi / loop.Ts - w0))
    Lp, Lm = loop(np.array([w0 + hw, w0 - hw]))
    dL = (Lp - Lm) / (2 * hw)
    locally = bool(dL.imag * dN < 0)
    dk = 1e-4 * k0
    k_up = k0 + np.sign(dN) * dk if dN != 0 else k0 + dk
    k_down = k0 - np.sign(dN) * dk if dN != 0 else k0 - dk
    counts: tuple[int | None, int | None] = (None, None)
    method = "loeb"
    if loop.unstable_count is not None:
        counts = (loop.unstable_count(k_down), loop.unstable_count(k_up))
        method = "closed-loop poles"
    elif loop.open_loop_unstable is not None:
        try:
            counts = (nyquist_unstable_count(loop, k_down), nyquist_unstable_count(loop, k_up))
            method = "nyquist"
        except DesignError:
            counts = (None, None)
    stable = locally if counts[1] is None else bool(counts[1] == 0)
    bias = float(model.bias(A0)[0]) if model.dead_zone is not None else 0.0
    return LimitCycle(
        omega=float(w0),
        amplitude=float(A0),
        describing_function=float(model.N(A0)[0]),
        crossing=c,
        stable=stable,
        locally_stable=locally,
        stability_method=method,
        unstable_poles=counts,
        bias=float(bias) if np.isfinite(bias) else 0.0,
        input_index=loop.input_index,
    )


def analyze_limit_cycles(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    right: Any,
    left: Any = None,
    *,
    delay: float = 0.0,
    loop: str = "delay-free",
    Ts: float | None = None,
    filter_num: Any = None,
    filter_den: Any = None,
    filter: Any = None,  # noqa: A002 - matches the predictor module's name
    input_index: int = 0,
) -> LimitCycleAnalysis:
    """Dead-zone limit cycles of a receptance loop, ready for the CLI (``.to_dict()``).

    Parameters
    ----------
    system : SecondOrderSystem
        Plant (nominal model).
    F, G : array_like
        Gains of ``v = F x' + G x``.
    right, left : array_like
        Dead-zone break-point magnitudes (per input, or scalars).
    delay : float, optional
        Input delay ``tau`` [s]; used by the ``"delayed"``, ``"sampled"`` (none: ideal) and
        ``"predictor"`` loops as described below.
    loop : {"delay-free", "delayed", "sampled", "predictor"}
        ``"delay-free"``: eq. (2.39), continuous, no delay (the ideal predictor; the
        dissertation's analysis). ``"delayed"``: the continuous loop times ``exp(-j w tau)``,
        no predictor. ``"sampled"``: ZOH at ``Ts``, no delay (sampled ideal predictor, or FSP
        model driven by ``u_bar``). ``"predictor"``: the discrete FSP with model driven by
        ``v`` and filter ``phi(z)`` (ERRATA E16), delay ``l = tau/Ts``.
    Ts : float, optional
        Sample time [s] (``"sampled"``, ``"predictor"``).
    filter_num, filter_den : array_like, optional
        ``phi(z)`` for ``"predictor"`` (highest power first).
    filter : object, optional
        Object with ``.num``/``.den`` instead of the arrays.
    input_index : int, optional
        Input analysed when ``m > 1`` (the others are treated as linear).

    Returns
    -------
    LimitCycleAnalysis

    Raises
    ------
    ModelError, DesignError
        Bad break points, unknown loop name, missing ``Ts`` or filter, delay not a multiple of
        ``Ts``.
    """
    if not isinstance(system, SecondOrderSystem):
        raise ModelError("system must be a SecondOrderSystem")
    dz = DeadZone(right, left)
    if dz.m not in (1, system.m):
        raise ModelError(f"the dead zone has {dz.m} inputs but the system has m={system.m}")
    if loop not in LOOP_KINDS:
        raise DesignError(f"loop must be one of {', '.join(LOOP_KINDS)}; got {loop!r}")
    if loop in ("sampled", "predictor") and Ts is None:
        raise DesignError(f"the {loop} loop needs the sample time Ts")
    if loop == "delay-free":
        lp = delay_free_loop(system, F, G, input_index=input_index)
    elif loop == "delayed":
        lp = delay_free_loop(system, F, G, delay=delay, input_index=input_index)
    elif loop == "sampled":
        lp = sampled_loop(system, F, G, Ts, input_index=input_index)  # type: ignore[arg-type]
    else:
        ell = _delay_steps(delay, Ts)  # type: ignore[arg-type]
        lp = predictor_loop(
            system, F, G, Ts, ell, filter_num, filter_den,  # type: ignore[arg-type]
            filter=filter, input_index=input_index,
        )
    ch = dz if dz.m == 1 else dz.channel(lp.input_index)
    result = predict_limit_cycles(lp, ch)
    if loop == "delay-free" and delay > 0:
        note = result.note + (
            f"; the input delay {delay:g} s is not in this loop (ideal predictor); see the "
            "'predictor' loop for what the discrete FSP does (ERRATA E16)"
        )
        result = dataclasses.replace(result, note=note)
    return result
