"""FRF identification results draw and export themselves: ModalFit, StabilisationDiagram,
NoiseStudy ``.plot()`` and ``.to_pandas()``."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.models.frf.identify import NoiseStudy, identify, synthetic_frf
from receptance.models.system import SecondOrderSystem
from tests.conftest import CASE3_C, CASE3_K, CASE3_M

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def fit():
    """Test case III identified from 1 % noisy synthetic receptances, 0.2-10 Hz."""
    sys3 = SecondOrderSystem(CASE3_M, CASE3_C, CASE3_K, [[1.0], [0.0]])
    return identify(synthetic_frf(sys3, 0.2, 10.0, 0.01, noise=0.01, seed=1))


@pytest.fixture(scope="module")
def study() -> NoiseStudy:
    rng = np.random.default_rng(0)
    return NoiseStudy(noise=np.array([0.001, 0.01, 0.05]),
                      pole_error=rng.uniform(1e-5, 1e-2, (3, 4)),
                      assigned_error=rng.uniform(1e-5, 1e-2, (3, 4)),
                      spillover_error=rng.uniform(1e-5, 1e-2, (3, 4)))


def test_modal_fit_plot_returns_figures_with_labelled_axes(fit):
    fig = fit.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    mag, ph = fig.axes
    assert mag.get_ylabel().startswith("|H|") and ph.get_ylabel() == "phase [deg]"
    assert ph.get_xlabel() == "frequency [Hz]"
    fig = fit.plot(channels=[(1, 0)], freq_unit="rad/s", quantity="mobility")
    assert fig.axes[1].get_xlabel() == "frequency [rad/s]"
    assert fig.axes[0].get_ylabel().startswith("|Y|")
    assert [ln.get_label() for ln in fig.axes[0].lines if not ln.get_label().startswith("_")] \
        == ["H2_1"]
    fig = fit.plot("stabilisation")
    assert fig.axes[0].get_ylabel() == "pLSCF model order"
    assert fig.axes[0].get_xlabel() == "natural frequency [Hz]"
    with pytest.raises(ValueError, match="kind must be"):
        fit.plot("bode")


def test_modal_fit_to_pandas_holds_measured_and_fitted(fit):
    df = fit.to_pandas()
    N, n, m = fit.data.H.shape
    assert df.shape == (N * n * m, 3) and list(df.columns) == ["freq_hz", "measured", "fitted"]
    assert df.index.names == ["omega", "response", "input"]
    fitted = fit.model.frf(fit.data.omega)
    for i in range(n):
        for j in range(m):
            ch = df.xs((i + 1, j + 1), level=("response", "input"))
            np.testing.assert_array_equal(ch.index.to_numpy(), fit.data.omega)
            np.testing.assert_array_equal(ch["measured"].to_numpy(), fit.data.H[:, i, j])
            np.testing.assert_allclose(ch["fitted"].to_numpy(), fitted[:, i, j], rtol=1e-14)
            np.testing.assert_allclose(ch["freq_hz"].to_numpy(), fit.data.freq_hz)
    # the fit error of the object, from the frame
    err = df.groupby(["response", "input"]).apply(
        lambda g: np.linalg.norm(g["fitted"] - g["measured"]) / np.linalg.norm(g["measured"]))
    np.testing.assert_allclose(err.to_numpy().reshape(n, m), fit.fit_error, rtol=1e-10)


def test_stabilisation_diagram_plot_and_to_pandas(fit):
    sd = fit.stabilisation
    fig = sd.plot(fit.data, freq_unit="rad/s")
    assert isinstance(fig, Figure)
    assert fig.axes[0].get_xlabel() == "natural frequency [rad/s]"
    assert fig.axes[1].get_ylabel() == "sum of |H_ij|"  # the data behind the poles
    assert len(sd.plot().axes) == 1
    df = sd.to_pandas()
    assert list(df.columns) == ["order", "pole", "omega_n", "freq_hz", "zeta", "stable"]
    assert len(df) == sum(p.size for p in sd.poles)
    for p, lam, st in zip(sd.orders, sd.poles, sd.stable, strict=True):
        rows = df[df["order"] == p]
        np.testing.assert_array_equal(rows["pole"].to_numpy(), lam)
        np.testing.assert_array_equal(rows["stable"].to_numpy(), st)
        np.testing.assert_allclose(rows["omega_n"].to_numpy(), np.abs(lam))
        np.testing.assert_allclose(rows["zeta"].to_numpy(), -lam.real / np.abs(lam))
    np.testing.assert_allclose(df["freq_hz"], df["omega_n"] / (2 * np.pi))


def test_noise_study_plot_and_to_pandas(study):
    fig = study.plot(limit=None)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "relative FRF noise [%]"
    assert ax.get_ylabel() == "relative pole error [%]"
    df = study.to_pandas()
    assert df.index.names == ["noise", "trial"] and df.shape == (12, 3)
    assert list(df.columns) == ["pole_error", "assigned_error", "spillover_error"]
    for name in df.columns:
        np.testing.assert_array_equal(df[name].to_numpy().reshape(3, 4), getattr(study, name))
    # rows() is the frame's median and maximum per level
    med = df.groupby(level="noise")["pole_error"].median().to_numpy()
    np.testing.assert_allclose(med, [r["pole_error_median"] for r in study.rows()])
    only_poles = NoiseStudy(study.noise, study.pole_error, None, None).to_pandas()
    assert list(only_poles.columns) == ["pole_error"]
