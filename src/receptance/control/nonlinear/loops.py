"""The linear loop seen by one dead zone, so that harmonic balance reads ``N(A) L = -1``.

The virtual control is ``v = F x' + G x`` (positive feedback sign); for the delay-free
receptance loop ``L(j omega) = -(j omega F + G) H(j omega) B`` (eq. 2.39). ``omega`` is in
rad/s, also for sampled loops (``z = exp(j omega Ts)``).

- :class:`Loop`; :func:`delay_free_loop` (2.39, optionally times ``exp(-j omega tau)``),
  :func:`sampled_loop` (ZOH), :func:`predictor_loop` (the discrete FSP, ERRATA E16),
  :func:`loop_from_callable` (any ``L(j omega)``);
- :func:`nyquist_unstable_count` -- unstable closed-loop poles of ``1 + k L = 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.control.nonlinear._checks import _positive_scalar
from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem, as_matrix

__all__ = [
    "Loop",
    "delay_free_loop",
    "loop_from_callable",
    "nyquist_unstable_count",
    "predictor_loop",
    "sampled_loop",
]


@dataclass(frozen=True)
class Loop:
    """The linear part seen by one dead zone, so that harmonic balance reads ``N(A) L = -1``.

    Attributes
    ----------
    response : callable
        ``omega -> L`` (complex, vectorised over an array of ``omega`` in rad/s). For a sampled
        loop it is ``L(exp(j omega Ts))``.
    name : str
        Short name (``"delay-free"``, ``"predictor"``, ...).
    Ts : float or None
        Sample time of a sampled loop; ``None`` for continuous time.
    omega : ndarray or None
        Frequency grid on which crossings are searched (rad/s).
    unstable_count : callable or None
        ``k -> number of unstable closed-loop poles`` when the dead zone is replaced by the gain
        ``k`` (exact, from a state-space or polynomial form); used to decide limit-cycle stability.
    open_loop_unstable : int or None
        Unstable poles of ``L`` (right half plane / outside the unit circle), for a Nyquist count.
    input_index : int
        The input whose dead zone is analysed (the others are taken as linear, unit gain).
    description : str
        What the loop is, for reports.
    """

    response: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"
    Ts: float | None = None
    omega: np.ndarray | None = None
    unstable_count: Callable[[float], int] | None = None
    open_loop_unstable: int | None = None
    input_index: int = 0
    description: str = ""

    def __call__(self, omega: Any) -> np.ndarray:
        """``L`` at the frequencies ``omega`` [rad/s]."""
        return np.asarray(self.response(np.asarray(omega, dtype=float)), dtype=complex)

    @property
    def is_discrete(self) -> bool:
        """True for a sampled loop."""
        return self.Ts is not None

    def grid(self) -> np.ndarray:
        """The frequency grid used for the crossing search [rad/s]."""
        if self.omega is not None:
            return np.asarray(self.omega, dtype=float)
        if self.Ts is not None:
            wn = np.pi / self.Ts
            return np.linspace(wn * 1e-5, wn * (1 - 1e-9), 20001)
        return np.logspace(-3, 3, 20001)


def _gains(system: SecondOrderSystem, F: Any, G: Any) -> tuple[np.ndarray, np.ndarray]:
    n, m = system.n, system.m
    if np.ndim(F) == 1 and m == 1:
        F = np.asarray(F)[None, :]
    if np.ndim(G) == 1 and m == 1:
        G = np.asarray(G)[None, :]
    return as_matrix(F, "F", (m, n)), as_matrix(G, "G", (m, n))


def _check_index(system: SecondOrderSystem, input_index: int) -> int:
    i = int(input_index)
    if not 0 <= i < system.m:
        raise ModelError(f"input_index {input_index} out of range: the system has m={system.m}")
    return i


def _reduce(T: np.ndarray, i: int) -> np.ndarray:
    """Loop of input ``i`` with the other inputs linear: ``e_i^T (I - T E)^-1 T e_i``.

    ``T`` is the map ``u_bar -> v`` (shape ``(..., m, m)``); ``E`` zeroes column ``i``.
    """
    m = T.shape[-1]
    if m == 1:
        return T[..., 0, 0]
    E = np.eye(m)
    E[i, i] = 0.0
    rhs = T[..., :, i : i + 1]
    sol = np.linalg.solve(np.eye(m) - T @ E, rhs)
    return sol[..., i, 0]


def _continuous_grid(system: SecondOrderSystem, delay: float = 0.0) -> np.ndarray:
    lam = system.poles
    wn = np.abs(lam)
    lo = max(1e-4, 0.01 * float(np.min(wn[wn > 0]))) if np.any(wn > 0) else 1e-3
    hi = 50.0 * max(1.0, float(np.max(wn)))
    parts = [np.logspace(np.log10(lo), np.log10(hi), 8001)]
    for z in lam:
        wd, sig = abs(z.imag), max(abs(z.real), 1e-6 * max(abs(z), 1e-9))
        if wd > 0:
            parts.append(np.linspace(max(lo, wd - 20 * sig), wd + 20 * sig, 801))
    if delay > 0:
        parts.append(np.arange(lo, hi, np.pi / (16 * delay)))
    return np.unique(np.concatenate(parts))


def delay_free_loop(
    system: SecondOrderSystem, F: Any, G: Any, *, delay: float = 0.0, input_index: int = 0
) -> Loop:
    """Continuous receptance loop ``L(j omega) = -(j omega F + G) H(j omega) B e^{-j omega tau}``.

    With ``delay = 0`` this is eq. (2.39), the loop of an ideal predictor. For ``m > 1`` the
    loop of input ``input_index`` is returned with the other inputs linear (their dead zones
    replaced by unit gain): ``L_i = -e_i^T (I - T E_i)^-1 T e_i`` with ``T = (sF + G) H B``.

    Parameters
    ----------
    system : SecondOrderSystem
        The plant.
    F, G : array_like, shape (m, n) (or (n,) for m = 1)
        Gains of ``v = F x' + G x``.
    delay : float, optional
        Input delay ``tau`` [s] with no predictor (``"delayed"`` loop); default 0.
    input_index : int, optional
        Input whose dead zone is analysed.

    Returns
    -------
    Loop
        With an exact closed-loop pole count (eigenvalues of ``M s^2 + (C - B D_k F) s +
        K - B D_k G``) when ``delay = 0``, else a Nyquist count (``m = 1``).
    """
    F, G = _gains(system, F, G)
    i = _check_index(system, input_index)
    tau = float(delay)
    if not np.isfinite(tau) or tau < 0:
        raise ModelError(f"delay must be finite and >= 0, got {delay}")

    # a plant pole on the imaginary axis lies on the Nyquist contour: step around it (the
    # contour runs sigma to its right, so such a pole counts as stable; sigma is 1e-7 of the
    # plant's frequency scale, far below any damping a closed-loop pole can have here)
    scale = max(1.0, float(np.max(np.abs(system.poles))))
    on_axis = bool(np.any(np.abs(system.poles.real) <= 1e-9 * scale))
    sigma = 1e-7 * scale if (tau > 0 and on_axis) else 0.0

    def response(omega: np.ndarray) -> np.ndarray:
        s = sigma + 1j * np.asarray(omega, dtype=float)
        HB = system.receptance_input(s)  # (..., n, m)
        T = (s[..., None, None] * F + G) @ HB  # (..., m, m)
        if tau > 0:
            T = T * np.exp(-s * tau)[..., None, None]
        return -_reduce(T, i)

    unstable_count = None
    open_unstable = None
    if tau == 0:

        def unstable_count(k: float) -> int:
            d = np.ones(system.m)
            d[i] = k
            BD = system.B * d
            cl = SecondOrderSystem(system.M, system.C - BD @ F, system.K - BD @ G, system.B)
            A_, _ = cl.first_order()
            return int(np.sum(np.linalg.eigvals(A_).real > 0))

    elif system.m == 1:
        open_unstable = int(np.sum(system.poles.real > sigma))
    name = "delay-free" if tau == 0 else "delayed"
    desc = (
        "continuous loop L(jw) = -(jwF + G) H(jw) B (eq. 2.39)"
        if tau == 0
        else f"continuous loop L(jw) = -(jwF + G) H(jw) B exp(-jw {tau:g}) (delay, no predictor)"
    )
    if sigma:
        desc += (f", evaluated at s = {sigma:.2g} + jw (right of the plant's poles on the "
                 "imaginary axis)")
    if system.m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name=name,
        omega=_continuous_grid(system, tau),
        unstable_count=unstable_count,
        open_loop_unstable=open_unstable,
        input_index=i,
        description=desc,
    )


def _delay_steps(delay: float, Ts: float) -> int:
    Ts = _positive_scalar(Ts, "Ts")
    d = float(delay)
    if not np.isfinite(d) or d < 0:
        raise ModelError(f"delay must be finite and >= 0, got {delay}")
    ell = d / Ts
    if abs(ell - round(ell)) > 1e-9 * max(1.0, ell):
        raise DesignError(
            f"delay {d:g} s is not a whole multiple of Ts = {Ts:g} s; the sampled loop needs "
            "tau = l Ts (change Ts or the delay)"
        )
    return int(round(ell))


def _discrete_parts(
    system: SecondOrderSystem, F: Any, G: Any, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    F, G = _gains(system, F, G)
    z = system.zoh(_positive_scalar(Ts, "Ts"))
    Kx = np.hstack([G, F])  # v = G x + F x' = [G F] xi
    return z.Ad, z.Bd, Kx


def _P_of_z(Ad: np.ndarray, Bd: np.ndarray, Kx: np.ndarray, zz: np.ndarray) -> np.ndarray:
    """``P(z) = [G F] (zI - Ad)^-1 Bd`` at the points ``zz``, shape ``zz.shape + (m, m)``."""
    N = Ad.shape[0]
    Zm = zz[..., None, None] * np.eye(N) - Ad
    X = np.linalg.solve(Zm, np.broadcast_to(Bd.astype(complex), zz.shape + Bd.shape))
    return Kx @ X


def _discrete_grid(Ts: float, Ad: np.ndarray) -> np.ndarray:
    wn = np.pi / Ts
    parts = [np.linspace(wn * 1e-5, wn * (1 - 1e-9), 20001)]
    for p in np.linalg.eigvals(Ad):
        wd = abs(np.angle(p)) / Ts
        sig = max(abs(np.log(abs(p))) / Ts, 1e-6)
        if 0 < wd < wn:
            parts.append(np.linspace(max(wn * 1e-5, wd - 20 * sig), min(wd + 20 * sig, wn), 801))
    return np.unique(np.concatenate(parts))


def _count_outside(poly: np.ndarray) -> int:
    roots = np.roots(np.trim_zeros(np.asarray(poly, dtype=float), "f"))
    return int(np.sum(np.abs(roots) > 1.0))


def _scalar_tf(Ad: np.ndarray, Bd: np.ndarray, Kx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P(z) = n(z)/d(z)`` for m = 1: ``d = det(zI - Ad)``, ``n = d - det(zI - Ad - Bd K)``."""
    d = np.poly(Ad)
    n = d - np.poly(Ad + Bd @ Kx)
    return n, d


