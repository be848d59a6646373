"""Benchmarks of the closed loop (not tests): ``python3 benchmarks/run.py [--quick]``.

1. Test case I full scheme, 300 s at h = 0.01: our engine against the same loop written as
   a python-control discrete-time ``nlsys`` (plant ZOH step + input delay as a shift
   register in the nlsys state; the controller is the same Controller object, called in
   the update function). The trajectories are compared first (must agree to 1e-9), then the
   wall-time ratio is printed.
2. 1,000 Test case I scenarios (random break points and model errors) in one batch:
   scenario-steps per second.
3. Controller.step latency for Test case III (Ts = 1 ms): median and 99th percentile, numpy
   and compiled paths.

All figures are measured in the same run on the same machine.
"""

from __future__ import annotations

import argparse
import os
import time

# small matrices: multi-threaded BLAS only adds contention (measured 300x slower expm
# on a loaded 2-core machine); set before numpy is imported
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from receptance.build import build_controller, build_plant, simulate_case  # noqa: E402
from receptance.cases import load_case  # noqa: E402


def bench_python_control(t_final: float) -> None:
    import control

    case = load_case("case1")
    s = case["simulation"]
    h = float(s["step"])
    plant = build_plant(case)
    Ad, Bd = plant.zoh(h, 1)
    Ad, Bu = Ad[0], Bd[0][:, :1]
    D = int(round(case.delay / h))
    right = plant.right[0]
    left = plant.left[0]
    c_steps = int(round(build_controller(case).dt / h))

    t0 = time.perf_counter()
    ours = simulate_case(case, t_final=t_final, record_every=h)
    t_ours = time.perf_counter() - t0

    ctl = build_controller(case)
    ctl.reset(1)
    n = 2
    held = {"u": np.zeros(1)}

    def updfcn(t, x, u, params):
        k = int(round(t / h))
        xi = x[:4]
        line = x[4:]
        if k % c_steps == 0:
            held["u"] = ctl.step(xi[None, :n], xi[None, n:])[0].copy()
        ubar = held["u"] - np.clip(held["u"], -left, right)
        applied = line[-1:] if D else ubar
        xi_new = Ad @ xi + Bu @ applied
        line_new = np.concatenate([ubar, line[:-1]]) if D else line
        return np.concatenate([xi_new, line_new])

    sys_ = control.nlsys(updfcn, None, inputs=0, states=4 + D, outputs=4 + D, dt=h,
                         name="case1_loop")
    T = np.arange(int(round(t_final / h)) + 1) * h
    x0 = np.concatenate([s["x0"], s["xdot0"], np.zeros(D)])
    t0 = time.perf_counter()
    resp = control.input_output_response(sys_, T, 0, x0)
    t_pc = time.perf_counter() - t0
    X = resp.states[:2].T
    err = float(np.max(np.abs(X - ours.x[:, 0, :])))
    print(f"[1] Test case I, {t_final:g} s at h = {h}: trajectories agree to {err:.2e} "
          f"({'OK' if err <= 1e-9 else 'MISMATCH'})")
    print(f"    ours {t_ours:.3f} s, python-control nlsys {t_pc:.3f} s, "
          f"ratio {t_pc / t_ours:.1f}x")


def bench_batch(scenarios: int, t_final: float) -> None:
    rng = np.random.default_rng(0)
    case = load_case("case1")
    h = float(case["simulation"]["step"])
    over = {
        "plant.dead_zone.right": rng.uniform(0.5, 1.3, (scenarios, 1)),
        "plant.dead_zone.left": rng.uniform(0.4, 1.1, (scenarios, 1)),
        "simulation.model_error.alpha_M": rng.uniform(-0.05, 0.05, scenarios),
        "simulation.model_error.alpha_C": rng.uniform(-0.05, 0.05, scenarios),
        "simulation.model_error.alpha_K": rng.uniform(-0.05, 0.05, scenarios),
    }
    t0 = time.perf_counter()
    r = simulate_case(case, batch_overrides=over, t_final=t_final)
    dt = time.perf_counter() - t0
    steps = int(round(t_final / h))
    print(f"[2] {scenarios} Test case I scenarios x {steps} steps: {dt:.2f} s, "
          f"{scenarios * steps / dt:.3g} scenario-steps/s "
          f"({int(r.diverged.sum())} diverged)")


def bench_latency(calls: int) -> None:
    case = load_case("case3")
    x = np.array([[0.1, 0.0]])
    xd = np.zeros((1, 2))
    for compiled in (False, True):
        ctl = build_controller(case, compiled=compiled)
        ctl.reset(1)
        for _ in range(200):
            ctl.step(x, xd)
        ctl.reset(1)
        ts = np.empty(calls)
        for k in range(calls):
            t0 = time.perf_counter_ns()
            ctl.step(x, xd)
            ts[k] = time.perf_counter_ns() - t0
        ts /= 1e3
        print(f"[3] Controller.step, Test case III (Ts = 1 ms), compiled={compiled}: "
              f"median {np.median(ts):.1f} us, p99 {np.percentile(ts, 99):.1f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizons")
    args = ap.parse_args()
    bench_python_control(30.0 if args.quick else 300.0)
    bench_batch(1000, 10.0 if args.quick else 300.0)
    bench_latency(5000 if args.quick else 20000)


if __name__ == "__main__":
    main()
