"""Hand-written nasty inputs: every command and option, and the Python API (issue 17).

``CLI_ROWS``: ``(id, argv)`` or ``(id, argv, allowed exit statuses)``; argv words may hold
``{tmp}`` (a fresh folder of the row) and ``{NAME}`` for a file of :data:`FILES` written there.
``API_ROWS``: ``(id, expression)``; evaluated with ``np``, ``rc`` (``receptance``), ``sys1``
(Test case I's plant) and ``case1`` (its case): it returns, or raises a ``ReceptanceError``.
Rows are grouped by the categories of issue 17 (output paths, seeds, ill-scaled models,
memory, binary data, schedulers, the API, messages, case files, overrides, options).
"""

from __future__ import annotations

from typing import Any

# A fast loop: one second of Test case I (no sweep or simulation row takes long).
SHORT = ["--set", "simulation.t_final=1"]

_CASE1_TEXT = """
name = "mini"
[plant]
M = [[1.0, 0.0], [0.0, 1.0]]
C = [[1.0, -1.0], [-1.0, 1.0]]
K = [[3.0, -2.0], [-2.0, 3.0]]
B = [[1.0], [0.0]]
delay = 0.5
[design]
method = "partial"
move = ["1j"]
to = ["-1+1j"]
[simulation]
t_final = 1.0
step = 0.01
x0 = [1.0, 0.0]
"""


def _case(extra: str = "", **plant: str) -> bytes:
    text = _CASE1_TEXT
    for key, value in plant.items():
        lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} = ")]
        i = lines.index("[plant]")
        lines.insert(i + 1, f"{key} = {value}")
        text = "\n".join(lines) + "\n"
    return (text + extra).encode()


