"""Case files: a TOML description of a whole study, and the four built-in test cases.

A case is given by built-in name (``case1`` ... ``case4``) or by path. Every key is
validated against :data:`SCHEMA`; unknown keys, wrong types and wrong shapes raise
:class:`~receptance.errors.CaseFileError` naming the key and what was expected.
The format is documented in ``docs/case-files.md``.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, ReceptanceError
from receptance.models.system import SecondOrderSystem

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SCHEMA",
    "Case",
    "apply_override",
    "builtin_names",
    "builtin_text",
    "load_case",
    "parse_case",
    "to_toml",
    "toml_value",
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
        "M": ("matrix", _OPT, None),
        "C": ("matrix", _OPT, None),
        "K": ("matrix", _OPT, None),
        "B": ("matrix", _OPT, None),
        "delay": ("float", _OPT, 0.0),
        "units": ("str", _OPT, "SI"),
        "dof_units": ("str_list", _OPT, None),
        "input_units": ("str_list", _OPT, None),
        "frf": ("str", _OPT, None),
        "frf_n_modes": ("int", _OPT, None),
        "frf_symmetric": ("bool", _OPT, True),
    },
    "plant.dead_zone": {
        "right": ("vector", _REQ, None),
        "left": ("vector", _REQ, None),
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
    "simulation.model_error": {
        "alpha_M": ("float", _OPT, 0.0),
        "alpha_C": ("float", _OPT, 0.0),
        "alpha_K": ("float", _OPT, 0.0),
        "alpha_tau": ("float", _OPT, 0.0),
    },
}

_SUBTABLES = {k for k in SCHEMA if k}


def _kind_name(kind: Any) -> str:
    if isinstance(kind, tuple):
        return "one of " + ", ".join(repr(v) for v in kind[1])
    return {
        "str": "a string",
        "float": "a number",
        "int": "an integer",
        "bool": "true or false",
        "vector": "a list of numbers",
        "matrix": "a matrix (list of rows of numbers)",
        "complex_list": 'a list of complex numbers as strings ("-1+1j") or numbers',
        "matrix_list": "a list of lists of numbers",
        "str_list": "a list of strings",
    }[kind]


def _convert(key: str, value: Any, kind: Any) -> Any:
    """Check and convert one value; raise CaseFileError naming the key."""

    def fail(extra: str = "") -> CaseFileError:
        got = type(value).__name__
        return CaseFileError(
            f"key '{key}': expected {_kind_name(kind)}, got {got} {value!r}{extra}"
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
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail()
        if not np.isfinite(value) and key != "compensation.excitation.duration":
            raise fail(" (must be finite)")
        return float(value)
    if kind == "str_list":
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise fail()
        return list(value)
    if kind == "vector":
        if not isinstance(value, list) or not value:
            raise fail()
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise fail()
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise fail(" (entries must be finite)")
        return arr
    if kind in ("matrix", "matrix_list"):
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            raise fail()
        if any(len(r) != len(value[0]) or not r for r in value):
            raise fail(" (rows must all have the same length)")
        flat = [v for r in value for v in r]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in flat):
            raise fail()
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise fail(" (entries must be finite)")
        return arr
    if kind == "complex_list":
        if not isinstance(value, list) or not value:
            raise fail()
        out = []
        for v in value:
            if isinstance(v, str):
                try:
                    c = complex(v.replace(" ", "").replace("i", "j"))
                except ValueError:
                    raise fail(f" ({v!r} is not a complex number like \"-1+1j\")") from None
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                c = complex(v)
            else:
                raise fail()
            if not np.isfinite(c.real) or not np.isfinite(c.imag):
                raise fail(" (entries must be finite)")
            out.append(c)
        return np.asarray(out, dtype=complex)
    raise AssertionError(kind)  # pragma: no cover


def _section(raw: dict[str, Any], path: str) -> dict[str, Any] | None:
    node: Any = raw
    for part in path.split(".") if path else []:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    if not isinstance(node, dict):
        raise CaseFileError(f"'{path}' must be a table ([{path}]), got {type(node).__name__}")
    return node


def _plain(value: Any) -> Any:
    """numpy arrays and scalars as plain Python values (what tomllib would give)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _parent(path: str) -> str:
    return path.rsplit(".", 1)[0] if "." in path else ""


