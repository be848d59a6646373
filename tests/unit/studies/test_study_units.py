"""Parts of the study runner: derived cases, the catalogue, a user's case end to end,
printed-vs-computed rows, oscillation metrics and the study figures."""

import json

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.pipeline import run_cases
from receptance.plots import study as ps
from receptance.studies.cases import builtin_text, load_case
from receptance.studies.catalogue import derive_case, get_study, list_studies, studies_for
from receptance.studies.printed import _row
from receptance.studies.runner import oscillation, run_study
from receptance.studies.units import case_units


def _user_case(tmp_path, name="my rig", t_final=20.0, units=None):
    text = builtin_text("case1").replace('name = "case1"', f'name = "{name}"')
    text = text.replace("t_final = 300.0", f"t_final = {t_final}")
    if units:
        text = text.replace("delay = 5.0", f'delay = 5.0\nunits = "{units}"')
    path = tmp_path / "rig.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_derive_case_changes_removes_and_validates():
    case = load_case("case1")
    v = derive_case(case, {"plant.delay": 0.0, "compensation.kind": "none",
                           "plant.dead_zone": None})
    assert v.delay == 0.0 and v.compensation.kind == "none"
    assert v.plant.dead_zone is None and case.plant.dead_zone is not None  # original untouched
    assert case.delay == 5.0
    assert v.name == case.name and v.source == case.source
    assert derive_case(case, {}) is case
    with pytest.raises(CaseFileError, match="compensation.kind"):
        derive_case(case, {"compensation.kind": "magic"})
    with pytest.raises(CaseFileError, match="unknown key"):
        derive_case(case, {"plant.mass": 1.0})


def test_catalogue_names_and_errors():
    assert list_studies("case1")[:3] == ["dead_zone_no_delay", "compensation_no_delay",
                                         "delay_no_compensation"]
    assert "limit_cycle" in list_studies("case4")
    assert list_studies(load_case("case3")) == ["no_excitation", "excitation_2s",
                                                "excitation_30s", "model_error",
                                                "model_error_ranges"]
    with pytest.raises(CaseFileError, match="its studies are"):
        get_study("case2", "no_such_study")
    # a built-in with overrides keeps its studies (the changes apply on top)
    assert list_studies(load_case("case1", ["plant.delay=2.0"])) == list_studies("case1")
    # quick horizons never exceed the full ones
    for name in ("case1", "case2", "case3", "case4"):
        case = load_case(name)
        for st in studies_for(case):
            assert 0 < st.horizon(case, True) <= st.horizon(case, False)


def test_user_case_gets_the_studies_that_make_sense(tmp_path):
    case = load_case(_user_case(tmp_path))
    assert list_studies(case) == ["nominal", "no_compensation", "no_predictor",
                                  "initial_estimates"]
    no_dz = derive_case(case, {"plant.dead_zone": None, "compensation.kind": "none",
                               "predictor.kind": "none"})
    assert list_studies(no_dz) == ["nominal"]
    assert case_units(case).dof == ["m", "m"]
    odd = load_case(_user_case(tmp_path, units="mm, kN"))
    assert case_units(odd).note == "mm, kN" and case_units(odd).control == ""
    assert case_units(load_case("case4")).dof == ["in", "rad", "rad"]
    assert case_units(load_case("case3")).control == "N·m"






def test_run_study_without_folder_draws_nothing_and_batches():
    st = run_study("case4", "model_error_ranges", quick=True)
    assert st.figures == [] and len(st.scenarios) == 6
    alphas = [s.batch for s in st.scenarios]
    assert alphas[0] == {"simulation.model_error.alpha_M": -0.10}
    # one batch: the scenarios differ only in batch keys, and each row got its own plant
    peaks = {round(s.metrics["peak_abs_x"], 9) for s in st.scenarios}
    assert len(peaks) == 6
    with pytest.raises(KeyError, match="no scenario"):
        st.scenario("nope")


def test_printed_precision_rule():
    r = _row("x", ["-0.0103", "1"], [-0.010284, 1.4])
    assert r["agree"] and r["computed"] == "-0.010284 1.400000"
    r = _row("x", ["-0.0103"], [-0.010245])
    assert not r["agree"] and r["max_abs_difference"] == pytest.approx(5.5e-5)
    with pytest.raises(ValueError, match="printed values"):
        _row("x", ["1", "2"], [1.0])


def test_oscillation_reads_amplitude_and_frequency():
    t = np.linspace(0, 100, 20001)
    y = 0.3 + 0.8 * np.sin(2.5 * t) * (t > 10)
    osc = oscillation(t, y)
    assert osc["amplitude"] == pytest.approx(0.8, rel=1e-3)
    assert osc["omega"] == pytest.approx(2.5, rel=1e-3)
    assert osc["mean"] == pytest.approx(0.3, abs=2e-2)
    flat = oscillation(t, np.zeros_like(t))
    assert flat["amplitude"] == 0 and flat["omega"] is None


def test_study_figures_headless_and_checked(tmp_path):
    st = run_study("case1", "delay_no_compensation", quick=True)
    r = st.scenarios[0].result
    assert r.diverged[0]
    fig = ps.plot_time_comparison([r], ["diverging"], units=ps.Units(["m", "m"], "N"))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("diverged at" in t for t in texts)
    assert fig.axes[0].get_ylabel() == "displacement [m]"
    assert fig.axes[1].get_ylabel() == "velocity [m/s]"
    # only the part before the divergence is drawn (the engine freezes the state after it)
    xmax = max(np.max(np.asarray(ln.get_xdata(), dtype=float)) for ln in fig.axes[0].lines)
    assert xmax <= r.diverged_at[0]
    with pytest.raises(ValueError, match="labels"):
        ps.plot_estimates([r], ["a", "b"])
    with pytest.raises(ValueError, match="layout"):
        ps.plot_time_comparison([r], ["a"], layout="grid")
    paths = ps.save_figure(fig, tmp_path / "f.png", formats=("png", "svg"))
    assert [p.suffix for p in paths] == [".png", ".svg"] and all(p.is_file() for p in paths)
    with pytest.raises(ValueError, match="format"):
        ps.save_figure(fig, tmp_path / "f", formats=("gif",))
    u4 = case_units(load_case("case4"))
    fig = ps.plot_phase_portrait([r], ["r"], units=u4)
    assert fig.axes[0].get_xlabel() == "x1 [in]" and fig.axes[1].get_ylabel() == "x'2 [rad/s]"


def test_a_study_that_cannot_run_is_reported_not_raised(tmp_path):
    text = builtin_text("case1").replace('name = "case1"', 'name = "bad"')
    # Ts = 15 ms is no multiple of the step h = 10 ms: every study fails to simulate
    text = text.replace("Ts = 0.1", "Ts = 0.015").replace("t_final = 300.0", "t_final = 8.0")
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    run = run_cases([path], tmp_path / "o", quick=True, progress=False)
    assert len(run.errors) == 4 and all("whole multiple" in e for e in run.errors)
    assert "4 failed" in run.line() and run.report.is_file()
    assert "ERROR bad: nominal" in run.report.read_text(encoding="utf-8")
    data = json.loads(run.summary.read_text(encoding="utf-8"))
    assert data["errors"] == run.errors
    assert data["cases"]["bad"]["summary"]["observer"]["delay_steps"] is None
    assert data["cases"]["bad"]["summary"]["appendix_c"] == []