def _frf_csv(rows: int = 60, bad: str | None = None) -> bytes:
    import tempfile
    from pathlib import Path

    import numpy as np

    from receptance.models.frf.identify import synthetic_frf, write_frf_csv
    from receptance.models.system import SecondOrderSystem

    sys_ = SecondOrderSystem(np.eye(2), 0.05 * np.eye(2), [[3.0, -2.0], [-2.0, 3.0]],
                             [[1.0], [0.0]])
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "h.csv"
        write_frf_csv(synthetic_frf(sys_, 0.1, 0.6, (0.6 - 0.1) / rows, seed=1), p)
        text = p.read_text()
    if bad is not None:
        lines = text.splitlines()
        lines[len(lines) // 2] = bad
        text = "\n".join(lines) + "\n"
    return text.encode()


def _files() -> dict[str, Any]:
    good_frf = _frf_csv()
    header = good_frf.splitlines()[0]
    first = good_frf.splitlines()[1]
    return {
        "file": b"just a regular file\n",
        "good": _case(),
        "empty": b"",
        "binary": bytes(range(256)) * 4,
        "nul_toml": b"name = \"x\"\x00\n[plant]\n",
        "latin1": "name = \"caf\xe9\"\n".encode("latin-1"),
        "utf16": _CASE1_TEXT.encode("utf-16"),
        "bom": b"\xef\xbb\xbf" + _case(),
        "not_toml": b"[plant\nM = 1\n",
        "array_top": b"plant = [1, 2]\n",
        "deep": b"[" + b".".join([b"a"] * 200) + b"]\nx = 1\n",
        "big": lambda: b"# padding\n" * 4_500_000 + _case(),  # 45 MB, valid at the end
        "big_bad": lambda: b"[plant]\nM = [" + b"1.0, " * 4_000_000 + b"]\n",
        "huge_matrix": ("[plant]\nM = [" + ", ".join(["[" + ", ".join(["1.0"] * 300) + "]"]
                                               * 300) + "]\n").encode(),
        "m_tiny": _case(M="[[1e-300, 0.0], [0.0, 1e-300]]"),
        "m_huge": _case(M="[[1e300, 0.0], [0.0, 1e300]]"),
        "m_denormal": _case(M="[[5e-324, 0.0], [0.0, 5e-324]]"),
        "m_mixed": _case(M="[[1e-300, 0.0], [0.0, 1e300]]"),
        "all_huge": _case(M="[[1e300, 0.0], [0.0, 1e300]]", C="[[1e300, 0.0], [0.0, 1e300]]",
                          K="[[3e300, -2e300], [-2e300, 3e300]]"),
        "all_tiny": _case(M="[[1e-300, 0.0], [0.0, 1e-300]]",
                          C="[[1e-300, 0.0], [0.0, 1e-300]]",
                          K="[[3e-300, -2e-300], [-2e-300, 3e-300]]"),
        "k_huge": _case(K="[[1e300, 0.0], [0.0, 1e300]]"),
        "c_huge": _case(C="[[1e300, 0.0], [0.0, 1e300]]"),
        "b_huge": _case(B="[[1e300], [0.0]]"),
        "b_tiny": _case(B="[[1e-300], [0.0]]"),
        "m_overflow": _case(M="[[1e309, 0.0], [0.0, 1.0]]"),
        "m_singular": _case(M="[[1.0, 1.0], [1.0, 1.0]]"),
        "m_negative": _case(M="[[-1.0, 0.0], [0.0, 1.0]]"),
        "m_ragged": _case(M="[[1.0, 0.0], [0.0]]"),
        "m_strings": _case(M='[["1", "0"], ["0", "1"]]'),
        "m_empty": _case(M="[]"),
        "m_nested": _case(M="[[[1.0]]]"),
        "m_bool": _case(M="[[true, false], [false, true]]"),
        "case_dir": None,  # a folder (made by the runner)
        "frf_good": good_frf,
        "frf_binary": bytes(range(256)) * 8,
        "frf_binary_row": good_frf.replace(first, first[:10] + b"\x00\xff\xfe\x80" + first[10:]),
        "frf_nul": good_frf.replace(b",", b"\x00", 3),
        "frf_header_only": header + b"\n",
        "frf_empty": b"",
        "frf_text": b"hello,world\nfoo,bar\n",
        "frf_nan": _frf_csv(bad="0.3,nan,nan"),
        "frf_inf": _frf_csv(bad="0.3,inf,inf"),
        "frf_short_row": _frf_csv(bad="0.3"),
        "frf_words": _frf_csv(bad="0.3,abc,def"),
        "frf_dup_freq": good_frf + good_frf.splitlines()[-1] + b"\n",
        "frf_neg_freq": _frf_csv(bad="-0.3,1,0"),
        "frf_latin1": good_frf.replace(b"\n", b"\xe9\n", 1),
        "frf_utf16": good_frf.decode().encode("utf-16"),
        "frf_huge_values": _frf_csv(bad="0.3,1e308,1e308"),
        "frf_zero_row": _frf_csv(bad="0.3,0,0"),
        "frf_one_row": header + b"\n" + first + b"\n",
        "frf_semicolon": good_frf.replace(b",", b";"),
        "uff_binary": bytes(range(256)) * 8,
        "uff_text": b"    -1\n    58\nnot a dataset\n    -1\n",
        "case_frf_binary": b'[plant]\nfrf = "frf_binary.csv"\ndelay = 0.0\n'
                           b'[design]\nmove=["1j"]\nto=["-1+1j"]\n',
        "case_frf_missing": b'[plant]\nfrf = "nowhere.csv"\n[design]\nmove=["1j"]\n'
                            b'to=["-1+1j"]\n',
        "case_frf_self": b'[plant]\nfrf = "case_frf_self.toml"\n',
        "case_frf_dir": b'[plant]\nfrf = "."\n',
        "frf_binary.csv": bytes(range(256)) * 8,
    }


FILE_SUFFIX = {"good": ".toml", "empty": ".toml", "binary": ".toml", "nul_toml": ".toml",
               "latin1": ".toml", "utf16": ".toml", "bom": ".toml", "not_toml": ".toml",
               "array_top": ".toml", "deep": ".toml", "big": ".toml", "big_bad": ".toml",
               "huge_matrix": ".toml", "case_frf_binary": ".toml", "case_frf_missing": ".toml",
               "case_frf_self": ".toml", "case_frf_dir": ".toml", "uff_binary": ".uff",
               "uff_text": ".unv", "file": ""}

_CACHE: dict[str, Any] = {}


def file_bytes(name: str) -> bytes | None:
    """The bytes of the file ``{name}`` (``None``: a folder)."""
    if not _CACHE:
        _CACHE.update(_files())
    data = _CACHE[name]
    if callable(data):  # the large files are made when a row asks for them
        data = _CACHE[name] = data()
    return data


def _suffix(name: str) -> str:
    if name in FILE_SUFFIX:
        return FILE_SUFFIX[name]
    if "." in name:
        return ""
    if name.startswith("frf_"):
        return ".csv"
    return ".toml"


# ------------------------------------------------------------------ 1. output paths
# every command with --out / --plot, against every kind of unusable path
_BAD_PATHS = [
    ("regular_file", "{file}"),
    ("under_file", "{file}/sub/x"),
    ("proc", "/proc/receptance-nasty/x"),
    ("proc_self", "/proc/self/status"),
    ("sys", "/sys/receptance-nasty"),
    ("readonly", "{tmp}/ro/x"),
    ("dev_null_dir", "/dev/null/x"),
    ("empty", ""),
    ("long_name", "{tmp}/" + "n" * 300),
    ("dir_as_file", "{tmp}"),
]
_OUT_COMMANDS = [
    ("simulate_out", ["simulate", "case1", "--no-progress", *SHORT, "--out"]),
    ("analyze_plot", ["analyze", "case4", "--plot"]),
    ("sweep_out", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json", "--out"]),
    ("sweep_plot", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json",
                    "--out", "{tmp}/s.csv", "--plot"]),
    ("frf_plot", ["frf", "{frf_good}", "--json", "--plot"]),
    ("export_out", ["export", "case1", "--out"]),
    ("export_json_out", ["export", "case4", "--format", "json", "--out"]),
    ("export_mat_out", ["export", "case4", "--format", "mat", "--out"]),
    ("run_out", ["run", "case1", "--quick", "--out"]),
    ("bode_out", ["bode", "case1", "--points", "50", "--out"]),
]

CLI_ROWS: list[tuple] = []
for _cmd, _argv in _OUT_COMMANDS:
    for _kind, _path in _BAD_PATHS:
        if _kind == "dir_as_file" and _cmd not in ("analyze_plot", "sweep_out"):
            continue  # a folder is what these options want
        if _kind == "empty" and _cmd == "run_out":
            continue  # "" is the current folder: a whole run, not a bad path
        if _kind in ("readonly", "long_name") and _cmd == "run_out":
            continue  # root may write there: a whole run (tests/evals run one)
        CLI_ROWS.append((f"path-{_cmd}-{_kind}", [*_argv, _path]))

# ------------------------------------------------------------------ 2. noise seeds
for _seed in ["-1", "-9223372036854775808", "9223372036854775807", "18446744073709551616",
              "2**32", "1e30", "1.5", "inf", "nan", '"seven"', "true", "[1, 2]", "4294967296",
              "-4294967297", "0"]:
    CLI_ROWS.append((f"seed-{_seed}", ["simulate", "case1", "--json", "--no-progress", *SHORT,
                                       "--set", "simulation.noise.power=1e-6",
                                       "--set", "simulation.noise.sample_time=0.01",
                                       "--set", f"simulation.noise.seed={_seed}"]))
for _seed in ["-1", "-5", "99999999999999999999999", "4294967296", "abc", "1.5", ""]:
    CLI_ROWS.append((f"sweep-seed-{_seed}", ["sweep", "case4", "--random",
                                             "plant.delay=uniform(0.9,1.1)", "--samples", "2",
                                             "--seed", _seed, *SHORT, "--json", "--out",
                                             "{tmp}/s.csv"]))
for _p, _st in [("-1", "0.01"), ("0", "0.01"), ("1e300", "0.01"), ("1e-6", "0"),
                ("1e-6", "-0.01"), ("1e-6", "0.015"), ("1e-6", "1e-300"), ("1e-6", "1e300")]:
    CLI_ROWS.append((f"noise-{_p}-{_st}", ["simulate", "case1", "--json", "--no-progress",
                                           *SHORT, "--set", f"simulation.noise.power={_p}",
                                           "--set", f"simulation.noise.sample_time={_st}"],
                     (0, 1, 2)))

# ------------------------------------------------------------------ 3. ill-scaled models
for _name in ["m_tiny", "m_huge", "m_denormal", "m_mixed", "all_huge", "all_tiny", "k_huge",
              "c_huge", "b_huge", "b_tiny", "m_overflow", "m_singular", "m_negative",
              "m_ragged", "m_strings", "m_empty", "m_nested", "m_bool"]:
    CLI_ROWS.append((f"scale-design-{_name}", ["design", f"{{{_name}}}", "--json"]))
    CLI_ROWS.append((f"scale-simulate-{_name}", ["simulate", f"{{{_name}}}", "--json",
                                                 "--no-progress"], (0, 1, 2)))
for _name in ["m_tiny", "m_huge", "all_huge", "all_tiny", "k_huge"]:
    CLI_ROWS.append((f"scale-analyze-{_name}", ["analyze", f"{{{_name}}}", "--json"]))
    CLI_ROWS.append((f"scale-export-{_name}", ["export", f"{{{_name}}}", "--out", "{tmp}/e"]))
    CLI_ROWS.append((f"scale-sweep-{_name}", ["sweep", f"{{{_name}}}", "--grid",
                                              "plant.delay=0.5", "--json", "--out",
                                              "{tmp}/s.csv", "--evaluator", "theory"]))
for _m in ["[[1e-300]]", "[[1e300, 0], [0, 1e300]]", "[[1e-160, 0], [0, 1e-160]]",
           "[[1e154, 0], [0, 1e154]]"]:
    CLI_ROWS.append((f"scale-set-M-{_m}", ["design", "case1", "--json", "--set",
                                           f"plant.M={_m}"]))

# ------------------------------------------------------------------ 4. memory
for _key, _value in [("plant.delay", "1e9"), ("plant.delay", "1e7"), ("plant.delay", "1e300"),
                     ("simulation.t_final", "1e9"), ("simulation.t_final", "1e300"),
                     ("simulation.step", "1e-9"), ("simulation.step", "1e-300"),
                     ("simulation.t_final", "1e7")]:
    for _cmd in ("simulate", "design", "analyze", "export"):
        if _cmd == "simulate" and (_key, _value) == ("simulation.t_final", "1e7"):
            continue  # 1e9 steps fit in memory: a long run (minutes), not a bad input
        argv = [_cmd, "case1", "--set", f"{_key}={_value}"]
        if _cmd == "simulate":
            argv += ["--json", "--no-progress"]
        if _cmd == "export":
            argv += ["--out", "{tmp}/e"]
        CLI_ROWS.append((f"memory-{_cmd}-{_key}-{_value}", argv, (0, 1, 2)))
for _grid in ["plant.delay=0:1:1000000000000", "plant.delay=0:1:100000000",
              "plant.delay=0:1:-5", "plant.delay=0:1:0", "plant.delay=0:1:1.5"]:
    CLI_ROWS.append((f"memory-grid-{_grid}", ["sweep", "case4", "--grid", _grid, "--json",
                                              *SHORT, "--out", "{tmp}/s.csv"]))
for _samples in ["1000000000000", "100000000", "0", "-1"]:
    CLI_ROWS.append((f"memory-samples-{_samples}", ["sweep", "case4", "--random",
                                                    "plant.delay=uniform(0.9,1.1)",
                                                    "--samples", _samples, "--json", *SHORT,
                                                    "--out", "{tmp}/s.csv"]))
CLI_ROWS.append(("memory-sweep-delay", ["sweep", "case4", "--grid", "plant.delay=1e9",
                                        "--json", "--out", "{tmp}/s.csv"]))
CLI_ROWS.append(("memory-sweep-tfinal", ["sweep", "case4", "--grid",
                                         "simulation.t_final=1e9", "--json", "--out",
                                         "{tmp}/s.csv"]))

# ------------------------------------------------------------------ 5. binary / bad data
for _name in ["frf_binary", "frf_binary_row", "frf_nul", "frf_header_only", "frf_empty",
              "frf_text", "frf_nan", "frf_inf", "frf_short_row", "frf_words", "frf_dup_freq",
              "frf_neg_freq", "frf_latin1", "frf_utf16", "frf_huge_values", "frf_zero_row",
              "frf_one_row", "frf_semicolon", "uff_binary", "uff_text"]:
    CLI_ROWS.append((f"data-frf-{_name}", ["frf", f"{{{_name}}}", "--json"]))
for _n in ["0", "-1", "1000", "99999999999999999999", "abc"]:
    CLI_ROWS.append((f"data-n-modes-{_n}", ["frf", "{frf_good}", "--json", "--n-modes", _n]))
CLI_ROWS += [
    ("data-frf-missing", ["frf", "{tmp}/missing.csv"]),
    ("data-frf-dir", ["frf", "{tmp}"]),
    ("data-frf-dev-null", ["frf", "/dev/null"]),
    ("data-frf-proc", ["frf", "/proc/self/status"]),
    ("data-frf-no-suffix", ["frf", "{file}"]),
    ("data-frf-toml", ["frf", "{good}"]),
    ("data-case-frf-binary", ["design", "{case_frf_binary}", "--json"]),
    ("data-case-frf-missing", ["design", "{case_frf_missing}", "--json"]),
    ("data-case-frf-self", ["design", "{case_frf_self}", "--json"]),
    ("data-case-frf-dir", ["design", "{case_frf_dir}", "--json"]),
    ("data-set-frf-binary", ["design", "case1", "--set", "plant.frf='{frf_binary}'"]),
    ("data-set-frf-proc", ["design", "case1", "--set", "plant.frf='/proc/self/status'"]),
    ("data-set-frf-n-modes", ["design", "case1", "--set", "plant.frf='{frf_good}'", "--set",
                              "plant.frf_n_modes=-1"]),
]

# ------------------------------------------------------------------ 6. schedulers, workers
for _addr in ["nonsense", "tcp://", "tcp://:", "tcp://host:notaport", "tcp://[::1",
              "tcp://127.0.0.1:99999", "tcp://127.0.0.1:-1", "udp://127.0.0.1:8786",
              "://x", "tcp://256.256.256.256:8786", " ", "tcp://127.0.0.1:1",
              "inproc://nothing", "tcp://a b:1", "\x01\x02"]:
    CLI_ROWS.append((f"scheduler-{_addr!r}", ["sweep", "case4", "--grid", "plant.delay=1.0",
                                              *SHORT, "--json", "--out", "{tmp}/s.csv",
                                              "--scheduler", _addr]))
for _opt, _v in [("--workers", "0"), ("--workers", "-1"), ("--workers", "100000"),
                 ("--workers", "x"), ("--dask-local", "0"), ("--dask-local", "-2"),
                 ("--dask-local", "100000")]:
    CLI_ROWS.append((f"workers{_opt}={_v}", ["sweep", "case4", "--grid", "plant.delay=1.0",
                                             *SHORT, "--json", "--out", "{tmp}/s.csv", _opt,
                                             _v]))
CLI_ROWS.append(("scheduler-and-workers", ["sweep", "case4", "--grid", "plant.delay=1.0",
                                           *SHORT, "--json", "--out", "{tmp}/s.csv",
                                           "--workers", "2", "--scheduler", "tcp://x:1"]))

# ------------------------------------------------------------------ 7. messages
# (a built-in case must work: its analyses exit 0)
CLI_ROWS += [
    ("msg-analyze-case1-delayed", ["analyze", "case1", "--loop", "delayed", "--json"], (0,)),
    ("msg-analyze-case1-sampled", ["analyze", "case1", "--loop", "sampled", "--json"], (0,)),
    ("msg-analyze-case2-delayed", ["analyze", "case2", "--loop", "delayed", "--json"], (0,)),
    ("msg-analyze-case3-delayed", ["analyze", "case3", "--loop", "delayed", "--json"], (0,)),
    ("msg-analyze-case4-delayed", ["analyze", "case4", "--loop", "delayed", "--json"], (0,)),
    ("msg-analyze-case4-sampled", ["analyze", "case4", "--loop", "sampled", "--json"], (0,)),
    ("msg-analyze-loop-empty", ["analyze", "case4", "--loop", ""]),
    ("msg-analyze-no-dz", ["analyze", "case4", "--set", "plant.dead_zone.right=[0.0]",
                           "--set", "plant.dead_zone.left=[0.0]", "--json"]),
    ("msg-to-inf", ["design", "case1", "--set", 'design.to=["-inf+1j"]']),
    ("msg-to-nan", ["design", "case1", "--set", 'design.to=["nan"]']),
    ("msg-to-nanj", ["design", "case1", "--set", 'design.to=["1+nanj"]']),
    ("msg-to-infj", ["design", "case1", "--set", 'design.to=["-1+infj"]']),
    ("msg-to-float-inf", ["design", "case1", "--set", "design.to=[-inf]"]),
    ("msg-to-two", ["design", "case1", "--set", 'design.to=["-1+1j", "-2+1j"]']),
    ("msg-to-none", ["design", "case1", "--set", "design.to=[]"]),
    ("msg-to-real", ["design", "case1", "--set", 'design.to=["-1"]']),
    ("msg-to-reals", ["design", "case1", "--set", 'design.to=["-1", "-2"]']),
    ("msg-to-garbage", ["design", "case1", "--set", 'design.to=["minus one"]']),
    ("msg-to-on-pole", ["design", "case1", "--set", 'design.to=["1j"]']),
    ("msg-to-huge", ["design", "case1", "--set", 'design.to=["-1e300+1j"]']),
    ("msg-to-dup", ["design", "case2", "--set", 'design.to=["-1+1j", "-1+1j"]']),
    ("msg-move-none", ["design", "case1", "--set", "design.move=[]"]),
    ("msg-move-nan", ["design", "case1", "--set", 'design.move=["nan"]']),
    ("msg-move-inf", ["design", "case1", "--set", 'design.move=["inf"]']),
    ("msg-move-not-pole", ["design", "case1", "--set", 'design.move=["5j"]']),
    ("msg-move-dup", ["design", "case1", "--set", 'design.move=["1j", "1j"]']),
    ("msg-move-conj", ["design", "case1", "--set", 'design.move=["-1j"]']),
    ("msg-full-no-poles", ["design", "case1", "--set", 'design.method="full"']),
    ("msg-full-wrong-count", ["design", "case1", "--set", 'design.method="full"', "--set",
                              'design.poles=["-1+1j"]']),
    ("msg-full-nan", ["design", "case1", "--set", 'design.method="full"', "--set",
                      'design.poles=["nan", "-1", "-2", "-3"]']),
    ("msg-full-sampled", ["design", "case1", "--set", 'design.method="full"', "--set",
                          'design.poles=["-1+1j", "-1-1j", "-2", "-3"]', "--set",
                          'design.domain="sampled"', "--set", "design.Ts=0.1"]),
    ("msg-given-no-F", ["design", "case1", "--set", 'design.method="given"']),
    ("msg-given-shape", ["design", "case1", "--set", 'design.method="given"', "--set",
                         "design.F=[[1.0]]", "--set", "design.G=[[1.0]]"]),
    ("msg-given-ok", ["design", "case1", "--json", "--set", 'design.method="given"', "--set",
                      "design.F=[[0.0, 0.0]]", "--set", "design.G=[[0.0, 0.0]]"]),
    ("msg-given-nan", ["design", "case1", "--set", 'design.method="given"', "--set",
                       "design.F=[[nan, 0.0]]", "--set", "design.G=[[0.0, 0.0]]"]),
    ("msg-sampled-no-Ts", ["design", "case1", "--set", 'design.domain="sampled"']),
    ("msg-sampled-neg-Ts", ["design", "case1", "--set", 'design.domain="sampled"', "--set",
                            "design.Ts=-0.1"]),
    ("msg-sampled-zero-Ts", ["design", "case1", "--set", 'design.domain="sampled"', "--set",
                             "design.Ts=0"]),
    ("msg-sampled-huge-Ts", ["design", "case1", "--set", 'design.domain="sampled"', "--set",
                             "design.Ts=1e300"]),
    ("msg-alpha-shape", ["design", "case1", "--set", "design.alpha=[[1.0, 2.0, 3.0]]"]),
    ("msg-alpha-zero", ["design", "case1", "--set", "design.alpha=[[0.0]]"]),
    ("msg-delay-aware-huge", ["design", "case1", "--set", "design.delay_aware=true", "--set",
                              "plant.delay=1e6"]),
    ("msg-predictor-cont-no-tau-f", ["design", "case1", "--set", "predictor.tau_f=0"]),
    ("msg-predictor-neg-tau-f", ["design", "case1", "--set", "predictor.tau_f=-1"]),
    ("msg-predictor-res-empty", ["design", "case1", "--set", "predictor.resonances=[]"]),
    ("msg-predictor-res-neg", ["design", "case1", "--set", "predictor.resonances=[-1.0]"]),
    ("msg-predictor-res-zero", ["design", "case1", "--set", "predictor.resonances=[0.0]"]),
    ("msg-predictor-disc-a-1", ["design", "case4", "--set", "predictor.a=1.0"]),
    ("msg-predictor-disc-a-neg", ["design", "case4", "--set", "predictor.a=-2.0"]),
    ("msg-predictor-disc-Ts", ["design", "case4", "--set", "predictor.Ts=0.03"]),
    ("msg-predictor-disc-Ts0", ["design", "case4", "--set", "predictor.Ts=0"]),
    ("msg-uio-Ts-bad", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                        "compensation.Ts=0.033"]),
    ("msg-uio-gain-neg", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                          "compensation.gain_right=[-1.0]"]),
    ("msg-uio-gain-len", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                          "compensation.gain_right=[1.0, 2.0]"]),
    ("msg-uio-beta-0", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                        "compensation.beta=0"]),
    ("msg-excitation", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                        "compensation.excitation.amplitude=-1", "--set",
                        "compensation.excitation.frequency=0"]),
    ("msg-quantity", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                      "simulation.quantity=1"]),
    ("msg-tfinal-not-multiple", ["simulate", "case1", "--json", "--no-progress", "--set",
                                 "simulation.t_final=1.005"]),
    ("msg-tfinal-short", ["simulate", "case1", "--json", "--no-progress", "--set",
                          "simulation.t_final=0.001"]),
    ("msg-tfinal-zero", ["simulate", "case1", "--json", "--no-progress", "--set",
                         "simulation.t_final=0"]),
    ("msg-tfinal-neg", ["simulate", "case1", "--json", "--no-progress", "--set",
                        "simulation.t_final=-1"]),
    ("msg-step-zero", ["simulate", "case1", "--json", "--no-progress", "--set",
                       "simulation.step=0"]),
    ("msg-step-neg", ["simulate", "case1", "--json", "--no-progress", "--set",
                      "simulation.step=-0.01"]),
    ("msg-step-big", ["simulate", "case1", "--json", "--no-progress", "--set",
                      "simulation.step=10"]),
    ("msg-x0-len", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                    "simulation.x0=[1.0]"]),
    ("msg-x0-huge", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                     "simulation.x0=[1e300, 1e300]"], (0, 1)),
    ("msg-x0-tiny", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                     "simulation.x0=[1e-320, 0.0]"], (0, 1)),
    ("msg-delay-neg", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                       "plant.delay=-1"]),
    ("msg-delay-not-multiple", ["simulate", "case1", *SHORT, "--json", "--no-progress",
                                "--set", "plant.delay=0.123456"], (0, 1)),
    ("msg-alpha-tau-neg", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                           "simulation.model_error.alpha_tau=-2"]),
    ("msg-alpha-M-neg", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                         "simulation.model_error.alpha_M=-1"]),
    ("msg-alpha-M-huge", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                          "simulation.model_error.alpha_M=1e300"], (0, 1, 2)),
    ("msg-dz-neg", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                    "plant.dead_zone.right=[-1.0]"]),
    ("msg-dz-len", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                    "plant.dead_zone.right=[1.0, 2.0]"]),
    ("msg-dz-huge", ["simulate", "case1", *SHORT, "--json", "--no-progress", "--set",
                     "plant.dead_zone.right=[1e300]"], (0, 1)),
    ("msg-engine-bad", ["simulate", "case1", *SHORT, "--engine", "turbo"]),
    ("msg-engine-empty", ["simulate", "case1", *SHORT, "--engine", ""]),
    ("msg-evaluator-bad", ["sweep", "case4", "--grid", "plant.delay=1.0", "--json",
                           "--out", "{tmp}/s.csv", "--evaluator", "magic"]),
    ("msg-theory-dead-zone", ["sweep", "case1", "--grid", "plant.delay=1.0", "--json",
                              "--out", "{tmp}/s.csv", "--evaluator", "theory"]),
    ("msg-theory-bad-key", ["sweep", "case4", "--grid", "plant.M=[[1.0]]", "--json",
                            "--out", "{tmp}/s.csv", "--evaluator", "theory"]),
    ("msg-export-format", ["export", "case1", "--format", "rust", "--out", "{tmp}/e"]),
    ("msg-export-precision", ["export", "case1", "--precision", "half", "--out", "{tmp}/e"]),
    ("msg-export-precision-json", ["export", "case1", "--format", "json", "--precision",
                                   "float", "--out", "{tmp}/e"]),
    ("msg-export-name-slash", ["export", "case1", "--name", "../evil", "--out", "{tmp}/e"]),
    ("msg-export-name-empty", ["export", "case1", "--name", "", "--out", "{tmp}/e"]),
    ("msg-export-name-digit", ["export", "case1", "--name", "1abc", "--out", "{tmp}/e"]),
    ("msg-export-name-keyword", ["export", "case1", "--name", "int", "--out", "{tmp}/e"]),
    ("msg-export-name-space", ["export", "case1", "--name", "a b", "--out", "{tmp}/e"]),
    ("msg-export-name-unicode", ["export", "case1", "--name", "\u00e9t\u00e9", "--out",
                                 "{tmp}/e"]),
    ("msg-export-name-long", ["export", "case1", "--name", "x" * 300, "--out", "{tmp}/e"]),
    ("msg-export-given", ["export", "case1", "--out", "{tmp}/e", "--set",
                          'design.method="given"', "--set", "design.F=[[0.0, 0.0]]",
                          "--set", "design.G=[[0.0, 0.0]]"]),
    ("msg-export-no-predictor", ["export", "case1", "--out", "{tmp}/e", "--set",
                                 'predictor.kind="none"']),
    ("msg-export-no-comp", ["export", "case1", "--format", "json", "--out", "{tmp}/e",
                            "--set", 'compensation.kind="none"']),
    ("msg-run-unknown", ["run", "nosuchcase", "--out", "{tmp}/r"]),
    ("msg-run-bad-set", ["run", "case1", "--quick", "--out", "{tmp}/r", "--set",
                         "plant.nosuch=1"]),
    ("msg-run-bad-case-file", ["run", "{binary}", "--quick", "--out", "{tmp}/r"]),
    ("msg-unknown-command", ["bogus"]),
    ("msg-unknown-option", ["design", "case1", "--bogus"]),
    ("msg-missing-arg", ["design"]),
    ("msg-option-no-value", ["simulate", "case1", "--out"]),
    ("msg-help", ["--help"]),
    ("msg-design-help", ["design", "--help"]),
    ("msg-no-args", [], (0, 2)),
    ("msg-cases", ["cases"]),
    ("msg-show-extra-arg", ["show", "case1", "case2"]),
]

