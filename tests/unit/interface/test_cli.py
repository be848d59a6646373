"""The command line: output, JSON contract, one-line errors with exit status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from receptance.cli import main


def run_cli(capsys, *args):
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def run_ok(capsys, *args):
    try:
        main(list(args))
    except SystemExit as exc:  # typer exits 0 at the end of a command
        assert exc.code in (0, None), capsys.readouterr().err
    return capsys.readouterr().out


def test_cases_lists_builtins(capsys):
    out = run_ok(capsys, "cases")
    for name in ("case1", "case2", "case3", "case4"):
        assert name in out


def test_show_prints_loadable_toml(capsys, tmp_path):
    out = run_ok(capsys, "show", "case2")
    p = tmp_path / "c.toml"
    p.write_text(out)
    out2 = run_ok(capsys, "design", str(p), "--json")
    assert json.loads(out2)["F"][0][0] == pytest.approx(-0.5714, abs=5e-5)
    # with an override the printed TOML carries it
    out3 = run_ok(capsys, "show", "case1", "--set", "plant.delay=2.5")
    assert "delay = 2.5" in out3


def test_design_json_case1(capsys):
    data = json.loads(run_ok(capsys, "design", "case1", "--json"))
    np.testing.assert_allclose(data["F"], [[-2, -2]], atol=1e-10)
    np.testing.assert_allclose(data["G"], [[-1, -1]], atol=1e-10)
    ol = np.array([complex(*p) for p in data["open_loop_poles"]])
    assert np.min(np.abs(ol - 1j)) < 1e-12
    roots = np.array([complex(*p) for p in data["delayed_rightmost_roots"]])
    assert roots.real.max() > 0.2
    assert data["condition_number"] > 1


def test_design_json_case4_has_discrete_poles(capsys):
    data = json.loads(run_ok(capsys, "design", "case4", "--json"))
    np.testing.assert_allclose(data["F"][0][0], -40.0245, atol=5e-5)
    z = np.array([complex(*p) for p in data["discrete_closed_loop_poles"]])
    assert np.all(np.abs(z) < 1)


def test_design_human_output(capsys):
    out = run_ok(capsys, "design", "case1", "--set", "design.delay_aware=true")
    assert "F =" in out and "-0.0102" in out
    assert "stable" in out


@pytest.mark.parametrize(
    "args, match",
    [
        (("design", "nope"), "neither a built-in"),
        (("design", "case1", "--set", "plant.delay=abc"), "plant.delay"),
        (("design", "case1", "--set", 'design.to=["0+1j"]'), "open-loop pole"),
        (("design", "case1", "--set", "plant.B=[[0.0],[0.0]]"), "no actuator"),
        (("show", "case1", "--set", "plant.wrong=1"), "unknown key"),
    ],
)
def test_errors_are_one_line_exit_2(capsys, args, match):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert match in lines[0]
    assert "Traceback" not in err


def test_console_script_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "receptance.cli", "design", "case1", "--set", "plant.M=[[1]]"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error: ")


def test_design_json_reports_predictor_filter(capsys):
    d1 = json.loads(run_ok(capsys, "design", "case1", "--json"))["predictor"]
    assert d1["domain"] == "s"
    np.testing.assert_allclose(d1["num"], [-0.3894, 0.1503, 1.0], atol=5e-5)
    np.testing.assert_allclose(d1["den"], np.poly1d([0.5, 1]) ** 3, atol=1e-12)
    assert max(d1["residuals"]["interpolation"]) < 1e-12
    d4 = json.loads(run_ok(capsys, "design", "case4", "--json"))["predictor"]
    assert d4["domain"] == "z"
    np.testing.assert_allclose(d4["num"], [1, -1.273, -0.6766, 1.011], atol=5e-4)
    np.testing.assert_allclose(d4["den"], [1, -1.82, 1.104, -0.2231], atol=5e-4)


def test_simulate_json_and_out(capsys, tmp_path):
    out = run_ok(
        capsys, "simulate", "case4", "--json", "--out", str(tmp_path / "run"),
        "--set", "simulation.t_final=30",
    )
    m = json.loads(out)
    for key in ("final_estimates", "estimate_errors", "time_to_2pct", "max_abs_x_last10",
                "rms_x_last10", "diverged", "diverged_at"):
        assert key in m
    assert m["diverged"] is False
    assert abs(m["final_estimates"]["right"][0] - 0.5) < 0.02
    files = {p.name for p in (tmp_path / "run").iterdir()}
    assert "run.npz" in files and any(f.endswith(".png") for f in files)


def test_simulate_engine_option(capsys):
    args = ("simulate", "case1", "--set", "simulation.t_final=3", "--no-progress")
    table = run_ok(capsys, *args, "--engine", "numpy")
    assert "engine: numpy (interpreted loop)" in table
    m_np = json.loads(run_ok(capsys, *args, "--engine", "numpy", "--json"))
    m_c = json.loads(run_ok(capsys, *args, "--engine", "compiled", "--json"))
    # one description of the loop, two renderings: the same numbers
    assert m_np["final_estimates"]["right"] == m_c["final_estimates"]["right"]
    code, _, err = run_cli(capsys, *args, "--engine", "fast")
    assert code == 2 and "engine must be" in err and len(err.strip().splitlines()) == 1


def test_simulate_bad_step_is_one_line(capsys):
    code, _, err = run_cli(capsys, "simulate", "case1", "--set", "simulation.step=0.03")
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_analyze_case4_both_loops(capsys, tmp_path):
    d = json.loads(run_ok(capsys, "analyze", "case4", "--json"))
    assert d["loop"] == "delay-free"
    (c,) = d["limit_cycles"]
    assert c["crossing"][0] == pytest.approx(-10.652, abs=2e-3)  # printed -10.6 (E15)
    assert c["omega"] == pytest.approx(2.529, abs=1e-3)  # printed 2.53
    assert c["describing_function"] == pytest.approx(0.094, abs=5e-4)
    assert c["amplitude"] == pytest.approx(0.615, abs=1e-3)
    assert c["stable"] is True
    plot = tmp_path / "nyq.png"
    p = json.loads(run_ok(capsys, "analyze", "case4", "--json", "--loop", "predictor",
                          "--plot", str(plot)))
    amps = [c["amplitude"] for c in p["limit_cycles"] if c["stable"]]
    assert amps and 0.75 < amps[0] < 0.87  # E16: larger than the delay-free 0.615
    assert plot.stat().st_size > 10_000


def test_analyze_errors(capsys):
    code, _, err = run_cli(capsys, "analyze", "case1", "--loop", "predictor")
    assert code == 2 and "discrete FSP" in err
    code, _, err = run_cli(capsys, "analyze", "case4", "--loop", "bogus")
    assert code == 2 and "loop must be one of" in err


def test_sweep_json_and_resume(capsys, tmp_path):
    out = tmp_path / "s.csv"
    args = ["sweep", "case4", "--grid", "simulation.model_error.alpha_K=-0.1:0.1:3",
            "--set", "simulation.t_final=10", "--out", str(out), "--json"]
    s = json.loads(run_ok(capsys, *args, "--plot", str(tmp_path / "plots")))
    assert s["scenarios"] == 3
    assert out.is_file() and any((tmp_path / "plots").iterdir())
    again = json.loads(run_ok(capsys, *args, "--resume"))
    assert again["resumed_scenarios"] == 3 and again["new_scenarios"] == 0


def test_theory_sweep_prints_its_table_and_draws_its_map(capsys, tmp_path):
    """--evaluator theory without --json: the table of unstable multipliers, and --plot maps it."""
    out = tmp_path / "t.csv"
    text = run_ok(capsys, "sweep", "case3", "--evaluator", "theory",
                  "--grid", "simulation.model_error.alpha_tau=-0.4:0.4:3",
                  "--grid", "simulation.model_error.alpha_K=-0.2,0.2",
                  "--set", "plant.dead_zone.right=[0.0]", "--set", "plant.dead_zone.left=[0.0]",
                  "--set", 'compensation.kind="none"', "--out", str(out),
                  "--plot", str(tmp_path / "plots"))
    rows = out.read_text().splitlines()
    header = rows[0].split(",")
    stable = sum(r.split(",")[header.index("stable")] == "1" for r in rows[1:])
    assert f"stable {stable}" in text and "bounded" not in text and "unstable_modes" in text
    assert (tmp_path / "plots" / "map_unstable_modes.png").is_file()


def test_sweep_bad_spec(capsys):
    code, _, err = run_cli(capsys, "sweep", "case1", "--grid", "plant.delay=1:2")
    assert code == 2 and err.startswith("error: ")


def test_frf_identify_command(capsys, tmp_path):
    from receptance.models.frf.identify import synthetic_frf, write_frf_csv
    from receptance.studies.cases import load_case

    true = load_case("case3").system
    write_frf_csv(synthetic_frf(true, 0.2, 10.0, 0.01, noise=0.01, seed=2), tmp_path / "h.csv")
    d = json.loads(run_ok(capsys, "frf", str(tmp_path / "h.csv"), "--json",
                          "--plot", str(tmp_path / "p")))
    poles = np.array([complex(*p) for p in d["poles"]])
    for lam in true.poles[::2]:
        assert np.min(np.abs(poles - lam)) / abs(lam) < 0.005
    assert (tmp_path / "p" / "fit.png").is_file()
    code, _, err = run_cli(capsys, "frf", str(tmp_path / "missing.csv"))
    assert code == 2 and err.startswith("error: ")




def test_version_has_one_source_and_python_m_runs_the_cli(capsys):
    from importlib.metadata import version

    import receptance

    assert run_ok(capsys, "--version").strip() == f"receptance {receptance.__version__}"
    assert version("receptance") == receptance.__version__  # the metadata reads __init__.py
    done = subprocess.run([sys.executable, "-m", "receptance", "--version"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == f"receptance {receptance.__version__}"
