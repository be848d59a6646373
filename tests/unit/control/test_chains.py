"""Describing functions and harmonic balance of actuator chains (issue 14, item 2).

Checked against python-control's describing functions, a numerical Fourier integral of the
static map, a time simulation of the play operator (the reference map) and the dead-zone
harmonic balance that already stands (limit_cycles.py).
"""

import numpy as np
import pytest

from receptance.control.nonlinear import (
    delay_free_loop,
    first_harmonic,
    loop_from_callable,
    predict_limit_cycles,
    predictor_loop,
)
from receptance.control.nonlinear.chains import (
    ActuatorChain,
    _complex_gain_unstable,
    backlash_describing_function,
    predict_chain_limit_cycles,
    saturation_describing_function,
)
from receptance.control.nonlinear.deadzone import DeadZone
from receptance.errors import DesignError, ModelError

CHAINS = [
    ActuatorChain(dead_zone=(0.9, 0.75), saturation=(1.0, -1.5), backlash=(0.2, 0.3)),
    ActuatorChain(dead_zone=(0.5, 0.5), backlash=(0.2, 0.2)),
    ActuatorChain(saturation=(1.0, -0.6), backlash=(0.3, 0.1)),
    ActuatorChain(dead_zone=(0.4, 0.1), saturation=(0.7, -np.inf), backlash=(0.0, 0.25)),
]


def _simulated_harmonics(chain, A, bias=0.0, n=4000, periods=3):
    """First harmonic and mean of the chain's output, by running the reference maps."""
    th = np.arange(periods * n) * 2 * np.pi / n
    y = chain.apply(bias + A * np.sin(th))[-n:]
    t = th[-n:]
    return (2 * np.mean(y * np.sin(t)) + 2j * np.mean(y * np.cos(t))) / A, np.mean(y)


def test_saturation_equals_python_control():
    import control as ct

    A = np.geomspace(0.2, 30.0, 60)
    for s in (0.3, 1.2):
        ref = np.array([ct.saturation_nonlinearity(s).describing_function(a) for a in A])
        assert np.max(np.abs(saturation_describing_function(A, s) - ref)) <= 1e-12
        chain = ActuatorChain(saturation=(s, -s))
        assert np.max(np.abs(chain.describing_function(A) - ref)) <= 1e-12


def test_backlash_equals_python_control_and_asymmetry_only_shifts_the_mean():
    import control as ct

    b = 0.8
    A = np.geomspace(0.41, 30.0, 60)
    ref = np.array([ct.friction_backlash_nonlinearity(b).describing_function(a) for a in A])
    for r in (0.4, 0.1, 0.0):
        N = backlash_describing_function(A, r, b - r)
        assert np.max(np.abs(N - ref)) <= 1e-12
    # a (degenerate) chain through the numerical path: an out-of-reach saturation
    numeric = ActuatorChain(saturation=(1e9, -1e9), backlash=(0.1, 0.7))
    assert np.max(np.abs(numeric.describing_function(A) - ref)) <= 1e-9
    h = ActuatorChain(backlash=(0.1, 0.7)).harmonics(3.0, bias=0.2)
    assert float(h.mean) == pytest.approx(0.2 + 0.3, abs=1e-15)


@pytest.mark.parametrize("bias", [0.0, 0.35, -0.6])
def test_static_closed_form_equals_fourier_integral(bias):
    A = np.geomspace(0.05, 40.0, 80)
    for chain in (ActuatorChain(dead_zone=(0.9, 0.75), saturation=(1.0, -1.5)),
                  ActuatorChain(saturation=(0.5, -2.0)),
                  ActuatorChain(dead_zone=(0.3, 0.0), saturation=(np.inf, -0.4))):
        kinks = [k for k in chain._kinks if np.isfinite(k)]
        fh = first_harmonic(chain.static, A, bias=bias, breakpoints=kinks)
        h = chain.harmonics(A, bias)
        assert np.max(np.abs(h.N - fh.N)) <= 1e-12
        assert np.max(np.abs(h.mean - fh.mean)) <= 1e-12


