"""The compensation blocks of issue 14 on their own: laws, inverses, bad input.

A small exact sampled loop (ZOH plant, input delay of d samples, the UIO observing it)
checks each adaptation law against the recursion it must follow: the dissertation's law
(C.4), the tracking law's geometric decay and its lag on a ramp, the backlash widths and
the saturation limits converging to the true ones.
"""

import json
import shutil

import numpy as np
import pytest

from receptance.control.adaptive import (
    BacklashInverse,
    FixedBreakPoints,
    Reference15Estimator,
    SaturationHandling,
    UIOEstimator,
)
from receptance.control.controller import Controller
from receptance.errors import DesignError
from receptance.models.system import SecondOrderSystem

TS, D = 0.1, 3


@pytest.fixture(scope="module")
def plant():
    return SecondOrderSystem([[1.0]], [[0.2]], [[4.0]], [[1.0]]).zoh(TS)


def _loop(zoh, est, actuator, v_of, steps, command=None):
    """The UIO on an exact ZOH plant with input delay D: ``actuator(u, k) -> ubar``;
    ``command(v, k) -> (held v, u)`` (default: ``v`` and the exact inverse for ``v > 0``)."""
    xi = np.zeros(2)
    line = [0.0] * D
    out = []
    for k in range(steps):
        est.observe(xi[None])
        v = np.array([[v_of(k)]])
        held, u = command(v, k) if command is not None else (v, v + est.right)
        est.push(held)
        line.append(float(actuator(float(u[0, 0]), k)))
        xi = zoh.Ad @ xi + zoh.Bd[:, 0] * line.pop(0)
        out.append((est.right[0, 0], est.left[0, 0], float(est.omega[0, 0])))
    return np.array(out)


def _uio(zoh, **kw):
    return UIOEstimator(zoh.Ad, zoh.Bd, D, TS, 0.5, 0.5, 1.4, 1.4, Bd_pinv=zoh.Bd_pinv, **kw)


def test_default_law_follows_the_delayed_recursion_c4(plant):
    """e[k] = e[k-1] - K Ts e[k-d-1] at every instant (v > 0: the right side adapts)."""
    b = 0.9
    est = _uio(plant)
    r = _loop(plant, est, lambda u, k: max(u - b, 0.0), lambda k: 1.0 + 0.5 * np.sin(0.3 * k),
              80)[:, 0]
    e = r - b  # e[j]: the estimate the command of instant j was computed with
    k = np.arange(D + 1, e.size)  # from the first observation of a command
    np.testing.assert_allclose(e[k], e[k - 1] - 0.5 * TS * e[k - D - 1], atol=1e-12)
    assert abs(e[-1]) < 0.5 * abs(e[0])


def test_tracking_law_decays_geometrically_and_lags_a_ramp_as_derived(plant):
    lam, b = 0.7, 0.9
    est = _uio(plant, forgetting=lam)
    r = _loop(plant, est, lambda u, k: max(u - b, 0.0), lambda k: 1.0 + 0.5 * np.sin(0.3 * k),
              40)[:, 0]
    e = r[D + 1:] - b  # from the first observation of a command
    np.testing.assert_allclose(e[1:], lam * e[:-1], rtol=1e-9, atol=1e-15)
    # a ramp b(t) = 0.5 + rate t: the estimate lags by Ts (d + 1 + lam / (1 - lam))
    rate = 0.02
    est = _uio(plant, forgetting=lam)
    r = _loop(plant, est, lambda u, k: max(u - (0.5 + rate * k * TS), 0.0),
              lambda k: 2.0 + 0.5 * np.sin(0.3 * k), 200)[:, 0]
    lag = ((0.5 + rate * np.arange(200) * TS) - r)[-1] / rate
    assert lag == pytest.approx(TS * (D + 1 + lam / (1 - lam)), rel=1e-9)


