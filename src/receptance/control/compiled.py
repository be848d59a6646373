"""The controller packed into flat arrays and its compiled (numba) step.

Used by :class:`receptance.control.controller.Controller` (compiled ``step``) and by the
simulation loop (:mod:`receptance.simulation.kernel`). The runtime blocks (continuous or
discrete FSP, UIO / reference [15] / fixed break points, feedback, dead-zone inverse,
excitation) are packed into flat arrays and stepped by ``numba.njit`` functions that do the
same arithmetic, in the same order, as the numpy objects:

- states are stored *scenario-last* (``(width, batch)``), so every inner loop runs over
  the scenarios of a block and vectorises;
- the controller state is rows of one array ``S`` (parameters in ``P``, layout in ``I``),
  so the compiled blocks take three arrays and no reference counting happens in the
  loops; :func:`ctl_step` is one :meth:`Controller.step` for a whole batch;
- the linear predictor parts are stored as sparse (COO) matrices: a product skips only
  exact zeros, so it equals the dense product term for term.

:func:`pack_controller` reads the matrices of the blocks (for the predictors,
``ContinuousFSP.runtime_matrices()`` and ``DiscreteFSP.state_space()``) and returns
``None`` for anything it does not know, in which case the numpy path runs.
"""

from __future__ import annotations

from typing import Any

import numba as nb
import numpy as np

from receptance.control import predictor as pm
from receptance.control.adaptive import FixedBreakPoints, Reference15Estimator, UIOEstimator

__all__ = ["ControllerPack", "ctl_call", "ctl_step", "pack_controller", "write_back"]


# predictor kinds
P_NONE, P_CFSP, P_LTI = 0, 1, 2
# estimator kinds
E_NONE, E_FIXED, E_UIO, E_REF15 = 0, 1, 2, 3


# =============================================================================
# layout of the packed controller
# =============================================================================
# I[0:HEADER] holds sizes and offsets: rows of the state S (scenario-last, (rows, B)),
# offsets into the parameters P (1-D) and into I itself (the COO indices).
(H_N, H_M, H_RATIO, H_PKIND, H_EKIND, H_MODE, H_PROJECT, H_D, H_NH, H_NZ, H_NLU, H_NT,
 H_ROWS, H_COLS, H_PTR, H_FIRST,
 S_HV, S_HU, S_HXF, S_HXDF, S_PR, S_XHAT, S_XN, S_LINE, S_E, S_Z, S_ZN, S_LU, S_LTMP,
 S_R, S_L, S_OM, S_AR, S_AL, S_VH, S_XIP, S_TA, S_TB, S_MEAS, S_UBAR,
 P_FT, P_GT, P_AD, P_BD, P_PINVT, P_PADT, P_KR, P_KL, P_VALS, P_BETA, P_SIGN,
 HEADER) = range(52)


# =============================================================================
# compiled blocks
# =============================================================================
# Every inner loop runs over the scenarios b of a block with unsigned indices (no
# wraparound checks, so it vectorises). The state is rows of one array S, the parameters
# one array P, the layout one array I: the inlined blocks pass three arrays (no
# reference counting inside the loops) and take no views.
@nb.njit(cache=True, inline="always")
def _coo(S, P, I, q0, q1, src, dst, b0, b1, assign):  # pragma: no cover - compiled
    """``S[dst + r] (+)= sum_c M[r, c] S[src + c]`` over the COO entries ``q0:q1``.

    Entries are row-major and every row has one (``assign``: the first entry of a row
    sets it, so no zeroing pass is needed; otherwise every entry accumulates).
    """
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    oR, oC, oV, oF = I[H_ROWS], I[H_COLS], I[P_VALS], I[H_FIRST]
    if b1 - b0 == 1:  # one scenario: accumulate each row in a register (same order)
        q = q0
        while q < q1:
            r = I[oR + q]
            acc = 0.0 if assign else S[nb.uint64(dst + r), ub0]
            if assign:
                acc = P[oV + q] * S[nb.uint64(src + I[oC + q]), ub0]
                q += 1
            while q < q1 and I[oR + q] == r:
                acc += P[oV + q] * S[nb.uint64(src + I[oC + q]), ub0]
                q += 1
            S[nb.uint64(dst + r), ub0] = acc
        return
    for q in range(q0, q1):
        a = P[oV + q]
        r = nb.uint64(dst + I[oR + q])
        c = nb.uint64(src + I[oC + q])
        if assign and I[oF + q]:
            for b in range(ub0, ub1):
                S[r, b] = a * S[c, b]
        else:
            for b in range(ub0, ub1):
                S[r, b] += a * S[c, b]