@pytest.mark.parametrize("chain", CHAINS)
def test_chain_harmonics_equal_a_simulation_of_the_reference_maps(chain):
    """The explicit steady play output vs running the play operator for three periods."""
    for A, bias in ((1.7, 0.2), (3.0, -0.4), (10.0, 0.0)):
        h = chain.harmonics(A, bias)
        N, mean = _simulated_harmonics(chain, A, bias)
        # the sampled rule (4000 points a period) is the error here, not the closed form
        assert abs(complex(np.squeeze(h.N)) - N) <= 1e-6
        assert abs(float(h.mean) - mean) <= 1e-6
        assert np.squeeze(h.N).imag < 0  # backlash lags


def test_a_stuck_play_gives_no_first_harmonic():
    chain = ActuatorChain(dead_zone=(0.5, 0.5), backlash=(0.3, 0.3))
    assert chain.describing_function(0.7) == 0  # static swing 0.4 < play 0.6
    N, _ = _simulated_harmonics(chain, 0.7)
    assert abs(N) <= 1e-15


def test_dead_zone_harmonic_balance_equals_the_standing_one():
    """A dead zone alone: the 2-D intersection solver agrees with limit_cycles.py."""
    from receptance.studies.build import build_predictor
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_gains

    case = load_case("case4")
    d = design_gains(case)
    lp = predictor_loop(case.system, d.F, d.G, 0.1, 10, filter=build_predictor(case).filt)
    old = predict_limit_cycles(lp, DeadZone(0.5, 0.5))
    new = predict_chain_limit_cycles(lp, ActuatorChain(dead_zone=(0.5, 0.5)), amplitudes=200)
    assert len(old.limit_cycles) == len(new.limit_cycles) == 2
    for a, b in zip(old.limit_cycles, new.limit_cycles, strict=True):
        assert b.amplitude == pytest.approx(a.amplitude, rel=1e-9)
        assert b.omega == pytest.approx(a.omega, rel=1e-9)
        assert b.stable == a.stable and b.stability_method == "nyquist"
        assert b.residual < 1e-9


def test_complex_gain_count_equals_the_exact_count_for_real_gains():
    from receptance.studies.build import build_predictor
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_gains

    case = load_case("case4")
    d = design_gains(case)
    lp = predictor_loop(case.system, d.F, d.G, 0.1, 10, filter=build_predictor(case).filt)
    P = lp.unstable_count(0.0)
    for k in (0.05, 0.26, 0.27, 0.6, 1.0):
        assert _complex_gain_unstable(lp, k, P) == lp.unstable_count(k)


def test_backlash_cycle_of_a_known_loop():
    """A loop with a closed-form crossing: k/(s (s+1)^2) with backlash, N from the formula."""
    k = 4.0

    def L(w):
        s = 1j * w
        with np.errstate(divide="ignore", invalid="ignore"):
            return k / (s * (s + 1) ** 2)

    chain = ActuatorChain(backlash=(0.25, 0.25))
    lp = loop_from_callable(L, omega=np.geomspace(1e-2, 1e2, 4001), open_loop_unstable=0)
    res = predict_chain_limit_cycles(lp, chain)
    assert res.limit_cycles
    for c in res.limit_cycles:
        N = backlash_describing_function(c.amplitude, 0.25)
        assert abs(N * L(c.omega) + 1) <= 1e-9


def test_delay_free_loop_of_case1_with_saturation_has_no_cycle():
    """Case I's loop never crosses the negative real axis: no static-map limit cycle."""
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_gains

    case = load_case("case1")
    d = design_gains(case)
    lp = delay_free_loop(case.system, d.F, d.G)
    res = predict_chain_limit_cycles(lp, ActuatorChain(dead_zone=(0.9, 0.75),
                                                       saturation=(1.0, -1.0)), amplitudes=120)
    assert res.limit_cycles == []


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(saturation=(1.0, 0.5)), "lower"),
        (dict(saturation=(-1.0, -0.5)), "upper"),
        (dict(backlash=(-0.1, 0.1)), "negative"),
        (dict(dead_zone=(0.1, -0.2)), "negative"),
    ],
)
def test_bad_chains_raise(kw, match):
    with pytest.raises(ModelError, match=match):
        ActuatorChain(**kw)


def test_not_a_chain_raises():
    lp = loop_from_callable(lambda w: 1 / (1j * w + 1))
    with pytest.raises(DesignError, match="ActuatorChain"):
        predict_chain_limit_cycles(lp, "backlash")


