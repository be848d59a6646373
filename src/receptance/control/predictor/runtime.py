"""The runtime predictors: discrete-time state machines over a leading batch axis.

The :class:`Predictor` protocol; :class:`NoPredictor`, :class:`ContinuousFSP`
(eqs. 2.46-2.49 realised at a base step ``h``) and :class:`DiscreteFSP` (eqs. 2.51-2.62 in
the stable form 2.58), with their realised matrices (:class:`ContinuousFSPMatrices`,
:class:`DiscreteFSPMatrices`) and :func:`is_internally_stable`. Each also has ``state()`` /
``load_state(state)`` (the runtime state between calls, a dict of arrays, keys in each
``state`` docstring), ``runtime_parameters()`` (the constants the compiled kernel packs)
and a class attribute ``kernel_kind`` (how :mod:`receptance.control.compiled` packs it;
a subclass declares its own or runs in numpy).

Sign convention: ``v = F x_f' + G x_f`` (closed loop ``M s^2 + (C - B F) s +
(K - B G)``), ``xi = [x; x']``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.linalg as sla

from receptance.control.predictor.filters import (
    _WHOLE_RTOL,
    ContinuousFilter,
    DiscreteFilter,
    _fmt_complex,
    delay_steps,
)
from receptance.errors import DesignError, SimulationError, check_memory
from receptance.models.lti import DiscreteStateSpace, discretize
from receptance.models.system import SecondOrderSystem

__all__ = [
    "ContinuousFSP",
    "ContinuousFSPMatrices",
    "DiscreteFSP",
    "DiscreteFSPMatrices",
    "InternalStability",
    "NoPredictor",
    "Predictor",
    "is_internally_stable",
]


@runtime_checkable
class Predictor(Protocol):
    """What the controller calls every ``dt``: ``predict`` then ``update``."""

    dt: float
    n: int
    m: int

    def reset(self, batch: int = 1) -> None:
        """Zero the internal state for ``batch`` scenarios."""
        ...

    def predict(self, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x, xdot: (batch, n) measured now; returns x_f, xdot_f (batch, n) for this instant."""
        ...

    def update(self, v: np.ndarray) -> None:
        """v: (batch, m), the virtual control applied (held) over the next dt."""
        ...


@dataclass(frozen=True)
class InternalStability:
    """Result of :func:`is_internally_stable`; truthy when stable.

    Attributes
    ----------
    stable : bool
        All realised poles strictly inside the unit circle (by ``margin``).
    spectral_radius : float
        ``max |pole|`` of the realised discrete-time predictor.
    poles : ndarray of complex
        The realised poles.
    """

    stable: bool
    spectral_radius: float
    poles: np.ndarray

    def __bool__(self) -> bool:
        return self.stable


def is_internally_stable(predictor: Any, margin: float = 0.0) -> InternalStability:
    """Check that every pole of the realised predictor lies strictly inside the unit circle.

    The runtime predictors are discrete-time realisations, so the test is
    ``max |pole| < 1 - margin`` (for :class:`ContinuousFSP` the poles are
    ``e^{lambda h}`` of the continuous ones: left half plane maps inside).

    Parameters
    ----------
    predictor : NoPredictor, ContinuousFSP or DiscreteFSP
        Anything with a ``poles()`` method.
    margin : float
        Required distance from the unit circle.

    Returns
    -------
    InternalStability
    """
    poles = np.asarray(predictor.poles(), dtype=complex)
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    return InternalStability(stable=rho < 1 - margin, spectral_radius=rho, poles=poles)


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only float copy."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_keys(state: dict[str, Any], keys: tuple[str, ...], owner: str) -> None:
    """Raise unless ``state`` has exactly ``keys``."""
    if set(state) != set(keys):
        raise SimulationError(
            f"{owner}.load_state needs the keys {sorted(keys)}; missing "
            f"{sorted(set(keys) - set(state))}, unknown {sorted(set(state) - set(keys))}"
        )


