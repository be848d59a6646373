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


def test_the_package_index_gets_no_relative_link():
    """The description the wheel carries (pyproject's fancy-pypi-readme substitutions)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10: the dependency tomli
        import tomli as tomllib

    hook = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
        "tool"]["hatch"]["metadata"]["hooks"]["fancy-pypi-readme"]
    assert [f["path"] for f in hook["fragments"]] == ["README.md"]
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for sub in hook["substitutions"]:
        text = re.sub(sub["pattern"], sub["replacement"], text)
    assert re.findall(r"\]\((?![a-z]+:)[^)]*\)", text) == []
    # what the links named is still there, as paths of the source distribution
    assert "`docs/errata.md`" in text and "`docs/img/report.png` in the source" in text
