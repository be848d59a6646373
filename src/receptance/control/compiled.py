"""The controller packed into flat arrays: the state the rendered loop advances.

The controller's equations are written once (:mod:`receptance.control.blocks`) and
rendered for numba or the Python interpreter (:mod:`receptance.control.program` for
``Controller.step``, :mod:`receptance.simulation.loop` for the closed loop); every
rendering reads and writes this packing:

- the state is rows of one array ``S`` of shape ``(rows, batch)`` (scenario-last), the
  parameters one array ``P``, the layout (offsets, sizes, block kinds) one array ``I``;
- the model state and the filter state are double-buffered by the parity of the call
  number (the new state is written beside the one it is computed from);
- the linear predictor parts are stored as sparse (COO) row-major entries: a rendering
  writes one term per stored entry, so a product skips only exact zeros.

:func:`pack_controller` uses only the public protocol of the blocks: each block's class
says how it packs (``kernel_kind``: predictors ``"none"``, ``"continuous_fsp"``,
``"lti"``; estimators ``"fixed"``, ``"uio"``, ``"reference15"``), its
``runtime_parameters()`` give the constants, and ``Controller.state()`` the state. It
returns ``None`` for a block of another kind, in which case the numpy path runs.
:func:`unpack_state` and :func:`pack_state` map the packed state to the controller's
``state()`` dict and back; :func:`write_back` loads it into the objects
(``Controller.load_state``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from receptance.errors import SimulationError

__all__ = ["ESTIMATOR_KINDS", "PREDICTOR_KINDS", "ControllerPack", "kernel_kind",
           "pack_controller", "pack_state", "unpack_state", "write_back"]


# predictor kinds
P_NONE, P_CFSP, P_LTI = 0, 1, 2
# estimator kinds
E_NONE, E_FIXED, E_UIO, E_REF15 = 0, 1, 2, 3


# =============================================================================
# layout of the packed controller
# =============================================================================
# I[0:HEADER] holds sizes and offsets: rows of the state S (scenario-last, (rows, B)),
# offsets into the parameters P (1-D) and into I itself (the COO indices).
(H_N, H_M, H_RATIO, H_PKIND, H_EKIND, H_MODE, H_PROJECT, H_D, H_NH, H_NZ, H_NLU,
 H_ROWS, H_COLS, H_PTR, H_FIRST,
 S_HV, S_HU, S_HXF, S_HXDF, S_XHAT, S_LINE, S_Z, S_LU,
 S_R, S_L, S_OM, S_AR, S_AL, S_VH, S_XIP, S_UBAR,
 P_FT, P_GT, P_AD, P_BD, P_PINVT, P_PADT, P_KR, P_KL, P_VALS, P_BETA, P_SIGN,
 # the compensation blocks (issue 14): the tracking law's histories of the estimates,
 # the backlash inverse (widths, direction, the histories of both), the saturation
 # handling (limits, the clip side's history) and their adaptation gains
 H_TRACK, H_BL, H_SAT, S_RH, S_LH, S_CR, S_CL, S_DIR, S_DH, S_SU, S_SL, S_CH, P_GB, P_GS,
 S_CRH, S_CLH, HEADER) = range(59)


# =============================================================================
# packing
# =============================================================================
def _coo_parts(mats: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Row-major COO entries of the matrices, concatenated, and where each one starts.

    A row without a nonzero gets one explicit zero (column 0), so every row is written.
    """
    rows, cols, vals, ptr = [], [], [], [0]
    for M in mats:
        M = np.asarray(M, dtype=float).copy()
        if M.size:
            empty = ~np.any(M != 0, axis=1)
            r, c = np.nonzero((M != 0) | (empty[:, None] & (np.arange(M.shape[1]) == 0)))
        else:
            r = c = np.zeros(0, dtype=np.int64)
        rows.append(r)
        cols.append(c)
        vals.append(M[r, c])
        ptr.append(ptr[-1] + r.size)
    return (np.concatenate(rows).astype(np.int64), np.concatenate(cols).astype(np.int64),
            np.concatenate(vals).astype(float), np.asarray(ptr, dtype=np.int64))


