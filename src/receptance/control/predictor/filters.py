"""FSP filter design from receptances (Appendix B with ERRATA E31-E37): pure functions.

- :func:`design_continuous_filter` -- ``phi(s) = (1 + a_1 s + ... + a_k s^k) /
  (tau_f s + 1)^(k+1)``, ``k = 2 v``, with ``1 - phi(j w_i) e^{-j w_i tau} = 0``
  for ``v`` resonances (B.1-B.6, sign pattern of B.6 corrected as E35);
  :class:`ContinuousFilter`.
- :func:`design_discrete_filter` -- ``phi(z) = (z^m + b_1 z^(m-1) + ... + b_m) /
  (z - a)^m`` with ``phi(1) = 1`` and ``1 - z^-l phi(z) = 0`` at each pole to
  cancel (B.7-B.11 corrected as E31-E34), ``m = (number of poles) + 1``;
  :class:`DiscreteFilter`.
- :func:`poles_to_cancel`, :func:`check_interpolation`; :func:`delay_steps` (a delay as a
  whole number of steps).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb, factorial
from typing import Any, ClassVar

import numpy as np

from receptance.errors import DesignError, SimulationError, numeric
from receptance.models.lti import tf_to_ss

__all__ = [
    "ContinuousFilter",
    "DiscreteFilter",
    "check_interpolation",
    "delay_steps",
    "design_continuous_filter",
    "design_discrete_filter",
    "poles_to_cancel",
]

_WHOLE_RTOL = 1e-9
_COND_MAX = 1e13


def _fmt_complex(z: complex) -> str:
    """A string that ``complex()`` parses back exactly."""
    z = complex(z)
    return f"{z.real:.17g}{z.imag:+.17g}j"


def delay_steps(delay: float, step: float, delay_name: str = "delay", step_name: str = "h") -> int:
    """``delay / step`` as a whole number, or raise :class:`SimulationError`.

    Parameters
    ----------
    delay : float
        Delay [s], >= 0.
    step : float
        Step [s], > 0.
    delay_name, step_name : str
        Names used in the message.

    Returns
    -------
    int
        ``d`` with ``|delay - d step| <= 1e-9 max(delay, step)``.
    """
    delay = float(delay)
    step = float(step)
    if not np.isfinite(step) or step <= 0:
        raise SimulationError(f"{step_name} must be a positive finite step [s], got {step}")
    if not np.isfinite(delay) or delay < 0:
        raise SimulationError(f"{delay_name} must be finite and >= 0 [s], got {delay}")
    d = round(delay / step)
    if abs(delay - d * step) > _WHOLE_RTOL * max(delay, step):
        raise SimulationError(
            f"{delay_name} = {delay:.12g} s is not a whole multiple of {step_name} = "
            f"{step:.12g} s (ratio {delay / step:.12g}); choose {step_name} that divides "
            f"{delay_name}"
        )
    return int(d)


# =============================================================================
# continuous-time filter (Appendix B.1)
# =============================================================================
@dataclass(frozen=True, eq=False)
class ContinuousFilter:
    """The continuous FSP filter ``phi(s)`` of eq. (2.47)/(B.1).

    Attributes
    ----------
    num, den : ndarray
        Coefficients in ``s``, highest power first. ``num = [a_k, ..., a_1, 1]``,
        ``den`` is ``(tau_f s + 1)^(k+1)`` expanded.
    tau : float
        Delay the filter was designed for [s].
    tau_f : float
        Filter time constant [s].
    resonances : tuple of float
        The frequencies ``w_i`` [rad/s] where ``1 - phi(j w) e^{-j w tau} = 0``.
    residuals : dict
        ``{"interpolation": [|1 - phi(j w_i) e^{-j w_i tau}|, ...], "dc": |phi(0) - 1|}``.
    """

    num: np.ndarray
    den: np.ndarray
    tau: float
    tau_f: float
    resonances: tuple[float, ...]
    residuals: dict[str, Any] = field(default_factory=dict)
    domain: ClassVar[str] = "s"

    @property
    def order(self) -> int:
        """Numerator degree ``k = 2 v`` (the denominator has degree ``k + 1``)."""
        return len(self.num) - 1

    @property
    def coefficients(self) -> np.ndarray:
        """``[a_1, ..., a_k]`` of eq. (B.1)."""
        return self.num[::-1][1:].copy()

    def __call__(self, s: complex | np.ndarray) -> np.ndarray:
        """``phi(s)`` at one or more points."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def to_control(self) -> Any:
        """python-control ``TransferFunction`` (continuous time)."""
        import control

        return control.tf(self.num, self.den)

    def ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A continuous state-space realisation ``(A, B, C, D)`` (controllable form)."""
        return tf_to_ss(self.num, self.den)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (coefficients highest power first)."""
        return {
            "domain": "s",
            "num": [float(c) for c in self.num],
            "den": [float(c) for c in self.den],
            "tau": float(self.tau),
            "tau_f": float(self.tau_f),
            "resonances": [float(w) for w in self.resonances],
            "residuals": _json_residuals(self.residuals),
        }


