"""Sweep specifications: grids and random samples over case keys, and the scenario table.

Floor 4 (studies). A *spec* names one case key and the values it takes:

- grid: ``KEY=START:STOP:COUNT`` (``COUNT`` evenly spaced values, both ends included) or
  ``KEY=V1,V2,...`` (the values listed);
- random: ``KEY=uniform(LOW,HIGH)``, ``KEY=normal(MU,SIGMA)`` or ``KEY=choice(A,B,...)``.

The scenarios are the Cartesian product of the grids (last key fastest) times
``samples`` random draws; scenario ``i`` draws its random values from a generator seeded
with ``(seed, i)``, so a scenario's values do not depend on how the sweep is split into
batches or on which machine runs it. Parse errors raise
:class:`~receptance.errors.CaseFileError` saying what was expected.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, check_memory
from receptance.studies.build import BATCH_KEYS
from receptance.studies.cases import SCHEMA, Case

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "DEFAULT_PLANT_KEYS",
    "GridSpec",
    "RandomSpec",
    "Scenarios",
    "key_kind",
    "make_scenarios",
    "parse_grid",
    "parse_random",
    "scenario_seed",
]

#: Keys that change only the *true plant* (and the initial state): scenarios that differ only
#: in these run as one vectorised batch with the same controller.
DEFAULT_PLANT_KEYS: tuple[str, ...] = tuple(BATCH_KEYS)

_GRID_HELP = (
    "expected KEY=START:STOP:COUNT (COUNT >= 1 evenly spaced values, ends included, e.g. "
    "simulation.model_error.alpha_K=-0.3:0.3:25) or KEY=V1,V2,... (e.g. plant.delay=4,5,6)"
)
_RANDOM_HELP = (
    "expected KEY=uniform(LOW,HIGH), KEY=normal(MU,SIGMA) or KEY=choice(A,B,...), e.g. "
    "plant.dead_zone.right=uniform(0.2,1.5)"
)
_DISTS = ("uniform", "normal", "choice")
#: Memory one scenario takes at least, in bytes: its row of the scenario table (about 130
#: bytes per key, measured), its share of the batches and its row of the results.
_SCENARIO_BYTES = 512
_SWEEP_ADVICE = "use fewer grid values or --samples, or split the sweep into several runs"


def key_kind(key: str) -> Any:
    """The schema kind of a dotted case key (``"float"``, ``"vector"``, ...).

    Raises
    ------
    CaseFileError
        The key is not a case key, or it names a table.
    """
    if not key or any(not p for p in key.split(".")):
        raise CaseFileError(f"sweep key {key!r}: expected a dotted case key like plant.delay")
    path, _, leaf = key.rpartition(".")
    keys = SCHEMA.get(path)
    if keys is None or leaf not in keys:
        if key in SCHEMA:
            raise CaseFileError(f"sweep key {key!r} is a table; name one of its keys")
        allowed = sorted(
            f"{p}.{k}" if p else k
            for p, ks in SCHEMA.items()
            for k, (kind, _, _) in ks.items()
            if kind in ("float", "int", "vector") or isinstance(kind, tuple)
        )
        import difflib

        near = difflib.get_close_matches(key, allowed, n=5, cutoff=0.5)
        hint = (f"did you mean {', '.join(near)}?" if near else
                f"sweepable keys are numbers or choices of the case, e.g. "
                f"{', '.join(allowed[:6])} (all {len(allowed)}: docs/case-files.md)")
        raise CaseFileError(f"sweep key {key!r} is not a case key; {hint}")
    return keys[leaf][0]


def _number(text: str, what: str, help_: str) -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise CaseFileError(f"{what}: {text.strip()!r} is not a number; {help_}") from None
    if not math.isfinite(value):
        raise CaseFileError(f"{what}: {text.strip()!r} is not finite; {help_}")
    return value


def _split_spec(item: str, help_: str, what: str) -> tuple[str, str]:
    if not isinstance(item, str) or "=" not in item:
        raise CaseFileError(f"{what} {item!r}: {help_}")
    key, _, text = item.partition("=")
    key, text = key.strip(), text.strip()
    if not text:
        raise CaseFileError(f"{what} {item!r}: no values after '='; {help_}")
    return key, text


def _check_numeric(key: str, kind: Any, item: str, what: str) -> None:
    if kind not in ("float", "int", "vector"):
        raise CaseFileError(
            f"{what} {item!r}: key {key!r} is not numeric; use choice(...) for it"
        )


@dataclass(frozen=True)
class GridSpec:
    """A grid over one key.

    Attributes
    ----------
    key : str
        Dotted case key.
    values : tuple of float
        The grid values, in order.
    text : str
        The spec as given.
    """

    key: str
    values: tuple[float, ...]
    text: str = ""

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class RandomSpec:
    """A random distribution over one key.

    Attributes
    ----------
    key : str
    dist : {"uniform", "normal", "choice"}
    params : tuple
        ``(low, high)``, ``(mu, sigma)`` or the choices.
    text : str
    """

    key: str
    dist: str
    params: tuple[Any, ...]
    text: str = ""

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from ``rng``."""
        if self.dist == "uniform":
            return float(rng.uniform(self.params[0], self.params[1]))
        if self.dist == "normal":
            return float(rng.normal(self.params[0], self.params[1]))
        return self.params[int(rng.integers(len(self.params)))]