def sampled_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    Ts: float,
    *,
    delay_steps: int = 0,
    input_index: int = 0,
) -> Loop:
    """Sampled-data loop with ZOH and ``l`` samples of delay, no predictor.

    ``L(z) = -z^-l P(z)`` with ``P(z) = [G F] (zI - Ad)^-1 Bd`` (the exact ZOH model of
    ``xi = [x; x']``). With ``l = 0`` it is the loop of the sampled controller with an ideal
    predictor, the same as the predictor scheme when its model is driven by ``u_bar``
    (ERRATA E16).

    Parameters
    ----------
    system : SecondOrderSystem
    F, G : array_like
        Gains of ``v = F x' + G x``.
    Ts : float
        Sample time [s].
    delay_steps : int, optional
        Delay ``l`` in samples.
    input_index : int, optional
        Input analysed (others linear) when ``m > 1``.

    Returns
    -------
    Loop
        Discrete; exact pole count (``m = 1``) from ``z^l d(z) - k n(z)``.
    """
    Ad, Bd, Kx = _discrete_parts(system, F, G, Ts)
    i = _check_index(system, input_index)
    ell = int(delay_steps)
    if ell < 0:
        raise ModelError(f"delay_steps must be >= 0, got {delay_steps}")
    Ts = float(Ts)

    def response(omega: np.ndarray) -> np.ndarray:
        zz = np.exp(1j * np.asarray(omega, dtype=float) * Ts)
        T = _P_of_z(Ad, Bd, Kx, zz) * (zz ** (-ell))[..., None, None]
        return -_reduce(T, i)

    unstable_count = None
    if system.m == 1:
        n, d = _scalar_tf(Ad, Bd, Kx)
        zl = np.zeros(ell + 1)
        zl[0] = 1.0

        def unstable_count(k: float) -> int:
            return _count_outside(np.polyadd(np.polymul(zl, d), -k * n))

    desc = f"sampled loop L(z) = -z^-{ell} [G F](zI - Ad)^-1 Bd, Ts = {Ts:g} s (ZOH)"
    if system.m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name="sampled",
        Ts=Ts,
        omega=_discrete_grid(Ts, Ad),
        unstable_count=unstable_count,
        input_index=i,
        description=desc,
    )