def test_tracking_law_is_stable_where_the_delayed_law_is_not(plant):
    """K Ts = 0.5 with d = 3: the delayed recursion diverges, the tracking law converges."""
    b = 0.9
    fast = UIOEstimator(plant.Ad, plant.Bd, D, TS, 5.0, 5.0, 1.4, 1.4)
    r = _loop(plant, fast, lambda u, k: max(u - b, 0.0), lambda k: 3.0, 60)[:, 0]
    assert np.max(np.abs(r[-10:] - b)) > 0.5 or np.any(r == 0.0)
    track = _uio(plant, forgetting=0.5)
    r = _loop(plant, track, lambda u, k: max(u - b, 0.0), lambda k: 3.0, 60)[:, 0]
    assert abs(r[-1] - b) < 1e-9


def _play(right, left):
    state = {"y": 0.0}

    def f(u, k):
        state["y"] = max(u - right, min(u + left, state["y"]))
        return state["y"]
    return f


def test_backlash_inverse_with_the_true_widths_makes_the_play_transparent():
    bl = BacklashInverse(0.3, 0.2)
    play = _play(0.3, 0.2)
    v_prev = np.zeros((1, 1))
    rng = np.random.default_rng(1)
    vs = np.cumsum(rng.normal(size=60))
    ys = []
    for v in vs:
        w = bl.apply(np.array([[v]]), v_prev)
        ys.append(play(float(w[0, 0]), 0))
        v_prev = np.array([[v]])
    np.testing.assert_allclose(ys, vs, atol=1e-12)


def test_backlash_widths_adapt_from_omega_to_the_true_ones(plant):
    est = _uio(plant)
    bl = BacklashInverse(0.0, 0.6, gain=2.0)
    bl.bind(TS, D + 1)
    bl.reset(1)
    state = {"vp": np.zeros((1, 1))}

    def command(v, k):
        w = bl.apply(v, state["vp"])
        state["vp"] = v
        return v, w

    orig_observe = est.observe

    def observe(xi, gate=None):  # the controller's order: observe, adapt, command, push
        if orig_observe(xi, gate):
            bl.adapt(est.omega)
        return True

    est.observe = observe
    orig_push = est.push
    est.push = lambda v: (orig_push(v), bl.push())
    _loop(plant, est, _play(0.25, 0.35), lambda k: 2.0 * np.sin(2 * np.pi * k / 40), 4000,
          command)
    np.testing.assert_allclose([bl.right[0, 0], bl.left[0, 0]], [0.25, 0.35], atol=1e-6)


def _saturated_run(plant, start, limit, steps=1500):
    """The UIO and the saturation handling (limits ``+-start``, gain 2/s) on an actuator
    that clips at ``+-limit``; the upper-limit estimate at every instant."""
    est = _uio(plant)
    sat = SaturationHandling(start, -start, gain=2.0)
    sat.bind(TS, D + 1)
    sat.reset(1)

    def command(v, k):
        vs, side = sat.limit(v)
        sat.push(side)
        return vs, vs

    orig = est.observe

    def observe(xi, gate=None):  # the controller's order: observe, adapt, command, push
        if orig(xi, sat.unclipped()):
            sat.adapt(est.applied())
        return True

    est.observe = observe
    ups = []
    _loop(plant, est, lambda u, k: min(max(u, -limit), limit),
          lambda k: (ups.append(sat.upper[0, 0]), 4.0 * np.sin(2 * np.pi * k / 40))[1],
          steps, command)
    return np.array(ups), sat


@pytest.mark.parametrize("start, limit, want", [(3.0, 2.0, 2.0), (1.5, 2.0, 1.5)])
def test_saturation_limits_converge_from_above_and_stay_from_below(plant, start, limit, want):
    ups, sat = _saturated_run(plant, start, limit)
    np.testing.assert_allclose([sat.upper[0, 0], -sat.lower[0, 0]], [want, want], atol=1e-9)
    # the law measures the limit: e <- (1 - K Ts) e at clipped instants, never overshooting
    assert np.all(ups >= want - 1e-12) and np.all(np.diff(ups) <= 1e-12)
    moved = np.flatnonzero(np.diff(ups) < -1e-9)
    if start > limit:
        e = ups - limit
        assert moved.size > 10
        np.testing.assert_allclose(e[moved + 1], (1 - 2.0 * TS) * e[moved], rtol=1e-6)
    else:
        assert moved.size == 0


