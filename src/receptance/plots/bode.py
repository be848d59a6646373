"""Bode diagrams of the frequency views (floor 5): receptance, open loops, S and T, filter.

* :func:`plot_bode` -- magnitude and unwrapped phase of one or more
  :class:`~receptance.control.frequency.FrequencyResponse` (every channel, or chosen ones).
* :func:`plot_receptance` -- ``|H_ij(jw)|`` and phase of a case.
* :func:`plot_open_loops` -- ``L(jw)`` delay-free, delayed and with the predictor, the
  crossovers marked and the margins in the legend.
* :func:`plot_nyquist_loops` -- the same loops in the complex plane around ``-1``.
* :func:`plot_sensitivity` -- ``|S|`` and ``|T|`` of the same loops (the largest singular
  value for several inputs).
* :func:`plot_filter` -- the predictor's filter ``phi`` and ``1 - phi e^{-s tau}``.
* :func:`plot_case_frequency` -- one of them by name, for a
  :class:`~receptance.studies.frequency.CaseFrequency`.

The figure kinds ``bode_receptance``, ``bode_open_loop``, ``bode_nyquist``,
``bode_sensitivity`` and ``bode_filter`` are registered for
:class:`~receptance.plots.registry.FigureInput` with a ``frequency`` callable.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

from receptance.control.frequency import FrequencyResponse, Margins, loop_at_a_time
from receptance.plots.registry import FigureInput, figure_kind
from receptance.plots.style import WIDTH, styled

__all__ = [
    "FREQUENCY_FIGURES",
    "plot_bode",
    "plot_case_frequency",
    "plot_filter",
    "plot_nyquist_loops",
    "plot_open_loops",
    "plot_receptance",
    "plot_sensitivity",
]

_STYLES = {"delay-free": ("C0", "-"), "delayed": ("C3", "--"), "predictor": ("C2", "-")}
_WORDS = {"delay-free": "delay-free (ideal)", "delayed": "delay, no predictor",
          "predictor": "delay, with the predictor"}
_DASHES = ("-", "--", "-.", (0, (1, 1.5)))
#: Phase below this [deg] is not drawn (the phase of a long delay falls without bound).
_PHASE_FLOOR = -1440.0


def _gapped(omega: np.ndarray, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(omega, phase)`` with a gap (NaN) where the phase steps by more than 150 degrees.

    Such a step is a pole or zero on the axis (an undamped mode or antiresonance), where the
    phase is undefined and jumps by 180 degrees; a gap shows it without a vertical line.
    """
    jumps = np.flatnonzero(np.abs(np.diff(phase)) > 150.0)
    if jumps.size == 0:
        return omega, phase
    w = np.insert(omega.astype(float), jumps + 1, np.sqrt(omega[jumps] * omega[jumps + 1]))
    return w, np.insert(phase.astype(float), jumps + 1, np.nan)


