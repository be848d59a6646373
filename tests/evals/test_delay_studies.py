"""Issue 15's studies end to end on Test case I: the simulated stability maps against the
exact constant-delay theory and the small-gain bound; input-disturbance rejection and the
estimates' bias."""

import shutil

import numpy as np
import pytest

from receptance.studies import delay as sd
from receptance.studies import disturbance as sdi
from receptance.studies.sweep.theory import boundary_agreement


def test_the_constant_delay_boundary_is_within_one_cell_of_the_exact_theory():
    """A fine grid of delay errors that fit no base step (0.025 x 5 s = 0.125 s, ...)."""
    a = np.linspace(-0.2, 0.2, 17)
    m = sd.delay_error_map("case1", a, [0.0], t_final=150.0)
    assert boundary_agreement(m.exact, m.stable[0]) <= 1
    assert m.exact.any() and not m.exact.all()


def test_no_simulated_instability_inside_the_small_gain_region_jitter():
    a = np.linspace(-0.1, 0.1, 5)
    A = np.array([0.0, 0.15, 0.3, 0.6, 1.2])
    m = sd.delay_error_map("case1", a, A, kind="jitter", seed=3, t_final=150.0)
    assert m.violations() == 0
    assert m.exact_disagreement() == 0
    assert not m.stable.all()  # the map reaches instability
    assert m.guaranteed[2] > 0.3  # alpha = 0: the bound guarantees a real region
    assert np.all(np.diff(m.guaranteed[2:]) < 0)  # and less as the mean error grows


def test_case_iv_has_the_theory_and_the_simulation_agrees():
    """Test case IV (unstable plant, discrete FSP, whose defective predictor matrix the
    theory's resolvent takes by a linear solve): the exact constant-delay row equals the
    simulated one cell for cell, and no simulated instability inside the small-gain region."""
    a = np.linspace(-0.2, 0.2, 9)
    m = sd.delay_error_map("case4", a, [0.0, 0.05, 0.1, 0.4], t_final=150.0)
    assert m.exact_disagreement() == 0
    assert m.exact.any() and not m.exact.all()
    assert m.violations() == 0
    assert m.guaranteed[4] > 0.05 and not m.stable.all()


def test_no_simulated_instability_inside_the_small_gain_region_sine():
    m = sd.amplitude_frequency_map("case1", [0.2, 0.35, 1.0, 2.0], [0.01, 0.1, 1.0],
                                   order="fifo", t_final=150.0)
    assert m.violations() == 0
    assert not m.stable.all()
    assert m.exact[0] and not m.exact[-1]  # frozen delays: 4.8-5.2 s stable, 3-7 s not


def test_input_disturbance_rejection_depends_on_the_filter():
    f = np.array([0.05, 1.0 / (2.0 * np.pi), 0.17, 0.5])  # 1 rad/s: the undamped mode
    r = sdi.rejection_ratio("case1", f, {"tau_f = 0.5 s": {},
                                         "tau_f = 2 s": {"predictor.tau_f": 2.0}},
                            t_final=180.0)
    assert r.ratio.shape == (2, 4)
    assert np.all(np.isfinite(r.rms_closed))
    assert np.all(r.ratio[:, 1] == 0.0)  # unbounded without control, bounded with it
    assert np.all(r.ratio[:, 2] < 0.7)  # near the resonance both designs reject
    assert np.max(np.abs(r.rms_closed[0] / r.rms_closed[1] - 1.0)) > 0.05


def test_a_step_disturbance_biases_the_uio_estimates_by_its_amplitude():
    """A constant input force looks to the unknown-input observer like a wider left dead
    zone: ``b_l`` is estimated ``d`` too large; ``b_r`` collapses (its projection at 0)."""
    b = sdi.estimate_bias("case1", [0.0, 0.1, 0.3])
    bias = b.bias[:, :, 0]
    assert np.max(np.abs(bias[:, 0])) < 1e-3
    np.testing.assert_allclose(bias[1, 1:], [0.1, 0.3], atol=0.01)
    assert np.all(b.right[1:, 0] < 0.5 * b.true_right[0])
    with pytest.raises(Exception, match="estimates no break points"):
        sdi.estimate_bias(sd.linear_case("case1"), [0.1])


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_exported_c_controller_closes_a_loop_with_a_varying_delay(tmp_path):
    """The delay and the disturbance are the plant's: the exported controller, compiled and
    called back by the loop through jitter (out of order) and an input step, gives the
    compiled run's commands and states bit for bit."""
    from receptance.control.export import CController, compile_c
    from receptance.simulation.simulate import simulate
    from receptance.studies.build import build_controller, build_plant, export_case
    from receptance.studies.cases import load_case

    from .test_export_closed_loop import CLoop

    case = load_case("case1", ["plant.delay_variation.kind='jitter'",
                               "plant.delay_variation.amplitude=0.3",
                               "plant.delay_variation.seed=4",
                               "simulation.input_disturbance.kind='step'",
                               "simulation.input_disturbance.amplitude=[0.1]",
                               "simulation.input_disturbance.time=20.0"])
    ctl = build_controller(case)
    paths = export_case(case, tmp_path, "c")
    c = CController(paths[0], compile_c(paths[1]))
    w = case.simulation.input_disturbance.disturbance().force(case.system.B)
    kw = dict(t_final=40.0, h=0.01, x0=case.simulation.x0, xdot0=case.simulation.xdot0,
              record_every=ctl.dt, input_disturbance=w)
    py = simulate(build_plant(case), ctl, engine="compiled", **kw)
    cc = simulate(build_plant(case), CLoop(c, ctl), **kw)
    assert cc.info["kernel"] == "interpreted"
    np.testing.assert_array_equal(cc.u_hat, py.u_hat)
    np.testing.assert_array_equal(cc.x, py.x)