def test_saturation_gain_must_keep_the_law_monotone():
    sat = SaturationHandling(1.0, -1.0, gain=20.0)
    with pytest.raises(DesignError, match="lower the gain"):
        sat.bind(TS, D + 1)


def test_saturation_limit_returns_the_side():
    sat = SaturationHandling([2.0], [-1.0])
    v, side = sat.limit(np.array([[3.0], [-4.0], [0.5]]))
    np.testing.assert_array_equal(v.ravel(), [2.0, -1.0, 0.5])
    np.testing.assert_array_equal(side.ravel(), [1.0, -1.0, 0.0])


@pytest.mark.parametrize("make, match", [
    (lambda: SaturationHandling(1.0, 0.5), "bracket zero"),
    (lambda: SaturationHandling(-1.0, -2.0), "bracket zero"),
    (lambda: SaturationHandling(1.0, -1.0, gain=-1.0), "gain must be >= 0"),
    (lambda: BacklashInverse(-0.1), ">= 0"),
    (lambda: BacklashInverse(0.1, np.nan), "NaN"),
])
def test_bad_compensation_values_say_what_to_change(make, match):
    with pytest.raises(DesignError, match=match):
        make()


@pytest.mark.parametrize("lam", [0.0, 1.0, -0.5, [0.5, 0.5]])
def test_bad_forgetting_factor(plant, lam):
    with pytest.raises(DesignError, match="0 < lambda < 1"):
        _uio(plant, forgetting=lam)


def test_adaptive_blocks_need_the_uio():
    F, G = [[-2.0]], [[-1.0]]
    for est in (FixedBreakPoints(0.1, 0.1), Reference15Estimator(TS, 0.1, 0.1, 0.1, 0.1)):
        with pytest.raises(DesignError, match="UIO"):
            Controller(F, G, TS, estimator=est, backlash=BacklashInverse(0.1, gain=1.0))
    with pytest.raises(DesignError, match="2 inputs"):
        Controller(F, G, TS, estimator=FixedBreakPoints(0.1, 0.1),
                   saturation=SaturationHandling([1.0, 1.0], [-1.0, -1.0]))
    # fixed values need no UIO
    c = Controller(F, G, TS, estimator=FixedBreakPoints(0.1, 0.1), compiled=False,
                   saturation=SaturationHandling(1.0, -1.0), backlash=BacklashInverse(0.1))
    u = c.step(np.array([[5.0]]), np.array([[0.0]]))  # v = -5 clipped to -1 + 0.1, then -0.1
    assert u[0, 0] == pytest.approx(-0.9 - 0.1 - 0.1)
    assert set(c.state()) >= {"saturation.upper", "backlash.direction_history"}


# ------------------------------------------------------------------ every engine, the C
# Test case I's controller (continuous FSP, UIO) with the compensation blocks: the numpy
# block objects, the rendered step (numba) and the exported C give the same commands.
COMBOS = {
    "saturation": dict(sat=(0.4, -0.3, 1.0)),
    "backlash": dict(bl=(0.12, 0.2, 0.8)),
    "both+tracking": dict(sat=(0.5, -0.45, 1.0), bl=(0.1, 0.15, 0.5), forgetting=0.9),
    "tracking": dict(forgetting=0.8),
    "fixed, no UIO": dict(sat=(0.4, -0.3, 0.0), bl=(0.1, 0.1, 0.0), fixed=True),
    # two inputs (the rings' per-input slots), the discrete FSP (its model driven by v)
    "case2 both+tracking": dict(case="case2", sat=(0.1, -0.08, 1.0), bl=(0.02, 0.03, 0.5),
                                forgetting=0.9),
    "case4 both": dict(case="case4", sat=(0.5, -0.45, 1.0), bl=(0.1, 0.15, 0.5)),
}


