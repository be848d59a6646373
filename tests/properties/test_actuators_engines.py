"""The actuator blocks of issue 14 (saturation, backlash, drifting dead zone) in the loop.

Written once in receptance.simulation.loop (``_actuator``), they must give the same numbers
in the compiled and the interpreted renderings, equal the numpy reference maps of
receptance.control.nonlinear.actuators on the recorded command, and, switched to no-ops,
leave today's loop unchanged.
"""

import numpy as np
import pytest

from receptance.control.nonlinear import dead_zone
from receptance.control.nonlinear.actuators import (
    Backlash,
    DeadZoneSchedule,
    Saturation,
    backlash,
    saturation,
)
from receptance.errors import SimulationError
from receptance.simulation import loop as lp
from receptance.simulation.simulate import TruePlant, simulate
from receptance.studies.build import build_controller, build_plant
from receptance.studies.cases import load_case

ARRAYS = ("x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left", "omega")

#: three scenarios, each with its own limits, widths and drifting break points
SAT = ([[1.0], [0.6], [np.inf]], [[-0.5], [-0.8], [-0.4]])
BL = ([[0.1], [0.0], [0.3]], [[0.2], [0.05], [0.3]], [[0.0], [0.1], [-0.2]])
SCHED = [DeadZoneSchedule.ramp(1.0, 6.0, 0.5, 1.5, 0.3, 0.6),
         DeadZoneSchedule.sinusoid(0.2, 0.9, 0.4, 0.75, 0.2, phase=1.0),
         DeadZoneSchedule.table([0.0, 2.0, 4.0, 9.0], [0.9, 0.9, 0.2, 0.4], [0.1, 0.7, 0.7, 0.3])]


def _case1(engine, t_final, *, sat=SAT, bl=BL, sched=SCHED, batch=3, record_every=None):
    case = load_case("case1")
    s = case.simulation
    nominal = build_plant(case, {})
    plant = TruePlant(nominal.system, nominal.delay, saturation=sat, backlash=bl,
                      deadzone_schedule=sched)
    ctl = build_controller(case, compiled=engine != "numpy")
    return simulate(plant, ctl, t_final=t_final, h=s.step, x0=s.x0, xdot0=s.xdot0,
                    batch=batch, engine=engine, record_every=record_every)


def test_compiled_equals_interpreted_with_every_actuator_block():
    a = _case1("numpy", 12.0)
    b = _case1("compiled", 12.0)
    assert a.info["kernel"] == "interpreted" and b.info["kernel"] == "compiled"
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    for k in range(3):  # a drifting dead zone's truth: the break points at the end
        rt, lt = SCHED[k].at(np.array([b.t[-1]]))
        np.testing.assert_array_equal(b.true_right[k], rt[0])
        np.testing.assert_array_equal(b.true_left[k], lt[0])
    ub = b.u_bar[:, :, 0]
    assert np.max(ub[:, 0]) <= 0.9 and np.min(ub[:, 0]) >= -0.3  # limits through the play
    assert np.ptp(b.u_hat) > 0.5  # the loop moved: a real comparison


def test_loop_equals_the_reference_maps_in_series():
    """u_bar = backlash(sat(dead_zone_t(u_hat))) sample by sample (recorded every step)."""
    r = _case1("numpy", 8.0, record_every=0.01)
    for b in range(3):
        rt, lt = SCHED[b].at(r.t)
        y = dead_zone(r.u_hat[:, b, :], rt, lt)
        y = saturation(y, SAT[0][b], SAT[1][b])
        y = backlash(y, BL[0][b], BL[1][b], initial=BL[2][b])
        np.testing.assert_allclose(r.u_bar[:, b, :], y, rtol=0, atol=1e-12)


def test_no_op_blocks_leave_todays_loop_unchanged():
    """Infinite limits, zero play and a constant schedule: the plain dead-zone loop's numbers."""
    case = load_case("case1")
    s = case.simulation
    nominal = build_plant(case, {})
    plain = simulate(nominal, build_controller(case, compiled=False), t_final=10.0, h=s.step,
                     x0=s.x0, xdot0=s.xdot0, engine="numpy")
    r, l_ = nominal.right[0], nominal.left[0]
    noop = TruePlant(nominal.system, nominal.delay, saturation=Saturation(np.inf, -np.inf),
                     backlash=Backlash(0.0), deadzone_schedule=DeadZoneSchedule.constant(r, l_))
    same = simulate(noop, build_controller(case, compiled=False), t_final=10.0, h=s.step,
                    x0=s.x0, xdot0=s.xdot0, engine="numpy")
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(plain, k), getattr(same, k), err_msg=k)
    np.testing.assert_array_equal(plain.true_right, same.true_right)