@pytest.mark.parametrize("kind", ["delay-free", "delayed", "sampled", "predictor"])
def test_every_loop_kind_solves_the_balance(kind):
    """On each loop kind of case IV: the solutions satisfy N L = -1 and the mean balance;
    with a dead zone alone they are the standing solver's."""
    from receptance.studies.actuators import case_loop
    from receptance.studies.cases import load_case

    lp = case_loop(load_case("case4"), kind)
    grid = lp.grid()[:: 8 if kind == "delayed" else 3]
    dz = predict_limit_cycles(lp, DeadZone(0.5, 0.5), omega=grid)
    mine = predict_chain_limit_cycles(lp, ActuatorChain(dead_zone=(0.5, 0.5)), omega=grid,
                                      amplitudes=150)
    assert sorted(round(c.omega, 6) for c in dz.limit_cycles) == sorted(
        round(c.omega, 6) for c in mine.limit_cycles)
    chain = ActuatorChain(dead_zone=(0.5, 0.3), backlash=(0.05, 0.1))
    res = predict_chain_limit_cycles(lp, chain, omega=grid, amplitudes=80)
    L0 = complex(lp(np.array([0.0]))[0]).real
    for c in res.limit_cycles:
        N = complex(np.squeeze(chain.harmonics(c.amplitude, c.bias).N))
        assert abs(N * complex(lp(np.array([c.omega]))[0]) + 1) <= 1e-9
        mean = float(chain.harmonics(c.amplitude, c.bias).mean)
        assert abs(c.bias + L0 * mean) <= 1e-9 * (1 + abs(c.bias))


def test_continuous_predictor_loop_closes_on_the_delay_free_poles():
    """With N = 1 the FSP's characteristic equation is delay free: 1 + L = 0 at the
    assigned eigenvalues of Test case I (mu = -1 +- 1j), and not elsewhere."""
    from receptance.control.nonlinear.cfsp_loop import continuous_predictor_loop
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_filter, design_gains

    case = load_case("case1")
    d = design_gains(case)
    f = design_filter(case)
    lp = continuous_predictor_loop(case.system, d.F, d.G, case.delay, f.num, f.den)
    mu = -1.0 + 1.0j
    assert abs(1 + lp.response(np.array([mu / 1j]))[0]) <= 1e-9
    assert abs(1 + lp.response(np.array([(-0.5 + 2j) / 1j]))[0]) > 1e-2
    with pytest.raises(ModelError, match="delay"):
        continuous_predictor_loop(case.system, d.F, d.G, 0.0, f.num, f.den)


@pytest.mark.parametrize("chain", CHAINS)
def test_steady_output_harmonics_equal_the_quadrature(chain):
    for A, bias in ((1.7, 0.2), (3.0, -0.4)):
        h = chain.harmonics(A, bias)
        assert abs(chain.harmonic(A, 1, bias) - complex(np.squeeze(h.N)) * A) <= 1e-5
        th = np.linspace(0, 2 * np.pi, 4001)
        y = chain.steady_output(th, A, bias)
        # it is periodic and the play operator leaves it unchanged (a fixed point)
        again = chain.apply(bias + A * np.sin(np.concatenate([th, th])), initial=y[-1])
        np.testing.assert_allclose(again[-th.size:], y, atol=1e-12)


@pytest.mark.parametrize("chain", CHAINS + [ActuatorChain(dead_zone=(0.5, 0.3),
                                                          backlash=(0.05, 0.1))])
def test_threshold_is_where_the_first_harmonic_starts(chain):
    thr = chain.threshold()
    assert abs(chain.harmonics(thr * (1 - 1e-6)).N) == 0
    assert abs(chain.harmonics(thr * (1 + 1e-3)).N) > 0


def test_a_saturation_inside_the_play_never_moves_the_gear():
    chain = ActuatorChain(saturation=(0.1, -0.1), backlash=(0.15, 0.15))
    assert chain.threshold() == np.inf
    lp = loop_from_callable(lambda w: 5 / (1j * w + 1) ** 3)
    assert predict_chain_limit_cycles(lp, chain).limit_cycles == []
