"""Figures of the delay and input-disturbance studies (issue 15).

Each function takes the numbers of a study (:mod:`receptance.studies.delay`,
:mod:`receptance.studies.disturbance`) and returns a matplotlib ``Figure`` (Agg, no
pyplot), optionally saved as PNG.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from receptance.plots.style import WIDTH, styled

__all__ = ["plot_delay_map", "plot_estimate_bias", "plot_rejection"]

_AXES = {
    "alpha_tau": r"mean delay error $\alpha_\tau$ [-]",
    "amplitude": r"delay variation amplitude $A$ [s]",
    "frequency": "delay variation frequency [Hz]",
}


_STABLE, _UNSTABLE = "#9fd89a", "#f0a08c"


def _log_edges(v: np.ndarray) -> np.ndarray:
    return np.exp(_edges(np.log(np.asarray(v, dtype=float))))


def _save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
    return fig


def _edges(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


@styled
def plot_delay_map(dmap: Any, *, path: str | Path | None = None) -> Figure:
    """A simulated stability map of the delay with its theories.

    Parameters
    ----------
    dmap : DelayMap
        From :func:`~receptance.studies.delay.delay_error_map` or
        :func:`~receptance.studies.delay.amplitude_frequency_map`.
    path : str or Path, optional
        Save as PNG.

    Returns
    -------
    Figure
        Cells: simulated stable (light) or unstable (dark, hatched). Dashed: the region the
        small-gain bound guarantees (below the curve, or left of the line). Markers: the
        exact constant-delay theory (mean-error map, ``A = 0`` row) or the frozen-delay
        check (amplitude map, bottom row).
    """
    fig = Figure(figsize=(WIDTH, 4.8))
    ax = fig.subplots()
    x, y = np.asarray(dmap.x, dtype=float), np.asarray(dmap.y, dtype=float)
    logy = dmap.y_key == "frequency" and np.all(y > 0) and y.size > 1
    ex_, ey_ = _edges(x), (_log_edges(y) if logy else _edges(y))
    ax.pcolormesh(ex_, ey_, np.where(dmap.stable, 1.0, 0.0), shading="flat",
                  cmap=ListedColormap([_UNSTABLE, _STABLE]), vmin=0.0, vmax=1.0)
    for i, j in np.argwhere(~np.asarray(dmap.stable, dtype=bool)):
        ax.add_patch(Rectangle((ex_[j], ey_[i]), ex_[j + 1] - ex_[j], ey_[i + 1] - ey_[i],
                               fill=False, hatch="//", lw=0.0, edgecolor="0.35"))
    if logy:
        ax.set_yscale("log")
    handles: list[Any] = [Patch(facecolor=_STABLE, label="simulated: stable"),
                          Patch(facecolor=_UNSTABLE, hatch="//", edgecolor="0.35",
                                label="simulated: unstable")]
    if dmap.guaranteed is not None:
        g = np.broadcast_to(np.asarray(dmap.guaranteed, dtype=float), x.shape)
        if dmap.y_key == "amplitude":
            ax.plot(x, g, "k--", lw=1.6)
        else:
            ax.axvline(float(g[0]), color="k", ls="--", lw=1.6)
        handles.append(Line2D([], [], color="k", ls="--",
                              label="small-gain bound (stable inside)"))
    if dmap.exact is not None:
        ex = np.asarray(dmap.exact, dtype=bool)
        ym = np.full(x.shape, y[0])
        ax.scatter(x[ex], ym[ex], marker="o", facecolor="white", edgecolor="k", s=36,
                   zorder=3)
        ax.scatter(x[~ex], ym[~ex], marker="x", color="k", s=36, zorder=3)
        name = ("exact constant-delay theory" if dmap.y_key == "amplitude"
                else "frozen delays all stable")
        handles += [Line2D([], [], marker="o", ls="", mfc="white", mec="k",
                           label=f"{name}: stable"),
                    Line2D([], [], marker="x", ls="", color="k", label=f"{name}: unstable")]
    ax.set_xlim(ex_[0], ex_[-1])
    ax.set_ylim(ey_[0], ey_[-1])
    ax.set_xlabel(_AXES[dmap.x_key])
    ax.set_ylabel(_AXES[dmap.y_key])
    what = {"jitter": "per-packet jitter", "sine": "sinusoidal delay"}.get(dmap.kind, dmap.kind)
    ax.set_title(f"{dmap.case}: stability under a {what} (tau = {dmap.info.get('delay', 0):g} s)")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.tight_layout()
    return _save(fig, path)


@styled
def plot_rejection(study: Any, *, path: str | Path | None = None) -> Figure:
    """Rejection ratio (RMS of ``|x|`` closed over open loop) against frequency.

    Parameters
    ----------
    study : RejectionStudy
        From :func:`~receptance.studies.disturbance.rejection_ratio`.
    path : str or Path, optional

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=(WIDTH, 4.2))
    ax = fig.subplots()
    for label, r in zip(study.designs, study.ratio, strict=True):
        ax.loglog(study.frequency, r, marker="o", ms=3.5, label=label)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("input disturbance frequency [Hz]")
    ax.set_ylabel("RMS |x| closed / open loop [-]")
    ax.set_title(f"{study.case}: input-disturbance rejection (below 1: attenuated)")
    ax.legend()
    fig.tight_layout()
    return _save(fig, path)


@styled
def plot_estimate_bias(study: Any, *, path: str | Path | None = None) -> Figure:
    """Final break-point estimates against the input disturbance's amplitude.

    Parameters
    ----------
    study : BiasStudy
        From :func:`~receptance.studies.disturbance.estimate_bias`.
    path : str or Path, optional

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=(WIDTH, 4.2))
    ax = fig.subplots()
    a = study.amplitude
    for i in range(study.right.shape[1]):
        suffix = f" (input {i + 1})" if study.right.shape[1] > 1 else ""
        line = ax.plot(a, study.right[:, i], marker="o", label=rf"$\hat b_r${suffix}")[0]
        ax.axhline(study.true_right[i], color=line.get_color(), ls=":", lw=1.0)
        line = ax.plot(a, study.left[:, i], marker="s", label=rf"$\hat b_l${suffix}")[0]
        ax.axhline(study.true_left[i], color=line.get_color(), ls=":", lw=1.0)
    ax.set_xlabel(f"input disturbance amplitude ({study.kind}) [input units]")
    ax.set_ylabel("final break-point estimate [input units]")
    ax.set_title(f"{study.case}: estimates under an input disturbance (dotted: true)")
    ax.legend()
    fig.tight_layout()
    return _save(fig, path)
