"""Issue 14: limit cycles of saturation and backlash, predicted against simulated.

Test case IV without compensation (the discrete FSP loop of ERRATA E16): the dead zone alone,
in series with an asymmetric saturation, with a backlash, and with both. The describing
function neglects the harmonics the structure does not filter: the first-harmonic amplitude
of the simulated v is within 6 % of the prediction (and within the measured filtered-harmonic
ratio of the cycle) and its frequency within 1 %.
"""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from receptance.plots.actuators import (  # noqa: E402
    plot_chain_limit_cycles,
    plot_chain_sweep,
    plot_describing_functions,
)
from receptance.studies.actuators import limit_cycle_study  # noqa: E402
from receptance.studies.cases import load_case  # noqa: E402

CHAINS = {
    "dead zone": {},
    "dead zone + saturation": {"saturation": (3.0, -2.5)},
    "dead zone + backlash": {"backlash": (0.1, 0.15)},
    "dead zone + saturation + backlash": {"saturation": (3.0, -2.5), "backlash": (0.1, 0.15)},
}


def test_case4_chain_limit_cycles_match_harmonic_balance(tmp_path):
    rows = limit_cycle_study(load_case("case4"), CHAINS, t_final=300.0, settle=200.0)
    for row in rows:
        assert not row["diverged"], row["label"]
        assert row["best"] is not None, row["label"]
        assert row["amplitude_error"] <= 0.06, (row["label"], row["amplitude_error"])
        assert row["omega_error"] <= 0.01, (row["label"], row["omega_error"])
        assert row["simulated"]["first_harmonic"] > 0.5  # a real oscillation
        # the error is within the measured filter hypothesis (filtered higher harmonics)
        assert row["amplitude_error"] <= row["best"].harmonic_ratio, row["label"]
    # the backlash's lag raises the frequency and the amplitude of the cycle
    dz, bl = rows[0], rows[2]
    assert bl["best"].omega > dz["best"].omega and bl["best"].amplitude > dz["best"].amplitude
    assert bl["simulated"]["omega"] > dz["simulated"]["omega"]
    # the saturation adds an unstable cycle far out: the edge of the region of attraction
    far = [c for c in rows[1]["predicted"] if c.amplitude > 5.0]
    assert far and not any(c.stable for c in far)
    fig = plot_chain_limit_cycles(rows, title="Test case IV, uncompensated")
    fig.savefig(tmp_path / "chains.png")
    fig = plot_describing_functions({r["label"]: r["chain"] for r in rows})
    fig.savefig(tmp_path / "df.png")
    assert (tmp_path / "chains.png").stat().st_size > 10_000


def test_case4_saturation_too_low_diverges_as_the_unstable_cycle_says():
    """Limits below the initial swing: the flutter mode escapes (the unstable cycle is small)."""
    rows = limit_cycle_study(load_case("case4"), {"tight": {"saturation": (1.0, -1.2)}},
                             t_final=200.0, settle=100.0)
    row = rows[0]
    unstable = [c for c in row["predicted"] if not c.stable]
    assert unstable
    assert row["diverged"] or not np.isfinite(row["simulated"]["omega"])


def test_case4_backlash_sweep_follows_the_describing_function(tmp_path):
    """Total play 0 .. 0.4: amplitude and frequency rise with the play, as predicted."""
    widths = np.linspace(0.0, 0.4, 9)
    rows = limit_cycle_study(load_case("case4"),
                             {f"b={w:.2f}": {"backlash": (w / 2, w / 2)} for w in widths})
    pa = np.array([r["best"].amplitude for r in rows])
    sa = np.array([r["simulated"]["first_harmonic"] for r in rows])
    pw = np.array([r["best"].omega for r in rows])
    sw = np.array([r["simulated"]["omega"] for r in rows])
    assert np.all(np.diff(pa) > 0) and np.all(np.diff(sa) > 0)
    assert np.all(np.diff(pw) > 0) and np.all(np.diff(sw) > 0)
    assert np.max(np.abs(pa - sa) / pa) <= 0.04
    ratio = np.array([r["best"].harmonic_ratio for r in rows])
    assert np.all(np.abs(pa - sa) / pa <= ratio)
    assert np.max(np.abs(pw - sw) / pw) <= 0.005
    plot_chain_sweep(rows, widths, "total play b (pdl)").savefig(tmp_path / "sweep.png")


def test_case1_the_actuator_sticks_and_the_undamped_mode_rings():
    """Test case I (continuous FSP, its loop with the model driven by v): the only balances
    are at the threshold and at the open-loop undamped mode (1 rad/s), where |L| is huge and
    N -> 0; the simulated v rings there below the threshold, the actuator stuck. A saturation
    alone: no cycle, the loop settles."""
    case = load_case("case1")
    rows = limit_cycle_study(case, {"dead zone": {}, "dz+sat": {"saturation": (1.0, -1.2)},
                                    "dz+backlash": {"backlash": (0.1, 0.15)}})
    nodz = case.with_changes({"plant.dead_zone": None})
    rows += limit_cycle_study(nodz, {"backlash": {"backlash": (0.2, 0.2)}})
    for row in rows:
        assert row["loop"] == "continuous-predictor"
        thr = row["chain"].threshold()
        for c in row["predicted"]:
            assert abs(c.omega - 1.0) <= 1e-3 and c.amplitude <= thr * 1.01, row["label"]
        sim = row["simulated"]
        assert abs(sim["omega"] - 1.0) <= 1e-3
        assert sim["amplitude"] + abs(sim["bias"]) < thr  # below the threshold: stuck
    assert rows[0]["predicted"] == []  # the dead zone alone: no balance at all
    sat = limit_cycle_study(nodz, {"saturation": {"saturation": (1.0, -1.0)}})[0]
    assert sat["predicted"] == [] and sat["simulated"]["amplitude"] < 1e-6
