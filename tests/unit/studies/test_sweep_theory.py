"""Sweep boundaries against the exact theory of the sampled linear loop, and the text's points."""

from __future__ import annotations

import numpy as np
import pytest

from receptance.studies.cases import load_case
from receptance.studies.sweep.run import run_sweep
from receptance.studies.sweep.theory import (
    LinearLoop,
    boundary_agreement,
    monodromy,
    theory_stable,
    unstable_count,
)

LINEAR = [
    "plant.dead_zone.right=[0.0]",
    "plant.dead_zone.left=[0.0]",
    'compensation.kind="none"',
]
# Test case III adds a square wave to v (persistent excitation): off for the free response
LINEAR3 = LINEAR + ["compensation.excitation.amplitude=0.0"]
TAU = "simulation.model_error.alpha_tau"
K = "simulation.model_error.alpha_K"


@pytest.mark.parametrize("alpha_tau", [-0.3, -0.2, 0.0, 0.25, 0.3])
def test_winding_count_equals_monodromy_eigenvalues(alpha_tau):
    case = load_case("case3", LINEAR)
    loop = LinearLoop.from_case(case, {TAU: alpha_tau, K: 0.1})
    ev = np.linalg.eigvals(monodromy(loop))
    R = np.exp(1e-3 * loop.Ts)
    assert unstable_count(loop) == int(np.sum(np.abs(ev) > R))


def test_winding_count_multirate_case1():
    # Test case I holds v over Ts = 10 h: the lifted loop, checked against the monodromy
    case = load_case("case1", LINEAR + ["plant.delay=0.5", "predictor.tau_f=0.2"])
    for a in (0.0, 0.6, 1.0):
        loop = LinearLoop.from_case(case, {TAU: a})
        assert loop.N == 10
        ev = np.linalg.eigvals(monodromy(loop))
        R = np.exp(1e-3 * loop.Ts)
        assert unstable_count(loop) == int(np.sum(np.abs(ev) > R))


def test_boundary_agreement_metric():
    p = np.array([[1, 1, 0, 0]], bool)
    assert boundary_agreement(p, p) == 0
    assert boundary_agreement(p, np.array([[1, 0, 0, 0]], bool)) == 1
    assert boundary_agreement(p, np.array([[1, 1, 0, 1]], bool)) == 2


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s): 44 simulations; case III's sweep stays in the fast tier
def test_case1_map_matches_theory(tmp_path):
    case = load_case("case1", LINEAR + ["simulation.t_final=150"])
    grid = [f"{TAU}=-0.2:0.2:11", f"{K}=-0.3:0.3:4"]
    r = run_sweep(case, grid=grid, out=tmp_path / "c1.csv", progress=False)
    sim = r.grid("stable", "all")
    pts = [{TAU: a, K: k} for a in r.grid_values[TAU] for k in r.grid_values[K]]
    th = theory_stable(case, pts).reshape(sim.shape)
    assert boundary_agreement(th, sim) <= 1
    assert th.any() and (~th).any()  # the map holds a boundary
    # the text's Fig. 4.15 points (alpha_K = 0) lie inside the linear stable region
    assert theory_stable(case, [{TAU: -0.08}, {TAU: 0.08}]).all()


def test_case3_delay_sweep_matches_theory(tmp_path):
    case = load_case("case3", LINEAR3 + ["simulation.t_final=10"])
    r = run_sweep(case, grid=[f"{TAU}=-0.4:0.4:17"], out=tmp_path / "c3.csv", progress=False)
    sim = r.grid("stable", "all")
    th = theory_stable(case, [{TAU: a} for a in r.grid_values[TAU]])
    assert boundary_agreement(th, sim) <= 1
    (lo, hi), = r.stable_range(TAU)
    assert lo < -0.19 and hi >= 0.2


