"""System-level checks of the closed loop against the dissertation's Test cases I-IV."""

import numpy as np
import pytest

from receptance.control.adaptive import UIOEstimator
from receptance.simulation.simulate import simulate
from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import load_case

INITIAL = [[0.0], [1.4], [2.0]]


@pytest.fixture(scope="module")
def case1_runs():
    """Test case I, FSP + UIO, from the three initial sets of Fig. 4.8."""
    return simulate_case(load_case("case1"), batch_overrides={
        "compensation.initial_right": INITIAL, "compensation.initial_left": INITIAL})


def _within(est, true, frac):
    return np.all(np.abs(est - true) <= frac * np.abs(true))


def test_case1_estimates_converge_from_every_initial_set(case1_runs):
    r = case1_runs
    right, left = r.final_estimates()
    assert _within(right, 0.9, 0.02) and _within(left, 0.75, 0.02)
    tr, tl = r.time_to_within(0.02)
    assert np.all(np.isfinite(tr)) and np.all(np.isfinite(tl))
    assert not r.diverged.any()


def test_case1_omega_vanishes_and_state_decays(case1_runs):
    r = case1_runs
    late = r.t > 0.9 * r.t[-1]
    early_omega = np.max(np.abs(r.omega[r.t < 60]))
    assert np.max(np.abs(r.omega[late])) < 1e-3 * early_omega
    x0 = np.max(np.abs(r.x[0]))
    assert np.all(r.max_abs_x_last10() < 1e-3 * x0)
    # v - u_bar -> 0 (Fig. 4.10 B)
    assert np.max(np.abs(r.v[late] - r.u_bar[late])) < 1e-5


def test_case1_without_compensation_keeps_a_boundedoscillation(case1_runs):
    r = simulate_case(load_case("case1", ["compensation.kind='none'"]))
    amp = r.max_abs_x_last10()[0]
    assert not r.diverged[0]
    assert amp < np.max(np.abs(r.x[0]))  # bounded
    assert amp > 100 * case1_runs.max_abs_x_last10().max()  # but a residual remains
    # it oscillates: x1 changes sign repeatedly in the last 10 %
    late = r.x[r.t > 0.9 * r.t[-1], 0, 0]
    assert np.sum(np.diff(np.sign(late)) != 0) >= 4


def test_case1_no_predictor_diverges_and_says_so():
    r = simulate_case(load_case("case1", ["predictor.kind='none'"]), t_final=150.0)
    m = r.metrics()
    assert m["diverged"] is True and 0 < m["diverged_at"] < 150


def test_case1_delay_aware_design_is_stable_but_slower_than_fsp(case1_runs):
    r2 = simulate_case(load_case("case1", ["predictor.kind='none'", "design.delay_aware=true"]))
    assert not r2.diverged[0]
    assert r2.max_abs_x_last10()[0] < 1e-3 * 3.0
    fsp = case1_runs.scenario(1)  # same initial estimates (1.4) as the case file
    # time for max|x| to stay below 0.1 % of its peak
    assert r2.settling_time(0.001)[0] > fsp.settling_time(0.001)[0] + 5.0


def test_printed_sign_of_eq_4_11_fails_and_corrected_converges(case1_runs):
    """ERRATA E1: omega = Bd^+(xi[k] - Ad xi[k-1] + Bd v) measures ubar + v."""
    case = load_case("case1")
    ctl = build_controller(case)
    c = case.compensation
    ctl.estimator = UIOEstimator.from_system(
        case.system, case.delay, c.Ts, c.gain_right, c.gain_left,
        c.initial_right, c.initial_left, omega_sign="printed", project=False)
    s = case.simulation
    r = simulate(build_plant(case), ctl, t_final=s.t_final, h=s.step, x0=s.x0,
                 xdot0=s.xdot0)
    right, left = r.final_estimates()
    assert not _within(right, 0.9, 0.2) and not _within(left, 0.75, 0.2)
    assert right[0, 0] < 0  # driven to a negative "magnitude"
    assert r.max_abs_x_last10()[0] > 100 * case1_runs.max_abs_x_last10()[1]


def test_case2_all_four_break_points():
    r = simulate_case(load_case("case2"))
    right, left = r.final_estimates()
    assert _within(right[0], [1.1, 0.9], 0.02) and _within(left[0], [0.7, 0.6], 0.02)
    assert r.max_abs_x_last10()[0] < 1e-3


