"""Runtime filtered Smith predictors: Smith-predictor property, internal stability, errors.

The reference loops here are written out independently of ``linear_loop``: a
delay-free state-feedback loop and a zero-delay FSP loop, both stepped with the
exact ZOH of the plant.
"""

import warnings

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from receptance.control.predictor import (
    ContinuousFSP,
    DiscreteFSP,
    NoPredictor,
    Predictor,
    design_continuous_filter,
    design_discrete_filter,
    is_internally_stable,
    linear_loop,
    poles_to_cancel,
)
from receptance.errors import DesignError, SimulationError
from receptance.models.lti import DiscreteStateSpace, discretize
from receptance.models.system import SecondOrderSystem


# ----------------------------------------------------------------- helpers
def sampled_gains(sys_, Ts, z_poles):
    """F, G with eig(Ad + Bd [G F]) = z_poles (v = F x' + G x)."""
    zoh = sys_.zoh(Ts)
    with warnings.catch_warnings():
        # multi-input: the iterations only refine robustness, the poles are placed anyway
        warnings.filterwarnings("ignore", "Convergence was not reached")
        K = -sig.place_poles(zoh.Ad, zoh.Bd, z_poles).gain_matrix
    return K[:, sys_.n :], K[:, : sys_.n]


def continuous_gains(sys_, poles):
    A, Bs = sys_.first_order()
    K = -sig.place_poles(A, Bs, poles).gain_matrix
    return K[:, sys_.n :], K[:, : sys_.n]


def delay_free_loop(plant, h, F, G, steps, xi0=None, r=None):
    """xi[k], v[k] of v = F x' + G x + r without delay, plant by exact ZOH at h."""
    zoh = plant.zoh(h)
    n = plant.n
    Kc = np.hstack([G, F])
    xi = np.zeros(2 * n) if xi0 is None else np.array(xi0, dtype=float)
    xs, vs = [], []
    for k in range(steps):
        v = Kc @ xi + (0 if r is None else r[k])
        xs.append(xi.copy())
        vs.append(v)
        xi = zoh.Ad @ xi + zoh.Bd @ v
    return np.array(xs), np.array(vs)


def zero_delay_fsp_loop(plant, model_zoh, phi, F, G, steps, xi0):
    """The same FSP structure with tau = 0 (eq. 2.54 with l = 0, unstable form is fine here)."""
    zoh = plant.zoh(model_zoh.Ts)
    n = plant.n
    Kc = np.hstack([G, F])
    xi = np.array(xi0, dtype=float)
    xm = np.zeros(2 * n)
    phi.reset(1)
    vs = []
    for k in range(steps):
        e = (xi - xm)[None, :]
        if k == 0:
            phi.start(e)  # zero continuous filter state (matters for a FOH phi)
        xf = xm + (e[0] if phi is None else phi.step(e)[0])
        v = Kc @ xf
        vs.append(v)
        xi = zoh.Ad @ xi + zoh.Bd @ v
        xm = model_zoh.Ad @ xm + model_zoh.Bd @ v
    return np.array(vs)


@pytest.fixture
def case4(sys4):
    Ts = 0.1
    filt = design_discrete_filter(poles_to_cancel(sys4, Ts), 10, np.exp(-0.5), Ts=Ts)
    lam = sys4.poles.copy()
    mu = lam.copy()
    mu[2:4] = -1 + 1j * lam[2:4].imag  # the unstable pair to -1 +- 2.5229j, others kept
    F, G = sampled_gains(sys4, Ts, np.exp(mu * Ts))
    return sys4, filt, F, G, Ts


@pytest.fixture
def case1(sys1):
    F, G = continuous_gains(sys1, [-1 + 1j, -1 - 1j, -1 + 2j, -1 - 2j])
    filt = design_continuous_filter(5.0, 0.5, [1.0])
    return sys1, filt, F, G


# ----------------------------------------------------------- the stable form
def test_case4_gains_are_the_sampled_no_spillover_design(case4):
    _, _, F, G, _ = case4
    # ERRATA E19: F = [-40.0245, -3.9307, -7.0637], G = [-3.8827, 7.1916, 0.5330]
    np.testing.assert_allclose(F[0], [-40.0245, -3.9307, -7.0637], atol=6e-5)
    np.testing.assert_allclose(G[0], [-3.8827, 7.1916, 0.5330], atol=6e-5)


