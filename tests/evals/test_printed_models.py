"""The dissertation's printed eigenvalues and ZOH matrices (Chapter 4), computed by models/system.py."""

import numpy as np

from receptance import SecondOrderSystem
from tests.conftest import CASE3_C, CASE3_K, CASE3_M_PRINTED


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
