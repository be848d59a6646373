"""FRFs from time records: H1 and H2 estimators with coherence, windows and averaging.

Part of :mod:`receptance.models.frf.identify` (import from there).

Force records ``f_j(t)`` (one per input, at a DoF) and response records ``x_i(t)``
(displacement, velocity or acceleration, one per DoF), all sampled together at ``fs``,
are cut into segments of ``nperseg`` samples (overlap ``noverlap``), each windowed and
transformed; the cross and auto spectra are averaged over the segments
(:func:`scipy.signal.csd`, Welch's method):

* **H1** ``= G_xf G_ff^-1`` (``G_ff`` the ``m x m`` force spectra; with one input
  ``G_fx / G_ff``): unbiased by noise on the response, the usual choice;
* **H2** ``= G_xx / G_xf`` (one input only): unbiased by noise on the force, better at
  resonances, where the response is large and the force small;
* **coherence** ``gamma^2 = |G_fx|^2 / (G_ff G_xx)`` per channel (with several inputs the
  multiple coherence ``(H1 G_ff H1^H)_ii / G_xx,ii``); ``H1 = gamma^2 H2`` for one input.

The lines are ``k fs / nperseg`` up to ``fs / 2.56`` (the analyser convention: the
anti-aliasing filter leaves the top of the band), 0 Hz dropped. A window adds leakage
that widens lightly damped peaks: with ``window="hann"`` on random excitation the
identified damping of a mode narrower than a line is an upper bound, not a measurement;
for transients that end inside the record (impacts, bursts) use ``window="boxcar"``.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from receptance.errors import DataError
from receptance.models.frf.data import FRFData, read_commented_csv, read_uff_sets

__all__ = ["ESTIMATORS", "FRFEstimate", "TimeRecords", "estimate_frf", "read_time_csv",
           "read_time_uff"]

#: FRF estimators of :func:`estimate_frf`.
ESTIMATORS = ("H1", "H2")

#: Response kind of the records -> the FRF it gives over force.
_RESPONSE = {
    "displacement": "receptance",
    "velocity": "mobility",
    "acceleration": "accelerance",
}
_RESPONSE_ALIASES = {
    "displacement": "displacement", "receptance": "displacement",
    "velocity": "velocity", "mobility": "velocity",
    "acceleration": "acceleration", "accelerance": "acceleration",
}

#: Highest line kept: ``fs / ANALYSER_FACTOR``.
ANALYSER_FACTOR = 2.56


def _response_kind(value: str) -> str:
    k = _RESPONSE_ALIASES.get(str(value).strip().lower())
    if k is None:
        raise DataError(
            f"unknown response kind {value!r}; use 'displacement', 'velocity' or 'acceleration'"
        )
    return k


@dataclass(frozen=True)
class TimeRecords:
    """Force and response records sampled together.

    Attributes
    ----------
    fs : float
        Sampling rate [Hz].
    force : ndarray, shape (T, m)
        Force records, one column per input.
    response : ndarray, shape (T, n)
        Response records, one column per DoF ``1..n``.
    input_dofs : list of int
        1-based DoF of each force.
    response_kind : str
        ``"displacement"``, ``"velocity"`` or ``"acceleration"``.
    source : str
        Where the records came from.
    """

    fs: float
    force: np.ndarray
    response: np.ndarray
    input_dofs: list[int]
    response_kind: str = "acceleration"
    source: str = ""

    def __post_init__(self) -> None:
        fs = float(self.fs)
        if not (np.isfinite(fs) and fs > 0):
            raise DataError(f"the sampling rate must be > 0 Hz, got {self.fs!r}")
        f = np.asarray(self.force, dtype=float)
        x = np.asarray(self.response, dtype=float)
        f = f[:, None] if f.ndim == 1 else f
        x = x[:, None] if x.ndim == 1 else x
        if f.ndim != 2 or x.ndim != 2 or f.shape[0] != x.shape[0]:
            raise DataError(
                f"force (T, m) and response (T, n) records need the same number of samples; "
                f"got {f.shape} and {x.shape}"
            )
        for name, a in (("force", f), ("response", x)):
            if not np.all(np.isfinite(a)):
                k = int(np.argwhere(~np.isfinite(a))[0][0])
                raise DataError(f"{name} record: sample {k + 1} is NaN or inf; repair the record")
        if not np.all(np.any(f != 0, axis=0)):
            raise DataError("a force record is zero everywhere: that input was not excited")
        dofs = [int(d) for d in self.input_dofs]
        if len(dofs) != f.shape[1] or len(set(dofs)) != len(dofs) or (
            dofs and (min(dofs) < 1 or max(dofs) > x.shape[1])
        ):
            raise DataError(
                f"input_dofs {dofs} must name one distinct DoF in 1..{x.shape[1]} per force "
                f"record ({f.shape[1]})"
            )
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "response", x)
        object.__setattr__(self, "input_dofs", dofs)
        object.__setattr__(self, "response_kind", _response_kind(self.response_kind))


@dataclass(frozen=True)
class FRFEstimate:
    """An FRF estimated from time records, with its coherence.

    Attributes
    ----------
    data : FRFData
        The FRFs (stored as receptance, like every :class:`FRFData`).
    coherence : ndarray, shape (N, n, m)
        Ordinary coherence per channel (one input) or multiple coherence (repeated
        over the inputs), in [0, 1].
    estimator : str
        ``"H1"`` or ``"H2"``.
    averages : int
        Segments averaged.
    window : str
        Window of every segment.
    """

    data: FRFData
    coherence: np.ndarray
    estimator: str
    averages: int
    window: str


def estimate_frf(
    records: TimeRecords,
    *,
    estimator: str = "H1",
    nperseg: int | None = None,
    noverlap: int | None = None,
    window: str = "hann",
    f_max: float | None = None,
    exponential: float | None = None,
) -> FRFEstimate:
    """H1 or H2 FRFs and coherence from force and response records (Welch averaging).

    Parameters
    ----------
    records : TimeRecords
    estimator : {"H1", "H2"}
        ``H1 = G_xf G_ff^-1`` (any number of inputs) or ``H2 = G_xx / G_xf`` (one input).
    nperseg : int, optional
        Samples per segment: the line spacing is ``fs / nperseg``. Default: ``fs``
        samples (1 Hz lines) when the records hold at least 8 such segments, else an
        eighth of the record.
    noverlap : int, optional
        Overlap of the segments (default half a segment; 0 with ``window="boxcar"``).
    window : str
        Any :func:`scipy.signal.get_window` name: ``"hann"`` for random excitation,
        ``"boxcar"`` for transients inside each segment or periodic excitation.
    exponential : float, optional
        Impact tests: the time constant ``tau`` [s] of an exponential window
        ``e^(-t/tau)`` on each response segment (from its start; the force keeps a
        rectangular window, segments do not overlap, ``window`` must be ``"boxcar"``).
        It makes a response that outlasts the segment decay inside it, at the price of
        moving every pole by ``-1/tau``: the FRFs carry ``decay = 1/tau`` and
        :func:`~receptance.models.frf.modal.identify` moves the poles back.
    f_max : float, optional
        Highest line kept [Hz] (default ``fs / 2.56``). Lines below and above the band
        the force excites (no energy: ``< 1e-14`` of the largest force spectrum) are
        dropped; such a line inside it raises.

    Returns
    -------
    FRFEstimate

    Raises
    ------
    DataError
        An unknown estimator or window, H2 with several inputs, too short records, or
        a force without energy on some line (the estimate would divide by zero there).
    """
    if estimator not in ESTIMATORS:
        raise DataError(f"estimator must be 'H1' or 'H2', got {estimator!r}")
    F, X = records.force, records.response
    T, m = F.shape
    if estimator == "H2" and m != 1:
        raise DataError(f"H2 needs a single force record; these records have {m} (use H1)")
    if nperseg is None:
        nperseg = int(round(records.fs)) if T >= 8 * records.fs else max(T // 8, 16)
    if isinstance(nperseg, bool) or int(nperseg) != nperseg or not 16 <= nperseg <= T:
        raise DataError(f"nperseg must be a whole number in 16..{T} (the record), got {nperseg!r}")
    nperseg = int(nperseg)
    if exponential is not None:
        tau = float(exponential)
        if not (np.isfinite(tau) and tau > 0):
            raise DataError(f"the exponential window's time constant must be > 0 s, got "
                            f"{exponential!r}")
        if window != "boxcar" or noverlap not in (None, 0):
            raise DataError("with an exponential window, window must be 'boxcar' (the force's) "
                            "and the segments must not overlap")
        k = T // nperseg
        w = np.exp(-np.arange(nperseg) / records.fs / tau)
        X = (X[: k * nperseg].reshape(k, nperseg, -1) * w[None, :, None]).reshape(k * nperseg, -1)
        F = F[: k * nperseg]
        T = k * nperseg
        noverlap = 0
    if noverlap is None:
        noverlap = 0 if window == "boxcar" else nperseg // 2
    if not 0 <= int(noverlap) < nperseg:
        raise DataError(f"noverlap must be in 0..{nperseg - 1}, got {noverlap!r}")
    try:
        signal.get_window(window, nperseg)
    except (ValueError, TypeError) as exc:
        raise DataError(f"window {window!r} is not a scipy.signal window ({exc})") from None
    kw = {"fs": records.fs, "window": window, "nperseg": nperseg, "noverlap": int(noverlap),
          "detrend": False, "axis": 0}
    freq, _ = signal.csd(F[:, 0], F[:, 0], **{**kw, "axis": -1})
    # G[a, b] = E[conj(F_a) F_b] (m x m); Gfx[a, i] = E[conj(F_a) X_i]; Gxx[i] = E|X_i|^2
    Gff = np.empty((freq.size, m, m), dtype=complex)
    for a in range(m):
        for b in range(m):
            Gff[:, a, b] = signal.csd(F[:, a], F[:, b], **{**kw, "axis": -1})[1]
    Gfx = np.stack([signal.csd(F[:, [a]], X, **kw)[1] for a in range(m)], axis=1)  # (N, m, n)
    Gxx = signal.csd(X, X, **kw)[1].real  # (N, n)
    top = records.fs / ANALYSER_FACTOR if f_max is None else float(f_max)
    keep = (freq > 0) & (freq <= top)
    if keep.sum() < 8:
        raise DataError(
            f"only {int(keep.sum())} lines in 0 < f <= {top:.6g} Hz; record longer segments "
            "(nperseg) or raise f_max"
        )
    freq, Gff, Gfx, Gxx = freq[keep], Gff[keep], Gfx[keep], Gxx[keep]
    power = np.abs(np.einsum("kaa->ka", Gff))
    dead = power.min(axis=1) <= 1e-14 * power.max()
    if dead.any() and not dead.all():
        # an excitation band narrower than the analyser's (a hammer tip, a band-limited
        # shaker signal): the lines below and above it are dropped
        live = np.flatnonzero(~dead)
        span = slice(int(live[0]), int(live[-1]) + 1)
        freq, Gff, Gfx, Gxx, dead = freq[span], Gff[span], Gfx[span], Gxx[span], dead[span]
    if dead.any():
        raise DataError(
            f"the force has no energy at {freq[dead][0]:.6g} Hz ({int(dead.sum())} line(s) "
            "inside its band): the FRF is undefined there; excite the whole band"
        )
    # H1: X = H F gives G_fx = G_ff H^T, so H^T = G_ff^-1 G_fx
    H1 = np.linalg.solve(Gff, Gfx).swapaxes(1, 2)  # (N, n, m)
    explained = np.einsum("kia,kab,kib->ki", H1, np.swapaxes(Gff, 1, 2), H1.conj()).real
    coh = np.clip(explained / np.where(Gxx > 0, Gxx, np.inf), 0.0, 1.0)
    if estimator == "H1":
        H = H1
    else:
        Gxf = Gfx[:, 0, :].conj()  # E[conj(X_i) F]
        if np.any(np.abs(Gxf) == 0):
            raise DataError("a response is uncorrelated with the force on some line: no H2")
        H = (Gxx / Gxf)[:, :, None]
    step = nperseg - int(noverlap)
    averages = 1 + (T - nperseg) // step
    data = FRFData.from_arrays(
        freq, H, freq_unit="Hz", quantity=_RESPONSE[records.response_kind],
        input_dofs=records.input_dofs, source=records.source,
    )
    if exponential is not None:
        data = FRFData(data.omega, data.H, data.B, data.quantity, data.source,
                       decay=1.0 / float(exponential))
    return FRFEstimate(
        data=data, coherence=np.repeat(coh[:, :, None], m, axis=2), estimator=estimator,
        averages=averages, window=str(window),
    )


# ----------------------------------------------------------------- CSV
_FORCE = re.compile(r"^F(\d+)$", re.IGNORECASE)
_RESP = re.compile(r"^X(\d+)$", re.IGNORECASE)


def read_time_csv(
    path: str | Path | io.TextIOBase, *, response: str | None = None
) -> TimeRecords:
    """Read force and response records from a CSV file (format in ``docs/frf.md``).

    Metadata lines ``# response: acceleration`` (``displacement``, ``velocity``) and
    ``# fs: 4096`` (optional: otherwise from the time column), then a header ``time``,
    ``F<j>`` (force on DoF ``j``) and ``X<i>`` (response of DoF ``i``) columns, 1-based.

    Parameters
    ----------
    path : str, Path or text stream
    response : str, optional
        Overrides the file's ``response`` (default acceleration).

    Returns
    -------
    TimeRecords
    """
    name, meta, body = read_commented_csv(path, "time records")
    rows = list(csv.reader(body, skipinitialspace=True))
    if len(rows) < 17:
        raise DataError(f"{name}: a header and at least 16 samples are needed")
    header = [h.strip() for h in rows[0]]
    if header[0].lower() not in ("time", "t"):
        raise DataError(f"{name}: the first column of time records must be 'time', got "
                        f"{header[0]!r}")
    forces: dict[int, int] = {}
    resp: dict[int, int] = {}
    for c, h in enumerate(header[1:], start=1):
        mf, mx = _FORCE.match(h), _RESP.match(h)
        if mf:
            forces[int(mf.group(1))] = c
        elif mx:
            resp[int(mx.group(1))] = c
        else:
            raise DataError(f"{name}: column {h!r} is neither a force F<j> nor a response X<i>")
    if not forces or not resp:
        raise DataError(f"{name}: need at least one force column F<j> and one response X<i>")
    n = max(resp)
    missing = [f"X{i}" for i in range(1, n + 1) if i not in resp]
    if missing:
        raise DataError(f"{name}: missing response column(s) {', '.join(missing)}: every DoF "
                        f"1..{n} needs a record")
    try:
        vals = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)
    except ValueError as exc:
        raise DataError(f"{name}: a sample is not a number ({exc})") from None
    t = vals[:, 0]
    dt = np.diff(t)
    if "fs" in meta:
        fs = float(meta["fs"])
    else:
        if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * np.mean(dt):
            raise DataError(f"{name}: the time column must be evenly spaced and increasing "
                            "(or give '# fs: RATE')")
        fs = 1.0 / float(np.mean(dt))
    dofs = sorted(forces)
    return TimeRecords(
        fs=fs,
        force=vals[:, [forces[j] for j in dofs]],
        response=vals[:, [resp[i] for i in range(1, n + 1)]],
        input_dofs=dofs,
        response_kind=response if response is not None else meta.get("response", "acceleration"),
        source=name,
    )


# ----------------------------------------------------------------- UFF 58, type 1
_UFF_TIME = 1
_UFF_FORCE = 13
_UFF_KIND = {8: "displacement", 11: "velocity", 12: "acceleration"}


def read_time_uff(path: str | Path, sets: Sequence[dict[str, Any]] | None = None) -> TimeRecords:
    """Read time records from UFF datasets 58 of function type 1 (needs ``pyuff``).

    Force records have ordinate type 13, responses 8, 11 or 12 (one kind per file). The
    distinct ``(node, |dir|)`` of the responses, sorted, are DoFs ``1..n``; each force
    acts at one of them. Every record must have the same time increment and length.

    Parameters
    ----------
    path : str or Path
    sets : sequence of dict, optional
        The datasets already read by pyuff (else read from ``path``).

    Returns
    -------
    TimeRecords
    """
    name = str(path)
    if sets is None:
        sets = read_uff_sets(path)
    recs = [s for s in sets if int(s.get("type", -1)) == 58]
    if not recs or any(int(s.get("func_type", 0)) != _UFF_TIME for s in recs):
        raise DataError(f"{name}: time records are datasets 58 of function type 1")
    forces, resps, kinds, dts, lens = [], [], set(), set(), set()
    for k, s in enumerate(recs, start=1):
        od = int(s.get("ordinate_spec_data_type", 0))
        node, d = int(s["rsp_node"]), int(s["rsp_dir"])
        y = np.asarray(s["data"], dtype=float) * (1 if d >= 0 else -1)
        x = np.asarray(s["x"], dtype=float)
        dts.add(round(float(x[1] - x[0]), 12) if x.size > 1 else 0.0)
        lens.add(y.size)
        if od == _UFF_FORCE:
            forces.append(((node, abs(d)), y))
        elif od in _UFF_KIND:
            kinds.add(_UFF_KIND[od])
            resps.append(((node, abs(d)), y))
        else:
            raise DataError(f"{name}, dataset 58 #{k}: ordinate type {od} is neither force (13) "
                            "nor displacement/velocity/acceleration (8/11/12)")
    if not forces or not resps:
        raise DataError(f"{name}: need at least one force and one response record")
    if len(kinds) > 1 or len(dts) > 1 or len(lens) > 1:
        raise DataError(f"{name}: records mix response kinds, time steps or lengths")
    dofs = sorted({r[0] for r in resps})
    if len(dofs) != len(resps):
        raise DataError(f"{name}: two response records for one DoF; keep one")
    inputs = []
    for loc, _ in forces:
        if loc not in dofs:
            raise DataError(f"{name}: the force at node {loc[0]} dir {loc[1]} is not at a "
                            "measured DoF; measure the driving point too")
        inputs.append(dofs.index(loc) + 1)
    resp_by = dict(resps)
    dt = dts.pop()
    if not dt > 0:
        raise DataError(f"{name}: the time increment must be > 0")
    return TimeRecords(
        fs=1.0 / dt,
        force=np.column_stack([y for _, y in forces]),
        response=np.column_stack([resp_by[d] for d in dofs]),
        input_dofs=inputs,
        response_kind=kinds.pop(),
        source=name,
    )
