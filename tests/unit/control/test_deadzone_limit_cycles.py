"""Limit-cycle prediction by harmonic balance (eqs. 2.38-2.39, section 4.2.4, ERRATA E15/E16)."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from receptance.control import nonlinear as dzm
from receptance.control.nonlinear import (
    DeadZone,
    analyze_limit_cycles,
    dead_zone,
    delay_free_loop,
    loop_from_callable,
    nyquist_unstable_count,
    predict_limit_cycles,
    predictor_loop,
    sampled_loop,
)
from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem

# Test case IV design inputs as printed (ERRATA E19/E42): sampled-data no-spillover gains
F4 = np.array([-40.0245, -3.9307, -7.0637])
G4 = np.array([-3.8827, 7.1916, 0.5330])
TS, ELL, A_FILT = 0.1, 10, np.exp(-0.5)  # tau = 1 s = 10 Ts, a = e^-0.5 (ERRATA E41)


def _filter_b11(system):
    """phi(z) of Test case IV from B.11 corrected (ERRATA E31-E33), computed here."""
    lam = system.poles[system.poles.real > 0]
    p = np.exp(lam * TS)
    a, ell = A_FILT, ELL
    mat = np.array([[1, 1, 1], [p[0] ** 2, p[0], 1], [p[1] ** 2, p[1], 1]])
    rhs = np.array(
        [(1 - a) ** 3 - 1, p[0] ** ell * (p[0] - a) ** 3 - p[0] ** 3,
         p[1] ** ell * (p[1] - a) ** 3 - p[1] ** 3]
    )
    b = np.linalg.solve(mat, rhs)
    assert np.max(np.abs(b.imag)) < 1e-10
    return np.concatenate([[1.0], b.real]), np.poly([a, a, a])


@pytest.fixture
def filt4(sys4):
    return _filter_b11(sys4)


def _amplitude_and_frequency(t, v):
    """Peak amplitude (half peak-to-peak) and the frequency from upward zero crossings."""
    amp = 0.5 * (v.max() - v.min())
    k = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0))
    tc = t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])
    return amp, 2 * np.pi / np.mean(np.diff(tc))


# ------------------------------------------------------------------ Test case IV




def _simulate_fsp_block_diagram(system, num, den, steps, *, model_input="v", x0=0.1):
    """Sampled-data loop of Fig. 2.7 / eq. (2.55): exact ZOH plant, l-step delay line, the
    predictor model driven by v (or by u_bar), phi on xi - z^-l xi_model, uncompensated dead
    zone 0.5. Written block by block, independently of deadzone.predictor_loop. The model in
    this (unstable) form carries the unstable plant poles, so it is used only for a few
    thousand steps."""
    z = system.zoh(TS)
    Ad, Bd = z.Ad, z.Bd[:, 0]
    Kx = np.concatenate([G4, F4])
    b, a = num / den[0], den / den[0]
    xi = np.zeros(6)
    xi[0] = x0
    xm = np.zeros(6)
    xm_hist = np.zeros((ELL, 6))
    ubar_hist = np.zeros(ELL)
    zf = np.zeros((3, 6))  # transposed direct form II state of phi, one column per channel
    vs = np.empty(steps)
    for k in range(steps):
        e = xi - xm_hist[0]  # xi[k] - xi_model[k - l]
        y = b[0] * e + zf[0]
        zf[0] = b[1] * e - a[1] * y + zf[1]
        zf[1] = b[2] * e - a[2] * y + zf[2]
        zf[2] = b[3] * e - a[3] * y
        v = Kx @ (xm + y)  # v = G x_f + F x_f'
        ubar = float(dead_zone(v, 0.5, 0.5))
        vs[k] = v
        xm_hist = np.roll(xm_hist, -1, axis=0)
        xm_hist[-1] = xm
        xm = Ad @ xm + Bd * (v if model_input == "v" else ubar)
        xi = Ad @ xi + Bd * ubar_hist[0]
        ubar_hist = np.roll(ubar_hist, -1)
        ubar_hist[-1] = ubar
    return np.arange(steps) * TS, vs




def test_predictor_loop_with_stable_form_runtime(sys4):
    """Long horizon with the predictor module's DiscreteFSP (stable form 2.58)."""
    from receptance.control.predictor import DiscreteFSP, design_discrete_filter, poles_to_cancel

    f = design_discrete_filter(poles_to_cancel(sys4, TS), ELL, A_FILT, Ts=TS)
    fsp = DiscreteFSP(sys4, 1.0, f, TS)
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="predictor", Ts=TS,
                               filter=f)
    lc = res.stable[0]
    z = sys4.zoh(TS)
    xi = np.zeros(6)
    xi[0] = 0.1
    hist = np.zeros(ELL)
    vs = np.empty(4000)
    for k in range(vs.size):
        xf, xfd = fsp.predict(xi[None, :3], xi[None, 3:])
        v = float(F4 @ xfd[0] + G4 @ xf[0])
        fsp.update(np.array([[v]]))
        vs[k] = v
        xi = z.Ad @ xi + z.Bd[:, 0] * hist[0]
        hist = np.roll(hist, -1)
        hist[-1] = float(dead_zone(v, 0.5, 0.5))
    t = np.arange(vs.size) * TS
    amp, w = _amplitude_and_frequency(t[t > 250], vs[t > 250])
    assert amp == pytest.approx(lc.amplitude, rel=0.10)
    assert w == pytest.approx(lc.omega, rel=0.02)


