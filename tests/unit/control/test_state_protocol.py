"""The state protocol of the runtime objects: ``state()`` / ``load_state()``, kinds, parameters.

A copy loaded with ``load_state(a.state())`` continues exactly as ``a`` does (bit for bit,
same engine); the compiled controller's state is the numpy controller's to 1e-12.
"""

import numpy as np
import pytest

from receptance.control import compiled
from receptance.control.adaptive import (
    EstimatorParameters,
    FixedBreakPoints,
    Reference15Estimator,
    UIOEstimator,
)
from receptance.control.controller import Controller
from receptance.control.predictor import (
    ContinuousFSP,
    DiscreteFSP,
    NoPredictor,
    design_continuous_filter,
)
from receptance.errors import SimulationError
from receptance.simulation.simulate import simulate
from receptance.studies.build import build_controller, build_plant
from receptance.studies.cases import load_case

CASES = ("case1", "case2", "case3", "case4")


def _assert_states_equal(a, b):
    """Same keys, shapes and values, bit for bit."""
    assert a.keys() == b.keys()
    for k in a:
        assert np.shape(a[k]) == np.shape(b[k]), k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _assert_states_close(a, b, rel=1e-12):
    """Same keys and shapes; values within ``rel`` of each entry's size."""
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        assert x.shape == y.shape, k
        scale = max(float(np.max(np.abs(x), initial=0.0)), 1e-300)
        assert np.max(np.abs(x - y), initial=0.0) <= rel * scale, k


# ------------------------------------------------------------------ the estimators
def _uio(sys_):
    return UIOEstimator.from_system(sys_, 0.3, 0.1, [0.5], [0.7], [[1.0], [0.2]], [[0.9], [0.1]])


def _ref15():
    return Reference15Estimator(0.1, [0.5], [0.7], [[1.0], [0.2]], [[0.9], [0.1]])


def _drive_estimator(est, rng, steps):
    """Observe and push random signals; return what the estimator shows after each step."""
    out = []
    for _ in range(steps):
        v = rng.normal(size=(2, est.m))
        if est.kind == "uio":
            est.observe(rng.normal(size=(2, est.N)))
        elif est.kind == "reference15":
            est.observe(v + rng.normal(scale=0.3, size=v.shape))
        if est.kind != "fixed":
            est.push(v)
        out.append(np.concatenate([est.right, est.left] + (
            [est.omega, est.adapted_right, est.adapted_left] if est.kind != "fixed" else []),
            axis=1))
    return np.array(out)


@pytest.mark.parametrize("make", [_uio, lambda s: _ref15(),
                                  lambda s: FixedBreakPoints([[0.9], [0.3]], [0.5])],
                         ids=["uio", "reference15", "fixed"])
@pytest.mark.parametrize("steps", [0, 1, 7])
def test_estimator_round_trip_continues_exactly(sys1, make, steps):
    a, b = make(sys1), make(sys1)
    a.reset(2)
    _drive_estimator(a, np.random.default_rng(1), steps)
    b.reset(2)
    st = a.state()
    b.load_state(st)
    _assert_states_equal(b.state(), st)
    ya = _drive_estimator(a, np.random.default_rng(2), 9)
    yb = _drive_estimator(b, np.random.default_rng(2), 9)
    np.testing.assert_array_equal(ya, yb)
    _assert_states_equal(a.state(), b.state())
    if a.kind != "fixed":  # a real check: the estimates moved
        assert np.any(a.right != make(sys1).right)


def test_uio_state_keys_shapes_and_history_order(sys1):
    est = _uio(sys1)
    est.reset(2)
    st = est.state()
    assert st["v_history"].shape == (2, est.d + 1, 1) and st["xi_prev"].shape == (2, 4)
    assert st["has_previous"].shape == () and not st["has_previous"]
    pushed = []
    for k in range(6):
        est.observe(np.full((2, 4), float(k)))
        v = np.full((2, 1), 10.0 + k)
        est.push(v)
        pushed.append(v)
    st = est.state()
    # oldest first: entry 0 is v[k-d-1], what the next observe reads
    np.testing.assert_array_equal(st["v_history"], np.stack(pushed[-(est.d + 1):], axis=1))
    assert st["has_previous"] and st["adapted_right"].dtype == bool
    st["right"][:] = -1.0  # a copy
    assert np.all(est.right >= 0)