class ControllerPack:
    """A controller as three flat arrays: state ``S`` (rows, batch), ``P``, ``I``.

    Build it with :func:`pack_controller`; :meth:`rows` reads a block of state rows.
    """

    def __init__(self, batch: int) -> None:
        self.batch = int(batch)
        self._I = [0] * HEADER
        self._Iextra: list[np.ndarray] = []
        self._ni = HEADER
        self._P: list[np.ndarray] = []
        self._np = 0
        self._ns = 0
        self.S = np.zeros((0, self.batch))
        self.P = np.zeros(0)
        self.I = np.zeros(HEADER, dtype=np.int64)
        self.calls = 0

    @classmethod
    def from_arrays(cls, S: np.ndarray, P: np.ndarray, I: np.ndarray) -> ControllerPack:
        """A pack from its three arrays (an export read back; the layout is ``I``'s).

        Raises
        ------
        SimulationError
            Arrays whose sizes do not fit the layout in ``I``.
        """
        S = np.array(S, dtype=float, order="C", ndmin=2)
        I = np.array(I, dtype=np.int64)
        P = np.array(P, dtype=float)
        if I.size < HEADER or I[H_PKIND] not in PREDICTOR_KINDS.values() \
                or I[H_EKIND] not in (E_NONE, *ESTIMATOR_KINDS.values()):
            raise SimulationError("the packed layout I is not a receptance controller's")
        pk = cls(S.shape[1])
        pk.S, pk.P, pk.I = S, P, I
        return pk

    # -------------------------------------------------------------- building
    def _rows(self, field: int, count: int) -> None:
        self._I[field] = self._ns
        self._ns += int(count)

    def _par(self, field: int, value: Any) -> None:
        flat = np.ravel(np.asarray(value, dtype=float), order="C")
        self._I[field] = self._np
        self._P.append(flat)
        self._np += flat.size

    def _ints(self, field: int, value: np.ndarray) -> None:
        self._I[field] = self._ni
        self._Iextra.append(np.asarray(value, dtype=np.int64).ravel())
        self._ni += self._Iextra[-1].size

    def _finish(self) -> None:
        self.I = np.concatenate([np.asarray(self._I, dtype=np.int64), *self._Iextra])
        self.P = np.concatenate(self._P) if self._P else np.zeros(0)
        self.S = np.zeros((max(self._ns, 1), self.batch))

    # ------------------------------------------------------------------ views
    @property
    def pkind(self) -> int:
        """Predictor kind (``P_NONE``, ``P_CFSP``, ``P_LTI``)."""
        return int(self.I[H_PKIND])

    @property
    def ekind(self) -> int:
        """Estimator kind (``E_NONE``, ``E_FIXED``, ``E_UIO``, ``E_REF15``)."""
        return int(self.I[H_EKIND])

    def rows(self, field: int, count: int, first: int = 0) -> np.ndarray:
        """State rows ``field + first : field + first + count`` as a (batch, count) copy."""
        o = int(self.I[field]) + first
        return self.S[o : o + count].T.copy()

    def slots(self, field: int, count: int, width: int) -> np.ndarray:
        """``count`` slots of ``width`` rows from ``field`` on, as a (count, batch, width) copy."""
        o = int(self.I[field])
        return np.moveaxis(self.S[o : o + count * width].reshape(count, width, -1), 2, 1).copy()

    def set_rows(self, field: int, value: np.ndarray, first: int = 0) -> None:
        """Write (batch, count) values into the state rows of ``field``."""
        value = np.asarray(value, dtype=float)
        o = int(self.I[field]) + first
        self.S[o : o + value.shape[1]] = value.T

    def set_slots(self, field: int, value: np.ndarray) -> None:
        """Write (count, batch, width) values into the slots from ``field`` (as :meth:`slots`)."""
        value = np.asarray(value, dtype=float)
        count, batch, width = value.shape
        o = int(self.I[field])
        self.S[o : o + count * width] = np.moveaxis(value, 1, 2).reshape(count * width, batch)


