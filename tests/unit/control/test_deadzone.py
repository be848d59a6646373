"""Dead zone (eq. 2.33), its inverses (3.2-3.4) and describing functions (2.35-2.37, App. A)."""

import numpy as np
import pytest
from hypothesis import strategies as st
from scipy.integrate import quad

from receptance.control import nonlinear as dzm
from receptance.control.nonlinear import (
    DeadZone,
    compensation_error,
    compensation_error_bound,
    dead_zone,
    dead_zone_harmonics,
    describing_function,
    exact_inverse,
    first_harmonic,
    negative_inverse_describing_function,
    smooth_inverse,
)
from receptance.errors import ModelError, ReceptanceError

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
breaks = st.floats(0, 5, allow_nan=False, allow_infinity=False)
pos_breaks = st.floats(0.01, 5, allow_nan=False, allow_infinity=False)


def _piecewise(u: float, r: float, l: float) -> float:
    """Eq. (2.33) written out branch by branch (independent of the implementation)."""
    if u > r:
        return u - r
    if u < -l:
        return u + l
    return 0.0


# --------------------------------------------------------------------- nonlinearity


def test_dead_zone_broadcasts_over_batch_and_per_scenario_break_points():
    rng = np.random.default_rng(0)
    u = rng.normal(scale=2.0, size=(7, 3))
    right = rng.uniform(0, 1, size=(7, 3))  # one true dead zone per scenario
    left = rng.uniform(0, 1, size=(3,))
    out = dead_zone(u, right, left)
    assert out.shape == (7, 3)
    ref = np.array([[_piecewise(u[i, j], right[i, j], left[j]) for j in range(3)] for i in range(7)])
    np.testing.assert_allclose(out, ref, atol=1e-14)
    dz = DeadZone([0.9, 0.2, 0.0], [0.75, 0.4, 0.0])
    ref2 = np.array([[_piecewise(u[i, j], dz.right[j], dz.left[j]) for j in range(3)] for i in range(7)])
    np.testing.assert_allclose(dz.apply(u), ref2, atol=1e-14)
    np.testing.assert_allclose(dz(u), ref2, atol=1e-14)
    # the last input has no dead zone: identity
    np.testing.assert_array_equal(dz.apply(u)[:, 2], u[:, 2])


@pytest.mark.parametrize(
    "right, left",
    [(-0.1, 0.5), (0.5, -0.75), (np.nan, 0.5), (0.5, np.inf), ([0.5, -1e-9], [0.5, 0.5])],
)
def test_bad_break_points_raise_model_error(right, left):
    with pytest.raises(ModelError, match="left|right"):
        DeadZone(right, left)
    with pytest.raises(ReceptanceError):
        dead_zone(1.0, right, left)
    with pytest.raises(ModelError):
        exact_inverse(1.0, right, left)
    with pytest.raises(ModelError):
        smooth_inverse(1.0, right, left, 10.0)


def test_dead_zone_object_validation_and_views():
    dz = DeadZone(0.5)
    assert dz.is_symmetric and dz.m == 1
    assert not DeadZone(0.9, 0.75).is_symmetric
    assert DeadZone([0.5, 0.2], 0.1).left.tolist() == [0.1, 0.1]
    with pytest.raises(ModelError, match="one per input"):
        DeadZone([0.5, 0.2], [0.1, 0.2, 0.3])
    with pytest.raises(ModelError, match="out of range"):
        dz.channel(1)
    with pytest.raises(ValueError):
        dz.right[0] = 1.0  # read-only
    with pytest.raises(ModelError, match="beta"):
        smooth_inverse(1.0, 0.5, 0.5, 0.0)


# ------------------------------------------------------------------------- inverses


def test_exact_inverse_is_bitwise_exact_on_representable_sums():
    v = np.arange(-4096, 4097) / 1024.0
    u_hat = exact_inverse(v, 0.5, 0.75)
    np.testing.assert_array_equal(dead_zone(u_hat, 0.5, 0.75), v)
    # changeable estimates: per-scenario (batch, m) arrays broadcast
    est = np.array([[0.5], [0.25]])
    assert exact_inverse(np.ones((2, 1)), est, est).tolist() == [[1.5], [1.25]]






