"""receptance run end to end on user cases (every study, figures, report): pipeline.run_cases."""

import json

from receptance.pipeline import run_cases
from receptance.studies.cases import load_case
from receptance.studies.catalogue import list_studies
from tests.unit.studies.test_study_units import _user_case


def test_run_cases_on_a_user_case_with_svg(tmp_path):
    out = tmp_path / "out"
    run = run_cases([_user_case(tmp_path, t_final=320.0)], out, quick=True, progress=True,
                    formats=("png", "svg"))
    assert [c.folder for c in run.cases] == ["my_rig"] and run.errors == []
    mine = run.cases[0]
    assert mine.summary["printed_vs_computed"] == []
    assert set(mine.studies) == {"nominal", "no_compensation", "no_predictor",
                                 "initial_estimates"}
    assert mine.studies["nominal"].horizon == 80.0  # quick: a quarter of t_final
    svgs = [p for p in run.figures if p.suffix == ".svg"]
    pngs = [p for p in run.figures if p.suffix == ".png"]
    assert len(svgs) == len(pngs) > 0 and all(p.is_file() for p in run.figures)
    assert svgs[0].read_text(encoding="utf-8").lstrip().startswith("<?xml")
    html = run.report.read_text(encoding="utf-8")
    assert 'src="my_rig/nominal_states.png"' in html and ".svg" not in html
    data = json.loads(run.summary.read_text(encoding="utf-8"))
    assert set(data["cases"]) == {"my_rig"}
    # without the predictor the tau = 5 s loop diverges; with it, it converges
    st = mine.studies["no_predictor"]
    assert st.scenario("(B) no predictor").metrics["diverged"] is True
    assert st.scenario("(A) with the predictor").metrics["diverged"] is False
    assert "(B) no predictor: diverged at" in " ".join(st.findings())
    init = mine.studies["initial_estimates"]
    assert [s.batch["compensation.initial_right"] for s in init.scenarios] == [
        [0.0], [1.4], [1.8]]


def test_two_cases_with_the_same_name_get_separate_folders(tmp_path):
    p = _user_case(tmp_path, name="case1", t_final=4.0)  # a file named like a built-in
    run = run_cases([p, p], tmp_path / "o", quick=True, progress=False)
    assert [c.folder for c in run.cases] == ["case1", "case1-2"]
    assert list_studies(load_case(p))[0] == "nominal"  # a file is never taken as built-in
