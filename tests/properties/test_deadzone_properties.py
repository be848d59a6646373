"""Properties (hypothesis) of deadzone: moved from tests/unit/control/test_deadzone.py."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from receptance.control.nonlinear import (
    compensation_error,
    compensation_error_bound,
    dead_zone,
    describing_function,
    exact_inverse,
)
from tests.unit.control.test_deadzone import _piecewise, breaks, finite, pos_breaks


@given(u=finite, r=breaks, l=breaks)
def test_dead_zone_matches_eq_2_33(u, r, l):
    assert dead_zone(u, r, l) == pytest.approx(_piecewise(u, r, l), abs=1e-12)


@given(v=finite, r=breaks, l=breaks)
def test_exact_inverse_is_a_right_inverse(v, r, l):
    out = dead_zone(exact_inverse(v, r, l), r, l)
    # exact in real arithmetic; in floating point up to one rounding of v + b
    assert abs(out - v) <= 2 * np.finfo(float).eps * (abs(v) + max(r, l))
    assert exact_inverse(0.0, r, l) == 0.0


@settings(max_examples=300)
@given(v=finite, r=pos_breaks, l=pos_breaks, beta=st.floats(0.1, 1e6))
def test_smooth_inverse_error_within_bound_exact_estimates(v, r, l, beta):
    eps = float(compensation_error(v, r, l, beta))
    bound = compensation_error_bound(r, l, beta)
    tol = 4 * np.finfo(float).eps * (abs(v) * (1 + beta) + r + l)
    assert abs(eps) <= float(bound.sup) + tol
    assert eps == pytest.approx(float(bound.error(v)), abs=tol)
    # exact compensation beyond |v| >= b / beta
    if v >= r / beta or v <= -l / beta:
        assert abs(eps) <= tol
    # the printed bound |eps| <= |beta v - b| (section 3, ERRATA E8) on the active band
    if 0 < beta * v < r:
        assert abs(eps) <= r - beta * v + tol
    if -l < beta * v < 0:
        assert abs(eps) <= l + beta * v + tol


@settings(max_examples=300)
@given(
    v=finite, r=pos_breaks, l=pos_breaks, rh=breaks, lh=breaks, beta=st.floats(0.1, 1e6)
)
def test_smooth_inverse_error_within_bound_wrong_estimates(v, r, l, rh, lh, beta):
    eps = float(compensation_error(v, r, l, beta, right_hat=rh, left_hat=lh))
    b = compensation_error_bound(r, l, beta, right_hat=rh, left_hat=lh)
    tol = 4 * np.finfo(float).eps * (abs(v) * (1 + beta) + r + l + rh + lh)
    side = float(b.sup_right) if v > 0 else float(b.sup_left)
    assert abs(eps) <= side + tol
    assert eps == pytest.approx(float(b.error(v)), abs=tol)
    if v >= float(b.v_right):
        assert eps == pytest.approx(rh - r, abs=tol)
    if v <= -float(b.v_left):
        assert eps == pytest.approx(l - lh, abs=tol)


@given(
    a1=st.floats(1e-3, 1e3), a2=st.floats(1e-3, 1e3), d=pos_breaks, l=pos_breaks
)
def test_describing_function_is_monotone_in_unit_interval(a1, a2, d, l):
    lo, hi = sorted((a1, a2))
    for left in (None, l):
        n_lo, n_hi = describing_function([lo, hi], d, left)
        assert 0.0 <= n_lo <= n_hi < 1.0
        if lo > max(d, l) and hi > lo * (1 + 1e-6):
            assert n_hi > n_lo