# ------------------------------------------------------------------ 8. case files
for _name in ["empty", "binary", "nul_toml", "latin1", "utf16", "bom", "not_toml", "array_top",
              "deep", "big", "big_bad", "huge_matrix", "good", "file", "case_dir"]:
    CLI_ROWS.append((f"casefile-design-{_name}", ["design", f"{{{_name}}}", "--json"]))
for _name in ["binary", "utf16", "big", "empty"]:
    for _cmd in ("show", "simulate", "analyze", "export", "sweep"):
        extra = {"simulate": ["--json", "--no-progress"], "analyze": ["--json"],
                 "export": ["--out", "{tmp}/e"],
                 "sweep": ["--grid", "plant.delay=1.0", "--out", "{tmp}/s.csv", "--json"],
                 "show": []}[_cmd]
        CLI_ROWS.append((f"casefile-{_cmd}-{_name}", [_cmd, f"{{{_name}}}", *extra]))
for _spec in ["/dev/null", "/proc/self/status", "/proc/self/mem", "/", "-", "case5", "CASE1",
              " case1", "case1 ", "", ".", "..", "~", "/etc/shadow", "x" * 5000,
              "case1.toml", "/dev/zero"]:
    CLI_ROWS.append((f"casespec-{_spec[:20]!r}", ["design", _spec, "--json"]))

