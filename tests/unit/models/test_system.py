"""SecondOrderSystem: validation, eigenpairs, receptances, H_delta, ZOH (issue 2)."""

import numpy as np
import pytest
from hypothesis import strategies as st

from receptance import ModelError, SecondOrderSystem
from tests.conftest import CASE3_C, CASE3_K, CASE3_M_PRINTED


def random_system(seed: int, n: int, m: int, symmetric: bool) -> SecondOrderSystem:
    m = min(m, n)  # more inputs than DoFs makes B (and Bd) rank deficient
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    R = rng.normal(size=(n, n))
    K = R @ R.T + n * np.eye(n)
    Cr = rng.normal(size=(n, n))
    C = 0.1 * (Cr @ Cr.T)
    if not symmetric:
        K = K + 0.5 * rng.normal(size=(n, n))
        C = C + 0.05 * rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    return SecondOrderSystem(M, C, K, B)


systems = st.builds(
    random_system,
    st.integers(0, 10_000),
    st.integers(2, 6),
    st.integers(1, 3),
    st.booleans(),
)


def test_case1_eigenvalues(sys1):
    lam = sys1.poles
    np.testing.assert_allclose(lam, [1j, -1j, -1 + 2j, -1 - 2j], atol=1e-12)


def test_case3_eigenvalues_need_corrected_mass(sys3):
    # printed: -1.0382 +- 38.2093i, -1.1966 +- 7.3248i (ERRATA E38)
    lam = sys3.poles
    printed = np.array([-1.1966 + 7.3248j, -1.1966 - 7.3248j, -1.0382 + 38.2093j, -1.0382 - 38.2093j])
    assert np.max(np.abs(lam - printed) / np.abs(printed)) < 1e-4
    as_printed = SecondOrderSystem(CASE3_M_PRINTED, CASE3_C, CASE3_K, [1, 0]).poles
    # with the printed M11 = 0.047 the fast pair is near 34.3 rad/s, far from the text
    assert np.max(np.abs(as_printed - printed) / np.abs(printed)) > 0.05
    np.testing.assert_allclose(as_printed[2], -0.8799 + 34.3020j, atol=1e-3)


def test_case4_eigenvalues(sys4):
    printed = np.array([
        -0.9180 + 1.7606j, -0.9180 - 1.7606j,  # printed 1.7660i: transposed digits (E40)
        0.0947 + 2.5229j, 0.0947 - 2.5229j,
        -0.8848 + 8.4415j, -0.8848 - 8.4415j,
    ])
    np.testing.assert_allclose(sys4.poles, printed, atol=6e-5)
    assert not sys4.is_symmetric


def test_case1_zoh_matrices(sys1):
    zoh = sys1.zoh(0.1)
    Ad = np.array([
        [0.9858, 0.0092, 0.0949, 0.0050],
        [0.0092, 0.9858, 0.0050, 0.0949],
        [-0.2746, 0.1748, 0.8960, 0.0990],
        [0.1748, -0.2746, 0.0990, 0.8960],
    ])
    np.testing.assert_allclose(zoh.Ad, Ad, atol=5e-5)
    # printed Bd = [0.0048 0.00016 0.0949 0.0050]^T; 0.00016 is 0.000166 truncated (E43)
    np.testing.assert_allclose(zoh.Bd[:, 0], [0.0048, 0.000166, 0.0949, 0.0050], atol=5e-5)
    assert 0.00016 <= zoh.Bd[1, 0] < 0.00017
    np.testing.assert_allclose(zoh.Bd_pinv[0], [0.5339, 0.0184, 10.4861, 0.5501], atol=5e-5)












def test_case4_asymmetric_split_printed_form_is_undefined(sys4):
    # ERRATA E20: C_as s + K_as is 3x3 skew-symmetric, hence singular; the corrected form works
    parts = sys4.symmetric_split()
    Z = parts["C_as"] * (0.5 + 2j) + parts["K_as"]
    assert abs(np.linalg.det(Z)) < 1e-9
    np.testing.assert_allclose(sys4.receptance_from_symmetric(0.5 + 2j), sys4.receptance(0.5 + 2j))


def test_sampled_receptance_is_zoh_transfer(sys1):
    Ts = 0.1
    zoh = sys1.zoh(Ts)
    z = np.exp((-0.5 + 1j) * Ts)
    HzB, HdzB = sys1.sampled_receptance_input(z, Ts)
    P = np.linalg.solve(z * np.eye(4) - zoh.Ad, zoh.Bd)
    np.testing.assert_allclose(np.vstack([HzB, HdzB]), P)


def test_to_control_has_same_poles(sys4):
    ss = sys4.to_control()
    np.testing.assert_allclose(np.sort_complex(ss.poles()), np.sort_complex(sys4.poles), atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(M=[[1, 0], [0, -1]], C=np.eye(2), K=np.eye(2), B=[1, 0]), "positive definite"),
        (dict(M=[[1, 0.5], [0, 1]], C=np.eye(2), K=np.eye(2), B=[1, 0]), "symmetric"),
        (dict(M=np.eye(2), C=np.eye(3), K=np.eye(2), B=[1, 0]), "C has shape"),
        (dict(M=np.eye(2), C=np.eye(2), K=np.eye(2), B=[1, 0, 0]), "B has shape"),
        (dict(M=[[1, 0, 0], [0, 1, 0]], C=np.eye(2), K=np.eye(2), B=[1, 0]), "square"),
        (dict(M=np.eye(2), C=[[np.nan, 0], [0, 1]], K=np.eye(2), B=[1, 0]), "NaN"),
        (dict(M=np.eye(2), C=np.eye(2), K=np.eye(2), B=[0, 0]), "no actuator"),
        (dict(M=np.eye(2), C=np.eye(2), K=[["a", 0], [0, 1]], B=[1, 0]), "numeric"),
    ],
)
def test_bad_models_raise_model_error(kwargs, match):
    with pytest.raises(ModelError, match=match):
        SecondOrderSystem(**kwargs)


def test_bad_evaluation_arguments(sys1):
    with pytest.raises(ModelError, match="Ts"):
        sys1.zoh(0.0)
    with pytest.raises(ModelError, match="delta"):
        sys1.perturbed_receptance(1j, -1.0)
    with pytest.raises(ModelError, match="eigenvalue"):
        sys1.receptance(-1 + 2j)
    with pytest.raises(ModelError, match="not an open-loop eigenvalue"):
        sys1.eig().index_of(5 + 5j)
