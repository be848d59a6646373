"""Figures of the describing-function analysis (Figs. 4.40 and 4.41 B)."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.control.nonlinear import (
    DeadZone,
    analyze_limit_cycles,
    loop_from_callable,
    predict_limit_cycles,
)
from receptance.models.system import SecondOrderSystem
from receptance.plots import deadzone as pdz

F4 = np.array([-40.0245, -3.9307, -7.0637])
G4 = np.array([-3.8827, 7.1916, 0.5330])


def _png(path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_nyquist_and_describing_function_figures(sys4, tmp_path):
    res = analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5)
    lc = res.limit_cycles[0]
    fig = pdz.plot_nyquist(res, path=tmp_path / "nyq.png")
    assert isinstance(fig, Figure) and _png(tmp_path / "nyq.png")
    ax = fig.axes[0]
    assert "Re" in ax.get_xlabel() and "Im" in ax.get_ylabel()
    # the predicted intersection is marked where the curve meets -1/N(A)
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert len(marks) == 1
    assert marks[0].get_xdata()[0] == pytest.approx(lc.crossing.real)
    lo, hi = ax.get_xlim()
    assert lo < lc.crossing.real < hi
    fig = pdz.plot_describing_function(res, path=tmp_path / "df.png", amplitude_unit="pdl")
    assert _png(tmp_path / "df.png")
    ax = fig.axes[0]
    assert "[pdl]" in ax.get_xlabel() and "N(A)" in ax.get_ylabel()
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert marks[0].get_xdata()[0] == pytest.approx(lc.amplitude)
    assert marks[0].get_ydata()[0] == pytest.approx(lc.describing_function)
    fig = pdz.plot_limit_cycles(res, path=tmp_path / "both.png")
    assert len(fig.axes) == 2 and _png(tmp_path / "both.png")


def test_figures_without_limit_cycles_and_for_other_nonlinearities(tmp_path):
    system = SecondOrderSystem([[1.0]], [[0.5]], [[4.0]], [[1.0]])
    res = analyze_limit_cycles(system, [[-1.0]], [[0.0]], 0.5, 0.5)
    assert res.limit_cycles == []
    fig = pdz.plot_limit_cycles(res, path=tmp_path / "none.png")
    assert _png(tmp_path / "none.png") and len(fig.axes) == 2
    loop = loop_from_callable(lambda w: 10 / (1j * np.asarray(w) + 1) ** 3)  # -1.25 at sqrt(3)
    other = predict_limit_cycles(loop, np.tanh, amplitude_range=(0.01, 100))
    assert len(other) == 1
    pdz.plot_nyquist(other, path=tmp_path / "tanh.png")
    with pytest.raises(TypeError, match="DeadZone"):
        pdz.plot_describing_function(other)
    dz = predict_limit_cycles(loop, DeadZone(0.2))
    assert dz.limit_cycles and dz.limit_cycles[0].omega == pytest.approx(np.sqrt(3), rel=1e-9)
