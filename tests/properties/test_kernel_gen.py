"""The specialised kernel (receptance.simulation.kernel_gen) gives the generic kernel's numbers bit for bit.

Each structure compiles once (seconds; cached on disk), so the cases below are chosen to
cover every block kind with few structures: continuous FSP + UIO + smooth inverse with
per-scenario plants and delays (side-by-side lanes and the one-scenario tail), the
discrete FSP (LTI predictor), reference [15], a plain Smith predictor with the exact
inverse and fixed break points, noise with excitation, divergence, and no predictor.
"""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.simulation import kernel_gen
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import build_controller, build_plant
from receptance.studies.cases import load_case
from tests.properties.test_kernel import BATCH1, _run_case

ARRAYS = ("x", "xdot", "v", "u_hat", "u_bar", "x_f", "xdot_f", "right", "left", "omega")


def _assert_identical(a, b):
    assert a.info["kernel"] == "generic" and b.info["kernel"] == "specialised"
    for k in ("t", "diverged", "diverged_at", "delay_steps", *ARRAYS):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def _pair(case, t_final, overrides=None, **kw):
    a, ca = _run_case(case, "generic", t_final, overrides, **kw)
    b, cb = _run_case(case, "specialised", t_final, overrides, **kw)
    _assert_identical(a, b)
    # the controller is left in the same state (the estimator views, v)
    np.testing.assert_array_equal(ca.v, cb.v)
    if ca.estimates is not None:
        for va, vb in zip(ca.estimates, cb.estimates, strict=True):
            np.testing.assert_array_equal(va, vb)
    return a, b


def test_case1_batch_side_by_side_lanes_and_tail():
    """9 scenarios: two groups of 4 lanes and one single, per-scenario plants and delays."""
    over = {k: np.concatenate([np.asarray(v)] * 3)[:9] for k, v in BATCH1.items()}
    # 50 s = 5,000 steps: two chunks of the loop (locals stored and reloaded between)
    a, b = _pair(load_case("case1"), 50.0, over, record_every=0.05)
    assert np.max(np.abs(b.right - 1.4)) > 0.1 and len(set(b.delay_steps.tolist())) == 3


def test_case4_discrete_fsp_single():
    case = load_case("case4")
    a, b = _pair(case, 50.0, {"plant.dead_zone.right": [[0.5]]})  # two chunks
    assert np.max(np.abs(b.omega)) > 1e-3


def test_case2_two_inputs_single():
    _pair(load_case("case2"), 10.0)


def test_a_kernel_that_fails_to_compile_falls_back_or_is_a_clear_error(monkeypatch):
    def broken(self, *args):
        raise RuntimeError("no")

    monkeypatch.setattr(kernel_gen.Specialised, "prepare", broken)
    monkeypatch.setattr(kernel_gen, "SPECIALISE_MIN_WORK", 0)  # auto tries it
    case = load_case("case1")
    r, _ = _run_case(case, "compiled", 1.0)
    assert r.info["kernel"] == "generic" and "no" in r.info["kernel_error"]
    with pytest.raises(SimulationError, match="failed to compile"):
        _run_case(case, "specialised", 1.0)


def test_reference15_single():
    _pair(load_case("case1", ["compensation.kind='reference15'"]), 10.0)


def test_plain_smith_exact_inverse_fixed_break_points_and_divergence(sys1):
    from receptance.control.adaptive import FixedBreakPoints
    from receptance.control.predictor import ContinuousFSP

    def run(engine, **kw):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1,
                       predictor=ContinuousFSP(sys1, 1.0, None, 0.0, 0.01),
                       estimator=FixedBreakPoints([0.8], [0.7]), inverse="exact")
        plant = TruePlant(sys1, 1.0, [0.9], [0.75], alpha_K=[0.0, 3.0])
        return simulate(plant, c, t_final=60.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0],
                        divergence_limit=50.0, engine=engine, **kw)

    a, b = run("generic"), run("specialised")
    _assert_identical(a, b)
    assert b.diverged.tolist() == [False, True]  # the stiffened plant diverges: frozen after
    assert np.max(np.abs(b.u_hat)) > 0.8


def test_noise_excitation_and_no_predictor():
    case = load_case("case3")
    s = case["simulation"]
    runs = []
    for engine in ("generic", "specialised"):
        runs.append(simulate(build_plant(case), build_controller(case), t_final=0.6,
                             h=s["step"], x0=s["x0"], xdot0=s["xdot0"], batch=3,
                             engine=engine, noise=NoiseSpec(1e-9, 0.01, seed=[4, 5, 4])))
    _assert_identical(*runs)
    _pair(load_case("case1", ["compensation.kind='none'", "predictor.kind='none'"]), 10.0)


def test_auto_choice_compiles_only_when_worth_it(sys1, tmp_path, monkeypatch):
    monkeypatch.setenv("RECEPTANCE_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setattr(kernel_gen, "_loaded", {})

    def run(engine):
        c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.5, -1.0]]), 0.1,
                       inverse="none")
        return simulate(TruePlant(sys1, 0.0), c, t_final=5.0, h=0.01, x0=[1.0, 0.0],
                        xdot0=[0.0, 0.0], engine=engine)

    assert run("auto").info["kernel"] == "generic"  # short run, structure not compiled
    assert not list(tmp_path.glob("*.py"))  # nothing written
    spec = run("specialised")
    assert spec.info["kernel"] == "specialised" and list(tmp_path.glob("*.py"))
    assert run("auto").info["kernel"] == "specialised"  # compiled now: always used
    _assert_identical(run("generic"), spec)


def test_too_large_structure_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(kernel_gen, "MAX_TERMS", 10)
    case = load_case("case1")
    with pytest.raises(SimulationError, match="too large to write out"):
        _run_case(case, "specialised", 1.0)
    r, _ = _run_case(case, "compiled", 1.0)
    assert r.info["kernel"] == "generic"