def _filter_arrays(
    filter_num: Any, filter_den: Any, filt: Any
) -> tuple[np.ndarray, np.ndarray]:
    if filt is not None:
        if filter_num is not None or filter_den is not None:
            raise DesignError("give either filter=... or filter_num/filter_den, not both")
        filter_num, filter_den = getattr(filt, "num", None), getattr(filt, "den", None)
    if filter_num is None or filter_den is None:
        raise DesignError(
            "the predictor loop needs the FSP filter phi(z): pass filter_num and filter_den "
            "(coefficients, highest power of z first) or filter= an object with .num/.den"
        )
    num = np.atleast_1d(np.asarray(filter_num, dtype=float)).ravel()
    den = np.atleast_1d(np.asarray(filter_den, dtype=float)).ravel()
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or not np.any(den):
        raise DesignError("filter coefficients must be finite and the denominator nonzero")
    num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
    if num.size > den.size:
        raise DesignError("phi(z) must be proper (numerator degree <= denominator degree)")
    if np.any(np.abs(np.roots(den)) >= 1.0):
        raise DesignError("phi(z) must be stable: its poles must lie inside the unit circle")
    return num, den


def predictor_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    Ts: float,
    delay_steps: int,
    filter_num: Any = None,
    filter_den: Any = None,
    *,
    filter: Any = None,  # noqa: A002 - matches the predictor module's name
    input_index: int = 0,
) -> Loop:
    """Loop seen by the dead zone in the discrete filtered Smith predictor (ERRATA E16).

    Scheme of eqs. (2.51)-(2.62), model driven by ``v``: with ``P(z) = [G F](zI - Ad)^-1 Bd``,
    ``V = (1 - z^-l phi) P V + phi [G F] Xi`` and the plant ``[G F] Xi = z^-l P U_bar``, so

        V = T(z) U_bar,   T = phi z^-l P / (1 - (1 - z^-l phi) P),   L = -T.

    ``T`` is not ``P``: the dead-zone error passes through ``phi z^-l`` while the model
    assumes it absent. With ``phi(z) = n_phi/d_phi`` and ``P = n/d`` the closed loop with the
    dead zone replaced by the gain ``k`` has the characteristic polynomial
    ``z^l d_phi (d - n) + (1 - k) n_phi n`` (used for the exact stability count, ``m = 1``).

    Parameters
    ----------
    system : SecondOrderSystem
        Nominal model (= plant here).
    F, G : array_like
        Gains of ``v = F x' + G x``.
    Ts : float
        Sample time [s].
    delay_steps : int
        ``l`` with ``tau = l Ts``.
    filter_num, filter_den : array_like, optional
        ``phi(z)`` coefficients, highest power of ``z`` first.
    filter : object, optional
        Anything with ``.num`` and ``.den`` (e.g. the predictor module's ``DiscreteFilter``).
    input_index : int, optional
        Input analysed (others linear) when ``m > 1``.

    Returns
    -------
    Loop
    """
    num_phi, den_phi = _filter_arrays(filter_num, filter_den, filter)
    Ad, Bd, Kx = _discrete_parts(system, F, G, Ts)
    i = _check_index(system, input_index)
    ell = int(delay_steps)
    if ell < 0:
        raise ModelError(f"delay_steps must be >= 0, got {delay_steps}")
    Ts = float(Ts)
    m = system.m

    def response(omega: np.ndarray) -> np.ndarray:
        zz = np.exp(1j * np.asarray(omega, dtype=float) * Ts)
        P = _P_of_z(Ad, Bd, Kx, zz)
        phi = np.polyval(num_phi, zz) / np.polyval(den_phi, zz)
        g = (phi * zz ** (-ell))[..., None, None]
        T = np.linalg.solve(np.eye(m) - (1.0 - g) * P, g * P)
        return -_reduce(T, i)

    unstable_count = None
    if m == 1:
        n, d = _scalar_tf(Ad, Bd, Kx)
        zl = np.zeros(ell + 1)
        zl[0] = 1.0
        base = np.polymul(np.polymul(zl, den_phi), np.polysub(d, n))
        cross = np.polymul(num_phi, n)

        def unstable_count(k: float) -> int:
            return _count_outside(np.polyadd(base, (1.0 - k) * cross))

    desc = (
        f"discrete FSP loop L(z) = -phi z^-{ell} P / (1 - (1 - z^-{ell} phi) P), "
        f"P = [G F](zI - Ad)^-1 Bd, Ts = {Ts:g} s (ERRATA E16)"
    )
    if m > 1:
        desc += f"; input {i} analysed, the other inputs linear"
    return Loop(
        response=response,
        name="predictor",
        Ts=Ts,
        omega=_discrete_grid(Ts, Ad),
        unstable_count=unstable_count,
        input_index=i,
        description=desc,
    )


