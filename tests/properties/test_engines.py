"""Every rendering of the one loop description gives the same numbers, bit for bit.

The loop (receptance.simulation.loop, the controller's equations in receptance.control.blocks)
runs compiled by numba (one scenario, or 4 side by side) or interpreted by Python (per
scenario, or on numpy vectors over the scenarios). They evaluate the same operations in
the same order, so their results are compared with ``assert_array_equal``. Each compiled
structure costs seconds once (then cached on disk), so the cases below cover every block
kind with few structures. The equations themselves are checked against an independent
implementation in tests/properties/test_oracle.py and against the dissertation in
tests/evals.
"""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.simulation import loop as lp
from receptance.simulation import simulate as sim
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import build_controller, build_plant
from receptance.studies.cases import load_case

ARRAYS = ("x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left", "omega")

BATCH1 = {
    "plant.dead_zone.right": [[0.9], [0.6], [1.2]],
    "plant.dead_zone.left": [[0.75], [0.5], [1.0]],
    "simulation.model_error.alpha_M": [0.0, 0.05, -0.04],
    "simulation.model_error.alpha_K": [0.0, -0.03, 0.05],
    "simulation.model_error.alpha_tau": [0.0, 0.013, -0.02],
    "compensation.initial_right": [[1.4], [0.0], [2.0]],
    "compensation.initial_left": [[1.4], [0.0], [2.0]],
}


def _run_case(case, engine, t_final, overrides=None, **kw):
    from receptance.studies.build import _overrides

    s = case.simulation
    o, batch = _overrides(case, overrides)
    initial = {}
    if "compensation.initial_right" in o:
        initial = {"right": o["compensation.initial_right"],
                   "left": o["compensation.initial_left"]}
    ctl = build_controller(case, initial=initial, compiled=engine != "numpy")
    r = simulate(build_plant(case, o), ctl, t_final=t_final, h=s.step, x0=s.x0,
                 xdot0=s.xdot0, batch=batch, engine=engine, **kw)
    return r, ctl


def _assert_identical(a, b):
    assert a.info["kernel"] == "interpreted" and b.info["kernel"] == "compiled"
    for k in ("t", "diverged", "diverged_at", "delay_steps", "true_right", *ARRAYS):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def _pair(case, t_final, overrides=None, **kw):
    a, ca = _run_case(case, "numpy", t_final, overrides, **kw)
    b, cb = _run_case(case, "compiled", t_final, overrides, **kw)
    _assert_identical(a, b)
    # the controllers are left in the same state (written back from the packed arrays)
    sa, sb = ca.state(), cb.state()
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)
    return a, b


def test_case1_batch_side_by_side_lanes_tail_and_chunks(monkeypatch):
    """9 scenarios: two groups of 4 lanes and one single (compiled), numpy vectors
    (interpreted); per-scenario plants and delays; 5,000 steps = two chunks of the loop."""
    monkeypatch.setattr(sim, "WIDE_WORK", 0)  # 4 lanes side by side however short the run
    over = {k: np.concatenate([np.asarray(v)] * 3)[:9] for k, v in BATCH1.items()}
    a, b = _pair(load_case("case1"), 50.0, over, record_every=0.05)
    assert np.max(np.abs(b.right - 1.4)) > 0.1  # the estimates moved: a real check
    assert len(set(b.delay_steps.tolist())) == 3  # per-scenario true delays


def test_case1_three_scenarios_per_scenario_interpreted():
    a, b = _pair(load_case("case1"), 25.0, BATCH1, record_every=0.05)
    assert np.max(np.abs(a.right - 1.4)) > 0.1


def test_case4_discrete_fsp_unstable_plant():
    over = {"simulation.model_error.alpha_C": [0.0, 0.04],
            "plant.dead_zone.right": [[0.5], [0.3]], "plant.dead_zone.left": [[0.5], [0.6]]}
    a, b = _pair(load_case("case4"), 50.0, over)
    assert np.max(np.abs(b.omega)) > 1e-3


def test_case2_two_inputs():
    _pair(load_case("case2"), 10.0)


#: Test case I with its other estimator and inverse kinds, and with neither nor a predictor
OTHER_BLOCKS = [
    ["compensation.kind='reference15'"],
    ["compensation.kind='inverse'"],
    ["compensation.kind='none'", "predictor.kind='none'"],
]


