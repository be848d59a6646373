"""The delay and input-disturbance figures (issue 15): drawn headless, labelled with units,
nothing clipped, saved."""

import numpy as np

from receptance.plots.delay import plot_delay_map, plot_estimate_bias, plot_rejection
from receptance.plots.style import clipped_texts
from receptance.studies.delay import DelayMap
from receptance.studies.disturbance import BiasStudy, RejectionStudy


def _map(y_key):
    x = np.linspace(-0.1, 0.1, 5) if y_key == "amplitude" else np.array([0.1, 0.4, 0.8])
    y = np.array([0.0, 0.2, 0.5]) if y_key == "amplitude" else np.array([0.01, 0.1, 1.0])
    stable = np.ones((3, x.size), dtype=bool)
    stable[-1, ::2] = False
    exact = np.ones(x.size, dtype=bool)
    exact[0] = False
    g = np.full(x.size, 0.15) if y_key == "amplitude" else np.array(0.3)
    return DelayMap("case1", "alpha_tau" if y_key == "amplitude" else "amplitude", y_key,
                    x, y, stable, np.zeros(stable.shape), exact, g,
                    "jitter" if y_key == "amplitude" else "sine", {"delay": 5.0})


def test_delay_maps_are_labelled_and_saved(tmp_path):
    for y_key in ("amplitude", "frequency"):
        path = tmp_path / f"{y_key}.png" if y_key == "amplitude" else None
        fig = plot_delay_map(_map(y_key), path=path)
        ax = fig.axes[0]
        assert "[s]" in ax.get_xlabel() or "[-]" in ax.get_xlabel()
        assert "[s]" in ax.get_ylabel() or "[Hz]" in ax.get_ylabel()
        assert ax.get_yscale() == ("log" if y_key == "frequency" else "linear")
        if path is not None:
            assert path.stat().st_size > 5000
            assert clipped_texts(fig) == []
        # amplitude map: unstable cells only at A = 0.5 > 0.15; the other: A = 0.1 < 0.3
        assert _map(y_key).violations() == (0 if y_key == "amplitude" else 1)


def test_a_violation_is_counted_inside_the_guaranteed_region():
    m = _map("amplitude")
    m.stable[1, 2] = False  # A = 0.2 above the bound 0.15: not inside
    assert m.violations() == 0
    m.guaranteed = np.full(5, 0.25)
    assert m.violations() == 1
    assert m.exact_disagreement() == 1  # exact says unstable at x[0], simulated stable


def test_rejection_and_bias_figures(tmp_path):
    f = np.geomspace(0.02, 2.0, 6)
    r = RejectionStudy("case1", f, ["a", "b"], np.vstack([f, 1 / f]), np.ones((2, 6)),
                       np.ones(6))
    fig = plot_rejection(r)
    assert len(fig.axes[0].get_lines()) == 3 and "[Hz]" in fig.axes[0].get_xlabel()
    b = BiasStudy("case1", np.array([0.0, 0.5]), "step", np.array([[0.9], [0.4]]),
                  np.array([[0.75], [1.25]]), np.array([0.9]), np.array([0.75]))
    np.testing.assert_allclose(b.bias[:, 1, 0], [-0.5, 0.5])
    fig = plot_estimate_bias(b, path=tmp_path / "b.png")
    assert "[input units]" in fig.axes[0].get_ylabel()
    assert clipped_texts(fig) == []
