"""Adaptive break-point estimation: the discrete unknown-input observer and reference [15].

Floor 2. Three runtime blocks, each batched over a leading scenario axis, and one
pure analysis function:

- :class:`UIOEstimator`: the receptance-based discrete unknown-input observer of
  eqs. (4.10)-(4.13) with the gated adaptation laws (4.14)-(4.17), signs as corrected
  in ERRATA E1-E3: ``omega[k-d-1] = Bd^+ (xi[k] - Ad xi[k-1]) - v[k-d-1]`` and, with the
  break points read as non-negative magnitudes,
  ``br[k] = br[k-1] - Kr Ts omega`` when ``v[k-d-1] > 0``,
  ``bl[k] = bl[k-1] + Kl Ts omega`` when ``v[k-d-1] < 0``.
- :class:`Reference15Estimator`: the comparison scheme of reference [15]
  (Tao & Kokotovic's adaptive dead-zone inverse) in the form the dissertation uses: it
  measures the dead-zone output ``ubar`` and integrates ``ubar - v`` with the same gating.
- :class:`SquareWave`: the persistent-excitation signal added to ``v`` (Test case III).
- :func:`small_gain_check`: the Appendix C condition, with the numbers a user can read.

Runtime protocol (each of the three estimators): ``reset(batch)``, the step
(``observe`` / ``push``), ``state()`` / ``load_state(state)`` for the runtime state (a dict
of arrays, keys in each ``state`` docstring), ``runtime_parameters()`` for the constants
(:class:`EstimatorParameters`) and the class attribute ``kernel_kind``, which says how the
compiled kernel (:mod:`receptance.control.compiled`) packs the class. A subclass declares
its own ``kernel_kind`` or runs in numpy (its step may differ).

Conventions: ``xi = [x; x']``; the virtual control ``v`` is what the feedback asks for
(after any excitation is added), the estimates parameterise the dead-zone inverse, and
``ubar`` is the dead-zone output. Break points are magnitudes (``DESIGN.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from receptance.errors import DesignError, SimulationError, check_memory, numeric

__all__ = [
    "BacklashInverse",
    "EstimatorParameters",
    "FixedBreakPoints",
    "Reference15Estimator",
    "SaturationHandling",
    "SmallGainReport",
    "SquareWave",
    "UIOEstimator",
    "small_gain_check",
]


# ---------------------------------------------------------------------------- helpers
def _uio_numpy(xi, xi_prev, vd, PinvT, PAdT, kr, kl, r, l_, omega, ar, al, project, sign,
               used=None, gate=None, side=None):
    """One UIO observation; updates ``r``, ``l_``, ``omega``, ``ar``, ``al`` in place.

    ``used``: the estimates ``(r, l)`` of the instant of ``vd`` (tracking law);
    ``gate``: 1 where the instant of ``vd`` may adapt the break points (0: its command was
    clipped by the saturation handling); ``side``: the values whose sign picks the side
    adapted (default ``vd``; with a backlash inverse the ``w`` the dead-zone inverse acted
    on). The compiled twin of this step is the estimator
    block of :func:`receptance.control.blocks.controller_call`.
    """
    w = xi @ PinvT
    w -= xi_prev @ PAdT
    w -= sign * vd
    omega[...] = w
    np.greater(vd if side is None else side, 0.0, out=ar)
    np.less(vd if side is None else side, 0.0, out=al)
    if gate is not None:
        ar &= gate > 0
        al &= gate > 0
    if used is None:
        r -= kr * (w * ar)
        l_ += kl * (w * al)
    else:  # b <- b + (1 - lambda) (b_meas - b), b_meas = b_used -+ omega
        r -= kr * ((r - used[0] + w) * ar)
        l_ += kl * ((used[1] + w - l_) * al)
    if project:
        np.maximum(r, 0.0, out=r)
        np.maximum(l_, 0.0, out=l_)


def _per_input(value: Any, m: int, name: str, *, positive: bool) -> np.ndarray:
    """A per-input vector (scalar broadcast), or a per-scenario (batch, m) array."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be numeric, got {value!r}") from None
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape[-1] != m or a.ndim > 2:
        raise DesignError(
            f"{name} must have one value per input (m = {m}) or shape (batch, {m}); "
            f"got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{name} contains NaN or inf; give finite values")
    if positive and np.any(a <= 0):
        raise DesignError(
            f"{name} must be > 0 (an adaptation gain), got {a.tolist()}; "
            "a zero or negative gain freezes or reverses the adaptation"
        )
    if not positive and np.any(a < 0):
        raise DesignError(
            f"{name} must be >= 0: break points are magnitudes (the dead band is "
            f"-left <= u <= right); got {a.tolist()}"
        )
    return a