@nb.njit(cache=True, inline="always")
def _mat(S, P, o, rows, cols, trans, src, dst, b0, b1, acc):  # pragma: no cover - compiled
    """``S[dst + i] (+)= sum_j M[i, j] S[src + j]`` in order of ``j``.

    ``M`` is ``P[o:]`` as ``(rows, cols)`` row-major, or its transpose when ``trans`` (then
    it is stored ``(cols, rows)``, as ``src @ MT`` in numpy). ``acc``: add to ``dst``.
    """
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    if b1 - b0 == 1:  # one scenario: accumulate in a register (same order)
        for i in range(rows):
            di = nb.uint64(dst + i)
            a0 = P[o + i] if trans else P[o + i * cols]
            t = a0 * S[nb.uint64(src), ub0]
            if acc:
                t = S[di, ub0] + t
            for j in range(1, cols):
                a = P[o + j * rows + i] if trans else P[o + i * cols + j]
                t += a * S[nb.uint64(src + j), ub0]
            S[di, ub0] = t
        return
    for i in range(rows):
        di = nb.uint64(dst + i)
        for j in range(cols):
            a = P[o + j * rows + i] if trans else P[o + i * cols + j]
            sj = nb.uint64(src + j)
            if j == 0 and not acc:
                for b in range(ub0, ub1):
                    S[di, b] = a * S[sj, b]
            else:
                for b in range(ub0, ub1):
                    S[di, b] += a * S[sj, b]


@nb.njit(cache=True, inline="always")
def _zero(S, o, rows, b0, b1):  # pragma: no cover - compiled
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    if b1 - b0 == 1:  # one scenario: one loop over the rows (no per-row loops)
        for i in range(rows):
            S[nb.uint64(o + i), ub0] = 0.0
        return
    for i in range(rows):
        oi = nb.uint64(o + i)
        for b in range(ub0, ub1):
            S[oi, b] = 0.0


@nb.njit(cache=True, inline="always")
def _addrows(S, dst, a, c, rows, b0, b1):  # pragma: no cover - compiled
    """``S[dst + i] = S[a + i] + S[c + i]``."""
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    if b1 - b0 == 1:
        for i in range(rows):
            S[nb.uint64(dst + i), ub0] = S[nb.uint64(a + i), ub0] + S[nb.uint64(c + i), ub0]
        return
    for i in range(rows):
        di, ai, ci = nb.uint64(dst + i), nb.uint64(a + i), nb.uint64(c + i)
        for b in range(ub0, ub1):
            S[di, b] = S[ai, b] + S[ci, b]


@nb.njit(cache=True, inline="always")
def _copyrows(S, dst, src, rows, b0, b1):  # pragma: no cover - compiled
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    if b1 - b0 == 1:
        for i in range(rows):
            S[nb.uint64(dst + i), ub0] = S[nb.uint64(src + i), ub0]
        return
    for i in range(rows):
        di, si = nb.uint64(dst + i), nb.uint64(src + i)
        for b in range(ub0, ub1):
            S[di, b] = S[si, b]


