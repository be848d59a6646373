"""Disturbances at the plant input: a force through the actuator's channel ``B``.

Floor 3. ``M x'' + C x' + K x = B (u_bar(t - tau) + w(t))``: the disturbance ``w`` (one
value per input, like the command) acts where the actuator acts, *after* the delay (a load
on the structure, not a command). :class:`InputDisturbance` is the signal ``w(t)``;
:meth:`InputDisturbance.force` gives the callable ``t -> B w(t)`` that
:func:`receptance.simulation.simulate.simulate` takes as ``input_disturbance`` (held over
each base step, as the loop's ``din`` array).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.errors import SimulationError

__all__ = ["DISTURBANCE_KINDS", "Force", "InputDisturbance"]

#: signal kinds
DISTURBANCE_KINDS = ("step", "sine", "noise", "table")


@dataclass(frozen=True)
class InputDisturbance:
    """An input disturbance ``w(t)`` (one column per input), zero before ``time``.

    ==========  ==============================================================
    step        ``amplitude`` from ``time`` on
    sine        ``amplitude * sin(2 pi frequency (t - time) + phase)`` from ``time`` on
    noise       band-limited white noise (Simulink's block): ``N(0, power / sample_time)``
                held over ``sample_time``, one seeded stream per input
                (``SeedSequence(seed, spawn_key=(i,))``), times ``amplitude``
    table       ``values`` interpolated linearly at ``times`` (held beyond the ends)
    ==========  ==============================================================

    Parameters
    ----------
    kind : str
        One of :data:`DISTURBANCE_KINDS`.
    amplitude : float or array, shape (m,) or (batch, m)
        Per input (and scenario); the force's units are the command's.
    time : float
        Start [s].
    frequency : float or array (batch,)
        [Hz], sine; per scenario for a frequency sweep.
    phase : float
        [rad], sine.
    power, sample_time : float
        Noise power and hold time [s].
    seed : int
        Noise streams.
    times, values : array, optional
        Table: strictly increasing times [s], values (len(times),) or (len(times), m).
    """

    kind: str
    amplitude: Any = 1.0
    time: float = 0.0
    frequency: Any = 0.0
    phase: float = 0.0
    power: float = 0.0
    sample_time: float = 0.01
    seed: int = 0
    times: Any = None
    values: Any = None

    def __post_init__(self) -> None:
        if self.kind not in DISTURBANCE_KINDS:
            raise SimulationError(f"input disturbance kind must be one of "
                                  f"{', '.join(DISTURBANCE_KINDS)}, got {self.kind!r}")
        for name in ("amplitude", "frequency"):
            a = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(a)):
                raise SimulationError(f"input disturbance {name} must be finite, got {a}")
        if np.any(np.asarray(self.frequency, dtype=float) < 0):
            raise SimulationError("input disturbance frequency must be >= 0 Hz")
        if not np.isfinite(self.time) or not np.isfinite(self.phase):
            raise SimulationError("input disturbance time and phase must be finite")
        if self.kind == "noise" and (not np.isfinite(self.power) or self.power < 0
                                     or not np.isfinite(self.sample_time)
                                     or self.sample_time <= 0):
            raise SimulationError("input disturbance noise needs power >= 0 and "
                                  "sample_time > 0 s")
        if self.kind == "table":
            if self.times is None or self.values is None:
                raise SimulationError("an input disturbance table needs times and values")
            t = np.asarray(self.times, dtype=float).ravel()
            v = np.asarray(self.values, dtype=float)
            if t.size < 1 or v.shape[0] != t.size or not np.all(np.isfinite(t)) \
                    or not np.all(np.isfinite(v)):
                raise SimulationError("an input disturbance table needs one finite value "
                                      "(row) per time")
            if np.any(np.diff(t) <= 0):
                raise SimulationError(f"input disturbance table times must be strictly "
                                      f"increasing, got {t.tolist()}")

    def signal(self, t: np.ndarray, m: int, batch: int) -> np.ndarray:
        """``w`` at the times ``t`` (K,): shape (K, batch, m)."""
        t = np.asarray(t, dtype=float)
        amp = np.broadcast_to(np.asarray(self.amplitude, dtype=float), (batch, m))
        on = (t >= self.time)[:, None, None]
        if self.kind == "step":
            w = np.broadcast_to(amp, (t.size, batch, m)) * on
        elif self.kind == "sine":
            f = np.broadcast_to(np.asarray(self.frequency, dtype=float), (batch,))
            arg = 2.0 * np.pi * f[None, :] * (t - self.time)[:, None] + self.phase
            w = amp[None] * np.sin(arg)[:, :, None] * on
        elif self.kind == "noise":
            idx = np.floor((t - self.time) / self.sample_time + 1e-9).astype(np.int64)
            count = int(max(idx.max(initial=0), 0)) + 1
            streams = self._streams(count, m)
            w = amp[None] * streams[np.clip(idx, 0, count - 1)][:, None, :] * on
        else:
            tt = np.asarray(self.times, dtype=float).ravel()
            vv = np.asarray(self.values, dtype=float).reshape(tt.size, -1)
            vv = np.broadcast_to(vv, (tt.size, m))
            cols = np.stack([np.interp(t, tt, vv[:, i]) for i in range(m)], axis=-1)
            w = np.broadcast_to(cols[:, None, :], (t.size, batch, m))
        return np.ascontiguousarray(w)

    def _streams(self, count: int, m: int) -> np.ndarray:
        """The first ``count`` held noise values of each input, (count, m) (prefix-stable)."""
        cache = self.__dict__.setdefault("_cache", {})
        have = cache.get(m)
        if have is None or have.shape[0] < count:
            size = max(count, 2 * (0 if have is None else have.shape[0]), 1024)
            std = np.sqrt(self.power / self.sample_time)
            have = np.empty((size, m))
            for i in range(m):
                rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,)))
                have[:, i] = rng.standard_normal(size) * std
            cache[m] = have
        return have[:count]

    def force(self, B: np.ndarray, batch: int = 1) -> Force:
        """The callable ``t -> B w(t)``, shape (batch, n), for ``simulate``.

        Parameters
        ----------
        B : ndarray (n, m)
            The plant's input matrix.
        batch : int
            Scenarios (per-scenario amplitudes or frequencies).

        Returns
        -------
        Force
            Also tables a whole chunk of steps at once (:meth:`Force.table`), which
            ``simulate`` uses.
        """
        return Force(self, np.asarray(B, dtype=float), int(batch))


class Force:
    """``t -> B w(t)`` of an :class:`InputDisturbance`; :meth:`table` for many ``t``.

    Parameters
    ----------
    signal : InputDisturbance
    B : ndarray (n, m)
    batch : int
    """

    def __init__(self, signal: InputDisturbance, B: np.ndarray, batch: int) -> None:
        if B.ndim != 2:
            raise SimulationError(f"the input matrix must be (n, m), got shape {B.shape}")
        self.signal, self.B, self.batch = signal, B, batch

    def _apply(self, w: np.ndarray) -> np.ndarray:
        out = w[..., 0, None] * self.B[:, 0]
        for i in range(1, self.B.shape[1]):
            out = out + w[..., i, None] * self.B[:, i]
        return out

    def __call__(self, t: float) -> np.ndarray:
        """``B w(t)``: (batch, n)."""
        return self._apply(self.signal.signal(np.array([t]), self.B.shape[1], self.batch)[0])

    def table(self, times: np.ndarray, batch: int) -> np.ndarray:
        """``B w(t)`` at every time, scenario-last: (len(times), n, batch).

        Parameters
        ----------
        times : ndarray (K,)
            [s].
        batch : int
            Scenarios of the run (this force's own batch, or 1, broadcast).

        Returns
        -------
        ndarray
        """
        if self.batch not in (1, batch):
            raise SimulationError(f"the input disturbance has {self.batch} scenarios; the "
                                  f"run has {batch}")
        w = self.signal.signal(np.asarray(times, dtype=float), self.B.shape[1], self.batch)
        f = np.moveaxis(self._apply(w), 1, 2)  # (K, n, batch)
        return np.ascontiguousarray(np.broadcast_to(f, (f.shape[0], f.shape[1], batch)))
