"""Sweep machinery: specs, scenario seeding, batches, streaming, resume, processes, Dask."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.studies.cases import load_case
from receptance.studies.sweep.run import plan_batches, read_table, run_sweep
from receptance.studies.sweep.spec import make_scenarios, parse_grid, parse_random

LINEAR = [
    "plant.dead_zone.right=[0.0]",
    "plant.dead_zone.left=[0.0]",
    'compensation.kind="none"',
]


@pytest.fixture(scope="module")
def case3_linear():
    return load_case("case3", LINEAR + ["simulation.t_final=2.0"])


# ----------------------------------------------------------------------------- specs
def test_grid_spec_inclusive_and_list():
    g = parse_grid("simulation.model_error.alpha_K=-0.3:0.3:25")
    assert len(g) == 25 and g.values[0] == -0.3 and g.values[-1] == 0.3
    assert np.allclose(np.diff(g.values), 0.025)
    g2 = parse_grid("plant.delay=4,5,6")
    assert g2.values == (4.0, 5.0, 6.0)


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("simulation.model_error.alpha_K", "KEY=START:STOP:COUNT"),
        ("simulation.model_error.alpha_K=-0.3:0.3", "KEY=START:STOP:COUNT"),
        ("simulation.model_error.alpha_K=-0.3:0.3:x", "not a whole number"),
        ("simulation.model_error.alpha_K=-0.3:0.3:0", "COUNT must be >= 1"),
        ("simulation.model_error.alpha_K=a:0.3:3", "is not a number"),
        ("simulation.model_error.alpha_Q=0:1:3", "not a case key"),
        ("simulation.model_error=0:1:3", "is a table"),
        ("design.method=0:1:3", "not numeric"),
        ("simulation.noise.seed=0:1.5:2", "whole numbers"),
    ],
)
def test_bad_grid_specs(spec, needle):
    with pytest.raises(CaseFileError, match=needle):
        parse_grid(spec)


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("plant.dead_zone.right=uniform(1.5,0.2)", "LOW < HIGH"),
        ("plant.dead_zone.right=normal(0,-1)", "SIGMA > 0"),
        ("plant.dead_zone.right=gamma(1,2)", "unknown distribution"),
        ("plant.dead_zone.right=uniform(1)", "takes 2 numbers"),
        ("plant.dead_zone.right=uniform 1,2", "uniform\\(LOW,HIGH\\)"),
        ("plant.dead_zone.right=choice(a,1)", "not a number"),
    ],
)
def test_bad_random_specs(spec, needle):
    with pytest.raises(CaseFileError, match=needle):
        parse_random(spec)


def test_choice_of_words_for_enum_key():
    r = parse_random("design.domain=choice(continuous,sampled)")
    assert r.params == ("continuous", "sampled")


def test_scenarios_seeded_per_index(case3_linear):
    spec = ["plant.dead_zone.right=uniform(0.2,1.5)", "simulation.model_error.alpha_K=normal(0,0.1)"]
    a = make_scenarios(case3_linear, random=spec, samples=50, seed=7)
    b = make_scenarios(case3_linear, random=spec, samples=80, seed=7)
    c = make_scenarios(case3_linear, random=spec, samples=50, seed=8)
    key = "plant.dead_zone.right"
    assert a.values[key] == b.values[key][:50]  # independent of the sample count
    assert a.values[key] != c.values[key]
    assert 0.2 <= min(a.values[key]) and max(a.values[key]) <= 1.5
    with pytest.raises(CaseFileError, match="--samples"):
        make_scenarios(case3_linear, random=spec)
    with pytest.raises(CaseFileError, match="more than once"):
        make_scenarios(case3_linear, grid=["plant.delay=1,2", "plant.delay=3"])


def test_vector_keys_take_the_scalar_and_design_keys_group(case3_linear):
    scen = make_scenarios(
        case3_linear,
        grid=["plant.dead_zone.right=0.1,0.2", "predictor.tau_f=0.02,0.03"],
        samples=1,
    )
    batches = plan_batches(case3_linear, scen, ("plant.dead_zone.right",), 16)
    assert len({b.group for b in batches}) == 2  # tau_f changes the controller
    for b in batches:
        assert b.design[0].startswith("predictor.tau_f=")
        assert b.plant["plant.dead_zone.right"].shape == (2, 1)  # [value] per input
    ids = sorted(i for b in batches for i in b.ids)
    assert ids == list(range(4))


def test_bad_values_fail_before_running(case3_linear, tmp_path):
    with pytest.raises(CaseFileError, match="plant.dead_zone.right"):
        run_sweep(case3_linear, grid=["plant.dead_zone.right=-1:0.5:3"], out=tmp_path / "x.csv",
                  progress=False)
    with pytest.raises(CaseFileError, match="scheduler"):
        run_sweep(case3_linear, grid=["plant.delay=0.1"], scheduler="tcp://127.0.0.1:1",
                  dask_local=1, out=tmp_path / "x.csv", progress=False)


def test_an_unreachable_scheduler_is_an_error_at_once():
    """A TCP address that refuses or does not resolve is refused by a socket check before
    Dask's client, which retries it for its 30 s connect timeout; one that listens passes
    the check (Dask then talks to it)."""
    import socket

    from receptance.errors import ReceptanceError
    from receptance.studies.sweep.run import _check_reachable

    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        port = srv.getsockname()[1]
        _check_reachable(f"tcp://127.0.0.1:{port}")
        _check_reachable(f"127.0.0.1:{port}")  # no scheme: TCP
    for bad in (f"tcp://127.0.0.1:{port}", "tcp://256.256.256.256:8786"):
        with pytest.raises(ReceptanceError, match="cannot reach the Dask scheduler"):
            _check_reachable(bad)
    with pytest.raises(ReceptanceError, match="tcp://HOST:PORT"):
        _check_reachable("tcp://host:notaport")
    _check_reachable("inproc://x")  # another transport: left to Dask


# ------------------------------------------------------------------ streaming, resume
GRID = ["simulation.model_error.alpha_tau=-0.4:0.4:9", "simulation.model_error.alpha_K=-0.2,0.2"]


def _same_tables(a: dict, b: dict, skip=("batch",)) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if k in skip:
            continue
        assert np.array_equal(a[k], b[k], equal_nan=True), k


@pytest.mark.evals  # end to end: worker processes / a killed subprocess (full suite only)
def test_processes_match_this_process(case3_linear, tmp_path):
    a = run_sweep(case3_linear, grid=GRID, out=tmp_path / "a.csv", progress=False, batch_size=5)
    b = run_sweep(case3_linear, grid=GRID, out=tmp_path / "b.csv", progress=False, batch_size=5,
                  workers=2)
    assert len(a) == 18 and list(a.table["scenario"]) == list(range(18))
    _same_tables(a.table, b.table, skip=())
    assert a.grid("stable", "all").shape == (9, 2)
    # the table on disk is the table returned
    _same_tables(read_table(tmp_path / "b.csv"), b.table, skip=())
    s = b.summary()
    json.dumps(s)
    assert s["scenarios"] == 18 and s["runner"] == "2 processes"


@pytest.mark.evals  # end to end: worker processes / a killed subprocess (full suite only)
def test_dask_local_cluster_matches_processes(case3_linear, tmp_path):
    a = run_sweep(case3_linear, grid=GRID, out=tmp_path / "p.csv", progress=False, batch_size=4,
                  workers=2)
    b = run_sweep(case3_linear, grid=GRID, out=tmp_path / "d.csv", progress=False, batch_size=4,
                  dask_local=2)
    assert b.info["runner"].startswith("dask")
    _same_tables(a.table, b.table, skip=())


_SLOW_RUN = """
import sys, time
from receptance.studies.cases import load_case
from receptance.studies.sweep.run import run_sweep
from receptance.studies.sweep.evaluate import TheoryEvaluator

