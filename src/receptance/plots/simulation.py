"""Figures and files of a closed-loop run (floor 5).

:func:`plot_run` draws one figure per signal group of a
:class:`~receptance.simulation.result.Result`
(displacements, velocities, ``v`` against ``u_bar``, estimates, ``omega``);
:func:`save_run` writes the arrays (``run.npz``), the metrics (``metrics.json``) and the
PNG figures into a folder (what ``receptance simulate CASE --out DIR`` writes).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from receptance.simulation.result import Result

__all__ = ["FIGURES", "plot_run", "save_run"]

#: Figure names written by :func:`save_run` (``<name>.png``).
FIGURES = ("displacements", "velocities", "control", "estimates", "omega")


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
    mpath.write_text(json.dumps(result.metrics(), indent=2) + "\n")
    written.append(mpath)
    figs = plot_run(result, scenario, dof_units=dof_units, input_units=input_units)
    for name, fig in figs.items():
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written
