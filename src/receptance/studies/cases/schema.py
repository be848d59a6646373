"""The case-file schema: every key, its kind and default, and the check of one value.

:data:`SCHEMA` is the one list of keys (``docs/case-files.md`` documents them);
:func:`validate_raw` checks a whole TOML dict against it and :func:`convert` checks one
value. The typed objects built from the result live in :mod:`.model`.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from receptance.errors import CaseFileError

__all__ = [
    "OPTIONAL_TABLES",
    "SCHEMA",
    "SUBTABLES",
    "children",
    "convert",
    "kind_name",
    "plain",
    "section",
    "validate_raw",
]

# kind names: "str", "float", "int", "bool", "vector", "matrix", "complex_list",
# "matrix_list" (list of vectors), ("enum", (...)).
_REQ = True
_OPT = False

#: Allowed keys: section path -> key -> (kind, required, default).
SCHEMA: dict[str, dict[str, tuple[Any, bool, Any]]] = {
    "": {
        "name": ("str", _OPT, None),
        "description": ("str", _OPT, ""),
    },
    "plant": {
        # a matrix, or "model.mat:VAR" (issue 16; studies/cases/matfile.py)
        "M": ("mat_matrix", _OPT, None),
        "C": ("mat_matrix", _OPT, None),
        "K": ("mat_matrix", _OPT, None),
        "B": ("mat_matrix", _OPT, None),
        "matrices": ("str", _OPT, None),
        "delay": ("float", _OPT, 0.0),
        "units": ("str", _OPT, "SI"),
        "dof_units": ("str_list", _OPT, None),
        "input_units": ("str_list", _OPT, None),
        "frf": ("str", _OPT, None),
        "frf_n_modes": ("int", _OPT, None),
        "frf_symmetric": ("bool", _OPT, True),
        # issue 16: what `receptance frf` steers (docs/frf.md)
        "frf_band": ("vector", _OPT, None),
        "frf_weighting": (("enum", ("channel", "none", "relative")), _OPT, "channel"),
        "frf_max_order": ("int", _OPT, None),
        "frf_dofs": ("vector", _OPT, None),
    },
    "plant.dead_zone": {
        "right": ("vector", _REQ, None),
        "left": ("vector", _REQ, None),
    },
    # issue 14: the true actuator beyond the dead zone, in series: dead zone -> saturation
    # -> backlash (docs/case-files.md, docs/nonlinearities.md)
    "plant.saturation": {
        "upper": ("vector", _REQ, None),
        "lower": ("vector", _REQ, None),
    },
    "plant.backlash": {
        "right": ("vector", _REQ, None),
        "left": ("vector", _OPT, None),
        "initial": ("vector", _OPT, None),
    },
    "plant.dead_zone_schedule": {
        "kind": (("enum", ("step", "ramp", "sinusoid", "table")), _REQ, None),
        "time": ("float", _OPT, 0.0),
        "end_time": ("float", _OPT, None),
        "right_end": ("vector", _OPT, None),
        "left_end": ("vector", _OPT, None),
        "frequency": ("float", _OPT, None),
        "phase": ("float", _OPT, 0.0),
        "right_amplitude": ("vector", _OPT, None),
        "left_amplitude": ("vector", _OPT, None),
        "times": ("vector", _OPT, None),
        "right_table": ("matrix", _OPT, None),
        "left_table": ("matrix", _OPT, None),
    },
    "plant.delay_variation": {
        "kind": (("enum", ("constant", "step", "ramp", "sine", "jitter", "table")), _REQ, None),
        "amplitude": ("float", _OPT, 0.0),
        "time": ("float", _OPT, 0.0),
        "duration": ("float", _OPT, 0.0),
        "frequency": ("float", _OPT, 0.0),
        "phase": ("float", _OPT, 0.0),
        "seed": ("int", _OPT, 0),
        "times": ("vector", _OPT, None),
        "delays": ("vector", _OPT, None),
        "order": (("enum", ("newest", "fifo")), _OPT, "newest"),
    },
    "design": {
        "method": (("enum", ("partial", "full", "given")), _OPT, "partial"),
        "move": ("complex_list", _OPT, None),
        "to": ("complex_list", _OPT, None),
        "poles": ("complex_list", _OPT, None),
        "alpha": ("matrix_list", _OPT, None),
        "delay_aware": ("bool", _OPT, False),
        "domain": (("enum", ("continuous", "sampled")), _OPT, "continuous"),
        "Ts": ("float", _OPT, None),
        "F": ("matrix", _OPT, None),
        "G": ("matrix", _OPT, None),
    },
    "predictor": {
        "kind": (("enum", ("continuous", "discrete", "none")), _OPT, "none"),
        "tau_f": ("float", _OPT, None),
        "resonances": ("vector", _OPT, None),
        "delta": ("float", _OPT, 0.0),
        "a": ("float", _OPT, None),
        "Ts": ("float", _OPT, None),
    },
    "compensation": {
        "kind": (("enum", ("uio", "reference15", "inverse", "none")), _OPT, "none"),
        "Ts": ("float", _OPT, None),
        "beta": ("float", _OPT, 1e6),
        "gain_right": ("vector", _OPT, None),
        "gain_left": ("vector", _OPT, None),
        "initial_right": ("vector", _OPT, None),
        "initial_left": ("vector", _OPT, None),
        "forgetting": ("float", _OPT, None),
    },
    "compensation.saturation": {
        "upper": ("vector", _REQ, None),
        "lower": ("vector", _REQ, None),
        "gain": ("vector", _OPT, None),
    },
    "compensation.backlash": {
        "right": ("vector", _REQ, None),
        "left": ("vector", _OPT, None),
        "gain": ("vector", _OPT, None),
    },
    "compensation.excitation": {
        "amplitude": ("float", _REQ, None),
        "frequency": ("float", _REQ, None),
        "duration": ("float", _OPT, float("inf")),
    },
    "simulation": {
        "t_final": ("float", _OPT, 10.0),
        "step": ("float", _OPT, 0.01),
        "x0": ("vector", _OPT, None),
        "xdot0": ("vector", _OPT, None),
    },
    "simulation.noise": {
        "power": ("float", _REQ, None),
        "sample_time": ("float", _REQ, None),
        "seed": ("int", _OPT, 0),
    },
    "simulation.input_disturbance": {
        "kind": (("enum", ("step", "sine", "noise", "table")), _REQ, None),
        "amplitude": ("vector", _OPT, None),
        "time": ("float", _OPT, 0.0),
        "frequency": ("float", _OPT, 0.0),
        "phase": ("float", _OPT, 0.0),
        "power": ("float", _OPT, 0.0),
        "sample_time": ("float", _OPT, 0.01),
        "seed": ("int", _OPT, 0),
        "times": ("vector", _OPT, None),
        "values": ("matrix", _OPT, None),
    },
    "simulation.model_error": {
        "alpha_M": ("float", _OPT, 0.0),
        "alpha_C": ("float", _OPT, 0.0),
        "alpha_K": ("float", _OPT, 0.0),
        "alpha_tau": ("float", _OPT, 0.0),
    },
}

#: Sub-table paths (``"plant.dead_zone"``, ...).
SUBTABLES = tuple(k for k in SCHEMA if k)

#: Tables that are absent (``None`` in the typed case) unless given; every other table
#: has its defaults when absent.
OPTIONAL_TABLES = ("plant.dead_zone", "compensation.excitation", "simulation.noise",
                   "plant.delay_variation", "simulation.input_disturbance",
                   "compensation.saturation", "compensation.backlash",
                   "plant.saturation", "plant.backlash", "plant.dead_zone_schedule")


def kind_name(kind: Any) -> str:
    """How a kind reads in an error message (``"a number"``, ``"one of 'a', 'b'"``)."""
    if isinstance(kind, tuple):
        return "one of " + ", ".join(repr(v) for v in kind[1])
    return {
        "str": "a string",
        "float": "a number",
        "int": "an integer",
        "bool": "true or false",
        "vector": "a list of numbers",
        "matrix": "a matrix (list of rows of numbers)",
        "mat_matrix": 'a matrix (list of rows of numbers) or "model.mat:VARIABLE"',
        "complex_list": 'a list of complex numbers as strings ("-1+1j") or numbers',
        "matrix_list": "a list of lists of numbers",
        "str_list": "a list of strings",
    }[kind]


def convert(key: str, value: Any, kind: Any) -> Any:
    """Check and convert one TOML value.

    Parameters
    ----------
    key : str
        Dotted key, for the error message.
    value : Any
        The value as ``tomllib`` gives it.
    kind : str or tuple
        Its kind in :data:`SCHEMA`.

    Returns
    -------
    Any
        ``float`` for numbers, read-only float arrays for vectors and matrices, a
        read-only complex array for complex lists, a tuple for string lists.

    Raises
    ------
    CaseFileError
        Naming the key and what was expected.
    """

    def fail(extra: str = "") -> CaseFileError:
        got = type(value).__name__
        shown = repr(value)
        if len(shown) > 120:  # a list of a million numbers: its start and its size
            shown = f"{shown[:100]}... ({len(shown)} characters)"
        return CaseFileError(
            f"key '{key}': expected {kind_name(kind)}, got {got} {shown}{extra}"
        )

    if isinstance(kind, tuple):
        if value not in kind[1]:
            raise fail()
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise fail()
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise fail()
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail()
        if key.rsplit(".", 1)[-1] == "seed" and not 0 <= value < 2**63:
            raise fail(" (a seed is a whole number from 0 to 2**63 - 1)")
        if not -(2**63) <= value < 2**63:
            raise fail(" (out of the 64-bit range)")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail()
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the floats
            raise fail(" (must be finite)") from None
        if not np.isfinite(number) and key != "compensation.excitation.duration":
            raise fail(" (must be finite)")
        return number
    if kind == "str_list":
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise fail()
        return tuple(value)
    if kind == "vector":
        if not isinstance(value, list) or not value:
            raise fail()
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise fail()
        try:
            arr = np.asarray(value, dtype=float)
        except OverflowError:  # an integer beyond the floats
            raise fail(" (entries must be finite)") from None
        if not np.all(np.isfinite(arr)):
            raise fail(" (entries must be finite)")
        return _frozen(arr)
    if kind == "mat_matrix" and isinstance(value, str):
        if ".mat" not in value.lower():
            raise fail()
        return value  # read from the file by matfile.resolve_plant_matrices
    if kind in ("matrix", "matrix_list", "mat_matrix"):
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            raise fail()
        if any(len(r) != len(value[0]) or not r for r in value):
            raise fail(" (rows must all have the same length)")
        flat = [v for r in value for v in r]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in flat):
            raise fail()
        try:
            arr = np.asarray(value, dtype=float)
        except OverflowError:  # an integer beyond the floats
            raise fail(" (entries must be finite)") from None
        if not np.all(np.isfinite(arr)):
            raise fail(" (entries must be finite)")
        return _frozen(arr)
    if kind == "complex_list":
        if not isinstance(value, list) or not value:
            raise fail()
        out = []
        for v in value:
            if isinstance(v, str):
                try:
                    t = v.replace(" ", "")
                    if t.endswith(("i", "I")) and not t.lower().endswith("inf"):
                        t = t[:-1] + "j"  # "-1+2i": a trailing i is the imaginary unit
                    c = complex(t)
                except ValueError:
                    raise fail(f" ({v!r} is not a complex number like \"-1+1j\")") from None
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                try:
                    c = complex(v)
                except OverflowError:  # an integer beyond the floats
                    raise fail(" (entries must be finite)") from None
            else:
                raise fail()
            if not np.isfinite(c.real) or not np.isfinite(c.imag):
                raise fail(" (entries must be finite)")
            out.append(c)
        return _frozen(np.asarray(out, dtype=complex))
    raise AssertionError(kind)  # pragma: no cover


def _frozen(arr: np.ndarray) -> np.ndarray:
    """The array made read-only (a validated case is immutable)."""
    arr.setflags(write=False)
    return arr


def section(raw: dict[str, Any], path: str) -> dict[str, Any] | None:
    """The table ``path`` (``"plant.dead_zone"``) of a raw case dict, or None if absent.

    Raises
    ------
    CaseFileError
        ``path`` names a value, not a table.
    """
    node: Any = raw
    for part in path.split(".") if path else []:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    if not isinstance(node, dict):
        raise CaseFileError(f"'{path}' must be a table ([{path}]), got {type(node).__name__}")
    return node


def plain(value: Any) -> Any:
    """numpy arrays and scalars as plain Python values (what tomllib would give)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    return value


