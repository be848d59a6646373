"""Generated inputs (hypothesis): case files, ``--set`` overrides and FRF files.

Every run keeps the CLI's contract (:func:`tests.robustness.harness.contract_violation`):
exit 0 with a valid (strict JSON) result, or exit 2 and one ``error:`` line; never an
internal error, a traceback or a hang. The inner loop draws a few examples of each; the
``evals`` tier many more.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from receptance.studies.cases import SCHEMA
from tests.robustness.harness import contract_violation, run_cli

# the keys of the schema, dotted (``plant.delay``, ``simulation.noise.seed``, ...)
KEYS = sorted(f"{sec}.{k}" if sec else k for sec, keys in SCHEMA.items() for k in keys)

_BASE = {
    "plant": {"M": [[1.0, 0.0], [0.0, 1.0]], "C": [[1.0, -1.0], [-1.0, 1.0]],
              "K": [[3.0, -2.0], [-2.0, 3.0]], "B": [[1.0], [0.0]], "delay": 0.5},
    "design": {"method": "partial", "move": ["1j"], "to": ["-1+1j"]},
    "simulation": {"t_final": 1.0, "step": 0.01, "x0": [1.0, 0.0]},
}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(v)  # pragma: no cover


def _toml(doc: dict) -> str:
    lines = []
    for section, keys in doc.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in keys.items()]
    return "\n".join(lines) + "\n"


_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10, max_value=10),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=12),
)
_values = st.one_of(
    _scalars,
    st.lists(_scalars, max_size=4),
    st.lists(st.lists(st.floats(min_value=-1e3, max_value=1e3), min_size=1, max_size=3),
             min_size=1, max_size=3),
)
# a field of the base case changed (or a new key of the schema's sections added)
_edit = st.tuples(st.sampled_from([k for k in KEYS if "." in k]), _values)

_FAST = settings(max_examples=8, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow])
_MANY = settings(max_examples=300, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.too_slow])


def _keeps_contract(argv: list[str]) -> None:
    outcome = run_cli(argv, limit=60.0)
    problem = contract_violation(argv, outcome, (0, 1, 2) if argv[0] == "simulate" else (0, 2))
    assert problem is None, f"receptance {' '.join(argv)[:300]}: {problem}"


def _case_file(edits) -> str:
    doc = json.loads(json.dumps(_BASE))
    for key, value in edits:
        section, _, name = key.rpartition(".")
        top, _, sub = section.partition(".")
        if sub:  # a subtable, e.g. simulation.noise: keep the document a plain two-level TOML
            doc.setdefault(top, {})[f"{sub}.{name}"] = value
        else:
            doc.setdefault(top, {})[name] = value
    return _toml(doc)


def _design_case_file(edits) -> None:
    with tempfile.TemporaryDirectory(prefix="receptance-gen-") as folder:
        path = Path(folder) / "case.toml"
        path.write_text(_case_file(edits), encoding="utf-8", errors="surrogatepass")
        _keeps_contract(["design", str(path), "--json"])


def _set_override(key, value) -> None:
    _keeps_contract(["design", "case1", "--json", "--set", f"{key}={_toml_value(value)}"])


def _frf_text(rows) -> str:
    return "freq,H1_1\n" + "\n".join(f"{f!r},{a!r}{b:+}j" for f, a, b in rows) + "\n"


_rows = st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True),
                           st.floats(allow_nan=True, allow_infinity=True),
                           st.floats(allow_nan=True, allow_infinity=True)),
                 min_size=0, max_size=40)
_frf_bytes = st.one_of(st.binary(max_size=400),
                       _rows.map(lambda r: _frf_text(r).encode()),
                       st.text(max_size=300).map(lambda t: ("freq,H1_1\n" + t).encode(
                           "utf-8", "surrogatepass")))


def _frf_file(data: bytes) -> None:
    with tempfile.TemporaryDirectory(prefix="receptance-gen-") as folder:
        path = Path(folder) / "h.csv"
        path.write_bytes(data)
        _keeps_contract(["frf", str(path), "--json"])


@pytest.mark.parametrize("config", [
    pytest.param(_FAST, id="fast"), pytest.param(_MANY, id="many", marks=pytest.mark.evals)])
def test_generated_case_files(config):
    config(given(st.lists(_edit, min_size=1, max_size=3))(_design_case_file))()


@pytest.mark.parametrize("config", [
    pytest.param(_FAST, id="fast"), pytest.param(_MANY, id="many", marks=pytest.mark.evals)])
def test_generated_set_overrides(config):
    config(given(st.sampled_from(KEYS), _values)(_set_override))()


@pytest.mark.parametrize("config", [
    pytest.param(_FAST, id="fast"), pytest.param(_MANY, id="many", marks=pytest.mark.evals)])
def test_generated_frf_files(config):
    config(given(_frf_bytes)(_frf_file))()