def test_stable_form_equals_eq_2_55(case4):
    sys4, filt, _, _, Ts = case4
    pred = DiscreteFSP(sys4, 1.0, filt, Ts)
    ss = pred.state_space()
    z = np.exp(np.array([0.05 + 0.3j, 0.4 + 1.1j, -0.2 + 2.5j, 0.01]))
    H = ss.frequency_response(z)
    zoh = sys4.zoh(Ts)
    T = np.linalg.solve(
        z[:, None, None] * np.eye(6) - zoh.Ad, np.broadcast_to(zoh.Bd.astype(complex), (4, 6, 1))
    )
    g = 1 - z**-10 * filt(z)
    np.testing.assert_allclose(H[:, :, :1], g[:, None, None] * T, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(H[:, :, 1:], filt(z)[:, None, None] * np.eye(6), atol=1e-13)
    # and near the cancelled unstable pole the predictor stays finite
    p = filt.poles[0] * (1 + 1e-7)
    assert np.all(np.isfinite(ss.frequency_response(p)))
    assert pred.cancellation_residual < 1e-12


def test_realised_poles_inside_unit_circle(case4, sys1):
    sys4, filt, _, _, Ts = case4
    pred = DiscreteFSP(sys4, 1.0, filt, Ts)
    st_ = is_internally_stable(pred)
    assert st_
    stable_part = np.abs(np.exp(sys4.poles * Ts))[np.abs(np.exp(sys4.poles * Ts)) < 1]
    assert st_.spectral_radius == pytest.approx(max(stable_part.max(), filt.a), rel=1e-6)
    # Test case I, discrete FSP cancelling the undamped pair e^{+-0.1j}
    f1 = design_discrete_filter(poles_to_cancel(sys1, 0.1), 50, 0.8, Ts=0.1)
    assert is_internally_stable(DiscreteFSP(sys1, 5.0, f1, 0.1))


def test_runtime_equals_state_space_block(case4):
    rng = np.random.default_rng(7)  # this test's own stream
    sys4, filt, _, _, Ts = case4
    pred = DiscreteFSP(sys4, 1.0, filt, Ts)
    ss = pred.state_space()
    batch = 3
    pred.reset(batch)
    ss.reset(batch)
    U = rng.normal(size=(40, batch, 7))
    for k in range(40):
        y = ss.step(U[k])
        xf, xdf = pred.predict(U[k][:, 1:4], U[k][:, 4:])
        pred.update(U[k][:, :1])
        np.testing.assert_allclose(np.hstack([xf, xdf]), y, rtol=1e-11, atol=1e-12)


def test_batch_is_independent_scenarios(case4):
    sys4, filt, F, G, Ts = case4
    x0 = np.array([[0.1, 0, 0], [0.0, 0.05, 0], [-0.2, 0, 0.01]])
    out = linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, 80, x0=x0, batch=3)
    for b in range(3):
        one = linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, 80, x0=x0[b])
        np.testing.assert_allclose(out.v[:, b], one.v[:, 0], rtol=1e-12, atol=1e-14)


# ------------------------------------------------- Smith-predictor property
def test_case4_zero_state_response_is_delay_free_response_shifted(case4):
    rng = np.random.default_rng(7)  # this test's own stream
    sys4, filt, F, G, Ts = case4
    steps, l = 300, 10
    r = rng.normal(size=(steps, 1))
    out = linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, steps, r=r)
    xs, vs = delay_free_loop(sys4, Ts, F, G, steps, r=r)
    scale = np.max(np.abs(xs))
    np.testing.assert_allclose(out.x[l:, 0], xs[:-l, :3], atol=1e-9 * scale)
    np.testing.assert_allclose(out.xdot[l:, 0], xs[:-l, 3:], atol=1e-9 * scale)
    np.testing.assert_allclose(out.x[:l, 0], 0.0, atol=1e-15)
    # the prediction is the future plant state, and v is the delay-free v
    np.testing.assert_allclose(out.x_f[:, 0], xs[:, :3], atol=1e-9 * scale)
    np.testing.assert_allclose(out.v[:, 0], vs, atol=1e-9 * np.max(np.abs(vs)))


