"""SweepResult draws and exports itself: ``.plot()``, ``.to_pandas()``, ``.to_xarray()``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance.studies.sweep.run import SweepResult

pd = pytest.importorskip("pandas")
xr = pytest.importorskip("xarray")

A = "simulation.model_error.alpha_tau"
K = "simulation.model_error.alpha_K"
R = "plant.dead_zone.right"


def _sweep(grid: dict[str, list[float]], samples: int, random: bool = True) -> SweepResult:
    """A complete sweep built from arrays: rows in grid order (last key fastest), then samples."""
    shape = tuple(len(v) for v in grid.values())
    n = int(np.prod(shape, dtype=int)) * samples
    rng = np.random.default_rng(3)
    table: dict[str, np.ndarray] = {"scenario": np.arange(n), "batch": np.arange(n) // 4}
    idx = np.unravel_index(np.arange(n) // samples, shape) if grid else ()
    for axis, (k, vals) in enumerate(grid.items()):
        table[k] = np.asarray(vals, dtype=float)[idx[axis]]
    keys = list(grid)
    if random:
        table[R] = rng.uniform(0.1, 0.9, n)
        keys.append(R)
    table["stable"] = rng.uniform(size=n) > 0.3
    table["iae_x"] = rng.uniform(0.0, 2.0, n)
    table["note"] = np.array([f"s{i}" for i in range(n)], dtype=object)
    return SweepResult(table=table, keys=keys, grid_shape=shape, grid_values=dict(grid),
                       samples=samples, case_name="case3", out=Path("sweep.csv"),
                       info={"seed": 5, "evaluator": "simulate"})


@pytest.fixture(scope="module")
def grid2() -> SweepResult:
    return _sweep({A: [-0.4, 0.0, 0.4], K: [-0.2, 0.2]}, samples=4)


def test_to_pandas_is_the_table_indexed_by_scenario(grid2):
    df = grid2.to_pandas()
    assert df.index.name == "scenario" and len(df) == len(grid2)
    np.testing.assert_array_equal(df.index.to_numpy(), grid2.table["scenario"])
    assert list(df.columns) == [k for k in grid2.table if k != "scenario"]
    for k, v in grid2.table.items():
        if k != "scenario":
            np.testing.assert_array_equal(df[k].to_numpy(), v)
    assert df["stable"].dtype == bool and df["batch"].dtype.kind == "i"


def test_to_xarray_puts_the_grid_axes_as_dimensions(grid2):
    ds = grid2.to_xarray()
    assert dict(ds.sizes) == {A: 3, K: 2, "sample": 4}
    np.testing.assert_array_equal(ds[A].to_numpy(), [-0.4, 0.0, 0.4])
    np.testing.assert_array_equal(ds[K].to_numpy(), [-0.2, 0.2])
    np.testing.assert_array_equal(ds["sample"].to_numpy(), np.arange(4))
    assert set(ds.data_vars) == {"scenario", "batch", R, "stable", "iae_x", "note"}
    for name in ("scenario", "iae_x", "stable", R):
        assert ds[name].dims == (A, K, "sample")
    # the same numbers as the table, each at its grid point
    for sid in range(len(grid2)):
        cell = ds.sel({A: grid2.table[A][sid], K: grid2.table[K][sid],
                       "sample": sid % grid2.samples})
        assert int(cell["scenario"]) == sid
        assert float(cell["iae_x"]) == grid2.table["iae_x"][sid]
        assert bool(cell["stable"]) == grid2.table["stable"][sid]
    # and the reductions of SweepResult.grid()
    np.testing.assert_allclose(ds["iae_x"].mean("sample").to_numpy(), grid2.grid("iae_x"))
    np.testing.assert_array_equal(ds["stable"].all("sample").to_numpy(),
                                  grid2.grid("stable", "all"))
    assert ds.attrs == {"case": "case3", "samples": 4, "seed": 5, "evaluator": "simulate"}


def test_to_xarray_one_sample_per_point_and_pure_monte_carlo():
    one = _sweep({A: [-0.4, 0.4], K: [0.0, 0.1, 0.2]}, samples=1, random=False)
    ds = one.to_xarray()
    assert ds["iae_x"].dims == (A, K)  # no sample axis of length 1
    np.testing.assert_array_equal(ds["iae_x"].to_numpy(), one.table["iae_x"].reshape(2, 3))
    mc = _sweep({}, samples=6)
    ds = mc.to_xarray()
    assert dict(ds.sizes) == {"sample": 6}
    np.testing.assert_array_equal(ds[R].to_numpy(), mc.table[R])


def test_to_xarray_refuses_incomplete_or_shuffled_tables(grid2):
    import dataclasses

    part = dataclasses.replace(grid2, table={k: v[:-1] for k, v in grid2.table.items()})
    with pytest.raises(ValueError, match="incomplete"):
        part.to_xarray()
    order = np.roll(np.arange(len(grid2)), grid2.samples)
    shuffled = dataclasses.replace(grid2, table={k: v[order] for k, v in grid2.table.items()})
    with pytest.raises(ValueError, match="grid order"):
        shuffled.to_xarray()


def test_plot_kinds_return_figures_with_labelled_axes(grid2, tmp_path):
    fig = grid2.plot()  # two grid keys: a map of iae_x
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert "delay error" in ax.get_ylabel() and "stiffness error" in ax.get_xlabel()
    assert "IAE" in fig.axes[1].get_ylabel()  # the colour bar
    fig = grid2.plot("iae_x", "marginal", key=K, path=tmp_path / "m.png")
    assert "stiffness error" in fig.axes[0].get_xlabel() and "IAE" in fig.axes[0].get_ylabel()
    assert (tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG"
    fig = grid2.plot(kind="histogram")
    assert fig.axes[0].get_ylabel() == "scenarios [-]" and "IAE" in fig.axes[0].get_xlabel()
    mc = _sweep({}, samples=6)
    assert mc.plot().axes[0].get_ylabel() == "scenarios [-]"  # pure Monte Carlo: histogram
    one = _sweep({A: [-0.4, 0.0, 0.4]}, samples=2, random=False)
    assert "delay error" in one.plot().axes[0].get_xlabel()  # one key: a marginal


def test_plot_rejects_unknown_kinds_and_metrics(grid2):
    with pytest.raises(ValueError, match="kind must be"):
        grid2.plot(kind="surface")
    with pytest.raises(KeyError, match="no column"):
        grid2.plot("nope")
    with pytest.raises(ValueError, match="two-key grid"):
        _sweep({A: [0.0, 0.1]}, samples=1).plot(kind="map")


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s)
def test_a_real_sweep_exports_its_grid(tmp_path):
    """End to end: the linear-loop theory evaluator on a 3 x 2 grid of Test case III."""
    from receptance.studies.cases import load_case
    from receptance.studies.sweep.run import run_sweep

    case = load_case("case3", ["plant.dead_zone.right=[0.0]", "plant.dead_zone.left=[0.0]",
                               'compensation.kind="none"', "simulation.t_final=2.0"])
    r = run_sweep(case, grid=[f"{A}=-0.4:0.4:3", f"{K}=-0.2,0.2"], out=tmp_path / "s.csv",
                  progress=False, evaluator="theory")
    ds = r.to_xarray()
    assert dict(ds.sizes) == {A: 3, K: 2}
    np.testing.assert_array_equal(ds["stable"].to_numpy(), r.grid("stable", "all"))
    np.testing.assert_array_equal(ds["unstable_modes"].to_numpy(),
                                  r.column("unstable_modes").reshape(3, 2))
    assert len(r.to_pandas()) == 6
    assert isinstance(r.plot("unstable_modes"), Figure)
    # the Parquet copy holds the same table, column for column, with its dtypes
    pq = pytest.importorskip("pyarrow.parquet")
    back = pq.read_table(tmp_path / "s.parquet")
    assert back.column_names == list(r.table)
    for name, col in r.table.items():
        got = back.column(name).to_numpy()
        np.testing.assert_array_equal(got, col)
        assert got.dtype == col.dtype, name
    # --plot of a theory sweep: the map of unstable multipliers, unstable cells coloured too
    from receptance.plots.sweep import sweep_figures

    paths, summary = sweep_figures(r, tmp_path / "figs")
    assert [p.name for p in paths][0] == "map_unstable_modes.png"
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    assert summary["stable"] == int(np.sum(r.table["stable"])) and "bounded" not in summary
    mesh = r.plot("unstable_modes").axes[0].collections[0]
    shown = np.ma.getdata(mesh.get_array()).reshape(3, 2)  # y: the first grid key (alpha_tau)
    np.testing.assert_array_equal(shown, r.grid("unstable_modes"))
    assert not np.ma.is_masked(mesh.get_array())