def test_case3_with_excitation_both_within_5pct():
    r = simulate_case(load_case("case3", ["simulation.t_final=40.0"]))
    right, left = r.final_estimates()
    assert _within(right, 0.04, 0.05) and _within(left, 0.03, 0.05)
    assert not r.diverged[0]


def test_case3_without_excitation_left_estimate_polarised():
    r = simulate_case(load_case("case3", ["simulation.t_final=15.0",
                                          "compensation.excitation.duration=0.0"]))
    right, left = r.final_estimates()
    assert _within(right, 0.04, 0.05)
    # the left estimate stays near its initial 0.02, far from 0.03
    assert abs(left[0, 0] - 0.02) < 0.25 * abs(0.03 - 0.02)


def test_case4_discrete_fsp_unstable_plant():
    r = simulate_case(load_case("case4"))
    right, left = r.final_estimates()
    assert _within(right, 0.5, 0.02) and _within(left, 0.5, 0.02)
    assert not r.diverged[0]
    assert r.max_abs_x_last10()[0] < 1e-3 * 0.1


def test_case1_model_error_and_noise_point():
    """alpha = +0.05 on M, C, K, tau with sensor noise (power 1e-3, T = 0.1 s), Figs 4.11-4.18.

    With Simulink's convention (variance P / T = 0.01, std 0.1 on every x and x' channel)
    the loop stays bounded and the estimates settle around the true values, but the noise
    biases and dithers them (docs/closed-loop.md); at a lower noise power they converge.
    """
    me = ["simulation.model_error.alpha_M=0.05", "simulation.model_error.alpha_C=0.05",
          "simulation.model_error.alpha_K=0.05", "simulation.model_error.alpha_tau=0.05",
          "simulation.noise.sample_time=0.1", "simulation.noise.seed=11"]
    r = simulate_case(load_case("case1", me + ["simulation.noise.power=1e-3"]))
    assert not r.diverged[0]
    late = r.t > 0.5 * r.t[-1]
    assert _within(r.right[late].mean(axis=0), 0.9, 0.35)
    assert _within(r.left[late].mean(axis=0), 0.75, 0.35)
    assert r.max_abs_x_last10()[0] < 0.25 * 3.0
    # finding N3 (validation.md): the bias is upwards in every realisation; over seeds 0-19
    # the second-half means are b_r 0.98-1.13, b_l 0.84-0.99 (+9 % / +13 % at least)
    many = simulate_case(load_case("case1", me + ["simulation.noise.power=1e-3"]),
                         batch_overrides={"simulation.noise.seed": list(range(20))})
    late = many.t > 0.5 * many.t[-1]
    br, bl = many.right[late].mean(axis=0), many.left[late].mean(axis=0)
    assert br.size == bl.size == 20
    assert np.all(br > 1.05 * 0.9) and np.all(bl > 1.05 * 0.75)
    assert np.mean(br) > 1.1 * 0.9 and np.mean(bl) > 1.1 * 0.75
    quiet = simulate_case(load_case("case1", me + ["simulation.noise.power=1e-8"]))
    right, left = quiet.final_estimates()
    assert _within(right, 0.9, 0.02) and _within(left, 0.75, 0.02)
    assert quiet.max_abs_x_last10()[0] < 1e-2


def test_case1_sweep_limits_bounded_at_both_ends():
    """alpha_tau = +-0.08, alpha_M = +-0.20, alpha_C = alpha_K = +-0.25 (Figs 4.12-4.15)."""
    z = [0.0] * 8
    aM, aC, aK, at = list(z), list(z), list(z), list(z)
    aM[0], aM[1] = -0.20, 0.20
    aC[2], aC[3] = -0.25, 0.25
    aK[4], aK[5] = -0.25, 0.25
    at[6], at[7] = -0.08, 0.08
    r = simulate_case(load_case("case1"), batch_overrides={
        "simulation.model_error.alpha_M": aM, "simulation.model_error.alpha_C": aC,
        "simulation.model_error.alpha_K": aK, "simulation.model_error.alpha_tau": at})
    assert not r.diverged.any()
    assert np.all(r.max_abs_x_last10() < 0.1 * 3.0)
