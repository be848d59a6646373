"""Frequency views, properties: on random damped plants and gains, the exact stability of the
delayed loop agrees with the Nyquist criterion on its frequency response, and the delay
margin is the delay at which the loop loses stability."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from receptance.control import frequency as fr
from receptance.control.nonlinear.loops import loop_from_callable, nyquist_unstable_count
from receptance.models.system import SecondOrderSystem


def _plant(seed: int, n: int) -> tuple[SecondOrderSystem, np.ndarray, np.ndarray]:
    """A damped (open-loop stable) chain of n masses, one input at mass 1, random gains."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(0.5, 4.0, n)
    c = rng.uniform(0.05, 0.6, n)
    K = np.diag(k + np.r_[k[1:], 0.0]) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    C = np.diag(c + np.r_[c[1:], 0.0]) - np.diag(c[1:], 1) - np.diag(c[1:], -1)
    M = np.diag(rng.uniform(0.5, 2.0, n))
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    F = rng.uniform(-1.5, 0.3, (1, n))
    G = rng.uniform(-1.5, 0.5, (1, n))
    return SecondOrderSystem(M, C, K, B), F, G


@given(st.integers(0, 10_000), st.integers(1, 2), st.just(0.0) | st.floats(0.01, 2.0))
@settings(max_examples=15, deadline=None)
def test_delayed_stability_agrees_with_the_nyquist_count_of_the_loop(seed, n, delay):
    sys_, F, G = _plant(seed, n)
    assert np.all(sys_.poles.real < 0)  # P = 0 unstable open-loop poles

    def L(w: np.ndarray) -> np.ndarray:  # the loop at w >= 0 (the count starts at w = 0)
        s = 1j * np.atleast_1d(np.asarray(w, dtype=float))
        Q = (s[:, None, None] * F + G) @ sys_.receptance_input(s)
        return -Q[:, 0, 0] * np.exp(-s * delay)

    w = np.geomspace(1e-3, 300.0, 3000)  # |L| < 0.02 beyond: L ~ F / (M j w)
    assume(np.min(np.abs(1 + L(w))) > 1e-3)  # not marginal
    loop = fr.open_loop(sys_, F, G, w, delay=delay)
    assert np.allclose(loop.values[:, 0, 0], L(w), rtol=1e-12, atol=0)
    count = nyquist_unstable_count(loop_from_callable(L, omega=w), 1.0, open_loop_unstable=0)
    assert fr.closed_loop_stable(sys_, F, G, delay=delay) is (count == 0)


@given(st.integers(0, 10_000), st.integers(1, 2))
@settings(max_examples=8, deadline=None)
def test_the_delay_margin_is_where_the_delayed_loop_loses_stability(seed, n):
    sys_, F, G = _plant(seed, n)
    assume(fr.closed_loop_stable(sys_, F, G))
    loop = fr.open_loop(sys_, F, G, fr.frequency_grid(sys_, points=800))
    m = fr.margins(loop)
    assume(np.isfinite(m.delay_margin) and 1e-3 < m.delay_margin < 50.0)
    assert fr.closed_loop_stable(sys_, F, G, delay=0.97 * m.delay_margin)
    assert not fr.closed_loop_stable(sys_, F, G, delay=1.03 * m.delay_margin)
