"""docs/errata.md: every entry names a test that exists, every code the project cites exists."""

import re
from pathlib import Path

from receptance.report import cited_codes, errata_codes, load_errata

ROOT = Path(__file__).resolve().parents[2]


def test_every_entry_names_a_test_that_exists():
    entries = load_errata()
    codes = [e.code for e in entries]
    assert len(codes) == len(set(codes)) and {"E1", "E45", "N1"} <= set(codes)
    for e in entries:
        refs = re.findall(r"(\w+/[\w/]+)::(\w+)", e.test)
        if not refs:  # only notation may go without a test, and must say so
            assert e.severity == "C" and e.test.startswith("none needed"), e
        for path, name in refs:
            source = ROOT / "tests" / f"{path}.py"
            assert source.is_file(), (e.code, path)
            assert re.search(rf"^def {name}\b", source.read_text(), re.M), (e.code, name)


def test_every_code_the_project_cites_is_an_entry():
    known = errata_codes()
    cited: dict[str, set[str]] = {}
    for path in [*(ROOT / "src").rglob("*.py"), *(ROOT / "src").rglob("*.toml")]:
        for line in path.read_text(encoding="utf-8").splitlines():
            # the citations: "ERRATA E16", "(E31-E37)", and the printed-vs-computed notes
            for hit in re.findall(r"(?:ERRATA|\(|\"|, |corrected as |as )\s*"
                                  r"([EN][0-9]{1,2}(?:\s*-\s*[EN]?[0-9]{1,2})?)", line):
                for code in cited_codes(hit):
                    cited.setdefault(code, set()).add(path.name)
    assert len(cited) > 20  # the search finds the citations
    assert not {c: f for c, f in cited.items() if c not in known}
