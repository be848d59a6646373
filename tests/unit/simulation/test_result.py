"""Result draws and exports itself: ``Result.plot()`` and ``Result.to_pandas()``."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.simulation.result import SIGNAL_NAMES, Result

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def run() -> Result:
    """A recorded run of two scenarios, n = 2, m = 1, with distinct numbers everywhere.

    Built from arrays, not simulated: what is tested is the drawing and the export, and
    every entry differs so that a transposed or shifted column would be caught.
    """
    rng = np.random.default_rng(7)
    T, B, n, m = 21, 2, 2, 1
    widths = {"x": n, "xdot": n, "v": m, "u_hat": m, "u_bar": m, "x_f": n, "xdot_f": n,
              "right": m, "left": m, "omega": m}
    arrays = {k: rng.standard_normal((T, B, w)) for k, w in widths.items()}
    return Result(t=np.linspace(0.0, 2.0, T), true_right=np.array([[0.9], [0.8]]),
                  true_left=np.array([[0.75], [0.7]]), diverged=np.array([False, True]),
                  diverged_at=np.array([np.nan, 1.5]), h=0.01, Ts=0.1,
                  delay_steps=np.array([0, 0]), info={"case": "case1"}, **arrays)


def test_plot_returns_a_figure_with_labelled_axes(run):
    fig = run.plot()
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 3  # x, xdot, control
    assert [ax.get_ylabel() for ax in axes] == ["displacement [m]", "velocity [m/s]",
                                                "input [N]"]
    assert axes[-1].get_xlabel() == "t [s]"
    assert all(ax.get_title() for ax in axes)
    # the first line of the first panel is x1 of scenario 0, drawn against t
    line = axes[0].lines[0]
    np.testing.assert_array_equal(line.get_xdata(), run.t)
    np.testing.assert_array_equal(line.get_ydata(), run.x[:, 0, 0])
    assert line.get_label() == "x1"
    assert fig.get_suptitle() == "case1"  # from result.info


def test_plot_signal_groups_scenarios_and_units(run):
    fig = run.plot(("estimates", "omega", "u_hat"), scenario=None, dof_units=["in", "rad"],
                   input_units=["lbf"], title="mine")
    assert [ax.get_ylabel() for ax in fig.axes] == ["break point [lbf]", "omega [lbf]",
                                                    "u_hat [lbf]"]
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert "b_r1 (scenario 0)" in labels and "b_r1 (scenario 1)" in labels
    assert fig.get_suptitle() == "mine"
    fig = run.plot(("x",), scenario=1, dof_units=["in", "rad"])
    assert fig.axes[0].get_ylabel() == "displacement (units in legend)"
    np.testing.assert_array_equal(fig.axes[0].lines[1].get_ydata(), run.x[:, 1, 1])
    fig.savefig(__import__("io").BytesIO(), format="png")  # renders headless
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == ["diverged at t = 1.5 s"]


def test_plot_rejects_unknown_signals_and_scenarios(run):
    with pytest.raises(ValueError, match="signals must be among"):
        run.plot(("x", "acceleration"))
    with pytest.raises(ValueError, match="signals must be among"):
        run.plot(())
    with pytest.raises(IndexError, match="out of range"):
        run.plot(scenario=2)


def test_to_pandas_holds_every_signal_of_every_scenario(run):
    df = run.to_pandas()
    T, B = run.t.size, run.batch
    want_cols = [f"{s}{i + 1}" for s in SIGNAL_NAMES
                 for i in range(getattr(run, s).shape[2])]
    assert list(df.columns) == want_cols
    assert df.shape == (T * B, sum(getattr(run, s).shape[2] for s in SIGNAL_NAMES))
    assert df.index.names == ["scenario", "t"]
    for b in range(B):
        part = df.xs(b, level="scenario")
        np.testing.assert_array_equal(part.index.to_numpy(), run.t)
        for s in SIGNAL_NAMES:
            arr = getattr(run, s)
            for i in range(arr.shape[2]):
                np.testing.assert_array_equal(part[f"{s}{i + 1}"].to_numpy(), arr[:, b, i])


def test_to_pandas_of_one_scenario_is_indexed_by_time(run):
    df = run.to_pandas(scenario=1)
    assert df.index.name == "t" and len(df) == run.t.size
    np.testing.assert_array_equal(df["x2"].to_numpy(), run.x[:, 1, 1])
    np.testing.assert_array_equal(df["u_bar1"].to_numpy(), run.u_bar[:, 1, 0])
    pd.testing.assert_frame_equal(df, run.to_pandas(scenario=-1))
    with pytest.raises(IndexError, match="out of range"):
        run.to_pandas(scenario=5)
