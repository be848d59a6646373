"""The study figures are named through a registry: FigureSpec.kind -> one drawer each."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from receptance import pipeline
from receptance.control.nonlinear import analyze_limit_cycles
from receptance.models.system import SecondOrderSystem
from receptance.plots import study as ps
from receptance.simulation.result import Result
from receptance.studies.cases import builtin_names, load_case
from receptance.studies.catalogue import (
    REFERENCES,
    FigureSpec,
    Scenario,
    Study,
    as_case,
    figure_stem,
    studies_for,
)
from tests.conftest import CASE4

KINDS = {"states", "displacements", "velocities", "phase", "control", "estimates", "omega",
         "response_control", "control_omega", "noise", "nyquist", "limit_cycle"}
# the frequency views (plots/bode.py; drawn in tests/unit/interface/test_figure_bode.py)
BODE = {"bode_receptance", "bode_open_loop", "bode_nyquist", "bode_sensitivity", "bode_filter"}
# the actuator chain of issue 14 (plots/actuators.py; drawn in tests/unit/studies/
# test_actuator_cases.py)
ACTUATOR = {"actuator_limit_cycle", "actuator_describing_function"}


def _result(seed: int, n: int = 3, m: int = 1, T: int = 31) -> Result:
    """One scenario of made-up signals (drawing is tested, not simulation)."""
    rng = np.random.default_rng(seed)
    w = {"x": n, "xdot": n, "v": m, "u_hat": m, "u_bar": m, "x_f": n, "xdot_f": n,
         "right": m, "left": m, "omega": m}
    return Result(t=np.linspace(0.0, 3.0, T), true_right=np.full((1, m), 0.5),
                  true_left=np.full((1, m), 0.5), diverged=np.array([False]),
                  diverged_at=np.array([np.nan]), h=0.01, Ts=0.1, delay_steps=np.array([0]),
                  **{k: rng.standard_normal((T, 1, c)) for k, c in w.items()})


@pytest.fixture(scope="module")
def analyses() -> dict:
    sys4 = SecondOrderSystem(B=[[1.0], [0.0], [0.0]], **CASE4)
    F4 = np.array([-40.0245, -3.9307, -7.0637])
    G4 = np.array([-3.8827, 7.1916, 0.5330])
    return {"delay-free": analyze_limit_cycles(sys4, F4, G4, 0.5, 0.5)}


def test_every_documented_and_catalogued_kind_is_registered():
    assert set(ps.FIGURE_KINDS) == KINDS | BODE | ACTUATOR
    used = {spec.kind for name in builtin_names() for st in studies_for(as_case(name))
            for spec in st.figures}
    assert used <= set(ps.FIGURE_KINDS), used - set(ps.FIGURE_KINDS)
    for name, kind in ps.FIGURE_KINDS.items():
        assert kind.name == name and callable(kind.draw)
    assert not ps.get_figure_kind("noise").labels_in_caption
    assert not ps.get_figure_kind("nyquist").labels_in_caption
    assert ps.get_figure_kind("limit_cycle").labels_in_caption
    assert not any(ps.get_figure_kind(k).labels_in_caption for k in BODE)


def test_unknown_kind_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown figure kind 'bode'; known kinds: .*states"):
        ps.get_figure_kind("bode")


def test_registering_needs_a_name_and_refuses_duplicates(monkeypatch):
    monkeypatch.setattr(ps, "FIGURE_KINDS", dict(ps.FIGURE_KINDS))
    with pytest.raises(ValueError, match="at least one"):
        ps.figure_kind()
    with pytest.raises(ValueError, match="registered twice"):
        ps.figure_kind("states")(lambda f: None)

    @ps.figure_kind("mine", labels_in_caption=False)
    def draw(f: ps.FigureInput) -> Figure:
        return Figure()

    assert ps.get_figure_kind("mine").draw is draw
    assert not ps.get_figure_kind("mine").labels_in_caption


def test_each_drawer_draws_what_its_plot_function_draws(analyses):
    rs, labels = [_result(1), _result(2)], ["(A) one", "(B) two"]
    t = np.linspace(0.0, 3.0, 4)
    noise = np.arange(24, dtype=float).reshape(4, 6)
    units = ps.Units(["m"] * 3, "N")
    direct = {
        "states": ps.plot_time_comparison(rs, labels, signals=("x", "xdot"), layout="panels",
                                          units=units),
        "displacements": ps.plot_time_comparison(rs, labels, signals=("x",),
                                                 layout="panels", units=units),
        "velocities": ps.plot_time_comparison(rs, labels, signals=("xdot",), layout="panels",
                                              units=units),
        "phase": ps.plot_phase_portrait(rs, labels, units=units),
        "control": ps.plot_control_effort(rs, labels, units=units),
        "estimates": ps.plot_estimates(rs, labels, units=units),
        "omega": ps.plot_omega(rs, labels, units=units),
        "response_control": ps.plot_response_and_control(rs[0], labels[0], units=units),
        "control_omega": ps.plot_control_and_omega(rs[0], labels[0], units=units),
        "noise": ps.plot_noise(t, noise, units=units),
        "nyquist": ps.plot_nyquist_pair(list(analyses.values())),
        "limit_cycle": ps.plot_limit_cycle_run(rs[0], list(analyses.values()),
                                               ["delay-free loop"], units=units),
    }
    assert set(direct) == KINDS
    for name, want in direct.items():
        got = ps.get_figure_kind(name).draw(ps.FigureInput(
            kind=name, results=rs, labels=labels, title="T", units=units, layout="panels",
            analyses=analyses, noise=lambda: (t, noise)))
        assert isinstance(got, Figure), name
        assert len(got.axes) == len(want.axes), name
        assert [ax.get_ylabel() for ax in got.axes] == [ax.get_ylabel() for ax in want.axes]
        assert [ax.get_xlabel() for ax in got.axes] == [ax.get_xlabel() for ax in want.axes]
        assert all(ax.get_xlabel() or ax.get_ylabel() for ax in got.axes
                   if ax.axison), name
        assert got.get_suptitle() == "T", name


def test_analysis_figures_without_analyses_are_skipped_and_noise_needs_signals():
    f = ps.FigureInput(kind="nyquist", results=[_result(1)], labels=["a"])
    assert ps.get_figure_kind("nyquist").draw(f) is None
    assert ps.get_figure_kind("limit_cycle").draw(f) is None
    with pytest.raises(ValueError, match="noise signals"):
        ps.get_figure_kind("noise").draw(f)


def _fake_study(monkeypatch, figures, cites=()):
    noise = {"simulation.noise.power": 1e-3, "simulation.noise.sample_time": 0.1,
             "simulation.noise.seed": 1}
    study = Study("fake", "T", (Scenario("(A) a"), Scenario("(B) b")), tuple(figures),
                  changes=noise, cites=cites)
    monkeypatch.setattr(pipeline, "get_study", lambda case, name: study)
    runs = [SimpleNamespace(result=_result(k, n=2), label=lab)
            for k, lab in enumerate(["(A) a", "(B) b"])]
    return SimpleNamespace(name="fake", scenarios=runs, analyses={}, figures=None)


def test_draw_study_files_and_captions(monkeypatch, tmp_path):
    result = _fake_study(monkeypatch, [
        FigureSpec("f1", "4.2", "states"),
        FigureSpec("f2", "", "estimates", scenarios=(1,), caption="a note"),
        FigureSpec("f3", "4.16", "noise"),
        FigureSpec("f4", "4.40", "nyquist"),  # no analyses: skipped
    ])
    files = pipeline.draw_study(load_case("case1"), result, tmp_path, ("png", "svg"))
    assert result.figures is files
    assert [f.key for f in files] == ["f1", "f2", "f3"]
    # descriptive names; a dissertation figure's key is an alias of the same file
    assert [f.path.name for f in files] == ["fake_states.png", "f2.png", "fake_noise.png"]
    for f in files:
        for ext in ("png", "svg"):
            assert (tmp_path / f"{f.key}.{ext}").samefile(f.path.with_suffix(f".{ext}"))
    assert not (tmp_path / "fake_estimates.png").exists()  # an extra keeps its key
    assert [f.caption for f in files] == [
        "Fig. 4.2 (case1, our run): T - (A) a; (B) b",
        "Extra (case1, our run): T - (B) b (a note)",
        "Fig. 4.16 (case1, our run): T",
    ]


def test_titles_say_the_comparison_in_words_and_captions_cite_it(monkeypatch, tmp_path):
    for name in builtin_names():
        for st in studies_for(as_case(name)):
            texts = [st.title] + [sc.label for sc in st.scenarios]
            assert not [t for t in texts if re.search(r"\[\d+\]", t)], (name, st.name)
            assert set(st.cites) <= set(REFERENCES)
    result = _fake_study(monkeypatch, [FigureSpec("f1", "4.5", "states")], cites=("32", "15"))
    (f,) = pipeline.draw_study(load_case("case1"), result, tmp_path)
    assert f.caption.endswith(f"[32]: {REFERENCES['32']}; [15]: {REFERENCES['15']} "
                              "(references of Duarte, 2022)")


def test_figure_file_names_are_unique_in_each_case_folder():
    for name in builtin_names():
        stems, keys = [], []
        for st in studies_for(as_case(name)):
            for spec in st.figures:
                stems.append(figure_stem(st, spec))
                keys.append(spec.key)
                assert re.fullmatch(r"[a-z0-9_]+", stems[-1]), stems[-1]
        names = stems + [k for k, s in zip(keys, stems, strict=True) if k != s]
        assert len(names) == len(set(names)), name


def test_draw_study_refuses_an_unknown_kind_before_drawing(monkeypatch, tmp_path):
    result = _fake_study(monkeypatch, [FigureSpec("ok", "4.2", "states"),
                                       FigureSpec("bad", "4.9", "spectrogram")])
    with pytest.raises(ValueError, match="unknown figure kind 'spectrogram'"):
        pipeline.draw_study(load_case("case1"), result, tmp_path)
    assert not list(tmp_path.iterdir())


def test_panels_share_a_y_scale_only_when_their_ranges_are_alike():
    calm, wild = _result(1), _result(2)
    wild.x[:] *= 1e4  # a diverged run beside a stable one
    fig = ps.plot_time_comparison([calm, wild], ["(A) calm", "(B) wild"], signals=("x",),
                                  layout="panels")
    a, b = fig.axes
    assert np.diff(a.get_ylim())[0] < 1e-2 * np.diff(b.get_ylim())[0]  # its own scale
    fig = ps.plot_time_comparison([calm, _result(3)], ["(A)", "(B)"], signals=("x",),
                                  layout="panels")
    assert fig.axes[0].get_ylim() == fig.axes[1].get_ylim()
