"""The compensation studies of issue 14 on short runs: properties of the handled loops.

Short versions of docs/nonlinearities.md's runs (Test case I, 40-120 s): each check is one
the compensation could fail (the evals test reproduces the docs' numbers at 300 s).
"""

import json

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.studies.build import build_controller
from receptance.studies.cases import load_case
from receptance.studies.compensation import (
    backlash_study,
    saturation_study,
    saturation_sweep,
    tracking_map,
)


@pytest.fixture(scope="module")
def sat():
    return saturation_study(t_final=40.0, settle=30.0)


@pytest.fixture(scope="module")
def play():
    return backlash_study(t_final=60.0, settle=40.0)


def test_saturation_unhandled_reads_the_clipping_as_dead_zone(sat):
    """Without handling the UIO attributes the clipped force to the dead zone: its estimates
    run far above the truth; with handling they never exceed their start (1.4) by much."""
    un = sat.run("unhandled")
    assert un.final["right"] > sat.truth["right"] + 1.0
    assert un.final["left"] > sat.truth["left"] + 0.5
    for label in ("fixed", "adapted"):
        r = sat.run(label)
        assert np.max(r.right) < 1.5 and np.max(r.left) < 1.5, label


def test_saturation_adapted_limits_reach_the_true_ones_from_above(sat):
    a, f = sat.run("adapted"), sat.run("fixed")
    assert a.final["upper"] == pytest.approx(sat.truth["upper"], abs=1e-6)
    assert a.final["lower"] == pytest.approx(sat.truth["lower"], abs=1e-6)
    # from above, without overshoot: never inside the true range
    assert a.final["upper"] >= sat.truth["upper"] and a.final["lower"] <= sat.truth["lower"]
    assert (f.final["upper"], f.final["lower"]) == (sat.truth["upper"], sat.truth["lower"])
    # the handled command the plant receives stays inside the limits the controller holds
    assert np.max(np.abs(f.v[f.t > 1.0])) <= 0.15 + 1e-12


def test_backlash_inverse_removes_the_cycle_and_the_widths_adapt(play):
    no, ex, ad = play.run("no inverse"), play.run("exact"), play.run("adapted")
    assert no.tail > 0.2  # the backlash limit cycle
    assert ex.tail < 1e-3
    # the widths adapt from zero towards the true play, never beyond it
    for side in ("right", "left"):
        w = ad.final[f"width_{side}"]
        assert 0.25 < w <= play.truth[f"width_{side}"] + 1e-9, side
    assert ad.tail < 0.5 * no.tail


def test_dead_zone_adapted_behind_the_exact_backlash_inverse_is_unbiased(play):
    r = play.run("exact, dead zone adapted")
    assert r.right[0] > 1.3  # started from the case's 1.4
    assert r.final["right"] == pytest.approx(play.truth["right"], abs=1e-3)
    assert r.final["left"] == pytest.approx(play.truth["left"], abs=1e-3)


def test_smaller_forgetting_factor_tracks_a_drift_better_and_with_less_lag():
    """At 0.01 Hz (docs: the laws still follow there) the error falls with lambda, and the
    lag is at least the derived ramp lag Ts (d + 1 + lambda / (1 - lambda))."""
    lams = (0.99, 0.95, 0.8)
    m = tracking_map(frequencies=(0.01,), forgetting=lams, t_final=120.0, t_from=60.0)
    rms, lag = m.rms[:, 0], m.lag[:, 0]
    assert rms[0] > rms[1] > rms[2]
    assert lag[0] > lag[1] > lag[2]
    est = build_controller(load_case("case1")).estimator
    for lam, lg in zip(lams, lag, strict=True):
        assert lg >= 0.1 * (est.d + 1 + lam / (1 - lam)) - 0.5, lam
    d = m.to_dict()
    json.dumps(d)
    assert d["laws"] == ["lambda=0.99", "lambda=0.95", "lambda=0.8"]


def test_study_results_are_json_and_bad_input_says_what_to_change(sat):
    d = json.loads(json.dumps(sat.to_dict()))
    assert [r["label"] for r in d["runs"]] == ["unhandled", "fixed", "adapted"]
    with pytest.raises(KeyError, match="the runs are"):
        sat.run("nope")
    with pytest.raises(CaseFileError, match="frequencies > 0"):
        tracking_map(frequencies=(0.0,))


def test_only_test_case_i_gets_the_report_study(tmp_path):
    from receptance.plots.compensation import compensation_report

    for name in ("case2", "case3", "case4"):
        assert compensation_report(load_case(name), tmp_path) is None
    assert not list(tmp_path.iterdir())


def test_saturation_sweep_over_the_limit_in_one_batch_per_controller():
    """The handled limits reach every clipping actuator's limit from above; unhandled, the
    tighter the limit the further the estimate runs above the truth."""
    w = saturation_sweep(limits=(0.1, 0.15, 0.6), t_final=40.0, settle=30.0)
    np.testing.assert_allclose(w.upper[:2], [0.1, 0.15], atol=1e-6)
    assert np.all(w.upper >= w.limits - 1e-12)
    un, ad = w.right
    assert un[0] > un[1] > un[2] > 0.9
    assert np.all(ad < un)
    json.dumps(w.to_dict())
    with pytest.raises(CaseFileError, match="at most start"):
        saturation_sweep(limits=(2.0,))
