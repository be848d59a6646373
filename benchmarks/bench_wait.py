"""Where a user waits (not tests): ``python3 benchmarks/bench_wait.py [--cold] [--skip-run]``.

Each line is measured side by side in this run, on this machine, with the load average
printed first (other processes share the CPUs; the wall times scale with the load, the
ratios and the CPU seconds much less):

1. ``receptance run`` and ``--quick`` (all four cases, a fresh process each, compiled
   loops cached on disk): every figure drawn (``RECEPTANCE_REDRAW=1``, the figure store
   off) in this process after each study (``RECEPTANCE_FIGURE_WORKERS=1``, as before) and
   by worker processes while the next studies simulate; the same run again into the same
   folder (figures drawn from the same input are kept: how many is printed); and into a new
   folder, the figures copied from the figure store (``receptance.plots.store``).
2. ``receptance simulate case1``, a fresh process, loops cached.
3. ``delayed_loop_roots`` of the four cases (6 rightmost roots): the collocation in levels
   (default) against the single largest collocation it replaced (``nodes=`` that count),
   best of 3, and the largest difference between their roots.
4. A study's PNG files: ``savefig`` (a layout pass, then the pixels: two draws) against
   ``plots.study.save_figure`` (one draw), on the figures of case1's first four studies.
5. ``--cold``: ``receptance simulate case1``, ``run --quick`` and ``run`` with the kernel
   cache, numba's cache and the figure store pointed at empty folders (a fresh
   installation): each structure compiled in the run that first needs it
   (``RECEPTANCE_BACKGROUND_COMPILE=0``, as before) against interpreted while a background
   process compiles it (now; how long that process went on after the command is printed).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402


def _env(extra: dict[str, str | None] | None) -> dict[str, str]:
    """This process's environment with ``extra`` (a ``None`` value removes the variable).

    ``PYTHONDONTWRITEBYTECODE`` is removed: an installation from a wheel has its bytecode
    compiled, and a machine that forbids writing it (this VM sets it) compiles every
    module of the package from source in every command (0.25 s of each).
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    for k, v in (extra or {}).items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def _cli(args: list[str], env: dict[str, str | None] | None = None) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, children) of ``receptance ARGS`` in a fresh
    process (a background compiler it starts is not counted)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "receptance", *args], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(env))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _line(what: str, wall: float, cpu: float, extra: str = "") -> None:
    print(f"  {what:<60} {wall:7.2f} s wall {cpu:7.2f} s CPU{extra}")


def _kept(folder: Path, before: dict[Path, int]) -> str:
    now = {p: p.stat().st_mtime_ns for p in folder.rglob("*.png")}
    return f"   kept {sum(before.get(p) == t for p, t in now.items())}/{len(now)} PNG files"


