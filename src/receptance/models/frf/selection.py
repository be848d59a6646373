"""Automatic choices of the identification: model order, band, which candidate poles are modes.

Part of :mod:`receptance.models.frf.identify` (import from there).

* :func:`auto_max_order`: the highest pLSCF order from the number of resonance peaks
  seen in the data (``sum_ij |H_ij|^2``, peaks more prominent than a factor 2).
* :func:`auto_band`: the lines used: every line above 0 Hz, less a few lines at each
  edge where the z-domain basis of pLSCF is least accurate.
* :func:`mode_significance`: how much a fitted mode contributes to the data around its
  own resonance, relative to the measured FRF there; a pole that fits only noise
  contributes at the noise level.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import find_peaks

from receptance.errors import DataError

__all__ = ["auto_band", "auto_max_order", "count_peaks", "mode_significance"]

#: A peak of the mode indicator must stand this many decades above its surroundings.
PEAK_PROMINENCE = math.log10(2.0)


def count_peaks(H: np.ndarray) -> int:
    """Resonance peaks of ``sum_ij |H_ij(w)|^2`` (prominence a factor 2 in power).

    Parameters
    ----------
    H : ndarray, shape (N, n, m)

    Returns
    -------
    int
    """
    power = np.sum(np.abs(H) ** 2, axis=(1, 2))
    logp = np.log10(np.maximum(power, np.finfo(float).tiny))
    peaks, _ = find_peaks(logp, prominence=PEAK_PROMINENCE)
    return int(peaks.size)


def auto_max_order(H: np.ndarray) -> tuple[int, int]:
    """Highest pLSCF order for a stabilisation diagram of these data.

    ``p m`` poles must hold every mode (``2`` poles each, counted by :func:`count_peaks`
    and at least 5), the residual effects of modes outside the band and room for noise
    poles: ``p = max(ceil(32 / m), ceil((4 peaks + 16) / m))``, capped by the number of
    lines (``N >= 2 (p + 1)``).

    Returns
    -------
    max_order : int
    peaks : int
        The peak count it was based on.
    """
    N, _, m = H.shape
    peaks = count_peaks(H)
    p = max(math.ceil(32 / m), math.ceil((4 * max(peaks, 5) + 16) / m))
    cap = N // 2 - 1
    if cap < 2:
        raise DataError(f"{N} frequency lines are too few to identify modes")
    return int(min(p, cap)), peaks


def auto_band(omega: np.ndarray, edge: int = 2) -> tuple[float, float]:
    """The band used by default [rad/s]: all lines but ``edge`` at each end.

    The first and last lines of a measurement are its least reliable (window leakage,
    anti-aliasing filter) and the pLSCF basis bends there; modes are only accepted
    inside the band, so a mode within ``edge`` lines of the ends is not found.
    """
    w = np.asarray(omega, dtype=float)
    if w.size < 4 * edge + 8:
        return float(w[0]), float(w[-1])
    return float(w[edge]), float(w[-1 - edge])


def mode_significance(
    omega: np.ndarray, H: np.ndarray, poles: np.ndarray, residues: np.ndarray
) -> np.ndarray:
    """Each mode's share of the data around its own resonance.

    Over the lines within ``max(3 zeta_k w_k, 3 dw)`` of ``w_k = |lambda_k|`` (at least
    the two nearest lines), ``||c_k|| / ||H||`` with ``c_k = A_k / (jw - lambda_k) +
    conj(A_k) / (jw - conj lambda_k)``, Frobenius norms over those lines and every
    channel: about 1 for a mode that dominates the data at its resonance, about the
    relative noise level for a pole that fits noise. Norms over a band (not the largest
    ratio at one line) keep antiresonances, where ``|H|`` is near zero, from making a
    noise pole look significant.

    Parameters
    ----------
    omega : ndarray, shape (N,)
    H : ndarray, shape (N, n, m)
    poles : ndarray, shape (K,)
    residues : ndarray, shape (K, n, m)

    Returns
    -------
    ndarray, shape (K,)
    """
    w = np.asarray(omega, dtype=float)
    s = 1j * w
    dw = float(np.median(np.diff(w))) if w.size > 1 else 1.0
    out = np.empty(len(poles))
    for k, (lam, A) in enumerate(zip(poles, residues, strict=True)):
        wn = abs(lam)
        half = max(3.0 * (-lam.real), 3.0 * dw)
        idx = np.flatnonzero(np.abs(w - wn) <= half)
        if idx.size < 2:
            idx = np.sort(np.argsort(np.abs(w - wn))[:2])
        d1 = 1.0 / (s[idx] - lam)
        d2 = 1.0 / (s[idx] - np.conj(lam))
        c = d1[:, None, None] * A[None] + d2[:, None, None] * np.conj(A)[None]
        ref = float(np.linalg.norm(H[idx]))
        out[k] = float(np.linalg.norm(c)) / ref if ref > 0 else np.inf
    return out