def _json_residuals(res: dict[str, Any]) -> dict[str, Any]:
    return {
        "interpolation": [float(r) for r in res.get("interpolation", [])],
        "dc": float(res.get("dc", 0.0)),
    }


def design_continuous_filter(tau: float, tau_f: float, resonances: Any) -> ContinuousFilter:
    """Design ``phi(s) = (1 + a_1 s + ... + a_k s^k) / (tau_f s + 1)^(k+1)`` (Appendix B.1).

    The ``k = 2 v`` coefficients solve ``1 - phi(j w_i) e^{-j w_i tau} = 0`` at each of
    the ``v`` resonances, i.e. ``1 + sum_l a_l (j w_i)^l = (j tau_f w_i + 1)^(k+1)
    e^{j w_i tau} = sigma_i + j beta_i`` (B.2-B.5), split into real and imaginary
    parts. The rows of B.6 are ``Re (j w)^l`` and ``Im (j w)^l``, which gives the sign
    pattern ``[0, -w^2, 0, +w^4, 0, -w^6, ...]`` (ERRATA E35; the printed ``-w^4``
    is wrong). ``phi(0) = 1`` holds by construction.

    Parameters
    ----------
    tau : float
        Input delay [s], >= 0.
    tau_f : float
        Filter time constant [s], > 0 (trade-off robustness / disturbance rejection).
    resonances : float or sequence of float
        Distinct positive frequencies ``w_i`` [rad/s] to cancel (undamped or poorly
        damped modes). May be empty: ``phi = 1/(tau_f s + 1)``.

    Returns
    -------
    ContinuousFilter

    Raises
    ------
    DesignError
        ``tau_f <= 0``, ``tau < 0``, a resonance ``<= 0`` or repeated, or an
        ill-conditioned system (resonances too close together).
    """
    tau = float(numeric(tau, "tau", DesignError))
    tau_f = float(numeric(tau_f, "tau_f", DesignError))
    if not np.isfinite(tau) or tau < 0:
        raise DesignError(f"tau must be a finite delay >= 0 [s], got {tau}")
    if not np.isfinite(tau_f) or tau_f <= 0:
        raise DesignError(f"tau_f must be > 0 [s] (the filter time constant), got {tau_f}")
    w = np.atleast_1d(numeric(resonances, "resonances", DesignError)).ravel()
    if not np.all(np.isfinite(w)):
        raise DesignError(f"resonances must be finite, got {w.tolist()}")
    if np.any(w <= 0):
        raise DesignError(
            f"resonances must be > 0 rad/s, got {w.tolist()}; a resonance at 0 is the DC "
            "condition phi(0) = 1, which always holds"
        )
    ws = np.sort(w)
    if ws.size > 1 and np.any(np.diff(ws) <= 1e-9 * ws[1:]):
        raise DesignError(f"resonances must be distinct, got {w.tolist()}; give each once")
    v = w.size
    k = 2 * v
    if v:
        wref = float(np.max(w))
        ell = np.arange(1, k + 1)
        powers = (1j * w[:, None] / wref) ** ell[None, :]  # scaled unknowns a_l wref^l
        target = (1j * tau_f * w + 1) ** (k + 1) * np.exp(1j * w * tau)
        rows = np.empty((k, k))
        rhs = np.empty(k)
        rows[0::2] = powers.imag
        rows[1::2] = powers.real
        rhs[0::2] = target.imag
        rhs[1::2] = target.real - 1.0
        cond = np.linalg.cond(rows)
        if not np.isfinite(cond) or cond > _COND_MAX:
            raise DesignError(
                f"the interpolation conditions at w = {w.tolist()} are ill-conditioned "
                f"(condition number {cond:.3g}); use fewer or better separated resonances"
            )
        a = np.linalg.solve(rows, rhs) / wref**ell
    else:
        a = np.zeros(0)
    num = np.concatenate([a[::-1], [1.0]])
    den = np.array([comb(k + 1, i) * tau_f ** (k + 1 - i) for i in range(k + 2)], dtype=float)
    filt = ContinuousFilter(
        num=num, den=den, tau=tau, tau_f=tau_f, resonances=tuple(float(x) for x in w)
    )
    object.__setattr__(filt, "residuals", check_interpolation(filt))
    return filt