# ------------------------------------------------------------------ 9. overrides
for _item in ["plant.delay", "=1", "plant.delay=", ".delay=1", "plant..delay=1", "plant.=1",
              "plant.delay=1\nnosuch=2", "plant.delay=1\x00", "plant.delay==1",
              "plant.delay=[1", "plant.delay={a=1}", "plant.delay=1979-05-27",
              "plant.delay=0x10", "plant.delay=1_000", "plant.delay=+inf", "plant.delay=-0.0",
              "plant.delay=1e400", "plant.delay=1.797693134862316e+306", "plant.delay='5'", 'plant.delay="5"', "plant.delay=true",
              "plant.delay.x=1", "plant=1", "plant={}", "design=[]", "nosuch.key=1",
              "plant.M=[[1,0],[0,1]]", "plant.M=[[1,0],[0,1]", "plant.M=[]",
              "plant.M=[[1e-300]]", "plant.B=[[1e300],[0]]", "plant.B=[[0],[0]]",
              "plant.B=[[1,0],[0,1]]", "plant.dead_zone=1", "plant.dead_zone.right=[nan]",
              "plant.dead_zone.mid=[1]", "simulation.noise.seed=-1", "name=1", "name=''",
              "description=" + "d" * 10000, "\u00e9=1", "plant.\u00e9=1", "plant.delay=\u0661",
              "simulation.x0=" + "[" + ",".join(["1.0"] * 100000) + "]", "design.to=" + "[" +
              ",".join(['"-1+1j"'] * 1000) + "]", "plant.units=1", "plant.dof_units=[]",
              "plant.dof_units=['a','b','c']", "plant.input_units=['a','b']",
              "design.method='Partial'", "design.method=''", "predictor.kind='fsp'",
              "compensation.kind='UIO'", "design.domain='discrete'"]:
    CLI_ROWS.append((f"set-{_item[:40]!r}", ["design", "case1", "--json", "--set", _item]))