def _parent(path: str) -> str:
    return path.rsplit(".", 1)[0] if "." in path else ""


def children(path: str) -> list[str]:
    """Names of the sub-tables directly under ``path`` (``"plant"`` -> ``["dead_zone"]``)."""
    return [p.rsplit(".", 1)[-1] for p in SUBTABLES if _parent(p) == path]


def validate_raw(raw: dict[str, Any]) -> dict[str, dict[str, Any] | None]:
    """Check every key of a raw TOML dict against :data:`SCHEMA`.

    Parameters
    ----------
    raw : dict
        The TOML content (after overrides).

    Returns
    -------
    dict
        Section path -> converted values with defaults filled in; ``None`` for an
        optional sub-table that is absent (``"plant.dead_zone"``, ``"simulation.noise"``,
        ``"compensation.excitation"``); the main tables and ``simulation.model_error``
        always have their defaults.

    Raises
    ------
    CaseFileError
        An unknown key, a wrong kind, a missing required key or no ``[plant]``.
    """
    out: dict[str, dict[str, Any] | None] = {}
    for path, keys in SCHEMA.items():
        sec = section(raw, path)
        present = sec is not None
        sec = sec or {}
        kids = children(path)
        for key in sec:
            if key not in keys and key not in kids:
                full = f"{path}.{key}" if path else key
                allowed = sorted(set(keys) | set(kids))
                raise CaseFileError(
                    f"unknown key '{full}'; allowed here: {', '.join(allowed)}"
                )
        conv: dict[str, Any] = {}
        for key, (kind, required, default) in keys.items():
            full = f"{path}.{key}" if path else key
            if key in sec:
                conv[key] = convert(full, sec[key], kind)
            elif required and present:
                raise CaseFileError(f"missing key '{full}' ({kind_name(kind)})")
            else:
                conv[key] = copy.deepcopy(default)
        out[path] = conv if present or path not in OPTIONAL_TABLES else None
    if section(raw, "plant") is None:
        raise CaseFileError("missing table [plant] with M, C, K, B")
    return out
