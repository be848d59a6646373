"""The frequency views of a case: `receptance bode`, its figures and their numbers."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from receptance.cli import main
from receptance.control.nonlinear.loops import predictor_loop
from receptance.control.roots import delayed_loop_roots
from receptance.errors import CaseFileError
from receptance.plots import bode as pb
from receptance.plots import study as ps
from receptance.studies.cases import load_case
from receptance.studies.design import design_filter, design_gains
from receptance.studies.frequency import case_frequency


@pytest.fixture(scope="module")
def views() -> dict:
    return {name: case_frequency(load_case(name), points=300) for name in ("case1", "case4")}


def _run(capsys, *args: str) -> tuple[int, str, str]:
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_discrete_predictor_loop_matches_the_harmonic_balance_loop(views):
    """Two implementations of the discrete FSP loop (frequency views, limit-cycle analysis)."""
    case = load_case("case4")
    v = views["case4"]
    d = design_gains(case)
    ell = int(round(case.delay / v.Ts))
    ref = predictor_loop(case.controller_model, d.F, d.G, v.Ts, ell, filter=design_filter(case))
    L = v.loops["predictor"].loop
    assert np.max(np.abs(L.values[:, 0, 0] - ref(L.omega))) < 1e-9 * np.max(np.abs(ref(L.omega)))
    # the nominal discrete FSP closes on the delay-free poles: its stability is theirs
    assert v.loops["predictor"].stable is v.loops["delay-free"].stable is True
    assert v.loops["delayed"].stable is False  # Fig. 4.33: unstable without the predictor


def test_case_margins_bracket_the_delay_that_destabilises_the_design(views):
    """The delay margin of the delay-free loop of case I against the exact delay equation."""
    case = load_case("case1")
    d = design_gains(case)
    dm = views["case1"].loops["delay-free"].margins[0].delay_margin
    assert 0 < dm < case.delay  # tau = 5 s destabilises F1, G1 (Fig. 4.4)
    for factor, stable in ((0.97, True), (1.03, False)):
        root = delayed_loop_roots(case.controller_model, d.F, d.G, factor * dm, count=1)[0]
        assert bool(root.s.real < 0) is stable, factor


def test_the_registered_bode_kinds_draw_the_case_figures(views):
    for kind in pb.FREQUENCY_FIGURES:
        k = ps.get_figure_kind(f"bode_{kind}")
        with pytest.raises(ValueError, match="frequency views"):
            k.draw(ps.FigureInput(kind=k.name, results=[], labels=[]))
    k = ps.get_figure_kind("bode_nyquist")  # one drawn (all: tests/evals/test_figure_rendering)
    fig = k.draw(ps.FigureInput(kind=k.name, results=[], labels=[], title="a study's",
                                frequency=lambda: views["case1"]))
    want = pb.plot_case_frequency(views["case1"], "nyquist")
    assert fig.get_suptitle() == want.get_suptitle() and "case1" in fig.get_suptitle()
    assert [ax.get_ylabel() for ax in fig.axes] == [ax.get_ylabel() for ax in want.axes]


def test_plot_methods_draw_what_the_plot_functions_draw(views, tmp_path):
    """``CaseFrequency.plot`` and ``FrequencyResponse.plot``: the figures of plots.bode, saved
    where asked; an unknown kind is refused with the known ones named."""
    import matplotlib.pyplot as plt

    v = views["case1"]
    fig = v.plot("sensitivity", path=tmp_path / "st.png")
    want = pb.plot_case_frequency(v, "sensitivity")
    assert [ax.get_ylabel() for ax in fig.axes] == [ax.get_ylabel() for ax in want.axes]
    assert (tmp_path / "st.png").stat().st_size > 5_000
    with pytest.raises(ValueError, match="open_loop"):
        v.plot("no such view")
    H = v.receptance
    fig = H.plot(channels=[(0, 0)], title="H11", path=tmp_path / "h.svg")
    mag, phase = fig.axes[0], fig.axes[1]
    x, y = mag.lines[0].get_data()
    np.testing.assert_allclose(y, np.abs(H.values[:, 0, 0]))  # the magnitude drawn is |H11|
    assert mag.get_yscale() == "log" and "deg" in phase.get_ylabel()
    assert (tmp_path / "h.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    plt.close("all")


def test_a_case_without_delay_has_only_the_delay_free_loop_and_no_filter():
    v = case_frequency(load_case("case1", ["plant.delay=0.0", "predictor.kind='none'"]),
                       points=200)
    assert list(v.loops) == ["delay-free"]
    assert v.filter is None and pb.plot_filter(v) is None


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s): the CLI bode writing figures
def test_bode_command_writes_figures_and_json(capsys, tmp_path):
    code, out, err = _run(capsys, "bode", "case4", "--out", str(tmp_path), "--json", "--svg",
                          "--points", "150", "--figure", "nyquist", "--figure", "filter")
    assert code == 0, err
    d = json.loads(out)
    assert d["Ts"] == pytest.approx(0.1)
    assert set(d["loops"]) == {"delay-free", "delayed", "predictor"}
    # python-control's phase margin of the same sampled loop, assembled from the gains
    case = load_case("case4")
    g = design_gains(case)
    z = case.controller_model.zoh(0.1)
    P = control.ss(z.Ad, z.Bd, -np.hstack([g.G, g.F]), np.zeros((1, 1)), 0.1)
    free = d["loops"]["delay-free"]["margins"][0]
    assert free["phase_margin_deg"] == pytest.approx(control.stability_margins(P)[1], rel=1e-6)
    names = sorted(p.rsplit("/", 1)[-1] for p in d["files"])
    assert names == ["case4_bode_filter.png", "case4_bode_filter.svg",
                     "case4_bode_nyquist.png", "case4_bode_nyquist.svg"]
    assert all((tmp_path / n).stat().st_size > 5000 for n in names)


def test_bode_command_table_of_margins(capsys, tmp_path, monkeypatch):
    import receptance.plots.bode as bode_module

    monkeypatch.setattr(bode_module, "FREQUENCY_FIGURES", {})  # the table, no drawing
    code, out, err = _run(capsys, "bode", "case1", "--out", str(tmp_path), "--points", "150")
    assert code == 0, err
    assert "margins of the loop at the plant input" in out and "78.46" in out  # PM delay-free
    assert "unstable closed loop has no margins" in out and "wrote" not in out


@pytest.mark.parametrize("args, match", [
    (("case1", "--set", "plant.delay=0", "--loop", "predictor"), "has no predictor loop"),
    (("case1", "--loop", "bogus"), "unknown loop 'bogus'"),
    (("case1", "--figure", "bogus"), "unknown --figure 'bogus'"),
    (("case1", "--points", "3"), "at least 10"),
    (("case4", "--wmax", "100"), "pi/Ts"),
])
def test_bode_command_bad_input_is_one_line_exit_2(capsys, tmp_path, args, match):
    code, out, err = _run(capsys, "bode", *args, "--out", str(tmp_path))
    assert code == 2 and out == ""
    assert match in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("name", ["case1", "case3"])
def test_predictor_delay_margin_predicts_the_true_delay_the_sampled_loop_tolerates(name):
    """The FSP loop's delay margin (continuous idealisation, frequency domain) against the
    exact lifted sampled-data loop of issue 15 with the true delay tau (1 + alpha_tau): the
    boundary lies within one controller sample Ts of tau + DM (the ZOH costs about Ts / 2).
    Case III: DM = 0.0221 s, i.e. alpha_tau = +0.22, between the +0.20 that the report's
    simulation keeps stable and the +0.25 that diverges."""
    from receptance.studies.delay import constant_stable

    case = load_case(name)
    Ts = float(case.compensation.Ts)
    dm = case_frequency(case, loops=["predictor"], points=400).loops["predictor"] \
        .margins[0].delay_margin
    assert 0 < dm < case.delay
    stable = constant_stable(case, [(dm - Ts) / case.delay, (dm + Ts) / case.delay])
    assert [bool(s) for s in stable] == [True, False]


def test_a_continuous_predictor_with_a_sampled_design_has_no_predictor_loop():
    case = load_case("case1", ["design.domain='sampled'", "design.Ts=0.1"])
    v = case_frequency(case, points=200)
    assert list(v.loops) == ["delay-free", "delayed"] and v.Ts == pytest.approx(0.1)
    assert v.filter is None and any("mix s and z" in n for n in v.notes)
    with pytest.raises(CaseFileError, match="continuous predictor with a sampled design"):
        case_frequency(case, loops=["predictor"], points=200)