def test_sampled_loop_is_the_predictor_with_model_driven_by_ubar(sys4, filt4):
    """ERRATA E16: with the model driven by u_bar the limit cycle is the delay-free one."""
    num, den = filt4
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="sampled", Ts=TS)
    lc = res.stable[0]
    free = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    assert lc.amplitude == pytest.approx(free.amplitude, rel=0.01)  # ZOH shifts it a little
    t, v = _simulate_fsp_block_diagram(sys4, num, den, 2000, model_input="ubar")
    amp, w = _amplitude_and_frequency(t[t > 120], v[t > 120])
    assert amp == pytest.approx(lc.amplitude, rel=0.10)
    assert w == pytest.approx(lc.omega, rel=0.02)


def test_continuous_delay_free_simulation_matches_prediction(sys4):
    lc = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    A_, Bs = sys4.first_order()
    Kx = np.concatenate([G4, F4])
    x0 = np.zeros(6)
    x0[0] = 0.1  # section 4.2.4 initial condition

    def rhs(t, y):
        return A_ @ y + Bs[:, 0] * (Kx @ y - np.clip(Kx @ y, -0.5, 0.5))

    sol = solve_ivp(rhs, (0, 160), x0, max_step=0.05, rtol=1e-8, atol=1e-10)
    v = Kx @ sol.y
    amp, w = _amplitude_and_frequency(sol.t[sol.t > 100], v[sol.t > 100])
    assert amp == pytest.approx(lc.amplitude, rel=0.10)
    assert w == pytest.approx(lc.omega, rel=0.10)


def test_simple_siso_loop_simulated_with_solve_ivp():
    """x'' - 0.2 x' + 4 x = rho(-2 x'): L(jw) = 2jw/(4 - w^2 - 0.2jw) crosses -10 at w = 2."""
    system = SecondOrderSystem([[1.0]], [[-0.2]], [[4.0]], [[1.0]])
    F, G = np.array([[-2.0]]), np.array([[0.0]])
    res = analyze_limit_cycles(system, F, G, 0.5, 0.5)
    assert len(res) == 1
    lc = res.limit_cycles[0]
    assert lc.omega == pytest.approx(2.0, abs=1e-9)  # analytic crossing
    assert lc.crossing.real == pytest.approx(-10.0, abs=1e-8)
    assert lc.stable
    # open-loop growth, closed-loop decay at N = 1: the dead zone must give a limit cycle
    def rhs(t, y):
        v = -2 * y[1]
        return [y[1], -4 * y[0] + 0.2 * y[1] + (v - min(max(v, -0.5), 0.5))]  # eq. (2.33)

    sol = solve_ivp(rhs, (0, 100), [0.05, 0.0], max_step=0.05, rtol=1e-8, atol=1e-11)
    v = -2 * sol.y[1]
    amp, w = _amplitude_and_frequency(sol.t[sol.t > 60], v[sol.t > 60])
    assert amp == pytest.approx(lc.amplitude, rel=0.10)
    assert w == pytest.approx(lc.omega, rel=0.10)
    # and from a large initial state the oscillation decays to the same cycle (stability)
    sol = solve_ivp(rhs, (0, 100), [3.0, 0.0], max_step=0.05, rtol=1e-8, atol=1e-11)
    amp2, _ = _amplitude_and_frequency(sol.t[sol.t > 60], -2 * sol.y[1][sol.t > 60])
    assert amp2 == pytest.approx(amp, rel=0.02)


