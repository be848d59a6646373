"""Sweep throughput: 1,000 Test case I scenarios (300 s each), 1 and 2 workers, Dask overhead.

Run: ``python benchmarks/bench_sweep.py [--scenarios 1000] [--no-dask]``. Prints scenarios per
second for this process, 2 local processes and a 2-worker Dask LocalCluster, and the ratios,
all measured in this one run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from receptance.studies.cases import load_case
from receptance.studies.sweep.run import run_sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=250)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    case = load_case("case1")
    spec = ["plant.dead_zone.right=uniform(0.2,1.5)"]
    runs = [("1 worker", {"workers": 1}), ("2 processes", {"workers": 2})]
    if not args.no_dask:
        runs.append(("dask LocalCluster(2)", {"dask_local": 2}))
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in runs:
            t0 = time.perf_counter()
            r = run_sweep(case, random=spec, samples=args.scenarios, seed=7,
                          out=Path(tmp) / f"{name[:4]}.csv", progress=False,
                          batch_size=args.batch_size, **kw)
            wall = time.perf_counter() - t0
            rates[name] = len(r) / wall
            print(f"{name:22s} {len(r)} scenarios in {wall:6.2f} s  "
                  f"{rates[name]:7.1f} scenarios/s  (stable {r.summary()['stable']})")
    base = rates["1 worker"]
    print(f"speed-up of 2 processes over 1: {rates['2 processes'] / base:.2f}x")
    if "dask LocalCluster(2)" in rates:
        print(f"dask / processes time ratio: "
              f"{rates['2 processes'] / rates['dask LocalCluster(2)']:.2f}")


if __name__ == "__main__":
    main()
