"""Figures of the dead-zone describing-function analysis (floor 5).

* :func:`plot_nyquist` -- Nyquist curve of the loop ``L`` with the locus ``-1/N(A)`` and the
  predicted limit cycles marked (like Fig. 4.40 of the dissertation).
* :func:`plot_describing_function` -- ``N(A)`` against ``A`` with the operating points
  (like Fig. 4.41 B).
* :func:`plot_limit_cycles` -- both side by side (what ``receptance analyze --plot`` draws).

Every function takes a :class:`receptance.control.nonlinear.LimitCycleAnalysis`, returns a
:class:`matplotlib.figure.Figure` and saves a PNG when ``path`` is given. Figures are built
without pyplot, so nothing global changes and they render headless.
"""

from __future__ import annotations

from os import PathLike
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from receptance.control.nonlinear import DeadZone, LimitCycleAnalysis, describing_function
from receptance.plots.style import DPI, WIDTH, finish, styled

__all__ = ["plot_describing_function", "plot_limit_cycles", "plot_nyquist"]

# label offsets (points) for successive operating points, so that close ones do not overlap
_OFFSETS = ((10, 14), (10, -62), (-150, 14), (-150, -62))


def _new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig: Figure, path: str | PathLike[str] | None) -> None:
    if path is not None:
        finish(fig)  # the file gets the finished figure (styled finishes it after return)
        fig.savefig(path, dpi=DPI, format="png")


def _view(analysis: LimitCycleAnalysis) -> float:
    """Half-width of the Nyquist view: the crossings and ``-1`` with a margin."""
    pts = [abs(lc.crossing) for lc in analysis.limit_cycles]
    pts += [abs(c) for _, c in analysis.other_crossings[:5]]
    return 1.3 * max([2.0, *pts])


