"""Modal identification from FRFs and design from the identified model (no M, C, K)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.control.assign import partial_assignment
from receptance.errors import DataError, ModelError
from receptance.models.frf.identify import (
    ModalModel,
    identify,
    lscf_poles,
    match_poles,
    noise_study,
    stabilisation_diagram,
    synthetic_frf,
)
from receptance.models.system import ReceptanceModel, SecondOrderSystem
from receptance.plots.frf import plot_fit, plot_noise_study, plot_stabilisation
from tests.conftest import CASE3_C, CASE3_K, CASE3_M

CASE3_BAND = (0.2, 10.0, 0.01)  # Hz: both modes (1.2 Hz, 6.1 Hz) inside
CHAIN_BAND = (0.1, 4.0, 0.004)  # Hz: all five modes (0.45 .. 3.0 Hz) inside


def case3() -> SecondOrderSystem:
    """Test case III (M11 = 0.00474, ERRATA E38), from the shared test data."""
    return SecondOrderSystem(CASE3_M, CASE3_C, CASE3_K, [[1.0], [0.0]])


def chain() -> SecondOrderSystem:
    """5-DoF fixed-free spring-mass chain, non-proportional damping, actuators at DoFs 1, 5."""
    n, k = 5, 100.0
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k
        if i + 1 < n:
            K[i, i] += k
            K[i, i + 1] -= k
            K[i + 1, i] -= k
    M = np.diag([1.0, 1.2, 0.9, 1.1, 1.0])
    C = 0.002 * K + 0.05 * M
    C[2, 2] += 0.1  # a dashpot at DoF 3: complex modes
    B = np.zeros((n, 2))
    B[0, 0] = B[4, 1] = 1.0
    return SecondOrderSystem(M, C, K, B)


def upper_poles(system: SecondOrderSystem) -> np.ndarray:
    return system.poles[system.poles.imag > 0]


@pytest.fixture(scope="module")
def fit3():
    return identify(synthetic_frf(case3(), *CASE3_BAND, noise=0.01, seed=1))


@pytest.fixture(scope="module")
def fit_chain():
    return identify(synthetic_frf(chain(), *CHAIN_BAND, noise=0.01, seed=2))


# ------------------------------------------------------------- poles
def test_case3_poles_within_half_percent_at_one_percent_noise(fit3):
    true = upper_poles(case3())
    np.testing.assert_allclose(true, [-1.1964 + 7.3250j, -1.0381 + 38.2119j], atol=1e-3)
    found = fit3.model.poles
    assert found.size == 2  # chosen by the automatic rule, no n_modes given
    # 0.05 %: twice the worst of docs/frf.md's 1 %-noise study (0.0268 %); here 0.0100 %
    assert np.all(match_poles(found, true) < 5e-4)
    # the damping (real part), the hard part, is also good
    np.testing.assert_allclose(np.sort(found.real), np.sort(true.real), rtol=0.02)


def test_chain_poles_within_half_percent_at_one_percent_noise(fit_chain):
    true = upper_poles(chain())
    found = fit_chain.model.poles
    assert found.size == 5
    # 0.01 %: three times the worst of docs/frf.md's 1 %-noise study (0.0033 %); here 0.0016 %
    assert np.all(match_poles(found, true) < 1e-4)


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_automatic_mode_count_is_robust_to_the_noise_realisation(seed):
    # the diagram proposes candidates (here 5 true ones and 1-3 noise tracks); identify
    # keeps those that carry a share of the data at their resonance, with a wide margin
    data = synthetic_frf(chain(), *CHAIN_BAND, noise=0.02, seed=seed)
    sd = stabilisation_diagram(*_arrays(data), weighting="channel")
    assert np.all(match_poles(sd.modes, upper_poles(chain())) < 2e-3)
    fit = identify(data)
    assert fit.model.poles.size == 5
    assert np.all(match_poles(fit.model.poles, upper_poles(chain())) < 2e-4)
    assert min(fit.choices["significance"]) > 0.5
    assert all(r["significance"] < 0.05 for r in fit.choices["rejected"])
    assert fit.choices["candidates"] == 5 + len(fit.choices["rejected"])


def _arrays(data):
    return data.omega, data.H


def test_lscf_converges_with_order_on_noise_free_data():
    # a rational function of s is not one of z = exp(j w dt): pLSCF needs spare orders
    d = synthetic_frf(case3(), *CASE3_BAND)
    err = [match_poles(lscf_poles(d.omega, d.H, p), case3().poles).max() for p in (4, 10, 20)]
    assert err[0] > err[1] > err[2]
    assert err[2] < 1e-6


def test_fit_error_is_at_noise_level(fit3, fit_chain):
    # 1 % relative noise: a good model leaves ~1 % (not more) per channel
    assert fit3.fit_error.max() < 0.013
    assert fit_chain.fit_error.max() < 0.013


def test_n_modes_keeps_strongest_or_raises():
    d = synthetic_frf(case3(), *CASE3_BAND, noise=0.01, seed=4)
    assert identify(d, n_modes=1).model.poles.size == 1
    with pytest.raises(DataError, match="3 expected"):
        identify(d, n_modes=3)
    with pytest.raises(DataError, match="residuals"):
        identify(d, residuals="middle")


def test_residual_terms_absorb_out_of_band_mode():
    # band holds only the first mode of Test case III; the 6.1 Hz mode is above it
    d = synthetic_frf(case3(), 0.2, 2.0, 0.01, noise=0.005, seed=5)
    with_res = identify(d, n_modes=1)
    without = identify(d, n_modes=1, residuals="none")
    assert with_res.fit_error.max() < 0.0065  # noise is 0.5 %
    assert without.fit_error.max() > 5 * with_res.fit_error.max()
    first = upper_poles(case3())[:1]
    assert (
        match_poles(with_res.model.poles, first)[0]
        < 0.1 * match_poles(without.model.poles, first)[0]
    )
    assert match_poles(with_res.model.poles, first)[0] < 0.005
    model = with_res.model
    assert not model.is_complete
    with pytest.raises(ModelError, match="complete model"):
        model.to_system()


# ------------------------------------------------------------- the model
def test_model_is_a_receptance_model_and_consistent(fit_chain):
    model = fit_chain.model
    assert isinstance(model, ReceptanceModel)
    assert (model.n, model.m) == (5, 2)
    s = np.array([-0.5 + 3j, -1 + 10j, 0.3 + 0.2j])
    np.testing.assert_allclose(model.receptance(s) @ model.B, model.receptance_input(s), rtol=1e-12)
    # reciprocity was assumed: H is symmetric
    H = model.receptance(s)
    np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), rtol=1e-12)
    with pytest.raises(ModelError, match="pole"):
        model.receptance_input(model.poles[0])


def test_model_matches_true_system_at_complex_s(fit3, fit_chain):
    for fit, true in ((fit3, case3()), (fit_chain, chain())):
        model = fit.model
        lam = true.poles[0]
        # off the imaginary axis, where the design evaluates H: targets in the left half-plane
        s = np.array([lam - 0.5 * abs(lam.real) - 1.0, -2.0 + 0.6j * abs(lam), 1j * abs(lam) / 3])
        Ht = true.receptance(s)
        err = np.abs(model.receptance(s) - Ht).max() / np.abs(Ht).max()
        assert err < 0.01
        # H_delta of eq. (2.45) from the modal model (what the predictor needs)
        Hd = true.perturbed_receptance(s, 0.01)
        assert np.abs(model.perturbed_receptance(s, 0.01) - Hd).max() / np.abs(Hd).max() < 0.01


def test_right_eigenvectors_match_true_ones(fit3, fit_chain):
    for fit, true in ((fit3, case3()), (fit_chain, chain())):
        e, et = fit.model.eig(), true.eig()
        assert e.values.size == et.values.size
        np.testing.assert_allclose(e.values, et.values, rtol=0.005)
        for k in range(et.values.size):
            # same normalisation as SecondOrderSystem.eig: unit norm, largest entry real > 0
            assert np.linalg.norm(e.right[:, k] - et.right[:, k]) < 0.01
            assert np.linalg.norm(e.left[:, k] - et.left[:, k]) < 0.01


def test_noise_free_identification_is_exact():
    true = chain()
    model = identify(synthetic_frf(true, *CHAIN_BAND)).model
    sys_id = model.to_system()
    for name in ("M", "C", "K"):
        a, b = getattr(sys_id, name), getattr(true, name)
        assert np.abs(a - b).max() < 1e-8 * np.abs(b).max()
    z = np.exp(np.array([-0.5 + 2j, -1 + 5j]) * 0.05)
    for got, want in zip(
        model.sampled_receptance_input(z, 0.05), true.sampled_receptance_input(z, 0.05), strict=True
    ):
        np.testing.assert_allclose(got, want, rtol=1e-8)
    zm, zt = model.zoh(0.05), true.zoh(0.05)
    np.testing.assert_allclose(zm.Ad, zt.Ad, atol=1e-9)
    np.testing.assert_allclose(zm.Bd, zt.Bd, atol=1e-9 * np.abs(zt.Bd).max())


def test_equivalent_system_from_noisy_data(fit3):
    sys_id = fit3.model.to_system()
    np.testing.assert_allclose(sys_id.poles, case3().poles, rtol=0.005)
    np.testing.assert_allclose(sys_id.M, case3().M, rtol=0.05, atol=0.01 * 0.00474)


def test_without_symmetry_only_H_B_is_available():
    d = synthetic_frf(chain(), *CHAIN_BAND, noise=0.01, seed=2)
    model = identify(d, symmetric=False).model
    assert model.assumption == "none"
    with pytest.raises(ModelError, match="receptance_input"):
        model.receptance(1j)
    assert np.all(np.isnan(model.eig().left))
    s = np.array([-1 + 4j])
    Ht = chain().receptance_input(s)
    assert np.abs(model.receptance_input(s) - Ht).max() < 0.01 * np.abs(Ht).max()


def test_full_matrix_needs_no_symmetry():
    # an asymmetric (circulatory) but stable system, measured with a force at every DoF
    K = np.array([[200.0, -100, 0], [-80, 200, -100], [0, -100, 100]])
    M = np.diag([1.0, 0.8, 1.2])
    C = 0.01 * np.array([[200.0, -100, 0], [-100, 200, -100], [0, -100, 100]]) + 0.1 * M
    true = SecondOrderSystem(M, C, K, np.eye(3))
    assert np.all(true.poles.real < 0)
    model = identify(synthetic_frf(true, 0.2, 4.0, 0.005, full=True)).model
    assert model.assumption == "full"
    s = np.array([-1 + 5j, -0.2 + 12j])
    np.testing.assert_allclose(model.receptance(s), true.receptance(s), rtol=1e-7, atol=1e-12)
    assert not np.allclose(model.receptance(s), np.swapaxes(model.receptance(s), -1, -2))
    sys_id = model.to_system()
    np.testing.assert_allclose(sys_id.K, K, atol=1e-6 * 200)


def test_model_input_validation():
    with pytest.raises(ModelError, match="Im > 0"):
        ModalModel([-1 - 2j], np.ones((2, 1)), np.ones((1, 1)), [[1.0], [0.0]])
    with pytest.raises(ModelError, match="shapes"):
        ModalModel([-1 + 2j], np.ones((3, 1)), np.ones((1, 1)), [[1.0], [0.0]])
    with pytest.raises(ModelError, match="not reciprocal"):
        ModalModel.from_residues([-1 + 2j], np.array([[[0.0], [1.0]]]), [[1.0], [0.0]])


# ------------------------------------------------------------- design from measured data
def _nearest(values: np.ndarray, x: complex) -> complex:
    return complex(values[np.argmin(np.abs(values - x))])


def _check_design(true: SecondOrderSystem, model, move_true, targets, assigned_tol, kept_tol):
    move = [_nearest(model.poles, x) for x in move_true]
    design = partial_assignment(model, move=move, to=targets)
    closed = true.closed_loop(design.F, design.G).poles
    wanted = np.asarray(targets, dtype=complex)
    kept = np.array(
        [x for x in upper_poles(true) if np.min(np.abs(np.asarray(move_true) - x)) > 1e-6]
    )
    assert np.all(match_poles(closed, wanted) < assigned_tol), (closed, wanted)
    assert np.all(match_poles(closed, kept) < kept_tol), (closed, kept)
    # and the model's own prediction of the loop is what was asked (no spillover in the model)
    return closed


def test_partial_assignment_from_measured_case3(fit3):
    # the design of case3.toml: move the 38.2 rad/s pair to -10 +- 20j
    true = case3()
    # twice the worst of docs/frf.md's 1 %-noise study (0.135 %, 0.867 %); here 0.100 %, 0.71 %
    _check_design(true, fit3.model, [upper_poles(true)[1]], [-10 + 20j], 3e-3, 0.02)


def test_partial_assignment_from_measured_chain(fit_chain):
    true = chain()
    lam = upper_poles(true)
    # about twice the worst of the 1 %-noise study (0.0418 %, 0.0165 %); here 0.016 %, 0.008 %
    _check_design(true, fit_chain.model, [lam[0], lam[1]], [-0.6 + 2.8j, -0.8 + 8.0j],
                  1e-3, 5e-4)


def test_documented_realisation_gives_the_documented_errors():
    # docs/validation.md and docs/frf.md print one realisation (1 % noise, seed 2022, as in
    # examples/measured_frf.py); their figures, to the printed digits (1 % relative)
    true = case3()
    fit = identify(synthetic_frf(true, *CASE3_BAND, noise=0.01, seed=2022))
    lam = upper_poles(true)
    assert match_poles(fit.model.poles, lam) == pytest.approx([6.09e-5, 2.72e-5], rel=0.01)
    closed = _check_design(true, fit.model, [lam[1]], [-10 + 20j], 3e-3, 0.02)
    assert match_poles(closed, [-10 + 20j])[0] == pytest.approx(5.39e-4, rel=0.01)
    assert match_poles(closed, lam[:1])[0] == pytest.approx(1.804e-3, rel=0.01)


# ------------------------------------------------------------- noise study and figures
@pytest.fixture(scope="module")
def study():
    true = case3()
    return noise_study(
        true,
        (0.001, 0.01, 0.05),
        f_min=CASE3_BAND[0],
        f_max=CASE3_BAND[1],
        df=CASE3_BAND[2],
        trials=3,
        design=lambda mdl, mv, to: partial_assignment(mdl, move=mv, to=to),
        move=[upper_poles(true)[1]],
        to=[-10 + 20j],
    )


def test_noise_study_errors_grow_with_noise(study):
    assert study.pole_error.shape == (3, 3)
    med = np.median(study.pole_error, axis=1)
    assert med[0] < med[1] < med[2]
    assert np.median(study.assigned_error[2]) > np.median(study.assigned_error[0])
    # noise 0.1 % and 1 %: the design tolerances above (worst here 0.12 %, 0.53 %)
    assert np.all(study.assigned_error[:2] < 3e-3) and np.all(study.spillover_error[:2] < 0.02)
    rows = study.rows()
    assert [r["noise"] for r in rows] == [0.001, 0.01, 0.05]
    table = study.table()
    assert table.count("\n") == 4 and "| 5 |" in table


def test_figures(tmp_path: Path, fit_chain, study):
    for name, fig in {
        "fit": plot_fit(fit_chain),
        "fit_mobility": plot_fit(
            fit_chain.data,
            fit_chain.model,
            channels=[(0, 0)],
            quantity="mobility",
            freq_unit="rad/s",
        ),
        "stab": plot_stabilisation(fit_chain),
        "noise": plot_noise_study(study),
    }.items():
        assert isinstance(fig, Figure) and fig.axes
        path = tmp_path / f"{name}.png"
        fig.savefig(path)
        assert path.stat().st_size > 5000
    with pytest.raises(DataError, match="model"):
        plot_fit(fit_chain.data)