# =============================================================================
# discrete-time filter (Appendix B.2)
# =============================================================================
@dataclass(frozen=True, eq=False)
class DiscreteFilter:
    """The discrete FSP filter ``phi(z)`` of eq. (B.7), corrected (E31).

    Attributes
    ----------
    num : ndarray
        ``[1, b_1, ..., b_m]`` (powers of ``z``, highest first).
    den : ndarray
        ``(z - a)^m`` expanded, highest power first.
    delay_steps : int
        ``l = tau / Ts``.
    a : float
        Filter pole, ``0 < a < 1``.
    poles : ndarray of complex
        The cancelled z-plane poles, conjugates included.
    Ts : float or None
        Sample time [s] if known (for :meth:`to_control`).
    dc_order : int
        Multiplicity of the zero of ``1 - z^-l phi(z)`` at ``z = 1`` (1 = ``phi(1) = 1``).
    residuals : dict
        ``{"interpolation": [|1 - p^-l phi(p)|, ...], "dc": |phi(1) - 1|}``.
    """

    num: np.ndarray
    den: np.ndarray
    delay_steps: int
    a: float
    poles: np.ndarray
    Ts: float | None = None
    dc_order: int = 1
    residuals: dict[str, Any] = field(default_factory=dict)
    domain: ClassVar[str] = "z"

    @property
    def order(self) -> int:
        """``m``, the degree of numerator and denominator."""
        return len(self.den) - 1

    @property
    def coefficients(self) -> np.ndarray:
        """``[b_1, ..., b_m]`` of eq. (B.7)."""
        return self.num[1:].copy()

    def __call__(self, z: complex | np.ndarray) -> np.ndarray:
        """``phi(z)`` at one or more points."""
        z = np.asarray(z, dtype=complex)
        return np.polyval(self.num, z) / np.polyval(self.den, z)

    def error_polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """``1 - z^-l phi(z) = P(z) / Q(z)`` with ``Q = z^l (z - a)^m``.

        Returns
        -------
        P, Q : ndarray
            Coefficients, highest power first (both of degree ``l + m``). ``P``
            vanishes at every cancelled pole and at ``z = 1``.
        """
        Q = np.concatenate([self.den, np.zeros(self.delay_steps)])
        P = np.polysub(Q, self.num)
        return np.asarray(P, dtype=float), Q

    def phi_s(self) -> tuple[np.ndarray, np.ndarray]:
        """``phi_s(z) = (1 - z^-l phi(z)) / beta(z)`` of eq. (2.57).

        ``beta(z)`` is the monic polynomial whose roots are :attr:`poles`.

        Returns
        -------
        num, den : ndarray
            ``P(z) / beta(z)`` (exact polynomial division, remainder dropped; it is
            at rounding level) and ``z^l (z - a)^m``, highest power first.
        """
        P, Q = self.error_polynomials()
        beta = np.real(np.poly(self.poles)) if self.poles.size else np.ones(1)
        quo, _ = np.polydiv(P, beta)
        return np.asarray(quo, dtype=float), Q

    def to_control(self) -> Any:
        """python-control ``TransferFunction`` in ``z`` (``dt = Ts``, or ``True`` if unknown)."""
        import control

        return control.tf(self.num, self.den, self.Ts if self.Ts is not None else True)

    def ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A discrete state-space realisation ``(A, B, C, D)`` in chain (Jordan) form.

        ``phi(z) = c_m + sum_j c_(m-j) (z - a)^-j`` with ``c_i`` the Taylor
        coefficients of the numerator at ``a``; state ``s_j = u / (z - a)^j``:
        ``A = a I + (ones below the diagonal)``, ``B = e_1``. Its entries are exact
        (``a`` and 1), which keeps the ``m``-fold pole at ``a`` well conditioned,
        unlike a companion form.
        """
        m = self.order
        c = np.array(
            [
                np.polyval(np.polyder(self.num, i), self.a) / factorial(i)
                if i
                else np.polyval(self.num, self.a)
                for i in range(m + 1)
            ]
        )
        A = self.a * np.eye(m) + np.eye(m, k=-1)
        B = np.zeros((m, 1))
        if m:
            B[0, 0] = 1.0
        C = c[m - 1 :: -1].reshape(1, m) if m else np.zeros((1, 0))
        D = np.array([[c[m]]])
        return A, B, C, D

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (coefficients highest power first; poles as strings)."""
        return {
            "domain": "z",
            "num": [float(c) for c in self.num],
            "den": [float(c) for c in self.den],
            "delay_steps": int(self.delay_steps),
            "a": float(self.a),
            "Ts": None if self.Ts is None else float(self.Ts),
            "poles": [_fmt_complex(p) for p in self.poles],
            "dc_order": int(self.dc_order),
            "residuals": _json_residuals(self.residuals),
        }


