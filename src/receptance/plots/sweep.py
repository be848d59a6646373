"""Figures of sweeps: stability/performance maps, marginals, Monte-Carlo histograms.

Floor 5. Every function takes a :class:`receptance.studies.sweep.run.SweepResult`, returns a
matplotlib ``Figure`` (built without pyplot: headless, nothing global changes) and, given
``path``, saves it as PNG. :func:`sweep_figures` draws the
figures that suit a sweep and returns their paths with the JSON-ready summary (what the
HTML report embeds).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from receptance.plots.style import DPI, finish, styled

__all__ = ["histogram", "label", "marginal", "stability_map", "sweep_figures"]

_LABELS = {
    "simulation.model_error.alpha_M": r"mass error $\alpha_M$ [-]",
    "simulation.model_error.alpha_C": r"damping error $\alpha_C$ [-]",
    "simulation.model_error.alpha_K": r"stiffness error $\alpha_K$ [-]",
    "simulation.model_error.alpha_tau": r"delay error $\alpha_\tau$ [-]",
    "plant.dead_zone.right": r"right break point $b_r$ [input units]",
    "plant.dead_zone.left": r"left break point $b_l$ [input units]",
    "plant.delay": r"delay $\tau$ [s]",
    "predictor.tau_f": r"filter time constant $\tau_f$ [s]",
    "compensation.initial_right": r"initial $\hat b_r$ [input units]",
    "compensation.initial_left": r"initial $\hat b_l$ [input units]",
    "iae_x": r"IAE of $x$, $\int \sum_i |x_i|\,dt$ [m s]",
    "settling_time": "settling time (2 %) [s]",
    "growth_rate": "tail growth rate [1/s]",
    "peak_u_hat": r"peak $|\hat u|$ [input units]",
    "x_tail_max": r"max $|x|$, last 10 % [m]",
    "diverged_at": "time to diverge [s]",
    "unstable_modes": "unstable multipliers [-]",
}


def label(name: str) -> str:
    """Axis label with units for a case key or a metric column."""
    if name in _LABELS:
        return _LABELS[name]
    if name.startswith("err_right_"):
        return f"final error of $\\hat b_r$ (input {name[10:]}) [input units]"
    if name.startswith("err_left_"):
        return f"final error of $\\hat b_l$ (input {name[9:]}) [input units]"
    return name


def _save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        finish(fig)  # the file gets the finished figure (styled finishes it after return)
        fig.savefig(path, dpi=DPI)
    return fig


def _edges(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


@styled
def stability_map(
    result: Any,
    metric: str = "iae_x",
    x: str | None = None,
    y: str | None = None,
    *,
    theory: np.ndarray | None = None,
    path: str | Path | None = None,
) -> Figure:
    """Heatmap of ``metric`` over two grid keys, unstable cells hatched, boundary drawn.

    Parameters
    ----------
    result : SweepResult
        A sweep with a two-key grid.
    metric : str
        Column to colour (mean over the samples of the stable scenarios; for
        ``"unstable_modes"``, the theory evaluator's count, every cell).
    x, y : str, optional
        Grid keys for the axes (default: second grid key on x, first on y).
    theory : ndarray of bool, optional
        Predicted stability on the same grid (drawn as a dashed boundary).
    path : str or Path, optional
        Save as PNG.
    """
    keys = list(result.grid_values)
    if len(keys) != 2:
        raise ValueError(f"stability_map needs a two-key grid, this sweep has {len(keys)}")
    y = y or keys[0]
    x = x or keys[1]
    stable = result.grid("stable", "all")
    val = result.grid(metric, "mean") if metric != "stable" else stable.astype(float)
    if keys.index(y) != 0:
        stable, val = stable.T, val.T
        theory = None if theory is None else np.asarray(theory).T
    xv = np.asarray(result.grid_values[x], dtype=float)
    yv = np.asarray(result.grid_values[y], dtype=float)
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.subplots()
    # a theory sweep's count of unstable multipliers means something on unstable cells too
    shown = val if metric == "unstable_modes" else np.where(stable, val, np.nan)
    mesh = ax.pcolormesh(_edges(xv), _edges(yv), np.ma.masked_invalid(shown), shading="flat")
    fig.colorbar(mesh, ax=ax, label=label(metric))
    ax.pcolormesh(_edges(xv), _edges(yv), np.ma.masked_where(stable, np.ones_like(val)),
                  shading="flat", cmap="Greys", vmin=0, vmax=2, hatch="//", alpha=0.5)
    if 0 < stable.sum() < stable.size and min(stable.shape) > 1:
        ax.contour(xv, yv, stable.astype(float), levels=[0.5], colors="k", linewidths=1.5)
    if theory is not None and min(np.shape(theory)) > 1:
        ax.contour(xv, yv, np.asarray(theory, dtype=float), levels=[0.5], colors="r",
                   linestyles="--", linewidths=1.2)
    ax.set_xlabel(label(x))
    ax.set_ylabel(label(y))
    ax.set_title(f"{result.case_name}: {label(metric)} (hatched: unstable)", fontsize=9)
    return _save(fig, path)


@styled
def marginal(
    result: Any, key: str, metric: str = "iae_x", *, path: str | Path | None = None
) -> Figure:
    """``metric`` against one swept key (points; unstable scenarios marked ``x``)."""
    xs = np.asarray(result.column(key), dtype=float)
    ys = np.asarray(result.column(metric), dtype=float)
    stable = np.asarray(result.table.get("stable", np.ones(xs.size, bool)), dtype=bool)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(xs[stable], ys[stable], "o", ms=3, label="stable")
    if (~stable).any():
        lo = np.nanmin(ys[stable]) if stable.any() and np.isfinite(ys[stable]).any() else 0.0
        ax.plot(xs[~stable], np.full((~stable).sum(), lo), "x", color="C3", label="unstable")
    if key in result.grid_values and result.samples > 1:
        g = list(result.grid_values)
        if len(g) == 1:
            ax.plot(result.grid_values[key], result.grid(metric, "median"), "-k", lw=1,
                    label="median")
    ax.set_xlabel(label(key))
    ax.set_ylabel(label(metric))
    ax.legend(fontsize=8)
    return _save(fig, path)


@styled
def histogram(
    result: Any, metric: str = "iae_x", *, bins: int = 40, path: str | Path | None = None
) -> Figure:
    """Monte-Carlo histogram of ``metric`` over the stable scenarios."""
    ys = np.asarray(result.column(metric), dtype=float)
    stable = np.asarray(result.table.get("stable", np.ones(ys.size, bool)), dtype=bool)
    vals = ys[stable & np.isfinite(ys)]
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    if vals.size:
        ax.hist(vals, bins=bins)
    frac = stable.mean() if stable.size else float("nan")
    ax.set_title(f"{result.case_name}: {vals.size} stable scenarios ({100 * frac:.1f} %)",
                 fontsize=9)
    ax.set_xlabel(label(metric))
    ax.set_ylabel("scenarios [-]")
    return _save(fig, path)


def sweep_figures(
    result: Any, outdir: str | Path, metrics: tuple[str, ...] | None = None
) -> tuple[list[Path], dict[str, Any]]:
    """The figures that suit ``result`` (maps, marginals or histograms) and its summary.

    Parameters
    ----------
    result : SweepResult
    outdir : str or Path
        Folder for the PNG files (created if needed).
    metrics : tuple of str, optional
        Metric columns to draw; default ``("iae_x",)`` for a simulated sweep,
        ``("unstable_modes",)`` for a theory sweep (``evaluator="theory"``).

    Returns
    -------
    paths : list of Path
        PNG files written under ``outdir``.
    summary : dict
        ``result.summary()`` (JSON-ready).
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    keys = list(result.grid_values)
    if metrics is None:
        metrics = tuple(m for m in ("iae_x", "unstable_modes") if m in result.table)
    for metric in metrics:
        if metric not in result.table:
            continue
        safe = metric.replace(".", "_")
        if len(keys) == 2:
            p = outdir / f"map_{safe}.png"
            stability_map(result, metric, path=p)
            paths.append(p)
        for key in result.keys:
            p = outdir / f"marginal_{key.rsplit('.', 1)[-1]}_{safe}.png"
            marginal(result, key, metric, path=p)
            paths.append(p)
        if result.samples > 1 or not keys:
            p = outdir / f"hist_{safe}.png"
            histogram(result, metric, path=p)
            paths.append(p)
    return paths, result.summary()
