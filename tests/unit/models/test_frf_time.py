"""FRFs from force and response time records (H1, H2, coherence), then identification."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from receptance.errors import DataError
from receptance.models.frf.identify import (
    TimeRecords,
    estimate_frf,
    identify,
    read_frf,
    read_time_csv,
)
from tests.unit.models.test_frf_realistic import FREQS, ZETAS, structure

FS = 4096.0  # Hz: 1 Hz lines with fs samples a segment; lines up to fs / 2.56 = 1600 Hz


def simulate(system, seconds: float, *, seed: int = 0, over: int = 8):
    """Acceleration of every DoF under a random force at the system's input, sampled at FS.

    The force is white noise low-passed below 1200 Hz at ``over * FS``; each mode is
    integrated exactly for a force linear between fine samples (first-order hold), then
    every ``over``-th sample is kept: no aliasing, and the sampled records relate through
    ``H(jw)`` itself up to the hold's error at the fine rate.
    """
    rng = np.random.default_rng(seed)
    fs = over * FS
    T = int(seconds * fs)
    sos = signal.butter(8, 1200.0, fs=fs, output="sos")
    u = signal.sosfilt(sos, rng.standard_normal(T))
    n = system.n
    Minv = np.linalg.inv(system.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ system.K, -Minv @ system.C]])
    lam, V = np.linalg.eig(A)
    g = np.linalg.solve(V, np.vstack([np.zeros((n, 1)), Minv @ system.B]))[:, 0]
    Cacc = A[n:, :] @ V  # acceleration = A[n:] z + M^-1 B u, z = V q
    h = 1.0 / fs
    y = np.zeros((T, n))
    for k in np.flatnonzero(lam.imag > 0):
        a = np.exp(lam[k] * h)
        i0 = (a - 1) / lam[k]
        i1 = (a - 1) / (lam[k] ** 2 * h) - 1 / lam[k]
        q = signal.lfilter(g[k] * np.array([i1, i0 - i1]), [1.0, -a], u)
        y += 2 * np.real(q[:, None] * Cacc[:, k][None, :])
    y += u[:, None] * (Minv @ system.B)[:, 0][None, :]
    return u[::over], y[::over]


@pytest.fixture(scope="module")
def plant():
    return structure(FREQS, ZETAS, 6)


@pytest.fixture(scope="module")
def clean(plant):
    return simulate(plant, 64.0)


def _noisy(clean, force_noise, response_noise, seed=5):
    f, x = clean
    rng = np.random.default_rng(seed)
    x = x + response_noise * x.std(axis=0) * rng.standard_normal(x.shape)
    f = f + force_noise * f.std() * rng.standard_normal(f.shape)
    return TimeRecords(FS, f, x, [1], "acceleration", source="simulated")


@pytest.fixture(scope="module")
def random_records(clean):
    """Noise of 3 % of each record's RMS on the responses, 1 % on the force (for H1)."""
    return _noisy(clean, 0.01, 0.03)


@pytest.fixture(scope="module")
def records(plant):
    """Cheap records for the file and option tests: 8 periods of a multisine, noisy."""
    f, x = periodic(plant, 8)
    return _noisy((f, x), 0.01, 0.03)


@pytest.fixture(scope="module")
def force_noisy(clean):
    """Noise of 3 % on the force, 0.1 % on the responses (what H2 is for)."""
    return _noisy(clean, 0.03, 0.001)


@pytest.mark.evals  # 64 s of simulated random excitation: 10-20 s
def test_random_excitation_h1_gives_the_frequencies(random_records, plant):
    est = estimate_frf(random_records)
    assert est.averages == 127 and est.window == "hann" and est.estimator == "H1"
    d = est.data
    assert d.quantity == "accelerance" and d.input_dofs() == [1]
    assert d.freq_hz[0] == pytest.approx(1.0) and d.freq_hz[-1] == pytest.approx(1600.0)
    fit = identify(d.band(2.0, 998.0))
    assert fit.model.poles.size == 6
    # natural frequencies: the issue asks 0.5 %; measured 0.18 % worst (mode 1)
    freq = np.sort(np.abs(fit.model.poles)) / (2 * np.pi)
    assert np.all(np.abs(freq / FREQS - 1) < 5e-3)
    # damping: the Hann window's leakage widens peaks narrower than a line (here 0.012-
    # 1.7 Hz against 1 Hz lines), so the identified damping is an upper bound, not a
    # measurement: measured 1.2-64 times the true ratios
    zeta = -fit.model.poles.real / np.abs(fit.model.poles)
    assert np.all(zeta[np.argsort(np.abs(fit.model.poles))] > 0.9 * ZETAS)


