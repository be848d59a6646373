"""The issue-14 study's pieces: measuring a cycle, the case's chain and actuated plant."""

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.studies.actuators import actuated_plant, case_chain, case_loop, measure_cycle
from receptance.studies.cases import load_case


def test_measure_cycle_of_a_known_sinusoid_with_harmonics():
    t = np.arange(0.0, 100.0, 0.01)
    v = 0.3 + 1.5 * np.sin(2.2 * t + 0.4) + 0.2 * np.sin(6.6 * t)
    m = measure_cycle(t, v, 20.0)
    assert m["omega"] == pytest.approx(2.2, rel=1e-4)
    assert m["first_harmonic"] == pytest.approx(1.5, rel=2e-3)
    assert m["bias"] == pytest.approx(0.3, abs=5e-3)
    assert np.isnan(measure_cycle(t, np.full_like(t, np.nan), 20.0)["omega"])


def test_case_keys_reach_the_plant_and_the_chain():
    case = load_case("case1", ["plant.saturation.upper=[1.0]", "plant.saturation.lower=[-1.2]",
                               "plant.backlash.right=[0.1]", "plant.backlash.left=[0.3]",
                               "plant.dead_zone_schedule.kind='step'",
                               "plant.dead_zone_schedule.time=4.0",
                               "plant.dead_zone_schedule.right_end=[0.5]"])
    chain = case_chain(case)
    assert chain.dead_zone == (0.9, 0.75) and chain.saturation == (1.0, -1.2)
    assert chain.backlash == (0.1, 0.3)
    plant = actuated_plant(case)
    np.testing.assert_array_equal(plant.saturation[0], [[1.0]])
    np.testing.assert_array_equal(plant.backlash[1], [[0.3]])
    r, l_ = plant.schedule[0].at(np.array([3.9, 4.0]))
    np.testing.assert_array_equal(r[:, 0], [0.9, 0.5])
    np.testing.assert_array_equal(l_[:, 0], [0.75, 0.5])  # left_end defaults to right_end


def test_schedule_needs_the_dead_zone_and_loops_are_named():
    with pytest.raises(CaseFileError, match=r"drifts from \[plant.dead_zone\]"):
        load_case("case1").with_changes({"plant.dead_zone": None, "plant.dead_zone_schedule":
                                         {"kind": "step", "right_end": [0.5]}})
    with pytest.raises(CaseFileError, match="predictor.kind"):
        case_loop(load_case("case1"), "predictor")
    assert case_loop(load_case("case4")).name == "predictor"


@pytest.mark.parametrize(
    ("sets", "words"),
    [
        (["plant.saturation.upper=[1.0]", "plant.saturation.lower=[0.5]"], "bracket zero"),
        (["plant.backlash.right=[-0.1]"], ">= 0"),
        (["plant.dead_zone_schedule.kind='table'", "plant.dead_zone_schedule.times=[0.0, 2.0, 1.0]",
          "plant.dead_zone_schedule.right_table=[[0.1], [0.2], [0.3]]"], "strictly increasing"),
    ],
)
def test_bad_actuator_keys_are_one_line_errors_at_the_cli(capsys, sets, words):
    from receptance.cli import main

    args = ["show", "case1"]
    for s in sets:
        args += ["--set", s]
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2
    assert err.startswith("error:") and words in err and "\n" not in err
    assert "Traceback" not in err


def test_analyze_actuator_of_a_case_with_a_backlash():
    import json

    from receptance.studies.actuators import analyze_actuator

    case = load_case("case4", ["plant.backlash.right=[0.05]"])
    res = analyze_actuator(case)
    assert res.loop.name == "predictor" and res.chain.backlash == (0.05, 0.05)
    stable = res.stable
    assert len(stable) == 1 and stable[0].stability_method == "nyquist"
    assert np.isfinite(stable[0].harmonic_ratio)
    json.dumps(res.to_dict())
    with pytest.raises(CaseFileError, match="no actuator"):
        analyze_actuator(load_case("case4").with_changes({"plant.dead_zone": None}))
