"""Measured frequency response functions: the container, CSV and UFF 58 files, synthetic data.

Part of :mod:`receptance.models.frf.identify` (import from there). Every FRF is stored as a
*receptance* ``H(jw) B`` (displacement over force) on strictly increasing angular
frequencies ``omega`` [rad/s]. Mobility (velocity over force) is divided by ``jw``
and accelerance (acceleration over force) by ``-w^2`` when read.

Channels and inputs
-------------------
A channel ``H_ij`` is the response of degree of freedom (DoF) ``i`` to input ``j``.
By default ``j`` is the DoF where a point force acts (the modal-test convention:
``H_ij = x_i / f_j``), so the input matrix is made of unit columns,
``B = I[:, [j1, j2, ...]]`` (the inputs sorted by DoF). When the actuators are not
point forces at one DoF each, give ``B`` (``n x m``) explicitly; then ``j`` counts
the inputs ``1..m`` and ``H_ij`` is the ``(i, j)`` entry of ``H(jw) B``. Every DoF
``1..n`` must have a response to every input, since state feedback needs all of them.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import DataError
from receptance.models.system import ReceptanceModel

__all__ = [
    "FREQ_UNITS",
    "QUANTITIES",
    "FRFData",
    "read_frf_csv",
    "read_frf_uff",
    "synthetic_frf",
    "write_frf_csv",
    "write_frf_uff",
]

#: FRF kinds and the power of ``jw`` that turns a receptance into them.
QUANTITIES: dict[str, int] = {"receptance": 0, "mobility": 1, "accelerance": 2}

#: A value this many times its channel's median magnitude is refused as a spike: a
#: resonance with damping ratio 1e-5 sampled exactly at its peak is about 1e5 times its
#: surroundings, an overload or a unit error many orders more.
SPIKE_FACTOR = 1e8

#: Frequency units accepted for input and output, and their factor to rad/s.
FREQ_UNITS: dict[str, float] = {"Hz": 2.0 * math.pi, "rad/s": 1.0}

_QUANTITY_ALIASES = {
    "receptance": "receptance",
    "compliance": "receptance",
    "displacement": "receptance",
    "mobility": "mobility",
    "velocity": "mobility",
    "accelerance": "accelerance",
    "inertance": "accelerance",
    "acceleration": "accelerance",
}
_UNIT_ALIASES = {"hz": "Hz", "rad/s": "rad/s", "rad/sec": "rad/s", "rads": "rad/s"}


def _quantity(value: str) -> str:
    q = _QUANTITY_ALIASES.get(str(value).strip().lower())
    if q is None:
        raise DataError(
            f"unknown FRF quantity {value!r}; use 'receptance' (displacement/force), "
            "'mobility' (velocity/force) or 'accelerance' (acceleration/force)"
        )
    return q


def _freq_unit(value: str) -> str:
    u = _UNIT_ALIASES.get(str(value).strip().lower().replace(" ", ""))
    if u is None:
        raise DataError(f"unknown frequency unit {value!r}; use 'Hz' or 'rad/s'")
    return u


def to_receptance(values: np.ndarray, omega: np.ndarray, quantity: str) -> np.ndarray:
    """Convert FRF values of ``quantity`` to receptance: divide by ``(jw)^k``.

    Parameters
    ----------
    values : ndarray, shape (N, ...)
        FRF values, first axis frequency.
    omega : ndarray, shape (N,)
        Angular frequencies [rad/s], all > 0.
    quantity : {"receptance", "mobility", "accelerance"}
    """
    k = QUANTITIES[_quantity(quantity)]
    factor = (1j * np.asarray(omega, dtype=float)) ** k
    with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf are reported by FRFData
        return np.asarray(values, dtype=complex) / factor.reshape((-1,) + (1,) * (values.ndim - 1))


def from_receptance(values: np.ndarray, omega: np.ndarray, quantity: str) -> np.ndarray:
    """Inverse of :func:`to_receptance`: multiply by ``(jw)^k``."""
    k = QUANTITIES[_quantity(quantity)]
    factor = (1j * np.asarray(omega, dtype=float)) ** k
    return np.asarray(values, dtype=complex) * factor.reshape((-1,) + (1,) * (values.ndim - 1))


@dataclass(frozen=True)
class FRFData:
    """Measured receptances ``H(jw) B`` at angular frequencies ``omega``.

    Build one with :meth:`from_arrays`, :func:`read_frf_csv`, :func:`read_frf_uff`
    or :func:`synthetic_frf`; the constructor validates and raises
    :class:`~receptance.errors.DataError`.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies [rad/s], strictly increasing, > 0.
    H : ndarray, shape (N, n, m)
        Receptance ``H(j omega) B`` (displacement per unit input).
    B : ndarray, shape (n, m)
        Input matrix: which DoFs each input drives (unit columns for point forces).
    quantity : str
        What the source held (``"receptance"``, ``"mobility"`` or ``"accelerance"``);
        ``H`` is always receptance.
    source : str
        Where the data came from (file name or ``"synthetic"``).
    decay : float
        Decay rate ``1/tau`` [1/s] an exponential window added to every mode when the
        FRFs were estimated from time records (0: none); ``identify`` takes it off the
        poles.
    """

    omega: np.ndarray
    H: np.ndarray
    B: np.ndarray
    quantity: str = "receptance"
    source: str = ""
    decay: float = 0.0

    def __post_init__(self) -> None:
        omega = np.asarray(self.omega, dtype=float)
        H = np.asarray(self.H, dtype=complex)
        B = np.asarray(self.B, dtype=float)
        if omega.ndim != 1 or omega.size < 2:
            raise DataError(
                f"omega must be a 1-D array of at least 2 frequencies, got {omega.shape}"
            )
        _check_frequencies(omega, "omega")
        if H.ndim != 3 or H.shape[0] != omega.size:
            raise DataError(
                f"H must have shape (N, n, m) with N = {omega.size} frequencies, got {H.shape}"
            )
        bad = ~np.isfinite(H)
        if bad.any():
            f, i, j = np.argwhere(bad)[0]
            raise DataError(
                f"H has {int(bad.sum())} NaN/inf value(s), the first in channel "
                f"H{i + 1}_{j + 1} at {omega[f]:.6g} rad/s; remove or repair those lines"
            )
        zero = H == 0
        partly = zero.any(axis=0) & ~zero.all(axis=0)
        if partly.any():
            i, j = np.argwhere(partly)[0]
            f = int(np.flatnonzero(zero[:, i, j])[0])
            raise DataError(
                f"H has {int(zero[:, partly].sum())} exact zero value(s) in channel(s) that are "
                f"otherwise nonzero, the first in H{i + 1}_{j + 1} at {omega[f]:.6g} rad/s "
                "(a dropout, not a measurement); remove or repair those lines"
            )
        if zero.all():
            raise DataError("H is zero everywhere: no response was measured")
        mag = np.abs(H)
        med = np.median(mag, axis=0)
        spike = mag > SPIKE_FACTOR * np.where(med > 0, med, np.inf)
        if spike.any():
            f, i, j = np.argwhere(spike)[0]
            raise DataError(
                f"H{i + 1}_{j + 1} at {omega[f]:.6g} rad/s is {mag[f, i, j] / med[i, j]:.3g} "
                f"times the channel's median (more than {SPIKE_FACTOR:.0e}; "
                f"{int(spike.sum())} such value(s)): an overload, a unit error or a corrupt "
                "line, not a resonance; repair or remove that line"
            )
        n, m = H.shape[1:]
        if B.shape != (n, m):
            raise DataError(f"B must have shape (n, m) = ({n}, {m}) to match H, got {B.shape}")
        if not np.all(np.isfinite(B)) or not np.all(np.any(B != 0, axis=0)):
            raise DataError("B must be finite and have no zero column (an input that acts nowhere)")
        if not (np.isfinite(self.decay) and self.decay >= 0):
            raise DataError(f"decay must be a finite rate >= 0 [1/s], got {self.decay!r}")
        for a in (omega, H, B):
            a.setflags(write=False)
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "quantity", _quantity(self.quantity))

    # ------------------------------------------------------------ building
    @classmethod
    def from_arrays(
        cls,
        freq: Any,
        values: Any,
        *,
        freq_unit: str = "Hz",
        quantity: str = "receptance",
        input_dofs: Sequence[int] | None = None,
        B: Any = None,
        source: str = "",
    ) -> FRFData:
        """Build from a frequency vector and FRF values, converting units.

        Parameters
        ----------
        freq : array_like, shape (N,)
            Frequencies in ``freq_unit``.
        values : array_like, shape (N, n, m) or (N, n)
            FRF values of ``quantity``; a 2-D array is one input.
        freq_unit : {"Hz", "rad/s"}
            Unit of ``freq``.
        quantity : {"receptance", "mobility", "accelerance"}
            What ``values`` are; they are converted to receptance.
        input_dofs : sequence of int, optional
            1-based DoF on which each input (column) acts as a point force;
            ``B = I[:, input_dofs - 1]``.
        B : array_like, shape (n, m), optional
            Input matrix, instead of ``input_dofs``. With neither, the data must
            be square (``m == n``, the full receptance) and ``B = I``.
        source : str
            Label kept with the data.

        Notes
        -----
        A first line at exactly 0 Hz (the DC line of an FFT analyser) is dropped: a
        mobility or accelerance cannot be turned into a receptance there, and it holds
        nothing about the modes. Any other frequency must be > 0.
        """
        unit = _freq_unit(freq_unit)
        q = _quantity(quantity)
        try:
            f = np.asarray(freq, dtype=float)
            vals = np.asarray(values, dtype=complex)
        except (TypeError, ValueError) as exc:
            raise DataError(f"frequencies and FRF values must be numeric ({exc})") from None
        if vals.ndim == 2:
            vals = vals[:, :, None]
        if f.ndim != 1 or vals.ndim != 3 or vals.shape[0] != f.size:
            raise DataError(
                f"freq must be (N,) and values (N, n, m); got {f.shape} and {vals.shape}"
            )
        if f.size > 2 and f[0] == 0.0:
            # the 0 Hz line of an FFT analyser: no receptance there from mobility or
            # accelerance (0 / 0), and no information on the modes; dropped
            f, vals = f[1:], vals[1:]
        _check_frequencies(f, f"frequency [{unit}]")
        omega = f * FREQ_UNITS[unit]
        Bm = _input_matrix(vals.shape[1], vals.shape[2], input_dofs, B)
        return cls(omega, to_receptance(vals, omega, q), Bm, quantity=q, source=source)

    @classmethod
    def from_frd(
        cls,
        frd: Any,
        *,
        quantity: str = "receptance",
        input_dofs: Sequence[int] | None = None,
        B: Any = None,
    ) -> FRFData:
        """Measured data from a python-control ``FrequencyResponseData``.

        Parameters
        ----------
        frd : control.FrequencyResponseData
            Outputs are the DoFs ``1..n``, inputs the forces; ``omega`` in rad/s.
        quantity : {"receptance", "mobility", "accelerance"}
            What the responses are (displacement, velocity, acceleration per input).
        input_dofs, B
            As in :meth:`from_arrays` (a square ``frd`` needs neither).

        Returns
        -------
        FRFData

        Raises
        ------
        DataError
            Not a ``FrequencyResponseData``, or what :meth:`from_arrays` refuses.
        """
        omega = getattr(frd, "omega", None)
        resp = getattr(frd, "frdata", None)
        if resp is None:
            resp = getattr(frd, "fresp", None)
        if omega is None or resp is None:
            raise DataError(
                f"expected a python-control FrequencyResponseData, got {type(frd).__name__}"
            )
        values = np.moveaxis(np.asarray(resp, dtype=complex), -1, 0)  # (N, outputs, inputs)
        return cls.from_arrays(np.asarray(omega, dtype=float), values, freq_unit="rad/s",
                               quantity=quantity, input_dofs=input_dofs, B=B,
                               source=f"FrequencyResponseData {getattr(frd, 'name', '')}")

    # ----------------------------------------------------------- views
    @property
    def n(self) -> int:
        """Number of response DoFs."""
        return int(self.H.shape[1])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.H.shape[2])

    @property
    def freq_hz(self) -> np.ndarray:
        """Frequencies [Hz]."""
        return self.omega / (2.0 * math.pi)

    def values(self, quantity: str = "receptance") -> np.ndarray:
        """FRF values as ``quantity`` (receptance times ``(jw)^k``), shape (N, n, m)."""
        return from_receptance(self.H, self.omega, quantity)

    def band(self, f_min: float, f_max: float, freq_unit: str = "Hz") -> FRFData:
        """The data restricted to ``f_min <= f <= f_max`` (in ``freq_unit``)."""
        scale = FREQ_UNITS[_freq_unit(freq_unit)]
        keep = (self.omega >= f_min * scale) & (self.omega <= f_max * scale)
        if keep.sum() < 2:
            raise DataError(
                f"the band [{f_min}, {f_max}] {freq_unit} holds fewer than 2 frequency lines; "
                f"the data span {self.omega[0] / scale:.6g}..{self.omega[-1] / scale:.6g} "
                f"{freq_unit}"
            )
        return FRFData(self.omega[keep], self.H[keep], self.B, self.quantity, self.source,
                       self.decay)

    def input_dofs(self) -> list[int] | None:
        """1-based DoF of each input when ``B`` is made of unit columns, else ``None``."""
        dofs: list[int] = []
        for j in range(self.m):
            col = self.B[:, j]
            nz = np.flatnonzero(col)
            if nz.size != 1 or col[nz[0]] != 1.0:
                return None
            dofs.append(int(nz[0]) + 1)
        return dofs


def _check_frequencies(f: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(f)):
        k = int(np.flatnonzero(~np.isfinite(f))[0])
        raise DataError(f"{what}: line {k + 1} is NaN or inf; every line needs a frequency")
    if f[0] <= 0:
        raise DataError(
            f"{what}: frequencies must be > 0 (got {f[0]:.6g} on the first line); "
            "only a single 0 Hz line at the start is dropped automatically"
        )
    steps = np.diff(f)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(
            f"{what}: frequencies must be strictly increasing; line {k + 2} ({f[k + 1]:.6g}) "
            f"does not exceed line {k + 1} ({f[k]:.6g}). Sort the lines and remove duplicates"
        )


def _input_matrix(n: int, m: int, input_dofs: Sequence[int] | None, B: Any) -> np.ndarray:
    if B is not None and input_dofs is not None:
        raise DataError("give either input_dofs or B, not both")
    if B is not None:
        try:
            Bm = np.asarray(B, dtype=float)
        except (TypeError, ValueError) as exc:
            raise DataError(f"B must be a real matrix ({exc})") from None
        if Bm.ndim == 1:
            Bm = Bm[:, None]
        if Bm.shape != (n, m):
            raise DataError(
                f"B has shape {Bm.shape}; the data have n = {n} DoFs and m = {m} inputs"
            )
        return Bm
    if input_dofs is None:
        if m != n:
            raise DataError(
                f"the data have {m} input(s) for {n} DoFs: say on which DoF each input acts "
                "(input_dofs, 1-based) or give the input matrix B"
            )
        return np.eye(n)
    dofs = [int(d) for d in input_dofs]
    if len(dofs) != m:
        raise DataError(f"input_dofs lists {len(dofs)} DoFs for {m} inputs; give one per input")
    if len(set(dofs)) != len(dofs) or min(dofs) < 1 or max(dofs) > n:
        raise DataError(f"input_dofs {dofs} must be distinct DoF numbers in 1..{n}")
    Bm = np.zeros((n, m))
    Bm[np.asarray(dofs) - 1, np.arange(m)] = 1.0
    return Bm


# ------------------------------------------------------------------ CSV
_CHANNEL = re.compile(r"^H(\d+)_(\d+)(?:\.(re|im|mag|phase))?$", re.IGNORECASE)
_CHANNEL_SHORT = re.compile(r"^H(\d)(\d)(?:\.(re|im|mag|phase))?$", re.IGNORECASE)
_FREQ_COLUMNS = {"freq": None, "frequency": None, "freq_hz": "Hz", "omega": "rad/s"}


def _dof_list(dofs: Any, name: str) -> list[int]:
    """``dofs`` of a reader: distinct positive DoF numbers (1-based)."""
    try:
        vals = [float(d) for d in np.atleast_1d(np.asarray(dofs, dtype=float))]
    except (TypeError, ValueError):
        raise DataError(f"{name}: dofs must be DoF numbers (1-based), got {dofs!r}") from None
    if not vals or any(v != int(v) or v < 1 for v in vals) or len(set(vals)) != len(vals):
        raise DataError(f"{name}: dofs must be distinct whole DoF numbers >= 1, got {dofs!r}")
    return [int(v) for v in vals]


def _check_layout(name: str, dofs: Sequence[int], n: int, inputs: Sequence[str]) -> None:
    """Refuse a layout that leaves a DoF ``1..n`` unmeasured, naming what to measure."""
    missing = sorted(set(range(1, n + 1)) - set(dofs))
    if missing:
        what = ", ".join(f"H{i}_{j}" for i in missing for j in inputs)
        raise DataError(
            f"{name}: the measured DoFs {sorted(dofs)} leave DoF(s) {missing} of the "
            f"{n}-DoF model unmeasured, and the design needs H(s) B at every DoF (state "
            f"feedback uses all of them): measure {what} (the response at DoF(s) "
            f"{missing} to every input), or model only the DoFs measured"
        )


def read_commented_csv(path: str | Path | Any, what: str) -> tuple[str, dict[str, str], list[str]]:
    """A CSV file with ``# key: value`` comment lines (the FRF and time-record formats of
    docs/frf.md): its name, the comments' keys (lower case) and values, the other non-empty
    lines. ``path``: a file path or an open text stream.

    Raises
    ------
    DataError
        The file cannot be read (``what`` names it in the message) or is not text.
    """
    if isinstance(path, (str, Path)):
        name = str(path)
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise DataError(f"cannot read {what} {name}: {exc}") from None
        text = decode_text(raw, name)
    else:
        name = getattr(path, "name", "<stream>")
        text = path.read()
    meta: dict[str, str] = {}
    body: list[str] = []
    for line in text.splitlines():
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            kv = re.match(r"#\s*([A-Za-z_]+)\s*[:=]\s*(.*?)\s*$", s)
            if kv:
                meta[kv.group(1).lower()] = kv.group(2)
            continue
        body.append(line)
    return name, meta, body


def decode_text(raw: bytes, name: str) -> str:
    """A text file's bytes as UTF-8 (a byte-order mark allowed); binary bytes raise.

    Parameters
    ----------
    raw : bytes
    name : str
        The file, for the message.

    Returns
    -------
    str
    """
    if b"\x00" in raw:
        raise DataError(f"{name}: holds NUL bytes: a binary file, not CSV text")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{name}: byte {exc.start + 1} is not UTF-8 text; save the file as UTF-8 CSV"
        ) from None


def _parse_complex(text: str, where: str) -> complex:
    t = text.strip().replace(" ", "").replace("i", "j").replace("J", "j")
    if t.lower() in ("nan", "nan+nanj", "") or "nan" in t.lower():
        raise DataError(f"{where}: value {text!r} is missing or NaN; repair or drop that line")
    try:
        z = complex(t)
    except ValueError:
        raise DataError(
            f"{where}: cannot read {text!r} as a complex number; write e.g. 1.5e-3-2.0e-4j"
        ) from None
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise DataError(f"{where}: value {text!r} is not finite; repair or drop that line")
    return z


def _parse_real(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise DataError(f"{where}: cannot read {text!r} as a number") from None
    if not math.isfinite(x):
        raise DataError(f"{where}: value {text!r} is NaN or inf; repair or drop that line")
    return x


def read_frf_csv(
    path: str | Path | io.TextIOBase,
    *,
    quantity: str | None = None,
    freq_unit: str | None = None,
    phase_unit: str | None = None,
    B: Any = None,
    dofs: Sequence[int] | None = None,
) -> FRFData:
    """Read FRFs from a CSV file (format in ``docs/frf.md``).

    The file has optional metadata lines ``# key: value`` (keys ``quantity``,
    ``freq_unit``, ``phase_unit``) before a header row. The first column is the
    frequency (header ``freq`` or ``frequency``, unit from ``freq_unit``, default Hz;
    ``freq_hz`` means Hz and ``omega`` rad/s). Every other column is a channel
    ``H<i>_<j>`` (response DoF ``i``, input ``j``, 1-based; ``H<i><j>`` also works
    for single digits), holding either

    * one complex number per cell (``1.2e-3-4e-4j``), or
    * two columns ``H<i>_<j>.re`` and ``H<i>_<j>.im``, or
    * two columns ``H<i>_<j>.mag`` and ``H<i>_<j>.phase`` (phase in degrees unless
      ``phase_unit: rad``).

    Test layouts: a roving accelerometer (one reference ``j``, responses ``H<i>_<j>``
    at every DoF) is read as it is; a roving hammer (one response ``i``, references
    ``H<i>_<j>`` at every DoF) is read, by reciprocity ``H_ij = H_ji`` (symmetric
    ``M``, ``C``, ``K``), as the column of a point force at DoF ``i``. Either way the
    driving point ``H<i>_<i>`` must be among the channels.

    Parameters
    ----------
    path : str, Path or text stream
    quantity : {"receptance", "mobility", "accelerance"}, optional
        Overrides the file's ``quantity`` (default receptance).
    freq_unit : {"Hz", "rad/s"}, optional
        Overrides the file's ``freq_unit``.
    phase_unit : {"deg", "rad"}, optional
        Unit of ``.phase`` columns (default degrees).
    B : array_like, shape (n, m), optional
        Input matrix. Without it, ``j`` is the DoF of a point force and
        ``B = I[:, j's]``; with it, ``j`` numbers the inputs ``1..m``.
    dofs : sequence of int, optional
        The DoFs measured (the response DoFs ``i`` of the channels; for a roving
        hammer, the DoFs struck), declared so that a file that does not match is
        refused. Every DoF of the model (``1..max(dofs)``, or ``B``'s rows) must be
        among them; the error names the channels to measure.

    Returns
    -------
    FRFData

    Raises
    ------
    DataError
        Missing or duplicate channels, a missing pair column, unreadable or NaN
        values, non-increasing or non-positive frequencies, unknown units.
    """
    name, meta, body = read_commented_csv(path, "FRF file")
    if not body:
        raise DataError(f"{name}: no header row and no data; see docs/frf.md for the format")
    rows = list(csv.reader(body, skipinitialspace=True))
    header = [h.strip() for h in rows[0]]
    data_rows = rows[1:]
    if not data_rows:
        raise DataError(f"{name}: the header has no data lines below it")

    first = header[0].lower()
    if first not in _FREQ_COLUMNS:
        raise DataError(
            f"{name}: the first column must be the frequency, named 'freq' (or 'frequency', "
            f"'freq_hz', 'omega'); got {header[0]!r}"
        )
    unit_from_col = _FREQ_COLUMNS[first]
    unit_meta = freq_unit if freq_unit is not None else meta.get("freq_unit")
    if unit_from_col is not None and unit_meta is not None:
        if _freq_unit(unit_meta) != unit_from_col:
            raise DataError(
                f"{name}: column {header[0]!r} is in {unit_from_col} but freq_unit says "
                f"{unit_meta!r}; make them agree"
            )
    unit = _freq_unit(unit_meta) if unit_meta is not None else (unit_from_col or "Hz")
    q = _quantity(quantity if quantity is not None else meta.get("quantity", "receptance"))
    pu = (phase_unit if phase_unit is not None else meta.get("phase_unit", "deg")).lower()
    if pu not in ("deg", "rad"):
        raise DataError(f"{name}: phase_unit must be 'deg' or 'rad', got {pu!r}")

    # channel -> {part: column index}
    channels: dict[tuple[int, int], dict[str, int]] = {}
    for c, h in enumerate(header[1:], start=1):
        mt = _CHANNEL.match(h) or _CHANNEL_SHORT.match(h)
        if mt is None:
            raise DataError(
                f"{name}: column {c + 1} header {h!r} is not a channel; name channels "
                "H<i>_<j> (optionally with .re/.im or .mag/.phase)"
            )
        i, j = int(mt.group(1)), int(mt.group(2))
        if i < 1 or j < 1:
            raise DataError(f"{name}: channel {h!r}: DoF and input numbers start at 1")
        part = (mt.group(3) or "complex").lower()
        parts = channels.setdefault((i, j), {})
        if part in parts:
            raise DataError(f"{name}: channel H{i}_{j} ({part}) appears twice; keep one column")
        parts[part] = c
    if not channels:
        raise DataError(f"{name}: no channel columns H<i>_<j> after the frequency column")
    for (i, j), parts in channels.items():
        kinds = set(parts)
        if kinds not in ({"complex"}, {"re", "im"}, {"mag", "phase"}):
            raise DataError(
                f"{name}: channel H{i}_{j} has columns {sorted(kinds)}; give one complex "
                "column, or .re with .im, or .mag with .phase"
            )

    N = len(data_rows)
    freq = np.empty(N)
    for r, row in enumerate(data_rows):
        where = f"{name}, data line {r + 1}"
        if len(row) != len(header):
            raise DataError(f"{where}: {len(row)} fields, the header has {len(header)}")
        freq[r] = _parse_real(row[0], where + ", frequency")

    responses = sorted({i for i, _ in channels})
    inputs = sorted({j for _, j in channels})
    if B is None and len(responses) == 1 and len(inputs) > 1:
        # roving hammer: one response, a force at every DoF; by reciprocity
        # (H_ij = H_ji) the row is the column of the response DoF
        channels = {(j, i): parts for (i, j), parts in channels.items()}
        responses, inputs = inputs, responses
    n = max(responses)
    if dofs is not None:
        declared = _dof_list(dofs, name)
        if sorted(declared) != responses:
            raise DataError(
                f"{name}: dofs {declared} do not match the file, whose channels measure "
                f"DoF(s) {responses}; give dofs = {responses} or rename the channels"
            )
    if B is None:
        input_dofs: list[int] | None = inputs
        n = max(n, max(inputs))
    else:
        input_dofs = None
        Bm = np.asarray(B, dtype=float)
        Bm = Bm[:, None] if Bm.ndim == 1 else Bm
        n = max(n, Bm.shape[0])
        if inputs != list(range(1, len(inputs) + 1)) or Bm.shape[1] != len(inputs):
            raise DataError(
                f"{name}: with an explicit B ({Bm.shape[1]} inputs) the channels must number "
                f"the inputs 1..{Bm.shape[1]}; found inputs {inputs}"
            )
    if dofs is not None:
        _check_layout(name, responses, n, [str(j) for j in inputs])
    missing = [f"H{i}_{j}" for j in inputs for i in range(1, n + 1) if (i, j) not in channels]
    if missing:
        raise DataError(
            f"{name}: missing channel(s) {', '.join(missing)}: every DoF 1..{n} needs a "
            "response to every input (state feedback uses all of them)"
        )
    values = np.empty((N, n, len(inputs)), dtype=complex)
    for (i, j), parts in channels.items():
        col = inputs.index(j)
        for r, row in enumerate(data_rows):
            where = f"{name}, data line {r + 1}, channel H{i}_{j}"
            if "complex" in parts:
                z = _parse_complex(row[parts["complex"]], where)
            elif "re" in parts:
                z = complex(
                    _parse_real(row[parts["re"]], where), _parse_real(row[parts["im"]], where)
                )
            else:
                mag = _parse_real(row[parts["mag"]], where)
                ph = _parse_real(row[parts["phase"]], where)
                if mag < 0:
                    raise DataError(f"{where}: magnitude {mag} is negative")
                z = mag * np.exp(1j * (math.radians(ph) if pu == "deg" else ph))
            values[r, i - 1, col] = z
    return FRFData.from_arrays(
        freq, values, freq_unit=unit, quantity=q, input_dofs=input_dofs, B=B, source=name
    )


def write_frf_csv(
    data: FRFData,
    path: str | Path,
    *,
    quantity: str = "receptance",
    freq_unit: str = "Hz",
    fmt: str = "complex",
) -> None:
    """Write FRFs in the CSV format read by :func:`read_frf_csv`.

    Parameters
    ----------
    data : FRFData
    path : str or Path
    quantity : {"receptance", "mobility", "accelerance"}
        What to write (converted from the stored receptance).
    freq_unit : {"Hz", "rad/s"}
    fmt : {"complex", "reim", "magphase"}
        One complex column per channel, ``.re``/``.im`` pairs, or ``.mag``/``.phase``
        (degrees) pairs.
    """
    q = _quantity(quantity)
    unit = _freq_unit(freq_unit)
    if fmt not in ("complex", "reim", "magphase"):
        raise DataError(f"fmt must be 'complex', 'reim' or 'magphase', got {fmt!r}")
    vals = data.values(q)
    dofs = data.input_dofs()
    labels = dofs if dofs is not None else list(range(1, data.m + 1))
    header = ["freq"]
    cols: list[tuple[int, int]] = []
    for jj, j in enumerate(labels):
        for i in range(data.n):
            name = f"H{i + 1}_{j}"
            header += (
                [name]
                if fmt == "complex"
                else (
                    [name + ".re", name + ".im"]
                    if fmt == "reim"
                    else [name + ".mag", name + ".phase"]
                )
            )
            cols.append((i, jj))
    lines = [f"# quantity: {q}", f"# freq_unit: {unit}"]
    if fmt == "magphase":
        lines.append("# phase_unit: deg")
    if dofs is None:
        lines.append(
            "# inputs: columns number the inputs; read back with B=" + repr(data.B.tolist())
        )
    lines.append(",".join(header))
    freq = data.omega / FREQ_UNITS[unit]
    for r in range(freq.size):
        cells = [repr(float(freq[r]))]
        for i, jj in cols:
            z = complex(vals[r, i, jj])
            if fmt == "complex":
                cells.append(f"{z.real!r}{z.imag:+.17g}j")
            elif fmt == "reim":
                cells += [repr(z.real), repr(z.imag)]
            else:
                cells += [repr(abs(z)), repr(math.degrees(math.atan2(z.imag, z.real)))]
        lines.append(",".join(cells))
    Path(path).write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------ UFF 58
#: UFF specific data types (records 8-10) used here.
_UFF_ORDINATE = {8: "receptance", 11: "mobility", 12: "accelerance"}
_UFF_ORDINATE_CODE = {v: k for k, v in _UFF_ORDINATE.items()}
_UFF_FORCE = 13
_UFF_FREQUENCY = 18
_UFF_FRF = 4


def _pyuff() -> Any:
    try:
        import pyuff
    except ImportError:
        raise DataError(
            "reading or writing UFF files needs the optional package pyuff: "
            "pip install pyuff (or pip install 'receptance[frf]')"
        ) from None
    return pyuff


def read_uff_sets(path: str | Path) -> list[dict[str, Any]]:
    """Every dataset of a UFF file, as pyuff reads them (needs ``pyuff``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of dict
    """
    pyuff = _pyuff()
    name = str(path)
    if not Path(path).is_file():
        raise DataError(f"UFF file {name} does not exist")
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # pyuff raises plain Exceptions on malformed files
        raise DataError(f"{name}: pyuff cannot read this file ({exc})") from None
    return [sets] if isinstance(sets, dict) else list(sets)


def read_frf_uff(
    path: str | Path,
    *,
    quantity: str | None = None,
    B: Any = None,
    sets: Sequence[dict[str, Any]] | None = None,
    dofs: Sequence[int] | None = None,
) -> FRFData:
    """Read FRFs from a Universal File Format file, datasets 58 (needs ``pyuff``).

    Each dataset 58 of function type 4 (frequency response function) is one
    channel. Responses ``(rsp_node, rsp_dir)`` are numbered as DoFs ``1..n`` in
    sorted ``(node, |dir|)`` order; a negative direction flips the sign. A reference
    ``(ref_node, ref_dir)`` must be one of these DoFs (a point force there) unless
    ``B`` is given, in which case references are the inputs in sorted order. A
    roving-hammer file (one response, several references) is read by reciprocity
    ``H_ij = H_ji`` as a point force at the response DoF, responses at the references
    (which must include the response DoF: the driving point).
    The abscissa is frequency in Hz (UFF convention; a units label containing
    ``rad`` means rad/s). The kind of FRF comes from the ordinate data type
    (8 displacement, 11 velocity, 12 acceleration, over 13 force).

    Parameters
    ----------
    path : str or Path
    quantity : {"receptance", "mobility", "accelerance"}, optional
        Needed only when the file leaves the ordinate type unknown (0 or 1);
        otherwise it must agree with the file.
    B : array_like, shape (n, m), optional
        Input matrix when the inputs are not point forces at measured DoFs.
    sets : sequence of dict, optional
        The datasets already read by pyuff (else read from ``path``).
    dofs : sequence of int, optional
        The model DoF of each measured point, in sorted ``(node, |dir|)`` order of the
        responses (for a roving hammer, of the references); without it they are DoFs
        ``1..n`` in that order. Every DoF ``1..max(dofs)`` (or ``B``'s rows) must be
        measured; the error names what to measure.

    Returns
    -------
    FRFData

    Raises
    ------
    DataError
        ``pyuff`` missing, no FRF datasets, datasets of another function or data
        type, differing frequency lines, missing channels.
    """
    name = str(path)
    if sets is None:
        sets = read_uff_sets(path)
    frfs = [s for s in sets if int(s.get("type", -1)) == 58]
    if frfs and all(int(s.get("func_type", 0)) == 1 for s in frfs):
        raise DataError(
            f"{name} holds time records (function type 1), not FRFs: read it with read_frf "
            "(which estimates the FRFs) or read_time_uff and estimate_frf"
        )
    if not frfs:
        types = sorted({int(s.get("type", -1)) for s in sets})
        raise DataError(f"{name}: no dataset 58 (function at nodal DoF); found types {types}")
    q_given = _quantity(quantity) if quantity is not None else None
    entries: list[tuple[tuple[int, int], int, tuple[int, int], int, np.ndarray, np.ndarray]] = []
    kinds: set[str] = set()
    units: set[str] = set()
    for k, s in enumerate(frfs, start=1):
        where = f"{name}, dataset 58 #{k}"
        ft = int(s.get("func_type", 0))
        if ft != _UFF_FRF:
            raise DataError(
                f"{where} has function type {ft}; 4 (frequency response function) or, in "
                "a file of only those, 1 (time response) is read"
            )
        ab = int(s.get("abscissa_spec_data_type", 0))
        if ab not in (0, _UFF_FREQUENCY):
            raise DataError(
                f"{where}: abscissa data type {ab} is not frequency (18); an FRF needs a "
                "frequency abscissa"
            )
        lab = str(s.get("abscissa_axis_units_lab", "")).lower()
        units.add("rad/s" if "rad" in lab else "Hz")
        od = int(s.get("ordinate_spec_data_type", 0))
        den = int(s.get("orddenom_spec_data_type", 0))
        if den not in (0, 1, _UFF_FORCE):
            raise DataError(
                f"{where}: the FRF denominator has data type {den}; only force (13) is read "
                "(response over force)"
            )
        if od in _UFF_ORDINATE:
            kind = _UFF_ORDINATE[od]
            if q_given is not None and q_given != kind:
                raise DataError(
                    f"{where} holds {kind} (ordinate type {od}) but quantity={q_given!r} "
                    "was asked; drop the quantity argument or fix the file"
                )
        elif od in (0, 1):
            if q_given is None:
                raise DataError(
                    f"{where}: the ordinate data type is {od} (unknown); say what the file "
                    "holds with quantity='receptance', 'mobility' or 'accelerance'"
                )
            kind = q_given
        else:
            raise DataError(
                f"{where}: ordinate data type {od} is not displacement (8), velocity (11) "
                "or acceleration (12)"
            )
        kinds.add(kind)
        rsp = (int(s["rsp_node"]), int(s["rsp_dir"]))
        ref = (int(s["ref_node"]), int(s["ref_dir"]))
        if rsp[1] == 0 or ref[1] == 0:
            raise DataError(f"{where}: direction 0 (scalar) cannot be placed on a DoF")
        x = np.asarray(s["x"], dtype=float)
        y = np.asarray(s["data"], dtype=complex)
        if x.shape != y.shape:
            raise DataError(f"{where}: {x.size} abscissa values for {y.size} data values")
        entries.append(
            (
                (rsp[0], abs(rsp[1])),
                int(np.sign(rsp[1])),
                (ref[0], abs(ref[1])),
                int(np.sign(ref[1])),
                x,
                y,
            )
        )
    if len(kinds) > 1:
        raise DataError(f"{name}: datasets mix {sorted(kinds)}; use one kind of FRF per file")
    if len(units) > 1:
        raise DataError(f"{name}: datasets mix frequency units {sorted(units)}")
    x0 = entries[0][4]
    for e in entries[1:]:
        if e[4].shape != x0.shape or not np.allclose(e[4], x0, rtol=1e-9, atol=0):
            raise DataError(
                f"{name}: channels have different frequency lines; resample them onto one grid"
            )
    if B is None and len({e[0] for e in entries}) == 1 and len({e[2] for e in entries}) > 1:
        # roving hammer: one response, references at every DoF; by reciprocity
        # (H_ij = H_ji) the row is the column of a point force at the response DoF
        entries = [(e[2], e[3], e[0], e[1], e[4], e[5]) for e in entries]
    points = sorted({e[0] for e in entries})
    if dofs is None:
        dof_of = {p: k + 1 for k, p in enumerate(points)}
    else:
        declared = _dof_list(dofs, name)
        if len(declared) != len(points):
            listed = "; ".join(f"node {p[0]} dir {p[1]}" for p in points)
            raise DataError(
                f"{name}: dofs lists {len(declared)} DoF(s) but the file measures "
                f"{len(points)} point(s) ({listed}); give one DoF per point, in that order"
            )
        dof_of = dict(zip(points, declared, strict=True))
    if B is None:
        refs = sorted({e[2] for e in entries})
        for r in refs:
            if r not in dof_of:
                raise DataError(
                    f"{name}: reference node {r[0]} direction {r[1]} is not among the response "
                    "DoFs; measure the driving point too, or give B"
                )
        input_index = {r: j for j, r in enumerate(sorted(refs, key=lambda r: dof_of[r]))}
        input_dofs: list[int] | None = [dof_of[r] for r in input_index]
    else:
        refs = sorted({e[2] for e in entries})
        input_index = {r: j for j, r in enumerate(refs)}
        input_dofs = None
    n, m = max(dof_of.values()), len(input_index)
    if B is not None:
        n = max(n, int(np.asarray(B, dtype=float).reshape(len(B), -1).shape[0]))
    if dofs is not None:
        _check_layout(name, list(dof_of.values()), n,
                      [str(j) for j in (input_dofs or range(1, m + 1))])
    values = np.full((x0.size, n, m), np.nan, dtype=complex)
    seen = np.zeros((n, m), dtype=bool)
    for rsp, rs, ref, fs, _, y in entries:
        i, j = dof_of[rsp] - 1, input_index[ref]
        if seen[i, j]:
            raise DataError(
                f"{name}: two datasets for response {rsp} and reference {ref}; keep one"
            )
        seen[i, j] = True
        values[:, i, j] = y * rs * fs
    if not seen.all():
        miss = [
            f"response DoF {i + 1} / reference {list(input_index)[j]}"
            for i, j in np.argwhere(~seen)
        ]
        raise DataError(
            f"{name}: missing channel(s): {'; '.join(miss)}; every DoF needs a response to "
            "every input"
        )
    return FRFData.from_arrays(
        x0,
        values,
        freq_unit=units.pop(),
        quantity=kinds.pop(),
        input_dofs=input_dofs,
        B=B,
        source=name,
    )


def write_frf_uff(
    data: FRFData, path: str | Path, *, quantity: str = "receptance", binary: bool = True
) -> None:
    """Write FRFs as UFF datasets 58, one per channel (needs ``pyuff``).

    DoF ``i`` is written as node ``i``, direction ``+1``; an input is written as the
    reference node of its DoF when ``B`` is made of unit columns, else as node ``j``
    (read those back with ``B``). Frequencies are in Hz, values double precision.

    Parameters
    ----------
    data : FRFData
    path : str or Path
        Overwritten if it exists.
    quantity : {"receptance", "mobility", "accelerance"}
    binary : bool
        Binary 58b (exact). ASCII 58 (``False``) is readable text, but pyuff writes
        its abscissa with 6 significant digits, which moves lightly damped peaks.
    """
    pyuff = _pyuff()
    q = _quantity(quantity)
    target = Path(path)
    if target.exists():
        target.unlink()
    vals = data.values(q)
    dofs = data.input_dofs()
    sets = []
    for j in range(data.m):
        ref_node = dofs[j] if dofs is not None else j + 1
        for i in range(data.n):
            sets.append(
                pyuff.prepare_58(
                    binary=int(bool(binary)),
                    func_type=_UFF_FRF,
                    rsp_node=i + 1,
                    rsp_dir=1,
                    ref_node=ref_node,
                    ref_dir=1,
                    data=np.ascontiguousarray(vals[:, i, j]),
                    x=data.freq_hz,
                    id1=f"receptance FRF H{i + 1}_{ref_node}",
                    rsp_ent_name="receptance",
                    ref_ent_name="receptance",
                    abscissa_spacing=0,
                    abscissa_spec_data_type=_UFF_FREQUENCY,
                    abscissa_axis_units_lab="Hz",
                    ordinate_spec_data_type=_UFF_ORDINATE_CODE[q],
                    orddenom_spec_data_type=_UFF_FORCE,
                )
            )
    pyuff.UFF(str(target)).write_sets(sets, mode="add")


# ------------------------------------------------------------ synthetic data
def synthetic_frf(
    system: ReceptanceModel,
    f_min: float,
    f_max: float,
    df: float,
    *,
    noise: float = 0.0,
    seed: int | np.random.Generator | None = None,
    full: bool = False,
) -> FRFData:
    """Synthetic measured receptances of a known system, with relative complex noise.

    ``H_meas(jw) = H(jw) B * (1 + noise * e)`` entry by entry, with ``e`` complex
    standard Gaussian (independent real and imaginary parts of variance 1/2, so
    ``E|e|^2 = 1``): ``noise = 0.01`` is 1 % RMS error on every value.

    Parameters
    ----------
    system : ReceptanceModel
        The true system (e.g. a :class:`~receptance.models.system.SecondOrderSystem`).
    f_min, f_max, df : float
        Frequency band and resolution [Hz]; ``f_min > 0``.
    noise : float
        Relative noise level (RMS), >= 0.
    seed : int or numpy Generator, optional
        Random seed for reproducible noise.
    full : bool
        If True, the full ``n x n`` receptance (a force at every DoF, ``B = I``);
        otherwise ``H B`` with the system's ``B``.

    Returns
    -------
    FRFData
    """
    if not isinstance(system, ReceptanceModel):
        raise DataError(f"system must be a SecondOrderSystem or a modal model, got "
                        f"{type(system).__name__}")
    if not (f_min > 0 and f_max > f_min and df > 0):
        raise DataError(f"need 0 < f_min < f_max and df > 0; got {f_min}, {f_max}, {df}")
    if not (np.isfinite(noise) and noise >= 0):
        raise DataError(f"noise must be a finite relative level >= 0, got {noise}")
    f = f_min + df * np.arange(int(math.floor((f_max - f_min) / df + 1e-9)) + 1)
    s = 2j * math.pi * f
    if full:
        H = np.asarray(system.receptance(s), dtype=complex)
        Bm = np.eye(system.n)
    else:
        fn = getattr(system, "receptance_input", None)
        H = np.asarray(fn(s) if fn is not None else system.receptance(s) @ system.B, dtype=complex)
        Bm = np.asarray(system.B, dtype=float)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if noise > 0:
        e = (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)) / math.sqrt(2.0)
        H = H * (1.0 + noise * e)
    return FRFData(2 * math.pi * f, H, Bm, quantity="receptance", source="synthetic")
