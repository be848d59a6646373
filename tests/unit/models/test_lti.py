"""Discrete LTI blocks: exact discretisation, realisation, batching, interop, delay line."""

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig

from receptance.errors import ModelError, SimulationError
from receptance.models.lti import (
    DelayLine,
    DiscreteStateSpace,
    discretize,
    foh_matrices,
    tf_to_ss,
    zoh_matrices,
)

A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 0.5], [0.1, 0.0, -1.0]])
B = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.2]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.3, 1.0]])
D = np.array([[0.0, 0.1], [0.0, 0.0]])


def test_zoh_matches_scipy():
    h = 0.07
    Ad, Bd = zoh_matrices(A, B, h)
    ref = sig.cont2discrete((A, B, C, D), h, method="zoh")
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, ref[1], rtol=1e-12, atol=1e-14)


def test_zoh_is_exact_for_held_input():
    rng = np.random.default_rng(1)  # this test's own stream
    h = 0.2
    Ad, Bd = zoh_matrices(A, B, h)
    x0 = rng.normal(size=3)
    u = rng.normal(size=2)
    # x(h) = e^{Ah} x0 + A^-1 (e^{Ah} - I) B u
    exact = sla.expm(A * h) @ x0 + np.linalg.solve(A, (sla.expm(A * h) - np.eye(3)) @ B @ u)
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, exact, rtol=1e-12)


def test_foh_is_exact_for_ramp_input():
    rng = np.random.default_rng(1)  # this test's own stream
    h = 0.3
    Ad, G0, G1 = foh_matrices(A, B, h)
    u0, u1 = rng.normal(size=2), rng.normal(size=2)
    x0 = rng.normal(size=3)
    # reference: u(t) = u0 + (u1 - u0) t / h via the augmented autonomous system
    n, p = 3, 2
    aug = np.zeros((n + 2 * p, n + 2 * p))
    aug[:n, :n] = A
    aug[:n, n : n + p] = B  # state u(t)
    aug[n : n + p, n + p :] = np.eye(p)  # u' = slope
    z0 = np.r_[x0, u0, (u1 - u0) / h]
    exact = (sla.expm(aug * h) @ z0)[:n]
    np.testing.assert_allclose(Ad @ x0 + G0 @ u0 + G1 @ (u1 - u0), exact, rtol=1e-11)


def test_foh_discretize_matches_scipy_foh():
    h = 0.05
    sysd = discretize(A, B, C, D, h, method="foh")
    ref = sig.cont2discrete((A, B, C, D), h, method="foh")
    z = np.exp(1j * np.array([0.3, 1.0, 2.5]))
    Href = (
        ref[2]
        @ np.linalg.solve(z[:, None, None] * np.eye(3) - ref[0], np.broadcast_to(ref[1], (3, 3, 2)))
        + ref[3]
    )
    np.testing.assert_allclose(sysd.frequency_response(z), Href, rtol=1e-10)


