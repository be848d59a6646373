"""Issue 15's studies end to end on Test case I: the simulated stability maps against the
exact constant-delay theory and the small-gain bound; input-disturbance rejection and the
estimates' bias."""

import numpy as np
import pytest

from receptance.studies import delay as sd
from receptance.studies import disturbance as sdi
from receptance.studies.sweep.theory import boundary_agreement


def test_the_constant_delay_boundary_is_within_one_cell_of_the_exact_theory():
    """A fine grid of delay errors that fit no base step (0.025 x 5 s = 0.125 s, ...)."""
    a = np.linspace(-0.2, 0.2, 17)
    m = sd.delay_error_map("case1", a, [0.0], t_final=150.0)
    assert boundary_agreement(m.exact, m.stable[0]) <= 1
    assert m.exact.any() and not m.exact.all()


def test_no_simulated_instability_inside_the_small_gain_region_jitter():
    a = np.linspace(-0.1, 0.1, 5)
    A = np.array([0.0, 0.15, 0.3, 0.6, 1.2])
    m = sd.delay_error_map("case1", a, A, kind="jitter", seed=3, t_final=150.0)
    assert m.violations() == 0
    assert m.exact_disagreement() == 0
    assert not m.stable.all()  # the map reaches instability
    assert m.guaranteed[2] > 0.3  # alpha = 0: the bound guarantees a real region
    assert np.all(np.diff(m.guaranteed[2:]) < 0)  # and less as the mean error grows


def test_no_simulated_instability_inside_the_small_gain_region_sine():
    m = sd.amplitude_frequency_map("case1", [0.2, 0.35, 1.0, 2.0], [0.01, 0.1, 1.0],
                                   order="fifo", t_final=150.0)
    assert m.violations() == 0
    assert not m.stable.all()
    assert m.exact[0] and not m.exact[-1]  # frozen delays: 4.8-5.2 s stable, 3-7 s not


def test_input_disturbance_rejection_depends_on_the_filter():
    f = np.array([0.05, 1.0 / (2.0 * np.pi), 0.17, 0.5])  # 1 rad/s: the undamped mode
    r = sdi.rejection_ratio("case1", f, {"tau_f = 0.5 s": {},
                                         "tau_f = 2 s": {"predictor.tau_f": 2.0}},
                            t_final=180.0)
    assert r.ratio.shape == (2, 4)
    assert np.all(np.isfinite(r.rms_closed))
    assert np.all(r.ratio[:, 1] == 0.0)  # unbounded without control, bounded with it
    assert np.all(r.ratio[:, 2] < 0.7)  # near the resonance both designs reject
    assert np.max(np.abs(r.rms_closed[0] / r.rms_closed[1] - 1.0)) > 0.05


def test_a_step_disturbance_biases_the_uio_estimates_by_its_amplitude():
    """A constant input force looks to the unknown-input observer like a wider left dead
    zone: ``b_l`` is estimated ``d`` too large; ``b_r`` collapses (its projection at 0)."""
    b = sdi.estimate_bias("case1", [0.0, 0.1, 0.3])
    bias = b.bias[:, :, 0]
    assert np.max(np.abs(bias[:, 0])) < 1e-3
    np.testing.assert_allclose(bias[1, 1:], [0.1, 0.3], atol=0.01)
    assert np.all(b.right[1:, 0] < 0.5 * b.true_right[0])
    with pytest.raises(Exception, match="estimates no break points"):
        sdi.estimate_bias(sd.linear_case("case1"), [0.1])