def _compensated(compiled, sat=None, bl=None, forgetting=None, fixed=False,
                 inverse="exact", case="case1"):
    from receptance.studies.build import build_controller, build_estimator, controller_period
    from receptance.studies.cases import load_case

    case = load_case(case)
    base = build_controller(case, compiled=compiled)
    Ts = controller_period(case)
    m = case.m

    def per(v):
        return np.full(m, v)

    if fixed:
        est = FixedBreakPoints(per(0.3), per(0.25))
    else:
        est = build_estimator(case, Ts)
        if forgetting is not None:
            est = UIOEstimator(est.Ad, est.Bd, est.d, Ts, per(1.0), per(1.0), per(1.4),
                               per(1.4), Bd_pinv=est.Bd_pinv, forgetting=forgetting)
    return Controller(
        base.F, base.G, Ts, predictor=base.predictor, estimator=est, inverse=inverse,
        compiled=compiled,
        saturation=None if sat is None else SaturationHandling(per(sat[0]), per(sat[1]),
                                                               gain=sat[2]),
        backlash=None if bl is None else BacklashInverse(per(bl[0]), per(bl[1]),
                                                         gain=bl[2]))


def _drive(ctls, steps, seed=3, batch=2):
    rng = np.random.default_rng(seed)
    for c in ctls:
        c.reset(batch)
    out = []
    for _ in range(steps):
        n = ctls[0].n
        x, xd = 0.8 * rng.normal(size=(batch, n)), 0.8 * rng.normal(size=(batch, n))
        out.append([c.step(x, xd) for c in ctls])
    return out


@pytest.mark.parametrize("combo", list(COMBOS))
def test_compiled_step_equals_the_numpy_blocks(combo):
    ctls = [_compensated(c, **COMBOS[combo]) for c in (False, True)]
    assert [c.engine for c in ctls] == ["numpy", "compiled"]
    for a, b in _drive(ctls, 1000):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
    sa, sb = ctls[0].state(), ctls[1].state()
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_allclose(np.asarray(sb[k], dtype=float),
                                   np.asarray(sa[k], dtype=float), rtol=1e-12, atol=1e-12,
                                   err_msg=k)
    kw = COMBOS[combo]
    if "sat" in kw and kw["sat"][2] > 0:  # the adaptive limits moved: a real check
        assert np.any(sa["saturation.upper"] != kw["sat"][0])
    if "bl" in kw and kw["bl"][2] > 0:
        assert np.any(sa["backlash.right"] != kw["bl"][0])


@pytest.mark.parametrize("combo", ["both+tracking", "fixed, no UIO"])
def test_state_saved_by_one_engine_continues_in_the_other(combo):
    a, b = (_compensated(c, **COMBOS[combo]) for c in (True, False))
    _drive([a], 800)
    b.reset(2)
    b.load_state(a.state())
    rng = np.random.default_rng(7)
    for _ in range(200):
        x, xd = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
        np.testing.assert_allclose(b.step(x, xd), a.step(x, xd), rtol=1e-12, atol=1e-12)


needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


@needs_cc
@pytest.mark.parametrize("combo", ["both+tracking", "fixed, no UIO", "case2 both+tracking",
                                   "case4 both"])  # each: gcc once
def test_c_export_equals_the_compiled_step_bit_for_bit(tmp_path, combo):
    from receptance.control.export import CController, compile_c, export, load_export

    ctl = _compensated(True, **COMBOS[combo])
    ctl.reset(1)
    h, src = export(ctl, tmp_path, "c")[:2]
    c = CController(h, compile_c(src))
    (js,) = export(ctl, tmp_path, "json")
    back = load_export(js)
    ctl.reset(1)
    rng = np.random.default_rng(11)
    moved = 0.0
    for _ in range(700):
        x, xd = 0.8 * rng.normal(size=ctl.n), 0.8 * rng.normal(size=ctl.n)
        u = ctl.step(x[None], xd[None])[0]
        np.testing.assert_array_equal(c.step(x, xd), u)
        np.testing.assert_array_equal(back.step(x[None], xd[None])[0], u)
        moved = max(moved, float(np.max(np.abs(u))))
    assert moved > 0.1
    d = json.loads(js.read_text())
    kw = COMBOS[combo]
    if "sat" in kw:
        assert d["saturation"]["upper"] == [kw["sat"][0]] * ctl.m
    if "bl" in kw:
        assert d["backlash"]["left"] == [kw["bl"][1]] * ctl.m