def test_case4_initial_conditions_v_equals_zero_delay_loop(case4):
    """ERRATA E30: v equals that of the tau = 0 loop; x_tau - w = (x_0 - w) shifted."""
    sys4, filt, F, G, Ts = case4
    steps, l = 300, 10
    xi0 = np.array([0.1, 0, 0, 0, 0, 0])
    out = linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, steps, x0=xi0[:3])
    phi = DiscreteStateSpace(*filt.ss(), Ts).repeat(6)
    v0 = zero_delay_fsp_loop(sys4, sys4.zoh(Ts), phi, F, G, steps, xi0)
    np.testing.assert_allclose(out.v[:, 0], v0, atol=1e-9 * np.max(np.abs(v0)))
    # free response w[k] = Ad^k xi0 of the (unstable) plant, and x_0 of the tau = 0 loop
    zoh = sys4.zoh(Ts)
    w = np.array([np.linalg.matrix_power(zoh.Ad, k) @ xi0 for k in range(steps)])
    forced_tau = np.hstack([out.x[:, 0], out.xdot[:, 0]]) - w
    x0_loop = np.zeros((steps, 6))
    xi = xi0.copy()
    for k in range(steps):
        x0_loop[k] = xi
        xi = zoh.Ad @ xi + zoh.Bd @ v0[k]
    forced_0 = x0_loop - w
    scale = np.max(np.abs(forced_0))
    np.testing.assert_allclose(forced_tau[l:], forced_0[:-l], atol=1e-8 * scale)
    # and the naive statement x_tau(t) = x_0(t - tau) is false (E30)
    assert np.max(np.abs(out.x[l:, 0] - x0_loop[:-l, :3])) > 1e-2


def test_case1_continuous_fsp_zero_state_exact_at_any_h(case1):
    sys1, filt, F, G = case1
    for h in (0.1, 0.05):
        d = round(5.0 / h)
        steps = round(40 / h)
        r = np.zeros((steps, 1))
        r[: round(1 / h)] = 1.0  # a 1 s pulse added to v
        out = linear_loop(sys1, ContinuousFSP(sys1, 5.0, filt, 0.0, h), F, G, 5.0, steps, r=r)
        xs, vs = delay_free_loop(sys1, h, F, G, steps, r=r)
        scale = np.max(np.abs(xs))
        np.testing.assert_allclose(out.x[d:, 0], xs[:-d, :2], atol=1e-9 * scale)
        np.testing.assert_allclose(out.v[:, 0], vs, atol=1e-9 * scale)


def test_case1_continuous_fsp_model_error_is_order_delta(case1):
    sys1, filt, F, G = case1
    h, steps, d = 0.1, 600, 50
    r = np.zeros((steps, 1))
    r[:10] = 1.0
    xs, _ = delay_free_loop(sys1, h, F, G, steps, r=r)
    errs = []
    for delta in (1e-3, 1e-4, 1e-5):
        out = linear_loop(sys1, ContinuousFSP(sys1, 5.0, filt, delta, h), F, G, 5.0, steps, r=r)
        errs.append(np.max(np.abs(out.x[d:, 0] - xs[:-d, :2])))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 7) & (ratios < 13)), (errs, ratios)
    assert errs[-1] < 1e-4 * np.max(np.abs(xs))


