"""Closed-loop spectra of a design: delay-free, sampled, and with input delay.

The delayed loop ``M s^2 + (C - B F e^{-s tau}) s + (K - B G e^{-s tau})`` has infinitely
many roots; :func:`delayed_loop_roots` finds the rightmost ones by Chebyshev collocation of
the DDE's infinitesimal generator, refined by Newton's method on ``det T(s)`` (residuals
reported).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.errors import DesignError
from receptance.models.system import SecondOrderSystem, as_matrix, sort_eigenvalues

__all__ = ["DelayedRoot", "closed_loop_poles", "delayed_loop_roots", "sampled_closed_loop_poles"]


def closed_loop_poles(system: SecondOrderSystem, F: Any, G: Any) -> np.ndarray:
    """Eigenvalues of the delay-free closed loop ``M s^2 + (C - BF) s + (K - BG)`` (eq. 2.28)."""
    return system.closed_loop(F, G).poles


def sampled_closed_loop_poles(
    system: SecondOrderSystem, F: Any, G: Any, Ts: float
) -> np.ndarray:
    """Discrete poles of ``xi[k+1] = (Ad + Bd [G F]) xi[k]`` (held ``u = F x' + G x``).

    Returns the z-plane eigenvalues sorted like continuous ones (by ``log(z)/Ts``).
    """
    F = as_matrix(F, "F", (system.m, system.n))
    G = as_matrix(G, "G", (system.m, system.n))
    zoh = system.zoh(Ts)
    z = np.linalg.eigvals(zoh.Ad + zoh.Bd @ np.hstack([G, F]))
    order = sort_eigenvalues(np.log(z.astype(complex)) / Ts)
    return z[order]


@dataclass(frozen=True)
class DelayedRoot:
    """A characteristic root of the delayed loop and its relative residual.

    ``residual`` is ``sigma_min(T(s))`` relative to the size of the terms of
    ``T(s) = M s^2 + (C - B F e^{-s tau}) s + K - B G e^{-s tau}``: over
    ``||M|| |s|^2 + ||C|| |s| + ||K|| + |e^{-s tau}| (||BF|| |s| + ||BG||)`` (2-norms), a
    backward error that means the same for one DOF (``|det T|`` over its terms) as for many.
    """

    s: complex
    residual: float


def _char_matrix(system: SecondOrderSystem, F: np.ndarray, G: np.ndarray, tau: float, s: complex):
    e = np.exp(-s * tau)
    BF = system.B @ F
    BG = system.B @ G
    T = system.M * s**2 + (system.C - BF * e) * s + system.K - BG * e
    dT = 2 * system.M * s + system.C - BF * e + tau * e * BF * s + tau * e * BG
    return T, dT


def _residual(system: SecondOrderSystem, F: np.ndarray, G: np.ndarray, tau: float,
              s: complex, T: np.ndarray) -> float:
    """``sigma_min(T(s))`` over the sizes of ``T``'s terms (see :class:`DelayedRoot`).

    Relative to ``||T||`` alone it would be 1 for every 1 x 1 ``T``: the terms' sizes
    make it scale-aware for a single DOF too.
    """
    a, e = abs(s), abs(np.exp(-s * tau))
    scale = (np.linalg.norm(system.M, 2) * a * a + np.linalg.norm(system.C, 2) * a
             + np.linalg.norm(system.K, 2)
             + e * (np.linalg.norm(system.B @ F, 2) * a + np.linalg.norm(system.B @ G, 2)))
    sigma = np.linalg.svd(T, compute_uv=False)[-1]
    return float(sigma / max(scale, np.finfo(float).tiny))


def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points on [-1, 1] (descending from 1) and the differentiation matrix."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c = c * (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D = D - np.diag(D.sum(axis=1))
    return x, D


def delayed_loop_roots(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    delay: float,
    *,
    count: int = 6,
    nodes: int | None = None,
    tol: float = 1e-8,
) -> list[DelayedRoot]:
    """Rightmost roots of ``det(M s^2 + (C - B F e^{-s tau}) s + K - B G e^{-s tau}) = 0``.

    The delay equation ``xi' = A0 xi(t) + A1 xi(t - tau)`` is discretised
    spectrally (Chebyshev collocation of its infinitesimal generator on
    ``[-tau, 0]``); each eigenvalue of the discretisation is refined by Newton's
    method on ``det T(s)`` (step ``1 / tr(T^-1 T')``) and kept when its relative
    residual is below ``tol``.

    Parameters
    ----------
    system : SecondOrderSystem
    F, G : array_like, shape (m, n)
    delay : float
        Input delay ``tau >= 0`` [s]; 0 gives the delay-free poles.
    count : int
        How many roots (rightmost first, conjugates both listed) to return.
    nodes : int, optional
        Collocation nodes; default grows with the delay.
    tol : float
        Residual a refined root must reach.

    Returns
    -------
    list of DelayedRoot
        Sorted by decreasing real part.
    """
    F = as_matrix(F, "F", (system.m, system.n))
    G = as_matrix(G, "G", (system.m, system.n))
    if not np.isfinite(delay) or delay < 0:
        raise DesignError(f"delay must be finite and >= 0, got {delay}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise DesignError(f"count must be a whole number >= 1 (how many roots), got {count!r}")
    if delay == 0:
        poles = closed_loop_poles(system, F, G)
        roots = []
        for s in poles:
            T, _ = _char_matrix(system, F, G, 0.0, s)
            res = _residual(system, F, G, 0.0, s, T)
            roots.append(DelayedRoot(complex(s), res))
        roots.sort(key=lambda r: (-r.s.real, -r.s.imag))
        return roots[:count]
    n = system.n
    A0, _ = system.first_order()
    Minv = np.linalg.inv(system.M)
    A1 = np.zeros((2 * n, 2 * n))
    A1[n:, :n] = Minv @ system.B @ G
    A1[n:, n:] = Minv @ system.B @ F
    if nodes is not None:
        return _refined(system, F, G, delay, A0, A1, nodes, count, tol)
    # the collocation only supplies starting points for Newton: start small and double the
    # nodes until two levels refine to the same ``count`` rightmost roots (the largest level,
    # the node count used alone before, bounds the work)
    top = int(min(120, max(30, 12 * delay * _freq_scale(system))))
    N = min(top, _FIRST_NODES)
    found = _refined(system, F, G, delay, A0, A1, N, count, tol)
    while N < top:
        N = min(top, 2 * N)
        more = _refined(system, F, G, delay, A0, A1, N, count, tol)
        if len(more) == count and _same(found, more):
            return more
        found = more
    return found


#: collocation nodes of the first level of :func:`delayed_loop_roots`
_FIRST_NODES = 16


def _same(a: list[DelayedRoot], b: list[DelayedRoot]) -> bool:
    """Whether two lists of refined roots hold the same roots (order included)."""
    return len(a) == len(b) and all(
        abs(x.s - y.s) <= 1e-7 * max(1.0, abs(x.s)) for x, y in zip(a, b, strict=True))


def _refined(system: SecondOrderSystem, F: np.ndarray, G: np.ndarray, delay: float,
             A0: np.ndarray, A1: np.ndarray, N: int, count: int,
             tol: float) -> list[DelayedRoot]:
    """The rightmost ``count`` roots from ``N``-node collocation, refined by Newton."""
    _, D = _cheb(N)
    D = D * (2.0 / delay)
    d = A0.shape[0]
    A = np.kron(D, np.eye(d))
    A[:d, :] = 0.0
    A[:d, :d] = A0
    A[:d, N * d :] = A1
    guesses = np.linalg.eigvals(A)
    guesses = guesses[np.argsort(-guesses.real)]
    found: list[DelayedRoot] = []
    for g in guesses[: max(4 * count, 20)]:
        s = complex(g)
        ok = False
        for _ in range(50):
            T, dT = _char_matrix(system, F, G, delay, s)
            try:
                step = 1.0 / np.trace(np.linalg.solve(T, dT))
            except np.linalg.LinAlgError:
                ok = True
                break
            s = s - step
            if abs(step) <= 1e-14 * max(1.0, abs(s)):
                ok = True
                break
        if not np.isfinite(s):  # Newton ran off (e^{-s tau} overflows at a huge delay)
            continue
        T, _ = _char_matrix(system, F, G, delay, s)
        if not np.all(np.isfinite(T)):
            continue
        res = _residual(system, F, G, delay, s, T)
        if not (ok or res < tol) or res >= tol or not np.isfinite(s):
            continue
        if any(abs(s - r.s) <= 1e-7 * max(1.0, abs(s)) for r in found):
            continue
        found.append(DelayedRoot(s, res))
    found.sort(key=lambda r: (-round(r.s.real, 10), -r.s.imag))
    return found[:count]


def _freq_scale(system: SecondOrderSystem) -> float:
    """A frequency scale [rad/s] of the plant, for choosing collocation nodes."""
    return float(max(1.0, np.max(np.abs(system.poles))))
