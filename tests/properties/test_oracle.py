"""The one loop description against an independent implementation of its equations.

The block objects (predictors, estimators) step their own equations in plain numpy
(``Controller(compiled=False)``: the readable reference). Wrapped so that the simulation
loop calls them back instead of packing them, they run the same closed loop as the
description's compiled rendering; the two agree to rounding (1e-12 of each signal's size).
"""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import build_controller, build_plant
from receptance.studies.cases import load_case
from tests.properties.test_engines import ARRAYS, BATCH1, OTHER_BLOCKS


class Blocks:
    """A controller's own numpy blocks, called back by the loop (never packed)."""

    def __init__(self, ctl):
        assert not ctl.compiled and ctl.engine == "numpy"
        self.ctl = ctl

    def __getattr__(self, name):
        return getattr(self.ctl, name)


def _assert_close(a, b, rel=1e-12):
    assert a.info["kernel"] == "interpreted" and b.info["kernel"] == "compiled"
    for k in ("t", "diverged", "diverged_at", "delay_steps", "true_right"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    for k in ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape, k
        scale = max(float(np.max(np.abs(x))), 1e-300) if x.size else 1.0
        assert np.max(np.abs(x - y), initial=0.0) <= rel * scale, k


def _assert_states_close(sa, sb, rel):
    assert sa.keys() == sb.keys()
    for k in sa:
        a, b = np.asarray(sa[k]), np.asarray(sb[k])
        assert a.shape == b.shape, k
        if a.dtype.kind in "biu":
            np.testing.assert_array_equal(a, b, err_msg=k)
            continue
        scale = max(float(np.max(np.abs(a), initial=0.0)), 1e-300)
        assert np.max(np.abs(a - b), initial=0.0) <= rel * scale, k


def _both(case, t_final, overrides=None, **kw):
    from receptance.studies.build import _overrides

    s = case.simulation
    o, batch = _overrides(case, overrides)
    initial = {}
    if "compensation.initial_right" in o:
        initial = {"right": o["compensation.initial_right"],
                   "left": o["compensation.initial_left"]}
    out = []
    for compiled in (False, True):
        ctl = build_controller(case, initial=initial, compiled=compiled)
        run_ctl = Blocks(ctl) if not compiled else ctl
        out.append((simulate(build_plant(case, o), run_ctl, t_final=t_final, h=s.step,
                             x0=s.x0, xdot0=s.xdot0, batch=batch,
                             engine="numpy" if not compiled else "compiled", **kw), ctl))
    (a, ca), (b, cb) = out
    _assert_close(a, b)
    # the controllers end in the same state: the objects' own, and the packed one
    _assert_states_close(ca.state(), cb.state(), 1e-12)
    return a, b


def test_case1_full_scheme_batch_with_model_errors():
    a, b = _both(load_case("case1"), 25.0, BATCH1, record_every=0.05)
    assert np.max(np.abs(a.right - 1.4)) > 0.1  # the estimates moved: a real check


def test_case4_discrete_fsp_unstable_plant():
    over = {"simulation.model_error.alpha_C": [0.0, 0.04],
            "plant.dead_zone.right": [[0.5], [0.3]], "plant.dead_zone.left": [[0.5], [0.6]]}
    a, _ = _both(load_case("case4"), 30.0, over)
    assert np.max(np.abs(a.omega)) > 1e-3


@pytest.mark.parametrize("changes", OTHER_BLOCKS)
def test_other_blocks(changes):
    _both(load_case("case1", changes), 15.0)


def test_case2_two_inputs_and_case3_noise_with_excitation():
    _both(load_case("case2"), 10.0)
    three = {"plant.dead_zone.right": [[0.04], [0.03], [0.04]]}
    _both(load_case("case3"), 0.6, three, noise=NoiseSpec(1e-9, 0.01, seed=[4, 5, 4]))


def test_plain_smith_predictor_exact_inverse_fixed_break_points(sys1):
    from receptance.control.adaptive import FixedBreakPoints
    from receptance.control.predictor import ContinuousFSP

    def run(compiled):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1,
                       predictor=ContinuousFSP(sys1, 1.0, None, 0.0, 0.01),
                       estimator=FixedBreakPoints([0.8], [0.7]), inverse="exact",
                       compiled=compiled)
        plant = TruePlant(sys1, 1.0, [0.9], [0.75], alpha_C=[0.0, 0.1])
        return simulate(plant, c if compiled else Blocks(c), t_final=20.0, h=0.01,
                        x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                        engine="compiled" if compiled else "numpy")

    a, b = run(False), run(True)
    _assert_close(a, b)
    assert np.all(a.right == 0.8) and np.max(np.abs(a.u_hat)) > 0.8


# random measurements: case I stops before the UIO reads v[0] (sample d + 1 = 51), where
# v[0] = +-1e-18 (zero but for rounding) and its sign, i.e. rounding, decides the gate;
# in the closed loop omega is ~1e-18 there too, so it does not matter (validation.md N8)
@pytest.mark.parametrize("name, steps", [("case1", 437), ("case2", 300), ("case3", 300),
                                         ("case4", 23)])
def test_controller_step_equals_the_numpy_blocks(name, steps):
    case = load_case(name)
    ctls = [build_controller(case, compiled=c) for c in (False, True)]
    assert [c.engine for c in ctls] == ["numpy", "compiled"]
    rng = np.random.default_rng(3)
    for ctl in ctls:
        ctl.reset(2)
    for _ in range(steps):
        x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
        ub = rng.normal(size=(2, case.m)) if ctls[0].needs_ubar else None
        u = [ctl.step(x, xd, ub) for ctl in ctls]
        # (the smooth inverse has slope beta = 1e6 near v = 0: rounding of v times 1e6)
        np.testing.assert_allclose(u[1], u[0], rtol=1e-10, atol=1e-9)
    _assert_states_close(ctls[0].state(), ctls[1].state(), 1e-10)
