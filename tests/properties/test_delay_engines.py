"""A time-varying true delay (issue 15): the packets' schedule against its definition, the
renderings against each other, and the loop against an independent replay by solve_ivp."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.simulation.delay import DelayVariation, plan, schedule
from receptance.simulation.simulate import TruePlant, simulate


def _gains(Ts=0.1):
    return Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), Ts, inverse="none")


def _applied(a, t, order):
    """The packet applied at ``t``, from the definition (-1: none arrived)."""
    if order == "newest":
        got = np.flatnonzero(a <= t)
        return int(got.max()) if got.size else -1
    ok = np.flatnonzero(np.maximum.accumulate(a) <= t)
    return int(ok.max()) if ok.size else -1


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 4.0), min_size=2, max_size=12), st.sampled_from([1, 2, 3]),
       st.sampled_from(["newest", "fifo"]))
def test_schedule_applies_the_packet_the_network_would(taus, c, order):
    """At every instant, the piece in force holds the packet newest-wins (FIFO) applies."""
    h = 0.25
    tau = np.array([taus])
    K = tau.shape[1]
    total = (K - 1) * c + 8
    offset, start, live = schedule(tau, c * h, h, c, total, order)
    pl = plan(tau, c * h, h, c, total, order)
    for j0, j1 in ((0, 3), (3, total + 1), (5, 5)):  # a run's chunks: the same rows
        for got, want in zip(pl.rows(j0, j1), (offset, start, live), strict=True):
            np.testing.assert_array_equal(got, want[j0:j1])
    assert pl.max_offset == offset.max()
    a = np.arange(K) * c * h + tau[0]
    for j in range(total + 1):
        for f in np.linspace(0.0, 0.999, 7):
            t = (j + f) * h
            p = int(np.searchsorted(start[j, :, 0], f, side="right")) - 1
            want = _applied(a, t, order)
            if any(abs(t - ai) <= 2e-9 * max(h, abs(ai)) for ai in a):
                continue  # at an arrival (snapped to a step within 1e-9 of it): either side
            if want < 0:
                assert not live[j, p, 0]
            else:
                assert live[j, p, 0] and offset[j, p, 0] == j - want * c


def test_out_of_order_packets_newest_wins_and_fifo():
    """Packet 1 overtakes packet 0: newest-wins never applies 0; FIFO holds 1 until 0 came."""
    tau = np.array([[2.5, 0.8, 1.0]])  # sent at 0, 1, 2 s: arrive at 2.5, 1.8, 3.0 s
    for order, first in (("newest", 1.8), ("fifo", 2.5)):
        offset, start, live = schedule(tau, 1.0, 1.0, 1, 5, order)
        assert live[1, 1, 0] == (order == "newest") and not live[1, 0, 0]
        step = int(first)
        assert start[step, 1, 0] == pytest.approx(first - step)
        assert offset[step, 1, 0] == step - 1  # packet 1 (0 is never applied)
        assert offset[3, 0, 0] == 3 - 2  # packet 2 from 3.0 s on


def test_time_varying_delay_engines_agree_bit_for_bit(sys1):
    """Seeded jitter per scenario (out of order: bound > Ts/2), the controller packed:
    numpy and numba give the same numbers (issue 15 asks <= 1e-12; they are equal)."""
    var = DelayVariation("jitter", amplitude=[0.08, 0.16, 0.12], seed=[1, 2, 3])
    plant = TruePlant(sys1, 0.25, alpha_tau=[0.0, 0.1, -0.1], alpha_K=[0.0, 0.02, -0.01],
                      delay_variation=var)
    kw = dict(t_final=4.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0], record_every=0.01)
    a = simulate(plant, _gains(), engine="numpy", **kw)
    b = simulate(plant, _gains(), engine="compiled", **kw)
    assert (a.info["kernel"], b.info["kernel"]) == ("interpreted", "compiled")
    for k in ("x", "xdot", "u_bar", "delay_steps"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert np.max(np.abs(a.x)) > 0.3


def _replay(plant, var, r, sys_, Ts, order):
    """The plant driven by the recorded commands through the network, by solve_ivp."""
    from scipy.integrate import solve_ivp

    A, Bs = sys_.first_order()
    t_send = r.t  # record_every = Ts: one recorded command per packet
    u = r.u_bar[:, 0, 0]
    tau = var.delays(t_send, plant.true_delay(1), np.ones(1))[0]
    a = t_send + tau
    switch = np.unique(np.concatenate([a[a < r.t[-1]], r.t]))
    y = np.concatenate([r.x[0, 0], r.xdot[0, 0]])
    out = {0.0: y}
    for t0, t1 in zip(switch[:-1], switch[1:], strict=True):
        k = _applied(a, 0.5 * (t0 + t1), order)
        f = Bs[:, 0] * (u[k] if k >= 0 else 0.0)
        y = solve_ivp(lambda _t, y, f=f: A @ y + f, (t0, t1), y, rtol=1e-12,
                      atol=1e-14).y[:, -1]
        out[float(t1)] = y
    return np.array([out[float(t)] for t in r.t])


@pytest.mark.parametrize("order, var", [
    ("newest", dict(kind="jitter", amplitude=0.14, seed=7)),
    ("fifo", dict(kind="jitter", amplitude=0.14, seed=7)),
    ("newest", dict(kind="step", amplitude=0.0537, time=1.234)),
    ("newest", dict(kind="ramp", amplitude=0.1713, time=0.5, duration=2.3)),
    ("fifo", dict(kind="sine", amplitude=0.15, frequency=0.9, phase=0.3)),
    ("newest", dict(kind="table", table=([0.0, 2.0, 4.5], [0.2, 0.3333, 0.05]))),
])
def test_time_varying_delay_matches_a_replay_by_solve_ivp(sys1, order, var):
    """Independent of the loop: the recorded commands, sent through the network by the
    definition of newest-wins / FIFO and integrated by RK45 between the arrivals, give the
    recorded states (the issue's 1e-9; delays that fit no step, every profile)."""
    var = DelayVariation(**var, order=order)
    plant = TruePlant(sys1, 0.2, delay_variation=var)
    r = simulate(plant, _gains(), t_final=6.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                 engine="numpy")
    xs = _replay(plant, var, r, sys1, 0.1, order)
    err = np.max(np.abs(xs - np.concatenate([r.x[:, 0], r.xdot[:, 0]], axis=1)))
    assert err < 1e-9, err


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_a_constant_variation_is_the_constant_delay_loop(sys1, engine):
    """A whole number of steps: bit for bit with the constant-delay loop (one piece per
    step, its matrix the same ``Bd``); a fraction of a step (the two-piece ZOH split of the
    constant loop against the pieces' ``Gamma`` differences): to rounding."""
    kw = dict(t_final=10.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0], engine=engine)
    a = simulate(TruePlant(sys1, 0.2), _gains(), **kw)
    b = simulate(TruePlant(sys1, 0.2, delay_variation=DelayVariation("constant")), _gains(),
                 **kw)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u_bar, b.u_bar)
    assert np.max(np.abs(a.x)) > 0.1
    a = simulate(TruePlant(sys1, 0.2, alpha_tau=0.0685), _gains(), **kw)
    b = simulate(TruePlant(sys1, 0.2, delay_variation=DelayVariation(
        "constant", amplitude=0.2 * 0.0685)), _gains(), **kw)
    assert np.max(np.abs(a.x - b.x)) < 1e-13
    np.testing.assert_allclose(a.delay_steps, b.delay_steps, rtol=1e-14)