def test_case1_initial_conditions_exact_and_converging_in_h(case1):
    sys1, filt, F, G = case1
    x0, xd0 = np.array([3.0, 1.0]), np.array([0.2, 0.1])
    # continuous tau = 0 FSP loop: states [xi, xi_hat, phi states], v = [G F](xi_hat + C_phi z)
    A, Bs = sys1.first_order()
    Kc = np.hstack([G, F])
    Ap, Bp, Cp, _ = filt.ss()
    eye = np.eye(4)
    Apb, Bpb, Cpb = np.kron(eye, Ap), np.kron(eye, Bp), np.kron(eye, Cp)
    N = Apb.shape[0]
    Acl = np.block(
        [
            [A, Bs @ Kc, Bs @ Kc @ Cpb],
            [np.zeros((4, 4)), A + Bs @ Kc, Bs @ Kc @ Cpb],
            [Bpb, -Bpb, Apb],
        ]
    )
    z0 = np.r_[x0, xd0, np.zeros(4 + N)]
    T_end, grid = 30.0, 0.1
    tk = np.arange(0, T_end, grid)
    E = sla.expm(Acl * grid)
    zs = [z0]
    for _ in tk[1:]:
        zs.append(E @ zs[-1])
    zs = np.array(zs)
    v_cont = (Kc @ (zs[:, 4:8] + zs[:, 8:] @ Cpb.T).T).T
    errs = {}
    for hold in ("zoh", "foh"):
        errs[hold] = []
        for h in (0.1, 0.05, 0.025):
            steps = round(T_end / h)
            pred = ContinuousFSP(sys1, 5.0, filt, 0.0, h, hold=hold)
            out = linear_loop(sys1, pred, F, G, 5.0, steps, x0=x0, xdot0=xd0)
            # exact at this h: same as the zero-delay loop with the same discretised phi
            phi = discretize(*filt.ss(), h, hold).repeat(4)
            v0 = zero_delay_fsp_loop(sys1, sys1.zoh(h), phi, F, G, steps, np.r_[x0, xd0])
            np.testing.assert_allclose(out.v[:, 0], v0, atol=1e-9 * np.max(np.abs(v0)))
            stride = round(grid / h)
            errs[hold].append(np.max(np.abs(out.v[::stride, 0] - v_cont)))
    z, f = np.array(errs["zoh"]), np.array(errs["foh"])
    assert np.all(np.diff(z) < 0) and np.all(np.diff(f) < 0), errs
    assert np.all(z[:-1] / z[1:] > 1.6), errs  # first order in h (v is held over h)
    assert np.all(f < z), errs  # a linear hold on e filters it more accurately
    assert z[-1] < 0.05 * np.max(np.abs(v_cont))
    # and the naive Smith property x_tau(t) = x_0(t - tau), x_0 the delay-free state-feedback
    # loop from the same initial state, misses by 2.584 at h = 0.1 (E30's 2.58; validation.md)
    h, d = 0.1, 50
    out = linear_loop(sys1, ContinuousFSP(sys1, 5.0, filt, 0.0, h), F, G, 5.0, 300,
                      x0=x0, xdot0=xd0)
    xs, _ = delay_free_loop(sys1, h, F, G, 300, xi0=np.r_[x0, xd0])
    assert np.max(np.abs(out.x[d:, 0] - xs[:-d, :2])) == pytest.approx(2.584, abs=5e-4)


def test_plain_smith_predictor_v_equals_delay_free_state_feedback(case1):
    """With phi = 1 and a perfect model the tau = 0 loop is plain state feedback (E30)."""
    sys1, _, F, G = case1
    h, steps = 0.05, 600
    xi0 = np.array([3.0, 1.0, 0.2, 0.1])
    out = linear_loop(
        sys1, ContinuousFSP(sys1, 5.0, None, 0.0, h), F, G, 5.0, steps, x0=xi0[:2], xdot0=xi0[2:]
    )
    _, vs = delay_free_loop(sys1, h, F, G, steps, xi0=xi0)
    np.testing.assert_allclose(out.v[:, 0], vs, atol=1e-9 * np.max(np.abs(vs)))


