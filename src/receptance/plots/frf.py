"""Figures of the measured path: FRF fit quality, stabilisation diagram, noise study.

Each function returns a :class:`matplotlib.figure.Figure` and draws nothing else;
save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from receptance.control.frequency import unwrapped_phase
from receptance.errors import DataError
from receptance.models.frf.data import from_receptance
from receptance.models.frf.identify import FREQ_UNITS, FRFData, ModalFit, ModalModel, NoiseStudy
from receptance.models.frf.lscf import StabilisationDiagram
from receptance.plots.style import styled

__all__ = ["plot_fit", "plot_noise_study", "plot_stabilisation"]

_YLABEL = {
    "receptance": "|H| (displacement / force)",
    "mobility": "|Y| (velocity / force)",
    "accelerance": "|A| (acceleration / force)",
}


def _labels(data: FRFData) -> list[int]:
    dofs = data.input_dofs()
    return dofs if dofs is not None else list(range(1, data.m + 1))


@styled
def plot_fit(
    fit: ModalFit | FRFData,
    model: ModalModel | None = None,
    *,
    channels: Sequence[tuple[int, int]] | None = None,
    freq_unit: str = "Hz",
    quantity: str = "receptance",
) -> Figure:
    """Measured against fitted FRFs: magnitude (log) and phase [deg] per channel.

    Parameters
    ----------
    fit : ModalFit or FRFData
        An identification result, or data (then give ``model``).
    model : ModalModel, optional
        The model to compare with (default ``fit.model``).
    channels : sequence of (i, j), optional
        0-based (response, input) pairs to draw; default all.
    freq_unit : {"Hz", "rad/s"}
    quantity : {"receptance", "mobility", "accelerance"}
        What to draw (both curves are converted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if isinstance(fit, ModalFit):
        data, mdl = fit.data, model if model is not None else fit.model
    else:
        data, mdl = fit, model
    if mdl is None:
        raise DataError("plot_fit needs a model: pass a ModalFit, or data with model=")
    x = data.omega / FREQ_UNITS[freq_unit]
    meas = data.values(quantity)
    fitted = from_receptance(mdl.frf(data.omega), data.omega, quantity)
    chans = (
        list(channels)
        if channels is not None
        else [(i, j) for j in range(data.m) for i in range(data.n)]
    )
    labels = _labels(data)
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax_mag, ax_ph = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    cycle = [f"C{k % 10}" for k in range(len(chans))]
    for (i, j), color in zip(chans, cycle, strict=True):
        name = f"H{i + 1}_{labels[j]}"
        ax_mag.semilogy(x, np.abs(meas[:, i, j]), ".", ms=2, color=color, alpha=0.4)
        ax_mag.semilogy(x, np.abs(fitted[:, i, j]), "-", lw=1.2, color=color, label=name)
        # unwrapped phase (no jumps of 360 degrees); each measured point is drawn beside the
        # model, at the model's phase plus their difference in (-180, 180]
        fit_ph = unwrapped_phase(fitted[:, i, j])
        meas_ph = fit_ph + np.degrees(np.angle(meas[:, i, j] / fitted[:, i, j]))
        ax_ph.plot(x, meas_ph, ".", ms=2, color=color, alpha=0.4)
        ax_ph.plot(x, fit_ph, "-", lw=1.2, color=color)
    for lam in mdl.poles:
        for ax in (ax_mag, ax_ph):
            ax.axvline(abs(lam) / FREQ_UNITS[freq_unit], color="0.7", lw=0.6, ls="--")
    ax_mag.set_ylabel(_YLABEL[quantity])
    ax_mag.set_title("measured (dots) and identified modal model (lines)")
    ax_mag.legend(fontsize="small", ncols=max(1, math.ceil(len(chans) / 5)))
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.yaxis.set_major_locator(MaxNLocator(nbins=7, steps=[1, 4.5, 9]))
    ax_ph.set_xlabel(f"frequency [{freq_unit}]")
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    return fig


@styled
def plot_stabilisation(
    diagram: StabilisationDiagram | ModalFit,
    data: FRFData | None = None,
    *,
    freq_unit: str = "Hz",
) -> Figure:
    """Stabilisation diagram: poles of every pLSCF order, the chosen modes, the FRF sum.

    Parameters
    ----------
    diagram : StabilisationDiagram or ModalFit
    data : FRFData, optional
        Draws ``sum |H_ij|`` behind the poles (taken from a ``ModalFit``).
    freq_unit : {"Hz", "rad/s"}

    Returns
    -------
    matplotlib.figure.Figure
    """
    kept = None
    if isinstance(diagram, ModalFit):
        data = data if data is not None else diagram.data
        kept = np.asarray(diagram.model.poles)
        diagram = diagram.stabilisation
    scale = FREQ_UNITS[freq_unit]
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    new_x, new_y, st_x, st_y = [], [], [], []
    for p, lam, st in zip(diagram.orders, diagram.poles, diagram.stable, strict=True):
        f = np.abs(lam) / scale
        new_x += list(f[~st])
        new_y += [p] * int((~st).sum())
        st_x += list(f[st])
        st_y += [p] * int(st.sum())
    ax.plot(new_x, new_y, "x", ms=4, color="0.6", label="physical pole, not stable")
    ax.plot(st_x, st_y, "o", ms=4, mfc="none", color="C0", label="stable (frequency, damping)")
    chosen = diagram.modes if kept is None else kept
    for k, lam in enumerate(chosen):
        ax.axvline(
            abs(lam) / scale, color="C3", lw=1, ls="--", label="chosen mode" if k == 0 else None
        )
    if kept is not None:
        # candidates of the diagram that identify rejected (they fit noise)
        rejected = [c for c in diagram.modes
                    if kept.size == 0 or np.min(np.abs(kept - c) / abs(c)) > 0.05]
        for k, lam in enumerate(rejected):
            ax.axvline(abs(lam) / scale, color="0.5", lw=0.8, ls=":",
                       label="candidate rejected (noise)" if k == 0 else None)
    ax.set_xlabel(f"natural frequency [{freq_unit}]")
    ax.set_ylabel("pLSCF model order")
    ax.set_xlim(diagram.omega_band[0] / scale, diagram.omega_band[1] / scale)
    if data is not None:
        ax2 = ax.twinx()
        ax2.semilogy(
            data.omega / scale, np.sum(np.abs(data.H), axis=(1, 2)), color="k", lw=0.8, alpha=0.6
        )
        ax2.set_ylabel("sum of |H_ij|")
    ax.legend(
        loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=3, fontsize="small", frameon=False
    )
    persist = diagram.settings.get("persistence", 0)
    fig.suptitle(
        f"stabilisation diagram: a mode is stable in >= {persist:.0%} of the orders "
        "after it appears",
        fontsize="medium",
    )
    return fig


@styled
def plot_noise_study(study: NoiseStudy, *, limit: float | None = 0.02) -> Figure:
    """Errors against noise level (log-log): median over trials (line) and worst (marks).

    Parameters
    ----------
    study : NoiseStudy
    limit : float, optional
        A horizontal reference line (fraction, default 2 %); None for none.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(6, 4.5), layout="constrained")
    ax = fig.subplots()
    x = 100 * study.noise
    series: list[tuple[str, Any]] = [("identified poles", study.pole_error)]
    if study.assigned_error is not None:
        series.append(("assigned poles (true plant)", study.assigned_error))
    if study.spillover_error is not None:
        series.append(("kept poles (true plant)", study.spillover_error))
    for k, (name, err) in enumerate(series):
        e = 100 * np.maximum(np.asarray(err), 1e-12)
        ax.loglog(x, np.median(e, axis=1), "-o", color=f"C{k}", label=f"{name}, median")
        ax.loglog(x, e.max(axis=1), "v", color=f"C{k}", mfc="none", label=f"{name}, worst")
    if limit is not None:
        ax.axhline(100 * limit, color="k", ls=":", lw=1, label=f"{100 * limit:g} %")
    ax.set_xlabel("relative FRF noise [%]")
    ax.set_ylabel("relative pole error [%]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(f"{study.pole_error.shape[1]} noise realisations per level")
    return fig
