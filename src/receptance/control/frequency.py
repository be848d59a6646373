"""Frequency views of a receptance loop: ``H(jw)``, the open loop, ``S`` and ``T``, margins.

Conventions (those of :mod:`receptance.control.nonlinear.loops`): the virtual control is
``v = F x' + G x`` (positive feedback), so the loop broken at the plant input, in the
negative-feedback convention that margins use, is

- delay-free: ``L(jw) = -(jw F + G) H(jw) B`` (eq. 2.39);
- delayed, no predictor: ``L(jw) e^{-jw tau}``;
- filtered Smith predictor with model loop ``Q0 = (sF + G) H0(s) B`` and plant loop
  ``Q = (sF + G) H(s) B``: ``L = -(I - (1 - g) Q0)^-1 g Q`` with ``g = phi e^{-s tau}``
  (``x_f = x_hat + phi (x - x_hat(t - tau))``; the discrete form is the same with
  ``z = e^{jw Ts}`` and ``g = phi(z) z^-l``).

A sampled loop (ZOH, sample time ``Ts``) is evaluated at ``z = e^{jw Ts}`` up to the Nyquist
frequency ``pi / Ts``; ``P(z) = [G F](zI - Ad)^-1 Bd``. The sensitivity at the plant input
is ``S = (I + L)^-1``, the complementary sensitivity ``T = L (I + L)^-1``.

- :class:`FrequencyResponse` -- a matrix response on a grid (magnitude, unwrapped phase);
- :func:`frequency_grid`, :func:`receptance_response`, :func:`open_loop`,
  :func:`predictor_open_loop`, :func:`sensitivities`, :func:`filter_response`;
- :func:`margins` -- gain, phase and delay margins of a scalar loop (the conventions of
  python-control's ``stability_margins``); :func:`loop_at_a_time` for one input of many;
- :func:`closed_loop_stable` -- the exact stability of the delay-free, delayed and sampled
  loops.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from receptance.control.roots import (
    closed_loop_poles,
    delayed_loop_roots,
    sampled_closed_loop_poles,
)
from receptance.errors import DesignError, ModelError
from receptance.models.system import SecondOrderSystem, as_matrix

__all__ = [
    "FrequencyResponse",
    "Margins",
    "closed_loop_stable",
    "filter_response",
    "frequency_grid",
    "loop_at_a_time",
    "margins",
    "open_loop",
    "predictor_open_loop",
    "receptance_response",
    "sensitivities",
    "unwrapped_phase",
]


def unwrapped_phase(values: Any, *, deg: bool = True) -> np.ndarray:
    """Phase of ``values`` unwrapped along the first axis (frequency), no 360-degree jumps.

    Parameters
    ----------
    values : array_like, complex, shape (F, ...)
    deg : bool
        Degrees (default) or radians.

    Returns
    -------
    ndarray, shape (F, ...)
    """
    ph = np.unwrap(np.angle(np.asarray(values, dtype=complex)), axis=0)
    return np.degrees(ph) if deg else ph


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A matrix frequency response on a grid.

    Attributes
    ----------
    omega : ndarray, shape (F,)
        Frequencies [rad/s], increasing.
    values : ndarray, complex, shape (F, p, q)
        The response at ``s = j omega`` (or ``z = e^{j omega Ts}``).
    name : str
        Short name (``"H"``, ``"L"``, ``"S"``, ``"T"``, ``"phi"``).
    label : str
        What it is, in words (``"delayed, no predictor"``).
    Ts : float or None
        Sample time of a sampled response.
    unit : str
        Unit of the magnitude (``""`` for a dimensionless loop).
    at : callable or None
        ``at(omega) -> values`` of shape (len(omega), p, q): the same response at any
        frequencies (what :func:`margins` refines its crossings on); None for a response
        known only on the grid.
    """

    omega: np.ndarray
    values: np.ndarray
    name: str
    label: str = ""
    Ts: float | None = None
    unit: str = ""
    at: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(p, q)``: outputs and inputs."""
        return int(self.values.shape[1]), int(self.values.shape[2])

    def magnitude(self) -> np.ndarray:
        """``|values|``, shape (F, p, q)."""
        return np.abs(self.values)

    def phase(self, *, deg: bool = True) -> np.ndarray:
        """Unwrapped phase along ``omega``, shape (F, p, q)."""
        return unwrapped_phase(self.values, deg=deg)

    def channel(self, i: int = 0, j: int = 0) -> np.ndarray:
        """``values[:, i, j]``."""
        p, q = self.shape
        if not (0 <= i < p and 0 <= j < q):
            raise ModelError(f"channel ({i}, {j}) out of range: the response is {p} x {q}")
        return self.values[:, i, j]

    def to_pandas(self) -> Any:
        """One row per frequency, indexed by ``omega`` [rad/s].

        Columns per channel ``ij`` (1-based): ``{name}{ij}`` (complex), ``|{name}{ij}|`` and
        ``phase {name}{ij} [deg]`` (unwrapped). Needs pandas (the ``data`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        mag, ph = self.magnitude(), self.phase()
        p, q = self.shape
        cols: dict[str, Any] = {}
        for i in range(p):
            for j in range(q):
                tag = f"{self.name}{i + 1}{j + 1}"
                cols[tag] = self.values[:, i, j]
                cols[f"|{tag}|"] = mag[:, i, j]
                cols[f"phase {tag} [deg]"] = ph[:, i, j]
        return pd.DataFrame(cols, index=pd.Index(self.omega, name="omega [rad/s]"))

    def to_frd(self) -> Any:
        """python-control ``FrequencyResponseData`` of the same values (issue 16).

        Returns
        -------
        control.FrequencyResponseData
            Outputs ``p``, inputs ``q``, ``omega`` [rad/s]; ``dt = Ts`` for a sampled
            response (0 otherwise). A delayed loop has no rational model, so this is the
            only way to hand it to python-control (e.g. ``control.stability_margins``).
        """
        import control

        return control.frd(np.moveaxis(self.values, 0, -1), self.omega,
                           dt=0 if self.Ts is None else self.Ts, name=self.name)

    def plot(self, *, channels: Any = None, title: str = "", path: Any = None) -> Any:
        """Bode diagram: magnitude (log) and unwrapped phase [deg] against omega [rad/s].

        The drawing code is :func:`receptance.plots.bode.plot_bode`, imported here so that
        importing this module does not import matplotlib.

        Parameters
        ----------
        channels : sequence of (i, j), optional
            0-based channels to draw (default: all).
        title : str, optional
        path : path-like, optional
            Also save the figure there (format from the suffix: ``.png``, ``.svg``, ...).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from receptance.plots.bode import plot_bode

        fig = plot_bode([self], channels=channels, title=title,
                        ylabel=f"|{self.name}|" + (f" [{self.unit}]" if self.unit else ""))
        if path is not None:
            fig.savefig(path)
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: omega, magnitude, unwrapped phase [deg] per channel."""
        mag, ph = self.magnitude(), self.phase()
        p, q = self.shape
        return {
            "name": self.name, "label": self.label, "Ts": self.Ts, "unit": self.unit,
            "omega": self.omega.tolist(),
            "channels": {f"{i + 1},{j + 1}": {"magnitude": mag[:, i, j].tolist(),
                                              "phase_deg": ph[:, i, j].tolist()}
                         for i in range(p) for j in range(q)},
        }


def _gains(system: SecondOrderSystem, F: Any, G: Any) -> tuple[np.ndarray, np.ndarray]:
    n, m = system.n, system.m
    F = np.asarray(F, dtype=float)
    G = np.asarray(G, dtype=float)
    if F.ndim == 1 and m == 1:
        F = F[None, :]
    if G.ndim == 1 and m == 1:
        G = G[None, :]
    return as_matrix(F, "F", (m, n)), as_matrix(G, "G", (m, n))


def _omega(omega: Any, Ts: float | None = None) -> np.ndarray:
    w = np.asarray(omega, dtype=float).ravel()
    if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0) or np.any(np.diff(w) <= 0):
        raise ModelError("omega must be an increasing grid of at least 2 positive frequencies "
                         "[rad/s]")
    if Ts is not None and w[-1] > np.pi / Ts * (1 + 1e-12):
        raise ModelError(f"a sampled response is defined up to pi/Ts = {np.pi / Ts:.6g} rad/s; "
                         f"omega reaches {w[-1]:.6g} (lower the upper frequency)")
    return w


def frequency_grid(
    system: SecondOrderSystem,
    *,
    Ts: float | None = None,
    delay: float = 0.0,
    lo: float | None = None,
    hi: float | None = None,
    points: int = 1200,
) -> np.ndarray:
    """A grid that resolves every lightly damped mode and the phase of the delay.

    Log-spaced from ``lo`` (default a tenth of the lowest natural frequency) to ``hi``
    (default ten times the highest, or ``pi / Ts`` when sampled), refined around each
    damped natural frequency, with a spacing below ``pi / (4 tau)`` so that the phase of
    ``e^{-jw tau}`` unwraps. Frequencies within ``1e-9`` of an undamped pole are left out
    (``H`` is infinite there).

    Parameters
    ----------
    system : SecondOrderSystem
    Ts : float, optional
    delay : float
    lo, hi : float, optional
        Band [rad/s].
    points : int
        Log-spaced points.

    Returns
    -------
    ndarray
        Increasing frequencies [rad/s].
    """
    lam = system.poles
    wn = np.abs(lam[np.abs(lam) > 0])
    base_lo = 0.1 * float(np.min(wn)) if wn.size else 1e-2
    base_hi = 10.0 * float(np.max(wn)) if wn.size else 1e2
    if Ts is not None:
        base_hi = np.pi / Ts * (1 - 1e-9)
    lo = base_lo if lo is None else float(lo)
    hi = base_hi if hi is None else float(hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ModelError(f"the frequency band needs 0 < low < high, got {lo:g} .. {hi:g} rad/s")
    if Ts is not None and hi > np.pi / Ts:
        raise ModelError(f"a sampled loop is defined up to pi/Ts = {np.pi / Ts:.6g} rad/s; "
                         f"the upper frequency {hi:.6g} rad/s is beyond it (lower it)")
    parts = [np.geomspace(lo, hi, int(points))]
    for z in lam:
        wd, sig = abs(z.imag), abs(z.real)
        if wd > 0 and sig < 0.2 * abs(z):
            width = max(20 * sig, 1e-4 * wd)
            parts.append(np.linspace(max(lo, wd - width), min(hi, wd + width), 201))
    if delay > 0:
        step = np.pi / (4 * delay)
        if (hi - lo) / step < 20000:
            parts.append(np.arange(lo, hi, step))
    w = np.unique(np.concatenate(parts))
    w = w[(w >= lo) & (w <= hi)]
    for z in lam:
        if abs(z.real) <= 1e-12 * max(abs(z), 1.0):
            w = w[np.abs(w - abs(z.imag)) > 1e-9 * max(abs(z), 1.0)]
    return w


def receptance_response(system: SecondOrderSystem, omega: Any, *, unit: str = "") -> \
        FrequencyResponse:
    """``H(jw) = (K - w^2 M + jw C)^-1``, every channel (shape (F, n, n)).

    Parameters
    ----------
    system : SecondOrderSystem
    omega : array_like
        Frequencies [rad/s].
    unit : str
        Unit of ``|H|`` (displacement per force), for labels.

    Returns
    -------
    FrequencyResponse
    """
    w = _omega(omega)

    def at(x: np.ndarray) -> np.ndarray:
        return system.receptance(1j * np.asarray(x, dtype=float))

    return FrequencyResponse(w, at(w), "H", "receptance H(jw)", unit=unit, at=at)


def _loop_parts(system: SecondOrderSystem, F: np.ndarray, G: np.ndarray, w: np.ndarray,
                Ts: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, x)``: ``Q = (sF + G) H B`` (or ``[G F](zI - Ad)^-1 Bd``) and ``s`` or ``z``."""
    if Ts is None:
        s = 1j * w
        return (s[:, None, None] * F + G) @ system.receptance_input(s), s
    zoh = system.zoh(Ts)
    z = np.exp(1j * w * Ts)
    N = zoh.Ad.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(N) - zoh.Ad,
                        np.broadcast_to(zoh.Bd.astype(complex), (w.size, *zoh.Bd.shape)))
    return np.hstack([G, F]) @ X, z


def _steps(delay: float, Ts: float) -> int:
    steps = delay / Ts
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise DesignError(f"a sampled loop needs the delay {delay:g} s to be a whole number of "
                          f"Ts = {Ts:g} s; change Ts or the delay")
    return int(round(steps))


def _delay_factor(x: np.ndarray, delay: float, Ts: float | None) -> np.ndarray:
    if Ts is None:
        return np.exp(-x * delay)
    return x ** (-_steps(delay, Ts))


def _check_delay(delay: float) -> float:
    tau = float(delay)
    if not np.isfinite(tau) or tau < 0:
        raise ModelError(f"delay must be finite and >= 0 [s], got {delay}")
    return tau


def open_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    omega: Any,
    *,
    delay: float = 0.0,
    Ts: float | None = None,
    label: str = "",
) -> FrequencyResponse:
    """The loop broken at the plant input, ``L = -(sF + G) H(s) B e^{-s tau}`` (shape (F, m, m)).

    Parameters
    ----------
    system : SecondOrderSystem
    F, G : array_like, shape (m, n)
        Gains of ``v = F x' + G x``.
    omega : array_like
        Frequencies [rad/s] (up to ``pi / Ts`` when sampled).
    delay : float
        Input delay [s] with no predictor (0: the delay-free loop).
    Ts : float, optional
        Sampled loop with ZOH (``z = e^{jw Ts}``; the delay a whole number of samples).
    label : str

    Returns
    -------
    FrequencyResponse
    """
    F, G, w, tau = _loop_inputs(system, F, G, omega, delay, Ts)

    def at(om: np.ndarray) -> np.ndarray:
        Q, x = _loop_parts(system, F, G, np.asarray(om, dtype=float), Ts)
        if tau > 0:
            Q = Q * _delay_factor(x, tau, Ts)[:, None, None]
        return -Q

    default = "delay-free" if tau == 0 else f"delay {tau:g} s, no predictor"
    return FrequencyResponse(w, at(w), "L", label or default, Ts, at=at)


def _loop_inputs(system: SecondOrderSystem, F: Any, G: Any, omega: Any, delay: float,
                 Ts: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The checked gains, frequencies and delay of a loop (a sampled delay a whole number
    of samples)."""
    F, G = _gains(system, F, G)
    w = _omega(omega, Ts)
    tau = _check_delay(delay)
    if tau > 0 and Ts is not None:
        _steps(tau, Ts)
    return F, G, w, tau


def _filter_values(filt: Any, x: np.ndarray) -> np.ndarray:
    if filt is None:
        return np.ones_like(x)
    return np.asarray(filt(x), dtype=complex)


def predictor_open_loop(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    omega: Any,
    *,
    delay: float,
    filt: Any = None,
    model: SecondOrderSystem | None = None,
    Ts: float | None = None,
    label: str = "",
) -> FrequencyResponse:
    """The loop broken at the plant input with the filtered Smith predictor in the controller.

    ``L = -(I - (1 - g) Q0)^-1 g Q``, ``g = phi e^{-s tau}`` (``phi(z) z^-l`` when sampled),
    ``Q0`` the model's loop and ``Q`` the plant's (module docstring). With ``Q0 = Q`` the
    closed loop ``I + L = (I - (1 - g) Q)^-1 (I - Q)`` has the delay-free poles.

    Parameters
    ----------
    system : SecondOrderSystem
        The plant.
    F, G : array_like
    omega : array_like
        Frequencies [rad/s].
    delay : float
        The delay of plant and predictor [s].
    filt : callable, optional
        ``phi`` (a ``ContinuousFilter`` for ``s``, a ``DiscreteFilter`` for ``z``); None
        gives the plain Smith predictor ``phi = 1``.
    model : SecondOrderSystem, optional
        The predictor's model (default: the plant; the continuous FSP uses ``H_delta``).
    Ts : float, optional
        Sampled predictor (the discrete FSP).
    label : str

    Returns
    -------
    FrequencyResponse
    """
    F, G, w, tau = _loop_inputs(system, F, G, omega, delay, Ts)
    m = system.m

    def at(om: np.ndarray) -> np.ndarray:
        om = np.asarray(om, dtype=float)
        Q, x = _loop_parts(system, F, G, om, Ts)
        Q0 = Q if model is None else _loop_parts(model, F, G, om, Ts)[0]
        g = (_filter_values(filt, x) * _delay_factor(x, tau, Ts))[:, None, None]
        return -np.linalg.solve(np.eye(m) - (1.0 - g) * Q0, g * Q)

    return FrequencyResponse(w, at(w), "L", label or "with the predictor", Ts, at=at)


def sensitivities(loop: FrequencyResponse) -> tuple[FrequencyResponse, FrequencyResponse]:
    """``S = (I + L)^-1`` and ``T = L (I + L)^-1`` of a loop at the plant input.

    Parameters
    ----------
    loop : FrequencyResponse
        From :func:`open_loop` or :func:`predictor_open_loop`.

    Returns
    -------
    S, T : FrequencyResponse
    """
    m = loop.values.shape[-1]

    def s_of(L: np.ndarray) -> np.ndarray:
        return np.linalg.inv(np.eye(m) + L)

    def t_of(L: np.ndarray) -> np.ndarray:
        return L @ s_of(L)

    at_s = at_t = None
    if loop.at is not None:
        f = loop.at

        def at_s(om: np.ndarray) -> np.ndarray:
            return s_of(f(om))

        def at_t(om: np.ndarray) -> np.ndarray:
            return t_of(f(om))

    return (FrequencyResponse(loop.omega, s_of(loop.values), "S", loop.label, loop.Ts,
                              at=at_s),
            FrequencyResponse(loop.omega, t_of(loop.values), "T", loop.label, loop.Ts,
                              at=at_t))


def filter_response(filt: Any, omega: Any, *, delay: float | None = None) -> \
        tuple[FrequencyResponse, FrequencyResponse]:
    """The predictor's filter ``phi`` and its error transfer ``1 - phi e^{-s tau}``.

    The second vanishes at the resonances (continuous) or poles (discrete) the filter was
    designed to cancel (Appendix B).

    Parameters
    ----------
    filt : ContinuousFilter or DiscreteFilter
    omega : array_like
        Frequencies [rad/s].
    delay : float, optional
        Default: the filter's own (``tau``, or ``delay_steps * Ts``).

    Returns
    -------
    phi, error : FrequencyResponse
        Shapes (F, 1, 1).
    """
    Ts = getattr(filt, "Ts", None) if getattr(filt, "domain", "s") == "z" else None
    if getattr(filt, "domain", "s") == "z" and Ts is None:
        raise DesignError("the discrete filter has no Ts; design it with Ts= to draw it")
    if delay is None:
        delay = filt.tau if Ts is None else filt.delay_steps * Ts
    w = _omega(omega, Ts)
    x = 1j * w if Ts is None else np.exp(1j * w * Ts)
    phi = _filter_values(filt, x)
    err = 1.0 - phi * _delay_factor(x, _check_delay(delay), Ts)
    var = "s" if Ts is None else "z"
    return (FrequencyResponse(w, phi[:, None, None], "phi", f"filter phi({var})", Ts),
            FrequencyResponse(w, err[:, None, None], "1 - phi e^-s tau",
                              "1 - phi e^(-s tau)" if Ts is None else "1 - z^-l phi(z)", Ts))


def loop_at_a_time(loop: FrequencyResponse, i: int) -> FrequencyResponse:
    """The scalar loop of input ``i`` broken alone, the other inputs' loops closed.

    ``l_i = -e_i^T (I - T E_i)^-1 T e_i`` with ``T = -L`` and ``E_i`` the identity with
    entry ``i`` zeroed; for one input it is ``L`` itself.

    Returns
    -------
    FrequencyResponse
        Shape (F, 1, 1).
    """
    L = loop.values
    m = L.shape[-1]
    if not 0 <= i < m:
        raise ModelError(f"input {i + 1} out of range: the loop has {m} input(s)")
    if m == 1:
        return loop
    E = np.eye(m)
    E[i, i] = 0.0

    def one(Lv: np.ndarray) -> np.ndarray:
        T = -Lv
        sol = np.linalg.solve(np.eye(m) - T @ E, T[:, :, i:i + 1])
        return -sol[:, i:i + 1, :]

    at = None
    if loop.at is not None:
        f = loop.at

        def at(om: np.ndarray) -> np.ndarray:
            return one(f(om))

    label = f"{loop.label}, input {i + 1} (others closed)"
    return FrequencyResponse(loop.omega, one(L), "L", label, loop.Ts, at=at)


@dataclass(frozen=True)
class Margins:
    """Stability margins of a scalar loop (python-control's ``stability_margins`` conventions).

    Attributes
    ----------
    gain_margin : float
        ``1 / |L|`` at the phase crossover closest to unit gain (``inf``: none).
    phase_margin : float
        ``angle(L) + 180`` [deg] in ``(-180, 180]`` at the gain crossover of smallest
        ``|margin|`` (``inf``: none).
    delay_margin : float
        Extra input delay [s] that brings the loop to instability: the smallest
        ``(margin mod 360) [rad] / w`` over the gain crossovers (``inf``: no crossover);
        meaningful for a stable closed loop.
    stability_margin : float
        ``min |1 + L|`` on the grid (the distance of the Nyquist curve from -1).
    phase_crossover, gain_crossover : float
        The frequencies [rad/s] of the gain and phase margins (``nan``: none).
    closed_loop_stable : bool or None
        Whether the closed loop is stable (None: not decided); margins mean something only
        when it is.
    """

    gain_margin: float
    phase_margin: float
    delay_margin: float
    stability_margin: float
    phase_crossover: float
    gain_crossover: float
    closed_loop_stable: bool | None = None

    @property
    def gain_margin_db(self) -> float:
        """``20 log10`` of the gain margin."""
        return float(20 * np.log10(self.gain_margin)) if self.gain_margin > 0 else -np.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (non-finite values as strings are left to the caller's encoder)."""
        return {"gain_margin": self.gain_margin, "gain_margin_db": self.gain_margin_db,
                "phase_margin_deg": self.phase_margin, "delay_margin_s": self.delay_margin,
                "stability_margin": self.stability_margin,
                "phase_crossover_rad_s": self.phase_crossover,
                "gain_crossover_rad_s": self.gain_crossover,
                "closed_loop_stable": self.closed_loop_stable}


def _crossings(w: np.ndarray, f: Any, vals: np.ndarray) -> list[float]:
    """Roots of the scalar function ``f`` bracketed by sign changes of ``vals`` on ``w``."""
    out = []
    idx = np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]
    for k in idx:
        try:
            out.append(float(brentq(f, w[k], w[k + 1], xtol=1e-14 * w[k], rtol=1e-13)))
        except ValueError:  # pragma: no cover - bracket lost to rounding
            out.append(float(0.5 * (w[k] + w[k + 1])))
    return out


def margins(
    loop: FrequencyResponse,
    response: Any = None,
    *,
    closed_loop_stable: bool | None = None,
) -> Margins:
    """Gain, phase and delay margins of a scalar loop ``L`` (one input).

    Crossings are bracketed on ``loop.omega`` and refined by Brent's method on ``response``
    (a callable ``omega -> L``) when given, else on ``loop.at`` (the exact loop, which
    :func:`open_loop` and :func:`predictor_open_loop` attach), else on a linear
    interpolation of the grid.

    Parameters
    ----------
    loop : FrequencyResponse
        Shape (F, 1, 1) (use :func:`loop_at_a_time` for one input of several).
    response : callable, optional
        The exact scalar loop at any frequencies (array in, complex array out), for
        refining the crossings (default: from ``loop.at``).
    closed_loop_stable : bool, optional
        Recorded with the margins (:func:`closed_loop_stable`).

    Returns
    -------
    Margins
    """
    if loop.shape != (1, 1):
        raise ModelError(f"margins need a scalar loop; this one is {loop.shape[0]} x "
                         f"{loop.shape[1]}: take loop_at_a_time(loop, i)")
    w, L = loop.omega, loop.values[:, 0, 0]
    if response is None and loop.at is not None:
        exact = loop.at

        def response(x: Any) -> Any:
            return exact(np.asarray(x, dtype=float))[:, 0, 0]

    if response is None:
        def response(x: Any) -> Any:
            return np.interp(x, w, L.real) + 1j * np.interp(x, w, L.imag)

    def f_mag(x: float) -> float:
        return float(np.abs(response(np.array([x]))[0]) - 1.0)

    def f_arg(x: float) -> float:
        return float(np.angle(-response(np.array([x]))[0]))

    mag = np.abs(L) - 1.0
    # sign changes of angle(-L): crossings of the negative real axis, but also its wraps
    # at the positive real axis and its jumps of 180 degrees across an undamped pole; only
    # a crossing is a root (the others end at a jump, where angle(-L) stays far from 0)
    w180 = [x for x in _crossings(w, f_arg, np.angle(-L))
            if abs(f_arg(x)) < 1e-6 and response(np.array([x]))[0].real <= 0]
    wc = _crossings(w, f_mag, mag)
    r180 = np.array([response(np.array([x]))[0] for x in w180], dtype=complex)
    rc = np.array([response(np.array([x]))[0] for x in wc], dtype=complex)
    with np.errstate(divide="ignore"):
        gms = 1.0 / np.abs(r180)
    pms = np.remainder(np.angle(rc, deg=True), 360.0) - 180.0
    if gms.size and not np.all(np.isinf(gms)):
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = float(gms[k]), float(w180[k])
    else:
        gm, wpc = np.inf, np.nan
    if pms.size:
        k = int(np.argmin(np.abs(pms)))
        pm, wgc = float(pms[k]), float(wc[k])
        # extra delay lowers the phase at each crossover by w dtau: it reaches -180 after
        # (margin mod 360) / w
        dm = float(np.min(np.radians(np.remainder(pms, 360.0)) / np.asarray(wc)))
    else:
        pm, wgc, dm = np.inf, np.nan, np.inf
    sm = float(np.min(np.abs(1.0 + L)))
    return Margins(gm, pm, dm, sm, wpc, wgc, closed_loop_stable)


def closed_loop_stable(
    system: SecondOrderSystem,
    F: Any,
    G: Any,
    *,
    delay: float = 0.0,
    Ts: float | None = None,
) -> bool:
    """Exact stability of the loop without predictor, delay-free or delayed, continuous or ZOH.

    Continuous delay-free: the eigenvalues of ``M s^2 + (C - BF)s + K - BG``; delayed: the
    rightmost root of the delay equation (:func:`~receptance.control.roots.delayed_loop_roots`);
    sampled: the eigenvalues of ``Ad + Bd [G F]`` extended by the delay line of ``l`` samples.

    Parameters
    ----------
    system : SecondOrderSystem
    F, G : array_like, shape (m, n)
        Gains of ``v = F x' + G x``.
    delay : float
        Input delay [s] (a whole number of samples when sampled).
    Ts : float, optional
        Sample time of a ZOH loop.

    Returns
    -------
    bool
    """
    F, G = _gains(system, F, G)
    tau = _check_delay(delay)
    if Ts is None:
        if tau == 0:
            return bool(np.all(closed_loop_poles(system, F, G).real < 0))
        roots = delayed_loop_roots(system, F, G, tau, count=1)
        if not roots:
            raise DesignError(f"no root of the delay equation found for the delay {tau:g} s; "
                              "the stability of the delayed loop is not decided")
        return bool(roots[0].s.real < 0)
    if tau == 0:
        return bool(np.all(np.abs(sampled_closed_loop_poles(system, F, G, Ts)) < 1))
    ell = _steps(tau, Ts)
    zoh = system.zoh(Ts)
    N, m = zoh.Ad.shape[0], system.m
    A = np.zeros((N + ell * m, N + ell * m))
    A[:N, :N] = zoh.Ad
    A[:N, N + (ell - 1) * m:] = zoh.Bd  # u[k - l] drives the plant
    A[N:N + m, :N] = np.hstack([G, F])  # u[k] enters the delay line
    A[N + m:, N:N + (ell - 1) * m] = np.eye((ell - 1) * m)
    return bool(np.all(np.abs(np.linalg.eigvals(A)) < 1))