def parse_grid(item: str) -> GridSpec:
    """Parse ``KEY=START:STOP:COUNT`` or ``KEY=V1,V2,...``.

    Raises
    ------
    CaseFileError
        With a message that says what is expected.
    """
    what = "--grid"
    key, text = _split_spec(item, _GRID_HELP, what)
    kind = key_kind(key)
    _check_numeric(key, kind, item, what)
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise CaseFileError(f"{what} {item!r}: {_GRID_HELP}")
        start = _number(parts[0], f"{what} {item!r} START", _GRID_HELP)
        stop = _number(parts[1], f"{what} {item!r} STOP", _GRID_HELP)
        try:
            count = int(parts[2].strip())
        except ValueError:
            raise CaseFileError(
                f"{what} {item!r}: COUNT {parts[2].strip()!r} is not a whole number; {_GRID_HELP}"
            ) from None
        if count < 1:
            raise CaseFileError(f"{what} {item!r}: COUNT must be >= 1; {_GRID_HELP}")
        check_memory(count * _SCENARIO_BYTES, f"{what} {item!r}: {count} scenarios",
                     _SWEEP_ADVICE, CaseFileError)
        if count == 1 and start != stop:
            raise CaseFileError(
                f"{what} {item!r}: COUNT = 1 needs START = STOP (one value); {_GRID_HELP}"
            )
        values = tuple(float(v) for v in np.linspace(start, stop, count))
    else:
        values = tuple(
            _number(p, f"{what} {item!r}", _GRID_HELP) for p in text.strip("[]").split(",")
        )
    if kind == "int":
        values = _as_ints(values, key, item, what)
    return GridSpec(key=key, values=values, text=item)


def _as_ints(values: tuple[float, ...], key: str, item: str, what: str) -> tuple[float, ...]:
    out = []
    for v in values:
        if v != round(v):
            raise CaseFileError(f"{what} {item!r}: key {key!r} takes whole numbers, got {v!r}")
        out.append(float(round(v)))
    return tuple(out)


_CALL = re.compile(r"^\s*([A-Za-z_]+)\s*\((.*)\)\s*$", re.S)


def _choice_value(text: str, item: str) -> Any:
    text = text.strip()
    if not text:
        raise CaseFileError(f"--random {item!r}: empty choice; {_RANDOM_HELP}")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text  # a bare word, e.g. choice(partial,full)
    if isinstance(value, float) and not math.isfinite(value):
        raise CaseFileError(f"--random {item!r}: choice {text!r} is not finite")
    return value


def parse_random(item: str) -> RandomSpec:
    """Parse ``KEY=uniform(LOW,HIGH)``, ``KEY=normal(MU,SIGMA)`` or ``KEY=choice(A,B,...)``.

    Raises
    ------
    CaseFileError
        With a message that says what is expected.
    """
    what = "--random"
    key, text = _split_spec(item, _RANDOM_HELP, what)
    kind = key_kind(key)
    match = _CALL.match(text)
    if not match:
        raise CaseFileError(f"{what} {item!r}: {_RANDOM_HELP}")
    dist = match.group(1).lower()
    if dist not in _DISTS:
        raise CaseFileError(
            f"{what} {item!r}: unknown distribution {match.group(1)!r}; {_RANDOM_HELP}"
        )
    args = [a for a in match.group(2).split(",")]
    if dist == "choice":
        params = tuple(_choice_value(a, item) for a in args)
        if kind in ("float", "int", "vector"):
            for p in params:
                if isinstance(p, bool) or not isinstance(p, (int, float)):
                    raise CaseFileError(
                        f"{what} {item!r}: key {key!r} is numeric; choice {p!r} is not a number"
                    )
            params = tuple(float(p) for p in params)
            if kind == "int":
                params = _as_ints(params, key, item, what)
        return RandomSpec(key=key, dist=dist, params=params, text=item)
    _check_numeric(key, kind, item, what)
    if kind == "int":
        raise CaseFileError(
            f"{what} {item!r}: key {key!r} takes whole numbers; use choice(...) for it"
        )
    if len(args) != 2:
        raise CaseFileError(
            f"{what} {item!r}: {dist}() takes 2 numbers, got {len(args)}; {_RANDOM_HELP}"
        )
    a, b = (_number(x, f"{what} {item!r}", _RANDOM_HELP) for x in args)
    if dist == "uniform" and not a < b:
        raise CaseFileError(f"{what} {item!r}: uniform(LOW,HIGH) needs LOW < HIGH")
    if dist == "normal" and not b > 0:
        raise CaseFileError(f"{what} {item!r}: normal(MU,SIGMA) needs SIGMA > 0")
    return RandomSpec(key=key, dist=dist, params=(a, b), text=item)


