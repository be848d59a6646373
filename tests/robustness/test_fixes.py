"""The fixes behind the nasty table (issue 17, sections 5 and 6), checked at the API.

Each test checks what a user relies on: the right error class with the figure or form that
was wrong, or (where the input is good) the number the library answers.
"""

from __future__ import annotations

import numpy as np
import pytest

import receptance as rc
from receptance.errors import CaseFileError, ModelError, SimulationError, check_memory
from receptance.studies.cases import builtin_text, load_case


# ----------------------------------------------------------------- t_final: exact or refused
def _linear_case1():
    return load_case("case1", ["plant.delay=0.0", 'predictor.kind="none"',
                               'compensation.kind="none"', "simulation.t_final=1.0"])


def test_simulate_ends_exactly_at_t_final(sys1):
    case = _linear_case1()
    r = rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case), t_final=1.0, h=0.01,
                    x0=[1.0, 0.0], xdot0=[0.0, 0.0])
    assert r.t[-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("t_final", [1.005, 0.999, 0.001])
def test_simulate_refuses_a_t_final_it_would_round(sys1, t_final):
    case = _linear_case1()
    with pytest.raises(SimulationError, match="t_final"):
        rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case), t_final=t_final,
                    h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])


# ----------------------------------------------------------------- memory: estimate, refuse
def test_check_memory_names_both_figures():
    check_memory(1024.0, "a small thing", "nothing to change")  # fits: no error
    with pytest.raises(SimulationError, match=r"about 8 EiB.*this machine has .*iB: shorten"):
        check_memory(8.0 * 2**60, "a huge thing", "shorten it", SimulationError)


def test_huge_delay_is_refused_before_any_allocation():
    case = load_case("case1", ["plant.delay=1e9"])
    with pytest.raises(SimulationError, match="delay line of 100000000000 steps.*memory"):
        rc.simulate_case(case)


def test_huge_t_final_is_refused(sys1):
    case = _linear_case1()
    with pytest.raises(SimulationError, match="memory"):
        rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case), t_final=1e12,
                    h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])


def test_huge_sweep_grid_is_refused_before_its_values_exist():
    case = load_case("case4")
    with pytest.raises(CaseFileError, match="1000000000000 scenarios.*memory"):
        rc.run_sweep(case, grid=["plant.delay=0:1:1000000000000"], out=None)


# ----------------------------------------------------------------- ill-scaled models
@pytest.mark.parametrize("scale", [1e-300, 5e-324])
def test_ill_scaled_mass_is_a_model_error(scale):
    s = rc.SecondOrderSystem(scale * np.eye(2), [[1.0, -1.0], [-1.0, 1.0]],
                             [[3.0, -2.0], [-2.0, 3.0]], [[1.0], [0.0]])
    with pytest.raises(ModelError, match="ill-scaled"):
        s.poles  # noqa: B018


def test_uniformly_scaled_model_keeps_its_poles():
    # scaling M, C, K together leaves the poles: 1e-150 is extreme but representable
    base = rc.SecondOrderSystem(np.eye(2), [[0.1, 0.0], [0.0, 0.1]],
                                [[3.0, -2.0], [-2.0, 3.0]], [[1.0], [0.0]])
    tiny = rc.SecondOrderSystem(1e-150 * base.M, 1e-150 * base.C, 1e-150 * base.K, base.B)
    np.testing.assert_allclose(tiny.poles, base.poles, rtol=1e-9)


# ----------------------------------------------------------------- seeds
@pytest.mark.parametrize("seed", [-1, 2**63, 2**64, 1.5, True, "7"])
def test_noise_seed_out_of_range_is_refused(seed):
    with pytest.raises(SimulationError, match="seed"):
        rc.NoiseSpec(1e-6, 0.01, seed=seed)


def test_noise_seed_range_ends_are_accepted():
    for seed in (0, 2**63 - 1, np.array([0, 5], dtype=np.int64)):
        rc.NoiseSpec(1e-6, 0.01, seed=seed)


@pytest.mark.parametrize("seed", ["-1", "18446744073709551616"])
def test_case_seed_out_of_range_names_the_key(seed):
    with pytest.raises(CaseFileError, match=r"simulation.noise.seed.*2\*\*63"):
        load_case("case1", ["simulation.noise.power=1e-6", "simulation.noise.sample_time=0.01",
                            f"simulation.noise.seed={seed}"])


# ----------------------------------------------------------------- scheduler addresses
@pytest.mark.parametrize("address", ["nonsense", "tcp://", "tcp://:", "tcp://host:notaport",
                                     "tcp://[::1", "tcp://127.0.0.1:99999", "tcp://h:0",
                                     "udp://127.0.0.1:8786", "://x", " ", "tcp://a b:1",
                                     "\x01\x02", "inproc://nothing"])