def _normalise_poles(poles: Any) -> np.ndarray:
    raw = np.atleast_1d(np.asarray(poles, dtype=complex)).ravel()
    if not np.all(np.isfinite(raw)):
        raise DesignError("poles to cancel must be finite z-plane values")
    tol = 1e-9
    # repeats: the same value twice (a conjugate given with its partner is fine)
    for i, p in enumerate(raw):
        for q in raw[:i]:
            if abs(p - q) <= tol * max(1.0, abs(p)):
                raise DesignError(
                    f"pole {_fmt_complex(p)} is given twice; give each pole once "
                    "(a conjugate pair may be given by one member); repeated poles cannot "
                    "be cancelled by this filter"
                )
    out: list[complex] = []
    for p in raw:
        scale = max(1.0, abs(p))
        p = complex(p.real, 0.0) if abs(p.imag) <= tol * scale else complex(p)
        for c in (p, np.conj(p)):
            if not any(abs(c - q) <= tol * scale for q in out):
                out.append(complex(c))
    # pair ordering: positive imaginary part first
    res = np.asarray(out, dtype=complex)
    if res.size:
        order = np.lexsort((-res.imag, np.round(res.real, 12), np.round(np.abs(res), 12)))
        res = res[order]
    return res


def design_discrete_filter(
    poles: Any,
    delay_steps: int,
    a: float,
    *,
    Ts: float | None = None,
    order: int | None = None,
) -> DiscreteFilter:
    """Design ``phi(z) = (z^m + b_1 z^(m-1) + ... + b_m) / (z - a)^m`` (Appendix B.2).

    The coefficients solve (B.11, with B.7, B.8, B.10 corrected as ERRATA E31-E33):
    ``1 + b_1 + ... + b_m = (1 - a)^m`` (``phi(1) = 1``) and, for each pole ``p`` to
    cancel, ``p^m + b_1 p^(m-1) + ... + b_m = p^l (p - a)^m``, i.e.
    ``1 - p^-l phi(p) = 0``. A complex pole brings its conjugate (given or not),
    and the pair gives two real equations, so the ``b`` are real.

    Parameters
    ----------
    poles : array_like of complex
        z-plane poles to cancel (unstable or poorly damped plant poles), e.g. from
        :func:`poles_to_cancel`. May be empty (then ``phi = 1``).
    delay_steps : int
        ``l = tau / Ts >= 1``.
    a : float
        Filter pole, ``0 < a < 1``; ``a = e^{-Ts / T_f}`` for a time constant ``T_f``.
    Ts : float, optional
        Sample time [s], stored for :meth:`DiscreteFilter.to_control` and checked
        by :class:`DiscreteFSP`.
    order : int, optional
        ``m``; default ``(number of poles) + 1`` as in the dissertation. A larger
        ``m`` (an extension) spends the extra freedom on a zero of higher
        multiplicity of ``1 - z^-l phi(z)`` at ``z = 1`` (rejection of ramps and
        higher-order polynomial disturbances).

    Returns
    -------
    DiscreteFilter

    Raises
    ------
    DesignError
        ``a`` outside ``(0, 1)``, ``delay_steps < 1``, a repeated pole, a pole at 0
        or at ``z = 1``, more poles than ``order - 1``, or an ill-conditioned system.
    """
    a = float(numeric(a, "a", DesignError))
    if not np.isfinite(a) or not 0 < a < 1:
        raise DesignError(f"a must lie strictly between 0 and 1, got {a}")
    if int(delay_steps) != delay_steps or delay_steps < 1:
        raise DesignError(
            f"delay_steps must be a whole number >= 1 (l = tau / Ts), got {delay_steps}; "
            "without delay no predictor is needed"
        )
    l = int(delay_steps)
    if Ts is not None and (not np.isfinite(Ts) or Ts <= 0):
        raise DesignError(f"Ts must be a positive sample time [s], got {Ts}")
    p = _normalise_poles(poles)
    for q in p:
        if abs(q) < 1e-12:
            raise DesignError("a pole at z = 0 cannot be cancelled (z^-l is singular there)")
        if abs(q - 1) <= 1e-9:
            raise DesignError(
                "a pole at z = 1 (s = 0: a rigid-body mode or integrator) coincides with the "
                "condition phi(1) = 1 and cannot be cancelled by this filter"
            )
    L = p.size
    if order is not None and int(order) != order:
        raise DesignError(f"order must be a whole number, got {order}")
    m = L + 1 if order is None else int(order)
    if m < L + 1:
        raise DesignError(
            f"{L} poles to cancel need a filter of order m >= {L + 1} (m - 1 poles at most "
            f"for order m); got order={m}: raise the order or cancel fewer poles"
        )
    dc_order = m - L
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    # DC conditions: d^q/dz^q [z^l (z - a)^m - N(z)] = 0 at z = 1, q = 0..dc_order-1
    P0 = np.concatenate([np.array([comb(m, i) * (-a) ** i for i in range(m + 1)]), np.zeros(l)])
    zm = np.zeros(m + 1)
    zm[0] = 1.0
    for q in range(dc_order):
        # unknown b_j multiplies z^(m-j), j = 1..m
        row = np.array([_falling(m - j, q) for j in range(1, m + 1)], dtype=float)
        target = np.polyval(np.polyder(P0, q) if q else P0, 1.0) - np.polyval(
            np.polyder(zm, q) if q else zm, 1.0
        )
        rows.append(row)
        rhs.append(float(target))
    for q in p:
        if q.imag < 0:
            continue  # its conjugate (present) gives the same two real equations
        row_c = q ** np.arange(m - 1, -1, -1)
        t = q**l * (q - a) ** m - q**m
        rows.append(row_c.real)
        rhs.append(float(t.real))
        if q.imag > 0:
            rows.append(row_c.imag)
            rhs.append(float(t.imag))
    Amat = np.asarray(rows)
    bvec = np.asarray(rhs)
    if Amat.shape != (m, m):  # pragma: no cover - guarded by the counting above
        raise DesignError(f"internal: {Amat.shape[0]} conditions for {m} coefficients")
    scale = np.max(np.abs(Amat), axis=1, keepdims=True)
    cond = np.linalg.cond(Amat / scale)
    if not np.isfinite(cond) or cond > _COND_MAX:
        raise DesignError(
            f"the cancellation conditions are ill-conditioned (condition number {cond:.3g}); "
            "poles too close to each other or to z = 1"
        )
    b = np.linalg.solve(Amat / scale, bvec / scale[:, 0])
    num = np.concatenate([[1.0], b])
    den = np.array([comb(m, i) * (-a) ** i for i in range(m + 1)], dtype=float)
    filt = DiscreteFilter(
        num=num,
        den=den,
        delay_steps=l,
        a=a,
        poles=p,
        Ts=None if Ts is None else float(Ts),
        dc_order=dc_order,
    )
    object.__setattr__(filt, "residuals", check_interpolation(filt))
    p.setflags(write=False)
    return filt