def periodic(system, periods: int, *, seed: int = 0):
    """Steady-state records under a periodic multisine force (1 s period, 1-1200 Hz).

    A periodic force and the steady response it drives: in one period both are sums of
    the lines ``k`` Hz, the response's lines ``H(j 2 pi k)`` times the force's, as a
    shaker with periodic random excitation measures after the transients died.
    """
    rng = np.random.default_rng(seed)
    N = int(FS)
    k = np.arange(1, 1201)
    U = np.zeros(N // 2 + 1, dtype=complex)
    U[k] = np.exp(2j * np.pi * rng.random(k.size))
    Hk = system.receptance_input(2j * np.pi * k)[:, :, 0]  # (lines, n)
    X = np.zeros((N // 2 + 1, system.n), dtype=complex)
    X[k] = -((2 * np.pi * k) ** 2)[:, None] * Hk * U[k][:, None]
    f = np.fft.irfft(U, n=N)
    x = np.fft.irfft(X, n=N, axis=0)
    return np.tile(f, periods), np.tile(x, (periods, 1))


@pytest.mark.parametrize(("estimator", "force_noise", "response_noise"),
                         [("H1", 0.01, 0.03), ("H2", 0.03, 0.001)])
# H2 needs a clean response: with 1 % response noise the response's noise floor makes H2
# spike at the antiresonances (H2 = G_xx / G_xf), and the spikes are taken as modes
def test_periodic_excitation_gives_the_modes(plant, estimator, force_noise, response_noise):
    f, x = periodic(plant, 16)
    rng = np.random.default_rng(3)
    f = f + force_noise * f.std() * rng.standard_normal(f.shape)
    x = x + response_noise * x.std(axis=0) * rng.standard_normal(x.shape)
    rec = TimeRecords(FS, f, x, [1], "acceleration")
    # one period per segment, no window: no leakage
    est = estimate_frf(rec, estimator=estimator, window="boxcar", f_max=1200.0)
    assert est.averages == 16
    fit = identify(est.data)
    assert fit.model.poles.size == 6
    freq = np.sort(np.abs(fit.model.poles)) / (2 * np.pi)
    zeta = -fit.model.poles.real / np.abs(fit.model.poles)
    zeta = zeta[np.argsort(np.abs(fit.model.poles))]
    # the issue asks 0.5 %; measured 0.14 % (H1), 0.047 % (H2) worst, both at mode 1
    assert np.all(np.abs(freq / FREQS - 1) < 5e-3)
    if estimator == "H2":
        # clean response, no leakage: the damping is measured too (7.7 % worst)
        assert np.all(np.abs(zeta / ZETAS - 1) < 0.15)
    else:
        # 3 % of the records' RMS is a noise floor far above the off-resonance lines:
        # modes 2-6 within 35 %, but the lightest (zeta 1e-4, a peak 80 times narrower
        # than a line) is not resolved (its damping hits the bound 0)
        assert np.all(np.abs(zeta[1:] / ZETAS[1:] - 1) < 0.4)


@pytest.mark.evals
def test_h1_h2_and_coherence_agree_with_theory(random_records):
    h1 = estimate_frf(random_records, estimator="H1")
    h2 = estimate_frf(random_records, estimator="H2")
    # one input: H1 = coherence * H2, line by line (an identity of the estimators)
    np.testing.assert_allclose(h1.data.H, h1.coherence * h2.data.H, rtol=1e-9)
    assert np.all((h1.coherence >= 0) & (h1.coherence <= 1))
    # 3 % response noise: the coherence is high over the band (median 0.86-0.95 per
    # channel) but dips at the resonances of modes narrower than a line, the lighter the
    # deeper (0.018 at zeta 1e-4 .. 0.78 at 1e-3): the symptom of leakage, which tells the
    # analyst to use periodic excitation (coherence 1 there, the next test) or finer lines
    fz = h1.data.freq_hz
    assert np.all(np.median(h1.coherence[(fz > 20) & (fz < 1000)], axis=0) > 0.8)
    k = [int(np.argmin(np.abs(fz - f))) for f in FREQS]
    assert np.all(np.diff(h1.coherence[k, 0, 0]) > 0)
    assert h1.coherence[k[0], 0, 0] < 0.1


@pytest.mark.evals
def test_h1_of_two_inputs_recovers_both_columns(plant):
    two = structure(FREQS, ZETAS, 6, inputs=(0, 3))
    # two uncorrelated random forces: simulate each and add (the system is linear)
    f1, x1 = simulate(structure(FREQS, ZETAS, 6, inputs=(0,)), 16.0, seed=1)
    f2, x2 = simulate(structure(FREQS, ZETAS, 6, inputs=(3,)), 16.0, seed=2)
    rec = TimeRecords(FS, np.column_stack([f1, f2]), x1 + x2, [1, 4], "acceleration")
    est = estimate_frf(rec, nperseg=1024)  # 4 Hz lines, 31 averages
    s = 2j * np.pi * est.data.freq_hz
    k = (est.data.freq_hz > 20) & (est.data.freq_hz < 1000)
    Ht = two.receptance_input(s[k])
    # away from the resonances, where leakage is small: a few per cent
    off = np.ones(k.sum(), dtype=bool)
    for f0 in FREQS:
        off &= np.abs(est.data.freq_hz[k] - f0) > 15
    err = np.abs(est.data.H[k][off] - Ht[off]) / np.abs(Ht[off])
    assert np.median(err) < 0.02
    with pytest.raises(DataError, match="H2 needs a single force"):
        estimate_frf(rec, estimator="H2")


def _write_csv(path: Path, records: TimeRecords, samples: int, bom: bool = False) -> Path:
    t = np.arange(samples) / records.fs
    n = records.response.shape[1]
    lines = ["# response: acceleration", "time,F1," + ",".join(f"X{i + 1}" for i in range(n))]
    for k in range(samples):
        vals = [records.force[k, 0], *records.response[k]]
        lines.append(f"{float(t[k])!r}," + ",".join(repr(float(v)) for v in vals))
    text = "\n".join(lines) + "\n"
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


def test_time_csv_reads_and_feeds_the_same_identification(tmp_path, records):
    samples = 2 * 4096  # 2 s: the default segment is an eighth, 4 Hz lines
    path = _write_csv(tmp_path / "run.csv", records, samples, bom=True)
    back = read_time_csv(path)
    assert back.fs == pytest.approx(FS, rel=1e-9) and back.input_dofs == [1]
    np.testing.assert_allclose(back.response, records.response[:samples], rtol=1e-15)
    d = read_frf(path)  # the dispatcher sees the time column
    short = TimeRecords(FS, records.force[:samples], records.response[:samples], [1])
    np.testing.assert_allclose(d.H, estimate_frf(short).data.H, rtol=1e-9)
    assert d.freq_hz[0] == pytest.approx(4.0)
    d2 = read_frf(path, estimator="H2", nperseg=512)
    assert d2.freq_hz[0] == pytest.approx(8.0)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"time,F1,X1\n" + b"0,1,1\n" * 3, "at least 16 samples"),
        (b"time,F1,Y1\n" + b"0,1,1\n" * 20, "neither a force"),
        (b"time,F1,X2\n" + b"0,1,1\n" * 20, "missing response column.*X1"),
        (b"time,F1,X1\n\x00\x01\x02" + b"0,1,1\n" * 20, "binary"),
        (b"time,F1,X1\n\xff\xfe" + b"0,1,1\n" * 20, "UTF-8"),
        (b"time,F1,X1\n" + b"".join(b"%d,1,1\n" % (k * k) for k in range(20)), "evenly"),
    ],
)
def test_time_csv_bad_input(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    with pytest.raises(DataError, match=message):
        read_frf(path)


def test_estimator_options_are_checked(records):
    for kw, message in [
        ({"estimator": "H3"}, "H1' or 'H2"),
        ({"nperseg": 8}, "nperseg"),
        ({"window": "nonesuch"}, "window"),
        ({"noverlap": 5000}, "noverlap"),
    ]:
        with pytest.raises(DataError, match=message):
            estimate_frf(records, **kw)
    quiet = TimeRecords(FS, np.r_[1.0, np.zeros(4095)], np.ones((4096, 1)), [1])
    with pytest.raises(DataError, match="no energy"):
        estimate_frf(quiet, nperseg=256)
    with pytest.raises(DataError, match="NaN"):
        TimeRecords(FS, [1.0, math.nan], [[1.0], [2.0]], [1])
    # a multisine on 10-100 Hz and 200-300 Hz: the lines outside 10-300 Hz are dropped,
    # the gap inside raises
    U = np.zeros(2049, dtype=complex)
    U[10:101] = U[200:301] = 1.0
    gap = np.tile(np.fft.irfft(U, n=4096), 4)
    with pytest.raises(DataError, match="inside its band"):
        estimate_frf(TimeRecords(FS, gap, np.c_[gap], [1]), window="boxcar", nperseg=4096)
    U[101:200] = 1.0
    est = estimate_frf(TimeRecords(FS, np.tile(np.fft.irfft(U, n=4096), 4),
                                   np.c_[gap], [1]), window="boxcar", nperseg=4096)
    assert est.data.freq_hz[0] == 10.0 and est.data.freq_hz[-1] == 300.0


def test_uff58_time_records_read_like_the_arrays(tmp_path, records):
    pyuff = pytest.importorskip("pyuff")
    samples = 8 * 4096
    t = np.arange(samples) / FS
    sets = []
    columns = [(1, 13, records.force[:samples, 0])]
    columns += [(i + 1, 12, records.response[:samples, i]) for i in range(6)]
    for node, kind, y in columns:
        sets.append(pyuff.prepare_58(
            binary=1, func_type=1, rsp_node=node, rsp_dir=1, ref_node=1, ref_dir=1,
            data=np.ascontiguousarray(y), x=t, id1="time record", rsp_ent_name="r",
            ref_ent_name="r", abscissa_spacing=1, abscissa_spec_data_type=17,
            ordinate_spec_data_type=kind, orddenom_spec_data_type=0,
        ))
    path = tmp_path / "run.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    d = read_frf(path, nperseg=4096)
    short = TimeRecords(FS, records.force[:samples], records.response[:samples], [1])
    # pyuff stores the ordinates in single precision: 3e-6 relative here
    np.testing.assert_allclose(d.H, estimate_frf(short).data.H, rtol=2e-5)
    assert d.quantity == "accelerance"


@pytest.mark.evals  # end to end (full suite only; fast tier <= 60 s): the CLI frf from time records
def test_cli_identifies_from_time_records(tmp_path, plant):
    import json

    from typer.testing import CliRunner

    from receptance.cli import app

    f, x = periodic(plant, 4)
    path = _write_csv(tmp_path / "run.csv", TimeRecords(FS, f, x, [1]), f.size)
    res = CliRunner().invoke(app, ["frf", str(path), "--json", "--window", "boxcar",
                                   "--nperseg", "4096", "--band", "2:1150"])
    assert res.exit_code == 0, res.output
    freq = np.sort(json.loads(res.stdout)["freq_hz"])
    assert freq.size == 6 and np.all(np.abs(freq / FREQS - 1) < 1e-4)
    bad = CliRunner().invoke(app, ["frf", str(path), "--estimator", "H3"])
    assert bad.exit_code != 0 and "H1" in bad.output and "Traceback" not in bad.output


def impacts(system, hits: int, seconds: float, *, seed: int = 0, over: int = 8):
    """``hits`` records of one hammer hit each (1 ms half-sine at t = 5 ms), back to back.

    Each record starts at rest (the analyst waits for the ringing to die between hits)
    and is cut after ``seconds``, long before the lightest modes have decayed.
    """
    fs = over * FS
    T = int(seconds * fs)
    t = np.arange(T) / fs
    u = np.where((t >= 0.005) & (t < 0.006), np.sin(np.pi * (t - 0.005) / 0.001), 0.0)
    n = system.n
    Minv = np.linalg.inv(system.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ system.K, -Minv @ system.C]])
    lam, V = np.linalg.eig(A)
    g = np.linalg.solve(V, np.vstack([np.zeros((n, 1)), Minv @ system.B]))[:, 0]
    Cacc = A[n:, :] @ V
    h = 1.0 / fs
    y = np.zeros((T, n))
    for k in np.flatnonzero(lam.imag > 0):
        a = np.exp(lam[k] * h)
        i0 = (a - 1) / lam[k]
        i1 = (a - 1) / (lam[k] ** 2 * h) - 1 / lam[k]
        q = signal.lfilter(g[k] * np.array([i1, i0 - i1]), [1.0, -a], u)
        y += 2 * np.real(q[:, None] * Cacc[:, k][None, :])
    y += u[:, None] * (Minv @ system.B)[:, 0][None, :]
    f, x = u[::over], y[::over]
    rng = np.random.default_rng(seed)
    F = np.tile(f, hits)
    X = np.tile(x, (hits, 1))
    X = X + 0.002 * x.std(axis=0) * rng.standard_normal(X.shape)
    return TimeRecords(FS, F, X, [1], "acceleration")


