"""Declared test layouts (which DoFs are measured) and the refusal of a poor fit (issue 16)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from receptance.cli import app
from receptance.errors import DataError
from receptance.models.frf.identify import (
    identify,
    match_poles,
    read_frf,
    read_frf_csv,
    read_frf_uff,
    synthetic_frf,
    write_frf_csv,
)
from receptance.models.system import SecondOrderSystem


def three_dof() -> SecondOrderSystem:
    K = np.array([[200.0, -100, 0], [-100, 200, -100], [0, -100, 100]])
    M = np.diag([1.0, 0.8, 1.2])
    return SecondOrderSystem(M, 0.01 * K + 0.1 * M, K, [[1.0], [0.0], [0.0]])


def _csv(tmp_path: Path, drop: str | None = None) -> Path:
    """Roving accelerometer, force at DoF 1: channels H1_1, H2_1, H3_1 (one dropped)."""
    path = tmp_path / "h.csv"
    write_frf_csv(synthetic_frf(three_dof(), 0.3, 4.0, 0.01), path)
    if drop is not None:
        lines = path.read_text().splitlines()
        body = [ln for ln in lines if not ln.startswith("#")]
        head = body[0].split(",")
        keep = [k for k, h in enumerate(head) if not h.strip().startswith(drop)]
        rows = [",".join(r.split(",")[k] for k in keep) for r in body]
        path.write_text("\n".join(rows) + "\n")
    return path


def test_declared_dofs_that_match_read_the_same_data(tmp_path):
    path = _csv(tmp_path)
    a, b = read_frf_csv(path), read_frf_csv(path, dofs=[1, 2, 3])
    np.testing.assert_array_equal(a.H, b.H)
    assert read_frf(path, dofs=[3, 1, 2]).n == 3  # a set: order is free in a CSV


def test_dofs_that_do_not_match_the_file_are_refused(tmp_path):
    with pytest.raises(DataError, match=r"dofs \[1, 3\] do not match the file.*DoF\(s\) \[1, 2, 3\]"):
        read_frf_csv(_csv(tmp_path), dofs=[1, 3])
    with pytest.raises(DataError, match="distinct whole DoF numbers"):
        read_frf_csv(_csv(tmp_path), dofs=[1, 1.5])


def test_a_layout_that_misses_a_dof_names_what_to_measure(tmp_path):
    # DoF 2 not measured: the 3-DoF design needs H2_1 too
    path = _csv(tmp_path, drop="H2_1")
    with pytest.raises(DataError, match=r"leave DoF\(s\) \[2\] .* measure H2_1"):
        read_frf_csv(path, dofs=[1, 3])
    # and B with more rows than the DoFs measured
    with pytest.raises(DataError, match=r"DoF\(s\) \[4\] .* measure H4_1"):
        read_frf_csv(_csv(tmp_path), dofs=[1, 2, 3], B=[[1.0], [0.0], [0.0], [0.0]])


def _uff(tmp_path: Path, nodes: list[int]) -> Path:
    """A UFF file of three_dof's column 1, the DoFs on nodes ``nodes`` (force at nodes[0])."""
    import pyuff

    f = np.linspace(0.3, 4.0, 300)
    H = three_dof().receptance_input(2j * np.pi * f)[:, :, 0]
    sets = [
        pyuff.prepare_58(
            binary=1, func_type=4, rsp_node=nd, rsp_dir=3, ref_node=nodes[0], ref_dir=3,
            id1="t", rsp_ent_name="t", ref_ent_name="t", abscissa_spacing=0,
            abscissa_spec_data_type=18, ordinate_spec_data_type=8,
            orddenom_spec_data_type=13, data=H[:, k], x=f,
        )
        for k, nd in enumerate(nodes)
        if nd is not None
    ]
    path = tmp_path / f"h{len([n for n in nodes if n is not None])}.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    return path


def test_uff_dofs_map_the_nodes_to_model_dofs(tmp_path):
    pytest.importorskip("pyuff")
    path = _uff(tmp_path, [30, 10, 20])  # DoF 1 on node 30, 2 on 10, 3 on 20
    plain = read_frf_uff(path)  # nodes in sorted order: 10, 20, 30 -> DoFs 1, 2, 3
    mapped = read_frf_uff(path, dofs=[2, 3, 1])
    assert plain.input_dofs() == [3] and mapped.input_dofs() == [1]
    H = three_dof().receptance_input(2j * np.pi * mapped.freq_hz)
    np.testing.assert_allclose(mapped.H, H, rtol=1e-9)
    with pytest.raises(DataError, match=r"dofs lists 2 DoF\(s\) but the file measures 3 point"):
        read_frf_uff(path, dofs=[1, 2])
    # two points declared as DoFs 1 and 3 of a 3-DoF model: DoF 2 is missing
    two = _uff(tmp_path, [10, None, 30])
    with pytest.raises(DataError, match=r"leave DoF\(s\) \[2\] .* measure H2_1"):
        read_frf_uff(two, dofs=[1, 3])


