"""End to end: every Chapter-4 study of the four built-in cases (quick mode), the report,
summary.json, and the findings the figures show, asserted from metrics."""

import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from receptance.pipeline import run_cases
from receptance.studies.cases import load_case
from receptance.studies.catalogue import list_studies
from receptance.studies.design import design_gains

# every figure of Chapter 4 that has a counterpart (4.1 is a block diagram, 4.30 a photo)
CHAPTER4 = {f"4.{k}" for k in range(2, 49) if k != 30}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    return run_cases(None, out, quick=True, progress=False)


@pytest.fixture(scope="module")
def summary(run):
    return json.loads(run.summary.read_text(encoding="utf-8"))


def _study(run, case, name):
    return next(c for c in run.cases if c.name == case).studies[name]


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.src: list[str] = []
        self.external: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.src.append(a["src"])
        for key in ("src", "href"):
            v = a.get(key) or ""
            if "://" in v or v.startswith("//"):
                self.external.append(v)


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_run_writes_report_summary_and_closing_line(run):
    assert run.errors == []
    assert run.report == run.out_dir / "report.html" and run.report.is_file()
    assert run.summary.is_file()
    assert [c.name for c in run.cases] == ["case1", "case2", "case3", "case4"]
    line = run.line()
    assert str(run.report) in line and "4 case(s)" in line and "(quick)" in line
    assert f"{len(run.figures)} figures" in line and run.wall_time > 0


def test_every_chapter4_figure_has_a_counterpart(run):
    numbers = {f.figure for c in run.cases for st in c.studies.values() for f in st.figures}
    assert CHAPTER4 <= numbers
    per_case = {c.name: {f.figure for st in c.studies.values() for f in st.figures} - {""}
                for c in run.cases}
    assert per_case["case1"] == {f"4.{k}" for k in range(2, 19)}
    assert per_case["case2"] == {f"4.{k}" for k in range(19, 30)}
    assert per_case["case3"] == {f"4.{k}" for k in range(31, 40)}
    assert per_case["case4"] == {f"4.{k}" for k in range(40, 49)}


def test_every_img_resolves_to_a_sensible_png_inside_the_folder(run):
    parser = _Images()
    parser.feed(run.report.read_text(encoding="utf-8"))
    assert parser.external == []
    assert len(parser.src) == len(run.figures) >= len(CHAPTER4)
    root = run.out_dir.resolve()
    for src in parser.src:
        assert not Path(src).is_absolute() and ".." not in Path(src).parts
        path = (run.out_dir / src).resolve()
        assert root in path.parents and path.is_file(), src
        width, height = _png_size(path)
        assert width > 300 and height > 200, (src, width, height)
        assert path.stat().st_size > 5000, src
    assert {(run.out_dir / s).resolve() for s in parser.src} == {p.resolve() for p in run.figures}


def test_report_shows_designs_checks_and_printed_vs_computed(run):
    html = run.report.read_text(encoding="utf-8")
    for text in ("Appendix C check", "Printed in the dissertation vs computed here",
                 "Predicted dead-zone limit cycles", "Filtered Smith predictor filter",
                 "Design of F, G", "Metrics (quick run"):
        assert text in html
    # the Test case IV gains as computed now, not copied: first digits of F1
    f1 = design_gains(load_case("case4")).F[0, 0]
    assert f"{f1:.6g}" in html
    # html escaping of values: no raw "<" from content (only tags)
    assert "u_bar - v -&gt; 0" in html


def test_summary_holds_every_metric_and_designed_number(run, summary):
    assert summary["quick"] is True and summary["errors"] == []
    for cr in run.cases:
        entry = summary["cases"][cr.folder]
        d = design_gains(load_case(cr.name))
        s = entry["summary"]
        np.testing.assert_allclose(s["design"]["F"], d.F, rtol=1e-12)
        np.testing.assert_allclose(s["design"]["G"], d.G, rtol=1e-12)
        assert len(s["design"]["closed_loop_poles"]) == 2 * load_case(cr.name).n
        assert "num" in s["design"]["predictor"] and "den" in s["design"]["predictor"]
        assert {"Ad", "Bd", "Bd_pinv", "delay_steps"} <= set(s["observer"])
        assert s["appendix_c"] and all("norm_times_d" in r for r in s["appendix_c"])
        assert s["printed_vs_computed"]
        assert set(entry["studies"]) == set(list_studies(cr.name)) == set(cr.studies)
        for name, st in cr.studies.items():
            js = entry["studies"][name]
            assert len(js["scenarios"]) == len(st.scenarios)
            for a, b in zip(js["scenarios"], st.scenarios, strict=True):
                assert a["label"] == b.label
                assert a["metrics"] == json.loads(json.dumps(b.metrics))
            assert [f["path"] for f in js["figures"]] == [
                f.path.relative_to(run.out_dir).as_posix() for f in st.figures]
    lc = summary["cases"]["case4"]["summary"]["limit_cycles"]
    assert set(lc) == {"delay-free", "predictor"}


