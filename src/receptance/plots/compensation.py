"""Figures of issue 14's compensation: handled against unhandled loops, tracking (floor 5).

- :func:`plot_compensation` -- the runs of
  :func:`receptance.studies.compensation.saturation_study` or
  :func:`~receptance.studies.compensation.backlash_study` side by side: ``x_1``, ``v`` and
  ``u_bar`` over time, and the break-point estimates against the truth (the final adapted
  limits or widths in the legend);
- :func:`plot_tracking_map` -- RMS error of the break-point estimate and its lag against
  the drift frequency, one line per law, from
  :func:`~receptance.studies.compensation.tracking_map`;
- :func:`compensation_report` -- the three, computed and drawn, as a report study of Test
  case I (``receptance run``'s full run).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from receptance.plots.study import file_saver
from receptance.plots.style import styled
from receptance.studies.runner import FigureFile, StudyResult

__all__ = ["CompensationReport", "compensation_report", "plot_compensation",
           "plot_tracking_map"]


def _final_note(kind: str, final: dict[str, float]) -> str:
    if kind == "saturation" and "upper" in final and abs(final["upper"]) < 1e300:
        return f"limits {final['upper']:.4f}, {final['lower']:.4f}"
    if kind == "backlash" and "width_right" in final:
        return f"widths {final['width_right']:.4f}, {final['width_left']:.4f}"
    return "no saturation handling"


@styled
def plot_compensation(study: Any, *, title: str = "", unit: str = "N",
                      x_unit: str = "m") -> Figure:
    """Handled against unhandled runs of one actuator block, one row per run.

    Parameters
    ----------
    study : CompensationStudy
        From :func:`~receptance.studies.compensation.saturation_study` or
        :func:`~receptance.studies.compensation.backlash_study`.
    title : str, optional
    unit, x_unit : str, optional
        Units of the control signals and of ``x_1`` (axis labels).

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = list(study.runs)
    k = max(1, len(runs))
    fig = Figure(figsize=(12.0, 2.7 * k + 1.0), layout="constrained")
    axes = fig.subplots(k, 3, squeeze=False, sharex=True)
    truth = study.truth
    for j, run in enumerate(runs):
        ax_x, ax_u, ax_b = axes[j]
        ax_x.plot(run.t, run.x1, lw=0.8)
        ax_x.set_title(run.label, fontsize=9, loc="left")
        ax_x.text(0.98, 0.95, f"tail |x1| {run.tail:.2g} {x_unit}", transform=ax_x.transAxes,
                  ha="right", va="top", fontsize=8)
        ax_x.set_ylabel(f"x1 [{x_unit}]")
        ax_u.plot(run.t, run.v, lw=0.8, label="v")
        ax_u.plot(run.t, run.u_bar, lw=0.8, alpha=0.7, label="u_bar (to the actuator)")
        if study.kind == "saturation":
            for lim in (truth["upper"], truth["lower"]):
                ax_u.axhline(lim, color="k", ls=":", lw=0.8)
        ax_u.set_ylabel(f"command [{unit}]")
        ax_b.plot(run.t, run.right, lw=1.0, label="b_r estimate")
        ax_b.plot(run.t, run.left, lw=1.0, label="b_l estimate")
        ax_b.axhline(truth["right"], color="C0", ls="--", lw=0.8, label="b_r true")
        ax_b.axhline(truth["left"], color="C1", ls="--", lw=0.8, label="b_l true")
        ax_b.set_ylabel(f"break point [{unit}]")
        ax_b.set_title(_final_note(study.kind, run.final), fontsize=9)
        if j == 0:  # one legend for every row, under the panels
            handles = ax_u.get_lines()[:2] + ax_b.get_lines()[:4]
            fig.legend(handles, [h.get_label() for h in handles], loc="outside lower center",
                       ncol=6, fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title or f"{study.case}: {study.kind}, compensated against not")
    return fig


