"""Printed against computed: every number of the dissertation a case reproduces, side by side."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import ReceptanceError
from receptance.models.system import SecondOrderSystem
from receptance.studies.cases import Case
from receptance.studies.catalogue import as_case, derive_case
from receptance.studies.design import design_filter, design_gains
from receptance.studies.runner import StudyResult, limit_cycle_analyses
from receptance.studies.units import is_builtin

__all__ = [
    "compare_printed",
]


# --------------------------------------------------------- printed vs computed
class _Missing:
    """Stands for a value that could not be computed; any attribute of it is itself."""

    def __init__(self, reason: str) -> None:
        self.reason = reason

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return self


def _attempt(fn: Any, what: str) -> Any:
    """``fn()``, or a :class:`_Missing` that says why not."""
    try:
        return fn()
    except ReceptanceError as exc:
        return _Missing(f"{what}: {exc}")


def _failed(quantity: str, printed: list[str], error: str, note: str = "",
            source: str = "") -> dict[str, Any]:
    """A row that could not be computed: ``agree`` False, ``error`` says why."""
    return {"quantity": quantity, "printed": " ".join(printed), "computed": None,
            "max_abs_difference": None, "agree": False, "note": note, "source": source,
            "error": error}


def _add(rows: list[dict[str, Any]], quantity: str, printed: list[str], computed: Any,
         note: str = "", source: str = "") -> None:
    """Append the row of ``quantity``; one that cannot be computed is appended as failed."""
    if isinstance(computed, _Missing):
        rows.append(_failed(quantity, printed, computed.reason, note, source))
        return
    try:
        rows.append(_row(quantity, printed, computed, note, source))
    except (ValueError, TypeError) as exc:
        rows.append(_failed(quantity, printed, str(exc), note, source))


def _decimals(text: str) -> int:
    t = text.strip().lstrip("+-")
    return len(t.split(".")[1]) if "." in t else 0


def _row(quantity: str, printed: list[str], computed: Any, note: str = "",
         source: str = "") -> dict[str, Any]:
    """Compare computed numbers with printed ones to the printed precision (half a unit in
    the last printed digit)."""
    c = np.asarray(computed, dtype=float).ravel()
    pv = np.array([float(x) for x in printed])
    if c.size != pv.size:
        raise ValueError(f"{quantity}: {pv.size} printed values, {c.size} computed")
    tol = np.array([0.5 * 10.0 ** -_decimals(x) for x in printed]) * (1 + 1e-9) + 1e-12
    diff = np.abs(c - pv)
    digits = max(_decimals(x) for x in printed) + 2
    return {
        "quantity": quantity,
        "printed": " ".join(printed),
        "computed": " ".join(f"{v:.{digits}f}" for v in c),
        "max_abs_difference": float(np.max(diff)),
        "agree": bool(np.all(diff <= tol)),
        "note": note,
        "source": source,
    }


def _eig_parts(system: SecondOrderSystem, printed: list[tuple[str, str]]) -> np.ndarray:
    poles = system.poles
    out = []
    for re_, im_ in printed:
        target = complex(float(re_), float(im_))
        k = int(np.argmin(np.abs(poles - target)))
        out += [poles[k].real, poles[k].imag]
    return np.array(out)


def _eig_rows(case: Case, printed: list[tuple[str, str]],
              notes: dict[int, str] | None = None) -> list[dict[str, Any]]:
    """One row per printed eigenvalue pair (re, im of the upper member)."""
    notes = notes or {}
    rows = []
    for k, pair in enumerate(printed):
        rows.append(_row(f"open-loop eigenvalue pair {2 * k + 1},{2 * k + 2} (re, im)",
                         list(pair), _eig_parts(case.system, [pair]), notes.get(k, ""),
                         "SecondOrderSystem.poles"))
    return rows


def compare_printed(case: Case | str | Path, studies: dict[str, StudyResult] | None = None
                    ) -> list[dict[str, Any]]:
    """Numbers printed in §4.2 against the ones our code computes now, for a built-in case.

    Parameters
    ----------
    case : Case, str or Path
    studies : dict of StudyResult, optional
        Results by study name; with Test case IV's ``limit_cycle`` study the simulated
        limit-cycle amplitude and frequency are compared as well.

    Returns
    -------
    list of dict
        One row per quantity: ``quantity``, ``printed``, ``computed``,
        ``max_abs_difference``, ``agree`` (within half a unit of the last printed digit),
        ``note`` (the ERRATA entry that explains a difference), ``source`` (what computed
        it). Empty for a user's case.
    """
    case = as_case(case)
    if not is_builtin(case):
        return []
    rows: list[dict[str, Any]] = []
    d = _attempt(lambda: design_gains(case), "the design failed")
    filt = _attempt(lambda: design_filter(case), "the predictor filter failed")
    if filt is None:
        filt = _Missing(f"no FSP filter (predictor.kind = {case.predictor.kind!r})")
    if case.name in ("case1", "case2"):
        rows += _eig_rows(case, [("0", "1"), ("-1", "2")])
    if case.name == "case1":
        _add(rows, "F1 (delay-free design)", ["-2", "-2"], d.F, source="design_gains")
        _add(rows, "G1", ["-1", "-1"], d.G, source="design_gains")
        d2 = _attempt(lambda: design_gains(derive_case(case, {"design.delay_aware": True})),
                      "the delay-aware design failed")
        _add(rows, "F2 (delay-aware design of [32], tau = 5 s)", ["-0.0103", "-0.0103"],
                   d2.F, "E25", "design_gains, design.delay_aware = true")
        _add(rows, "G2", ["-0.0213", "-0.0213"], d2.G, "E25", "same")
        _add(rows, "phi(s) numerator", ["-0.3894", "0.1503", "1"], filt.num,
                   source="design_filter")
        _add(rows, "phi(s) denominator (0.5 s + 1)^3, expanded",
                   ["0.125", "0.75", "1.5", "1"], filt.den, source="design_filter")
        zoh = case.system.zoh(float(case.compensation.Ts))
        ad = ["0.9858", "0.0092", "0.0949", "0.0050", "0.0092", "0.9858", "0.0050", "0.0949",
              "-0.2746", "0.1748", "0.8960", "0.0990", "0.1748", "-0.2746", "0.0990", "0.8960"]
        _add(rows, "Ad (Ts = 0.1 s, 16 entries by rows)", ad, zoh.Ad,
                   source="SecondOrderSystem.zoh")
        _add(rows, "Bd", ["0.0048", "0.00016", "0.0949", "0.0050"], zoh.Bd,
                   "E43: 0.00016 is 0.000166 truncated", "SecondOrderSystem.zoh")
        _add(rows, "Bd^+", ["0.5339", "0.0184", "10.4861", "0.5501"], zoh.Bd_pinv,
                   source="SecondOrderSystem.zoh")
    elif case.name == "case2":
        _add(rows, "F (alpha = [1 0.5])", ["-0.5714", "-0.5714", "-0.2857", "-0.2857"],
                   d.F, "E23", "design_gains")
        _add(rows, "G", ["-0.2857", "-0.2857", "-0.1429", "-0.1429"], d.G, "E23",
                   "design_gains")
    elif case.name == "case3":
        e38 = ("E38: M11 = 0.00474 (printed 0.047); the other entries are rounded too, "
               "agreement 1e-4 relative")
        rows += _eig_rows(case, [("-1.0382", "38.2093"), ("-1.1966", "7.3248")],
                          {0: e38, 1: e38})
        _add(rows, "F", ["-0.0279", "0.0297"], d.F, "E38", "design_gains")
        _add(rows, "G", ["1.5767", "-1.5038"], d.G,
                   "E38: 0.05 % off, rounding of the printed M, C, K", "design_gains")
        _add(rows, "phi(s) numerator", ["-0.0005130", "-0.02523", "1"], filt.num,
                   "E39: a2 = -0.0005103 (digits transposed)", "design_filter")
    elif case.name == "case4":
        rows += _eig_rows(case, [("-0.8848", "8.4415"), ("0.0947", "2.5229"),
                                 ("-0.9180", "1.7660")], {2: "E40: 1.7660 is 1.7606 transposed"})
        _add(rows, "F (sampled design, Ts = 0.1 s)", ["-40.025", "-3.9307", "-7.0637"],
                   d.F, "E19, E42: -40.0245 rounds to -40.024", "design_gains")
        _add(rows, "G", ["-3.8827", "7.1916", "0.5330"], d.G,
                   "E19, N1: G1 = -3.882756 rounds to -3.8828: the text truncated it",
                   "design_gains")
        _add(rows, "phi(z) numerator", ["1", "-1.273", "-0.6766", "1.011"], filt.num,
                   "E41: a = e^-0.5 (0.6065 gives -0.6776)", "design_filter")
        _add(rows, "phi(z) denominator", ["1", "-1.82", "1.104", "-0.2231"], filt.den,
                   "E41", "design_filter")
        try:
            if isinstance(d, _Missing):
                raise ValueError(d.reason)
            lc = limit_cycle_analyses(case, d)["delay-free"].limit_cycles
        except ImportError:  # pragma: no cover
            lc = []
        except (ReceptanceError, ValueError, KeyError) as exc:
            lc = []
            rows.append(_failed("limit-cycle prediction (delay-free loop)", [], str(exc)))
        if lc:
            a = lc[0]
            src = "nonlinear.analyze_limit_cycles (delay-free loop)"
            _add(rows, "Nyquist crossing of -1/N(A)", ["-10.6"], [a.crossing.real],
                       "E15: exact -10.652", src)
            _add(rows, "limit-cycle frequency [rad/s]", ["2.53"], [a.omega], source=src)
            _add(rows, "N(A) at the crossing", ["0.094"], [a.describing_function],
                       source=src)
            _add(rows, "DF amplitude A of v [pdl]", ["0.615"], [a.amplitude], source=src)
        if studies and "limit_cycle" in studies:
            m = studies["limit_cycle"].scenarios[0].metrics
            osc = (m.get("v_oscillation") or [{}])[0]
            if osc.get("amplitude") is not None:
                _add(rows, "simulated steady amplitude of v [pdl] (Fig. 4.41 A)",
                           ["0.615"], [osc["amplitude"]],
                           "E16: the DF uses the delay-free loop; the discrete FSP loop "
                           "(model driven by v) oscillates at a larger amplitude",
                           "run_study(case4, 'limit_cycle')")
            if osc.get("omega") is not None:
                _add(rows, "simulated limit-cycle frequency [rad/s]", ["2.53"],
                           [osc["omega"]], "E16", "run_study(case4, 'limit_cycle')")
    return rows
