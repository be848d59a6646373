"""Dead-zone limit cycles by harmonic balance ``N(A) L(j omega) = -1`` (eq. 2.38, section 4.2.4).

- :func:`predict_limit_cycles` -- the crossings of ``L`` with the negative real axis, the
  amplitudes with ``N(A) = -1/L``, and their stability (closed-loop poles, Nyquist count or
  Loeb's criterion);
- :func:`analyze_limit_cycles` -- the same for a receptance loop named by ``loop``
  (:data:`LOOP_KINDS`), ready for the CLI;
- :class:`LimitCycle`, :class:`LimitCycleAnalysis` (``.to_dict()``, ``.plot()``,
  ``.to_pandas()``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq

from receptance.control.nonlinear.deadzone import DeadZone
from receptance.control.nonlinear.describing import (
    _vectorised,
    dead_zone_harmonics,
    describing_function,
    first_harmonic,
)
from receptance.control.nonlinear.loops import (
    Loop,
    _delay_steps,
    delay_free_loop,
    nyquist_unstable_count,
    predictor_loop,
    sampled_loop,
)
from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem

__all__ = [
    "LOOP_KINDS",
    "LimitCycle",
    "LimitCycleAnalysis",
    "analyze_limit_cycles",
    "predict_limit_cycles",
]

#: Loop names understood by :func:`analyze_limit_cycles`.
LOOP_KINDS = ("delay-free", "delayed", "sampled", "predictor")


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
