"""Plant matrices from MATLAB .mat files in case files (issue 16, item 5)."""

import json

import numpy as np
import pytest
import scipy.io

from receptance import CaseFileError
from receptance.studies.cases import builtin_text, load_case
from receptance.studies.design import design_gains
from tests.conftest import run_cli

KEYS = ("M", "C", "K", "B")


def _without_matrices(name: str, keep: tuple[str, ...] = ()) -> str:
    lines = builtin_text(name).splitlines()
    drop = [k for k in KEYS if k not in keep]
    return "\n".join(ln for ln in lines if not any(ln.startswith(f"{k} = ") for k in drop))


def _case(tmp_path, name: str, plant_lines: str, keep: tuple[str, ...] = ()) -> str:
    text = _without_matrices(name, keep).replace("[plant]\n", f"[plant]\n{plant_lines}\n", 1)
    p = tmp_path / f"{name}_mat.toml"
    p.write_text(text)
    return str(p)


def _save(tmp_path, name: str, **extra):
    sys = load_case(name).system
    data = {"Mass": sys.M, "Damping": sys.C, "Stiffness": sys.K, "Input": sys.B}
    data.update(extra)
    scipy.io.savemat(tmp_path / "model.mat", data)
    return sys


@pytest.mark.parametrize("name", ["case2", "case4"])
def test_named_variables_give_the_toml_plant_and_gains(tmp_path, name):
    sys = _save(tmp_path, name)
    path = _case(tmp_path, name, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
                 'K = "model.mat:Stiffness"\nB = "model.mat:Input"')
    case = load_case(path)
    for key in KEYS:
        assert np.array_equal(getattr(case.system, key), getattr(sys, key))
    a, b = design_gains(load_case(name)), design_gains(case)
    assert np.max(np.abs(b.F - a.F)) <= 1e-12 * np.max(np.abs(a.F))
    assert np.max(np.abs(b.G - a.G)) <= 1e-12 * np.max(np.abs(a.G))


def test_matrices_key_fills_what_is_not_written(tmp_path):
    sys = load_case("case4").system
    # K written in the file wins over the file's K, which is wrong on purpose
    scipy.io.savemat(tmp_path / "model.mat", {"M": sys.M, "C": sys.C, "K": 2 * sys.K, "B": sys.B})
    case = load_case(_case(tmp_path, "case4", 'matrices = "model.mat"', keep=("K",)))
    assert np.array_equal(case.system.K, sys.K)
    assert np.array_equal(case.system.M, sys.M)
    assert np.array_equal(case.system.B, sys.B)
    # and the bare file name reads the variable named after the key
    case2 = load_case(_case(tmp_path, "case4", 'K = "model.mat"', keep=("M", "C", "B")))
    assert np.array_equal(case2.system.K, 2 * sys.K)


@pytest.mark.parametrize(
    "extra, plant, words",
    [
        ({}, 'matrices = "nothere.mat"', "key 'plant.M': no file"),
        ({}, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\nK = "model.mat:Stiff"\n'
             'B = "model.mat:Input"', r"no variable 'Stiff' \(it has: Damping, Input, Mass, "),
        ({"B3": np.ones((4, 1))}, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
         'K = "model.mat:Stiffness"\nB = "model.mat:B3"', r"B has shape \(4, 1\)"),
        ({"Kc": np.eye(3) * (1 + 1j)}, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
         'K = "model.mat:Kc"\nB = "model.mat:Input"', "not a real numeric matrix .*complex"),
        ({"Kt": "stiff"}, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
         'K = "model.mat:Kt"\nB = "model.mat:Input"', "not a real numeric matrix"),
        ({"Kn": np.full((3, 3), np.nan)}, 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
         'K = "model.mat:Kn"\nB = "model.mat:Input"', "NaN or Inf"),
        ({}, 'matrices = "model.txt"', "not a MATLAB file"),
        ({}, 'matrices = "%s.mat"' % ("x" * 5000), "key 'plant.M': no file"),
        ({}, 'matrices = "a\\u0000.mat"', "key 'plant.M': no file"),
        ({}, 'M = "model.mat:"\nC = "model.mat:Damping"\nK = "model.mat:Stiffness"\n'
             'B = "model.mat:Input"', "no variable name"),
    ],
)
def test_bad_mat_input_is_a_case_file_error(tmp_path, extra, plant, words):
    _save(tmp_path, "case4", **extra)
    with pytest.raises(CaseFileError, match=words):
        load_case(_case(tmp_path, "case4", plant))


