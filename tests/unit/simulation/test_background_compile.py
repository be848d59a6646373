"""A structure not compiled yet runs interpreted while a background process compiles it
(issue 18's cold start): the choice, the queue, the compiler process."""

import pickle

import numpy as np
import pytest

from receptance.control import codegen
from receptance.control.controller import Controller
from receptance.simulation import background
from receptance.simulation import loop as lp
from receptance.simulation import simulate as sim
from receptance.simulation.simulate import TruePlant, simulate


def _run(system, engine, t_final):
    c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.5, -1.0]]), 0.1, inverse="none")
    return simulate(TruePlant(system, 0.03), c, t_final=t_final, h=0.01, x0=[1.0, 0.0],
                    xdot0=[0.0, 0.0], engine=engine)


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RECEPTANCE_KERNEL_CACHE", str(tmp_path))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(codegen, "_modules", {})  # as in a new process
    monkeypatch.setattr(sim, "AUTO_USES_CACHE", True)  # the default (the suite turns it off)
    return tmp_path


def test_a_new_structure_runs_interpreted_and_is_queued(sys1, fresh_cache, monkeypatch):
    started = []
    monkeypatch.setattr(background, "_start", started.append)
    r = _run(sys1, "auto", 300.0)  # 30,000 steps: worth compiling, short enough to interpret
    assert r.info["kernel"] == "interpreted"
    module = fresh_cache / r.info["compiling"]
    assert module.is_file() and module.suffix == ".py"
    jobs = list((fresh_cache / background.PENDING).glob("*.job"))
    assert [j.stem for j in jobs] == [module.stem] and started == [jobs[0].parent]
    path, args = pickle.loads(jobs[0].read_bytes())
    assert path == str(module) and isinstance(args, tuple)
    # the same structure again (the compile not done yet): interpreted, queued once
    assert _run(sys1, "auto", 300.0).info["kernel"] == "interpreted"
    assert len(list(jobs[0].parent.glob("*.job"))) == 1


def test_off_long_or_asked_runs_compile_in_the_run(sys1, fresh_cache, monkeypatch):
    asked = []

    def spy(st, *, batch, compile_new=True):
        asked.append(compile_new)
        return None

    monkeypatch.setattr(lp, "compiled_loop", spy)
    monkeypatch.setattr(background, "_start", lambda folder: pytest.fail("spawned"))
    monkeypatch.setenv("RECEPTANCE_BACKGROUND_COMPILE", "0")
    assert _run(sys1, "auto", 300.0).info["kernel"] == "interpreted"  # spy: none compiled
    assert asked == [True]  # off: compiled in the run, as before
    monkeypatch.delenv("RECEPTANCE_BACKGROUND_COMPILE")
    monkeypatch.setattr(sim, "COLD_INTERPRET_WORK", 10_000)
    asked.clear()
    _run(sys1, "auto", 300.0)  # longer than interpreting pays for
    assert asked == [True]
    asked.clear()
    r = _run(sys1, "auto", 5.0)  # too short to be worth compiling: neither
    assert asked == [False] and "compiling" not in r.info


def test_a_job_that_fails_leaves_its_reason(tmp_path):
    (tmp_path / "receptance_loop_x.job").write_bytes(
        pickle.dumps((str(tmp_path / "missing.py"), ())))
    assert background.run_jobs(tmp_path) == []
    assert not list(tmp_path.glob("*.job")) and not list(tmp_path.glob("*.claim"))
    assert (tmp_path / "receptance_loop_x.error").read_text().strip()
    assert background.main([]) == 2  # usage


def test_arguments_that_do_not_pickle_queue_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(background, "_start", lambda folder: pytest.fail("spawned"))
    assert not background.schedule(tmp_path / "m.py", (lambda: 0,))
    assert not (tmp_path / background.PENDING).exists()


@pytest.mark.evals  # end to end: a real compiler process and a numba compile
def test_the_compiler_process_compiles_for_the_next_run(sys1, fresh_cache, monkeypatch):
    monkeypatch.setattr(background, "_process", None)
    monkeypatch.setattr(background, "_deferred", None)  # a CLI call in this process defers
    first = _run(sys1, "auto", 300.0)
    assert first.info["kernel"] == "interpreted"
    assert background._process is not None
    assert background._process.wait(timeout=300) == 0
    left = [p.name for p in (fresh_cache / background.PENDING).iterdir()]
    assert left == [".lock"]  # done: no job, claim or error left
    monkeypatch.setattr(codegen, "_modules", {})  # a later process
    again = _run(sys1, "auto", 300.0)
    assert again.info["kernel"] == "compiled" and "compiling" not in again.info
    for key in ("t", "x", "xdot", "u_hat", "u_bar"):
        np.testing.assert_array_equal(getattr(first, key), getattr(again, key))


def test_a_cli_process_starts_the_compiler_when_it_ends(fresh_cache, monkeypatch):
    """Deferred: queued jobs wait for the end of the command; then one compiler per folder,
    the kernel cache's own queue included (jobs of forked workers, which skip exit
    handlers)."""
    started = []
    monkeypatch.setattr(background, "_deferred", None)
    monkeypatch.setattr(background, "_busy", lambda folder: False)
    monkeypatch.setattr(background.atexit, "register", lambda fn: None)

    class Spawned:
        def __init__(self, argv, **kw):
            started.append(argv[-1])

    monkeypatch.setattr(background.subprocess, "Popen", Spawned)
    background.defer_until_exit()
    other = fresh_cache / "elsewhere" / background.PENDING
    other.mkdir(parents=True)
    background._start(other)
    queue = fresh_cache / background.PENDING
    queue.mkdir()
    (queue / "receptance_loop_y.job").write_bytes(b"")  # a worker's job
    assert started == []  # nothing while the command runs
    background._start_deferred()
    assert sorted(started) == sorted([str(other), str(queue)])
    assert background._deferred is None