def _stamps(folder: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*.png")}


def bench_run(tmp: Path) -> None:
    print("1. receptance run (4 cases, loops cached)")
    store = {"RECEPTANCE_FIGURE_CACHE": str(tmp / "store")}
    off = {"RECEPTANCE_FIGURE_CACHE": "off", "RECEPTANCE_REDRAW": "1"}  # every figure drawn
    for quick in ([], ["--quick"]):  # the loops on disk, the figures in the store
        _cli(["run", *quick, "--out", str(tmp / f"warmup{len(quick)}")], store)
    for quick in ([], ["--quick"]):
        name = " ".join(["run", *quick])
        one = _cli(["run", *quick, "--out", str(tmp / "one")],
                   {**off, "RECEPTANCE_FIGURE_WORKERS": "1"})
        _line(f"{name}: every figure drawn, in-process (before)", *one)
        pool = _cli(["run", *quick, "--out", str(tmp / "pool")], off)
        _line(f"{name}: every figure drawn, worker processes", *pool,
              f"   {one[0] / pool[0]:.2f}x")
        before = _stamps(tmp / "pool")
        again = _cli(["run", *quick, "--out", str(tmp / "pool")], store)
        _line(f"{name}: again into the same folder", *again, _kept(tmp / "pool", before))
        new = _cli(["run", *quick, "--out", str(tmp / f"new{len(quick)}")], store)
        _line(f"{name}: a new folder, figures from the store (now)", *new,
              f"   {one[0] / new[0]:.2f}x")


def bench_simulate() -> None:
    print("2. receptance simulate case1 (loops cached)")
    _cli(["simulate", "case1"])
    _line("simulate case1", *_cli(["simulate", "case1"]))


def bench_roots() -> None:
    from receptance.control.roots import _freq_scale, delayed_loop_roots
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_gains

    print("3. delayed_loop_roots, four cases, 6 roots (best of 3)")
    jobs = []
    for name in ("case1", "case2", "case3", "case4"):
        case = load_case(name)
        system, d = case.controller_model, design_gains(case)
        top = int(min(120, max(30, 12 * case.delay * _freq_scale(system))))
        jobs.append((system, d.F, d.G, case.delay, top))

    def timed(full: bool) -> tuple[float, list]:
        best, out = np.inf, []
        for _ in range(3):
            t0 = time.perf_counter()
            out = [delayed_loop_roots(s, F, G, tau, count=6, nodes=top if full else None)
                   for s, F, G, tau, top in jobs]
            best = min(best, time.perf_counter() - t0)
        return best, out

    t_full, full = timed(True)
    t_lvl, lvl = timed(False)
    diff = max(abs(a.s - b.s) / max(1.0, abs(b.s))
               for fa, fb in zip(lvl, full, strict=True) for a, b in zip(fa, fb, strict=True))
    print(f"  largest collocation alone (before) {t_full * 1e3:8.1f} ms; levels (now) "
          f"{t_lvl * 1e3:8.1f} ms: {t_full / t_lvl:.1f}x; largest relative root difference "
          f"{diff:.1e}")


def bench_png(tmp: Path) -> None:
    from receptance import pipeline
    from receptance.plots import study as ps
    from receptance.studies.catalogue import as_case, studies_for
    from receptance.studies.runner import run_study

    print("4. PNG files of case1's first four studies (best of 2)")
    case = as_case("case1")
    results = [run_study(case, st.name) for st in studies_for(case)[:4]]
    real = ps._write_png

    def two_draws(fig, path, dpi):  # what save_figure did before
        fig.savefig(path, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})

    def timed(write, where: str) -> float:
        best = np.inf
        ps._write_png = write
        try:
            for _ in range(2):
                t0 = time.perf_counter()
                for r in results:
                    pipeline.draw_study(case, r, tmp / where)
                best = min(best, time.perf_counter() - t0)
        finally:
            ps._write_png = real
        return best

    os.environ["RECEPTANCE_REDRAW"] = "1"  # every time: the writers are timed
    try:
        before, now = timed(two_draws, "two"), timed(real, "one")
    finally:
        del os.environ["RECEPTANCE_REDRAW"]
    same = all(np.array_equal(_png(p), _png(tmp / "one" / p.name))
               for p in sorted((tmp / "two").glob("*.png")))
    print(f"  savefig, two draws (before) {before:6.2f} s; one draw (now) {now:6.2f} s: "
          f"{before / now:.2f}x; same pixels: {same}")


def _png(path: Path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(path)


def bench_cold(tmp: Path) -> None:
    print("5. fresh installation: empty kernel, numba and figure caches")
    for what, args in (("simulate case1", ["simulate", "case1"]),
                       ("run --quick", ["run", "--quick", "--out", str(tmp / "cold")]),
                       ("run", ["run", "--out", str(tmp / "cold")])):
        for background, label in (("0", "compiled in the run (before)"),
                                  ("1", "interpreted, compiled in the background (now)")):
            cache = Path(tempfile.mkdtemp(dir=tmp))
            env = {"RECEPTANCE_KERNEL_CACHE": str(cache / "kernels"),
                   "NUMBA_CACHE_DIR": str(cache / "numba"),
                   "RECEPTANCE_FIGURE_CACHE": str(cache / "figures"),
                   "RECEPTANCE_BACKGROUND_COMPILE": background}
            _line(f"{what}, {label}", *_cli(args, env), _after(cache / "kernels"))


def _after(kernels: Path) -> str:
    """How long the background compiler went on after the command (the next run's loops)."""
    t0 = time.perf_counter()
    lock = kernels / ".pending" / ".lock"
    if not lock.exists():
        return ""
    import fcntl

    with open(lock) as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # the compiler holds it until it is done
    return f"   (compiler: {time.perf_counter() - t0:.1f} s more)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="also time a fresh installation")
    ap.add_argument("--skip-run", action="store_true", help="leave out receptance run")
    args = ap.parse_args()
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs "
          f"({len(os.sched_getaffinity(0))} usable)")
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        if not args.skip_run:
            bench_run(tmp)
        bench_simulate()
        bench_roots()
        bench_png(tmp)
        if args.cold:
            bench_cold(tmp)
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