# random systems ---------------------------------------------------------------
@st.composite
def random_loops(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 3))
    m = draw(st.integers(1, min(n, 2)))
    damping = draw(st.sampled_from([-0.15, -0.05, 0.0, 0.1, 0.4]))
    l = draw(st.integers(1, 8))
    a = draw(st.floats(0.2, 0.9))
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, n)) * 0.3
    M = np.eye(n) + X @ X.T
    w2 = rng.uniform(1.0, 30.0, size=n)
    S = rng.normal(size=(n, n)) * 0.3
    K = np.diag(w2) + (S + S.T) / 2 + 0.5 * (S - S.T) * rng.uniform(0, 1)
    C = damping * M + 0.05 * (lambda Y: Y @ Y.T)(rng.normal(size=(n, n)))
    B = rng.normal(size=(n, m))
    return SecondOrderSystem(M, C, K, B), l, a, rng


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(random_loops())
def test_discrete_fsp_smith_property_random_systems(loop):
    plant, l, a, rng = loop
    Ts = 0.1
    lam = plant.poles
    assume(np.max(np.abs(lam)) < 15 and np.max(lam.real) < 1.0)
    p = poles_to_cancel(plant, Ts)
    zall = np.exp(lam * Ts)
    # well separated poles (the split and the interpolation are well conditioned)
    dist = np.abs(zall[:, None] - zall[None, :]) + np.eye(zall.size)
    assume(np.min(dist) > 0.02 and np.min(np.abs(zall - 1)) > 0.02)
    try:
        filt = design_discrete_filter(p, l, a, Ts=Ts)
    except DesignError:
        assume(False)
    pred = DiscreteFSP(plant, l * Ts, filt, Ts)
    assert is_internally_stable(pred)
    n, m = plant.n, plant.m
    try:
        F, G = sampled_gains(plant, Ts, rng.uniform(0.3, 0.8, 2 * n) * np.linspace(1, 0.8, 2 * n))
    except (ValueError, np.linalg.LinAlgError):
        F, G = 0.1 * rng.normal(size=(m, n)), 0.1 * rng.normal(size=(m, n))
    steps = 80
    # (a) zero state, a signal added to v: the delay-free response shifted by l
    r = rng.normal(size=(steps, m))
    out = linear_loop(plant, pred, F, G, l * Ts, steps, r=r)
    xs, _ = delay_free_loop(plant, Ts, F, G, steps, r=r)
    # the stable form adds phi(z) xi and a term that cancels it, so its rounding error
    # grows with the filter gain (large when many poles near each other are cancelled)
    gain = max(1.0, np.max(np.abs(filt(np.exp(1j * np.linspace(0, np.pi, 721))))))
    scale = max(1.0, np.max(np.abs(xs))) * gain
    np.testing.assert_allclose(out.x[l:, 0], xs[:-l, :n], atol=1e-9 * scale)
    # (b) initial conditions: v equals that of the zero-delay loop with the same phi
    xi0 = rng.normal(size=2 * n)
    out = linear_loop(plant, pred, F, G, l * Ts, steps, x0=xi0[:n], xdot0=xi0[n:])
    phi = DiscreteStateSpace(*filt.ss(), Ts).repeat(2 * n)
    v0 = zero_delay_fsp_loop(plant, plant.zoh(Ts), phi, F, G, steps, xi0)
    # v = F x_f + G xdot_f is a sum whose terms can be far larger than v (large gains on an
    # unstable plant): its rounding error scales with the terms, not with v (seed 15796: terms
    # 1.1e4, v 168, the engines differ by 2.4e-6 = 9e-10 of the terms, decaying after step 4)
    terms = (np.abs(out.x_f[:, 0, :]) @ np.abs(F[0]) + np.abs(out.xdot_f[:, 0, :]) @ np.abs(G[0]))
    scale = max(1.0, np.max(np.abs(v0)), np.max(terms)) * gain
    np.testing.assert_allclose(out.v[:, 0], v0, atol=1e-9 * scale)


@settings(max_examples=15, deadline=None)
@given(random_loops(), st.floats(0.1, 1.0))
def test_continuous_fsp_smith_property_random_systems(loop, tau_f):
    plant, d, _, rng = loop
    h = 0.05
    lam = plant.poles
    assume(np.max(np.abs(lam)) < 15 and np.max(lam.real) < 1.0)
    w = sorted({round(abs(x.imag), 6) for x in lam if x.imag > 0.1})[:1]
    filt = design_continuous_filter(d * h, tau_f, w)
    pred = ContinuousFSP(plant, d * h, filt, 0.0, h)
    n, m = plant.n, plant.m
    F, G = 0.2 * rng.normal(size=(m, n)), 0.2 * rng.normal(size=(m, n))
    steps = 100
    r = rng.normal(size=(steps, m))
    out = linear_loop(plant, pred, F, G, d * h, steps, r=r)
    xs, _ = delay_free_loop(plant, h, F, G, steps, r=r)
    scale = max(1.0, np.max(np.abs(xs)))
    np.testing.assert_allclose(out.x[d:, 0], xs[:-d, :n], atol=1e-9 * scale)
    xi0 = rng.normal(size=2 * n)
    out = linear_loop(plant, pred, F, G, d * h, steps, x0=xi0[:n], xdot0=xi0[n:])
    phi = discretize(*filt.ss(), h).repeat(2 * n)
    v0 = zero_delay_fsp_loop(plant, plant.zoh(h), phi, F, G, steps, xi0)
    np.testing.assert_allclose(out.v[:, 0], v0, atol=1e-9 * max(1.0, np.max(np.abs(v0))))


