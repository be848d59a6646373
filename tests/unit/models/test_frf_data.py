"""Measured FRF files: CSV and UFF 58 round trips, unit conversion, clear DataErrors."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from receptance.errors import DataError
from receptance.models.frf.identify import (
    FRFData,
    identify,
    read_frf,
    read_frf_csv,
    read_frf_uff,
    synthetic_frf,
    write_frf_csv,
    write_frf_uff,
)
from receptance.models.system import SecondOrderSystem
from tests.conftest import CASE3_C, CASE3_K, CASE3_M

HAVE_PYUFF = importlib.util.find_spec("pyuff") is not None


def case3() -> SecondOrderSystem:
    """Test case III (M11 = 0.00474, ERRATA E38), from the shared test data."""
    return SecondOrderSystem(CASE3_M, CASE3_C, CASE3_K, [[1.0], [0.0]])


def three_dof(B=None) -> SecondOrderSystem:
    K = np.array([[200.0, -100, 0], [-100, 200, -100], [0, -100, 100]])
    M = np.diag([1.0, 0.8, 1.2])
    B = np.array([[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]) if B is None else B
    return SecondOrderSystem(M, 0.01 * K + 0.1 * M, K, B)


@pytest.fixture(scope="module")
def data3() -> FRFData:
    return synthetic_frf(case3(), 0.5, 8.0, 0.05, noise=0.01, seed=3)


# ----------------------------------------------------------------- synthetic
def test_synthetic_noise_level_and_seed():
    sys3 = case3()
    clean = synthetic_frf(sys3, 0.2, 10.0, 0.01)
    noisy = synthetic_frf(sys3, 0.2, 10.0, 0.01, noise=0.02, seed=7)
    again = synthetic_frf(sys3, 0.2, 10.0, 0.01, noise=0.02, seed=7)
    other = synthetic_frf(sys3, 0.2, 10.0, 0.01, noise=0.02, seed=8)
    rel = np.abs(noisy.H - clean.H) / np.abs(clean.H)
    assert math.sqrt(np.mean(rel**2)) == pytest.approx(0.02, rel=0.1)
    np.testing.assert_array_equal(noisy.H, again.H)
    assert not np.allclose(noisy.H, other.H)
    # clean data are the system's own receptances, in rad/s
    s = 1j * clean.omega
    np.testing.assert_allclose(clean.H, sys3.receptance_input(s), rtol=1e-12)
    assert clean.freq_hz[0] == pytest.approx(0.2) and clean.freq_hz[-1] == pytest.approx(10.0)


def test_synthetic_full_matrix_has_identity_inputs():
    d = synthetic_frf(three_dof(), 0.5, 5.0, 0.1, full=True)
    assert d.H.shape[1:] == (3, 3)
    np.testing.assert_array_equal(d.B, np.eye(3))
    assert d.input_dofs() == [1, 2, 3]


# ----------------------------------------------------------------- CSV
@pytest.mark.parametrize(
    ("quantity", "unit", "fmt"),
    [
        ("receptance", "Hz", "complex"),
        ("mobility", "rad/s", "reim"),
        ("accelerance", "Hz", "magphase"),
    ],
)
def test_csv_round_trip(tmp_path: Path, data3: FRFData, quantity, unit, fmt):
    path = tmp_path / "h.csv"
    write_frf_csv(data3, path, quantity=quantity, freq_unit=unit, fmt=fmt)
    back = read_frf_csv(path)
    np.testing.assert_allclose(back.omega, data3.omega, rtol=1e-14)
    np.testing.assert_allclose(back.H, data3.H, rtol=1e-12)
    np.testing.assert_array_equal(back.B, data3.B)
    assert back.quantity == quantity


def test_csv_mobility_and_accelerance_convert_to_receptance(tmp_path: Path):
    sys3 = three_dof()
    f = np.linspace(0.2, 4.0, 40)
    w = 2 * np.pi * f
    H = sys3.receptance_input(1j * w)
    rows_mob = []
    rows_acc = []
    for k in range(f.size):
        Y = 1j * w[k] * H[k]
        A = -(w[k] ** 2) * H[k]
        rows_mob.append(
            ",".join(
                [repr(float(w[k]))] + [str(complex(Y[i, j])) for j in range(2) for i in range(3)]
            )
        )
        rows_acc.append(
            ",".join(
                [repr(float(f[k]))]
                + [
                    f"{float(A[i, j].real)!r},{float(A[i, j].imag)!r}"
                    for j in range(2)
                    for i in range(3)
                ]
            )
        )
    # inputs act on DoFs 3 and 1: columns H<i>_3 and H<i>_1 in any order
    mob_head = "omega," + ",".join(f"H{i + 1}_{d}" for d in (3, 1) for i in range(3))
    acc_head = "freq," + ",".join(
        f"H{i + 1}_{d}.re,H{i + 1}_{d}.im" for d in (3, 1) for i in range(3)
    )
    (tmp_path / "mob.csv").write_text(
        "# quantity: mobility\n" + mob_head + "\n" + "\n".join(rows_mob)
    )
    (tmp_path / "acc.csv").write_text(
        "# quantity = accelerance\n# freq_unit = Hz\n" + acc_head + "\n" + "\n".join(rows_acc)
    )
    mob = read_frf_csv(tmp_path / "mob.csv")
    acc = read_frf_csv(tmp_path / "acc.csv")
    # inputs are sorted by DoF: (1, 3); the system's B columns are (DoF 3, DoF 1)
    for d in (mob, acc):
        np.testing.assert_allclose(d.omega, w, rtol=1e-14)
        assert d.input_dofs() == [1, 3]
        np.testing.assert_allclose(d.H, H[:, :, ::-1], rtol=1e-9)
        np.testing.assert_array_equal(d.B, sys3.B[:, ::-1])


def test_csv_short_names_and_explicit_B(tmp_path: Path):
    Bgen = np.array([[1.0], [-1.0], [0.5]])
    sys3 = three_dof(Bgen)
    d = synthetic_frf(sys3, 0.3, 3.0, 0.1)
    lines = ["freq,H11,H21,H31"] + [
        ",".join([repr(float(f))] + [str(complex(d.H[k, i, 0])) for i in range(3)])
        for k, f in enumerate(d.freq_hz)
    ]
    path = tmp_path / "gen.csv"
    path.write_text("\n".join(lines))
    back = read_frf_csv(path, B=Bgen)
    np.testing.assert_allclose(back.H, d.H, rtol=1e-12)
    np.testing.assert_array_equal(back.B, Bgen)
    # without B, input 1 is read as a point force at DoF 1
    assert read_frf_csv(path).input_dofs() == [1]


def _good_csv() -> list[str]:
    return [
        "# quantity: receptance",
        "freq,H1_1,H2_1",
        "1.0,1e-3-2e-4j,5e-4+1e-4j",
        "2.0,2e-3-2e-4j,4e-4+1e-4j",
        "3.0,1e-3-1e-4j,3e-4+1e-4j",
    ]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda L: [L[0], "freq,H1_1,H3_1"] + L[2:], "missing channel.*H2_1"),
        (lambda L: L[:3] + ["0.5,1e-3,1e-3"] + L[4:], "strictly increasing"),
        (lambda L: L[:3] + ["2.0,nan,1e-3"] + L[4:], "NaN"),
        (lambda L: L[:2] + ["-1.0,1e-3,1e-3"] + L[3:], "> 0"),
        (lambda L: ["# freq_unit: kHz"] + L, "Hz"),
        (lambda L: ["# quantity: dynamic stiffness"] + L[1:], "receptance"),
        (lambda L: [L[0], "freq,H1_1,X2"] + L[2:], "not a channel"),
        (lambda L: [L[0], "time,H1_1,H2_1"] + L[2:], "frequency"),
        (lambda L: [L[0], "freq,H1_1.re,H2_1"] + L[2:], ".re with .im"),
        (lambda L: L[:3] + ["2.0,abc,1e-3"] + L[4:], "complex number"),
        (lambda L: L[:3] + ["2.0,1e-3"] + L[4:], "fields"),
        (lambda L: [L[0], "freq,H1_1,H1_1"] + L[2:], "twice"),
        (lambda L: [L[0], "freq_hz,H1_1,H2_1"] + L[2:] + ["# freq_unit: rad/s"], "agree"),
    ],
)
def test_csv_bad_input_says_what_to_change(tmp_path: Path, edit, message):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(edit(_good_csv())))
    with pytest.raises(DataError, match=message):
        read_frf_csv(path)


def test_csv_good_reference_reads(tmp_path: Path):
    path = tmp_path / "good.csv"
    path.write_text("\n".join(_good_csv()))
    d = read_frf_csv(path)
    assert d.H.shape == (3, 2, 1)
    assert d.H[1, 0, 0] == pytest.approx(2e-3 - 2e-4j)
    assert d.omega[0] == pytest.approx(2 * math.pi)


def test_csv_magnitude_phase_in_radians(tmp_path: Path):
    path = tmp_path / "mp.csv"
    path.write_text("# phase_unit: rad\nfreq,H1_1.mag,H1_1.phase\n1,2.0,0.5\n2,1.0,-3.0\n")
    d = read_frf_csv(path)
    np.testing.assert_allclose(d.H[:, 0, 0], [2 * np.exp(0.5j), np.exp(-3j)])
    path.write_text("freq,H1_1.mag,H1_1.phase\n1,-2.0,0.5\n2,1.0,-3.0\n")
    with pytest.raises(DataError, match="negative"):
        read_frf_csv(path)


def test_from_arrays_validation():
    f = np.array([1.0, 2.0, 3.0])
    H = np.ones((3, 2, 1), dtype=complex)
    with pytest.raises(DataError, match="input_dofs"):
        FRFData.from_arrays(f, H)
    with pytest.raises(DataError, match="distinct DoF"):
        FRFData.from_arrays(f, np.ones((3, 2, 2)), input_dofs=[1, 1])
    with pytest.raises(DataError, match="not both"):
        FRFData.from_arrays(f, H, input_dofs=[1], B=[[1.0], [0.0]])
    bad = H.copy()
    bad[1, 1, 0] = np.inf
    with pytest.raises(DataError, match="H2_1"):
        FRFData.from_arrays(f, bad, input_dofs=[1])
    d = FRFData.from_arrays(f, H, input_dofs=[2])
    np.testing.assert_array_equal(d.B, [[0.0], [1.0]])
    with pytest.raises(DataError, match="fewer than 2"):
        d.band(1.5, 1.6)
    assert d.band(1.5, 3.5).omega.size == 2


# ----------------------------------------------------------------- UFF 58
def test_uff_round_trip_gives_same_model_as_csv(tmp_path: Path):
    data = synthetic_frf(three_dof(), 0.3, 4.0, 0.01, noise=0.01, seed=11)
    if not HAVE_PYUFF:
        with pytest.raises(DataError, match="pip install pyuff"):
            write_frf_uff(data, tmp_path / "h.uff")
        with pytest.raises(DataError, match="pip install pyuff"):
            read_frf_uff(tmp_path / "h.uff")
        return
    write_frf_uff(data, tmp_path / "h.uff", quantity="mobility")
    write_frf_csv(data, tmp_path / "h.csv", quantity="accelerance")
    from_uff = read_frf_uff(tmp_path / "h.uff")
    from_csv = read_frf_csv(tmp_path / "h.csv")
    assert from_uff.quantity == "mobility"
    np.testing.assert_allclose(from_uff.omega, from_csv.omega, rtol=1e-10)
    np.testing.assert_allclose(from_uff.H, from_csv.H, rtol=1e-8)
    np.testing.assert_array_equal(from_uff.B, from_csv.B)
    # ASCII 58: pyuff keeps 6 significant digits of the abscissa
    write_frf_uff(data, tmp_path / "a.uff", binary=False)
    ascii_back = read_frf_uff(tmp_path / "a.uff")
    np.testing.assert_allclose(ascii_back.omega, data.omega, rtol=1e-5)
    m_uff = identify(from_uff).model
    m_csv = identify(from_csv).model
    np.testing.assert_allclose(m_uff.poles, m_csv.poles, rtol=1e-7)
    np.testing.assert_allclose(m_uff.residues, m_csv.residues, rtol=1e-5, atol=1e-9)


def _pyuff_set(pyuff, **kw):
    base = dict(
        binary=1,
        func_type=4,
        rsp_node=1,
        rsp_dir=1,
        ref_node=1,
        ref_dir=1,
        id1="t",
        rsp_ent_name="t",
        ref_ent_name="t",
        abscissa_spacing=0,
        abscissa_spec_data_type=18,
        ordinate_spec_data_type=8,
        orddenom_spec_data_type=13,
    )
    base.update(kw)
    return pyuff.prepare_58(**base)


def test_uff_written_by_pyuff_directly(tmp_path: Path):
    if not HAVE_PYUFF:
        with pytest.raises(DataError, match="pyuff"):
            read_frf_uff(tmp_path / "x.uff")
        return
    import pyuff

    sys3 = case3()
    f = np.linspace(0.5, 8.0, 400)
    H = sys3.receptance_input(2j * np.pi * f)
    # accelerance, node 10 direction +3 and node 20 direction -3 (sign flips), force at node 10
    acc = -((2 * np.pi * f) ** 2)[:, None] * H[:, :, 0]
    sets = [
        _pyuff_set(
            pyuff,
            rsp_node=10,
            rsp_dir=3,
            ref_node=10,
            ref_dir=3,
            data=acc[:, 0],
            x=f,
            ordinate_spec_data_type=12,
        ),
        _pyuff_set(
            pyuff,
            rsp_node=20,
            rsp_dir=-3,
            ref_node=10,
            ref_dir=3,
            data=-acc[:, 1],
            x=f,
            ordinate_spec_data_type=12,
        ),
    ]
    path = tmp_path / "direct.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    d = read_frf_uff(path)
    assert d.quantity == "accelerance" and d.input_dofs() == [1]
    np.testing.assert_allclose(d.H, H, rtol=1e-9)
    model = identify(d).model
    np.testing.assert_allclose(
        np.sort_complex(model.poles), np.sort_complex(sys3.poles[sys3.poles.imag > 0]), rtol=1e-6
    )


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(func_type=2), "function type"),
        (dict(func_type=1), "holds time records"),
        (dict(abscissa_spec_data_type=17), "not frequency"),
        (dict(ordinate_spec_data_type=2), "not displacement"),
        (dict(orddenom_spec_data_type=8), "only force"),
        (dict(ordinate_spec_data_type=0), "quantity="),
        (dict(ref_node=5), "driving point"),
    ],
)
def test_uff_bad_datasets(tmp_path: Path, kw, message):
    path = tmp_path / "bad.uff"
    if not HAVE_PYUFF:
        with pytest.raises(DataError, match="pip install pyuff"):
            read_frf_uff(path)
        return
    import pyuff

    f = np.linspace(1.0, 5.0, 20)
    sets = [_pyuff_set(pyuff, data=np.ones(20) * (1 + 1j), x=f, **kw)]
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    with pytest.raises(DataError, match=message):
        read_frf_uff(path)


def test_uff_missing_channel(tmp_path: Path):
    path = tmp_path / "miss.uff"
    if not HAVE_PYUFF:
        with pytest.raises(DataError, match="pip install pyuff"):
            read_frf_uff(path)
        return
    import pyuff

    f = np.linspace(1.0, 5.0, 20)
    # responses at DoFs 1 and 2 to a force at 1, but only DoF 2 to the force at 2
    sets = [
        _pyuff_set(pyuff, rsp_node=1, ref_node=1, data=np.ones(20) + 0j, x=f),
        _pyuff_set(pyuff, rsp_node=2, ref_node=1, data=np.ones(20) + 0j, x=f),
        _pyuff_set(pyuff, rsp_node=2, ref_node=2, data=np.ones(20) + 0j, x=f),
    ]
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    with pytest.raises(DataError, match="missing channel"):
        read_frf_uff(path)


def test_read_frf_dispatches_on_suffix(tmp_path: Path):
    data = synthetic_frf(case3(), 0.5, 8.0, 0.5)
    write_frf_csv(data, tmp_path / "a.csv")
    np.testing.assert_allclose(read_frf(tmp_path / "a.csv").H, data.H, rtol=1e-12)
    with pytest.raises(DataError, match="suffix"):
        read_frf(tmp_path / "a.dat")
    if HAVE_PYUFF:
        write_frf_uff(data, tmp_path / "a.unv")
        np.testing.assert_allclose(read_frf(tmp_path / "a.unv").H, data.H, rtol=1e-12)
    else:
        with pytest.raises(DataError, match="pip install pyuff"):
            read_frf(tmp_path / "a.unv")


def test_one_exact_zero_in_an_frf_file_is_refused_not_fitted(tmp_path: Path, data3: FRFData):
    # issue 17: one 0.0 in a CSV gave 6 modes for 2-DoF data, exit 0
    write_frf_csv(data3, tmp_path / "h.csv", fmt="complex")
    lines = (tmp_path / "h.csv").read_text().splitlines()
    head = next(k for k, line in enumerate(lines) if line[:1].isdigit())
    cells = lines[head + 10].split(",")
    cells[1] = "0"
    lines[head + 10] = ",".join(cells)
    (tmp_path / "z.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match="exact zero"):
        read_frf(tmp_path / "z.csv")
    H = np.array(data3.H)
    H[5, 0, 0] = 0.0
    with pytest.raises(DataError, match="H1_1"):
        FRFData(data3.omega, H, data3.B)
    # a channel that is zero everywhere (an uncoupled DoF) is data, not a dropout
    full = np.concatenate([data3.H, np.zeros_like(data3.H)], axis=1)
    FRFData(data3.omega, full, np.vstack([data3.B, np.zeros_like(data3.B)]))
    with pytest.raises(DataError, match="zero everywhere"):
        FRFData(data3.omega, np.zeros_like(data3.H), data3.B)


@pytest.mark.parametrize("n_modes", [-1, 0, True, 1.5, "2"])
def test_nonsense_mode_counts_are_refused(data3: FRFData, n_modes):
    with pytest.raises(DataError, match="n_modes"):
        identify(data3, n_modes=n_modes)


def test_nonsense_max_order_is_refused(data3: FRFData):
    with pytest.raises(DataError, match="max_order"):
        identify(data3, max_order=2.5)
