"""Pole assignment from receptances (Chapter 2.1.2 and 2.4.3).

Every design takes a *receptance model* (a :class:`~receptance.models.system.SecondOrderSystem`,
an identified modal model, or :class:`CallableReceptance` around a function
``s -> H(s)``), never ``M``, ``C``, ``K`` directly, so measured receptances work too.

Convention (ERRATA): ``u = F x' + G x`` (positive feedback), closed loop
``M s^2 + (C - B F e^{-s tau}) s + (K - B G e^{-s tau})``. ``F``, ``G`` are ``(m, n)``.

For a closed-loop pole ``mu`` with eigenvector ``w = H(mu) B alpha`` the loop
equation is ``(G + mu F) w = alpha e^{mu tau}`` (eqs. 2.11-2.13, 2.22-2.25,
2.29-2.31; ERRATA E25 for the delay). A kept open-loop pole ``lambda`` with right
eigenvector ``v`` stays a closed-loop pole when ``(G + lambda F) v = 0``
(eq. 2.20; ERRATA E18). The sampled-data design (eqs. 2.64-2.65, ERRATA E17-E18)
uses ``G H(z) B + F H_d(z) B`` at ``z = e^{mu Ts}``.

The unknown vector is the rows of ``G`` stacked, then the rows of ``F``
(ERRATA E23). Each conjugate pair contributes the real and imaginary parts of
one member's equations, so the solved system is real and square.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from receptance.errors import DesignError, ModelError, numeric
from receptance.models.system import Eigen, ReceptanceModel, as_matrix, as_model

__all__ = [
    "CallableReceptance",
    "Design",
    "complete_conjugates",
    "full_assignment",
    "partial_assignment",
]

#: Condition number above which a design system is reported as singular.
MAX_CONDITION = 1e12


def _fmt(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


class CallableReceptance:
    """A receptance model from a function ``s -> H(s)`` and an input matrix.

    Parameters
    ----------
    H : callable
        ``s -> H(s)`` for an array of ``s``, returning shape ``s.shape + (n, n)``.
    B : array_like, shape (n, m)
        Input matrix.
    poles : array_like, optional
        Open-loop eigenvalues (needed for partial assignment).
    right : array_like, shape (n, len(poles)), optional
        Right eigenvectors matching ``poles`` (needed for no-spillover rows).
    """

    def __init__(
        self,
        H: Callable[[np.ndarray], np.ndarray],
        B: Any,
        poles: Any = None,
        right: Any = None,
    ) -> None:
        self._H = H
        self.B = as_matrix(B, "B")
        self.n, self.m = self.B.shape
        self._poles = None if poles is None else np.asarray(poles, dtype=complex)
        self._right = None if right is None else np.asarray(right, dtype=complex)
        if self._poles is not None and self._right is not None:
            if self._right.shape != (self.n, self._poles.size):
                raise ModelError(
                    f"right eigenvectors must have shape ({self.n}, {self._poles.size}), "
                    f"got {self._right.shape}"
                )

    def receptance(self, s: complex | np.ndarray) -> np.ndarray:
        """``H(s)`` from the wrapped function."""
        return np.asarray(self._H(np.asarray(s, dtype=complex)), dtype=complex)

    def eig(self) -> Eigen:
        """The eigen data given at construction."""
        if self._poles is None or self._right is None:
            raise DesignError(
                "this receptance model has no eigen data; give poles= and right= "
                "(open-loop eigenvalues and right eigenvectors) for partial assignment"
            )
        return Eigen(self._poles, self._right, np.full_like(self._right, np.nan))


def _input_receptance(model: ReceptanceModel, s: complex) -> np.ndarray:
    """``H(s) B`` for one ``s``, shape (n, m)."""
    fn = getattr(model, "receptance_input", None)
    try:
        if fn is not None:
            return np.asarray(fn(np.asarray(s, dtype=complex)), dtype=complex)
        return np.asarray(model.receptance(np.asarray(s, dtype=complex)), dtype=complex) @ model.B
    except (ModelError, np.linalg.LinAlgError):
        raise DesignError(
            f"the receptance is singular at the target {_fmt(s)}: a target equals an "
            "open-loop pole; move the target"
        ) from None


def complete_conjugates(values: Sequence[complex] | np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Add the missing conjugate of every complex value, keeping the given order.

    ``[-1+1j]`` becomes ``[-1+1j, -1-1j]``; a list already closed under
    conjugation is returned unchanged.
    """
    vals = [complex(v) for v in np.atleast_1d(np.asarray(values, dtype=complex))]
    out: list[complex] = []
    for v in vals:
        if any(abs(v - w) <= tol * max(1.0, abs(v)) for w in out):
            continue
        out.append(v)
        if abs(v.imag) > tol * max(1.0, abs(v)):
            c = v.conjugate()
            if not any(abs(c - w) <= tol * max(1.0, abs(v)) for w in vals + out):
                out.append(c)
            elif not any(abs(c - w) <= tol * max(1.0, abs(v)) for w in out):
                out.append(c)
    return np.asarray(out, dtype=complex)


