"""Case keys of issue 15: plant.delay_variation and simulation.input_disturbance, from the
file to the run (the case's run equals the same run built by hand), bad values refused with
one line and exit 2."""

import numpy as np
import pytest

from receptance.cli import main
from receptance.errors import CaseFileError
from receptance.simulation.delay import DelayVariation
from receptance.simulation.disturbance import InputDisturbance
from receptance.simulation.simulate import simulate
from receptance.studies.build import build_controller, build_plant, simulate_case
from receptance.studies.cases import load_case

KEYS = ["plant.delay_variation.kind='sine'", "plant.delay_variation.amplitude=0.37",
        "plant.delay_variation.frequency=0.05", "plant.delay_variation.order='fifo'",
        "simulation.input_disturbance.kind='step'",
        "simulation.input_disturbance.amplitude=[0.2]",
        "simulation.input_disturbance.time=3.0", "simulation.t_final=20.0"]


def test_the_keys_reach_the_plant_and_the_run():
    case = load_case("case1", KEYS)
    dv, dist = case.plant.delay_variation, case.simulation.input_disturbance
    assert (dv.kind, dv.amplitude, dv.frequency, dv.order) == ("sine", 0.37, 0.05, "fifo")
    assert dist.kind == "step" and dist.time == 3.0
    np.testing.assert_array_equal(dist.amplitude, [0.2])
    r = simulate_case(case, engine="numpy")
    plant = build_plant(case)
    assert plant.delay_variation == DelayVariation("sine", amplitude=0.37, frequency=0.05,
                                                   order="fifo")
    w = InputDisturbance("step", amplitude=[0.2], time=3.0)
    by_hand = simulate(plant, build_controller(case), t_final=20.0, h=0.01,
                       x0=case.simulation.x0, xdot0=case.simulation.xdot0,
                       input_disturbance=w.force(case.system.B), engine="numpy")
    np.testing.assert_array_equal(r.x, by_hand.x)
    plain = simulate_case(load_case("case1", ["simulation.t_final=20.0"]), engine="numpy")
    assert np.max(np.abs(plain.x - r.x)) > 1e-3  # the keys change the run


def test_per_scenario_values_of_the_new_keys():
    case = load_case("case1", KEYS)
    r = simulate_case(case, t_final=8.0, engine="numpy", batch_overrides={
        "plant.delay_variation.amplitude": [0.0, 0.37],
        "simulation.input_disturbance.amplitude": [0.0, 0.2]})
    one = simulate_case(load_case("case1", KEYS[:3] + ["plant.delay_variation.amplitude=0.0",
                                                       "plant.delay_variation.order='fifo'"]),
                        t_final=8.0, engine="numpy")
    np.testing.assert_array_equal(r.x[:, 0], one.x[:, 0])
    assert not np.array_equal(r.x[:, 0], r.x[:, 1])


@pytest.mark.parametrize("sets, match", [
    (["plant.delay_variation.kind='jitter'", "plant.delay_variation.amplitude=6.0"],
     "larger than the mean delay"),
    (["plant.delay_variation.kind='sine'", "plant.delay_variation.amplitude=6.0",
      "plant.delay_variation.frequency=0.1"], "negative"),
    (["plant.delay_variation.kind='table'", "plant.delay_variation.times=[0.0, 2.0, 1.0]",
      "plant.delay_variation.delays=[5.0, 5.0, 5.0]"], "strictly increasing"),
    (["plant.delay_variation.kind='table'", "plant.delay_variation.times=[0.0, 2.0]",
      "plant.delay_variation.delays=[5.0, -1.0]"], ">= 0"),
    (["plant.delay_variation.kind='ramp'", "plant.delay_variation.amplitude=1.0"],
     "duration"),
    (["plant.delay_variation.kind='step'", "plant.delay_variation.order='lifo'"], "order"),
    (["simulation.input_disturbance.kind='table'",
      "simulation.input_disturbance.times=[0.0, 1.0, 1.0]",
      "simulation.input_disturbance.values=[[1.0], [2.0], [3.0]]"], "strictly increasing"),
    (["simulation.input_disturbance.kind='step'",
      "simulation.input_disturbance.amplitude=[1.0, 2.0]"], "1 value"),
])
def test_bad_values_are_one_line_errors_with_exit_2(capsys, sets, match):
    with pytest.raises(CaseFileError, match=match):
        load_case("case1", sets)
    args = ["simulate", "case1", "--json", "--no-progress"]
    for s in sets:
        args += ["--set", s]
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
