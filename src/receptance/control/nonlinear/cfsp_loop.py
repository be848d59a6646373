"""The loop seen by the actuator in the continuous filtered Smith predictor (issue 14).

The continuous FSP's model is driven by ``v`` (``xi_hat' = A xi_hat + B v``), not by the
actuator's output, so with the actuator ``u_bar = f(v)`` in the loop::

    v = K x_f,   x_f = xi_hat + phi(s) (xi - e^{-s tau} xi_hat),   xi = P_true e^{-s tau} u_bar

gives ``v = T u_bar`` with, for ``P(s) = (s F + G) H(s) B`` (the model's ``H_delta``)::

    T = phi e^{-s tau} P / (1 - P + phi e^{-s tau} P),      L = -T   (N L = -1),

the continuous twin of the discrete FSP's loop of ERRATA E16. It is evaluated as
``-phi e / (1/P - 1 + phi e)``, finite at the model's poles. The controller's sampling
(``Ts``) is not in it: it is the loop for ``Ts`` small against the dynamics.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from receptance.control.nonlinear.loops import Loop, _continuous_grid, _gains
from receptance.errors import ModelError
from receptance.models.system import SecondOrderSystem

__all__ = ["continuous_predictor_loop"]


def continuous_predictor_loop(system: SecondOrderSystem, F: Any, G: Any, delay: float,
                              filter_num: Any, filter_den: Any, *, delta: float = 0.0) -> Loop:
    """Loop ``L(j omega)`` of the continuous FSP with its model driven by ``v`` (m = 1).

    Parameters
    ----------
    system : SecondOrderSystem
        The nominal model (one input).
    F, G : array_like
        Gains of ``v = F x' + G x``.
    delay : float
        ``tau`` [s], > 0.
    filter_num, filter_den : array_like
        ``phi(s)`` (highest power first).
    delta : float, optional
        The model's added damping (``H_delta``).

    Returns
    -------
    Loop
        Name ``"continuous-predictor"``; its open-loop unstable poles are not known (a delay
        in the denominator), so limit-cycle stability is Loeb's.
    """
    if system.m != 1:
        raise ModelError("the continuous-predictor loop is written for one input (m = 1)")
    if not np.isfinite(delay) or delay <= 0:
        raise ModelError(f"the continuous FSP needs a delay > 0, got {delay}")
    F_, G_ = _gains(system, F, G)
    model = system.with_changes(delta=float(delta)) if delta else system
    num = np.atleast_1d(np.asarray(filter_num, dtype=float))
    den = np.atleast_1d(np.asarray(filter_den, dtype=float))
    tau = float(delay)

    def response(w: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(w)  # complex w allowed: L at s = j w off the axis
        with np.errstate(divide="ignore", invalid="ignore"):
            HB = model.receptance_input(s)
            P = ((s[..., None, None] * F_ + G_) @ HB)[..., 0, 0]
            e = np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * tau)
            return -e / (1.0 / P - 1.0 + e)

    grid = np.unique(np.concatenate([_continuous_grid(system, tau),
                                     np.geomspace(1e-3, 1e3, 4001)]))
    return Loop(response=response, name="continuous-predictor", omega=grid,
                description=f"continuous FSP loop L = -phi e^(-s {tau:g}) P / (1 - P + phi "
                            "e^(-s tau) P), P = (sF + G) H_delta B, model driven by v")