#: Predictor ``kernel_kind`` -> packed kind (``None``, no predictor, packs as ``"none"``).
PREDICTOR_KINDS = {"none": P_NONE, "continuous_fsp": P_CFSP, "lti": P_LTI}
#: Estimator ``kernel_kind`` -> packed kind (``None``, no estimator, is ``E_NONE``).
ESTIMATOR_KINDS = {"fixed": E_FIXED, "uio": E_UIO, "reference15": E_REF15}


def kernel_kind(block: Any) -> str | None:
    """How the kernel packs ``block``: the ``kernel_kind`` its own class declares.

    A subclass inherits no kind (its step may differ from the one the kernel runs): it
    runs in numpy unless it declares a ``kernel_kind`` itself. ``None`` (no block) is
    ``"none"``.
    """
    if block is None:
        return "none"
    return vars(type(block)).get("kernel_kind")


def _predictor_parts(pred: Any, n: int, m: int) -> dict[str, Any] | None:
    """Kind, sizes and matrices of a predictor the kernel knows (``None`` otherwise)."""
    N = 2 * n
    empty = np.zeros((0, 0))
    out: dict[str, Any] = {"Ad": empty, "Bd": empty, "d": 1, "coo": [empty] * 5, "nz": 0,
                           "nlu": 0}
    pkind = PREDICTOR_KINDS.get(kernel_kind(pred))
    if pkind is None:
        return None
    out["pkind"] = pkind
    if pkind == P_CFSP:
        rt = pred.runtime_parameters()
        out.update(Ad=np.asarray(rt.Ad, float), Bd=np.asarray(rt.Bd, float), d=int(rt.d))
        phi = rt.phi
        if phi is not None:
            # with a first-order hold the filter starts from zero continuous state at the
            # first call after a reset (rt.state_offset); ZOH filters have none
            G1 = rt.state_offset
            out["coo"] = [np.asarray(phi.A), np.asarray(phi.B), np.asarray(phi.C),
                          np.asarray(phi.D), empty if G1 is None else np.asarray(G1)]
            out["nz"] = phi.n_states
            if not any(np.any(c) for c in out["coo"][:4]):
                return None
    elif pkind == P_LTI:
        rt = pred.runtime_parameters()
        A, Bm, C, Dm = (np.asarray(a, dtype=float) for a in (rt.A, rt.B, rt.C, rt.D))
        if Bm.shape[1] != m + N or C.shape[0] != N or np.any(Dm[:, :m]):
            return None
        out.update(coo=[A, Bm, C, Dm, empty], nz=A.shape[0], nlu=m + N)
    return out


