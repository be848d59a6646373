"""Where a user waits (not tests): ``python3 benchmarks/bench_wait.py [--cold] [--skip-run]``.

Each line is measured side by side in this run, on this machine, with the load average
printed first (other processes share the CPUs; the wall times scale with the load, the
ratios and the CPU seconds much less):

1. ``receptance run`` (all four cases, a fresh process each, compiled loops cached on disk):
   every figure drawn (``RECEPTANCE_REDRAW=1``) in this process after each study
   (``RECEPTANCE_FIGURE_WORKERS=1``, as before) against by worker processes while the next
   studies simulate (default); then the same run again into the same folder (figures drawn
   from the same input are kept: how many were kept is printed; a source file of the
   package edited in between draws them all again); and ``--quick``, the same two ways.
2. ``receptance simulate case1``, a fresh process, loops cached.
3. ``delayed_loop_roots`` of the four cases (6 rightmost roots): the collocation in levels
   (default) against the single largest collocation it replaced (``nodes=`` that count),
   best of 3, and the largest difference between their roots.
4. A study's PNG files: ``savefig`` (a layout pass, then the pixels: two draws) against
   ``plots.study.save_figure`` (one draw), on the figures of case1's first four studies.
5. ``--cold``: ``receptance simulate case1`` and ``receptance run --quick`` with the kernel
   cache and numba's cache pointed at empty folders (a fresh installation).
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


def _cli(args: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, children) of ``receptance ARGS`` in a fresh
    process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "receptance", *args], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _line(what: str, wall: float, cpu: float, extra: str = "") -> None:
    print(f"  {what:<58} {wall:7.2f} s wall {cpu:7.2f} s CPU{extra}")


def _kept(folder: Path, before: dict[Path, int]) -> str:
    now = {p: p.stat().st_mtime_ns for p in folder.rglob("*.png")}
    return f"   kept {sum(before.get(p) == t for p, t in now.items())}/{len(now)} PNG files"


def _stamps(folder: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*.png")}


def bench_run(tmp: Path) -> None:
    print("1. receptance run (4 cases, loops cached)")
    _cli(["run", "--quick", "--out", str(tmp / "warmup")])  # the loops on disk
    redraw = {"RECEPTANCE_REDRAW": "1"}
    one = _cli(["run", "--out", str(tmp / "one")], {**redraw, "RECEPTANCE_FIGURE_WORKERS": "1"})
    _line("every figure drawn after each study, in-process (before)", *one)
    pool = _cli(["run", "--out", str(tmp / "pool")], redraw)
    _line("every figure drawn by worker processes (now)", *pool, f"   {one[0] / pool[0]:.2f}x")
    before = _stamps(tmp / "pool")
    again = _cli(["run", "--out", str(tmp / "pool")])
    _line("the same run again, same folder (now)", *again, _kept(tmp / "pool", before))
    _line("--quick, every figure drawn (now)",
          *_cli(["run", "--quick", "--out", str(tmp / "quick")], redraw))
    before = _stamps(tmp / "quick")
    again = _cli(["run", "--quick", "--out", str(tmp / "quick")])
    _line("--quick again, same folder (now)", *again, _kept(tmp / "quick", before))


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
    print("5. fresh installation: empty kernel and numba caches")
    for what, args in (("simulate case1", ["simulate", "case1"]),
                       ("run --quick", ["run", "--quick", "--out", str(tmp / "cold")])):
        cache = Path(tempfile.mkdtemp(dir=tmp))
        env = {"RECEPTANCE_KERNEL_CACHE": str(cache / "kernels"),
               "NUMBA_CACHE_DIR": str(cache / "numba")}
        _line(f"{what}, empty caches", *_cli(args, env))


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
