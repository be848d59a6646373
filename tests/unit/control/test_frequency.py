"""Frequency views: H(jw), the loops, S + T = I, margins against python-control and roots."""

import control
import numpy as np
import pytest

from receptance.control import frequency as fr
from receptance.control.predictor import design_continuous_filter
from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem
from tests.conftest import CASE4

# Test case I (§4.2.1): the plant, F1, G1 and the FSP filter (tau_f = 0.5, w_r = 1 rad/s)
SYS1 = SecondOrderSystem([[1, 0], [0, 1]], [[1, -1], [-1, 1]], [[3, -2], [-2, 3]], [[1], [0]])
F1, G1 = np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]])
# Test case IV (§4.2.4) and its sampled gains at Ts = 0.1 s
SYS4 = SecondOrderSystem(B=[[1.0], [0.0], [0.0]], **CASE4)
F4 = np.array([[-40.0245, -3.9307, -7.0637]])
G4 = np.array([[-3.8827, 7.1916, 0.5330]])
W = np.geomspace(0.05, 30.0, 3000)


def _loop_ss(sys_: SecondOrderSystem, F: np.ndarray, G: np.ndarray) -> control.StateSpace:
    """python-control's L(s) = -[G F] (sI - A)^-1 Bs, assembled independently."""
    A, Bs = sys_.first_order()
    return control.ss(A, Bs, -np.hstack([G, F]), np.zeros((sys_.m, sys_.m)))


def test_receptance_inverts_the_dynamic_stiffness_and_matches_the_state_space():
    H = fr.receptance_response(SYS1, W)
    Z = (SYS1.K[None] - (W**2)[:, None, None] * SYS1.M[None]
         + 1j * W[:, None, None] * SYS1.C[None])
    assert np.max(np.abs(H.values @ Z - np.eye(2))) < 1e-10
    resp = SYS1.to_control().frequency_response(W)  # xi = [x; x'] per unit input
    x_of_u = np.moveaxis(np.asarray(resp.complex)[:2, 0, :], 0, 1)  # (F, n)
    assert np.allclose(H.values @ SYS1.B[:, 0], x_of_u, rtol=1e-9, atol=1e-12)
    # the phase is unwrapped: no jump of 360 degrees between neighbours (none of 180 either,
    # away from the undamped pole at 1 rad/s)
    ph = H.phase()[:, 0, 0]
    away = np.abs(W[1:] - 1.0) > 0.01
    assert np.max(np.abs(np.diff(ph))[away]) < 20.0


@pytest.mark.parametrize("delay", [0.0, 5.0])
def test_sensitivity_and_complementary_sensitivity_sum_to_identity(delay):
    sys2 = SecondOrderSystem(SYS1.M, SYS1.C, SYS1.K, [[1.0, 1.0], [2.0, 0.0]])
    F2 = np.array([[-0.5714, -1.1429], [-0.2857, -0.5714]])
    G2 = np.array([[-0.2857, -0.5714], [-0.1429, -0.2857]])
    for L in (fr.open_loop(SYS1, F1, G1, W, delay=delay),
              fr.open_loop(sys2, F2, G2, W, delay=delay),
              fr.open_loop(SYS4, F4, G4, W[W < np.pi / 0.1], delay=delay / 5, Ts=0.1)):
        S, T = fr.sensitivities(L)
        m = L.shape[0]
        assert np.max(np.abs(S.values + T.values - np.eye(m))) < 1e-9
        assert np.max(np.abs(S.values @ (np.eye(m) + L.values) - np.eye(m))) < 1e-9


