"""The compiled closed loop (receptance.simulation.kernel) gives the numbers of the numpy loop."""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import load_case

ARRAYS = ("x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left", "omega")


def _run_case(case, engine, t_final, overrides=None, **kw):
    s = case["simulation"]
    from receptance.studies.build import _overrides

    o, batch = _overrides(case, overrides)
    initial = {}
    if "compensation.initial_right" in o:
        initial = {"right": o["compensation.initial_right"],
                   "left": o["compensation.initial_left"]}
    # the numpy reference runs the numpy blocks (their own estimator/predictor objects advance)
    ctl = build_controller(case, initial=initial, compiled=engine != "numpy")
    r = simulate(build_plant(case, o), ctl, t_final=t_final, h=s["step"], x0=s["x0"],
                 xdot0=s["xdot0"], batch=batch, engine=engine, **kw)
    return r, ctl


def _assert_same(a, b, rel=1e-12):
    # the generic kernel, asked for by name: whatever the kernel cache holds, it is the one
    # compared with numpy here (the specialised kernel is compared with it bit for bit in
    # test_kernel_gen.py)
    assert a.info["engine"] == "numpy" and b.info["engine"] == "compiled"
    assert b.info["kernel"] == "generic"
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.diverged, b.diverged)
    np.testing.assert_array_equal(a.diverged_at, b.diverged_at)
    np.testing.assert_array_equal(a.delay_steps, b.delay_steps)
    np.testing.assert_array_equal(a.true_right, b.true_right)
    for k in ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape, k
        scale = max(float(np.max(np.abs(x))), 1e-300) if x.size else 1.0
        assert np.max(np.abs(x - y), initial=0.0) <= rel * scale, k


BATCH1 = {
    "plant.dead_zone.right": [[0.9], [0.6], [1.2]],
    "plant.dead_zone.left": [[0.75], [0.5], [1.0]],
    "simulation.model_error.alpha_M": [0.0, 0.05, -0.04],
    "simulation.model_error.alpha_K": [0.0, -0.03, 0.05],
    "simulation.model_error.alpha_tau": [0.0, 0.013, -0.02],
    "compensation.initial_right": [[1.4], [0.0], [2.0]],
    "compensation.initial_left": [[1.4], [0.0], [2.0]],
}


def test_case1_full_scheme_batch_with_model_errors_matches_numpy():
    case = load_case("case1")
    a, ca = _run_case(case, "numpy", 25.0, BATCH1, record_every=0.05)
    b, cb = _run_case(case, "generic", 25.0, BATCH1, record_every=0.05)
    _assert_same(a, b)
    assert np.max(np.abs(a.right - 1.4)) > 0.1  # the estimates moved: a real check
    assert len(set(b.delay_steps.tolist())) == 3  # per-scenario true delays
    # the controller is left where the run ended (views and estimator)
    for va, vb in zip(ca.estimates, cb.estimates, strict=True):
        np.testing.assert_allclose(vb, va, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cb.v, ca.v, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cb.estimator.right, ca.estimator.right, rtol=1e-12)
    _assert_same_predictor_state(ca, cb)


def _assert_same_predictor_state(ca, cb):
    """The predictor objects hold the same state after both runs (written back)."""
    sa, sb = ca.predictor.internal_state(), cb.predictor.internal_state()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert sa[k].shape == sb[k].shape, k
        scale = max(float(np.max(np.abs(sa[k]), initial=0.0)), 1e-300)
        assert np.max(np.abs(sa[k] - sb[k]), initial=0.0) <= 1e-12 * scale, k
    assert any(np.any(v != 0) for v in sb.values())  # moved: a real check


def test_case4_discrete_fsp_unstable_plant_matches_numpy():
    case = load_case("case4")
    over = {"simulation.model_error.alpha_C": [0.0, 0.04],
            "plant.dead_zone.right": [[0.5], [0.3]], "plant.dead_zone.left": [[0.5], [0.6]]}
    a, ca = _run_case(case, "numpy", 30.0, over)
    b, cb = _run_case(case, "generic", 30.0, over)
    _assert_same(a, b)
    assert np.max(np.abs(a.omega)) > 1e-3
    _assert_same_predictor_state(ca, cb)


