"""Time series of a closed-loop run and its metrics.

Floor 3. :class:`Result` holds the recorded signals of one or many scenarios (leading
time axis, then the scenario axis) and computes JSON-ready metrics. It draws itself
(:meth:`Result.plot`, drawing code in :mod:`receptance.plots.simulation`) and exports a
data frame (:meth:`Result.to_pandas`); matplotlib and pandas are imported only when
those methods are called.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["Result"]

#: Recorded signals with a channel axis, in the column order of :meth:`Result.to_pandas`.
SIGNAL_NAMES = ("x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left", "omega")


def _tolist(a: Any) -> Any:
    if isinstance(a, np.ndarray):
        return [_tolist(x) for x in a] if a.ndim else _tolist(a.item())
    if isinstance(a, (np.floating, float)):
        f = float(a)
        return None if not np.isfinite(f) else f
    if isinstance(a, (np.integer,)):
        return int(a)
    if isinstance(a, (np.bool_,)):
        return bool(a)
    return a


@dataclass
class Result:
    """Recorded closed-loop signals, shape ``(T, batch, width)``, and metrics.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Recording instants [s] (every ``record_every``; the state is taken at the instant,
        the controller signals are those held from the instant on).
    x, xdot : ndarray, shape (T, batch, n)
        True displacements and velocities (without sensor noise).
    v : ndarray, shape (T, batch, m)
        Virtual control (incl. excitation).
    u_hat : ndarray, shape (T, batch, m)
        Command before the dead zone.
    u_bar : ndarray, shape (T, batch, m)
        Dead-zone output at the actuator, ``rho(u_hat)``, before the transport delay (so it
        is aligned with ``v``; the plant receives it ``tau`` later).
    x_f, xdot_f : ndarray, shape (T, batch, n)
        Predicted state the held ``v`` was computed from.
    right, left : ndarray, shape (T, batch, m)
        Break-point estimates in use (zeros without compensation).
    omega : ndarray, shape (T, batch, m)
        Observer signal (UIO ``omega[k-d-1]``; reference [15]: ``ubar - v``).
    true_right, true_left : ndarray, shape (batch, m)
        The true break points of each scenario.
    diverged : ndarray of bool, shape (batch,)
    diverged_at : ndarray, shape (batch,)
        Time of divergence [s], ``nan`` where the run did not diverge.
    h, Ts : float
        Base step and controller sample period [s].
    delay_steps : ndarray of int, shape (batch,)
        True plant delay in base steps (rounded, see
        :func:`receptance.simulation.simulate.simulate`).
    info : dict
        Free-form description (case name, engine, ...).
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    v: np.ndarray
    u_hat: np.ndarray
    u_bar: np.ndarray
    x_f: np.ndarray
    xdot_f: np.ndarray
    right: np.ndarray
    left: np.ndarray
    omega: np.ndarray
    true_right: np.ndarray
    true_left: np.ndarray
    diverged: np.ndarray
    diverged_at: np.ndarray
    h: float
    Ts: float
    delay_steps: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ basics
    @property
    def batch(self) -> int:
        """Number of scenarios."""
        return int(self.x.shape[1])

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return int(self.x.shape[2])

    @property
    def m(self) -> int:
        """Inputs."""
        return int(self.v.shape[2])

    def scenario(self, b: int) -> Result:
        """The run of scenario ``b`` as a batch of one."""
        sl = slice(b, b + 1)
        arrays = {k: getattr(self, k)[:, sl] for k in SIGNAL_NAMES}
        return Result(
            t=self.t,
            true_right=self.true_right[sl],
            true_left=self.true_left[sl],
            diverged=self.diverged[sl],
            diverged_at=self.diverged_at[sl],
            h=self.h,
            Ts=self.Ts,
            delay_steps=self.delay_steps[sl],
            info=dict(self.info),
            **arrays,
        )

    # ----------------------------------------------------------------- metrics
    def _last10(self) -> np.ndarray:
        if self.t.size == 0:
            return np.zeros(0, dtype=bool)
        t_end = self.t[-1]
        return self.t >= self.t[0] + 0.9 * (t_end - self.t[0])

    def final_estimates(self) -> tuple[np.ndarray, np.ndarray]:
        """Last recorded ``(right, left)`` estimates, each (batch, m)."""
        return self.right[-1], self.left[-1]

    def estimate_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Final estimate minus true break point, each (batch, m)."""
        r, l_ = self.final_estimates()
        return r - self.true_right, l_ - self.true_left

    def time_to_within(self, fraction: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
        """First time after which each estimate stays within ``fraction`` of the true value.

        Returns
        -------
        right, left : ndarray, shape (batch, m)
            ``nan`` where the estimate is not within the band at the end of the run.
        """
        out = []
        for est, true in ((self.right, self.true_right), (self.left, self.true_left)):
            tol = fraction * np.abs(true)
            inside = np.abs(est - true[None]) <= tol[None] + 1e-15
            # last instant outside the band; the time after it
            res = np.full(true.shape, np.nan)
            T = inside.shape[0]
            if T:
                outside = ~inside
                any_out = outside.any(axis=0)
                last_out = T - 1 - np.argmax(outside[::-1], axis=0)
                ok_end = inside[-1]
                idx = np.where(any_out, last_out + 1, 0)
                idx = np.minimum(idx, T - 1)
                res = np.where(ok_end, self.t[idx], np.nan)
            out.append(res)
        return out[0], out[1]

    def max_abs_x_last10(self) -> np.ndarray:
        """``max |x_i(t)|`` over the DOFs and the last 10 % of the run, shape (batch,)."""
        sel = self._last10()
        if not sel.any():
            return np.full(self.batch, np.nan)
        return np.max(np.abs(self.x[sel]), axis=(0, 2))

    def rms_x_last10(self) -> np.ndarray:
        """RMS of ``x`` over the DOFs and the last 10 % of the run, shape (batch,)."""
        sel = self._last10()
        if not sel.any():
            return np.full(self.batch, np.nan)
        return np.sqrt(np.mean(self.x[sel] ** 2, axis=(0, 2)))

    def control_effort(self) -> np.ndarray:
        """``int ||u_bar(t)||^2 dt`` over the run, shape (batch,)."""
        if self.t.size < 2:
            return np.zeros(self.batch)
        dt = np.diff(self.t)
        return np.sum(np.sum(self.u_bar[:-1] ** 2, axis=2) * dt[:, None], axis=0)

    def settling_time(self, fraction: float = 0.05) -> np.ndarray:
        """First time after which ``max_i |x_i|`` stays below ``fraction`` of its peak.

        ``nan`` where it is above the band at the end (or the run diverged).
        """
        amp = np.max(np.abs(self.x), axis=2)  # (T, batch)
        peak = np.max(amp, axis=0)
        above = amp > fraction * peak[None]
        T = amp.shape[0]
        last = T - 1 - np.argmax(above[::-1], axis=0)
        idx = np.minimum(np.where(above.any(axis=0), last + 1, 0), T - 1)
        res = np.where(above[-1] | self.diverged, np.nan, self.t[idx])
        return res

    def metrics(self) -> dict[str, Any]:
        """JSON-ready metrics.

        Keys: ``final_estimates``, ``estimate_errors``, ``time_to_2pct`` (each
        ``{"right": [...], "left": [...]}``, per input), ``max_abs_x_last10``,
        ``rms_x_last10``, ``control_effort``, ``settling_time_5pct``, ``diverged``,
        ``diverged_at`` (``None`` when not diverged). Without an estimator
        (``info["estimator"] is False``, e.g. ``compensation.kind = "none"``) the estimates,
        their errors and times are ``None`` and ``estimates`` says why. For a batch of one
        the values are those of the single scenario; for a batch every value is a list over
        scenarios.
        Times a band is never reached are ``None``.
        """
        r, l_ = self.final_estimates()
        er, el = self.estimate_errors()
        tr, tl = self.time_to_within(0.02)
        out = {
            "final_estimates": {"right": r, "left": l_},
            "estimate_errors": {"right": er, "left": el},
            "time_to_2pct": {"right": tr, "left": tl},
            "max_abs_x_last10": self.max_abs_x_last10(),
            "rms_x_last10": self.rms_x_last10(),
            "control_effort": self.control_effort(),
            "settling_time_5pct": self.settling_time(0.05),
            "diverged": self.diverged,
            "diverged_at": self.diverged_at,
        }

        def pick(a: Any) -> Any:
            if isinstance(a, dict):
                return {k: pick(v) for k, v in a.items()}
            a = np.asarray(a)
            if self.batch == 1:
                a = a[0]
            return _tolist(a)

        res = {k: pick(v) for k, v in out.items()}
        if self.info.get("estimator") is False:  # no estimator: nothing was estimated
            for key in ("final_estimates", "estimate_errors", "time_to_2pct"):
                res[key] = {side: None for side in res[key]}
            res["estimates"] = "none: compensation.kind = 'none' estimates no break points"
        res["batch"] = self.batch
        res["t_final"] = float(self.t[-1]) if self.t.size else 0.0
        return res

    # --------------------------------------------------------------------- I/O
    def arrays(self) -> dict[str, np.ndarray]:
        """Every array, by name (what ``numpy.savez`` writes)."""
        names = ("t", "x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left",
                 "omega", "true_right", "true_left", "diverged", "diverged_at", "delay_steps")
        out = {k: np.asarray(getattr(self, k)) for k in names}
        out["h"] = np.asarray(self.h)
        out["Ts"] = np.asarray(self.Ts)
        return out

    # ---------------------------------------------------------- draw / export
    def plot(
        self,
        signals: Sequence[str] = ("x", "xdot", "control"),
        *,
        scenario: int | Sequence[int] | None = 0,
        dof_units: Sequence[str] | None = None,
        input_units: Sequence[str] | None = None,
        title: str = "",
    ) -> Figure:
        """Draw the run: one panel per signal group, time on a shared axis.

        A thin wrapper of :func:`receptance.plots.simulation.plot_result` (imported here,
        so that importing this module does not import matplotlib).

        Parameters
        ----------
        signals : sequence of str
            Panels from top to bottom: ``"x"``, ``"xdot"``, ``"control"`` (``v`` and
            ``u_bar``), ``"u_hat"``, ``"estimates"``, ``"omega"``.
        scenario : int, sequence of int or None
            Scenario(s) of the batch to draw (None: all).
        dof_units, input_units : sequence of str, optional
            Unit of each displacement and each input (default ``m`` and ``N``).
        title : str
            Figure title (default: the case name in ``info``).

        Returns
        -------
        matplotlib.figure.Figure
            Save it with ``fig.savefig(path)``.
        """
        from receptance.plots.simulation import plot_result

        return plot_result(self, signals, scenario=scenario, dof_units=dof_units,
                           input_units=input_units, title=title)

    def to_pandas(self, scenario: int | None = None) -> pd.DataFrame:
        """The recorded signals as a data frame, one row per recorded instant.

        Columns are ``<signal><channel>`` with 1-based channels, in the order ``x1..xn,
        xdot1..xdotn, v1..vm, u_hat1.., u_bar1.., x_f1.., xdot_f1.., right1.., left1..,
        omega1..`` (see the attributes of :class:`Result`). Needs pandas (the ``data``
        extra).

        Parameters
        ----------
        scenario : int, optional
            One scenario of the batch: the index is ``t`` [s]. Default (None): every
            scenario, indexed by ``(scenario, t)``, scenario-major.

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        if scenario is not None:
            if not -self.batch <= int(scenario) < self.batch:
                raise IndexError(f"scenario {scenario} out of range for a batch of {self.batch}")
            return self.scenario(int(scenario) % self.batch).to_pandas().droplevel("scenario")
        T, B = self.t.size, self.batch
        columns: dict[str, np.ndarray] = {}
        for name in SIGNAL_NAMES:
            arr = np.asarray(getattr(self, name))  # (T, batch, width)
            for i in range(arr.shape[2]):
                # scenario-major rows: all instants of scenario 0, then of scenario 1, ...
                columns[f"{name}{i + 1}"] = arr[:, :, i].T.reshape(-1)
        index = pd.MultiIndex.from_arrays(
            [np.repeat(np.arange(B), T), np.tile(self.t, B)], names=["scenario", "t"]
        )
        return pd.DataFrame(columns, index=index)