def test_changed_file_is_read_again(tmp_path):
    import os

    sys = load_case("case4").system
    path = _case(tmp_path, "case4", 'matrices = "model.mat"')
    scipy.io.savemat(tmp_path / "model.mat", {"M": sys.M, "C": sys.C, "K": sys.K, "B": sys.B})
    case = load_case(path)
    assert np.array_equal(case.with_changes({"plant.delay": 0.5}).system.K, sys.K)
    scipy.io.savemat(tmp_path / "model.mat", {"M": sys.M, "C": sys.C, "K": 2 * sys.K, "B": sys.B})
    st = os.stat(tmp_path / "model.mat")
    os.utime(tmp_path / "model.mat", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert np.array_equal(load_case(path).system.K, 2 * sys.K)


def test_sparse_and_integer_matrices_are_read(tmp_path):
    import scipy.sparse

    sys = load_case("case4").system
    scipy.io.savemat(tmp_path / "model.mat", {
        "M": scipy.sparse.csc_matrix(sys.M), "C": sys.C, "K": scipy.sparse.csc_matrix(sys.K),
        "B": np.array([[1], [0], [0]], dtype=np.int32)})
    case = load_case(_case(tmp_path, "case4", 'matrices = "model.mat"'))
    for key in KEYS:
        assert np.array_equal(getattr(case.system, key), getattr(sys, key))


@pytest.mark.parametrize("value, words", [
    ({"a": 1.0}, "it is a struct"),
    (np.array([np.eye(3), "x"], dtype=object), "it is a cell array"),
])
def test_struct_and_cell_refused(tmp_path, value, words):
    _save(tmp_path, "case4", Kx=value)
    plant = ('M = "model.mat:Mass"\nC = "model.mat:Damping"\nK = "model.mat:Kx"\n'
             'B = "model.mat:Input"')
    with pytest.raises(CaseFileError, match=words):
        load_case(_case(tmp_path, "case4", plant))


def test_v73_file_says_how_to_save(tmp_path):
    # the 128-byte header of a MATLAB 7.3 (HDF5) file: text, subsystem offset, version 0x0200
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 ."
    (tmp_path / "model.mat").write_bytes(head.ljust(116) + bytes(8) + b"\x00\x02IM" + bytes(512))
    with pytest.raises(CaseFileError, match="v7.3 .*'-v7'"):
        load_case(_case(tmp_path, "case4", 'matrices = "model.mat"'))


def test_not_a_mat_file(tmp_path):
    (tmp_path / "model.mat").write_bytes(b"\x00garbage bytes, not MATLAB")
    with pytest.raises(CaseFileError, match="not a readable MATLAB file"):
        load_case(_case(tmp_path, "case4", 'matrices = "model.mat"'))


def test_cli_design_and_simulate_from_mat(tmp_path, capsys):
    _save(tmp_path, "case4")
    path = _case(tmp_path, "case4", 'M = "model.mat:Mass"\nC = "model.mat:Damping"\n'
                 'K = "model.mat:Stiffness"\nB = "model.mat:Input"')
    code, out, err = run_cli(capsys, "design", path, "--json")
    assert code == 0, err
    code0, out0, _ = run_cli(capsys, "design", "case4", "--json")
    assert code0 == 0
    got, want = json.loads(out), json.loads(out0)
    assert np.allclose(got["F"], want["F"], rtol=1e-12, atol=0)
    assert np.allclose(got["G"], want["G"], rtol=1e-12, atol=0)
    code, out, err = run_cli(capsys, "simulate", path, "--set", "simulation.t_final=2.0",
                          "--json")
    assert code == 0, err
    # a missing variable: one line, exit 2, no traceback
    bad = _case(tmp_path, "case4", 'matrices = "model.mat"')
    code, out, err = run_cli(capsys, "design", bad)
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "no variable 'M'" in err
