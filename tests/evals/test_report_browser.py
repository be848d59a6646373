"""The HTML report in a real browser: Debian's chromium, driven by playwright (no download).

The page loads without console errors, every image decodes (naturalWidth > 0), every link
(navigation, errata codes, full-size figures, the errata page and its way back) resolves;
screenshots are kept as CI artifacts in .cache/artifacts/. One chromium serves the module
(a launch costs about as much as a check); the tests sit in the evals because together they
take a few seconds.
"""

from pathlib import Path

import pytest

from tests.browser_check import CHROMIUM, check_report, chromium
from tests.unit.interface.test_report import _report

ARTIFACTS = Path(__file__).resolve().parents[2] / ".cache" / "artifacts"


@pytest.fixture(scope="module")
def browser():
    """One chromium for the module's checks."""
    if not CHROMIUM.is_file():  # .ci/run installs it; say what is missing, do not skip
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium")
    with chromium() as ctx:
        yield ctx


def _clean(found: dict) -> bool:
    return found["console"] == [] and found["images"] == [] and found["links"] == []


def test_report_in_chromium(tmp_path, browser):
    report = _report(tmp_path)
    shot = ARTIFACTS / "report-unit.png"
    found = check_report(report, shot, at="case4: a case", browser=browser)
    assert _clean(found), found
    # both pages loaded, all four figures, and the links of both pages were followed
    assert found["counts"]["pages"] == 2 and found["counts"]["images"] == 4
    assert found["counts"]["links"] > 20
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_broken_report_is_caught(tmp_path, browser):
    """The check sees what it claims to: a missing figure, a dead anchor, a script error."""
    report = _report(tmp_path)
    (tmp_path / "case1-noise.png").write_bytes(b"not a png")
    text = report.read_text().replace('href="#case4"', 'href="#nowhere"', 1)
    report.write_text(text.replace("</body>", "<script>undefined_function();</script></body>"))
    found = check_report(report, browser=browser)
    assert found["images"] == ["report.html: case1-noise.png"]
    assert found["links"] == ["report.html: #nowhere (no such anchor)"]
    assert any("undefined_function" in m for m in found["console"])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """What ``receptance run`` writes for a user case (quick, 4 s)."""
    from receptance.pipeline import run_cases
    from tests.unit.studies.test_study_units import _user_case

    root = tmp_path_factory.mktemp("run")
    return run_cases([_user_case(root, t_final=4.0)], root / "out", quick=True, progress=False)


def test_the_report_of_a_run_in_chromium(run, browser):
    """The report of a run: every figure decodes, navigation and the errata page resolve."""
    pngs = [p for p in run.figures if p.suffix == ".png"]
    shot = ARTIFACTS / "report.png"
    found = check_report(run.report, shot, browser=browser)
    assert _clean(found), found
    assert found["counts"]["pages"] == 2  # the report and errata.html
    assert found["counts"]["images"] == len(pngs) > 0
    assert shot.is_file()


def test_every_number_of_the_summary_has_a_unit(run):
    """summary.json: each case's ``units`` names the unit of every numeric metric it holds."""
    import json

    data = json.loads(run.summary.read_text(encoding="utf-8"))
    (entry,) = data["cases"].values()
    units = entry["units"]
    seen = set()
    for study in entry["studies"].values():
        assert "horizon" in study and "wall_time_s" in study
        for sc in study["scenarios"]:
            for key, value in sc["metrics"].items():
                if key in ("diverged", "batch", "estimates"):
                    continue  # flags, counts and words
                if key == "v_oscillation":
                    seen |= {f"v_oscillation.{k}" for osc in value for k in osc}
                else:
                    seen.add(key)
    assert len(seen) > 10 and seen <= set(units)
    assert units["settling_time_5pct"] == "s" and units["max_abs_x_last10"] == "m"  # SI