def scenario_seed(seed: int, index: int) -> int:
    """A 32-bit seed for scenario ``index`` of a sweep seeded with ``seed``."""
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


@dataclass
class Scenarios:
    """The scenario table of a sweep.

    Attributes
    ----------
    keys : list of str
        Swept keys, grids first then random keys (the table's value columns).
    values : dict
        Key -> list of values, one per scenario (floats, or the choices).
    noise_seeds : list of int or None
        Per-scenario ``simulation.noise.seed`` (only when the case has sensor noise and the
        sweep does not set the seed itself).
    grid_shape : tuple of int
        Sizes of the grids (empty without grids).
    samples : int
        Random draws (or repetitions) per grid point.
    """

    keys: list[str]
    values: dict[str, list[Any]]
    noise_seeds: list[int] | None
    grid_shape: tuple[int, ...]
    samples: int
    specs: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(np.prod(self.grid_shape, dtype=int)) * self.samples

    def overrides(self, index: int) -> dict[str, Any]:
        """``{key: value}`` of scenario ``index`` (scalars, before vector expansion)."""
        out = {k: self.values[k][index] for k in self.keys}
        if self.noise_seeds is not None:
            out["simulation.noise.seed"] = self.noise_seeds[index]
        return out


def make_scenarios(
    case: Case,
    grid: list[str] | tuple[str, ...] = (),
    random: list[str] | tuple[str, ...] = (),
    samples: int | None = None,
    seed: int = 0,
) -> Scenarios:
    """Expand grid and random specs into the scenario table.

    Parameters
    ----------
    case : Case
    grid, random : list of str
        Specs (see the module docstring).
    samples : int, optional
        Random draws per grid point (required with ``random``; without it, repetitions
        of every grid point, which differ only in their noise seed). Default 1.
    seed : int
        Sweep seed: scenario ``i`` draws from ``default_rng(SeedSequence([seed, i]))``.

    Raises
    ------
    CaseFileError
        Bad specs, a key given twice, or ``random`` without ``samples``.
    """
    grids = [g if isinstance(g, GridSpec) else parse_grid(g) for g in grid]
    rands = [r if isinstance(r, RandomSpec) else parse_random(r) for r in random]
    keys = [g.key for g in grids] + [r.key for r in rands]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise CaseFileError(f"sweep key(s) given more than once: {', '.join(dup)}")
    if not keys and samples is None:
        raise CaseFileError("a sweep needs at least one --grid or --random spec (or --samples)")
    if rands and samples is None:
        raise CaseFileError("--random needs --samples N (how many draws)")
    if samples is None:
        samples = 1
    if isinstance(samples, bool) or int(samples) != samples or samples < 1:
        raise CaseFileError(f"--samples must be a whole number >= 1, got {samples!r}")
    samples = int(samples)
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise CaseFileError(f"--seed must be a whole number >= 0, got {seed!r}")
    shape = tuple(len(g) for g in grids)
    total = math.prod(shape) * samples
    check_memory(total * _SCENARIO_BYTES * max(1, len(keys)), f"a sweep of {total} scenarios",
                 _SWEEP_ADVICE, CaseFileError)
    values: dict[str, list[Any]] = {k: [] for k in keys}
    grid_points = list(np.ndindex(*shape)) if shape else [()]
    index = 0
    for point in grid_points:
        for _ in range(samples):
            for g, j in zip(grids, point, strict=True):
                values[g.key].append(g.values[j])
            if rands:
                rng = np.random.default_rng(np.random.SeedSequence([int(seed), index]))
                for r in rands:
                    values[r.key].append(r.draw(rng))
            index += 1
    assert index == total
    noise_seeds = None
    if case.simulation.noise is not None and "simulation.noise.seed" not in keys:
        noise_seeds = [scenario_seed(seed, i) for i in range(total)]
    return Scenarios(
        keys=keys,
        values=values,
        noise_seeds=noise_seeds,
        grid_shape=shape,
        samples=samples,
        specs=[g.text for g in grids] + [r.text for r in rands],
    )