def test_the_predictor_loop_closes_on_the_delay_free_poles():
    """With model = plant, I + L_fsp = (I - (1 - g) Q)^-1 (I - Q): S_fsp has (I - Q) below."""
    filt = design_continuous_filter(5.0, 0.5, [1.0])
    L0 = fr.open_loop(SYS1, F1, G1, W)
    Lp = fr.predictor_open_loop(SYS1, F1, G1, W, delay=5.0, filt=filt)
    S, _ = fr.sensitivities(Lp)
    g = filt(1j * W) * np.exp(-5j * W)
    Q = -L0.values[:, 0, 0]
    assert np.allclose(S.values[:, 0, 0], (1 - (1 - g) * Q) / (1 - Q), rtol=1e-8)
    # the plain Smith predictor (phi = 1) leaves T = the delay-free T times the delay
    Ls = fr.predictor_open_loop(SYS1, F1, G1, W, delay=5.0)
    _, Ts_ = fr.sensitivities(Ls)
    _, T0 = fr.sensitivities(L0)
    assert np.allclose(Ts_.values[:, 0, 0], T0.values[:, 0, 0] * np.exp(-5j * W), rtol=1e-8)
    phi, err = fr.filter_response(filt, W)
    assert np.allclose(phi.values[:, 0, 0], filt(1j * W))
    _, at = fr.filter_response(filt, [0.5, 1.0])
    assert abs(at.values[1, 0, 0]) < 1e-9 < abs(at.values[0, 0, 0])  # 1 - phi e^-s tau = 0


def _compare(ours: fr.Margins, theirs: tuple, rtol: float) -> None:
    gm, pm, sm, wpc, wgc, _ = theirs
    assert ours.gain_margin == pytest.approx(gm, rel=rtol)
    assert ours.phase_margin == pytest.approx(pm, rel=rtol, abs=1e-6)
    if np.isfinite(sm):  # python-control's is the smallest local minimum of |1 + L| (inf:
        # none); ours the smallest value on the grid
        assert ours.stability_margin == pytest.approx(sm, rel=max(rtol, 1e-3))
    if np.isfinite(wpc):
        assert ours.phase_crossover == pytest.approx(wpc, rel=rtol)
    else:
        assert np.isnan(ours.phase_crossover)
    assert ours.gain_crossover == pytest.approx(wgc, rel=rtol)


def test_margins_match_python_control_continuous_and_sampled():
    ours = fr.margins(fr.open_loop(SYS1, F1, G1, W))
    _compare(ours, control.stability_margins(_loop_ss(SYS1, F1, G1)), 1e-6)
    # the undamped mode at 1 rad/s turns the phase by 180 degrees: no phase crossover there
    assert ours.gain_margin == np.inf and ours.phase_margin > 0
    # the sampled loop of Test case IV, delay-free
    Ts = 0.1
    z = SYS4.zoh(Ts)
    P = control.ss(z.Ad, z.Bd, -np.hstack([G4, F4]), np.zeros((1, 1)), Ts)
    w4 = np.geomspace(0.05, np.pi / Ts * (1 - 1e-9), 4000)
    _compare(fr.margins(fr.open_loop(SYS4, F4, G4, w4, Ts=Ts)), control.stability_margins(P),
             1e-6)


def test_sampled_delayed_margins_match_python_controls_true_crossings():
    """With its l = 10 samples: python-control 0.10's discrete crossover polynomial has
    spurious roots (|L| = 0.27 at its 8.44 rad/s), so its crossovers are kept only where its
    own frequency response has |L| = 1; the phase margin is the smallest of those."""
    Ts, ell = 0.1, 10
    z = SYS4.zoh(Ts)
    P = control.ss(z.Ad, z.Bd, -np.hstack([G4, F4]), np.zeros((1, 1)), Ts)
    line = control.ss(np.eye(ell, k=-1), np.eye(ell, 1), np.eye(1, ell, k=ell - 1), [[0.0]], Ts)
    D = P * line
    w4 = np.geomspace(0.05, np.pi / Ts * (1 - 1e-9), 4000)
    ours = fr.margins(fr.open_loop(SYS4, F4, G4, w4, delay=ell * Ts, Ts=Ts))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(D, returnall=True)
    true = [(p, w) for p, w in zip(pm, wgc, strict=True)
            if abs(abs(D(np.exp(1j * w * Ts))) - 1.0) < 1e-6]
    assert len(true) < len(wgc)  # the spurious roots are there
    p_best, w_best = min(true, key=lambda t: abs(t[0]))
    assert ours.gain_crossover == pytest.approx(w_best, rel=1e-6)
    assert ours.phase_margin == pytest.approx(p_best, rel=1e-6)
    k = int(np.argmin(np.abs(np.log(gm))))
    assert ours.gain_margin == pytest.approx(gm[k], rel=1e-6)
    assert ours.phase_crossover == pytest.approx(wpc[k], rel=1e-6)