def _falling(n: int, q: int) -> float:
    """Coefficient of ``z^(n - q)`` in ``d^q/dz^q z^n`` (0 when ``q > n``)."""
    out = 1.0
    for i in range(q):
        out *= n - i
    return out


def poles_to_cancel(system: Any, Ts: float, margin: float = 0.0) -> np.ndarray:
    """z-plane poles ``e^{lambda Ts}`` of the eigenvalues with ``Re lambda >= -margin``.

    Parameters
    ----------
    system : ReceptanceModel
        Anything with ``eig()`` (e.g. :class:`~receptance.models.system.SecondOrderSystem`).
    Ts : float
        Sample time [s].
    margin : float
        ``>= 0``; 0 selects unstable and undamped eigenvalues (``Re lambda >= 0``,
        to rounding); a positive margin also selects poorly damped ones.

    Returns
    -------
    ndarray of complex
        Conjugates paired (positive imaginary part first).
    """
    if not np.isfinite(Ts) or Ts <= 0:
        raise DesignError(f"Ts must be a positive sample time [s], got {Ts}")
    if not np.isfinite(margin) or margin < 0:
        raise DesignError(f"margin must be >= 0 [1/s], got {margin}")
    from receptance.models.system import as_model

    lam = np.asarray(as_model(system).eig().values, dtype=complex)
    tol = 1e-9 * np.maximum(1.0, np.abs(lam))
    sel = lam[lam.real >= -margin - tol]
    return np.exp(sel * Ts)


