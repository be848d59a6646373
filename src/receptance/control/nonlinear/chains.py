"""Describing functions and limit cycles of an actuator chain (issue 14, item 2).

One input's actuator, in the order the plant applies it (``simulation/loop.py``
``_actuator``): dead zone ``rho`` -> saturation ``sat`` -> backlash (play operator), each
optional (:class:`ActuatorChain`).

Harmonics of ``f(B + A sin(theta))`` (first harmonic and mean; ``FirstHarmonic``):

- **static part** (dead zone and/or saturation), closed form. Every such map is a sum of
  clips: ``sat(u) = clip(u, lo, hi)``, ``rho(u) = u - clip(u, -b_l, b_r)`` and the series
  ``sat(rho(u)) = clip(u, -(b_l + |lo|), b_r + hi) - clip(u, -b_l, b_r)``; the clip's
  harmonics with a bias are those of :func:`~.describing.dead_zone_harmonics` (with infinite
  limits allowed). Symmetric saturation: ``N = (2/pi)[asin(s/A) + (s/A) sqrt(1 - (s/A)^2)]``.
- **backlash alone**, closed form (Gelb & Vander Velde): for total play ``b = b_r + b_l`` and
  ``A > b/2``, ``N = (1 + f(1 - b/A))/2 - j (2 b/A - (b/A)^2)/pi`` with
  ``f(x) = (2/pi)(asin x + x sqrt(1 - x^2))``; ``N = 0`` for ``A <= b/2`` (the gear does not
  leave the gap). The asymmetric play operator's periodic output is the symmetric one of
  half-width ``(b_r + b_l)/2`` shifted by ``(b_l - b_r)/2``: same ``N``, a mean added.
- **static part then backlash**, numerical: the steady periodic output of the play operator
  driven by the monotone static output ``g`` is explicit --
  ``y = max(g - b_r, g_min + b_l)`` on the rising half (``theta`` in ``[-pi/2, pi/2]``),
  ``y = min(g + b_l, g_max - b_r)`` on the falling half -- and piecewise smooth between the
  angles where ``u`` crosses a break point or ``y`` leaves a flat; each piece is integrated by
  Gauss-Legendre quadrature (to rounding). When ``g_max - g_min <= b_r + b_l`` the output is
  stuck (any constant in the gap is periodic): ``N = 0``, the mean is the gap's centre.

Harmonic balance with a complex ``N`` (backlash has memory): ``N(A) L(j omega) = -1`` is two
real equations in ``(A, omega)``. :func:`predict_chain_limit_cycles` intersects the Nyquist
curve ``L(j omega)`` with the locus ``-1/N(A)`` as polylines, refines each intersection by
Newton's method (``scipy.optimize.root``), and classifies it by Loeb's criterion in its
complex form: the cycle is stable when increasing ``A`` moves ``-1/N`` to the left of the
curve ``L(j omega)`` traversed with increasing ``omega``, ``Im(conj(dL/d omega) dC/dA) > 0``
with ``C = -1/N`` (for a real ``N`` this is the criterion of
:mod:`~.limit_cycles`). It works on every :class:`~.loops.Loop` (delay-free, delayed, sampled,
predictor). For an asymmetric chain the mean of ``v`` is balanced too (dual-input DF,
``B = -L(0) mean(f(B + A sin))``), as for the dead zone.

A describing function predicts amplitudes and frequencies to a few per cent when the linear
part filters the harmonics well (low-pass, here the structure's resonances); it is a
first-harmonic approximation, not a bound (see docs/nonlinearities.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq, root

from receptance.control.nonlinear._checks import _amplitudes, _break_points
from receptance.control.nonlinear.actuators import _widths, backlash, saturation_limits
from receptance.control.nonlinear.describing import FirstHarmonic
from receptance.control.nonlinear.loops import Loop
from receptance.errors import DesignError, ModelError

__all__ = [
    "ActuatorChain",
    "ChainLimitCycle",
    "ChainLimitCycles",
    "backlash_describing_function",
    "predict_chain_limit_cycles",
    "saturation_describing_function",
]

_GL = np.polynomial.legendre.leggauss(24)


# ---------------------------------------------------------------- closed forms
def _clip_harmonics(a: np.ndarray, B: np.ndarray, hi: float, lo: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and ``b1`` of ``clip(B + a sin, lo, hi)``, ``lo < hi``, infinite limits allowed."""
    al = np.clip((hi - B) / a, -1.0, 1.0) if np.isfinite(hi) else np.ones_like(a * B)
    be = np.clip((lo - B) / a, -1.0, 1.0) if np.isfinite(lo) else -np.ones_like(a * B)
    ca, cb = np.sqrt(1.0 - al * al), np.sqrt(1.0 - be * be)
    asa, asb = np.arcsin(al), np.arcsin(be)
    hca = hi * ca if np.isfinite(hi) else 0.0 * ca
    hsa = hi * (np.pi / 2 - asa) if np.isfinite(hi) else 0.0 * asa
    lcb = lo * cb if np.isfinite(lo) else 0.0 * cb
    lsb = lo * (asb + np.pi / 2) if np.isfinite(lo) else 0.0 * asb
    b1 = (2.0 / np.pi) * (hca + B * (cb - ca) + 0.5 * a * ((asa - al * ca) - (asb - be * cb))
                          - lcb)
    mean = (1.0 / np.pi) * (hsa + B * (asa - asb) + a * (cb - ca) + lsb)
    return mean, b1


