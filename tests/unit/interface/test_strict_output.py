"""Issue 17 (sections 1, 3, 4): no silent wrong answer at the CLI, no work thrown away by
``receptance run``, strict JSON from every ``--json`` and in every written JSON file, and the
exit statuses of the README (0 success, 1 a run with a failed part, 2 bad input)."""

import json

import numpy as np
import pytest

from receptance.models.frf.identify import synthetic_frf, write_frf_csv
from receptance.studies.cases import builtin_text, load_case
from tests.conftest import run_cli


def _reject(token):
    raise ValueError(f"non-standard JSON token {token}")


def strict(text):
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity``."""
    return json.loads(text, parse_constant=_reject)


def json_of(capsys, *args):
    code, out, err = run_cli(capsys, *args, "--json")
    assert code == 0, err
    assert out.count("\n") == 1  # one object, one line
    return strict(out)


GIVEN = ["--set", 'design.method="given"', "--set", "design.F=[[-2.0, -2.0]]",
         "--set", "design.G=[[-1.0, -1.0]]"]


@pytest.fixture(scope="module")
def frf_case(tmp_path_factory):
    """Test case III designed from 1 %-noise FRFs, with M, C, K as the true plant."""
    tmp = tmp_path_factory.mktemp("frf")
    write_frf_csv(synthetic_frf(load_case("case3").system, 0.2, 10.0, 0.005, noise=0.01,
                                seed=3), tmp / "h.csv")
    text = builtin_text("case3").replace('name = "case3"', 'name = "measured"')
    text = text.replace("delay = 0.1\n", 'delay = 0.1\nfrf = "h.csv"\n')
    (tmp / "m.toml").write_text(text)
    return tmp / "m.toml"


# ------------------------------------------------------------------ strict JSON
@pytest.mark.parametrize("args", [
    ["design", "case1"], ["design", "case2"], ["design", "case3"], ["design", "case4"],
    ["design", "case1", *GIVEN],
    ["design", "case1", "--set", "predictor.kind=\"none\""],
    ["analyze", "case4"],
    ["simulate", "case1", "--no-progress", "--set", "simulation.t_final=2"],
    ["simulate", "case1", "--no-progress", "--set", "simulation.t_final=2",
     "--set", 'compensation.kind="none"'],
    ["simulate", "case1", "--no-progress", "--set", "simulation.t_final=2", *GIVEN],
])
def test_every_json_output_is_strict(capsys, args):
    data = json_of(capsys, *args)
    assert isinstance(data, dict) and data


def test_given_gains_report_null_with_a_reason(capsys):
    d = json_of(capsys, "design", "case1", *GIVEN)
    assert d["condition_number"] is None and d["solve_residual"] is None
    assert "given" in d["no_design_system"]


def test_frf_and_sweep_json_are_strict(capsys, tmp_path, frf_case):
    d = json_of(capsys, "frf", str(frf_case.parent / "h.csv"))
    assert d["n"] == 2
    s = json_of(capsys, "sweep", "case1", "--evaluator", "theory", "--grid",
                "plant.delay=0:6:3", "--out", str(tmp_path / "s.csv"))
    assert s


def test_written_json_files_are_strict(capsys, tmp_path):
    code, _, err = run_cli(capsys, "simulate", "case1", "--no-progress", "--out",
                           str(tmp_path / "sim"), "--set", "simulation.t_final=2",
                           "--set", 'compensation.kind="none"')
    assert code == 0, err
    strict((tmp_path / "sim" / "metrics.json").read_text())


# ---------------------------------------------------------- silent wrong answers
def test_simulate_without_an_estimator_reports_null_estimates(capsys):
    # issue 17: compensation.kind = "none" reported estimates 0.0 and errors -0.9
    m = json_of(capsys, "simulate", "case1", "--no-progress", "--set",
                "simulation.t_final=2", "--set", 'compensation.kind="none"')
    for key in ("final_estimates", "estimate_errors", "time_to_2pct"):
        assert m[key] == {"right": None, "left": None}
    assert "none" in m["estimates"]
    with_uio = json_of(capsys, "simulate", "case1", "--no-progress", "--set",
                       "simulation.t_final=2")
    assert with_uio["final_estimates"]["right"] is not None and "estimates" not in with_uio


def test_design_command_prints_the_gains_the_controller_runs(capsys, frf_case):
    # issue 17: with plant.frf, `design` printed gains of a different model than simulate
    from receptance.studies.design import design_gains

    d = json_of(capsys, "design", str(frf_case))
    case = load_case(frf_case)
    np.testing.assert_array_equal(d["F"], design_gains(case).F)
    np.testing.assert_array_equal(d["G"], design_gains(case).G)
    assert d["design_model"] == "plant.frf" and "true_plant" in d


@pytest.mark.parametrize("args, match", [
    (["--set", "plant.delay=1\nnosuch=2"], "one line"),
    (["--set", "simulation.t_final=0.004"], "simulation.t_final"),
    (["--set", "simulation.t_final=2.005"], "simulation.t_final"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, args, match):
    code, out, err = run_cli(capsys, "simulate", "case1", "--json", *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and match in err


@pytest.mark.parametrize("count", ["-1", "0"])
def test_nonsense_mode_count_is_refused(capsys, frf_case, count):
    # issue 17: --n-modes -1 was accepted and dropped a mode
    code, _, err = run_cli(capsys, "frf", str(frf_case.parent / "h.csv"), "--n-modes", count)
    assert code == 2 and "n-modes" in err.replace("_", "-") and err.count("\n") == 1


# ----------------------------------------------------------- work thrown away


def test_run_with_a_summary_row_that_cannot_be_computed(tmp_path, monkeypatch):
    # issue 17: predictor.kind = "none" on a built-in crashed the summary after every study
    from receptance import pipeline

    monkeypatch.setattr(pipeline, "studies_for", lambda case: [])
    case = load_case("case1", ['predictor.kind="none"'])
    run = pipeline.run_cases([case], tmp_path / "o", quick=True, progress=False)
    assert run.errors and all("phi(s)" in e for e in run.errors)
    assert run.report.is_file()
    data = strict(run.summary.read_text(encoding="utf-8"))
    rows = data["cases"]["case1"]["summary"]["printed_vs_computed"]
    bad = [r for r in rows if r.get("error")]
    assert {r["quantity"][:14] for r in bad} == {"phi(s) numerat", "phi(s) denomin"}
    assert all(not r["agree"] and "predictor.kind" in r["error"] for r in bad)
    assert any(r["agree"] for r in rows)  # the other rows are still compared
    assert "FAILED: no FSP filter" in run.report.read_text(encoding="utf-8")