# random measurements: case I stops before the UIO reads v[0] (sample d + 1 = 51), where
# v[0] = +-1e-18 (zero but for rounding) and its sign, i.e. rounding, decides the gate;
# in the closed loop omega is ~1e-18 there too, so it does not matter (validation.md N8)
@pytest.mark.parametrize("name, steps", [("case1", 437), ("case4", 23)])
def test_compiled_controller_step_then_sync_leaves_the_objects_in_the_numpy_state(name, steps):
    case = load_case(name)
    ctls = [build_controller(case, compiled=c) for c in (False, True)]
    rng = np.random.default_rng(3)
    for ctl in ctls:
        ctl.reset(2)
    for _ in range(steps):
        x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
        u = [ctl.step(x, xd) for ctl in ctls]
        # (the smooth inverse has slope beta = 1e6 near v = 0: rounding of v times 1e6)
        np.testing.assert_allclose(u[1], u[0], rtol=1e-10, atol=1e-9)
    ctls[1].sync()
    _assert_same_predictor_state(*ctls)
    np.testing.assert_allclose(ctls[1].estimator.right, ctls[0].estimator.right, rtol=1e-12)
    # stepping on after a sync continues from the same state in both
    x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
    np.testing.assert_allclose(ctls[1].step(x, xd), ctls[0].step(x, xd), rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("changes", [
    ["compensation.kind='reference15'"],
    ["compensation.kind='inverse'"],
    ["compensation.kind='none'", "predictor.kind='none'"],
])
def test_other_blocks_match_numpy(changes):
    case = load_case("case1", changes)
    a, _ = _run_case(case, "numpy", 15.0)
    b, _ = _run_case(case, "generic", 15.0)
    _assert_same(a, b)


def test_plain_smith_predictor_exact_inverse_fixed_break_points_match_numpy(sys1):
    from receptance.control.adaptive import FixedBreakPoints
    from receptance.control.predictor import ContinuousFSP

    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1,
                       predictor=ContinuousFSP(sys1, 1.0, None, 0.0, 0.01),
                       estimator=FixedBreakPoints([0.8], [0.7]), inverse="exact")
        plant = TruePlant(sys1, 1.0, [0.9], [0.75], alpha_C=[0.0, 0.1])
        return simulate(plant, c, t_final=20.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                        engine=engine)

    a, b = run("numpy"), run("generic")
    _assert_same(a, b)
    assert np.all(a.right == 0.8) and np.max(np.abs(a.u_hat)) > 0.8


def test_excitation_and_noise_with_per_scenario_seeds_match_numpy():
    case = load_case("case3")
    s = case["simulation"]
    runs = []
    for engine in ("numpy", "generic"):
        ctl = build_controller(case)
        runs.append(simulate(build_plant(case), ctl, t_final=0.6, h=s["step"], x0=s["x0"],
                             xdot0=s["xdot0"], batch=3, engine=engine,
                             noise=NoiseSpec(1e-9, 0.01, seed=[4, 5, 4])))
    _assert_same(*runs)
    v = runs[1].v[:, :, 0]
    assert not np.allclose(v[:, 0], v[:, 1]) and np.allclose(v[:, 0], v[:, 2])


def test_divergence_detection_and_truncation_match_numpy(sys1):
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        plant = TruePlant(sys1, 5.0, alpha_K=[0.0, 0.3])
        return simulate(plant, c, t_final=400.0, h=0.01, x0=[3, 1], xdot0=[0.2, 0.1],
                        divergence_limit=1e3, engine=engine)

    a, b = run("numpy"), run("generic")
    _assert_same(a, b)
    assert b.diverged.all() and b.t[-1] < 400.0  # the run stopped at the last divergence
    assert b.diverged_at[0] != b.diverged_at[1]


def test_partial_divergence_matches_numpy(sys1):
    """One scenario diverges (5 s delay, no predictor), the other (no delay) does not."""
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        plant = TruePlant(sys1, 5.0, alpha_tau=[-1.0, 0.0])
        return simulate(plant, c, t_final=200.0, h=0.01, x0=[3, 1], xdot0=[0.2, 0.1],
                        divergence_limit=1e3, engine=engine)

    a, b = run("numpy"), run("generic")
    _assert_same(a, b)
    assert b.diverged.tolist() == [False, True] and b.t[-1] == 200.0
    assert np.all(b.x[b.t > b.diverged_at[1] + 0.1, 1] == b.x[-1, 1])  # frozen


