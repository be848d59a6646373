"""Measured receptances: FRF files in, a modal model out, design without ``M``, ``C``, ``K``.

The receptance method needs only ``H(s)``, which a modal test measures (§2.1 of the
dissertation). This module is the measured path:

1. **Data** (:class:`FRFData`): read CSV (:func:`read_frf_csv`) or Universal File
   Format dataset 58 (:func:`read_frf_uff`, optional ``pyuff``), receptance,
   mobility or accelerance, Hz or rad/s (stored as receptance on rad/s), estimate
   them from force and response time records (:func:`estimate_frf`, H1/H2 with
   coherence; :func:`read_time_csv`, :func:`read_time_uff`), or make synthetic data
   of a known system (:func:`synthetic_frf`).
2. **Identification** (:func:`identify`): poles by the polyreference least-squares
   complex-frequency method with a stabilisation diagram and an automatic choice
   of the modes (:func:`stabilisation_diagram`), then residues and residual terms
   by linear least squares (:func:`fit_residues`), mode shapes from the rank-one
   residues.
3. **Model** (:class:`ModalModel`): ``n``, ``m``, ``B``, ``receptance_input(s)``
   (``H(s) B`` at any complex ``s``), ``receptance(s)`` (full ``H``, measured or by
   reciprocity), ``eig()`` (poles, right eigenvectors), ``perturbed_receptance``
   (eq. 2.45), ``sampled_receptance_input`` (ZOH ``H(z) B``, ``H_d(z) B``) and, for a
   complete model, ``first_order``, ``zoh`` and ``to_system``.
4. **Accuracy** (:func:`noise_study`): how pole identification and a design made
   from the identified model degrade with measurement noise.

Figures are in :mod:`receptance.plots.frf`; the formats and assumptions are in
``docs/frf.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import DataError
from receptance.models.frf.data import (
    FREQ_UNITS,
    QUANTITIES,
    FRFData,
    from_receptance,
    read_frf_csv,
    read_frf_uff,
    read_uff_sets,
    synthetic_frf,
    to_receptance,
    write_frf_csv,
    write_frf_uff,
)
from receptance.models.frf.estimate import (
    ESTIMATORS,
    FRFEstimate,
    TimeRecords,
    estimate_frf,
    read_time_csv,
    read_time_uff,
)
from receptance.models.frf.lscf import StabilisationDiagram, lscf_poles, stabilisation_diagram
from receptance.models.frf.modal import ModalFit, ModalModel, fit_residues, identify, refine_poles
from receptance.models.system import SecondOrderSystem

__all__ = [
    "ESTIMATORS",
    "FREQ_UNITS",
    "QUANTITIES",
    "FRFData",
    "FRFEstimate",
    "ModalFit",
    "ModalModel",
    "NoiseStudy",
    "StabilisationDiagram",
    "TimeRecords",
    "estimate_frf",
    "fit_residues",
    "from_receptance",
    "identify",
    "lscf_poles",
    "match_poles",
    "noise_study",
    "read_frf",
    "read_frf_csv",
    "read_frf_uff",
    "read_time_csv",
    "read_time_uff",
    "refine_poles",
    "stabilisation_diagram",
    "synthetic_frf",
    "to_receptance",
    "write_frf_csv",
    "write_frf_uff",
]

Design = Callable[[ModalModel, list[complex], list[complex]], Any]

_CSV_SUFFIXES = (".csv", ".txt")
_UFF_SUFFIXES = (".uff", ".unv", ".uf")


_TIME_OPTIONS = ("estimator", "nperseg", "noverlap", "window", "f_max", "exponential")


def read_frf(path: str | Path, **kwargs: Any) -> FRFData:
    """Read an FRF file, CSV or UFF 58 by its suffix (what a case file's ``frf`` names).

    Files of time records (a CSV whose first column is ``time``, UFF datasets 58 of
    function type 1) are turned into FRFs by :func:`estimate_frf` (H1, Hann, 1 Hz lines
    unless told otherwise).

    Parameters
    ----------
    path : str or Path
        ``.csv``/``.txt`` go to :func:`read_frf_csv` (or :func:`read_time_csv`),
        ``.uff``/``.unv``/``.uf`` to :func:`read_frf_uff` (or :func:`read_time_uff`).
    **kwargs
        Passed to the reader (``quantity``, ``B``, ``dofs``, and for CSV ``freq_unit``,
        ``phase_unit``); for time records ``estimator``, ``nperseg``, ``noverlap``,
        ``window``, ``f_max`` go to :func:`estimate_frf`.

    Returns
    -------
    FRFData
    """
    if not isinstance(path, (str, Path)):
        raise DataError(f"an FRF file is named by a path (str or Path), got {path!r}")
    suffix = Path(path).suffix.lower()
    time_kw = {k: kwargs.pop(k) for k in _TIME_OPTIONS if k in kwargs}
    if suffix in _CSV_SUFFIXES:
        if _csv_is_time(path):
            if kwargs.get("B") is not None or kwargs.get("dofs") is not None:
                raise DataError("time records name the forced and measured DoFs (F<j>, "
                                "X<i>); B and dofs are not used")
            return estimate_frf(read_time_csv(path), **time_kw).data
        if time_kw:
            raise DataError(f"{', '.join(time_kw)}: only for time records, and "
                            f"{str(path)!r} holds FRFs")
        return read_frf_csv(path, **kwargs)
    if suffix in _UFF_SUFFIXES:
        sets = read_uff_sets(path)
        sets58 = [s for s in sets if int(s.get("type", -1)) == 58]
        if sets58 and all(int(s.get("func_type", 0)) == 1 for s in sets58):
            if kwargs.get("B") is not None or kwargs.get("dofs") is not None:
                raise DataError(f"{path}: time records name the forced and measured DoFs; "
                                "B and dofs are not used")
            return estimate_frf(read_time_uff(path, sets58), **time_kw).data
        if time_kw:
            raise DataError(f"{', '.join(time_kw)}: only for time records, and "
                            f"{str(path)!r} holds FRFs")
        return read_frf_uff(path, sets=sets, **kwargs)
    raise DataError(
        f"cannot tell the format of {str(path)!r} from its suffix; use "
        f"{', '.join(_CSV_SUFFIXES)} for CSV or {', '.join(_UFF_SUFFIXES)} for UFF 58"
    )


def _csv_is_time(path: str | Path) -> bool:
    """Whether a CSV file's header row starts with a ``time`` column."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(65536)
    except OSError:
        return False  # the reader says why
    text = head.decode("utf-8-sig", errors="replace")
    for line in text.splitlines():
        s = line.strip()
        if s and not s.startswith("#"):
            return s.split(",")[0].strip().lower() in ("time", "t")
    return False


def match_poles(found: Any, reference: Any) -> np.ndarray:
    """Relative distance from each reference pole to the nearest found pole.

    Parameters
    ----------
    found, reference : array_like of complex

    Returns
    -------
    ndarray, shape like ``reference``
        ``min_j |found_j - ref_i| / |ref_i|`` (``inf`` if nothing was found).
    """
    f = np.asarray(found, dtype=complex).ravel()
    r = np.asarray(reference, dtype=complex).ravel()
    if f.size == 0:
        return np.full(r.shape, np.inf)
    return np.min(np.abs(r[:, None] - f[None, :]), axis=1) / np.abs(r)


@dataclass(frozen=True)
class NoiseStudy:
    """Errors against noise level, one row per level, one column per trial.

    Attributes
    ----------
    noise : ndarray, shape (L,)
        Relative noise levels.
    pole_error : ndarray, shape (L, trials)
        Largest relative error of the identified poles (``Im > 0``).
    assigned_error : ndarray or None, shape (L, trials)
        Largest relative distance from a target to the nearest closed-loop pole of
        the *true* system with the gains designed from the identified model.
    spillover_error : ndarray or None, shape (L, trials)
        The same for the open-loop poles that were to stay.
    """

    noise: np.ndarray
    pole_error: np.ndarray
    assigned_error: np.ndarray | None
    spillover_error: np.ndarray | None

    def rows(self) -> list[dict[str, float]]:
        """Median and worst over trials, per noise level (fractions, not percent)."""
        out = []
        for i, lvl in enumerate(self.noise):
            row = {
                "noise": float(lvl),
                "pole_error_median": float(np.median(self.pole_error[i])),
                "pole_error_max": float(np.max(self.pole_error[i])),
            }
            if self.assigned_error is not None and self.spillover_error is not None:
                row["assigned_error_median"] = float(np.median(self.assigned_error[i]))
                row["assigned_error_max"] = float(np.max(self.assigned_error[i]))
                row["spillover_error_median"] = float(np.median(self.spillover_error[i]))
                row["spillover_error_max"] = float(np.max(self.spillover_error[i]))
            out.append(row)
        return out

    def table(self) -> str:
        """A Markdown table of :meth:`rows`, errors in percent."""
        rows = self.rows()
        keys = [k for k in rows[0] if k != "noise"]
        head = "| noise % | " + " | ".join(k.replace("_", " ") + " %" for k in keys) + " |"
        sep = "|" + "---|" * (len(keys) + 1)
        body = [
            f"| {100 * r['noise']:g} | " + " | ".join(f"{100 * r[k]:.3g}" for k in keys) + " |"
            for r in rows
        ]
        return "\n".join([head, sep, *body])

    def plot(self, *, limit: float | None = 0.02) -> Any:
        """Draw errors against noise level (median and worst over the trials).

        The drawing code is :func:`receptance.plots.frf.plot_noise_study`, imported here so
        that importing this module does not import matplotlib.

        Parameters
        ----------
        limit : float, optional
            A horizontal reference line (fraction, default 2 %); None for none.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from receptance.plots.frf import plot_noise_study

        return plot_noise_study(self, limit=limit)

    def to_pandas(self) -> Any:
        """Every trial's errors, one row per (noise level, trial), as fractions.

        The index is ``(noise, trial)``; columns ``pole_error`` and, when the study
        designed gains, ``assigned_error`` and ``spillover_error``. :meth:`rows` is its
        median and maximum per level. Needs pandas (the ``data`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        trials = np.asarray(self.pole_error).shape[1]
        index = pd.MultiIndex.from_product(
            [np.asarray(self.noise, dtype=float), np.arange(trials)], names=["noise", "trial"]
        )
        cols = {"pole_error": np.asarray(self.pole_error, dtype=float).reshape(-1)}
        for name in ("assigned_error", "spillover_error"):
            val = getattr(self, name)
            if val is not None:
                cols[name] = np.asarray(val, dtype=float).reshape(-1)
        return pd.DataFrame(cols, index=index)


def _gains(result: Any) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(result, "F") and hasattr(result, "G"):
        return np.asarray(result.F, dtype=float), np.asarray(result.G, dtype=float)
    F, G = result
    return np.asarray(F, dtype=float), np.asarray(G, dtype=float)


def noise_study(
    system: SecondOrderSystem,
    noise_levels: Sequence[float] = (0.001, 0.01, 0.05),
    *,
    f_min: float,
    f_max: float,
    df: float,
    trials: int = 5,
    seed: int = 0,
    design: Design | None = None,
    move: Sequence[complex] | None = None,
    to: Sequence[complex] | None = None,
    **identify_kwargs: Any,
) -> NoiseStudy:
    """Identify ``system`` from noisy synthetic FRFs and measure the errors.

    For every noise level and trial, synthetic ``H B`` data of ``system`` (band
    ``f_min..f_max`` Hz, step ``df`` Hz) are identified with :func:`identify`
    (``n_modes`` defaults to the number of true modes in the band). With
    ``design``, gains are designed from the identified model and applied to the
    true ``system``.

    Parameters
    ----------
    system : SecondOrderSystem
        The true system.
    noise_levels : sequence of float
        Relative noise levels (0.01 = 1 %).
    f_min, f_max, df : float
        Band and resolution [Hz].
    trials : int
        Noise realisations per level.
    seed : int
        Seed of the first trial (trial ``t`` of level ``i`` uses ``seed + 1000 i + t``).
    design : callable, optional
        ``design(model, move, to)`` returning gains (an object with ``F``, ``G`` or a
        tuple ``(F, G)``); ``move`` are the identified poles nearest to the given
        ``move``. E.g. ``lambda mdl, mv, t: partial_assignment(mdl, move=mv, to=t)``.
    move, to : sequence of complex, optional
        True open-loop poles to move (``Im > 0``) and their targets; needed with
        ``design``.
    **identify_kwargs
        Passed to :func:`identify`.

    Returns
    -------
    NoiseStudy
    """
    if trials < 1:
        raise DataError(f"trials must be >= 1, got {trials}")
    if design is not None and (move is None or to is None or len(move) != len(to)):
        raise DataError("a design study needs move and to of the same length")
    true = system.poles[system.poles.imag > 0]
    w_lo, w_hi = 2 * np.pi * f_min, 2 * np.pi * f_max
    in_band = true[(np.abs(true) >= w_lo) & (np.abs(true) <= w_hi)]
    identify_kwargs.setdefault("n_modes", int(in_band.size))
    levels = np.asarray(noise_levels, dtype=float)
    kept = true
    targets = np.empty(0, dtype=complex)
    if design is not None and move is not None and to is not None:
        moved_idx = {int(np.argmin(np.abs(true - complex(x)))) for x in move}
        kept = np.delete(true, sorted(moved_idx))
        targets = np.asarray(to, dtype=complex)
    pole_err = np.empty((levels.size, trials))
    a_err = np.empty((levels.size, trials)) if design is not None else None
    s_err = np.empty((levels.size, trials)) if design is not None else None
    for i, lvl in enumerate(levels):
        for t in range(trials):
            data = synthetic_frf(
                system, f_min, f_max, df, noise=float(lvl), seed=seed + 1000 * i + t
            )
            fit = identify(data, **identify_kwargs)
            poles = fit.model.poles
            pole_err[i, t] = float(match_poles(poles, in_band).max())
            if design is not None and a_err is not None and s_err is not None:
                assert move is not None and to is not None
                mv = [complex(poles[np.argmin(np.abs(poles - complex(x)))]) for x in move]
                F, G = _gains(design(fit.model, mv, list(to)))
                cl = system.closed_loop(F, G).poles
                a_err[i, t] = float(match_poles(cl, targets).max())
                s_err[i, t] = float(match_poles(cl, kept).max()) if kept.size else 0.0
    return NoiseStudy(
        noise=levels, pole_error=pole_err, assigned_error=a_err, spillover_error=s_err
    )