@nb.njit(cache=True, nogil=True)
def ctl_call(S, P, I, b0, b1, k, exc):  # pragma: no cover - compiled
    """Controller call number ``k`` for scenarios ``b0:b1`` (``Controller.step``).

    Reads the measurement ``[x; x']`` from rows ``S_MEAS`` and the measured dead-zone
    output (reference [15]) from rows ``S_UBAR``; ``exc`` is the excitation of this
    sample (0 when none). Leaves the held ``v``, ``u_hat``, ``x_f``, ``x_f'`` in rows
    ``S_HV``, ``S_HU``, ``S_HXF``, ``S_HXDF``.
    """
    ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
    n, m = I[H_N], I[H_M]
    N = 2 * n
    pkind, ekind = I[H_PKIND], I[H_EKIND]
    ptr = I[H_PTR]
    pA, pB, pC, pD, pG = I[ptr], I[ptr + 1], I[ptr + 2], I[ptr + 3], I[ptr + 4]
    pE = I[ptr + 5]
    nz = I[H_NZ]
    o_pr, o_meas, o_e, o_lt, o_lu = I[S_PR], I[S_MEAS], I[S_E], I[S_LTMP], I[S_LU]
    o_line = I[S_LINE]
    # double buffers by the parity of k: the state now, and the next one
    o_z, o_zn = I[S_Z] + (k & 1) * nz, I[S_Z] + ((k + 1) & 1) * nz
    o_xhat, o_xn = I[S_XHAT] + (k & 1) * N, I[S_XHAT] + ((k + 1) & 1) * N
    # COO blocks: A = pA:pB, B = pB:pC, C = pC:pD, D = pD:pG, FOH offset G1 = pG:pE
    # ---------------------------------------------------------------- predict
    if pkind == P_NONE:
        _copyrows(S, o_pr, o_meas, N, b0, b1)
    elif pkind == P_CFSP:
        slot = o_line + (k % I[H_D]) * N
        if b1 - b0 == 1:
            for i in range(N):
                S[nb.uint64(o_e + i), ub0] = (S[nb.uint64(o_meas + i), ub0]
                                              - S[nb.uint64(slot + i), ub0])
        else:
            for i in range(N):
                ei, mi, li = nb.uint64(o_e + i), nb.uint64(o_meas + i), nb.uint64(slot + i)
                for b in range(ub0, ub1):
                    S[ei, b] = S[mi, b] - S[li, b]
        if k == 0 and pE > pG:  # FOH filter: start from zero continuous state
            _coo(S, P, I, pG, pE, o_e, o_lt, b0, b1, True)
            for i in range(nz):
                zi, ti = nb.uint64(o_z + i), nb.uint64(o_lt + i)
                for b in range(ub0, ub1):
                    S[zi, b] = 0.0 - S[ti, b]
        if pG > pA:  # a filter phi: C z + D e
            _coo(S, P, I, pC, pD, o_z, o_pr, b0, b1, True)
            _coo(S, P, I, pD, pG, o_e, o_pr, b0, b1, False)
        else:
            _copyrows(S, o_pr, o_e, N, b0, b1)
        _addrows(S, o_pr, o_pr, o_xhat, N, b0, b1)
    else:  # a discrete LTI predictor with inputs [v; xi] (no feedthrough of v)
        _copyrows(S, o_lu + m, o_meas, N, b0, b1)
        _coo(S, P, I, pC, pD, o_z, o_pr, b0, b1, True)
        _coo(S, P, I, pD, pG, o_lu, o_pr, b0, b1, False)
    # ---------------------------------------------------------- sample instant
    ratio = I[H_RATIO]
    o_hv, o_hu = I[S_HV], I[S_HU]
    if k % ratio == 0:
        s = k // ratio
        o_r, o_l, o_om, o_ar, o_al = I[S_R], I[S_L], I[S_OM], I[S_AR], I[S_AL]
        o_vh, o_ta, o_tb = I[S_VH], I[S_TA], I[S_TB]
        project = I[H_PROJECT]
        if ekind == E_UIO:
            pos = o_vh + (s % I[H_NH]) * m
            o_xip = I[S_XIP]
            if s > 0:
                # omega = Bd^+ xi[k] - (Bd^+ Ad) xi[k-1] - v[k-d-1]
                _mat(S, P, I[P_PINVT], m, N, True, o_meas, o_ta, b0, b1, False)
                _mat(S, P, I[P_PADT], m, N, True, o_xip, o_tb, b0, b1, False)
                sign = P[I[P_SIGN]]
                for i in range(m):
                    kr = P[I[P_KR] + i]
                    kl = P[I[P_KL] + i]
                    vi, ai, ci = nb.uint64(pos + i), nb.uint64(o_ta + i), nb.uint64(o_tb + i)
                    oi, ri, li = nb.uint64(o_om + i), nb.uint64(o_r + i), nb.uint64(o_l + i)
                    fri, fli = nb.uint64(o_ar + i), nb.uint64(o_al + i)
                    for b in range(ub0, ub1):
                        vd = S[vi, b]
                        w = S[ai, b] - S[ci, b]
                        w = w - sign * vd
                        S[oi, b] = w
                        fr = 1.0 if vd > 0.0 else 0.0
                        fl = 1.0 if vd < 0.0 else 0.0
                        S[fri, b] = fr
                        S[fli, b] = fl
                        rr = S[ri, b] - kr * (w * fr)
                        ll = S[li, b] + kl * (w * fl)
                        if project:
                            if rr < 0.0:
                                rr = 0.0
                            if ll < 0.0:
                                ll = 0.0
                        S[ri, b] = rr
                        S[li, b] = ll
            _copyrows(S, o_xip, o_meas, N, b0, b1)
        elif ekind == E_REF15:
            o_ub = I[S_UBAR]
            for i in range(m):
                kr = P[I[P_KR] + i]
                kl = P[I[P_KL] + i]
                for b in range(ub0, ub1):
                    vp = S[o_vh + i, b]
                    ee = S[o_ub + i, b] - vp
                    S[o_om + i, b] = ee
                    rr = S[o_r + i, b]
                    ll = S[o_l + i, b]
                    S[o_ar + i, b] = 1.0 if vp > 0.0 else 0.0
                    S[o_al + i, b] = 1.0 if vp < 0.0 else 0.0
                    if vp > 0.0:
                        rr = rr - kr * ee
                    if vp < 0.0:
                        ll = ll + kl * ee
                    if project:
                        if rr < 0.0:
                            rr = 0.0
                        if ll < 0.0:
                            ll = 0.0
                    S[o_r + i, b] = rr
                    S[o_l + i, b] = ll
        # feedback v = F x_f' + G x_f (+ excitation) and the dead-zone inverse
        _mat(S, P, I[P_FT], m, n, True, o_pr + n, o_ta, b0, b1, False)
        _mat(S, P, I[P_GT], m, n, True, o_pr, o_tb, b0, b1, False)
        mode = I[H_MODE]
        beta = P[I[P_BETA]]
        for i in range(m):
            ai, ci = nb.uint64(o_ta + i), nb.uint64(o_tb + i)
            vi, ui = nb.uint64(o_hv + i), nb.uint64(o_hu + i)
            ri, li = nb.uint64(o_r + i), nb.uint64(o_l + i)
            for b in range(ub0, ub1):
                vv = S[ai, b] + S[ci, b]
                vv = vv + exc
                S[vi, b] = vv
                rr = S[ri, b]
                ll = S[li, b]
                if mode == 0:
                    sat = beta * vv
                    if sat < -ll:
                        sat = -ll
                    if sat > rr:
                        sat = rr
                    S[ui, b] = vv + sat
                elif mode == 1:
                    S[ui, b] = vv + (rr if vv > 0.0 else 0.0) - (ll if vv < 0.0 else 0.0)
                else:
                    S[ui, b] = vv
        if ekind == E_UIO:
            _copyrows(S, o_vh + (s % I[H_NH]) * m, o_hv, m, b0, b1)
        elif ekind == E_REF15:
            _copyrows(S, o_vh, o_hv, m, b0, b1)
        _copyrows(S, I[S_HXF], o_pr, n, b0, b1)
        _copyrows(S, I[S_HXDF], o_pr + n, n, b0, b1)
    # ----------------------------------------------------------------- update
    # (A z) + (B e) accumulated in place equals numpy's two products summed when each row
    # of B has one entry (the filters and m = 1); otherwise it differs by rounding only
    if pkind == P_CFSP:
        if pG > pA:  # z <- A z + B e
            _coo(S, P, I, pA, pB, o_z, o_zn, b0, b1, True)
            _coo(S, P, I, pB, pC, o_e, o_zn, b0, b1, False)
        _copyrows(S, o_line + (k % I[H_D]) * N, o_xhat, N, b0, b1)
        _mat(S, P, I[P_AD], N, N, False, o_xhat, o_xn, b0, b1, False)
        _mat(S, P, I[P_BD], N, m, False, o_hv, o_xn, b0, b1, True)
    elif pkind == P_LTI:
        _copyrows(S, o_lu, o_hv, m, b0, b1)
        _coo(S, P, I, pA, pB, o_z, o_zn, b0, b1, True)
        _coo(S, P, I, pB, pC, o_lu, o_zn, b0, b1, False)