def _half_set(values: np.ndarray, tol: float = 1e-9) -> list[int]:
    """Indices of one member of each conjugate pair (the upper one) and of every real value."""
    keep: list[int] = []
    for i, v in enumerate(values):
        if v.imag < -tol * max(1.0, abs(v)):
            continue
        keep.append(i)
    return keep


def _check_conjugate_closed(values: np.ndarray, what: str) -> None:
    for v in values:
        if abs(v.imag) > 1e-9 * max(1.0, abs(v)):
            if np.min(np.abs(values - np.conj(v))) > 1e-6 * max(1.0, abs(v)):
                raise DesignError(
                    f"{what} are not closed under conjugation: {_fmt(v)} has no partner "
                    f"{_fmt(np.conj(v))}; real gains need conjugate pairs"
                )


def _complex_list(values: Any, what: str) -> list[complex]:
    """``values`` as finite complex numbers, or :class:`DesignError`."""
    try:
        out = list(np.atleast_1d(np.asarray(values, dtype=complex)).ravel())
    except (TypeError, ValueError) as exc:
        raise DesignError(f"{what} must be complex numbers, got {values!r} ({exc})") from None
    bad = [v for v in out if not np.isfinite(v)]
    if bad:
        raise DesignError(f"{what} must be finite, got {_fmt(bad[0])}")
    return out


def _check_delay(delay: Any) -> float:
    """``delay`` as a finite float >= 0 [s], or :class:`DesignError`."""
    try:
        tau = float(delay)
    except (TypeError, ValueError):
        raise DesignError(f"delay must be a number >= 0 [s], got {delay!r}") from None
    if not np.isfinite(tau) or tau < 0:
        raise DesignError(f"delay must be finite and >= 0 [s], got {delay!r}")
    return tau


def _check_distinct(values: np.ndarray, what: str) -> None:
    for i in range(values.size):
        for j in range(i + 1, values.size):
            if abs(values[i] - values[j]) <= 1e-9 * max(1.0, abs(values[i])):
                raise DesignError(
                    f"{what} contain {_fmt(values[i])} twice; repeated poles cannot be "
                    "assigned by this method, separate them"
                )


