"""Reading cases: built-in names or paths, TOML text, ``KEY=VALUE`` overrides, TOML out.

:func:`load_case` and :func:`parse_case` return a validated, typed
:class:`~receptance.studies.cases.model.Case`; :func:`to_toml` writes a raw case dict
back as text that :func:`parse_case` reads.
"""

from __future__ import annotations

import json
import math
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError
from receptance.studies.cases.model import Case

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "apply_override",
    "builtin_names",
    "builtin_text",
    "load_case",
    "parse_case",
    "to_toml",
    "toml_value",
]

#: The package whose ``*.toml`` files are the built-in cases.
_PACKAGE = "receptance.studies.cases"


def parse_case(text: str, source: str = "<string>", overrides: list[str] | tuple = ()) -> Case:
    """Parse and validate the TOML text of a case, after ``KEY=VALUE`` overrides.

    Parameters
    ----------
    text : str
        TOML text of a case file.
    source : str
        Where it came from (name of the case when the text has none).
    overrides : list of str
        ``KEY=VALUE`` items (dotted keys, TOML values), applied before validation.

    Returns
    -------
    Case

    Raises
    ------
    CaseFileError
        Not TOML, or not a valid case (the message names the key).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{source}: not valid TOML ({exc})") from None
    for item in overrides:
        apply_override(raw, item)
    return Case.from_raw(raw, source)


def toml_value(v: Any) -> str:
    """One value as TOML text (numbers, booleans, strings, lists/arrays).

    Parameters
    ----------
    v : bool, int, float, str, list, tuple or ndarray
        numpy scalars and arrays are written as plain TOML values.

    Returns
    -------
    str

    Raises
    ------
    CaseFileError
        ``v`` has no TOML form.
    """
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
    """A raw case dict (``Case.raw``) as TOML text that :func:`parse_case` reads back.

    Parameters
    ----------
    raw : dict
        Values, and tables as nested dicts.
    prefix : str
        Dotted path of ``raw`` itself (for the table headers of nested tables).

    Returns
    -------
    str
    """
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
    ``true``); anything that is not valid TOML is taken as a string. The key is checked
    later, when the case is validated.

    Parameters
    ----------
    raw : dict
        Changed in place.
    item : str
        ``"plant.delay=2.5"``.

    Raises
    ------
    CaseFileError
        ``item`` is not ``KEY=VALUE`` with a dotted key, or passes through a value.
    """
    if any(ch in item for ch in "\n\r\x00"):
        raise CaseFileError(
            f"override {item!r}: one KEY=VALUE per --set, on one line (it holds a line break); "
            "pass each key as its own --set"
        )
    if "=" not in item:
        raise CaseFileError(f"override {item!r} must look like KEY=VALUE, e.g. plant.delay=2.5")
    key, _, text = item.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise CaseFileError(f"override {item!r}: the key must be dotted names like plant.delay")
    try:
        doc = tomllib.loads(f"v = {text.strip()}")
    except tomllib.TOMLDecodeError:
        value = text.strip()
    else:
        if set(doc) != {"v"}:  # the value text held more than one TOML value
            raise CaseFileError(f"override {item!r}: the value must be one TOML value")
        value = doc["v"]
    parts = key.split(".")
    node = raw
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise CaseFileError(f"override {item!r}: '{part}' is a value, not a table")
        node = nxt
    node[parts[-1]] = value


def builtin_names() -> list[str]:
    """Names of the built-in cases.

    Returns
    -------
    list of str
        ``["case1", "case2", "case3", "case4"]``.
    """
    files = resources.files(_PACKAGE)
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """TOML text of a built-in case.

    Parameters
    ----------
    name : str
        A name of :func:`builtin_names`.

    Returns
    -------
    str

    Raises
    ------
    CaseFileError
        No built-in of that name.
    """
    if name not in builtin_names():
        raise CaseFileError(
            f"no built-in case {name!r}; built-ins are {', '.join(builtin_names())}, "
            "or give a path to a .toml file"
        )
    return (resources.files(_PACKAGE) / f"{name}.toml").read_text(encoding="utf-8")


def load_case(spec: str | Path, overrides: list[str] | tuple = ()) -> Case:
    """Load a case by built-in name (``"case1"``) or by path, applying overrides.

    Parameters
    ----------
    spec : str or Path
        Built-in name or path to a TOML case file.
    overrides : list of str
        ``KEY=VALUE`` items (dotted keys, TOML values), applied before validation.

    Returns
    -------
    Case

    Raises
    ------
    CaseFileError
        No such built-in or file, or the case is not valid (the message names the key).
    """
    if not isinstance(spec, (str, Path)):
        raise CaseFileError(f"a case is a built-in name or a case-file path, got "
                            f"{type(spec).__name__}")
    if isinstance(overrides, str) or not all(isinstance(o, str) for o in overrides or ()):
        raise CaseFileError("overrides must be a list of 'KEY=VALUE' strings, e.g. "
                            "['plant.delay=2.5']")
    spec_str = str(spec)
    if spec_str in builtin_names():
        return parse_case(builtin_text(spec_str), spec_str, overrides)
    path = Path(spec_str)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        is_file = False
    if not is_file:
        shown = (spec_str if len(spec_str) <= 80
                 else f"{spec_str[:60]}... ({len(spec_str)} characters)")
        raise CaseFileError(
            f"{shown!r} is neither a built-in case ({', '.join(builtin_names())}) "
            "nor a file"
        )
    try:
        size = path.stat().st_size
        if size > MAX_CASE_BYTES:  # parsing would take minutes before any error
            raise CaseFileError(
                f"{spec_str} is {size / 2**20:.3g} MiB; a case file is text of a few KB (at "
                f"most {MAX_CASE_BYTES // 2**20} MiB): is it the right file?")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseFileError(f"cannot read {spec_str}: {exc}") from None
    return parse_case(text, str(path), overrides)


#: The largest case file read [bytes]: a 300 x 300 matrix is about 1 MB of TOML.
MAX_CASE_BYTES = 16 * 2**20


def require_case(case: Any, name: str = "case") -> Case:
    """``case`` when it is a :class:`Case`, else a :class:`CaseFileError` saying what to pass.

    Parameters
    ----------
    case : Any
    name : str
        The argument's name, for the message.

    Returns
    -------
    Case
    """
    if isinstance(case, Case):
        return case
    raise CaseFileError(f"{name} must be a Case (load_case('case1') or load_case(path)), got "
                        f"{type(case).__name__}")
