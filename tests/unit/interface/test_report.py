"""HTML report: escaping, relative figures that resolve, nothing loaded from outside."""

import re
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from receptance.report import FigureRef, ReportError, Section, Table, render_html, write_report


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.srcs.append(a["src"])
        if tag in ("link", "script") and (a.get("href") or a.get("src")):
            self.links.append(a.get("href") or a.get("src"))


def _png(path: Path) -> None:
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("time [s]")
    fig.savefig(path)
    plt.close(fig)


def test_report_escapes_and_resolves(tmp_path):
    _png(tmp_path / "fig a.png")
    sec = Section(
        "Case <1> & friends",
        paragraphs=["x < y & <script>alert(1)</script>"],
        tables=[Table("gains", ["name", "value"], [["F<1>", -2.0], ["ok", True]])],
        figures=[FigureRef("fig a.png", "a <caption>")],
        anchor="c1",
    )
    out = write_report(tmp_path / "report.html", "R & D", [sec])
    text = out.read_text()
    assert "<script>" not in text and "&lt;script&gt;" in text
    assert "F&lt;1&gt;" in text
    p = _Collect()
    p.feed(text)
    assert p.links == []
    for src in p.srcs:
        assert (tmp_path / src).is_file()


@pytest.mark.parametrize("bad", ["missing.png", "/etc/passwd", "../x.png", "http://x/y.png"])
def test_report_rejects_bad_figures(tmp_path, bad):
    with pytest.raises(ReportError):
        write_report(tmp_path / "r.html", "t", [Section("s", figures=[FigureRef(bad)])])


# ------------------------------------------------- errata, agreement, navigation, figures
ROWS = [
    {"quantity": "a", "agree": True, "note": ""},
    {"quantity": "b", "agree": False, "note": "E43: 0.00016 is 0.000166 truncated"},
    {"quantity": "c", "agree": False, "note": ""},
    {"quantity": "d", "agree": False, "note": "E99: not an entry"},
    {"quantity": "e", "agree": False, "note": "E16", "error": "the run failed"},
    {"quantity": "f", "agree": True, "note": "E41"},
]


def test_printed_agreement_counts_what_agrees_and_what_the_errata_explain():
    from receptance.report import agreement_mark, printed_agreement

    got = printed_agreement(ROWS)
    assert (got.agree, got.total, got.explained) == (2, 6, 1)
    assert got.line() == "2 of 6 printed values agree, 1 explained by errata"
    kinds = [agreement_mark(r).kind for r in ROWS]
    assert kinds == ["agree", "explained", "differ", "differ", "differ", "agree"]


def test_run_closing_line_counts_the_report_rows():
    from receptance.pipeline import CaseRun, RunSummary

    cases = [CaseRun("case1", "case1", {"printed_vs_computed": ROWS[:3]}, {}, []),
             CaseRun("case4", "case4", {"printed_vs_computed": ROWS[3:]}, {}, []),
             CaseRun("mine", "mine", {"printed_vs_computed": []}, {}, [])]
    s = RunSummary(Path("o"), Path("o/report.html"), Path("o/summary.json"), [], cases, 1.0,
                   True, [])
    assert "; 2 of 6 printed values agree, 1 explained by errata; report: " in s.line()
    assert "printed" not in RunSummary(Path("o"), Path("o/r.html"), Path("o/s.json"), [],
                                       cases[2:], 1.0, True, []).line()


def _report(root: Path) -> Path:
    """Two cases of two studies each, a printed-vs-computed table, figures, the errata."""
    from receptance.report import Mark

    sections = []
    for case in ("case1", "case4"):
        children = []
        for study in ("nominal", "noise"):
            _png(root / f"{case}-{study}.png")
            children.append(Section(f"{study}: a study", paragraphs=[f"{case} {study} (E16)"],
                                    figures=[FigureRef(f"{case}-{study}.png", "Fig. 4.2")],
                                    anchor=f"{case}-{study}", group=study))
        table = Table("Printed vs computed", ["quantity", "agree", "note"],
                      [[r["quantity"], Mark("agree" if r["agree"] else "differ", "x"),
                        r["note"]] for r in ROWS])
        sections.append(Section(f"{case}: a case", tables=[table], children=children,
                                anchor=case))
    return write_report(root / "report.html", "R", sections, errata=True)


def test_report_links_errata_colours_marks_and_navigates(tmp_path):
    text = _report(tmp_path).read_text()
    assert '<td class="agree">' in text and '<td class="differ">' in text
    assert '<a href="errata.html#E43">E43</a>' in text  # an entry: linked
    assert "E99" in text and "#E99" not in text  # no entry: plain text
    # words left-aligned, numbers right-aligned (the default)
    assert '<td class="text"><a href="errata.html#E43">E43</a>: 0.00016' in text
    cells = render_html("t", [Section("s", tables=[Table("t", ["x"], [["0.25 -1e-3"], ["E41"]])])])
    assert "<td>0.25 -1e-3</td>" in cells and '<td class="text">E41</td>' in cells
    assert '<a href="case1-noise.png" title="open full size"><img src="case1-noise.png"' in text
    nav = text[text.index('<nav id="contents">'):text.index("</nav>")]
    anchors = set(re.findall(r' id="([^"]+)"', text))
    hrefs = re.findall(r'href="#([^"]+)"', nav)
    assert {"case1", "case1-nominal", "case4-noise"} <= set(hrefs) <= anchors
    by_study = nav[nav.index("By study"):]
    assert re.search(r"noise: <a href=\"#case1-noise\">case1</a>, <a href=\"#case4-noise\">"
                     r"case4</a>", by_study)
    errata = (tmp_path / "errata.html").read_text()
    for code in ("E1", "E43", "N1", "N8"):
        assert f'<tr id="{code}">' in errata
    assert 'href="report.html"' in errata


def test_metric_units_follow_the_case(tmp_path):
    from receptance.pipeline import metric_units
    from receptance.studies.cases import load_case
    from tests.unit.studies.test_study_units import _user_case

    c3, c4 = metric_units(load_case("case3")), metric_units(load_case("case4"))
    assert c3["max_abs_x_last10"] == "rad" and c3["final_estimates"] == "N·m"
    assert c3["control_effort"] == "(N·m)^2 s" and c3["settling_time_5pct"] == "s"
    assert c4["max_abs_x_last10"].startswith("per DOF (in, rad")  # mixed: no single unit
    assert c4["v_oscillation.amplitude"] == "pdl"
    mine = metric_units(load_case(_user_case(tmp_path, units="mm and kN")))
    assert mine["rms_x_last10"] == mine["true_left"] == "mm and kN"
