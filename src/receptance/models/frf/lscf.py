"""Poles from FRFs: the polyreference least-squares complex-frequency method (pLSCF).

Part of :mod:`receptance.models.frf.identify` (import from there).

Method
------
For each response DoF ``o`` the row ``H_o(w)`` (``1 x m``) is modelled as a right
matrix-fraction ``N_o(w) D(w)^-1`` with a common denominator
``D(w) = sum_r Omega_r(w) alpha_r`` (``m x m`` real coefficients) and
``N_o(w) = sum_r Omega_r(w) beta_{o,r}``, on the z-domain basis
``Omega_r(w) = exp(j w dt r)``, ``dt = pi / w_max``. The linearised equation error
``W_o(w) [N_o(w) - H_o(w) D(w)]`` is minimised in least squares with real
coefficients; ``beta_o`` is eliminated through the reduced normal equations, and
``alpha_p = I`` fixes the scale. The poles are ``lambda = ln(z) / dt`` for the
eigenvalues ``z`` of the block companion matrix of ``D``. The weight ``W_o`` is
``1 / rms_w ||H_o(w)||`` per response row (``"channel"``: every response counts the
same, whatever its units or level), 1 (``"none"``), or ``1 / ||H_o(w)||`` per line
(``"relative"``: good with well-resolved peaks, but on lightly damped data at a coarse
resolution it lets the lines between the peaks dominate and the modes do not
stabilise). The normal matrices of every order ``p <= p_max`` are leading blocks of
those of ``p_max``, so a stabilisation diagram costs one assembly.

Stabilisation and the candidate modes
-------------------------------------
A pole is *physical* when it is stable (``Re lambda < 0``), has ``Im lambda > 0``,
a damping ratio below ``max_damping`` and a natural frequency inside the band. At
order ``p`` it is *stable in frequency* when a physical pole of order ``p - 1`` lies
within ``freq_tol`` in natural frequency, and *stable* when also within
``damping_tol`` in damping ratio (relative; the diagram marks these). The poles
stable in frequency are followed from order to order along *tracks*: each order's
poles are matched one-to-one to the tracks by increasing distance
``|lambda - c| / |c|`` to the track's median ``c``, within ``max(cluster_tol,
zeta_c / 2)``, so two modes closer than ``cluster_tol`` merge but two close modes
that both appear at one order stay apart; poles left over start tracks, and tracks
whose medians agree are merged at the end. A track is a **candidate mode** when its
poles come from at least ``min_orders`` orders and from at least ``persistence``
(fraction) of the orders from its first appearance to ``p_max``: a physical mode,
once it appears, stays. Its pole is the median (real and imaginary parts apart) of
the track's poles from the upper half of its orders. Which candidates are modes is
decided by :func:`~receptance.models.frf.modal.identify` from their share of the
data (:func:`~receptance.models.frf.selection.mode_significance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import DataError

__all__ = ["StabilisationDiagram", "lscf_poles", "stabilisation_diagram"]


def _normal_matrices(
    omega: np.ndarray, H: np.ndarray, p_max: int, weighting: str
) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], float]:
    N, n_out, m = H.shape
    dt = math.pi / float(omega.max())
    P = p_max + 1
    Om = np.exp(1j * np.outer(omega * dt, np.arange(P)))
    blocks = []
    for o in range(n_out):
        Ho = H[:, o, :]
        if weighting == "relative":
            norm = np.linalg.norm(Ho, axis=1)
            w = 1.0 / np.where(norm > 0, norm, 1.0)
        elif weighting == "none":
            w = np.ones(N)
        elif weighting == "channel":
            w = np.full(N, 1.0 / max(float(np.sqrt(np.mean(np.abs(Ho) ** 2))), 1e-300))
        else:
            raise DataError(
                f"weighting must be 'channel', 'none' or 'relative', got {weighting!r}"
            )
        X = w[:, None] * Om
        Y = -(X[:, :, None] * Ho[:, None, :]).reshape(N, P * m)
        Xh = X.conj().T
        blocks.append(((Xh @ X).real, (Xh @ Y).real, (Y.conj().T @ Y).real))
    return blocks, dt


def _poles_of_order(
    blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]], p: int, m: int, dt: float
) -> np.ndarray:
    q = (p + 1) * m
    Mp = np.zeros((q, q))
    for R, S, T in blocks:
        Sp = S[: p + 1, :q]
        Mp += T[:q, :q] - Sp.T @ np.linalg.solve(R[: p + 1, : p + 1], Sp)
    a = -np.linalg.lstsq(Mp[: p * m, : p * m], Mp[: p * m, p * m :], rcond=None)[0]
    # D(z) = sum_r z^r alpha_r, alpha_p = I; a stacks alpha_0 .. alpha_{p-1} vertically
    comp = np.zeros((p * m, p * m))
    if p > 1:
        comp[: (p - 1) * m, m:] = np.eye((p - 1) * m)
    comp[(p - 1) * m :, :] = -a.reshape(p, m, m).transpose(1, 0, 2).reshape(m, p * m)
    z = np.linalg.eigvals(comp).astype(complex)
    z = z[np.abs(z) > 0]
    return np.log(z) / dt


def lscf_poles(
    omega: np.ndarray, H: np.ndarray, order: int, *, weighting: str = "relative"
) -> np.ndarray:
    """All poles of the pLSCF model of one order.

    Parameters
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies [rad/s], increasing.
    H : ndarray, shape (N, n, m)
        Receptances.
    order : int
        Polynomial order ``p`` (``p m`` poles).
    weighting : {"relative", "none", "channel"}
        Equation-error weight per response: ``1/||H_o(w)||``, 1 or ``1/rms ||H_o||``.

    Returns
    -------
    ndarray
        The ``p m`` poles ``lambda = ln(z)/dt`` (physical and spurious), complex.
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    if order < 1:
        raise DataError(f"order must be >= 1, got {order}")
    blocks, dt = _normal_matrices(omega, H, order, weighting)
    return _poles_of_order(blocks, order, H.shape[2], dt)


