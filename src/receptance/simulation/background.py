"""Loops compiled in the background: the first run of a structure does not wait for numba.

With ``engine="auto"``, a run of a loop structure not compiled yet (and short enough,
:data:`receptance.simulation.simulate.COLD_INTERPRET_WORK`) runs interpreted, the same
statements by Python, with the same numbers, while a separate process compiles the
structure into the kernel cache at the lowest priority; a later run (of this process or
another) finds it compiled. A command of the ``receptance`` CLI starts that process when
it ends (:func:`defer_until_exit`), a library call at once. The process
(``python -m receptance.simulation.background FOLDER``) takes the queued jobs of
``FOLDER`` one by one (a job is claimed by renaming it, so two compilers never compile the
same one) and exits when none is left.

``RECEPTANCE_BACKGROUND_COMPILE=0`` turns it off (each structure then compiles in the run
that first needs it, as before).
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # not POSIX: one compiler per parent process (see _busy)
    fcntl = None  # type: ignore[assignment]

__all__ = ["defer_until_exit", "enabled", "main", "run_jobs", "schedule"]

#: sub-folder (beside the generated modules) of the queued compile jobs
PENDING = ".pending"

_lock = threading.Lock()
_process: subprocess.Popen | None = None
#: folders whose compiler starts when this process exits (:func:`defer_until_exit`)
_deferred: set[Path] | None = None


def enabled() -> bool:
    """Whether structures may be compiled in the background
    (``$RECEPTANCE_BACKGROUND_COMPILE``, default on)."""
    return os.environ.get("RECEPTANCE_BACKGROUND_COMPILE", "1").strip().lower() not in (
        "0", "false", "no", "off")


def schedule(module: Path, args: tuple) -> bool:
    """Queue the compile of a generated loop module for the argument types of ``args`` (the
    driver's arguments of a zero-step call) and start a compiler process unless one is
    running for the queue (or, under :func:`defer_until_exit`, when this process ends).

    Returns
    -------
    bool
        Whether the job is queued (``False``: the arguments do not pickle, or the folder is
        not writable; nothing is compiled in the background then).
    """
    folder = Path(module).parent / PENDING
    job = folder / f"{Path(module).stem}.job"
    if not job.exists():  # queued already: not pickled again
        try:
            blob = pickle.dumps((str(module), args), pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError):
            return False
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / f".{job.name}.{os.getpid()}.tmp"
            tmp.write_bytes(blob)
            os.replace(tmp, job)
        except OSError:
            return False
    _start(folder)
    return True


def defer_until_exit() -> None:
    """Start the compiler when this process exits rather than at once (a command the user
    waits for: the compile would take CPU from its own work, even at the lowest priority
    on a machine of two CPUs)."""
    global _deferred
    with _lock:
        if _deferred is None:
            _deferred = set()
            atexit.register(_start_deferred)


def _start_deferred() -> None:
    """At exit: a compiler for each folder this process queued jobs in, and for the kernel
    cache's queue if it holds any (jobs queued by worker processes this one forked, which
    exit without running exit handlers)."""
    global _deferred
    from receptance.control.codegen import cache_dir

    with _lock:
        folders, _deferred = _deferred or set(), None
    own = cache_dir() / PENDING
    if any(own.glob("*.job")):
        folders.add(own)
    for folder in sorted(folders):
        _start(folder)


def _start(folder: Path) -> None:
    """Start a compiler process unless one is running for ``folder`` (it holds the
    folder's lock while it works, and looks for new jobs after letting go of it: a job
    queued before that is taken by it, one queued after finds the lock free)."""
    global _process
    with _lock:
        if _deferred is not None:
            _deferred.add(folder)
            return
        if _busy(folder):
            return
        try:
            _process = subprocess.Popen(
                [sys.executable, "-m", "receptance.simulation.background", str(folder)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True, close_fds=True)
        except OSError:
            _process = None


def _try_lock(fh: Any) -> bool:
    """Take ``fh``'s exclusive lock without waiting; whether it was free."""
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def _busy(folder: Path) -> bool:
    """Whether a compiler process holds ``folder``'s lock (without ``fcntl``: whether the
    one this process started runs)."""
    if fcntl is None:
        return _process is not None and _process.poll() is None
    with open(folder / ".lock", "a") as fh:
        if not _try_lock(fh):
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
        return False


def run_jobs(folder: Path) -> list[str]:
    """Compile every job queued in ``folder`` (those queued meanwhile too), holding the
    folder's lock; the modules compiled. A job that fails leaves ``<module>.error`` with
    the reason in ``folder``."""
    done: list[str] = []
    with open(folder / ".lock", "a") as fh:
        while True:
            if fcntl is not None and not _try_lock(fh):  # another compiler has the folder
                return done
            _take_jobs(folder, done)
            if fcntl is not None:
                fcntl.flock(fh, fcntl.LOCK_UN)
            if not any(folder.glob("*.job")):  # none queued before the lock was let go
                return done


def _take_jobs(folder: Path, done: list[str]) -> None:
    from receptance.simulation.loop import loaded_loop

    while jobs := sorted(folder.glob("*.job")):
        for job in jobs:
            claim = job.with_name(f"{job.stem}.{os.getpid()}.claim")
            try:
                os.replace(job, claim)
            except OSError:  # another compiler took it
                continue
            try:
                module, args = pickle.loads(claim.read_bytes())
                loaded_loop(module).prepare(*args)
                done.append(module)
            except Exception as exc:  # noqa: BLE001 - the run that needs it compiles it then
                (folder / f"{job.stem}.error").write_text(f"{type(exc).__name__}: {exc}\n")
            finally:
                claim.unlink(missing_ok=True)


def _lowest_priority() -> None:
    """The runs the user waits for go first: nice 19, and (Linux) the same for this
    process's scheduling group (a new session is a group of its own, which the kernel
    otherwise gives a fair share of the CPUs whatever its nice value)."""
    if hasattr(os, "nice"):
        try:
            os.nice(19)
        except OSError:
            pass
    try:
        Path("/proc/self/autogroup").write_text("19")
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    """``python -m receptance.simulation.background FOLDER``: compile the queued jobs at
    low priority."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m receptance.simulation.background FOLDER", file=sys.stderr)
        return 2
    _lowest_priority()
    run_jobs(Path(argv[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