def test_compensation_error_bound_is_attained_and_shrinks_with_beta():
    r, l = 0.9, 0.75
    for beta in (1.0, 10.0, 1e3, 1e6):
        b = compensation_error_bound(r, l, beta)
        assert float(b.sup_right) == pytest.approx(r / (1 + beta))
        # attained at v = b_r / (1 + beta), where gamma(v) lands on the break point
        v_star = r / (1 + beta)
        assert abs(float(compensation_error(v_star, r, l, beta))) == pytest.approx(
            float(b.sup_right), rel=1e-9
        )
        v = np.linspace(-2 * l / beta, 2 * r / beta, 2001)
        eps = compensation_error(v, r, l, beta)
        assert np.max(np.abs(eps)) <= float(b.sup) * (1 + 1e-9)
        # ERRATA E8 (with E5): eps = beta v - b_r exactly on b_r/(1+beta) <= v < b_r/beta, -v below
        band = (v >= r / (1 + beta)) & (v < r / beta)
        np.testing.assert_allclose(eps[band], beta * v[band] - r, atol=1e-12)
        low = (v > 0) & (v < r / (1 + beta))
        np.testing.assert_allclose(eps[low], -v[low], atol=1e-12)
    sups = [float(compensation_error_bound(r, l, b).sup) for b in (1, 10, 100, 1e4)]
    assert all(a > b for a, b in zip(sups, sups[1:], strict=False))


def test_compensation_error_with_wrong_estimates_has_steady_offset():
    # over-estimated right break point: the large-signal error is b_r_hat - b_r
    eps = compensation_error(np.array([2.0, 5.0]), 0.5, 0.5, 1e6, right_hat=0.7)
    np.testing.assert_allclose(eps, 0.2, atol=1e-12)
    # under-estimated left magnitude: the output is 0.3 short of v < 0, so eps = b_l - b_l_hat
    eps = compensation_error(np.array([-2.0, -5.0]), 0.5, 0.5, 1e6, left_hat=0.2)
    np.testing.assert_allclose(eps, 0.3, atol=1e-12)


# --------------------------------------------------------------- describing function
def test_describing_function_closed_form_and_limits():
    d = 0.5
    A = np.array([0.1, 0.3, 0.5])
    np.testing.assert_array_equal(describing_function(A, d), 0.0)  # A <= delta
    assert float(describing_function(1e9, d)) == pytest.approx(1.0, abs=1e-8)
    # ERRATA E13: the integral with the lower limit asin(delta/A) equals the closed form
    # 0.3910 at A = 1, delta = 0.5; the printed lower limit 0 gives 0.3634
    phi = np.arcsin(0.5)
    b1 = 4 / np.pi * quad(lambda t: (np.sin(t) - 0.5) * np.sin(t), phi, np.pi / 2)[0]
    b1_printed = 4 / np.pi * quad(lambda t: (np.sin(t) - 0.5) * np.sin(t), 0, np.pi / 2)[0]
    assert float(describing_function(1.0, 0.5)) == pytest.approx(b1, abs=1e-12)
    assert round(b1, 4) == 0.3910 and round(b1_printed, 4) == 0.3634
    np.testing.assert_array_equal(negative_inverse_describing_function([0.2, 0.5], d), -np.inf)
    assert float(negative_inverse_describing_function(1e9, d)) == pytest.approx(-1.0, abs=1e-8)
    # no dead zone: unit gain
    np.testing.assert_allclose(describing_function([0.1, 3.0], 0.0), 1.0)




@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, [1.0, -0.5]])
def test_bad_amplitude_raises(bad):
    with pytest.raises(ModelError, match="amplitude"):
        describing_function(bad, 0.5)
    with pytest.raises(ModelError, match="amplitude"):
        first_harmonic(DeadZone(0.5), bad)
    with pytest.raises(ModelError, match="amplitude"):
        dead_zone_harmonics(bad, 0.5)


def test_numeric_first_harmonic_equals_closed_forms_on_a_grid():
    A = np.geomspace(0.05, 50, 60)
    A_adaptive = A[::12]  # the adaptive quadrature is slower: a coarser grid
    for r, l in [(0.5, 0.5), (0.9, 0.75), (0.2, 1.3), (0.0, 0.4)]:
        dz = DeadZone(r, l)
        for bias in (0.0, 0.3, -1.1):
            # split Gauss-Legendre (break points given) and adaptive quadrature (none given)
            for amps, bps in ((A, (r, -l)), (A_adaptive, None)):
                cf = dead_zone_harmonics(amps, r, l, bias=bias)
                nh = first_harmonic(dz, amps, bias=bias, breakpoints=bps)
                np.testing.assert_allclose(nh.b1, cf.b1, atol=1e-9)
                np.testing.assert_allclose(nh.a0, cf.a0, atol=1e-9)
                np.testing.assert_allclose(nh.a1, 0.0, atol=1e-9)  # static, single-valued
                np.testing.assert_allclose(nh.N, cf.N, atol=1e-9)
        # zero bias: the real describing function (2.37) / its asymmetric form
        np.testing.assert_allclose(
            first_harmonic(dz, A, breakpoints=(r, -l)).N.real, describing_function(A, r, l),
            atol=1e-9,
        )
    # symmetric: no output mean (odd map)
    np.testing.assert_allclose(first_harmonic(DeadZone(0.5), A, breakpoints=(0.5, -0.5)).a0, 0.0,
                               atol=1e-12)