# ------------------------------------------------------------------- the closed loop
def _case1_loop(changes, *, sat=None, bl=None, schedule=None, t_final=300.0, compiled=True,
                record_every=0.1, noise=None):
    """Test case I's loop with the plant's actuator chain (dead zone -> sat -> backlash)."""
    from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
    from receptance.studies.build import build_controller
    from receptance.studies.cases import load_case
    from tests.properties.test_oracle import Blocks

    case = load_case("case1", changes)
    s = case.simulation
    dz = {} if schedule is not None else {"right": [0.9], "left": [0.75]}
    plant = TruePlant(case.system, case.delay, **dz, saturation=sat, backlash=bl,
                      deadzone_schedule=schedule)
    ctl = build_controller(case, compiled=compiled)
    r = simulate(plant, ctl if compiled else Blocks(ctl), t_final=t_final, h=s.step, x0=s.x0,
                 xdot0=s.xdot0, record_every=record_every,
                 engine="compiled" if compiled else "numpy",
                 noise=None if noise is None else NoiseSpec(noise, 0.01, seed=0))
    return r, ctl


def _tail(r, after):
    return float(np.max(np.abs(r.x.reshape(r.t.size, -1)[r.t > after, 0])))


KNOWN_DZ = ["compensation.gain_right=[1e-12]", "compensation.gain_left=[1e-12]",
            "compensation.initial_right=[0.9]", "compensation.initial_left=[0.75]"]


def test_closed_loop_engines_agree_with_every_compensation_block():
    from tests.properties.test_oracle import _assert_close, _assert_states_close

    changes = ["compensation.saturation={upper=[0.6],lower=[-0.5],gain=[1.0]}",
               "compensation.backlash={right=[0.05],left=[0.1],gain=[0.3]}",
               "compensation.forgetting=0.9"]
    runs = [_case1_loop(changes, sat=([0.4], [-0.45]), bl=([0.1], [0.08]), t_final=20.0,
                        compiled=c, record_every=0.01) for c in (False, True)]
    (a, ca), (b, cb) = runs
    _assert_close(a, b)
    _assert_states_close(ca.state(), cb.state(), 1e-12)
    assert float(ca.state()["saturation.upper"][0, 0]) < 0.6  # the limit adapted


def _per_scenario_run(sat, bl, engine, t_final=6.0):
    """Test case I (dead zone -> saturation -> backlash at the actuator) with compensation
    blocks whose starting values are ``sat = (upper, lower)``, ``bl = (right, left)``,
    one row per scenario; the plant is the same in every scenario. ``engine``: "blocks"
    (the controller's numpy objects called back), "numpy" (the interpreted statements,
    per scenario or on vectors from 8 scenarios) or "compiled"."""
    from receptance.simulation.simulate import TruePlant, simulate
    from receptance.studies.build import build_controller, controller_period
    from receptance.studies.cases import load_case
    from tests.properties.test_oracle import Blocks

    case = load_case("case1", ["compensation.forgetting=0.9"])
    s = case.simulation
    compiled = engine != "blocks"
    base = build_controller(case, compiled=compiled)
    ctl = Controller(base.F, base.G, controller_period(case), predictor=base.predictor,
                     estimator=base.estimator, inverse=base.inverse, compiled=compiled,
                     saturation=SaturationHandling(*sat, gain=1.0),
                     backlash=BacklashInverse(*bl, gain=0.3))
    batch = np.atleast_2d(sat[0]).shape[0]
    assert ctl.saturation.upper.shape[0] == batch  # the blocks start at the rows given
    plant = TruePlant(case.system, case.delay, right=[0.9], left=[0.75],
                      saturation=([0.4], [-0.45]), backlash=([0.1], [0.08]))
    r = simulate(plant, ctl if compiled else Blocks(ctl), t_final=t_final, h=s.step,
                 x0=s.x0, xdot0=s.xdot0, record_every=0.05, batch=batch,
                 engine="numpy" if engine == "blocks" else engine)
    return r, ctl.state()