def loop_from_callable(
    func: Callable[[Any], Any],
    *,
    Ts: float | None = None,
    omega: Any = None,
    open_loop_unstable: int | None = None,
    unstable_count: Callable[[float], int] | None = None,
    name: str = "custom",
    description: str = "",
) -> Loop:
    """Wrap a general loop ``L(omega) -> complex`` (e.g. one with a predictor in it).

    Parameters
    ----------
    func : callable
        ``omega -> L`` with the convention ``N(A) L = -1``; called with an array if it can.
    Ts : float, optional
        Sample time when ``func`` is ``L(exp(j omega Ts))``.
    omega : array_like, optional
        Search grid [rad/s]; default: 20001 points up to ``pi/Ts`` or on ``[1e-3, 1e3]``.
    open_loop_unstable : int, optional
        Unstable poles of ``L``; enables the Nyquist stability count.
    unstable_count : callable, optional
        Exact ``k -> unstable closed-loop poles``, if known.
    name, description : str, optional

    Returns
    -------
    Loop
    """
    probe = np.array([0.5, 1.0])
    try:
        out = np.asarray(func(probe), dtype=complex)
        vec = out.shape == probe.shape
    except Exception:  # noqa: BLE001 - fall back to element-wise calls
        vec = False
    if vec:
        response = func
    else:
        vf = np.vectorize(lambda w: complex(func(float(w))), otypes=[complex])
        response = vf  # type: ignore[assignment]
    if Ts is not None:
        Ts = _positive_scalar(Ts, "Ts")
    grid = None if omega is None else np.asarray(omega, dtype=float)
    if grid is not None and (grid.ndim != 1 or grid.size < 3 or not np.all(np.isfinite(grid))):
        raise ModelError("omega must be a 1-D finite grid with at least 3 frequencies")
    return Loop(
        response=response,
        name=name,
        Ts=Ts,
        omega=None if grid is None else np.sort(grid),
        unstable_count=unstable_count,
        open_loop_unstable=open_loop_unstable,
        description=description or "user-supplied loop",
    )