@nb.njit(cache=True, nogil=True)
def ctl_step(S, P, I, k, exc, x, xdot, ubar, u):  # pragma: no cover - compiled
    """One ``Controller.step`` for the whole batch: (batch, n) inputs, ``u`` (batch, m) out."""
    B = S.shape[1]
    n, m = I[H_N], I[H_M]
    o_meas, o_ub, o_hu = I[S_MEAS], I[S_UBAR], I[S_HU]
    for b in range(B):
        for i in range(n):
            S[o_meas + i, b] = x[b, i]
            S[o_meas + n + i, b] = xdot[b, i]
        for i in range(ubar.shape[1]):
            S[o_ub + i, b] = ubar[b, i]
    ctl_call(S, P, I, 0, B, k, exc)
    for b in range(B):
        for i in range(m):
            u[b, i] = S[o_hu + i, b]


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


def _predictor_parts(pred: Any, n: int, m: int) -> dict[str, Any] | None:
    """Kind, sizes and matrices of a predictor the kernel knows (``None`` otherwise)."""
    N = 2 * n
    empty = np.zeros((0, 0))
    out: dict[str, Any] = {"Ad": empty, "Bd": empty, "d": 1, "coo": [empty] * 5, "nz": 0,
                           "nlu": 0}
    if pred is None or type(pred) is pm.NoPredictor:
        out["pkind"] = P_NONE
    elif type(pred) is pm.ContinuousFSP:
        try:
            rt = pred.runtime_matrices()
        except AttributeError:
            return None
        out.update(pkind=P_CFSP, Ad=np.asarray(rt.Ad, float), Bd=np.asarray(rt.Bd, float),
                   d=int(rt.d))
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
    elif type(pred) is pm.DiscreteFSP:
        try:
            ss = pred.state_space()
        except Exception:  # noqa: BLE001 - any failure: use the numpy path
            return None
        A, Bm, C, Dm = (np.asarray(a, dtype=float) for a in (ss.A, ss.B, ss.C, ss.D))
        if Bm.shape[1] != m + N or C.shape[0] != N or np.any(Dm[:, :m]):
            return None
        out.update(pkind=P_LTI, coo=[A, Bm, C, Dm, empty], nz=A.shape[0], nlu=m + N)
    else:
        return None
    return out


