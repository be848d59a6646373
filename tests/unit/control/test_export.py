"""The exported controller (C99, JSON, MAT) gives the Python controller's commands bit for bit."""

import json
import re
import shutil

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.control.export import CController, compile_c, excitation_table, load_export
from receptance.errors import CaseFileError, ModelError, SimulationError
from receptance.studies.build import build_controller, export_case
from receptance.studies.cases import load_case

needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")  # CI has cc

CASES = [("case1", []), ("case2", []), ("case3", []), ("case4", []),
         ("case1", ["compensation.kind='reference15'"]),
         ("case1", ["compensation.kind='none'", "predictor.kind='none'"]),
         # issue 14's compensation blocks, adaptive, with the tracking law
         ("case1", ["compensation.saturation={upper=[0.5],lower=[-0.45],gain=[1.0]}",
                    "compensation.backlash={right=[0.1],left=[0.15],gain=[0.5]}",
                    "compensation.forgetting=0.9"])]


def _random_calls(ctl, other, steps, seed=1):
    """Drive both with the same random measurements; the commands must be identical."""
    rng = np.random.default_rng(seed)
    n, m = ctl.n, ctl.m
    moved = 0.0
    for _ in range(steps):
        x, xd, ub = rng.normal(size=n), rng.normal(size=n), rng.normal(size=m)
        u = ctl.step(x[None], xd[None], ub[None] if ctl.needs_ubar else None)[0]
        v = other.step(x, xd, ub) if isinstance(other, CController) else \
            other.step(x[None], xd[None], ub[None] if other.needs_ubar else None)[0]
        np.testing.assert_array_equal(u, v)
        moved = max(moved, float(np.max(np.abs(u))))
    assert moved > 1e-3  # the commands are not trivial


@needs_cc
@pytest.mark.parametrize("name, changes", CASES)
def test_c_export_equals_the_controller_bit_for_bit(tmp_path, name, changes):
    case = load_case(name, changes)
    ctl = build_controller(case)
    paths = export_case(case, tmp_path, "c")
    assert [p.name for p in paths] == ["ctrl.h", "ctrl.c", "ctrl_main.c"]
    src = paths[1].read_text()
    assert "malloc" not in src and "math.h" not in src  # no dynamic memory, no libm
    c = CController(paths[0], compile_c(paths[1]))
    assert c.state_bytes == 8 * ctl.pack.S.shape[0]
    ctl.reset(1)
    _random_calls(ctl, c, 700)
    c.reset()  # reset gives the initial state back
    ctl.reset(1)
    _random_calls(ctl, c, 50, seed=2)


@needs_cc
def test_c_export_in_float_precision_is_close(tmp_path):
    case = load_case("case3")
    ctl = build_controller(case)
    paths = export_case(case, tmp_path, "c", precision="float", name="ctrl_f")
    c = CController(paths[0], compile_c(paths[1]))
    assert c.state_bytes == 4 * ctl.pack.S.shape[0]
    ctl.reset(1)
    rng = np.random.default_rng(4)
    err = scale = 0.0
    for _ in range(300):
        x, xd = 0.1 * rng.normal(size=case.n), 0.1 * rng.normal(size=case.n)
        u = ctl.step(x[None], xd[None])[0]
        err = max(err, float(np.max(np.abs(c.step(x, xd) - u))))
        scale = max(scale, float(np.max(np.abs(u))))
    # single precision: ~1e-7 relative per operation, amplified by the inverse's slope
    assert 0 < err <= 1e-3 * scale


@pytest.mark.parametrize("fmt", ["json", "mat"])
@pytest.mark.parametrize("name, changes", CASES[:5])
def test_json_and_mat_round_trip(tmp_path, fmt, name, changes):
    case = load_case(name, changes)
    ctl = build_controller(case)
    (path,) = export_case(case, tmp_path, fmt)
    back = Controller.from_export(path)
    assert (back.n, back.m, back.Ts, back.dt) == (ctl.n, ctl.m, ctl.Ts, ctl.dt)
    ctl.reset(1)
    back.reset(1)
    _random_calls(ctl, back, 400)


def test_json_fields_say_what_runs(tmp_path):
    case = load_case("case1")
    (path,) = export_case(case, tmp_path, "json")
    d = json.loads(path.read_text())
    assert d["schema"] == 2 and d["predictor_kind"] == "continuous_fsp"
    assert d["estimator_kind"] == "uio" and d["inverse"] == "smooth"
    np.testing.assert_allclose(d["F"], [[-2.0, -2.0]], atol=1e-12)  # F1 of section 4.2.1
    assert d["meta"]["case"] == "case1" and d["meta"]["dof_units"] == "m, m"
    # the delay line: d = tau / h = 500 model states of 2n = 4 entries
    assert d["predictor"]["d"] == 500
    assert np.shape(d["predictor"]["phi.A"]) == (12, 12)  # the 3rd-order filter on 4 channels
    np.testing.assert_array_equal(d["estimator"]["initial_right"],
                                  case.compensation.initial_right)
    assert len(d["packed"]["S0"]) > 500 * 4


def test_excitation_is_tabled_per_sample():
    ctl = build_controller(load_case("case3"))
    table, samples = excitation_table(ctl)
    Ts = ctl.Ts
    assert samples == int(round(30.0 / Ts)) and table.size * Ts == pytest.approx(1.0)  # 1 Hz
    assert set(np.unique(table)) <= {-ctl.excitation.amplitude, ctl.excitation.amplitude}


def test_bad_exports_are_clear_errors(tmp_path, capsys):
    from receptance.cli import main

    case = load_case("case1")
    with pytest.raises(ModelError, match="format must be one of"):
        export_case(case, tmp_path, "xml")
    with pytest.raises(ModelError, match="C identifier"):
        export_case(case, tmp_path, "c", name="my-ctrl")
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SimulationError, match="cannot write the export"):
        export_case(case, blocker / "sub", "json")
    unsampled = case.with_changes({"compensation.kind": "none", "predictor.kind": "none",
                                   "compensation.Ts": None, "predictor.Ts": None,
                                   "design.Ts": None})
    with pytest.raises(CaseFileError, match="not sampled"):
        export_case(unsampled, tmp_path, "c")
    for args in (["export", "case1", "--format", "xml", "--out", str(tmp_path)],
                 ["export", "case1", "--out", str(blocker / "x")]):
        with pytest.raises(SystemExit) as exc:
            main(args)
        err = capsys.readouterr().err
        assert exc.value.code == 2 and err.startswith("error: ")
        assert len(err.strip().splitlines()) == 1
    with pytest.raises(ModelError, match="schema"):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({"schema": 99}))
        load_export(bad)


def test_an_excitation_that_is_not_periodic_in_samples_is_refused():
    ctl = build_controller(load_case("case3", ["compensation.excitation.frequency=3.3"]))
    with pytest.raises(ModelError, match="whole number of samples"):
        excitation_table(ctl)


def test_state_bytes_in_the_header(tmp_path):
    paths = export_case(load_case("case1"), tmp_path, "c")
    h = paths[0].read_text()
    rows = int(re.search(r"#define CTRL_STATE (\d+)", h).group(1))
    assert f"({rows * 8} bytes)" in h