def test_load_state_errors(sys1):
    est = _uio(sys1)
    st = est.state()
    with pytest.raises(SimulationError, match="keys"):
        est.load_state({k: v for k, v in st.items() if k != "omega"})
    with pytest.raises(SimulationError, match="shape"):
        est.load_state({**st, "right": np.zeros((3, 1))})
    with pytest.raises(SimulationError, match="keys"):
        FixedBreakPoints([1.0], [1.0]).load_state({"right": np.zeros((1, 1))})
    with pytest.raises(SimulationError, match="keys"):
        NoPredictor(2, 1, 0.1).load_state({"model": np.zeros((1, 4))})


def test_estimator_kinds_and_parameters(sys1):
    est = _uio(sys1)
    par = est.runtime_parameters()
    assert isinstance(par, EstimatorParameters) and par.kind == "uio" == est.kernel_kind
    assert par.history == est.d + 1 and par.omega_sign == 1.0 and par.project
    np.testing.assert_array_equal(par.gain_right, est.gain_right * est.Ts)
    np.testing.assert_array_equal(par.Bd_pinv_T, est.Bd_pinv.T)
    np.testing.assert_array_equal(par.Bd_pinv_Ad_T, (est.Bd_pinv @ est.Ad).T)
    assert not par.Bd_pinv_T.flags.writeable and not par.gain_left.flags.writeable
    printed = UIOEstimator.from_system(sys1, 0.3, 0.1, [0.5], [0.7], [1.0], [0.9],
                                       omega_sign="printed")
    assert printed.runtime_parameters().omega_sign == -1.0
    assert _ref15().runtime_parameters().kind == "reference15"
    assert _ref15().runtime_parameters().Bd_pinv_T is None
    assert FixedBreakPoints([1.0], [1.0]).runtime_parameters().history == 0

    class Custom(UIOEstimator):  # a subclass may change the step: it declares no kind
        pass

    assert compiled.kernel_kind(est) == "uio" and compiled.kernel_kind(None) == "none"
    assert compiled.kernel_kind(Custom(est.Ad, est.Bd, est.d, 0.1, [1], [1], [1], [1])) is None


# ------------------------------------------------------------------ the predictors
def _cfsp(sys1, hold):
    filt = design_continuous_filter(0.1, 0.05, [1.0])
    return ContinuousFSP(sys1, 0.1, filt, 0.1, 0.01, hold=hold)


def _drive_predictor(pred, rng, steps):
    out = []
    for _ in range(steps):
        xf, xdf = pred.predict(rng.normal(size=(2, pred.n)), rng.normal(size=(2, pred.n)))
        pred.update(rng.normal(size=(2, pred.m)))
        out.append(np.concatenate([xf, xdf], axis=1))
    return np.array(out)


@pytest.fixture(params=["none", "cfsp_zoh", "cfsp_foh", "plain_sp", "dfsp"])
def predictors(request, sys1):
    if request.param == "dfsp":
        case = load_case("case4")
        return [build_controller(case, compiled=False).predictor for _ in range(2)]
    make = {"none": lambda: NoPredictor(2, 1, 0.01),
            "cfsp_zoh": lambda: _cfsp(sys1, "zoh"), "cfsp_foh": lambda: _cfsp(sys1, "foh"),
            "plain_sp": lambda: ContinuousFSP(sys1, 0.1, None, 0.0, 0.01)}[request.param]
    return [make(), make()]


@pytest.mark.parametrize("steps", [0, 1, 13])
def test_predictor_round_trip_continues_exactly(predictors, steps):
    a, b = predictors
    a.reset(2)
    _drive_predictor(a, np.random.default_rng(1), steps)
    b.reset(2)
    st = a.state()
    b.load_state(st)
    _assert_states_equal(b.state(), st)
    ya = _drive_predictor(a, np.random.default_rng(2), 15)
    yb = _drive_predictor(b, np.random.default_rng(2), 15)
    np.testing.assert_array_equal(ya, yb)
    _assert_states_equal(a.state(), b.state())