def _legend_below(fig: Figure, ax: Axes, ncols: int = 1) -> None:
    """The legend of ``ax`` below the axes of the figure: it hides no curve."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=ncols)


def _plain_log_labels(ax: Axes) -> None:
    """Plain numbers (``2``, ``6``) on a log y-axis that spans less than two decades."""
    lo, hi = ax.get_ylim()
    if lo > 0 and hi / lo < 100:
        fmt = ScalarFormatter()
        fmt.set_scientific(False)
        ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(NullFormatter())


def _axes_pair(height: float = 5.6) -> tuple[Figure, Axes, Axes]:
    fig = Figure(figsize=(WIDTH, height), layout="constrained")
    ax_m, ax_p = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    return fig, ax_m, ax_p


def _nyquist_line(axes: Sequence[Axes], Ts: float | None) -> None:
    if Ts is not None:
        for ax in axes:
            ax.axvline(np.pi / Ts, color="0.4", lw=0.8, ls=":")
        axes[0].annotate("pi/Ts", (np.pi / Ts, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(-3, -3), textcoords="offset points", ha="right", va="top",
                         color="0.3")


def _floor_phase(ax: Axes) -> None:
    lo, hi = ax.get_ylim()
    if lo < _PHASE_FLOOR:
        ax.set_ylim(_PHASE_FLOOR, hi)


def _phase_ticks(ax: Axes) -> None:
    lo, hi = ax.get_ylim()
    span = hi - lo
    step = 45 if span <= 400 else 90 if span <= 800 else 180 if span <= 1600 else 360
    ax.set_yticks(np.arange(np.ceil(lo / step) * step, hi + 1e-9, step))


@styled
def plot_bode(
    responses: Sequence[FrequencyResponse],
    *,
    channels: Sequence[tuple[int, int]] | None = None,
    labels: Sequence[str] | None = None,
    title: str = "",
    ylabel: str = "",
) -> Figure:
    """Magnitude (log) and unwrapped phase [deg] against frequency [rad/s] (log).

    Parameters
    ----------
    responses : sequence of FrequencyResponse
    channels : sequence of (i, j), optional
        0-based channels drawn of every response (default: all of each).
    labels : sequence of str, optional
        One per response (default: each response's label).
    title : str
    ylabel : str
        Magnitude axis label (default ``|name|`` with the unit).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not responses:
        raise ValueError("give at least one frequency response")
    labels = list(labels) if labels is not None else [r.label or r.name for r in responses]
    if len(labels) != len(responses):
        raise ValueError(f"{len(responses)} responses but {len(labels)} labels")
    fig, ax_m, ax_p = _axes_pair()
    k = 0
    for r, lab in zip(responses, labels, strict=True):
        p, q = r.shape
        chans = list(channels) if channels is not None else [(i, j) for i in range(p)
                                                              for j in range(q)]
        ph = r.phase()
        for i, j in chans:
            name = lab if p * q == 1 else f"{r.name}{i + 1}{j + 1}" + (
                f", {lab}" if len(responses) > 1 else "")
            # line styles differ too: equal channels (H12 = H21 of a symmetric model) overlap
            style = {"color": f"C{k % 10}", "ls": _DASHES[k % len(_DASHES)]}
            ax_m.loglog(r.omega, np.abs(r.values[:, i, j]), label=name, **style)
            ax_p.semilogx(*_gapped(r.omega, ph[:, i, j]), **style)
            k += 1
    r0 = responses[0]
    unit = f" [{r0.unit}]" if r0.unit else ""
    ax_m.set_ylabel(ylabel or f"|{r0.name}|{unit}")
    _plain_log_labels(ax_m)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    _floor_phase(ax_p)
    _phase_ticks(ax_p)
    _nyquist_line([ax_m, ax_p], r0.Ts)
    if title:
        fig.suptitle(title)
    _legend_below(fig, ax_m, ncols=min(k, 4) if k > 1 else 1)
    return fig


def plot_receptance(view: Any, *, title: str = "") -> Figure:
    """``|H_ij(jw)|`` and phase of every channel of a case's model.

    Parameters
    ----------
    view : CaseFrequency
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    H = view.receptance
    ylabel = f"receptance |H_ij| [{H.unit}]" if H.unit else \
        "receptance |H_ij| (displacement / force)"
    return plot_bode([H], title=title or f"Receptance of the model, {view.case}",
                     ylabel=ylabel)


def _margin_text(m: Margins) -> str:
    if m.closed_loop_stable is False:
        return "closed loop unstable"
    parts = []
    if np.isfinite(m.gain_margin):
        parts.append(f"GM {m.gain_margin_db:.1f} dB")
    if np.isfinite(m.phase_margin):
        parts.append(f"PM {m.phase_margin:.0f} deg")
    if np.isfinite(m.delay_margin):
        parts.append(f"DM {m.delay_margin:.3g} s")
    return ", ".join(parts) or "no crossover"


def _each_loop(view: Any, input_index: int) -> Iterator[tuple[str, Any, str, str, Any, Any]]:
    """``(name, loop view, colour, line style, loop at a time, margins)`` of each loop of a
    :class:`~receptance.studies.frequency.CaseFrequency`, for the input ``input_index``."""
    for name, lv in view.loops.items():
        color, ls = _STYLES[name]
        yield name, lv, color, ls, loop_at_a_time(lv.loop, input_index), lv.margins[input_index]


@styled
def plot_open_loops(view: Any, *, input_index: int = 0, title: str = "") -> Figure:
    """Bode diagram of the loop at the plant input: delay-free, delayed, with the predictor.

    The gain crossovers are marked (dotted), the margins of each stable loop are in the
    legend (GM gain, PM phase, DM delay margin).

    Parameters
    ----------
    view : CaseFrequency
    input_index : int
        The input whose loop is drawn (the others closed) when there are several.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax_m, ax_p = _axes_pair()
    for name, _, color, ls, L, m in _each_loop(view, input_index):
        label = f"{_WORDS[name]}: {_margin_text(m)}"
        ax_m.loglog(L.omega, np.abs(L.values[:, 0, 0]), color=color, ls=ls, label=label)
        ax_p.semilogx(*_gapped(L.omega, L.phase()[:, 0, 0]), color=color, ls=ls)
        if m.closed_loop_stable and np.isfinite(m.gain_crossover):
            for ax in (ax_m, ax_p):
                ax.axvline(m.gain_crossover, color=color, lw=0.7, ls=":")
    ax_m.axhline(1.0, color="k", lw=0.7)
    for k in range(-8, 2):
        ax_p.axhline(-180.0 + 360.0 * k, color="0.5", lw=0.6)
    ax_m.set_ylabel("open-loop gain |L| [-]")
    ax_p.set_ylabel("phase of L [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    lo = min(np.min(lv.loop.phase()) for lv in view.loops.values())
    hi = max(np.max(lv.loop.phase()) for lv in view.loops.values())
    pad = 0.05 * (hi - lo) + 10
    ax_p.set_ylim(max(lo - pad, _PHASE_FLOOR), hi + pad)
    _phase_ticks(ax_p)
    _nyquist_line([ax_m, ax_p], view.Ts)
    which = f", input {input_index + 1} (others closed)" if len(view.loops) and \
        next(iter(view.loops.values())).loop.shape[0] > 1 else ""
    fig.suptitle(title or f"Open loop at the plant input, {view.case}{which}")
    _legend_below(fig, ax_m)
    return fig


def _gain(r: FrequencyResponse) -> np.ndarray:
    if r.shape == (1, 1):
        return np.abs(r.values[:, 0, 0])
    return np.linalg.svd(r.values, compute_uv=False)[:, 0]


@styled
def plot_sensitivity(view: Any, *, title: str = "") -> Figure:
    """``|S|`` (top) and ``|T|`` (bottom) of every loop of a case.

    For several inputs the largest singular value is drawn.

    Parameters
    ----------
    view : CaseFrequency
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(WIDTH, 5.6), layout="constrained")
    ax_s, ax_t = fig.subplots(2, 1, sharex=True)
    many = any(lv.S.shape[0] > 1 for lv in view.loops.values())
    for name, lv in view.loops.items():
        color, ls = _STYLES[name]
        peak = float(np.max(_gain(lv.S)))
        tag = "" if lv.stable is not False else " (closed loop unstable)"
        ax_s.loglog(lv.S.omega, _gain(lv.S), color=color, ls=ls,
                    label=f"{_WORDS[name]}, peak {peak:.3g}{tag}")
        ax_t.loglog(lv.T.omega, _gain(lv.T), color=color, ls=ls, label=_WORDS[name])
    for ax in (ax_s, ax_t):
        ax.axhline(1.0, color="k", lw=0.7)
        _plain_log_labels(ax)
    what = "largest singular value of " if many else ""
    ax_s.set_ylabel(f"{what}|S| [-]" if not many else "sigma_max(S) [-]")
    ax_t.set_ylabel(f"{what}|T| [-]" if not many else "sigma_max(T) [-]")
    ax_t.set_xlabel("frequency [rad/s]")
    _nyquist_line([ax_s, ax_t], view.Ts)
    fig.suptitle(title or f"Sensitivity S and complementary sensitivity T, {view.case}")
    _legend_below(fig, ax_s)
    return fig


@styled
def plot_filter(view: Any, *, title: str = "") -> Figure | None:
    """The predictor's filter ``phi`` and ``1 - phi e^{-s tau}`` (None without a predictor).

    ``1 - phi e^{-s tau}`` vanishes at the frequencies the filter was designed for, which
    are marked.

    Parameters
    ----------
    view : CaseFrequency
    title : str

    Returns
    -------
    matplotlib.figure.Figure or None
    """
    if view.filter is None:
        return None
    phi, err = view.filter
    fig, ax_m, ax_p = _axes_pair()
    ax_m.loglog(phi.omega, np.abs(phi.values[:, 0, 0]), color="C0", label=phi.label)
    ax_m.loglog(err.omega, np.abs(err.values[:, 0, 0]), color="C1", ls="--", label=err.label)
    ax_p.semilogx(*_gapped(phi.omega, phi.phase()[:, 0, 0]), color="C0")
    ax_p.semilogx(*_gapped(err.omega, err.phase()[:, 0, 0]), color="C1", ls="--")
    k = int(np.argmin(np.abs(err.values[:, 0, 0])))
    ax_m.plot([err.omega[k]], [abs(err.values[k, 0, 0])], "v", color="C1", ms=7,
              label=f"deepest notch at {err.omega[k]:.4g} rad/s")
    ax_m.set_ylabel("magnitude [-]")
    _plain_log_labels(ax_m)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    _floor_phase(ax_p)
    _phase_ticks(ax_p)
    _nyquist_line([ax_m, ax_p], view.Ts)
    fig.suptitle(title or f"Predictor filter, {view.case}")
    _legend_below(fig, ax_m)
    return fig


@styled
def plot_nyquist_loops(view: Any, *, input_index: int = 0, title: str = "") -> Figure:
    """Nyquist diagram of the loop at the plant input: delay-free, delayed, with the predictor.

    ``L(jw)`` for ``w > 0`` (solid or as in the Bode figure) and its mirror image for
    ``w < 0`` (thin), the critical point ``-1`` and the unit circle; the view is centred on
    ``-1`` (an undamped mode sends the curve to infinity). The legend gives each loop's
    distance ``min |1 + L|`` from ``-1``.

    Parameters
    ----------
    view : CaseFrequency
    input_index : int
        The input whose loop is drawn (the others closed) when there are several.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(WIDTH, 6.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    reach = 2.0
    for name, lv, color, ls, loop, m in _each_loop(view, input_index):
        L = loop.values[:, 0, 0]
        tag = "" if lv.stable is not False else ", closed loop unstable"
        ax.plot(L.real, L.imag, color=color, ls=ls,
                label=f"{_WORDS[name]}: min |1 + L| = {m.stability_margin:.3g}{tag}")
        ax.plot(L.real, -L.imag, color=color, ls=ls, lw=0.6, alpha=0.4)
        if np.isfinite(m.phase_crossover):
            reach = max(reach, 1.2 / m.gain_margin if m.gain_margin > 0 else reach)
    reach = min(reach, 10.0)
    t = np.linspace(0.0, 2 * np.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=0.7, ls=":")
    ax.plot([-1.0], [0.0], "+", color="k", ms=12, mew=1.8)
    ax.annotate("-1", (-1.0, 0.0), xytext=(-6, 6), textcoords="offset points", ha="right")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlim(-1.0 - reach, -1.0 + reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("Re L [-]")
    ax.set_ylabel("Im L [-]")
    many = next(iter(view.loops.values())).loop.shape[0] > 1 if view.loops else False
    which = f", input {input_index + 1} (others closed)" if many else ""
    fig.suptitle(title or f"Nyquist diagram of the loop at the plant input, {view.case}{which}")
    _legend_below(fig, ax)
    return fig


#: Name -> drawer of a CaseFrequency (what ``receptance bode --figure`` accepts).
FREQUENCY_FIGURES = {
    "receptance": plot_receptance,
    "open_loop": plot_open_loops,
    "nyquist": plot_nyquist_loops,
    "sensitivity": plot_sensitivity,
    "filter": plot_filter,
}


def plot_case_frequency(view: Any, kind: str = "open_loop", **kwargs: Any) -> Figure | None:
    """One figure of :data:`FREQUENCY_FIGURES` for a ``CaseFrequency``.

    Parameters
    ----------
    view : CaseFrequency
        From :func:`receptance.studies.frequency.case_frequency`.
    kind : str
        A key of :data:`FREQUENCY_FIGURES`: ``"receptance"``, ``"open_loop"``,
        ``"nyquist"``, ``"sensitivity"`` or ``"filter"``.
    **kwargs
        Passed to the drawer (``title``; ``input_index`` for the loop figures).

    Returns
    -------
    matplotlib.figure.Figure or None
        None for ``"filter"`` without a predictor.

    Raises
    ------
    ValueError
        An unknown kind (the message lists the known ones).
    """
    try:
        draw = FREQUENCY_FIGURES[kind]
    except KeyError:
        raise ValueError(f"unknown frequency figure {kind!r}; known: "
                         f"{', '.join(FREQUENCY_FIGURES)}") from None
    return draw(view, **kwargs)


def _register(name: str) -> None:
    @figure_kind(f"bode_{name}", labels_in_caption=False)
    def draw(f: FigureInput) -> Figure | None:
        if f.frequency is None:
            raise ValueError(f"the 'bode_{name}' figure needs the frequency views "
                             "(FigureInput.frequency)")
        # its own title: what the figure shows (the views are the case's design, not
        # the runs of the study it is drawn with)
        return FREQUENCY_FIGURES[name](f.frequency())


for _name in FREQUENCY_FIGURES:
    _register(_name)