def saturation_describing_function(A: Any, upper: float, lower: float | None = None,
                                   ) -> np.ndarray:
    """Describing function of ``clip(u, lower, upper)`` for a zero-mean sinusoid.

    Symmetric (``lower = -upper``, the default): ``N = 1`` for ``A <= s``, else
    ``N = (2/pi)[asin(s/A) + (s/A) sqrt(1 - (s/A)^2)]``. Asymmetric: ``(N_up + N_low)/2``
    (each half wave meets one limit; the output then has a mean too, see
    :meth:`ActuatorChain.harmonics`).

    Parameters
    ----------
    A : array_like
        Amplitudes, > 0.
    upper : float
        Upper limit, > 0.
    lower : float, optional
        Lower limit, < 0 (signed); default ``-upper``.

    Returns
    -------
    ndarray
        Real ``N(A)`` in ``(0, 1]``.
    """
    a = _amplitudes(A)
    lower = -float(upper) if lower is None else float(lower)
    up, lo = (float(x) for x in saturation_limits(upper, lower))

    def half(s: float) -> np.ndarray:
        x = np.clip(s / a, 0.0, 1.0)
        return (2.0 / np.pi) * (np.arcsin(x) + x * np.sqrt(1.0 - x * x))

    return half(up) if up == -lo else 0.5 * (half(up) + half(-lo))


def backlash_describing_function(A: Any, right: float, left: float | None = None) -> np.ndarray:
    """Describing function of the play operator (total play ``b = right + left``), complex.

    ``N = (1 + f(1 - b/A))/2 - j (2 b/A - (b/A)^2)/pi`` for ``A > b/2``, else 0, with
    ``f(x) = (2/pi)(asin x + x sqrt(1 - x^2))``.

    Parameters
    ----------
    A : array_like
        Amplitudes, > 0.
    right, left : float
        Widths ``>= 0`` (``left`` defaults to ``right``).

    Returns
    -------
    ndarray of complex
    """
    a = _amplitudes(A)
    r = float(_widths(right, "backlash right width"))
    l_ = r if left is None else float(_widths(left, "backlash left width"))
    b = r + l_
    x = np.clip(1.0 - b / a, -1.0, 1.0)
    f = (2.0 / np.pi) * (np.arcsin(x) + x * np.sqrt(1.0 - x * x))
    N = 0.5 * (1.0 + f) - 1j * (2.0 * b / a - (b / a) ** 2) / np.pi
    return np.where(a > b / 2, N, 0.0 + 0.0j)


