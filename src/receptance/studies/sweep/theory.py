"""Theory for sweeps: exact stability of the sampled *linear* loop (no dead zone).

Floor 4. For a case without dead zone and without compensation, the closed loop that
:mod:`receptance.simulation.simulate` computes is a linear periodic system: the true plant (ZOH at
the base step ``h``, modelling errors ``alpha_M``, ``alpha_C``, ``alpha_K``), a delay line of
``D = round(tau (1 + alpha_tau) / h)`` steps, and the controller of the case (nominal
predictor, gains ``F``, ``G``), whose ``v`` is computed every ``Ts = N h`` and held. It is
finite-dimensional, so its stability is decided exactly by its characteristic multipliers
(the eigenvalues of the monodromy matrix over one ``Ts``).

The closed loop has hundreds of states (the delay lines), so instead of an eigenvalue
problem :func:`unstable_count` uses the argument principle on the *lifted* loop transfer
function: with the loop broken at ``v`` (a sequence at ``Ts``), ``L(z)`` is built from the
ZOH matrices, the delays as powers of ``z`` and the filter lifted over ``N`` substeps, and

``Z_out = P_out - wind(det(I - L(z)), |z| = R)``,

the number of multipliers outside the circle of radius ``R = exp(sigma_tol Ts)``
(``P_out``: open-loop multipliers outside it). ``Z_out = 0`` means every mode of the
sampled loop decays faster than ``exp(sigma_tol t)``. :func:`monodromy` builds the same
loop as a matrix, to check the count on small cases.

Continuous FSP (eqs. 2.46-2.49, runtime :class:`receptance.control.predictor.ContinuousFSP` at
``h``), discrete FSP (its :meth:`~receptance.control.predictor.DiscreteFSP.state_space` at ``Ts``)
and no predictor are supported.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, DesignError
from receptance.studies.build import build_predictor, controller_period
from receptance.studies.cases import Case, load_case
from receptance.studies.design import design_gains

__all__ = [
    "LinearLoop",
    "boundary_agreement",
    "critical_value",
    "monodromy",
    "theory_stable",
    "unstable_count",
]




def _whole(value: float, step: float, what: str) -> int:
    k = int(round(value / step))
    if abs(value - k * step) > 1e-9 * max(value, step):
        raise CaseFileError(f"{what} = {value:g} s is not a whole multiple of h = {step:g} s")
    return k


#: eigenvector condition number beyond which ``_modal`` falls back to a linear solve per ``z``
#: (a defective state matrix, e.g. the discrete FSP's delay chain, gives ~1e50)
_MODAL_COND = 1e8


def _modal(A: np.ndarray, B: np.ndarray
           ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """``(lam, V, V^-1 B)``, or ``(None, A, B)`` where ``A`` is (nearly) defective."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > _MODAL_COND:
        return None, np.asarray(A), np.asarray(B)
    return lam, V, np.linalg.solve(V, B)


def _resolvent(modal: tuple[np.ndarray | None, np.ndarray, np.ndarray],
               z: np.ndarray) -> np.ndarray:
    """``(z I - A)^-1 B`` for each ``z``: shape (Nz, N, p)."""
    lam, V, W = modal
    if lam is None:  # defective: a linear solve per z (V is A, W is B)
        n = V.shape[0]
        M = z[:, None, None] * np.eye(n)[None] - V[None]
        return np.linalg.solve(M, np.broadcast_to(W, (z.size, *W.shape)))
    return np.einsum("ij,zj,jk->zik", V, 1.0 / (z[:, None] - lam[None, :]), W, optimize=True)