def pack_controller(ctl: Any, batch: int) -> ControllerPack | None:
    """Pack ``ctl`` (a :class:`~receptance.control.controller.Controller`) for ``batch`` scenarios.

    Call right after ``ctl.reset(batch)``: the packed state is that state. Returns
    ``None`` when a block is not supported (then the numpy objects must run).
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
    elif type(est) is FixedBreakPoints:
        ekind = E_FIXED
    elif type(est) is UIOEstimator:
        ekind = E_UIO
        nh = est.d + 1
        PinvT, PAdT, kr, kl = est._PinvT, est._PAdT, est._kr, est._kl
        project, sign = int(est.project), float(est._sign)
    elif type(est) is Reference15Estimator:
        ekind = E_REF15
        kr, kl, project = est._kr, est._kl, int(est.project)
    else:
        return None
    if est is not None and est._r.shape != (B, m):
        return None
    pk = ControllerPack(B)
    nz, nlu, d = parts["nz"], parts["nlu"], parts["d"]
    nt = max(N, m, nz)
    pk._I[H_N], pk._I[H_M], pk._I[H_RATIO] = n, m, int(ctl.ratio)
    pk._I[H_PKIND], pk._I[H_EKIND] = parts["pkind"], ekind
    pk._I[H_MODE] = {"smooth": 0, "exact": 1, "none": 2}[ctl.inverse]
    pk._I[H_PROJECT], pk._I[H_D], pk._I[H_NH] = project, d, nh
    pk._I[H_NZ], pk._I[H_NLU], pk._I[H_NT] = nz, nlu, nt
    for field, count in ((S_HV, m), (S_HU, m), (S_HXF, n), (S_HXDF, n), (S_PR, N),
                         (S_XHAT, 2 * N), (S_XN, 0), (S_LINE, d * N), (S_E, N), (S_Z, 2 * nz),
                         (S_ZN, 0), (S_LU, nlu), (S_LTMP, nt), (S_R, m), (S_L, m),
                         (S_OM, m), (S_AR, m), (S_AL, m), (S_VH, nh * m), (S_XIP, N),
                         (S_TA, nt), (S_TB, nt), (S_MEAS, N), (S_UBAR, m)):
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
                         (P_KL, kl), (P_VALS, vals), (P_BETA, ctl.beta), (P_SIGN, sign)):
        pk._par(field, value)
    pk._finish()
    if est is not None:  # the initial estimates, as ctl.reset(batch) left them
        pk.set_rows(S_R, est._r)
        pk.set_rows(S_L, est._l)
    return pk


def write_back(ctl: Any, pack: ControllerPack) -> None:
    """Leave ``ctl``, its estimator and its predictor in the state the packed controller is in."""
    n, m = ctl.n, ctl.m
    calls = pack.calls
    _write_back_predictor(ctl.predictor, pack)
    ctl._v = pack.rows(S_HV, m)
    ctl._u = pack.rows(S_HU, m)
    ctl._xf = pack.rows(S_HXF, n)
    ctl._xdf = pack.rows(S_HXDF, n)
    ctl._k = int(calls)
    est = ctl.estimator
    if pack.ekind in (E_UIO, E_REF15):
        samples = (calls - 1) // ctl.ratio + 1 if calls else 0
        est._r = pack.rows(S_R, m)
        est._l = pack.rows(S_L, m)
        est._omega = pack.rows(S_OM, m)
        est._adapt_r = pack.rows(S_AR, m) > 0.5
        est._adapt_l = pack.rows(S_AL, m) > 0.5
        if pack.ekind == E_UIO:
            nh = est.d + 1
            est._vhist = pack.slots(S_VH, nh, m)
            est._pos = samples % nh
            est._k = samples
            est._xi_prev = pack.rows(S_XIP, 2 * n)
            est._have_prev = samples > 0
        else:
            est._v_prev = pack.rows(S_VH, m)


def _write_back_predictor(pred: Any, pack: ControllerPack) -> None:
    """The predictor's :meth:`set_internal_state` from the packed state after ``calls``."""
    calls, N, nz = pack.calls, 2 * int(pack.I[H_N]), int(pack.I[H_NZ])
    par = calls & 1
    if pack.pkind == P_CFSP:
        d = int(pack.I[H_D])
        # slot q holds the model state of the last call k = q (mod d); oldest first
        # from the slot of the next call
        order = (calls + np.arange(d)) % d
        line = np.moveaxis(pack.slots(S_LINE, d, N)[order], 0, 1)
        pred.set_internal_state({"model": pack.rows(S_XHAT, N, par * N), "delay_line": line,
                                 "phi": pack.rows(S_Z, nz, par * nz)}, started=calls > 0)
    elif pack.pkind == P_LTI:
        pred.set_internal_state(pred.split_state(pack.rows(S_Z, nz, par * nz)))
