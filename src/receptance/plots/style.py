"""The one style of every receptance figure: sizes, fonts, line widths, resolution.

Every public drawing function of :mod:`receptance.plots` is wrapped by :func:`styled`: it
draws inside :data:`RC` (``matplotlib.rc_context``) and then :func:`finish` raises every
text of the figure to :func:`min_font` so that it reads at least :data:`MIN_DISPLAY_PT`
points where the report shows the figure (:data:`REPORT_WIDTH_PX` CSS pixels wide; a wider
figure is scaled down there, so its text is drawn larger).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import matplotlib
from matplotlib.artist import Artist
from matplotlib.axis import Axis
from matplotlib.figure import Figure
from matplotlib.text import Annotation, Text

__all__ = [
    "DPI",
    "MIN_DISPLAY_PT",
    "RC",
    "REPORT_WIDTH_PX",
    "WIDTH",
    "clipped_texts",
    "finish",
    "min_font",
    "styled",
]

#: Resolution of the PNG files [dots per inch].
DPI = 150
#: Width [CSS px] at which the report shows a figure (its ``figure { max-width }``).
REPORT_WIDTH_PX = 520
#: Smallest text size [pt] as the report shows it.
MIN_DISPLAY_PT = 8.0
#: Default figure width [in]: one column of the report at about 1.35 times its size.
WIDTH = 7.0

#: The rc settings every figure is drawn with.
RC: dict[str, Any] = {
    "font.size": 10.0,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10.0,
    "xtick.labelsize": 9.5,
    "ytick.labelsize": 9.5,
    "legend.fontsize": 9.0,
    "legend.framealpha": 0.85,
    "figure.titlesize": 11.5,
    "lines.linewidth": 1.2,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.prop_cycle": matplotlib.rcParams["axes.prop_cycle"],
    "savefig.dpi": DPI,
    "svg.fonttype": "none",
    "mathtext.default": "regular",
}


def min_font(fig: Figure) -> float:
    """Smallest text size [pt] that shows as :data:`MIN_DISPLAY_PT` in the report."""
    width_in = float(fig.get_figwidth())
    shown_in = REPORT_WIDTH_PX / 96.0  # CSS px are 1/96 in
    return MIN_DISPLAY_PT * max(1.0, width_in / shown_in)


def finish(fig: Figure) -> Figure:
    """Raise every text of ``fig`` (tick labels included) to :func:`min_font`.

    Returns
    -------
    Figure
        ``fig`` itself.
    """
    low = min_font(fig)
    for ax in fig.axes:
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            # the size the tick labels will be drawn at, read from the axis' settings (the
            # labels themselves are not made: computing the ticks here costs a third of a
            # figure's drawing, and they are computed again when it is drawn)
            sizes = [axis.get_tick_params(which=m).get("labelsize") for m in ("major", "minor")]
            rc = matplotlib.rcParams[f"{which}tick.labelsize"]
            current = min(_points(s if s is not None else rc, low) for s in sizes)
            if current < low:
                ax.tick_params(axis=which, which="both", labelsize=low)
    for t in _texts(fig):
        if t.get_text() and t.get_fontsize() < low:
            t.set_fontsize(low)
    title = fig.get_suptitle() and fig._suptitle  # noqa: SLF001 - the figure's own title
    if title:
        title.set_wrap(True)  # a long title breaks into lines at the canvas edge
    return fig


def _texts(artist: Artist) -> Iterator[Text]:
    """Every text under ``artist``; of an axis only its label and offset text (its tick
    labels follow ``tick_params``; listing them would make every tick)."""
    for child in artist.get_children():
        if isinstance(child, Axis):
            yield child.label
            yield child.offsetText
            continue
        if isinstance(child, Text):
            yield child
        yield from _texts(child)


def _points(size: Any, default: float) -> float:
    """A font size in points (``default`` for a relative one, ``"small"``)."""
    try:
        return float(size)
    except (TypeError, ValueError):
        return default


F = TypeVar("F", bound=Callable[..., Any])


def styled(func: F) -> F:
    """Decorator: draw inside :data:`RC`, then :func:`finish` the returned figure.

    A call that draws into the caller's axes (``ax=`` given) leaves the caller's figure as
    it is: only the artists it adds get the style.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with matplotlib.rc_context(RC):
            fig = func(*args, **kwargs)
            if isinstance(fig, Figure) and kwargs.get("ax") is None:
                finish(fig)
        return fig

    return wrapper  # type: ignore[return-value]


def clipped_texts(fig: Figure, tol: float = 1.0) -> list[str]:
    """The visible texts of ``fig`` whose drawn extent leaves the canvas (``tol`` pixels).

    Every text artist is measured, and every axes with its drawn tick labels (tick labels
    outside the view are not drawn, so they are measured through the axes' tight box). An
    annotation placed in data or axes coordinates must also stay inside its axes (one that
    crosses an axis line is half hidden by the spine and the tick labels).

    Returns
    -------
    list of str
        ``"text (x0, y0, x1, y1) on W x H"`` for each, in display pixels; empty when none.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # the PNG writer's canvas: what the files show
    canvas.draw()
    renderer = canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height

    def out_of(bb: Any) -> bool:
        return bool(bb.x0 < -tol or bb.y0 < -tol or bb.x1 > W + tol or bb.y1 > H + tol)

    ticks = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                ticks.update((id(tick.label1), id(tick.label2)))
    out = []
    for t in fig.findobj(Text):
        if id(t) in ticks or not (t.get_visible() and t.get_text().strip()):
            continue
        if t.axes is not None and not t.axes.get_visible():
            continue
        bb = t.get_window_extent(renderer)
        if out_of(bb):
            out.append(f"{t.get_text()!r} ({bb.x0:.0f}, {bb.y0:.0f}, {bb.x1:.0f}, {bb.y1:.0f})"
                       f" on {W:.0f} x {H:.0f}")
        elif isinstance(t, Annotation) and t.axes is not None:
            box = t.axes.bbox
            if (bb.x0 < box.x0 - tol or bb.y0 < box.y0 - tol or bb.x1 > box.x1 + tol
                    or bb.y1 > box.y1 + tol):
                out.append(f"annotation {t.get_text()!r} crosses the edge of its axes")
    for k, ax in enumerate(fig.axes):
        if ax.get_visible() and ax.axison:
            bb = ax.get_tightbbox(renderer)
            if bb is not None and out_of(bb):
                out.append(f"axes {k} with its tick labels ({bb.x0:.0f}, {bb.y0:.0f}, "
                           f"{bb.x1:.0f}, {bb.y1:.0f}) on {W:.0f} x {H:.0f}")
    return out