# ------------------------------------------------------------- stability counting
def test_nyquist_count_agrees_with_exact_counts(sys4, filt4):
    num, den = filt4
    loops = [
        delay_free_loop(sys4, F4, G4),
        predictor_loop(sys4, F4, G4, TS, ELL, num, den),
        sampled_loop(sys4, F4, G4, TS, delay_steps=3),
    ]
    for lp in loops:
        P = lp.unstable_count(1e-9)  # open loop: the gain -> 0
        for k in (0.05, 0.2, 0.26, 0.27, 0.5, 1.0, 1.5):
            assert nyquist_unstable_count(lp, k, open_loop_unstable=P) == lp.unstable_count(k)
    assert loops[0].unstable_count(1e-9) == 2  # the flutter pair
    assert loops[0].unstable_count(1.0) == 0  # the linear design is stable


def test_delayed_loop_without_predictor_has_no_limit_cycle_but_diverges(sys4):
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="delayed")
    assert res.limit_cycles == []
    assert "outside the locus" in res.note and "divergence" in res.note
    assert res.unstable_poles_linear == 2  # Nyquist count with the delay
    assert res.other_crossings and all(c.real > -1 for _, c in res.other_crossings)


def test_general_callable_loop(sys4):
    def L(w):
        s = 1j * np.asarray(w)
        return -np.einsum("...i,...i->...", s[..., None] * F4 + G4, sys4.receptance_input(s)[..., 0])

    ref = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    grid = np.linspace(0.1, 30, 30001)
    res = predict_limit_cycles(loop_from_callable(L, omega=grid), DeadZone(0.5))
    lc = res.limit_cycles[0]
    assert lc.amplitude == pytest.approx(ref.amplitude, rel=1e-9)
    assert lc.stability_method == "loeb" and lc.stable is True
    res = predict_limit_cycles(  # a scalar-only callable: element-wise, on a coarser grid
        loop_from_callable(lambda w: complex(L(np.array([w]))[0]), omega=grid[::10],
                           open_loop_unstable=2),
        DeadZone(0.5),
    )
    assert res.limit_cycles[0].stability_method == "nyquist"
    assert res.limit_cycles[0].stable is True
    # a nonlinearity given by its describing function only (python-control object)
    res = predict_limit_cycles(
        loop_from_callable(L, omega=grid), dzm.DeadZoneNonlinearity(0.5), amplitude_range=(0.5, 50)
    )
    assert res.limit_cycles[0].amplitude == pytest.approx(ref.amplitude, rel=1e-9)
    # ... or by the static map itself (numerical describing function)
    res = predict_limit_cycles(
        loop_from_callable(L, omega=grid), lambda u: dead_zone(u, 0.5, 0.5),
        amplitude_range=(0.5, 50),
    )
    assert res.limit_cycles[0].amplitude == pytest.approx(ref.amplitude, rel=1e-6)


def test_python_control_response_finds_the_same_crossing(sys4):
    import warnings

    import control

    A_, Bs = sys4.first_order()
    H = control.ss(A_, Bs, -np.concatenate([G4, F4])[None, :], 0)  # -(G + sF) H B
    ref = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        resp = control.describing_function_response(
            H, dzm.DeadZoneNonlinearity(0.5), np.linspace(0.52, 1.5, 50),
            omega=np.linspace(2.3, 2.8, 500), refine=False,
        )
    assert len(resp.intersections) == 1
    a_ct, w_ct = resp.intersections[0]
    assert a_ct == pytest.approx(ref.amplitude, abs=0.02)  # grid spacing 0.02
    assert w_ct == pytest.approx(ref.omega, abs=1e-3)  # grid spacing 1e-3


# --------------------------------------------------------------- asymmetric, MIMO
def test_asymmetric_dead_zone_balances_the_bias(sys4):
    res = analyze_limit_cycles(sys4, F4, G4, 0.9, 0.75)
    lc = res.limit_cycles[0]
    free = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    assert lc.omega == pytest.approx(free.omega, rel=1e-12)  # N real: same phase crossing
    h = dzm.dead_zone_harmonics(lc.amplitude, 0.9, 0.75, bias=lc.bias)
    assert float(h.N.real) == pytest.approx(lc.describing_function, rel=1e-9)
    L0 = res.loop(np.array([0.0]))[0].real
    assert lc.bias == pytest.approx(-L0 * float(h.mean), abs=1e-10)  # DC balance
    assert lc.bias != 0.0
    assert "bias" in res.note


