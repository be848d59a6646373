"""Unit tests of the UIO, the reference [15] scheme, the excitation and Appendix C."""

import numpy as np
import pytest

from receptance.control.adaptive import (
    FixedBreakPoints,
    Reference15Estimator,
    SquareWave,
    UIOEstimator,
    small_gain_check,
)
from receptance.errors import DesignError


def _open_loop(sys_, Ts, d, ubar_seq, xi0):
    zoh = sys_.zoh(Ts)
    xi = [np.asarray(xi0, float)]
    m = sys_.m
    for k in range(len(ubar_seq)):
        u = ubar_seq[k - d] if k - d >= 0 else np.zeros(m)
        xi.append(zoh.Ad @ xi[-1] + zoh.Bd @ u)
    return np.array(xi)


def test_omega_is_ubar_minus_v_with_delay(sys2):
    """omega[k-d-1] = ubar[k-d-1] - v[k-d-1] on the nominal plant (eqs. 4.10-4.12 corrected)."""
    Ts, d = 0.1, 3
    rng = np.random.default_rng(1)
    steps = 40
    v = rng.normal(size=(steps, 2))
    ubar = v + rng.normal(scale=0.3, size=(steps, 2))
    xi = _open_loop(sys2, Ts, d, ubar, [0.3, -0.2, 0.1, 0.0])
    est = UIOEstimator.from_system(sys2, d * Ts, Ts, [1.0, 1.0], [1.0, 1.0], [0.5, 0.5], [0.5, 0.5])
    est.reset(1)
    seen = []
    for k in range(steps):
        est.observe(xi[k][None])
        if k >= d + 1:
            seen.append((k, est.omega[0].copy()))
        est.push(v[k][None])
    for k, om in seen:
        np.testing.assert_allclose(om, ubar[k - d - 1] - v[k - d - 1], atol=1e-9)


def test_gating_and_direction(sys1):
    """br moves only when v > 0, bl only when v < 0; too-large estimates decrease."""
    Ts = 0.1
    est = UIOEstimator.from_system(sys1, 0.0, Ts, [2.0], [2.0], [1.0], [1.0])
    est.reset(1)
    zoh = sys1.zoh(Ts)
    xi = np.zeros(4)
    # overcompensation: ubar - v = +0.1 whenever v != 0
    for v in (0.5, 0.5, -0.5, -0.5, 0.0):
        est.observe(xi[None])
        est.push(np.array([[v]]))
        xi = zoh.Ad @ xi + zoh.Bd @ np.array([v + 0.1 * np.sign(v)])
    r_hist, l_hist = [], []
    est.reset(1)
    xi = np.zeros(4)
    for v in (0.5, 0.5, -0.5, -0.5, 0.0, 0.0):
        est.observe(xi[None])
        r_hist.append(est.right[0, 0])
        l_hist.append(est.left[0, 0])
        est.push(np.array([[v]]))
        xi = zoh.Ad @ xi + zoh.Bd @ np.array([v + 0.1 * np.sign(v)])
    r_hist, l_hist = np.array(r_hist), np.array(l_hist)
    # v>0 at instants 0,1 -> observed at 1,2 : br decreases there; bl unchanged
    assert r_hist[2] < r_hist[1] < r_hist[0]
    assert l_hist[2] == l_hist[0]
    # v<0 at instants 2,3 -> observed at 3,4: omega = -0.1 < 0 -> bl + K Ts omega decreases
    assert l_hist[4] < l_hist[3] < l_hist[2]
    assert r_hist[4] == r_hist[2]
    np.testing.assert_allclose(r_hist[1] - r_hist[2], 2.0 * Ts * 0.1, rtol=1e-9)


def test_projection_keeps_estimates_non_negative(sys1):
    est = UIOEstimator.from_system(sys1, 0.0, 0.1, [50.0], [50.0], [0.01], [0.01])
    zoh = sys1.zoh(0.1)
    xi = np.zeros(4)
    for k in range(10):
        est.observe(xi[None])
        v = 1.0 if k % 2 == 0 else -1.0
        est.push(np.array([[v]]))
        xi = zoh.Ad @ xi + zoh.Bd @ np.array([v + np.sign(v)])  # strong overcompensation
    assert est.right.min() >= 0 and est.left.min() >= 0
    assert not est.right.flags.writeable


