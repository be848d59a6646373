"""Small discrete-time LTI blocks with state, over a leading batch axis.

Every runtime block here holds its state as an array of shape ``(batch, ...)``, so
one object steps many independent scenarios at once (a single run is a batch of
one). The conventions are those of a sampled-data loop: at instant ``k`` a block
first gives its output ``y[k] = C x[k] + D u[k]`` and is then advanced with
``x[k+1] = A x[k] + B u[k]``.

Contents
--------
- :func:`zoh_matrices`, :func:`foh_matrices`, :func:`discretize`: exact
  discretisation of a continuous ``(A, B, C, D)`` at a step ``h`` (``expm`` of an
  augmented matrix), for a held (ZOH) or a piecewise-linear (FOH) input.
- :func:`tf_to_ss`: scalar transfer function ``num/den`` (highest power first) to
  a state-space realisation (controllable canonical form).
- :class:`DiscreteStateSpace`: the batched stateful block, with python-control
  interop (:meth:`DiscreteStateSpace.to_control`,
  :meth:`DiscreteStateSpace.from_control`).
- :class:`DelayLine`: a batched shift register of ``d`` steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla

from receptance.errors import ModelError, SimulationError, numeric

__all__ = [
    "DelayLine",
    "DiscreteStateSpace",
    "discretize",
    "foh_matrices",
    "tf_to_ss",
    "zoh_matrices",
]


def _matrix(value: Any, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2:
        raise ModelError(f"{name} must be a 2-D matrix, got an array with {a.ndim} dimensions")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name} contains NaN or inf; give finite entries")
    return a


def _check_abcd(
    A: Any, B: Any, C: Any, D: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    A = _matrix(A, "A")
    N = A.shape[0]
    if A.shape != (N, N):
        raise ModelError(f"A must be square, got shape {A.shape}")
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    if B.ndim != 2 or B.shape[0] != N:
        raise ModelError(f"B must have shape ({N}, p), got {B.shape}")
    if C.ndim != 2 or C.shape[1] != N:
        raise ModelError(f"C must have shape (q, {N}), got {C.shape}")
    p, q = B.shape[1], C.shape[0]
    if D.ndim == 0 and D == 0:
        D = np.zeros((q, p))
    if D.shape != (q, p):
        raise ModelError(f"D must have shape ({q}, {p}), got {D.shape}")
    for name, a in (("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(a)):
            raise ModelError(f"{name} contains NaN or inf; give finite entries")
    return A, B, C, D


def _check_step(h: float, name: str = "h") -> float:
    if not np.isfinite(h) or h <= 0:
        raise SimulationError(
            f"the step {name} must be a positive finite number of seconds, got {h}"
        )
    return float(h)


def zoh_matrices(A: Any, B: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = A x + B u`` at step ``h``.

    Parameters
    ----------
    A : array_like, shape (N, N)
    B : array_like, shape (N, p)
    h : float
        Step [s], > 0.

    Returns
    -------
    Ad, Bd : ndarray
        ``Ad = e^{A h}``, ``Bd = int_0^h e^{A s} ds B``, from ``expm`` of
        ``[[A, B], [0, 0]] h``: ``x[k+1] = Ad x[k] + Bd u[k]`` holds exactly when
        ``u`` is constant over ``[k h, (k+1) h)``.
    """
    h = _check_step(h)
    A, B, _, _ = _check_abcd(A, B, np.zeros((0, np.shape(A)[0])), np.zeros((0, np.shape(B)[1])))
    N, p = B.shape
    aug = np.zeros((N + p, N + p))
    aug[:N, :N] = A
    aug[:N, N:] = B
    E = sla.expm(aug * h)
    return E[:N, :N].copy(), E[:N, N:].copy()