def _validate(raw: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Check every key of the raw TOML dict; return converted sections (with defaults)."""
    out: dict[str, dict[str, Any]] = {}
    for path, keys in SCHEMA.items():
        sec = _section(raw, path)
        present = sec is not None
        sec = sec or {}
        children = {p.rsplit(".", 1)[-1] for p in _SUBTABLES if _parent(p) == path}
        for key in sec:
            if key not in keys and key not in children:
                full = f"{path}.{key}" if path else key
                allowed = sorted(set(keys) | children)
                raise CaseFileError(
                    f"unknown key '{full}'; allowed here: {', '.join(allowed)}"
                )
        conv: dict[str, Any] = {"_present": present}
        for key, (kind, required, default) in keys.items():
            full = f"{path}.{key}" if path else key
            if key in sec:
                conv[key] = _convert(full, sec[key], kind)
            elif required and present:
                raise CaseFileError(f"missing key '{full}' ({_kind_name(kind)})")
            else:
                conv[key] = copy.deepcopy(default)
        out[path] = conv
    if not out["plant"]["_present"]:
        raise CaseFileError("missing table [plant] with M, C, K, B")
    return out


@dataclass(frozen=True)
class Case:
    """A validated case file.

    Attributes
    ----------
    name : str
    description : str
    source : str
        Built-in name or file path it came from.
    raw : dict
        The TOML content after overrides (what ``receptance show`` prints).
    sections : dict
        Validated values per section path (``"plant"``, ``"design"``, ...), with
        defaults filled in; ``sections[path]["_present"]`` says whether the table
        was given.
    """

    name: str
    description: str
    source: str
    raw: dict[str, Any]
    sections: dict[str, dict[str, Any]]
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __getitem__(self, path: str) -> dict[str, Any]:
        return self.sections[path]

    def has(self, path: str) -> bool:
        """Whether the table ``path`` (e.g. ``"simulation.noise"``) was given."""
        return bool(self.sections[path]["_present"])

    @property
    def system(self) -> SecondOrderSystem:
        """The nominal plant ``M, C, K, B`` (or, without them, the measured model's equivalent)."""
        p = self.sections["plant"]
        if p["M"] is None:
            try:
                return self.measured_model.to_system()
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf: {exc}") from None
        try:
            return SecondOrderSystem(p["M"], p["C"], p["K"], p["B"])
        except ReceptanceError as exc:
            raise CaseFileError(f"[plant]: {exc}") from None

    @property
    def frf_path(self) -> Path | None:
        """Path of the measured FRFs (relative paths are read from the case file's folder)."""
        f = self.sections["plant"]["frf"]
        if f is None:
            return None
        path = Path(f)
        if not path.is_absolute() and Path(self.source).is_file():
            path = Path(self.source).parent / path
        return path

    @property
    def measured_model(self) -> Any:
        """The modal model identified from ``plant.frf`` (cached), or None without one."""
        if self.frf_path is None:
            return None
        cached = self._cache.get("fit")
        if cached is None:
            from receptance.models.frf.identify import identify, read_frf

            p = self.sections["plant"]
            try:
                data = read_frf(self.frf_path, B=p["B"]) if p["B"] is not None else read_frf(
                    self.frf_path
                )
                cached = identify(data, n_modes=p["frf_n_modes"], symmetric=p["frf_symmetric"])
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf ({self.frf_path}): {exc}") from None
            self._cache["fit"] = cached
        return cached.model

    def with_changes(self, changes: dict[str, Any]) -> Case:
        """This case with dotted keys changed (``None`` removes a key or a whole table).

        Parameters
        ----------
        changes : dict
            ``{"plant.delay": 0.0, "compensation.kind": "none", "plant.dead_zone": None}``;
            numpy values are converted to plain TOML values.

        Returns
        -------
        Case
            Validated like a case file; same name and source (relative FRF paths still work).

        Raises
        ------
        CaseFileError
            A change makes the case invalid.
        """
        if not changes:
            return self
        raw = copy.deepcopy(self.raw)
        for key, value in changes.items():
            parts = key.split(".")
            node = raw
            for part in parts[:-1]:
                nxt = node.setdefault(part, {})
                if not isinstance(nxt, dict):
                    raise CaseFileError(f"change {key!r}: '{part}' is a value, not a table")
                node = nxt
            if value is None:
                node.pop(parts[-1], None)
            else:
                node[parts[-1]] = _plain(value)
        touches_frf = any(k.startswith(("plant.frf", "plant.B")) for k in changes)
        new = Case(
            name=self.name,
            description=self.description,
            source=self.source,
            raw=raw,
            sections=_validate(raw),
            _cache={} if touches_frf else self._cache,
        )
        _check_consistency(new)
        return new

    @property
    def controller_model(self) -> SecondOrderSystem:
        """The nominal model the runtime blocks (predictor, UIO) use.

        The measured model's equivalent ``M, C, K`` when ``plant.frf`` is given (so the whole
        controller comes from measured data), else the plant.
        """
        model = self.measured_model
        if model is None:
            return self.system
        cached = self._cache.get("controller_model")
        if cached is None:
            try:
                cached = model.to_system()
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf: {exc}") from None
            self._cache["controller_model"] = cached
        return cached

    @property
    def design_model(self) -> Any:
        """What the gains and predictor are designed from: the measured model, else the plant."""
        model = self.measured_model
        return self.system if model is None else model

    @property
    def n(self) -> int:
        return int(self.system.n)

    @property
    def m(self) -> int:
        return int(self.system.m)

    @property
    def dof_units(self) -> list[str]:
        """Unit of each displacement (default ``m``)."""
        return self.sections["plant"]["dof_units"] or ["m"] * self.n

    @property
    def input_units(self) -> list[str]:
        """Unit of each input (default ``N``)."""
        return self.sections["plant"]["input_units"] or ["N"] * self.m

    @property
    def delay(self) -> float:
        return float(self.sections["plant"]["delay"])


def _check_consistency(case: Case) -> None:
    """Cross-key checks: vector lengths against n and m, required combinations."""
    p = case["plant"]
    missing = [k for k in ("M", "C", "K", "B") if p[k] is None]
    if p["frf"] is None and missing:
        raise CaseFileError(
            f"missing key 'plant.{missing[0]}' (a matrix); give M, C, K, B or plant.frf"
        )
    mck = [k for k in missing if k != "B"]
    if p["frf"] is not None and 0 < len(mck) < 3:
        raise CaseFileError(
            "with plant.frf give all of M, C, K (the true plant) or none of them; "
            f"missing {', '.join('plant.' + k for k in mck)}"
        )
    if p["frf"] is not None and (case.frf_path is None or not case.frf_path.is_file()):
        raise CaseFileError(f"key 'plant.frf': no file {case.frf_path}")
    sys_ = case.system  # validates M, C, K, B together
    n, m = sys_.n, sys_.m
    if case.delay < 0:
        raise CaseFileError(f"key 'plant.delay': must be >= 0, got {case.delay}")

    def need_len(path: str, key: str, length: int, what: str) -> None:
        val = case.sections[path].get(key)
        if val is not None and np.asarray(val).shape != (length,):
            raise CaseFileError(
                f"key '{path}.{key}': expected {length} values (one per {what}), "
                f"got {np.asarray(val).size}"
            )

    for key, length, what in (("dof_units", n, "degree of freedom"), ("input_units", m, "input")):
        units = case["plant"][key]
        if units is not None and len(units) != length:
            raise CaseFileError(
                f"key 'plant.{key}': expected {length} strings (one per {what}), got {len(units)}"
            )
    if case.has("plant.dead_zone"):
        for key in ("right", "left"):
            need_len("plant.dead_zone", key, m, "input")
            if np.any(case["plant.dead_zone"][key] < 0):
                raise CaseFileError(
                    f"key 'plant.dead_zone.{key}': break points are magnitudes >= 0 "
                    "(the dead band is -left <= u <= right)"
                )
    d = case["design"]
    if d["method"] == "partial":
        if d["move"] is None or d["to"] is None:
            raise CaseFileError(
                "design.method = 'partial' needs keys 'design.move' and 'design.to'"
            )
        if d["move"].size != d["to"].size:
            raise CaseFileError(
                f"keys 'design.move' and 'design.to' must have the same length, got "
                f"{d['move'].size} and {d['to'].size}"
            )
        if d["alpha"] is not None and d["alpha"].shape != (d["to"].size, m):
            raise CaseFileError(
                f"key 'design.alpha': expected {d['to'].size} vectors of length m={m}, "
                f"got shape {d['alpha'].shape}"
            )
    elif d["method"] == "full":
        if d["poles"] is None:
            raise CaseFileError("design.method = 'full' needs key 'design.poles'")
    elif d["method"] == "given":
        for key in ("F", "G"):
            if d[key] is None:
                raise CaseFileError(f"design.method = 'given' needs key 'design.{key}'")
            if d[key].shape != (m, n):
                raise CaseFileError(
                    f"key 'design.{key}': expected shape ({m}, {n}), got {d[key].shape}"
                )
    if d["domain"] == "sampled" and (d["Ts"] is None or d["Ts"] <= 0):
        raise CaseFileError("design.domain = 'sampled' needs a positive 'design.Ts'")
    p = case["predictor"]
    if p["kind"] == "continuous":
        for key in ("tau_f", "resonances"):
            if p[key] is None:
                raise CaseFileError(f"predictor.kind = 'continuous' needs key 'predictor.{key}'")
    if p["kind"] == "discrete":
        for key in ("a", "Ts"):
            if p[key] is None:
                raise CaseFileError(f"predictor.kind = 'discrete' needs key 'predictor.{key}'")
    c = case["compensation"]
    if c["kind"] in ("uio", "reference15"):
        for key in ("Ts", "gain_right", "gain_left"):
            if c[key] is None:
                raise CaseFileError(
                    f"compensation.kind = '{c['kind']}' needs key 'compensation.{key}'"
                )
    if c["kind"] == "inverse" and not case.has("plant.dead_zone") and c["initial_right"] is None:
        raise CaseFileError(
            "compensation.kind = 'inverse' needs 'compensation.initial_right'/'initial_left' "
            "(the fixed break points to invert)"
        )
    for key in ("gain_right", "gain_left", "initial_right", "initial_left"):
        need_len("compensation", key, m, "input")
    s = case["simulation"]
    need_len("simulation", "x0", n, "degree of freedom")
    need_len("simulation", "xdot0", n, "degree of freedom")
    for path, key in (("simulation", "t_final"), ("simulation", "step")):
        if s[key] <= 0:
            raise CaseFileError(f"key '{path}.{key}': must be > 0, got {s[key]}")


def parse_case(text: str, source: str = "<string>", overrides: list[str] | tuple = ()) -> Case:
    """Parse and validate the TOML text of a case, after ``KEY=VALUE`` overrides."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{source}: not valid TOML ({exc})") from None
    for item in overrides:
        apply_override(raw, item)
    sections = _validate(raw)
    name = sections[""]["name"] or Path(source).stem
    case = Case(
        name=name,
        description=sections[""]["description"],
        source=source,
        raw=raw,
        sections=sections,
    )
    _check_consistency(case)
    return case


def toml_value(v: Any) -> str:
    """One value as TOML text (numbers, booleans, strings, lists/arrays)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise CaseFileError(f"cannot write {type(v).__name__} {v!r} as a TOML value")


def to_toml(raw: dict[str, Any], prefix: str = "") -> str:
    """A raw case dict (``Case.raw``) as TOML text that :func:`parse_case` reads back."""
    lines = [f"{k} = {toml_value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in raw.items():
        if isinstance(v, dict):
            name = f"{prefix}.{k}" if prefix else k
            text += f"\n[{name}]\n" + to_toml(v, name)
    return text


def apply_override(raw: dict[str, Any], item: str) -> None:
    """Apply one ``KEY=VALUE`` override (dotted key, TOML value) to a raw case dict.

    The value is read as a TOML value (``2.5``, ``[1, 2]``, ``"partial"``,
    ``true``); anything that is not valid TOML is taken as a string.
    """
    if "=" not in item:
        raise CaseFileError(f"override {item!r} must look like KEY=VALUE, e.g. plant.delay=2.5")
    key, _, text = item.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise CaseFileError(f"override {item!r}: the key must be dotted names like plant.delay")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    parts = key.split(".")
    node = raw
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise CaseFileError(f"override {item!r}: '{part}' is a value, not a table")
        node = nxt
    node[parts[-1]] = value


def builtin_names() -> list[str]:
    """Names of the built-in cases."""
    files = resources.files(__name__)
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """TOML text of a built-in case."""
    if name not in builtin_names():
        raise CaseFileError(
            f"no built-in case {name!r}; built-ins are {', '.join(builtin_names())}, "
            "or give a path to a .toml file"
        )
    return (resources.files(__name__) / f"{name}.toml").read_text(encoding="utf-8")


def load_case(spec: str | Path, overrides: list[str] | tuple = ()) -> Case:
    """Load a case by built-in name (``"case1"``) or by path, applying overrides.

    Parameters
    ----------
    spec : str or Path
        Built-in name or path to a TOML case file.
    overrides : list of str
        ``KEY=VALUE`` items (dotted keys, TOML values), applied before validation.
    """
    spec_str = str(spec)
    if spec_str in builtin_names():
        return parse_case(builtin_text(spec_str), spec_str, overrides)
    path = Path(spec_str)
    if not path.is_file():
        raise CaseFileError(
            f"{spec_str!r} is neither a built-in case ({', '.join(builtin_names())}) "
            "nor a file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseFileError(f"cannot read {spec_str}: {exc}") from None
    return parse_case(text, str(path), overrides)