@dataclass(frozen=True)
class Design:
    """Feedback gains ``u = F x' + G x`` and how well the design system was solved.

    Attributes
    ----------
    F, G : ndarray, shape (m, n)
        Real gain matrices.
    method : str
        ``"full"`` or ``"partial"``.
    domain : str
        ``"continuous"`` or ``"sampled"``.
    targets : ndarray
        Assigned closed-loop poles (continuous ``mu``; for a sampled design the
        discrete ones are ``exp(mu Ts)``).
    moved : ndarray
        Open-loop poles replaced by the targets (partial only; full: all).
    kept : ndarray
        Open-loop poles kept by the no-spillover rows (partial only).
    delay : float
        Input delay the design accounts for (0: delay-free design).
    Ts : float or None
        Sample time of a sampled design.
    condition_number : float
        2-norm condition number of the real linear system solved.
    solve_residual : float
        Relative residual ``||A z - b|| / ||b||`` of that system.
    target_residuals : ndarray
        For each target, the smallest singular value of the closed-loop
        characteristic matrix ``I - (G + mu F) H(mu) B e^{-mu tau}`` (or its
        sampled form): zero when the target is exactly a closed-loop pole.
    """

    F: np.ndarray
    G: np.ndarray
    method: str
    domain: str
    targets: np.ndarray
    moved: np.ndarray
    kept: np.ndarray
    delay: float = 0.0
    Ts: float | None = None
    condition_number: float = float("nan")
    solve_residual: float = float("nan")
    target_residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def discrete_targets(self) -> np.ndarray | None:
        """``exp(mu Ts)`` of a sampled design, else None."""
        return None if self.Ts is None else np.exp(self.targets * self.Ts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (complex numbers as ``[re, im]``)."""

        def cl(a: np.ndarray) -> list[list[float]]:
            return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(a).ravel()]

        out: dict[str, Any] = {
            "method": self.method,
            "domain": self.domain,
            "F": self.F.tolist(),
            "G": self.G.tolist(),
            "targets": cl(self.targets),
            "moved": cl(self.moved),
            "kept": cl(self.kept),
            "delay": self.delay,
            "condition_number": self.condition_number,
            "solve_residual": self.solve_residual,
            "target_residuals": [float(r) for r in self.target_residuals],
        }
        if self.Ts is not None:
            out["Ts"] = self.Ts
            out["discrete_targets"] = cl(self.discrete_targets)
        return out


def _alpha_for(alpha: Any, count: int, m: int, what: str) -> np.ndarray:
    """Alpha vectors (count, m) for the given targets; default all ones."""
    if alpha is None:
        return np.ones((count, m), dtype=complex)
    a = numeric(alpha, "alpha", DesignError, complex)
    if a.ndim == 1:
        a = np.broadcast_to(a, (count, a.size)) if count else a.reshape(0, a.size)
    if a.shape != (count, m):
        raise DesignError(
            f"alpha must give one vector of length m={m} per {what} ({count} of them), "
            f"got shape {a.shape}"
        )
    if np.any(np.all(np.abs(a) == 0, axis=1)):
        raise DesignError("an alpha vector is zero; each must have a non-zero entry")
    return np.array(a)


def _assign_rows(w: np.ndarray, mu: complex, n: int, m: int) -> np.ndarray:
    """Rows of ``(G + mu F) w`` in the unknown ``[rows of G, rows of F]``: (m, 2mn)."""
    rows = np.zeros((m, 2 * m * n), dtype=complex)
    for i in range(m):
        rows[i, i * n : (i + 1) * n] = w
        rows[i, m * n + i * n : m * n + (i + 1) * n] = mu * w
    return rows


def _sampled_rows(wx: np.ndarray, wv: np.ndarray, n: int, m: int) -> np.ndarray:
    """Rows of ``G wx + F wv`` in the unknown ``[rows of G, rows of F]``: (m, 2mn)."""
    rows = np.zeros((m, 2 * m * n), dtype=complex)
    for i in range(m):
        rows[i, i * n : (i + 1) * n] = wx
        rows[i, m * n + i * n : m * n + (i + 1) * n] = wv
    return rows


def _solve_real(
    blocks: list[tuple[complex, np.ndarray, np.ndarray, str]], n: int, m: int
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Solve the stacked equations; each block is (pole, rows, rhs, label) of one half-set pole."""
    A_rows: list[np.ndarray] = []
    b_rows: list[np.ndarray] = []
    for pole, rows, rhs, _ in blocks:
        if abs(pole.imag) > 1e-9 * max(1.0, abs(pole)):
            A_rows += [rows.real, rows.imag]
            b_rows += [rhs.real, rhs.imag]
        else:
            A_rows.append(rows.real)
            b_rows.append(rhs.real)
    A = np.vstack(A_rows)
    b = np.concatenate(b_rows)
    N = 2 * m * n
    if A.shape != (N, N):
        raise DesignError(
            f"the design gives {A.shape[0]} real equations for {N} unknowns; "
            "check that every open-loop pole is either moved or kept"
        )
    cond = float(np.linalg.cond(A))
    if not np.isfinite(cond) or cond > MAX_CONDITION:
        raise DesignError(_singular_message(blocks, A, cond))
    z = np.linalg.solve(A, b)
    res = float(np.linalg.norm(A @ z - b) / max(np.linalg.norm(b), 1e-300))
    G = z[: m * n].reshape(m, n)
    F = z[m * n :].reshape(m, n)
    return F, G, cond, res


def _singular_message(
    blocks: list[tuple[complex, np.ndarray, np.ndarray, str]], A: np.ndarray, cond: float
) -> str:
    """Name the pole whose equations carry most of the dependency among the rows of A."""
    u = np.linalg.svd(A)[0][:, -1]  # left singular vector of the smallest singular value
    weights: list[float] = []
    start = 0
    for pole, rows, _, _ in blocks:
        count = rows.shape[0] * (2 if abs(pole.imag) > 1e-9 * max(1.0, abs(pole)) else 1)
        weights.append(float(np.sum(u[start : start + count] ** 2)))
        start += count
    pole, _, _, label = blocks[int(np.argmax(weights))]
    return (
        f"the design system is singular (condition number {cond:.3g}); the {label} "
        f"{_fmt(pole)} is the problem: its mode is uncontrollable from B, or it collides "
        "with another target or open-loop pole; choose other targets or actuators"
    )


def _uncontrollable(model: ReceptanceModel, eig: Eigen, k: int) -> bool:
    """True when open-loop mode k is not excited by B (left eigenvector orthogonal to B)."""
    y = eig.left[:, k]
    if not np.all(np.isfinite(y)):
        return False
    return bool(np.linalg.norm(y @ model.B) <= 1e-10 * np.linalg.norm(model.B) * np.linalg.norm(y))


def _target_residual(
    model: ReceptanceModel, F: np.ndarray, G: np.ndarray, mu: complex, delay: float
) -> float:
    HB = _input_receptance(model, mu)
    T = np.eye(model.m) - (G + mu * F) @ HB * np.exp(-mu * delay)
    return float(np.linalg.svd(T, compute_uv=False)[-1])


def _sampled_target_residual(
    model: Any, F: np.ndarray, G: np.ndarray, z: complex, Ts: float
) -> float:
    HzB, HdzB = model.sampled_receptance_input(z, Ts)
    T = np.eye(model.m) - G @ HzB - F @ HdzB
    return float(np.linalg.svd(T, compute_uv=False)[-1])


def _with_conjugates(
    values: Sequence[Any], alphas: np.ndarray, *, skip_given_conjugates: bool = False
) -> tuple[list[complex], list[np.ndarray]]:
    """Each target followed by its conjugate (with the conjugate alpha vector).

    With ``skip_given_conjugates`` a complex value that is the conjugate of an earlier one
    (given explicitly) is skipped; a real value given twice raises ``DesignError``.
    """
    targets: list[complex] = []
    out_alpha: list[np.ndarray] = []
    for mu, a in zip(values, alphas, strict=True):
        mu = complex(mu)
        is_complex = abs(mu.imag) > 1e-9 * max(1.0, abs(mu))
        if skip_given_conjugates and any(
            abs(mu - t) <= 1e-9 * max(1.0, abs(mu)) for t in targets
        ):
            if is_complex:
                continue  # the conjugate of an earlier target, given explicitly
            raise DesignError(f"the poles contain {_fmt(mu)} twice; separate them")
        targets.append(mu)
        out_alpha.append(a)
        if is_complex:
            targets.append(mu.conjugate())
            out_alpha.append(np.conj(a))
    return targets, out_alpha


def _resolve_moved(eig: Eigen, move: Sequence[Any]) -> list[int]:
    idx: list[int] = []
    for value in np.atleast_1d(np.asarray(move, dtype=complex)):
        try:
            k = eig.index_of(complex(value))
        except ModelError as exc:
            raise DesignError(f"cannot move {_fmt(value)}: {exc}") from None
        if k not in idx:
            idx.append(k)
        lam = eig.values[k]
        if abs(lam.imag) > 1e-9 * max(1.0, abs(lam)):
            partner = int(np.argmin(np.abs(eig.values - np.conj(lam))))
            if partner not in idx:
                idx.append(partner)
    return idx


def partial_assignment(
    model: ReceptanceModel,
    move: Sequence[Any],
    to: Sequence[Any],
    *,
    alpha: Any = None,
    delay: float = 0.0,
    domain: str = "continuous",
    Ts: float | None = None,
) -> Design:
    """Partial pole assignment with no spillover (eqs. 2.14-2.32, 2.64-2.65).

    Parameters
    ----------
    model : ReceptanceModel
        Receptances and open-loop eigenpairs (right eigenvectors of the kept modes).
    move : sequence of complex
        Open-loop poles to move; one member of a conjugate pair moves both.
    to : sequence of complex
        Their targets, in the same order; a complex target brings its conjugate.
    alpha : array_like, optional
        Multi-input: one vector of length m per entry of ``to`` (eq. 2.31;
        the conjugate target uses the conjugate vector). Default all ones.
    delay : float
        Input delay accounted for in the design (reference [32]); the kept rows
        do not change with the delay (ERRATA E25). 0 for the delay-free design.
    domain : {"continuous", "sampled"}
        ``"sampled"``: the ZOH design of eqs. (2.64)-(2.65) at sample time ``Ts``,
        evaluated at ``z = exp(mu Ts)`` (ERRATA E17). Needs a model with
        ``sampled_receptance_input(z, Ts)`` (a :class:`SecondOrderSystem`).
    Ts : float, optional
        Sample time of a sampled design [s].

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        Targets not closed under conjugation or repeated, a target at an open-loop
        pole, an uncontrollable moved mode, a singular or badly conditioned system.
    """
    model = as_model(model, "model")
    eig = model.eig()
    n, m = model.n, model.m
    delay = _check_delay(delay)
    move_list = _complex_list(move, "move")
    to_list = _complex_list(to, "to")
    if len(move_list) != len(to_list):
        raise DesignError(
            f"move has {len(move_list)} poles but to has {len(to_list)}; give one target per pole"
        )
    if not move_list:
        raise DesignError("nothing to move: give at least one open-loop pole in move")
    alphas = _alpha_for(alpha, len(to_list), m, "target in to")
    moved_idx = _resolve_moved(eig, move_list)
    targets, target_alpha = _with_conjugates(to_list, alphas)
    targets_arr = np.asarray(targets)
    _check_distinct(targets_arr, "the targets")
    _check_conjugate_closed(targets_arr, "the targets")
    if len(targets) != len(moved_idx):
        raise DesignError(
            f"{len(moved_idx)} open-loop poles are moved (conjugates included) but there are "
            f"{len(targets)} targets; a real pole needs a real target, a complex pair a "
            "complex target"
        )
    kept_idx = [k for k in range(eig.values.size) if k not in moved_idx]
    for mu in targets_arr:
        d = np.abs(eig.values - mu)
        if d.min() <= 1e-9 * max(1.0, abs(mu)):
            raise DesignError(
                f"target {_fmt(mu)} equals the open-loop pole {_fmt(eig.values[d.argmin()])}; "
                "the receptance is singular there, choose another target"
            )
    for k in moved_idx:
        if _uncontrollable(model, eig, k):
            raise DesignError(
                f"the open-loop pole {_fmt(eig.values[k])} is uncontrollable from B "
                "(its left eigenvector is orthogonal to B); it cannot be moved"
            )
    if domain not in ("continuous", "sampled"):
        raise DesignError(f"domain must be 'continuous' or 'sampled', got {domain!r}")
    if domain == "sampled":
        if Ts is None or not np.isfinite(Ts) or Ts <= 0:
            raise DesignError("a sampled design needs a positive sample time Ts")
        if not hasattr(model, "sampled_receptance_input"):
            raise DesignError(
                "a sampled design needs sampled receptances H(z) B, H_d(z) B; "
                "this model does not provide sampled_receptance_input(z, Ts)"
            )
        if delay:
            raise DesignError(
                "the sampled design is delay-free (the discrete FSP handles the delay); "
                "set delay to 0"
            )
    if domain == "continuous" and delay:
        worst = float(np.max(np.abs(targets_arr.real))) * float(delay)
        if worst > 700.0:  # e^{mu tau} beyond the floats: gains would come out 0 or inf
            raise DesignError(
                f"a delay-aware design scales the equations by e^(mu tau), and |Re(mu)| tau = "
                f"{worst:.3g} is beyond the floating-point range (at most 700); use a shorter "
                "delay, targets nearer the imaginary axis, or a predictor instead of a "
                "delay-aware design")
    blocks: list[tuple[complex, np.ndarray, np.ndarray, str]] = []
    for i in _half_set(targets_arr):
        mu = targets_arr[i]
        a = target_alpha[i]
        if domain == "continuous":
            w = _input_receptance(model, mu) @ a
            rows = _assign_rows(w, mu, n, m)
            rhs = a * np.exp(mu * delay)
        else:
            z = np.exp(mu * Ts)
            HzB, HdzB = model.sampled_receptance_input(z, Ts)
            rows = _sampled_rows(HzB @ a, HdzB @ a, n, m)
            rhs = a.astype(complex)
        blocks.append((mu, rows, rhs, "target"))
    kept_vals = eig.values[kept_idx]
    for j in _half_set(kept_vals):
        k = kept_idx[j]
        lam = eig.values[k]
        v = eig.right[:, k]
        blocks.append((lam, _assign_rows(v, lam, n, m), np.zeros(m, dtype=complex), "kept pole"))
    F, G, cond, res = _solve_real(blocks, n, m)
    if domain == "continuous":
        tres = np.array([_target_residual(model, F, G, mu, delay) for mu in targets_arr])
    else:
        tres = np.array(
            [_sampled_target_residual(model, F, G, np.exp(mu * Ts), Ts) for mu in targets_arr]
        )
    return Design(
        F=F,
        G=G,
        method="partial",
        domain=domain,
        targets=targets_arr,
        moved=eig.values[moved_idx],
        kept=kept_vals,
        delay=float(delay),
        Ts=None if domain == "continuous" else float(Ts),
        condition_number=cond,
        solve_residual=res,
        target_residuals=tres,
    )


def full_assignment(
    model: ReceptanceModel,
    poles: Sequence[Any],
    *,
    alpha: Any = None,
    delay: float = 0.0,
) -> Design:
    """Assign all ``2n`` closed-loop poles (eqs. 2.11-2.13, multi-input with eq. 2.31).

    Parameters
    ----------
    model : ReceptanceModel
    poles : sequence of complex
        The 2n targets; a complex value without its conjugate brings it.
    alpha : array_like, optional
        Multi-input: one vector of length m per given target (eq. 2.31; the closed-loop
        eigenvector is ``H(mu) B alpha``, and the conjugate target uses the conjugate
        vector); each target then gives m equations, 2mn in all. Default all ones.
    delay : float
        Input delay: the targets are then roots of the delayed characteristic
        equation (which has infinitely many other roots; check them with
        :func:`delayed_loop_roots`).

    Returns
    -------
    Design
    """
    model = as_model(model, "model")
    n, m = model.n, model.m
    delay = _check_delay(delay)
    given = _complex_list(poles, "poles")
    if alpha is not None:
        a_given = _alpha_for(alpha, len(given), m, "pole")
    else:
        a_given = np.ones((len(given), m), dtype=complex)
    targets, alphas = _with_conjugates(given, a_given, skip_given_conjugates=True)
    targets_arr = np.asarray(targets)
    if targets_arr.size != 2 * n:
        raise DesignError(
            f"full assignment needs 2n = {2 * n} poles (conjugates included), got "
            f"{targets_arr.size}"
        )
    _check_distinct(targets_arr, "the poles")
    blocks = []
    for i in _half_set(targets_arr):
        mu = targets_arr[i]
        a = alphas[i]
        w = _input_receptance(model, mu) @ a
        blocks.append((mu, _assign_rows(w, mu, n, m), a * np.exp(mu * delay), "target"))
    F, G, cond, res = _solve_real(blocks, n, m)
    tres = np.array([_target_residual(model, F, G, mu, delay) for mu in targets_arr])
    try:
        moved = model.eig().values
    except (DesignError, ModelError):
        moved = np.zeros(0, dtype=complex)
    return Design(
        F=F,
        G=G,
        method="full",
        domain="continuous",
        targets=targets_arr,
        moved=moved,
        kept=np.zeros(0, dtype=complex),
        delay=float(delay),
        condition_number=cond,
        solve_residual=res,
        target_residuals=tres,
    )
