"""Issue 19, item 2, beyond the study kinds: every family of figures (dead zone, FRF, sweep,
simulation) is drawn in the one style, readable at the report's size, inside its canvas."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

from receptance.control.nonlinear import analyze_limit_cycles
from receptance.models.frf.identify import NoiseStudy, identify, synthetic_frf
from receptance.models.system import SecondOrderSystem
from receptance.plots import deadzone, frf, simulation, sweep
from receptance.plots.style import DPI, clipped_texts, min_font
from tests.conftest import CASE3_C, CASE3_K, CASE3_M, CASE4
from tests.unit.interface.test_figure_registry import _result
from tests.unit.studies.test_sweep_export import A, K, _sweep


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
