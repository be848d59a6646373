"""The registry of figure kinds: ``FigureSpec.kind`` -> one drawer each (floor 5).

Every drawer has the signature ``draw(FigureInput) -> Figure | None`` and is registered
with :func:`figure_kind`; :func:`get_figure_kind` looks one up (an unknown kind is a
``ValueError`` that lists the known ones). :mod:`receptance.plots.study` registers the
time-domain kinds, :mod:`receptance.plots.bode` the frequency views.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from receptance.simulation.result import Result
from receptance.studies.units import Units

__all__ = [
    "FIGURE_KINDS",
    "Drawer",
    "FigureInput",
    "FigureKind",
    "figure_kind",
    "get_figure_kind",
]


@dataclass(frozen=True)
class FigureInput:
    """What a study-figure drawer gets (one signature for every kind).

    Attributes
    ----------
    kind : str
        The figure kind being drawn (one drawer may serve several kinds).
    results : list of Result
        The chosen scenarios, one scenario each.
    labels : list of str
        Their labels.
    title : str
        Figure title.
    units : Units, optional
    layout : str
        ``"overlay"`` or ``"panels"`` (time responses).
    analyses : dict
        Loop name -> ``LimitCycleAnalysis`` of the study (empty when none).
    noise : callable, optional
        ``noise() -> (t, noise)``: the sensor-noise signals of the study (kind ``"noise"``),
        computed only when that figure is drawn.
    frequency : callable, optional
        ``frequency() -> CaseFrequency``: the frequency views of the case (the ``bode_*``
        kinds), computed only when such a figure is drawn.
    actuator : callable, optional
        ``actuator() -> dict``: the harmonic balance of the case's actuator chain (``chain``,
        ``input``, ``prediction``: :func:`~receptance.studies.actuators.analyze_actuator`;
        the ``actuator_*`` kinds of issue 14), computed only when such a figure is drawn.
    """

    kind: str
    results: list[Result]
    labels: list[str]
    title: str = ""
    units: Units | None = None
    layout: str = "overlay"
    analyses: dict[str, Any] = field(default_factory=dict)
    noise: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
    frequency: Callable[[], Any] | None = None
    actuator: Callable[[], Any] | None = None


#: A drawer: the figure of a :class:`FigureInput`, or None when there is nothing to draw.
Drawer = Callable[[FigureInput], Figure | None]


@dataclass(frozen=True)
class FigureKind:
    """A registered figure kind.

    Attributes
    ----------
    name : str
    draw : callable
        ``draw(FigureInput) -> Figure | None``.
    labels_in_caption : bool
        Whether the caption lists the scenario labels (not for figures that do not show
        scenarios, such as the noise signals or the Nyquist diagrams).
    """

    name: str
    draw: Drawer
    labels_in_caption: bool = True


#: Figure kind -> :class:`FigureKind`; filled by :func:`figure_kind`.
FIGURE_KINDS: dict[str, FigureKind] = {}


def figure_kind(*names: str, labels_in_caption: bool = True) -> Callable[[Drawer], Drawer]:
    """Register a drawer under one or more figure kinds (a decorator).

    Parameters
    ----------
    *names : str
        The kinds (``FigureSpec.kind`` values) the drawer draws.
    labels_in_caption : bool
        See :class:`FigureKind`.

    Returns
    -------
    callable
        The decorator; it returns the drawer unchanged.

    Raises
    ------
    ValueError
        No name, or a kind registered twice.
    """
    if not names:
        raise ValueError("figure_kind needs at least one kind name")

    def register(draw: Drawer) -> Drawer:
        for name in names:
            if name in FIGURE_KINDS:
                raise ValueError(f"figure kind {name!r} is registered twice")
            FIGURE_KINDS[name] = FigureKind(name, draw, labels_in_caption)
        return draw

    return register


def get_figure_kind(name: str) -> FigureKind:
    """The registered :class:`FigureKind` called ``name``.

    Raises
    ------
    ValueError
        An unknown kind; the message lists the known ones.
    """
    try:
        return FIGURE_KINDS[name]
    except KeyError:
        raise ValueError(
            f"unknown figure kind {name!r}; known kinds: {', '.join(sorted(FIGURE_KINDS))}"
        ) from None