def test_cli_dofs(tmp_path):
    path = _csv(tmp_path)
    ok = CliRunner().invoke(app, ["frf", str(path), "--dofs", "1,2,3", "--json"])
    assert ok.exit_code == 0, ok.output
    for bad, why in (("1,3", "do not match the file"), ("1,x", "--dofs must be")):
        res = CliRunner().invoke(app, ["frf", str(path), "--dofs", bad])
        assert res.exit_code == 2
        err = res.output.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and why in err[0]
        assert "Traceback" not in res.output


def structure(freqs, zetas, n, seed=0):
    """A proportionally damped chain with the given modal frequencies [Hz] and damping."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w = 2 * np.pi * np.asarray(freqs, dtype=float)
    K = Q @ np.diag(w**2) @ Q.T
    C = Q @ np.diag(2 * np.asarray(zetas) * w) @ Q.T
    return SecondOrderSystem(np.eye(n), C, K, np.eye(n)[:, :1])


def test_a_real_pole_is_refused_at_the_cli_with_why_and_what_to_do(tmp_path):
    # oscillatory modes at 10 and 40 Hz and an overdamped pair (zeta 1.5): real poles
    sys = structure([10.0, 25.0, 40.0], [0.01, 1.5, 0.01], 3, seed=2)
    real = sys.poles[np.abs(sys.poles.imag) < 1e-9]
    assert real.size == 2 and np.all(real.real < 0)
    data = synthetic_frf(sys, 1.0, 60.0, 0.05, noise=0.01, seed=1)
    fit = identify(data)  # the API identifies the oscillatory modes and says what it lacks
    osc = sys.poles[sys.poles.imag > 0]
    assert fit.model.poles.size == 2 and np.all(match_poles(fit.model.poles, osc) < 1e-3)
    poor = fit.choices["poor_fit"]
    assert poor["unexplained"] == pytest.approx(float(fit.fit_error.max()))
    assert poor["unexplained"] > 0.1
    # the pLSCF orders find the slow real pole (-60 1/s; -411 is outside the band's 377 rad/s)
    assert len(poor["real_poles"]) == 1
    assert poor["real_poles"][0] == pytest.approx(real.real.max(), rel=0.05)
    assert any("real (overdamped) pole near" in w for w in fit.choices["warnings"])
    write_frf_csv(data, tmp_path / "over.csv")
    res = CliRunner().invoke(app, ["frf", str(tmp_path / "over.csv")])
    assert res.exit_code == 2
    line = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(line) == 1 and "Traceback" not in res.output
    assert f"real (overdamped) pole near {poor['real_poles'][0]:.4g} 1/s" in line[0]
    pct = 100 * (1 - poor["unexplained"])
    assert f"explains only {pct:.3g} % of channel {poor['channel']}" in line[0]
    assert "--accept-poor-fit" in line[0]
    ok = CliRunner().invoke(app, ["frf", str(tmp_path / "over.csv"), "--accept-poor-fit"])
    assert ok.exit_code == 0 and "warning: the model leaves" in ok.output
    # the same modes without the overdamped pair: no real pole, a good fit, not refused
    good = structure([10.0, 40.0], [0.01, 0.01], 2, seed=2)
    gdata = synthetic_frf(good, 1.0, 60.0, 0.05, noise=0.01, seed=1)
    gfit = identify(gdata)
    assert gfit.stabilisation.real_poles.size == 0 and "poor_fit" not in gfit.choices
    write_frf_csv(gdata, tmp_path / "g.csv")
    assert CliRunner().invoke(app, ["frf", str(tmp_path / "g.csv")]).exit_code == 0


def test_roving_hammer_dofs_are_the_dofs_struck(tmp_path):
    # one accelerometer at DoF 1, the hammer at DoFs 1..3: H1_1, H1_2, H1_3
    sys = three_dof()
    f = np.linspace(0.3, 4.0, 200)
    H = sys.receptance_input(2j * np.pi * f)[:, :, 0]  # H_i1 = H_1i by reciprocity
    lines = ["freq,H1_1,H1_2,H1_3"] + [
        f"{fk}," + ",".join(f"{complex(z)}".strip("()") for z in H[k]) for k, fk in enumerate(f)
    ]
    path = tmp_path / "hammer.csv"
    path.write_text("\n".join(lines) + "\n")
    d = read_frf_csv(path, dofs=[1, 2, 3])
    np.testing.assert_allclose(d.H[:, :, 0], H, rtol=1e-12)
    with pytest.raises(DataError, match=r"dofs \[1, 2\] do not match"):
        read_frf_csv(path, dofs=[1, 2])


def test_time_records_refuse_dofs(tmp_path):
    path = tmp_path / "t.csv"
    t = np.arange(64) / 64.0
    rows = ["time,F1,X1"] + [f"{tk},{np.sin(9 * tk)},{np.cos(9 * tk)}" for tk in t]
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataError, match="B and dofs are not used"):
        read_frf(path, dofs=[1])
