"""Figures of the studies of a case: several scenarios on shared axes (floor 5).

Every function takes :class:`~receptance.simulation.result.Result` objects (one scenario each, e.g.
``result.scenario(b)``) with their labels and returns a :class:`matplotlib.figure.Figure`
built without pyplot (headless, nothing global changes). :func:`save_figure` writes PNG
(and SVG on request).

* :func:`plot_time_comparison` -- displacements and/or velocities of several scenarios,
  overlaid or in panels (A), (B), ... (Figs. 4.2-4.7, 4.11-4.15, 4.17, 4.19, 4.22, ...).
* :func:`plot_phase_portrait` -- ``x_i`` against ``x'_i`` (Figs. 4.20, 4.23).
* :func:`plot_control_effort` -- ``v`` against ``u_bar`` (Figs. 4.10, 4.24, 4.45 A, 4.46).
* :func:`plot_estimates` -- break-point estimates with the true values as reference lines
  (Figs. 4.8, 4.18, 4.21, 4.29, 4.32, ...).
* :func:`plot_omega` -- the observer signal ``omega`` (Figs. 4.9, 4.25, 4.45 B).
* :func:`plot_response_and_control` -- displacement (A) and control effort (B) (Figs. 4.31,
  4.34, 4.35).
* :func:`plot_noise` -- sensor-noise signals (Fig. 4.16).
* :func:`plot_nyquist_pair` and :func:`plot_limit_cycle_run` -- the describing-function
  analysis of Test case IV (Figs. 4.40, 4.41), reusing :mod:`receptance.plots.deadzone`.

The study catalogue names its figures by kind (``FigureSpec.kind``): :data:`FIGURE_KINDS`
maps each kind to a drawer registered with :func:`figure_kind`, every drawer with the same
signature ``draw(FigureInput) -> Figure | None``; :func:`get_figure_kind` looks one up (an
unknown kind is a ``ValueError`` that lists the known ones).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from receptance.plots import actuators as _actuators  # noqa: F401 - the issue-14 kinds
from receptance.plots import bode as _bode  # noqa: F401 - registers the frequency kinds
from receptance.plots.registry import (
    FIGURE_KINDS,
    FigureInput,
    FigureKind,
    figure_kind,
    get_figure_kind,
)
from receptance.plots.style import DPI, WIDTH, styled
from receptance.simulation.result import Result
from receptance.studies.runner import FigureFile
from receptance.studies.units import Units

__all__ = [
    "FIGURE_KINDS",
    "FigureInput",
    "FigureKind",
    "Units",
    "figure_kind",
    "get_figure_kind",
    "plot_control_and_omega",
    "plot_control_effort",
    "plot_estimates",
    "plot_limit_cycle_run",
    "plot_noise",
    "plot_nyquist_pair",
    "plot_omega",
    "plot_phase_portrait",
    "plot_response_and_control",
    "plot_time_comparison",
    "alias_file",
    "alias_files",
    "envelope",
    "envelope_lines",
    "file_saver",
    "save_figure",
]

_LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
_STYLES = ("-", "--", "-.", ":")
_WIDTH = WIDTH  # inches: the report shows a figure 520 px wide (plots/style.py)
#: Panels of a row keep one y-scale only while their ranges differ by less than this factor
#: (a stable run beside a diverged one gets its own scale).
_SHARE_RATIO = 10.0


def _br(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _common(units: list[str]) -> str:
    """One unit when all agree, else the distinct ones joined (``"in, rad"``)."""
    seen = [u for i, u in enumerate(units) if u and u not in units[:i]]
    return ", ".join(seen)


def _panel(k: int, label: str) -> str:
    """Panel title ``(A) label`` unless the label already starts with its own letter."""
    return label if label.startswith("(") else f"({_LETTERS[k]}) {label}"


def _valid(r: Result) -> np.ndarray:
    """Mask of the recorded instants before a divergence (the engine freezes the state)."""
    if r.diverged[0] and np.isfinite(r.diverged_at[0]):
        return r.t <= r.diverged_at[0]
    return np.ones(r.t.shape, dtype=bool)


def _mark_divergence(ax: Axes, r: Result) -> None:
    if r.diverged[0]:
        ax.axvline(r.diverged_at[0], color="red", lw=0.8, ls=":")
        ax.annotate(f"diverged at t = {r.diverged_at[0]:.4g} s", (0.02, 0.92),
                    xycoords="axes fraction", color="red", fontsize=8, va="top")


def _share_y(axes: Sequence[Axes]) -> bool:
    """One y-range for ``axes`` when their own ranges are alike (within :data:`_SHARE_RATIO`).

    Returns
    -------
    bool
        Whether the range was shared; otherwise each panel keeps its own scale.
    """
    lims = [ax.get_ylim() for ax in axes]
    spans = [hi - lo for lo, hi in lims]
    if len(axes) < 2 or min(spans) <= 0 or max(spans) / min(spans) > _SHARE_RATIO:
        return False
    lo, hi = min(lo for lo, _ in lims), max(hi for _, hi in lims)
    for ax in axes:
        ax.set_ylim(lo, hi)
    return True


def _finish(fig: Figure, title: str, units: Units | None) -> Figure:
    if title:
        fig.suptitle(title, fontsize=11)
    if units is not None and units.note:
        fig.text(0.01, 0.004, f"units: {units.note}", fontsize=7, color="0.35", va="bottom")
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    return fig


def _grid(rows: int, cols: int, height: float = 2.5) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(_WIDTH if cols <= 2 else 3.6 * cols, 0.7 + height * rows),
                 layout="constrained")
    axes = np.atleast_2d(np.asarray(fig.subplots(rows, cols, squeeze=False, sharex="col")))
    return fig, axes


def _check(results: Sequence[Result], labels: Sequence[str]) -> None:
    if not results:
        raise ValueError("give at least one result")
    if len(labels) != len(results):
        raise ValueError(f"{len(results)} results but {len(labels)} labels")


def _series(r: Result, signal: str) -> np.ndarray:
    return getattr(r, signal)[:, 0, :]


@styled
def plot_time_comparison(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    signals: Sequence[str] = ("x", "xdot"),
    layout: str = "overlay",
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Displacements and/or velocities of several scenarios.

    Parameters
    ----------
    results : sequence of Result
        One scenario each.
    labels : sequence of str
        Legend (``"overlay"``) or panel titles (``"panels"``).
    signals : sequence of {"x", "xdot"}
        One row of axes per signal.
    layout : {"overlay", "panels"}
        ``"overlay"``: every scenario on the same axes (colour per scenario, line style per
        degree of freedom); ``"panels"``: one column per scenario, (A), (B), ..., y shared
        per row.
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(results, labels)
    if layout not in ("overlay", "panels"):
        raise ValueError(f"layout must be 'overlay' or 'panels', got {layout!r}")
    units = units or Units()
    cols = len(results) if layout == "panels" else 1
    fig, axes = _grid(len(signals), cols)
    n = results[0].n
    for row, sig in enumerate(signals):
        name = "x" if sig == "x" else "x'"
        unit = _common([units.x(i) if sig == "x" else units.xdot(i) for i in range(n)])
        for k, (r, lab) in enumerate(zip(results, labels, strict=True)):
            ax = axes[row, k if layout == "panels" else 0]
            ok = _valid(r)
            y = _series(r, sig)
            for i in range(n):
                if layout == "panels":
                    kw: dict[str, Any] = {"color": f"C{i}", "label": f"{name}{i + 1}"}
                else:
                    kw = {"color": f"C{k}", "ls": _STYLES[i % len(_STYLES)],
                          "label": f"{name}{i + 1}, {lab}" if len(results) > 1 else
                          f"{name}{i + 1}"}
                ax.plot(r.t[ok], y[ok, i], lw=1.1, **kw)
            _mark_divergence(ax, r)
            ax.set_ylabel(f"{'displacement' if sig == 'x' else 'velocity'}{_br(unit)}")
            if layout == "panels" and row == 0:
                ax.set_title(_panel(k, lab), fontsize=9)
            if row == len(signals) - 1:
                ax.set_xlabel("t [s]")
            ax.legend(loc="upper right", fontsize=7, ncol=2 if layout == "overlay" else 1)
        if layout == "panels" and len(results) > 1:
            _share_y(axes[row])
    return _finish(fig, title, units)


@styled
def plot_phase_portrait(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Phase portrait ``x_i`` against ``x'_i``, one subplot per degree of freedom.

    The start of each trajectory is marked with a circle, its end with a cross.

    Parameters
    ----------
    results : sequence of Result
    labels : sequence of str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(results, labels)
    units = units or Units()
    n = results[0].n
    cols = min(n, 2)
    rows = -(-n // cols)
    fig = Figure(figsize=(_WIDTH, 0.6 + 3.6 * rows), layout="constrained")
    grid = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for ax in grid[n:]:
        ax.remove()
    axes = grid[:n]
    for i, ax in enumerate(axes):
        for k, (r, lab) in enumerate(zip(results, labels, strict=True)):
            ok = _valid(r)
            x, xd = r.x[ok, 0, i], r.xdot[ok, 0, i]
            ax.plot(x, xd, color=f"C{k}", lw=0.9, label=lab)
            ax.plot(x[:1], xd[:1], "o", color=f"C{k}", ms=5)
            ax.plot(x[-1:], xd[-1:], "x", color=f"C{k}", ms=7, mew=1.6)
        ax.set_xlabel(f"x{i + 1}{_br(units.x(i))}")
        ax.set_ylabel(f"x'{i + 1}{_br(units.xdot(i))}")
        ax.set_title(f"DOF {i + 1} (o start, x end)", fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
    return _finish(fig, title, units)


@styled
def plot_control_effort(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Virtual control ``v`` and dead-zone output ``u_bar``; one panel per scenario.

    Rows are inputs, columns scenarios (A), (B), ...

    Parameters
    ----------
    results : sequence of Result
    labels : sequence of str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(results, labels)
    units = units or Units()
    m = results[0].m
    fig, axes = _grid(m, len(results))
    for k, (r, lab) in enumerate(zip(results, labels, strict=True)):
        ok = _valid(r)
        for i in range(m):
            ax = axes[i, k]
            ax.plot(r.t[ok], r.v[ok, 0, i], color="C0", lw=1.1, label=f"v{i + 1}")
            ax.plot(r.t[ok], r.u_bar[ok, 0, i], color="C3", lw=0.9, ls="--",
                    label=f"u_bar{i + 1}")
            ax.set_ylabel(f"control {i + 1}{_br(units.control)}")
            ax.legend(loc="upper right", fontsize=7)
            _mark_divergence(ax, r)
            if i == 0 and len(results) > 1:
                ax.set_title(_panel(k, lab), fontsize=9)
            elif i == 0:
                ax.set_title(lab, fontsize=9)
            if i == m - 1:
                ax.set_xlabel("t [s]")
    return _finish(fig, title, units)


@styled
def plot_estimates(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Break-point estimates of every input, with the true values as dotted lines.

    Parameters
    ----------
    results : sequence of Result
        Scenarios overlaid (colour per scenario; solid ``b_r``, dashed ``b_l``).
    labels : sequence of str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(results, labels)
    units = units or Units()
    m = results[0].m
    fig, axes = _grid(m, 1, height=3.0)
    for i in range(m):
        ax = axes[i, 0]
        for k, (r, lab) in enumerate(zip(results, labels, strict=True)):
            ok = _valid(r)
            suffix = f", {lab}" if len(results) > 1 else ""
            ax.plot(r.t[ok], r.right[ok, 0, i], color=f"C{k}", lw=1.2,
                    label=f"b_r{i + 1} estimate{suffix}")
            ax.plot(r.t[ok], r.left[ok, 0, i], color=f"C{k}", lw=1.2, ls="--",
                    label=f"b_l{i + 1} estimate{suffix}")
        r0 = results[0]
        for val, name in ((r0.true_right[0, i], "b_r"), (r0.true_left[0, i], "b_l")):
            ax.axhline(val, color="k", lw=0.8, ls=":")
            ax.annotate(f"true {name}{i + 1} = {val:g}", (1.0, val), xycoords=("axes fraction",
                        "data"), xytext=(-4, 3), textcoords="offset points", ha="right",
                        fontsize=7)
        ax.set_ylabel(f"break point (magnitude){_br(units.control)}")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        if m > 1:
            ax.set_title(f"input {i + 1}", fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    return _finish(fig, title, units)


@styled
def plot_omega(
    results: Sequence[Result],
    labels: Sequence[str],
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Observer signal ``omega_i`` (``u_bar - v`` seen by the UIO), one row per input.

    Parameters
    ----------
    results : sequence of Result
    labels : sequence of str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(results, labels)
    units = units or Units()
    m = results[0].m
    fig, axes = _grid(m, 1)
    for i in range(m):
        ax = axes[i, 0]
        for k, (r, lab) in enumerate(zip(results, labels, strict=True)):
            ok = _valid(r)
            ax.plot(r.t[ok], r.omega[ok, 0, i], color=f"C{k}", lw=0.9,
                    label=f"omega{i + 1}" + (f", {lab}" if len(results) > 1 else ""))
        ax.set_ylabel(f"omega{i + 1}{_br(units.control)}")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    return _finish(fig, title, units)


def _control_panel(ax: Any, r: Result, ok: np.ndarray, units: Units, tag: str) -> None:
    """``v`` (solid) and ``u_bar`` (dashed) of every input of scenario 0 on ``ax``."""
    for i in range(r.m):
        ax.plot(r.t[ok], r.v[ok, 0, i], color="C0", lw=1.0, label=f"v{i + 1}")
        ax.plot(r.t[ok], r.u_bar[ok, 0, i], color="C3", lw=0.9, ls="--", label=f"u_bar{i + 1}")
    ax.set_ylabel(f"{tag}control effort{_br(units.control)}")
    ax.legend(loc="upper right", fontsize=7)


@styled
def plot_response_and_control(
    result: Result,
    label: str = "",
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """(A) displacements and (B) control effort ``v``, ``u_bar`` of one scenario.

    Parameters
    ----------
    result : Result
    label : str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    units = units or Units()
    r = result
    fig, axes = _grid(2, 1)
    ok = _valid(r)
    ax = axes[0, 0]
    for i in range(r.n):
        ax.plot(r.t[ok], r.x[ok, 0, i], color=f"C{i}", lw=1.1, label=f"x{i + 1}")
    ax.set_ylabel(f"(A) displacement{_br(_common([units.x(i) for i in range(r.n)]))}")
    ax.legend(loc="upper right", fontsize=7)
    _mark_divergence(ax, r)
    if label:
        ax.set_title(label, fontsize=9)
    ax = axes[1, 0]
    _control_panel(ax, r, ok, units, "(B) ")
    ax.set_xlabel("t [s]")
    return _finish(fig, title, units)


