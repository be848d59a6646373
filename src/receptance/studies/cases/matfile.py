"""Plant matrices from MATLAB ``.mat`` files (issue 16, item 5).

A case file may give ``plant.M`` (and ``C``, ``K``, ``B``) as ``"model.mat:M"`` (the
variable ``M`` of ``model.mat``; ``"model.mat"`` alone names the variable after the key),
or ``plant.matrices = "model.mat"`` for every one of ``M, C, K, B`` that is not given.
Relative paths are read from the case file's folder (the working folder for a built-in
case). Files are read with :func:`scipy.io.loadmat` (MATLAB v4 to v7.2; a v7.3 file is
HDF5: save with ``-v7``); sparse matrices are made dense.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError

__all__ = ["MAT_KEYS", "read_mat_matrix", "resolve_plant_matrices", "split_spec"]

#: The ``[plant]`` keys that may name a ``.mat`` variable.
MAT_KEYS = ("M", "C", "K", "B")


def split_spec(spec: str, key: str) -> tuple[str, str]:
    """``"model.mat:VAR"`` -> ``("model.mat", "VAR")``; ``"model.mat"`` -> the key's name.

    Parameters
    ----------
    spec : str
        The string value of the case key.
    key : str
        The variable's default name (``"M"``, ``"C"``, ``"K"``, ``"B"``).

    Returns
    -------
    tuple of str
        The file path and the variable name.

    Raises
    ------
    CaseFileError
        The file is not a ``.mat`` file or the variable name is empty.
    """
    path, sep, var = spec.rpartition(":")
    if not sep or not path.lower().endswith(".mat"):
        # no variable part (a Windows drive "C:\\x.mat" leaves one ending in .mat)
        path, var = spec, key
    if not path.lower().endswith(".mat"):
        raise CaseFileError(
            f"key 'plant.{key}': {spec!r} is not a MATLAB file; give a matrix, "
            f"\"model.mat\" or \"model.mat:{key}\"")
    if not var.strip():
        raise CaseFileError(f"key 'plant.{key}': no variable name after ':' in {spec!r}")
    return path, var.strip()


#: Files read, by (path, modification time, size): a sweep re-validates its case for every
#: scenario and reads the same file again; a changed file is read afresh.
_CACHE: dict[tuple[str, int, int], dict[str, Any]] = {}
_CACHE_FILES = 8


def _loadmat(path: Path) -> dict[str, Any]:
    """:func:`scipy.io.loadmat` of ``path``, cached while the file does not change."""
    import scipy.io

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    content = _CACHE.get(key)
    if content is None:
        content = scipy.io.loadmat(str(path))
        if len(_CACHE) >= _CACHE_FILES:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = content
    return content


def read_mat_matrix(path: Path, var: str, key: str) -> np.ndarray:
    """Variable ``var`` of the MATLAB file ``path`` as a finite real 2-D read-only array.

    Parameters
    ----------
    path : Path
        The ``.mat`` file.
    var : str
        The variable's name.
    key : str
        The case key, for messages (``"M"``).

    Returns
    -------
    ndarray
        Real, finite, 2-D (a MATLAB vector is ``1 x n`` or ``n x 1`` as saved).

    Raises
    ------
    CaseFileError
        No such file, not a readable MATLAB file, no such variable, or a value that is not
        a finite real numeric matrix.
    """
    import scipy.sparse

    where = f"key 'plant.{key}'"
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte
        found = False
    if not found:
        raise CaseFileError(f"{where}: no file {path}")
    try:
        content = _loadmat(path)
    except NotImplementedError:  # scipy's message for a v7.3 (HDF5) file
        raise CaseFileError(
            f"{where}: {path} is a MATLAB v7.3 (HDF5) file; save it with "
            "save(..., '-v7') for scipy.io.loadmat") from None
    except Exception as exc:  # scipy raises ValueError, TypeError, OSError ... on bad bytes
        raise CaseFileError(f"{where}: {path} is not a readable MATLAB file ({exc})") from None
    names = sorted(k for k in content if not k.startswith("__"))
    if var not in content or var.startswith("__"):
        listed = ", ".join(names) if names else "none"
        raise CaseFileError(
            f"{where}: {path} has no variable '{var}' (it has: {listed}); "
            f"write \"{path.name}:NAME\" with one of them")
    value = content[var]
    if scipy.sparse.issparse(value):  # finite-element matrices are often saved sparse
        value = value.toarray()
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
        raise CaseFileError(
            f"{where}: variable '{var}' of {path} is not a real numeric matrix (it is "
            f"{_what(value)}); save a double matrix")
    value = np.asarray(value, dtype=float)
    if value.ndim != 2 or value.size == 0:
        raise CaseFileError(
            f"{where}: variable '{var}' of {path} has shape {value.shape}; give a 2-D matrix")
    if not np.all(np.isfinite(value)):
        raise CaseFileError(f"{where}: variable '{var}' of {path} contains NaN or Inf")
    value = value.copy()
    value.setflags(write=False)
    return value


def _what(value: Any) -> str:
    """What a MATLAB variable that is no real matrix is, in MATLAB's words."""
    if not isinstance(value, np.ndarray):
        return type(value).__name__
    kind = value.dtype.kind
    if value.dtype.names:
        return "a struct"
    return {"c": "complex", "O": "a cell array", "U": "text", "S": "text"}.get(
        kind, str(value.dtype))


def resolve_plant_matrices(plant: dict[str, Any], source: str) -> dict[str, Any]:
    """The validated ``[plant]`` values with every ``.mat`` reference read.

    Parameters
    ----------
    plant : dict
        Validated ``[plant]`` values: ``M, C, K, B`` arrays, strings or None, and
        ``matrices`` (a ``.mat`` file or None).
    source : str
        The case file's path (relative ``.mat`` paths are read from its folder) or
        a built-in name.

    Returns
    -------
    dict
        A copy with arrays in place of the strings; unchanged without ``.mat`` references.

    Raises
    ------
    CaseFileError
        As :func:`split_spec` and :func:`read_mat_matrix`; ``plant.matrices`` not a ``.mat``.
    """
    out = dict(plant)
    default = plant.get("matrices")
    if default is not None and not default.lower().endswith(".mat"):
        raise CaseFileError(
            f"key 'plant.matrices': {default!r} is not a MATLAB file; give \"model.mat\"")
    try:
        folder = Path(source).parent if Path(source).is_file() else Path.cwd()
    except (OSError, ValueError):
        folder = Path.cwd()
    for key in MAT_KEYS:
        spec = out.get(key)
        if spec is None and default is not None:
            spec = default
        if not isinstance(spec, str):
            continue
        path, var = split_spec(spec, key)
        full = Path(path).expanduser()
        if not full.is_absolute():
            full = folder / full
        out[key] = read_mat_matrix(full, var, key)
    return out