def test_two_input_loop_one_channel_at_a_time():
    system = SecondOrderSystem(
        np.eye(2), [[-0.2, 0.05], [0.05, 0.3]], [[4.0, 0.5], [0.5, 9.0]], np.eye(2)
    )
    F = np.array([[-2.0, 0.0], [0.0, -1.0]])
    G = np.zeros((2, 2))
    res = analyze_limit_cycles(system, F, G, [0.5, 0.3], [0.5, 0.3], input_index=0)
    lc = res.limit_cycles[0]
    assert "other inputs linear" in res.loop.description
    # harmonic balance of the MIMO loop: det(I - T(jw) diag(N, 1)) = 0
    s = 1j * lc.omega
    T = (s * F + G) @ system.receptance_input(s)
    assert abs(np.linalg.det(np.eye(2) - T @ np.diag([lc.describing_function, 1.0]))) < 1e-10
    assert lc.stable is True
    res1 = analyze_limit_cycles(system, F, G, [0.5, 0.3], [0.5, 0.3], input_index=1)
    assert res1.limit_cycles == [] and "never crosses" in res1.note


# ----------------------------------------------------------------- bad input, JSON
def test_bad_input_errors(sys4, filt4):
    num, den = filt4
    with pytest.raises(ModelError, match="negative"):
        analyze_limit_cycles(sys4, F4, G4, -0.5, 0.5)
    with pytest.raises(ModelError):
        analyze_limit_cycles(sys4, F4, G4, np.nan, 0.5)
    with pytest.raises(DesignError, match="loop must be one of"):
        analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, loop="smith")
    with pytest.raises(DesignError, match="Ts"):
        analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, loop="predictor", delay=1.0)
    with pytest.raises(DesignError, match="filter"):
        analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, loop="predictor", delay=1.0, Ts=TS)
    with pytest.raises(DesignError, match="whole multiple"):
        analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, loop="predictor", delay=1.05, Ts=TS,
                             filter_num=num, filter_den=den)
    with pytest.raises(DesignError, match="stable"):
        predictor_loop(sys4, F4, G4, TS, ELL, num, [1.0, -1.5, 0.0, 0.0])
    with pytest.raises(ModelError, match="input_index"):
        delay_free_loop(sys4, F4, G4, input_index=1)
    with pytest.raises(ModelError, match="F has shape"):
        delay_free_loop(sys4, F4[:2], G4)
    with pytest.raises(DesignError, match="amplitude_range"):
        predict_limit_cycles(delay_free_loop(sys4, F4, G4), np.tanh)


def test_loop_that_never_crosses_gives_empty_result_with_reason():
    # a passive, well-damped plant with velocity feedback: L stays in the right half plane
    system = SecondOrderSystem([[1.0]], [[0.5]], [[4.0]], [[1.0]])
    res = analyze_limit_cycles(system, [[-1.0]], [[0.0]], 0.5, 0.5)
    assert res.limit_cycles == []
    d = res.to_dict()
    assert d["limit_cycles"] == [] and "never crosses" in d["note"]
    # crossing to the right of -1 only (gain margin > 1): not covered by -1/N(A)
    res = analyze_limit_cycles(system, [[0.0]], [[-1.0]], 0.5, 0.5, loop="delayed", delay=0.3)
    assert res.limit_cycles == [] and "outside the locus" in res.note


def test_to_dict_is_json_ready(sys4, filt4):
    num, den = filt4
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="predictor", Ts=TS,
                               filter=SimpleNamespace(num=num, den=den))
    d = json.loads(json.dumps(res.to_dict()))
    assert d["loop"] == "predictor" and d["Ts"] == TS
    assert isinstance(d["note"], str) and d["note"]
    for lc in d["limit_cycles"]:
        assert set(lc) >= {"omega", "amplitude", "describing_function", "crossing", "stable"}
        assert len(lc["crossing"]) == 2 and isinstance(lc["stable"], bool)
    arr = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="predictor", Ts=TS,
                               filter_num=num, filter_den=den).to_dict()
    assert arr["limit_cycles"] == d["limit_cycles"]