for _g in ["plant.delay", "plant.delay=", "plant.delay=1:2", "plant.delay=a:b:3",
           "plant.delay=1:2:3:4", "plant.delay=nan:1:3", "plant.delay=1,,2", "=1,2",
           "nosuch.key=1,2", "plant.delay=1,2\n3", "plant.delay=-1", "plant.M=1,2",
           "simulation.step=0.03", "plant.delay=inf", "design.method=partial,full"]:
    CLI_ROWS.append((f"grid-{_g!r}", ["sweep", "case4", "--grid", _g, *SHORT, "--json",
                                      "--out", "{tmp}/s.csv"]))
for _r in ["plant.delay=uniform(1)", "plant.delay=uniform(2,1)", "plant.delay=normal(0,-1)",
           "plant.delay=choice()", "plant.delay=gauss(0,1)", "plant.delay=uniform(a,b)",
           "plant.delay=uniform(0,inf)", "plant.delay=uniform(nan,1)", "plant.delay",
           "plant.delay=uniform(0,1", "nosuch=uniform(0,1)", "plant.delay=normal(-5,1)"]:
    CLI_ROWS.append((f"random-{_r!r}", ["sweep", "case4", "--random", _r, "--samples", "2",
                                        *SHORT, "--json", "--out", "{tmp}/s.csv"]))