def test_auto_engine_choice_and_errors(sys1):
    case = load_case("case1")
    r = simulate_case(case, t_final=1.0)
    assert r.info["engine"] == "compiled"

    class Spy(Controller):
        def step(self, x, xdot, ubar=None):
            return super().step(x, xdot, ubar)

    spy = Spy(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none")
    kw = dict(t_final=0.5, h=0.01, x0=[0, 0], xdot0=[0, 0])
    assert simulate(TruePlant(sys1, 0.0), spy, **kw).info["engine"] == "numpy"
    c = Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none")
    dist = simulate(TruePlant(sys1, 0.0), c, input_disturbance=lambda t: [0.1, 0.0], **kw)
    assert dist.info["engine"] == "numpy"
    with pytest.raises(SimulationError, match="compiled"):
        simulate(TruePlant(sys1, 0.0), spy, engine="compiled", **kw)
    with pytest.raises(SimulationError, match="engine"):
        simulate(TruePlant(sys1, 0.0), c, engine="fast", **kw)


@pytest.mark.parametrize("name", ["case1", "case2", "case3", "case4"])
def test_compiled_controller_step_matches_numpy_blocks(name):
    case = load_case(name)
    a = build_controller(case, compiled=False)
    b = build_controller(case, compiled=True)
    assert b._pack is not None and a._pack is None
    a.reset(2)
    b.reset(2)
    rng = np.random.default_rng(3)
    out = {"a": [], "b": []}
    for _ in range(120):
        x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
        for key, c in (("a", a), ("b", b)):
            out[key].append(np.concatenate([c.step(x, xd), c.v, *c.estimates, c.omega,
                                            *c.predicted_state], axis=1))
        assert not b.v.flags.writeable and b.estimates[0].shape == a.estimates[0].shape
    ya, yb = np.array(out["a"]), np.array(out["b"])
    # per signal, relative to its size over the run
    scale = np.max(np.abs(ya), axis=(0, 1))
    tol = 1e-12 * np.maximum(scale, 1e-300)
    # u = v + sat(beta v): near v = 0 (the first v is rounding noise about 0) the smooth
    # inverse multiplies the rounding of v by beta, so u gets beta times v's rounding
    tol[: case.m] += b.beta * 1e-15 * scale[case.m : 2 * case.m]
    assert np.all(np.max(np.abs(ya - yb), axis=(0, 1)) <= tol)
    assert np.all(scale[: case.m] > 1e-3)  # the commands are not trivial
    with pytest.raises(SimulationError, match="shape"):
        b.step(np.zeros((3, case.n)), np.zeros((3, case.n)))


def test_continuous_fsp_runtime_matrices_are_what_the_kernel_packs(sys1):
    from receptance.control.predictor import ContinuousFSP, design_continuous_filter

    filt = design_continuous_filter(1.0, 0.3, [1.0])
    for hold in ("zoh", "foh"):
        p = ContinuousFSP(sys1, 1.0, filt, 0.1, 0.01, hold=hold)
        rt = p.runtime_matrices()
        zoh = sys1.with_changes(delta=0.1).zoh(0.01)
        np.testing.assert_array_equal(rt.Ad, zoh.Ad)
        np.testing.assert_array_equal(rt.Bd, zoh.Bd)
        assert rt.d == 100 and not rt.Ad.flags.writeable
        N = 2 * sys1.n
        np.testing.assert_array_equal(rt.phi.A, np.kron(np.eye(N), rt.phi_siso.A))
        if hold == "foh":
            np.testing.assert_array_equal(rt.state_offset, rt.phi.state_offset)
        else:
            assert rt.state_offset is None
    plain = ContinuousFSP(sys1, 1.0, None, 0.0, 0.01).runtime_matrices()
    assert plain.phi is None and plain.phi_siso is None and plain.state_offset is None


def test_true_plant_stacked_zoh_equals_each_scenario_bit_for_bit(sys1):
    import scipy.linalg as sla

    N = 2 * sys1.n
    for plant in (TruePlant(sys1, 1.0, alpha_M=[0.0, 0.05, -0.02], alpha_C=[0.0, 0.1, 0.0],
                            alpha_K=0.03),
                  TruePlant(sys1, 1.0, alpha_M=[0.0, 0.0, 0.01], alpha_K=[0.0, 0.1, 0.0])):
        Ad, Bd = plant.zoh(0.01, 3)
        for b in range(3):
            A, Bu = plant.continuous(b)  # the nominal system where every alpha is 0
            aug = np.zeros((N + Bu.shape[1],) * 2)
            aug[:N, :N], aug[:N, N:] = A, Bu
            E = sla.expm(aug * 0.01)
            np.testing.assert_array_equal(Ad[b], E[:N, :N])
            np.testing.assert_array_equal(Bd[b], E[:N, N:])


def test_block_split_does_not_change_the_numbers(monkeypatch):
    """Blocks of 2 (the last a single scenario: the one-scenario paths) equal one block."""
    from receptance.simulation import kernel

    case = load_case("case1")
    over = {k: v for k, v in BATCH1.items() if not k.startswith("compensation")}
    over = {k: (v + v[:2]) for k, v in over.items()}  # 5 scenarios
    runs = []
    for width in (256, 2):
        monkeypatch.setattr(kernel, "BLOCK", width)
        runs.append(_run_case(case, "generic", 8.0, over)[0])
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(runs[0], k), getattr(runs[1], k), err_msg=k)
    assert runs[0].x.shape[1] == 5
