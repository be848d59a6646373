"""Plain JSON values from numpy arrays, scalars, complex numbers and paths.

Floor 0 (beside :mod:`receptance.errors`): every floor that writes JSON uses it (studies,
the controller export, the CLI). Non-finite numbers become ``None`` (strict JSON).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "jsonable",
]


def jsonable(obj: Any) -> Any:
    """Numbers, lists and dicts only (numpy arrays and scalars converted, non-finite None)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(obj.real), jsonable(obj.imag)]
    if isinstance(obj, Path):
        return obj.as_posix()
    return obj