@dataclass(frozen=True)
class StabilisationDiagram:
    """Poles of every order and the modes chosen from them.

    Attributes
    ----------
    orders : ndarray of int
        Model orders scanned.
    poles : list of ndarray
        Physical poles (``Im > 0``) of each order.
    stable : list of ndarray of bool
        For each order, which of its poles are stable (frequency and damping).
    modes : ndarray
        Chosen mode poles (``Im > 0``), sorted by natural frequency.
    mode_orders : list of ndarray of int
        Orders in which each chosen mode appears as a stable pole.
    omega_band : tuple of float
        Frequency band of the data [rad/s].
    settings : dict
        Tolerances used.
    real_poles : ndarray of float
        Real, stable poles ``-sigma`` (``sigma`` in the band [1/s]) that the upper half of
        the orders keep finding (within 5 %, in 60 % of those orders): an overdamped
        pair's poles, which the modal model does not hold (``identify`` reports them).
    """

    orders: np.ndarray
    poles: list[np.ndarray]
    stable: list[np.ndarray]
    modes: np.ndarray
    mode_orders: list[np.ndarray]
    omega_band: tuple[float, float]
    settings: dict[str, float] = field(default_factory=dict)
    real_poles: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def summary(self) -> str:
        """One line per mode: natural frequency [Hz], damping ratio, orders."""
        lines = []
        for lam, orders in zip(self.modes, self.mode_orders, strict=True):
            wn = abs(lam)
            lines.append(
                f"{wn / (2 * math.pi):10.5f} Hz  zeta = {-lam.real / wn:.5f}  "
                f"lambda = {lam.real:.6g}{lam.imag:+.6g}j  stable in {orders.size} orders"
            )
        return "\n".join(lines)

    def plot(self, data: Any = None, *, freq_unit: str = "Hz") -> Any:
        """Draw the diagram: poles of every order, the stable ones, the chosen modes.

        The drawing code is :func:`receptance.plots.frf.plot_stabilisation`, imported here
        so that importing this module does not import matplotlib.

        Parameters
        ----------
        data : FRFData, optional
            Draws ``sum |H_ij|`` behind the poles.
        freq_unit : {"Hz", "rad/s"}

        Returns
        -------
        matplotlib.figure.Figure
        """
        from receptance.plots.frf import plot_stabilisation

        return plot_stabilisation(self, data, freq_unit=freq_unit)

    def to_pandas(self) -> Any:
        """Every physical pole of every order, one row each (order by order).

        Columns: ``order``, ``pole`` (complex, ``Im > 0``), ``omega_n`` [rad/s],
        ``freq_hz``, ``zeta`` (damping ratio), ``stable`` (in frequency and damping); the
        chosen modes are :attr:`modes`. Needs pandas (the ``data`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        orders = [np.full(lam.size, p, dtype=int) for p, lam in zip(self.orders, self.poles,
                                                                   strict=True)]
        lam = np.concatenate([np.asarray(x, dtype=complex) for x in self.poles]) if self.poles \
            else np.zeros(0, dtype=complex)
        wn = np.abs(lam)
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = -lam.real / wn
        return pd.DataFrame({
            "order": np.concatenate(orders) if orders else np.zeros(0, dtype=int),
            "pole": lam,
            "omega_n": wn,
            "freq_hz": wn / (2.0 * math.pi),
            "zeta": zeta,
            "stable": np.concatenate([np.asarray(s, dtype=bool) for s in self.stable])
            if self.stable else np.zeros(0, dtype=bool),
        })


def _physical(lam: np.ndarray, band: tuple[float, float], max_damping: float) -> np.ndarray:
    wn = np.abs(lam)
    zeta = -lam.real / np.where(wn > 0, wn, 1.0)
    keep = (lam.imag > 0) & (lam.real < 0) & (zeta < max_damping)
    keep &= (wn >= band[0]) & (wn <= band[1])
    out = lam[keep]
    return out[np.argsort(np.abs(out))]


def _tol(c: complex, cluster_tol: float) -> float:
    """Relative distance within which a pole belongs to the track of ``c``.

    ``cluster_tol``, widened to half the damping ratio for well damped poles, whose
    estimates scatter more (two modes closer than their half-power bandwidth ``2 zeta``
    cannot be told apart from one FRF anyway).
    """
    return max(cluster_tol, 0.5 * (-c.real / abs(c)))


def _track(
    orders: np.ndarray,
    poles: list[np.ndarray],
    stable: list[np.ndarray],
    cluster_tol: float,
) -> list[dict[int, complex]]:
    """Follow stable poles from order to order: at most one pole of each order per track.

    Each order's stable poles are matched to the existing tracks by increasing distance
    ``|lambda - c| / |c|`` to the track's median ``c`` (within :func:`_tol`); poles left
    over start new tracks. Modes closer than ``cluster_tol`` merge.
    """
    tracks: list[dict[int, complex]] = []
    centres: list[complex] = []
    for p, lam, st in zip(orders, poles, stable, strict=True):
        cand = lam[st]
        pairs = []
        for a, x in enumerate(cand):
            for t, c in enumerate(centres):
                d = abs(x - c) / abs(c)
                if d <= _tol(c, cluster_tol):
                    pairs.append((d, a, t))
        pairs.sort()
        used_a: set[int] = set()
        used_t: set[int] = set()
        for _, a, t in pairs:
            if a in used_a or t in used_t:
                continue
            used_a.add(a)
            used_t.add(t)
            tracks[t][int(p)] = complex(cand[a])
            v = np.array(list(tracks[t].values()))
            centres[t] = complex(np.median(v.real), np.median(v.imag))
        for a, x in enumerate(cand):
            if a not in used_a:
                tracks.append({int(p): complex(x)})
                centres.append(complex(x))
    # a pole whose estimate converged late may have started a second track: merge tracks
    # whose centres agree, the longer one keeping its poles where both have one
    order = sorted(range(len(tracks)), key=lambda t: -len(tracks[t]))
    merged: list[dict[int, complex]] = []
    merged_c: list[complex] = []
    for t in order:
        c = centres[t]
        for k, mc in enumerate(merged_c):
            if abs(c - mc) / abs(mc) <= _tol(mc, cluster_tol):
                for p, x in tracks[t].items():
                    merged[k].setdefault(p, x)
                break
        else:
            merged.append(dict(tracks[t]))
            merged_c.append(c)
    return merged


def stabilisation_diagram(
    omega: np.ndarray,
    H: np.ndarray,
    *,
    max_order: int | None = None,
    weighting: str = "relative",
    max_damping: float = 0.5,
    freq_tol: float = 0.01,
    damping_tol: float = 0.05,
    cluster_tol: float = 0.002,
    min_orders: int = 3,
    persistence: float = 0.6,
) -> StabilisationDiagram:
    """Scan pLSCF orders ``1..max_order`` and propose candidate modes.

    The rule is in the module docstring: poles stable in frequency (``freq_tol``
    against the previous order) are tracked across orders within ``cluster_tol``;
    a track is a candidate when it holds at least ``min_orders`` orders and a
    fraction ``persistence`` of the orders from its first appearance on.

    Parameters
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies [rad/s].
    H : ndarray, shape (N, n, m)
        Receptances.
    max_order : int, optional
        Highest order; default ``max(10, ceil(32 / m))`` (``16 m`` poles, room for
        about 10 modes plus noise poles). Raise it for more modes.
    weighting : {"relative", "none", "channel"}
        Equation-error weight (module docstring).
    max_damping : float
        Largest damping ratio accepted for a physical pole.
    freq_tol, damping_tol, cluster_tol : float
        Relative tolerances.
    min_orders : int
    persistence : float
        In (0, 1].

    Returns
    -------
    StabilisationDiagram

    Raises
    ------
    DataError
        Too few frequency lines for the orders asked, or no mode found.
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    N, n_out, m = H.shape
    if max_order is None:
        max_order = max(10, math.ceil(32 / m))
    if max_order < 2:
        raise DataError(f"max_order must be >= 2, got {max_order}")
    if N < 2 * (max_order + 1):
        raise DataError(
            f"{N} frequency lines are too few for order {max_order}; measure a finer "
            "resolution or lower the order (max_order; --max-order at the CLI, "
            "plant.frf_max_order in a case)"
        )
    if not 0 < persistence <= 1:
        raise DataError(f"persistence must be in (0, 1], got {persistence}")
    band = (float(omega[0]), float(omega[-1]))
    blocks, dt = _normal_matrices(omega, H, max_order, weighting)
    orders = np.arange(1, max_order + 1)
    poles: list[np.ndarray] = []
    stable: list[np.ndarray] = []
    freq_stable: list[np.ndarray] = []
    prev = np.empty(0, dtype=complex)
    reals: list[np.ndarray] = []
    for p in orders:
        roots = _poles_of_order(blocks, int(p), m, dt)
        reals.append(_real_stable(roots, band))
        lam = _physical(roots, band, max_damping)
        st = np.zeros(lam.size, dtype=bool)
        sf = np.zeros(lam.size, dtype=bool)
        if prev.size and lam.size:
            wn, zeta = np.abs(lam), -lam.real / np.abs(lam)
            wp = np.abs(prev)
            zp = -prev.real / wp
            df = np.abs(wp[None, :] - wn[:, None]) <= freq_tol * wn[:, None]
            dz = np.abs(zp[None, :] - zeta[:, None]) <= damping_tol * zeta[:, None]
            sf = df.any(axis=1)
            st = (df & dz).any(axis=1)
        poles.append(lam)
        stable.append(st)
        freq_stable.append(sf)
        prev = lam
    groups = _track(orders, poles, freq_stable, cluster_tol)
    modes: list[complex] = []
    mode_orders: list[np.ndarray] = []
    for g in groups:
        ords = np.array(sorted(g))
        span = max_order - int(ords.min()) + 1
        if ords.size < min_orders or ords.size < persistence * span:
            continue
        upper = ords[ords.size // 2 :]
        vals = np.array([g[int(p)] for p in upper])
        modes.append(complex(np.median(vals.real), np.median(vals.imag)))
        mode_orders.append(ords)
    if not modes:
        raise DataError(
            f"no mode is stable across pLSCF orders 1..{max_order} "
            f"(weighting {weighting!r}); check the data (band, resolution, noise), "
            "try --weighting none or a narrower --band, or raise --max-order"
        )
    idx = np.argsort(np.abs(modes))
    settings = {
        "max_damping": max_damping,
        "freq_tol": freq_tol,
        "damping_tol": damping_tol,
        "cluster_tol": cluster_tol,
        "min_orders": float(min_orders),
        "persistence": persistence,
    }
    return StabilisationDiagram(
        orders=orders,
        poles=poles,
        stable=stable,
        modes=np.asarray(modes)[idx],
        mode_orders=[mode_orders[i] for i in idx],
        omega_band=band,
        settings=settings,
        real_poles=_real_tracks(orders, reals, persistence),
    )


def _real_stable(roots: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """The real, stable roots of one order whose decay rate lies in the band."""
    r = np.asarray(roots, dtype=complex)
    real = (np.abs(r.imag) <= 1e-9 * np.abs(r)) & (r.real < 0)
    sigma = -r.real[real]
    return -sigma[(sigma >= band[0]) & (sigma <= band[1])]


def _real_tracks(orders: np.ndarray, reals: list[np.ndarray], persistence: float) -> np.ndarray:
    """Real poles found again and again (within 5 %) by the upper half of the orders."""
    upper = [k for k, p in enumerate(orders) if p > orders[-1] // 2]
    vals = np.concatenate([reals[k] for k in upper]) if upper else np.zeros(0)
    owner = np.concatenate([np.full(reals[k].size, k) for k in upper]) if upper else vals
    order = np.argsort(vals)
    vals, owner = vals[order], owner[order]
    out: list[float] = []
    start = 0
    for k in range(1, vals.size + 1):
        if k == vals.size or abs(vals[k] - vals[k - 1]) > 0.05 * abs(vals[k - 1]):
            if np.unique(owner[start:k]).size >= max(3, persistence * len(upper)):
                out.append(float(np.median(vals[start:k])))
            start = k
    return np.asarray(out)
