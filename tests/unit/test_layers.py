"""The floors hold: no import cycle between modules, and the lower floors load no matplotlib."""

import subprocess
import sys
from pathlib import Path

import grimp


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.find_modules_directly_imported_by(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for m in sorted(graph.modules):
        if m not in index:
            visit(m)
    return found


def _allowed_upward_imports() -> list[tuple[str, str]]:
    """The layers contract's ``ignore_imports``: the lazy imports of the ``.plot()`` methods."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    root = Path(__file__).resolve().parents[2]
    config = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    out = []
    for contract in config["tool"]["importlinter"]["contracts"]:
        for line in contract.get("ignore_imports", []):
            importer, imported = (x.strip() for x in line.split("->"))
            out.append((importer, imported))
    return out


def test_no_module_level_import_cycle():
    graph = grimp.build_graph("receptance")
    assert len(graph.modules) > 30
    # grimp also sees imports inside functions; the upward ones the contract allows (a
    # result's .plot() importing its drawing module when called) are not module level
    for importer, imported in _allowed_upward_imports():
        graph.remove_import(importer=importer, imported=imported)
    assert _cycles(graph) == []


def test_design_and_simulation_floors_do_not_import_matplotlib():
    code = ("import sys\n"
            "import receptance.control.assign, receptance.control.controller\n"
            "import receptance.control.nonlinear, receptance.control.predictor\n"
            "import receptance.simulation.simulate, receptance.studies.build\n"
            "import receptance.studies.design, receptance.models.frf.identify\n"
            "from receptance import partial_assignment, simulate, SecondOrderSystem\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_public_api_from_the_top():
    import receptance

    for name in receptance.__all__:
        assert getattr(receptance, name) is not None, name
    assert receptance.partial_assignment.__module__ == "receptance.control.assign"