@pytest.mark.parametrize("engine, count", [("blocks", 3), ("numpy", 3), ("numpy", 8),
                                           ("compiled", 3), ("compiled", 8)])
def test_per_scenario_starting_values_equal_the_scenarios_run_one_by_one(engine, count):
    k = np.arange(count)[:, None]
    ups, lows = 0.42 + 0.07 * k, -0.46 - 0.05 * (k % 3)  # at or above the true +0.4 / -0.45
    rights, lefts = 0.03 * (k % 4), 0.2 - 0.025 * k
    r, st = _per_scenario_run((ups, lows), (rights, lefts), engine)
    assert r.info["kernel"] == ("compiled" if engine == "compiled" else "interpreted")
    for b in range(count):
        one, st1 = _per_scenario_run((ups[b], lows[b]), (rights[b], lefts[b]), engine)
        for key in ("x", "xdot", "v", "u_hat", "u_bar", "right", "left", "omega"):
            x, y = getattr(r, key)[:, b], getattr(one, key)[:, 0]
            scale = max(float(np.max(np.abs(y))), 1e-300)
            assert np.max(np.abs(x - y)) <= 1e-12 * scale, (key, b)
        for key in st:
            if key.startswith(("saturation.", "backlash.")):
                np.testing.assert_allclose(np.asarray(st[key])[b], np.asarray(st1[key])[0],
                                           rtol=1e-12, atol=1e-12, err_msg=key)
    for b in range(1, count):  # the starting values mattered: the scenarios' commands differ
        assert np.max(np.abs(r.v[:, b] - r.v[:, 0])) > 1e-3
    assert np.any(st["saturation.upper"] != ups)  # the limits adapted


@pytest.mark.parametrize("make, match", [
    (lambda: SaturationHandling([[1.0], [2.0], [3.0]], [[-1.0], [-2.0]]),
     "different numbers of scenarios"),
    (lambda: BacklashInverse([[0.1], [0.2]], [[0.1], [0.2], [0.3]]),
     "different numbers of scenarios"),
    (lambda: SaturationHandling(np.ones((2, 2, 1)), -1.0), "one row per scenario"),
])
def test_per_scenario_starting_values_must_agree_on_the_batch(make, match):
    with pytest.raises(DesignError, match=match):
        make()


def test_per_scenario_starting_values_and_another_batch_say_so(tmp_path):
    from receptance.control.export import export
    from receptance.errors import SimulationError

    sat = SaturationHandling([[1.0], [2.0], [3.0]], -1.0)
    np.testing.assert_array_equal(sat.upper[:, 0], [1.0, 2.0, 3.0])
    with pytest.raises(SimulationError, match="3 scenarios but the batch is 2"):
        sat.reset(2)
    ctl = _compensated(True)
    ctl = Controller(ctl.F, ctl.G, ctl.Ts, predictor=ctl.predictor, estimator=ctl.estimator,
                     backlash=BacklashInverse([[0.1], [0.2]], [0.1]))
    assert ctl.batch == 2  # the controller starts at the blocks' batch
    with pytest.raises(SimulationError, match="the C export takes one scenario"):
        export(ctl, tmp_path, "c")


