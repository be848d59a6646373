"""The CLI's receptance run on a user case, end to end."""

import json

from tests.unit.interface.test_cli import run_ok


def test_run_user_case_writes_report(capsys, tmp_path):
    from receptance.studies.cases import builtin_text

    case = tmp_path / "mine.toml"
    case.write_text(builtin_text("case4").replace('name = "case4"', 'name = "mine"'))
    out = run_ok(capsys, "run", str(case), "--quick", "--out", str(tmp_path / "r"),
                 "--set", "simulation.t_final=5")
    assert "report" in out and (tmp_path / "r" / "report.html").is_file()
    data = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert data
