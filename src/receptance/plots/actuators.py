"""Figures of issue 14: actuator-chain limit cycles, predicted beside simulated (floor 5).

- :func:`plot_chain_limit_cycles` -- one row per chain of
  :func:`receptance.studies.actuators.limit_cycle_study`: the harmonic-balance plane
  (``L(j omega)`` and ``-1/N(A)``, the solutions marked) and the simulated ``v(t)`` with the
  predicted first-harmonic amplitude;
- :func:`plot_describing_functions` -- ``|N|`` and the phase of ``N`` against ``A``;
- :func:`plot_chain_sweep` -- predicted and simulated amplitude and frequency against a swept
  actuator parameter.

Importing this module registers the study-figure kinds ``"actuator_limit_cycle"`` (the
case's chain: harmonic balance beside each scenario's simulated ``v``) and
``"actuator_describing_function"`` (:mod:`receptance.plots.registry`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from receptance.plots.registry import FigureInput, figure_kind
from receptance.plots.style import styled

__all__ = ["plot_chain_limit_cycles", "plot_chain_sweep", "plot_describing_functions"]


def plot_chain_limit_cycles(rows: Sequence[dict[str, Any]], *, title: str = "",
                            window: float = 20.0) -> Figure:
    """Predicted against simulated limit cycles of ``v``, one row of panels per chain.

    Parameters
    ----------
    rows : sequence of dict
        From :func:`~receptance.studies.actuators.limit_cycle_study`.
    title : str, optional
    window : float, optional
        Seconds of the simulated tail shown [s].

    Returns
    -------
    matplotlib.figure.Figure
    """
    from receptance.control.nonlinear.chains import ActuatorChain

    fig = Figure(figsize=(11.0, 3.2 * max(1, len(rows))), layout="constrained")
    axes = fig.subplots(max(1, len(rows)), 2, squeeze=False)
    for (ax_n, ax_t), row in zip(axes, rows, strict=False):
        chain: ActuatorChain = row["chain"]
        best = row["best"]
        pred = row["predicted"]
        # the plane of harmonic balance, around the solutions
        thr = chain.threshold()
        lo = max(thr if np.isfinite(thr) else 1.0, 1e-6) * 1.001
        A = lo + np.geomspace(1e-4 * lo, 50.0 * max(lo, 1.0), 400)
        with np.errstate(divide="ignore", invalid="ignore"):
            N = np.array([complex(np.squeeze(chain.harmonics(a).N)) for a in A])
            C = np.where(np.abs(N) > 1e-12, -1.0 / N, np.nan)
        wmax = 3.0 * max([c.omega for c in pred] + [1.0])
        loop = row.get("loop_object")
        if loop is not None:
            w = np.linspace(1e-3, wmax, 3000)
            if loop.is_discrete:
                w = w[w < np.pi / loop.Ts]
            Lw = loop(w)
            ax_n.plot(Lw.real, Lw.imag, lw=1.0, label=r"$L(j\omega)$")
        ax_n.plot(C.real, C.imag, lw=1.5, ls="--", label=r"$-1/N(A)$")
        for c in pred:
            z = -1.0 / complex(c.describing_function)
            ax_n.plot(z.real, z.imag, "o" if c.stable else "x", color="k", ms=6,
                      mfc="none" if not c.stable else "k")
        if pred:
            zs = np.array([-1.0 / complex(c.describing_function) for c in pred])
            span = max(2.0, 1.5 * float(np.max(np.abs(zs))))
            ax_n.set_xlim(-span, 0.5 * span)
            ax_n.set_ylim(-span, 0.5 * span)
        ax_n.axhline(0.0, color="0.7", lw=0.5)
        ax_n.axvline(0.0, color="0.7", lw=0.5)
        ax_n.set_xlabel("Re (dimensionless)")
        ax_n.set_ylabel("Im (dimensionless)")
        ax_n.set_title(f"{row['label']}: harmonic balance ({row['loop']} loop)", fontsize=9)
        ax_n.legend(fontsize=7, loc="lower left")
        # the simulated tail
        t, v = np.asarray(row["t"]), np.asarray(row["v"])
        sel = t >= t[-1] - window
        ax_t.plot(t[sel], v[sel], lw=1.0, label="simulated v")
        meas = row["simulated"]
        if best is not None:
            for s in (1, -1):
                ax_t.axhline(best.bias + s * best.amplitude, color="k", ls="--", lw=0.8,
                             label="predicted +-A" if s == 1 else None)
            ax_t.set_title(
                f"predicted A = {best.amplitude:.3g}, w = {best.omega:.3g} rad/s; simulated "
                f"A1 = {meas['first_harmonic']:.3g}, w = {meas['omega']:.3g} rad/s", fontsize=8)
        else:
            ax_t.set_title("no stable limit cycle predicted", fontsize=9)
        ax_t.set_xlabel("time t (s)")
        ax_t.set_ylabel("virtual control v (input units)")
        ax_t.legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title)
    return fig


def plot_describing_functions(chains: dict[str, Any], A: Any = None, *,
                              title: str = "") -> Figure:
    """Magnitude and phase of the describing function of each chain against ``A``.

    Parameters
    ----------
    chains : dict
        Label -> :class:`~receptance.control.nonlinear.chains.ActuatorChain`.
    A : array_like, optional
        Amplitudes (default: 0.01 to 20, geometric).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    A = np.geomspace(1e-2, 20.0, 400) if A is None else np.asarray(A, dtype=float)
    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    ax_m, ax_p = fig.subplots(1, 2)
    for label, chain in chains.items():
        N = np.array([complex(np.squeeze(chain.harmonics(a).N)) for a in A])
        ax_m.semilogx(A, np.abs(N), label=label)
        with np.errstate(invalid="ignore"):
            ax_p.semilogx(A, np.where(np.abs(N) > 0, np.degrees(np.angle(N)), np.nan),
                          label=label)
    ax_m.set_xlabel("input amplitude A (input units)")
    ax_m.set_ylabel("|N(A)| (dimensionless)")
    ax_p.set_xlabel("input amplitude A (input units)")
    ax_p.set_ylabel("phase of N(A) (deg)")
    ax_m.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def plot_chain_sweep(rows: Sequence[dict[str, Any]], x: Any, xlabel: str, *,
                     title: str = "") -> Figure:
    """Predicted (lines) and simulated (markers) limit cycles against a swept parameter.

    Parameters
    ----------
    rows : sequence of dict
        From :func:`~receptance.studies.actuators.limit_cycle_study`, one per value.
    x : array_like
        The swept values, one per row.
    xlabel : str
        Axis label with its unit.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    x = np.asarray(x, dtype=float)
    nan = float("nan")
    pa = np.array([r["best"].amplitude if r["best"] is not None else nan for r in rows])
    pw = np.array([r["best"].omega if r["best"] is not None else nan for r in rows])
    sa = np.array([r["simulated"]["first_harmonic"] for r in rows])
    sw = np.array([r["simulated"]["omega"] for r in rows])
    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    ax_a, ax_w = fig.subplots(1, 2)
    ax_a.plot(x, pa, "-", label="harmonic balance")
    ax_a.plot(x, sa, "o", mfc="none", label="simulated (first harmonic)")
    ax_w.plot(x, pw, "-", label="harmonic balance")
    ax_w.plot(x, sw, "o", mfc="none", label="simulated")
    ax_a.set_xlabel(xlabel)
    ax_w.set_xlabel(xlabel)
    ax_a.set_ylabel("amplitude of v (input units)")
    ax_w.set_ylabel("frequency (rad/s)")
    ax_a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


@figure_kind("actuator_limit_cycle")  # not styled: its panel titles are sized for the default
def _draw_actuator_cycle(f: FigureInput) -> Figure | None:
    """The case's chain: harmonic balance beside each scenario's simulated ``v``."""
    if f.actuator is None or not f.results:
        return None
    from receptance.studies.actuators import measure_cycle

    a = f.actuator()
    pred, i = a["prediction"], a["input"]
    rows = []
    for r, label in zip(f.results, f.labels, strict=True):
        t, v = np.asarray(r.t), np.asarray(r.v)[:, 0, i]
        meas = measure_cycle(t, v, 0.5 * float(t[-1]))  # the second half: the settled cycle
        stable = pred.stable
        best = None
        if stable:
            best = (min(stable, key=lambda c: abs(c.omega - meas["omega"]))
                    if np.isfinite(meas["omega"]) else stable[0])
        rows.append({"label": label, "chain": a["chain"], "predicted": pred.limit_cycles,
                     "best": best, "simulated": meas, "t": t, "v": v,
                     "loop": pred.loop.name, "loop_object": pred.loop})
    return plot_chain_limit_cycles(rows, title=f.title)


@figure_kind("actuator_describing_function", labels_in_caption=False)
@styled
def _draw_actuator_df(f: FigureInput) -> Figure | None:
    """The describing function of the case's chain beside its dead zone's alone."""
    if f.actuator is None:
        return None
    from receptance.control.nonlinear.chains import ActuatorChain

    chain = f.actuator()["chain"]
    chains = {"the case's chain": chain}
    if chain.dead_zone is not None and (chain.saturation is not None
                                        or chain.backlash is not None):
        chains["its dead zone alone"] = ActuatorChain(dead_zone=chain.dead_zone)
    return plot_describing_functions(chains, title=f.title)
