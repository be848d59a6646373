"""Benchmarks of the closed loop (not tests): ``python3 benchmarks/run.py [--quick]``.

1. Test case I full scheme (continuous FSP at h = 0.01 s, UIO at Ts = 0.1 s, delay 5 s,
   anti-chattering inverse), 300 s: :func:`receptance.simulation.simulate.simulate` (default
   engine, after the loop of this structure was compiled once) against the same
   loop written as a python-control discrete-time ``nlsys``. The nlsys is an independent,
   plain numpy implementation of the equations (plant ZOH step; input delay as a shift
   register in the nlsys state; FSP model, delay line and filter; UIO with its v history;
   feedback; smooth inverse; true dead zone), built from the design matrices only (it
   does not call our runtime objects). The trajectories are compared first (must agree
   to 1e-9), then the wall-time ratio is printed. Both sides get prebuilt objects; ours
   is timed after warm-up runs (numba compilation is cached on disk, its one-off cost
   is printed separately). The interpreted rendering (``engine="numpy"``) is timed once.
2. 1,000 Test case I scenarios (random true break points and model errors on M, C, K) in
   one batch, 300 s: scenario-steps per second (recording every 1 s), default engine (the
   loop with 4 scenarios side by side), best of 3.
3. ``Controller.step`` latency for Test case III (Ts = 1 ms): median and 99th percentile,
   for the compiled controller (the ``Controller`` default: the controller's equations
   rendered for numba) and ``compiled=False`` (the block objects' own numpy steps).

All figures are measured in the same run on the same machine; the load average is
printed first (other processes share the CPUs).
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

from receptance.simulation.simulate import simulate  # noqa: E402
from receptance.studies.build import build_controller, build_plant, simulate_case  # noqa: E402
from receptance.studies.cases import load_case  # noqa: E402


def _nlsys_case1(case, h: float, t_final: float):
    """Test case I as a python-control discrete nlsys, written out plainly."""
    import control

    from receptance.models.lti import discretize
    from receptance.studies.design import design_gains

    p, c, s = case.predictor, case.compensation, case.simulation
    n = case.n
    N = 2 * n
    d_gains = design_gains(case)
    F, G = np.asarray(d_gains.F, float), np.asarray(d_gains.G, float)
    # true plant (ZOH at h) and the true dead zone
    plant = build_plant(case)
    Adp, Bdp = plant.zoh(h, 1)
    Adp, Bup = Adp[0], Bdp[0][:, :1]
    right, left = plant.right[0], plant.left[0]
    D = int(round(case.delay / h))
    # FSP: perturbed model (delta) at h, its delay line, the filter phi (first-order hold)
    from receptance.control.predictor import design_continuous_filter

    model = case.system.with_changes(delta=p.delta).zoh(h)
    Adm, Bdm = np.asarray(model.Ad), np.asarray(model.Bd)
    filt = design_continuous_filter(case.delay, p.tau_f, p.resonances)
    phi = discretize(*filt.ss(), h, "foh").repeat(N)
    Aph, Bph, Cph, Dph = (np.asarray(a) for a in (phi.A, phi.B, phi.C, phi.D))
    G1 = np.asarray(phi.state_offset)
    d = int(round(case.delay / h))
    # UIO at Ts
    Ts = float(c.Ts)
    ratio = int(round(Ts / h))
    du = int(round(case.delay / Ts))
    zu = case.system.zoh(Ts)
    Pinv = np.asarray(zu.Bd_pinv)
    PAd = Pinv @ np.asarray(zu.Ad)
    kr = np.asarray(c.gain_right, float) * Ts
    kl = np.asarray(c.gain_left, float) * Ts
    beta = float(c.beta)
    st = {
        "xhat": np.zeros(N), "line": np.zeros((d, N)), "z": np.zeros(Aph.shape[0]),
        "r": np.array(c.initial_right, float), "l": np.array(c.initial_left, float),
        "vh": np.zeros((du + 1, 1)), "xip": np.zeros(N), "v": np.zeros(1), "u": np.zeros(1),
    }

    def updfcn(t, x, u_in, params):
        k = int(round(t / h))
        xi = x[:N]
        line = x[N:]
        # ---- controller (predictor every h; UIO, feedback and inverse every Ts)
        e = xi - st["line"][k % d]
        if k == 0:
            st["z"] = -(G1 @ e)
        xf = Cph @ st["z"] + Dph @ e + st["xhat"]
        if k % ratio == 0:
            s_ = k // ratio
            slot = s_ % (du + 1)
            if s_ > 0:
                vd = st["vh"][slot]
                w = Pinv @ xi - PAd @ st["xip"] - vd
                st["r"] = np.maximum(st["r"] - kr * w * (vd > 0), 0.0)
                st["l"] = np.maximum(st["l"] + kl * w * (vd < 0), 0.0)
            st["xip"] = xi.copy()
            v = F @ xf[n:] + G @ xf[:n]
            st["u"] = v + np.clip(beta * v, -st["l"], st["r"])
            st["v"] = v
            st["vh"][slot] = v
        st["z"] = Aph @ st["z"] + Bph @ e
        st["line"][k % d] = st["xhat"]
        st["xhat"] = Adm @ st["xhat"] + Bdm @ st["v"]
        # ---- true dead zone, delay line (shift register), plant
        ubar = st["u"] - np.clip(st["u"], -left, right)
        applied = line[-1:] if D else ubar
        xi_new = Adp @ xi + Bup @ applied
        line_new = np.concatenate([ubar, line[:-1]]) if D else line
        return np.concatenate([xi_new, line_new])

    sys_ = control.nlsys(updfcn, None, inputs=0, states=N + D, outputs=N + D, dt=h,
                         name="case1_loop")
    x0 = np.concatenate([s.x0, s.xdot0, np.zeros(D)])
    return sys_, x0


def _best(rounds: int, run):
    """Best wall time of ``rounds`` calls of ``run()`` and the last result."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        r = run()
        best = min(best, time.perf_counter() - t0)
    return best, r


