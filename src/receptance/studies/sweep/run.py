"""Robustness maps and Monte-Carlo sweeps over case keys, local or on a Dask cluster.

Floor 4 (studies). :func:`run_sweep` expands grid and random specs
(:mod:`receptance.studies.sweep.spec`) into scenarios, groups them so that scenarios differing only
in true-plant keys (model error, dead zone, initial state, noise seed) run as one
vectorised batch with one controller, evaluates the batches (in this process, in local
worker processes, or on Dask) and streams one CSV row per scenario to ``out`` as batches
arrive. ``resume=True`` completes an interrupted sweep: scenario ids are in the file, and
the batches are fixed by the sweep itself, so every scenario gets the same numbers
whichever process, machine or run computes it; every row kept is checked against the
sweep's plan. One process at a time writes a sweep file (``OUT.lock``), and worker
processes die with the sweep process. ``docs/sweeps.md`` is the user guide.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import logging
import math
import os
import re
import socket
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, ReceptanceError
from receptance.studies.cases import SCHEMA, Case, parse_case, to_toml, toml_value
from receptance.studies.sweep.evaluate import SimulationEvaluator, TheoryEvaluator, get_evaluator
from receptance.studies.sweep.spec import Scenarios, make_scenarios

__all__ = [
    "Batch",
    "SweepAborted",
    "SweepLocked",
    "SweepResult",
    "TheoryEvaluator",
    "SimulationEvaluator",
    "plan_batches",
    "read_table",
    "run_sweep",
]

_FORMAT = 1
_LOG = logging.getLogger("receptance.sweep")


class SweepLocked(ReceptanceError):
    """Another process is writing the same sweep file."""


class SweepAborted(ReceptanceError):
    """The sweep stopped before every scenario was evaluated (e.g. a worker process died).

    The rows of the batches that finished are in the file: run the same sweep with
    ``resume=True`` to complete it.
    """


def _get(raw: dict[str, Any], key: str) -> Any:
    node: Any = raw
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _vector_length(case: Case, key: str) -> int | None:
    """Entries of a vector key (None for a scalar key)."""
    path, _, leaf = key.rpartition(".")
    if SCHEMA[path][leaf][0] != "vector":
        return None
    current = _get(case.raw, key)
    if isinstance(current, list):
        return len(current)
    if key in ("simulation.x0", "simulation.xdot0"):
        return case.n
    if key == "predictor.resonances":
        return 1
    return case.m


def _expanded(case: Case, key: str, value: Any) -> Any:
    """The value as the case holds it: a scalar fills every entry of a vector key."""
    length = _vector_length(case, key)
    if length is None:
        if SCHEMA[key.rpartition(".")[0]][key.rpartition(".")[2]][0] == "int":
            return int(value)
        return value
    return [float(value)] * length


# --------------------------------------------------------------------------- batches
@dataclass(frozen=True)
class Batch:
    """One unit of work: scenarios that share a controller.

    Attributes
    ----------
    index : int
        Batch number (fixed by the sweep, not by who runs it).
    group : int
        Controller group: the values of the keys that change the design.
    ids : tuple of int
        Scenario ids.
    design : tuple of str
        ``KEY=VALUE`` overrides of the group (applied to the case).
    plant : dict
        Batch key -> per-scenario values, shape ``(len(ids),)`` or ``(len(ids), width)``.
    """

    index: int
    group: int
    ids: tuple[int, ...]
    design: tuple[str, ...]
    plant: dict[str, np.ndarray] = field(default_factory=dict)


def plan_batches(
    case: Case, scenarios: Scenarios, batch_keys: tuple[str, ...], batch_size: int
) -> list[Batch]:
    """Group scenarios by their design keys and cut each group into batches.

    Parameters
    ----------
    case : Case
    scenarios : Scenarios
    batch_keys : tuple of str
        Keys the evaluator takes per scenario; every other swept key makes groups.
    batch_size : int
        Largest number of scenarios in one batch.
    """
    if batch_size < 1:
        raise CaseFileError(f"batch_size must be >= 1, got {batch_size}")
    n = len(scenarios)
    all_keys = list(scenarios.keys)
    if scenarios.noise_seeds is not None:
        all_keys.append("simulation.noise.seed")
    plant_keys = [k for k in all_keys if k in batch_keys]
    design_keys = [k for k in all_keys if k not in batch_keys]
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i in range(n):
        o = scenarios.overrides(i)
        groups.setdefault(tuple(o[k] for k in design_keys), []).append(i)
    batches: list[Batch] = []
    for g, (values, ids) in enumerate(groups.items()):
        design = tuple(
            f"{k}={toml_value(_expanded(case, k, v))}"
            for k, v in zip(design_keys, values, strict=True)
        )
        for start in range(0, len(ids), batch_size):
            chunk = ids[start:start + batch_size]
            plant = {}
            for k in plant_keys:
                vals = [_expanded(case, k, scenarios.overrides(i)[k]) for i in chunk]
                plant[k] = np.asarray(vals, dtype=float)
            batches.append(Batch(len(batches), g, tuple(chunk), design, plant))
    return batches


_CASE_CACHE: dict[tuple[str, tuple[str, ...]], Case] = {}


def _group_case(text: str, source: str, design: tuple[str, ...]) -> Case:
    key = (hashlib.sha1(text.encode()).hexdigest(), design)
    case = _CASE_CACHE.get(key)
    if case is None:
        if len(_CASE_CACHE) > 64:
            _CASE_CACHE.clear()
        case = parse_case(text, source, list(design))
        _CASE_CACHE[key] = case
    return case


def _evaluate_batch(text: str, source: str, batch: Batch, evaluator: Any) -> tuple[int, dict]:
    """Worker entry point: evaluate one batch (module level so that it pickles)."""
    case = _group_case(text, source, batch.design)
    out = evaluator.evaluate(case, batch.plant, len(batch.ids))
    return batch.index, {k: np.asarray(v) for k, v in out.items()}


# --------------------------------------------------------------------------- the file
def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _meta_path(out: Path) -> Path:
    return out.with_name(out.name + ".json")


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read a sweep CSV into columns (sorted by scenario id, complete lines only).

    Numeric columns become float arrays (``scenario`` and ``batch`` int, ``stable`` and
    ``diverged`` bool); the others stay strings.
    """
    rows, header = _read_rows(Path(path))
    return _columns(rows, header)


