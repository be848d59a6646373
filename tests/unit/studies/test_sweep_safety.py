"""Sweeps under damage, concurrency and kill: nothing lost, nothing repeated, no process left.

The sweeps here run the linear-loop theory on Test case III (18 scenarios, batches of 3).
A *gated* evaluator (written to a module in ``tmp_path``, so that spawned workers import it)
evaluates the first ``limit`` batches it is given and then waits forever: the tests kill a
process at a known point, not after a guessed sleep. Every wait is bounded, and each test
checks that no process it started outlives it.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.studies.cases import load_case
from receptance.studies.sweep.run import SweepLocked, read_table, run_sweep

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

LINEAR = [
    "plant.dead_zone.right=[0.0]",
    "plant.dead_zone.left=[0.0]",
    'compensation.kind="none"',
    "simulation.t_final=2.0",
]
GRID = ["simulation.model_error.alpha_tau=-0.4:0.4:9", "simulation.model_error.alpha_K=-0.2,0.2"]
N = 18
BATCH = 3

_GATE = '''
import os, time
from pathlib import Path
from receptance.studies.sweep.evaluate import TheoryEvaluator

class Gated(TheoryEvaluator):
    """The theory, but only for the first `limit` batches; then wait (to be killed)."""

    def __init__(self, gate, limit):
        super().__init__()
        self.gate, self.limit = gate, limit

    def evaluate(self, case, overrides, batch):
        gate = Path(self.gate)
        (gate / f"pid-{os.getpid()}").touch()
        i = 0
        while True:  # take the next ticket, atomically across processes
            try:
                os.close(os.open(gate / f"ticket-{i}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                break
            except FileExistsError:
                i += 1
        if i >= self.limit:
            (gate / f"waiting-{i}").touch()
            while True:
                time.sleep(0.05)
        return super().evaluate(case, overrides, batch)

    def __repr__(self):  # the same sweep as evaluator="theory" (resume accepts it)
        return "TheoryEvaluator(sigma_tol=0.001)"
'''

_RUN = '''
import sys
from receptance.studies.cases import load_case
from receptance.studies.sweep.run import run_sweep
from gate_eval import Gated

if __name__ == "__main__":
    out, gate, limit, workers = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    case = load_case("case3", {linear!r})
    run_sweep(case, grid={grid!r}, out=out, progress=False, batch_size={batch},
              evaluator=Gated(gate, limit), workers=workers)
'''


@pytest.fixture(scope="module")
def case3():
    return load_case("case3", LINEAR)


@pytest.fixture(scope="module")
def fresh(case3, tmp_path_factory):
    """The uninterrupted sweep: its table and its CSV lines."""
    out = tmp_path_factory.mktemp("fresh") / "fresh.csv"
    r = run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                  evaluator="theory")
    assert len(r) == N
    return r.table, out.read_text().splitlines()


def _equal_to_fresh(out: Path, fresh) -> None:
    """The file holds the uninterrupted sweep, row for row (in any order), once each."""
    table, lines = fresh
    got = out.read_text().splitlines()
    assert got[0] == lines[0]
    assert sorted(got[1:]) == sorted(lines[1:])
    t = read_table(out)
    assert t.keys() == table.keys()
    for k in t:
        assert np.array_equal(t[k], table[k], equal_nan=True), k


def _alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie does not)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        try:
            return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover
        return True
    stat = Path(f"/proc/{pid}/stat")
    if stat.exists():
        try:
            return stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:  # pragma: no cover - gone meanwhile
            return False
    return True  # pragma: no cover


def _wait(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class _Gated:
    """A sweep in a child process that stops (waits) after ``limit`` batches."""

    def __init__(self, tmp: Path, out: Path, limit: int, workers: int = 1) -> None:
        self.gate = tmp / f"gate-{out.stem}"
        self.gate.mkdir()
        (tmp / "gate_eval.py").write_text(textwrap.dedent(_GATE))
        script = tmp / "gated_run.py"
        script.write_text(textwrap.dedent(_RUN.format(linear=LINEAR, grid=GRID, batch=BATCH)))
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(tmp), *filter(None, [os.environ.get("PYTHONPATH")])]))
        self.proc = subprocess.Popen(
            [sys.executable, str(script), str(out), str(self.gate), str(limit), str(workers)],
            env=env, stderr=subprocess.PIPE, text=True)
        self.out = out

    def wait_for(self, cond, what: str, timeout: float = 120) -> None:
        """Wait for ``cond`` while the sweep runs (its stderr, if it ends first)."""
        def ready() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(f"the sweep ended ({self.proc.returncode}) before {what}: "
                                     f"{self.proc.stderr.read()}")
            return cond()

        _wait(ready, timeout, what)

    def pids(self) -> set[int]:
        return {int(p.name[4:]) for p in self.gate.glob("pid-*")}

    def waiting(self) -> int:
        return len(list(self.gate.glob("waiting-*")))

    def rows(self) -> int:
        if not self.out.exists():
            return 0
        return max(0, self.out.read_bytes().count(b"\n") - 1)

    def kill_all(self) -> None:
        for pid in self.pids() | {self.proc.pid}:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        self.proc.wait(10)


@pytest.fixture
def gated(tmp_path):
    started: list[_Gated] = []

    def start(out: Path, limit: int, workers: int = 1) -> _Gated:
        g = _Gated(tmp_path, out, limit, workers)
        started.append(g)
        return g

    yield start
    left = set()
    for g in started:  # whatever happened: nothing outlives the test
        left |= {p for p in g.pids() | {g.proc.pid} if _alive(p)}
        g.kill_all()
    _wait(lambda: not any(_alive(p) for p in left), 15, "the processes killed to exit")
    assert not left, f"processes {sorted(left)} were still running at the end of the test"


# ------------------------------------------------------------------- damaged files
def _row(lines: list[str], sid: int) -> str:
    return next(line for line in lines[1:] if line.split(",", 1)[0] == str(sid))


def test_resume_keeps_only_the_rows_of_the_plan(case3, fresh, tmp_path, caplog):
    _, lines = fresh
    keep = [_row(lines, i) for i in (0, 1, 2, 3, 4, 5, 9, 10, 11)]
    other = _row(lines, 6).split(",")
    other[2] = "0.123"  # scenario 6 with a swept value of another sweep
    conflicting = _row(lines, 9).split(",")
    conflicting[-1] = "7.0"  # a second, different answer for scenario 9
    foreign = _row(lines, 12).split(",")
    foreign[0] = str(N + 982)  # an id this sweep does not have
    no_flag = _row(lines, 13).split(",")
    no_flag[lines[0].split(",").index("stable")] = "X"  # a flag that is no flag
    body = [
        lines[0], *keep,
        "garbage,,x",
        keep[1],  # duplicated row
        ",".join(other),
        ",".join(foreign),
        ",".join(conflicting),
        "\x00\x01 binary",
        ",".join(no_flag),
    ]
    out = tmp_path / "damaged.csv"
    run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH, evaluator="theory")
    torn = _row(lines, 14)[:-3]
    out.write_text("\n".join(body) + "\n" + torn)  # the last line torn
    with caplog.at_level(logging.WARNING, logger="receptance.sweep"):
        r = run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                      evaluator="theory", resume=True)
    assert r.info["dropped_rows"] == {"garbage": 3, "duplicated": 1, "foreign": 2,
                                      "conflicting": 2, "torn": 1}
    msgs = [rec.getMessage() for rec in caplog.records if rec.name == "receptance.sweep"]
    assert len(msgs) == 1 and "\n" not in msgs[0] and "dropped 9 line(s)" in msgs[0]
    assert r.info["resumed_scenarios"] == 8  # the 9 kept, less scenario 9 (conflicting)
    assert len(r) == N and r.summary()["scenarios"] == N
    _equal_to_fresh(out, fresh)
    rejected = (tmp_path / "damaged.csv.rejected").read_text()
    assert "garbage,,x" in rejected and torn in rejected


def test_resume_of_a_file_of_another_sweep_is_refused(case3, tmp_path):
    out = tmp_path / "s.csv"
    run_sweep(case3, grid=GRID[:1], out=out, progress=False, batch_size=BATCH,
              evaluator="theory")
    meta = out.with_name("s.csv.json")
    good = meta.read_text()
    kw = dict(grid=GRID[:1], out=out, progress=False, batch_size=BATCH, evaluator="theory",
              resume=True)
    with pytest.raises(CaseFileError, match="different sweep"):
        run_sweep(case3, **{**kw, "grid": GRID})
    meta.write_text("{not json")
    with pytest.raises(CaseFileError, match="cannot read"):
        run_sweep(case3, **kw)
    meta.unlink()
    with pytest.raises(CaseFileError, match="different sweep"):
        run_sweep(case3, **kw)
    meta.write_text(good)
    text = out.read_text().splitlines()
    out.write_text("\n".join(["scenario,batch,other", *text[1:]]) + "\n")
    with pytest.raises(CaseFileError, match="unexpected columns"):
        run_sweep(case3, **kw)
    # a file cut before its header was written is started again
    out.write_text("")
    r = run_sweep(case3, **kw)
    assert len(r) == 9 and r.info["new_scenarios"] == 9


def test_bad_values_anywhere_fail_before_the_first_row(case3, tmp_path):
    from receptance.errors import ReceptanceError

    out = tmp_path / "bad.csv"
    for grid, needle in [
        (["simulation.model_error.alpha_tau=-0.5,-1.5,0"], "scenario 1 .*alpha_tau must be"),
        (["predictor.tau_f=0.02,0"], "scenario 1 .*tau_f must be > 0"),  # a design key
    ]:
        with pytest.raises(ReceptanceError, match=needle):
            run_sweep(case3, grid=grid, out=out, progress=False, batch_size=1)
        assert not out.exists()
    # a draw in the middle of a Monte-Carlo set, batches of 4: the first bad one is named
    with pytest.raises(ReceptanceError, match="scenario 15 .*alpha_tau must be >= -1"):
        run_sweep(case3, random=["simulation.model_error.alpha_tau=normal(0,0.6)"], samples=40,
                  out=out, progress=False, batch_size=4, evaluator="theory")
    assert not out.exists()


# ------------------------------------------------------------------ two writers, kills
@pytest.mark.evals  # end to end: killed processes (full suite only)
def test_a_second_writer_is_refused_and_a_dead_writers_lock_is_taken(
    case3, fresh, tmp_path, gated
):
    out = tmp_path / "two.csv"
    first = gated(out, limit=2)
    first.wait_for(lambda: first.waiting() >= 1 and first.rows() == 2 * BATCH, "two batches")
    with pytest.raises(SweepLocked, match="being written by another sweep"):
        run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                  evaluator="theory", resume=True)
    cli = subprocess.run(
        [sys.executable, "-m", "receptance.cli", "sweep", "case3", *sum(
            (["--set", s] for s in LINEAR), []), *sum((["--grid", g] for g in GRID), []),
         "--evaluator", "theory", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=120)
    assert cli.returncode == 2, cli.stderr
    err = cli.stderr.strip()
    assert "\n" not in err and "being written by another sweep" in err
    assert f"process {first.proc.pid}" in err
    assert first.rows() == 2 * BATCH and first.proc.poll() is None  # the first goes on
    first.proc.kill()  # kill -9: its lock file stays, with a dead pid
    first.proc.wait(10)
    assert out.with_name("two.csv.lock").exists()
    r = run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                  evaluator="theory", resume=True)
    assert r.info["resumed_scenarios"] == 2 * BATCH and len(r) == N
    assert not out.with_name("two.csv.lock").exists()
    _equal_to_fresh(out, fresh)


@pytest.mark.evals  # end to end: killed processes (full suite only)
def test_kill_9_of_the_parent_leaves_no_worker(fresh, case3, tmp_path, gated):
    out = tmp_path / "parent.csv"
    g = gated(out, limit=1, workers=2)
    # one batch written, both workers waiting in a batch each
    g.wait_for(lambda: g.rows() == BATCH and g.waiting() >= 2 and len(g.pids()) == 2,
               "both workers busy")
    workers = g.pids()
    assert g.proc.pid not in workers
    os.kill(g.proc.pid, signal.SIGKILL)
    g.proc.wait(10)
    _wait(lambda: not any(_alive(p) for p in workers), 15, "the workers to exit")
    r = run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                  evaluator="theory", resume=True, workers=2)
    assert r.info["resumed_scenarios"] == BATCH
    _equal_to_fresh(out, fresh)


@pytest.mark.evals  # end to end: killed processes (full suite only)
def test_kill_of_one_worker_fails_clearly_and_resume_completes(fresh, case3, tmp_path, gated):
    out = tmp_path / "worker.csv"
    g = gated(out, limit=1, workers=2)
    g.wait_for(lambda: g.rows() == BATCH and g.waiting() >= 2 and len(g.pids()) == 2,
               "both workers busy")
    workers = sorted(g.pids())
    os.kill(workers[0], signal.SIGKILL)
    rc = g.proc.wait(30)
    err = g.proc.stderr.read()
    assert rc != 0 and "SweepAborted" in err and "--resume" in err
    _wait(lambda: not any(_alive(p) for p in workers), 15, "the other worker to exit")
    assert g.rows() == BATCH  # what finished is kept
    r = run_sweep(case3, grid=GRID, out=out, progress=False, batch_size=BATCH,
                  evaluator="theory", resume=True, workers=2)
    assert r.info["resumed_scenarios"] == BATCH
    _equal_to_fresh(out, fresh)
    assert json.dumps(r.summary())


def test_cli_a_dead_worker_exits_1_and_an_unusable_out_exits_2(tmp_path, monkeypatch, capsys):
    from receptance.cli import main
    from receptance.studies.sweep import run as sweep_run

    def aborted(*args, **kwargs):
        raise sweep_run.SweepAborted("a sweep worker process died; run with --resume")

    args = ["sweep", "case3", "--grid", "simulation.model_error.alpha_K=0,0.1", "--json"]
    monkeypatch.setattr(sweep_run, "run_sweep", aborted)
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(tmp_path / "a.csv")])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and err.startswith("error: a sweep worker") and "\n" not in err
    monkeypatch.undo()
    (tmp_path / "file").write_text("")
    for out, needle in [(tmp_path / "file" / "x.csv", "is a file"), (tmp_path, "is a folder")]:
        with pytest.raises(SystemExit) as exc:
            main([*args, "--set", "simulation.t_final=0.5", "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert exc.value.code == 2 and needle in err and "\n" not in err
