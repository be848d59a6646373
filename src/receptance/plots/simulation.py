"""Figures and files of a closed-loop run (floor 5).

:func:`plot_result` draws the signal groups of a run as panels of one figure (what
:meth:`Result.plot <receptance.simulation.result.Result.plot>` returns); :func:`plot_run`
draws one figure per signal group of a :class:`~receptance.simulation.result.Result`
(displacements, velocities, ``v`` against ``u_bar``, estimates, ``omega``);
:func:`save_run` writes the arrays (``run.npz``), the metrics (``metrics.json``) and the
PNG figures into a folder (what ``receptance simulate CASE --out DIR`` writes).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from receptance.plots.style import DPI, styled
from receptance.simulation.result import Result

__all__ = ["FIGURES", "SIGNALS", "plot_result", "plot_run", "save_run"]

#: Figure names written by :func:`save_run` (``<name>.png``).
FIGURES = ("displacements", "velocities", "control", "estimates", "omega")

#: Signal groups :func:`plot_result` can draw, one panel each (name -> panel title).
SIGNALS = {
    "x": "displacements",
    "xdot": "velocities",
    "control": "virtual control v (solid) and dead-zone output u_bar (dashed)",
    "u_hat": "command before the dead zone u_hat",
    "estimates": "break-point estimates (dotted: true values)",
    "omega": "observer signal omega",
}


def _axes(title: str, ylabel: str) -> tuple[Any, Any]:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 3.6), layout="constrained")
    ax.set_title(title)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _unit_label(quantity: str, units: list[str]) -> str:
    """``"displacement [m]"`` when every channel shares a unit, else the unit goes in the legend."""
    return f"{quantity} [{units[0]}]" if len(set(units)) == 1 else f"{quantity} (units in legend)"


def _scenarios(result: Result, scenario: int | Sequence[int] | None) -> list[int]:
    if scenario is None:
        return list(range(result.batch))
    chosen = [int(scenario)] if np.ndim(scenario) == 0 else [int(b) for b in scenario]  # type: ignore[arg-type]
    for b in chosen:
        if not -result.batch <= b < result.batch:
            raise IndexError(f"scenario {b} out of range for a batch of {result.batch}")
    return [b % result.batch for b in chosen]


@styled
def plot_result(
    result: Result,
    signals: Sequence[str] = ("x", "xdot", "control"),
    *,
    scenario: int | Sequence[int] | None = 0,
    dof_units: Sequence[str] | None = None,
    input_units: Sequence[str] | None = None,
    title: str = "",
) -> Figure:
    """Signal groups of a run as panels of one figure, time on a shared axis.

    Built without pyplot: nothing global changes, the figure renders headless, and
    ``fig.savefig(path)`` writes it.

    Parameters
    ----------
    result : Result
    signals : sequence of str
        Panels from top to bottom, each a key of :data:`SIGNALS`: ``"x"``, ``"xdot"``,
        ``"control"`` (``v`` and ``u_bar``), ``"u_hat"``, ``"estimates"`` (with the true
        break points dotted), ``"omega"``.
    scenario : int, sequence of int or None
        Scenario(s) of the batch to draw (None: all). Several scenarios are told apart by
        colour, the channels by line style.
    dof_units, input_units : sequence of str, optional
        Unit of each displacement and each input (default SI: ``m`` and ``N``).
    title : str
        Figure title (default: ``result.info["case"]`` when present).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        An unknown signal group, or none.
    IndexError
        A scenario outside the batch.
    """
    r = result
    signals = list(signals)
    unknown = [s for s in signals if s not in SIGNALS]
    if unknown or not signals:
        raise ValueError(f"signals must be among {', '.join(SIGNALS)}; got {signals!r}")
    chosen = _scenarios(r, scenario)
    du = list(dof_units) if dof_units else ["m"] * r.n
    iu = list(input_units) if input_units else ["N"] * r.m
    vu = [f"{u}/s" for u in du]
    fig = Figure(figsize=(7.4, 0.8 + 2.4 * len(signals)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0])
    many = len(chosen) > 1
    styles = ("-", "--", "-.", ":")

    def style(k: int, i: int, dashed: bool = False) -> dict[str, Any]:
        if many:
            return {"color": f"C{k}", "ls": "--" if dashed else styles[i % len(styles)]}
        return {"color": f"C{i}", "ls": "--" if dashed else "-"}

    def tag(b: int) -> str:
        return f" (scenario {b})" if many else ""

    for ax, sig in zip(axes, signals, strict=True):
        for k, b in enumerate(chosen):
            if sig in ("x", "xdot"):
                arr, name = (r.x, "x") if sig == "x" else (r.xdot, "x'")
                for i in range(r.n):
                    ax.plot(r.t, arr[:, b, i], lw=1.1, label=f"{name}{i + 1}{tag(b)}",
                            **style(k, i))
            elif sig in ("control", "u_hat", "omega"):
                for i in range(r.m):
                    if sig == "control":
                        ax.plot(r.t, r.v[:, b, i], lw=1.1, label=f"v{i + 1}{tag(b)}",
                                **style(k, i))
                        ax.plot(r.t, r.u_bar[:, b, i], lw=0.9, label=f"u_bar{i + 1}{tag(b)}",
                                **style(k, i, dashed=True))
                    else:
                        arr = r.u_hat if sig == "u_hat" else r.omega
                        ax.plot(r.t, arr[:, b, i], lw=1.0, label=f"{sig}{i + 1}{tag(b)}",
                                **style(k, i))
            else:  # estimates
                for i in range(r.m):
                    ax.plot(r.t, r.right[:, b, i], lw=1.2, label=f"b_r{i + 1}{tag(b)}",
                            **style(k, i))
                    ax.plot(r.t, r.left[:, b, i], lw=1.2,
                            label=f"b_l{i + 1} (magnitude){tag(b)}", **style(k, i, dashed=True))
                    for val in (r.true_right[b, i], r.true_left[b, i]):
                        ax.axhline(val, color="k", lw=0.6, ls=":")
            if r.diverged[b]:
                ax.axvline(r.diverged_at[b], color="red", lw=0.8, ls=":")
        quantity = {"x": ("displacement", du), "xdot": ("velocity", vu),
                    "control": ("input", iu), "u_hat": ("u_hat", iu),
                    "estimates": ("break point", iu), "omega": ("omega", iu)}[sig]
        ax.set_ylabel(_unit_label(*quantity))
        ax.set_title(SIGNALS[sig], fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncols=2 if many else 1)
    diverged = [b for b in chosen if r.diverged[b]]
    if diverged:
        when = ", ".join(f"{r.diverged_at[b]:.4g} s" for b in diverged)
        axes[0].annotate(f"diverged at t = {when}", (0.02, 0.9), xycoords="axes fraction",
                         color="red", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    head = title or str(r.info.get("case", ""))
    if head:
        fig.suptitle(head, fontsize=11)
    return fig


@styled
def plot_run(
    result: Result,
    scenario: int = 0,
    *,
    dof_units: list[str] | None = None,
    input_units: list[str] | None = None,
) -> dict[str, Any]:
    """Draw the figures of one scenario; returns ``{name: matplotlib Figure}``.

    Parameters
    ----------
    result : Result
    scenario : int
        Which scenario of a batch.
    dof_units, input_units : list of str, optional
        Unit of each displacement and of each input (default SI: ``m`` and ``N``).
    """
    r = result
    b = scenario
    t = r.t
    du = list(dof_units) if dof_units else ["m"] * r.n
    iu = list(input_units) if input_units else ["N"] * r.m
    vu = [f"{u}/s" for u in du]
    figs: dict[str, Any] = {}
    fig, ax = _axes("displacements", _unit_label("displacement", du))
    for i in range(r.n):
        ax.plot(t, r.x[:, b, i], label=f"x{i + 1} [{du[i]}]")
    ax.legend(loc="upper right")
    figs["displacements"] = fig
    fig, ax = _axes("velocities", _unit_label("velocity", vu))
    for i in range(r.n):
        ax.plot(t, r.xdot[:, b, i], label=f"x'{i + 1} [{vu[i]}]")
    ax.legend(loc="upper right")
    figs["velocities"] = fig
    fig, ax = _axes("virtual control v and dead-zone output u_bar", _unit_label("input", iu))
    for i in range(r.m):
        ax.plot(t, r.v[:, b, i], label=f"v{i + 1} [{iu[i]}]")
        ax.plot(t, r.u_bar[:, b, i], "--", label=f"u_bar{i + 1} [{iu[i]}]")
    ax.legend(loc="upper right")
    figs["control"] = fig
    fig, ax = _axes("break-point estimates (dotted: true values)", _unit_label("break point", iu))
    for i in range(r.m):
        ax.plot(t, r.right[:, b, i], label=f"b_r{i + 1} estimate")
        ax.plot(t, r.left[:, b, i], label=f"b_l{i + 1} estimate (magnitude)")
        ax.axhline(r.true_right[b, i], color="k", lw=0.6, ls=":")
        ax.axhline(r.true_left[b, i], color="k", lw=0.6, ls=":")
    ax.legend(loc="upper right")
    figs["estimates"] = fig
    fig, ax = _axes("observer signal omega = u_bar - v (delayed)", _unit_label("omega", iu))
    for i in range(r.m):
        ax.plot(t, r.omega[:, b, i], label=f"omega{i + 1} [{iu[i]}]")
    ax.legend(loc="upper right")
    figs["omega"] = fig
    if r.diverged[b]:
        for f in figs.values():
            f.axes[0].annotate(f"diverged at t = {r.diverged_at[b]:.4g} s", (0.02, 0.9),
                               xycoords="axes fraction", color="red")
    return figs


def save_run(
    result: Result,
    out_dir: str | Path,
    *,
    scenario: int = 0,
    dof_units: list[str] | None = None,
    input_units: list[str] | None = None,
) -> list[Path]:
    """Write ``run.npz``, ``metrics.json`` and the PNG figures into ``out_dir``.

    Parameters
    ----------
    result : Result
    out_dir : str or Path
        Folder (created if needed).
    scenario : int
        Which scenario of a batch is drawn.
    dof_units, input_units : list of str, optional
        Axis units (see :func:`plot_run`).

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    npz = out / "run.npz"
    np.savez_compressed(npz, **result.arrays())
    written.append(npz)
    mpath = out / "metrics.json"
    mpath.write_text(json.dumps(result.metrics(), indent=2, allow_nan=False) + "\n")
    written.append(mpath)
    figs = plot_run(result, scenario, dof_units=dof_units, input_units=input_units)
    for name, fig in figs.items():
        p = out / f"{name}.png"
        fig.savefig(p, dpi=DPI)
        plt.close(fig)
        written.append(p)
    return written