def test_malformed_scheduler_address_is_a_case_error(address):
    from receptance.studies.sweep.run import _check_scheduler

    with pytest.raises(CaseFileError, match="HOST:PORT"):
        _check_scheduler(address)


@pytest.mark.parametrize("address", ["tcp://10.0.0.5:8786", "127.0.0.1:8786", "tls://h.x:1",
                                     "tcp://[::1]:8786", "ws://node-3:65535"])
def test_well_formed_scheduler_address_passes(address):
    from receptance.studies.sweep.run import _check_scheduler

    _check_scheduler(address)


# ----------------------------------------------------------------- plant.frf: one model
def _case3_frf(tmp_path, predictor):
    from receptance.models.frf.identify import synthetic_frf, write_frf_csv

    true = load_case("case3").system
    # the measured model is off by 5 % in stiffness: the controller's model is not the plant
    measured = true.with_changes(alpha_K=0.05)
    write_frf_csv(synthetic_frf(measured, 0.2, 10.0, 0.005, seed=3), tmp_path / "h.csv")
    text = builtin_text("case3").replace("delay = 0.1\n", 'delay = 0.1\nfrf = "h.csv"\n')
    path = tmp_path / "c.toml"
    path.write_text(text)
    return load_case(path, ["plant.dead_zone.right=[0.0]", "plant.dead_zone.left=[0.0]",
                            'compensation.kind="none"', "compensation.excitation.amplitude=0.0",
                            *predictor])


@pytest.mark.parametrize("predictor", [[], ['predictor.kind="continuous"', "predictor.tau_f=0.05",
                                            "predictor.resonances=[10.0]"]])
def test_theory_analyses_the_predictor_the_controller_runs(tmp_path, predictor):
    from receptance.studies.sweep.theory import LinearLoop, monodromy, unstable_count

    case = _case3_frf(tmp_path, predictor)
    model, plant = case.controller_model, case.system
    assert not np.allclose(model.K, plant.K, rtol=1e-3)
    loop = LinearLoop.from_case(case)
    # the true plant in the loop is the plant; the predictor's model is the controller's
    np.testing.assert_allclose(loop.Ap, plant.zoh(loop.h).Ad, rtol=1e-12, atol=1e-14)
    if loop.kind == "continuous":
        pert = model.with_changes(delta=case.predictor.delta) if case.predictor.delta else model
        np.testing.assert_allclose(loop.Am, pert.zoh(loop.h).Ad, rtol=1e-12, atol=1e-14)
    else:
        assert loop.kind == "discrete"
        from receptance.studies.build import build_predictor

        np.testing.assert_allclose(loop.pred.A, build_predictor(case).state_space().A,
                                   rtol=1e-12, atol=1e-14)
    # the lifted count agrees with the monodromy of the same loop
    ev = np.linalg.eigvals(monodromy(loop))
    assert unstable_count(loop) == int(np.sum(np.abs(ev) > np.exp(1e-3 * loop.Ts)))


def test_report_model_table_is_the_controllers_model(tmp_path):
    case = _case3_frf(tmp_path, [])
    summary = rc.case_summary(case)
    md = summary["model"]
    np.testing.assert_allclose(md["K"], case.controller_model.K)
    np.testing.assert_allclose(md["true_plant"]["K"], case.system.K)
    assert "plant.frf" in md["source"]
    from receptance.pipeline import _case_tables

    table = _case_tables(summary)[0]
    labels = [row[0] for row in table.rows]
    assert labels[0] == "source" and any(lb.startswith("true plant K") for lb in labels)


# ----------------------------------------------------------------- a pole on the contour
@pytest.mark.evals  # 5 s of harmonic balance
def test_delayed_analysis_of_case1_steps_around_the_pole_on_the_axis():
    # Test case I is marginally stable (a pole at 1j): the Nyquist contour steps around it,
    # and its count equals the delayed loop's unstable roots found by the spectral solver
    from receptance.studies.design import design_gains

    case = load_case("case1")
    assert np.min(np.abs(case.system.poles.real)) < 1e-12
    analysis = rc.analyze_case(case, "delayed")
    d = design_gains(case)
    roots = rc.delayed_loop_roots(case.system, d.F, d.G, case.delay, count=30)
    assert roots[-1].s.real < 0  # the list reaches the stable side: every unstable root is in it
    assert analysis.unstable_poles_linear == sum(r.s.real > 0 for r in roots) == 4
    assert analysis.limit_cycles  # the crossings are found
