"""Properties (hypothesis) of assign: moved from tests/unit/control/test_assign.py."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from receptance import DesignError
from receptance.control.assign import (
    complete_conjugates,
    full_assignment,
    partial_assignment,
)
from receptance.control.roots import (
    closed_loop_poles,
    sampled_closed_loop_poles,
)
from tests.unit.control.test_assign import nearest_rel
from tests.unit.models.test_system import random_system


@given(
    st.integers(0, 10_000),
    st.integers(2, 6),
    st.integers(1, 3),
    st.booleans(),
    st.integers(0, 2),
    st.floats(0.2, 2.0),
)
@settings(max_examples=60, deadline=None)
def test_partial_assignment_no_spillover(seed, n, m, symmetric, which, shift):
    system = random_system(seed, n, m, symmetric)
    lam = system.poles
    complex_idx = [k for k in range(lam.size) if lam[k].imag > 1e-6]
    assume(complex_idx)
    k = complex_idx[which % len(complex_idx)]
    mu = complex(lam[k].real - shift, lam[k].imag * (1 + 0.1 * shift))
    rng = np.random.default_rng(seed)
    alpha = rng.normal(size=(1, system.m)) + 0.1
    try:
        d = partial_assignment(system, [lam[k]], [mu], alpha=alpha)
    except DesignError:
        assume(False)
    assume(d.condition_number < 1e8)
    cl = closed_loop_poles(system, d.F, d.G)
    assert nearest_rel(cl, [mu, np.conj(mu)]) < 1e-8
    kept = np.delete(lam, [k, k + 1])
    assert nearest_rel(cl, kept) < 1e-8
    assert np.isrealobj(d.F) and d.F.shape == (system.m, system.n)


@given(st.integers(0, 10_000), st.integers(2, 5), st.booleans(), st.floats(0.02, 0.3))
@settings(max_examples=40, deadline=None)
def test_sampled_assignment_no_spillover(seed, n, symmetric, Ts):
    system = random_system(seed, n, 1, symmetric)
    lam = system.poles
    k = next((i for i in range(lam.size) if lam[i].imag > 1e-6), None)
    assume(k is not None)
    assume(np.max(np.abs(lam.imag)) * Ts < 2.5)  # no aliasing of poles
    mu = complex(lam[k].real - 0.5, lam[k].imag)
    try:
        d = partial_assignment(system, [lam[k]], [mu], domain="sampled", Ts=Ts)
    except DesignError:
        assume(False)
    assume(d.condition_number < 1e8)
    z = sampled_closed_loop_poles(system, d.F, d.G, Ts)
    kept = np.exp(np.delete(lam, [k, k + 1]) * Ts)
    assert nearest_rel(z, [np.exp(mu * Ts), np.exp(np.conj(mu) * Ts)]) < 1e-8
    assert nearest_rel(z, kept) < 1e-8


@given(st.integers(0, 10_000), st.integers(2, 4), st.integers(2, 3))
@settings(max_examples=30, deadline=None)
def test_full_assignment_multi_input(seed, n, m):
    system = random_system(seed, n, m, True)
    rng = np.random.default_rng(seed + 1)
    targets = [complex(-1 - k, 1 + 0.7 * k) for k in range(n)]
    alpha = rng.normal(size=(n, system.m)) + 0.5
    try:
        d = full_assignment(system, targets, alpha=alpha)
    except DesignError:
        assume(False)
    assume(d.condition_number < 1e8)
    # the design itself: every target is a root of det(I - (G + mu F) H(mu) B) to rounding
    assert np.all(d.target_residuals < 1e-9)
    # checking by eig of the closed loop is only as accurate as that eigenproblem: with gains
    # of 1e5 (seed 401) the eigenvalue condition numbers reach 4e4 and eig alone errs by 4e-8
    assume(max(np.abs(d.F).max(), np.abs(d.G).max()) < 1e3)
    cl = closed_loop_poles(system, d.F, d.G)
    assert nearest_rel(cl, complete_conjugates(targets)) < 1e-8