@styled
def plot_nyquist(
    analysis: LimitCycleAnalysis,
    *,
    ax: Axes | None = None,
    path: str | PathLike[str] | None = None,
    xlim: tuple[float, float] | None = None,
    ylim: tuple[float, float] | None = None,
) -> Figure:
    """Nyquist curve of ``L`` with ``-1/N(A)`` and the predicted limit cycles.

    Parameters
    ----------
    analysis : LimitCycleAnalysis
        From :func:`receptance.control.nonlinear.analyze_limit_cycles` or ``predict_limit_cycles``.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    path : path-like, optional
        Save the figure as PNG.
    xlim, ylim : tuple of float, optional
        View limits; default: the crossings and the point ``-1`` with a margin.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_axes(ax, (6.4, 5.2))
    loop = analysis.loop
    w = loop.grid()
    w = w[w > 0]
    if loop.Ts is not None:
        w = w[w < np.pi / loop.Ts]
    L = loop(w)
    ok = np.isfinite(L)
    ax.plot(L.real[ok], L.imag[ok], color="C0", lw=1.4, label=r"$L(j\omega)$, $\omega > 0$")
    ax.plot(L.real[ok], -L.imag[ok], color="C0", lw=0.8, ls="--", label=r"$\omega < 0$")
    W = _view(analysis)
    x0, x1 = xlim if xlim is not None else (-W, 0.5 * W)
    y0, y1 = ylim if ylim is not None else (-0.75 * W, 0.75 * W)
    if isinstance(analysis.nonlinearity, DeadZone):
        # -1/N(A) runs along the real axis from -inf (A at the break point) to -1 (A -> inf)
        ax.plot([min(x0, -1.0) - abs(x1 - x0), -1.0], [0.0, 0.0], color="C3", lw=3.0,
                alpha=0.6, label=r"$-1/N(A)$")
        xa = 0.5 * (max(x0, -W) - 1.0)
        ax.annotate("", xy=(xa + 0.08 * W, 0.0), xytext=(xa - 0.08 * W, 0.0),
                    arrowprops={"arrowstyle": "->", "color": "C3", "lw": 1.5})
        ax.text(xa, -0.06 * W, "A increasing", color="C3", ha="center", va="top", fontsize=8)
    ax.plot([-1.0], [0.0], "k+", ms=10, mew=1.5, label="(-1, 0)")
    for i, lc in enumerate(analysis.limit_cycles):
        face = "C2" if lc.stable else "white"
        ax.plot([lc.crossing.real], [lc.crossing.imag], "o", ms=8, mec="C2", mfc=face,
                mew=1.8, zorder=5)
        kind = "stable" if lc.stable else ("unstable" if lc.stable is not None else "?")
        ax.annotate(
            f"{lc.crossing.real:.4g}\n$\\omega$ = {lc.omega:.4g} rad/s\n"
            f"A = {lc.amplitude:.4g}, N = {lc.describing_function:.4g}\n({kind})",
            xy=(lc.crossing.real, lc.crossing.imag),
            xytext=_OFFSETS[i % len(_OFFSETS)],
            textcoords="offset points",
            fontsize=8,
            bbox={"boxstyle": "round", "fc": "white", "alpha": 0.85},
        )
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(r"Re $L(j\omega)$ [-]")
    ax.set_ylabel(r"Im $L(j\omega)$ [-]")
    domain = "" if loop.Ts is None else f", Ts = {loop.Ts:g} s"
    ax.set_title(f"Nyquist diagram, {loop.name} loop{domain}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    _save(fig, path)
    return fig


@styled
def plot_describing_function(
    analysis: LimitCycleAnalysis,
    *,
    ax: Axes | None = None,
    path: str | PathLike[str] | None = None,
    amplitude_unit: str = "",
    amplitude_max: float | None = None,
) -> Figure:
    """``N(A)`` of the dead zone against ``A`` with the predicted operating points.

    Parameters
    ----------
    analysis : LimitCycleAnalysis
        Its nonlinearity must be a single-input :class:`~receptance.control.nonlinear.DeadZone`.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    path : path-like, optional
        Save the figure as PNG.
    amplitude_unit : str, optional
        Unit of ``v`` for the axis label (e.g. ``"pdl"`` in Test case IV).
    amplitude_max : float, optional
        Right end of the amplitude axis; default 3 times the largest operating amplitude.

    Returns
    -------
    matplotlib.figure.Figure
    """
    dz: Any = analysis.nonlinearity
    if not isinstance(dz, DeadZone):
        raise TypeError("plot_describing_function needs an analysis of a DeadZone")
    fig, ax = _new_axes(ax, (6.0, 4.4))
    r, l_ = float(dz.right[0]), float(dz.left[0])
    amps = [lc.amplitude for lc in analysis.limit_cycles]
    top = amplitude_max or 3.0 * max([*amps, max(r, l_, 1e-3)])
    A = np.linspace(top * 1e-4, top, 1500)
    ax.plot(A, describing_function(A, r, l_), color="C0", lw=1.6,
            label="N(A), zero-mean input" if r != l_ else "N(A), eq. (2.37)")
    for i, lc in enumerate(analysis.limit_cycles):
        face = "C2" if lc.stable else "white"
        ax.plot([lc.amplitude], [lc.describing_function], "o", ms=8, mec="C2", mfc=face,
                mew=1.8, zorder=5)
        ax.hlines(lc.describing_function, 0, lc.amplitude, colors="0.4", linestyles=":")
        ax.vlines(lc.amplitude, 0, lc.describing_function, colors="0.4", linestyles=":")
        bias = f", bias {lc.bias:.3g}" if lc.bias else ""
        ax.annotate(
            f"A = {lc.amplitude:.4g}, N = {lc.describing_function:.4g}{bias}\n"
            f"($\\omega$ = {lc.omega:.4g} rad/s)",
            xy=(lc.amplitude, lc.describing_function),
            # above and left of the point: below it the text would cross the axis (Fig. 4.41)
            xytext=(-10, 14 + 34 * i),
            textcoords="offset points",
            ha="right",
            va="bottom",
            fontsize=8,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.85},
        )
    unit = f" [{amplitude_unit}]" if amplitude_unit else ""
    ax.set_xlabel(f"amplitude A of the dead-zone input v{unit}")
    ax.set_ylabel("describing function N(A) [-]")
    ax.set_xlim(0, top)
    ax.set_ylim(0, 1.05)
    ax.set_title(f"Dead zone b_r = {r:g}, b_l = {l_:g}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    _save(fig, path)
    return fig


@styled
def plot_limit_cycles(
    analysis: LimitCycleAnalysis,
    *,
    path: str | PathLike[str] | None = None,
    amplitude_unit: str = "",
) -> Figure:
    """Nyquist diagram above ``N(A)`` (Figs. 4.40 and 4.41 B), one report column wide.

    Parameters
    ----------
    analysis : LimitCycleAnalysis
    path : path-like, optional
        Save the figure as PNG.
    amplitude_unit : str, optional
        Unit of ``v`` for the amplitude axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(WIDTH, 10.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    plot_nyquist(analysis, ax=ax1)
    if isinstance(analysis.nonlinearity, DeadZone):
        plot_describing_function(analysis, ax=ax2, amplitude_unit=amplitude_unit)
    else:
        ax2.set_axis_off()
    _save(fig, path)
    return fig
