"""The controller as it runs in the loop, exported: C99 source, JSON, MAT.

Everything comes from the packed controller (:mod:`receptance.control.compiled`) and the
one description of its equations (:mod:`receptance.control.blocks`):

- **C** (:func:`c_source`): the statements of ``Controller.step``
  (:func:`receptance.control.program.body`) written as C99 for one scenario. Sizes,
  offsets and parameters are compile-time constants (hexadecimal floating literals, so
  every value is exact); the state is one fixed array in a struct; no dynamic memory, no
  libm. The same operations in the same order as the compiled Python step, so the commands
  agree bit for bit (compile without fused multiply-adds: ``-ffp-contract=off``).
- **JSON / MAT** (:func:`export_dict`): the packed arrays (what runs) and the readable
  design behind them (gains, predictor matrices, observer matrices and gains, inverse,
  excitation, sample periods, units), with a schema version. :class:`ExportedController`
  runs an export again, identically.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from receptance.control import blocks, program
from receptance.control import compiled as K
from receptance.control.codegen import C, Src
from receptance.errors import ModelError, SimulationError
from receptance.jsonable import jsonable

__all__ = ["CC_FLAGS", "SCHEMA_VERSION", "CController", "ExportedController", "c_source",
           "compile_c", "export", "export_dict", "header_sizes", "load_export", "main_source"]

#: flags for results equal to receptance's bit for bit (no fused multiply-adds)
CC_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")

#: version of the exported fields (JSON, MAT and the C header's ``CTRL_SCHEMA``)
#: 2: the packed layout I gained the compensation blocks' fields (issue 14)
SCHEMA_VERSION = 2
FORMATS = ("c", "json", "mat")
#: the C rendering's I/O: arrays of the one scenario
_C_IO = {"x": "x[{i}]", "xdot": "xdot[{i}]", "ubar": "ubar[{i}]", "u": "u_hat[{i}]",
         "exc": "ctrl_excitation(sq)"}
_INTS = {"ratio", "dd", "nh", "kn", "par", "kd", "kq", "sq", "slot", "vpos", "prh", "plh",
         "pdh", "pch", "pqr", "pql"}


def _packed(ctl: Any) -> tuple[Any, K.ControllerPack]:
    """A copy of ``ctl`` reset to one scenario and its pack (the export's initial state)."""
    c = copy.deepcopy(ctl)
    c.reset(1)
    pack = K.pack_controller(c, 1)
    if pack is None:
        raise ModelError(
            "this controller has a block the export does not know (a predictor or estimator "
            "class without a kernel_kind); export a Controller built from NoPredictor, "
            "ContinuousFSP, DiscreteFSP, UIOEstimator, Reference15Estimator or "
            "FixedBreakPoints")
    return c, pack


def excitation_table(ctl: Any, check_samples: int = 100_000) -> tuple[np.ndarray, int]:
    """The excitation per sample as one period and the number of samples it lasts.

    Returns ``(table, duration)``: sample ``s`` gets ``table[s % len(table)]`` for
    ``s < duration`` (``-1``: for ever), else 0. Checked against ``ctl.excitation(s Ts)``
    sample by sample, so the export adds exactly what the Python controller adds.

    Raises
    ------
    ModelError
        An excitation that is not periodic in whole samples.
    """
    exc = ctl.excitation
    if exc is None:
        return np.zeros(1), 0
    Ts = float(ctl.Ts)
    freq = getattr(exc, "frequency", None)
    if freq is None:
        raise ModelError("the export writes a SquareWave excitation (a periodic table); this "
                         f"controller's excitation is a {type(exc).__name__}")
    per = 1.0 / (float(freq) * Ts)
    P = int(round(per))
    if P < 1 or abs(per - P) > 1e-9 * per:
        raise ModelError(f"the excitation period {1 / freq} s is not a whole number of samples "
                         f"of Ts = {Ts} s; choose a frequency that divides 1/Ts")
    table = np.array([float(exc(s * Ts)) for s in range(P)])
    dur = exc.duration
    duration = -1 if not np.isfinite(dur) else int(np.ceil(dur / Ts - 1e-9))
    n_check = check_samples if duration < 0 else min(duration + P, check_samples)
    for s in range(n_check):
        want = float(exc(s * Ts))
        got = table[s % P] if (duration < 0 or s < duration) else 0.0
        if want != got:
            raise ModelError(f"the excitation at sample {s} ({want}) does not repeat with a "
                             f"period of {P} samples; the export cannot table it")
    return table, duration


# =============================================================================
# C
# =============================================================================
def _hex(v: float) -> str:
    return float(v).hex() if np.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")


def _c_statements(lines: list[str], I: np.ndarray) -> tuple[list[str], list[str], list[str]]:
    """The generated statements as C: (integer names, double names, body lines)."""
    ints: set[str] = set()
    dbls: set[str] = set()
    out: list[str] = []
    depth = 0
    for raw in lines:
        level = (len(raw) - len(raw.lstrip(" "))) // 4
        text = raw.strip()
        while depth > level:
            depth -= 1
            out.append("    " * (depth + 1) + "}")
        pad = "    " * (level + 1)
        text = re.sub(r"\bI\[(\d+)\]", lambda m: str(int(I[int(m.group(1))])), text)
        text = re.sub(r"\bS\[(.+?), b_0\]", r"c->S[\1]", text)
        text = text.replace("np.uint64(", "(long)(").replace("//", "/")
        text = re.sub(r"(?<![\w>])P\[", "CTRL_P[", text)
        if text == "else:":
            out[-1] = out[-1] + " else {"
            depth += 1
            continue
        if text.startswith("if ") and text.endswith(":"):
            out.append(f"{pad}if ({text[3:-1]}) {{")
            depth += 1
            continue
        m = re.match(r"([A-Za-z_]\w*) = ", text)
        if m:
            name = m.group(1)
            is_int = name in _INTS or re.match(r"o[A-Z_]", name) is not None
            (ints if is_int else dbls).add(name)
        out.append(f"{pad}{text};")
    while depth > 0:
        depth -= 1
        out.append("    " * (depth + 1) + "}")
    return sorted(ints), sorted(dbls - ints), out


def c_source(ctl: Any, name: str = "ctrl", *, precision: str = "double",
             meta: dict[str, Any] | None = None) -> tuple[str, str]:
    """The controller as C99: ``(header, source)``.

    Parameters
    ----------
    ctl : Controller
        Built from blocks the export knows; exported from its reset state (one scenario).
    name : str
        File stem and prefix (``ctrl`` gives ``ctrl.h``, ``ctrl_t``, ``ctrl_step``...).
    precision : {"double", "float"}
        Type of the state and the arithmetic (``float`` is not bit for bit with Python).
    meta : dict, optional
        Written as comments (case, design).

    Returns
    -------
    tuple of str
        The header and the source file.
    """
    if not re.fullmatch(r"[A-Za-z_]\w*", name):
        raise ModelError(f"the export name must be a C identifier, got {name!r}")
    if precision not in ("double", "float"):
        raise ModelError(f"precision must be 'double' or 'float', got {precision!r}")
    c, pack = _packed(ctl)
    st = blocks.structure(pack)
    table, duration = excitation_table(c)
    s = Src(C)
    program.body(s, st, _C_IO)
    ints, dbls, body = _c_statements(s.lines, pack.I)
    rows = pack.S.shape[0]
    n, m = c.n, c.m
    U = name.upper()
    real = precision
    notes = "".join(f" * {k}: {v}\n" for k, v in (meta or {}).items())
    header = f"""/* {name}.h -- generated by receptance (export schema {SCHEMA_VERSION}).
 * Do not edit.
 *
 * The controller of receptance's Controller.step for one scenario: predictor, estimator,
 * feedback, excitation and dead-zone inverse. Call {name}_step every {U}_DT seconds with
 * the measured displacements x[{U}_N] and velocities xdot[{U}_N]; it writes the command
 * u_hat[{U}_M]. Units: those of the case (see the export's JSON for each signal).
{notes} */
#ifndef {U}_H
#define {U}_H

#define {U}_SCHEMA {SCHEMA_VERSION}
#define {U}_N {n}          /* degrees of freedom (x, xdot each of this size) */
#define {U}_M {m}          /* inputs (u_hat of this size) */
#define {U}_STATE {rows}   /* state entries */
#define {U}_DT {_hex(c.dt)}  /* call period [s] ({c.dt:g}) */
#define {U}_TS {_hex(c.Ts)}  /* sample period of feedback, estimator, inverse [s] ({c.Ts:g}) */
#define {U}_RATIO {c.ratio}  /* calls per sample */
#define {U}_NEEDS_UBAR {int(bool(c.needs_ubar))}  /* 1: call {name}_step_measured */

typedef {real} {name}_real;

typedef struct {{
    {real} S[{U}_STATE];  /* the packed state ({rows * (8 if real == "double" else 4)} bytes) */
    long k;               /* calls since the last reset */
}} {name}_t;

void {name}_init({name}_t *c);
void {name}_reset({name}_t *c);
/* one call: x[{U}_N], xdot[{U}_N] measured now; u_hat[{U}_M] out, held for {U}_DT */
void {name}_step({name}_t *c, const double *x, const double *xdot, double *u_hat);
/* the same with the measured dead-zone output ubar[{U}_M] (reference [15] estimator) */
void {name}_step_measured({name}_t *c, const double *x, const double *xdot,
                          const double *ubar, double *u_hat);

#endif
"""
    P = pack.P
    s0 = ", ".join(_hex(v) for v in pack.S[:, 0]) or "0"
    pvals = ", ".join(_hex(v) for v in P) or "0"
    tvals = ", ".join(_hex(v) for v in table)
    names = ["ubar", *ints, *dbls]
    unused = ["    " + " ".join(f"(void){v};" for v in names[i:i + 8])
              for i in range(0, len(names), 8)]
    decl = []
    for i in range(0, len(ints), 8):
        decl.append("    long " + ", ".join(f"{v} = 0" for v in ints[i:i + 8]) + ";")
    for i in range(0, len(dbls), 8):
        decl.append(f"    {real} " + ", ".join(f"{v} = 0" for v in dbls[i:i + 8]) + ";")
    src = f"""/* {name}.c -- generated by receptance (export schema {SCHEMA_VERSION}); do not edit.
 * C99, no dynamic memory, no libm. For results equal to receptance's bit for bit compile
 * without fused multiply-adds, e.g. cc -std=c99 -O2 -ffp-contract=off -c {name}.c
 */
#include "{name}.h"

static const {real} CTRL_P[{max(P.size, 1)}] = {{{pvals}}};
static const {real} CTRL_S0[{U}_STATE] = {{{s0}}};
static const {real} CTRL_EXC[{table.size}] = {{{tvals}}};
static const long CTRL_EXC_SAMPLES = {duration};  /* -1: for ever */

static {real} ctrl_excitation(long sample)
{{
    if (CTRL_EXC_SAMPLES >= 0 && sample >= CTRL_EXC_SAMPLES) return 0;
    return CTRL_EXC[sample % {table.size}];
}}

void {name}_reset({name}_t *c)
{{
    long i;
    for (i = 0; i < {U}_STATE; i++) c->S[i] = CTRL_S0[i];
    c->k = 0;
}}

void {name}_init({name}_t *c) {{ {name}_reset(c); }}

void {name}_step_measured({name}_t *c, const double *x, const double *xdot,
                          const double *ubar, double *u_hat)
{{
    long k = c->k;
{chr(10).join(decl)}
{chr(10).join(unused)}
{chr(10).join(body)}
    c->k = k + 1;
}}

void {name}_step({name}_t *c, const double *x, const double *xdot, double *u_hat)
{{
    static const double none[{U}_M] = {{0}};
    {name}_step_measured(c, x, xdot, none, u_hat);
}}
"""
    return header, src


def main_source(name: str = "ctrl") -> str:
    """``<name>_main.c``: the controller between stdin and stdout (an example to adapt).

    Each input line holds ``x[0..N-1] xdot[0..N-1]`` and, when the controller needs it,
    ``ubar[0..M-1]``; each output line the command ``u_hat[0..M-1]`` (``%.17g``: doubles
    pass through the text exactly). The line ``reset`` resets the controller.
    """
    U = name.upper()
    return f"""/* {name}_main.c -- generated by receptance: {name} between stdin and stdout.
 * Build: cc -std=c99 -O2 -ffp-contract=off {name}.c {name}_main.c -o {name}
 * Input lines:  x[{U}_N] xdot[{U}_N] (and ubar[{U}_M] when {U}_NEEDS_UBAR), or "reset"
 * Output lines: u_hat[{U}_M]
 */
#include <stdio.h>
#include <string.h>
#include "{name}.h"

int main(void)
{{
    static {name}_t c;
    double x[{U}_N], xdot[{U}_N], ubar[{U}_M], u[{U}_M];
    char line[4096];
    int i;
    {name}_init(&c);
    for (i = 0; i < {U}_M; i++) ubar[i] = 0.0;
    while (fgets(line, sizeof line, stdin)) {{
        char *p = line;
        int used, ok = 1;
        if (strncmp(line, "reset", 5) == 0) {{ {name}_reset(&c); continue; }}
        for (i = 0; i < 2 * {U}_N + ({U}_NEEDS_UBAR ? {U}_M : 0); i++) {{
            double v;
            if (sscanf(p, "%lf%n", &v, &used) != 1) {{ ok = 0; break; }}
            p += used;
            if (i < {U}_N) x[i] = v;
            else if (i < 2 * {U}_N) xdot[i - {U}_N] = v;
            else ubar[i - 2 * {U}_N] = v;
        }}
        if (!ok) {{ fprintf(stderr, "{name}: bad input line\\n"); return 2; }}
        {name}_step_measured(&c, x, xdot, ubar, u);
        for (i = 0; i < {U}_M; i++) printf(i ? " %.17g" : "%.17g", u[i]);
        printf("\\n");
        fflush(stdout);
    }}
    return 0;
}}
"""


# =============================================================================
# JSON and MAT
# =============================================================================
def export_dict(ctl: Any, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every field of an export (docs/export.md): the packed arrays and the design.

    Parameters
    ----------
    ctl : Controller
    meta : dict, optional
        Where it came from (case name, source, design, units); stored under ``"meta"``.
    """
    c, pack = _packed(ctl)
    table, duration = excitation_table(c)
    est = c.estimator
    pred = c.predictor
    out: dict[str, Any] = {
        "schema": SCHEMA_VERSION,
        "n": c.n, "m": c.m, "Ts": c.Ts, "dt": c.dt, "ratio": c.ratio,
        "F": c.F, "G": c.G, "inverse": c.inverse, "beta": c.beta,
        "predictor_kind": getattr(pred, "kernel_kind", "none") if pred is not None else "none",
        "estimator_kind": getattr(est, "kernel_kind", "none") if est is not None else "none",
        "needs_ubar": bool(c.needs_ubar),
        "excitation_table": table, "excitation_samples": duration,
        "packed": {"S0": pack.S[:, 0], "P": pack.P, "I": pack.I},
        "meta": meta or {},
    }
    if pred is not None and hasattr(pred, "runtime_parameters"):
        out["predictor"] = {k: v for k, v in _fields(pred.runtime_parameters()).items()}
    if est is not None and hasattr(est, "runtime_parameters"):
        out["estimator"] = {k: v for k, v in _fields(est.runtime_parameters()).items()}
        out["estimator"].update(initial_right=np.asarray(est.right)[0],
                                initial_left=np.asarray(est.left)[0])
    for name in ("saturation", "backlash"):  # the compensation blocks: initial values, gains
        block = getattr(c, name, None)
        if block is not None:
            out[name] = {**{k: np.asarray(v)[0] for k, v in block.state().items()
                            if not k.endswith("history") and k != "direction"},
                         "gain": block.gain, "gain_per_sample": block.step_gain}
    return out


def _fields(obj: Any) -> dict[str, Any]:
    """Plain fields of a (frozen) dataclass of parameters, nested ones flattened."""
    import dataclasses

    if obj is None:
        return {}
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                out.update({f"{f.name}.{k}": x for k, x in _fields(v).items()})
            elif v is None or isinstance(v, (int, float, str, bool, np.ndarray, np.generic,
                                             list, tuple)):
                out[f.name] = v
            elif all(hasattr(v, a) for a in ("A", "B", "C", "D")):  # a state-space block
                out.update({f"{f.name}.{a}": np.asarray(getattr(v, a)) for a in "ABCD"})
            else:
                out.update({f"{f.name}.{k}": x for k, x in _fields(v).items()}
                           if hasattr(v, "__dict__") else {})
        return out
    if hasattr(obj, "__dict__"):
        return {k: v for k, v in vars(obj).items() if not k.startswith("_")}
    return {}


def export(ctl: Any, out_dir: str | Path, fmt: str = "c", *, name: str = "ctrl",
           precision: str = "double", meta: dict[str, Any] | None = None) -> list[Path]:
    """Write the controller: ``<name>.h`` + ``<name>.c``, ``<name>.json`` or ``<name>.mat``.

    Parameters
    ----------
    ctl : Controller
    out_dir : path-like
        Created if missing.
    fmt : {"c", "json", "mat"}
    name : str
        File stem (a C identifier).
    precision : {"double", "float"}
        C only.
    meta : dict, optional
        Where it came from (case, design, units).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ModelError
        An unknown format or a controller the export cannot write.
    SimulationError
        The folder cannot be written.
    """
    if fmt not in FORMATS:
        raise ModelError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if fmt == "c":
            h, c = c_source(ctl, name, precision=precision, meta=meta)
            paths = [out / f"{name}.h", out / f"{name}.c", out / f"{name}_main.c"]
            paths[0].write_text(h)
            paths[1].write_text(c)
            paths[2].write_text(main_source(name))
            return paths
        data = export_dict(ctl, meta)
        if fmt == "json":
            path = out / f"{name}.json"
            path.write_text(json.dumps(jsonable(data), indent=1, allow_nan=False) + "\n")
            return [path]
        from scipy.io import savemat

        path = out / f"{name}.mat"
        flat = {k: v for k, v in _flatten(data).items()}
        savemat(path, flat, long_field_names=True)
        return [path]
    except OSError as exc:
        raise SimulationError(f"cannot write the export to {out}: {exc.strerror or exc}") \
            from exc


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to MAT-friendly names (``packed_S0``); None becomes an empty array."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = re.sub(r"\W", "_", f"{prefix}{k}")
        if isinstance(v, dict):
            out.update(_flatten(v, key + "_"))
        else:
            out[key] = np.zeros(0) if v is None else v
    return out


# =============================================================================
# loading an export back
# =============================================================================
class ExportedController:
    """An exported controller run again: ``reset(batch)``, ``step(x, xdot, ubar=None)``.

    It runs the packed arrays of the export with the rendered step of
    :mod:`receptance.control.program` (numba, or interpreted), so its commands equal the
    exported controller's bit for bit. Attributes ``n``, ``m``, ``Ts``, ``dt``, ``ratio``,
    ``needs_ubar``, and ``data`` (every exported field).
    """

    def __init__(self, data: dict[str, Any], *, compiled: bool = True) -> None:
        if int(data.get("schema", -1)) != SCHEMA_VERSION:
            raise ModelError(f"export schema {data.get('schema')!r}; this receptance reads "
                             f"schema {SCHEMA_VERSION}")
        self.data = data
        self.n, self.m = int(data["n"]), int(data["m"])
        self.Ts, self.dt, self.ratio = float(data["Ts"]), float(data["dt"]), int(data["ratio"])
        self.needs_ubar = bool(data["needs_ubar"])
        pk = data["packed"]
        self._S0 = np.asarray(pk["S0"], dtype=float).ravel()
        self._P = np.asarray(pk["P"], dtype=float).ravel()
        self._I = np.asarray(pk["I"], dtype=np.int64).ravel()
        self._table = np.asarray(data["excitation_table"], dtype=float).ravel()
        self._samples = int(data["excitation_samples"])
        self.compiled = compiled
        self.reset(1)

    def _pack(self, batch: int) -> K.ControllerPack:
        pk = K.ControllerPack.from_arrays(np.repeat(self._S0[:, None], batch, axis=1),
                                          self._P, self._I)
        return pk

    def reset(self, batch: int = 1) -> None:
        """Start again for ``batch`` scenarios (the exported initial state)."""
        self.batch = int(batch)
        self.pack = self._pack(self.batch)
        self._k = 0
        self._step = (program.controller_step(self.pack, compiled=self.compiled)
                      or program.controller_step(self.pack, compiled=False))

    def excitation_value(self, sample: int) -> float:
        """The excitation of sample ``sample`` (the exported table)."""
        if self._samples >= 0 and sample >= self._samples:
            return 0.0
        return float(self._table[sample % self._table.size])

    def step(self, x: Any, xdot: Any, ubar: Any = None) -> np.ndarray:
        """One call for the batch: (batch, n) in, (batch, m) command out."""
        x = np.ascontiguousarray(x, dtype=float).reshape(self.batch, self.n)
        xdot = np.ascontiguousarray(xdot, dtype=float).reshape(self.batch, self.n)
        k = self._k
        exc = self.excitation_value(k // self.ratio) if k % self.ratio == 0 else 0.0
        if self.needs_ubar:
            if ubar is None:
                raise SimulationError("this controller needs the measured dead-zone output: "
                                      "step(x, xdot, ubar=...)")
            ub = np.ascontiguousarray(ubar, dtype=float).reshape(self.batch, self.m)
        else:
            ub = np.zeros((self.batch, 0))
        u = np.empty((self.batch, self.m))
        pk = self.pack
        self._step(pk.S, pk.P, pk.I, k, exc, x, xdot, ub, u)
        self._k = k + 1
        pk.calls = k + 1
        return u


def _unflatten_mat(d: dict[str, Any]) -> dict[str, Any]:
    def get(key: str) -> Any:
        v = d[key]
        return v.squeeze() if isinstance(v, np.ndarray) else v

    scalar = {k: (get(k).item() if np.ndim(get(k)) == 0 else get(k))
              for k in ("schema", "n", "m", "Ts", "dt", "ratio", "needs_ubar",
                        "excitation_samples")}
    return {**scalar, "excitation_table": np.atleast_1d(get("excitation_table")),
            "packed": {"S0": np.atleast_1d(get("packed_S0")), "P": np.atleast_1d(get("packed_P")),
                       "I": np.atleast_1d(get("packed_I"))}}


def load_export(path: str | Path, *, compiled: bool = True) -> ExportedController:
    """An export (``.json`` or ``.mat``) loaded back as a runnable controller.

    Raises
    ------
    ModelError
        An unknown file kind, a missing field or another schema version.
    """
    path = Path(path)
    try:
        if path.suffix == ".json":
            data = json.loads(path.read_text())
        elif path.suffix == ".mat":
            from scipy.io import loadmat

            data = _unflatten_mat(loadmat(path))
        else:
            raise ModelError(f"an export is a .json or .mat file, got {path.name}")
    except OSError as exc:
        raise ModelError(f"cannot read {path}: {exc.strerror or exc}") from exc
    except (KeyError, ValueError) as exc:
        raise ModelError(f"{path} is not a receptance export ({exc})") from exc
    try:
        return ExportedController(data, compiled=compiled)
    except KeyError as exc:
        raise ModelError(f"{path}: the export has no field {exc}") from exc


# =============================================================================
# the exported C, compiled and run from Python (tests, benchmarks, rig checks)
# =============================================================================
def compile_c(source: str | Path, *, cc: str = "cc", out: str | Path | None = None) -> Path:
    """Compile an exported ``<name>.c`` into a shared library with :data:`CC_FLAGS`.

    Parameters
    ----------
    source : path-like
        The exported ``.c`` file (its header beside it).
    cc : str
        The C compiler on ``PATH``.
    out : path-like, optional
        The library (default: the source with ``.so``).

    Returns
    -------
    pathlib.Path
        The shared library (load it with :class:`CController`).

    Raises
    ------
    SimulationError
        No C compiler, or the compiler failed (its first lines in the message).
    """
    import shutil
    import subprocess

    source = Path(source)
    exe = shutil.which(cc)
    if exe is None:
        raise SimulationError(f"no C compiler {cc!r} on PATH; install one (e.g. gcc)")
    lib = Path(out) if out is not None else source.with_suffix(".so")
    r = subprocess.run([exe, *CC_FLAGS, "-Wall", "-shared", "-fPIC", "-o", str(lib),
                        str(source)], capture_output=True, text=True)
    if r.returncode:
        raise SimulationError(f"{cc} failed on {source}: " + " ".join(r.stderr.split()[:40]))
    return lib


def header_sizes(header: str | Path) -> dict[str, int]:
    """Sizes an exported header declares: ``n``, ``m``, ``state`` (entries),
    ``real_bytes`` (8 double, 4 float) and ``state_bytes``.

    Raises
    ------
    ModelError
        The file is not a receptance export's header.
    """
    text = Path(header).read_text()
    name = Path(header).stem

    def define(key: str) -> int:
        m = re.search(rf"#define {name.upper()}_{key} (\S+)", text)
        if m is None:
            raise ModelError(f"{header} is not a receptance export (no {key})")
        return int(m.group(1))

    real = 4 if re.search(rf"typedef float {name}_real", text) else 8
    rows = define("STATE")
    return {"n": define("N"), "m": define("M"), "state": rows, "real_bytes": real,
            "state_bytes": rows * real}


class CController:
    """An exported C controller loaded with ctypes: ``reset()``, ``step(x, xdot, ubar)``.

    One scenario (the export's); ``x``, ``xdot`` of shape (n,) or (1, n). Attributes
    ``n``, ``m``, ``state_bytes``.
    """

    def __init__(self, header: str | Path, library: str | Path) -> None:
        import ctypes

        name = Path(header).stem
        sizes = header_sizes(header)
        self.n, self.m, rows = sizes["n"], sizes["m"], sizes["state"]
        real = ctypes.c_float if sizes["real_bytes"] == 4 else ctypes.c_double

        class State(ctypes.Structure):
            _fields_ = [("S", real * rows), ("k", ctypes.c_long)]

        self.state_bytes = sizes["state_bytes"]
        self._lib = ctypes.CDLL(str(library))
        self._st = State()
        self._ref = ctypes.byref(self._st)
        self._dp = ctypes.POINTER(ctypes.c_double)
        self._step = getattr(self._lib, f"{name}_step_measured")
        self._reset = getattr(self._lib, f"{name}_reset")
        getattr(self._lib, f"{name}_init")(self._ref)
        self._u = np.zeros(self.m)
        self._zero = np.zeros(self.m)

    def reset(self) -> None:
        """The exported initial state."""
        self._reset(self._ref)

    def step(self, x: Any, xdot: Any, ubar: Any = None) -> np.ndarray:
        """One call: the command (m,) (a new array)."""
        x = np.ascontiguousarray(x, dtype=float).ravel()
        xdot = np.ascontiguousarray(xdot, dtype=float).ravel()
        ub = self._zero if ubar is None else np.ascontiguousarray(ubar, dtype=float).ravel()
        u = np.empty(self.m)
        dp = self._dp
        self._step(self._ref, x.ctypes.data_as(dp), xdot.ctypes.data_as(dp),
                   ub.ctypes.data_as(dp), u.ctypes.data_as(dp))
        return u