def _as_batch(a: np.ndarray, batch: int, width: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != (batch, width):
        raise SimulationError(
            f"{name} has shape {a.shape}, expected (batch, {width}) = ({batch}, {width}); "
            "call reset(batch) to change the batch"
        )
    return a


class NoPredictor:
    """Pass-through: ``x_f = x``, ``xdot_f = xdot`` (no delay compensation).

    Parameters
    ----------
    n, m : int
        Degrees of freedom and inputs.
    dt : float
        Call period [s].
    """

    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`).
    kernel_kind = "none"

    def __init__(self, n: int, m: int, dt: float) -> None:
        self.n = int(n)
        self.m = int(m)
        if not np.isfinite(dt) or dt <= 0:
            raise SimulationError(f"dt must be a positive period [s], got {dt}")
        self.dt = float(dt)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        """Set the batch size (no state)."""
        self._batch = int(batch)

    def predict(self, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return copies of ``x`` and ``xdot``."""
        x = _as_batch(x, self._batch, self.n, "x")
        xdot = _as_batch(xdot, self._batch, self.n, "xdot")
        return x.copy(), xdot.copy()

    def update(self, v: np.ndarray) -> None:
        """Check the shape of ``v``; nothing to store."""
        _as_batch(v, self._batch, self.m, "v")

    def poles(self) -> np.ndarray:
        """No state: an empty array."""
        return np.zeros(0, dtype=complex)

    def runtime_parameters(self) -> None:
        """No constants: ``None``."""
        return None

    def state(self) -> dict[str, np.ndarray]:
        """No runtime state: an empty dict."""
        return {}

    def load_state(self, state: dict[str, Any]) -> None:
        """Take the empty :meth:`state` (anything else is an error)."""
        _check_keys(state, (), type(self).__name__)


@dataclass(frozen=True, eq=False)
class ContinuousFSPMatrices:
    """The runtime matrices of a :class:`ContinuousFSP` (:meth:`ContinuousFSP.runtime_matrices`).

    Attributes
    ----------
    Ad, Bd : ndarray, shapes (2n, 2n) and (2n, m)
        Exact ZOH of the perturbed model at ``h``: ``xi_hat[k+1] = Ad xi_hat[k] + Bd v[k]``.
    d : int
        Delay-line length in steps (``tau / h``).
    phi : DiscreteStateSpace or None
        The discretised filter, applied to the ``2n`` channels of ``e`` (``I ⊗ phi``);
        ``None`` for the plain Smith predictor (``phi = 1``).
    phi_siso : DiscreteStateSpace or None
        The single-channel filter ``phi`` repeats (``phi = I_2n ⊗ phi_siso``).
    state_offset : ndarray or None, shape of ``phi.B``
        First-order hold: at the first :meth:`ContinuousFSP.predict` after a reset the
        filter state starts at ``-state_offset @ e`` (zero continuous state); ``None``
        for a zero-order hold or no filter.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    d: int
    phi: DiscreteStateSpace | None
    phi_siso: DiscreteStateSpace | None
    state_offset: np.ndarray | None


@dataclass(frozen=True, eq=False)
class DiscreteFSPMatrices:
    """A :class:`DiscreteFSP` as one LTI block (:meth:`DiscreteFSP.runtime_parameters`).

    ``z[k+1] = A z[k] + B [v[k]; xi[k]]``, ``xi_hat[k] = C z[k] + D [v[k]; xi[k]]`` with
    ``D[:, :m] = 0`` (no feedthrough of ``v``); ``z`` is :meth:`DiscreteFSP.join_state` of
    the predictor's state.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes ``(N, N)``, ``(N, m + 2n)``, ``(2n, N)``, ``(2n, m + 2n)``, read-only.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


class ContinuousFSP:
    """Continuous-time filtered Smith predictor (eqs. 2.46-2.49) realised at step ``h``.

    ``x_f = x_hat + phi * (x - x_hat(t - tau))`` with the perturbed model
    ``H_delta`` (eq. 2.43): ``xi_hat' = A_delta xi_hat + B_delta v``. Realisation at
    step ``h`` (call :meth:`predict`/:meth:`update` every ``h``, ``v`` held over it):

    - ``xi_hat[k+1] = Ad xi_hat[k] + Bd v[k]`` -- exact ZOH of ``(A_delta, B)``
      (``v`` is piecewise constant);
    - a delay line of ``d = tau / h`` steps gives ``xi_hat[k - d]``;
    - ``e[k] = xi[k] - xi_hat[k - d]`` (displacement and velocity) passes through
      ``phi`` discretised at ``h`` (``hold="zoh"``: ``e`` taken as held over each
      step, the default; ``"foh"``: linear between samples, more accurate; the
      filter starts from zero state at the first call after :meth:`reset`);
    - ``xi_f[k] = xi_hat[k] + (phi e)[k]``.

    With a perfect model and no disturbance ``e = 0`` exactly, so ``xi_f`` is the
    delay-free model response at every ``h``; the filtering of a nonzero ``e`` is
    exact only as ``h -> 0`` (O(h) for ZOH, O(h^2) for FOH).

    Parameters
    ----------
    model : SecondOrderSystem
        Nominal model (``M``, ``C``, ``K``, ``B``).
    delay : float
        Nominal input delay ``tau`` [s], a whole multiple of ``h``.
    filt : ContinuousFilter or None
        The filter; ``None`` gives the plain Smith predictor (``phi = 1``).
    delta : float
        Added damping ``delta >= 0`` of ``H_delta = (M s^2 + (delta I + C) s + K)^-1``.
    h : float
        Base step [s].
    hold : {"zoh", "foh"}
        How ``phi`` is discretised.
    """

    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`).
    kernel_kind = "continuous_fsp"

    def __init__(
        self,
        model: SecondOrderSystem,
        delay: float,
        filt: ContinuousFilter | None,
        delta: float,
        h: float,
        *,
        hold: str = "zoh",
    ) -> None:
        if not np.isfinite(h) or h <= 0:
            raise SimulationError(f"h must be a positive step [s], got {h}")
        d = delay_steps(delay, h, "delay", "h")
        if d < 1:
            raise SimulationError("delay must be > 0 for a Smith predictor; use NoPredictor")
        if not np.isfinite(delta) or delta < 0:
            raise DesignError(f"delta must be finite and >= 0, got {delta}")
        if filt is not None:
            if not isinstance(filt, ContinuousFilter):
                raise DesignError(
                    f"ContinuousFSP needs a ContinuousFilter (design_continuous_filter), "
                    f"got {type(filt).__name__}"
                )
            if abs(filt.tau - delay) > _WHOLE_RTOL * max(delay, 1.0):
                raise DesignError(
                    f"the filter was designed for tau = {filt.tau:g} s but the predictor "
                    f"delay is {delay:g} s; redesign the filter for this delay"
                )
        self.model = model
        self.delay = float(delay)
        self.filt = filt
        self.delta = float(delta)
        self.dt = float(h)
        self.h = self.dt
        self.hold = hold
        self.n = model.n
        self.m = model.m
        self.d = d
        pert = model.with_changes(delta=self.delta) if self.delta else model
        zoh = pert.zoh(self.dt)
        self._Ad = np.array(zoh.Ad)
        self._Bd = np.array(zoh.Bd)
        self._Adt = np.ascontiguousarray(self._Ad.T)
        self._Bdt = np.ascontiguousarray(self._Bd.T)
        N = 2 * self.n
        self._phi_siso: DiscreteStateSpace | None = None
        if filt is None:
            self._phi: DiscreteStateSpace | None = None
        else:
            if hold not in ("zoh", "foh"):
                raise SimulationError(f"hold must be 'zoh' or 'foh', got {hold!r}")
            self._phi_siso = discretize(*filt.ss(), self.dt, hold)
            self._phi = self._phi_siso.repeat(N)
        self.reset(1)

    def runtime_matrices(self) -> ContinuousFSPMatrices:
        """The matrices :meth:`predict` and :meth:`update` run with (read-only copies).

        Returns
        -------
        ContinuousFSPMatrices
            ZOH model ``Ad``, ``Bd``, delay steps ``d``, the filter (all channels and one
            channel) and the first-order-hold start data ``state_offset``.
        """
        def ro(a: np.ndarray) -> np.ndarray:
            a = np.array(a, dtype=float)
            a.setflags(write=False)
            return a

        phi = self._phi
        off = None if phi is None or phi.state_offset is None else ro(phi.state_offset)
        return ContinuousFSPMatrices(ro(self._Ad), ro(self._Bd), int(self.d), phi,
                                     self._phi_siso, off)

    def reset(self, batch: int = 1) -> None:
        """Zero the model state, the delay line and the filter state."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        N = 2 * self.n
        self._batch = batch
        self._xhat = np.zeros((batch, N))
        self._xhat_next = np.zeros((batch, N))
        self._xi = np.zeros((batch, N))
        self._e = np.zeros((batch, N))
        # delay line of the model state: a ring of d slots, slot _line_pos is xi_hat[k-d]
        check_memory(8.0 * self.d * batch * N, f"the predictor's delay line of {self.d} steps "
                     f"x {batch} scenario(s)", "shorten the delay or lengthen the step",
                     SimulationError)
        self._line = np.zeros((self.d, batch, N))
        self._line_pos = 0
        if self._phi is not None:
            self._phi.reset(batch)
        self._ready = False
        self._first = True

    @property
    def model_state(self) -> np.ndarray:
        """``xi_hat[k]``, the delay-free model state, shape ``(batch, 2n)`` (read-only)."""
        v = self._xhat.view()
        v.setflags(write=False)
        return v

    def predict(self, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filtered prediction ``(x_f, xdot_f)`` from the measurement at this instant."""
        n = self.n
        xi = self._xi
        xi[:, :n] = _as_batch(x, self._batch, n, "x")
        xi[:, n:] = _as_batch(xdot, self._batch, n, "xdot")
        np.subtract(xi, self._line[self._line_pos], out=self._e)
        if self._first and self._phi is not None and self._phi.state_offset is not None:
            self._phi.start(self._e)  # FOH: the filter starts from zero continuous state
        self._first = False
        corr = self._e.copy() if self._phi is None else self._phi.output(self._e)
        corr += self._xhat
        self._ready = True
        return corr[:, :n], corr[:, n:]

    def update(self, v: np.ndarray) -> None:
        """Advance by ``h`` with ``v`` held; call after :meth:`predict`."""
        if not self._ready:
            raise SimulationError("call predict(x, xdot) before update(v) at each step")
        v = _as_batch(v, self._batch, self.m, "v")
        if self._phi is not None:
            self._phi.advance(self._e)
        self._line[self._line_pos] = self._xhat
        self._line_pos = (self._line_pos + 1) % self.d
        np.matmul(self._xhat, self._Adt, out=self._xhat_next)
        self._xhat_next += v @ self._Bdt
        self._xhat, self._xhat_next = self._xhat_next, self._xhat
        self._ready = False

    def internal_state(self) -> dict[str, np.ndarray]:
        """Copies of every internal state, each of shape ``(batch, ...)``.

        Keys: ``"model"`` (``xi_hat[k]``), ``"delay_line"`` (``(batch, d, 2n)``, oldest
        first), ``"phi"`` (filter states; empty for ``phi = 1``).
        """
        order = (np.arange(self.d) + self._line_pos) % self.d
        return {
            "model": self._xhat.copy(),
            "delay_line": np.moveaxis(self._line[order], 0, 1).copy(),
            "phi": np.zeros((self._batch, 0)) if self._phi is None else np.array(self._phi.state),
        }

    def set_internal_state(self, state: dict[str, Any], *, started: bool = True) -> None:
        """Load a state of :meth:`internal_state` (same keys and shapes), e.g. a compiled run's.

        ``started``: :meth:`predict` was called since the last reset (a first-order-hold
        filter is started from the first measurement only).
        """
        N = 2 * self.n
        model = np.array(state["model"], dtype=float)
        line = np.array(state["delay_line"], dtype=float)
        if model.shape != (self._batch, N) or line.shape != (self._batch, self.d, N):
            raise SimulationError(
                f"state shapes {model.shape}, {line.shape}; expected ({self._batch}, {N}) "
                f"and ({self._batch}, {self.d}, {N}) (call reset(batch) first)")
        self._xhat = model
        self._xhat_next = np.zeros_like(model)
        self._line = np.ascontiguousarray(np.moveaxis(line, 1, 0))
        self._line_pos = 0
        if self._phi is not None:
            self._phi.reset(self._batch, np.asarray(state["phi"], dtype=float))
        self._first = not started
        self._ready = False

    def runtime_parameters(self) -> ContinuousFSPMatrices:
        """The constants of the runtime (the state protocol's name for :meth:`runtime_matrices`)."""
        return self.runtime_matrices()

    def state(self) -> dict[str, np.ndarray]:
        """The runtime state between calls, copies; :meth:`load_state` takes it back.

        Returns
        -------
        dict of str to ndarray
            The keys of :meth:`internal_state` (``"model"`` (batch, 2n), ``"delay_line"``
            (batch, d, 2n) oldest first, ``"phi"`` (batch, filter states)) and
            ``"started"``: whether :meth:`predict` ran since the reset, bool of shape ().
        """
        return {**self.internal_state(), "started": np.array(not self._first)}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch).

        Raises
        ------
        SimulationError
            If a key is missing or extra, or a shape is not that of the batch.
        """
        _check_keys(state, ("model", "delay_line", "phi", "started"), type(self).__name__)
        nz = 0 if self._phi is None else self._phi.n_states
        phi = np.asarray(state["phi"], dtype=float)
        if phi.shape != (self._batch, nz):
            raise SimulationError(f"phi has shape {phi.shape}, expected ({self._batch}, {nz}) "
                                  "(call reset(batch) first)")
        self.set_internal_state(state, started=bool(state["started"]))

    def poles(self) -> np.ndarray:
        """Realised discrete poles: ``eig(Ad)``, ``d * 2n`` zeros (delay line), filter poles."""
        parts = [np.linalg.eigvals(self._Ad).astype(complex), np.zeros(self.d * 2 * self.n)]
        if self._phi is not None:
            parts.append(self._phi.poles())
        return np.concatenate(parts)


class DiscreteFSP:
    """Discrete-time filtered Smith predictor in the stable form (2.58).

    ``xi_hat(z) = phi_s(z) S(z) Bd v(z) + phi(z) xi(z)``, where ``(z I - Ad)^-1 Bd =
    S(z) / beta(z)`` is the ZOH model of ``xi = [x; x']`` (``H(z) B`` over ``H_d(z) B``,
    eqs. 2.52, 2.60) and the roots of ``beta`` are the poles the filter cancels; this
    is ``[1 - z^-l phi(z)] (z I - Ad)^-1 Bd v + phi(z) xi`` (eq. 2.55) with the
    cancellation done exactly, so no internal signal diverges for an unstable plant.

    Realisation:

    1. ``Ad = V diag(A_u, A_s) V^-1`` (ordered real Schur form + Sylvester
       equation): ``A_u`` holds the cancelled poles, ``A_s`` the others, which must
       lie strictly inside the unit circle.
    2. Cancelled modes. As ``p^-l phi(p) = 1`` at every eigenvalue of ``A_u``,
       ``phi(A_u) = A_u^l`` and ``[1 - z^-l phi(z)] (z I - A_u)^-1 =
       sum_{i<l} z^-(i+1) A_u^i - z^-l Phi_1(z)``, where ``Phi_1(z) = [phi(z) I -
       phi(A_u)] (z I - A_u)^-1`` is stable (poles at ``a`` only). The first term is
       an FIR over the last ``l`` inputs; ``Phi_1`` is the filter ``phi`` run on the
       modal coordinates, decoupled from ``A_u`` by a Sylvester equation
       ``Pi A_u - (I (x) A_phi) Pi = I (x) b_phi``. This is the finite-spectrum form
       of the unstable predictor; the unstable modes themselves are never
       integrated.
    3. Remaining modes: ``V_s (z I - A_s)^-1 W_s Bd`` driven by ``v - z^-l phi(z) v``.
    4. ``phi(z)`` on each measured ``xi`` channel (biproper, uses ``xi[k]``).

    ``phi`` is realised in chain form (:meth:`DiscreteFilter.ss`). The state is a
    ring buffer of the last ``l`` values of ``v`` plus the filter and modal states.
    :meth:`state_space` gives the whole predictor as one
    :class:`~receptance.models.lti.DiscreteStateSpace` (inputs ``[v; xi]``, output
    ``xi_hat``) for analysis.

    Parameters
    ----------
    model : SecondOrderSystem
        Nominal model; its ``zoh(Ts)`` is the prediction model.
    delay : float
        Nominal delay [s], ``l = delay / Ts`` whole and equal to ``filt.delay_steps``.
    filt : DiscreteFilter
        From :func:`design_discrete_filter` with the model's poles to cancel.
    Ts : float
        Sample time [s].
    """

    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`):
    #: as the one LTI block of :meth:`runtime_parameters`.
    kernel_kind = "lti"

    def __init__(
        self, model: SecondOrderSystem, delay: float, filt: DiscreteFilter, Ts: float
    ) -> None:
        if not isinstance(filt, DiscreteFilter):
            raise DesignError(
                "DiscreteFSP needs a DiscreteFilter (design_discrete_filter), got "
                f"{type(filt).__name__}"
            )
        l = delay_steps(delay, Ts, "delay", "Ts")
        if l != filt.delay_steps:
            raise DesignError(
                f"the filter was designed for l = {filt.delay_steps} steps but delay/Ts = {l}; "
                "redesign the filter with delay_steps = delay / Ts"
            )
        if filt.Ts is not None and abs(filt.Ts - Ts) > 1e-12 * Ts:
            raise DesignError(f"the filter was designed for Ts = {filt.Ts} s, not {Ts} s")
        self.model = model
        self.delay = float(delay)
        self.filt = filt
        self.dt = float(Ts)
        self.Ts = self.dt
        self.n = model.n
        self.m = model.m
        self.l = l
        check_memory(16.0 * l * model.m * 2 * model.n, f"the predictor's {l} taps (delay / Ts)",
                     "shorten the delay or lengthen Ts", SimulationError)
        zoh = model.zoh(self.dt)
        Ad = np.array(zoh.Ad)
        Bd = np.array(zoh.Bd)
        N2 = 2 * self.n
        m = self.m
        self._split(Ad, filt.poles)
        Aphi, bphi, cphi, dphi = filt.ss()
        # ---- cancelled modes: FIR taps and the decoupled Phi_1 filter
        Au, Vu, Bu = self._Au, self._Vu, self._Wu @ Bd
        L = Au.shape[0]
        if L:
            Al = np.linalg.matrix_power(Au, l)
            phiA = _phi_of_matrix(filt, Au)
            scale = max(1.0, float(np.linalg.norm(Al, 2)))
            self.cancellation_residual = float(np.linalg.norm(phiA - Al, 2) / scale)
            if self.cancellation_residual > 1e-8:
                raise DesignError(
                    "the filter does not cancel the model's poles "
                    f"(relative residual |phi(A_u) - A_u^l| = {self.cancellation_residual:.3g}); "
                    "design it with poles_to_cancel(model, Ts)"
                )
            # taps on the window [v[k-l], ..., v[k-1]]: v[k-1-i] gets V_u A_u^i B_u
            taps = np.empty((l, m, N2))
            P = Bu.copy()
            for i in range(l):
                taps[l - 1 - i] = (Vu @ P).T
                P = Au @ P
            eyeL = np.eye(L)
            Ax = np.kron(eyeL, Aphi)
            Pi = sla.solve_sylvester(-Ax, Au, np.kron(eyeL, bphi))
            self._Ax = Ax
            self._Bx = -Pi @ Bu
            self._Cx = -Vu @ np.kron(eyeL, cphi)
        else:
            self.cancellation_residual = 0.0
            taps = np.zeros((l, m, N2))
            self._Ax = np.zeros((0, 0))
            self._Bx = np.zeros((0, m))
            self._Cx = np.zeros((N2, 0))
        self._taps = np.ascontiguousarray(taps.reshape(l * m, N2))
        Bs = self._Ws @ Bd
        # ---- one "core" block: state [phi(v[k-l]) | Phi_1 | remaining modes | phi(xi)],
        # inputs v[k-l], v[k], xi[k]; the window of past inputs lives in a ring buffer
        Apv, Bpv, Cpv, Dpv = (np.kron(np.eye(m), M_) for M_ in (Aphi, bphi, cphi, dphi))
        Aq, Bq, Cq, Dq = (np.kron(np.eye(N2), M_) for M_ in (Aphi, bphi, cphi, dphi))
        sizes = [Apv.shape[0], self._Ax.shape[0], self._As.shape[0], Aq.shape[0]]
        o = np.concatenate([[0], np.cumsum(sizes)])
        self._slices = {
            "phi_v": slice(o[0], o[1]),
            "phi_1": slice(o[1], o[2]),
            "modal": slice(o[2], o[3]),
            "phi_xi": slice(o[3], o[4]),
        }
        sv, s1, sm, sq = self._slices.values()
        nc = int(o[4])
        Ac = np.zeros((nc, nc))
        Bo = np.zeros((nc, m))  # from v[k-l]
        Bv = np.zeros((nc, m))  # from v[k]
        Bxi = np.zeros((nc, N2))  # from xi[k]
        Cc = np.zeros((N2, nc))
        Ac[sv, sv] = Apv
        Bo[sv] = Bpv
        Ac[s1, s1] = self._Ax
        Bo[s1] = self._Bx
        Ac[sm, sm] = self._As  # driven by v - z^-l phi(z) v
        Ac[sm, sv] = -Bs @ Cpv
        Bo[sm] = -Bs @ Dpv
        Bv[sm] = Bs
        Ac[sq, sq] = Aq
        Bxi[sq] = Bq
        Cc[:, s1] = self._Cx
        Cc[:, sm] = self._Vs
        Cc[:, sq] = Cq
        self._core = (Ac, Bo, Bv, Bxi, Cc, Dq)
        self._Act, self._Bot, self._Bvt, self._Bxit, self._Cct, self._Dxit = (
            np.ascontiguousarray(M_.T) for M_ in self._core
        )
        self.reset(1)

    def _split(self, Ad: np.ndarray, cancel: np.ndarray) -> None:
        """Block-diagonalise ``Ad`` into cancelled (``A_u``) and remaining (``A_s``) modes."""
        eigs = np.linalg.eigvals(Ad)
        tol = 1e-6

        def is_cancelled(z: complex) -> bool:
            return bool(cancel.size and np.min(np.abs(cancel - z)) <= tol * max(1.0, abs(z)))

        matched = np.array([is_cancelled(z) for z in eigs], dtype=bool)
        for p in cancel:
            hits = int(np.sum(np.abs(eigs - p) <= tol * max(1.0, abs(p))))
            if hits != 1:
                near = eigs[np.argmin(np.abs(eigs - p))]
                raise DesignError(
                    f"the filter cancels z = {_fmt_complex(p)}, which is not a (simple) pole of "
                    f"the model sampled at Ts = {self.dt:g} s (nearest {_fmt_complex(near)}); "
                    "design the filter with poles_to_cancel(model, Ts)"
                )
        bad = eigs[~matched & (np.abs(eigs) >= 1 - 1e-9)]
        if bad.size:
            listed = ", ".join(_fmt_complex(z) for z in bad)
            raise DesignError(
                f"the model has poles on or outside the unit circle that the filter does not "
                f"cancel ({listed}); the stable form (2.58) needs all of them cancelled: "
                "design the filter with poles_to_cancel(model, Ts)"
            )
        L = int(np.sum(matched))
        N = Ad.shape[0]
        if L == 0:
            self._Au = np.zeros((0, 0))
            self._As = Ad
            self._Vu = np.zeros((N, 0))
            self._Wu = np.zeros((0, N))
            self._Vs = np.eye(N)
            self._Ws = np.eye(N)
            return
        T, Z, sdim = sla.schur(Ad, output="real", sort=lambda re, im: is_cancelled(re + 1j * im))
        if sdim != L:
            raise DesignError(
                f"could not separate the {L} cancelled poles from the others (got {sdim}); "
                "the model has poles too close to the cancelled ones"
            )
        T11, T12, T22 = T[:L, :L], T[:L, L:], T[L:, L:]
        X = sla.solve_sylvester(T11, -T22, -T12) if N > L else np.zeros((L, 0))
        S = np.eye(N)
        S[:L, L:] = X
        Sinv = np.eye(N)
        Sinv[:L, L:] = -X
        V = Z @ S
        W = Sinv @ Z.T
        self._Au, self._As = T11.copy(), T22.copy()
        self._Vu, self._Vs = V[:, :L].copy(), V[:, L:].copy()
        self._Wu, self._Ws = W[:L].copy(), W[L:].copy()

    # ------------------------------------------------------------------ runtime
    def reset(self, batch: int = 1) -> None:
        """Zero every internal state for ``batch`` scenarios."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        self._batch = batch
        self._vbuf = np.zeros((batch, 2 * self.l, self.m))
        self._pos = 0
        nc = self._Act.shape[0]
        self._c = np.zeros((batch, nc))
        self._cn = np.zeros((batch, nc))
        self._xi = np.zeros((batch, 2 * self.n))
        self._ready = False

    def predict(self, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filtered prediction ``(x_f, xdot_f)`` from the measurement at this instant."""
        n = self.n
        xi = self._xi
        xi[:, :n] = _as_batch(x, self._batch, n, "x")
        xi[:, n:] = _as_batch(xdot, self._batch, n, "xdot")
        y = self._c @ self._Cct
        y += xi @ self._Dxit
        y += self._vbuf[:, self._pos : self._pos + self.l, :].reshape(self._batch, -1) @ self._taps
        self._ready = True
        return y[:, :n], y[:, n:]

    def update(self, v: np.ndarray) -> None:
        """Advance by ``Ts`` with ``v`` held; call after :meth:`predict`."""
        if not self._ready:
            raise SimulationError("call predict(x, xdot) before update(v) at each step")
        v = _as_batch(v, self._batch, self.m, "v")
        v_old = self._vbuf[:, self._pos, :]  # v[k - l]
        cn = self._cn
        np.matmul(self._c, self._Act, out=cn)
        cn += v_old @ self._Bot
        cn += v @ self._Bvt
        cn += self._xi @ self._Bxit
        self._c, self._cn = cn, self._c
        self._vbuf[:, self._pos, :] = v
        self._vbuf[:, self._pos + self.l, :] = v
        self._pos = (self._pos + 1) % self.l
        self._ready = False

    def internal_state(self) -> dict[str, np.ndarray]:
        """Copies of every internal state, each of shape ``(batch, ...)``.

        Keys: ``"v_window"`` (``v[k-l], ..., v[k-1]``), ``"phi_v"`` (``phi`` on the
        delayed input), ``"phi_1"`` (cancelled-mode filter), ``"modal"`` (remaining
        modes), ``"phi_xi"`` (``phi`` on the measurement).
        """
        out = {"v_window": self._vbuf[:, self._pos : self._pos + self.l, :].copy()}
        for k, s in self._slices.items():
            out[k] = self._c[:, s].copy()
        return out

    def split_state(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The :meth:`internal_state` dict of a :meth:`state_space` state ``x`` (batch, N)."""
        x = np.asarray(x, dtype=float)
        nw = self.l * self.m
        out = {"v_window": x[:, :nw].reshape(x.shape[0], self.l, self.m).copy()}
        for k, sl in self._slices.items():
            out[k] = x[:, nw:][:, sl].copy()
        return out

    def join_state(self, state: dict[str, Any]) -> np.ndarray:
        """The :meth:`state_space` state (batch, N) of an :meth:`internal_state` dict.

        The inverse of :meth:`split_state`.
        """
        win = np.asarray(state["v_window"], dtype=float)
        parts = [win.reshape(win.shape[0], self.l * self.m)]
        parts += [np.asarray(state[k], dtype=float) for k in self._slices]
        return np.concatenate(parts, axis=1)

    def set_internal_state(self, state: dict[str, Any]) -> None:
        """Load a state of :meth:`internal_state` (same keys and shapes), e.g. a compiled run's."""
        win = np.array(state["v_window"], dtype=float)
        if win.shape != (self._batch, self.l, self.m):
            raise SimulationError(f"v_window has shape {win.shape}, expected "
                                  f"({self._batch}, {self.l}, {self.m}) (call reset(batch) first)")
        self._vbuf[:, : self.l] = win
        self._vbuf[:, self.l :] = win
        self._pos = 0
        for k, sl in self._slices.items():
            self._c[:, sl] = np.asarray(state[k], dtype=float)
        self._ready = False

    # ------------------------------------------------------------ state protocol
    def runtime_parameters(self) -> DiscreteFSPMatrices:
        """The predictor as one LTI block (read-only copies), for the compiled kernel.

        Returns
        -------
        DiscreteFSPMatrices
            ``A``, ``B``, ``C``, ``D`` of :meth:`state_space` (inputs ``[v; xi]``, no
            feedthrough of ``v``); its state is :meth:`join_state` of :meth:`state`.
        """
        ss = self.state_space()
        A, B, C, D = (_frozen(a) for a in (ss.A, ss.B, ss.C, ss.D))
        return DiscreteFSPMatrices(A, B, C, D)

    def state(self) -> dict[str, np.ndarray]:
        """The runtime state between calls: :meth:`internal_state` (copies).

        Returns
        -------
        dict of str to ndarray
            ``"v_window"`` (batch, l, m), ``"phi_v"``, ``"phi_1"``, ``"modal"``,
            ``"phi_xi"`` (batch, states of each part).
        """
        return self.internal_state()

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch).

        Raises
        ------
        SimulationError
            If a key is missing or extra, or a shape is not that of the batch.
        """
        _check_keys(state, ("v_window", *self._slices), type(self).__name__)
        for k, sl in self._slices.items():
            shape = np.shape(state[k])
            if shape != (self._batch, sl.stop - sl.start):
                raise SimulationError(f"{k} has shape {shape}, expected "
                                      f"({self._batch}, {sl.stop - sl.start})")
        self.set_internal_state(state)

    # ------------------------------------------------------------------ analysis
    def state_space(self) -> DiscreteStateSpace:
        """The predictor as one block: inputs ``[v; xi]``, output ``xi_hat = [x_f; x_f']``.

        The state is ``[v[k-l], ..., v[k-1], core]`` with the core states of
        :meth:`internal_state`; its runtime twin is :meth:`predict`/:meth:`update`.
        """
        m, l = self.m, self.l
        N2 = 2 * self.n
        Ac, Bo, Bv, Bxi, Cc, Dq = self._core
        nw = l * m
        Ntot = nw + Ac.shape[0]
        A = np.zeros((Ntot, Ntot))
        B = np.zeros((Ntot, m + N2))
        C = np.zeros((N2, Ntot))
        D = np.zeros((N2, m + N2))
        eye_m = np.eye(m)
        for j in range(l - 1):
            A[j * m : (j + 1) * m, (j + 1) * m : (j + 2) * m] = eye_m
        B[(l - 1) * m : nw, :m] = eye_m
        A[nw:, nw:] = Ac
        A[nw:, :m] = Bo
        B[nw:, :m] = Bv
        B[nw:, m:] = Bxi
        C[:, :nw] = self._taps.T
        C[:, nw:] = Cc
        D[:, m:] = Dq
        return DiscreteStateSpace(A, B, C, D, self.dt)

    def poles(self) -> np.ndarray:
        """Realised discrete poles (eigenvalues of :meth:`state_space` ``.A``)."""
        return self.state_space().poles()


def _phi_of_matrix(filt: DiscreteFilter, A: np.ndarray) -> np.ndarray:
    """``phi(A) = N(A) (A - a I)^-m`` for a square matrix ``A``."""
    eye = np.eye(A.shape[0])
    Nm = np.zeros_like(A)
    for c in filt.num:
        Nm = Nm @ A + c * eye
    Dm = np.linalg.matrix_power(A - filt.a * eye, filt.order)
    return np.linalg.solve(Dm.T, Nm.T).T
