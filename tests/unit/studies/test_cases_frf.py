"""A case whose design model is measured FRFs (plant.frf): design on the true plant."""

import numpy as np
import pytest

from receptance import CaseFileError
from receptance.control.roots import closed_loop_poles
from receptance.models.frf.identify import synthetic_frf, write_frf_csv
from receptance.studies.cases import builtin_text, load_case
from receptance.studies.design import design_case


def _case3_with_frf(tmp_path, noise, keep_matrices=True):
    true = load_case("case3").system
    data = synthetic_frf(true, 0.2, 10.0, 0.005, noise=noise, seed=3)
    write_frf_csv(data, tmp_path / "h.csv")
    text = builtin_text("case3").replace('delay = 0.1\n', 'delay = 0.1\nfrf = "h.csv"\n')
    if not keep_matrices:
        for key in ("M", "C", "K"):
            text = "\n".join(line for line in text.splitlines() if not line.startswith(f"{key} = "))
    p = tmp_path / "case3_measured.toml"
    p.write_text(text)
    return p, true


def test_design_from_measured_frf_places_poles_on_true_plant(tmp_path):
    path, true = _case3_with_frf(tmp_path, noise=0.01)
    case = load_case(path)
    assert case.measured_model is not None
    from receptance.studies.design import design_gains

    # design_gains(case) designs from case.design_model, the measured model (what the
    # controller runs); design_case reports the same gains (one function decides).
    # Tolerances: docs/validation.md, twice the worst of the 1 %-noise study (0.14 %, 0.91 %);
    # measured here 0.029 % and 0.13 % (0.026 % and 0.19 % before issue 16).
    for design in (design_gains(case), design_case(case).design):
        cl = closed_loop_poles(true, design.F, design.G)
        target = -10 + 20j
        assert np.min(np.abs(cl - target)) / abs(target) < 3e-3
        kept = true.poles[:2]
        for lam in kept:
            assert np.min(np.abs(cl - lam)) / abs(lam) < 0.02


def test_measured_only_case_uses_equivalent_system(tmp_path):
    path, true = _case3_with_frf(tmp_path, noise=0.0, keep_matrices=False)
    case = load_case(path)
    np.testing.assert_allclose(np.sort_complex(case.system.poles), np.sort_complex(true.poles),
                               rtol=1e-4)


def test_missing_frf_file(tmp_path):
    text = builtin_text("case3").replace('delay = 0.1\n', 'delay = 0.1\nfrf = "none.csv"\n')
    p = tmp_path / "c.toml"
    p.write_text(text)
    with pytest.raises(CaseFileError, match="plant.frf"):
        load_case(p)


def test_whole_loop_from_measured_frf_converges_on_true_plant(tmp_path):
    # gains, predictor filter, FSP model and UIO model all from 1 %-noise FRFs; true plant M, C, K
    from receptance.studies.build import simulate_case

    path, true = _case3_with_frf(tmp_path, noise=0.01)
    case = load_case(path, ["simulation.t_final=40"])
    assert case.controller_model is not case.system
    r = simulate_case(case)
    m = r.metrics()
    assert not m["diverged"]
    assert abs(m["estimate_errors"]["right"][0]) < 0.05 * 0.04
    assert abs(m["estimate_errors"]["left"][0]) < 0.05 * 0.03
    assert m["max_abs_x_last10"] < 0.1 * 0.1  # from x1(0) = 0.1 rad


@pytest.mark.parametrize("keep_matrices", [True, False])
def test_design_case_reports_the_gains_the_controller_runs(tmp_path, keep_matrices):
    # receptance design, simulate, run and sweep: one design model (the measured one)
    from receptance.studies.build import build_controller
    from receptance.studies.design import design_gains

    path, true = _case3_with_frf(tmp_path, noise=0.01, keep_matrices=keep_matrices)
    case = load_case(path)
    cd = design_case(case)
    np.testing.assert_array_equal(cd.design.F, design_gains(case).F)
    np.testing.assert_array_equal(cd.design.G, design_gains(case).G)
    ctrl = build_controller(case)
    np.testing.assert_array_equal(np.asarray(ctrl.F), cd.design.F)
    d = cd.to_dict()
    assert d["design_model"] == "plant.frf"
    assert ("true_plant" in d) is keep_matrices
    if keep_matrices:
        cl = np.array([complex(*p) for p in d["true_plant"]["closed_loop_poles"]])
        np.testing.assert_allclose(cl, closed_loop_poles(true, cd.design.F, cd.design.G))


def test_frf_dofs_key_checks_the_layout(tmp_path):
    # plant.frf_dofs declares the DoFs measured: [1, 2] matches case3's file, [1] does not
    from receptance.models.frf.identify import read_frf

    path, _ = _case3_with_frf(tmp_path, noise=0.01)
    plain = load_case(path).measured_model
    text = path.read_text().replace('frf = "h.csv"\n', 'frf = "h.csv"\nfrf_dofs = [1, 2]\n')
    path.write_text(text)
    declared = load_case(path).measured_model
    np.testing.assert_array_equal(declared.poles, plain.poles)
    assert read_frf(tmp_path / "h.csv", dofs=[2, 1]).n == 2
    path.write_text(text.replace("frf_dofs = [1, 2]", "frf_dofs = [1]"))
    with pytest.raises(CaseFileError, match=r"plant.frf .*dofs \[1\] do not match the file"):
        _ = load_case(path).measured_model
