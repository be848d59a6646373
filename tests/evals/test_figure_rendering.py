"""Issue 19, item 2: every figure rendered as the PNG writer draws it (the frequency views,
every study kind, the dead-zone, FRF, sweep and simulation families): labelled, each text at
least 8 pt where the report shows it (520 px wide), none outside the canvas, no annotation
across the edge of its axes, unwrapped phase. Rendering takes seconds, so these run with the
evals (the whole suite, CI), not in the inner loop."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

from receptance.control.nonlinear import analyze_limit_cycles
from receptance.models.frf.identify import NoiseStudy, identify, synthetic_frf
from receptance.models.system import SecondOrderSystem
from receptance.plots import bode as pb
from receptance.plots import deadzone, frf, simulation, sweep
from receptance.plots import study as ps
from receptance.plots.style import DPI, clipped_texts, min_font
from receptance.studies.cases import load_case
from receptance.studies.frequency import case_frequency
from tests.conftest import CASE3_C, CASE3_K, CASE3_M, CASE4
from tests.unit.interface.test_figure_registry import KINDS, _result
from tests.unit.studies.test_sweep_export import A, K, _sweep


@pytest.fixture(scope="module")
def views() -> dict:
    return {name: case_frequency(load_case(name), points=300) for name in ("case1", "case4")}


@pytest.fixture(scope="module")
def analyses(analysis) -> dict:
    return {"delay-free": analysis}


@pytest.mark.parametrize("kind", list(pb.FREQUENCY_FIGURES))
def test_every_frequency_figure_is_labelled_readable_and_inside_the_canvas(views, kind):
    for name, v in views.items():
        fig = pb.plot_case_frequency(v, kind)
        assert isinstance(fig, Figure), (name, kind)
        assert clipped_texts(fig) == [], (name, kind)
        if kind == "nyquist":
            (ax,) = fig.axes
            assert (ax.get_xlabel(), ax.get_ylabel()) == ("Re L [-]", "Im L [-]")
            lo, hi = ax.get_xlim()
            assert lo < -1 < hi and ax.get_aspect() == 1.0  # centred on -1, not distorted
            assert len(ax.get_lines()) >= 2 * len(v.loops)  # each loop and its mirror
        else:
            for ax in fig.axes:
                assert ax.get_xscale() == "log"
                assert "[" in ax.get_ylabel() or "(" in ax.get_ylabel(), ax.get_ylabel()
            assert "frequency [rad/s]" in fig.axes[-1].get_xlabel()
        low = min_font(fig)
        assert all(t.get_fontsize() >= low - 1e-9 for t in fig.findobj(Text) if t.get_text())
        # unwrapped phase: no step of 360 degrees between neighbours on any drawn curve
        for line in fig.axes[1].get_lines() if kind != "nyquist" else []:
            y = np.asarray(line.get_ydata(), dtype=float)
            if y.size > 10:
                steps = np.abs(np.diff(y))
                assert np.nanmax(steps, initial=0.0) < 300.0, (name, kind)


def test_every_study_figure_is_readable_and_no_text_leaves_the_canvas(analyses):
    """Item 2 of issue 19: every kind rendered as the PNG writer draws it; each text at least
    8 pt where the report shows the figure (520 px wide), none outside the canvas or, for an
    annotation, outside its axes."""
    from matplotlib.text import Text

    from receptance.plots.style import clipped_texts, min_font

    rs, labels = [_result(1), _result(2)], ["(A) one", "(B) two"]
    t = np.linspace(0.0, 3.0, 4)
    noise = np.arange(24, dtype=float).reshape(4, 6)
    units = ps.Units(["m"] * 3, "N")
    for name in sorted(KINDS):
        fig = ps.get_figure_kind(name).draw(ps.FigureInput(
            kind=name, results=rs, labels=labels, units=units, layout="panels",
            title="case1 - Fig. 4.5: Delay-aware gains F2, G2 against the FSP, both with the "
                  "measured-u_bar scheme",
            analyses=analyses, noise=lambda: (t, noise)))
        assert clipped_texts(fig) == [], name
        low = min_font(fig)
        assert low >= 8.0
        small = [x.get_text() for x in fig.findobj(Text)
                 if x.get_text() and x.get_visible() and x.get_fontsize() < low - 1e-9]
        assert small == [], (name, small)
        assert fig.get_figwidth() <= 7.0 + 1e-9, name  # one report column, no shrinking


def _readable(fig: Figure, what: str) -> None:
    assert isinstance(fig, Figure), what
    assert clipped_texts(fig) == [], what
    low = min_font(fig)
    small = [t.get_text() for t in fig.findobj(Text)
             if t.get_text() and t.get_visible() and t.get_fontsize() < low - 1e-9]
    assert small == [], (what, small)
    assert all(ax.get_xlabel() or ax.get_ylabel() for ax in fig.axes if ax.axison), what


@pytest.fixture(scope="module")
def analysis():
    sys4 = SecondOrderSystem(B=[[1.0], [0.0], [0.0]], **CASE4)
    return analyze_limit_cycles(sys4, np.array([-40.0245, -3.9307, -7.0637]),
                                np.array([-3.8827, 7.1916, 0.5330]), 0.5, 0.5)


def test_dead_zone_figures(analysis, tmp_path):
    _readable(deadzone.plot_nyquist(analysis), "nyquist")
    _readable(deadzone.plot_describing_function(analysis), "describing function")
    _readable(deadzone.plot_limit_cycles(analysis, path=tmp_path / "lc.png"), "limit cycles")
    # the file written inside the drawer is the finished figure, at the style's resolution
    from PIL import Image

    with Image.open(tmp_path / "lc.png") as im:
        assert im.info["dpi"][0] == pytest.approx(DPI, abs=1)


def test_frf_figures_unwrap_the_phase():
    sys3 = SecondOrderSystem(CASE3_M, CASE3_C, CASE3_K, [[1.0], [0.0]])
    fit = identify(synthetic_frf(sys3, 0.2, 10.0, 0.01, noise=0.01, seed=1))
    fig = frf.plot_fit(fit)
    _readable(fig, "fit")
    for line in fig.axes[1].get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if line.get_linestyle() == "-" and y.size > 10:  # the model: no 360-degree jump
            assert np.max(np.abs(np.diff(y))) < 90.0
    _readable(frf.plot_stabilisation(fit), "stabilisation")
    rng = np.random.default_rng(0)
    study = NoiseStudy(noise=np.array([0.001, 0.01, 0.05]),
                       pole_error=rng.uniform(1e-5, 1e-2, (3, 4)),
                       assigned_error=rng.uniform(1e-5, 1e-2, (3, 4)),
                       spillover_error=rng.uniform(1e-5, 1e-2, (3, 4)))
    _readable(frf.plot_noise_study(study), "noise study")


def test_sweep_and_simulation_figures():
    grid2 = _sweep({A: [-0.4, 0.0, 0.4], K: [-0.2, 0.2]}, samples=4)
    _readable(sweep.stability_map(grid2), "map")
    _readable(sweep.marginal(grid2, key=K), "marginal")
    _readable(sweep.histogram(grid2), "histogram")
    r = _result(1)
    _readable(simulation.plot_result(r, ("x", "control", "estimates")), "result")