@styled
def plot_control_and_omega(
    result: Result,
    label: str = "",
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """(A) control effort ``v``, ``u_bar`` and (B) observer signal ``omega`` (Fig. 4.45).

    Parameters
    ----------
    result : Result
    label : str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    units = units or Units()
    r = result
    fig, axes = _grid(2, 1)
    ok = _valid(r)
    ax = axes[0, 0]
    _control_panel(ax, r, ok, units, "(A) ")
    _mark_divergence(ax, r)
    if label:
        ax.set_title(label, fontsize=9)
    ax = axes[1, 0]
    for i in range(r.m):
        ax.plot(r.t[ok], r.omega[ok, 0, i], color=f"C{i + 2}", lw=0.9, label=f"omega{i + 1}")
    ax.set_ylabel(f"(B) omega{_br(units.control)}")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper right", fontsize=7)
    return _finish(fig, title, units)


@styled
def plot_noise(
    t: np.ndarray,
    noise: np.ndarray,
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """Sensor-noise signals added to every displacement (top) and velocity (bottom).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Instants [s] (the noise is held between them).
    noise : ndarray, shape (T, 2n)
        Noise on ``[x; x']``.
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    units = units or Units()
    t = np.asarray(t, dtype=float)
    noise = np.asarray(noise, dtype=float)
    n = noise.shape[1] // 2
    fig, axes = _grid(2, 1)
    for row, (name, off) in enumerate((("x", 0), ("x'", n))):
        ax = axes[row, 0]
        for i in range(n):
            ax.step(t, noise[:, off + i], where="post", lw=0.7, color=f"C{i}",
                    label=f"noise on {name}{i + 1}")
        unit = _common([units.x(i) if row == 0 else units.xdot(i) for i in range(n)])
        ax.set_ylabel(f"noise{_br(unit)}")
        ax.legend(loc="upper right", fontsize=7, ncol=n)
    axes[-1, 0].set_xlabel("t [s]")
    return _finish(fig, title, units)


@styled
def plot_nyquist_pair(analyses: Sequence[Any], *, title: str = "") -> Figure:
    """Nyquist diagrams with ``-1/N(A)`` of several loops side by side (Fig. 4.40).

    Parameters
    ----------
    analyses : sequence of LimitCycleAnalysis
        E.g. the delay-free loop (the dissertation's) and the predictor loop (ERRATA E16).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    from receptance.plots.deadzone import plot_nyquist

    # one above the other: side by side they would show at half the report's width
    fig = Figure(figsize=(_WIDTH, 0.6 + 4.6 * len(analyses)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(analyses), 1))
    for ax, a in zip(axes, analyses, strict=False):
        plot_nyquist(a, ax=ax)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def _limit_cycle_amplitude(analysis: Any) -> float | None:
    stable = [lc for lc in analysis.limit_cycles if lc.stable]
    return float(stable[0].amplitude) if stable else None


@styled
def plot_limit_cycle_run(
    result: Result,
    analyses: Sequence[Any],
    analysis_labels: Sequence[str],
    *,
    units: Units | None = None,
    title: str = "",
) -> Figure:
    """(A) ``v(t)`` of an uncompensated run with the predicted amplitudes; (B) ``N(A)``.

    Like Fig. 4.41: the steady oscillation of ``v`` against the amplitude read from the
    describing function of the dead zone.

    Parameters
    ----------
    result : Result
        One scenario (dead zone, no compensation).
    analyses : sequence of LimitCycleAnalysis
        The first one's ``N(A)`` is drawn in (B); all stable amplitudes are marked in (A).
    analysis_labels : sequence of str
    units : Units, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    from receptance.plots.deadzone import plot_describing_function

    units = units or Units()
    fig = Figure(figsize=(_WIDTH, 8.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    r = result
    ok = _valid(r)
    ax1.plot(r.t[ok], r.v[ok, 0, 0], color="C0", lw=0.9, label="v (simulated)")
    for k, (a, lab) in enumerate(zip(analyses, analysis_labels, strict=True)):
        amp = _limit_cycle_amplitude(a)
        if amp is None:
            continue
        for sgn in (1, -1):
            ax1.axhline(sgn * amp, color=f"C{k + 2}", ls="--", lw=1.0,
                        label=f"DF amplitude {amp:.3g}, {lab}" if sgn > 0 else None)
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel(f"(A) control effort v{_br(units.control)}")
    ax1.legend(loc="lower right", fontsize=7)
    if analyses:
        plot_describing_function(analyses[0], ax=ax2, amplitude_unit=units.control)
        ax2.set_title(f"(B) {ax2.get_title()}", fontsize=9)
    else:
        ax2.set_axis_off()
    return _finish(fig, title, units)


def save_figure(
    fig: Figure, path: str | Path, *, formats: Sequence[str] = ("png",), dpi: int = DPI,
    aliases: Sequence[str] = (),
) -> list[Path]:
    """Write ``fig`` as ``path`` with each suffix in ``formats`` (``"png"``, ``"svg"``).

    Parameters
    ----------
    fig : Figure
    path : path-like
        File name; its suffix is replaced by each format.
    formats : sequence of str
    dpi : int
        Resolution of raster formats.
    aliases : sequence of str
        Other names (no suffix) in the same folder under which each file is also reachable
        (a hard link, a copy where links are not possible): ``fig4_07`` for
        ``initial_estimates_velocities``.

    Returns
    -------
    list of Path
        The files written, in the order of ``formats``.
    """
    out = []
    base = Path(path)
    for fmt in formats:
        if fmt not in ("png", "svg", "pdf"):
            raise ValueError(f"figure format must be png, svg or pdf, got {fmt!r}")
    base.parent.mkdir(parents=True, exist_ok=True)
    restore = envelope_lines(fig, int(np.ceil(fig.get_figwidth() * dpi)))
    try:
        for fmt in formats:
            p = base.with_suffix(f".{fmt}")
            if fmt == "png":
                _write_png(fig, p, dpi)
            else:
                fig.savefig(p, format=fmt, dpi=dpi)
            out.append(p)
    finally:
        restore()
    alias_files(out, aliases)
    return out


def alias_files(paths: Sequence[Path], aliases: Sequence[str]) -> None:
    """Each of ``paths`` also reachable as each alias (same folder and suffix, no stem):
    :func:`alias_file`."""
    for p in paths:
        for alias in aliases:
            alias_file(p, p.with_name(f"{alias}{p.suffix}"))


def envelope(x: np.ndarray, y: np.ndarray, lo: float, hi: float,
             columns: int) -> np.ndarray:
    """The indices of a line's points that draw it as its full data would at ``columns``
    pixel columns over ``[lo, hi]``: in each column the first, last, lowest and highest
    point (and every NaN, so gaps stay), in order; no peak disappears.

    Parameters
    ----------
    x : ndarray
        Non-decreasing abscissae.
    y : ndarray
        Ordinates (same length).
    lo, hi : float
        The visible range of ``x`` (points outside fall in the edge columns).
    columns : int
        Pixel columns across ``[lo, hi]``.

    Returns
    -------
    ndarray of int
        At most ``4 * columns`` indices (plus the NaNs).
    """
    n = len(x)
    col = np.clip(((x - lo) * (columns / (hi - lo))).astype(np.int64), 0, columns - 1)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    ends = np.r_[starts[1:], n] - 1
    lengths = ends - starts + 1
    with np.errstate(invalid="ignore"):
        low = np.repeat(np.fmin.reduceat(y, starts), lengths)
        high = np.repeat(np.fmax.reduceat(y, starts), lengths)
    keep = (y == low) | (y == high) | np.isnan(y)
    keep[starts] = True
    keep[ends] = True
    return np.flatnonzero(keep)


def envelope_lines(fig: Figure, columns: int) -> Callable[[], None]:
    """Thin every long line of ``fig`` to its :func:`envelope` (lines of more than four
    points per pixel column, without markers, on a linear, non-decreasing abscissa); the
    function that puts the full data back.

    A time series of 40,000 samples drawn 1,050 pixels wide keeps at most 4,200 points and
    draws the same pixels but for the antialiasing of a few edges.
    """
    saved: list[tuple[Any, Any, Any]] = []
    for ax in fig.axes:
        if ax.get_xscale() != "linear":
            continue
        lo, hi = ax.get_xlim()
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
            continue
        for line in ax.get_lines():
            plain = line.get_marker() in (None, "", "None", " ")
            if not plain or line.get_drawstyle() != "default":
                continue
            x, y = line.get_xdata(orig=True), line.get_ydata(orig=True)
            try:
                xa = np.asarray(x, dtype=float)
                ya = np.asarray(y, dtype=float)
            except (TypeError, ValueError):
                continue
            if (xa.ndim != 1 or xa.shape != ya.shape or len(xa) <= 4 * columns
                    or not np.all(np.isfinite(xa)) or np.any(np.diff(xa) < 0)):
                continue
            keep = envelope(xa, ya, lo, hi, columns)
            saved.append((line, x, y))
            line.set_data(xa[keep], ya[keep])

    def restore() -> None:
        for line, x, y in saved:
            line.set_data(x, y)

    return restore


def file_saver(out_dir: str | Path, formats: Sequence[str],
               files: list[FigureFile]) -> Callable[[Figure, str, str], None]:
    """``save(fig, key, caption)`` for a study that draws its own figures: ``fig`` written
    as ``out_dir/key`` in each format (:func:`save_figure`) and its :class:`FigureFile`
    (the first format's file) appended to ``files``."""
    out = Path(out_dir)

    def save(fig: Figure, key: str, caption: str) -> None:
        paths = save_figure(fig, out / key, formats=formats)
        files.append(FigureFile(paths[0], "", caption, key))

    return save


def alias_file(path: Path, alias: Path) -> None:
    """``alias`` names the file ``path`` too (hard link; a copy where links fail)."""
    if alias == path:
        return
    alias.unlink(missing_ok=True)
    try:
        os.link(path, alias)
    except OSError:
        shutil.copyfile(path, alias)


def _write_png(fig: Figure, path: Path, dpi: float) -> None:
    """Draw ``fig`` once (layout and pixels in one pass) and write the pixels as PNG.

    ``savefig`` draws a figure with a layout engine twice (a layout pass, then the pixels;
    measured: a sixth of the drawing time of ``receptance run``); after this draw the
    layout stays fixed (the engine is set to ``"none"``), so another format saved next is
    also drawn once, in the same layout.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave

    canvas = FigureCanvasAgg(fig)
    before = fig.dpi
    fig.dpi = dpi
    try:
        canvas.draw()
        # fast PNG compression: the default level costs a quarter of the drawing time
        imsave(path, np.asarray(canvas.buffer_rgba()), format="png", dpi=dpi,
               pil_kwargs={"compress_level": 1})
    finally:
        fig.dpi = before
    fig.set_layout_engine("none")


# ------------------------------------------------------------------ figure kinds
_TIME_SIGNALS = {"states": ("x", "xdot"), "displacements": ("x",), "velocities": ("xdot",)}


@figure_kind(*_TIME_SIGNALS)
def _draw_time(f: FigureInput) -> Figure:
    return plot_time_comparison(f.results, f.labels, signals=_TIME_SIGNALS[f.kind],
                                layout=f.layout, units=f.units, title=f.title)


@figure_kind("phase")
def _draw_phase(f: FigureInput) -> Figure:
    return plot_phase_portrait(f.results, f.labels, units=f.units, title=f.title)


@figure_kind("control")
def _draw_control(f: FigureInput) -> Figure:
    return plot_control_effort(f.results, f.labels, units=f.units, title=f.title)


@figure_kind("estimates")
def _draw_estimates(f: FigureInput) -> Figure:
    return plot_estimates(f.results, f.labels, units=f.units, title=f.title)


@figure_kind("omega")
def _draw_omega(f: FigureInput) -> Figure:
    return plot_omega(f.results, f.labels, units=f.units, title=f.title)


@figure_kind("response_control")
def _draw_response_control(f: FigureInput) -> Figure:
    return plot_response_and_control(f.results[0], f.labels[0], units=f.units, title=f.title)


@figure_kind("control_omega")
def _draw_control_omega(f: FigureInput) -> Figure:
    return plot_control_and_omega(f.results[0], f.labels[0], units=f.units, title=f.title)


@figure_kind("noise", labels_in_caption=False)
def _draw_noise(f: FigureInput) -> Figure:
    if f.noise is None:
        raise ValueError("the 'noise' figure needs the noise signals (FigureInput.noise)")
    t, noise = f.noise()
    return plot_noise(t, noise, units=f.units, title=f.title)


@figure_kind("nyquist", labels_in_caption=False)
def _draw_nyquist(f: FigureInput) -> Figure | None:
    if not f.analyses:
        return None
    return plot_nyquist_pair(list(f.analyses.values()), title=f.title)


@figure_kind("limit_cycle")
def _draw_limit_cycle(f: FigureInput) -> Figure | None:
    if not f.analyses:
        return None
    return plot_limit_cycle_run(f.results[0], list(f.analyses.values()),
                                [f"{k} loop" for k in f.analyses], units=f.units,
                                title=f.title)