def test_impact_test_with_an_exponential_window(plant):
    rec = impacts(plant, 4, 1.0)
    # a rectangular window on records cut before the ringing dies: leakage everywhere
    est = estimate_frf(rec, window="boxcar", nperseg=4096, f_max=1000.0)
    assert est.data.decay == 0.0
    # an exponential window (tau = 0.25 s) makes each record decay inside it and adds
    # 1/tau = 4 1/s to every pole's decay; identify takes it back off
    ew = estimate_frf(rec, window="boxcar", nperseg=4096, f_max=1000.0, exponential=0.25)
    assert ew.data.decay == pytest.approx(4.0)
    fit = identify(ew.data.band(2.0, 998.0))
    assert fit.choices["decay_correction"] == pytest.approx(4.0)
    assert fit.model.poles.size == 6
    freq = np.sort(np.abs(fit.model.poles)) / (2 * np.pi)
    assert np.all(np.abs(freq / FREQS - 1) < 2e-3)  # measured 0.069 % worst (mode 1)
    zeta = -fit.model.poles.real / np.abs(fit.model.poles)
    zeta = zeta[np.argsort(np.abs(fit.model.poles))]
    # the correction is exact, the estimate of a decay 4 1/s is not: modes 4-6 (true decay
    # 1.2-5.3 1/s) within 0.4 %, the lightest (0.04 1/s, a hundredth of the window's)
    # 4.7 times too high: the window's price
    assert np.all(np.abs(zeta[3:] / ZETAS[3:] - 1) < 0.02)
    assert np.all(zeta > 0)
    with pytest.raises(DataError, match="boxcar"):
        estimate_frf(rec, exponential=0.25)


def test_cli_exponential_window(tmp_path, plant):
    import json

    from typer.testing import CliRunner

    from receptance.cli import app

    rec = impacts(plant, 2, 1.0)
    path = _write_csv(tmp_path / "hits.csv", rec, rec.force.shape[0])
    args = ["frf", str(path), "--json", "--window", "boxcar", "--nperseg", "4096"]
    res = CliRunner().invoke(app, [*args, "--exponential", "0.25", "--band", "2:998"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["choices"]["decay_correction"] == pytest.approx(4.0)
    assert np.all(np.abs(np.sort(out["freq_hz"]) / FREQS - 1) < 2e-3)
    bad = CliRunner().invoke(app, [*args[:3], "--exponential", "-1"])
    assert bad.exit_code != 0 and "time constant" in bad.output