def foh_matrices(A: Any, B: Any, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order-hold (piecewise-linear input) matrices at step ``h``.

    For ``u(t) = u[k] + (u[k+1] - u[k]) (t - k h)/h`` on ``[k h, (k+1) h]``,
    ``x[k+1] = Ad x[k] + G0 u[k] + G1 (u[k+1] - u[k])``.

    Parameters
    ----------
    A : array_like, shape (N, N)
        Continuous state matrix.
    B : array_like, shape (N, p)
        Continuous input matrix.
    h : float
        Step [s], > 0.

    Returns
    -------
    Ad, G0, G1 : ndarray
        ``Ad = e^{A h}``, ``G0 = int_0^h e^{A s} ds B`` (the ZOH ``Bd``) and
        ``G1 = (1/h) int_0^h e^{A (h - s)} s ds B``.
    """
    h = _check_step(h)
    A, B, _, _ = _check_abcd(A, B, np.zeros((0, np.shape(A)[0])), np.zeros((0, np.shape(B)[1])))
    N, p = B.shape
    aug = np.zeros((N + 2 * p, N + 2 * p))
    aug[:N, :N] = A
    aug[:N, N : N + p] = B
    aug[N : N + p, N + p :] = np.eye(p) / h
    E = sla.expm(aug * h)
    return E[:N, :N].copy(), E[:N, N : N + p].copy(), E[:N, N + p :].copy()


def discretize(A: Any, B: Any, C: Any, D: Any, h: float, method: str = "zoh") -> DiscreteStateSpace:
    """Discretise a continuous ``(A, B, C, D)`` exactly at step ``h``.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous-time realisation (``D`` may be the scalar 0).
    h : float
        Step [s].
    method : {"zoh", "foh"}
        ``"zoh"``: exact for an input held over each step. ``"foh"``: exact for an
        input linear between samples (triangle hold); the result is then biproper
        (state ``zeta[k] = x[k] - G1 u[k]``, recorded as ``state_offset = G1``), so the
        output at ``k`` uses ``u[k]``. Start it with
        :meth:`DiscreteStateSpace.start` to begin from a continuous state (zero by
        default): a plain :meth:`DiscreteStateSpace.reset` means ``x[0] = G1 u[0]``.

    Returns
    -------
    DiscreteStateSpace
    """
    A, B, C, D = _check_abcd(A, B, C, D)
    if method == "zoh":
        Ad, Bd = zoh_matrices(A, B, h)
        return DiscreteStateSpace(Ad, Bd, C, D, h)
    if method == "foh":
        Ad, G0, G1 = foh_matrices(A, B, h)
        Bd = G0 + Ad @ G1 - G1
        return DiscreteStateSpace(Ad, Bd, C, D + C @ G1, h, state_offset=G1)
    raise ModelError(f"method must be 'zoh' or 'foh', got {method!r}")


def _poly(coeffs: Any, name: str) -> np.ndarray:
    c = np.atleast_1d(np.asarray(coeffs, dtype=float))
    if c.ndim != 1 or c.size == 0:
        raise ModelError(f"{name} must be a 1-D sequence of coefficients, highest power first")
    if not np.all(np.isfinite(c)):
        raise ModelError(f"{name} contains NaN or inf")
    nz = np.flatnonzero(c)
    return c[nz[0] :] if nz.size else np.zeros(1)


def tf_to_ss(num: Any, den: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Realise the scalar transfer function ``num/den`` in controllable canonical form.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first (leading zeros are dropped).
        The transfer function must be proper (``deg num <= deg den``).

    Returns
    -------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, 1)
    C : ndarray, shape (1, N)
    D : ndarray, shape (1, 1)
        With ``N = deg den``; valid in ``s`` or in ``z`` alike.
    """
    num = _poly(num, "num")
    den = _poly(den, "den")
    if not np.any(den):
        raise ModelError("den is the zero polynomial")
    if num.size > den.size:
        raise ModelError(
            f"num/den is improper (degree {num.size - 1} over {den.size - 1}); "
            "give a numerator of degree <= that of the denominator"
        )
    lead = den[0]
    den = den / lead
    num = np.concatenate([np.zeros(den.size - num.size), num / lead])
    N = den.size - 1
    d0 = num[0]
    rest = num[1:] - d0 * den[1:]  # strictly proper part, coefficients of s^{N-1}..s^0
    A = np.zeros((N, N))
    if N:
        A[:-1, 1:] = np.eye(N - 1)
        A[-1, :] = -den[1:][::-1]
    B = np.zeros((N, 1))
    if N:
        B[-1, 0] = 1.0
    C = rest[::-1].reshape(1, N)
    D = np.array([[d0]])
    return A, B, C, D


class DiscreteStateSpace:
    """A discrete-time LTI block ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

    The state carries a leading batch axis: ``state`` has shape ``(batch, N)``,
    inputs ``(batch, p)``, outputs ``(batch, q)``.

    Parameters
    ----------
    A, B, C, D : array_like
        Shapes ``(N, N)``, ``(N, p)``, ``(q, N)``, ``(q, p)`` (``D`` may be 0).
    dt : float
        Sample period [s].
    state_offset : array_like, shape (N, p), optional
        For a block discretised with a first-order hold: the state is
        ``x - state_offset u`` of the continuous state ``x`` (see :meth:`start`).
    """

    def __init__(self, A: Any, B: Any, C: Any, D: Any, dt: float, state_offset: Any = None) -> None:
        A, B, C, D = _check_abcd(A, B, C, D)
        self.dt = _check_step(dt, "dt")
        if state_offset is not None:
            state_offset = np.asarray(state_offset, dtype=float)
            if state_offset.shape != B.shape:
                raise ModelError(
                    f"state_offset must have the shape of B {B.shape}, got {state_offset.shape}"
                )
            state_offset.setflags(write=False)
        self.state_offset = state_offset
        for a in (A, B, C, D):
            a.setflags(write=False)
        self._A, self._B, self._C, self._D = A, B, C, D
        # transposed copies for row-vector (batch-major) products
        self._At = np.ascontiguousarray(A.T)
        self._Bt = np.ascontiguousarray(B.T)
        self._Ct = np.ascontiguousarray(C.T)
        self._Dt = np.ascontiguousarray(D.T)
        self._has_D = bool(np.any(D))
        self.reset(1)

    # --------------------------------------------------------------- properties
    @property
    def A(self) -> np.ndarray:
        """State matrix (read-only)."""
        return self._A

    @property
    def B(self) -> np.ndarray:
        """Input matrix (read-only)."""
        return self._B

    @property
    def C(self) -> np.ndarray:
        """Output matrix (read-only)."""
        return self._C

    @property
    def D(self) -> np.ndarray:
        """Feedthrough matrix (read-only)."""
        return self._D

    @property
    def n_states(self) -> int:
        """Number of states ``N``."""
        return self._A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``p``."""
        return self._B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``q``."""
        return self._C.shape[0]

    @property
    def batch(self) -> int:
        """Current batch size."""
        return self._x.shape[0]

    @property
    def state(self) -> np.ndarray:
        """The state, shape ``(batch, N)`` (a read-only view)."""
        v = self._x.view()
        v.setflags(write=False)
        return v

    def __repr__(self) -> str:
        return (
            f"DiscreteStateSpace(states={self.n_states}, inputs={self.n_inputs}, "
            f"outputs={self.n_outputs}, dt={self.dt:g})"
        )

    # ------------------------------------------------------------------ runtime
    def reset(self, batch: int = 1, x0: Any = None) -> None:
        """Set the state to zero (or ``x0``, shape ``(batch, N)`` or ``(N,)``)."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        self._x = np.zeros((batch, self.n_states))
        self._xn = np.empty_like(self._x)
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float)
            try:
                self._x[...] = np.broadcast_to(x0, self._x.shape)
            except ValueError:
                raise SimulationError(
                    f"x0 has shape {x0.shape}; give ({batch}, {self.n_states}) or "
                    f"({self.n_states},)"
                ) from None

    def start(self, u0: np.ndarray, x0: Any = None) -> None:
        """Set the state from the continuous state ``x0`` (default 0) and the first input.

        For a block with a ``state_offset`` (FOH) the state becomes
        ``x0 - state_offset u0``; otherwise ``x0``. The batch is that of ``u0``.
        """
        u0 = np.asarray(u0, dtype=float)
        if u0.ndim != 2 or u0.shape[1] != self.n_inputs:
            raise SimulationError(f"u0 has shape {u0.shape}, expected (batch, {self.n_inputs})")
        self.reset(u0.shape[0], x0)
        if self.state_offset is not None:
            self._x -= u0 @ self.state_offset.T

    def _check_u(self, u: np.ndarray) -> np.ndarray:
        if u.shape != (self._x.shape[0], self.n_inputs):
            raise SimulationError(
                f"input has shape {np.shape(u)}, expected (batch, p) = "
                f"({self._x.shape[0]}, {self.n_inputs}); call reset(batch) to change the batch"
            )
        return u

    def output(self, u: np.ndarray | None = None) -> np.ndarray:
        """Output ``y[k] = C x[k] + D u[k]``, shape ``(batch, q)``.

        ``u`` may be omitted when ``D = 0``.
        """
        y = self._x @ self._Ct
        if self._has_D:
            if u is None:
                raise SimulationError("this block has a feedthrough D != 0: pass u to output(u)")
            y += self._check_u(np.asarray(u, dtype=float)) @ self._Dt
        return y

    def advance(self, u: np.ndarray) -> None:
        """Advance the state: ``x <- A x + B u``."""
        u = self._check_u(np.asarray(u, dtype=float))
        np.matmul(self._x, self._At, out=self._xn)
        self._xn += u @ self._Bt
        self._x, self._xn = self._xn, self._x

    def step(self, u: np.ndarray) -> np.ndarray:
        """Return ``y[k]`` for input ``u[k]`` and advance to ``k + 1``."""
        y = self.output(u)
        self.advance(u)
        return y

    def simulate(self, u: Any) -> np.ndarray:
        """Run from the current state over an input sequence.

        Parameters
        ----------
        u : array_like, shape (steps, batch, p)

        Returns
        -------
        ndarray, shape (steps, batch, q)
        """
        u = np.asarray(u, dtype=float)
        out = np.empty((u.shape[0], self.batch, self.n_outputs))
        for k in range(u.shape[0]):
            out[k] = self.step(u[k])
        return out

    # ------------------------------------------------------------------ analysis
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (the realised poles)."""
        if self.n_states == 0:
            return np.zeros(0, dtype=complex)
        return np.linalg.eigvals(self._A).astype(complex)

    def spectral_radius(self) -> float:
        """``max |eig(A)|`` (0 for a static gain)."""
        p = self.poles()
        return float(np.max(np.abs(p))) if p.size else 0.0

    def frequency_response(self, z: complex | np.ndarray) -> np.ndarray:
        """``C (z I - A)^-1 B + D`` at one or more points, shape ``z.shape + (q, p)``."""
        z_arr = np.asarray(z, dtype=complex)
        N = self.n_states
        Z = z_arr[..., None, None] * np.eye(N) - self._A
        rhs = np.broadcast_to(self._B.astype(complex), Z.shape[:-1] + (self.n_inputs,))
        return self._C @ np.linalg.solve(Z, rhs) + self._D

    def repeat(self, channels: int) -> DiscreteStateSpace:
        """The same block applied independently to ``channels`` signals (``I ⊗ sys``)."""
        eye = np.eye(int(channels))
        return DiscreteStateSpace(
            np.kron(eye, self._A),
            np.kron(eye, self._B),
            np.kron(eye, self._C),
            np.kron(eye, self._D),
            self.dt,
            state_offset=None if self.state_offset is None else np.kron(eye, self.state_offset),
        )

    # ------------------------------------------------------------------ interop
    @classmethod
    def from_tf(cls, num: Any, den: Any, dt: float) -> DiscreteStateSpace:
        """Scalar ``num(z)/den(z)`` (highest power first) as a block, see :func:`tf_to_ss`."""
        return cls(*tf_to_ss(num, den), dt)

    def to_control(self) -> Any:
        """python-control ``StateSpace`` with the same matrices and ``dt``."""
        import control

        return control.ss(self._A, self._B, self._C, self._D, self.dt)

    @classmethod
    def from_control(cls, sys: Any, dt: float | None = None) -> DiscreteStateSpace:
        """Build from a python-control ``StateSpace`` or ``TransferFunction``.

        Parameters
        ----------
        sys : control.StateSpace or control.TransferFunction
            A discrete system (``sys.dt`` a number, or ``True`` when ``dt`` is
            given), or a continuous one, which is then ZOH-discretised at ``dt``.
        dt : float, optional
            Required for a continuous ``sys`` or one with an unspecified period.
        """
        import control

        if isinstance(sys, control.TransferFunction):
            if sys.ninputs == 1 and sys.noutputs == 1:
                num = np.asarray(sys.num[0][0], dtype=float)
                den = np.asarray(sys.den[0][0], dtype=float)
                A, B, C, D = tf_to_ss(num, den)
            else:
                ss = control.ss(sys)
                A, B, C, D = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C, ss.D))
        elif isinstance(sys, control.StateSpace):
            A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
        else:
            raise ModelError(
                f"expected a control.StateSpace or control.TransferFunction, got {type(sys)!r}"
            )
        sys_dt = sys.dt
        if sys_dt is None or sys_dt == 0:
            if sys_dt is None and dt is None:
                raise ModelError("the system has no sample period; pass dt")
            if dt is None:
                raise ModelError("the system is continuous-time; pass dt to discretise it (ZOH)")
            if sys_dt is None:
                return cls(A, B, C, D, dt)
            return discretize(A, B, C, D, dt, "zoh")
        if sys_dt is True:
            if dt is None:
                raise ModelError("the system's sample period is unspecified (dt=True); pass dt")
            return cls(A, B, C, D, dt)
        if dt is not None and not np.isclose(float(dt), float(sys_dt), rtol=1e-9, atol=0):
            raise ModelError(f"dt={dt} disagrees with the system's sample period {sys_dt}")
        return cls(A, B, C, D, float(sys_dt))