@pytest.mark.parametrize("changes", OTHER_BLOCKS)
def test_other_blocks(changes):
    _pair(load_case("case1", changes), 10.0)


def test_plain_smith_exact_inverse_fixed_break_points_and_divergence(sys1):
    from receptance.control.adaptive import FixedBreakPoints
    from receptance.control.predictor import ContinuousFSP

    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1,
                       predictor=ContinuousFSP(sys1, 1.0, None, 0.0, 0.01),
                       estimator=FixedBreakPoints([0.8], [0.7]), inverse="exact")
        plant = TruePlant(sys1, 1.0, [0.9], [0.75], alpha_K=[0.0, 3.0])
        return simulate(plant, c, t_final=60.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                        divergence_limit=50.0, engine=engine)

    a, b = run("numpy"), run("compiled")
    _assert_identical(a, b)
    assert b.diverged.tolist() == [False, True]  # the stiffened plant diverges: frozen after
    assert np.max(np.abs(b.u_hat)) > 0.8


def test_excitation_and_noise_with_per_scenario_seeds():
    case = load_case("case3")
    s = case.simulation
    runs = [simulate(build_plant(case), build_controller(case), t_final=0.6, h=s.step,
                     x0=s.x0, xdot0=s.xdot0, batch=3, engine=engine,
                     noise=NoiseSpec(1e-9, 0.01, seed=[4, 5, 4]))
            for engine in ("numpy", "compiled")]
    _assert_identical(*runs)
    v = runs[1].v[:, :, 0]
    assert not np.allclose(v[:, 0], v[:, 1]) and np.allclose(v[:, 0], v[:, 2])


def test_divergence_of_every_scenario_stops_the_run(sys1):
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        plant = TruePlant(sys1, 5.0, alpha_K=[0.0, 0.3])
        return simulate(plant, c, t_final=400.0, h=0.01, x0=[3, 1], xdot0=[0.2, 0.1],
                        divergence_limit=1e3, engine=engine)

    a, b = run("numpy"), run("compiled")
    _assert_identical(a, b)
    assert b.diverged.all() and b.t[-1] < 400.0  # the run stopped at the last divergence
    assert b.diverged_at[0] != b.diverged_at[1]


def test_partial_divergence_freezes_that_scenario(sys1):
    """One scenario diverges (5 s delay, no predictor), the other (no delay) does not."""
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        plant = TruePlant(sys1, 5.0, alpha_tau=[-1.0, 0.0])
        return simulate(plant, c, t_final=200.0, h=0.01, x0=[3, 1], xdot0=[0.2, 0.1],
                        divergence_limit=1e3, engine=engine)

    a, b = run("numpy"), run("compiled")
    _assert_identical(a, b)
    assert b.diverged.tolist() == [False, True] and b.t[-1] == 200.0
    assert np.all(b.x[b.t > b.diverged_at[1] + 0.1, 1] == b.x[-1, 1])  # frozen


def test_disturbances_at_the_input_and_the_output_run_compiled_too(sys1):
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        return simulate(TruePlant(sys1, 0.5, alpha_M=[0.0, 0.1]), c, t_final=30.0, h=0.01,
                        x0=[0.2, 0.0], xdot0=[0.0, 0.0], engine=engine,
                        input_disturbance=lambda t: [0.3 * np.sin(2.0 * t), 0.1],
                        output_disturbance=lambda t: 1e-3 * np.cos(5.0 * t) * np.ones(4))

    a, b = run("numpy"), run("compiled")
    _assert_identical(a, b)
    quiet = run("numpy").x  # the same run twice: deterministic
    np.testing.assert_array_equal(quiet, a.x)


def test_interpreted_per_scenario_and_vectors_agree(monkeypatch):
    """The interpreted loop per scenario (Python floats) and on numpy vectors."""
    case = load_case("case1")
    runs = []
    for vector_from in (1, 100):
        monkeypatch.setattr(lp, "VECTOR_FROM", vector_from)
        runs.append(_run_case(case, "numpy", 8.0, BATCH1)[0])
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(runs[0], k), getattr(runs[1], k), err_msg=k)


