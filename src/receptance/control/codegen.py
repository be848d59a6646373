"""The language the runtime loop is written in once, and its renderings (numba, numpy).

Each block of the loop (:mod:`receptance.control.blocks` for the controller,
:mod:`receptance.simulation.loop` for the plant side) is a Python function that writes
its equations as statements into a :class:`Src`, for one structure (sizes, block kinds,
nonzero patterns) and ``W`` scenarios side by side. The statements are plain arithmetic on
named values; the few constructs whose spelling depends on the backend go through a
:class:`Flavor`:

- ``numba``: every value is one scenario's float (``W`` lanes written side by side, so
  LLVM's SLP pass packs them into SIMD lanes); a per-scenario choice is a conditional
  expression;
- ``numpy``: one lane whose values are vectors over a block of scenarios (the reference
  engine and the controller without numba); a per-scenario choice is ``np.where``;
- ``c``: one scenario, a choice is ``c ? a : b``; the statements become C99
  (:mod:`receptance.control.export`).

Both renderings evaluate the same operations in the same order, so they give the same
numbers (IEEE arithmetic, element by element).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
import types
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["C", "NUMBA", "NUMPY", "Flavor", "Src", "cache_dir", "interpreted", "load_module",
           "numba_module", "rows_of", "write_module"]

_lock = threading.RLock()
_modules: dict[str, Any] = {}


@dataclass(frozen=True)
class Flavor:
    """How a rendering spells the constructs that differ between backends.

    Attributes
    ----------
    name : str
        ``"numba"`` or ``"numpy"``.
    """

    name: str

    @property
    def vector(self) -> bool:
        """Values are vectors over scenarios (numpy)."""
        return self.name == "numpy"

    def sel(self, cond: str, a: str, b: str) -> str:
        """``a`` where ``cond`` holds, else ``b`` (per scenario)."""
        if self.vector:
            return f"np.where({cond}, {a}, {b})"
        if self.name == "c":
            return f"(({cond}) ? ({a}) : ({b}))"
        return f"{a} if {cond} else {b}"

    def lnot(self, x: str) -> str:
        """Logical not of a per-scenario flag."""
        if self.name == "c":
            return f"(!{x})"
        return f"(~{x})" if self.vector else f"(not {x})"

    def load(self, place: str) -> str:
        """A value read from an array element (a copy for numpy: arrays are written later)."""
        return f"{place}.copy()" if self.vector else place

    def index(self, w: int) -> str:
        """The scenario index (numba) or index array (numpy) of lane ``w``."""
        return f"ix_{w}" if self.vector else f"b_{w}"


NUMBA = Flavor("numba")
NUMPY = Flavor("numpy")
#: C99 (one scenario; :mod:`receptance.control.export` turns the statements into C)
C = Flavor("c")


class Src:
    """Lines of generated source at an indentation level (``with src.block():`` indents).

    Parameters
    ----------
    flavor : Flavor
        The rendering the statements are written for.
    """

    def __init__(self, flavor: Flavor = NUMBA) -> None:
        self.lines: list[str] = []
        self.ind = 0
        self.fl = flavor

    def __call__(self, text: str) -> None:
        self.lines.append("    " * self.ind + text)

    @contextmanager
    def block(self) -> Iterator[None]:
        """Indent the statements written inside the ``with``."""
        self.ind += 1
        try:
            yield
        finally:
            self.ind -= 1

    def text(self) -> str:
        """The source written so far."""
        return "\n".join(self.lines)


def rows_of(entries: tuple) -> list[list[tuple]]:
    """COO entries ``(row, col, first, q)`` grouped into rows (a row starts at ``first``)."""
    out: list[list[tuple]] = []
    for e in entries:
        if e[2] or not out:
            out.append([e])
        else:
            out[-1].append(e)
    return out


# =============================================================================
# turning a rendering into functions
# =============================================================================
def cache_dir() -> Path:
    """Where generated numba modules are written (``$RECEPTANCE_KERNEL_CACHE`` or user cache)."""
    env = os.environ.get("RECEPTANCE_KERNEL_CACHE")
    if env:
        return Path(env)
    home = os.path.expanduser("~")
    if home.startswith("~"):  # no home folder: the temporary folder
        return Path(tempfile.gettempdir()) / "receptance-kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    return Path(base) / "receptance" / "kernels"


def source_key(src: str) -> str:
    """A short hash naming a generated source."""
    return hashlib.sha256(src.encode()).hexdigest()[:16]


def interpreted(src: str) -> dict[str, Any]:
    """The functions of a generated module run by the Python interpreter (no numba).

    A numba rendering's ``@nb.njit`` decorators become no-ops, so the same statements run
    on Python and numpy scalars; a numpy rendering runs as it is. Built once per source
    in this process.
    """
    key = "py-" + source_key(src)
    with _lock:
        space = _modules.get(key)
        if space is None:
            space = {"nb": types.SimpleNamespace(njit=lambda *a, **k: (lambda f: f))}
            code = src.replace("import numba as nb\n", "")
            exec(compile(code, f"<receptance generated {key}>", "exec"), space)  # noqa: S102
            _modules[key] = space
    return space


def module_name(src: str, stem: str) -> str:
    """The name of a generated module: ``stem`` and a hash of its source."""
    return f"{stem}_{source_key(src)}"


def compiled_before(src: str, stem: str) -> bool:
    """Whether numba has compiled this source before (its machine code is on disk: beside
    the module, or under ``$NUMBA_CACHE_DIR`` where that is set)."""
    name = module_name(src, stem)
    if name in _modules:
        return True
    if any(any((r / "__pycache__").glob(f"{name}.*.nbi")) for r in _roots()):
        return True
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    return bool(numba_dir) and any(Path(numba_dir).rglob(f"{name}.*.nbi"))


def _roots() -> tuple[Path, ...]:
    roots: tuple[Path, ...] = (cache_dir(),)
    if not os.environ.get("RECEPTANCE_KERNEL_CACHE"):  # the user cache, else the temporary one
        roots += (Path(tempfile.gettempdir()) / "receptance-kernels",)
    return roots


def write_module(src: str, stem: str) -> Path | None:
    """Write a numba rendering to :func:`cache_dir` (the temporary folder where that is not
    writable) under its hashed name; the path, ``None`` when no folder is writable."""
    name = module_name(src, stem)
    with _lock:
        for root in _roots():
            try:
                root.mkdir(parents=True, exist_ok=True)
                path = root / f"{name}.py"
                if not path.exists() or path.read_text() != src:
                    tmp = root / f".{name}.{os.getpid()}.tmp"
                    tmp.write_text(src)
                    os.replace(tmp, path)
                return path
            except OSError:
                continue
    return None


def load_module(path: Path) -> types.ModuleType:
    """Import a generated module written by :func:`write_module` (once per process)."""
    name = Path(path).stem
    with _lock:
        mod = _modules.get(name)
        if mod is None:
            spec = importlib.util.spec_from_file_location(name, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod
            spec.loader.exec_module(mod)  # type: ignore[union-attr]
            _modules[name] = mod
        return mod


def numba_module(src: str, stem: str) -> types.ModuleType | None:
    """A numba rendering as a module written to :func:`cache_dir` (``None``: not writable).

    The file is named after a hash of the source, so numba caches the machine code of its
    ``cache=True`` functions beside it and a later process loads it instead of compiling.
    """
    with _lock:
        mod = _modules.get(module_name(src, stem))
        if mod is not None:
            return mod
        path = write_module(src, stem)
        return None if path is None else load_module(path)


@contextmanager
def slp_vectorize() -> Iterator[None]:
    """numba with LLVM's SLP vectoriser on (while the side-by-side lanes compile).

    The ``W`` side-by-side copies of each statement become SIMD instructions only with the
    SLP pass, which numba leaves off by default; it changes no result (no reassociation,
    the lanes are independent).
    """
    from numba.core import config

    with _lock:
        old = config.SLP_VECTORIZE
        config.SLP_VECTORIZE = True
        try:
            yield
        finally:
            config.SLP_VECTORIZE = old