def test_a_varying_delay_does_not_depend_on_the_base_step(sys1):
    """The arrivals split the steps exactly: a 20x finer base step gives the same run."""
    var = DelayVariation("sine", amplitude=0.0913, frequency=0.37)
    plant = TruePlant(sys1, 0.2137, delay_variation=var)
    kw = dict(t_final=6.0, x0=[1.0, 0.5], xdot0=[0.0, 0.0], record_every=0.1,
              engine="compiled")
    a = simulate(plant, _gains(), h=0.01, **kw)
    b = simulate(plant, _gains(), h=0.0005, **kw)
    assert np.max(np.abs(a.x - b.x)) < 1e-10
    assert np.max(np.abs(a.x)) > 0.3


@pytest.mark.parametrize("var, match", [
    (dict(kind="jitter", amplitude=0.3), "larger than the mean delay"),
    (dict(kind="table", table=([0.0, 2.0, 1.0], [0.1, 0.2, 0.3])), "strictly increasing"),
    (dict(kind="table", table=([0.0, 1.0], [0.1, -0.2])), ">= 0"),
    (dict(kind="sine", amplitude=0.5, frequency=1.0), "negative"),
    (dict(kind="ramp", amplitude=0.1), "duration"),
    (dict(kind="step", order="lifo"), "newest"),
])
def test_bad_delay_variations_are_refused(sys1, var, match):
    with pytest.raises(SimulationError, match=match):
        simulate(TruePlant(sys1, 0.2, delay_variation=DelayVariation(**var)), _gains(),
                 t_final=2.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0])


def test_two_inputs_with_a_varying_delay_agree_and_match_the_replay(sys2):
    """Two actuators share the network (one packet carries both commands): numpy = numba,
    and the states match the definition's replay by RK45."""
    from scipy.integrate import solve_ivp

    var = DelayVariation("sine", amplitude=0.07, frequency=0.8, order="fifo")
    plant = TruePlant(sys2, 0.23, delay_variation=var)
    ctl = Controller(np.array([[-1.0, -0.5], [-0.3, -1.0]]), np.array([[-0.5, 0.0],
                                                                       [0.0, -0.5]]),
                     0.1, inverse="none")
    kw = dict(t_final=4.0, h=0.01, x0=[1.0, -0.5], xdot0=[0.0, 0.2])
    a = simulate(plant, ctl, engine="numpy", **kw)
    b = simulate(plant, ctl, engine="compiled", **kw)
    np.testing.assert_array_equal(a.x, b.x)
    A, Bs = sys2.first_order()
    tau = var.delays(a.t, plant.true_delay(1), np.ones(1))[0]
    arr = a.t + tau
    y = np.concatenate([a.x[0, 0], a.xdot[0, 0]])
    switch = np.unique(np.concatenate([arr[arr < a.t[-1]], a.t]))
    out = {0.0: y}
    for t0, t1 in zip(switch[:-1], switch[1:], strict=True):
        k = _applied(arr, 0.5 * (t0 + t1), "fifo")
        f = Bs @ (a.u_bar[k, 0] if k >= 0 else np.zeros(2))
        y = solve_ivp(lambda _t, y, f=f: A @ y + f, (t0, t1), y, rtol=1e-12,
                      atol=1e-14).y[:, -1]
        out[float(t1)] = y
    xs = np.array([out[float(t)] for t in a.t])
    assert np.max(np.abs(xs - np.concatenate([a.x[:, 0], a.xdot[:, 0]], axis=1))) < 1e-9
