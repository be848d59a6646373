"""A true input delay that varies in time: profiles, packet arrivals, the per-step pieces.

Floor 3. The controller's command is sent as one *packet* per controller call (time
``t_k = k dt``); packet ``k`` reaches the plant after the delay ``tau_k = tau(t_k)`` of its
profile (:class:`DelayVariation`), at ``a_k = t_k + tau_k``. The actuator holds the last
value it applied. When delays vary faster than the sending, packets can arrive out of
order; the line handles them as a network does (``order``):

- ``"newest"`` (newest-wins, the default): a packet older than the one applied is
  discarded. The packet applied at ``t`` is ``max{k : a_k <= t}``; equivalently packet
  ``k`` (or a newer one) is applied from ``e_k = min_{i >= k} a_i`` (suffix minimum);
- ``"fifo"``: packets are applied in the order sent; a packet that arrives early waits
  for the older ones, so it is applied from ``e_k = max_{i <= k} a_i`` (prefix maximum).

Both give non-decreasing switch times ``e_k``; over a base step ``[j h, (j + 1) h)`` the
plant input is piecewise constant, ``P`` pieces at most, and the exact ZOH step is
``xi+ = Ad xi + sum_p G_p u[k_p]`` with ``G_p = Gamma(h - t_p) - Gamma(h - t_{p+1})``
(``t_p`` the start of piece ``p`` in the step, ``Gamma(s) = int_0^s e^(A r) dr Bu``), no
interpolation: :func:`schedule` computes the packets and switch times (:func:`plan`: chunk
by chunk), :func:`piece_matrices` the ``G_p``; the loop (:mod:`receptance.simulation.loop`)
reads both per step. Before the first packet arrives the plant input is 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import SimulationError

__all__ = ["KINDS", "ORDERS", "DelayVariation", "PacketPlan", "piece_matrices", "plan",
           "schedule"]

#: profile kinds
KINDS = ("constant", "step", "ramp", "sine", "jitter", "table")
#: how out-of-order packets are handled
ORDERS = ("newest", "fifo")
_SNAP = 1e-9


def _vec(value: Any, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise SimulationError(f"delay {name} must be a finite number or one per scenario, "
                              f"got {value!r}")
    return a


@dataclass(frozen=True)
class DelayVariation:
    """How the true delay moves around its mean ``tau (1 + alpha_tau)``.

    The delay of the command sent at ``t`` is ``tau (1 + alpha_tau) + offset(t)`` with

    ==========  ==============================================================
    constant    ``amplitude``
    step        ``amplitude`` from ``time`` on
    ramp        ``amplitude * clip((t - time) / duration, 0, 1)``
    sine        ``amplitude * sin(2 pi frequency t + phase)``
    jitter      uniform in ``[-amplitude, amplitude]``, one draw per packet (seeded)
    table       the delay itself: ``tau(t)`` interpolated linearly in ``table`` (times
                ``(1 + alpha_tau)``; held beyond its ends); ``plant.delay`` is unused
    ==========  ==============================================================

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    amplitude : float or array (batch,)
        [s]; per scenario for sweeps.
    time, duration : float
        [s]: the step's time, the ramp's start and length.
    frequency : float or array (batch,)
        [Hz], sine.
    phase : float
        [rad], sine.
    seed : int or array of int (batch,)
        Jitter draws: ``numpy.random.default_rng(SeedSequence(seed))``; one seed gives
        every scenario the same draws.
    table : (times, delays), optional
        Strictly increasing times [s] and delays >= 0 [s].
    order : {"newest", "fifo"}
        Out-of-order packets: newest-wins or first-in-first-out (module docstring).
    """

    kind: str = "constant"
    amplitude: Any = 0.0
    time: float = 0.0
    duration: float = 0.0
    frequency: Any = 0.0
    phase: float = 0.0
    seed: Any = 0
    table: Any = None
    order: str = "newest"
    _amp: np.ndarray = field(init=False, repr=False, compare=False)
    _freq: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SimulationError(f"delay variation kind must be one of {', '.join(KINDS)}, "
                                  f"got {self.kind!r}")
        if self.order not in ORDERS:
            raise SimulationError(f"delay order must be 'newest' or 'fifo', got {self.order!r}")
        amp, freq = _vec(self.amplitude, "amplitude"), _vec(self.frequency, "frequency")
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_freq", freq)
        for name, v in (("time", self.time), ("duration", self.duration),
                        ("phase", self.phase)):
            if not np.isfinite(v):
                raise SimulationError(f"delay {name} must be finite, got {v}")
        if self.kind == "ramp" and self.duration <= 0:
            raise SimulationError(f"a delay ramp needs duration > 0 s, got {self.duration}")
        if self.kind == "jitter" and np.any(amp < 0):
            raise SimulationError(f"the jitter bound must be >= 0 s, got {amp.tolist()}")
        if self.kind == "sine" and np.any(freq < 0):
            raise SimulationError(f"the delay frequency must be >= 0 Hz, got {freq.tolist()}")
        if self.kind == "table":
            if self.table is None or len(self.table) != 2:
                raise SimulationError("a delay table needs times and delays")
            t, d = (np.asarray(v, dtype=float).ravel() for v in self.table)
            if t.size < 1 or t.size != d.size or not np.all(np.isfinite(t)) \
                    or not np.all(np.isfinite(d)):
                raise SimulationError("a delay table needs as many finite times as delays")
            if np.any(np.diff(t) <= 0):
                raise SimulationError(f"delay table times must be strictly increasing, got "
                                      f"{t.tolist()}")
            if np.any(d < 0):
                raise SimulationError(f"delay table delays must be >= 0 s, got {d.tolist()}")

    @property
    def batch(self) -> int:
        """Scenarios the per-scenario values give (1: shared)."""
        sizes = {self._amp.size, self._freq.size,
                 np.atleast_1d(np.asarray(self.seed)).size} - {1}
        if len(sizes) > 1:
            raise SimulationError(f"per-scenario delay values disagree on the batch: {sizes}")
        return sizes.pop() if sizes else 1

    def delays(self, t: np.ndarray, mean: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """The delay of packets sent at ``t`` (K,), per scenario: (B, K) [s].

        ``mean``: ``tau (1 + alpha_tau)`` per scenario; ``scale``: ``1 + alpha_tau`` (the
        table's factor). Raises :class:`SimulationError` where it would be negative.
        """
        B = mean.shape[0]
        t = np.asarray(t, dtype=float)[None, :]
        amp = np.broadcast_to(self._amp, (B,))[:, None]
        base = mean[:, None]
        if self.kind == "constant":
            tau = base + amp + 0.0 * t
        elif self.kind == "step":
            tau = base + amp * (t >= self.time)
        elif self.kind == "ramp":
            tau = base + amp * np.clip((t - self.time) / self.duration, 0.0, 1.0)
        elif self.kind == "sine":
            f = np.broadcast_to(self._freq, (B,))[:, None]
            tau = base + amp * np.sin(2.0 * np.pi * f * t + self.phase)
        elif self.kind == "jitter":
            if np.any(amp[:, 0] > mean):
                raise SimulationError(
                    f"the jitter bound {float(np.max(amp)):g} s is larger than the mean delay "
                    f"{float(np.min(mean)):g} s (the delay would become negative); give a "
                    "bound <= the mean delay")
            seeds = np.atleast_1d(np.asarray(self.seed, dtype=np.int64))
            draws: dict[int, np.ndarray] = {}
            u = np.empty((B, t.shape[1]))
            for b in range(B):
                s = int(seeds[b if seeds.size > 1 else 0])
                if s not in draws:
                    rng = np.random.default_rng(np.random.SeedSequence(s))
                    draws[s] = rng.uniform(-1.0, 1.0, t.shape[1])
                u[b] = draws[s]
            tau = base + amp * u
        else:
            tt, dd = (np.asarray(v, dtype=float).ravel() for v in self.table)
            tau = scale[:, None] * np.interp(t[0], tt, dd)[None, :]
        tau = np.array(np.broadcast_to(tau, (B, t.shape[1])))
        bad = tau < 0
        if np.any(bad):
            b, k = np.argwhere(bad)[0]
            raise SimulationError(
                f"the true delay becomes negative ({tau[b, k]:.6g} s at t = {t[0, k]:.6g} s, "
                f"scenario {b}); keep the variation within the mean delay")
        return tau


@dataclass(frozen=True)
class PacketPlan:
    """When each packet is in force, per scenario; the pieces of any range of steps.

    Built by :func:`plan`; :meth:`rows` gives what :func:`schedule` gives for the steps
    ``j0 <= j < j1`` only (a run computes them chunk by chunk).

    Attributes
    ----------
    packets : list of (ndarray of int, ndarray)
        Per scenario: the packets ever applied and their switch instants [base steps],
        increasing.
    pieces : int
        ``P``: pieces per step (the most any step needs, rounded up to a power of two).
    c_steps : int
        Base steps per packet.
    max_offset : int
        The largest line offset of any piece (the delay line's length - 1).
    """

    packets: list[tuple[np.ndarray, np.ndarray]]
    pieces: int
    c_steps: int
    max_offset: int

    def rows(self, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(offset, start, live)`` of the steps ``j0:j1``, each (j1 - j0, P, B).

        Parameters
        ----------
        j0, j1 : int
            Steps ``j0 <= j < j1``.

        Returns
        -------
        tuple of ndarray
            As :func:`schedule`, rows ``j - j0``.
        """
        P, c, B = self.pieces, self.c_steps, len(self.packets)
        j = np.arange(j0, j1)
        S = j.size
        offset = np.zeros((S, P, B), dtype=np.int64)
        start = np.ones((S, P, B))
        live = np.zeros((S, P, B), dtype=bool)
        for b, (ks, es) in enumerate(self.packets):
            lo, hi = _bounds(es, j)
            kp = np.where(lo > 0, ks[np.maximum(lo - 1, 0)], -1)
            ok = lo > 0
            start[:, 0, b] = 0.0
            for p in range(P):
                if p > 0:
                    idx = lo + p - 1
                    valid = idx < hi
                    ic = np.minimum(idx, ks.size - 1)
                    kp = np.where(valid, ks[ic], kp)
                    ok = ok | valid
                    start[:, p, b] = np.where(valid, es[ic] - j, 1.0)
                live[:, p, b] = ok
                offset[:, p, b] = np.where(ok, j - kp * c, 0)
        return offset, start, live


def _bounds(es: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Packets switched in before step ``j`` (``lo``) and before its end (``hi``)."""
    return np.searchsorted(es, j, side="right"), np.searchsorted(es, j + 1, side="left")


def plan(tau: np.ndarray, dt: float, h: float, c_steps: int, total: int,
         order: str) -> PacketPlan:
    """The packets' switch instants of a run (see :func:`schedule`).

    Parameters
    ----------
    tau : ndarray (B, K)
        Delay of packet ``k`` (sent at ``k dt``, base step ``k c_steps``).
    dt, h : float
        Controller period and base step [s] (``dt = c_steps h``).
    c_steps : int
    total : int
        Base steps of the run (``0 <= j <= total``).
    order : {"newest", "fifo"}

    Returns
    -------
    PacketPlan
    """
    B, K = tau.shape
    E = (np.arange(K) * dt)[None, :] / h + tau / h  # arrival, in base steps
    if order == "newest":
        E = np.minimum.accumulate(E[:, ::-1], axis=1)[:, ::-1]
    else:
        E = np.maximum.accumulate(E, axis=1)
    R = np.rint(E)
    E = np.where(np.abs(E - R) < _SNAP * np.maximum(1.0, np.abs(E)), R, E)
    j = np.arange(total + 1)
    packets = []
    P, longest = 1, 0
    for b in range(B):
        e = E[b]
        keep = np.ones(K, dtype=bool)
        keep[:-1] = e[:-1] < e[1:]  # of packets applied at the same instant, the newest
        ks, es = np.flatnonzero(keep), e[keep]
        lo, hi = _bounds(es, j)
        P = max(P, int(np.max(hi - lo)) + 1)
        # the oldest packet a step reads: the one in force at its start, else its first
        seen = (lo > 0) | (lo < hi)
        if np.any(seen):
            idx = np.minimum(np.where(lo > 0, lo - 1, lo), ks.size - 1)
            longest = max(longest, int(np.max((j - ks[idx] * c_steps)[seen])))
        packets.append((ks, es))
    P = 1 << (P - 1).bit_length()  # 1, 2, 4, 8, ...: few loop structures to compile
    return PacketPlan(packets, P, int(c_steps), longest)


def schedule(tau: np.ndarray, dt: float, h: float, c_steps: int, total: int,
             order: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pieces of every base step: packet line offsets, start fractions, applied or not.

    Parameters
    ----------
    tau : ndarray (B, K)
        Delay of packet ``k`` (sent at ``k dt``, base step ``k c_steps``).
    dt, h : float
        Controller period and base step [s] (``dt = c_steps h``).
    c_steps : int
        Base steps per packet.
    total : int
        Base steps of the run (``0 <= j <= total``).
    order : {"newest", "fifo"}

    Returns
    -------
    offset : ndarray of int64 (total + 1, P, B)
        Line entries back from step ``j`` of the packet of piece ``p`` (``j - k c_steps``).
    start : ndarray (total + 1, P, B)
        Start of piece ``p`` in the step as a fraction of ``h`` (``0`` for ``p = 0``; unused
        pieces start at ``1``: zero length).
    live : ndarray of bool (total + 1, P, B)
        A packet is applied (``False``: none arrived yet, the input is 0).

    An arrival within ``1e-9`` (relative, in base steps) of a step boundary is on it, as
    for a constant delay. ``P``, the pieces per step, is the most any step needs rounded up
    to a power of two (the loop is compiled once per ``P``; the extra pieces have zero
    length). A run
    computes the same rows chunk by chunk (:func:`plan`, :meth:`PacketPlan.rows`).
    """
    return plan(tau, dt, h, c_steps, total, order).rows(0, total + 1)


def _gamma(A: np.ndarray, Bu: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``Gamma(s) = int_0^s e^(A r) dr Bu`` for each ``s`` (flat): (S, N, m)."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:
        W = np.linalg.solve(V, Bu.astype(complex))
        z = lam[None, :] * s[:, None]
        small = np.abs(lam) < 1e-300
        lam_safe = np.where(small, 1.0, lam)
        phi = np.where(small[None, :], s[:, None], np.expm1(z) / lam_safe[None, :])
        return np.einsum("ij,sj,jk->sik", V, phi, W).real
    import scipy.linalg as sla  # here: case files import this module and stay light

    N, m = Bu.shape  # defective: the augmented exponential, once per distinct s
    aug = np.zeros((N + m, N + m))
    aug[:N, :N], aug[:N, N:] = A, Bu
    us, inv = np.unique(s, return_inverse=True)
    E = sla.expm(aug[None] * us[:, None, None])
    return E[:, :N, N:][inv]


def piece_matrices(start: np.ndarray, live: np.ndarray, h: float, Bd: np.ndarray,
                   systems: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``G_p`` of each step and piece: (steps, P, N, m, B), scenario-last.

    Parameters
    ----------
    start, live : ndarray (steps, P, B)
        Rows of :func:`schedule`.
    h : float
        Base step [s].
    Bd : ndarray (B, N, m)
        The exact ``Gamma(h)`` of each scenario (used as is for a piece that fills the
        step, so a constant delay gives the constant-delay loop's matrix bit for bit).
    systems : list of (A, Bu)
        The continuous first-order system of each scenario (one entry: shared).

    Returns
    -------
    ndarray (steps, P, N, m, B)
        ``Gamma(h - t_p) - Gamma(h - t_{p+1})``; zero for a piece with no packet yet.
    """
    S, P, B = start.shape
    N, m = Bd.shape[1], Bd.shape[2]
    ends = np.concatenate([start[:, 1:], np.ones((S, 1, B))], axis=1)
    G = np.zeros((S, P, N, m, B))
    for b in range(B):
        A, Bu = systems[b if len(systems) > 1 else 0]
        f0, f1 = start[:, :, b].ravel(), ends[:, :, b].ravel()
        vals, inv = np.unique(np.concatenate([f0, f1]), return_inverse=True)
        gam = np.zeros((vals.size, N, m))
        gam[vals == 0.0] = Bd[b]
        inner = (vals > 0.0) & (vals < 1.0)
        if np.any(inner):
            gam[inner] = _gamma(A, Bu, (1.0 - vals[inner]) * h)
        g0, g1 = gam[inv[:f0.size]], gam[inv[f0.size:]]
        Gb = (g0 - g1).reshape(S, P, N, m)
        Gb[~live[:, :, b]] = 0.0
        G[..., b] = Gb
    return G