# ---------------------------------------------------------- internal stability
def _amplitude(a, window):
    return float(np.max(np.abs(a[window] - np.mean(a[window], axis=0))))


def test_case1_bounded_disturbance_fsp_bounded_plain_sp_rings(case1):
    sys1, filt, F, G = case1
    h, steps = 0.1, 3000
    q = np.full((steps, 1), 0.2)
    early, late = slice(1000, 1500), slice(2500, 3000)
    fsp = ContinuousFSP(sys1, 5.0, filt, 1e-5, h)
    assert is_internally_stable(fsp)
    out = linear_loop(sys1, fsp, F, G, 5.0, steps, q=q)
    sp = ContinuousFSP(sys1, 5.0, None, 0.0, h)
    assert not is_internally_stable(sp)  # poles e^{+-j h} on the unit circle
    out_sp = linear_loop(sys1, sp, F, G, 5.0, steps, q=q)
    a_fsp = _amplitude(out.x[:, 0, 0], late)
    a_sp_early = _amplitude(out_sp.x[:, 0, 0], early)
    a_sp_late = _amplitude(out_sp.x[:, 0, 0], late)
    assert a_sp_late > 0.9 * a_sp_early > 0.05  # the plain SP rings without decay
    assert a_fsp < 0.1 * a_sp_late  # O(h) residue of the ZOH-discretised phi
    assert np.max(np.abs(fsp.model_state)) < 1.0
    # a discrete FSP cancelling e^{+-0.1j} exactly: the ringing decays away
    f1 = design_discrete_filter(poles_to_cancel(sys1, h), 50, 0.8, Ts=h)
    out_d = linear_loop(sys1, DiscreteFSP(sys1, 5.0, f1, h), F, G, 5.0, steps, q=q)
    assert _amplitude(out_d.x[:, 0, 0], late) < 1e-8


def test_case4_bounded_disturbance_fsp_bounded_plain_sp_diverges(case4):
    sys4, filt, F, G, Ts = case4
    steps = 2000
    q = np.full((steps, 1), 0.5) + 0.3 * np.sin(0.7 * np.arange(steps) * Ts)[:, None]
    pred = DiscreteFSP(sys4, 1.0, filt, Ts)
    out = linear_loop(sys4, pred, F, G, 1.0, steps, q=q)
    internal = pred.internal_state()
    assert set(internal) == {"v_window", "phi_v", "phi_1", "modal", "phi_xi"}
    assert max(np.max(np.abs(s)) for s in internal.values()) < 1e2
    assert np.max(np.abs(out.x)) < 1.0
    sp = ContinuousFSP(sys4, 1.0, None, 0.0, Ts)
    out_sp = linear_loop(sys4, sp, F, G, 1.0, steps, q=q)
    assert np.max(np.abs(sp.internal_state()["model"])) > 1e5
    assert np.max(np.abs(out_sp.x[-100:])) > 1e3 * np.max(np.abs(out_sp.x[:100]))


def test_constant_disturbance_prediction_error_vanishes(case4, case1):
    """phi(1) = 1 / phi(0) = 1: x_f -> x, so x settles where the delay-free loop settles."""
    sys4, filt, F, G, Ts = case4
    steps, q0 = 1500, 0.5
    out = linear_loop(
        sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, steps, q=np.full((steps, 1), q0)
    )
    xss = np.linalg.solve(sys4.K - sys4.B @ G, sys4.B[:, 0] * q0)
    np.testing.assert_allclose(out.x[-1, 0], xss, atol=1e-9)
    np.testing.assert_allclose(out.x_f[-1, 0], out.x[-1, 0], atol=1e-9)
    np.testing.assert_allclose(out.xdot[-1, 0], 0.0, atol=1e-9)
    # continuous FSP, Test case I (steady up to the O(h) residue of the discretised phi)
    sys1, filt1, F1, G1 = case1
    steps = 4000
    for hold, tol in (("zoh", 0.1), ("foh", 2e-3)):
        out = linear_loop(
            sys1,
            ContinuousFSP(sys1, 5.0, filt1, 1e-5, 0.1, hold=hold),
            F1,
            G1,
            5.0,
            steps,
            q=np.full((steps, 1), 0.2),
        )
        xss = np.linalg.solve(sys1.K - sys1.B @ G1, sys1.B[:, 0] * 0.2)
        late = out.x[-500:, 0]
        assert np.max(np.abs(late - xss)) < tol * np.max(np.abs(xss))
        assert np.max(np.abs(out.x_f[-500:, 0] - late)) < tol * np.max(np.abs(xss))


