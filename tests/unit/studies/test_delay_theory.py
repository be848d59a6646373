"""The delay-robustness theory (issue 15, item 3): the exact loop at delays that fit no
step, the small-gain bound's inequality on random networks, the bound's use."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from receptance.errors import DesignError
from receptance.simulation.delay import schedule
from receptance.studies import delay as sd
from receptance.studies.sweep.theory import LinearLoop, monodromy, unstable_count


@pytest.fixture(scope="module")
def short():
    """Test case I's linear loop with a 0.5 s delay (small monodromy matrices)."""
    return sd.linear_case("case1").with_changes({"plant.delay": 0.5})


def test_whole_steps_give_the_sweeps_loop(short):
    a = sd.linear_loop(short, 0.2)
    b = LinearLoop.from_case(short, {"simulation.model_error.alpha_tau": 0.2})
    assert a.D == b.D == 60
    np.testing.assert_array_equal(a.Ap, b.Ap)
    z = np.exp(1j * np.linspace(0.1, 3.0, 7))
    np.testing.assert_array_equal(a.return_difference(z), b.return_difference(z))


@pytest.mark.parametrize("alpha", [0.0137, 0.5311, 0.9973, 1.4321])
def test_a_fractional_delay_counts_what_the_monodromy_has(short, alpha):
    """The augmented loop: the argument principle's count equals the eigenvalues of the
    dense closed-loop matrix beyond the circle (two independent constructions)."""
    loop = sd.linear_loop(short, alpha)
    assert loop.Ap.shape == (5, 5)  # [xi; the older command]
    R = np.exp(1e-3 * loop.Ts)
    mu = np.linalg.eigvals(monodromy(loop))
    assert unstable_count(loop) == int(np.sum(np.abs(mu) > R))


def test_the_exact_count_moves_continuously_with_the_delay(short):
    """Between two whole steps the fractional loop's spectral radius lies between theirs
    (monotone in the delay there) where the rounded loop jumps."""
    rho = [np.max(np.abs(np.linalg.eigvals(monodromy(sd.linear_loop(short, a)))))
           for a in (1.4, 1.41, 1.42)]  # 0.70, 0.705, 0.71 s: steps 70, 70.5, 71
    assert rho[0] != rho[1] != rho[2]
    assert min(rho[0], rho[2]) < rho[1] < max(rho[0], rho[2])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=25),
       st.lists(st.floats(-5.0, 5.0), min_size=25, max_size=25),
       st.floats(0.01, 0.35), st.sampled_from(["newest", "fifo"]))
def test_the_input_error_is_bounded_as_the_theory_says(d, v, A, order):
    """``||e||^2 <= n_w A ||Delta v||^2`` for any delays within ``tau0 +- A`` and either
    order: the inequality the small-gain bound rests on."""
    Ts, tau0, h = 0.1, 0.3, 0.01
    K = len(d)
    v = np.array(v[:K])
    tau = tau0 + A * np.array(d)[None, :]
    c = 10
    total = (K + 70) * c
    offset, start, live = schedule(tau, Ts, h, c, total, order)
    nom, _, nlive = schedule(np.full((1, K), tau0), Ts, h, c, total, order)
    vv = np.concatenate([v, [v[-1]]])

    def value(off, lv, j):
        k = (j - off) // c
        return np.where(lv, vv[np.minimum(k, K - 1)], 0.0)

    j = np.arange(total + 1)[:, None]
    s = np.concatenate([start[:, :, 0], np.ones((total + 1, 1))], axis=1)
    u = value(offset[:, :, 0], live[:, :, 0], j)
    u0 = value(nom[:, :1, 0], nlive[:, :1, 0], j)
    e2 = float(np.sum((u - u0) ** 2 * np.diff(s, axis=1))) * h
    dv = np.diff(np.concatenate([[0.0], v]))
    bound = sd.overlap(A, Ts) ** 2 * Ts * float(np.sum(dv ** 2))
    assert e2 <= bound * (1 + 1e-9) + 1e-12


def test_the_bound_guarantees_less_at_a_larger_mean_error():
    c = sd.linear_case("case1")
    a0, a1 = sd.guaranteed_amplitude(c, 0.0), sd.guaranteed_amplitude(c, 0.06)
    assert 0.0 < a1 < a0 < 0.5
    assert sd.guaranteed_amplitude(c, 0.2) == 0.0  # unstable at the mean delay
    g = sd.variation_gain(sd.linear_loop(c))
    assert sd.overlap(a0, 0.1) * g == pytest.approx(1.0, abs=1e-6)


def test_two_inputs_are_refused():
    c = sd.linear_case("case2")
    with pytest.raises(DesignError, match="one input"):
        sd.variation_gain(sd.linear_loop(c))


def test_the_resolvent_by_solve_equals_the_modal_one(short):
    """Where the eigenvector basis is well conditioned, the linear-solve fallback of
    ``theory._resolvent`` gives the modal form's ``(zI - A)^-1 B``; on Test case I's loop
    (whose filter matrix the fallback now takes) the return difference and the count agree
    with the modal path everywhere."""
    from receptance.studies.sweep import theory as th

    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) * 0.3
    B = rng.normal(size=(6, 2))
    z = 1.2 * np.exp(1j * np.linspace(0.0, 6.2, 40))
    modal = th._modal(A, B)
    assert modal[0] is not None
    np.testing.assert_allclose(th._resolvent((None, A, B), z), th._resolvent(modal, z),
                               rtol=1e-11, atol=1e-13)
    loop = sd.linear_loop(short, 0.3)
    zz = np.exp(1e-3 * loop.Ts) * np.exp(1j * np.linspace(0.01, 3.1, 64))
    default = loop.return_difference(zz)
    old = th._MODAL_COND
    try:
        th._MODAL_COND = np.inf  # the modal form for every matrix, as before the fallback
        modal_only = loop.return_difference(zz)
        n_modal = unstable_count(loop)
    finally:
        th._MODAL_COND = old
    np.testing.assert_allclose(default, modal_only, rtol=1e-5)
    assert unstable_count(loop) == n_modal


def test_a_defective_matrix_takes_the_solve_and_is_exact():
    """A Jordan block (the discrete FSP's delay chain is one at 0): the modal form is
    refused and ``(zI - J)^-1`` has the closed form ``1 / (z - a)^(j - i + 1)`` above the
    diagonal."""
    from receptance.studies.sweep import theory as th

    a, n = 0.4, 5
    J = a * np.eye(n) + np.eye(n, k=1)
    modal = th._modal(J, np.eye(n))
    assert modal[0] is None
    z = np.array([1.1, -0.7 + 0.5j, 2j])
    R = th._resolvent(modal, z)
    i, j = np.indices((n, n))
    exact = np.where(j >= i, 1.0 / (z[:, None, None] - a) ** (j - i + 1), 0.0)
    np.testing.assert_allclose(R, exact, rtol=1e-12, atol=1e-14)
