"""FSP filter design (Appendix B, ERRATA E31-E41): dissertation numbers and properties."""

import json

import control
import numpy as np
import pytest

from receptance.control.predictor import (
    ContinuousFilter,
    check_interpolation,
    design_continuous_filter,
    design_discrete_filter,
    poles_to_cancel,
)
from receptance.errors import DesignError

# ----------------------------------------------------------------- continuous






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
