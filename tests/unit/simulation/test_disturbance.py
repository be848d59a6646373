"""Input disturbances (issue 15): the signals against their definitions, the loop's steady
state against the receptance, the engines against each other, bad input refused."""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.models.system import SecondOrderSystem
from receptance.simulation.disturbance import InputDisturbance
from receptance.simulation.simulate import TruePlant, simulate

F1, G1 = np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]])
#: Test case I's structure with damping in both modes (its open loop is marginal)
DAMPED = SecondOrderSystem(np.eye(2), [[2.0, -0.5], [-0.5, 2.0]], [[3.0, -2.0], [-2.0, 3.0]],
                           [[1.0], [0.0]])


def _ctl(F=F1, G=G1, Ts=0.1):
    return Controller(F, G, Ts, inverse="none")


def test_a_step_settles_at_the_static_closed_loop_receptance(sys1):
    """``x(inf) = H_cl(0) B d``, ``H_cl`` the receptance of ``M s^2 + (C - BF) s + K - BG``
    (the delay does not move a steady state); without feedback ``H(0) B d``."""
    d = np.array([0.7])
    w = InputDisturbance("step", amplitude=d, time=0.3)
    for sys_, F, G, tau in ((sys1, F1, G1, 0.2), (DAMPED, 0.0 * F1, 0.0 * G1, 0.0)):
        r = simulate(TruePlant(sys_, tau), _ctl(F, G), t_final=80.0, h=0.01,
                     x0=[0.0, 0.0], xdot0=[0.0, 0.0], input_disturbance=w.force(sys_.B))
        want = (sys_.closed_loop(F, G).receptance(0.0) @ sys_.B @ d).real
        np.testing.assert_allclose(r.x[-1, 0], want, rtol=1e-8, atol=1e-10)
        assert np.all(r.x[r.t < 0.3] == 0.0)  # nothing before it starts
        assert np.max(np.abs(want)) > 0.1


def test_a_sine_is_shaped_by_the_receptance():
    """Open loop, after the transient: amplitude ``|H(i w) B a|`` (held per base step:
    ``(w h)^2 / 24`` of amplitude error, far below the tolerance)."""
    a, f = 0.5, 0.3
    w = InputDisturbance("sine", amplitude=a, frequency=f)
    r = simulate(TruePlant(DAMPED, 0.0), _ctl(0.0 * F1, 0.0 * G1), t_final=60.0, h=0.005,
                 x0=[0.0, 0.0], xdot0=[0.0, 0.0], record_every=0.005,
                 input_disturbance=w.force(DAMPED.B))
    late = r.t > 60.0 - 2.0 / f
    want = np.abs(DAMPED.receptance(2j * np.pi * f) @ DAMPED.B[:, 0]) * a
    np.testing.assert_allclose(np.max(np.abs(r.x[late, 0]), axis=0), want, rtol=2e-3)


def test_signals_match_their_definitions():
    t = np.linspace(-1.0, 5.0, 601)
    s = InputDisturbance("sine", amplitude=[[1.0, 2.0]], frequency=0.5, phase=0.2, time=1.0)
    got = s.signal(t, 2, 1)
    want = np.where(t >= 1.0, np.sin(np.pi * (t - 1.0) + 0.2), 0.0)
    np.testing.assert_allclose(got[:, 0, 0], want, atol=1e-15)
    np.testing.assert_allclose(got[:, 0, 1], 2.0 * want, atol=1e-15)
    tab = InputDisturbance("table", times=[0.0, 1.0, 3.0], values=[[0.0], [2.0], [-2.0]])
    np.testing.assert_allclose(tab.signal(np.array([-1.0, 0.5, 2.0, 9.0]), 1, 1)[:, 0, 0],
                               [0.0, 1.0, 0.0, -2.0])
    # per-scenario frequencies: one column each
    fs = InputDisturbance("sine", frequency=[0.1, 0.4])
    np.testing.assert_allclose(fs.signal(t, 1, 2)[:, 1, 0], np.where(
        t >= 0.0, np.sin(0.8 * np.pi * t), 0.0), atol=1e-15)


