"""Modal identification speed and accuracy: 10 channels, 1,000 lines, 6 modes (issue 16).

Run: ``python benchmarks/bench_frf.py [--repeats 3] [--no-ema]``. The data: a 10-DoF
structure (``M = I``, random orthogonal mode shapes) with six modes in 1-1000 Hz (damping
ratios 1e-4 .. 1e-3) and four above, accelerance at 1 Hz lines with 3 % relative noise,
one reference at the DoF that excites every in-band mode best (10 channels). Prints, for
``receptance.models.frf.identify.identify`` with its defaults and, when ``sdypy.EMA`` can
be imported, for sdypy-EMA (LSCF, ``pol_order_high=60``, modes picked by
``select_closest_poles`` at the peak lines, LSFD constants), the wall time (median of the
repeats), the worst natural-frequency and damping-ratio errors and the worst channel's
relative reconstruction error. Target: ours <= 2 s.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

from receptance.models.frf.identify import FRFData, identify
from receptance.models.system import SecondOrderSystem

FREQS = np.array([61.3, 143.7, 251.2, 388.9, 612.4, 847.1, 1250.0, 1500.0, 1800.0, 2100.0])
ZETAS = np.array([1e-4, 2e-4, 3e-4, 5e-4, 8e-4, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3])
IN_BAND = 6


def plant(seed: int = 0) -> SecondOrderSystem:
    rng = np.random.default_rng(seed)
    n = FREQS.size
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w = 2 * np.pi * FREQS
    # the reference an analyst would choose: the DoF that excites every in-band mode best
    ref = int(np.argmax(np.min(np.abs(Q[:, :IN_BAND]), axis=1)))
    B = np.zeros((n, 1))
    B[ref, 0] = 1.0
    return SecondOrderSystem(np.eye(n), Q @ np.diag(2 * ZETAS * w) @ Q.T,
                             Q @ np.diag(w**2) @ Q.T, B)


def data(seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] (1..1000) and accelerance (N, n) with 3 % relative noise."""
    f = np.arange(1.0, 1001.0)
    H = plant().receptance_input(2j * np.pi * f)[:, :, 0]
    rng = np.random.default_rng(seed)
    e = (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)) / math.sqrt(2)
    return f, -((2 * np.pi * f) ** 2)[:, None] * H * (1 + 0.03 * e)


def errors(fn: np.ndarray, zeta: np.ndarray) -> tuple[float, float]:
    k = np.argsort(fn)
    return (float(np.max(np.abs(fn[k] / FREQS[:IN_BAND] - 1))),
            float(np.max(np.abs(zeta[k] / ZETAS[:IN_BAND] - 1))))


def ours(f: np.ndarray, A: np.ndarray, repeats: int) -> None:
    d = FRFData.from_arrays(f, A, quantity="accelerance", B=plant().B)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit = identify(d)
        times.append(time.perf_counter() - t0)
    p = fit.model.poles
    if p.size != IN_BAND:
        print(f"receptance  found {p.size} modes (expected {IN_BAND})")
        return
    fe, ze = errors(np.abs(p) / (2 * np.pi), -p.real / np.abs(p))
    print(f"receptance  {np.median(times):6.3f} s  modes {p.size}  freq err {100 * fe:.4f} %  "
          f"damping err {100 * ze:.2f} %  fit err {100 * fit.fit_error.max():.2f} %  "
          f"(automatic band, order {fit.choices['max_order']}, modes)")


def ema(f: np.ndarray, A: np.ndarray, repeats: int) -> None:
    try:
        from sdypy import EMA
    except ImportError:
        print("sdypy-EMA   not importable: skipped (pip install sdypy-EMA)")
        return
    # the peak line of each mode, as a user picking peaks at 1 Hz resolution would
    approx = [float(f[np.argmin(np.abs(f - x))]) for x in FREQS[:IN_BAND]]
    # its frequency axis must start at 0 Hz: the DC line (zero accelerance) put back
    f0 = np.r_[0.0, f]
    F0 = np.vstack([np.zeros((1, A.shape[1])), A])
    times = []
    for _ in range(repeats):
        warnings.simplefilter("ignore")  # its band-edge clamping notes
        t0 = time.perf_counter()
        m = EMA.Model(frf=F0.T, freq=f0, lower=3, upper=997, pol_order_high=60,
                      frf_form="accelerance")
        m.get_poles(show_progress=False)
        m.select_closest_poles(approx)
        Hr, _ = m.get_constants(whose_poles="own")
        times.append(time.perf_counter() - t0)
    fn, zeta = np.asarray(m.nat_freq), np.asarray(m.nat_xi)
    fe, ze = errors(fn, zeta)
    # compared on sdypy-EMA's own copy of the lines (it trims them to the band's top)
    keep = (np.asarray(m.freq) >= 3) & (np.asarray(m.freq) <= 998)
    Hm = np.asarray(m.frf)[:, keep]
    Hr = np.asarray(Hr)[:, keep]
    fit = np.max(np.linalg.norm(Hr - Hm, axis=1) / np.linalg.norm(Hm, axis=1))
    print(f"sdypy-EMA   {np.median(times):6.3f} s  modes {fn.size}  freq err {100 * fe:.4f} %  "
          f"damping err {100 * ze:.2f} %  fit err {100 * fit:.2f} %  "
          "(band 3-997 Hz, order 60, modes picked at the given peaks)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-ema", action="store_true")
    args = ap.parse_args()
    f, A = data()
    print(f"{A.shape[1]} channels, {f.size} lines, {IN_BAND} modes in band, 3 % noise")
    ours(f, A, args.repeats)
    if not args.no_ema:
        ema(f, A, args.repeats)


if __name__ == "__main__":
    main()
