"""The figure store: a figure drawn from the same input into another results folder is
copied, not drawn; copies (never links), REDRAW, off, the size limit."""

import os

import pytest

from receptance import pipeline
from receptance.plots import store
from receptance.plots import study as ps
from receptance.studies.catalogue import as_case
from receptance.studies.runner import run_study


@pytest.fixture
def on(tmp_path, monkeypatch):
    monkeypatch.setenv("RECEPTANCE_FIGURE_CACHE", str(tmp_path / "store"))
    monkeypatch.delenv("RECEPTANCE_REDRAW", raising=False)
    return tmp_path / "store"


@pytest.fixture(scope="module")
def study():
    case = as_case("case4")
    return case, run_study(case, "nominal", quick=True)


def _counting(monkeypatch):
    drawn = []
    real = ps.save_figure

    def save(fig, path, **kw):
        drawn.append(os.fspath(path))
        return real(fig, path, **kw)

    monkeypatch.setattr(ps, "save_figure", save)
    return drawn


def test_a_figure_drawn_elsewhere_is_copied_from_the_store(on, tmp_path, monkeypatch, study):
    case, res = study
    drawn = _counting(monkeypatch)
    first = pipeline.draw_study(case, res, tmp_path / "a")
    n = len(drawn)
    assert n == len(first) > 0 and len(list(on.rglob("*.png"))) == n
    second = pipeline.draw_study(case, res, tmp_path / "b")
    assert len(drawn) == n  # none drawn again
    assert [(f.path.name, f.caption) for f in second] == [(f.path.name, f.caption) for f in first]
    for a, b in zip(first, second, strict=True):
        assert a.path.read_bytes() == b.path.read_bytes() and a.path != b.path
        assert not os.path.samefile(a.path, b.path)  # a copy: editing one leaves the other
    # each figure's number is an alias of its file, in the new folder too
    aliased = [f for f in second if f.key and f.key != f.path.stem]
    assert aliased and all((f.path.parent / f"{f.key}.png").read_bytes() == f.path.read_bytes()
                           for f in aliased)
    # a results file edited in place: the store keeps what was drawn
    second[0].path.write_bytes(b"edited")
    third = pipeline.draw_study(case, res, tmp_path / "c")
    assert third[0].path.read_bytes() == first[0].path.read_bytes()
    monkeypatch.setenv("RECEPTANCE_REDRAW", "1")
    pipeline.draw_study(case, res, tmp_path / "d")
    assert len(drawn) == 2 * n  # asked to draw all


def test_off_keeps_nothing(tmp_path, monkeypatch, study):
    case, res = study
    monkeypatch.setenv("RECEPTANCE_FIGURE_CACHE", "off")
    assert store.store_dir() is None
    drawn = _counting(monkeypatch)
    n = len(pipeline.draw_study(case, res, tmp_path / "a"))
    pipeline.draw_study(case, res, tmp_path / "b")
    assert len(drawn) == 2 * n > 0  # drawn into each folder


def test_prune_removes_the_least_recently_used(on, tmp_path):
    files = []
    for k in range(4):
        f = tmp_path / f"f{k}.png"
        f.write_bytes(b"x" * 1000)
        store.keep(f"{k:02d}digest", [f])
        entry = on / f"{k:02d}"[:2] / f"{k:02d}digest"
        os.utime(entry, (1000.0 + k, 1000.0 + k))  # k = 0 the oldest
        files.append(entry)
    back = tmp_path / "again"
    back.mkdir()
    assert store.fetch("01digest", [back / "f1.png"])  # used now: kept longest
    assert (back / "f1.png").read_bytes() == b"x" * 1000
    assert not store.fetch("01digest", [back / "other.png"])  # matched by file name
    assert store.prune(limit=2500) == 2000
    assert [e.exists() for e in files] == [False, True, False, True]
    assert not store.fetch("00digest", [back / "f0.png"])


def test_settings(monkeypatch, tmp_path):
    monkeypatch.setenv("RECEPTANCE_FIGURE_CACHE_MB", "2")
    assert store.limit_bytes() == 2 * 2**20
    monkeypatch.setenv("RECEPTANCE_FIGURE_CACHE_MB", "lots")
    assert store.limit_bytes() == 256 * 2**20
    monkeypatch.delenv("RECEPTANCE_FIGURE_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert store.store_dir() == tmp_path / "receptance" / "figures"