def test_noise_is_held_seeded_and_has_its_power():
    """Band-limited white noise: held over ``sample_time``, variance ``power /
    sample_time``, one stream per input, the same values whatever the horizon asked."""
    nz = InputDisturbance("noise", power=0.02, sample_time=0.05, seed=3)
    t = np.arange(0.0, 500.0, 0.01)
    w = nz.signal(t, 2, 1)[:, 0, :]
    held = w.reshape(-1, 5, 2)
    assert np.all(held == held[:, :1, :])
    v = held[:, 0, :]
    np.testing.assert_allclose(v.var(axis=0), 0.02 / 0.05, rtol=0.05)
    assert abs(np.corrcoef(v.T)[0, 1]) < 0.05
    again = InputDisturbance("noise", power=0.02, sample_time=0.05, seed=3)
    np.testing.assert_array_equal(again.signal(t[:50], 2, 1)[:, 0, :], w[:50])
    other = InputDisturbance("noise", power=0.02, sample_time=0.05, seed=4)
    assert not np.array_equal(other.signal(t[:50], 2, 1), w[None, :50])


def test_engines_agree_with_an_input_disturbance(sys1):
    w = InputDisturbance("sine", amplitude=0.4, frequency=[0.2, 0.35, 0.5])
    plant = TruePlant(sys1, 0.2, alpha_tau=[0.0, 0.0337, -0.05])
    kw = dict(t_final=5.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
              input_disturbance=w.force(sys1.B, 3))
    a = simulate(plant, _ctl(), engine="numpy", **kw)
    b = simulate(plant, _ctl(), engine="compiled", **kw)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x[:, 0], a.x[:, 1])


@pytest.mark.parametrize("kw, match", [
    (dict(kind="pulse"), "kind must be one of"),
    (dict(kind="table", times=[0.0, 1.0, 1.0], values=[1.0, 2.0, 3.0]), "strictly increasing"),
    (dict(kind="table", times=[0.0, 1.0]), "needs times and values"),
    (dict(kind="noise", power=-1.0), "power >= 0"),
    (dict(kind="sine", frequency=-2.0), ">= 0 Hz"),
    (dict(kind="step", amplitude=np.nan), "finite"),
])
def test_bad_disturbances_are_refused(kw, match):
    with pytest.raises(SimulationError, match=match):
        InputDisturbance(**kw)


@pytest.mark.parametrize("kind", ["sine", "noise", "table"])
def test_the_force_tables_a_chunk_as_it_answers_one_time(sys2, kind):
    """``simulate`` tables a Force per chunk: the same values as calling it per step, and a
    run through the table equals a run through a plain callable."""
    kw = dict(sine=dict(amplitude=[[0.3, -0.2], [0.1, 0.4]], frequency=[0.2, 0.7]),
              noise=dict(power=0.01, sample_time=0.05, seed=5),
              table=dict(times=[0.0, 1.0, 2.5], values=[[0.0, 1.0], [0.5, -1.0], [0.2, 0.0]]))
    f = InputDisturbance(kind, **kw[kind]).force(sys2.B, 2)
    t = np.arange(0.0, 3.0, 0.01)
    tab = f.table(t, 2)
    assert tab.shape == (t.size, 2, 2)
    each = np.stack([f(ti).T for ti in t])
    np.testing.assert_allclose(tab, each, rtol=1e-15, atol=1e-16)
    ctl = Controller(np.zeros((2, 2)), np.zeros((2, 2)), 0.1, inverse="none")
    run = dict(t_final=3.0, h=0.01, x0=[0.0, 0.0], xdot0=[0.0, 0.0], batch=2, engine="numpy")
    a = simulate(TruePlant(sys2, 0.2), ctl, input_disturbance=f, **run)
    b = simulate(TruePlant(sys2, 0.2), ctl, input_disturbance=lambda s: f(s), **run)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(a.x)) > 1e-4
