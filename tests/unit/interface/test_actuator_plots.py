"""Issue-14 figures draw headless from a study's rows (labelled axes with units)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from receptance.control.nonlinear import loop_from_callable  # noqa: E402
from receptance.control.nonlinear.chains import (  # noqa: E402
    ActuatorChain,
    predict_chain_limit_cycles,
)
from receptance.plots.actuators import (  # noqa: E402
    plot_chain_limit_cycles,
    plot_describing_functions,
)


def _row():
    def L(w):
        s = 1j * w
        return 10.0 / (s * (s + 1) ** 2)

    lp = loop_from_callable(L, omega=np.geomspace(1e-2, 1e2, 2001), open_loop_unstable=0)
    chain = ActuatorChain(backlash=(0.25, 0.25))
    pred = predict_chain_limit_cycles(lp, chain, amplitudes=150).limit_cycles
    t = np.linspace(0, 50, 2001)
    best = pred[0] if pred else None
    return {"label": "backlash", "chain": chain, "predicted": pred, "best": best,
            "simulated": {"first_harmonic": 1.0, "omega": 1.0}, "t": t, "v": np.sin(t),
            "loop": lp.name, "loop_object": lp}


def test_chain_figure_has_labelled_axes(tmp_path):
    with np.errstate(divide="ignore", invalid="ignore"):
        fig = plot_chain_limit_cycles([_row()], title="t")
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel()
    assert "(s)" in fig.axes[1].get_xlabel()
    fig.savefig(tmp_path / "a.png", dpi=40)
    fig = plot_describing_functions({"bl": ActuatorChain(backlash=(0.1, 0.1)),
                                     "sat": ActuatorChain(saturation=(1.0, -0.5))})
    assert all(ax.get_ylabel() for ax in fig.axes)
    fig.savefig(tmp_path / "b.png", dpi=40)