def test_tf_to_ss_frequency_response():
    num, den = [2.0, 0.0, -1.0, 3.0], [1.0, 0.4, 2.0, 0.3]
    Ar, Br, Cr, Dr = tf_to_ss(num, den)
    s = np.array([0.1j, 1 + 1j, -2.0 + 0.5j])
    H = (Cr @ np.linalg.solve(s[:, None, None] * np.eye(3) - Ar, np.broadcast_to(Br, (3, 3, 1))))[
        :, 0, 0
    ] + Dr[0, 0]
    np.testing.assert_allclose(H, np.polyval(num, s) / np.polyval(den, s), rtol=1e-12)
    # leading zeros and a non-monic denominator
    Ar, Br, Cr, Dr = tf_to_ss([0.0, 1.0, 2.0], [2.0, 1.0, 4.0])
    H = (Cr @ np.linalg.solve(s[:, None, None] * np.eye(2) - Ar, np.broadcast_to(Br, (3, 2, 1))))[
        :, 0, 0
    ] + Dr[0, 0]
    np.testing.assert_allclose(H, np.polyval([1, 2], s) / np.polyval([2, 1, 4], s), rtol=1e-12)
    with pytest.raises(ModelError, match="improper"):
        tf_to_ss([1.0, 0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ModelError, match="zero polynomial"):
        tf_to_ss([1.0], [0.0])


def test_static_gain_realisation():
    sys_ = DiscreteStateSpace.from_tf([3.0], [2.0], 0.1)
    assert sys_.n_states == 0
    sys_.reset(2)
    np.testing.assert_allclose(sys_.step(np.array([[1.0], [2.0]])), [[1.5], [3.0]])


def test_batch_equals_separate_runs():
    rng = np.random.default_rng(1)  # this test's own stream
    h = 0.1
    sysd = discretize(A, B, C, D, h)
    U = rng.normal(size=(30, 4, 2))
    sysd.reset(4)
    Y = sysd.simulate(U)
    for b in range(4):
        sysd.reset(1)
        y1 = sysd.simulate(U[:, b : b + 1, :])
        np.testing.assert_allclose(Y[:, b : b + 1, :], y1, rtol=1e-13, atol=1e-15)
    # against scipy's dlsim for one channel
    ref = sig.dlsim((sysd.A, sysd.B, sysd.C, sysd.D, h), U[:, 0, :])[1]
    np.testing.assert_allclose(Y[:, 0, :], ref, rtol=1e-10, atol=1e-12)


def test_output_and_advance_protocol():
    sysd = discretize(A, B, C, np.zeros((2, 2)), 0.1)
    sysd.reset(2, x0=[1.0, 0.0, 0.0])
    y = sysd.output()  # no feedthrough: u may be omitted
    np.testing.assert_allclose(y, np.tile(C @ [1.0, 0, 0], (2, 1)))
    with pytest.raises(SimulationError, match="expected"):
        sysd.advance(np.zeros((3, 2)))
    withD = discretize(A, B, C, D, 0.1)
    with pytest.raises(SimulationError, match="feedthrough"):
        withD.output()
    with pytest.raises(SimulationError, match="batch"):
        withD.reset(0)
    assert not sysd.state.flags.writeable


def test_repeat_applies_block_per_channel():
    rng = np.random.default_rng(1)  # this test's own stream
    base = DiscreteStateSpace.from_tf([1.0, 0.2], [1.0, -0.5], 0.1)
    rep = base.repeat(3)
    U = rng.normal(size=(20, 1, 3))
    rep.reset(1)
    Y = rep.simulate(U)
    for c in range(3):
        base.reset(1)
        np.testing.assert_allclose(Y[:, :, c : c + 1], base.simulate(U[:, :, c : c + 1]))


def test_control_round_trip():
    sysd = discretize(A, B, C, D, 0.1)
    cs = sysd.to_control()
    assert isinstance(cs, control.StateSpace) and cs.dt == 0.1
    back = DiscreteStateSpace.from_control(cs)
    np.testing.assert_array_equal(back.A, sysd.A)
    assert back.dt == 0.1
    # a continuous system is ZOH-discretised
    cont = control.ss(A, B, C, D)
    d2 = DiscreteStateSpace.from_control(cont, dt=0.1)
    ref = control.sample_system(cont, 0.1, method="zoh")
    np.testing.assert_allclose(d2.A, ref.A, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(d2.B, ref.B, rtol=1e-10, atol=1e-13)
    # a transfer function
    tf = control.tf([1.0, 0.5], [1.0, -1.2, 0.4], 0.2)
    d3 = DiscreteStateSpace.from_control(tf)
    z = np.exp(1j * np.array([0.2, 1.3]))
    np.testing.assert_allclose(d3.frequency_response(z)[:, 0, 0], tf(z), rtol=1e-12)
    with pytest.raises(ModelError, match="continuous"):
        DiscreteStateSpace.from_control(cont)
    with pytest.raises(ModelError, match="disagrees"):
        DiscreteStateSpace.from_control(cs, dt=0.2)
    with pytest.raises(ModelError, match="expected"):
        DiscreteStateSpace.from_control("not a system")


def test_poles_and_spectral_radius():
    sysd = DiscreteStateSpace.from_tf([1.0], np.poly([0.5, -0.8]), 1.0)
    np.testing.assert_allclose(np.sort(sysd.poles().real), [-0.8, 0.5])
    assert sysd.spectral_radius() == pytest.approx(0.8)


@pytest.mark.parametrize("d", [0, 1, 4])
def test_delay_line(d):
    rng = np.random.default_rng(1)  # this test's own stream
    line = DelayLine(d, 2)
    line.reset(3)
    U = rng.normal(size=(12, 3, 2))
    out = np.array([line.step(U[k]) for k in range(12)])
    np.testing.assert_array_equal(out[d:], U[: 12 - d])
    np.testing.assert_array_equal(out[:d], 0.0)


def test_delay_line_peek_push():
    line = DelayLine(3, 1)
    line.reset(1)
    vals = []
    for k in range(8):
        vals.append(line.peek()[0, 0])
        line.push(np.array([[float(k)]]))
    assert vals == [0, 0, 0, 0, 1, 2, 3, 4]
    with pytest.raises(SimulationError, match="whole"):
        DelayLine(1.5, 1)
    with pytest.raises(SimulationError, match="expected"):
        line.push(np.zeros((2, 1)))
    with pytest.raises(SimulationError, match="nothing stored"):
        DelayLine(0, 1).peek()


def test_discretize_bad_input():
    with pytest.raises(SimulationError, match="positive"):
        zoh_matrices(A, B, 0.0)
    with pytest.raises(ModelError, match="method"):
        discretize(A, B, C, D, 0.1, method="tustin")
    with pytest.raises(ModelError, match="square"):
        DiscreteStateSpace(np.zeros((2, 3)), B, C, D, 0.1)


def test_foh_started_block_is_second_order_accurate():
    """Sampled smooth input: FOH (started from zero state) error O(h^2), ZOH O(h)."""
    Ac, Bc, Cc, Dc = tf_to_ss([-0.39, 0.15, 1.0], [0.125, 0.75, 1.5, 1.0])
    t = np.linspace(0.0, 10.0, 40001)
    u = np.sin(1.3 * t) + 0.5 * np.cos(0.4 * t) + 0.3
    _, yc, _ = sig.lsim((Ac, Bc, Cc, Dc), u, t)
    errs = {"zoh": [], "foh": []}
    for h in (0.1, 0.05):
        k = round(h / (t[1] - t[0]))
        for method in errs:
            blk = discretize(Ac, Bc, Cc, Dc, h, method)
            blk.start(np.array([[u[0]]]))
            y = blk.simulate(u[::k, None, None])[:, 0, 0]
            errs[method].append(np.max(np.abs(y - yc[::k])))
    assert 1.8 < errs["zoh"][0] / errs["zoh"][1] < 2.2
    assert errs["foh"][0] / errs["foh"][1] > 3.5
    assert errs["foh"][1] < 0.05 * errs["zoh"][1]
    with pytest.raises(SimulationError, match="u0"):
        blk.start(np.zeros((1, 2)))
