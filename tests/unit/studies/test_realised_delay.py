"""A nominal delay that is not a multiple of the controller's steps: each block realises the
nearest whole number of its steps; the true plant keeps the exact delay."""

import numpy as np
import pytest

from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import load_case
from receptance.studies.design import realised_delay


def test_realised_delay_rounds_to_the_blocks_step():
    case = load_case("case1", ["plant.delay=1.6667"])
    assert realised_delay(case, 0.01) == pytest.approx(1.67, abs=1e-12)
    assert realised_delay(case, 0.1) == pytest.approx(1.7, abs=1e-12)
    assert realised_delay(load_case("case1"), 0.01) == 5.0  # a multiple stays as it is
    ctl = build_controller(case)
    assert ctl.predictor.d == 167  # the continuous FSP's delay line, steps of h = 0.01 s
    assert ctl.estimator.d == 17  # the UIO's delay, samples of Ts = 0.1 s
    plant = build_plant(case)
    D, eps = plant.delay_split(0.01, 1)
    assert D[0] == 166 and eps[0] == pytest.approx(0.67, abs=1e-9)  # the exact true delay


def test_a_case_with_such_a_delay_runs_and_converges():
    r = simulate_case(load_case("case1", ["plant.delay=1.6667", "simulation.t_final=120"]))
    assert not r.diverged[0]
    np.testing.assert_allclose([r.right[-1, 0, 0], r.left[-1, 0, 0]], [0.9, 0.75], rtol=0.02)
    r4 = simulate_case(load_case("case4", ["plant.delay=1.0333"]))  # discrete FSP: 10 samples
    assert not r4.diverged[0]
    np.testing.assert_allclose([r4.right[-1, 0, 0], r4.left[-1, 0, 0]], [0.5, 0.5], rtol=1e-3)