@styled
def plot_tracking_map(tmap: Any, *, title: str = "", unit: str = "N") -> Figure:
    """RMS error and lag of the right break-point estimate against the drift frequency.

    Parameters
    ----------
    tmap : TrackingMap
        From :func:`~receptance.studies.compensation.tracking_map`.
    title : str, optional
    unit : str, optional
        Unit of the break points.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax_e, ax_l = fig.subplots(1, 2)
    f = np.asarray(tmap.frequencies)
    for i, law in enumerate(tmap.laws):
        ax_e.plot(f, tmap.rms[i], "o-", label=law)
        ax_l.plot(f, tmap.lag[i], "o-", label=law)
    for ax in (ax_e, ax_l):
        ax.set_xscale("log")
        ax.set_xticks(f, [f"{x:g}" for x in f])
        ax.minorticks_off()
    ax_e.axhline(tmap.amplitude, color="k", ls=":", lw=0.8, label="drift amplitude")
    ax_e.set_xlabel("drift frequency [Hz]")
    ax_e.set_ylabel(f"RMS error of b_r estimate [{unit}]")
    ax_e.set_title(f"after t = {tmap.t_from:g} s", fontsize=9)
    ax_e.legend(fontsize=7)
    ax_l.set_xlabel("drift frequency [Hz]")
    ax_l.set_ylabel("lag of the estimate [s]")
    ax_l.set_title("lag of the first harmonic\n(missing: below a tenth of the drift)",
                   fontsize=9)
    ax_l.legend(fontsize=7)
    fig.suptitle(title or f"{tmap.case}: tracking a drifting dead zone")
    return fig


@dataclass
class CompensationReport(StudyResult):
    """The compensation studies as a report study (:func:`compensation_report`)."""

    lines: list[str] = field(default_factory=list)

    def findings(self) -> list[str]:
        """The computed sentences."""
        return list(self.lines)


def compensation_report(case: Any, out_dir: str | Path,
                        formats: tuple[str, ...] = ("png",)) -> CompensationReport | None:
    """Issue 14's compensated loops for the report: computed, drawn, findings written.

    The saturation handling, the backlash inverse and the tracking law on Test case I at
    docs/nonlinearities.md's settings (300 s runs; a few seconds in all).

    Parameters
    ----------
    case : Case
        Only the built-in Test case I gets the study (its settings are that case's).
    out_dir : str or Path
        The case's figure folder.
    formats : tuple of str
        Figure formats (the first is the report's).

    Returns
    -------
    CompensationReport or None
        Named ``"compensation"``; None for any other case.
    """
    import time

    from receptance.studies import compensation as sc
    from receptance.studies.units import is_builtin

    if not (is_builtin(case) and case.name == "case1"):
        return None
    t0 = time.perf_counter()
    files: list[FigureFile] = []
    lines: list[str] = []
    save = file_saver(out_dir, formats, files)

    sat = sc.saturation_study()
    save(plot_compensation(sat, title="saturation +-0.15 N after the dead zone"),
         "compensation_saturation",
         "our addition (issue 14): a +-0.15 N actuator after the dead zone 0.9 / 0.75 N; the "
         "UIO alone, saturation handling with the true limits, and with limits adapted from "
         "+-1 N (K = 1/s)")
    un, ad = sat.run("unhandled"), sat.run("adapted")
    lines.append(f"saturation unhandled: b_r estimate {un.final['right']:.3g} (true 0.9), "
                 f"tail |x1| {un.tail:.2g} m; handled, limits adapted from +-1: "
                 f"{ad.final['upper']:.4f} / {ad.final['lower']:.4f}, estimates "
                 f"{ad.final['right']:.4f} / {ad.final['left']:.4f}, tail {ad.tail:.2g} m")
    bl = sc.backlash_study()
    save(plot_compensation(bl, title="backlash 0.3 / 0.3 N after the dead zone"),
         "compensation_backlash",
         "our addition (issue 14): a play of 0.3 N after the dead zone; no inverse, the exact "
         "inverse, widths adapted from 0 (K = 0.5/s), and the exact inverse with the dead "
         "zone adapted")
    no, ba = bl.run("no inverse"), bl.run("adapted")
    lines.append(f"backlash: tail |x1| {no.tail:.2g} m without the inverse, "
                 f"{bl.run('exact').tail:.2g} m with it; widths adapted to "
                 f"{ba.final['width_right']:.4f} / {ba.final['width_left']:.4f}")
    m = sc.tracking_map(noise=1e-6)
    save(plot_tracking_map(m, title="tracking a sinusoidally drifting dead zone"),
         "compensation_tracking",
         "our addition (issue 14): RMS error and lag of the b_r estimate against the drift "
         "frequency (b_r = 0.9 + 0.3 sin), square-wave excitation 0.5 N at 0.05 Hz")
    for i, law in enumerate(m.laws):
        noise = ("" if m.noise_rms is None
                 else f"; constant dead zone with noise {m.noise_rms[i]:.2g}")
        lines.append(f"tracking ({law}): RMS error "
                     + ", ".join(f"{e:.3f} at {f:g} Hz" for f, e in zip(m.frequencies, m.rms[i],
                                                                       strict=True))
                     + noise)
    return CompensationReport(case.name, "compensation",
                              "Beyond the dissertation: saturation, backlash and a drifting "
                              "dead zone, compensated (issue 14)",
                              "", [], files, {}, 300.0, False, time.perf_counter() - t0, lines)