def pack_controller(ctl: Any, batch: int) -> ControllerPack | None:
    """Pack ``ctl`` (a :class:`~receptance.control.controller.Controller`) for ``batch`` scenarios.

    Reads only the public protocol of the blocks: their ``kernel_kind`` (see
    :func:`kernel_kind`), ``runtime_parameters()`` for the constants, and the controller's
    ``state()`` for the state packed (so call it with the controller at ``batch``, e.g.
    right after ``ctl.reset(batch)``). Returns ``None`` when a block is not supported
    (then the numpy objects must run).
    """
    n, m, B = ctl.n, ctl.m, int(batch)
    N = 2 * n
    parts = _predictor_parts(ctl.predictor, n, m)
    if parts is None:
        return None
    est = ctl.estimator
    nh, project, sign = 1, 0, 1.0
    kr = kl = np.zeros(m)
    PinvT = PAdT = np.zeros((N, m))
    if est is None:
        ekind = E_NONE
    else:
        ekind = ESTIMATOR_KINDS.get(kernel_kind(est))
        if ekind is None:
            return None
        par = est.runtime_parameters()
        if ekind in (E_UIO, E_REF15):
            kr, kl, project = par.gain_right, par.gain_left, int(par.project)
        if ekind == E_UIO:
            nh, sign = int(par.history), float(par.omega_sign)
            PinvT, PAdT = par.Bd_pinv_T, par.Bd_pinv_Ad_T
    track = int(ekind == E_UIO and bool(getattr(par, "tracking", False)))
    sat, bl = getattr(ctl, "saturation", None), getattr(ctl, "backlash", None)
    for block, kind in ((sat, "saturation"), (bl, "backlash")):
        if block is not None and kernel_kind(block) != kind:
            return None
    state = ctl.state()
    if est is not None and np.shape(state["estimator.right"]) != (B, m):
        return None
    pk = ControllerPack(B)
    nz, nlu, d = parts["nz"], parts["nlu"], parts["d"]
    pk._I[H_N], pk._I[H_M], pk._I[H_RATIO] = n, m, int(ctl.ratio)
    pk._I[H_PKIND], pk._I[H_EKIND] = parts["pkind"], ekind
    pk._I[H_MODE] = {"smooth": 0, "exact": 1, "none": 2}[ctl.inverse]
    pk._I[H_PROJECT], pk._I[H_D], pk._I[H_NH] = project, d, nh
    pk._I[H_NZ], pk._I[H_NLU] = nz, nlu
    pk._I[H_TRACK], pk._I[H_BL], pk._I[H_SAT] = track, int(bl is not None), int(sat is not None)
    for field, count in ((S_HV, m), (S_HU, m), (S_HXF, n), (S_HXDF, n), (S_XHAT, 2 * N),
                         (S_LINE, d * N), (S_Z, 2 * nz), (S_LU, nlu), (S_R, m), (S_L, m),
                         (S_OM, m), (S_AR, m), (S_AL, m), (S_VH, nh * m), (S_XIP, N),
                         (S_UBAR, m), (S_RH, track * nh * m), (S_LH, track * nh * m),
                         (S_CR, m if bl else 0), (S_CL, m if bl else 0),
                         (S_DIR, m if bl else 0), (S_DH, nh * m if bl else 0),
                         (S_SU, m if sat else 0), (S_SL, m if sat else 0),
                         (S_CH, nh * m if sat else 0), (S_CRH, nh * m if bl else 0),
                         (S_CLH, nh * m if bl else 0)):
        pk._rows(field, count)
    rows, cols, vals, ptr = _coo_parts(parts["coo"])
    first = np.ones(rows.size, dtype=np.int64)
    for a_, b_ in zip(ptr[:-1], ptr[1:], strict=True):
        first[a_ + 1 : b_] = rows[a_ + 1 : b_] != rows[a_ : b_ - 1]
    pk._ints(H_FIRST, first)
    pk._ints(H_ROWS, rows)
    pk._ints(H_COLS, cols)
    pk._ints(H_PTR, ptr)
    for field, value in ((P_FT, ctl.F.T), (P_GT, ctl.G.T), (P_AD, parts["Ad"]),
                         (P_BD, parts["Bd"]), (P_PINVT, PinvT), (P_PADT, PAdT), (P_KR, kr),
                         (P_KL, kl), (P_VALS, vals), (P_BETA, ctl.beta), (P_SIGN, sign),
                         (P_GB, np.zeros(0) if bl is None else bl.step_gain),
                         (P_GS, np.zeros(0) if sat is None else sat.step_gain)):
        pk._par(field, value)
    pk._finish()
    pack_state(ctl, pk, state)
    return pk


def _samples(calls: int, ratio: int) -> int:
    """Sample instants among the first ``calls`` controller calls."""
    return (calls - 1) // ratio + 1 if calls else 0


def _part(state: dict[str, Any], prefix: str) -> dict[str, Any]:
    """The entries of ``state`` under ``prefix`` (``"predictor."``), without it."""
    return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}