def test_saturation_handling_keeps_the_estimates_and_finds_the_limits():
    """A +-0.15 actuator: unhandled, the UIO reads the clipping as dead zone and the loop
    keeps a limit cycle; handled with limits adapted from +-1, the limits converge to the
    true ones without overshoot, the break points to the true ones, the loop settles."""
    sat = ([0.15], [-0.15])
    r0, c0 = _case1_loop([], sat=sat)
    r1, c1 = _case1_loop(["compensation.saturation={upper=[1.0],lower=[-1.0],gain=[1.0]}"],
                         sat=sat)
    s0, s1 = c0.state(), c1.state()
    assert s0["estimator.right"][0, 0] > 1.5 and _tail(r0, 240) > 0.05
    np.testing.assert_allclose([s1["saturation.upper"][0, 0], s1["saturation.lower"][0, 0]],
                               [0.15, -0.15], atol=1e-9)
    np.testing.assert_allclose([s1["estimator.right"][0, 0], s1["estimator.left"][0, 0]],
                               [0.9, 0.75], atol=1e-3)
    assert _tail(r1, 240) < 1e-3


def test_backlash_inverse_removes_the_backlash_limit_cycle():
    """With the dead zone known, a play of 0.3 keeps a limit cycle; its inverse removes it."""
    bl = ([0.3], [0.3])
    r0, _ = _case1_loop(KNOWN_DZ, bl=bl, t_final=150.0)
    r1, _ = _case1_loop(KNOWN_DZ + ["compensation.backlash={right=[0.3]}"], bl=bl,
                        t_final=150.0)
    assert _tail(r0, 100) > 0.2 and _tail(r1, 100) < 1e-3
    # the dead zone adapted behind the inverse: its side is the sign of the w it acted on
    # (not of v), so its estimates stay unbiased and the loop settles
    r2, c2 = _case1_loop(["compensation.backlash={right=[0.3]}"], bl=bl, t_final=150.0)
    s = c2.state()
    np.testing.assert_allclose([s["estimator.right"][0, 0], s["estimator.left"][0, 0]],
                               [0.9, 0.75], atol=5e-4)
    assert _tail(r2, 120) < 2e-3


def test_backlash_widths_adapt_in_the_closed_loop_and_the_sums_are_identified():
    """From zero widths (gain 0.5/s): with the dead zone known they converge to the true
    play; with the dead zone adapted too, only the sums b + c of each side are identified
    (the UIO sees their total offset) and they converge to the true sums."""
    bl = ([0.3], [0.3])
    adapt = ["compensation.backlash={right=[0.0],gain=[0.5]}"]
    r, c = _case1_loop(KNOWN_DZ + adapt, bl=bl)
    s = c.state()
    np.testing.assert_allclose([s["backlash.right"][0, 0], s["backlash.left"][0, 0]],
                               [0.3, 0.3], atol=1e-3)
    assert _tail(r, 240) < 1e-3
    r, c = _case1_loop(adapt, bl=bl)
    s = c.state()
    sums = [s["estimator.right"][0, 0] + s["backlash.right"][0, 0],
            s["estimator.left"][0, 0] + s["backlash.left"][0, 0]]
    np.testing.assert_allclose(sums, [0.9 + 0.3, 0.75 + 0.3], atol=1e-3)
    assert _tail(r, 240) < 1e-3


@pytest.mark.evals  # four 300 s loops, one with noise (~30 s on the 2-core machine)
def test_tracking_law_trades_noise_for_following_a_drift():
    """Forgetting factor 0.8 against the dissertation's law (K = 0.15): a smaller error on a
    dead zone drifting at 0.005 Hz, a larger one on a constant dead zone with sensor noise."""
    from receptance.control.nonlinear.actuators import DeadZoneSchedule

    exc = ["compensation.excitation={amplitude=0.5,frequency=0.05}"]
    sched = DeadZoneSchedule.sinusoid(0.005, [0.9], [0.3], [0.75], [0.25])

    def rms(r, truth):
        tail = r.t > 150
        return float(np.sqrt(np.mean((r.right.reshape(r.t.size, -1)[tail, 0]
                                      - truth[tail]) ** 2)))

    drift, steady = [], []
    for law in ([], ["compensation.forgetting=0.8"]):
        r, _ = _case1_loop(exc + law, schedule=sched)
        drift.append(rms(r, np.asarray(sched.at(r.t)[0]).reshape(r.t.size, -1)[:, 0]))
        r, _ = _case1_loop(exc + law, noise=1e-6)
        steady.append(rms(r, np.full(r.t.size, 0.9)))
    assert drift[1] < 0.8 * drift[0]
    assert steady[1] > 2.0 * steady[0]


