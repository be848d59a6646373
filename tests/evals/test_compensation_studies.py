"""Issue 14's compensation studies at docs/nonlinearities.md's settings (Test case I, 300 s).

Reproduces the numbers of the "Compensation and adaptation" section (its results table,
the tracking table and the noise price) and draws the three figures.
"""

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.plots.compensation import plot_compensation, plot_tracking_map
from receptance.studies.build import build_controller
from receptance.studies.cases import load_case
from receptance.studies.compensation import backlash_study, saturation_study, tracking_map

#: docs/nonlinearities.md's tracking table (rows: 0.002, 0.005, 0.01, 0.02 Hz)
DOCS_RMS = np.array([[0.035, 0.072, 0.033, 0.025],
                     [0.074, 0.145, 0.068, 0.054],
                     [0.170, 0.211, 0.144, 0.110],
                     [0.296, 0.247, 0.263, 0.234]]).T  # (law, frequency)
DOCS_NOISE = [0.0040, 0.0023, 0.0063, 0.020]


def test_saturation_study_reproduces_the_docs():
    s = saturation_study()
    un, fx, ad = s.run("unhandled"), s.run("fixed"), s.run("adapted")
    assert un.final["right"] == pytest.approx(1.73, abs=0.01)  # the clipping read as dead zone
    assert un.tail == pytest.approx(0.08, abs=0.01)  # the limit cycle
    for r in (fx, ad):
        assert r.final["right"] == pytest.approx(0.9, abs=1e-3)
        assert r.final["left"] == pytest.approx(0.75, abs=1e-3)
        assert r.tail < 1e-3
    assert ad.final["upper"] == pytest.approx(0.15, abs=1e-9)
    assert ad.final["lower"] == pytest.approx(-0.15, abs=1e-9)
    fig = plot_compensation(s)
    assert isinstance(fig, Figure) and all(ax.get_ylabel() for ax in fig.axes)


def test_backlash_study_reproduces_the_docs():
    b = backlash_study()
    assert b.run("no inverse").tail == pytest.approx(0.35, abs=0.01)
    assert b.run("exact").tail < 1e-4
    ad = b.run("adapted")
    assert ad.final["width_right"] == pytest.approx(0.2999, abs=2e-4)
    assert ad.final["width_left"] == pytest.approx(0.3000, abs=2e-4)
    assert ad.tail < 1e-3
    dz = b.run("exact, dead zone adapted")
    assert dz.final["right"] == pytest.approx(0.8999, abs=2e-4)
    assert dz.final["left"] == pytest.approx(0.7499, abs=2e-4)
    assert isinstance(plot_compensation(b), Figure)


def test_tracking_map_reproduces_the_docs_and_the_trade_off():
    m = tracking_map(noise=1e-6)
    assert m.laws == ["default", "lambda=0.99", "lambda=0.95", "lambda=0.8"]
    np.testing.assert_allclose(m.rms, DOCS_RMS, atol=1.5e-3)
    np.testing.assert_allclose(m.noise_rms, DOCS_NOISE, rtol=0.05)
    # the trade-off: lambda = 0.8 follows a slow drift better, and pays in noise
    assert m.rms[3, 1] < 0.8 * m.rms[0, 1]
    assert m.noise_rms[3] > 2.0 * m.noise_rms[0]
    # where it stops following: at 0.02 Hz every law's error is 3/4 of the amplitude or more
    assert np.all(m.rms[:, 3] > 0.75 * m.amplitude)
    # the forgetting laws' lag is at least the ramp lag derived for them
    d = build_controller(load_case("case1")).estimator.d
    for i, lam in enumerate(m.forgetting):
        if lam is not None:
            assert np.all(m.lag[i] >= 0.1 * (d + 1 + lam / (1 - lam)) - 0.5), lam
    fig = plot_tracking_map(m)
    assert fig.axes[0].get_xlabel() == "drift frequency [Hz]"


def test_the_report_study_draws_the_three_figures(tmp_path):
    """``receptance run``'s full run: Test case I gets the compensation study, others none."""
    from receptance.plots.compensation import compensation_report

    r = compensation_report(load_case("case1"), tmp_path)
    assert r.name == "compensation" and not r.scenarios
    assert sorted(f.path.name for f in r.figures) == [
        "compensation_backlash.png", "compensation_saturation.png", "compensation_tracking.png"]
    assert all(f.path.stat().st_size > 10_000 for f in r.figures)
    assert any("1.73" in line for line in r.findings())
    assert compensation_report(load_case("case2"), tmp_path) is None


def test_saturation_study_on_the_unstable_test_case_iv():
    """The second case: Test case IV (flutter) behind a +-1 pdl actuator, break points
    started above the truth (0.8, true 0.5): unhandled the estimates run away and the loop
    is lost; handled (fixed or adapted from +-3) it is stabilised and the limits found."""
    c = load_case("case4", ["compensation.initial_right=[0.8]", "compensation.initial_left=[0.8]"])
    s = saturation_study(c, limits=(1.0, -1.0), dead_zone=(0.5, 0.5), start=(3.0, -3.0),
                         t_final=150.0, settle=120.0)
    assert s.case == "case4"
    un = s.run("unhandled")
    assert un.final["right"] > 1e3 and un.tail > 1e2
    for label in ("fixed", "adapted"):
        r = s.run(label)
        assert r.final["right"] == pytest.approx(0.5, abs=1e-4), label
        assert r.final["left"] == pytest.approx(0.5, abs=1e-4), label
        assert r.tail < 1e-6, label
    ad = s.run("adapted")
    assert ad.final["upper"] == pytest.approx(1.0, abs=1e-4)
    assert ad.final["lower"] == pytest.approx(-1.0, abs=1e-4)
    assert ad.final["upper"] >= 1.0 and ad.final["lower"] <= -1.0  # from above