class Slow(TheoryEvaluator):
    # the theory for the first two batches, then a wait to be killed in (no race)
    calls = 0

    def evaluate(self, case, overrides, batch):
        Slow.calls += 1
        while Slow.calls > 2:
            time.sleep(0.05)
        return super().evaluate(case, overrides, batch)
    def __repr__(self):
        return "TheoryEvaluator(sigma_tol=0.001)"

case = load_case("case3", {linear!r} + ["simulation.t_final=2.0"])
run_sweep(case, grid={grid!r}, out=sys.argv[1], progress=False, batch_size=3,
          evaluator=Slow())
"""


@pytest.mark.evals  # end to end: worker processes / a killed subprocess (full suite only)
def test_interrupted_sweep_resumes_without_loss_or_repeats(case3_linear, tmp_path):
    from receptance.studies.sweep.evaluate import TheoryEvaluator

    out = tmp_path / "int.csv"
    script = tmp_path / "slow.py"
    script.write_text(textwrap.dedent(_SLOW_RUN.format(linear=LINEAR, grid=GRID)))
    proc = subprocess.Popen([sys.executable, str(script), str(out)], env=dict(os.environ))
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:  # header + two batches of 3, then it waits
            if out.exists() and out.read_text().count("\n") >= 7:
                break
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait(30)
    partial = read_table(out)
    assert partial["scenario"].size == 6
    # a torn last line, as a kill in the middle of a write leaves it
    with open(out, "a") as fh:
        fh.write("17,5,0.4")
    full = run_sweep(case3_linear, grid=GRID, out=out, progress=False, batch_size=3,
                     evaluator=TheoryEvaluator(), resume=True)
    ids = [int(line.split(",")[0]) for line in out.read_text().splitlines()[1:]]
    assert sorted(ids) == list(range(18))  # none lost, none repeated
    assert full.info["resumed_scenarios"] == partial["scenario"].size
    fresh = run_sweep(case3_linear, grid=GRID, out=tmp_path / "fresh.csv", progress=False,
                      batch_size=3, evaluator="theory")
    _same_tables(full.table, fresh.table, skip=())
    # resuming with other arguments is refused
    with pytest.raises(CaseFileError, match="different sweep"):
        run_sweep(case3_linear, grid=GRID, out=out, progress=False, batch_size=3, seed=1,
                  evaluator="theory", resume=True)


def test_noise_seeds_per_scenario(tmp_path):
    case = load_case("case3", LINEAR + [
        "simulation.t_final=0.5", "simulation.noise.power=1e-9", "simulation.noise.sample_time=0.001",
    ])
    r = run_sweep(case, grid=["simulation.model_error.alpha_K=0.0"], samples=3, seed=5,
                  out=tmp_path / "n.csv", progress=False)
    seeds = r.table["noise_seed"]
    assert len(set(seeds.tolist())) == 3
    # noise realisations differ: the runs differ
    assert len(set(r.table["iae_x"].tolist())) == 3
    r2 = run_sweep(case, grid=["simulation.model_error.alpha_K=0.0"], samples=3, seed=5,
                   out=tmp_path / "n2.csv", progress=False, workers=2)
    _same_tables(r.table, r2.table, skip=())


def test_missing_dask_gives_a_clear_error(case3_linear, tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name.startswith("distributed") or name.startswith("dask"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    from receptance.errors import ReceptanceError

    with pytest.raises(ReceptanceError, match="dask\\[distributed\\]"):
        run_sweep(case3_linear, grid=["simulation.model_error.alpha_K=0.0"],
                  out=tmp_path / "x.csv", progress=False, dask_local=1)


def test_plots_and_report_hook(case3_linear, tmp_path):
    from receptance.plots.sweep import histogram, marginal, stability_map, sweep_figures

    r = run_sweep(case3_linear, grid=GRID, out=tmp_path / "m.csv", progress=False)
    fig = stability_map(r, "iae_x", path=tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 0
    assert "delay error" in fig.axes[0].get_ylabel() and "[-]" in fig.axes[0].get_xlabel()
    marginal(r, "simulation.model_error.alpha_tau", "iae_x")
    histogram(r, "iae_x")
    paths, summary = sweep_figures(r, tmp_path / "figs")
    assert paths and all(Path(p).exists() for p in paths)
    assert summary["scenarios"] == 18
    assert Path(str(r.out)).exists() and Path(str(r.out)).suffix == ".csv"
