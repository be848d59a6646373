"""The printed gains F, G and delayed-loop roots of Chapter 4 (control/assign.py, roots.py)."""

import numpy as np

from receptance import SecondOrderSystem
from receptance.control.assign import (
    CallableReceptance,
    partial_assignment,
)
from receptance.control.roots import (
    closed_loop_poles,
    delayed_loop_roots,
    sampled_closed_loop_poles,
)
from tests.conftest import CASE3_C, CASE3_K, CASE3_M_PRINTED
from tests.unit.control.test_assign import nearest_rel


def test_case1_delay_free_gains(sys1):
    d = partial_assignment(sys1, ["1j"], ["-1+1j"])
    np.testing.assert_allclose(d.F, [[-2, -2]], atol=1e-10)  # printed F1 = [-2 -2]
    np.testing.assert_allclose(d.G, [[-1, -1]], atol=1e-10)  # printed G1 = [-1 -1]
    cl = closed_loop_poles(sys1, d.F, d.G)
    assert nearest_rel(cl, [-1 + 1j, -1 - 1j, -1 + 2j, -1 - 2j]) < 1e-10
    assert d.condition_number < 100 and d.solve_residual < 1e-12
    assert np.all(d.target_residuals < 1e-12)


def test_case1_delay_aware_gains_ref32(sys1):
    d = partial_assignment(sys1, ["1j"], ["-1+1j"], delay=5.0)
    # printed F2 = [-0.0103 -0.0103], G2 = [-0.0213 -0.0213]
    np.testing.assert_allclose(d.F, [[-0.0103, -0.0103]], atol=5e-5)
    np.testing.assert_allclose(d.G, [[-0.0213, -0.0213]], atol=5e-5)
    # closed form g0 + mu f0 = (mu^2 + 1) e^{mu tau} (ERRATA E25)
    mu = -1 + 1j
    g0, f0 = d.G[0, 0], d.F[0, 0]
    np.testing.assert_allclose(g0 + mu * f0, (mu**2 + 1) * np.exp(mu * 5.0), rtol=1e-12)
    H = sys1.receptance_input(mu)[:, 0]
    np.testing.assert_allclose((d.G[0] + mu * d.F[0]) @ H, np.exp(mu * 5.0), rtol=1e-12)


def test_case1_delayed_roots_show_why_fsp_is_needed(sys1):
    d1 = partial_assignment(sys1, ["1j"], ["-1+1j"])
    roots = delayed_loop_roots(sys1, d1.F, d1.G, 5.0)
    assert roots[0].s.real > 0  # unstable
    assert abs(roots[0].s - (0.2218 + 0.6838j)) < 1e-3
    assert all(r.residual < 1e-8 for r in roots)
    d2 = partial_assignment(sys1, ["1j"], ["-1+1j"], delay=5.0)
    roots2 = delayed_loop_roots(sys1, d2.F, d2.G, 5.0, count=8)
    assert all(r.residual < 1e-8 for r in roots2)
    s = np.array([r.s for r in roots2])
    assert nearest_rel(s, [-1 + 1j, -1 - 1j]) < 1e-9  # the assigned poles are roots
    right = max(roots2, key=lambda r: r.s.real).s
    assert -0.02 < right.real < 0  # stable but slow
    assert abs(abs(right.imag) - 1.0) < 0.01


def test_case2_multi_input_gains(sys2):
    d = partial_assignment(sys2, ["1j"], ["-1+1j"], alpha=[[1.0, 0.5]])
    np.testing.assert_allclose(d.F, [[-0.5714, -0.5714], [-0.2857, -0.2857]], atol=5e-5)
    np.testing.assert_allclose(d.G, [[-0.2857, -0.2857], [-0.1429, -0.1429]], atol=5e-5)
    cl = closed_loop_poles(sys2, d.F, d.G)
    assert nearest_rel(cl, [-1 + 1j, -1 - 1j, -1 + 2j, -1 - 2j]) < 1e-10


def test_case3_gains_with_corrected_mass(sys3):
    d = partial_assignment(sys3, ["-1.0382+38.2093j"], ["-10+20j"])
    np.testing.assert_allclose(d.F, [[-0.0279, 0.0297]], atol=5e-5)  # matches printed
    # printed G = [1.5767 -1.5038]: within 0.05 % (other printed entries are rounded, E38)
    np.testing.assert_allclose(d.G, [[1.5767, -1.5038]], rtol=5e-4)
    cl = closed_loop_poles(sys3, d.F, d.G)
    assert nearest_rel(cl, [-10 + 20j, *sys3.poles[:2]]) < 1e-9


def test_case3_printed_mass_gives_other_gains():
    s = SecondOrderSystem(CASE3_M_PRINTED, CASE3_C, CASE3_K, [1, 0])
    d = partial_assignment(s, [s.poles[2]], ["-10+20j"])
    # docs/validation.md's figures, to their 4 decimals (the printed mass is ERRATA E38)
    np.testing.assert_allclose(d.F, [[-0.3304, 0.3148]], atol=5e-5)
    np.testing.assert_allclose(d.G, [[11.7847, -12.6607]], atol=5e-5)


def test_case4_sampled_design_reproduces_printed_gains(sys4):
    lam3 = sys4.poles[2]
    mu = complex(-1, lam3.imag)
    d = partial_assignment(sys4, ["0.0947+2.5229j"], [mu], domain="sampled", Ts=0.1)
    # printed F = [-40.025 -3.9307 -7.0637] (F1 is -40.0245, E42), G = [-3.8827 7.1916 0.5330]
    np.testing.assert_allclose(d.F, [[-40.0245, -3.9307, -7.0637]], atol=5e-5)
    np.testing.assert_allclose(d.G, [[-3.8827, 7.1916, 0.5330]], atol=5e-5)
    z = sampled_closed_loop_poles(sys4, d.F, d.G, 0.1)
    kept = np.exp(np.r_[sys4.poles[:2], sys4.poles[4:]] * 0.1)
    assert nearest_rel(z, [np.exp(mu * 0.1), np.exp(np.conj(mu) * 0.1), *kept]) < 1e-10
    assert np.all(d.target_residuals < 1e-10)
    # the printed gains in the continuous loop place the pair elsewhere (E19)
    cl = closed_loop_poles(sys4, d.F, d.G)
    assert np.min(np.abs(cl - (-0.914281 + 2.402245j))) < 1e-6  # validation.md's digits


def test_case4_continuous_design_differs(sys4):
    lam3 = sys4.poles[2]
    d = partial_assignment(sys4, [lam3], [complex(-1, lam3.imag)])
    # docs/validation.md's figures, to their 4 decimals
    np.testing.assert_allclose(d.F, [[-44.8334, -5.1375, -8.1134]], atol=5e-5)
    np.testing.assert_allclose(d.G, [[-18.9510, 5.3578, -2.2036]], atol=5e-5)
    cl = closed_loop_poles(sys4, d.F, d.G)
    assert nearest_rel(cl, [complex(-1, lam3.imag), *sys4.poles[:2], *sys4.poles[4:]]) < 1e-9


def test_case4_left_eigenvectors_spill_over(sys4):
    # ERRATA E19: kept rows with left eigenvectors do not keep the poles
    e = sys4.eig()
    model = CallableReceptance(sys4.receptance, sys4.B, poles=e.values, right=e.left)
    lam3 = e.values[2]
    d = partial_assignment(model, [lam3], [complex(-1, lam3.imag)])
    cl = closed_loop_poles(sys4, d.F, d.G)
    assert nearest_rel(cl, [*e.values[:2], *e.values[4:]]) > 1e-3
