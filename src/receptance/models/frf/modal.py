"""Modal (pole-residue) models identified from FRFs: residues, mode shapes, the model itself.

Part of :mod:`receptance.models.frf.identify` (import from there).

The model of the measured receptances ``H(s) B`` (``n x m``) is

``H(s) B = sum_k [A_k / (s - lambda_k) + conj(A_k) / (s - conj(lambda_k))] + LR / s^2 + UR``

with ``A_k`` complex ``n x m`` residues of the identified modes (``Im lambda_k > 0``),
a real *lower residual* ``LR`` (modes below the band act as masses: ``-LR/w^2``)
and a real *upper residual* ``UR`` (modes above the band act as static
compliance). The residues come from a linear least-squares fit with the poles
fixed (weight ``1/|H_ij(w)|`` per channel by default).

Mode shapes: for any (also asymmetric, non-proportionally damped) system with
distinct eigenvalues, ``H(s) = sum_k v_k y_k^T / (a_k (s - lambda_k))`` with right
eigenvectors ``v_k``, left eigenvectors ``y_k`` and ``a_k = y_k^T (2 lambda_k M + C) v_k``.
Hence ``A_k = v_k (y_k^T B) / a_k`` is rank one and its column space is the right
eigenvector ``v_k``: the best rank-one factor ``A_k ~ v_k l_k^T`` (SVD) gives ``v_k``
(unit norm, largest entry real positive, as :meth:`SecondOrderSystem.eig`) and the
participation row ``l_k^T``. This needs no symmetry.

The full receptance ``H(s)`` (``n x n``, needed by eq. 2.45 and for ``M``, ``C``, ``K``)
needs the full residues ``R_k = v_k w_k^T``:

* ``"full"``: the whole matrix was measured (``B`` square, invertible):
  ``w_k^T = l_k^T B^-1``; no assumption.
* ``"reciprocal"``: only ``H B`` was measured and the system is assumed symmetric
  (``M``, ``C``, ``K`` symmetric, so ``H = H^T`` and ``y_k = v_k``): ``w_k = c_k v_k``
  with the complex modal scale ``c_k = 1/a_k`` fitted from ``l_k ~ c_k B^T v_k``
  (and ``l_k`` replaced by ``c_k B^T v_k``). Damping may be non-proportional.
* ``"none"``: ``H B`` only, no symmetry assumed: ``receptance_input`` and the right
  eigenvectors work (all that partial and full assignment need), ``receptance``
  raises and the left eigenvectors are NaN.

The residual terms fit out-of-band modes; they are not modes and have no place in
``M s^2 + C s + K``, so the design quantities (``receptance``, ``receptance_input``,
``eig``, the realisation) are the modal sum of the identified modes only. Make the
band contain every mode that matters (for no-spillover partial assignment: every
mode that must stay where it is).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares

from receptance.errors import DataError, ModelError
from receptance.models.frf.data import FRFData
from receptance.models.frf.lscf import StabilisationDiagram, stabilisation_diagram
from receptance.models.frf.selection import auto_band, auto_max_order, mode_significance
from receptance.models.system import (
    Eigen,
    SecondOrderSystem,
    ZOHModel,
    perturbed_receptance,
    sort_eigenvalues,
)

__all__ = ["ModalFit", "ModalModel", "fit_residues", "identify", "refine_poles"]

_RESIDUALS = {
    "both": (True, True),
    "lower": (True, False),
    "upper": (False, True),
    "none": (False, False),
}


def _fmt(z: complex) -> str:
    return f"{z.real:.6g}{z.imag:+.6g}j"


#: A worst-channel fit error above this is reported in ``ModalFit.choices["warnings"]``.
POOR_FIT = 0.1

#: Weightings of the residue fit and the refinement (``identify(fit_weighting=)``).
FIT_WEIGHTINGS = ("relative", "channel", "none")
#: Equation-error weightings of pLSCF (``identify(weighting=)``).
PLSCF_WEIGHTINGS = ("channel", "none", "relative")


def _weights(H: np.ndarray, weighting: str) -> np.ndarray:
    """Per-value weights (N, n, m): ``1/|H|`` (relative), ``1/rms`` per channel, or 1."""
    if weighting == "none":
        return np.ones(H.shape)
    if weighting == "channel":
        rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=0, keepdims=True))
        return np.broadcast_to(1.0 / np.where(rms > 0, rms, 1.0), H.shape).copy()
    if weighting != "relative":
        raise DataError(
            f"weighting must be one of {', '.join(map(repr, FIT_WEIGHTINGS))}, got {weighting!r}"
        )
    mag = np.abs(H)
    floor = np.where(mag > 0, mag, np.inf).min(axis=0, keepdims=True)
    floor = np.where(np.isfinite(floor), floor, 1.0)
    return 1.0 / np.maximum(mag, floor)


def _basis(omega: np.ndarray, poles: np.ndarray, lower: bool, upper: bool) -> np.ndarray:
    """Columns with real coefficients: Re/Im parts of the residues, then LR, UR."""
    s = 1j * omega
    d1 = 1.0 / (s[:, None] - poles[None, :])
    d2 = 1.0 / (s[:, None] - np.conj(poles)[None, :])
    cols = [d1 + d2, 1j * (d1 - d2)]
    if lower:
        cols.append((1.0 / s**2)[:, None])
    if upper:
        cols.append(np.ones((omega.size, 1), dtype=complex))
    return np.hstack(cols)


def _solve_residues(Phi: np.ndarray, H: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real coefficients (n, m, P) of every channel, and the weighted error (N, n, m).

    Each channel ``h`` solves ``min ||w (Phi c - h)||`` over real ``c`` through its
    (column-scaled) normal equations ``Re(Phi^H W^2 Phi) c = Re(Phi^H W^2 h)``.
    """
    N, n, m = H.shape
    W2 = (W**2).reshape(N, n * m)
    h = H.reshape(N, n * m)
    G = (Phi.conj().T[None] @ (W2.T[:, :, None] * Phi[None])).real
    b = ((W2 * h).T @ Phi.conj()).real
    d = np.sqrt(np.einsum("caa->ca", G))
    d[d == 0] = 1.0
    Gs = G / d[:, :, None] / d[:, None, :]
    c = np.linalg.solve(Gs, (b / d)[..., None])[..., 0] / d
    err = (Phi @ c.T - h) * np.sqrt(W2)
    return c.reshape(n, m, -1), err.reshape(N, n, m)