def test_predictor_kinds_and_parameters(sys1):
    assert NoPredictor(2, 1, 0.1).kernel_kind == "none"
    assert NoPredictor(2, 1, 0.1).runtime_parameters() is None
    p = _cfsp(sys1, "foh")
    assert p.kernel_kind == "continuous_fsp"
    rt = p.runtime_parameters()
    np.testing.assert_array_equal(rt.Ad, p.runtime_matrices().Ad)
    assert p.state()["started"].shape == () and not p.state()["started"]
    d = build_controller(load_case("case4"), compiled=False).predictor
    assert isinstance(d, DiscreteFSP) and d.kernel_kind == "lti"
    par = d.runtime_parameters()
    ss = d.state_space()
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(par, name), getattr(ss, name))
        assert not getattr(par, name).flags.writeable
    # join_state is the inverse of split_state
    d.reset(2)
    _drive_predictor(d, np.random.default_rng(4), 5)
    z = d.join_state(d.state())
    assert z.shape == (2, par.A.shape[0])
    _assert_states_equal(d.split_state(z), d.state())


# ------------------------------------------------------------------ the controller
def _drive_controller(ctl, rng, steps):
    out = []
    for _ in range(steps):
        x, xd = rng.normal(size=(2, ctl.n)), rng.normal(size=(2, ctl.n))
        ubar = rng.normal(size=(2, ctl.m)) if ctl.needs_ubar else None
        out.append(np.concatenate([ctl.step(x, xd, ubar), ctl.v, *ctl.predicted_state],
                                  axis=1))
    return np.array(out)


@pytest.mark.parametrize("compiled_", [False, True], ids=["numpy", "compiled"])
@pytest.mark.parametrize("changes", [[], ["compensation.kind='reference15'"],
                                     ["compensation.kind='inverse'"],
                                     ["compensation.kind='none'", "predictor.kind='none'"]],
                         ids=["uio", "reference15", "fixed", "bare"])
def test_controller_round_trip_case1_continues_exactly(compiled_, changes):
    """Loaded between sample instants (call 23; Ts = 10 dt) and at call 0."""
    case = load_case("case1", changes)
    a, b = (build_controller(case, compiled=compiled_) for _ in range(2))
    assert a.engine == b.engine == ("compiled" if compiled_ else "numpy")
    for steps in (0, 23):
        a.reset(2)
        _drive_controller(a, np.random.default_rng(1), steps)
        b.reset(2)
        st = a.state()
        b.load_state(st)
        _assert_states_equal(b.state(), st)
        ya = _drive_controller(a, np.random.default_rng(2), 31)
        yb = _drive_controller(b, np.random.default_rng(2), 31)
        np.testing.assert_array_equal(ya, yb)
        _assert_states_equal(a.state(), b.state())


@pytest.mark.parametrize("name", CASES)
def test_controller_round_trip_every_case(name):
    case = load_case(name)
    for compiled_ in (False, True):
        a, b = (build_controller(case, compiled=compiled_) for _ in range(2))
        a.reset(2)
        _drive_controller(a, np.random.default_rng(1), 17)
        b.reset(2)
        b.load_state(a.state())
        ya = _drive_controller(a, np.random.default_rng(2), 12)
        yb = _drive_controller(b, np.random.default_rng(2), 12)
        np.testing.assert_array_equal(ya, yb)
        _assert_states_equal(a.state(), b.state())


