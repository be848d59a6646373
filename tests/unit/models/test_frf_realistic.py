"""Identification on data shaped like a real impact test (issue 16).

Six lightly damped modes (damping ratios 1e-4 .. 1e-3), 0-1000 Hz at 1 Hz with the 0 Hz
line, accelerance, 3 % relative noise, one accelerometer and a roving hammer: the peaks
are 10-100 times narrower than the line spacing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from receptance.cli import app
from receptance.control.assign import partial_assignment
from receptance.errors import DataError
from receptance.models.frf.identify import identify, match_poles, read_frf, synthetic_frf
from receptance.models.system import SecondOrderSystem

FREQS = np.array([61.3, 143.7, 251.2, 388.9, 612.4, 847.1])  # Hz
ZETAS = np.array([1e-4, 2e-4, 3e-4, 5e-4, 8e-4, 1e-3])


def structure(freq_hz, zeta, n: int, seed: int = 0, inputs=(0,)) -> SecondOrderSystem:
    """``M = I``, modes ``Q`` (random orthogonal), exact natural frequencies and damping."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    K = Q @ np.diag(w**2) @ Q.T
    C = Q @ np.diag(2 * np.asarray(zeta) * w) @ Q.T
    B = np.zeros((n, len(inputs)))
    B[list(inputs), range(len(inputs))] = 1.0
    return SecondOrderSystem(np.eye(n), C, K, B)


def upper(system) -> np.ndarray:
    p = system.poles[system.poles.imag > 0]
    return p[np.argsort(np.abs(p))]


