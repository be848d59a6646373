"""SecondOrderSystem: validation, eigenpairs, receptances, H_delta, ZOH (issue 2)."""

import numpy as np
import pytest
from hypothesis import strategies as st

from receptance import ModelError, SecondOrderSystem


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
