"""Issue 14's case keys end to end: simulate/sweep/analyze see [plant.saturation], [plant.backlash]
and [plant.dead_zone_schedule] the way the actuator study's plant does."""

import json

import numpy as np
import pytest

from receptance.simulation.simulate import simulate
from receptance.studies.actuators import actuated_plant
from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import load_case
from tests.conftest import run_cli

T_FINAL = "simulation.t_final=20"
SAT = "\n[plant.saturation]\nupper = [0.5]\nlower = [-0.4]\n"


def _case_file(tmp_path, capsys, extra=""):
    code, text, _ = run_cli(capsys, "show", "case1")
    assert code == 0
    p = tmp_path / ("sat.toml" if extra else "plain.toml")
    p.write_text(text + extra)
    return p


def test_simulate_sees_the_case_files_saturation(capsys, tmp_path):
    plain, sat = _case_file(tmp_path, capsys), _case_file(tmp_path, capsys, SAT)
    runs = []
    for p in (plain, sat):
        code, out, err = run_cli(capsys, "simulate", str(p), "--json", "--set", T_FINAL)
        assert code == 0, err
        runs.append(json.loads(out))
    assert runs[0]["control_effort"] != pytest.approx(runs[1]["control_effort"], rel=1e-3)
    # the same numbers as the actuator study's plant on the same loaded case
    case = load_case(str(sat), [T_FINAL])
    s = case.simulation
    ref = simulate(actuated_plant(case), build_controller(case), t_final=20.0, h=s.step,
                   x0=s.x0, xdot0=s.xdot0).metrics()
    assert runs[1] == json.loads(json.dumps(ref, default=float))
    # bounded: the actuator output stays inside the limits, and reaches them
    r = simulate_case(case)
    assert np.max(r.u_bar) <= 0.5 and np.min(r.u_bar) >= -0.4
    assert np.max(r.u_bar) == pytest.approx(0.5) and np.min(r.u_bar) == pytest.approx(-0.4)


def test_build_plant_takes_per_scenario_actuator_overrides():
    case = load_case("case1", ["plant.saturation.upper=[1.0]", "plant.saturation.lower=[-1.2]",
                               "plant.backlash.right=[0.1]"])
    plant = build_plant(case, {"plant.saturation.upper": np.array([0.5, 2.0]),
                               "plant.backlash.right": np.array([[0.2], [0.4]])})
    assert plant.batch == 2
    np.testing.assert_array_equal(plant.saturation[0], [[0.5], [2.0]])
    np.testing.assert_array_equal(plant.saturation[1], [[-1.2]])
    np.testing.assert_array_equal(plant.backlash[0], [[0.2], [0.4]])
    np.testing.assert_array_equal(plant.backlash[1], [[0.2], [0.4]])  # left follows right
    # a drifting dead zone starts from each scenario's overridden break points
    drift = load_case("case1", ["plant.dead_zone_schedule.kind='step'",
                                "plant.dead_zone_schedule.time=4.0",
                                "plant.dead_zone_schedule.right_end=[0.5]"])
    p = build_plant(drift, {"plant.dead_zone.right": np.array([[0.3], [0.6]])})
    assert p.batch == 2 and len(p.schedule) == 2
    r, lf = p.schedule_table(np.array([0.0, 5.0]), 2)
    np.testing.assert_array_equal(r[0, 0], [0.3, 0.6])
    np.testing.assert_array_equal(r[1, 0], [0.5, 0.5])
    np.testing.assert_array_equal(lf[0, 0], [0.75, 0.75])
    assert actuated_plant(drift).schedule[0].at(np.array([5.0]))[0][0, 0] == 0.5


