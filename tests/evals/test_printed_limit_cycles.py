"""The printed limit cycle of Test case IV (section 4.2.4, ERRATA E16), by harmonic balance."""

import numpy as np
import pytest

from receptance.control.nonlinear import (
    analyze_limit_cycles,
    describing_function,
)
from tests.unit.control.test_deadzone_limit_cycles import (
    A_FILT,
    ELL,
    F4,
    G4,
    TS,
    _amplitude_and_frequency,
    _filter_b11,
    _simulate_fsp_block_diagram,
)


@pytest.fixture
def filt4(sys4):
    return _filter_b11(sys4)


def test_case_iv_delay_free_loop_reproduces_section_4_2_4(sys4):
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5)
    assert len(res) == 1
    lc = res.limit_cycles[0]
    # ERRATA E15: crossing -10.652 at 2.5290 rad/s, N = 0.09388, A = 0.6146
    assert lc.omega == pytest.approx(2.5290, abs=5e-5)
    assert lc.crossing.real == pytest.approx(-10.652, abs=5e-4)
    assert abs(lc.crossing.imag) < 1e-9
    assert lc.describing_function == pytest.approx(0.09388, abs=5e-6)
    assert lc.amplitude == pytest.approx(0.6146, abs=5e-5)
    # the printed values (-10.6, 0.094, 0.615, 2.53 rad/s) to their printed digits
    assert round(lc.crossing.real, 1) == -10.7 and abs(lc.crossing.real + 10.6) < 0.06
    assert round(lc.describing_function, 3) == 0.094
    assert round(lc.amplitude, 3) == 0.615
    assert round(lc.omega, 2) == 2.53
    # section 4.2.4: stable (2 open-loop unstable poles are encircled for larger A)
    assert lc.stable is True and lc.locally_stable is True
    assert lc.stability_method == "closed-loop poles"
    assert lc.unstable_poles == (2, 0)
    # harmonic balance holds to rounding
    assert abs(1 + lc.describing_function * res.loop(np.array([lc.omega]))[0]) < 1e-9
    assert float(describing_function(lc.amplitude, 0.5)) == pytest.approx(
        lc.describing_function, rel=1e-12
    )


def test_case_iv_filter_matches_printed_and_predictor_module(sys4, filt4):
    num, den = filt4
    # printed phi(z) = (z^3 - 1.273 z^2 - 0.6766 z + 1.011) / (z^3 - 1.82 z^2 + 1.104 z - 0.2231)
    np.testing.assert_allclose(num, [1, -1.273, -0.6766, 1.011], atol=6e-4)
    np.testing.assert_allclose(den, [1, -1.82, 1.104, -0.2231], atol=6e-4)
    from receptance.control.predictor import design_discrete_filter, poles_to_cancel

    f = design_discrete_filter(poles_to_cancel(sys4, TS), ELL, A_FILT, Ts=TS)
    np.testing.assert_allclose(f.num, num, atol=1e-9)
    np.testing.assert_allclose(f.den, den, atol=1e-12)
    # ERRATA E16: |1 - z^-l phi| = 0.23 at 2.55 rad/s
    z = np.exp(1j * 2.55 * TS)
    assert abs(1 - z**-ELL * np.polyval(num, z) / np.polyval(den, z)) == pytest.approx(0.23, abs=5e-3)


def test_predictor_loop_gives_the_larger_e16_amplitude(sys4, filt4):
    num, den = filt4
    free = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5).limit_cycles[0]
    res = analyze_limit_cycles(
        sys4, F4, G4, 0.5, 0.5, delay=1.0, loop="predictor", Ts=TS, filter_num=num,
        filter_den=den,
    )
    stable = res.stable
    assert len(stable) == 1
    lc = stable[0]
    # ERRATA E16: harmonic balance of the predictor loop ~0.81 (vs 0.615 delay-free)
    assert lc.amplitude == pytest.approx(0.808536, abs=5e-7)  # validation.md's digits
    assert lc.amplitude > 1.25 * free.amplitude
    assert lc.omega == pytest.approx(2.549035, abs=5e-7)
    assert abs(1 + lc.describing_function * res.loop(np.array([lc.omega]))[0]) < 1e-9
    # the other crossing of the predictor loop is an unstable limit cycle
    others = [c for c in res.limit_cycles if not c.stable]
    assert len(others) == 1 and others[0].omega > 5 and others[0].unstable_poles[1] > 0
    # simulation of the sampled-data FSP scheme: the v oscillation that harmonic balance
    # predicts. DF analysis neglects harmonics (the dead-zone output at A/delta ~ 1.6 is far
    # from sinusoidal), so 10 % on amplitude is the tolerance; ERRATA E16 reports 0.847 in
    # simulation against 0.81 from harmonic balance.
    t, v = _simulate_fsp_block_diagram(sys4, num, den, 2000)
    amp, w = _amplitude_and_frequency(t[t > 120], v[t > 120])
    assert amp == pytest.approx(lc.amplitude, rel=0.10)
    assert w == pytest.approx(lc.omega, rel=0.02)
    assert amp > 1.25 * free.amplitude  # the delay-free prediction does not describe this loop