@dataclass
class LinearLoop:
    """The sampled linear loop of one scenario (built by :meth:`from_case`).

    Attributes
    ----------
    K : ndarray, shape (m, 2n)
        ``[G F]``: ``v = K [x_f; x_f']``.
    Ap, Bp : ndarray
        True plant ZOH at ``h``.
    N : int
        Substeps per controller sample (``Ts = N h``).
    D : int
        True delay in base steps.
    kind : {"continuous", "discrete", "none"}
        Predictor.
    h, Ts : float
    """

    K: np.ndarray
    Ap: np.ndarray
    Bp: np.ndarray
    N: int
    D: int
    kind: str
    h: float
    Ts: float
    Am: np.ndarray | None = None
    Bm: np.ndarray | None = None
    dn: int = 0
    filt: Any = None  # DiscreteStateSpace of phi at h (continuous FSP)
    pred: Any = None  # DiscreteStateSpace of the discrete FSP at Ts

    @classmethod
    def from_case(cls, case: Case, overrides: dict[str, Any] | None = None) -> LinearLoop:
        """The loop of ``case`` with true-plant ``overrides`` (``simulation.model_error.*``).

        Parameters
        ----------
        case : Case
            Should have no dead zone (or zero break points) and ``compensation.kind =
            "none"``: those make the loop nonlinear, and are ignored here.
        overrides : dict, optional
            ``{"simulation.model_error.alpha_K": 0.1, ...}``.
        """
        o = dict(overrides or {})
        alphas = ("alpha_M", "alpha_C", "alpha_K", "alpha_tau")
        bad = [k for k in o if k not in {f"simulation.model_error.{a}" for a in alphas}]
        if bad:
            raise CaseFileError(
                f"the linear-loop theory takes only simulation.model_error.* per scenario, "
                f"got {', '.join(bad)}"
            )
        me = dataclasses.replace(
            case.simulation.model_error,
            **{k.rsplit(".", 1)[1]: float(v) for k, v in o.items()},
        )
        h = float(case.simulation.step)
        Ts = controller_period(case)
        N = _whole(Ts, h, "the controller period Ts")
        design = design_gains(case)
        K = np.hstack([design.G, design.F])
        true = case.system.with_changes(
            alpha_M=me.alpha_M, alpha_C=me.alpha_C, alpha_K=me.alpha_K
        )
        zp = true.zoh(h)
        tau = case.delay
        D = int(np.rint(tau * (1.0 + me.alpha_tau) / h))
        p = case.predictor
        kind = p.kind if tau > 0 else "none"
        loop = cls(K=K, Ap=np.array(zp.Ad), Bp=np.array(zp.Bd), N=N, D=D, kind=kind, h=h, Ts=Ts)
        if kind == "discrete" and abs(float(p.Ts) - Ts) > 1e-12 * Ts:
            raise DesignError(
                f"the discrete FSP runs at {float(p.Ts):g} s but the controller at {Ts:g} s"
            )
        # the predictor the simulation runs (build_predictor): the controller's model (the
        # measured model's M, C, K with plant.frf), its filter and its realised delay
        if kind == "continuous":
            mats = build_predictor(case, h=h).runtime_matrices()
            loop.Am, loop.Bm = np.array(mats.Ad), np.array(mats.Bd)
            loop.dn = int(mats.d)
            loop.filt = mats.phi_siso
        elif kind == "discrete":
            loop.pred = build_predictor(case, h=h).state_space()
        return loop

    # ------------------------------------------------------------------ lifted loop
    def open_loop_multipliers(self) -> np.ndarray:
        """Multipliers (over one ``Ts``) of the loop broken at ``v`` that can be nonzero."""
        N = self.N
        parts = [np.linalg.eigvals(self.Ap) ** N]
        if self.kind == "continuous":
            parts += [np.linalg.eigvals(self.Am) ** N, np.linalg.eigvals(self.filt.A) ** N]
        elif self.kind == "discrete":
            parts.append(np.linalg.eigvals(self.pred.A))
        return np.concatenate(parts)

    def return_difference(self, z: np.ndarray) -> np.ndarray:
        """``det(I - L(z))`` of the lifted loop at the points ``z`` (one ``z`` per ``Ts``)."""
        z = np.asarray(z, dtype=complex).ravel()
        N, D, K = self.N, self.D, self.K
        m = K.shape[0]
        Ap, Bp = self.Ap, self.Bp
        nz = z.size
        # plant: input over substep l of period j is w[j + q_l], q_l = floor((l - D) / N)
        q = np.floor_divide(np.arange(N) - D, N)
        zq = z[:, None] ** q[None, :]  # (nz, N)
        ApN = np.linalg.matrix_power(Ap, N)
        pw = [np.linalg.matrix_power(Ap, N - 1 - l) @ Bp for l in range(N)]
        drive = np.einsum("zl,lik->zik", zq, np.array(pw))  # sum_l Ap^{N-1-l} Bp z^{q_l}
        lam, V = np.linalg.eig(ApN)
        Vinv = np.linalg.inv(V)
        X0 = np.einsum("ij,zj,jk,zkm->zim", V, 1.0 / (z[:, None] - lam[None, :]), Vinv, drive,
                       optimize=True)
        if self.kind == "none":
            L = K @ X0
        elif self.kind == "discrete":
            P = self.pred
            Bv, Bx = P.B[:, :m], P.B[:, m:]
            Dx = P.D[:, m:]
            mod = _modal(P.A, np.eye(P.A.shape[0]))
            R = _resolvent(mod, z)  # (nz, S, S)
            inner = Bv[None] + Bx[None] @ X0
            xf = np.einsum("ij,zjk,zkm->zim", P.C, R, inner, optimize=True) + Dx[None] @ X0
            L = K @ xf
        else:
            L = self._fsp_loop(z, X0, q, zq)
        eye = np.eye(m)[None]
        if m == 1:
            return (1.0 - L[:, 0, 0]).reshape(nz)
        return np.linalg.det(eye - L)

    def _fsp_loop(self, z: np.ndarray, X0: np.ndarray, q: np.ndarray, zq: np.ndarray) -> np.ndarray:
        N, K = self.N, self.K
        Ap, Bp, Am, Bm = self.Ap, self.Bp, self.Am, self.Bm
        assert Am is not None and Bm is not None
        # model: X0m = (zI - Am^N)^-1 S_N w; xhat_i = Am^i X0m + S_i w
        S = [np.zeros_like(Bm)]
        for _ in range(N):
            S.append(Am @ S[-1] + Bm)
        X0m = _resolvent(_modal(np.linalg.matrix_power(Am, N), S[N]), z)  # (nz, 2n, m)
        Ampow = [np.linalg.matrix_power(Am, i) for i in range(N)]
        KGm = [K @ (Ampow[i] @ X0m + S[i][None]) for i in range(N)]  # (nz, m, m)
        # plant at substep i: xi_i = Ap^i X0 + sum_{l<i} Ap^{i-1-l} Bp z^{q_l}
        KGp = []
        Xi = X0
        for i in range(N):
            KGp.append(K @ Xi)
            Xi = Ap @ Xi + Bp[None] * zq[:, i][:, None, None]
        # error channel eps_i = K xi_i - K xhat(jN + i - dn)
        eps = []
        for i in range(N):
            c = i - self.dn
            P_, ii = divmod(c, N)
            eps.append(KGp[i] - (z ** P_)[:, None, None] * KGm[ii])
        f = self.filt
        Af, Bf, Cf, Df = f.A, f.B, f.C, f.D
        AfN = np.linalg.matrix_power(Af, N)
        modf = _modal(AfN, np.eye(Af.shape[0]))
        Rf = _resolvent(modf, z)  # (nz, nf, nf)
        y = Df[0, 0] * eps[0]
        for i in range(N):
            phi_i = np.einsum("j,zjk,k->z", Cf[0], Rf,
                              (np.linalg.matrix_power(Af, N - 1 - i) @ Bf)[:, 0], optimize=True)
            y = y + phi_i[:, None, None] * eps[i]
        return KGm[0] + y