# ------------------------------------------------------------------ protocol
def test_protocol_and_no_predictor(case4):
    rng = np.random.default_rng(7)  # this test's own stream
    sys4, filt, _, _, Ts = case4
    for p in (
        NoPredictor(3, 1, Ts),
        DiscreteFSP(sys4, 1.0, filt, Ts),
        ContinuousFSP(sys4, 1.0, None, 0.0, Ts),
    ):
        assert isinstance(p, Predictor)
        assert (p.n, p.m, p.dt) == (3, 1, Ts)
    nop = NoPredictor(3, 1, Ts)
    nop.reset(2)
    x, xd = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))
    xf, xdf = nop.predict(x, xd)
    np.testing.assert_array_equal(xf, x)
    np.testing.assert_array_equal(xdf, xd)
    assert xf is not x
    nop.update(np.zeros((2, 1)))
    assert is_internally_stable(nop).spectral_radius == 0.0


def test_runtime_errors(case4, case1):
    sys4, filt, _, _, Ts = case4
    pred = DiscreteFSP(sys4, 1.0, filt, Ts)
    with pytest.raises(SimulationError, match="before update"):
        pred.update(np.zeros((1, 1)))
    with pytest.raises(SimulationError, match="expected"):
        pred.predict(np.zeros((2, 3)), np.zeros((2, 3)))
    pred.predict(np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(SimulationError, match="expected"):
        pred.update(np.zeros((1, 2)))
    sys1, filt1, _, _ = case1
    cfsp = ContinuousFSP(sys1, 5.0, filt1, 1e-5, 0.1)
    with pytest.raises(SimulationError, match="before update"):
        cfsp.update(np.zeros((1, 1)))


@pytest.mark.parametrize(
    ("build", "exc", "match"),
    [
        (
            lambda s1, s4, f1, f4: ContinuousFSP(s1, 5.0, f1, 1e-5, 0.3),
            SimulationError,
            "5 s is not a whole multiple of h = 0.3",
        ),
        (lambda s1, s4, f1, f4: ContinuousFSP(s1, 5.0, f1, -1e-5, 0.1), DesignError, "delta"),
        (lambda s1, s4, f1, f4: ContinuousFSP(s1, 4.0, f1, 0.0, 0.1), DesignError, "redesign"),
        (
            lambda s1, s4, f1, f4: ContinuousFSP(s1, 0.0, None, 0.0, 0.1),
            SimulationError,
            "NoPredictor",
        ),
        (
            lambda s1, s4, f1, f4: ContinuousFSP(s1, 5.0, f4, 0.0, 0.1),
            DesignError,
            "ContinuousFilter",
        ),
        (lambda s1, s4, f1, f4: DiscreteFSP(s4, 1.05, f4, 0.1), SimulationError, "whole multiple"),
        (lambda s1, s4, f1, f4: DiscreteFSP(s4, 1.2, f4, 0.1), DesignError, "l = 10"),
        (lambda s1, s4, f1, f4: DiscreteFSP(s4, 1.0, f1, 0.1), DesignError, "DiscreteFilter"),
        (
            lambda s1, s4, f1, f4: DiscreteFSP(
                s4, 1.0, design_discrete_filter(poles_to_cancel(s4, 0.05), 10, 0.6, Ts=0.05), 0.1
            ),
            DesignError,
            "Ts = 0.05",
        ),
        (
            lambda s1, s4, f1, f4: DiscreteFSP(s4, 1.0, design_discrete_filter([], 10, 0.6), 0.1),
            DesignError,
            "does not cancel",
        ),
        (
            lambda s1, s4, f1, f4: DiscreteFSP(
                s4, 1.0, design_discrete_filter([1.05j], 10, 0.6), 0.1
            ),
            DesignError,
            "not a \\(simple\\) pole",
        ),
    ],
)
def test_predictor_bad_input(sys1, sys4, case4, build, exc, match):
    f1 = design_continuous_filter(5.0, 0.5, 1.0)
    f4 = case4[1]
    with pytest.raises(exc, match=match):
        build(sys1, sys4, f1, f4)


def test_linear_loop_delay_must_be_whole(case4):
    sys4, filt, F, G, Ts = case4
    with pytest.raises(SimulationError, match="whole multiple"):
        linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 0.95, 10)