def check_interpolation(
    filt: ContinuousFilter | DiscreteFilter, points: Any = None
) -> dict[str, Any]:
    """Residuals of the interpolation conditions of an FSP filter.

    Parameters
    ----------
    filt : ContinuousFilter or DiscreteFilter
    points : array_like, optional
        Frequencies ``w`` [rad/s] (continuous) or z-plane points (discrete); by
        default the design points.

    Returns
    -------
    dict
        ``"interpolation"``: ndarray of ``|1 - phi(j w) e^{-j w tau}|`` or
        ``|1 - p^-l phi(p)|``; ``"dc"``: ``|phi(0) - 1|`` or ``|phi(1) - 1|``.
    """
    if isinstance(filt, ContinuousFilter):
        w = np.asarray(filt.resonances if points is None else points, dtype=float).ravel()
        s = 1j * w
        r = np.abs(1 - filt(s) * np.exp(-s * filt.tau))
        dc = abs(complex(filt(0.0)) - 1)
        return {"interpolation": r, "dc": float(dc)}
    if isinstance(filt, DiscreteFilter):
        z = np.asarray(filt.poles if points is None else points, dtype=complex).ravel()
        r = np.abs(1 - z ** (-float(filt.delay_steps)) * filt(z))
        dc = abs(complex(filt(1.0)) - 1)
        return {"interpolation": r, "dc": float(dc)}
    raise DesignError(f"expected a ContinuousFilter or DiscreteFilter, got {type(filt)!r}")
