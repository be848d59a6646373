"""Shared fixtures: the dissertation's test-case systems (§4.2)."""

import os
from pathlib import Path

# One BLAS thread (before numpy is imported): the matrices are small, and threaded BLAS on a
# loaded 2-core machine makes scipy's expm many times slower.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# matplotlib's config and font cache (else ~/.config/matplotlib, ~/.cache/matplotlib) go to
# this checkout's .cache too, before matplotlib is imported: the suite writes nothing in $HOME
os.environ.setdefault("MPLCONFIGDIR",
                      str(Path(__file__).resolve().parents[1] / ".cache" / "matplotlib"))

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# CI (CI=true) replays the same examples every run: a random new counterexample must not decide
# whether a submission lands. Locally, hypothesis keeps exploring (and saves what it finds).
# Generated loops go to a folder of this checkout (``.cache/kernels``, ignored by git): the
# suite neither reads nor writes the user's kernel cache, a fresh clone compiles from
# scratch, and later runs in the same checkout reuse what numba compiled.
# (Set RECEPTANCE_KERNEL_CACHE yourself to use another folder.)
os.environ.setdefault("RECEPTANCE_KERNEL_CACHE",
                      str(Path(__file__).resolve().parents[1] / ".cache" / "kernels"))

# The figure store (files kept across results folders by the digest of their input) is off:
# every test draws what it checks. Tests of the store turn it on in a temporary folder.
os.environ.setdefault("RECEPTANCE_FIGURE_CACHE", "off")

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")

matplotlib.use("Agg")

import json  # noqa: E402

from receptance.models.system import SecondOrderSystem  # noqa: E402
from receptance.simulation import simulate as _simulate  # noqa: E402

# engine="auto" chooses by a run's size alone here (not by what the cache holds), so a fresh
# and a used checkout run the same paths; tests of the user-facing choice switch it back on
_simulate.AUTO_USES_CACHE = False

# Which rendering every simulation of a test ran (RECEPTANCE_ENGINE_PATHS=file.json writes
# them): .ci/run compares a cold and a warm run of the suite, test by test.
_PATHS: dict[str, list[str]] = {}
_CURRENT = {"test": ""}
_go = _simulate._Run.go


def _recording_go(self, loop, limit, progress):
    how = "vector" if loop.vector else f"lanes={loop.lanes}"
    _PATHS.setdefault(_CURRENT["test"], []).append(f"{loop.kind}:{how}:B={self.B}")
    return _go(self, loop, limit, progress)


_simulate._Run.go = _recording_go


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    _CURRENT["test"] = item.nodeid


def pytest_sessionfinish(session, exitstatus):
    out = os.environ.get("RECEPTANCE_ENGINE_PATHS")
    if not out:
        return
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:  # pytest -n: each worker writes its part, the controller (last) merges them
        Path(f"{out}.{worker}").write_text(json.dumps(_PATHS))
        return
    paths = dict(_PATHS)
    for part in sorted(Path(out).parent.glob(Path(out).name + ".gw*")):
        paths.update(json.loads(part.read_text()))
        part.unlink()
    Path(out).write_text(json.dumps(paths, indent=0, sort_keys=True))

CASE1 = dict(
    M=np.eye(2),
    C=np.array([[1.0, -1.0], [-1.0, 1.0]]),
    K=np.array([[3.0, -2.0], [-2.0, 3.0]]),
)
CASE3_M = np.array([[0.00474, 0.0002767], [0.0002767, 0.000168]])
CASE3_M_PRINTED = np.array([[0.047, 0.0002767], [0.0002767, 0.000168]])
CASE3_C = np.array([[0.012, 0.0004], [0.0004, 0.0003]])
CASE3_K = np.array([[0.4624, -0.1772], [-0.1772, 0.1932]])
CASE4 = dict(
    M=np.array([[17.6, 1.28, 2.89], [1.28, 0.824, 0.413], [2.89, 0.413, 0.725]]),
    C=np.array([[7.66, 2.45, 2.1], [0.23, 1.04, 0.223], [0.60, 0.756, 0.658]]),
    K=np.array([[121.0, 18.9, 15.9], [0.0, 2.7, 0.145], [11.9, 3.64, 15.5]]),
)


def run_cli(capsys, *args):
    """``receptance ARGS`` in this process: ``(exit code, stdout, stderr)``."""
    from receptance.cli import main

    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def sys1() -> SecondOrderSystem:
    return SecondOrderSystem(B=[[1.0], [0.0]], **CASE1)


@pytest.fixture
def sys2() -> SecondOrderSystem:
    return SecondOrderSystem(B=[[1.0, 1.0], [2.0, 0.0]], **CASE1)


@pytest.fixture
def sys3() -> SecondOrderSystem:
    return SecondOrderSystem(CASE3_M, CASE3_C, CASE3_K, [[1.0], [0.0]])


@pytest.fixture
def sys4() -> SecondOrderSystem:
    return SecondOrderSystem(B=[[1.0], [0.0], [0.0]], **CASE4)


_TIERS = Path(__file__).parent


def pytest_collection_modifyitems(config, items):
    """Mark each test with its tier: ``unit``, ``properties`` or ``evals`` (its folder)."""
    for item in items:
        try:
            tier = Path(item.fspath).relative_to(_TIERS).parts[0]
        except ValueError:
            continue
        if tier in ("unit", "properties", "evals"):
            item.add_marker(getattr(pytest.mark, tier))