def fit_residues(
    omega: np.ndarray,
    H: np.ndarray,
    poles: np.ndarray,
    *,
    lower: bool = True,
    upper: bool = True,
    weighting: str = "relative",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residues and residual terms by linear least squares, poles fixed.

    Parameters
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies [rad/s].
    H : ndarray, shape (N, n, m)
        Receptances.
    poles : ndarray, shape (K,)
        Mode poles with ``Im > 0``; each brings its conjugate.
    lower, upper : bool
        Fit the lower residual ``LR/s^2`` and the upper residual ``UR``.
    weighting : {"relative", "none"}
        Weight ``1/|H_ij(w)|`` (relative noise) or 1, per channel.

    Returns
    -------
    residues : ndarray, shape (K, n, m), complex
    LR, UR : ndarray, shape (n, m), real (zeros when not fitted)
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    poles = np.asarray(poles, dtype=complex).ravel()
    N, n, m = H.shape
    K = poles.size
    if 2 * K + 2 > 2 * N:
        raise DataError(f"{N} frequency lines are too few to fit {K} modes")
    c, _ = _solve_residues(_basis(omega, poles, lower, upper), H, _weights(H, weighting))
    A = np.moveaxis(c[..., :K] + 1j * c[..., K : 2 * K], -1, 0)
    k = 2 * K
    LR = np.zeros((n, m))
    UR = np.zeros((n, m))
    if lower:
        LR = c[..., k].copy()
        k += 1
    if upper:
        UR = c[..., k].copy()
    return A, LR, UR


def refine_poles(
    omega: np.ndarray,
    H: np.ndarray,
    poles: np.ndarray,
    *,
    lower: bool = True,
    upper: bool = True,
    weighting: str = "relative",
    max_shift: float = 0.05,
) -> np.ndarray:
    """Refine poles by nonlinear least squares on the weighted FRF error.

    The cost is ``sum |w (H_model(jw) - H(jw))|^2`` over all channels and lines,
    the residues and residual terms being solved linearly for each trial set of
    poles (variable projection). This removes most of the bias of the linearised
    pLSCF poles, in the damping above all. Poles that move by more than
    ``max_shift`` (relative) are left at their starting values, and so are all of them
    when the optimiser has not converged in 30 evaluations.

    Parameters
    ----------
    omega, H, poles, lower, upper, weighting
        As in :func:`fit_residues`.
    max_shift : float
        Largest accepted relative change of a pole.

    Returns
    -------
    ndarray, shape (K,)
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    p0 = np.asarray(poles, dtype=complex).ravel()
    K = p0.size
    W = _weights(H, weighting)

    def resid(x: np.ndarray) -> np.ndarray:
        lam = x[:K] + 1j * x[K:]
        _, err = _solve_residues(_basis(omega, lam, lower, upper), H, W)
        return np.concatenate([err.real.ravel(), err.imag.ravel()])

    x0 = np.concatenate([p0.real, p0.imag])
    scale = np.concatenate([np.abs(p0), np.abs(p0)]) * 1e-2
    lo = np.concatenate([np.full(K, -np.inf), np.zeros(K)])
    hi = np.concatenate([np.zeros(K), np.full(K, np.inf)])
    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)
    try:
        # max_nfev: a few evaluations suffice for poles from a stabilisation diagram
        # (3-4 in the tests); a pathological set (tens of spurious poles) is left as it is
        sol = least_squares(resid, x0, x_scale=scale, bounds=(lo, hi), method="trf",
                            max_nfev=30)
    except (ValueError, np.linalg.LinAlgError):
        return p0
    lam = sol.x[:K] + 1j * sol.x[K:]
    if not sol.success or float(sol.cost) > 0.5 * float(np.sum(resid(x0) ** 2)):
        return p0
    moved = np.abs(lam - p0) > max_shift * np.abs(p0)
    lam[moved] = p0[moved]
    return lam


def _normalise_pair(v: np.ndarray, l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale ``v`` to unit norm, largest entry real positive; keep ``v l^T`` unchanged."""
    nv = np.linalg.norm(v)
    v = v / nv
    l = l * nv
    k = int(np.argmax(np.abs(v)))
    ph = abs(v[k]) / v[k]
    return v * ph, l / ph


class ModalModel:
    """A receptance model made of identified modes; satisfies ``ReceptanceModel``.

    Build it with :func:`identify` (from FRF data) or :meth:`from_residues`.

    Parameters
    ----------
    poles : array_like, shape (K,)
        Mode poles, ``Im > 0`` (each brings its conjugate).
    shapes : array_like, shape (n, K)
        Right eigenvectors ``v_k`` (columns).
    participation : array_like, shape (K, m)
        Rows ``l_k^T`` with ``H(s) B`` residue ``A_k = v_k l_k^T``.
    B : array_like, shape (n, m)
        Input matrix of the measured inputs.
    left : array_like, shape (n, K), optional
        ``w_k`` with full residue ``R_k = v_k w_k^T``; without it ``receptance``
        (the full ``n x n`` matrix) is unavailable.
    assumption : {"full", "reciprocal", "none"}
        How ``left`` was obtained (see module docstring).
    lower, upper : array_like, shape (n, m), optional
        Residual terms of the fit (used by :meth:`frf` only).
    band : tuple of float, optional
        Frequency band of the data [rad/s].
    """

    def __init__(
        self,
        poles: Any,
        shapes: Any,
        participation: Any,
        B: Any,
        *,
        left: Any = None,
        assumption: str = "none",
        lower: Any = None,
        upper: Any = None,
        band: tuple[float, float] | None = None,
    ) -> None:
        lam = np.asarray(poles, dtype=complex).ravel()
        V = np.asarray(shapes, dtype=complex)
        L = np.asarray(participation, dtype=complex)
        Bm = np.asarray(B, dtype=float)
        if Bm.ndim == 1:
            Bm = Bm[:, None]
        n, m = Bm.shape
        K = lam.size
        if K == 0:
            raise ModelError("a modal model needs at least one mode")
        if np.any(lam.imag <= 0):
            raise ModelError("mode poles must have Im > 0 (the conjugate is implied)")
        if V.shape != (n, K) or L.shape != (K, m):
            raise ModelError(
                f"shapes must be (n, K) = ({n}, {K}) and participation (K, m) = ({K}, {m}); "
                f"got {V.shape} and {L.shape}"
            )
        if assumption not in ("full", "reciprocal", "none"):
            raise ModelError(
                f"assumption must be 'full', 'reciprocal' or 'none', got {assumption!r}"
            )
        W = None if left is None else np.asarray(left, dtype=complex)
        if W is not None and W.shape != (n, K):
            raise ModelError(f"left must be (n, K) = ({n}, {K}), got {W.shape}")
        order = np.argsort(np.abs(lam), kind="stable")
        self._poles = lam[order]
        self._V = V[:, order]
        self._L = L[order]
        self._W = None if W is None else W[:, order]
        self._B = Bm
        self.assumption = assumption if W is not None else "none"
        self.residual_lower = np.zeros((n, m)) if lower is None else np.asarray(lower, float)
        self.residual_upper = np.zeros((n, m)) if upper is None else np.asarray(upper, float)
        self.band = band
        for a in (self._poles, self._V, self._L, self._B):
            a.setflags(write=False)
        if self._W is not None:
            self._W.setflags(write=False)
        self._eig: Eigen | None = None

    # -------------------------------------------------------------- build
    @classmethod
    def from_residues(
        cls,
        poles: Any,
        residues: Any,
        B: Any,
        *,
        symmetric: bool = True,
        lower: Any = None,
        upper: Any = None,
        band: tuple[float, float] | None = None,
    ) -> ModalModel:
        """Mode shapes and scaling from ``H B`` residues ``A_k`` (``K x n x m``).

        Parameters
        ----------
        poles : array_like, shape (K,)
        residues : array_like, shape (K, n, m)
        B : array_like, shape (n, m)
        symmetric : bool
            Assume reciprocity (symmetric ``M``, ``C``, ``K``) when only ``H B`` is
            known, to get the full receptance. Ignored when ``B`` is square and
            invertible (the full matrix was measured).
        lower, upper : array_like, optional
            Residual terms, kept for :meth:`frf`.
        band : tuple of float, optional

        Raises
        ------
        ModelError
            Under reciprocity, a mode that the inputs do not excite (``B^T v_k ~ 0``).
        """
        lam = np.asarray(poles, dtype=complex).ravel()
        A = np.asarray(residues, dtype=complex)
        Bm = np.asarray(B, dtype=float)
        Bm = Bm[:, None] if Bm.ndim == 1 else Bm
        n, m = Bm.shape
        if A.shape != (lam.size, n, m):
            raise ModelError(f"residues must be (K, n, m) = ({lam.size}, {n}, {m}), got {A.shape}")
        V = np.empty((n, lam.size), dtype=complex)
        L = np.empty((lam.size, m), dtype=complex)
        for k in range(lam.size):
            U, S, Vh = np.linalg.svd(A[k])
            V[:, k], L[k] = _normalise_pair(U[:, 0], S[0] * Vh[0])
        full = m == n and np.linalg.cond(Bm) < 1e8
        W: np.ndarray | None = None
        if full:
            W = np.linalg.solve(Bm.T, L.T)  # w_k = B^-T l_k
            assumption = "full"
        elif symmetric:
            W = np.empty_like(V)
            for k in range(lam.size):
                b = Bm.T @ V[:, k]
                nb = np.linalg.norm(b)
                if nb <= 1e-6 * np.linalg.norm(Bm):
                    raise ModelError(
                        f"mode {_fmt(lam[k])}: the inputs do not excite its shape (B^T v ~ 0), "
                        "yet it shows in H B; the system is not reciprocal; use symmetric=False"
                    )
                c = np.vdot(b, L[k]) / nb**2
                L[k] = c * b
                W[:, k] = c * V[:, k]
            assumption = "reciprocal"
        else:
            assumption = "none"
        return cls(
            lam, V, L, Bm, left=W, assumption=assumption, lower=lower, upper=upper, band=band
        )

    # ------------------------------------------------------------- basics
    @property
    def n(self) -> int:
        """Number of DoFs (responses)."""
        return int(self._B.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self._B.shape[1])

    @property
    def B(self) -> np.ndarray:
        """Input matrix (read-only)."""
        return self._B

    @property
    def poles(self) -> np.ndarray:
        """Mode poles with ``Im > 0``, by natural frequency."""
        return self._poles

    @property
    def shapes(self) -> np.ndarray:
        """Right eigenvectors ``v_k`` (columns), shape (n, K)."""
        return self._V

    @property
    def participation(self) -> np.ndarray:
        """Rows ``l_k^T``, shape (K, m): residue of ``H B`` is ``v_k l_k^T``."""
        return self._L

    @property
    def residues(self) -> np.ndarray:
        """Residues ``A_k`` of ``H(s) B``, shape (K, n, m)."""
        return self._V.T[:, :, None] * self._L[:, None, :]

    @property
    def full_residues(self) -> np.ndarray | None:
        """Residues ``R_k = v_k w_k^T`` of ``H(s)``, shape (K, n, n), or None."""
        if self._W is None:
            return None
        return self._V.T[:, :, None] * self._W.T[:, None, :]

    @property
    def is_complete(self) -> bool:
        """True when there are ``n`` modes (``2n`` poles): the model is ``(M s^2+Cs+K)^-1``."""
        return self._poles.size == self.n

    def __repr__(self) -> str:
        return (
            f"ModalModel(n={self.n}, m={self.m}, modes={self._poles.size}, "
            f"assumption={self.assumption!r})"
        )

    # -------------------------------------------------------- eigenpairs
    def eig(self) -> Eigen:
        """Eigenvalues (each pole and its conjugate) with right and left eigenvectors.

        Returns
        -------
        Eigen
            ``2K`` values sorted like :meth:`SecondOrderSystem.eig`; right vectors
            are the identified shapes; left vectors are ``w_k`` normalised (for
            ``"reciprocal"`` they equal the right ones), NaN when unknown.
        """
        if self._eig is None:
            vals = np.concatenate([[x, np.conj(x)] for x in self._poles])
            right = np.concatenate([[v, np.conj(v)] for v in self._V.T]).T
            if self._W is None:
                left = np.full_like(right, np.nan)
            else:
                W = self._W / np.linalg.norm(self._W, axis=0)
                k = np.argmax(np.abs(W), axis=0)
                W = W * (np.abs(W[k, np.arange(W.shape[1])]) / W[k, np.arange(W.shape[1])])
                left = np.concatenate([[w, np.conj(w)] for w in W.T]).T
            order = sort_eigenvalues(vals)
            vals, right, left = vals[order], right[:, order], left[:, order]
            for a in (vals, right, left):
                a.setflags(write=False)
            self._eig = Eigen(vals, right, left)
        return self._eig

    # -------------------------------------------------------- receptances
    def _modal_sum(self, s: Any, R: np.ndarray) -> np.ndarray:
        s_arr = np.asarray(s, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            d1 = 1.0 / (s_arr[..., None] - self._poles)
            d2 = 1.0 / (s_arr[..., None] - np.conj(self._poles))
        if not (np.all(np.isfinite(d1)) and np.all(np.isfinite(d2))):
            raise ModelError("s is a pole of the modal model; evaluate elsewhere")
        return np.einsum("...k,kij->...ij", d1, R) + np.einsum("...k,kij->...ij", d2, np.conj(R))

    def receptance_input(self, s: complex | np.ndarray, *, residuals: bool = False) -> np.ndarray:
        """``H(s) B`` of the identified modes, shape ``s.shape + (n, m)``.

        Parameters
        ----------
        s : complex or array_like
        residuals : bool
            Add the fitted residual terms ``LR/s^2 + UR`` (what :meth:`frf` does).
        """
        out = self._modal_sum(s, self.residues)
        if residuals:
            s_arr = np.asarray(s, dtype=complex)[..., None, None]
            out = out + self.residual_lower / s_arr**2 + self.residual_upper
        return out

    def receptance(self, s: complex | np.ndarray) -> np.ndarray:
        """Full receptance ``H(s)``, shape ``s.shape + (n, n)``.

        Raises
        ------
        ModelError
            When only ``H B`` was measured and no symmetry was assumed.
        """
        R = self.full_residues
        if R is None:
            raise ModelError(
                "the full receptance H(s) is unknown: only H(s) B was measured and the "
                "system was not assumed symmetric; use receptance_input(s), or identify with "
                "symmetric=True, or measure a force at every DoF"
            )
        return self._modal_sum(s, R)

    def frf(self, omega: Any) -> np.ndarray:
        """Fitted FRF ``H(jw) B`` including residual terms, shape ``omega.shape + (n, m)``."""
        return self.receptance_input(1j * np.asarray(omega, dtype=float), residuals=True)

    def perturbed_receptance(self, s: complex | np.ndarray, delta: float) -> np.ndarray:
        """``H_delta(s)`` by eq. (2.45) from the modal ``H(s)`` (needs the full receptance)."""
        if not np.isfinite(delta) or delta < 0:
            raise ModelError(f"delta must be finite and >= 0, got {delta}")
        return perturbed_receptance(self.receptance, s, delta)

    def sampled_receptance_input(
        self, z: complex | np.ndarray, Ts: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """ZOH receptances ``H(z) B`` and ``H_d(z) B`` of the modal model.

        Each mode ``q' = lambda q + l^T u`` is held exactly over ``Ts``:
        ``H(z) B = sum_k v_k l_k^T (e^{lambda Ts} - 1) / (lambda (z - e^{lambda Ts})) + c.c.``
        and ``H_d(z) B`` the same times ``lambda`` (sampled velocity).

        Returns
        -------
        HzB, HdzB : ndarray, shape ``z.shape + (n, m)`` each
        """
        if not np.isfinite(Ts) or Ts <= 0:
            raise ModelError(f"Ts must be a positive finite sample time, got {Ts}")
        z_arr = np.asarray(z, dtype=complex)
        lam = np.concatenate([self._poles, np.conj(self._poles)])
        A = self.residues
        R = np.concatenate([A, np.conj(A)])
        e = np.exp(lam * Ts)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = (e - 1.0) / (z_arr[..., None] - e)
        if not np.all(np.isfinite(g)):
            raise ModelError("z is a pole of the sampled model; evaluate elsewhere")
        HdzB = np.einsum("...k,kij->...ij", g, R)
        HzB = np.einsum("...k,kij->...ij", g / lam, R)
        return HzB, HdzB

    # --------------------------------------------------- complete models
    def _require_complete(self, what: str) -> None:
        if not self.is_complete:
            raise ModelError(
                f"{what} needs a complete model (n = {self.n} modes for n DoFs); this one has "
                f"{self._poles.size}. Widen the band to hold every mode, or use the modal "
                "receptances"
            )

    def first_order(self) -> tuple[np.ndarray, np.ndarray]:
        """First-order form ``xi' = A xi + Bs u`` of ``xi = [x; x']`` (complete models).

        ``A = Psi Lambda Psi^-1`` with ``Psi = [V, conj V; V Lambda, conj(V Lambda)]``
        (its top rows are exactly ``[0, I]``) and ``Bs = [0; sum_k lambda_k A_k + c.c.]``
        (the bottom block is ``M^-1 B``; the top block, ``sum_k A_k + c.c.``, is zero for
        a second-order system and is set to zero).

        Returns
        -------
        A : ndarray, shape (2n, 2n)
        Bs : ndarray, shape (2n, m)
        """
        self._require_complete("first_order()")
        n = self.n
        lam = np.concatenate([self._poles, np.conj(self._poles)])
        V = np.hstack([self._V, np.conj(self._V)])
        Psi = np.vstack([V, V * lam])
        try:
            A = (Psi * lam) @ np.linalg.inv(Psi)
        except np.linalg.LinAlgError:
            raise ModelError("the identified mode shapes are linearly dependent") from None
        A = A.real
        A[:n] = np.hstack([np.zeros((n, n)), np.eye(n)])
        R = self.residues
        MinvB = 2.0 * np.einsum("k,kij->ij", self._poles, R).real
        Bs = np.vstack([np.zeros((n, self.m)), MinvB])
        return A, Bs

    def zoh(self, Ts: float) -> ZOHModel:
        """Exact ZOH model of ``xi = [x; x']`` at sample time ``Ts`` (complete models)."""
        if not np.isfinite(Ts) or Ts <= 0:
            raise ModelError(f"Ts must be a positive finite sample time, got {Ts}")
        A, Bs = self.first_order()
        N = A.shape[0]
        aug = np.zeros((N + self.m, N + self.m))
        aug[:N, :N] = A
        aug[:N, N:] = Bs
        E = sla.expm(aug * Ts)
        Ad, Bd = E[:N, :N], E[:N, N:]
        return ZOHModel(Ad=Ad, Bd=Bd, Bd_pinv=np.linalg.pinv(Bd), Ts=float(Ts))

    def to_system(self) -> SecondOrderSystem:
        """An equivalent :class:`SecondOrderSystem` ``(M, C, K, B)`` (complete models).

        ``M^-1 = sum_k lambda_k R_k + c.c.`` (the ``1/s^2`` coefficient of ``H``),
        then ``K = -M A_21`` and ``C = -M A_22`` from :meth:`first_order`. ``M`` is
        symmetrised; under ``"reciprocal"`` ``C`` and ``K`` are too.

        Raises
        ------
        ModelError
            Incomplete model, unknown full receptance, or an identified ``M`` that
            is not positive definite.
        """
        self._require_complete("to_system()")
        R = self.full_residues
        if R is None:
            raise ModelError(
                "to_system() needs the full receptance; identify with symmetric=True or "
                "measure a force at every DoF"
            )
        n = self.n
        Minv = 2.0 * np.einsum("k,kij->ij", self._poles, R).real
        M = np.linalg.inv(Minv)
        M = (M + M.T) / 2
        A, _ = self.first_order()
        K = -M @ A[n:, :n]
        C = -M @ A[n:, n:]
        if self.assumption == "reciprocal":
            K = (K + K.T) / 2
            C = (C + C.T) / 2
        return SecondOrderSystem(M, C, K, self._B)


@dataclass(frozen=True)
class ModalFit:
    """Result of :func:`identify`: the model, the data and how well one fits the other.

    Attributes
    ----------
    model : ModalModel
    data : FRFData
    stabilisation : StabilisationDiagram
    fit_error : ndarray, shape (n, m)
        Relative RMS error per channel, ``||H_fit - H|| / ||H||`` over the band.
    choices : dict
        What :func:`identify` chose and why: ``band_hz``, ``lines``, ``max_order``,
        ``weighting``, ``fit_weighting``, ``candidates``, ``rejected`` (pole,
        significance, why), ``significance`` of the kept modes, ``warnings`` (a fit
        error above 10 % in some channel).
    """

    model: ModalModel
    data: FRFData
    stabilisation: StabilisationDiagram
    fit_error: np.ndarray
    choices: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> str:
        """Modes (frequency, damping, pole) and the worst channel fit error."""
        return (
            f"{self.model!r}\n{self.stabilisation.summary()}\n"
            f"worst channel fit error {100 * float(self.fit_error.max()):.3g} %"
        )

    def plot(
        self,
        kind: str = "fit",
        *,
        channels: Any = None,
        freq_unit: str = "Hz",
        quantity: str = "receptance",
    ) -> Any:
        """Draw the fit: measured against fitted FRFs, or the stabilisation diagram.

        The drawing code is :mod:`receptance.plots.frf`, imported here so that importing
        this module does not import matplotlib.

        Parameters
        ----------
        kind : {"fit", "stabilisation"}
            ``"fit"``: magnitude and phase per channel, data (dots) and model (lines)
            (:func:`~receptance.plots.frf.plot_fit`); ``"stabilisation"``: the poles of
            every pLSCF order over the FRF sum
            (:func:`~receptance.plots.frf.plot_stabilisation`).
        channels : sequence of (i, j), optional
            0-based (response, input) pairs to draw (``"fit"`` only); default all.
        freq_unit : {"Hz", "rad/s"}
        quantity : {"receptance", "mobility", "accelerance"}
            What to draw (``"fit"`` only).

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            An unknown ``kind``.
        """
        from receptance.plots import frf as pfrf

        if kind == "fit":
            return pfrf.plot_fit(self, channels=channels, freq_unit=freq_unit,
                                 quantity=quantity)
        if kind == "stabilisation":
            return pfrf.plot_stabilisation(self, freq_unit=freq_unit)
        raise ValueError(f"kind must be 'fit' or 'stabilisation', got {kind!r}")

    def to_pandas(self) -> Any:
        """Measured and fitted receptances, one row per frequency line and channel.

        The index is ``(omega, response, input)``: ``omega`` [rad/s] of the data,
        ``response`` the 1-based DoF, ``input`` the 1-based input (column of ``B``),
        frequency-major. Columns: ``freq_hz``, ``measured`` (``data.H``), ``fitted``
        (``model.frf(data.omega)``), both complex receptance. Needs pandas (the ``data``
        extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        data = self.data
        N, n, m = data.H.shape
        fitted = np.asarray(self.model.frf(data.omega))
        index = pd.MultiIndex.from_product(
            [data.omega, np.arange(1, n + 1), np.arange(1, m + 1)],
            names=["omega", "response", "input"],
        )
        return pd.DataFrame(
            {
                "freq_hz": np.repeat(data.omega / (2.0 * np.pi), n * m),
                "measured": data.H.reshape(-1),
                "fitted": fitted.reshape(-1),
            },
            index=index,
        )


def _positive_int(name: str, value: Any, least: int) -> None:
    if value is not None and (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < least
    ):
        raise DataError(f"{name} must be a whole number >= {least} (or automatic), got {value!r}")


def identify(
    data: FRFData,
    *,
    n_modes: int | None = None,
    max_order: int | None = None,
    band: tuple[float, float] | None = None,
    residuals: str = "both",
    symmetric: bool = True,
    weighting: str = "channel",
    fit_weighting: str = "relative",
    refine: bool = True,
    min_significance: float = 0.25,
    **stabilisation: Any,
) -> ModalFit:
    """Identify a modal model from measured receptances (pLSCF poles, LS residues).

    Steps: the band (:func:`~receptance.models.frf.selection.auto_band` unless given) and
    the highest order (:func:`~receptance.models.frf.selection.auto_max_order` unless
    given); :func:`~receptance.models.frf.identify.stabilisation_diagram` proposes
    candidate modes; :func:`fit_residues` fits them all and candidates whose
    :func:`~receptance.models.frf.selection.mode_significance` is below
    ``min_significance`` are dropped (they fit noise); :func:`refine_poles` refines the
    rest, :func:`fit_residues` gives residues and residual terms, and
    :meth:`ModalModel.from_residues` the mode shapes. :attr:`ModalFit.choices` records
    every choice, and a warning when some channel's fit error exceeds 10 %. FRFs
    estimated with an exponential window (``data.decay > 0``) give poles moved back by
    ``+decay`` (the fit error stays that of the windowed data).

    Parameters
    ----------
    data : FRFData
    n_modes : int, optional
        Number of modes expected in the band. When more are found, the most
        significant are kept; fewer raises.
    max_order : int, optional
        Highest pLSCF order of the stabilisation diagram (default: from the peaks).
    band : (float, float), optional
        ``(f_min, f_max)`` [Hz] of the lines to use (default: all but two at each edge).
    residuals : {"both", "lower", "upper", "none"}
        Residual terms fitted with the residues.
    symmetric : bool
        Assume reciprocity for the full receptance when only ``H B`` is measured.
    weighting : {"channel", "none", "relative"}
        pLSCF equation-error weight: each response row scaled to unit RMS (default),
        1, or ``1/||H_o(w)||`` per line (works only with well-resolved peaks).
    fit_weighting : {"relative", "channel", "none"}
        Weight of the residue fit and the refinement: ``1/|H_ij(w)|`` (relative noise,
        default), ``1/rms`` per channel (noise floor), or 1.
    refine : bool
        Refine the chosen poles by nonlinear least squares on the FRF error
        (:func:`refine_poles`); the stabilisation diagram keeps the pLSCF poles.
    min_significance : float
        Smallest :func:`~receptance.models.frf.selection.mode_significance` of a mode.
    **stabilisation
        Tolerances passed to :func:`~receptance.models.frf.identify.stabilisation_diagram`.

    Returns
    -------
    ModalFit

    Raises
    ------
    DataError
        No stable mode, fewer than ``n_modes``, or an unknown option.
    """
    if not isinstance(data, FRFData):
        raise DataError(f"data must be FRFData (read_frf(path) or synthetic_frf(...)), got "
                        f"{type(data).__name__}")
    if residuals not in _RESIDUALS:
        raise DataError(f"residuals must be one of {sorted(_RESIDUALS)}, got {residuals!r}")
    _positive_int("n_modes", n_modes, 1)
    _positive_int("max_order", max_order, 2)
    if fit_weighting not in FIT_WEIGHTINGS:
        raise DataError(
            f"fit_weighting must be one of {', '.join(map(repr, FIT_WEIGHTINGS))}, "
            f"got {fit_weighting!r}"
        )
    if weighting not in PLSCF_WEIGHTINGS:
        raise DataError(
            f"weighting must be one of {', '.join(map(repr, PLSCF_WEIGHTINGS))}, "
            f"got {weighting!r}"
        )
    choices: dict[str, Any] = {"weighting": weighting, "fit_weighting": fit_weighting}
    if band is not None:
        f_lo, f_hi = (float(x) for x in band)
        if not (np.isfinite(f_lo) and np.isfinite(f_hi) and 0 <= f_lo < f_hi):
            raise DataError(f"band must be 0 <= f_min < f_max [Hz], got {band!r}")
        data = data.band(f_lo, f_hi)
        choices["band_source"] = "given"
    else:
        w_lo, w_hi = auto_band(data.omega)
        data = data.band(w_lo, w_hi, freq_unit="rad/s")
        choices["band_source"] = "automatic: every line but 2 at each edge"
    choices["band_hz"] = [float(data.freq_hz[0]), float(data.freq_hz[-1])]
    choices["lines"] = int(data.omega.size)
    if max_order is None:
        max_order, peaks = auto_max_order(data.H)
        choices["max_order_source"] = f"automatic: {peaks} resonance peak(s) seen"
    else:
        choices["max_order_source"] = "given"
    choices["max_order"] = int(max_order)
    stab = stabilisation_diagram(
        data.omega, data.H, max_order=max_order, weighting=weighting, **stabilisation
    )
    lower, upper = _RESIDUALS[residuals]
    poles = stab.modes
    A, _, _ = fit_residues(
        data.omega, data.H, poles, lower=lower, upper=upper, weighting=fit_weighting
    )
    sig = mode_significance(data.omega, data.H, poles, A)
    keep = sig >= min_significance
    choices["candidates"] = int(poles.size)
    choices["rejected"] = [
        {"pole": complex(p), "significance": float(g),
         "why": f"carries {g:.2g} of |H| around its resonance (< {min_significance}): "
                "fits noise"}
        for p, g in zip(poles, sig, strict=True) if not g >= min_significance
    ]
    if not keep.any():
        raise DataError(
            f"none of the {poles.size} candidate mode(s) of the stabilisation diagram stands "
            f"above the noise (largest significance {float(sig.max()):.2g} < "
            f"{min_significance}); check the data and the band"
        )
    poles, sig = poles[keep], sig[keep]
    if n_modes is not None:
        if poles.size < n_modes:
            raise DataError(
                f"only {poles.size} stable mode(s) found, {n_modes} expected; raise max_order, "
                "widen the band, or lower the noise"
            )
        if poles.size > n_modes:
            order = np.argsort(-sig, kind="stable")
            dropped = np.sort(order[n_modes:])
            for k in dropped:
                choices["rejected"].append({
                    "pole": complex(poles[k]), "significance": float(sig[k]),
                    "why": f"n_modes = {n_modes} keeps the most significant"})
            keep_idx = np.sort(order[:n_modes])
            poles, sig = poles[keep_idx], sig[keep_idx]
    if refine:
        poles = refine_poles(
            data.omega, data.H, poles, lower=lower, upper=upper, weighting=fit_weighting
        )
    A, LR, UR = fit_residues(
        data.omega, data.H, poles, lower=lower, upper=upper, weighting=fit_weighting
    )
    choices["significance"] = [float(g) for g in sig]
    def build(lam: np.ndarray) -> ModalModel:
        return ModalModel.from_residues(
            lam, A, data.B, symmetric=symmetric, lower=LR, upper=UR,
            band=(float(data.omega[0]), float(data.omega[-1])),
        )

    # the fit error is that of the data as they are (windowed, if they were)
    Hfit = build(poles).frf(data.omega)
    if data.decay > 0:
        # an exponential window e^(-t/tau) moved every pole by -1/tau and left the
        # residues; the structure's poles are the identified ones moved back
        poles = poles + data.decay
        choices["decay_correction"] = float(data.decay)
    model = build(poles)
    err = np.linalg.norm(Hfit - data.H, axis=0) / np.linalg.norm(data.H, axis=0)
    choices["warnings"] = []
    worst = float(np.max(err))
    if worst > POOR_FIT:
        i, j = np.unravel_index(int(np.argmax(err)), err.shape)
        ins = data.input_dofs()
        choices["poor_fit"] = {
            "channel": f"H{i + 1}_{ins[j] if ins is not None else j + 1}",
            "unexplained": worst,
            "real_poles": [float(x) for x in stab.real_poles],
        }
        if choices["poor_fit"]["real_poles"]:
            found = ", ".join(f"{x:.4g}" for x in choices["poor_fit"]["real_poles"])
            choices["warnings"].append(
                f"the pLSCF orders keep finding a real (overdamped) pole near {found} 1/s, "
                "which the modal model does not hold"
            )
        choices["warnings"].append(
            f"the model leaves {100 * worst:.3g} % of the data unexplained in its worst channel "
            "(more than the noise of a usable measurement): the data hold dynamics the model "
            "lacks (real, overdamped poles are not modelled; modes rejected as noise, or "
            "outside the band, with no residual terms) or are very noisy; check the fit "
            "figure before designing from it"
        )
    return ModalFit(model=model, data=data, stabilisation=stab, fit_error=err, choices=choices)
