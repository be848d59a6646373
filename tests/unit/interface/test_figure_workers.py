"""run_cases draws figures in worker processes: the same files, captions and report as drawn
in the calling process; a study whose result does not pickle, or a failing drawer, handled."""

import pytest

from receptance import pipeline
from receptance.errors import CaseFileError
from receptance.plots import study as ps
from receptance.studies.cases import builtin_text


def _case(tmp_path, t_final=4.0):
    text = builtin_text("case1").replace('name = "case1"', 'name = "rig"')
    path = tmp_path / "rig.toml"
    path.write_text(text.replace("t_final = 300.0", f"t_final = {t_final}"), encoding="utf-8")
    return path


def _figures(run):
    return {st.name: [(f.path.name, f.caption) for f in st.figures]
            for cr in run.cases for st in cr.studies.values()}


@pytest.fixture(autouse=True)
def _two_studies(monkeypatch):
    # two studies with few figures (the fast tier's time)
    real = pipeline.studies_for
    monkeypatch.setattr(pipeline, "studies_for", lambda case: [
        st for st in real(case) if st.name in ("no_compensation", "no_predictor")])


@pytest.mark.evals  # end to end: whole pipeline runs (full suite only)
def test_workers_draw_the_same_figures(tmp_path):
    case = _case(tmp_path)
    here = pipeline.run_cases([case], tmp_path / "one", quick=True, progress=False, workers=1)
    pool = pipeline.run_cases([case], tmp_path / "two", quick=True, progress=False, workers=2)
    assert not here.errors and not pool.errors
    assert _figures(pool) == _figures(here) and len(pool.figures) == len(here.figures) > 0
    for a, b in zip(here.figures, pool.figures, strict=True):
        assert a.name == b.name and a.read_bytes() == b.read_bytes()


def test_a_failing_drawer_in_a_worker_is_reported_and_the_rest_drawn(tmp_path, monkeypatch):
    real = ps.get_figure_kind("control")

    def broken(inp):
        raise RuntimeError("drawer bug")

    # patched before the workers fork: they draw with it
    monkeypatch.setitem(ps.FIGURE_KINDS, "control",
                        ps.FigureKind("control", broken, real.labels_in_caption))
    run = pipeline.run_cases([_case(tmp_path)], tmp_path / "o", quick=True, progress=False,
                             workers=2)
    failed = {e.split(": ")[1] for e in run.errors}
    assert failed and all("internal error: RuntimeError: drawer bug" in e for e in run.errors)
    drawn = set(run.cases[0].studies)
    assert drawn and not drawn & failed  # a failed study is left out, the others drawn
    assert all(f.exists() for f in run.figures)


def test_figure_workers_setting(monkeypatch):
    monkeypatch.setenv("RECEPTANCE_FIGURE_WORKERS", "3")
    assert pipeline.figure_workers() == 3
    monkeypatch.setenv("RECEPTANCE_FIGURE_WORKERS", "many")
    with pytest.raises(CaseFileError, match="RECEPTANCE_FIGURE_WORKERS"):
        pipeline.figure_workers()
    monkeypatch.delenv("RECEPTANCE_FIGURE_WORKERS")
    assert 1 <= pipeline.figure_workers() <= 4


def _stamps(run):
    return {p.name: p.stat().st_mtime_ns for p in run.figures}


@pytest.mark.evals  # end to end: whole pipeline runs (full suite only)
def test_a_figure_drawn_from_the_same_input_is_not_drawn_again(tmp_path, monkeypatch):
    case, out = _case(tmp_path), tmp_path / "o"
    first = pipeline.run_cases([case], out, quick=True, progress=False, workers=1)
    drawn = _stamps(first)
    again = pipeline.run_cases([case], out, quick=True, progress=False, workers=1)
    assert _figures(again) == _figures(first) and _stamps(again) == drawn
    # a file gone: that one drawn again, the others kept
    gone = first.figures[0]
    gone.unlink()
    third = pipeline.run_cases([case], out, quick=True, progress=False, workers=1)
    kept = _stamps(third)
    assert {k for k, v in kept.items() if drawn[k] != v} == {gone.name} and gone.exists()
    # other numbers (a longer horizon): every figure drawn again
    longer = pipeline.run_cases([_case(tmp_path, t_final=6.0)], out, quick=True,
                                progress=False, workers=1)
    redrawn = _stamps(longer)
    assert all(v != kept[k] for k, v in redrawn.items())
    monkeypatch.setenv("RECEPTANCE_REDRAW", "1")  # asked to draw all
    forced = pipeline.run_cases([_case(tmp_path, t_final=6.0)], out, quick=True,
                                progress=False, workers=1)
    assert all(v != redrawn[k] for k, v in _stamps(forced).items())