def impact_test_csv(path: Path, system, *, noise=0.03, seed=1, layout="hammer") -> Path:
    """Accelerance CSV, 0..1000 Hz at 1 Hz (0 Hz line written as the analyser does)."""
    f = np.arange(0.0, 1001.0)
    H = system.receptance_input(2j * np.pi * f[1:])[:, :, 0]  # (N, n): H_i1
    rng = np.random.default_rng(seed)
    e = (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)) / math.sqrt(2)
    A = -((2 * np.pi * f[1:]) ** 2)[:, None] * H * (1 + noise * e)
    A = np.vstack([1e-9 * (1 + 1j) * np.ones((1, H.shape[1])), A])  # DC line: noise
    n = H.shape[1]
    # roving hammer: the accelerometer at DoF 1, the hammer at DoF j: H_1j (= H_j1)
    names = [f"H1_{j + 1}" if layout == "hammer" else f"H{j + 1}_1" for j in range(n)]
    lines = ["# quantity: accelerance", "freq," + ",".join(names)]
    lines += [
        f"{fk:g}," + ",".join(str(complex(a)) for a in row) for fk, row in zip(f, A, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def plant() -> SecondOrderSystem:
    return structure(FREQS, ZETAS, 6)


@pytest.fixture(scope="module")
def hammer_file(tmp_path_factory, plant) -> Path:
    return impact_test_csv(tmp_path_factory.mktemp("impact") / "hammer.csv", plant)


def test_defaults_find_every_mode_of_an_impact_test(hammer_file, plant):
    res = CliRunner().invoke(app, ["frf", str(hammer_file), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    found = np.array([complex(a, b) for a, b in out["poles"]])
    true = upper(plant)
    assert found.size == 6
    # frequency within 0.2 % (the bar); measured: 0.003 % at worst
    assert np.all(match_poles(found, true) < 2e-3)
    freq_err = np.abs(np.sort(out["freq_hz"]) / FREQS - 1)
    assert freq_err.max() < 1e-4
    # damping, the hard part at 1 Hz lines and 0.01-0.1 Hz half-power bands: measured
    # 5.4 % worst (mode 3, zeta 3e-4), 2.5 % at zeta = 1e-4
    zeta_err = np.abs(np.array(out["damping_ratio"])[np.argsort(out["freq_hz"])] / ZETAS - 1)
    assert zeta_err.max() < 0.15
    ch = out["choices"]
    assert ch["band_hz"][0] > 1.5 and ch["band_hz"][1] < 999  # automatic band, DC dropped
    assert ch["lines"] == 996
    assert out["n"] == 6 and out["m"] == 1 and out["B"][0] == [1.0]
    assert max(out["fit_error"]) < 0.05  # the 3 % noise level


def test_design_from_the_impact_test_places_targets_on_the_true_plant(hammer_file, plant):
    model = identify(read_frf(hammer_file)).model
    true = upper(plant)
    # add damping to the two lowest modes: zeta 2 % at the same natural frequencies
    move = [complex(model.poles[np.argmin(np.abs(model.poles - x))]) for x in true[:2]]
    targets = [abs(x) * complex(-0.02, math.sqrt(1 - 0.02**2)) for x in true[:2]]
    design = partial_assignment(model, move=move, to=targets)
    closed = plant.closed_loop(design.F, design.G).poles
    assert np.all(match_poles(closed, targets) < 0.02)  # measured: 0.0073 % worst
    # the modes not moved stay (no spillover from the identified model's error)
    assert np.all(match_poles(closed, true[2:]) < 1e-3)  # measured: 0.005 % worst


def test_roving_accelerometer_reads_the_same_plant(tmp_path, plant, hammer_file):
    # one reference (hammer at DoF 1), the accelerometer at every DoF: H_j1 directly
    acc = read_frf(impact_test_csv(tmp_path / "acc.csv", plant, layout="accelerometer"))
    ham = read_frf(hammer_file)
    assert acc.input_dofs() == ham.input_dofs() == [1]
    np.testing.assert_array_equal(acc.H, ham.H)  # same values by construction
    assert acc.omega[0] == pytest.approx(2 * np.pi)  # the 0 Hz line was dropped


def test_hammer_layout_needs_the_driving_point(tmp_path, plant):
    path = impact_test_csv(tmp_path / "h.csv", plant)
    lines = path.read_text().splitlines()
    # drop the H1_1 column: the hammer never hit the accelerometer's DoF
    cut = [",".join(row.split(",")[:1] + row.split(",")[2:]) for row in lines[1:]]
    path.write_text("\n".join([lines[0], *cut]) + "\n")
    with pytest.raises(DataError, match="missing channel.*H1_1"):
        read_frf(path)
    res = CliRunner().invoke(app, ["frf", str(path)])
    assert res.exit_code != 0 and "H1_1" in res.output and "Traceback" not in res.output


@pytest.mark.parametrize("inputs", [(0,), (0, 2)])
def test_modes_one_percent_apart_are_separated(inputs):
    # 100 Hz and 101 Hz, zeta 1e-3 (half-power bands 0.2 Hz), 1 Hz lines, 3 % noise
    sys = structure([100.0, 101.0, 180.0], [1e-3, 1e-3, 1e-3], 3, seed=3, inputs=inputs)
    fit = identify(synthetic_frf(sys, 1.0, 300.0, 1.0, noise=0.03, seed=1))
    assert fit.model.poles.size == 3
    assert np.all(match_poles(fit.model.poles, upper(sys)) < 1e-4)  # measured: 3.6e-5, 1.8e-5 worst


def test_noise_candidates_are_reported_not_kept(hammer_file):
    fit = identify(read_frf(hammer_file))
    ch = fit.choices
    assert ch["candidates"] == 6 + len(ch["rejected"])
    assert min(ch["significance"]) > 0.5  # each kept mode dominates its own resonance
    assert all(r["significance"] < 0.05 and "noise" in r["why"] for r in ch["rejected"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--n-modes", "0"], "n-modes"),
        (["--max-order", "1"], "max-order"),
        (["--band", "10-990"], "FMIN:FMAX"),
        (["--band", "990:10"], "FMIN < FMAX"),
        (["--weighting", "heavy"], "weighting"),
        (["--B", "1;x"], "--B"),
    ],
)
def test_cli_options_reject_bad_values(hammer_file, args, message):
    res = CliRunner().invoke(app, ["frf", str(hammer_file), *args])
    assert res.exit_code != 0
    assert message in res.output and "Traceback" not in res.output


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s): the CLI frf with a plot
def test_cli_band_and_order_are_used(hammer_file, tmp_path):
    res = CliRunner().invoke(
        app, ["frf", str(hammer_file), "--band", "10:990", "--max-order", "40",
              "--weighting", "none", "--n-modes", "6", "--json", "--plot", str(tmp_path)]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["choices"]["band_hz"] == [10.0, 990.0]
    assert out["choices"]["max_order"] == 40 and out["choices"]["weighting"] == "none"
    assert np.all(np.abs(np.sort(out["freq_hz"]) / FREQS - 1) < 1e-4)
    assert (tmp_path / "stabilisation.png").stat().st_size > 5000


def test_case_file_keys_steer_the_identification(tmp_path):
    from receptance.errors import CaseFileError
    from receptance.models.frf.identify import write_frf_csv
    from receptance.studies.cases import builtin_text, load_case

    true = load_case("case3").system
    data = synthetic_frf(true, 0.2, 10.0, 0.01, noise=0.01, seed=3)
    write_frf_csv(data, tmp_path / "h.csv")
    keys = 'frf = "h.csv"\nfrf_band = [0.5, 8.0]\nfrf_weighting = "none"\nfrf_max_order = 12\n'
    text = builtin_text("case3").replace("delay = 0.1\n", "delay = 0.1\n" + keys)
    (tmp_path / "c.toml").write_text(text)
    model = load_case(tmp_path / "c.toml").measured_model
    direct = identify(data, band=(0.5, 8.0), weighting="none", max_order=12).model
    np.testing.assert_array_equal(model.poles, direct.poles)
    for bad, message in [('frf_band = [0.5]', "f_min, f_max"),
                         ('frf_weighting = "heavy"', "frf_weighting"),
                         ('frf_max_order = 1', "max_order")]:
        t = builtin_text("case3").replace("delay = 0.1\n", f'delay = 0.1\nfrf = "h.csv"\n{bad}\n')
        (tmp_path / "b.toml").write_text(t)
        with pytest.raises(CaseFileError, match=message):
            _ = load_case(tmp_path / "b.toml").measured_model


def test_python_control_frd_is_measured_data():
    import control

    from receptance.models.frf.identify import FRFData

    sys = structure([5.0, 12.0, 20.0], [0.01, 0.02, 0.02], 3, seed=4, inputs=(0, 2))
    data = synthetic_frf(sys, 1.0, 30.0, 0.05, noise=0.01, seed=2)
    frd = control.frd(np.moveaxis(data.H, 0, -1), data.omega)
    back = FRFData.from_frd(frd, input_dofs=[1, 3])
    np.testing.assert_allclose(back.omega, data.omega, rtol=1e-15)
    np.testing.assert_array_equal(back.H, data.H)
    np.testing.assert_array_equal(back.B, data.B)
    # the same data designs the same gains, whichever way it came in
    m1, m2 = identify(data).model, identify(back).model
    lam = upper(sys)[0]
    d1 = partial_assignment(m1, move=[m1.poles[0]], to=[2 * lam.real + 1j * lam.imag])
    d2 = partial_assignment(m2, move=[m2.poles[0]], to=[2 * lam.real + 1j * lam.imag])
    np.testing.assert_allclose(d1.G, d2.G, rtol=1e-12, atol=1e-12 * np.abs(d1.G).max())
    # accelerance in an FRD (acceleration outputs) is converted like a file's
    acc = FRFData.from_frd(control.frd(np.moveaxis(data.values("accelerance"), 0, -1),
                                       data.omega), quantity="accelerance", input_dofs=[1, 3])
    np.testing.assert_allclose(acc.H, data.H, rtol=1e-12)
    with pytest.raises(DataError, match="FrequencyResponseData"):
        FRFData.from_frd(np.ones(3))


def test_a_spike_is_refused_not_fitted(plant):
    from receptance.models.frf.identify import FRFData

    data = synthetic_frf(plant, 2.0, 990.0, 1.0, noise=0.03, seed=1)
    H = data.H.copy()
    H[400, 2, 0] *= 1e12  # an overload (or a unit slip) on one line
    with pytest.raises(DataError, match="H3_1 at .* times the channel's median"):
        FRFData(data.omega, H, data.B)
    # a resonance sampled right at its peak stays (zeta 1e-5: 8.4e4 times the median)
    sharp = structure([100.0, 300.0], [1e-5, 1e-3], 2)
    d = synthetic_frf(sharp, 1.0, 500.0, 1.0)
    assert identify(d).model.poles.size == 2


def test_real_poles_are_not_modelled_and_the_fit_says_so(tmp_path):
    # modes at 10 and 40 Hz and an overdamped pair (zeta 1.5: real poles at -60, -411 1/s)
    sys = structure([10.0, 25.0, 40.0], [0.01, 1.5, 0.01], 3, seed=2)
    fit = identify(synthetic_frf(sys, 1.0, 60.0, 0.05, noise=0.01, seed=1))
    osc = sys.poles[(sys.poles.imag > 0)]
    assert fit.model.poles.size == 2 and np.all(match_poles(fit.model.poles, osc) < 1e-3)
    assert fit.fit_error.max() > 0.1  # measured 22 %: the real poles are left out
    assert any("real, overdamped poles" in w for w in fit.choices["warnings"])
    from receptance.models.frf.identify import write_frf_csv

    write_frf_csv(synthetic_frf(sys, 1.0, 60.0, 0.05, noise=0.01, seed=1),
                  tmp_path / "over.csv")
    # the command line refuses it (test_frf_layout.py) unless told to accept it
    res = CliRunner().invoke(app, ["frf", str(tmp_path / "over.csv"), "--accept-poor-fit"])
    assert res.exit_code == 0 and "warning: the model leaves" in res.output
    assert CliRunner().invoke(app, ["frf", str(tmp_path / "over.csv")]).exit_code == 2


# sdypy-EMA 0.31.0 on benchmarks/bench_frf.py's data (LSCF pol_order_high=60, band 3-997 Hz,
# select_closest_poles at the 6 peak lines, LSFD), run 2026-12-18 with
# `PYTHONPATH=<sdypy-EMA wheel> python benchmarks/bench_frf.py` (docs/frf.md)
EMA_FREQ_ERROR = 4.1e-5
EMA_DAMPING_ERROR = 0.3305


def test_beside_sdypy_ema_on_the_benchmark_data():
    import importlib.util

    path = Path(__file__).parents[3] / "benchmarks" / "bench_frf.py"
    spec = importlib.util.spec_from_file_location("bench_frf", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    f, A = bench.data()
    from receptance.models.frf.identify import FRFData

    fit = identify(FRFData.from_arrays(f, A, quantity="accelerance", B=bench.plant().B))
    p = fit.model.poles
    assert p.size == bench.IN_BAND  # sdypy-EMA needs the 6 peaks given; ours finds them
    fe, ze = bench.errors(np.abs(p) / (2 * np.pi), -p.real / np.abs(p))
    # measured: 3.9e-5 and 7.6 %: the same frequencies, damping 4 times closer
    assert fe < 1.5 * EMA_FREQ_ERROR
    assert ze < 0.5 * EMA_DAMPING_ERROR


def test_missing_lines_are_no_obstacle(plant):
    # 100 lines dropped at random and a 40-line gap (a channel overload, edited out):
    # the z-domain basis of pLSCF and the residue fit take any set of lines
    from receptance.models.frf.identify import FRFData

    d = synthetic_frf(plant, 1.0, 1000.0, 1.0, noise=0.03, seed=1)
    keep = np.ones(d.omega.size, dtype=bool)
    keep[np.random.default_rng(0).choice(d.omega.size, 100, replace=False)] = False
    keep[300:340] = False
    fit = identify(FRFData(d.omega[keep], d.H[keep], d.B))
    assert fit.model.poles.size == 6
    assert np.all(match_poles(fit.model.poles, upper(plant)) < 2e-4)  # measured 5.1e-5