def _read_rows(path: Path) -> tuple[list[list[str]], list[str]]:
    data = path.read_bytes()
    if b"\n" not in data:
        return [], []
    complete = data[: data.rfind(b"\n") + 1].decode("utf-8", errors="replace")
    lines = complete.replace("\x00", "").splitlines()
    header = next(csv.reader(lines[:1]), [])
    rows = []
    for line in lines[1:]:
        try:
            r = next(csv.reader([line]), [])
        except csv.Error:
            continue
        if len(r) == len(header) and r and r[0].strip().lstrip("-").isdigit():
            rows.append(r)
    return rows, header


def _columns(rows: list[list[str]], header: list[str]) -> dict[str, np.ndarray]:
    seen: set[int] = set()
    keep = []
    for r in rows:
        sid = int(r[0])
        if sid not in seen:
            seen.add(sid)
            keep.append(r)
    keep.sort(key=lambda r: int(r[0]))
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [r[j] for r in keep]
        if name in ("scenario", "batch", "group"):
            cols[name] = np.array([int(v) for v in vals], dtype=int)
        elif name in ("stable", "bounded", "diverged"):
            cols[name] = np.array([v == "1" for v in vals], dtype=bool)
        else:
            try:
                cols[name] = np.array([float(v) for v in vals], dtype=float)
            except ValueError:
                cols[name] = np.array(vals, dtype=object)
    return cols