def test_controller_step_compiled_and_interpreted_agree():
    """Controller.step rendered alone from the same description, both ways, on two packs."""
    from receptance.control import program

    for name in ("case1", "case3", "case4"):
        case = load_case(name)
        ctls = [build_controller(case, compiled=True) for _ in range(2)]
        for c in ctls:
            c.reset(2)
        steps = [program.controller_step(c.pack, compiled=k)
                 for c, k in zip(ctls, (False, True), strict=True)]
        assert [s.kind for s in steps] == ["interpreted", "compiled"]
        rng = np.random.default_rng(5)
        empty = np.zeros((2, 0))
        for k in range(150):
            x, xd = rng.normal(size=(2, case.n)), rng.normal(size=(2, case.n))
            out = []
            for c, step in zip(ctls, steps, strict=True):
                u = np.empty((2, case.m))
                step(c.pack.S, c.pack.P, c.pack.I, k, 0.0, x, xd, empty, u)
                out.append(u)
            np.testing.assert_array_equal(out[0], out[1])
        np.testing.assert_array_equal(ctls[0].pack.S, ctls[1].pack.S)
        assert np.any(ctls[1].pack.S != 0)  # the state moved


def test_a_loop_that_fails_to_compile_falls_back_or_is_a_clear_error(monkeypatch):
    def broken(self, *args):
        raise RuntimeError("no")

    monkeypatch.setattr(lp.Loop, "prepare", broken)
    monkeypatch.setattr(sim, "AUTO_COMPILE_WORK", 0)  # auto tries it
    case = load_case("case1")
    r, _ = _run_case(case, "auto", 1.0)
    assert r.info["kernel"] == "interpreted" and "no" in r.info["kernel_error"]
    with pytest.raises(SimulationError, match="failed to compile"):
        _run_case(case, "compiled", 1.0)


@pytest.mark.evals  # end to end: a numba compile from an empty cache (full suite only)
def test_auto_compiles_only_when_worth_it(sys1, tmp_path, monkeypatch):
    from receptance.control import codegen

    monkeypatch.setenv("RECEPTANCE_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "_modules", {})  # as in a new process
    monkeypatch.setattr(sim, "AUTO_USES_CACHE", True)  # the default (the suite turns it off)

    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.5, -1.0]]), 0.1,
                       inverse="none")
        return simulate(TruePlant(sys1, 0.03), c, t_final=5.0, h=0.01, x0=[1.0, 0.0],
                        xdot0=[0.0, 0.0], engine=engine)

    assert run("auto").info["kernel"] == "interpreted"  # short run, structure not compiled
    assert not list(tmp_path.glob("*.py"))  # nothing written
    comp = run("compiled")
    assert comp.info["kernel"] == "compiled" and list(tmp_path.glob("*.py"))
    assert run("auto").info["kernel"] == "compiled"  # compiled now: always used
    _assert_identical(run("numpy"), comp)


def test_too_large_structure_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(lp, "MAX_TERMS", 10)
    case = load_case("case1")
    with pytest.raises(SimulationError, match="too large to write out"):
        _run_case(case, "compiled", 1.0)
    r, _ = _run_case(case, "auto", 1.0)
    assert r.info["kernel"] == "interpreted"


def test_engine_choice_and_errors(sys1):
    class Spy(Controller):
        def step(self, x, xdot, ubar=None):
            return super().step(x, xdot, ubar)

    spy = Spy(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none")
    kw = dict(t_final=0.5, h=0.01, x0=[0, 0], xdot0=[0, 0])
    # a subclass may change step(): the loop calls it back (interpreted)
    assert simulate(TruePlant(sys1, 0.0), spy, **kw).info["kernel"] == "interpreted"
    with pytest.raises(SimulationError, match="compiled"):
        simulate(TruePlant(sys1, 0.0), spy, engine="compiled", **kw)
    c = Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none")
    with pytest.raises(SimulationError, match="reference"):
        simulate(TruePlant(sys1, 0.0), c, engine="compiled", method="reference", **kw)
    for bad in ("fast", "generic"):
        with pytest.raises(SimulationError, match="engine"):
            simulate(TruePlant(sys1, 0.0), c, engine=bad, **kw)


def test_fractional_true_delays_per_scenario(sys1):
    """True delays between steps (the input switches inside a step), one per scenario,
    with a whole one among them; the controller called back (interpreted) and packed."""
    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
        plant = TruePlant(sys1, 0.05, [0.1], [0.1], alpha_tau=[0.0, 0.0137, 0.5])
        return simulate(plant, c, t_final=30.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                        engine=engine)

    a, b = run("numpy"), run("compiled")
    _assert_identical(a, b)
    np.testing.assert_allclose(b.delay_steps, [5.0, 5.0685, 7.5], atol=1e-12)
