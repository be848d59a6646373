"""The nasty table (tests/robustness/nasty.py): every row keeps the CLI's contract.

The whole table is an eval (a few minutes); :data:`FAST` rows, one or two per category,
run in the inner loop.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import receptance as rc
from receptance.errors import ReceptanceError
from tests.robustness import nasty
from tests.robustness.harness import contract_violation, run_cli

FAST = {
    "path-simulate_out-under_file", "path-export_out-proc", "path-analyze_plot-dir_as_file",
    "seed-18446744073709551616", "scale-design-m_tiny", "memory-simulate-plant.delay-1e9",
    "memory-grid-plant.delay=0:1:1000000000000", "data-frf-frf_binary_row",
    "scheduler-'tcp://host:notaport'", "msg-to-inf", "casefile-design-binary",
    "set-'plant.delay=1\\nnosuch=2'",
}

_WORD = re.compile(r"\{(\w[\w.]*)\}")


def materialise(word: str, tmp: Path) -> str:
    """A row's word with ``{tmp}`` and ``{NAME}`` replaced by real paths."""

    def sub(m: re.Match) -> str:
        name = m.group(1)
        if name == "tmp":
            return str(tmp)
        data = nasty.file_bytes(name)
        path = tmp / (name + nasty._suffix(name))
        if data is None:
            path.mkdir(exist_ok=True)
        elif not path.exists():
            path.write_bytes(data)
        return str(path)

    return _WORD.sub(sub, word)


def _setup(tmp: Path) -> None:
    (tmp / "ro").mkdir()
    os.chmod(tmp / "ro", 0o555)
    # FRF files a case names by a relative path
    (tmp / "frf_binary.csv").write_bytes(nasty.file_bytes("frf_binary.csv"))


def _rows(rows):
    for row in rows:
        marks = () if row[0] in FAST else (pytest.mark.evals,)
        yield pytest.param(row, id=row[0], marks=marks)


@pytest.mark.parametrize("row", list(_rows(nasty.CLI_ROWS)))
def test_cli_row(row, tmp_path, monkeypatch):
    name, argv, *allow = row
    monkeypatch.chdir(tmp_path)
    _setup(tmp_path)
    words = [materialise(w, tmp_path) for w in argv]
    outcome = run_cli(words, limit=120.0)  # a hang, not a loaded machine (2 cores, 8 users)
    problem = contract_violation(words, outcome, *(allow or [(0, 2)]))
    assert problem is None, problem


@pytest.mark.parametrize("row", list(_rows(nasty.API_ROWS)))
def test_api_row(row, sys1):
    name, expr = row
    case1 = rc.load_case("case1").with_changes({"simulation.t_final": 1.0})
    try:
        eval(expr, {"np": np, "rc": rc, "sys1": sys1, "case1": case1})
    except ReceptanceError as exc:
        assert str(exc) and "\n" not in str(exc).strip(), repr(exc)