# --------------------------------------------------------------------------- result
@dataclass
class SweepResult:
    """A finished (or resumed) sweep.

    Attributes
    ----------
    table : dict of ndarray
        Column -> values, one per scenario, sorted by ``scenario`` id.
    keys : list of str
        Swept keys (value columns).
    grid_shape : tuple of int
        Grid sizes (empty for a pure Monte-Carlo sweep).
    grid_values : dict
        Grid key -> its values.
    samples : int
    case_name : str
    out : Path
        The CSV file.
    info : dict
        Seed, specs, evaluator, counts, timings (``elapsed_s``, ``scenarios_per_s``).
    """

    table: dict[str, np.ndarray]
    keys: list[str]
    grid_shape: tuple[int, ...]
    grid_values: dict[str, list[float]]
    samples: int
    case_name: str
    out: Path
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.table["scenario"].size)

    @property
    def metrics(self) -> list[str]:
        """Metric columns (everything but ids and swept keys)."""
        skip = {"scenario", "batch", "group", "noise_seed", *self.keys}
        return [k for k in self.table if k not in skip]

    def column(self, name: str) -> np.ndarray:
        """One column; ``KeyError`` lists the columns."""
        if name not in self.table:
            raise KeyError(f"no column {name!r}; columns are {', '.join(self.table)}")
        return self.table[name]

    def grid(self, name: str, reduce: str = "mean") -> np.ndarray:
        """Column ``name`` on the grid, shape ``grid_shape``, reduced over the samples.

        Parameters
        ----------
        name : str
        reduce : {"mean", "all", "any", "median", "min", "max"}
            ``"all"``/``"any"`` for boolean columns (``stable``); NaNs are ignored by the
            others.
        """
        if not self.grid_shape:
            raise ValueError("this sweep has no grid")
        total = int(np.prod(self.grid_shape)) * self.samples
        if len(self) != total:
            raise ValueError(f"the sweep is incomplete ({len(self)} of {total} scenarios)")
        a = np.asarray(self.column(name))
        a = a.reshape(*self.grid_shape, self.samples)
        if reduce == "all":
            return np.all(a.astype(bool), axis=-1)
        if reduce == "any":
            return np.any(a.astype(bool), axis=-1)
        fn = {"mean": np.nanmean, "median": np.nanmedian, "min": np.nanmin,
              "max": np.nanmax}.get(reduce)
        if fn is None:
            raise ValueError(f"reduce must be mean, median, min, max, all or any; got {reduce!r}")
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                return fn(a.astype(float), axis=-1)

    def stable_range(self, key: str) -> list[tuple[float, float]]:
        """Intervals of a 1-D grid key where every sample is stable (others at their values)."""
        if key not in self.grid_values:
            raise KeyError(f"{key!r} is not a grid key; grid keys: {', '.join(self.grid_values)}")
        if len(self.grid_shape) != 1:
            raise ValueError("stable_range() needs a one-key grid")
        stable = self.grid("stable", "all")
        vals = self.grid_values[key]
        out: list[tuple[float, float]] = []
        start = None
        prev = vals[0]
        for v, s in zip(vals, stable, strict=True):
            if s and start is None:
                start = v
            if not s and start is not None:
                out.append((start, prev))
                start = None
            prev = v
        if start is not None:
            out.append((start, vals[-1]))
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: counts, stable fraction, metric statistics, stable ranges."""

        def stats(a: np.ndarray) -> dict[str, float | None]:
            a = np.asarray(a, dtype=float)
            a = a[np.isfinite(a)]
            if a.size == 0:
                return {"min": None, "median": None, "max": None, "mean": None}
            return {"min": float(a.min()), "median": float(np.median(a)),
                    "max": float(a.max()), "mean": float(a.mean())}

        stable = self.table.get("stable")
        out: dict[str, Any] = {
            "case": self.case_name,
            "scenarios": len(self),
            "keys": list(self.keys),
            "grid_shape": list(self.grid_shape),
            "samples": self.samples,
            "out": str(self.out),
        }
        if stable is not None:
            out["stable"] = int(np.sum(stable))
            out["stable_fraction"] = float(np.mean(stable)) if len(self) else None
        if "bounded" in self.table:
            out["bounded"] = int(np.sum(self.table["bounded"]))
        if "diverged" in self.table:
            out["diverged"] = int(np.sum(self.table["diverged"]))
        metrics = {}
        for k in self.metrics:
            if k in ("stable", "bounded", "diverged"):
                continue
            col = self.table[k]
            if col.dtype == object:
                continue
            sel = col if stable is None else col[stable]
            metrics[k] = stats(sel)
        out["metrics_over_stable"] = metrics
        out["key_ranges"] = {
            k: [float(np.min(self.table[k])), float(np.max(self.table[k]))]
            for k in self.keys if self.table[k].dtype != object and len(self)
        }
        if len(self.grid_shape) == 1 and stable is not None:
            key = next(iter(self.grid_values))
            out["stable_ranges"] = {key: [list(r) for r in self.stable_range(key)]}
        out.update({k: v for k, v in self.info.items() if k not in out})
        return _jsonable(out)

    # ------------------------------------------------------------ draw / export
    def _default_metric(self) -> str:
        if "iae_x" in self.table:
            return "iae_x"
        for k in self.metrics:
            if k not in ("stable", "bounded", "diverged") and self.table[k].dtype != object:
                return k
        return "stable"

    def plot(
        self,
        metric: str | None = None,
        kind: str | None = None,
        *,
        key: str | None = None,
        theory: np.ndarray | None = None,
        path: str | Path | None = None,
    ) -> Any:
        """Draw the sweep: a stability map, a marginal, or a Monte-Carlo histogram.

        The drawing code is :mod:`receptance.plots.sweep`, imported here so that importing
        this module does not import matplotlib.

        Parameters
        ----------
        metric : str, optional
            Column to draw (default ``"iae_x"``, else the first numeric metric).
        kind : {"map", "marginal", "histogram"}, optional
            Default: ``"map"`` for a two-key grid, ``"histogram"`` for a pure Monte-Carlo
            sweep, ``"marginal"`` otherwise.
        key : str, optional
            Swept key on the x axis of a marginal (default: the first swept key).
        theory : ndarray of bool, optional
            Predicted stability on the grid, drawn as a dashed boundary on a map.
        path : str or Path, optional
            Save the figure as PNG.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            An unknown ``kind``, or one this sweep cannot draw (a map needs two grid keys).
        KeyError
            An unknown ``metric`` or ``key``.
        """
        from receptance.plots import sweep as psw

        metric = metric or self._default_metric()
        self.column(metric)  # KeyError listing the columns
        if kind is None:
            n_grid = len(self.grid_values)
            kind = "map" if n_grid == 2 else ("histogram" if not n_grid else "marginal")
        if kind == "map":
            return psw.stability_map(self, metric, theory=theory, path=path)
        if kind == "marginal":
            if not self.keys:
                raise ValueError("this sweep has no swept key to draw a marginal against")
            return psw.marginal(self, key or self.keys[0], metric, path=path)
        if kind == "histogram":
            return psw.histogram(self, metric, path=path)
        raise ValueError(f"kind must be 'map', 'marginal' or 'histogram', got {kind!r}")

    def to_pandas(self) -> Any:
        """The table as a data frame: one row per scenario, indexed by ``scenario`` id.

        The columns are those of the CSV file (``batch``, the swept keys, ``noise_seed``
        when the case has sensor noise, the metrics), with the dtypes of :attr:`table`.
        Needs pandas (the ``data`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        frame = pd.DataFrame({k: np.asarray(v) for k, v in self.table.items()})
        return frame.set_index("scenario")

    def to_xarray(self) -> Any:
        """The table on the grid: an :class:`xarray.Dataset` with the grid keys as dimensions.

        Dimensions are the grid keys (coordinates: their values, in grid order), then
        ``"sample"`` (``0 .. samples - 1``) when there are several samples per grid point
        or no grid at all. Every other column (ids, random keys, metrics) is a data
        variable over those dimensions. Needs xarray (the ``data`` extra).

        Returns
        -------
        xarray.Dataset
            ``attrs``: ``case``, ``samples``, ``seed``, ``evaluator``.

        Raises
        ------
        ValueError
            The sweep is incomplete (not every scenario of the grid is in the table).
        """
        import xarray as xr

        grid = list(self.grid_values)
        shape = tuple(len(self.grid_values[k]) for k in grid)
        total = int(np.prod(shape, dtype=int)) * self.samples
        if len(self) != total:
            raise ValueError(f"the sweep is incomplete ({len(self)} of {total} scenarios)")
        with_sample = self.samples > 1 or not grid
        dims = (*grid, "sample") if with_sample else tuple(grid)
        full = (*shape, self.samples)
        coords: dict[str, Any] = {k: np.asarray(self.grid_values[k]) for k in grid}
        if with_sample:
            coords["sample"] = np.arange(self.samples)
        for axis, k in enumerate(grid):
            # rows are in grid order, the last key fastest; check, not assume
            got = np.asarray(self.table[k], dtype=float).reshape(full)
            want = np.expand_dims(coords[k].astype(float),
                                  [a for a in range(len(full)) if a != axis])
            if not np.allclose(got, np.broadcast_to(want, full), rtol=1e-12, atol=0.0):
                raise ValueError(f"the rows of the table are not in grid order of {k!r}")
        data = {
            name: (dims, np.asarray(col).reshape(full if with_sample else shape))
            for name, col in self.table.items() if name not in grid
        }
        attrs = {"case": self.case_name, "samples": self.samples}
        attrs.update({k: self.info[k] for k in ("seed", "evaluator") if k in self.info})
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


# --------------------------------------------------------------------------- runners
def _serial(text: str, source: str, todo: list[Batch], evaluator: Any) -> Iterator[tuple]:
    for b in todo:
        yield _evaluate_batch(text, source, b, evaluator)


def _worker_init(parent: int) -> None:
    """Start of a worker process: die with the sweep process that started it.

    On Linux the kernel kills the worker when its parent dies (``PR_SET_PDEATHSIG``);
    everywhere a daemon thread also checks every 0.2 s that the parent is still the
    one that started it (it runs as soon as the worker's Python code lets it: at the
    latest when the batch in hand is done).
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes
            import signal

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.2)
        if os.getppid() != parent:
            os._exit(1)


def _processes(
    text: str, source: str, todo: list[Batch], evaluator: Any, workers: int
) -> Iterator[tuple]:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))
    finished = False
    try:
        pending = set()
        it = iter(todo)
        window = 2 * workers
        for b in it:
            pending.add(pool.submit(_evaluate_batch, text, source, b, evaluator))
            if len(pending) >= window:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                try:
                    res = f.result()
                except BrokenProcessPool:
                    raise SweepAborted(
                        "a sweep worker process died (killed, or out of memory); the rows of "
                        "the batches that finished are kept: run the same sweep with --resume "
                        "(resume=True) to complete it"
                    ) from None
                yield res
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(pool.submit(_evaluate_batch, text, source, nxt, evaluator))
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # an error, a dead worker or an interrupt: stop the others now
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                with contextlib.suppress(Exception):
                    p.kill()
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(5)


def _import_dask() -> Any:
    try:
        import distributed
    except ImportError:
        raise ReceptanceError(
            "Dask is not installed: pip install 'dask[distributed]' (or the receptance "
            "extra 'dask') to run sweeps on a cluster or with dask_local"
        ) from None
    return distributed


def _check_reachable(scheduler: str) -> None:
    """A TCP scheduler address that cannot be resolved or refuses the connection is an
    error at once (Dask's client would retry it for its whole 30 s timeout)."""
    import socket
    from urllib.parse import urlsplit

    url = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    try:
        parts = urlsplit(url)
        host, port = parts.hostname, parts.port
    except ValueError as exc:  # a port that is not a number, or out of range
        raise ReceptanceError(f"cannot reach the Dask scheduler {scheduler}: {exc}; give "
                              "tcp://HOST:PORT") from None
    if parts.scheme != "tcp" or not host or port is None:
        return  # another transport, or Dask's default port: Dask judges it
    try:
        with socket.create_connection((host, port), timeout=5):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ReceptanceError(f"cannot reach the Dask scheduler {scheduler}: {why}; is it "
                              "running there? (dask scheduler prints its address)") from None


def _dask(
    text: str,
    source: str,
    todo: list[Batch],
    evaluator: Any,
    scheduler: str | None,
    dask_local: int | None,
) -> Iterator[tuple]:
    distributed = _import_dask()
    cluster = None
    if dask_local is not None:
        cluster = distributed.LocalCluster(
            n_workers=int(dask_local), threads_per_worker=1, processes=True,
            host="127.0.0.1", dashboard_address=None, silence_logs=40,
        )
        client = distributed.Client(cluster)
    else:
        _check_reachable(str(scheduler))
        try:
            client = distributed.Client(scheduler, timeout=30)
        except (OSError, ValueError, TypeError) as exc:
            raise ReceptanceError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    try:
        nworkers = max(1, len(client.scheduler_info().get("workers", {})))
        window = 2 * nworkers + 2
        it = iter(todo)
        ac = distributed.as_completed()
        for b in it:
            ac.add(client.submit(_evaluate_batch, text, source, b, evaluator, pure=False))
            if ac.count() >= window:
                break
        for fut in ac:
            res = fut.result()
            fut.release()
            yield res
            nxt = next(it, None)
            if nxt is not None:
                ac.add(client.submit(_evaluate_batch, text, source, nxt, evaluator, pure=False))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.bar = None
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(
            TextColumn("sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} scenarios/s"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            transient=True,
        )
        self.bar.start()
        self.task = self.bar.add_task("sweep", total=total, completed=done, rate="-")
        self.t0 = time.perf_counter()
        self.new = 0

    def advance(self, count: int) -> None:
        if self.bar is None:
            return
        self.new += count
        rate = self.new / max(time.perf_counter() - self.t0, 1e-9)
        self.bar.update(self.task, advance=count, rate=f"{rate:.1f}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


# --------------------------------------------------------------------------- run_sweep
def run_sweep(
    case: Case,
    grid: list[str] | tuple[str, ...] = (),
    random: list[str] | tuple[str, ...] = (),
    samples: int | None = None,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    out: str | Path = "sweep.csv",
    resume: bool = False,
    progress: bool = True,
    *,
    evaluator: Any = "simulate",
    batch_size: int | None = None,
) -> SweepResult:
    """Run a robustness sweep of ``case`` and stream the results to ``out``.

    Parameters
    ----------
    case : Case
    grid : list of str
        ``KEY=START:STOP:COUNT`` or ``KEY=V1,V2,...`` (Cartesian product, last fastest).
    random : list of str
        ``KEY=uniform(a,b)``, ``KEY=normal(mu,sigma)``, ``KEY=choice(a,b,...)``.
    samples : int, optional
        Random draws per grid point (needed with ``random``).
    seed : int
        Scenario ``i`` draws its random values (and, for a case with sensor noise, its
        noise seed) from ``(seed, i)``.
    workers : int
        Local worker processes (1: this process).
    scheduler : str, optional
        Address of a Dask scheduler (``"tcp://HOST:PORT"``).
    dask_local : int, optional
        Start a Dask ``LocalCluster`` with this many workers on 127.0.0.1.
    out : str or Path
        CSV file (one row per scenario, written as batches finish). With pyarrow
        installed a Parquet copy (``.parquet``) is written when the sweep completes.
    resume : bool
        Complete the sweep already in ``out`` (same case, specs, seed and batches).
    progress : bool
        Show a progress bar (scenarios per second, ETA).
    evaluator : {"simulate", "theory"} or evaluator object
        ``"simulate"``: the exact closed-loop simulation; ``"theory"``: stability of the
        linear loop from its multipliers (:mod:`receptance.studies.sweep.theory`).
    batch_size : int, optional
        Scenarios per batch (default: ``ceil(scenarios / 8)`` within
        ``[16, 256]``, fixed by the sweep itself, not by the runner).

    Returns
    -------
    SweepResult

    Raises
    ------
    CaseFileError
        Bad specs, a value some scenario cannot take (every scenario is checked before
        the first row is written), an unusable ``out``, or ``resume`` on a file written by
        a different sweep.
    SweepLocked
        Another process is writing ``out`` (the lock file ``out.lock``).
    SweepAborted
        A worker process died; the rows written so far are kept (``resume=True`` completes
        the sweep).
    """
    if not isinstance(case, Case):
        raise CaseFileError(f"run_sweep needs a Case (load_case(...)), got {type(case).__name__}")
    ev = get_evaluator(evaluator)
    _check_where(workers, scheduler, dask_local)
    plan = _plan(case, ev, grid, random, samples, seed, batch_size)
    _preflight(plan, case, ev)
    out = Path(out)
    if out.suffix == ".parquet":
        out = out.with_suffix(".csv")
    with _writable(out):  # is_dir/exists raise too (a name too long, a path under /proc)
        if out.is_dir():
            raise CaseFileError(f"cannot write the sweep file {out}: it is a folder")
        for up in out.parents:
            if up.exists():
                if not up.is_dir():
                    raise CaseFileError(f"cannot write the sweep file {out}: {up} is a file")
                break
    lock = _Lock(out)
    with _writable(out):
        out.parent.mkdir(parents=True, exist_ok=True)
        lock.acquire()
    try:
        dropped: dict[str, int] = {}
        with _writable(out):
            if resume and out.exists():
                done, dropped = _resume(out, plan)
            else:
                done = set()
                _start_file(out, plan, case.name)
        todo = [b for b in plan.batches if not set(b.ids) <= done]
        bar = _Progress(plan.n, len(done), progress)
        t0 = time.perf_counter()
        runner, where = _runner(plan, case.source, todo, ev, workers, scheduler, dask_local)
        try:
            new = _write_rows(out, plan, runner, done, bar)
        finally:
            bar.close()
        elapsed = time.perf_counter() - t0
        result = _result(case, plan, grid, out, ev, where, new, elapsed, resume)
        result.info["dropped_rows"] = dropped
        if len(result) == plan.n:
            _write_parquet(result.table, out.with_suffix(".parquet"))
    finally:
        lock.release()
    return result


@dataclass(frozen=True)
class _Plan:
    """What a sweep will run: its scenarios, batches, CSV columns and fingerprint."""

    scen: Scenarios
    text: str
    seed: int
    batches: list[Batch]
    columns: list[str]
    metric_cols: list[str]
    fingerprint: dict[str, Any]

    @property
    def n(self) -> int:
        return len(self.scen)


_SCHEDULER = re.compile(r"(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d+)")


def _check_scheduler(address: Any) -> None:
    """A Dask scheduler address: ``[PROTOCOL://]HOST:PORT`` with a port 1..65535."""
    form = ("give the scheduler as [tcp|tls|ws|wss|ucx://]HOST:PORT with a port from 1 to "
            "65535, e.g. tcp://10.0.0.5:8786")
    if not isinstance(address, str):
        raise CaseFileError(f"scheduler must be a string address; {form}")
    match = _SCHEDULER.fullmatch(address)
    if match is None:
        raise CaseFileError(f"scheduler {address!r} is not an address; {form}")
    if not 1 <= int(match.group(3)) <= 65535:
        raise CaseFileError(f"scheduler {address!r}: port {match.group(3)} is out of range; "
                            f"{form}")


def _check_where(workers: int, scheduler: str | None, dask_local: int | None) -> None:
    """Check the arguments that choose where the batches run."""
    if scheduler is not None and dask_local is not None:
        raise CaseFileError("give either scheduler (a running cluster) or dask_local, not both")
    if scheduler is not None:
        _check_scheduler(scheduler)
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise CaseFileError(f"workers must be a whole number >= 1, got {workers!r}")
    if dask_local is not None and (int(dask_local) != dask_local or dask_local < 1):
        raise CaseFileError(f"dask_local must be a whole number >= 1, got {dask_local!r}")
    cpus = os.cpu_count() or 1
    most = max(8, 4 * cpus)  # beyond this, processes only compete for the CPUs and memory
    for name, count in (("workers", workers), ("dask_local", dask_local)):
        if count is not None and count > most:
            raise CaseFileError(f"{name} = {count} processes on a machine of {cpus} CPUs; "
                                f"give at most {most} (more only compete for the CPUs)")


def _plan(
    case: Case,
    ev: Any,
    grid: list[str] | tuple[str, ...],
    random: list[str] | tuple[str, ...],
    samples: int | None,
    seed: int,
    batch_size: int | None,
) -> _Plan:
    """Scenarios, batches (every group's case validated), columns and the fingerprint."""
    scen = make_scenarios(case, grid, random, samples, seed)
    n = len(scen)
    if batch_size is None:
        batch_size = int(min(256, max(16, math.ceil(n / 8))))
    text = to_toml(case.raw)
    batch_keys = tuple(ev.batch_keys)
    batches = plan_batches(case, scen, batch_keys, int(batch_size))
    # validate every group's case (and the extreme per-scenario values) before starting
    for b in {b.group: b for b in batches}.values():
        _group_case(text, case.source, b.design)
    _check_extremes(case, text, scen, batch_keys)
    columns = ["scenario", "batch", *scen.keys]
    if scen.noise_seeds is not None:
        columns.append("noise_seed")
    metric_cols = list(ev.columns(case))
    columns += metric_cols
    fingerprint = {
        "format": _FORMAT,
        "case": hashlib.sha256(text.encode()).hexdigest(),
        "specs": scen.specs,
        "samples": scen.samples,
        "seed": int(seed),
        "scenarios": n,
        "batch_size": int(batch_size),
        "evaluator": repr(ev),
        "columns": columns,
    }
    return _Plan(scen, text, int(seed), batches, columns, metric_cols, fingerprint)


def _preflight(plan: _Plan, case: Case, ev: Any) -> None:
    """Check every scenario with the evaluator's ``check`` before the first row is written.

    One call per controller group with all of its scenarios (the design is built once per
    group); when it fails, a bisection finds the first failing scenario to name it.
    """
    check = getattr(ev, "check", None)
    if check is None:
        return
    groups: dict[int, list[Batch]] = {}
    for b in plan.batches:
        groups.setdefault(b.group, []).append(b)
    for batches in groups.values():
        gcase = _group_case(plan.text, case.source, batches[0].design)
        ids = [i for b in batches for i in b.ids]
        plant = {k: np.concatenate([b.plant[k] for b in batches]) for k in batches[0].plant}

        def ok(count: int, gcase: Case = gcase, plant: dict = plant) -> ReceptanceError | None:
            try:
                check(gcase, {k: v[:count] for k, v in plant.items()}, count)
            except ReceptanceError as err:
                return err
            return None

        first = ok(len(ids))
        if first is None:
            continue
        lo, hi = 0, len(ids)  # the prefix of length hi fails; find the shortest
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid) is None:
                lo = mid
            else:
                hi = mid
        bad = ok(hi) or first
        sid = ids[hi - 1]
        values = ", ".join(f"{k} = {_fmt(v)}" for k, v in plan.scen.overrides(sid).items())
        raise type(bad)(f"sweep scenario {sid} ({values}): {bad}") from None


@contextlib.contextmanager
def _writable(out: Path) -> Iterator[None]:
    """Turn an OS error on the sweep file (or its folder) into a one-line CaseFileError."""
    try:
        yield
    except OSError as exc:
        raise CaseFileError(
            f"cannot write the sweep file {out}: {exc.strerror or exc}"
            + (f" ({exc.filename})" if exc.filename and str(exc.filename) != str(out) else "")
        ) from None


class _Lock:
    """An exclusive lock on a sweep file: ``OUT.lock`` beside it, holding the writer's pid.

    Where ``fcntl`` exists the file is locked with ``flock``: the kernel releases the lock
    when its holder dies, however it dies, so a lock left by ``kill -9`` is simply taken.
    Elsewhere the lock file is created with ``O_EXCL`` and one whose pid no longer runs
    (on this host) is taken over. A second writer gets :class:`SweepLocked`.
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.path = out.with_name(out.name + ".lock")
        self.fd: int | None = None

    def _busy(self) -> SweepLocked:
        try:
            holder = self.path.read_text().split()
        except OSError:
            holder = []
        who = f"process {holder[0]}" if holder else "another process"
        if len(holder) > 1:
            who += f" on {holder[1]}"
        return SweepLocked(
            f"{self.out} is being written by another sweep ({who}, lock {self.path.name}); "
            "wait for it to finish or choose another --out"
        )

    def acquire(self) -> None:
        """Take the lock, or raise :class:`SweepLocked` naming its holder."""
        me = f"{os.getpid()} {socket.gethostname()}\n".encode()
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            self._enter_excl(me)
            return
        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise self._busy() from None
            try:  # the holder before us may have removed the file it locked: start again
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, me)
                self.fd = fd
                return
            os.close(fd)
        raise self._busy()  # pragma: no cover

    def _enter_excl(self, me: bytes) -> None:  # pragma: no cover - not POSIX
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self.path.read_text().split() if self.path.exists() else []
                if holder and holder[1:2] == [socket.gethostname()] and not _alive(int(holder[0])):
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()  # stale: its writer is gone
                    continue
                raise self._busy() from None
            os.write(fd, me)
            os.close(fd)
            return
        raise self._busy()

    def release(self) -> None:
        """Give the lock back (the lock file is removed)."""
        if self.fd is None:  # pragma: no cover - not POSIX
            with contextlib.suppress(OSError):
                self.path.unlink()
            return
        with contextlib.suppress(OSError):
            self.path.unlink()  # while still holding it; the next writer checks the inode
        os.close(self.fd)
        self.fd = None


def _alive(pid: int) -> bool:  # pragma: no cover - not POSIX
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _resume(out: Path, plan: _Plan) -> tuple[set[int], dict[str, int]]:
    """Check that ``out`` holds this sweep and keep only the rows that belong to it.

    Every row is checked against the plan: its scenario id is one of the sweep's, its
    batch and swept values are those of that scenario, its metrics are numbers (``0``/``1``
    for flags) and the line is complete. Rows that fail (garbage, a torn or partial line,
    a foreign scenario id or values of another sweep) and repeated ids are dropped: the
    file is rewritten with the rows kept (atomically), the dropped lines are appended to
    ``OUT.rejected`` and one line is logged. A repeated id whose rows differ is dropped
    altogether (the scenario is computed again).

    Returns
    -------
    done : set of int
        Scenario ids kept.
    dropped : dict
        Reason -> number of lines dropped.
    """
    meta_file = _meta_path(out)
    try:
        meta = json.loads(meta_file.read_text()) if meta_file.exists() else None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CaseFileError(
            f"cannot read {meta_file} ({exc}); run without resume to start again"
        ) from None
    if not isinstance(meta, dict) or meta.get("fingerprint") != plan.fingerprint:
        raise CaseFileError(
            f"{out} was written by a different sweep (case, specs, seed, batch size or "
            "evaluator differ); run without resume to start again, or with the same "
            "arguments to complete it"
        )
    data = out.read_bytes()
    if not data.strip():  # interrupted before the header was written
        _start_file(out, plan, str(meta.get("case_name", "")))
        return set(), {}
    header, kept, rejected, dropped = _scan(data, plan)
    if header != plan.columns:
        raise CaseFileError(f"{out}: unexpected columns; run without resume to start again")
    if rejected:
        with open(out.with_name(out.name + ".rejected"), "ab") as fh:
            fh.write(b"".join(line if line.endswith(b"\n") else line + b"\n"
                              for line in rejected))
        tmp = out.with_name(out.name + f".tmp{os.getpid()}")
        with open(tmp, "wb") as fh:
            fh.write(data[: data.index(b"\n") + 1])
            fh.write(b"".join(raw for _, raw in kept))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, out)
        what = ", ".join(f"{v} {k}" for k, v in dropped.items())
        _LOG.warning(
            "resume: dropped %d line(s) of %s that do not belong to this sweep (%s); kept "
            "%d, the rest is computed again; the dropped lines are in %s.rejected",
            len(rejected), out, what, len(kept), out.name,
        )
    return {sid for sid, _ in kept}, dropped


_FLAGS = ("stable", "bounded", "diverged")


def _expected_prefix(plan: _Plan, sid: int, batch_of: dict[int, int]) -> list[str]:
    scen = plan.scen
    o = scen.overrides(sid)
    row = [sid, batch_of[sid], *(o[k] for k in scen.keys)]
    if scen.noise_seeds is not None:
        row.append(scen.noise_seeds[sid])
    return [_fmt(v) for v in row]


def _row_ok(fields: list[str], plan: _Plan, batch_of: dict[int, int]) -> str | None:
    """Why the row does not belong to the plan (None: it does)."""
    if len(fields) != len(plan.columns):
        return "garbage"
    try:
        sid = int(fields[0])
    except ValueError:
        return "garbage"
    if fields[0] != str(sid) or not 0 <= sid < plan.n:
        return "foreign"
    prefix = _expected_prefix(plan, sid, batch_of)
    if fields[: len(prefix)] != prefix:
        return "foreign"
    for name, v in zip(plan.metric_cols, fields[len(prefix):], strict=True):
        if name in _FLAGS:
            if v not in ("0", "1"):
                return "garbage"
            continue
        try:
            float(v)
        except ValueError:
            return "garbage"
    return None


def _scan(
    data: bytes, plan: _Plan
) -> tuple[list[str], list[tuple[int, bytes]], list[bytes], dict[str, int]]:
    """Split a sweep file into its header, the rows that belong to ``plan`` and the rest."""
    lines = data.splitlines(keepends=True)
    head = lines[0] if lines else b""
    try:
        header = next(csv.reader([head.decode("utf-8")]), []) if head.endswith(b"\n") else []
    except (UnicodeDecodeError, csv.Error):
        header = []
    batch_of = {i: b.index for b in plan.batches for i in b.ids}
    first: dict[int, int] = {}
    kept: list[tuple[int, bytes] | None] = []
    rejected: list[bytes] = []
    dropped: dict[str, int] = {}

    def drop(raw: bytes, why: str) -> None:
        rejected.append(raw)
        dropped[why] = dropped.get(why, 0) + 1

    for raw in lines[1:]:
        if not raw.endswith(b"\n"):
            drop(raw, "torn")
            continue
        try:
            fields = next(csv.reader([raw.decode("utf-8")]), [])
        except (UnicodeDecodeError, csv.Error):
            drop(raw, "garbage")
            continue
        if not fields:
            if raw.strip():
                drop(raw, "garbage")
            continue
        why = _row_ok(fields, plan, batch_of)
        if why is not None:
            drop(raw, why)
            continue
        sid = int(fields[0])
        if sid in first:
            j = first[sid]
            prev = kept[j]
            if prev is not None and prev[1] != raw:  # two different answers: keep neither
                kept[j] = None
                drop(prev[1], "conflicting")
                drop(raw, "conflicting")
            else:
                drop(raw, "duplicated" if prev is not None else "conflicting")
            continue
        first[sid] = len(kept)
        kept.append((sid, raw))
    return header, [k for k in kept if k is not None], rejected, dropped


def _start_file(out: Path, plan: _Plan, case_name: str) -> None:
    """A new CSV with its header, and the metadata file that lets it be resumed."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(FileNotFoundError):
        out.with_suffix(".parquet").unlink()  # the copy of an earlier sweep
    _meta_path(out).write_text(json.dumps(
        {"fingerprint": plan.fingerprint, "case_name": case_name,
         "grid_shape": list(plan.scen.grid_shape)}, indent=1))
    with open(out, "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow(plan.columns)


def _runner(
    plan: _Plan,
    source: str,
    todo: list[Batch],
    ev: Any,
    workers: int,
    scheduler: str | None,
    dask_local: int | None,
) -> tuple[Iterator[tuple], str]:
    """The (lazy) results of ``todo`` on Dask, local processes or here; where they run."""
    if scheduler is not None or dask_local is not None:
        runner = _dask(plan.text, source, todo, ev, scheduler, dask_local)
        return runner, f"dask {scheduler or f'LocalCluster({dask_local})'}"
    if workers > 1:
        return _processes(plan.text, source, todo, ev, int(workers)), f"{workers} processes"
    return _serial(plan.text, source, todo, ev), "this process"


def _write_rows(
    out: Path, plan: _Plan, runner: Iterator[tuple], done: set[int], bar: _Progress
) -> int:
    """Append one CSV row per new scenario as batches arrive (adds them to ``done``).

    Returns
    -------
    int
        Scenarios written.
    """
    scen = plan.scen
    by_index = {b.index: b for b in plan.batches}
    new = 0
    with open(out, "a", newline="", encoding="utf-8") as fh:
        for index, metrics in runner:
            b = by_index[index]
            buf = io.StringIO()
            w = csv.writer(buf)
            for j, sid in enumerate(b.ids):
                if sid in done:
                    continue
                o = scen.overrides(sid)
                row = [sid, b.index, *(o[k] for k in scen.keys)]
                if scen.noise_seeds is not None:
                    row.append(scen.noise_seeds[sid])
                row += [metrics[c][j] for c in plan.metric_cols]
                w.writerow([_fmt(v) for v in row])
                done.add(sid)
                new += 1
            fh.write(buf.getvalue())
            fh.flush()
            bar.advance(len(b.ids))
    return new


def _result(
    case: Case,
    plan: _Plan,
    grid: list[str] | tuple[str, ...],
    out: Path,
    ev: Any,
    where: str,
    new: int,
    elapsed: float,
    resume: bool,
) -> SweepResult:
    """The sweep as read back from ``out``, with its grid and run information."""
    scen = plan.scen
    grid_values = {}
    for g in grid:
        key = g.split("=", 1)[0].strip()
        grid_values[key] = sorted(set(scen.values[key]), key=scen.values[key].index)
    header, kept, _, _ = _scan(out.read_bytes(), plan)
    rows = [next(csv.reader([raw.decode("utf-8")])) for _, raw in kept]
    return SweepResult(
        table=_columns(rows, plan.columns),
        keys=list(scen.keys),
        grid_shape=scen.grid_shape,
        grid_values=grid_values,
        samples=scen.samples,
        case_name=case.name,
        out=out,
        info={
            "seed": plan.seed,
            "specs": scen.specs,
            "evaluator": ev.name,
            "runner": where,
            "batches": len(plan.batches),
            "groups": len({b.group for b in plan.batches}),
            "new_scenarios": new,
            "resumed_scenarios": plan.n - new if resume else 0,
            "elapsed_s": elapsed,
            "scenarios_per_s": new / elapsed if elapsed > 0 else None,
        },
    )


def _check_extremes(case: Case, text: str, scen: Scenarios, batch_keys: tuple[str, ...]) -> None:
    """Validate the smallest and largest value of each per-scenario key against the schema."""
    for key in scen.keys:
        if key not in batch_keys:
            continue
        vals = scen.values[key]
        if not vals or not isinstance(vals[0], (int, float)):
            continue
        for v in (min(vals), max(vals)):
            item = f"{key}={toml_value(_expanded(case, key, v))}"
            try:
                parse_case(text, case.source, [item])
            except CaseFileError as exc:
                raise CaseFileError(f"sweep value {key} = {v!r}: {exc}") from None


def _write_parquet(table: dict[str, np.ndarray], path: Path) -> Path | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = {k: (v.astype(str) if v.dtype == object else v) for k, v in table.items()}
    pq.write_table(pa.table(cols), str(path))
    return path