def test_case4_stable_form_is_accurate_to_rounding(case4):
    """Against the naive form (2.55) with tau = 0 run in extended precision."""
    sys4, filt, F, G, Ts = case4
    steps = 300
    xi0 = np.array([0.1, 0, 0, 0, 0, 0])
    out = linear_loop(sys4, DiscreteFSP(sys4, 1.0, filt, Ts), F, G, 1.0, steps, x0=xi0[:3])
    LD = np.longdouble
    zoh = sys4.zoh(Ts)
    Ad, Bd, Kc = zoh.Ad.astype(LD), zoh.Bd.astype(LD), np.hstack([G, F]).astype(LD)
    phi = DiscreteStateSpace(*filt.ss(), Ts).repeat(6)
    pA, pB, pC, pD = (x.astype(LD) for x in (phi.A, phi.B, phi.C, phi.D))
    xi, xm, z = xi0.astype(LD), np.zeros(6, LD), np.zeros(pA.shape[0], LD)
    vl = []
    for _ in range(steps):
        e = xi - xm
        v = Kc @ (xm + pC @ z + pD @ e)
        vl.append(v)
        z = pA @ z + pB @ e
        xi, xm = Ad @ xi + Bd @ v, Ad @ xm + Bd @ v
    vl = np.array(vl, dtype=float)
    assert np.max(np.abs(out.v[:, 0] - vl)) < 1e-12 * np.max(np.abs(vl))


def test_continuous_fsp_internal_state_and_delay_line_order(case1):
    rng = np.random.default_rng(7)  # this test's own stream
    sys1, filt, _, _ = case1
    h = 0.5
    pred = ContinuousFSP(sys1, 5.0, filt, 1e-5, h)
    pred.reset(2)
    v = rng.normal(size=(30, 2, 1))
    models = []
    for k in range(30):
        models.append(pred.internal_state()["model"])
        pred.predict(np.zeros((2, 2)), np.zeros((2, 2)))
        pred.update(v[k])
    st_ = pred.internal_state()
    assert st_["delay_line"].shape == (2, 10, 4)
    np.testing.assert_allclose(st_["delay_line"], np.stack(models[-10:], axis=1))
    assert st_["phi"].shape == (2, 4 * 3)


def test_continuous_fsp_runtime_matrices_are_what_the_loop_packs(sys1):
    from receptance.control.predictor import ContinuousFSP, design_continuous_filter

    filt = design_continuous_filter(1.0, 0.3, [1.0])
    for hold in ("zoh", "foh"):
        p = ContinuousFSP(sys1, 1.0, filt, 0.1, 0.01, hold=hold)
        rt = p.runtime_matrices()
        zoh = sys1.with_changes(delta=0.1).zoh(0.01)
        np.testing.assert_array_equal(rt.Ad, zoh.Ad)
        np.testing.assert_array_equal(rt.Bd, zoh.Bd)
        assert rt.d == 100 and not rt.Ad.flags.writeable
        N = 2 * sys1.n
        np.testing.assert_array_equal(rt.phi.A, np.kron(np.eye(N), rt.phi_siso.A))
        if hold == "foh":
            np.testing.assert_array_equal(rt.state_offset, rt.phi.state_offset)
        else:
            assert rt.state_offset is None
    plain = ContinuousFSP(sys1, 1.0, None, 0.0, 0.01).runtime_matrices()
    assert plain.phi is None and plain.phi_siso is None and plain.state_offset is None
