"""The assembled controller: sample-and-hold of v, inverse, excitation, shapes, errors."""

import numpy as np
import pytest

from receptance.control.adaptive import FixedBreakPoints, SquareWave, UIOEstimator
from receptance.control.controller import Controller
from receptance.control.predictor import NoPredictor
from receptance.errors import DesignError, SimulationError


def test_feedback_without_predictor_is_Fxdot_plus_Gx():
    F = np.array([[-2.0, -2.0]])
    G = np.array([[-1.0, -1.0]])
    c = Controller(F, G, 0.1, inverse="none")
    assert c.dt == 0.1
    x = np.array([[0.3, -0.1]])
    xd = np.array([[0.05, 0.2]])
    u = c.step(x, xd)
    np.testing.assert_allclose(u, xd @ F.T + x @ G.T)


def test_v_is_held_between_samples_with_fast_predictor():
    """With a predictor at dt = Ts/5, v is recomputed only every 5 calls (ERRATA E9)."""
    F = np.array([[1.0]])
    G = np.array([[2.0]])
    c = Controller(F, G, 0.05, predictor=NoPredictor(1, 1, 0.01), inverse="none")
    assert c.dt == 0.01 and c.ratio == 5
    outs = [c.step(np.array([[float(k)]]), np.array([[0.0]]))[0, 0] for k in range(11)]
    assert outs[:5] == [0.0] * 5
    assert outs[5:10] == [10.0] * 5
    assert outs[10] == 20.0


def test_smooth_and_exact_inverse_with_fixed_break_points():
    F = np.zeros((1, 1))
    G = np.ones((1, 1))
    est = FixedBreakPoints([0.9], [0.75])
    cs = Controller(F, G, 0.1, estimator=est, inverse="smooth", beta=10.0)
    ce = Controller(F, G, 0.1, estimator=FixedBreakPoints([0.9], [0.75]), inverse="exact")
    for x, smooth, exact in [(0.5, 1.4, 1.4), (-0.5, -1.25, -1.25), (0.01, 0.11, 0.91),
                             (-0.01, -0.11, -0.76)]:
        cs.reset(1)
        ce.reset(1)
        assert cs.step(np.array([[x]]), np.zeros((1, 1)))[0, 0] == pytest.approx(smooth)
        assert ce.step(np.array([[x]]), np.zeros((1, 1)))[0, 0] == pytest.approx(exact)


def test_excitation_added_to_v_on_sample_instants():
    c = Controller(np.zeros((1, 1)), np.zeros((1, 1)), 0.1, inverse="none",
                   excitation=SquareWave(0.01, 1.0, 1.0))
    vals = [c.step(np.zeros((1, 1)), np.zeros((1, 1)))[0, 0] for _ in range(15)]
    assert vals[:5] == [0.01] * 5 and vals[5:10] == [-0.01] * 5 and vals[10:] == [0.0] * 5


def test_batched_shapes_and_views(sys1):
    est = UIOEstimator.from_system(sys1, 0.3, 0.1, [0.15], [0.15], [1.4], [1.4])
    c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, estimator=est)
    c.reset(4)
    u = c.step(np.ones((4, 2)), np.zeros((4, 2)))
    assert u.shape == (4, 1)
    assert c.v.shape == (4, 1) and not c.v.flags.writeable
    r, l_ = c.estimates
    assert r.shape == (4, 1) and c.omega.shape == (4, 1)
    xf, xdf = c.predicted_state
    np.testing.assert_array_equal(xf, np.ones((4, 2)))


def test_controller_errors(sys1):
    with pytest.raises(DesignError, match="estimator"):
        Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="smooth")
    with pytest.raises(DesignError, match="shape"):
        Controller(np.zeros((1, 2)), np.zeros((1, 3)), 0.1, inverse="none")
    with pytest.raises(SimulationError, match="multiple"):
        Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none",
                   predictor=NoPredictor(2, 1, 0.03))
    with pytest.raises(DesignError, match="beta"):
        Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none", beta=0.0)
    est = UIOEstimator.from_system(sys1, 0.2, 0.05, [0.15], [0.15], [1.4], [1.4])
    with pytest.raises(DesignError, match="Ts"):
        Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, estimator=est)


def test_compiled_steps_give_the_same_numbers():
    """The compiled feedback/inverse/UIO path reproduces the numpy path (Test case III)."""
    from receptance.simulation.simulate import simulate
    from receptance.studies.build import build_controller, build_plant
    from receptance.studies.cases import load_case

    case = load_case("case3")
    s = case.simulation
    runs = []
    for compiled in (False, True):
        ctl = build_controller(case, compiled=compiled)
        runs.append(simulate(build_plant(case), ctl, t_final=1.5, h=s.step, x0=s.x0,
                             xdot0=s.xdot0))
    a, b = runs
    assert np.max(np.abs(a.x - b.x)) <= 1e-12
    assert np.max(np.abs(a.right - b.right)) <= 1e-12
    assert np.max(np.abs(a.left - b.left)) <= 1e-12
    assert np.max(np.abs(a.omega - b.omega)) <= 1e-12


def test_compiled_flag_and_engine(sys1):
    """compiled=True packs the blocks the kernel knows; anything else runs the numpy blocks."""
    est = UIOEstimator.from_system(sys1, 0.3, 0.1, [0.15], [0.15], [1.4], [1.4])
    F, G = np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]])
    c = Controller(F, G, 0.1, estimator=est)
    assert c.compiled and c.engine == "compiled" and c.pack is not None
    c = Controller(F, G, 0.1, estimator=est, compiled=False)
    assert not c.compiled and c.engine == "numpy" and c.pack is None

    class Logged(UIOEstimator):  # a subclass declares no kernel_kind: its step may differ
        pass

    logged = Logged(est.Ad, est.Bd, est.d, 0.1, [0.15], [0.15], [1.4], [1.4])
    c = Controller(F, G, 0.1, estimator=logged)
    assert c.compiled and c.engine == "numpy" and c.pack is None
    u = c.step(np.ones((1, 2)), np.zeros((1, 2)))
    np.testing.assert_allclose(u, Controller(F, G, 0.1, estimator=est).step(
        np.ones((1, 2)), np.zeros((1, 2))), rtol=1e-12)