def _forgetting(value: Any, m: int) -> np.ndarray:
    """A forgetting factor per input, ``0 < lambda < 1``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"the forgetting factor must be numeric, got {value!r}") from None
    a = np.full(m, float(a)) if a.ndim == 0 else a
    if a.shape != (m,) or not np.all((a > 0) & (a < 1)):
        raise DesignError(
            f"the forgetting factor must be one value (or one per input, m = {m}) with "
            f"0 < lambda < 1, got {np.asarray(value).tolist()}; lambda near 1 remembers long"
        )
    return a


def _check_Ts(Ts: float) -> float:
    if not np.isfinite(Ts) or Ts <= 0:
        raise DesignError(f"the sample time Ts must be a positive number of seconds, got {Ts}")
    return float(Ts)


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only float copy."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _checked(state: dict[str, Any], shapes: dict[str, tuple[int, ...]],
             owner: str) -> dict[str, np.ndarray]:
    """Float copies of the entries of ``state``, checked against ``shapes`` (key -> shape)."""
    keys = set(state)
    if keys != set(shapes):
        raise SimulationError(
            f"{owner}.load_state needs the keys {sorted(shapes)}; missing "
            f"{sorted(set(shapes) - keys)}, unknown {sorted(keys - set(shapes))}"
        )
    out = {}
    for k, shape in shapes.items():
        a = np.array(state[k], dtype=float)
        if a.shape != shape:
            raise SimulationError(
                f"{owner}.load_state: {k!r} has shape {a.shape}, expected {shape} "
                "(call reset(batch) with the batch of the state first)"
            )
        out[k] = a
    return out


def _rows(*arrays: np.ndarray) -> int:
    """Scenario count implied by per-scenario (2-D) initial values (1 when none is 2-D)."""
    return max([a.shape[0] for a in arrays if a.ndim == 2] or [1])


def _initial(init: np.ndarray, batch: int, name: str) -> np.ndarray:
    if init.ndim == 2 and init.shape[0] not in (1, batch):
        raise SimulationError(
            f"{name} has {init.shape[0]} scenarios but the batch is {batch}; give one row "
            "per scenario or a single vector (the C export takes one scenario: a vector)"
        )
    return np.array(np.broadcast_to(init, (batch, init.shape[-1])), dtype=float)


# ------------------------------------------------------------------------- estimators
@dataclass(frozen=True, eq=False)
class EstimatorParameters:
    """The constants of an estimator's step (``runtime_parameters()``), read-only.

    What the compiled kernel (:mod:`receptance.control.compiled`) packs; the runtime
    state is the estimator's ``state()``.

    Attributes
    ----------
    kind : {"fixed", "uio", "reference15"}
        The estimator's ``kernel_kind``.
    m : int
        Inputs.
    history : int
        Past values of ``v`` the step keeps: ``d + 1`` (UIO), 1 (reference [15]), 0.
    gain_right, gain_left : ndarray, shape (m,)
        ``Kr Ts``, ``Kl Ts`` (zero for fixed break points).
    project : bool
        The estimates are clipped at 0.
    omega_sign : float
        The sign of ``v`` in ``omega`` (UIO: ``+1`` corrected, ``-1`` printed), else 1.
    Bd_pinv_T, Bd_pinv_Ad_T : ndarray, shape (2n, m), or None
        UIO only: ``(Bd^+)^T`` and ``(Bd^+ Ad)^T``, as in ``omega = xi[k] (Bd^+)^T -
        xi[k-1] (Bd^+ Ad)^T - v[k-d-1]`` (batch-major rows).
    tracking : bool
        UIO only: the forgetting-factor law (``gain_right = gain_left = 1 - lambda``).
    """

    kind: str
    m: int
    history: int
    gain_right: np.ndarray
    gain_left: np.ndarray
    project: bool
    omega_sign: float = 1.0
    Bd_pinv_T: np.ndarray | None = None
    Bd_pinv_Ad_T: np.ndarray | None = None
    tracking: bool = False


class FixedBreakPoints:
    """Break-point 'estimates' that never change (a dead-zone inverse with known values).

    Parameters
    ----------
    right, left : array_like, shape (m,) or (batch, m)
        Magnitudes ``>= 0``.
    """

    kind = "fixed"
    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`).
    kernel_kind = "fixed"
    needs_ubar = False

    def __init__(self, right: Any, left: Any) -> None:
        right = np.asarray(right, dtype=float)
        self.m = int(np.atleast_1d(right).shape[-1])
        self._r0 = _per_input(right, self.m, "right break point", positive=False)
        self._l0 = _per_input(left, self.m, "left break point", positive=False)
        self.reset(_rows(self._r0, self._l0))

    def reset(self, batch: int = 1) -> None:
        """Set the estimates to the fixed values for ``batch`` scenarios."""
        self._r = _initial(self._r0, batch, "right break point")
        self._l = _initial(self._l0, batch, "left break point")

    def runtime_parameters(self) -> EstimatorParameters:
        """The constants of this block (no adaptation), for the compiled kernel."""
        zero = _frozen(np.zeros(self.m))
        return EstimatorParameters(kind=self.kernel_kind, m=self.m, history=0,
                                   gain_right=zero, gain_left=zero, project=False)

    def state(self) -> dict[str, np.ndarray]:
        """The runtime state, copies: ``"right"``, ``"left"`` (batch, m)."""
        return {"right": self._r.copy(), "left": self._l.copy()}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch).

        Raises
        ------
        SimulationError
            If a key is missing or extra, or a shape is not ``(batch, m)``.
        """
        shape = self._r.shape
        st = _checked(state, {"right": shape, "left": shape}, type(self).__name__)
        self._r, self._l = st["right"], st["left"]

    @property
    def right(self) -> np.ndarray:
        """Right break points, shape (batch, m) (read-only)."""
        return _readonly(self._r)

    @property
    def left(self) -> np.ndarray:
        """Left break points, shape (batch, m) (read-only)."""
        return _readonly(self._l)


