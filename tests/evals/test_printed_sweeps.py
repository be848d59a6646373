"""The dissertation's robustness points of Test case III, by the linear-loop theory of sweeps."""

from __future__ import annotations

from receptance.studies.cases import load_case
from receptance.studies.sweep.theory import (
    critical_value,
    theory_stable,
)
from tests.unit.studies.test_sweep_theory import LINEAR, TAU


def test_case3_dissertation_points():
    # Fig. 4.39: stable at alpha_tau = -0.19 (agrees); "unstable" at +0.20: the linear loop
    # is still stable there, its boundary is at +0.2x (docs/sweeps.md gives the numbers)
    case = load_case("case3", LINEAR)
    assert theory_stable(case, [{TAU: -0.19}, {TAU: 0.20}]).all()
    hi = critical_value(case, TAU, 0.2, 0.3, xtol=1e-3)
    lo = critical_value(case, TAU, -0.19, -0.3, xtol=1e-3)
    # validation.md N4: +0.225 and -0.235, where the true delay round(tau (1 + alpha) / h)
    # (h = 1 ms) steps from 122 to 123 and from 77 to 76 samples
    assert abs(hi - 0.225) <= 1e-3 and abs(lo + 0.235) <= 1e-3
