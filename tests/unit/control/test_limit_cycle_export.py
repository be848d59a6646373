"""LimitCycleAnalysis draws and exports itself: ``.plot()`` and ``.to_pandas()``."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.control.nonlinear import LimitCycleAnalysis, analyze_limit_cycles
from receptance.models.system import SecondOrderSystem
from tests.conftest import CASE4

pd = pytest.importorskip("pandas")

F4 = np.array([-40.0245, -3.9307, -7.0637])
G4 = np.array([-3.8827, 7.1916, 0.5330])


@pytest.fixture(scope="module")
def analysis() -> LimitCycleAnalysis:
    """Test case IV, delay-free loop, dead zone 0.5 / 0.5 (Fig. 4.40)."""
    sys4 = SecondOrderSystem(B=[[1.0], [0.0], [0.0]], **CASE4)
    return analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5)


def test_plot_kinds_return_figures_with_labelled_axes(analysis, tmp_path):
    fig = analysis.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    nyq, df = fig.axes
    assert "Re" in nyq.get_xlabel() and "Im" in nyq.get_ylabel()
    assert "amplitude" in df.get_xlabel() and "N(A)" in df.get_ylabel()
    fig = analysis.plot("nyquist", path=tmp_path / "n.png")
    assert len(fig.axes) == 1 and "Re" in fig.axes[0].get_xlabel()
    assert (tmp_path / "n.png").read_bytes()[:4] == b"\x89PNG"
    fig = analysis.plot("describing_function", amplitude_unit="pdl")
    assert fig.axes[0].get_xlabel().endswith("[pdl]")
    # into a given axes
    host = Figure()
    ax = host.add_subplot()
    assert analysis.plot("nyquist", ax=ax) is host and ax.get_title().startswith("Nyquist")


def test_plot_rejects_unknown_kinds(analysis):
    with pytest.raises(ValueError, match="kind must be"):
        analysis.plot("bode")
    with pytest.raises(ValueError, match="ax is for one panel"):
        analysis.plot("both", ax=Figure().add_subplot())


def test_to_pandas_one_row_per_limit_cycle(analysis):
    df = analysis.to_pandas()
    assert list(df.columns) == list(LimitCycleAnalysis.COLUMNS)
    assert len(df) == len(analysis.limit_cycles) >= 1
    for row, lc in zip(df.itertuples(index=False), analysis.limit_cycles, strict=True):
        assert row.loop == analysis.loop.name
        assert row.omega == lc.omega and row.amplitude == lc.amplitude
        assert row.describing_function == lc.describing_function
        assert complex(row.crossing_re, row.crossing_im) == lc.crossing
        assert row.stable == lc.stable and row.stability_method == lc.stability_method
        assert (row.unstable_below, row.unstable_above) == lc.unstable_poles
        assert row.period == pytest.approx(2 * np.pi / lc.omega)
        assert row.input == lc.input_index and row.bias == lc.bias
    # the same numbers as the JSON export
    d = analysis.to_dict()["limit_cycles"]
    np.testing.assert_array_equal(df["amplitude"].to_numpy(), [x["amplitude"] for x in d])


def test_to_pandas_without_limit_cycles_keeps_the_columns(analysis):
    import dataclasses

    empty = dataclasses.replace(analysis, limit_cycles=[], note="none")
    df = empty.to_pandas()
    assert df.empty and list(df.columns) == list(LimitCycleAnalysis.COLUMNS)