# ---------------------------------------------------------------- the chain
@dataclass(frozen=True)
class ActuatorChain:
    """One input's actuator: dead zone -> saturation -> backlash (each optional).

    Parameters
    ----------
    dead_zone : (right, left), optional
        Break-point magnitudes ``>= 0``.
    saturation : (upper, lower), optional
        Signed limits ``lower < 0 < upper`` (``+-inf``: no limit that side).
    backlash : (right, left), optional
        Play widths ``>= 0``.
    """

    dead_zone: tuple[float, float] | None = None
    saturation: tuple[float, float] | None = None
    backlash: tuple[float, float] | None = None
    _kinks: tuple[float, ...] = field(init=False, repr=False, default=())

    def __post_init__(self) -> None:
        kinks: list[float] = []
        r = l_ = 0.0
        if self.dead_zone is not None:
            r, l_ = (float(_break_points(x, "dead-zone break point")) for x in self.dead_zone)
            object.__setattr__(self, "dead_zone", (r, l_))
            kinks += [r, -l_]
        if self.saturation is not None:
            up, lo = (float(x) for x in saturation_limits(*self.saturation))
            object.__setattr__(self, "saturation", (up, lo))
            kinks += [x for x in (r + up, -l_ + lo) if np.isfinite(x)]
        if self.backlash is not None:
            br, bl = (float(_widths(x, "backlash width")) for x in self.backlash)
            object.__setattr__(self, "backlash", (br, bl))
        object.__setattr__(self, "_kinks", tuple(kinks))

    # ------------------------------------------------------------ maps
    def static(self, u: Any) -> np.ndarray:
        """Dead zone then saturation (the memoryless part)."""
        y = np.asarray(u, dtype=float)
        if self.dead_zone is not None:
            r, l_ = self.dead_zone
            y = y - np.clip(y, -l_, r)
        if self.saturation is not None:
            y = np.clip(y, self.saturation[1], self.saturation[0])
        return y

    def apply(self, u: Any, initial: float = 0.0) -> np.ndarray:
        """The whole chain on a sampled sequence (time along axis 0; the reference maps)."""
        y = self.static(u)
        if self.backlash is None:
            return y
        return backlash(y, self.backlash[0], self.backlash[1], initial=initial)

    @property
    def symmetric(self) -> bool:
        """Whether an odd input gives a zero-mean output (no bias to balance)."""
        ok = self.dead_zone is None or self.dead_zone[0] == self.dead_zone[1]
        ok &= self.saturation is None or self.saturation[0] == -self.saturation[1]
        return bool(ok and (self.backlash is None or self.backlash[0] == self.backlash[1]))

    def threshold(self) -> float:
        """The amplitude of a zero-mean sinusoid below which the output has no first harmonic.

        Dead zone: ``min(b_r, b_l)``; with backlash, the smallest ``A`` whose static swing
        ``g(A) - g(-A)`` exceeds the play ``b_r' + b_l'`` (``inf`` if a saturation never lets
        it); otherwise 0.
        """
        if self.backlash is None:
            return 0.0 if self.dead_zone is None else float(min(self.dead_zone))
        play = float(sum(self.backlash))

        def swing(a: float) -> float:
            return float(self.static(a) - self.static(-a)) - play

        top = 1.0 + 2.0 * play + 2.0 * sum(self.dead_zone or (0.0, 0.0))
        if swing(top) <= 0:
            return float("inf")  # the saturation's range is within the play
        return float(brentq(swing, 0.0, top, xtol=1e-15 * top)) if swing(0.0) < 0 else 0.0

    # ------------------------------------------------------------ harmonics
    def harmonics(self, A: Any, bias: Any = 0.0) -> FirstHarmonic:
        """First harmonic and mean of the chain's steady output for ``bias + A sin(theta)``.

        Closed form without backlash or with backlash alone; Gauss-Legendre quadrature on the
        smooth pieces of the explicit periodic output otherwise (module docstring).

        Parameters
        ----------
        A : array_like
            Amplitudes, > 0.
        bias : array_like, optional
            Input offset (broadcast against ``A``).

        Returns
        -------
        FirstHarmonic
            ``.N`` (complex with backlash), ``.mean``.
        """
        a = _amplitudes(A)
        B = np.asarray(bias, dtype=float)
        if not np.all(np.isfinite(B)):
            raise ModelError("bias must be finite")
        a, B = (np.array(x, dtype=float) for x in np.broadcast_arrays(a, B))
        if self.backlash is None:
            mean, b1 = self._static_closed(a, B)
            return FirstHarmonic(A=a, bias=B, a0=2 * mean, a1=np.zeros_like(a), b1=b1)
        if self.dead_zone is None and self.saturation is None:
            br, bl = self.backlash
            N = backlash_describing_function(a, br, bl)
            stuck = a <= 0.5 * (br + bl)
            mean = B + 0.5 * (bl - br)
            return FirstHarmonic(A=a, bias=B, a0=2 * np.where(stuck, B + 0.5 * (bl - br), mean),
                                 a1=(N.imag * a), b1=(N.real * a))
        out = np.array([self._play_numeric(x, y) for x, y in zip(a.ravel(), B.ravel(),
                                                                 strict=True)])
        sh = a.shape
        return FirstHarmonic(A=a, bias=B, a0=out[:, 0].reshape(sh), a1=out[:, 1].reshape(sh),
                             b1=out[:, 2].reshape(sh))

    def describing_function(self, A: Any, bias: Any = 0.0) -> np.ndarray:
        """``N(A) = (b1 + j a1)/A`` (complex; real without backlash)."""
        h = self.harmonics(A, bias)
        return h.N if self.backlash is not None else h.N.real

    def steady_output(self, theta: Any, A: float, bias: float = 0.0) -> np.ndarray:
        """The chain's periodic output for the input ``bias + A sin(theta)``.

        Static part: ``g(bias + A sin theta)``; with backlash the explicit play output of the
        module docstring (``theta`` in any range; periodic).

        Parameters
        ----------
        theta : array_like
            Angles [rad].
        A : float
            Amplitude, > 0.
        bias : float, optional

        Returns
        -------
        ndarray
        """
        th = np.asarray(theta, dtype=float)
        g = self.static(bias + A * np.sin(th))
        if self.backlash is None:
            return g
        br, bl = self.backlash
        gmax, gmin = float(self.static(bias + A)), float(self.static(bias - A))
        if gmax - gmin <= br + bl:
            return np.full_like(g, 0.5 * (gmax - br + gmin + bl))
        ph = np.mod(th + np.pi / 2, 2 * np.pi)  # 0 .. pi: rising
        return np.where(ph <= np.pi, np.maximum(g - br, gmin + bl), np.minimum(g + bl, gmax - br))

    def harmonic(self, A: float, k: int, bias: float = 0.0, samples: int = 4096) -> complex:
        """The ``k``-th harmonic ``(b_k + j a_k)`` of the steady output (FFT of ``samples``).

        Parameters
        ----------
        A : float
            Amplitude, > 0.
        k : int
            Harmonic number, >= 1.
        bias : float, optional
        samples : int, optional
            Points per period (the rule is exact to rounding for ``k`` well below it, up to
            the kinks' error ``O(1/samples^2)``).

        Returns
        -------
        complex
            ``b_k + j a_k``: the phasor of ``a_k cos(k theta) + b_k sin(k theta)``.
        """
        th = 2 * np.pi * (np.arange(int(samples)) + 0.5) / int(samples)
        y = self.steady_output(th, float(A), float(bias))
        return complex(2 * np.mean(y * np.sin(k * th)) + 2j * np.mean(y * np.cos(k * th)))

    def _static_closed(self, a: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and b1 of the static part as sums of clips."""
        ident_mean, ident_b1 = B, a
        if self.dead_zone is None and self.saturation is None:
            return ident_mean, ident_b1
        if self.dead_zone is None:
            up, lo = self.saturation  # type: ignore[misc]
            return _clip_harmonics(a, B, up, lo)
        r, l_ = self.dead_zone
        m1, b1 = _clip_harmonics(a, B, r, -l_)
        if self.saturation is None:
            return ident_mean - m1, ident_b1 - b1
        up, lo = self.saturation
        m2, b2 = _clip_harmonics(a, B, r + up, -l_ + lo)
        return m2 - m1, b2 - b1

    def _play_numeric(self, a: float, B: float) -> tuple[float, float, float]:
        """``(a0, a1, b1)`` of the steady play output driven by the static part."""
        br, bl = self.backlash  # type: ignore[misc]
        gmax, gmin = float(self.static(B + a)), float(self.static(B - a))
        if gmax - gmin <= br + bl:
            y = 0.5 * (gmax - br + gmin + bl)
            return 2 * y, 0.0, 0.0
        lo_flat, hi_flat = gmin + bl, gmax - br

        def inverse(level: float) -> float:
            """An input ``u`` where the static output reaches ``level`` (rising side)."""
            r, l_ = self.dead_zone or (0.0, 0.0)
            return level + r if level >= 0 else level - l_

        edges = [-np.pi / 2, np.pi / 2, 3 * np.pi / 2]
        for k in self._kinks:
            s = (k - B) / a
            if abs(s) < 1:
                edges += [np.arcsin(s), np.pi - np.arcsin(s)]
        s_up = (inverse(lo_flat + br) - B) / a  # rising: y leaves the flat g_min + b_l
        s_dn = (inverse(hi_flat - bl) - B) / a  # falling: y leaves the flat g_max - b_r
        if abs(s_up) < 1:
            edges.append(np.arcsin(s_up))
        if abs(s_dn) < 1:
            edges.append(np.pi - np.arcsin(s_dn))
        e = np.unique(np.clip(edges, -np.pi / 2, 3 * np.pi / 2))
        x, w = _GL
        half = 0.5 * np.diff(e)
        th = (0.5 * (e[1:] + e[:-1]))[:, None] + half[:, None] * x
        wt = (half[:, None] * w).ravel()
        th = th.ravel()
        g = self.static(B + a * np.sin(th))
        rising = th <= np.pi / 2
        y = np.where(rising, np.maximum(g - br, lo_flat), np.minimum(g + bl, hi_flat))
        return (float(wt @ y) / np.pi, float(wt @ (y * np.cos(th))) / np.pi,
                float(wt @ (y * np.sin(th))) / np.pi)


# ---------------------------------------------------------------- harmonic balance
@dataclass(frozen=True)
class ChainLimitCycle:
    """One solution of ``N(A) L(j omega) = -1`` for an actuator chain.

    Attributes
    ----------
    omega : float
        Frequency [rad/s].
    amplitude : float
        Amplitude of the first harmonic of ``v`` (the chain's input).
    bias : float
        Mean of ``v`` (0 for a symmetric chain).
    describing_function : complex
        ``N`` at the solution.
    stable : bool
        No unstable pole of ``1 + N(A') L = 0`` for ``A'`` just above ``A`` (Nyquist count with
        the complex gain ``N``, ``stability_method = "nyquist"``), or Loeb's criterion where
        the open-loop unstable poles are unknown (``"loeb"``).
    residual : float
        ``|N L + 1|`` at the solution.
    locally_stable : bool
        Loeb's criterion (complex form).
    stability_method : {"nyquist", "loeb"}
    harmonic_ratio : float
        The filter hypothesis measured: ``max_k |L(j k omega) c_k| / |L(j omega) c_1|`` over
        the harmonics ``k = 2..5`` of the chain's output (those below the Nyquist frequency
        of a sampled loop); the first-harmonic amplitude error is of this order.
    """

    omega: float
    amplitude: float
    bias: float
    describing_function: complex
    stable: bool
    residual: float
    locally_stable: bool = True
    stability_method: str = "loeb"
    harmonic_ratio: float = float("nan")

    @property
    def period(self) -> float:
        """``2 pi / omega`` [s]."""
        return 2 * np.pi / self.omega

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        N = complex(self.describing_function)
        return {"omega": self.omega, "amplitude": self.amplitude, "bias": self.bias,
                "N": [N.real, N.imag], "stable": self.stable, "residual": self.residual,
                "stability_method": self.stability_method,
                "harmonic_ratio": self.harmonic_ratio}


@dataclass(frozen=True)
class ChainLimitCycles:
    """The limit cycles of a loop with an actuator chain.

    Attributes
    ----------
    chain : ActuatorChain
    loop : Loop
    limit_cycles : list of ChainLimitCycle
        Sorted by frequency.
    """

    chain: ActuatorChain
    loop: Loop
    limit_cycles: list[ChainLimitCycle]

    @property
    def stable(self) -> list[ChainLimitCycle]:
        """The stable ones."""
        return [c for c in self.limit_cycles if c.stable]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"loop": self.loop.name, "limit_cycles": [c.to_dict() for c in self.limit_cycles]}


def _segment_intersections(P: np.ndarray, Q: np.ndarray, rows: int = 1024
                           ) -> list[tuple[int, int, float, float]]:
    """Crossings of polylines ``P`` and ``Q`` (complex): (i, j, s, t) on segments i, j.

    ``P`` is taken ``rows`` segments at a time (memory ``O(rows len(Q))``).
    """
    out: list[tuple[int, int, float, float]] = []
    for k in range(0, max(len(P) - 1, 0), rows):
        out += [(i + k, j, s, t) for i, j, s, t in _crossings(P[k:k + rows + 1], Q)]
    return out


def _crossings(P: np.ndarray, Q: np.ndarray) -> list[tuple[int, int, float, float]]:
    """:func:`_segment_intersections` of one block."""
    p0, p1 = P[:-1], P[1:]
    q0, q1 = Q[:-1], Q[1:]
    okp = np.isfinite(p0) & np.isfinite(p1)
    okq = np.isfinite(q0) & np.isfinite(q1)
    dp = (p1 - p0)[:, None]
    dq = (q1 - q0)[None, :]
    r = q0[None, :] - p0[:, None]

    def cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return x.real * y.imag - x.imag * y.real

    den = cross(dp, dq)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = cross(r, dq) / den
        t = cross(r, dp) / den
    hit = (den != 0) & (s >= 0) & (s < 1) & (t >= 0) & (t < 1) & okp[:, None] & okq[None, :]
    i, j = np.nonzero(hit)
    return [(int(a), int(b), float(s[a, b]), float(t[a, b])) for a, b in zip(i, j, strict=True)]


def _complex_gain_unstable(loop: Loop, k: complex, P: int) -> int:
    """Unstable roots of ``1 + k L = 0`` for a complex gain ``k`` (whole Nyquist contour).

    ``L(-j w) = conj(L(j w))`` for a real loop, but ``k L`` has no such symmetry, so both
    halves are traversed; ``Z = P - (winding of 1 + k L, counter-clockwise)``.
    """
    if loop.is_discrete:
        w = np.linspace(0.0, np.pi / loop.Ts, 4001)
    else:
        w = np.unique(np.concatenate([[0.0], loop.grid()]))
        w = w[w >= 0]

    def f(x: np.ndarray) -> np.ndarray:
        pos = loop(np.abs(x))
        return 1.0 + k * np.where(x < 0, np.conj(pos), pos)

    x = np.concatenate([-w[::-1], w[1:]])
    vals = f(x)
    for _ in range(40):
        if not np.all(np.isfinite(vals)):
            raise DesignError("L is not finite on the contour (a pole on it); no Nyquist count")
        bad = np.flatnonzero(np.abs(np.angle(vals[1:] / vals[:-1])) > 0.3)
        if bad.size == 0:
            break
        mids = 0.5 * (x[bad] + x[bad + 1])
        x = np.insert(x, bad + 1, mids)
        vals = np.insert(vals, bad + 1, f(mids))
    else:
        raise DesignError("Nyquist count did not converge")
    if np.min(np.abs(vals)) < 1e-12:
        raise DesignError("1 + k L passes through 0 on the contour")
    total = float(np.sum(np.angle(vals[1:] / vals[:-1])))
    if loop.is_discrete:
        total += float(np.angle(vals[0] / vals[-1]))  # -pi/Ts and pi/Ts are one point
    elif abs(vals[-1] - 1.0) > 0.5 or abs(vals[0] - 1.0) > 0.5:
        raise DesignError("the frequency grid ends before |k L| has decayed")
    else:
        total += float(np.angle(vals[0] / vals[-1]))
    n = total / (2 * np.pi)
    if abs(n - round(n)) > 0.05:
        raise DesignError(f"Nyquist winding {n:.3f} is not an integer")
    Z = int(P - round(n))
    if Z < 0:
        raise DesignError(f"Nyquist count gave {Z} unstable roots")
    return Z


def predict_chain_limit_cycles(
    loop: Loop,
    chain: ActuatorChain,
    *,
    omega: Any = None,
    amplitude_range: tuple[float, float] | None = None,
    amplitudes: int = 400,
) -> ChainLimitCycles:
    """Limit cycles of ``loop`` closed through ``chain``: ``N(A) L(j omega) = -1``.

    Parameters
    ----------
    loop : Loop
        Any loop of :mod:`~.loops` (delay-free, delayed, sampled, predictor, callable).
    chain : ActuatorChain
        The actuator of input ``loop.input_index``.
    omega : array_like, optional
        Frequency grid [rad/s]; default ``loop.grid()``.
    amplitude_range : (A_min, A_max), optional
        Amplitudes searched; default from the chain's threshold to 1e4 times its scale.
    amplitudes : int, optional
        Points of the locus ``-1/N`` before refinement.

    Returns
    -------
    ChainLimitCycles
    """
    if not isinstance(chain, ActuatorChain):
        raise DesignError("chain must be an ActuatorChain")
    grid = loop.grid() if omega is None else np.sort(np.asarray(omega, dtype=float))
    grid = grid[(grid > 0) & (grid < np.pi / loop.Ts)] if loop.is_discrete else grid[grid > 0]
    if grid.size < 3:
        raise DesignError("the frequency grid needs at least 3 positive frequencies")
    if not np.isfinite(chain.threshold()):  # the gear never leaves its gap
        return ChainLimitCycles(chain=chain, loop=loop, limit_cycles=[])
    scale = max([chain.threshold(), *(abs(k) for k in chain._kinks),
                 *(chain.backlash or ()), 1e-3])
    lo, hi = amplitude_range or (max(chain.threshold(), 1e-9 * scale) * (1 + 1e-9), 1e4 * scale)
    if not (0 < lo < hi and np.isfinite(hi)):
        raise DesignError(f"amplitude range must satisfy 0 < A_min < A_max, got {(lo, hi)}")
    L0 = complex(loop(np.array([0.0]))[0]) if not chain.symmetric else 0j
    gain0 = L0.real if np.isfinite(L0) else np.inf

    def balanced(A: float) -> float:
        """The mean of v: ``B + L(0) mean(f(B + A sin)) = 0`` (nearest zero; 0 if symmetric)."""
        if chain.symmetric or gain0 == 0:
            return 0.0

        def g(B: float) -> float:
            mean = float(chain.harmonics(A, B).mean)
            return mean if not np.isfinite(gain0) else B + gain0 * mean

        span = 10.0 * (A + scale) * (max(1.0, abs(gain0)) if np.isfinite(gain0) else 1.0)
        g0 = g(0.0)
        if g0 == 0:
            return 0.0
        for step in span * 2.0 ** -np.arange(12, -1, -1):  # outward from 0: the nearest root
            for side in (step, -step):
                if np.sign(g(side)) != np.sign(g0):
                    a, b = sorted((0.0, float(side)))
                    return float(brentq(g, a, b, xtol=1e-15 * (1 + span)))
        return float("nan")

    memo: dict[float, complex] = {}

    def N(A: float) -> complex:
        A = float(A)
        if A not in memo:
            B = balanced(A)
            memo[A] = (complex("nan") if not np.isfinite(B)
                       else complex(np.squeeze(chain.harmonics(A, B).N)))
        return memo[A]

    # dense near the threshold, where -1/N runs off to infinity
    thr = min(max(chain.threshold(), 0.0), lo)
    As = thr + np.geomspace(max(lo - thr, 1e-9 * scale), hi - thr, int(amplitudes))
    Ns = np.array([N(a) for a in As])
    with np.errstate(divide="ignore", invalid="ignore"):
        C = np.where(np.abs(Ns) > 1e-12, -1.0 / Ns, np.nan)
    Lw = loop(grid)
    P = loop.open_loop_unstable
    if P is None and loop.unstable_count is not None:
        P = int(loop.unstable_count(0.0))  # the loop opened: the poles of L
    found: list[ChainLimitCycle] = []
    for i, j, s, t in _segment_intersections(Lw, C):
        w0 = grid[i] + s * (grid[i + 1] - grid[i])
        a0 = np.exp(np.log(As[j]) + t * (np.log(As[j + 1]) - np.log(As[j])))

        def residual(p: np.ndarray) -> np.ndarray:
            val = N(float(np.exp(p[0]))) * complex(loop(np.array([p[1]]))[0]) + 1.0
            return np.array([val.real, val.imag])

        sol = root(residual, np.array([np.log(a0), w0]), method="hybr", tol=1e-13)
        la, w = sol.x
        A = float(np.exp(la))
        res = float(np.hypot(*residual(sol.x)))
        if not (sol.success or res < 1e-9) or not (lo <= A <= hi) or w <= 0:
            continue
        if loop.is_discrete and w >= np.pi / loop.Ts:
            continue
        if any(abs(c.omega - w) <= 1e-7 * w and abs(c.amplitude - A) <= 1e-7 * A
               for c in found):
            continue
        hw, hA = 1e-6 * max(w, 1e-3), 1e-6 * A
        Lp, Lm = loop(np.array([w + hw, w - hw]))
        dL = (Lp - Lm) / (2 * hw)
        Cp, Cm = -1.0 / N(A + hA), -1.0 / N(A - hA)
        dC = (Cp - Cm) / (2 * hA)
        locally = bool((np.conj(dL) * dC).imag > 0)
        method, stable = "loeb", locally
        if P is not None:
            try:
                stable = _complex_gain_unstable(loop, N(A * (1 + 1e-4)), P) == 0
                method = "nyquist"
            except (DesignError, ModelError):  # a pole on the contour: Loeb only
                pass
        B0 = balanced(A)
        c1 = abs(chain.harmonic(A, 1, B0)) * abs(complex(loop(np.array([w]))[0]))
        ratios = [abs(chain.harmonic(A, k, B0)) * abs(complex(loop(np.array([k * w]))[0])) / c1
                  for k in range(2, 6) if not loop.is_discrete or k * w < np.pi / loop.Ts]
        found.append(ChainLimitCycle(omega=float(w), amplitude=A, bias=B0,
                                     describing_function=N(A), stable=stable, residual=res,
                                     locally_stable=locally, stability_method=method,
                                     harmonic_ratio=float(max(ratios, default=float("nan")))))
    found.sort(key=lambda c: c.omega)
    return ChainLimitCycles(chain=chain, loop=loop, limit_cycles=found)