def test_asymmetric_harmonics_mean_matches_sampled_average():
    # independent check of the bias term: plain average of rho over a dense uniform sampling
    r, l = 0.9, 0.75
    theta = np.linspace(0, 2 * np.pi, 400001)[:-1]
    for A, B in [(1.0, 0.0), (2.0, 0.4), (0.8, -0.3)]:
        out = dead_zone(B + A * np.sin(theta), r, l)
        h = dead_zone_harmonics(A, r, l, bias=B)
        assert float(h.mean) == pytest.approx(out.mean(), abs=1e-6)
        assert float(h.b1) == pytest.approx(2 * np.mean(out * np.sin(theta)), abs=1e-6)
    assert float(dead_zone_harmonics(1.0, r, l).mean) < 0  # larger right break point


def test_first_harmonic_of_other_static_maps():
    # saturation at 1 has the classical describing function; a cubic has N = 3A^2/4
    A = np.array([0.5, 2.0, 5.0])
    sat = first_harmonic(lambda u: np.clip(u, -1, 1), A, breakpoints=(1.0, -1.0))
    x = np.minimum(1 / A, 1.0)
    ref = np.where(A > 1, 2 / np.pi * (np.arcsin(x) + x * np.sqrt(1 - x * x)), 1.0)
    np.testing.assert_allclose(sat.N.real, ref, atol=1e-12)
    cubic = first_harmonic(lambda u: float(u) ** 3, A)  # scalar-only callable, adaptive
    np.testing.assert_allclose(cubic.N.real, 0.75 * A**2, rtol=1e-10)
    # an ideal relay (a jump at 0): N = 4 / (pi A)
    relay = first_harmonic(np.sign, A, breakpoints=(0.0,))
    np.testing.assert_allclose(relay.N.real, 4 / (np.pi * A), rtol=1e-12)


# ------------------------------------------------------------ python-control interop
def test_python_control_subclass_and_cross_check():
    import control

    DZ = dzm.DeadZoneNonlinearity(0.5)
    assert isinstance(DZ, control.DescribingFunctionNonlinearity)
    assert DZ(0.7) == pytest.approx(0.2) and DZ(-0.3) == 0.0
    A = np.linspace(0.3, 4.0, 25)
    ours = describing_function(A, 0.5)
    # dispatch only: control.describing_function calls our subclass's method (our own formula)
    np.testing.assert_allclose(control.describing_function(DZ, A).real, ours, atol=1e-15)
    # independent: python-control's own closed form for saturation, since a unit-slope dead
    # zone is u - sat(u) with the same break points, so N_dz = 1 - N_sat
    sat = control.saturation_nonlinearity(0.5)
    np.testing.assert_allclose(1 - control.describing_function(sat, A), ours, atol=1e-14)
    with pytest.warns(UserWarning, match="asymmetric"):
        sat_asym = control.saturation_nonlinearity(0.9, -0.75)
    big = A[A > 0.9]  # its closed form assumes A beyond both break points
    np.testing.assert_allclose(
        1 - control.describing_function(sat_asym, big).real,
        describing_function(big, 0.9, 0.75), atol=1e-14,
    )
    # python-control's generic numerical integration of the same map (a plain-Python copy of
    # eq. 2.33, so that the 4000-point rectangle rule is quick)
    generic = control.describing_function(
        lambda x: _piecewise(x, 0.5, 0.5), A, num_points=4000, try_method=False
    )
    np.testing.assert_allclose(generic.real, ours, atol=2e-6)
    np.testing.assert_allclose(generic.imag, 0.0, atol=1e-12)
    asym = dzm.DeadZoneNonlinearity(0.9, 0.75)
    generic = control.describing_function(
        lambda x: _piecewise(x, 0.9, 0.75), A, num_points=4000, try_method=False
    )
    np.testing.assert_allclose(control.describing_function(asym, A).real, generic.real, atol=2e-6)
    with pytest.raises(ValueError):
        DZ.describing_function(-1.0)
    assert DZ.describing_function(0.0) == 0.0