def test_printed_vs_computed_agrees_where_errata_say_it_should(summary):
    rows = {(c, r["quantity"]): r for c, e in summary["cases"].items()
            for r in e["summary"]["printed_vs_computed"]}
    assert rows[("case1", "F2 (delay-aware design of [32], tau = 5 s)")]["agree"]
    assert rows[("case1", "Bd^+")]["agree"]
    assert not rows[("case1", "Bd")]["agree"] and "E43" in rows[("case1", "Bd")]["note"]
    assert rows[("case2", "F (alpha = [1 0.5])")]["agree"]
    assert rows[("case4", "phi(z) numerator")]["agree"]
    assert rows[("case4", "phi(z) denominator")]["agree"]
    # F1 = -40.0245 and G1 = -3.882756 are printed truncated (-40.025 is E42)
    for q in ("F (sampled design, Ts = 0.1 s)", "G"):
        assert not rows[("case4", q)]["agree"] and rows[("case4", q)]["max_abs_difference"] < 6e-4
    pair56 = rows[("case4", "open-loop eigenvalue pair 5,6 (re, im)")]
    assert not pair56["agree"] and "E40" in pair56["note"]
    assert rows[("case4", "DF amplitude A of v [pdl]")]["agree"]
    assert rows[("case4", "N(A) at the crossing")]["agree"]
    # the simulated amplitude of v differs from the delay-free DF (ERRATA E16)
    sim = rows[("case4", "simulated steady amplitude of v [pdl] (Fig. 4.41 A)")]
    assert not sim["agree"] and "E16" in sim["note"]


# ----------------------------------------------------------------- the findings
def test_case1_without_delay_compensation_diverges_and_fsp_does_not(run):
    m = _study(run, "case1", "delay_no_compensation").scenarios[0].metrics
    assert m["diverged"] is True and 0 < m["diverged_at"] < 100
    st = _study(run, "case1", "delay_aware_vs_fsp")
    for s in st.scenarios:
        assert s.metrics["diverged"] is False
    # Fig. 4.5: the delay-aware design keeps a slow mode (rightmost delayed root -0.0123 +-
    # 0.998j); started from the true break points it is plain to see against the FSP
    slow = st.scenario("(C) delay-aware F2, G2, initial estimates = true").metrics
    fsp = st.scenario("(D) FSP, initial estimates = true").metrics
    assert slow["max_abs_x_last10"] > 1000 * fsp["max_abs_x_last10"]


def test_case1_fsp_uio_converges_from_all_three_initial_sets(run):
    st = _study(run, "case1", "initial_estimates")
    assert [s.label for s in st.scenarios] == [f"initial b_r = b_l = {b}" for b in ("0", "1.4",
                                                                                    "2")]
    for s in st.scenarios:
        m = s.metrics
        assert m["diverged"] is False
        assert abs(m["final_estimates"]["right"][0] - 0.9) < 0.02 * 0.9
        assert abs(m["final_estimates"]["left"][0] - 0.75) < 0.02 * 0.75
        assert m["time_to_2pct"]["right"][0] is not None
        assert m["max_abs_x_last10"] < 0.01 * 3.0


def test_case1_dead_zone_leaves_a_residual_that_compensation_removes(run):
    none, uio = _study(run, "case1", "control_effort").scenarios
    assert none.metrics["max_abs_x_last10"] > 1000 * uio.metrics["max_abs_x_last10"]
    late = uio.result.t > 0.9 * uio.result.t[-1]
    assert np.max(np.abs(uio.result.v[late] - uio.result.u_bar[late])) < 1e-4  # Fig. 4.10 B