def test_delayed_margins_match_a_pade_model_and_the_exact_roots():
    """Case III's plant with tau = 0.1 s: margins against a Pade model of the delay; the delay
    margin of the delay-free loop against the exact rightmost root of the delay equation."""
    sys3 = SecondOrderSystem([[0.00474, 0.0002767], [0.0002767, 0.000168]],
                             [[0.012, 0.0004], [0.0004, 0.0003]],
                             [[0.4624, -0.1772], [-0.1772, 0.1932]], [[1.0], [0.0]])
    w3 = np.geomspace(1.0, 400.0, 6000)
    F3 = np.array([[-0.09, -0.002]])
    G3 = np.array([[-0.6, 0.05]])
    assert fr.closed_loop_stable(sys3, F3, G3)
    pade = control.tf(*control.pade(0.02, 8))
    ours = fr.margins(fr.open_loop(sys3, F3, G3, w3, delay=0.02))
    _compare(ours, control.stability_margins(_loop_ss(sys3, F3, G3) * pade), 1e-4)
    m0 = fr.margins(fr.open_loop(sys3, F3, G3, w3))
    dm = m0.delay_margin
    assert np.isfinite(dm) and dm > 0
    assert fr.closed_loop_stable(sys3, F3, G3, delay=0.97 * dm)
    assert not fr.closed_loop_stable(sys3, F3, G3, delay=1.03 * dm)
    # at that delay the Nyquist curve passes through -1 (at one of the gain crossovers)
    L = fr.open_loop(sys3, F3, G3, np.geomspace(1.0, 400.0, 200001), delay=dm)
    assert np.min(np.abs(1 + L.values[:, 0, 0])) < 1e-3


def test_case1_delay_margin_brackets_the_instability_of_the_delayed_loop():
    m = fr.margins(fr.open_loop(SYS1, F1, G1, W), closed_loop_stable=True)
    assert fr.closed_loop_stable(SYS1, F1, G1, delay=0.95 * m.delay_margin)
    assert not fr.closed_loop_stable(SYS1, F1, G1, delay=1.05 * m.delay_margin)
    assert not fr.closed_loop_stable(SYS1, F1, G1, delay=5.0)  # Fig. 4.4: unstable
    assert m.to_dict()["closed_loop_stable"] is True


def test_loop_at_a_time_of_one_input_is_the_loop_and_bad_input_is_refused():
    L = fr.open_loop(SYS1, F1, G1, W)
    assert fr.loop_at_a_time(L, 0) is L
    with pytest.raises(ModelError, match="out of range"):
        fr.loop_at_a_time(L, 1)
    with pytest.raises(ModelError, match="increasing grid"):
        fr.open_loop(SYS1, F1, G1, [1.0, 0.5])
    with pytest.raises(ModelError, match="pi/Ts"):
        fr.open_loop(SYS4, F4, G4, [1.0, 40.0], Ts=0.1)
    with pytest.raises(DesignError, match="whole number"):
        fr.open_loop(SYS4, F4, G4, [1.0, 2.0], Ts=0.1, delay=0.25)
    with pytest.raises(ModelError, match="0 < low < high"):
        fr.frequency_grid(SYS1, lo=10.0, hi=1.0)
    grid = fr.frequency_grid(SYS1, delay=5.0)
    assert np.all(np.abs(grid - 1.0) > 1e-9)  # the undamped pole is left out
    assert np.max(np.diff(grid)) <= np.pi / 20 + 1e-12  # the delay's phase unwraps


def test_a_response_as_a_table_and_json():
    pd = pytest.importorskip("pandas")
    L = fr.open_loop(SYS1, F1, G1, W[:50], delay=5.0)
    df = L.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "omega [rad/s]"
    assert list(df.columns) == ["L11", "|L11|", "phase L11 [deg]"]
    np.testing.assert_array_equal(df.index.to_numpy(), W[:50])
    # the columns are the response: |L| e^{j phase} gives it back
    back = df["|L11|"] * np.exp(1j * np.radians(df["phase L11 [deg]"]))
    np.testing.assert_allclose(back.to_numpy(), L.values[:, 0, 0], rtol=1e-12)
    d = L.to_dict()
    assert d["channels"]["1,1"]["phase_deg"] == df["phase L11 [deg]"].tolist()