# ===================================================================== Nyquist count
def nyquist_unstable_count(
    loop: Loop, k: float, *, open_loop_unstable: int | None = None, max_refine: int = 40
) -> int:
    """Unstable closed-loop poles of ``1 + k L = 0`` by the Nyquist criterion.

    ``Z = P + N_cw`` where ``N_cw`` counts clockwise encirclements of ``-1/k`` by ``L`` along
    the imaginary axis (continuous) or the unit circle (sampled). The phase of ``L + 1/k`` is
    tracked on a grid refined until no step exceeds 0.3 rad; conjugate symmetry doubles the
    half contour. For a continuous loop the grid must end where ``|L| < 1/(2k)`` (``L``
    strictly proper, decaying beyond the grid).

    Parameters
    ----------
    loop : Loop
    k : float
        Gain replacing the nonlinearity, > 0.
    open_loop_unstable : int, optional
        ``P``; default ``loop.open_loop_unstable``.
    max_refine : int, optional
        Refinement rounds.

    Returns
    -------
    int

    Raises
    ------
    DesignError
        ``P`` unknown, the loop passes through ``-1/k``, or the count is not an integer
        (a pole on the contour or a grid too coarse).
    """
    P = loop.open_loop_unstable if open_loop_unstable is None else open_loop_unstable
    if P is None:
        raise DesignError("the Nyquist count needs the number of unstable open-loop poles of L")
    k = _positive_scalar(k, "k")
    p = -1.0 / k
    if loop.is_discrete:
        w = np.linspace(0.0, np.pi / loop.Ts, 4001)
    else:
        w = np.concatenate([[0.0], loop.grid()])
        w = np.unique(w[w >= 0])
    vals = loop(w) - p
    for _ in range(max_refine):
        if not np.all(np.isfinite(vals)):
            raise DesignError("L is not finite on the contour (a pole on it); no Nyquist count")
        dphi = np.abs(np.angle(vals[1:] / vals[:-1]))
        bad = np.flatnonzero(dphi > 0.3)
        if bad.size == 0:
            break
        mids = 0.5 * (w[bad] + w[bad + 1])
        w = np.insert(w, bad + 1, mids)
        vals = np.insert(vals, bad + 1, loop(mids) - p)
    else:
        raise DesignError("Nyquist count did not converge (L too sharp near -1/k); refine omega")
    if np.min(np.abs(vals)) < 1e-12 * abs(p):
        raise DesignError("L passes through -1/k; the closed loop is marginal at this gain")
    total = float(np.sum(np.angle(vals[1:] / vals[:-1])))
    if not loop.is_discrete:
        if abs(vals[-1] + p) > 0.5 * abs(p):
            raise DesignError(
                "the frequency grid ends before |L| has decayed below 1/(2k); extend omega"
            )
        total += float(np.angle((0.0 - p) / vals[-1]))  # tail to L(inf) = 0
    n_ccw = 2.0 * total / (2 * np.pi)
    if abs(n_ccw - round(n_ccw)) > 0.05:
        raise DesignError(f"Nyquist winding {n_ccw:.3f} is not an integer; refine omega")
    Z = int(P - round(n_ccw))
    if Z < 0:
        raise DesignError(f"Nyquist count gave {Z} unstable poles; check open_loop_unstable={P}")
    return Z
