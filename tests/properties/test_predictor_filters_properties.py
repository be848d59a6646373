"""Properties (hypothesis) of predictor_filters: moved from tests/unit/control/test_predictor_filters.py."""


import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from receptance.control.predictor import (
    check_interpolation,
    design_continuous_filter,
    design_discrete_filter,
)
from receptance.errors import DesignError


@settings(max_examples=40, deadline=None)
@given(
    tau=st.floats(0.0, 10.0),
    tau_f=st.floats(0.01, 2.0),
    w=st.lists(st.floats(0.1, 20.0), min_size=0, max_size=3, unique=True),
)
def test_continuous_interpolation_holds(tau, tau_f, w):
    w = sorted(w)
    if len(w) > 1 and np.min(np.diff(w)) < 0.2:
        w = w[:1]
    try:
        f = design_continuous_filter(tau, tau_f, w)
    except DesignError as exc:  # only for ill-conditioning, never for valid input
        assert "ill-conditioned" in str(exc)
        return
    # Absolute bounds by the number of resonances (docs/validation.md): over this domain the
    # largest residuals found (60000 random draws, then a differential-evolution search) are
    # 1.1e-15 (one), 2.1e-10 (two), 3.4e-5 (three, at w = 0.17, 19.76, 19.97, tau_f = 1.99,
    # tau = 6.7: a low resonance beside two close high ones); the bounds leave a margin of
    # 30-100. The old bound, 1e-7 |(j tau_f w + 1)^(2k+1)|, reached 1e4. A wrong coefficient
    # gives O(1).
    res = check_interpolation(f)["interpolation"]
    assert np.all(res <= {0: 0.0, 1: 1e-13, 2: 1e-8, 3: 1e-3}[len(w)])
    assert abs(f(0.0) - 1) < 1e-12
    assert f.order == 2 * len(w)
    # strictly proper with all k + 1 poles at -1/tau_f: stable
    assert len(f.den) == len(f.num) + 1
    np.testing.assert_allclose(
        f.den, tau_f ** (f.order + 1) * np.poly([-1 / tau_f] * (f.order + 1))
    )


@settings(max_examples=40, deadline=None)
@given(
    radii=st.lists(st.floats(0.3, 1.3), min_size=0, max_size=3),
    angles=st.lists(st.floats(0.05, 3.0), min_size=3, max_size=3),
    l=st.integers(1, 30),
    a=st.floats(0.05, 0.95),
)
def test_discrete_interpolation_holds(radii, angles, l, a):
    poles = [
        r * np.exp(1j * th * (i + 1) / 3)
        for i, (r, th) in enumerate(zip(radii, angles[: len(radii)], strict=True))
    ]
    try:
        f = design_discrete_filter(poles, l, a)
    except DesignError as exc:
        assert "ill-conditioned" in str(exc)
        return
    # 1 - z^-l phi(z) = P(z) / (z^l (z - a)^m): P vanishes at the poles and at z = 1
    # (relative to the size of its terms; the residual of 1 - z^-l phi itself is this
    # divided by |p^l (p - a)^m|, which is tiny for a near a pole)
    P, _ = f.error_polynomials()
    for z in list(f.poles) + [1.0]:
        size = np.sum(np.abs(P) * abs(z) ** np.arange(P.size - 1, -1, -1))
        assert abs(np.polyval(P, z)) <= 1e-12 * size
    res = check_interpolation(f)
    assert res["interpolation"].shape == (f.poles.size,)
    assert np.all(np.imag(f.num) == 0)
    np.testing.assert_allclose(f.den, np.poly([a] * f.order), atol=1e-14)
    # eq. 2.57: P(z) = beta(z) * (P / beta) with zero remainder
    num_s, _ = f.phi_s()
    P, _ = f.error_polynomials()
    beta = np.real(np.poly(f.poles)) if f.poles.size else np.ones(1)
    np.testing.assert_allclose(np.polymul(beta, num_s), P, atol=1e-8 * np.max(np.abs(P)))
