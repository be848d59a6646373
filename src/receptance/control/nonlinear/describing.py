"""Describing functions of a dead zone and of any static map (eqs. 2.36-2.37, Appendix A).

``A`` is the amplitude of the sinusoid at the dead-zone **input** (ERRATA E12-E15).

- :func:`describing_function` -- the closed form (2.37) and its asymmetric form;
  :func:`negative_inverse_describing_function` -- ``-1/N(A)``, the locus of harmonic balance;
- :func:`dead_zone_harmonics` -- first harmonic and mean in closed form, with a bias
  (the dual-input describing function of an asymmetric dead zone), :class:`FirstHarmonic`;
- :func:`first_harmonic` -- the numerical Fourier integral, for any static map;
- ``DeadZoneNonlinearity`` -- the python-control ``DescribingFunctionNonlinearity`` subclass,
  built on first access (python-control is slow to import).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import quad_vec

from receptance.control.nonlinear._checks import _amplitudes, _break_points
from receptance.errors import ModelError

__all__ = [
    "DeadZoneNonlinearity",  # noqa: F822 - built lazily by __getattr__
    "FirstHarmonic",
    "dead_zone_harmonics",
    "describing_function",
    "first_harmonic",
    "negative_inverse_describing_function",
]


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
            # rho(x), eq. (2.33), written out: deadzone.dead_zone's module imports this one
            x = np.asarray(x, dtype=float)
            y = x - np.clip(x, -self.left, self.right)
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