def test_case3_polarisation_and_excitation(run):
    m = _study(run, "case3", "no_excitation").scenarios[0].metrics
    assert abs(m["final_estimates"]["left"][0] - 0.02) < 0.25 * (0.03 - 0.02)  # stays near 0.02
    assert abs(m["final_estimates"]["right"][0] - 0.04) < 0.05 * 0.04
    m30 = _study(run, "case3", "excitation_30s").scenarios[0].metrics
    assert abs(m30["final_estimates"]["left"][0] - 0.03) < 0.05 * 0.03
    assert abs(m30["final_estimates"]["right"][0] - 0.04) < 0.05 * 0.04
    m2 = _study(run, "case3", "excitation_2s").scenarios[0].metrics
    # 2 s of excitation move b_l towards the truth, but not all the way (Fig. 4.33)
    assert 0.02 < m["final_estimates"]["left"][0] < m2["final_estimates"]["left"][0] < 0.0285


def test_case3_delay_error_limits(run):
    """Fig. 4.39: the text calls the ends -0.19 / +0.20 a possible unstable condition; in our
    runs both stay bounded (docs/figures.md), far from the nominal residual, and +0.25
    diverges."""
    st = _study(run, "case3", "model_error_ranges")
    by = {s.label: s.metrics for s in st.scenarios}
    nominal = _study(run, "case3", "excitation_30s").scenarios[0].metrics
    for label in ("alpha_tau = -0.19", "alpha_tau = +0.2"):
        assert by[label]["diverged"] is False
        # after the excitation (30 s) a residual oscillation far above the nominal one
        assert by[label]["max_abs_x_last10"] > 10 * nominal["max_abs_x_last10"]
    assert by["alpha_tau = +0.2"]["max_abs_x_last10"] > 50 * nominal["max_abs_x_last10"]
    # ... which decays: +0.20 is close to the stability limit, not past it
    r = st.scenario("alpha_tau = +0.2").result
    after = np.max(np.abs(r.x[(r.t > 30.5) & (r.t < 33)]))
    assert by["alpha_tau = +0.2"]["max_abs_x_last10"] < after
    assert by["alpha_tau = +0.25 (ours)"]["diverged"] is True
    for label in ("alpha_M = alpha_C = alpha_K = -0.25", "alpha_M = alpha_C = alpha_K = +0.25"):
        assert by[label]["diverged"] is False and by[label]["max_abs_x_last10"] < 0.1 * 0.1


def test_case4_model_error_stays_bounded_and_converges(run):
    m = _study(run, "case4", "model_error").scenarios[0].metrics
    assert m["diverged"] is False and m["max_abs_x_last10"] < 1e-2 * 0.1
    for s in _study(run, "case4", "model_error_ranges").scenarios:
        assert s.metrics["diverged"] is False and s.metrics["max_abs_x_last10"] < 1e-2 * 0.1


def test_case4_uncompensated_limit_cycle_against_describing_function(run):
    st = _study(run, "case4", "limit_cycle")
    osc = st.scenarios[0].metrics["v_oscillation"][0]
    free = st.analyses["delay-free"].stable[0]
    pred = st.analyses["predictor"].stable[0]
    assert free.amplitude == pytest.approx(0.615, abs=1e-3)
    assert free.omega == pytest.approx(2.53, abs=5e-3)
    # the simulated v oscillates near the predictor-loop prediction, not the delay-free one
    assert osc["omega"] == pytest.approx(pred.omega, rel=0.02)
    assert osc["amplitude"] == pytest.approx(pred.amplitude, rel=0.1)
    assert osc["amplitude"] > 1.25 * free.amplitude


def test_case2_four_break_points_and_noise_robustness(run):
    m = _study(run, "case2", "nominal").scenarios[0].metrics
    np.testing.assert_allclose(m["final_estimates"]["right"], [1.1, 0.9], rtol=0.02)
    np.testing.assert_allclose(m["final_estimates"]["left"], [0.7, 0.6], rtol=0.02)
    noisy = _study(run, "case2", "model_error_noise").scenarios[0].metrics
    assert noisy["diverged"] is False
    np.testing.assert_allclose(noisy["final_estimates"]["right"], [1.1, 0.9], rtol=0.25)


def test_figure_files_are_named_after_the_dissertation(run):
    for c in run.cases:
        for st in c.studies.values():
            for f in st.figures:
                if f.figure:  # a descriptive name, and the figure's number as an alias
                    alias = f.path.with_name("fig4_" + f.figure.split(".")[1].zfill(2) + ".png")
                    assert alias.samefile(f.path), f.path
                    assert not re.fullmatch(r"fig4_\d\d", f.path.stem), f.path
                assert f.path.parent.name == c.folder