@pytest.mark.parametrize("name, steps", [("case1", 437), ("case3", 40), ("case4", 23)])
def test_compiled_controller_state_is_the_numpy_state(name, steps):
    """Same keys and shapes for both engines, equal to 1e-12; a state moves across engines.

    (case I stops before the UIO reads v[0], see tests/properties/test_kernel.py.)
    """
    case = load_case(name)
    a, b = build_controller(case, compiled=False), build_controller(case, compiled=True)
    assert a.engine == "numpy" and b.engine == "compiled"
    a.reset(2)
    b.reset(2)
    _assert_states_equal(a.state(), b.state())  # the reset state
    rng = np.random.default_rng(3)
    for _ in range(steps):
        x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
        a.step(x, xd)
        b.step(x, xd)
    sa, sb = a.state(), b.state()
    _assert_states_close(sa, sb)
    assert np.any(sb["estimator.omega"] != 0) and np.any(sb["predictor." + next(
        k[10:] for k in sb if k.startswith("predictor."))] != 0)
    # the numpy state loaded into a compiled controller (and back) continues the same
    c, d = build_controller(case, compiled=True), build_controller(case, compiled=False)
    c.reset(2)
    d.reset(2)
    c.load_state(sa)
    d.load_state(sb)
    x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
    ua, uc = a.step(x, xd), c.step(x, xd)
    np.testing.assert_allclose(uc, ua, rtol=1e-10, atol=1e-9)
    _assert_states_close(a.state(), c.state())
    d.step(x, xd)
    _assert_states_close(a.state(), d.state())


def _simulate(case, engine, compiled_, t_final):
    s = case.simulation
    ctl = build_controller(case, compiled=compiled_)
    r = simulate(build_plant(case), ctl, t_final=t_final, h=s.step, x0=s.x0,
                 xdot0=s.xdot0, engine=engine)
    assert r.info["engine"] == engine
    return ctl


@pytest.mark.parametrize("name, changes, t_final", [
    ("case1", [], 12.0),
    ("case1", ["compensation.kind='reference15'"], 3.0),
    ("case1", ["compensation.kind='inverse'"], 3.0),
    ("case3", [], 0.3),
    ("case4", [], 8.0),
])
def test_state_after_a_compiled_run_is_the_numpy_runs(name, changes, t_final):
    """Both a compiled controller (its own pack) and a numpy one (the run's pack)."""
    case = load_case(name, changes)
    ref = _simulate(case, "numpy", False, t_final).state()
    assert ref["calls"] > 0
    for compiled_ in (True, False):
        ctl = _simulate(case, "compiled", compiled_, t_final)
        st = ctl.state()
        assert int(st["calls"]) == int(ref["calls"])
        _assert_states_close(ref, st)
        if compiled_:  # the objects themselves hold the state after a sync
            ctl.sync()
            objects = {f"{name_}.{k}": v for name_, block in (("predictor", ctl.predictor),
                                                              ("estimator", ctl.estimator))
                       for k, v in block.state().items()}
            _assert_states_close({k: ref[k] for k in objects}, objects)
    if "estimator.omega" in ref and name != "case3":
        assert np.max(np.abs(ref["estimator.omega"])) > 0


def test_controller_load_state_errors_and_custom_blocks(sys1):
    ctl = build_controller(load_case("case1"), compiled=True)
    st = ctl.state()
    with pytest.raises(SimulationError, match="missing"):
        ctl.load_state({k: v for k, v in st.items() if k != "v"})
    with pytest.raises(SimulationError, match="unknown"):
        ctl.load_state({**st, "extra": np.zeros(1)})
    with pytest.raises(SimulationError, match="shape"):
        ctl.load_state({**st, "v": np.zeros((3, 1))})
    # the packed blocks start at call 0: a started predictor at call 0 is no reachable state
    with pytest.raises(SimulationError, match="started"):
        ctl.load_state({**st, "predictor.started": np.array(True)})

    class Custom(NoPredictor):
        def predict(self, x, xdot):
            return 2 * x, 2 * xdot

    c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1,
                   predictor=Custom(2, 1, 0.1), inverse="none")
    assert c.compiled and c.engine == "numpy" and c.pack is None  # numpy: the kernel
    u = c.step(np.ones((1, 2)), np.zeros((1, 2)))                 # would not double x
    np.testing.assert_allclose(u, 2 * np.ones((1, 2)) @ c.G.T)
    assert set(c.state()) == {"calls", "v", "u_hat", "x_f", "xdot_f", "excitation"}

    class Opaque:
        n, m, dt = 2, 1, 0.1

        def reset(self, batch=1):
            pass

        def predict(self, x, xdot):
            return x, xdot

        def update(self, v):
            pass

    c = Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, predictor=Opaque(), inverse="none")
    c.step(np.ones((1, 2)), np.zeros((1, 2)))
    with pytest.raises(SimulationError, match="state"):
        c.state()