def test_a_sweep_over_saturation_and_backlash_runs_as_one_batch(tmp_path):
    from receptance.studies.sweep.run import run_sweep

    sets = [T_FINAL, "plant.saturation.upper=[1.0]", "plant.saturation.lower=[-0.4]",
            "plant.backlash.right=[0.1]"]
    case = load_case("case1", sets)
    res = run_sweep(case, grid=["plant.saturation.upper=0.5,2.0", "plant.backlash.right=0,0.2"],
                    out=tmp_path / "s.csv", progress=False)
    assert len(res) == 4 and res.info["groups"] == 1 and res.info["batches"] == 1
    errs = res.table["err_right_1"]
    assert len(set(np.round(errs, 9))) == 4  # every key reached the plant
    for i in range(4):
        up, br = res.table["plant.saturation.upper"][i], res.table["plant.backlash.right"][i]
        one = load_case("case1", [*sets, f"plant.saturation.upper=[{up}]",
                                  f"plant.backlash.right=[{br}]"])
        ref = simulate_case(one).metrics()["estimate_errors"]["right"][0]
        assert errs[i] == pytest.approx(ref, rel=1e-12, abs=1e-12)


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s): the CLI analyze --actuator with a plot
def test_analyze_actuator_prints_harmonic_balance_solutions_of_the_chain(capsys, tmp_path):
    from receptance.studies.actuators import case_chain, case_loop

    sets = ["--set", "plant.backlash.right=[0.3]", "--set", "plant.saturation.upper=[2.0]",
            "--set", "plant.saturation.lower=[-1.5]"]
    png = tmp_path / "df.png"
    code, out, err = run_cli(capsys, "analyze", "case4", "--actuator", "--json", *sets,
                             "--plot", str(png))
    assert code == 0, err
    assert png.stat().st_size > 10_000
    data = json.loads(out)
    assert data["chain"] == {"dead_zone": [0.5, 0.5], "saturation": [2.0, -1.5],
                             "backlash": [0.3, 0.3]}
    case = load_case("case4", [s for s in sets if s != "--set"])
    lp, chain = case_loop(case), case_chain(case)
    assert data["loop"] == lp.name and data["limit_cycles"]
    for c in data["limit_cycles"]:  # each line solves L(j omega) N(A, bias) = -1
        N = complex(*c["N"])
        assert N == pytest.approx(complex(chain.describing_function(c["amplitude"], c["bias"])),
                                  abs=1e-9)
        assert complex(lp(c["omega"])) * N == pytest.approx(-1.0, abs=1e-6)
    # without a predictor the actuator sees the delayed loop
    assert case_loop(load_case("case4", ["predictor.kind='none'"])).name == "delayed"
    code, out, err = run_cli(capsys, "analyze", "case4", "--actuator", *sets[:2])
    assert code == 0, err
    assert "predicted limit cycles" in out and "backlash (0.3, 0.3)" in out


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--input", "1"], "input 1 does not exist"),
        (["--loop", "bogus"], "loop must be"),
        (["--set", "plant.saturation.upper=[1.0]", "--set", "plant.saturation.lower=[0.5]"],
         "bracket zero"),
        (["--set", "plant.backlash.right=[-0.1]"], ">= 0"),
    ],
)
def test_analyze_actuator_bad_input_is_one_line(capsys, args, words):
    code, out, err = run_cli(capsys, "analyze", "case1", "--actuator", *args)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1


def test_analyze_actuator_without_a_nonlinearity(capsys, tmp_path):
    code, text, _ = run_cli(capsys, "show", "case2")
    start = text.index("[plant.dead_zone]")
    end = text.index("\n[", start + 1) + 1
    p = tmp_path / "linear.toml"
    p.write_text(text[:start] + text[end:])
    code, out, err = run_cli(capsys, "analyze", str(p), "--actuator")
    assert code == 2 and "no actuator nonlinearity" in err


def test_a_case_with_actuator_keys_gets_the_actuator_study():
    from receptance.plots.study import get_figure_kind
    from receptance.studies.catalogue import get_study, list_studies

    assert "actuator_chain" not in list_studies(load_case("case4"))
    case = load_case("case4", ["plant.backlash.right=[0.3]"])
    study = get_study(case, "actuator_chain")
    assert [s.changes for s in study.scenarios] == [{}, {"compensation.kind": "none"}]
    for spec in study.figures:
        get_figure_kind(spec.kind)
    off = load_case("case4", ["plant.saturation.upper=[2.0]", "plant.saturation.lower=[-1.5]",
                              "compensation.kind='none'"])
    assert len(get_study(off, "actuator_chain").scenarios) == 1


@pytest.mark.evals  # two 60 s loops and three figures: 4-7 s on the shared machine
def test_the_actuator_study_draws_the_predicted_cycle_it_simulates(tmp_path):
    from receptance import pipeline
    from receptance.studies.actuators import analyze_actuator, measure_cycle
    from receptance.studies.runner import run_study

    case = load_case("case4", ["plant.backlash.right=[0.3]", "simulation.t_final=60"])
    res = run_study(case, "actuator_chain")
    files = pipeline.draw_study(case, res, tmp_path)
    names = {f.path.name for f in files}
    assert names == {"actuator_chain_limit_cycle.png", "actuator_chain_displacements.png",
                     "actuator_chain_describing_function.png"}
    assert all(f.path.stat().st_size > 10_000 for f in files)
    # what the limit-cycle figure shows: the uncompensated run's cycle is the predicted one
    r = res.scenarios[-1].result
    meas = measure_cycle(r.t, r.v[:, 0, 0], 30.0)
    (best,) = analyze_actuator(case).stable
    assert meas["first_harmonic"] == pytest.approx(best.amplitude, rel=0.05)
    assert meas["omega"] == pytest.approx(best.omega, rel=0.02)
