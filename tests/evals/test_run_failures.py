"""receptance run with a failing part: everything else written, the failure reported, exit 1 (end to end)."""


import pytest

from receptance import SimulationError
from receptance.studies.cases import builtin_text
from tests.unit.interface.test_strict_output import GIVEN, run_cli, strict


@pytest.mark.parametrize("fault", [SimulationError("the loop cannot be built"),
                                   ZeroDivisionError("a bug")])
def test_run_with_a_failing_study_writes_everything_and_exits_1(capsys, tmp_path, monkeypatch,
                                                                 fault):
    from receptance import pipeline

    real = pipeline.run_study

    def run_study(case, name, **kw):
        if name == "no_predictor":
            raise fault
        return real(case, name, **kw)

    monkeypatch.setattr(pipeline, "run_study", run_study)
    text = builtin_text("case1").replace('name = "case1"', 'name = "bad"')
    text = text.replace("t_final = 300.0", "t_final = 8.0")
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "o"
    # given gains: the summary's design table used to crash on their NaN condition number
    code, stdout, err = run_cli(capsys, "run", str(path), "--quick", "--out", str(out), *GIVEN)
    assert code == 1
    assert "failed: bad: no_predictor: " in err and "report" in stdout
    data = strict((out / "summary.json").read_text(encoding="utf-8"))
    assert len(data["errors"]) == 1 and data["errors"][0].startswith("bad: no_predictor: ")
    assert set(data["cases"]["bad"]["studies"]) == {"nominal", "no_compensation",
                                                    "initial_estimates"}
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "ERROR bad: no_predictor: " in html
    assert data["cases"]["bad"]["summary"]["design"]["method"] == "given"
    assert data["cases"]["bad"]["summary"]["errors"] == []