def _winding(f: Any, radius: float, n0: int = 2048, tol: float = 0.5, depth: int = 14) -> float:
    """Winding number of ``f`` around 0 along ``|z| = radius`` (adaptive sampling)."""
    th = np.linspace(0.0, 2.0 * np.pi, n0 + 1)
    total = 0.0
    stack = [(th, 0)]
    while stack:
        th, d = stack.pop()
        v = f(radius * np.exp(1j * th))
        if not np.all(np.isfinite(v)) or np.any(v == 0):
            # a multiplier on the contour: nudge the contour outwards a little
            raise FloatingPointError("contour passes through a root")
        dphi = np.angle(v[1:] / v[:-1])
        bad = np.abs(dphi) > tol
        total += float(dphi[~bad].sum())
        for i in np.flatnonzero(bad):
            if d >= depth:
                total += float(dphi[i])
            else:
                stack.append((np.linspace(th[i], th[i + 1], 9), d + 1))
    return total / (2.0 * np.pi)


def unstable_count(loop: LinearLoop, sigma_tol: float = 1e-3) -> int:
    """Number of characteristic multipliers with ``|mu| > exp(sigma_tol Ts)``.

    Parameters
    ----------
    loop : LinearLoop
    sigma_tol : float
        Growth rate [1/s] counted as unstable (``0``: the unit circle). The default
        matches the sweep's classification (:func:`receptance.studies.sweep.run.run_sweep`).
    """
    R = float(np.exp(sigma_tol * loop.Ts))
    for bump in (1.0, 1.0 + 1e-9, 1.0 + 1e-7):
        try:
            w = _winding(loop.return_difference, R * bump)
            break
        except FloatingPointError:
            continue
    else:  # pragma: no cover
        raise DesignError("the contour passes through a characteristic multiplier")
    P_out = int(np.sum(np.abs(loop.open_loop_multipliers()) > R))
    count = P_out - w
    if abs(count - round(count)) > 1e-3:  # pragma: no cover - refinement failed
        raise DesignError(f"winding count {count} is not an integer")
    return int(round(count))


