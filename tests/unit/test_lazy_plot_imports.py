"""The results' ``.plot()`` / ``.to_pandas()`` import matplotlib, pandas and xarray lazily.

The layers contract allows exactly the upward imports in its ``ignore_imports``; each of them
must sit inside a function (a method), never at module level, and importing a lower floor
must load none of the drawing or table libraries.
"""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys

from tests.unit.test_layers import _allowed_upward_imports

LOWER = ("receptance.simulation.result", "receptance.control.nonlinear.limit_cycles",
         "receptance.studies.sweep.run", "receptance.models.frf.modal",
         "receptance.models.frf.lscf", "receptance.models.frf.identify",
         "receptance.control.frequency", "receptance.studies.frequency")


def _imports_of(module: str, target: str) -> list[tuple[int, bool]]:
    """(line, at module level) of every import of ``target`` in ``module``."""
    path = importlib.util.find_spec(module).origin
    tree = ast.parse(open(path, encoding="utf-8").read())
    found: list[tuple[int, bool]] = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = top and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            names: list[str] = []
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom) and child.module:
                names = [child.module] + [f"{child.module}.{a.name}" for a in child.names]
            if any(n == target or n.startswith(target + ".") for n in names):
                found.append((child.lineno, top))
            visit(child, inner)

    visit(tree, True)
    return found


def test_allowed_upward_imports_are_the_plot_methods_and_lazy():
    allowed = _allowed_upward_imports()
    assert {imp for imp, _ in allowed} == set(LOWER)
    for importer, imported in allowed:
        assert imported.startswith("receptance.plots."), (importer, imported)
        where = _imports_of(importer, imported)
        assert where, f"{importer} does not import {imported}: drop it from ignore_imports"
        assert not any(top for _, top in where), f"{importer} imports {imported} at module level"


def test_lower_floors_load_no_drawing_or_table_library():
    code = ("import sys\n"
            f"import {', '.join(LOWER)}\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'matplotlib', 'pandas', 'xarray'}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