class DelayLine:
    """A batched shift register: :meth:`step` returns what was pushed ``steps`` calls ago.

    Parameters
    ----------
    steps : int
        Delay ``d >= 0`` in samples.
    width : int
        Signals per batch entry.

    Notes
    -----
    A ring buffer of shape ``(d, batch, width)``; a step costs one slice copy
    whatever ``d`` is. The initial content is zero (or ``fill``).
    """

    def __init__(self, steps: int, width: int) -> None:
        for name, v in (("steps", steps), ("width", width)):
            numeric(v, name, SimulationError)
        if int(steps) != steps or steps < 0:
            raise SimulationError(f"a delay line needs a whole number of steps >= 0, got {steps}")
        if int(width) != width or width < 1:
            raise SimulationError(f"width must be a positive integer, got {width}")
        self.steps = int(steps)
        self.width = int(width)
        self.reset(1)

    def reset(self, batch: int = 1, fill: Any = None) -> None:
        """Empty the line (zeros, or ``fill`` broadcast to every slot)."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        self._buf = np.zeros((self.steps, batch, self.width))
        if fill is not None:
            self._buf[...] = np.asarray(fill, dtype=float)
        self._pos = 0

    @property
    def batch(self) -> int:
        """Current batch size."""
        return self._buf.shape[1]

    def _check(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape != (self._buf.shape[1], self.width):
            raise SimulationError(
                f"delay-line input has shape {u.shape}, expected ({self._buf.shape[1]}, "
                f"{self.width}); call reset(batch) to change the batch"
            )
        return u

    def peek(self) -> np.ndarray:
        """The value the next :meth:`step` returns (pushed ``d`` calls ago), read-only.

        Needs ``steps >= 1``.
        """
        if self.steps == 0:
            raise SimulationError("a zero-length delay line has nothing stored; use step(u)")
        v = self._buf[self._pos].view()
        v.setflags(write=False)
        return v

    def push(self, u: np.ndarray) -> None:
        """Store ``u`` and drop the oldest value (no-op for ``steps = 0``)."""
        u = self._check(u)
        if self.steps:
            self._buf[self._pos] = u
            self._pos = (self._pos + 1) % self.steps

    def step(self, u: np.ndarray) -> np.ndarray:
        """Push ``u[k]`` and return ``u[k - d]`` (a new array)."""
        u = self._check(u)
        if self.steps == 0:
            return u.copy()
        out = self._buf[self._pos].copy()
        self._buf[self._pos] = u
        self._pos = (self._pos + 1) % self.steps
        return out
