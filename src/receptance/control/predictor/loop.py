"""A small exact sampled-data loop: linear plant, input delay, state feedback through a
predictor (:func:`linear_loop`, :class:`LoopResponse`), used to check the Smith-predictor
property. The full engine (dead zone, sensors, multi-rate) is
:mod:`receptance.simulation.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from receptance.control.predictor.filters import delay_steps
from receptance.errors import SimulationError
from receptance.models.lti import DelayLine
from receptance.models.system import SecondOrderSystem

__all__ = ["LoopResponse", "linear_loop"]


@dataclass(frozen=True)
class LoopResponse:
    """Time series of :func:`linear_loop`, each of shape ``(steps, batch, width)``.

    Attributes
    ----------
    t : ndarray, shape (steps,)
    x, xdot : ndarray
        Plant displacement and velocity at ``t``.
    v : ndarray
        Virtual control computed at ``t`` (held over the next step).
    x_f, xdot_f : ndarray
        Predictor output at ``t``.
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    v: np.ndarray
    x_f: np.ndarray
    xdot_f: np.ndarray


def linear_loop(
    plant: SecondOrderSystem,
    predictor: Any,
    F: Any,
    G: Any,
    delay: float,
    steps: int,
    *,
    x0: Any = None,
    xdot0: Any = None,
    r: Any = None,
    q: Any = None,
    batch: int = 1,
) -> LoopResponse:
    """Exact sampled-data loop of a linear plant with input delay and a predictor.

    At every step ``k`` of length ``dt = predictor.dt``: ``(x_f, xdot_f) =
    predict(x[k], xdot[k])``, ``v[k] = F xdot_f + G x_f + r[k]``, ``update(v[k])``;
    the plant input over ``[k dt, (k+1) dt)`` is ``u = v[k - d] + q[k]`` with ``d =
    delay / dt`` (zero before the start), and the plant is stepped by its exact
    ZOH at ``dt``. For checks of the Smith-predictor property; the full engine
    (dead zone, sensors, multi-rate) is :mod:`receptance.simulation.simulate`.

    Parameters
    ----------
    plant : SecondOrderSystem
        The true plant.
    predictor : Predictor
    F, G : array_like, shape (m, n)
    delay : float
        True input delay [s], a whole multiple of ``predictor.dt``.
    steps : int
    x0, xdot0 : array_like, optional
        Initial state, shape ``(n,)`` or ``(batch, n)``.
    r, q : array_like, optional
        Signal added to ``v`` and input disturbance, shape ``(steps, m)`` or
        ``(steps, batch, m)``.
    batch : int

    Returns
    -------
    LoopResponse
    """
    n, m = plant.n, plant.m
    dt = float(predictor.dt)
    d = delay_steps(delay, dt, "delay", "dt")
    F = np.asarray(F, dtype=float).reshape(m, n)
    G = np.asarray(G, dtype=float).reshape(m, n)
    zoh = plant.zoh(dt)
    Adt, Bdt = zoh.Ad.T, zoh.Bd.T
    xi = np.zeros((batch, 2 * n))
    if x0 is not None:
        xi[:, :n] = np.broadcast_to(np.asarray(x0, dtype=float), (batch, n))
    if xdot0 is not None:
        xi[:, n:] = np.broadcast_to(np.asarray(xdot0, dtype=float), (batch, n))

    def _signal(s: Any, name: str) -> np.ndarray:
        if s is None:
            return np.zeros((steps, batch, m))
        s = np.asarray(s, dtype=float)
        if s.ndim == 2:
            s = s[:, None, :]
        try:
            return np.broadcast_to(s, (steps, batch, m))
        except ValueError:
            raise SimulationError(
                f"{name} has shape {s.shape}; give (steps, m) or (steps, batch, m)"
            ) from None

    rs = _signal(r, "r")
    qs = _signal(q, "q")
    line = DelayLine(d, m)
    line.reset(batch)
    predictor.reset(batch)
    out = {
        k: np.empty((steps, batch, w))
        for k, w in (("x", n), ("xdot", n), ("v", m), ("x_f", n), ("xdot_f", n))
    }
    for k in range(steps):
        x, xd = xi[:, :n], xi[:, n:]
        xf, xdf = predictor.predict(x, xd)
        v = xdf @ F.T + xf @ G.T + rs[k]
        predictor.update(v)
        out["x"][k], out["xdot"][k], out["v"][k] = x, xd, v
        out["x_f"][k], out["xdot_f"][k] = xf, xdf
        u = line.step(v) + qs[k]
        xi = xi @ Adt + u @ Bdt
    return LoopResponse(t=np.arange(steps) * dt, **out)