def theory_stable(
    case: Case | str,
    scenarios: list[dict[str, Any]],
    sigma_tol: float = 1e-3,
) -> np.ndarray:
    """Whether the linear loop of each scenario is stable (no multiplier beyond ``sigma_tol``).

    Parameters
    ----------
    case : Case or str
    scenarios : list of dict
        ``simulation.model_error.*`` values of each scenario.
    sigma_tol : float
        Growth rate [1/s] counted as unstable.

    Returns
    -------
    ndarray of bool
    """
    if isinstance(case, str):
        case = load_case(case)
    out = np.empty(len(scenarios), dtype=bool)
    for i, o in enumerate(scenarios):
        out[i] = unstable_count(LinearLoop.from_case(case, o), sigma_tol) == 0
    return out


def critical_value(
    case: Case | str,
    key: str,
    stable_at: float,
    unstable_at: float,
    *,
    fixed: dict[str, Any] | None = None,
    sigma_tol: float = 1e-3,
    xtol: float = 1e-4,
) -> float:
    """Bisect for the stability boundary of the linear loop along one ``model_error`` key.

    Parameters
    ----------
    case : Case or str
    key : str
        ``simulation.model_error.alpha_*``.
    stable_at, unstable_at : float
        Values on either side (checked).
    fixed : dict, optional
        Other ``model_error`` values.
    sigma_tol, xtol : float

    Returns
    -------
    float
        The last stable value found (the boundary lies within ``xtol`` beyond it; for
        ``alpha_tau`` the delay is rounded to whole base steps, so the boundary is a step).
    """
    if isinstance(case, str):
        case = load_case(case)
    fixed = dict(fixed or {})

    def stable(a: float) -> bool:
        return unstable_count(LinearLoop.from_case(case, {**fixed, key: a}), sigma_tol) == 0

    a, b = float(stable_at), float(unstable_at)
    if not stable(a) or stable(b):
        raise DesignError(f"{key}: {a} must be stable and {b} unstable for the bisection")
    while abs(b - a) > xtol:
        c = 0.5 * (a + b)
        if stable(c):
            a = c
        else:
            b = c
    return a