def unpack_state(ctl: Any, pack: ControllerPack) -> dict[str, np.ndarray]:
    """The ``Controller.state()`` of ``ctl`` whose runtime state is ``pack`` (copies).

    Parameters
    ----------
    ctl : Controller
        The controller ``pack`` was packed from.
    pack : ControllerPack
        Its packed state after ``pack.calls`` calls.

    Returns
    -------
    dict of str to ndarray
        The keys and shapes of the numpy controller
        (:meth:`receptance.control.controller.Controller.state`).
    """
    n, m, calls = ctl.n, ctl.m, int(pack.calls)
    N, nz, par = 2 * n, int(pack.I[H_NZ]), calls & 1
    exc = 0.0
    if ctl.excitation is not None and calls:
        exc = float(ctl.excitation(((calls - 1) // ctl.ratio) * ctl.Ts))
    out = {"calls": np.array(calls), "v": pack.rows(S_HV, m), "u_hat": pack.rows(S_HU, m),
           "x_f": pack.rows(S_HXF, n), "xdot_f": pack.rows(S_HXDF, n),
           "excitation": np.array(exc)}
    pred: dict[str, np.ndarray] = {}
    if pack.pkind == P_CFSP:
        d = int(pack.I[H_D])
        # slot q holds the model state of the last call k = q (mod d); oldest first
        # from the slot of the next call
        order = (calls + np.arange(d)) % d
        pred = {"model": pack.rows(S_XHAT, N, par * N),
                "delay_line": np.moveaxis(pack.slots(S_LINE, d, N)[order], 0, 1),
                "phi": pack.rows(S_Z, nz, par * nz), "started": np.array(calls > 0)}
    elif pack.pkind == P_LTI:
        pred = ctl.predictor.split_state(pack.rows(S_Z, nz, par * nz))
    est: dict[str, np.ndarray] = {}
    if pack.ekind != E_NONE:
        est = {"right": pack.rows(S_R, m), "left": pack.rows(S_L, m)}
    if pack.ekind in (E_UIO, E_REF15):
        est.update(omega=pack.rows(S_OM, m), adapted_right=pack.rows(S_AR, m) > 0.5,
                   adapted_left=pack.rows(S_AL, m) > 0.5)
    if pack.ekind == E_UIO:
        nh, samples = int(pack.I[H_NH]), _samples(calls, ctl.ratio)
        # slot q holds v of the last sample s = q (mod nh); oldest first from the next one
        order = (samples + np.arange(nh)) % nh
        est.update(v_history=np.moveaxis(pack.slots(S_VH, nh, m)[order], 0, 1),
                   xi_prev=pack.rows(S_XIP, N), has_previous=np.array(samples > 0))
    elif pack.ekind == E_REF15:
        est["v_prev"] = pack.rows(S_VH, m)
    nh = int(pack.I[H_NH])
    order = (_samples(calls, ctl.ratio) + np.arange(nh)) % nh  # oldest first

    def ring(field: int) -> np.ndarray:
        return np.moveaxis(pack.slots(field, nh, m)[order], 0, 1)

    if int(pack.I[H_TRACK]):
        est.update(right_history=ring(S_RH), left_history=ring(S_LH))
    if int(pack.I[H_SAT]):
        out.update({"saturation.upper": pack.rows(S_SU, m), "saturation.lower":
                    pack.rows(S_SL, m), "saturation.clip_history": ring(S_CH)})
    if int(pack.I[H_BL]):
        out.update({"backlash.right": pack.rows(S_CR, m), "backlash.left": pack.rows(S_CL, m),
                    "backlash.direction": pack.rows(S_DIR, m),
                    "backlash.direction_history": ring(S_DH),
                    "backlash.right_history": ring(S_CRH),
                    "backlash.left_history": ring(S_CLH)})
    out.update({f"predictor.{k}": v for k, v in pred.items()})
    out.update({f"estimator.{k}": v for k, v in est.items()})
    return out


def pack_state(ctl: Any, pack: ControllerPack, state: dict[str, Any]) -> None:
    """Write a ``Controller.state()`` of ``ctl`` into ``pack`` (inverse of :func:`unpack_state`).

    Parameters
    ----------
    ctl : Controller
        The controller ``pack`` was packed from (its blocks map their state dicts).
    pack : ControllerPack
        Written in place, ``pack.calls`` included.
    state : dict of str to ndarray
        Keys and shapes of :meth:`receptance.control.controller.Controller.state`.

    Raises
    ------
    SimulationError
        If the state is not one a controller call sequence reaches (a started
        predictor or a UIO with a previous ``xi`` at call 0, or the reverse): the packed
        blocks derive those from the call count.
    """
    n, m, calls = ctl.n, ctl.m, int(state["calls"])
    N, nz, par = 2 * n, int(pack.I[H_NZ]), calls & 1
    for field, key in ((S_HV, "v"), (S_HU, "u_hat"), (S_HXF, "x_f"), (S_HXDF, "xdot_f")):
        pack.set_rows(field, state[key])
    pred = _part(state, "predictor.")
    if pack.pkind == P_CFSP:
        if bool(pred["started"]) != (calls > 0):
            raise SimulationError(
                f"the predictor state says started={bool(pred['started'])} at call {calls}; "
                "the compiled controller starts the predictor at call 0 only"
            )
        d = int(pack.I[H_D])
        line = np.asarray(pred["delay_line"], dtype=float)
        slots = np.empty((d, pack.batch, N))
        slots[(calls + np.arange(d)) % d] = np.moveaxis(line, 1, 0)
        pack.set_slots(S_LINE, slots)
        pack.set_rows(S_XHAT, pred["model"], par * N)
        pack.set_rows(S_Z, pred["phi"], par * nz)
    elif pack.pkind == P_LTI:
        pack.set_rows(S_Z, ctl.predictor.join_state(pred), par * nz)
        pack.set_rows(S_LU, state["v"])  # the held v, the first inputs of the block
    est = _part(state, "estimator.")
    if pack.ekind != E_NONE:
        pack.set_rows(S_R, est["right"])
        pack.set_rows(S_L, est["left"])
    if pack.ekind in (E_UIO, E_REF15):
        pack.set_rows(S_OM, est["omega"])
        pack.set_rows(S_AR, np.asarray(est["adapted_right"], dtype=float))
        pack.set_rows(S_AL, np.asarray(est["adapted_left"], dtype=float))
    if pack.ekind == E_UIO:
        nh, samples = int(pack.I[H_NH]), _samples(calls, ctl.ratio)
        if bool(est["has_previous"]) != (samples > 0):
            raise SimulationError(
                f"the UIO state says has_previous={bool(est['has_previous'])} after {samples} "
                "samples; the compiled controller observes at every sample instant"
            )
        hist = np.asarray(est["v_history"], dtype=float)
        slots = np.empty((nh, pack.batch, m))
        slots[(samples + np.arange(nh)) % nh] = np.moveaxis(hist, 1, 0)
        pack.set_slots(S_VH, slots)
        pack.set_rows(S_XIP, est["xi_prev"])
    elif pack.ekind == E_REF15:
        pack.set_rows(S_VH, est["v_prev"])
    nh = int(pack.I[H_NH])
    where = (_samples(calls, ctl.ratio) + np.arange(nh)) % nh

    def set_ring(field: int, value: Any) -> None:
        slots = np.empty((nh, pack.batch, m))
        slots[where] = np.moveaxis(np.asarray(value, dtype=float), 1, 0)
        pack.set_slots(field, slots)

    if int(pack.I[H_TRACK]):
        set_ring(S_RH, est["right_history"])
        set_ring(S_LH, est["left_history"])
    if int(pack.I[H_SAT]):
        pack.set_rows(S_SU, state["saturation.upper"])
        pack.set_rows(S_SL, state["saturation.lower"])
        set_ring(S_CH, state["saturation.clip_history"])
    if int(pack.I[H_BL]):
        pack.set_rows(S_CR, state["backlash.right"])
        pack.set_rows(S_CL, state["backlash.left"])
        pack.set_rows(S_DIR, state["backlash.direction"])
        set_ring(S_DH, state["backlash.direction_history"])
        set_ring(S_CRH, state["backlash.right_history"])
        set_ring(S_CLH, state["backlash.left_history"])
    pack.calls = calls


def write_back(ctl: Any, pack: ControllerPack) -> None:
    """Leave ``ctl``, its estimator and its predictor in the state the packed controller is in.

    ``ctl.load_state(unpack_state(ctl, pack))``: the public state protocol only.
    """
    ctl.load_state(unpack_state(ctl, pack))
