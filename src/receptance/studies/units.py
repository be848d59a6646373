"""Axis units of a case (the built-ins' own, SI, or the case's ``plant.units``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from receptance.studies.cases import Case, builtin_names

__all__ = [
    "Units",
    "case_units",
    "is_builtin",
]


@dataclass(frozen=True)
class Units:
    """Units for axis labels.

    Attributes
    ----------
    dof : list of str
        Unit of each displacement (``"m"``, ``"rad"``, ``"in"``); empty strings for none.
    control : str
        Unit of ``v`` and ``u_bar`` (``"N"``, ``"N·m"``, ``"pdl"``).
    note : str
        Free text shown under the figures (e.g. the ``plant.units`` of a user's case).
    """

    dof: list[str] = field(default_factory=list)
    control: str = ""
    note: str = ""

    def x(self, i: int) -> str:
        """Unit of ``x_i`` (0-based), ``""`` if unknown."""
        return self.dof[i] if i < len(self.dof) else ""

    def xdot(self, i: int) -> str:
        """Unit of ``x'_i``."""
        u = self.x(i)
        return f"{u}/s" if u else ""



# ------------------------------------------------------------------------- units
def case_units(case: Case) -> Any:
    """Axis units of a case: the built-ins' own, SI (m, N) or the case's ``plant.units``.

    Parameters
    ----------
    case : Case

    Returns
    -------
    Units
    """

    n = case.n
    if is_builtin(case):
        if case.name == "case3":
            return Units(dof=["rad"] * n, control="N·m")
        if case.name == "case4":
            return Units(dof=["in"] + ["rad"] * (n - 1), control="pdl")
        return Units(dof=["m"] * n, control="N")
    units = str(case.plant.units)
    if units.strip().upper() == "SI":
        return Units(dof=["m"] * n, control="N")
    return Units(dof=[""] * n, control="", note=units)


def is_builtin(case: Case) -> bool:
    """Whether ``case`` is one of the built-in Chapter-4 cases, unchanged in name."""
    return case.source in builtin_names() and case.name == case.source