def boundary_agreement(predicted: np.ndarray, observed: np.ndarray) -> int:
    """Largest grid distance (in cells, Chebyshev) from a disagreement to the predicted boundary.

    A cell is *on* the predicted boundary when one of its neighbours (8-neighbourhood)
    has the other predicted class. Returns 0 when the two maps agree, 1 when every
    disagreement is a boundary cell, and so on ("within one grid cell" means ``<= 1``).

    Parameters
    ----------
    predicted, observed : ndarray of bool, same shape (1-D or 2-D)
    """
    p = np.atleast_2d(np.asarray(predicted, dtype=bool))
    o = np.atleast_2d(np.asarray(observed, dtype=bool))
    if p.shape != o.shape:
        raise ValueError(f"shapes differ: {p.shape} and {o.shape}")
    bad = np.argwhere(p != o)
    if bad.size == 0:
        return 0
    # cells next to the boundary: a neighbour of the other class
    rows, cols = p.shape
    edge = []
    for i in range(rows):
        for j in range(cols):
            nb = p[max(i - 1, 0): i + 2, max(j - 1, 0): j + 2]
            if np.any(nb != p[i, j]):
                edge.append((i, j))
    if not edge:
        return max(rows, cols)
    e = np.array(edge)
    dist = np.max(np.abs(bad[:, None, :] - e[None, :, :]), axis=2).min(axis=1)
    return int(dist.max()) + 1


def monodromy(loop: LinearLoop) -> np.ndarray:
    """The closed-loop state matrix over one ``Ts`` (continuous FSP or no predictor).

    Dense; for checking :func:`unstable_count` on small cases (its size grows with the
    delays). The state is ``[xi, u delay line, xhat, K xhat delay line, filter, held v]``.
    """
    K, N, D = loop.K, loop.N, loop.D
    m, N2 = K.shape
    Ap, Bp = loop.Ap, loop.Bp
    if D < 1:
        raise DesignError("monodromy() needs a delay of at least one step")
    fsp = loop.kind == "continuous"
    dn = loop.dn if fsp else 0
    nf = loop.filt.A.shape[0] if fsp else 0
    o_xi, o_u = 0, N2
    o_xh = o_u + D * m
    o_y = o_xh + (N2 if fsp else 0)
    o_f = o_y + dn * m
    o_v = o_f + nf * m
    S = o_v + m
    A = np.zeros((S, S))
    eye_m = np.eye(m)
    # plant, driven by the oldest entry of the u line (entries oldest first)
    A[o_xi:o_u, o_xi:o_u] = Ap
    A[o_xi:o_u, o_u:o_u + m] = Bp
    for j in range(D - 1):
        A[o_u + j * m:o_u + (j + 1) * m, o_u + (j + 1) * m:o_u + (j + 2) * m] = eye_m
    A[o_u + (D - 1) * m:o_xh, o_v:S] = eye_m
    A[o_v:S, o_v:S] = eye_m
    Cv = np.zeros((m, S))
    if fsp:
        Am, Bm = loop.Am, loop.Bm
        f = loop.filt
        A[o_xh:o_y, o_xh:o_y] = Am
        A[o_xh:o_y, o_v:S] = Bm
        for j in range(dn - 1):
            A[o_y + j * m:o_y + (j + 1) * m, o_y + (j + 1) * m:o_y + (j + 2) * m] = eye_m
        A[o_y + (dn - 1) * m:o_f, o_xh:o_y] = K
        for c in range(m):
            r = slice(o_f + c * nf, o_f + (c + 1) * nf)
            A[r, r] = f.A
            A[r, o_xi:o_u] += f.B[:, :1] @ K[c:c + 1]
            A[r, o_y + c] -= f.B[:, 0]
            Cv[c, r] = f.C[0]
        Cv[:, o_xh:o_y] += K
        Cv[:, o_xi:o_u] += f.D[0, 0] * K
        Cv[:, o_y:o_y + m] -= f.D[0, 0] * eye_m
    else:
        Cv[:, o_xi:o_u] = K
    R = np.eye(S)
    R[o_v:S, :] = Cv
    return np.linalg.matrix_power(A, N) @ R
