"""Second-order systems ``M x'' + C x' + K x = B u`` and their receptances.

The receptance is ``H(s) = (M s^2 + C s + K)^-1`` (eq. 2.5). This module also
gives the quadratic eigenpairs, the perturbed receptance ``H_delta`` of the
filtered Smith predictor (eqs. 2.43, 2.45), the symmetric/asymmetric split
(eqs. 2.9-2.10, corrected as ERRATA E20) and the first-order form
``xi = [x; x']`` with its exact zero-order-hold discretisation (eqs. 4.7-4.9).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.linalg as sla

from receptance.errors import ModelError, numeric

__all__ = [
    "Eigen",
    "ReceptanceModel",
    "SecondOrderSystem",
    "ZOHModel",
    "as_matrix",
    "as_model",
    "perturbed_receptance",
    "sort_eigenvalues",
]


def as_matrix(
    value: Any, name: str, shape: tuple[int | None, int | None] | None = None
) -> np.ndarray:
    """Return ``value`` as a finite real 2-D float array, or raise :class:`ModelError`.

    Parameters
    ----------
    value : array_like
        The matrix. A 1-D input is read as a column (``n x 1``) only when
        ``shape`` asks for one column; otherwise as a row.
    name : str
        Name used in error messages.
    shape : tuple of (int or None), optional
        Required shape; ``None`` entries are free.
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a real numeric matrix ({exc})") from None
    if a.ndim == 1:
        a = a[:, None] if shape is not None and shape[1] == 1 else a[None, :]
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2:
        raise ModelError(f"{name} must be a 2-D matrix, got an array with {a.ndim} dimensions")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name} contains NaN or inf; give finite entries")
    if shape is not None:
        for axis, want in enumerate(shape):
            if want is not None and a.shape[axis] != want:
                raise ModelError(
                    f"{name} has shape {a.shape}, expected "
                    f"{tuple('*' if w is None else w for w in shape)}"
                )
    return a