def test_no_op_compensation_blocks_leave_todays_loop_unchanged():
    """Infinite limits and zero widths: Test case I's loop to the last bit (both engines)."""
    from tests.properties.test_engines import ARRAYS

    noop = ["compensation.saturation={upper=[1e308],lower=[-1e308]}",
            "compensation.backlash={right=[0.0]}"]
    for compiled in (True, False):
        a, _ = _case1_loop([], t_final=15.0, compiled=compiled)
        b, cb = _case1_loop(noop, t_final=15.0, compiled=compiled)
        assert cb.saturation is not None and cb.backlash is not None
        for k in ARRAYS:
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def _case4_saturated(changes):
    from receptance.simulation.simulate import TruePlant, simulate
    from receptance.studies.build import build_controller
    from receptance.studies.cases import load_case

    case = load_case("case4", changes)
    s = case.simulation
    plant = TruePlant(case.system, case.delay, [0.5], [0.5], saturation=([1.0], [-1.0]))
    ctl = build_controller(case)
    r = simulate(plant, ctl, t_final=s.t_final, h=s.step, x0=s.x0, xdot0=s.xdot0,
                 record_every=0.1)
    return r, ctl.state()


def test_saturation_on_the_unstable_test_case_iv():
    """Test case IV (flutter, discrete FSP) behind a +-1 actuator: limits adapted from +-3
    converge to +-1 and the break points to 0.5 when the break points start above the truth
    (0.8), and the loop is stabilised; a fixed limit's clip still teaches the break points
    (from the case's 0 they reach 0.5; the state has escaped by then: bounded input)."""
    r, s = _case4_saturated(["compensation.saturation={upper=[3.0],lower=[-3.0],gain=[1.0]}",
                             "compensation.initial_right=[0.8]",
                             "compensation.initial_left=[0.8]"])
    np.testing.assert_allclose([s["saturation.upper"][0, 0], s["saturation.lower"][0, 0]],
                               [1.0, -1.0], atol=1e-4)  # (clipping ends as it settles)
    np.testing.assert_allclose([s["estimator.right"][0, 0], s["estimator.left"][0, 0]],
                               [0.5, 0.5], atol=1e-4)
    assert _tail(r, 120) < 1e-6
    _, s = _case4_saturated(["compensation.saturation={upper=[1.0],lower=[-1.0]}"])
    np.testing.assert_allclose([s["estimator.right"][0, 0], s["estimator.left"][0, 0]],
                               [0.5, 0.5], atol=1e-3)


@pytest.mark.parametrize("change, match", [
    ("compensation.saturation={upper=[1.0],lower=[0.5]}", "bracket zero"),
    ("compensation.backlash={right=[-0.1]}", "width must be >= 0"),
    ("compensation.forgetting=1.0", "0 < lambda < 1"),
    ("compensation.saturation={upper=[1.0],lower=[-1.0],gain=[20.0]}", "lower the gain"),
    ("compensation.backlash={right=[0.1],gain=[20.0]}", "lower the gain"),
    ("compensation.saturation={upper=[1.0, 2.0],lower=[-1.0, -2.0]}", "one per input"),
])
def test_bad_compensation_keys_are_one_line_case_errors(change, match):
    from receptance.errors import CaseFileError
    from receptance.studies.cases import load_case

    with pytest.raises(CaseFileError, match=match) as info:
        load_case("case1", [change])
    assert "\n" not in str(info.value)


def test_adaptive_blocks_need_kind_uio_in_a_case():
    from receptance.errors import CaseFileError
    from receptance.studies.cases import load_case

    with pytest.raises(CaseFileError, match="kind = 'uio'"):
        load_case("case1", ["compensation.kind='reference15'",
                            "compensation.backlash={right=[0.1],gain=[1.0]}"])
    with pytest.raises(CaseFileError, match="tracking law"):
        load_case("case1", ["compensation.kind='reference15'", "compensation.forgetting=0.9"])