CLI_ROWS += [
    ("sweep-resume-missing", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json",
                              "--out", "{tmp}/none.csv", "--resume"]),
    ("sweep-resume-binary", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json",
                             "--out", "{binary}", "--resume"]),
    ("sweep-resume-frf", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json",
                          "--out", "{frf_good}", "--resume"]),
    ("sweep-out-existing", ["sweep", "case4", "--grid", "plant.delay=1.0", *SHORT, "--json",
                            "--out", "{frf_good}"]),
    ("sweep-no-spec", ["sweep", "case4", *SHORT, "--json", "--out", "{tmp}/s.csv"]),
    ("sweep-samples-no-random", ["sweep", "case4", "--samples", "3", *SHORT, "--json",
                                 "--out", "{tmp}/s.csv"]),
    ("sweep-grid-and-random-same", ["sweep", "case4", "--grid", "plant.delay=1.0",
                                    "--random", "plant.delay=uniform(0.9,1.1)", "--samples",
                                    "2", *SHORT, "--json", "--out", "{tmp}/s.csv"]),
]

# ------------------------------------------------------------------ 10. the Python API
API_ROWS: list[tuple[str, str]] = [
    ("sos-M-str", "rc.SecondOrderSystem('a', 'b', 'c', 'd')"),
    ("sos-M-none", "rc.SecondOrderSystem(None, None, None, None)"),
    ("sos-M-dict", "rc.SecondOrderSystem({}, {}, {}, {})"),
    ("sos-M-object", "rc.SecondOrderSystem(object(), np.eye(2), np.eye(2), np.ones((2, 1)))"),
    ("sos-M-complex", "rc.SecondOrderSystem(np.eye(2) * 1j, np.eye(2), np.eye(2), np.ones((2, 1)))"),
    ("sos-M-3d", "rc.SecondOrderSystem(np.ones((2, 2, 2)), np.eye(2), np.eye(2), np.ones((2, 1)))"),
    ("sos-M-tiny", "rc.SecondOrderSystem(1e-300 * np.eye(2), np.eye(2), np.eye(2), np.ones((2, 1))).poles"),
    ("sos-M-huge", "rc.SecondOrderSystem(1e300 * np.eye(2), np.eye(2), np.eye(2), np.ones((2, 1))).poles"),
    ("sos-M-nan", "rc.SecondOrderSystem(np.full((2, 2), np.nan), np.eye(2), np.eye(2), np.ones((2, 1)))"),
    ("sos-B-shape", "rc.SecondOrderSystem(np.eye(2), np.eye(2), np.eye(2), np.ones((3, 1)))"),
    ("sos-H-pole", "sys1.receptance(1j)"),
    ("sos-H-str", "sys1.receptance('x')"),
    ("sos-H-nan", "sys1.receptance(np.nan)"),
    ("sos-H-none", "sys1.receptance(None)"),
    ("sos-zoh-neg", "sys1.zoh(-0.1)"),
    ("sos-zoh-zero", "sys1.zoh(0.0)"),
    ("sos-zoh-str", "sys1.zoh('0.1')"),
    ("sos-zoh-huge", "sys1.zoh(1e300)"),
    ("sos-with-changes-bad", "sys1.with_changes(alpha_M=-2.0)"),
    ("sos-with-changes-nan", "sys1.with_changes(alpha_M=float('nan'))"),
    ("pa-delay-neg", "rc.partial_assignment(sys1, [1j], [-1 + 1j], delay=-1)"),
    ("pa-move-nan", "rc.partial_assignment(sys1, [np.nan], [-1 + 1j])"),
    ("pa-to-inf", "rc.partial_assignment(sys1, [1j], [complex('-inf+1j')])"),
    ("pa-to-str", "rc.partial_assignment(sys1, [1j], ['x'])"),
    ("pa-to-none", "rc.partial_assignment(sys1, [1j], None)"),
    ("pa-move-none", "rc.partial_assignment(sys1, None, [-1 + 1j])"),
    ("pa-system-none", "rc.partial_assignment(None, [1j], [-1 + 1j])"),
    ("pa-system-str", "rc.partial_assignment('sys', [1j], [-1 + 1j])"),
    ("pa-to-count", "rc.partial_assignment(sys1, [1j], [-1 + 1j, -2 + 1j])"),
    ("pa-domain-bad", "rc.partial_assignment(sys1, [1j], [-1 + 1j], domain='z')"),
    ("pa-sampled-no-Ts", "rc.partial_assignment(sys1, [1j], [-1 + 1j], domain='sampled')"),
    ("pa-sampled-neg-Ts", "rc.partial_assignment(sys1, [1j], [-1 + 1j], domain='sampled', Ts=-1)"),
    ("pa-alpha-shape", "rc.partial_assignment(sys1, [1j], [-1 + 1j], alpha=np.ones((3, 3)))"),
    ("pa-alpha-str", "rc.partial_assignment(sys1, [1j], [-1 + 1j], alpha='a')"),
    ("pa-2d-move", "rc.partial_assignment(sys1, [[1j]], [[-1 + 1j]])"),
    ("fa-count", "rc.full_assignment(sys1, [-1 + 1j])"),
    ("fa-nan", "rc.full_assignment(sys1, [np.nan, -1, -2, -3])"),
    ("fa-str", "rc.full_assignment(sys1, 'poles')"),
    ("fa-system-none", "rc.full_assignment(None, [-1, -2, -3, -4])"),
    ("fa-delay-neg", "rc.full_assignment(sys1, [-1, -2, -3, -4], delay=-1)"),
    ("clp-shape", "rc.closed_loop_poles(sys1, np.ones((3, 3)), np.ones((3, 3)))"),
    ("clp-none", "rc.closed_loop_poles(sys1, None, None)"),
    ("clp-str", "rc.closed_loop_poles(sys1, 'F', 'G')"),
    ("dlr-neg", "rc.delayed_loop_roots(sys1, np.zeros((1, 2)), np.zeros((1, 2)), -1.0)"),
    ("dlr-nan", "rc.delayed_loop_roots(sys1, np.zeros((1, 2)), np.zeros((1, 2)), np.nan)"),
    ("dlr-count", "rc.delayed_loop_roots(sys1, np.zeros((1, 2)), np.zeros((1, 2)), 1.0, count=-1)"),
    ("dlr-shape", "rc.delayed_loop_roots(sys1, np.zeros((2, 2)), np.zeros((1, 2)), 1.0)"),
    ("scp-neg-Ts", "rc.sampled_closed_loop_poles(sys1, np.zeros((1, 2)), np.zeros((1, 2)), -0.1)"),
    ("scp-shape", "rc.sampled_closed_loop_poles(sys1, np.zeros((3, 2)), np.zeros((1, 2)), 0.1)"),
    ("dcf-neg", "rc.design_continuous_filter(-1.0, 0.5, [1.0])"),
    ("dcf-tau-f-0", "rc.design_continuous_filter(5.0, 0.0, [1.0])"),
    ("dcf-res-str", "rc.design_continuous_filter(5.0, 0.5, 'x')"),
    ("dcf-res-nan", "rc.design_continuous_filter(5.0, 0.5, [np.nan])"),
    ("dcf-none", "rc.design_continuous_filter(None, None, None)"),
    ("ddf-a", "rc.design_discrete_filter([1.0], 3, 2.0, Ts=0.1)"),
    ("ddf-steps-neg", "rc.design_discrete_filter([1.0], -3, 0.5, Ts=0.1)"),
    ("ddf-none", "rc.design_discrete_filter(None, None, None, Ts=None)"),
    ("ptc-neg", "rc.poles_to_cancel(sys1, -0.1)"),
    ("ptc-str", "rc.poles_to_cancel('sys', 0.1)"),
    ("dz-neg", "rc.dead_zone([1.0], [-1.0], [1.0])"),
    ("dz-str", "rc.dead_zone('x', [1.0], [1.0])"),
    ("dz-shape", "rc.dead_zone([1.0, 2.0], [1.0], [1.0])"),
    ("dzc-neg", "rc.DeadZone([-1.0], [1.0])"),
    ("dzc-nan", "rc.DeadZone([np.nan], [1.0])"),
    ("dzc-str", "rc.DeadZone('a', 'b')"),
    ("df-neg", "rc.describing_function(-1.0, 1.0, 1.0)"),
    ("df-str", "rc.describing_function('a', 1.0, 1.0)"),
    ("df-nan", "rc.describing_function(np.nan, 1.0, 1.0)"),
    ("si-neg", "rc.smooth_inverse([1.0], [-1.0], [1.0], 1e6)"),
    ("ei-str", "rc.exact_inverse('v', [1.0], [1.0])"),
    ("sgc-neg", "rc.small_gain_check(-1.0, 0.1, 50)"),
    ("sgc-Ts0", "rc.small_gain_check(0.1, 0.0, 50)"),
    ("sgc-str", "rc.small_gain_check('g', 0.1, 50)"),
    ("sgc-d-neg", "rc.small_gain_check(0.1, 0.1, -5)"),
    ("uio-bad", "rc.UIOEstimator.from_system(sys1, -1.0, 0.1, [0.1], [0.1], [0.0], [0.0])"),
    ("uio-Ts0", "rc.UIOEstimator.from_system(sys1, 1.0, 0.0, [0.1], [0.1], [0.0], [0.0])"),
    ("uio-str", "rc.UIOEstimator.from_system('sys', 1.0, 0.1, [0.1], [0.1], [0.0], [0.0])"),
    ("ref15-neg", "rc.Reference15Estimator(-0.1, [0.1], [0.1], [0.0], [0.0])"),
    ("fbp-neg", "rc.FixedBreakPoints([-1.0], [1.0])"),
    ("sq-neg", "rc.SquareWave(-1.0, 1.0)"),
    ("noise-neg", "rc.NoiseSpec(-1.0, 0.01)"),
    ("noise-seed-neg", "rc.NoiseSpec(1e-6, 0.01, seed=-1)"),
    ("noise-seed-huge", "rc.NoiseSpec(1e-6, 0.01, seed=2**70)"),
    ("noise-seed-str", "rc.NoiseSpec(1e-6, 0.01, seed='x')"),
    ("noise-seed-float", "rc.NoiseSpec(1e-6, 0.01, seed=1.5)"),
    ("tp-neg-delay", "rc.TruePlant(sys1, -1.0)"),
    ("tp-nan-delay", "rc.TruePlant(sys1, np.nan)"),
    ("tp-str", "rc.TruePlant('sys', 1.0)"),
    ("tp-dz-shape", "rc.TruePlant(sys1, 1.0, [1.0, 2.0], [1.0])"),
    ("dl-neg", "rc.DelayLine(-1, 2)"),
    ("dl-str", "rc.DelayLine('a', 2)"),
    ("disc-neg", "rc.discretize(np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((2, 1)), -0.1)"),
    ("disc-shape", "rc.discretize(np.eye(2), np.ones((3, 1)), np.eye(2), np.zeros((2, 1)), 0.1)"),
    ("disc-method", "rc.discretize(np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((2, 1)), 0.1, 'tustin?')"),
    ("sim-tfinal-round", "rc.simulate_case(case1.with_changes({'simulation.t_final': 1.005}))"),
    ("sim-api-tfinal-round", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1.005, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-tfinal-short", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=0.001, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-h-neg", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1.0, h=-0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-x0-str", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1.0, h=0.01, x0='x', xdot0=[0.0, 0.0])"),
    ("sim-api-x0-len", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1.0, h=0.01, x0=[1.0], xdot0=[0.0, 0.0])"),
    ("sim-api-controller-none", "rc.simulate(rc.TruePlant(sys1, 0.0), None, t_final=1.0, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-plant-none", "rc.simulate(None, None, t_final=1.0, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-memory", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1e9, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])"),
    ("sim-api-engine", "rc.simulate(rc.TruePlant(sys1, 0.0), rc.build_controller(case1.with_changes({'plant.delay': 0.0, 'predictor.kind': 'none'})), t_final=1.0, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0], engine='gpu')"),
    ("ctrl-none", "rc.Controller(None, None, 0.1)"),
    ("ctrl-str", "rc.Controller('F', 'G', 0.1)"),
    ("ctrl-shape", "rc.Controller(np.ones((3, 3)), np.ones((2, 2)), 0.1)"),
    ("build-controller-str", "rc.build_controller('case1')"),
    ("build-plant-none", "rc.build_plant(None)"),
    ("design-case-str", "rc.design_case(42)"),
    ("design-gains-none", "rc.design_gains(None)"),
    ("load-case-int", "rc.load_case(42)"),
    ("load-case-none", "rc.load_case(None)"),
    ("load-case-overrides-str", "rc.load_case('case1', 'plant.delay=1')"),
    ("load-case-overrides-int", "rc.load_case('case1', [1])"),
    ("with-changes-bad", "case1.with_changes({'plant.delay': 'x'})"),
    ("with-changes-key", "case1.with_changes({'nosuch': 1})"),
    ("with-changes-obj", "case1.with_changes({'plant.delay': object()})"),
    ("case-with-changes-table", "case1.with_changes({'plant': 1})"),
    ("identify-none", "rc.identify(None)"),
    ("identify-str", "rc.identify('data')"),
    ("read-frf-none", "rc.read_frf(None)"),
    ("read-frf-int", "rc.read_frf(42)"),
    ("read-frf-missing", "rc.read_frf('/nonexistent.csv')"),
    ("read-frf-dir", "rc.read_frf('/')"),
    ("synthetic-neg", "rc.synthetic_frf(sys1, 1.0, 0.1, 0.01)"),
    ("synthetic-step0", "rc.synthetic_frf(sys1, 0.1, 1.0, 0.0)"),
    ("synthetic-str", "rc.synthetic_frf('sys', 0.1, 1.0, 0.01)"),
    ("sweep-api-bad", "rc.run_sweep(case1, grid='plant.delay=1', out=None)"),
    ("sweep-api-grid-dict", "rc.run_sweep(case1, grid={'plant.delay': 'x'}, out=None)"),
    ("sweep-api-case-none", "rc.run_sweep(None, grid=['plant.delay=1'], out=None)"),
    ("get-study-bad", "rc.get_study('case1', 'nosuch')"),
    ("get-study-none", "rc.get_study(None, None)"),
    ("list-studies-bad", "rc.list_studies('nosuch')"),
    ("summary-bad", "rc.case_summary('nosuch')"),
    ("summary-int", "rc.case_summary(42)"),
    ("printed-bad", "rc.compare_printed('nosuch')"),
    ("analyze-case-bad", "rc.analyze_case(case1, 'bogus')"),
    ("analyze-case-str", "rc.analyze_case('case1', 'delay-free')"),
    ("alc-str", "rc.analyze_limit_cycles('sys', 'F', 'G', [1.0])"),
    ("run-cases-bad", "rc.run_cases(['nosuch'], '/proc/receptance-nasty')"),
    ("run-cases-str", "rc.run_cases(42, '/tmp')"),
]
