"""mkdocs hook: the API reference covers every module of the package.

The pages of ``docs/api/`` place the modules a reader looks for, floor by floor. Every other
module (the loop description and its renderings, case-file internals, the command line,
and any module added later) is listed on a page generated at build time,
``api/other.md``, so that the reference never leaves a module out and nobody has to
remember to add one.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

SRC = Path(__file__).resolve().parent / "src"

_INTRO = """# Other modules

Every module of receptance that the floor-by-floor pages do not show: the one description
of the loop and its renderings (numpy, numba, C), the case-file internals, the command line.
This page is generated when the site is built (`mkdocs_hooks.py`), so a new module appears
here until a floor's page takes it.
"""


def modules() -> list[str]:
    """Every module of the package (packages' ``__init__`` and private modules left out)."""
    out = []
    for path in sorted((SRC / "receptance").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__" or any(p.startswith("_") for p in parts):
            continue
        out.append(".".join(parts))
    return out


def on_files(files: Files, config: Any) -> Files:
    """Add ``api/other.md``: every module no page of ``docs/api/`` documents."""
    api = Path(config["docs_dir"]) / "api"
    listed = set(re.findall(r"^::: (\S+)", "\n".join(
        p.read_text(encoding="utf-8") for p in sorted(api.glob("*.md"))), re.M))
    rest = [m for m in modules() if m not in listed]
    files.append(File.generated(config, "api/other.md",
                                content=_INTRO + "".join(f"\n::: {m}\n" for m in rest)))
    return files
