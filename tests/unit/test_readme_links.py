"""README.md and CHANGELOG.md: every relative link and image points to a file of the checkout."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["README.md", "CHANGELOG.md"])
def test_relative_links_resolve(name):
    text = (ROOT / name).read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    if name == "README.md":
        assert len(targets) > 10  # the search finds the links
    dead = [t for t in targets
            if not re.match(r"[a-z]+:", t) and not (ROOT / t.split("#")[0]).exists()]
    assert dead == []


def test_the_readme_shows_the_report_screenshot():
    shot = ROOT / "docs" / "img" / "report.png"
    assert "](docs/img/report.png)" in (ROOT / "README.md").read_text(encoding="utf-8")
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