def test_per_scenario_initial_estimates(sys1):
    est = UIOEstimator.from_system(sys1, 0.5, 0.1, [0.2], [0.2], [[0.0], [1.4], [2.0]], [1.0])
    est.reset(3)
    np.testing.assert_array_equal(est.right[:, 0], [0.0, 1.4, 2.0])
    np.testing.assert_array_equal(est.left[:, 0], [1.0, 1.0, 1.0])


@pytest.mark.parametrize("bad", [0.0, -0.1])
def test_bad_gains(sys1, bad):
    with pytest.raises(DesignError, match="gain"):
        UIOEstimator.from_system(sys1, 0.5, 0.1, [bad], [0.1], [1.0], [1.0])
    with pytest.raises(DesignError, match="gain"):
        Reference15Estimator(0.1, [0.1], [bad], [1.0], [1.0])


def test_negative_initial_and_delay_not_multiple(sys1):
    with pytest.raises(DesignError, match="magnitudes"):
        UIOEstimator.from_system(sys1, 0.5, 0.1, [0.1], [0.1], [1.0], [-1.4])
    with pytest.raises(DesignError, match="multiple"):
        UIOEstimator.from_system(sys1, 0.55, 0.1, [0.1], [0.1], [1.0], [1.0])


def test_reference15_converges_on_static_loop():
    """ubar measured directly: e = ubar - v drives br to the true value."""
    est = Reference15Estimator(0.1, [3.0], [3.0], [0.2], [2.0])
    br, bl = 0.9, 0.75
    v_seq = np.where(np.arange(400) % 2 == 0, 0.3, -0.3)
    ubar = np.zeros((1, 1))
    for v in v_seq:
        est.observe(ubar)
        vv = np.array([[v]])
        u_hat = vv + np.clip(1e6 * vv, -est.left, est.right)
        ubar = u_hat - np.clip(u_hat, -bl, br)
        est.push(vv)
    np.testing.assert_allclose([est.right[0, 0], est.left[0, 0]], [br, bl], rtol=1e-6)
    with pytest.raises(Exception, match="ubar"):
        est.observe(None)


def test_fixed_break_points():
    f = FixedBreakPoints([0.9], [0.75])
    f.reset(2)
    assert f.right.shape == (2, 1) and f.left[1, 0] == 0.75


def test_square_wave():
    w = SquareWave(0.01, 1.0, 2.0)
    ts = np.arange(0, 3, 0.001)
    vals = np.array([w(t) for t in ts])
    assert set(np.unique(vals)) == {-0.01, 0.0, 0.01}
    assert np.all(vals[ts >= 2.0] == 0.0)
    on = vals[ts < 2.0]
    assert abs(np.mean(on)) < 1e-3 * 0.01 + 1e-6  # zero mean over whole periods
    assert w(0.25) == 0.01 and w(0.75) == -0.01
    with pytest.raises(DesignError):
        SquareWave(0.01, 0.0)


def _p_norm_bruteforce(K, Ts, d):
    th = np.linspace(0, np.pi, 400001)
    zi = np.exp(-1j * th)
    P = zi / (1 - zi + K * Ts * zi ** (d + 1))
    return np.max(np.abs(P * (1 - zi))) * d


@pytest.mark.parametrize(
    "K,Ts,d,nd,rho",
    # docs/validation.md's figures (ERRATA E11 rounds them to 107.5, 104, 13.3; 0.990, ...)
    [(0.15, 0.1, 50, 107.51, 0.98994), (0.45, 0.001, 100, 104.23, 0.99953),
     (0.3, 0.1, 10, 13.26, 0.94978)],
)
def test_small_gain_numbers_of_errata_e11(K, Ts, d, nd, rho):
    rep = small_gain_check(K, Ts, d)
    assert rep.stable and not rep.satisfied
    assert rep.norm_times_d == pytest.approx(nd, abs=5e-3)  # to the printed 2 decimals
    assert rep.norm_times_d >= _p_norm_bruteforce(K, Ts, d) * (1 - 1e-9)
    assert rep.spectral_radius == pytest.approx(rho, abs=5e-6)  # to the printed 5 decimals
    assert "sufficient" in rep.text and "converge" in rep.text
    assert rep.to_dict()["norm_times_d"] == rep.norm_times_d


def test_small_gain_satisfied_and_unstable():
    ok = small_gain_check(0.5, 0.1, 0)  # no delay: the condition holds trivially
    assert ok.stable and ok.satisfied and "holds" in ok.text
    bad = small_gain_check(30.0, 0.1, 2)
    assert not bad.stable and "UNSTABLE" in bad.text
