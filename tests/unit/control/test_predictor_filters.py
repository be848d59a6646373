"""FSP filter design (Appendix B, ERRATA E31-E41): dissertation numbers and properties."""

import json

import control
import numpy as np
import pytest

from receptance.control.predictor import (
    ContinuousFilter,
    DiscreteFilter,
    check_interpolation,
    design_continuous_filter,
    design_discrete_filter,
    poles_to_cancel,
)
from receptance.errors import DesignError

# ----------------------------------------------------------------- continuous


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


def test_two_resonances_need_the_corrected_B6_sign():
    """With w = {1, 2} the printed B.6 row [0, -w^2, 0, -w^4] leaves residuals (E35)."""
    tau, tau_f, w = 5.0, 0.5, np.array([1.0, 2.0])
    f = design_continuous_filter(tau, tau_f, w)
    assert np.all(check_interpolation(f)["interpolation"] < 1e-12)
    k = 4
    rows, rhs = [], []
    for wi in w:
        t = (1j * tau_f * wi + 1) ** (k + 1) * np.exp(1j * wi * tau)
        rows += [[wi, 0, -(wi**3), 0], [0, -(wi**2), 0, -(wi**4)]]  # printed signs
        rhs += [t.imag, t.real - 1]
    a = np.linalg.solve(rows, rhs)
    printed = ContinuousFilter(np.r_[a[::-1], 1.0], f.den, tau, tau_f, (1.0, 2.0))
    res = check_interpolation(printed)["interpolation"]
    assert np.all(res > 0.05)




def test_continuous_filter_evaluation_and_interop():
    f = design_continuous_filter(5.0, 0.5, 1.0)
    tf = f.to_control()
    assert isinstance(tf, control.TransferFunction)
    s = np.array([0.3j, 1 + 2j, -0.5])
    np.testing.assert_allclose(tf(s), f(s), rtol=1e-12)
    A, B, C, D = f.ss()
    H = (C @ np.linalg.solve(s[:, None, None] * np.eye(3) - A, np.broadcast_to(B, (3, 3, 1))))[
        :, 0, 0
    ] + D[0, 0]
    np.testing.assert_allclose(H, f(s), rtol=1e-12)
    d = json.loads(json.dumps(f.to_dict()))
    assert d["domain"] == "s"
    np.testing.assert_allclose(d["num"], f.num)
    np.testing.assert_allclose(d["den"], f.den)
    assert set(d["residuals"]) == {"interpolation", "dc"}


def test_filter_without_resonances_is_first_order_lag():
    f = design_continuous_filter(1.0, 0.2, [])
    np.testing.assert_allclose(f.num, [1.0])
    np.testing.assert_allclose(f.den, [0.2, 1.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(tau=5.0, tau_f=0.0, resonances=[1.0]), "tau_f"),
        (dict(tau=5.0, tau_f=-0.5, resonances=[1.0]), "tau_f"),
        (dict(tau=-1.0, tau_f=0.5, resonances=[1.0]), "tau"),
        (dict(tau=5.0, tau_f=0.5, resonances=[0.0]), "> 0"),
        (dict(tau=5.0, tau_f=0.5, resonances=[1.0, 1.0]), "distinct"),
        (dict(tau=5.0, tau_f=0.5, resonances=[np.nan]), "finite"),
    ],
)
def test_continuous_bad_input(kwargs, match):
    with pytest.raises(DesignError, match=match):
        design_continuous_filter(**kwargs)


# ------------------------------------------------------------------- discrete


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


def test_discrete_filter_single_member_of_pair_and_real_pole():
    z = 1.02 * np.exp(0.3j)
    f1 = design_discrete_filter([z], 4, 0.5)
    f2 = design_discrete_filter([z, np.conj(z)], 4, 0.5)
    np.testing.assert_allclose(f1.num, f2.num, rtol=1e-12)
    assert f1.poles.size == 2
    f3 = design_discrete_filter([1.1, z], 3, 0.7)
    assert f3.order == 4
    assert np.all(check_interpolation(f3)["interpolation"] < 1e-10)


def test_no_pole_gives_unit_filter():
    f = design_discrete_filter([], 5, 0.3)
    np.testing.assert_allclose(f(np.array([0.5, 1.0, 2j])), 1.0, atol=1e-14)


def test_higher_order_adds_dc_multiplicity():
    z = 1.01 * np.exp(0.2j)
    f = design_discrete_filter([z], 5, 0.6, order=4)
    assert f.dc_order == 2
    P, Q = f.error_polynomials()
    assert abs(np.polyval(P, 1.0)) < 1e-12
    assert abs(np.polyval(np.polyder(P), 1.0)) < 1e-11
    assert np.all(check_interpolation(f)["interpolation"] < 1e-11)




def test_discrete_filter_interop_and_json(sys4):
    f = design_discrete_filter(poles_to_cancel(sys4, 0.1), 10, np.exp(-0.5), Ts=0.1)
    tf = f.to_control()
    assert tf.dt == 0.1
    z = np.exp(1j * np.array([0.1, 0.7, 2.0]))
    np.testing.assert_allclose(tf(z), f(z), rtol=1e-12)
    d = json.loads(json.dumps(f.to_dict()))
    assert d["domain"] == "z" and d["delay_steps"] == 10
    np.testing.assert_allclose([complex(p) for p in d["poles"]], f.poles, rtol=1e-15)
    np.testing.assert_allclose(d["num"], f.num)


def test_poles_to_cancel_selection(sys1, sys4):
    p1 = poles_to_cancel(sys1, 0.1)
    np.testing.assert_allclose(np.sort_complex(p1), np.sort_complex(np.exp([0.1j, -0.1j])))
    assert poles_to_cancel(sys4, 0.1).size == 2
    assert poles_to_cancel(sys4, 0.1, margin=0.9).size == 4  # + the -0.8848 pair
    assert poles_to_cancel(sys4, 0.1, margin=1.0).size == 6
    with pytest.raises(DesignError, match="margin"):
        poles_to_cancel(sys4, 0.1, margin=-1)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (([1.1], 3, 0.0), {}, "between 0 and 1"),
        (([1.1], 3, 1.0), {}, "between 0 and 1"),
        (([1.1], 3, -0.2), {}, "between 0 and 1"),
        (([1.1], 0, 0.5), {}, "delay_steps"),
        (([1.1, 1.1], 3, 0.5), {}, "twice"),
        (([1.0], 3, 0.5), {}, "z = 1"),
        (([0.0], 3, 0.5), {}, "z = 0"),
        (([1.1, 1.2j], 3, 0.5), {"order": 2}, "order"),
        (([1.1], 3, 0.5), {"order": 1.5}, "whole"),
    ],
)
def test_discrete_bad_input(args, kwargs, match):
    with pytest.raises(DesignError, match=match):
        design_discrete_filter(*args, **kwargs)
