"""Properties (hypothesis) of system: moved from tests/unit/models/test_system.py."""

import numpy as np
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from receptance.models.system import perturbed_receptance
from tests.unit.models.test_system import systems


@given(systems)
@settings(max_examples=40, deadline=None)
def test_eigenpairs_satisfy_quadratic_problem(system):
    e = system.eig()
    assert e.values.size == 2 * system.n
    for k, lam in enumerate(e.values):
        D = system.dynamic_stiffness(lam)
        scale = np.linalg.norm(D, 2)
        assert np.linalg.norm(D @ e.right[:, k]) <= 1e-8 * scale
        assert np.linalg.norm(e.left[:, k] @ D) <= 1e-8 * scale
    # conjugates adjacent, positive imaginary first
    for k in range(0, 2 * system.n - 1):
        if e.values[k].imag > 1e-9:
            np.testing.assert_allclose(e.values[k + 1], np.conj(e.values[k]))


@given(systems, st.floats(1e-6, 0.5))
@settings(max_examples=40, deadline=None)
def test_perturbed_receptance_lemma_equals_direct(system, delta):
    s = np.array([0.3 + 1.1j, -0.2 + 3.0j, 2.0 + 0.0j, 0.05 + 0.7j])
    direct = system.perturbed_receptance(s, delta, method="direct")
    lemma = system.perturbed_receptance(s, delta, method="lemma")
    np.testing.assert_allclose(lemma, direct, rtol=1e-9, atol=1e-12 * np.abs(direct).max())
    # and from the callable alone (what measured receptances give)
    alone = perturbed_receptance(system.receptance, s, delta)
    np.testing.assert_allclose(alone, direct, rtol=1e-9, atol=1e-12 * np.abs(direct).max())
    # definition check: (M s^2 + (delta I + C) s + K) H_delta = I
    Z = system.dynamic_stiffness(s) + delta * s[:, None, None] * np.eye(system.n)
    np.testing.assert_allclose(Z @ direct, np.broadcast_to(np.eye(system.n), Z.shape), atol=1e-9)


@given(systems, st.floats(0.005, 0.5))
@settings(max_examples=40, deadline=None)
def test_zoh_matches_scipy_cont2discrete(system, Ts):
    A, Bs = system.first_order()
    N = A.shape[0]
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, Bs, np.eye(N), np.zeros((N, system.m))), Ts, "zoh")
    zoh = system.zoh(Ts)
    np.testing.assert_allclose(zoh.Ad, Ad, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(zoh.Bd, Bd, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(zoh.Bd_pinv @ zoh.Bd, np.eye(system.m), atol=1e-8)


@given(systems)
@settings(max_examples=30, deadline=None)
def test_receptance_vectorised_and_input(system):
    s = np.array([[0.1 + 1j, 2j], [1.5 + 0.5j, -0.3 + 4j]])
    H = system.receptance(s)
    assert H.shape == (2, 2, system.n, system.n)
    for idx in np.ndindex(s.shape):
        Z = system.dynamic_stiffness(s[idx])
        np.testing.assert_allclose(Z @ H[idx], np.eye(system.n), atol=1e-9)
    np.testing.assert_allclose(system.receptance_input(s), H @ system.B, rtol=1e-9, atol=1e-12)


@given(systems)
@settings(max_examples=30, deadline=None)
def test_asymmetric_split_reconstructs_receptance(system):
    parts = system.symmetric_split()
    np.testing.assert_allclose(parts["C_s"] + parts["C_as"], system.C)
    np.testing.assert_allclose(parts["K_as"], -parts["K_as"].T)
    s = np.array([0.2 + 1.3j, 1.0 + 0.1j])
    np.testing.assert_allclose(
        system.receptance_from_symmetric(s), system.receptance(s), rtol=1e-8, atol=1e-12
    )
