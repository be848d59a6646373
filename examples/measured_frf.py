"""Design from measured receptances: FRF file -> modal model -> partial pole assignment.

Run ``python examples/measured_frf.py [OUTDIR]`` (default ``measured_frf_out``).

For Test case III (dissertation §4.2.3) and a 5-DoF spring-mass chain with two
actuators, it makes synthetic "measured" FRFs with 1 % relative noise, writes them
as CSV (and UFF 58 when pyuff is installed), reads the file back, identifies a
modal model (pLSCF stabilisation diagram, automatic mode choice, residues),
designs a no-spillover partial assignment from the model alone, and applies the
gains to the *true* system. Then it measures how the errors grow with noise
(0.1 %, 1 %, 5 %) and draws every figure. All numbers in ``docs/frf.md`` come
from this script.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from receptance.control.assign import partial_assignment
from receptance.models.frf.identify import (
    identify,
    match_poles,
    noise_study,
    read_frf_csv,
    read_frf_uff,
    synthetic_frf,
    write_frf_csv,
    write_frf_uff,
)
from receptance.models.system import SecondOrderSystem
from receptance.plots.frf import plot_fit, plot_noise_study, plot_stabilisation
from receptance.studies.cases import load_case


def case3() -> SecondOrderSystem:
    """Test case III as the built-in case file gives it (M11 = 0.00474, ERRATA E38)."""
    return load_case("case3").system


def chain() -> SecondOrderSystem:
    """5-DoF fixed-free chain (k = 100 N/m), dashpot at DoF 3, forces at DoFs 1 and 5."""
    n, k = 5, 100.0
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k
        if i + 1 < n:
            K[i, i] += k
            K[i, i + 1] -= k
            K[i + 1, i] -= k
    M = np.diag([1.0, 1.2, 0.9, 1.1, 1.0])
    C = 0.002 * K + 0.05 * M
    C[2, 2] += 0.1
    B = np.zeros((n, 2))
    B[0, 0] = B[4, 1] = 1.0
    return SecondOrderSystem(M, C, K, B)


CASES = {
    # name: (system, band f_min, f_max, df [Hz], indices of the true poles to move, targets)
    "case3": (case3(), (0.2, 10.0, 0.01), [1], [-10 + 20j]),
    "chain": (chain(), (0.1, 4.0, 0.004), [0, 1], [-0.6 + 2.8j, -0.8 + 8.0j]),
}


def fmt(z: complex) -> str:
    return f"{z.real:+.4f}{z.imag:+.4f}j"


def run_case(name: str, out: Path) -> None:
    true, (f_min, f_max, df), move_idx, targets = CASES[name]
    lam = true.poles[true.poles.imag > 0]
    print(f"\n=== {name}: n = {true.n}, m = {true.m}, band {f_min}..{f_max} Hz, df = {df} Hz")
    data = synthetic_frf(true, f_min, f_max, df, noise=0.01, seed=2022)
    csv_path = out / f"{name}.csv"
    write_frf_csv(data, csv_path, quantity="accelerance")
    measured = read_frf_csv(csv_path)
    print(
        f"wrote and read {csv_path.name}: {measured.omega.size} lines, "
        f"{measured.n} x {measured.m} channels, stored as {measured.quantity}"
    )
    fit = identify(measured)
    if importlib.util.find_spec("pyuff") is not None:
        uff_path = out / f"{name}.uff"
        write_frf_uff(data, uff_path, quantity="mobility")
        fit_uff = identify(read_frf_uff(uff_path))
        diff = np.max(np.abs(fit_uff.model.poles - fit.model.poles) / np.abs(fit.model.poles))
        print(
            f"UFF 58 path ({uff_path.name}, mobility): poles differ from the CSV path by "
            f"{diff:.1e} (relative)"
        )
    model = fit.model
    print(f"identified {model!r}; worst channel fit error {100 * fit.fit_error.max():.2f} %")
    err = match_poles(model.poles, lam)
    for x, y, e in zip(lam, model.poles[np.argsort(np.abs(model.poles))], err, strict=True):
        print(f"  true {fmt(x)}  identified {fmt(y)}  error {100 * e:.4f} %")
    move = [complex(model.poles[np.argmin(np.abs(model.poles - lam[i]))]) for i in move_idx]
    design = partial_assignment(model, move=move, to=targets)
    closed = true.closed_loop(design.F, design.G).poles
    closed = closed[closed.imag > 0]
    kept = np.delete(lam, move_idx)
    a_err = match_poles(closed, targets)
    s_err = match_poles(closed, kept)
    print("partial assignment designed from the identified model, applied to the true system:")
    for t, e in zip(targets, a_err, strict=True):
        print(f"  target {fmt(t)}: nearest true closed-loop pole off by {100 * e:.3f} %")
    for t, e in zip(kept, s_err, strict=True):
        print(f"  kept   {fmt(t)}: nearest true closed-loop pole off by {100 * e:.4f} %")
    plot_stabilisation(fit).savefig(out / f"{name}_stabilisation.png", dpi=120)
    plot_fit(fit).savefig(out / f"{name}_fit.png", dpi=120)

    study = noise_study(
        true,
        (0.001, 0.01, 0.05),
        f_min=f_min,
        f_max=f_max,
        df=df,
        trials=10,
        seed=7,
        design=lambda mdl, mv, to: partial_assignment(mdl, move=mv, to=to),
        move=[lam[i] for i in move_idx],
        to=targets,
    )
    print(
        f"noise study ({study.pole_error.shape[1]} realisations per level; "
        "median / worst over realisations):"
    )
    print(study.table())
    plot_noise_study(study).savefig(out / f"{name}_noise.png", dpi=120)


def main(argv: list[str]) -> None:
    out = Path(argv[1] if len(argv) > 1 else "measured_frf_out")
    out.mkdir(parents=True, exist_ok=True)
    for name in CASES:
        run_case(name, out)
    print(f"\nfigures and files in {out}/")


if __name__ == "__main__":
    main(sys.argv)
