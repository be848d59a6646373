"""Long lines are thinned to what the pixels show before a figure is written: every
column's extremes kept (no peak disappears), the same pixels, the full data back after."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from receptance.plots import study as ps


def _columns(x, lo, hi, columns):
    return np.clip(((x - lo) * (columns / (hi - lo))).astype(int), 0, columns - 1)


@pytest.mark.parametrize("seed", range(5))
def test_every_column_keeps_its_extremes_its_ends_and_its_gaps(seed):
    rng = np.random.default_rng(seed)
    n, columns = int(rng.integers(5_000, 60_000)), int(rng.integers(50, 1_500))
    x = np.sort(rng.uniform(-1.0, 11.0, n))  # some outside the view [0, 10]
    y = np.cumsum(rng.normal(size=n))
    gaps = rng.choice(n, 5, replace=False)
    y[gaps] = np.nan
    keep = ps.envelope(x, y, 0.0, 10.0, columns)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == n - 1
    assert len(keep) <= 4 * columns + 5
    assert set(gaps) <= set(keep)  # the gaps stay
    col = _columns(x, 0.0, 10.0, columns)
    kept = np.zeros(n, bool)
    kept[keep] = True
    for c in np.unique(col):
        inside = np.flatnonzero(col == c)
        vals = y[inside]
        if np.all(np.isnan(vals)):
            continue
        assert np.nanmax(y[inside[kept[inside]]]) == np.nanmax(vals)
        assert np.nanmin(y[inside[kept[inside]]]) == np.nanmin(vals)
        assert kept[inside[0]] and kept[inside[-1]]


def _figure(t, y, **kw):
    fig = Figure(figsize=(7.0, 3.0))
    ax = fig.add_subplot()
    ax.plot(t, y, **kw)
    return fig, ax


def test_lines_are_thinned_while_written_and_given_back(tmp_path):
    t = np.linspace(0.0, 30.0, 40_001)
    y = np.sin(3 * t) * np.exp(-t / 10)
    fig, ax = _figure(t, y)
    short = ax.plot(t[:100], y[:100])[0]
    marked = ax.plot(t, -y, "o", markevery=500)[0]
    restore = ps.envelope_lines(fig, 1050)
    line = ax.get_lines()[0]
    assert len(line.get_xdata()) <= 4 * 1050 and np.max(line.get_ydata()) == y.max()
    assert len(short.get_xdata()) == 100 and len(marked.get_xdata()) == t.size  # left alone
    restore()
    assert len(line.get_xdata()) == t.size
    # save_figure thins and gives back; the pixels are those of the full data
    fig, ax = _figure(t, y)
    ps.save_figure(fig, tmp_path / "thin.png")
    assert len(ax.get_lines()[0].get_xdata()) == t.size
    real = ps.envelope_lines
    try:
        ps.envelope_lines = lambda fig, columns: (lambda: None)
        ps.save_figure(_figure(t, y)[0], tmp_path / "full.png")
    finally:
        ps.envelope_lines = real
    a, b = imread(tmp_path / "thin.png"), imread(tmp_path / "full.png")
    assert a.shape == b.shape
    assert np.mean(np.abs(a - b).max(axis=2) > 0.1) < 1e-3


def test_log_axes_and_unsorted_abscissae_are_left_alone():
    w = np.geomspace(1.0, 1e3, 20_000)
    fig, ax = _figure(w, 1 / w)
    ax.set_xscale("log")
    xs = np.random.default_rng(1).uniform(0, 1, 20_000)
    other = fig.add_subplot(212).plot(xs, xs)[0]
    ps.envelope_lines(fig, 100)
    assert len(ax.get_lines()[0].get_xdata()) == w.size and len(other.get_xdata()) == xs.size
