"""Case files: a TOML description of a whole study, and the four built-in test cases.

A case is given by built-in name (``case1`` ... ``case4``) or by path. It is validated
once, at the door, into a typed :class:`Case`: every key against :data:`SCHEMA`
(unknown keys, wrong types and wrong shapes raise
:class:`~receptance.errors.CaseFileError` naming the key and what was expected), then
the keys together. Inside, the tables are attributes (``case.plant.delay``,
``case.plant.dead_zone``, ``case.compensation.kind``, ``case.simulation.noise``); dotted
keys stay the language of changes (:meth:`Case.with_changes`, ``--set KEY=VALUE``).
The format is documented in ``docs/case-files.md``.

Modules: :mod:`.schema` (the keys and the check of one value), :mod:`.model` (the typed
case), :mod:`.loader` (built-ins, files, overrides, TOML out).
"""

from __future__ import annotations

from receptance.studies.cases.loader import (
    apply_override,
    builtin_names,
    builtin_text,
    load_case,
    parse_case,
    to_toml,
    toml_value,
)
from receptance.studies.cases.model import (
    Case,
    CompensationSpec,
    DeadZoneSpec,
    DesignSpec,
    ExcitationSpec,
    ModelErrorSpec,
    PlantSpec,
    PredictorSpec,
    SensorNoiseSpec,
    SimulationSpec,
)
from receptance.studies.cases.schema import SCHEMA

__all__ = [
    "SCHEMA",
    "Case",
    "CompensationSpec",
    "DeadZoneSpec",
    "DesignSpec",
    "ExcitationSpec",
    "ModelErrorSpec",
    "PlantSpec",
    "PredictorSpec",
    "SensorNoiseSpec",
    "SimulationSpec",
    "apply_override",
    "builtin_names",
    "builtin_text",
    "load_case",
    "parse_case",
    "to_toml",
    "toml_value",
]