def test_flags_off_write_the_same_source():
    """The structure without actuator flags is today's: no new argument, no statement."""
    case = load_case("case1")
    ctl = build_controller(case)
    ctl.reset(1)
    from receptance.control import compiled as K

    pack = K.pack_controller(ctl, 1)
    off = lp.module_source(lp.structure(pack, shared=True, has_noise=False), 1)
    on = lp.module_source(lp.structure(pack, shared=True, has_noise=False, psat=True), 1)
    assert "act_hi" not in off and "act_hi" in on
    assert off == lp.module_source(lp.structure(pack, shared=True, has_noise=False,
                                                psat=False, pbl=False, pdzs=False), 1)


def test_vectors_and_per_scenario_interpreted_agree(monkeypatch):
    runs = []
    for vector_from in (1, 100):
        monkeypatch.setattr(lp, "VECTOR_FROM", vector_from)
        runs.append(_case1("numpy", 6.0))
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(runs[0], k), getattr(runs[1], k), err_msg=k)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(saturation=([1.0], [0.5])), "bracket zero"),
        (dict(backlash=([-0.1], [0.1])), "negative"),
        (dict(deadzone_schedule="ramp"), "DeadZoneSchedule"),
        (dict(right=[0.1], left=[0.1], deadzone_schedule=SCHED[0]), "not both"),
    ],
)
def test_true_plant_rejects_bad_actuators(sys1, kw, match):
    with pytest.raises(SimulationError, match=match):
        TruePlant(sys1, 0.0, **kw)


def test_a_user_controller_object_sees_the_same_actuator():
    """The loop around a controller object it calls back (the hook path) applies the same
    actuator statements: equal to the packed loop to the oracle's tolerance."""
    from receptance.control.controller import Controller

    class Mine(Controller):
        pass

    case = load_case("case1")
    s = case.simulation
    nominal = build_plant(case, {})
    plant = TruePlant(nominal.system, nominal.delay, saturation=SAT, backlash=BL,
                      deadzone_schedule=SCHED)
    runs = []
    for cls in (None, Mine):
        ctl = build_controller(case, compiled=False)
        if cls is not None:
            ctl.__class__ = cls
        runs.append(simulate(plant, ctl, t_final=8.0, h=s.step, x0=s.x0, xdot0=s.xdot0,
                             batch=3, engine="numpy"))
    a, b = runs
    from receptance.simulation.simulate import _pack_of

    assert _pack_of(ctl, 3) is None  # the second ran through the hook
    for k in ("x", "xdot", "v", "u_hat", "u_bar"):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k), rtol=0, atol=1e-9, err_msg=k)
    assert np.ptp(b.u_bar) > 0.1


def test_two_inputs_each_with_its_own_chain():
    """Test case II (m = 2): different blocks per input; compiled == interpreted, and each
    input's u_bar is its own chain of its own u_hat."""
    case = load_case("case2")
    s = case.simulation
    nominal = build_plant(case, {})
    sat = ([0.8, np.inf], [-0.3, -0.6])
    bl = ([0.05, 0.2], [0.1, 0.0])
    sched = DeadZoneSchedule.step(3.0, [0.2, 0.4], [0.5, 0.1], [0.3, 0.2], [0.1, 0.6])
    plant = TruePlant(nominal.system, nominal.delay, saturation=sat, backlash=bl,
                      deadzone_schedule=sched)
    runs = [simulate(plant, build_controller(case, compiled=eng != "numpy"), t_final=8.0,
                     h=s.step, x0=s.x0, xdot0=s.xdot0, engine=eng, record_every=s.step)
            for eng in ("numpy", "compiled")]
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(runs[0], k), getattr(runs[1], k), err_msg=k)
    r = runs[1]
    rt, lt = sched.at(r.t)
    for i in range(2):
        y = dead_zone(r.u_hat[:, 0, i], rt[:, i], lt[:, i])
        y = saturation(y, sat[0][i], sat[1][i])
        y = backlash(y, bl[0][i], bl[1][i])
        np.testing.assert_allclose(r.u_bar[:, 0, i], y, rtol=0, atol=1e-12)
        assert np.ptp(r.u_hat[:, 0, i]) > 0.1


def test_the_solve_ivp_reference_plant_sees_the_same_actuator():
    """method='reference' integrates the plant by solve_ivp from the same u_bar."""
    case = load_case("case1")
    s = case.simulation
    nominal = build_plant(case, {})
    plant = TruePlant(nominal.system, nominal.delay, saturation=SAT, backlash=BL,
                      deadzone_schedule=SCHED)
    a, b = (simulate(plant, build_controller(case, compiled=False), t_final=3.0, h=s.step,
                     x0=s.x0, xdot0=s.xdot0, batch=3, engine="numpy", method=m)
            for m in ("exact", "reference"))
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.u_bar, b.u_bar, rtol=0, atol=1e-10)
    assert np.ptp(a.u_bar) > 0.5