class UIOEstimator:
    """Discrete unknown-input observer with gated break-point adaptation (Chapter 4).

    At every sample instant ``k`` (period ``Ts``) call :meth:`observe` with the measured
    ``xi[k] = [x; x']``; it forms

    ``omega[k-d-1] = Bd^+ (xi[k] - Ad xi[k-1]) - v[k-d-1]``         (eqs. 4.11-4.12, E1-E2)

    and updates the break-point magnitudes (eqs. 4.14-4.17 with E3)

    ``br[k] = br[k-1] - Kr Ts omega[k-d-1]``  if ``v[k-d-1] > 0``,
    ``bl[k] = bl[k-1] + Kl Ts omega[k-d-1]``  if ``v[k-d-1] < 0``,

    per input. Then, once the controller has computed ``v[k]`` from these estimates,
    call :meth:`push` with it. ``d = round(delay / Ts)`` is the nominal delay in samples.

    Parameters
    ----------
    Ad, Bd : array_like, shapes (2n, 2n), (2n, m)
        ZOH model of the *nominal* plant at ``Ts`` (``SecondOrderSystem.zoh(Ts)``).
    delay_steps : int
        ``d``, the nominal input delay in samples (``tau = d Ts``).
    Ts : float
        Sample time [s].
    gain_right, gain_left : array_like, shape (m,)
        Adaptation gains ``Kr, Kl > 0`` per input.
    initial_right, initial_left : array_like, shape (m,) or (batch, m)
        Initial estimates (magnitudes ``>= 0``); a 2-D array gives one row per scenario.
    Bd_pinv : array_like, optional
        ``Bd^+``; computed with :func:`numpy.linalg.pinv` when omitted.
    project : bool
        Keep the estimates non-negative (default). The adaptation law itself can drive an
        estimate below zero during a transient (the observed ``omega = -v`` inside the dead
        band, ERRATA E5); a negative magnitude would turn the inverse into a second dead
        zone, so the estimate is clipped at 0 (a projection onto the admissible set
        ``b >= 0``). At a true break point ``> 0`` the projection is never active near
        convergence, so the fixed point of the law is unchanged.
    omega_sign : {"corrected", "printed"}
        ``"printed"`` uses eq. (4.11) as printed, ``omega = Bd^+(xi[k] - Ad xi[k-1]) + v``
        (which measures ``ubar + v``); it exists only to demonstrate ERRATA E1.

    Notes
    -----
    Before the first instant there is no ``xi[k-1]``, so nothing is observed at ``k = 0``;
    the history of ``v`` before the start is zero (the plant input was zero), so no
    adaptation happens until a control computed by the loop reaches the plant.
    """

    kind = "uio"
    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`).
    kernel_kind = "uio"
    needs_ubar = False

    def __init__(
        self,
        Ad: Any,
        Bd: Any,
        delay_steps: int,
        Ts: float,
        gain_right: Any,
        gain_left: Any,
        initial_right: Any,
        initial_left: Any,
        *,
        Bd_pinv: Any = None,
        project: bool = True,
        omega_sign: Literal["corrected", "printed"] = "corrected",
        forgetting: Any = None,
    ) -> None:
        Ad = np.asarray(Ad, dtype=float)
        Bd = np.asarray(Bd, dtype=float)
        if Ad.ndim != 2 or Ad.shape[0] != Ad.shape[1] or Bd.ndim != 2 or Bd.shape[0] != Ad.shape[0]:
            raise DesignError(
                f"Ad must be square (2n, 2n) and Bd (2n, m); got {Ad.shape} and {Bd.shape}"
            )
        if int(delay_steps) != delay_steps or delay_steps < 0:
            raise DesignError(
                f"delay_steps must be a whole number of samples >= 0, got {delay_steps}; "
                "choose Ts so that the delay is a multiple of it"
            )
        if omega_sign not in ("corrected", "printed"):
            raise DesignError(f"omega_sign must be 'corrected' or 'printed', got {omega_sign!r}")
        self.Ts = _check_Ts(Ts)
        self.m = Bd.shape[1]
        self.N = Ad.shape[0]
        self.d = int(delay_steps)
        self.Ad = Ad
        self.Bd = Bd
        self.Bd_pinv = np.linalg.pinv(Bd) if Bd_pinv is None else np.asarray(Bd_pinv, float)
        if np.linalg.matrix_rank(Bd) < self.m:
            raise DesignError("Bd is not full column rank: the inputs are redundant (eq. 4.9)")
        self.gain_right = _per_input(gain_right, self.m, "gain_right", positive=True)
        self.gain_left = _per_input(gain_left, self.m, "gain_left", positive=True)
        if self.gain_right.ndim != 1 or self.gain_left.ndim != 1:
            raise DesignError("adaptation gains must be one value per input, shape (m,)")
        self._r0 = _per_input(initial_right, self.m, "initial_right", positive=False)
        self._l0 = _per_input(initial_left, self.m, "initial_left", positive=False)
        self.project = bool(project)
        self.omega_sign = omega_sign
        # transposes for batch-major products and the fused gains
        self._AdT = np.ascontiguousarray(Ad.T)
        self._PinvT = np.ascontiguousarray(self.Bd_pinv.T)
        self._PAdT = np.ascontiguousarray((self.Bd_pinv @ Ad).T)
        self._kr = self.gain_right * self.Ts
        self._kl = self.gain_left * self.Ts
        self._sign = 1.0 if omega_sign == "corrected" else -1.0
        self.forgetting = None if forgetting is None else _forgetting(forgetting, self.m)
        if self.forgetting is not None:  # the tracking law: the gain per instant is 1 - lambda
            self._kr = self._kl = 1.0 - self.forgetting
        self.reset(_rows(self._r0, self._l0))

    @classmethod
    def from_system(
        cls,
        system: Any,
        delay: float,
        Ts: float,
        gain_right: Any,
        gain_left: Any,
        initial_right: Any,
        initial_left: Any,
        **kwargs: Any,
    ) -> UIOEstimator:
        """Build from a :class:`~receptance.models.system.SecondOrderSystem` and the delay [s].

        Raises
        ------
        DesignError
            If ``delay`` is not a whole multiple of ``Ts``.
        """
        from receptance.models.system import as_model

        system = as_model(system, second_order=True)
        Ts = _check_Ts(Ts)
        d = delay / Ts
        if abs(d - round(d)) > 1e-9 * max(1.0, d):
            raise DesignError(
                f"the delay {delay} s is not a whole multiple of the observer's Ts = {Ts} s "
                f"({d:.6g} samples); choose Ts = delay / integer"
            )
        zoh = system.zoh(Ts)
        return cls(
            zoh.Ad,
            zoh.Bd,
            int(round(d)),
            Ts,
            gain_right,
            gain_left,
            initial_right,
            initial_left,
            Bd_pinv=zoh.Bd_pinv,
            **kwargs,
        )

    # ---------------------------------------------------------------- runtime
    def reset(self, batch: int = 1) -> None:
        """Start again: initial estimates, zero ``v`` history, no previous ``xi``."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        self._r = _initial(self._r0, batch, "initial_right")
        self._l = _initial(self._l0, batch, "initial_left")
        check_memory(24.0 * (self.d + 1) * batch * self.m, f"the estimator's history of "
                     f"{self.d + 1} steps x {batch} scenario(s)",
                     "shorten the delay or lengthen Ts", SimulationError)
        self._vhist = np.zeros((self.d + 1, batch, self.m))  # ring: v[k-1] ... v[k-d-1]
        if self.forgetting is not None:  # the estimates each pushed v was computed with
            self._rhist = np.zeros((self.d + 1, batch, self.m))
            self._lhist = np.zeros((self.d + 1, batch, self.m))
        self._pos = 0  # slot of v[k-d-1] at the next observe
        self._xi_prev = np.zeros((batch, self.N))
        self._have_prev = False
        self._omega = np.zeros((batch, self.m))
        self._adapt_r = np.zeros((batch, self.m), dtype=bool)
        self._adapt_l = np.zeros((batch, self.m), dtype=bool)

    def observe(self, xi: np.ndarray, gate: np.ndarray | None = None,
                side: np.ndarray | None = None) -> bool:
        """Form ``omega[k-d-1]`` from ``xi[k]`` and adapt; call once per sample instant.

        ``gate`` (batch, m): 1 where the instant ``k-d-1`` may adapt the break points
        (the saturation handling passes 0 where it clipped that command). Returns whether
        an observation was made (not at the first instant). ``side`` (batch, m): the
        values whose sign picks the break point adapted at ``k-d-1`` (default ``v[k-d-1]``;
        the backlash inverse passes the ``w`` the dead-zone inverse acted on).
        """
        made = self._have_prev
        if made:
            p = self._pos
            vd = self._vhist[p]  # v[k-d-1]
            used = None if self.forgetting is None else (self._rhist[p], self._lhist[p])
            _uio_numpy(
                np.ascontiguousarray(xi, dtype=float), self._xi_prev, vd, self._PinvT,
                self._PAdT, self._kr, self._kl, self._r, self._l, self._omega, self._adapt_r,
                self._adapt_l, self.project, self._sign, used, gate, side,
            )
        self._xi_prev[...] = xi
        self._have_prev = True
        return made

    def push(self, v: np.ndarray) -> None:
        """Store ``v[k]``, the virtual control computed at this instant (held over ``Ts``)."""
        # the slot just read held v[k-d-1]; it becomes v[k] (read again d+1 instants later)
        self._vhist[self._pos] = v
        if self.forgetting is not None:
            self._rhist[self._pos] = self._r
            self._lhist[self._pos] = self._l
        self._pos = (self._pos + 1) % (self.d + 1)

    # ------------------------------------------------------------ state protocol
    def runtime_parameters(self) -> EstimatorParameters:
        """The constants :meth:`observe` runs with (read-only copies), for the compiled kernel."""
        return EstimatorParameters(
            kind=self.kernel_kind, m=self.m, history=self.d + 1,
            gain_right=_frozen(self._kr), gain_left=_frozen(self._kl), project=self.project,
            omega_sign=self._sign, Bd_pinv_T=_frozen(self._PinvT),
            Bd_pinv_Ad_T=_frozen(self._PAdT), tracking=self.forgetting is not None,
        )

    def state(self) -> dict[str, np.ndarray]:
        """The runtime state, copies; :meth:`load_state` takes it back.

        Returns
        -------
        dict of str to ndarray
            ``"right"``, ``"left"``: the estimates ``br_hat``, ``bl_hat`` (batch, m);
            ``"omega"``: the last ``omega`` (batch, m); ``"adapted_right"``,
            ``"adapted_left"``: the gates of the last instant, bool (batch, m);
            ``"v_history"``: the pushed ``v``, oldest first, (batch, d + 1, m) (entry 0
            is the ``v[k-d-1]`` the next :meth:`observe` reads); ``"xi_prev"``: the last
            observed ``xi`` (batch, 2n); ``"has_previous"``: whether :meth:`observe` was
            called since the reset, bool of shape (). With the tracking law also
            ``"right_history"``, ``"left_history"``: the estimates each entry of
            ``v_history`` was computed with (batch, d + 1, m).
        """
        order = (self._pos + np.arange(self.d + 1)) % (self.d + 1)
        out = {
            "right": self._r.copy(), "left": self._l.copy(), "omega": self._omega.copy(),
            "adapted_right": self._adapt_r.copy(), "adapted_left": self._adapt_l.copy(),
            "v_history": np.moveaxis(self._vhist[order], 0, 1).copy(),
            "xi_prev": self._xi_prev.copy(), "has_previous": np.array(self._have_prev),
        }
        if self.forgetting is not None:
            out["right_history"] = np.moveaxis(self._rhist[order], 0, 1).copy()
            out["left_history"] = np.moveaxis(self._lhist[order], 0, 1).copy()
        return out

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch).

        Raises
        ------
        SimulationError
            If a key is missing or extra, or a shape is not that of the batch
            (call :meth:`reset` with the batch first).
        """
        batch, m = self._r.shape
        shapes = {k: (batch, m) for k in ("right", "left", "omega", "adapted_right",
                                           "adapted_left")}
        shapes.update(v_history=(batch, self.d + 1, m), xi_prev=(batch, self.N),
                      has_previous=())
        if self.forgetting is not None:
            shapes.update(right_history=(batch, self.d + 1, m),
                          left_history=(batch, self.d + 1, m))
        st = _checked(state, shapes, type(self).__name__)
        if self.forgetting is not None:
            self._rhist = np.ascontiguousarray(np.moveaxis(st["right_history"], 1, 0))
            self._lhist = np.ascontiguousarray(np.moveaxis(st["left_history"], 1, 0))
        self._r, self._l, self._omega = st["right"], st["left"], st["omega"]
        self._adapt_r = st["adapted_right"] != 0
        self._adapt_l = st["adapted_left"] != 0
        self._vhist = np.ascontiguousarray(np.moveaxis(st["v_history"], 1, 0))
        self._pos = 0
        self._xi_prev = st["xi_prev"]
        self._have_prev = bool(st["has_previous"])

    # ------------------------------------------------------------------ views
    @property
    def right(self) -> np.ndarray:
        """Estimated right break points ``br_hat[k]``, shape (batch, m) (read-only)."""
        return _readonly(self._r)

    @property
    def left(self) -> np.ndarray:
        """Estimated left break-point magnitudes ``bl_hat[k]``, shape (batch, m) (read-only)."""
        return _readonly(self._l)

    @property
    def omega(self) -> np.ndarray:
        """Last observed ``omega[k-d-1]``, shape (batch, m) (read-only)."""
        return _readonly(self._omega)

    def delayed_command(self) -> np.ndarray:
        """``v[k-d-1]``, the command the next :meth:`observe` is about (batch, m)."""
        return self._vhist[self._pos]

    def applied(self) -> np.ndarray:
        """What the actuator applied at ``k-d-1``, ``v[k-d-1] + omega`` (batch, m).

        Valid between :meth:`observe` and :meth:`push` of an instant (the ring's slot of
        ``v[k-d-1]`` is then the one :meth:`observe` read).
        """
        return self._omega + self._sign * self._vhist[self._pos]

    @property
    def adapted_right(self) -> np.ndarray:
        """Which inputs adapted ``br_hat`` at the last instant, bool (batch, m) (read-only)."""
        return _readonly(self._adapt_r)

    @property
    def adapted_left(self) -> np.ndarray:
        """Which inputs adapted ``bl_hat`` at the last instant, bool (batch, m) (read-only)."""
        return _readonly(self._adapt_l)

    def small_gain(self) -> list[SmallGainReport]:
        """The Appendix C check for every input and side (see :func:`small_gain_check`)."""
        out = []
        for side, gains in (("right", self.gain_right), ("left", self.gain_left)):
            for i, K in enumerate(gains):
                rep = small_gain_check(float(K), self.Ts, self.d)
                label = f"{side} break point, input {i + 1}"
                out.append(SmallGainReport(**{**rep.__dict__, "label": label}))
        return out


class Reference15Estimator:
    """The comparison scheme of reference [15]: adaptation from the measured ``ubar``.

    Tao & Kokotovic's adaptive dead-zone inverse updates the inverse parameters by
    integrating the control error ``e = ubar - v`` between the dead-zone output and the
    desired (virtual) control, gated by the sign of ``v`` (their indicator functions). With
    the unit-slope dead zone of eq. (2.33) and break points as magnitudes this is, per input,
    in the Euler form used at the sample period ``Ts``:

    ``br[k] = br[k-1] - Kr Ts (ubar[k-1] - v[k-1])``  if ``v[k-1] > 0``,
    ``bl[k] = bl[k-1] + Kl Ts (ubar[k-1] - v[k-1])``  if ``v[k-1] < 0``,

    where ``v[k-1]`` is the virtual control held over the last interval and ``ubar[k-1]``
    the dead-zone output it produced, measured *at the actuator* (before the transport
    delay). This is the difference the dissertation draws (§4.2.1): [15] needs ``ubar``,
    the UIO needs only the state and ``v``. Because the measurement is taken before the
    delay, this loop adapts without the ``d``-sample lag of the UIO.

    Parameters
    ----------
    Ts : float
    gain_right, gain_left : array_like, shape (m,)
    initial_right, initial_left : array_like, shape (m,) or (batch, m)
    project : bool
        Keep the estimates ``>= 0`` (see :class:`UIOEstimator`).
    """

    kind = "reference15"
    #: How the compiled kernel packs this class (see :mod:`receptance.control.compiled`).
    kernel_kind = "reference15"
    needs_ubar = True

    def __init__(
        self,
        Ts: float,
        gain_right: Any,
        gain_left: Any,
        initial_right: Any,
        initial_left: Any,
        *,
        project: bool = True,
    ) -> None:
        self.Ts = _check_Ts(Ts)
        gr = np.atleast_1d(np.asarray(gain_right, dtype=float))
        self.m = int(gr.shape[-1])
        self.gain_right = _per_input(gain_right, self.m, "gain_right", positive=True)
        self.gain_left = _per_input(gain_left, self.m, "gain_left", positive=True)
        self._r0 = _per_input(initial_right, self.m, "initial_right", positive=False)
        self._l0 = _per_input(initial_left, self.m, "initial_left", positive=False)
        self.project = bool(project)
        self._kr = self.gain_right * self.Ts
        self._kl = self.gain_left * self.Ts
        self.reset(_rows(self._r0, self._l0))

    def reset(self, batch: int = 1) -> None:
        """Initial estimates, no previous ``v``."""
        batch = int(batch)
        self._r = _initial(self._r0, batch, "initial_right")
        self._l = _initial(self._l0, batch, "initial_left")
        self._v_prev = np.zeros((batch, self.m))
        self._omega = np.zeros((batch, self.m))
        self._adapt_r = np.zeros((batch, self.m), dtype=bool)
        self._adapt_l = np.zeros((batch, self.m), dtype=bool)

    def observe(self, ubar: np.ndarray) -> None:
        """Adapt from ``ubar[k-1]``, the dead-zone output of the last held command."""
        if ubar is None:
            raise SimulationError(
                "the reference [15] scheme needs the measured dead-zone output: "
                "call step(x, xdot, ubar=...)"
            )
        vp = self._v_prev
        e = ubar - vp
        self._omega = e
        ar = vp > 0
        al = vp < 0
        self._adapt_r = ar
        self._adapt_l = al
        self._r -= np.where(ar, self._kr * e, 0.0)
        self._l += np.where(al, self._kl * e, 0.0)
        if self.project:
            np.maximum(self._r, 0.0, out=self._r)
            np.maximum(self._l, 0.0, out=self._l)

    def push(self, v: np.ndarray) -> None:
        """Store ``v[k]`` (held over the next interval)."""
        self._v_prev = np.array(v, dtype=float)

    # ------------------------------------------------------------ state protocol
    def runtime_parameters(self) -> EstimatorParameters:
        """The constants :meth:`observe` runs with (read-only copies), for the compiled kernel."""
        return EstimatorParameters(kind=self.kernel_kind, m=self.m, history=1,
                                   gain_right=_frozen(self._kr), gain_left=_frozen(self._kl),
                                   project=self.project)

    def state(self) -> dict[str, np.ndarray]:
        """The runtime state, copies; :meth:`load_state` takes it back.

        Returns
        -------
        dict of str to ndarray
            ``"right"``, ``"left"``, ``"omega"`` (batch, m); ``"adapted_right"``,
            ``"adapted_left"``, bool (batch, m) (as in :class:`UIOEstimator`);
            ``"v_prev"``: the last pushed ``v`` (batch, m).
        """
        return {"right": self._r.copy(), "left": self._l.copy(), "omega": self._omega.copy(),
                "adapted_right": self._adapt_r.copy(), "adapted_left": self._adapt_l.copy(),
                "v_prev": self._v_prev.copy()}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch).

        Raises
        ------
        SimulationError
            If a key is missing or extra, or a shape is not ``(batch, m)``.
        """
        shape = self._r.shape
        st = _checked(state, dict.fromkeys(("right", "left", "omega", "adapted_right",
                                            "adapted_left", "v_prev"), shape),
                      type(self).__name__)
        self._r, self._l, self._omega = st["right"], st["left"], st["omega"]
        self._adapt_r = st["adapted_right"] != 0
        self._adapt_l = st["adapted_left"] != 0
        self._v_prev = st["v_prev"]

    right = UIOEstimator.right
    left = UIOEstimator.left
    omega = UIOEstimator.omega
    adapted_right = UIOEstimator.adapted_right
    adapted_left = UIOEstimator.adapted_left


# ------------------------------------------------------------- compensation blocks
class _Compensation:
    """What the saturation handling and the backlash inverse share: per-input values,
    an adaptation gain, a ring of one flag per past sample (the UIO's ``d + 1``)."""

    m: int
    gain: np.ndarray
    _fields: tuple[str, ...]

    def _setup(self, initial: dict[str, np.ndarray], gain: Any) -> None:
        g = np.asarray(gain, dtype=float)
        g = np.full(self.m, float(g)) if g.ndim == 0 else g
        if g.shape != (self.m,) or not np.all(np.isfinite(g)) or np.any(g < 0):
            raise DesignError(
                f"the {self.label} adaptation gain must be >= 0 (0: fixed), one value or one "
                f"per input (m = {self.m}); got {np.asarray(gain).tolist()}"
            )
        for k, a in initial.items():
            if a.ndim > 2:
                raise DesignError(f"the {self.label} {k} values must have shape ({self.m},) "
                                  f"or (batch, {self.m}) (one row per scenario); got {a.shape}")
        rows = {a.shape[0] for a in initial.values() if a.ndim == 2} - {1}
        if len(rows) > 1:
            raise DesignError(
                f"the {self.label} starting values give different numbers of scenarios "
                f"{sorted(rows)}: give each one row per scenario (the same batch) or one vector")
        self.gain = g
        self._init = initial
        self.step_gain = np.zeros(self.m)
        self.history = 1
        # per-scenario (batch, m) starting values: the batch they give (as the estimators)
        self.reset(_rows(*initial.values()))

    @property
    def adaptive(self) -> bool:
        """Whether the values adapt (a gain > 0 on some input)."""
        return bool(np.any(self.gain > 0))

    def bind(self, Ts: float, history: int) -> None:
        """Set by the controller: its sample time (``gain Ts`` per instant) and the ring
        length (``d + 1`` with a UIO, else 1)."""
        self.step_gain = self.gain * float(Ts)
        self.history = int(history)

    def reset(self, batch: int = 1) -> None:
        """Initial values for ``batch`` scenarios; zero flags in the ring."""
        self._v = {k: _initial(v, int(batch), f"{self.label} {k}") for k, v in self._init.items()}
        self._extra_reset(int(batch))
        self._ring = np.zeros((self.history, int(batch), self.m))
        self._pos = 0

    def _extra_reset(self, batch: int) -> None:
        pass

    def oldest(self) -> np.ndarray:
        """The flag of sample ``k-d-1`` (the one the UIO's ``omega`` of now is about)."""
        return self._ring[self._pos]

    def _push(self, flag: np.ndarray) -> None:
        self._ring[self._pos] = flag
        self._pos = (self._pos + 1) % self.history

    def _ring_state(self) -> np.ndarray:
        order = (self._pos + np.arange(self.history)) % self.history
        return np.moveaxis(self._ring[order], 0, 1).copy()

    def _load_ring(self, ring: np.ndarray) -> None:
        self._ring = np.ascontiguousarray(np.moveaxis(ring, 1, 0))
        self._pos = 0


class SaturationHandling(_Compensation):
    """The command limited to the actuator's range, for the predictor (anti-windup for the FSP).

    The virtual control ``v`` is clipped to ``[lower, upper]`` before the inverses and held
    clipped: the predictor's model, the UIO's history and the inverses see the command the
    actuator can apply, so a saturating actuator no longer opens a gap between the model
    and the plant that the prediction error would have to carry (the windup of the FSP).
    With a UIO and ``gain > 0`` the limits adapt from ``omega``: at an instant ``k-d-1``
    whose command was clipped at ``upper`` the actuator applied ``y = v[k-d-1] + omega =
    min(upper_used, s_u)`` (the dead-zone inverse in front compensated), a measurement of
    the limit, so ``upper <- upper + gain Ts (y - upper)`` (the lower limit alike; with a
    backlash after the saturation ``y + c_r`` and ``y - c_l``, the widths estimated now).
    The measurement is of the limit itself, not of the error of the estimate used ``d + 1``
    instants ago, so the delay does not enter the recursion: ``e <- (1 - gain Ts) e`` at
    every clipped instant, monotone for ``gain Ts <= 1`` (required). An estimate above the
    true limit converges to it without overshoot; one below it never sees the true limit
    (the actuator follows, ``y = upper_used``) and stays, a conservative limit: start the
    estimates at or above the rating.

    Parameters
    ----------
    upper, lower : array_like, shape (m,) or (batch, m)
        Signed limits ``lower < 0 < upper`` (``+-inf``: none on that side). A
        ``(batch, m)`` array gives each scenario its own (starting) limits: the controller
        and the simulation then run that batch (a vector is shared by every scenario; the
        C export takes one scenario).
    gain : float or array_like, shape (m,)
        Adaptation gain ``K >= 0`` [1/s] (0: fixed limits).
    """

    kernel_kind = "saturation"
    label = "saturation"

    def __init__(self, upper: Any, lower: Any, *, gain: Any = 0.0) -> None:
        up = np.atleast_1d(np.asarray(upper, dtype=float))
        lo = np.atleast_1d(np.asarray(lower, dtype=float))
        if np.any(np.isnan(up)) or np.any(np.isnan(lo)) or np.any(up <= 0) or np.any(lo >= 0):
            raise DesignError(
                f"saturation limits must bracket zero, lower < 0 < upper; got upper "
                f"{up.tolist()}, lower {lo.tolist()} (give the lower limit with its sign)"
            )
        self.m = int(up.shape[-1])
        if lo.shape[-1] != self.m:
            raise DesignError(f"saturation: {self.m} upper limits but {lo.shape[-1]} lower ones")
        self._setup({"upper": up, "lower": lo}, gain)

    def limit(self, v: np.ndarray, play: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(clip(v, lower, upper), side)``: side ``+1`` clipped above, ``-1`` below, else 0.

        ``play``: the widths ``(c_r, c_l)`` of a backlash after the saturation; the range
        of its output ``[lower + c_l, upper - c_r]`` is used.
        """
        up, lo = self._v["upper"], self._v["lower"]
        if play is not None:
            up, lo = up - play[0], lo + play[1]
        side = np.where(v > up, 1.0, np.where(v < lo, -1.0, 0.0))
        # (the order of the compiled step: widths wider than the range give ``lo``)
        return np.maximum(np.minimum(v, up), lo), side

    def unclipped(self) -> np.ndarray:
        """The gate of the other laws at ``k-d-1``: 0 where that command was clipped by an
        adapting limit (its ``omega`` is then the limit's), else 1 (a fixed limit's clip
        still measures the dead zone and the play: the actuator does not saturate below
        the range the limits give)."""
        return np.where(self.step_gain > 0.0, (self.oldest() == 0).astype(float), 1.0)

    def bind(self, Ts: float, history: int) -> None:
        """As :meth:`_Compensation.bind`; the limit law needs ``gain Ts <= 1``."""
        super().bind(Ts, history)
        if np.any(self.step_gain > 1.0):
            raise DesignError(
                f"the saturation adaptation gain times Ts must be <= 1 (a monotone law), got "
                f"gain {self.gain.tolist()} with Ts = {Ts}: lower the gain below {1.0 / Ts:g}"
            )

    def adapt(self, applied: np.ndarray,
              play: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """The limit law at an observation instant (before :meth:`push` of this instant).

        ``applied``: the actuator's output at ``k-d-1`` (:meth:`UIOEstimator.applied`);
        ``play``: the backlash widths ``(c_r, c_l)`` estimated now, if one follows.
        """
        side = self.oldest()
        up, lo = self._v["upper"], self._v["lower"]
        hi_meas, lo_meas = (applied, applied) if play is None else \
            (applied + play[0], applied - play[1])
        up += self.step_gain * ((hi_meas - up) * (side > 0))
        lo += self.step_gain * ((lo_meas - lo) * (side < 0))
        np.maximum(up, 0.0, out=up)
        np.minimum(lo, 0.0, out=lo)

    def push(self, side: np.ndarray) -> None:
        """Store the clip side of this instant's command."""
        self._push(side)

    @property
    def upper(self) -> np.ndarray:
        """Upper limits used now, (batch, m) (read-only)."""
        return _readonly(self._v["upper"])

    @property
    def lower(self) -> np.ndarray:
        """Lower limits used now, (batch, m) (read-only)."""
        return _readonly(self._v["lower"])

    def state(self) -> dict[str, np.ndarray]:
        """``"upper"``, ``"lower"`` (batch, m); ``"clip_history"`` (batch, history, m),
        oldest first (+1 clipped above, -1 below, 0 not)."""
        return {"upper": self._v["upper"].copy(), "lower": self._v["lower"].copy(),
                "clip_history": self._ring_state()}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch)."""
        shape = self._v["upper"].shape
        st = _checked(state, {"upper": shape, "lower": shape,
                              "clip_history": (shape[0], self.history, self.m)},
                      type(self).__name__)
        self._v = {"upper": st["upper"], "lower": st["lower"]}
        self._load_ring(st["clip_history"])


class BacklashInverse(_Compensation):
    """The backlash inverse: the command jumps across the gap when ``v`` reverses.

    For the play operator of unit slope (``y = u - c_r`` while pushing, ``y = u + c_l``
    while pulling; Tao & Kokotovic, *Adaptive Control of Systems with Actuator and Sensor
    Nonlinearities*, Wiley 1996, ch. 5) the inverse of the sampled command is
    ``w = v + c_r`` after a rise of ``v``, ``w = v - c_l`` after a fall, the last direction
    kept while ``v`` stays; then ``y = v`` whenever the estimates are right. With a UIO and
    ``gain > 0`` the widths adapt from ``omega``: at an instant ``k-d-1`` whose ``v`` rose
    with the width ``c_r_used``, an engaged play gave ``omega = c_r_used - c_r``, a play
    still in its gap (``c_r_used < c_r``) ``omega = y_prev - v``; either way
    ``c_meas = c_r_used - omega`` lies between ``c_r_used`` and ``c_r`` (it is ``c_r`` when
    engaged), and ``c_r <- c_r + gain Ts (c_meas - c_r)``; after a fall ``c_meas = c_l_used
    + omega`` alike. The measurement is of the width, not of the error ``d + 1`` instants
    old, so the delay does not enter the recursion (``gain Ts <= 1`` required: monotone).
    With a dead zone adapted at the same time only the sums of the offsets on each side
    are identifiable (docs/nonlinearities.md).

    Parameters
    ----------
    right, left : array_like, shape (m,) or (batch, m)
        Widths ``c_r, c_l >= 0`` (initial estimates when adapting). A ``(batch, m)``
        array gives each scenario its own (starting) widths: the controller and the
        simulation then run that batch (a vector is shared by every scenario; the C export
        takes one scenario).
    gain : float or array_like, shape (m,)
        Adaptation gain ``K >= 0`` [1/s] (0: fixed widths).
    """

    kernel_kind = "backlash"
    label = "backlash"

    def __init__(self, right: Any, left: Any = None, *, gain: Any = 0.0) -> None:
        r = np.atleast_1d(np.asarray(right, dtype=float))
        self.m = int(r.shape[-1])
        lf = r if left is None else np.atleast_1d(np.asarray(left, dtype=float))
        for name, a in (("right", r), ("left", lf)):
            if np.any(a < 0):  # (NaN and shapes: _per_input's messages)
                raise DesignError(f"the backlash {name} width must be >= 0 (the play of the "
                                  f"gear, a magnitude); got {a.tolist()}")
        r = _per_input(r, self.m, "backlash right width", positive=False)
        lf = _per_input(lf, self.m, "backlash left width", positive=False)
        self._setup({"right": r, "left": lf}, gain)

    def _extra_reset(self, batch: int) -> None:
        self._dir = np.zeros((batch, self.m))
        # the widths each pushed command was computed with (ring beside the directions')
        self._used = np.zeros((2, self.history, batch, self.m))

    def bind(self, Ts: float, history: int) -> None:
        """As :meth:`_Compensation.bind`; the width law needs ``gain Ts <= 1``."""
        super().bind(Ts, history)
        if np.any(self.step_gain > 1.0):
            raise DesignError(
                f"the backlash adaptation gain times Ts must be <= 1 (a monotone law), got "
                f"gain {self.gain.tolist()} with Ts = {Ts}: lower the gain below {1.0 / Ts:g}"
            )

    def apply(self, v: np.ndarray, v_prev: np.ndarray,
              side: np.ndarray | None = None) -> np.ndarray:
        """The direction from ``v`` against the last held ``v_prev``, and ``w``.

        ``side``: the saturation handling's clip side of ``v`` (+1 above, -1 below): a
        command held at a limit pushes towards it, whatever the limit's own motion.
        """
        self._dir = np.where(v > v_prev, 1.0, np.where(v < v_prev, -1.0, self._dir))
        if side is not None:
            self._dir = np.where(side > 0, 1.0, np.where(side < 0, -1.0, self._dir))
        return v + np.where(self._dir > 0, self._v["right"], 0.0) \
            - np.where(self._dir < 0, self._v["left"], 0.0)

    def adapt(self, omega: np.ndarray, gate: np.ndarray | None = None) -> None:
        """The width law at an observation instant; ``gate`` 0 where the command was clipped."""
        d = self.oldest()
        up, down = (d > 0).astype(float), (d < 0).astype(float)
        if gate is not None:
            up, down = up * gate, down * gate
        r, lf = self._v["right"], self._v["left"]
        ru, lu = self._used[0, self._pos], self._used[1, self._pos]
        r += self.step_gain * ((ru - omega - r) * up)
        lf += self.step_gain * ((lu + omega - lf) * down)
        np.maximum(r, 0.0, out=r)
        np.maximum(lf, 0.0, out=lf)

    def delayed_output(self, v_old: np.ndarray) -> np.ndarray:
        """``w`` of the oldest instant in the ring (``k-d-1``) from its ``v``: the value the
        dead-zone inverse acted on then."""
        d = self.oldest()
        ru, lu = self._used[0, self._pos], self._used[1, self._pos]
        return v_old + np.where(d > 0, ru, 0.0) - np.where(d < 0, lu, 0.0)

    def push(self) -> None:
        """Store the direction of this instant and the widths its command used."""
        self._used[0, self._pos] = self._v["right"]
        self._used[1, self._pos] = self._v["left"]
        self._push(self._dir)

    @property
    def right(self) -> np.ndarray:
        """Right widths used now, (batch, m) (read-only)."""
        return _readonly(self._v["right"])

    @property
    def left(self) -> np.ndarray:
        """Left widths used now, (batch, m) (read-only)."""
        return _readonly(self._v["left"])

    def state(self) -> dict[str, np.ndarray]:
        """``"right"``, ``"left"``, ``"direction"`` (batch, m); ``"direction_history"``,
        ``"right_history"``, ``"left_history"`` (batch, history, m), oldest first (the
        direction of each past command and the widths it used)."""
        order = (self._pos + np.arange(self.history)) % self.history
        used = [np.moveaxis(self._used[j][order], 0, 1).copy() for j in (0, 1)]
        return {"right": self._v["right"].copy(), "left": self._v["left"].copy(),
                "direction": self._dir.copy(), "direction_history": self._ring_state(),
                "right_history": used[0], "left_history": used[1]}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch)."""
        shape = self._v["right"].shape
        ring = (shape[0], self.history, self.m)
        st = _checked(state, {"right": shape, "left": shape, "direction": shape,
                              "direction_history": ring, "right_history": ring,
                              "left_history": ring}, type(self).__name__)
        self._v = {"right": st["right"], "left": st["left"]}
        self._dir = st["direction"]
        self._load_ring(st["direction_history"])
        self._used = np.ascontiguousarray(np.stack([np.moveaxis(st[k], 1, 0) for k in (
            "right_history", "left_history")]))


# ------------------------------------------------------------------------- excitation
@dataclass(frozen=True)
class SquareWave:
    """Persistent-excitation square wave added to ``v`` (Test case III).

    ``A`` on the first half of each period, ``-A`` on the second, for ``0 <= t < duration``;
    zero afterwards.

    Parameters
    ----------
    amplitude : float
    frequency : float
        [Hz], > 0.
    duration : float
        [s], may be ``inf``.
    """

    amplitude: float
    frequency: float
    duration: float = float("inf")

    def __post_init__(self) -> None:
        if not np.isfinite(self.amplitude):
            raise DesignError(f"excitation amplitude must be finite, got {self.amplitude}")
        if not np.isfinite(self.frequency) or self.frequency <= 0:
            raise DesignError(f"excitation frequency must be > 0 Hz, got {self.frequency}")
        if not self.duration >= 0:
            raise DesignError(f"excitation duration must be >= 0 s, got {self.duration}")

    def __call__(self, t: float) -> float:
        """The signal at time ``t`` [s]."""
        if t >= self.duration or t < 0:
            return 0.0
        phase = (t * self.frequency) % 1.0
        # a phase within rounding of 1 is the start of the next period
        if phase > 1.0 - 1e-9:
            phase = 0.0
        return self.amplitude if phase < 0.5 else -self.amplitude


# --------------------------------------------------------------------- Appendix C
@dataclass(frozen=True)
class SmallGainReport:
    """Result of the Appendix C check for one gain.

    Attributes
    ----------
    gain, Ts : float
    delay_steps : int
    spectral_radius : float
        Largest pole magnitude of ``P(z) = z^-1 / (1 - z^-1 + K Ts z^(-d-1))``.
    stable : bool
        ``spectral_radius < 1``.
    norm_times_d : float
        ``||P(z)(1 - z^-1)||_inf * d``.
    satisfied : bool
        ``stable and norm_times_d < 1`` (the sufficient condition).
    peak_frequency : float
        Normalised frequency [rad/sample] of the peak.
    label : str
    """

    gain: float
    Ts: float
    delay_steps: int
    spectral_radius: float
    stable: bool
    norm_times_d: float
    satisfied: bool
    peak_frequency: float
    label: str = ""

    @property
    def text(self) -> str:
        """A sentence a user can read (the condition is sufficient only)."""
        head = f"{self.label}: " if self.label else ""
        s = (
            f"{head}K Ts = {self.gain * self.Ts:.4g}, d = {self.delay_steps}: P(z) is "
            f"{'stable' if self.stable else 'UNSTABLE'} (spectral radius "
            f"{self.spectral_radius:.4f}); ||P(z)(1 - z^-1)||_inf d = {self.norm_times_d:.4g}"
        )
        if self.satisfied:
            return s + " < 1: the small-gain condition of Appendix C holds."
        if not self.stable:
            return s + ": the envelope recursion itself is unstable; reduce the gain."
        return (
            s + " >= 1: the sufficient small-gain condition is not met. It is conservative "
            "(it allows arbitrary adaptation gaps); the built-in test cases all violate it "
            "and still converge (ERRATA E11), so check convergence in simulation."
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "label": self.label,
            "gain": self.gain,
            "Ts": self.Ts,
            "delay_steps": self.delay_steps,
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "norm_times_d": self.norm_times_d,
            "satisfied": self.satisfied,
            "text": self.text,
        }


def small_gain_check(
    gain: float, Ts: float, delay_steps: int, *, grid: int = 8192
) -> SmallGainReport:
    """The Appendix C convergence condition for one adaptation gain.

    ``P(z) = z^-1 / (1 - z^-1 + K Ts z^(-d-1))`` must be stable, and the sufficient
    small-gain condition is ``||P(z)(1 - z^-1)||_inf d < 1``.

    Parameters
    ----------
    gain : float
        ``K > 0``.
    Ts : float
        Sample time [s].
    delay_steps : int
        ``d``.
    grid : int
        Frequency points on ``[0, pi]`` before the peak is refined.

    Returns
    -------
    SmallGainReport
        The numbers, and a ``text`` that says the condition is sufficient only.
    """
    from scipy.optimize import minimize_scalar

    gain = float(numeric(gain, "the adaptation gain", DesignError))
    if not np.isfinite(gain) or gain <= 0:
        raise DesignError(f"the adaptation gain must be > 0, got {gain}")
    Ts = _check_Ts(Ts)
    if int(delay_steps) != delay_steps or delay_steps < 0:
        raise DesignError(f"delay_steps must be a whole number >= 0, got {delay_steps}")
    d = int(delay_steps)
    kt = gain * Ts
    # z^(d+1) P(z) form: denominator z^(d+1) - z^d + K Ts
    den = np.zeros(d + 2)
    den[0], den[1] = 1.0, -1.0
    den[-1] += kt
    rho = float(np.max(np.abs(np.roots(den))))

    def mag(theta: float | np.ndarray) -> np.ndarray:
        zi = np.exp(-1j * np.asarray(theta))
        return np.abs(zi * (1 - zi) / (1 - zi + kt * zi ** (d + 1)))

    th = np.linspace(0.0, np.pi, max(grid, 64 * (d + 2)))
    vals = mag(th)
    j = int(np.argmax(vals))
    lo, hi = th[max(j - 1, 0)], th[min(j + 1, th.size - 1)]
    peak, wpk = float(vals[j]), float(th[j])
    if hi > lo:
        res = minimize_scalar(lambda t: -float(mag(t)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        if -res.fun > peak:
            peak, wpk = float(-res.fun), float(res.x)
    stable = rho < 1.0
    nd = peak * d if stable else float("inf")
    return SmallGainReport(
        gain=float(gain),
        Ts=Ts,
        delay_steps=d,
        spectral_radius=rho,
        stable=stable,
        norm_times_d=nd,
        satisfied=bool(stable and nd < 1.0),
        peak_frequency=wpk,
    )
