"""Benchmark (not a test) of the exported C controller: ``python3 benchmarks/bench_export.py``.

For each test case: ns per ``ctrl_step`` of the exported C (compiled with
``cc -std=c99 -O2 -ffp-contract=off``, timed in C over 2e6 calls on 64 stored
measurements), beside ``Controller.step`` (compiled, called from Python: median) and the
compiled simulation loop's cost per base step (Test case horizon, batch of one, the whole
simulate call: plant and setup included). All in one run on the same machine.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from receptance.control.export import CC_FLAGS, header_sizes  # noqa: E402
from receptance.simulation.simulate import simulate  # noqa: E402
from receptance.studies.build import build_controller, build_plant, export_case  # noqa: E402
from receptance.studies.cases import load_case  # noqa: E402

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "ctrl.h"
static double X[64][CTRL_N], XD[64][CTRL_N], UB[64][CTRL_M];
int main(void)
{
    static ctrl_t c;
    double u[CTRL_M], sink = 0;
    long i, j, calls = 2000000;
    struct timespec a, b;
    unsigned long r = 12345;
    for (i = 0; i < 64; i++) {
        for (j = 0; j < CTRL_N; j++) {
            r = r * 6364136223846793005UL + 1442695040888963407UL;
            X[i][j] = 1e-2 * ((double)(r >> 11) / 9007199254740992.0 - 0.5);
            XD[i][j] = 0.5 * X[i][j];
        }
        for (j = 0; j < CTRL_M; j++) UB[i][j] = 0.0;
    }
    ctrl_init(&c);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < calls; i++) {
        ctrl_step_measured(&c, X[i & 63], XD[i & 63], UB[i & 63], u);
        sink += u[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.1f %g\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / calls, sink);
    return 0;
}
"""


def bench_case(name: str) -> None:
    case = load_case(name)
    s = case.simulation
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        paths = export_case(case, d, "c")
        (d / "bench.c").write_text(HARNESS)
        subprocess.run(["cc", *CC_FLAGS, "ctrl.c", "bench.c", "-o", "bench"], cwd=d,
                       check=True)
        ns = float(subprocess.run([str(d / "bench")], capture_output=True, text=True,
                                  check=True).stdout.split()[0])
        state_bytes = header_sizes(paths[0])["state_bytes"]
    ctl = build_controller(case)
    ctl.reset(1)
    x, xd = np.full((1, case.n), 1e-3), np.zeros((1, case.n))
    for _ in range(500):
        ctl.step(x, xd)
    ts = np.empty(20000)
    for k in range(ts.size):
        t0 = time.perf_counter_ns()
        ctl.step(x, xd)
        ts[k] = time.perf_counter_ns() - t0
    plant = build_plant(case)
    kw = dict(t_final=s.t_final, h=s.step, x0=s.x0, xdot0=s.xdot0)
    simulate(plant, build_controller(case), engine="compiled", **{**kw, "t_final": 1.0})
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        simulate(plant, build_controller(case), engine="compiled", **kw)
        best = min(best, time.perf_counter() - t0)
    steps = int(round(s.t_final / s.step))
    print(f"{name}: exported C ctrl_step {ns:.0f} ns (state {state_bytes} bytes); "
          f"Controller.step median {np.median(ts) / 1e3:.2f} us; compiled loop "
          f"{best / steps * 1e9:.0f} ns per base step ({steps} steps; plant and setup included)")


def main() -> None:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs")
    for name in ("case1", "case2", "case3", "case4"):
        bench_case(name)


if __name__ == "__main__":
    main()