def sort_eigenvalues(values: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Return the indices that sort eigenvalues by natural frequency, conjugates paired.

    Eigenvalues are ordered by ``|lambda|`` (then by real part); within a conjugate
    pair the member with positive imaginary part comes first. Real eigenvalues
    stand alone.
    """
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((-values.imag, values.real, np.round(np.abs(values), 9)))
    used = np.zeros(values.size, dtype=bool)
    result: list[int] = []
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    for i in order:
        if used[i]:
            continue
        used[i] = True
        lam = values[i]
        if abs(lam.imag) <= tol * scale:
            result.append(int(i))
            continue
        # find the conjugate partner among the unused
        cand = [j for j in order if not used[j]]
        if cand:
            dist = np.abs(values[cand] - np.conj(lam))
            j = cand[int(np.argmin(dist))]
            if dist.min() <= 1e-6 * scale:
                used[j] = True
                first, second = (i, j) if lam.imag > 0 else (j, i)
                result.extend([int(first), int(second)])
                continue
        result.append(int(i))
    return np.asarray(result, dtype=int)


@dataclass(frozen=True)
class Eigen:
    """Quadratic eigenpairs of ``(lambda^2 M + lambda C + K) v = 0``.

    Attributes
    ----------
    values : ndarray, shape (2n,)
        Eigenvalues sorted by natural frequency, conjugates paired (positive
        imaginary part first).
    right : ndarray, shape (n, 2n)
        Right eigenvectors ``v_k`` (columns), unit 2-norm, largest entry real positive.
    left : ndarray, shape (n, 2n)
        Left eigenvectors ``y_k`` with ``y_k^T (lambda_k^2 M + lambda_k C + K) = 0``.
    """

    values: np.ndarray
    right: np.ndarray
    left: np.ndarray

    def index_of(self, value: complex, rtol: float = 1e-3) -> int:
        """Index of the eigenvalue nearest ``value``; raise if none is within ``rtol``.

        The tolerance is relative to ``max(1, |value|)``.
        """
        dist = np.abs(self.values - complex(value))
        k = int(np.argmin(dist))
        if dist[k] > rtol * max(1.0, abs(complex(value))):
            listed = ", ".join(_fmt_complex(v) for v in self.values)
            raise ModelError(
                f"{_fmt_complex(complex(value))} is not an open-loop eigenvalue "
                f"(nearest {_fmt_complex(self.values[k])}); the eigenvalues are {listed}"
            )
        return k


def _fmt_complex(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _normalise(vec: np.ndarray) -> np.ndarray:
    """Scale a vector to unit norm with its largest-magnitude entry real and positive."""
    vec = vec / np.linalg.norm(vec)
    k = int(np.argmax(np.abs(vec)))
    return vec * (abs(vec[k]) / vec[k])


_ILL_SCALED = ("the model is too ill-scaled for double precision ({what}); rescale its units "
               "so the entries of M, C and K are within a few decades of one another")


def _null_vector(D: np.ndarray) -> np.ndarray:
    """Right singular vector of the smallest singular value of ``D``."""
    if not np.all(np.isfinite(D)):
        raise ModelError(_ILL_SCALED.format(what="lambda^2 M + lambda C + K overflows at a pole"))
    try:
        _, _, vh = np.linalg.svd(D)
    except np.linalg.LinAlgError:
        raise ModelError(_ILL_SCALED.format(what="no eigenvector at a pole")) from None
    return vh[-1].conj()


@runtime_checkable
class ReceptanceModel(Protocol):
    """What every design function needs: receptances, the input matrix, eigenpairs.

    :class:`SecondOrderSystem` and the identified modal models of
    :mod:`receptance.models.frf.identify` satisfy it. Measured receptances need no ``M``,
    ``C``, ``K``.
    """

    n: int
    m: int
    B: np.ndarray

    def receptance(self, s: complex | np.ndarray) -> np.ndarray:
        """``H(s)``, shape ``(..., n, n)``."""
        ...

    def eig(self) -> Eigen:
        """Open-loop eigenvalues with right and left eigenvectors."""
        ...


def perturbed_receptance(
    H: Callable[[np.ndarray], np.ndarray], s: complex | np.ndarray, delta: float
) -> np.ndarray:
    """Perturbed receptance ``H_delta(s)`` from ``H(s)`` alone, eq. (2.45).

    ``H_delta = H - s delta H (I + s delta H)^-1 H``, which equals
    ``(M s^2 + (delta I + C) s + K)^-1`` without needing ``M``, ``C``, ``K``.

    Parameters
    ----------
    H : callable
        ``s -> H(s)`` returning shape ``(..., n, n)``.
    s : complex or ndarray
        Evaluation points.
    delta : float
        Added damping ``delta >= 0``.
    """
    s_arr = np.asarray(s, dtype=complex)
    Hs = np.asarray(H(s_arr), dtype=complex)
    n = Hs.shape[-1]
    sd = (s_arr * delta)[..., None, None]
    eye = np.eye(n)
    inner = np.linalg.solve(eye + sd * Hs, Hs)
    return Hs - sd * (Hs @ inner)


@dataclass(frozen=True)
class ZOHModel:
    """Exact zero-order-hold model ``xi[k+1] = Ad xi[k] + Bd u[k]`` of ``xi = [x; x']``.

    Attributes
    ----------
    Ad : ndarray, shape (2n, 2n)
    Bd : ndarray, shape (2n, m)
    Bd_pinv : ndarray, shape (m, 2n)
        Moore-Penrose pseudo-inverse of ``Bd`` (eq. 4.11).
    Ts : float
        Sample time [s].
    """

    Ad: np.ndarray
    Bd: np.ndarray
    Bd_pinv: np.ndarray
    Ts: float


class SecondOrderSystem:
    """A linear second-order system ``M x'' + C x' + K x = B u``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mass matrix, symmetric positive definite.
    C : array_like, shape (n, n)
        Damping matrix (may be asymmetric).
    K : array_like, shape (n, n)
        Stiffness matrix (may be asymmetric).
    B : array_like, shape (n, m)
        Input (influence) matrix. A 1-D array of length n is read as one column.

    Raises
    ------
    ModelError
        Wrong shapes, non-finite entries, ``M`` not symmetric positive definite,
        or ``B`` zero.
    """

    def __init__(self, M: Any, C: Any, K: Any, B: Any) -> None:
        M = as_matrix(M, "M")
        n = M.shape[0]
        if M.shape != (n, n):
            raise ModelError(f"M must be square, got shape {M.shape}")
        C = as_matrix(C, "C", (n, n))
        K = as_matrix(K, "K", (n, n))
        B = as_matrix(B, "B", (n, None) if np.ndim(B) != 1 else (n, 1))
        scale = max(1.0, float(np.max(np.abs(M))))
        if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * scale):
            raise ModelError("M must be symmetric; got M != M^T")
        try:
            np.linalg.cholesky((M + M.T) / 2)
        except np.linalg.LinAlgError:
            raise ModelError(
                "M must be positive definite; its smallest eigenvalue is "
                f"{np.linalg.eigvalsh((M + M.T) / 2).min():.4g}"
            ) from None
        if not np.any(B):
            raise ModelError("B is all zeros: the system has no actuator")
        self._M = M
        self._C = C
        self._K = K
        self._B = B
        for a in (self._M, self._C, self._K, self._B):
            a.setflags(write=False)
        self._eig: Eigen | None = None
        self._zoh_cache: dict[float, ZOHModel] = {}

    # ------------------------------------------------------------------ basics
    @property
    def M(self) -> np.ndarray:
        """Mass matrix (read-only)."""
        return self._M

    @property
    def C(self) -> np.ndarray:
        """Damping matrix (read-only)."""
        return self._C

    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix (read-only)."""
        return self._K

    @property
    def B(self) -> np.ndarray:
        """Input matrix, shape (n, m) (read-only)."""
        return self._B

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return self._M.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self._B.shape[1]

    @property
    def is_symmetric(self) -> bool:
        """True when ``C`` and ``K`` are symmetric."""
        return bool(np.allclose(self._C, self._C.T) and np.allclose(self._K, self._K.T))

    def __repr__(self) -> str:
        return f"SecondOrderSystem(n={self.n}, m={self.m}, symmetric={self.is_symmetric})"

    def with_changes(
        self,
        *,
        alpha_M: float = 0.0,
        alpha_C: float = 0.0,
        alpha_K: float = 0.0,
        delta: float = 0.0,
    ) -> SecondOrderSystem:
        """Return ``M(1+alpha_M), C(1+alpha_C) + delta I, K(1+alpha_K)`` with the same ``B``."""
        return SecondOrderSystem(
            self._M * (1 + alpha_M),
            self._C * (1 + alpha_C) + delta * np.eye(self.n),
            self._K * (1 + alpha_K),
            self._B,
        )

    def closed_loop(self, F: Any, G: Any) -> SecondOrderSystem:
        """Delay-free closed loop ``M s^2 + (C - B F) s + (K - B G)`` of ``u = F x' + G x``."""
        F = as_matrix(F, "F", (self.m, self.n))
        G = as_matrix(G, "G", (self.m, self.n))
        return SecondOrderSystem(self._M, self._C - self._B @ F, self._K - self._B @ G, self._B)

    # ------------------------------------------------------------- eigenpairs
    def first_order(self) -> tuple[np.ndarray, np.ndarray]:
        """First-order form ``xi' = A xi + Bs u`` with ``xi = [x; x']`` (eq. 4.7).

        Returns
        -------
        A : ndarray, shape (2n, 2n)
        Bs : ndarray, shape (2n, m)
        """
        n = self.n
        Minv_K = np.linalg.solve(self._M, self._K)
        Minv_C = np.linalg.solve(self._M, self._C)
        Minv_B = np.linalg.solve(self._M, self._B)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv_K, -Minv_C]])
        Bs = np.vstack([np.zeros((n, self.m)), Minv_B])
        return A, Bs

    def eig(self) -> Eigen:
        """Quadratic eigenvalues with right and left eigenvectors (eq. 2.14).

        Returns
        -------
        Eigen
            Sorted by natural frequency, conjugate pairs adjacent (positive
            imaginary part first); each vector is refined as the null vector of
            ``lambda^2 M + lambda C + K``.
        """
        if self._eig is None:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                A, _ = self.first_order()
                try:
                    vals = np.linalg.eigvals(A) if np.all(np.isfinite(A)) else None
                except np.linalg.LinAlgError:
                    vals = None
            if vals is None or not np.all(np.isfinite(vals)):
                raise ModelError(_ILL_SCALED.format(what="the poles overflow"))
            with np.errstate(over="ignore", invalid="ignore"):
                order = sort_eigenvalues(vals)
            vals = vals[order]
            n = self.n
            right = np.empty((n, 2 * n), dtype=complex)
            left = np.empty((n, 2 * n), dtype=complex)
            scale = max(1.0, float(np.max(np.abs(vals))))
            k = 0
            while k < 2 * n:
                lam = vals[k]
                with np.errstate(over="ignore", invalid="ignore"):
                    D = self.dynamic_stiffness(lam)
                if abs(lam.imag) <= 1e-12 * scale:
                    vals[k] = lam.real
                    right[:, k] = _normalise(_null_vector(D.real).real)
                    left[:, k] = _normalise(_null_vector(D.real.T).real)
                    k += 1
                    continue
                right[:, k] = _normalise(_null_vector(D))
                left[:, k] = _normalise(_null_vector(D.T))
                # sort_eigenvalues puts the conjugate partner right after
                if k + 1 < 2 * n and abs(vals[k + 1] - np.conj(lam)) <= 1e-6 * scale:
                    vals[k + 1] = np.conj(lam)
                    right[:, k + 1] = np.conj(right[:, k])
                    left[:, k + 1] = np.conj(left[:, k])
                    k += 2
                else:
                    k += 1
            for a in (vals, right, left):
                a.setflags(write=False)
            self._eig = Eigen(vals, right, left)
        return self._eig

    @property
    def poles(self) -> np.ndarray:
        """Open-loop eigenvalues (sorted, conjugates paired)."""
        return self.eig().values

    # ------------------------------------------------------------- receptance
    def dynamic_stiffness(self, s: complex | np.ndarray) -> np.ndarray:
        """``Z(s) = M s^2 + C s + K``, shape ``s.shape + (n, n)``."""
        s_arr = numeric(s, "s", ModelError, complex)[..., None, None]
        return self._M * s_arr**2 + self._C * s_arr + self._K

    def receptance(self, s: complex | np.ndarray) -> np.ndarray:
        """Receptance ``H(s) = (M s^2 + C s + K)^-1`` at one ``s`` or an array of them.

        Parameters
        ----------
        s : complex or array_like
            Laplace variable(s).

        Returns
        -------
        ndarray, shape ``s.shape + (n, n)``

        Raises
        ------
        ModelError
            If ``s`` is (numerically) an eigenvalue.
        """
        Z = self.dynamic_stiffness(s)
        try:
            return np.linalg.inv(Z)
        except np.linalg.LinAlgError:
            raise ModelError(
                "H(s) is singular: s is an eigenvalue of the system; evaluate elsewhere"
            ) from None

    def receptance_input(self, s: complex | np.ndarray) -> np.ndarray:
        """``H(s) B``, shape ``s.shape + (n, m)``, by a linear solve."""
        Z = self.dynamic_stiffness(s)
        Bc = np.broadcast_to(self._B.astype(complex), Z.shape[:-1] + (self.m,))
        try:
            return np.linalg.solve(Z, Bc)
        except np.linalg.LinAlgError:
            raise ModelError(
                "H(s) is singular: s is an eigenvalue of the system; evaluate elsewhere"
            ) from None

    def perturbed_receptance(
        self, s: complex | np.ndarray, delta: float, method: str = "direct"
    ) -> np.ndarray:
        """Perturbed receptance ``H_delta(s) = (M s^2 + (delta I + C) s + K)^-1``.

        Parameters
        ----------
        s : complex or array_like
        delta : float
            Added damping, ``delta >= 0``.
        method : {"direct", "lemma"}
            ``"direct"`` inverts eq. (2.43); ``"lemma"`` uses eq. (2.45), which
            needs only ``H(s)`` (what measured receptances give).
        """
        if not np.isfinite(delta) or delta < 0:
            raise ModelError(f"delta must be finite and >= 0, got {delta}")
        if method == "direct":
            s_arr = np.asarray(s, dtype=complex)
            Z = self.dynamic_stiffness(s_arr) + delta * s_arr[..., None, None] * np.eye(self.n)
            return np.linalg.inv(Z)
        if method == "lemma":
            return perturbed_receptance(self.receptance, s, delta)
        raise ModelError(f"method must be 'direct' or 'lemma', got {method!r}")

    # ------------------------------------------------------ asymmetric split
    def symmetric_split(self) -> dict[str, np.ndarray]:
        """Split ``C = C_s + C_as``, ``K = K_s + K_as`` (eq. 2.9), symmetric and skew parts.

        Returns
        -------
        dict
            Keys ``"C_s"``, ``"C_as"``, ``"K_s"``, ``"K_as"``.
        """
        C, K = self._C, self._K
        return {
            "C_s": (C + C.T) / 2,
            "C_as": (C - C.T) / 2,
            "K_s": (K + K.T) / 2,
            "K_as": (K - K.T) / 2,
        }

    def symmetric_part(self) -> SecondOrderSystem:
        """The system with only the symmetric parts of ``C`` and ``K``."""
        parts = self.symmetric_split()
        return SecondOrderSystem(self._M, parts["C_s"], parts["K_s"], self._B)

    def receptance_from_symmetric(self, s: complex | np.ndarray) -> np.ndarray:
        """``H(s)`` from the symmetric receptance, ``[I + H_s (C_as s + K_as)]^-1 H_s``.

        This is eq. (2.10) corrected (ERRATA E20: the inverse applies to the
        bracket; ``C_as s + K_as`` itself may be singular).
        """
        parts = self.symmetric_split()
        s_arr = np.asarray(s, dtype=complex)
        Hs = self.symmetric_part().receptance(s_arr)
        Zas = parts["C_as"] * s_arr[..., None, None] + parts["K_as"]
        return np.linalg.solve(np.eye(self.n) + Hs @ Zas, Hs)

    # ------------------------------------------------------- discretisation
    def zoh(self, Ts: float) -> ZOHModel:
        """Exact ZOH discretisation of ``xi = [x; x']`` at sample time ``Ts`` (eq. 4.9).

        Parameters
        ----------
        Ts : float
            Sample time [s], > 0.
        """
        Ts = float(numeric(Ts, "Ts", ModelError)) if np.ndim(Ts) == 0 else Ts
        if not np.isfinite(Ts) or Ts <= 0:
            raise ModelError(f"Ts must be a positive finite sample time, got {Ts}")
        cached = self._zoh_cache.get(float(Ts))
        if cached is not None:
            return cached
        A, Bs = self.first_order()
        N = A.shape[0]
        aug = np.zeros((N + self.m, N + self.m))
        aug[:N, :N] = A
        aug[:N, N:] = Bs
        with np.errstate(over="ignore", invalid="ignore"):
            E = sla.expm(aug * Ts)
        if not np.all(np.isfinite(E)):
            raise ModelError(
                f"the ZOH model over Ts = {Ts:.6g} s overflows the floating-point range "
                "(Ts is far beyond the model's time scales); choose a shorter sample time")
        Ad = E[:N, :N]
        Bd = E[:N, N:]
        for a in (Ad, Bd):
            a.setflags(write=False)
        model = ZOHModel(Ad=Ad, Bd=Bd, Bd_pinv=np.linalg.pinv(Bd), Ts=float(Ts))
        self._zoh_cache[float(Ts)] = model
        return model

    def sampled_receptance_input(
        self, z: complex | np.ndarray, Ts: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """ZOH receptances ``H(z) B`` and ``H_d(z) B`` at sample time ``Ts`` (eqs. 2.52, 2.60).

        ``H(z) = (z-1)/z Z{H(s)/s}`` maps a held input to the sampled displacement
        and ``H_d(z) = (z-1)/z Z{H(s)}`` to the sampled velocity; together they are
        ``(z I - Ad)^-1 Bd`` of the ZOH model of ``xi = [x; x']``.

        Returns
        -------
        HzB, HdzB : ndarray, shape ``z.shape + (n, m)`` each
        """
        zoh = self.zoh(Ts)
        z_arr = np.asarray(z, dtype=complex)
        N = 2 * self.n
        Z = z_arr[..., None, None] * np.eye(N) - zoh.Ad
        rhs = np.broadcast_to(zoh.Bd.astype(complex), Z.shape[:-1] + (self.m,))
        try:
            P = np.linalg.solve(Z, rhs)
        except np.linalg.LinAlgError:
            raise ModelError(
                "H(z) is singular: z is a pole of the sampled system; evaluate elsewhere"
            ) from None
        return P[..., : self.n, :], P[..., self.n :, :]

    def to_control(self) -> Any:
        """python-control ``StateSpace`` of ``xi' = A xi + Bs u``, output ``xi = [x; x']``.

        Returns
        -------
        control.StateSpace
            ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, ``B = [0; M^-1 B]``, ``C = I`` (2n
            outputs: displacements then velocities), ``D = 0``;
            :meth:`from_control` reads it back.
        """
        import control

        A, Bs = self.first_order()
        N = A.shape[0]
        return control.ss(A, Bs, np.eye(N), np.zeros((N, self.m)))

    @classmethod
    def from_control(cls, sys: Any, M: Any = None, *, rtol: float = 1e-9) -> SecondOrderSystem:
        """The second-order model of a python-control ``StateSpace`` or ``TransferFunction``.

        The state is first brought to ``xi = [x; x']``: it already is when
        ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, or it is interleaved ``[x_1, x_1', x_2, ...]``
        (detected from ``A``); otherwise the outputs say what it is,
        either the ``n`` displacements (``T = [C; C A]``, ``D = 0``) or ``2n`` outputs
        ``[x; x']`` (``T = C``). In those coordinates ``A`` must be of that form and the
        input ``[0; M^-1 B]``; then ``K = -M (A_21)``, ``C = -M (A_22)``, ``B = M B_2``.

        Parameters
        ----------
        sys : control.StateSpace or control.TransferFunction
            A continuous-time system with ``2n`` states. A transfer function must
            have displacements as outputs; python-control realises a MIMO one only
            with Slycot installed.
        M : array_like, shape (n, n), optional
            The mass matrix. A state-space model holds only ``M^-1 K``, ``M^-1 C``
            and ``M^-1 B``, so ``M`` cannot be recovered from it. Default the
            identity: the input-to-displacement map ``H(s) B``, the poles and every
            designed gain are then those of the true system, but ``H(s)`` itself is
            ``H_true(s) M``. Pass the true ``M`` to get ``H(s)`` too.
        rtol : float
            Tolerance, relative to the largest entry of ``A`` (or ``Bs``), for the
            zero and identity blocks.

        Returns
        -------
        SecondOrderSystem

        Raises
        ------
        ModelError
            Not a python-control system, discrete-time, an odd number of states, or
            a realisation that is not of second-order form; what :class:`SecondOrderSystem`
            refuses in the recovered matrices.

        Examples
        --------
        >>> sys = SecondOrderSystem([[2.0]], [[0.4]], [[50.0]], [[1.0]])
        >>> back = SecondOrderSystem.from_control(sys.to_control(), M=[[2.0]])
        >>> bool(np.allclose(back.K, sys.K))
        True
        """
        A, Bs, Cs, Ds = _control_matrices(sys)
        N = A.shape[0]
        if N == 0 or N % 2:
            raise ModelError(
                f"the system has {N} states; a second-order model of n DoFs has 2n states "
                "xi = [x; x']: build it with SecondOrderSystem(M, C, K, B) instead")
        n = N // 2
        scale = max(1.0, float(np.max(np.abs(A))))
        tol = rtol * scale

        def grouped(a: np.ndarray) -> bool:
            return bool(np.allclose(a[:n, :n], 0, atol=tol)
                        and np.allclose(a[:n, n:], np.eye(n), atol=tol))

        # the state interleaved, [x1, x1', x2, x2', ...] (as many tools order it)
        perm = np.concatenate([np.arange(0, N, 2), np.arange(1, N, 2)])
        if grouped(A):
            T = np.eye(N)
        elif grouped(A[np.ix_(perm, perm)]):
            T = np.eye(N)[perm]
        elif Cs.shape[0] == n and not np.any(Ds):
            T = np.vstack([Cs, Cs @ A])
        elif Cs.shape[0] == N and not np.any(Ds):
            T = Cs
        else:
            raise ModelError(
                f"the realisation ({N} states, {Cs.shape[0]} outputs) is not of second-order "
                "form: give A = [[0, I], [-M^-1 K, -M^-1 C]], B = [0; M^-1 B] (state [x; x'] "
                "or [x1, x1', x2, x2', ...]), or outputs that "
                f"are the {n} displacements (D = 0) or [x; x'] ({N} outputs)")
        if np.linalg.cond(T) > 1e10:
            raise ModelError(
                "the outputs do not determine the state [x; x'] (T = [C; C A] is singular): "
                "the model is not of second-order form in these outputs; give the "
                "displacements of all DoFs as outputs, or build SecondOrderSystem(M, C, K, B)")
        A2 = T @ np.linalg.solve(T.T, A.T).T  # T A T^-1
        B2 = T @ Bs
        tol = rtol * max(1.0, float(np.max(np.abs(A2))))
        if not (np.allclose(A2[:n, :n], 0, atol=tol)
                and np.allclose(A2[:n, n:], np.eye(n), atol=tol)):
            raise ModelError(
                "A is not of second-order form [[0, I], [-M^-1 K, -M^-1 C]] in the state "
                "[x; x']: the first n states' derivatives must be the last n states")
        btol = rtol * max(1.0, float(np.max(np.abs(B2))))
        if not np.allclose(B2[:n], 0, atol=btol):
            raise ModelError(
                "the input acts on the displacement states (B's first n rows are not zero): "
                "a force input enters only the accelerations, B = [0; M^-1 B]")
        Mm = np.eye(n) if M is None else as_matrix(M, "M", (n, n))
        return cls(Mm, Mm @ -A2[n:, n:], Mm @ -A2[n:, :n], Mm @ B2[n:])


def _control_matrices(sys: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A, B, C, D`` of a continuous python-control system, or a :class:`ModelError`."""
    import control

    if isinstance(sys, control.TransferFunction):
        try:
            sys = control.ss(sys)
        except Exception as exc:  # python-control raises its own classes (MIMO without Slycot)
            raise ModelError(
                f"cannot realise the transfer function as a state space ({exc}); give a "
                "control.StateSpace of second-order form, or SecondOrderSystem(M, C, K, B)"
            ) from None
    if not isinstance(sys, control.StateSpace):
        raise ModelError(
            "expected a python-control StateSpace or TransferFunction, got "
            f"{type(sys).__name__}")
    if sys.dt not in (0, None):
        raise ModelError(
            f"the system is discrete-time (dt = {sys.dt}); give the continuous-time model "
            "(a second-order model is continuous; see SecondOrderSystem.zoh for sampling)")
    mats = []
    for label, a in (("A", sys.A), ("B", sys.B), ("C", sys.C), ("D", sys.D)):
        mats.append(as_matrix(np.asarray(a), f"the system's {label}"))
    A, B, C, D = mats
    return A, B, C, D


def _is_control_system(value: Any) -> bool:
    """True for a python-control LTI system (without importing python-control)."""
    return any(c.__module__.split(".")[0] == "control" and c.__name__ in
               ("StateSpace", "TransferFunction", "LTI")
               for c in type(value).__mro__)


def as_model(value: Any, name: str = "system", *, second_order: bool = False) -> Any:
    """``value`` when it is a model the design functions can use, else a :class:`ModelError`.

    Parameters
    ----------
    value : Any
        A :class:`SecondOrderSystem` or a :class:`ReceptanceModel` (an identified modal model).
    name : str
        The argument's name, for the message.
    second_order : bool
        Require a :class:`SecondOrderSystem` (``M``, ``C``, ``K`` needed).

    Returns
    -------
    SecondOrderSystem or ReceptanceModel

    Raises
    ------
    ModelError
        ``value`` is something else (``None``, a case name, an array ...).
    """
    if isinstance(value, SecondOrderSystem):
        return value
    if not second_order and isinstance(value, ReceptanceModel):
        return value
    if _is_control_system(value):
        raise ModelError(
            f"{name} is a python-control {type(value).__name__}; convert it first with "
            f"SecondOrderSystem.from_control({name}, M=...) (state [x; x'], second-order form)")
    want = "a SecondOrderSystem" if second_order else "a SecondOrderSystem or a modal model"
    raise ModelError(f"{name} must be {want} (e.g. SecondOrderSystem(M, C, K, B) or "
                     f"load_case(...).system), got {type(value).__name__}")
