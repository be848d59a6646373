"""Test case IV without compensation: the limit cycle of v against the describing function."""

import numpy as np

from receptance.control.nonlinear import analyze_limit_cycles
from receptance.studies.build import build_predictor, simulate_case
from receptance.studies.cases import load_case
from receptance.studies.design import design_gains


def test_case4_uncompensated_limit_cycle_matches_predictor_loop_prediction():
    """ERRATA E16: the predictor loop (model driven by v) predicts the simulated cycle."""
    case = load_case("case4", ["compensation.kind='none'"])
    r = simulate_case(case, t_final=300.0)
    sel = r.t > 200.0
    v = r.v[sel, 0, 0]
    t = r.t[sel]
    amp = 0.5 * (v.max() - v.min())
    up = t[1:][(v[:-1] < 0) & (v[1:] >= 0)]
    omega = 2 * np.pi / np.mean(np.diff(up))
    d = design_gains(case)
    pred = build_predictor(case)
    dz = case.plant.dead_zone
    an = analyze_limit_cycles(case.system, d.F, d.G, dz.right, dz.left, delay=case.delay,
                              loop="predictor", Ts=case.predictor.Ts, filter=pred.filt)
    stable = an.stable
    assert stable, "the analysis must predict a stable limit cycle"
    best = min(stable, key=lambda c: abs(c.omega - omega))
    assert abs(best.amplitude - amp) <= 0.10 * amp
    assert abs(best.omega - omega) <= 0.10 * omega
    assert amp > 0.5  # a real oscillation of v, bigger than the dead band
