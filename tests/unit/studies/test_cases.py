"""Case files: built-ins, overrides, validation errors naming the key, the typed case."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from receptance import CaseFileError
from receptance.studies.cases import (
    SCHEMA,
    DeadZoneSpec,
    apply_override,
    builtin_names,
    builtin_text,
    load_case,
    parse_case,
)
from receptance.studies.cases.model import SPECS, spec_fields
from receptance.studies.design import design_case

MINIMAL = """
name = "mini"
[plant]
M = [[1.0, 0.0], [0.0, 1.0]]
C = [[0.1, 0.0], [0.0, 0.1]]
K = [[2.0, -1.0], [-1.0, 2.0]]
B = [[1.0], [0.0]]
[design]
move = ["-0.05+0.998749j"]
to = ["-1+1j"]
"""


def test_builtins_load_and_design():
    assert builtin_names() == ["case1", "case2", "case3", "case4"]
    for name in builtin_names():
        case = load_case(name)
        assert case.name == name
        result = design_case(case)
        assert result.design.F.shape == (case.m, case.n)
        assert np.all(np.isfinite(result.design.F))


def test_builtin_values_follow_errata():
    c3 = load_case("case3")
    assert c3.plant.M[0, 0] == pytest.approx(0.00474)  # E38
    c4 = load_case("case4")
    assert c4.compensation.initial_right[0] == 0.0  # E45
    assert c4.predictor.a == pytest.approx(np.exp(-0.5), rel=1e-12)  # E41
    c1 = load_case("case1")
    assert c1.plant.dead_zone.left[0] == pytest.approx(0.75)  # E3, magnitude


def test_overrides_apply_before_validation():
    case = load_case("case1", ["plant.delay=2.5", 'design.to=["-2+1j"]', "design.delay_aware=true"])
    assert case.delay == 2.5
    np.testing.assert_allclose(case.design.to, [-2 + 1j])
    assert case.design.delay_aware is True
    raw = {"a": {"b": 1}}
    apply_override(raw, "a.c.d=word")
    assert raw["a"]["c"]["d"] == "word"


def test_minimal_case_and_defaults():
    case = parse_case(MINIMAL)
    assert case.delay == 0.0 and case.predictor.kind == "none"
    assert case.plant.dead_zone is None
    assert case.compensation.excitation is None and case.simulation.noise is None
    assert dataclasses.astuple(case.simulation.model_error) == (0.0, 0.0, 0.0, 0.0)
    assert (case.simulation.t_final, case.simulation.step) == (10.0, 0.01)
    assert case.compensation.beta == 1e6 and case.plant.units == "SI"
    d = design_case(case).design
    assert d.F.shape == (1, 2)


@pytest.mark.parametrize(
    "edit, match",
    [
        (("[design]", "[design]\nbogus = 1"), "unknown key 'design.bogus'"),
        (("B = [[1.0], [0.0]]", "B = [[1.0], [0.0], [3.0]]"), r"\[plant\]: B has shape"),
        (("M = [[1.0, 0.0], [0.0, 1.0]]", "M = [[1.0, 0.0], [0.0]]"), "'plant.M'.*same length"),
        (("M = [[1.0, 0.0], [0.0, 1.0]]", 'M = "eye"'), "'plant.M': expected a matrix"),
        (('to = ["-1+1j"]', 'to = ["minus one"]'), "'design.to'.*not a complex"),
        (('to = ["-1+1j"]', 'to = ["-1+1j", "-2"]'), "same length"),
        (("[design]", "[design]\nmethod = \"magic\""), "'design.method': expected one of"),
        (("[design]", "[simulation]\nx0 = [1.0]\n[design]"), "'simulation.x0': expected 2 values"),
        (("[design]", "[plant.dead_zone]\nright = [-0.1]\nleft = [0.1]\n[design]"), "magnitudes"),
        (("[design]", "[plant.dead_zone]\nright = [0.1]\n[design]"), "missing key 'plant.dead_zone.left'"),
        (("[design]", "[predictor]\nkind = \"continuous\"\n[design]"), "needs key 'predictor.tau_f'"),
        (("[design]", "[simulation]\nstep = -1.0\n[design]"), "'simulation.step': must be > 0"),
        (("C = [[0.1, 0.0], [0.0, 0.1]]", "C = [[0.1, 0.0], [0.0, nan]]"), "finite"),
        (("[design]", "[design]\nmethod = \"given\""), "needs key 'design.F'"),
        (("[plant]", "[plant]\ndelay = true"), "'plant.delay': expected a number"),
    ],
)
def test_malformed_cases_name_the_key(edit, match):
    old, new = edit
    text = MINIMAL.replace(old, new, 1)
    with pytest.raises(CaseFileError, match=match):
        parse_case(text)


def test_not_toml_and_missing_plant(tmp_path):
    with pytest.raises(CaseFileError, match="not valid TOML"):
        parse_case("this is = = not toml")
    with pytest.raises(CaseFileError, match=r"missing table \[plant\]"):
        parse_case('name = "x"')
    with pytest.raises(CaseFileError, match="neither a built-in"):
        load_case(tmp_path / "absent.toml")
    with pytest.raises(CaseFileError, match="KEY=VALUE"):
        load_case("case1", ["plant.delay"])
    with pytest.raises(CaseFileError, match="no built-in case"):
        builtin_text("case9")


def test_case_from_path(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(MINIMAL.replace('name = "mini"\n', ""))
    case = load_case(p)
    assert case.name == "mine"


def test_typed_case_is_frozen_and_its_fields_are_the_schema_keys():
    case = load_case("case1")
    assert isinstance(case.plant.dead_zone, DeadZoneSpec)
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.plant.delay = 1.0
    with pytest.raises(ValueError):
        case.plant.dead_zone.right[0] = 9.0  # arrays are read-only
    # every dotted key of the schema is an attribute path of the typed case
    case = case.with_changes({"compensation.excitation": {"amplitude": 1.0, "frequency": 2.0},
                              "simulation.noise": {"power": 1e-9, "sample_time": 0.01},
                              "plant.delay_variation": {"kind": "sine"},
                              "simulation.input_disturbance": {"kind": "step"},
                              "compensation.saturation": {"upper": [1.0], "lower": [-1.0]},
                              "compensation.backlash": {"right": [0.1]},
                              "plant.saturation": {"upper": [1.0], "lower": [-1.0]},
                              "plant.backlash": {"right": [0.1]},
                              "plant.dead_zone_schedule": {"kind": "step",
                                                           "right_end": [0.5]}})
    assert case.compensation.excitation.duration == float("inf")
    assert case.simulation.noise.seed == 0
    for path, keys in SCHEMA.items():
        for key in keys:
            node = case
            for part in (f"{path}.{key}" if path else key).split("."):
                node = getattr(node, part)
    # and each spec holds exactly its table's keys (plus its sub-tables)
    assert set(SPECS) == set(SCHEMA) - {""}
    for path in SPECS:
        subs = {p.rsplit(".", 1)[1] for p in SCHEMA if p.startswith(path + ".")
                and p.count(".") == path.count(".") + 1}
        assert set(spec_fields(path)) == set(SCHEMA[path]) | subs


def test_importing_cases_stays_light():
    # scipy (via models.system) loads when a case is first validated, not on import
    code = ("import sys, receptance.studies.cases; "
            "assert 'scipy' not in sys.modules and 'matplotlib' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_with_changes_revalidates_into_typed_objects():
    case = load_case("case1")
    v = case.with_changes({"plant.delay": 0.0, "plant.dead_zone": None,
                           "compensation.kind": "none",
                           "simulation.model_error.alpha_K": np.float64(0.1),
                           "simulation.x0": np.array([0.2, 0.0])})
    assert v.delay == 0.0 and v.plant.dead_zone is None and v.compensation.kind == "none"
    assert v.simulation.model_error.alpha_K == 0.1
    np.testing.assert_array_equal(v.simulation.x0, [0.2, 0.0])
    assert case.delay == 5.0 and case.plant.dead_zone is not None  # original untouched
    assert v.name == case.name and v.source == case.source
    with pytest.raises(CaseFileError, match="'simulation.x0': expected 2 values"):
        case.with_changes({"simulation.x0": [1.0]})
    # --set overrides give the same typed case
    o = load_case("case1", ["plant.delay=0.0", "simulation.model_error.alpha_K=0.1"])
    assert o.delay == 0.0 and o.simulation.model_error.alpha_K == 0.1


def test_value_reads_a_dotted_key_through_the_attributes():
    case = load_case("case1")
    assert case.value("plant.delay") == 5.0
    assert case.value("plant.dead_zone.left") is case.plant.dead_zone.left
    assert case.value("simulation.model_error.alpha_K") == 0.0
    assert case.value("simulation.noise.seed") is None  # no [simulation.noise]
    assert case.value("name") == "case1"
    for bad in ("plant.mass", "plant", "plant.dead_zone"):
        with pytest.raises(CaseFileError, match="not a case key"):
            case.value(bad)


def test_no_string_key_view_a_typo_is_an_attribute_error():
    # the tables are attributes only; dotted keys a user gives go through case.value
    case = load_case("case1")
    assert case.value("plant.delay") == case.plant.delay == 5.0
    assert case.value("plant.dead_zone.right") is case.plant.dead_zone.right
    assert case.plant.dead_zone is not None and case.simulation.noise is None
    with pytest.raises(TypeError):
        case["plant"]  # no string-key view
    assert not hasattr(case, "has")
    with pytest.raises(AttributeError):
        case.plant.mass  # noqa: B018


@pytest.mark.parametrize("item", ["plant.delay=1\nnosuch=2", "plant.delay=1\r\n", "plant.delay=1\x00"])
def test_override_with_a_line_break_is_refused_not_truncated(item):
    # issue 17: --set 'plant.delay=1<newline>nosuch=2' silently dropped the rest
    with pytest.raises(CaseFileError, match="one line"):
        load_case("case1", [item])


@pytest.mark.parametrize("t_final", ["0.005", "0.015", "10.004"])
def test_t_final_that_the_step_does_not_divide_is_refused(t_final):
    # issue 17: t_final shorter than the step gave 0 steps, "t_final": 0.0, exit 0
    with pytest.raises(CaseFileError, match="simulation.t_final"):
        load_case("case1", [f"simulation.t_final={t_final}"])
    assert load_case("case1", ["simulation.t_final=0.01"]).simulation.t_final == 0.01
    assert load_case("case1", ["simulation.t_final=0.3", "simulation.step=0.1",
                               "compensation.Ts=0.1"]).simulation.t_final == 0.3


def test_simulate_case_refuses_a_horizon_below_one_step():
    from receptance import SimulationError
    from receptance.studies.build import simulate_case

    with pytest.raises(SimulationError, match="shorter than one base step"):
        simulate_case(load_case("case1"), t_final=0.004)