def test_a_sweep_over_the_delay_keys_classifies_as_the_study(tmp_path):
    """`receptance sweep`'s path (grid keys plant.delay_variation.amplitude x alpha_tau)
    and delay_error_map classify every cell alike."""
    from receptance.studies.sweep.run import run_sweep

    a, A = [-0.1, 0.0, 0.1], [0.0, 0.6, 1.2]
    case = sd.linear_case("case1").with_changes({
        "plant.delay_variation": {"kind": "jitter", "seed": 2}, "simulation.t_final": 100.0})
    res = run_sweep(case, [f"plant.delay_variation.amplitude={','.join(map(str, A))}",
                           f"simulation.model_error.alpha_tau={','.join(map(str, a))}"],
                    out=tmp_path / "s.csv", progress=False)
    m = sd.delay_error_map("case1", a, A, seed=2, t_final=100.0)
    np.testing.assert_array_equal(res.grid("stable", "all"), m.stable)
    assert not m.stable.all() and m.stable.any()


def test_receptance_run_draws_the_delay_and_disturbance_studies_in_full_runs(tmp_path):
    """A full run with beyond=True of a one-input case with a delay carries the maps, the rejection and the
    bias figures with computed findings (the exact row agrees with the simulated one); a
    quick run leaves them out; a two-input case gets none (the theory is for m = 1)."""
    import json

    from receptance.pipeline import run_cases
    from receptance.plots.delay import robustness_study
    from receptance.studies.cases import load_case
    from tests.unit.studies.test_study_units import _user_case

    path = _user_case(tmp_path, t_final=20.0)
    plain = run_cases([path], tmp_path / "plain", progress=False, workers=1)
    assert "delay_disturbance" not in plain.cases[0].studies  # opt-in: beyond=True
    full = run_cases([path], tmp_path / "full", progress=False, workers=1, beyond=True)
    assert not full.errors
    rob = full.cases[0].studies["delay_disturbance"]
    keys = {f.key for f in rob.figures}
    assert keys == {"delay_map", "disturbance_rejection", "disturbance_bias"}
    assert all(f.path.stat().st_size > 10_000 for f in rob.figures)
    assert "9 of 9 cells" in rob.findings()[0]
    assert "0 cells" in rob.findings()[1]
    html = full.report.read_text(encoding="utf-8")
    assert "delay_disturbance" in html and "delay_map.png" in html
    data = json.loads(full.summary.read_text(encoding="utf-8"))
    (case,) = data["cases"].values()
    assert case["studies"]["delay_disturbance"]["findings"] == rob.findings()
    quick = run_cases([path], tmp_path / "quick", quick=True, progress=False, workers=1,
                      beyond=True)
    assert "delay_disturbance" not in quick.cases[0].studies
    assert robustness_study(load_case("case2"), tmp_path / "c2") is None


def test_feedforward_of_omega_helps_slow_disturbances_and_hurts_the_mid_band():
    """docs/disturbance.md's outcome: on Test case I the observer's feed-forward lowers the
    rejection ratio below 1 / (6 tau) and raises it in the mid band; with the dead zone it
    takes the UIO's estimates away (they collapse) and cancels a constant disturbance."""
    r = sdi.feedforward_rejection("case1", [0.005, 0.093], (0.0,), t_final=300.0)
    without, ff = r.ratio
    assert ff[0] < 0.3 * without[0]
    assert ff[1] > 1.5 * without[1]
    a, b = sdi.feedforward_bias("case1", [0.0, 0.4], 0.0)
    assert abs(a.right[0, 0] - 0.9) < 1e-3 and abs(a.left[0, 0] - 0.75) < 1e-3
    assert np.all(b.right[:, 0] < 0.1) and np.all(b.left[:, 0] < 0.1)
