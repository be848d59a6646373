"""HTML report: escaping, relative figures that resolve, nothing loaded from outside."""

from html.parser import HTMLParser
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from receptance.report import FigureRef, ReportError, Section, Table, write_report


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