def bench_python_control(t_final: float) -> None:
    import control

    case = load_case("case1")
    s = case.simulation
    h = float(s.step)
    plant, ctl = build_plant(case), build_controller(case)
    kw = dict(t_final=t_final, h=h, x0=s.x0, xdot0=s.xdot0, record_every=h)
    t0 = time.perf_counter()
    simulate(plant, ctl, **{**kw, "t_final": 1.0}, engine="compiled")  # write, compile or load
    t_first = time.perf_counter() - t0
    best, ours = _best(5, lambda: simulate(plant, ctl, **kw))
    t0 = time.perf_counter()
    ref_np = simulate(plant, ctl, engine="numpy", **kw)
    t_np = time.perf_counter() - t0

    sys_, x0 = _nlsys_case1(case, h, t_final)
    T = np.arange(int(round(t_final / h)) + 1) * h
    t0 = time.perf_counter()
    resp = control.input_output_response(sys_, T, 0, x0)
    t_pc = time.perf_counter() - t0
    X = resp.states[:2].T
    err = float(np.max(np.abs(X - ours.x[:, 0, :])))
    same = bool(np.array_equal(ref_np.x, ours.x))
    print(f"[1] Test case I full scheme, {t_final:g} s at h = {h} ({T.size - 1} steps), "
          f"default engine ({ours.info['engine']}): trajectories agree with the nlsys to "
          f"{err:.2e} ({'OK' if err <= 1e-9 else 'MISMATCH'}); interpreted rendering "
          f"{'bit for bit equal' if same else 'DIFFERS'}")
    print(f"    ours {best * 1e3:.1f} ms (best of 5), interpreted {t_np:.3f} s, python-control "
          f"nlsys {t_pc:.2f} s: ratio {t_pc / best:.0f}x; one-off write/compile or load "
          f"{t_first:.2f} s")


def bench_batch(scenarios: int, t_final: float) -> None:
    rng = np.random.default_rng(0)
    case = load_case("case1")
    h = float(case.simulation.step)
    over = {
        "plant.dead_zone.right": rng.uniform(0.5, 1.3, (scenarios, 1)),
        "plant.dead_zone.left": rng.uniform(0.4, 1.1, (scenarios, 1)),
        "simulation.model_error.alpha_M": rng.uniform(-0.05, 0.05, scenarios),
        "simulation.model_error.alpha_C": rng.uniform(-0.05, 0.05, scenarios),
        "simulation.model_error.alpha_K": rng.uniform(-0.05, 0.05, scenarios),
    }
    steps = int(round(t_final / h))
    t0 = time.perf_counter()  # the first run writes and compiles the 4-lane loop (or loads it)
    simulate_case(case, batch_overrides=over, t_final=t_final, record_every=1.0)
    t_first = time.perf_counter() - t0
    best, ours = _best(3, lambda: simulate_case(
        case, batch_overrides=over, t_final=t_final, record_every=1.0))
    rate = scenarios * steps / best
    print(f"[2] {scenarios} Test case I scenarios x {steps} steps (default engine: "
          f"{ours.info['engine']}, record every 1 s, {os.cpu_count()} threads): "
          f"{best:.2f} s, {rate:.3g} scenario-steps/s (best of 3; "
          f"{int(ours.diverged.sum())} diverged; first run incl. write/compile or load "
          f"{t_first:.1f} s)")


def bench_latency(calls: int) -> None:
    case = load_case("case3")
    x = np.array([[0.1, 0.0]])
    xd = np.zeros((1, 2))
    # the Controller default (compiled); build_controller still passes compiled=False
    for label, kw in (("compiled (Controller default)", {"compiled": True}),
                      ("compiled=False (numpy blocks)", {"compiled": False})):
        ctl = build_controller(case, **kw)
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
        print(f"[3] Controller.step, Test case III (Ts = 1 ms), {label}: "
              f"median {np.median(ts):.1f} us, p99 {np.percentile(ts, 99):.1f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizons")
    args = ap.parse_args()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    bench_python_control(30.0 if args.quick else 300.0)
    bench_batch(1000, 10.0 if args.quick else 300.0)
    bench_latency(5000 if args.quick else 20000)


if __name__ == "__main__":
    main()
