"""Everything designed for a case, JSON-ready (:func:`case_summary`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from receptance.control.adaptive import small_gain_check
from receptance.errors import ReceptanceError
from receptance.jsonable import jsonable
from receptance.studies.build import controller_period
from receptance.studies.cases import Case
from receptance.studies.catalogue import as_case
from receptance.studies.design import design_case
from receptance.studies.printed import compare_printed
from receptance.studies.runner import limit_cycle_analyses

__all__ = [
    "case_summary",
]


# ----------------------------------------------------------------- case summary
def _observer(case: Case) -> dict[str, Any] | None:

    c = case.compensation
    if c.kind == "none":
        return None
    Ts = controller_period(case)
    out: dict[str, Any] = {"kind": c.kind, "Ts": Ts, "beta": c.beta,
                           "gain_right": c.gain_right, "gain_left": c.gain_left,
                           "initial_right": c.initial_right, "initial_left": c.initial_left}
    if c.kind == "uio":
        d = case.delay / Ts
        zoh = case.system.zoh(Ts)
        whole = abs(d - round(d)) <= 1e-9 * max(1.0, d)
        out.update({"delay_steps": int(round(d)) if whole else None, "Ad": zoh.Ad,
                    "Bd": zoh.Bd, "Bd_pinv": zoh.Bd_pinv})
    return jsonable(out)


def _appendix_c(case: Case) -> list[Any]:

    c = case.compensation
    if c.kind not in ("uio", "reference15") or c.gain_right is None:
        return []
    Ts = controller_period(case)
    d = case.delay / Ts if c.kind == "uio" else 0.0
    if abs(d - round(d)) > 1e-9 * max(1.0, d):
        return []  # the observer cannot be built (the studies report why)
    d = int(round(d))
    reports = []
    for side, gains in (("right", c.gain_right), ("left", c.gain_left)):
        for i, g in enumerate(np.atleast_1d(gains)):
            rep = small_gain_check(float(g), Ts, d)
            import dataclasses

            reports.append(dataclasses.replace(rep, label=f"K_{side[0]}{i + 1}"))
    return reports


def _model(case: Case, dz: Any) -> dict[str, Any]:
    """The model the controller runs (``case.controller_model``) and, where it is not the
    plant (``plant.frf`` beside ``M, C, K``), the true plant's matrices."""
    ctl, sys_ = case.controller_model, case.system
    measured = case.measured_model is not None
    out: dict[str, Any] = {
        "M": ctl.M, "C": ctl.C, "K": ctl.K, "B": ctl.B, "delay": case.delay,
        "units": case.plant.units, "dead_zone": dz,
        "source": "identified from plant.frf" if measured else "plant (M, C, K, B)",
    }
    if measured and case.plant.M is not None:
        out["true_plant"] = {"M": sys_.M, "C": sys_.C, "K": sys_.K, "B": sys_.B}
    return out


def case_summary(case: Case | str | Path) -> dict[str, Any]:
    """Everything designed for a case, JSON-ready.

    Parameters
    ----------
    case : Case, str or Path
        The case (or a built-in name / path).

    Returns
    -------
    dict
        ``name``, ``description``, ``source``, ``model`` (M, C, K, B, delay, units, true
        dead zone), ``design`` (:meth:`CaseDesign.to_dict`: gains, poles, delayed-loop
        roots, FSP filter), ``observer`` (Ts, d, gains, Ad, Bd, Bd^+), ``appendix_c`` (the
        small-gain check per adaptation gain), ``limit_cycles`` (describing-function
        predictions per loop, single-input dead zones), ``printed_vs_computed`` (built-ins,
        see :func:`compare_printed`; a row that could not be computed has ``error``),
        ``errors`` (the parts that failed, ``"part: message"``; empty when all were computed:
        a failed part is ``None`` or empty in the summary, never a raise).
    """

    case = as_case(case)
    dz = None
    if case.plant.dead_zone is not None:
        dz = {"right": case.plant.dead_zone.right, "left": case.plant.dead_zone.left}
    errors: list[str] = []

    def part(name: str, fn: Any, failed: Any) -> Any:
        try:
            return fn()
        except ReceptanceError as exc:
            errors.append(f"{name}: {exc}")
            return failed

    cd = part("design", lambda: design_case(case), None)
    out: dict[str, Any] = {
        "name": case.name,
        "description": case.description,
        "source": str(case.source),
        "model": _model(case, dz),
        "design": None if cd is None else cd.to_dict(),
        "observer": part("observer", lambda: _observer(case), None),
        "appendix_c": part("appendix C", lambda: [r.to_dict() for r in _appendix_c(case)], []),
    }
    if cd is None:
        out["limit_cycles"] = {"error": "no design"}
    else:
        try:
            found = limit_cycle_analyses(case, cd.design)
            out["limit_cycles"] = {k: a.to_dict() for k, a in found.items()}
        except (ImportError, ReceptanceError) as exc:
            out["limit_cycles"] = {"error": str(exc)}
    rows = compare_printed(case)
    errors += [f"printed vs computed: {r['quantity']}: {r['error']}" for r in rows
               if r.get("error")]
    out["printed_vs_computed"] = rows
    out["errors"] = errors
    return jsonable(out)
