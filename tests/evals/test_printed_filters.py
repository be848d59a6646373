"""The printed FSP filter coefficients of Appendix B and Chapter 4 (control/predictor/filters.py)."""


import numpy as np

from receptance.control.predictor import (
    DiscreteFilter,
    check_interpolation,
    design_continuous_filter,
    design_discrete_filter,
    poles_to_cancel,
)


def test_case_I_filter_reproduces_printed_coefficients():
    f = design_continuous_filter(tau=5.0, tau_f=0.5, resonances=[1.0])
    a1, a2 = f.coefficients
    # printed: (-0.3894 s^2 + 0.1503 s + 1) / (0.5 s + 1)^3
    assert round(a1, 4) == 0.1503
    assert round(a2, 4) == -0.3894
    np.testing.assert_allclose(f.den, [0.125, 0.75, 1.5, 1.0], rtol=1e-14)
    assert f.order == 2
    assert np.all(f.residuals["interpolation"] < 1e-12)
    assert f.residuals["dc"] < 1e-14


def test_case_III_filter_matches_corrected_a2():
    f = design_continuous_filter(tau=0.1, tau_f=0.02, resonances=38.2093)
    a1, a2 = f.coefficients
    assert round(a1, 5) == -0.02523
    # printed -0.0005130 is a digit transposition of -0.0005103 (ERRATA E39)
    assert round(a2, 7) == -0.0005103
    assert round(a2, 7) != -0.0005130
    assert np.all(f.residuals["interpolation"] < 1e-12)


def test_case_IV_filter_reproduces_printed_coefficients(sys4):
    Ts = 0.1  # tau = 1 s, l = 10
    p = poles_to_cancel(sys4, Ts)
    assert p.size == 2
    np.testing.assert_allclose(np.log(p) / Ts, [0.0947 + 2.5229j, 0.0947 - 2.5229j], atol=1e-4)
    f = design_discrete_filter(p, delay_steps=10, a=np.exp(-0.5), Ts=Ts)
    # printed: (z^3 - 1.273 z^2 - 0.6766 z + 1.011) / (z^3 - 1.82 z^2 + 1.104 z - 0.2231)
    np.testing.assert_array_equal(np.round(f.num, 3)[[0, 1, 3]], [1.0, -1.273, 1.011])
    assert round(f.num[2], 4) == -0.6766
    np.testing.assert_array_equal(np.round(f.den, 3)[:3], [1.0, -1.82, 1.104])
    assert round(f.den[3], 4) == -0.2231
    assert f.order == 3 and f.delay_steps == 10
    assert np.all(f.residuals["interpolation"] < 1e-12)
    assert f.residuals["dc"] < 1e-12
    assert np.all(np.isreal(f.num))


def test_case_IV_with_rounded_a_misses_printed_digit(sys4):
    """a = 0.6065 exactly gives -0.6776 for the z coefficient (ERRATA E41)."""
    f = design_discrete_filter(poles_to_cancel(sys4, 0.1), 10, 0.6065)
    assert round(f.num[2], 4) == -0.6776


def test_printed_B8_B10_fail(sys4):
    """The printed right-hand sides of B.8 and B.10 break phi(1) = 1 and the cancellation."""
    p = poles_to_cancel(sys4, 0.1)
    a, l, m = np.exp(-0.5), 10, 3
    q = p[0]
    rows = np.array([[1, 1, 1], [q**2, q, 1], [np.conj(q) ** 2, np.conj(q), 1]])
    rhs = np.array([(1 - a) ** m, q**l * (q - a) ** m, np.conj(q**l * (q - a) ** m)])
    b = np.linalg.solve(rows, rhs).real
    wrong = DiscreteFilter(np.r_[1.0, b], np.poly([a] * 3), l, a, p)
    res = check_interpolation(wrong)
    assert res["dc"] > 1.0 and np.all(res["interpolation"] > 1.0)
