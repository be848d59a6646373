"""Figures of the delay and input-disturbance studies (issue 15).

Each function takes the numbers of a study (:mod:`receptance.studies.delay`,
:mod:`receptance.studies.disturbance`) and returns a matplotlib ``Figure`` (Agg, no
pyplot), optionally saved as PNG.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from receptance.plots.study import file_saver
from receptance.plots.style import WIDTH, styled
from receptance.studies.runner import FigureFile, StudyResult

__all__ = ["plot_delay_map", "plot_estimate_bias", "plot_rejection", "robustness_study", "MapStudy"]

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


@dataclass
class MapStudy(StudyResult):
    """A study of maps, not scenarios (:func:`robustness_study`): computed findings."""

    lines: list[str] = field(default_factory=list)

    def findings(self) -> list[str]:
        """The computed sentences."""
        return list(self.lines)


def _applies(case: Any) -> bool:
    """One input, a delay and a predictor: the robustness theory's loop."""
    return (case.system.m == 1 and case.delay > 0
            and case.predictor.kind in ("continuous", "discrete"))


def _slower_filter(case: Any) -> tuple[str, dict[str, Any]]:
    p = case.predictor
    if p.kind == "continuous":
        return f"tau_f = {4 * float(p.tau_f):g} s (4x)", {"predictor.tau_f": 4 * float(p.tau_f)}
    a = float(p.a) ** 0.25  # the filter's time constant 4x
    return f"a = {a:.4g} (time constant 4x)", {"predictor.a": a}


def robustness_study(case: Any, out_dir: str | Path,
                     formats: tuple[str, ...] = ("png",)) -> Any:
    """Issue 15's studies of ``case`` for the report, computed and drawn.

    A stability map over the mean delay error x the jitter amplitude with both theories
    (:func:`~receptance.studies.delay.delay_error_map`), the input-disturbance rejection
    of the case's filter and of a 4x slower one
    (:func:`~receptance.studies.disturbance.rejection_ratio`) and, with a dead zone and an
    estimating compensation, the estimates' bias under a step input disturbance
    (:func:`~receptance.studies.disturbance.estimate_bias`).

    Parameters
    ----------
    case : Case
    out_dir : str or Path
        The case's figure folder.
    formats : tuple of str
        Figure formats (the first is the report's).

    Returns
    -------
    StudyResult or None
        Named ``"delay_disturbance"``, no scenarios, its findings computed; None where the
        studies do not apply (several inputs, no delay, or no predictor).
    """
    import time

    from receptance.studies import delay as sd
    from receptance.studies import disturbance as sdi

    if not _applies(case):
        return None
    t0 = time.perf_counter()
    Ts = float(sd.linear_loop(sd.linear_case(case)).Ts)
    lines: list[str] = []
    files: list[FigureFile] = []
    save = file_saver(out_dir, formats, files)

    alpha = np.round(np.linspace(-0.2, 0.2, 9), 10)
    amp = Ts * np.array([0.0, 1.0, 2.0, 4.0, 8.0])
    m = sd.delay_error_map(case, alpha, amp, t_final=150.0)
    save(plot_delay_map(m), "delay_map",
         "Stability over the mean delay error and the jitter amplitude (150 s runs, seed 1), "
         "with the exact constant-delay theory and the small-gain guarantee.")
    ok = alpha[m.exact] if m.exact is not None else alpha[m.stable[0]]
    lines.append(f"constant delay error: stable for {ok.min():+g} <= alpha_tau <= "
                 f"{ok.max():+g} on the grid; simulated row agrees with the exact theory in "
                 f"{alpha.size - m.exact_disagreement()} of {alpha.size} cells")
    g0 = float(m.guaranteed[alpha.size // 2])
    lines.append(f"jitter: the small-gain bound guarantees A = {g0:.3g} s at alpha_tau = 0; "
                 f"simulated instability inside the guaranteed region: {m.violations()} cells")
    fn = float(np.min(np.abs(case.system.poles))) / (2 * np.pi)
    label, slower = _slower_filter(case)
    r = sdi.rejection_ratio(case, np.geomspace(fn / 4, 4 * fn, 6),
                            {"as designed": {}, label: slower})
    save(plot_rejection(r), "disturbance_rejection",
         "Input-disturbance rejection (RMS |x| closed over open loop, sinusoidal force "
         "through the actuator) for the case's filter and a 4x slower one.")
    for d, row in zip(r.designs, r.ratio, strict=True):
        lines.append(f"rejection ({d}): RMS ratio {np.min(row):.3g} to {np.max(row):.3g} "
                     f"over {r.frequency[0]:.3g}-{r.frequency[-1]:.3g} Hz")
    dz = case.plant.dead_zone
    if dz is not None and case.compensation.kind in ("uio", "reference15"):
        A = float(np.min(dz.right)) * np.array([0.0, 0.25, 0.5, 1.0])
        b = sdi.estimate_bias(case, A)
        save(plot_estimate_bias(b), "disturbance_bias",
             "Final break-point estimates against a step input disturbance's amplitude.")
        lines.append("estimates under a step input disturbance of "
                     f"{A[-1]:.3g}: bias b_r {b.bias[0, -1, 0]:+.3g}, "
                     f"b_l {b.bias[1, -1, 0]:+.3g} (none: {b.bias[0, 0, 0]:+.2g}, "
                     f"{b.bias[1, 0, 0]:+.2g})")
    return MapStudy(case.name, "delay_disturbance",
                     "Robustness to the true delay, input-disturbance rejection (issue 15)",
                     "", [], files, {}, 150.0, False, time.perf_counter() - t0, lines)

