"""The closed loop: true plant, delay line, dead zone, sensors and the controller.

Floor 3. :class:`TruePlant` is the plant the controller does *not* know: the nominal
model with modelling errors ``M(1+alpha_M)``, ``C(1+alpha_C)``, ``K(1+alpha_K)``, the
delay ``tau(1+alpha_tau)`` and the true dead zone, each possibly different per
scenario. :func:`simulate` advances many scenarios in one vectorised loop:

for each base step ``h`` (time ``t = j h``)

1. sensors: ``xi_meas = xi + noise + output disturbance`` (band-limited white noise as
   Simulink's block: variance ``P / T``, held over ``T``, one seeded stream per channel);
2. every ``controller.dt``: ``u_hat = controller.step(x_meas, xdot_meas, ubar)``
   (``ubar`` is the measured dead-zone output of the command held until now);
3. the true dead zone ``ubar = rho(u_hat)``, a delay line of ``round(tau_true / h)``
   steps, plus an optional input disturbance force;
4. the plant is stepped exactly by its ZOH matrices (``expm`` of the augmented matrix):
   the input is constant over each base step, so no integration error is made.

The loop is written once (:mod:`receptance.simulation.loop`, the controller's equations in
:mod:`receptance.control.blocks`) and runs compiled by numba or interpreted by Python
(``engine``), with the same numbers, including divergence handling and the recorded
arrays.

``method="reference"`` integrates the plant with :func:`scipy.integrate.solve_ivp`
(RK45, tight tolerances) between base steps instead, to validate the exact stepping.

The sample period ``Ts`` of the controller and the nominal delay must be whole
multiples of ``h`` (otherwise :class:`~receptance.errors.SimulationError`). A true delay
``tau (1 + alpha_tau)`` that is not a multiple of ``h`` is rounded to the nearest step
(the realised steps are in :attr:`Result.delay_steps`).

A scenario whose state leaves ``divergence_limit`` (or becomes non-finite) is marked
diverged at that time and frozen; the run stops when every scenario has diverged, and
the recorded arrays end there (never inf or NaN).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla

from receptance.control import compiled
from receptance.control.controller import Controller
from receptance.control.nonlinear.actuators import (
    Backlash,
    DeadZoneSchedule,
    Saturation,
    saturation_limits,
)
from receptance.errors import ReceptanceError, SimulationError, check_memory, numeric
from receptance.models.system import SecondOrderSystem, as_model
from receptance.simulation import background
from receptance.simulation import delay as dly
from receptance.simulation import loop as lp
from receptance.simulation.result import Result

__all__ = ["NoiseSpec", "TruePlant", "simulate", "steps_of"]

_WHOLE = 1e-9


def steps_of(value: float, h: float, name: str) -> int:
    """``value / h`` as a whole number of steps, or raise :class:`SimulationError`."""
    if not np.isfinite(value) or value < 0:
        raise SimulationError(f"{name} must be finite and >= 0 [s], got {value}")
    r = value / h
    k = int(round(r))
    if abs(r - k) > _WHOLE * max(1.0, r):
        raise SimulationError(
            f"{name} = {value:.12g} s is not a whole multiple of the base step h = {h:.12g} s "
            f"(ratio {r:.12g}); choose h that divides {name}"
        )
    return k


def _per_scenario(value: Any, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise SimulationError(f"{name} must be a finite number or one per scenario, got {value!r}")
    return a


@dataclass(frozen=True)
class NoiseSpec:
    """Band-limited white sensor noise (Simulink's block), on every ``x`` and ``x'`` channel.

    Each channel gets an independent stream: ``N(0, power / sample_time)`` samples held over
    ``sample_time``. The streams come from ``numpy.random.SeedSequence(seed, spawn_key=(c,))``
    for channel ``c``; ``seed`` may be one per scenario (an array), otherwise every scenario
    sees the same noise (common random numbers for a parameter sweep).

    Parameters
    ----------
    power : float
        Noise power ``P`` (the PSD height), >= 0.
    sample_time : float
        ``T`` [s], > 0.
    seed : int or array of int
    """

    power: float
    sample_time: float
    seed: Any = 0

    def __post_init__(self) -> None:
        if not np.isfinite(self.power) or self.power < 0:
            raise SimulationError(f"noise power must be >= 0, got {self.power}")
        if not np.isfinite(self.sample_time) or self.sample_time <= 0:
            raise SimulationError(f"noise sample_time must be > 0 s, got {self.sample_time}")
        for s in np.ravel(np.asarray(self.seed, dtype=object)):
            if (isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer))
                    or not 0 <= int(s) < 2**63):
                raise SimulationError("a noise seed is a whole number from 0 to 2**63 - 1, "
                                      f"got {s!r}")

    def samples(self, count: int, channels: int, batch: int) -> np.ndarray:
        """``count`` held values per channel, shape (count, batch, channels)."""
        streams, index = self.streams(count, channels, batch)
        return streams[:, index, :]

    def streams(self, count: int, channels: int, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """The distinct noise streams and which one each scenario sees.

        Returns
        -------
        streams : ndarray, shape (count, seeds, channels)
            One block per distinct seed (a shared seed gives one block for every scenario).
        index : ndarray of int, shape (batch,)
            ``samples(count, channels, batch)[:, b] == streams[:, index[b]]``.
        """
        seeds = np.atleast_1d(np.asarray(self.seed, dtype=np.int64))
        if seeds.size not in (1, batch):
            raise SimulationError(f"give one noise seed or {batch} (one per scenario)")
        std = np.sqrt(self.power / self.sample_time)
        order: dict[int, int] = {}
        index = np.empty(batch, dtype=np.int64)
        for b in range(batch):
            index[b] = order.setdefault(int(seeds[b if seeds.size > 1 else 0]), len(order))
        out = np.empty((count, len(order), channels))
        for s, q in order.items():
            for c in range(channels):
                rng = np.random.default_rng(np.random.SeedSequence(s, spawn_key=(c,)))
                out[:, q, c] = rng.standard_normal(count)
        out *= std
        return out, index


class TruePlant:
    """The true plant of each scenario: nominal model + modelling error + dead zone + delay.

    Parameters
    ----------
    system : SecondOrderSystem
        Nominal model (what the controller is designed from).
    delay : float
        Nominal input delay [s].
    right, left : array_like, shape (m,) or (batch, m), optional
        True dead-zone break-point magnitudes; ``None``: no dead zone.
    alpha_M, alpha_C, alpha_K, alpha_tau : float or array (batch,)
        Relative modelling errors: ``M(1+alpha_M)`` etc., ``tau (1+alpha_tau)``.
    saturation : Saturation or (upper, lower), optional
        The actuator's saturation after the dead zone, signed limits ``lower < 0 < upper``
        of shape (m,) or (batch, m) (issue 14).
    backlash : Backlash or (right, left[, initial]), optional
        The actuator's backlash (play operator) after the saturation: widths ``>= 0`` and
        the output before the first step (default 0), shape (m,) or (batch, m).
    deadzone_schedule : DeadZoneSchedule or sequence of them (one per scenario), optional
        A drifting dead zone: break points ``b_r(t), b_l(t)`` instead of ``right, left``
        (the result's ``true_right``, ``true_left`` are those at its last recorded time;
        :meth:`schedule_table` gives them at any time).
    delay_variation : DelayVariation, optional
        A true delay that varies in time around ``tau (1 + alpha_tau)`` (step, ramp, sine,
        seeded jitter, table; newest-wins or FIFO packets: :mod:`receptance.simulation.delay`,
        issue 15). ``None``: the constant delay.

    Notes
    -----
    The command passes, per input, dead zone -> saturation -> backlash -> delay line
    (reference maps in :mod:`receptance.control.nonlinear.actuators`).
    """

    def __init__(
        self,
        system: SecondOrderSystem,
        delay: float,
        right: Any = None,
        left: Any = None,
        *,
        alpha_M: Any = 0.0,
        alpha_C: Any = 0.0,
        alpha_K: Any = 0.0,
        alpha_tau: Any = 0.0,
        saturation: Any = None,
        backlash: Any = None,
        deadzone_schedule: Any = None,
        delay_variation: Any = None,
    ) -> None:
        self.system = system = as_model(system, second_order=True)
        self.n, self.m = system.n, system.m
        if not np.isfinite(delay) or delay < 0:
            raise SimulationError(f"the delay must be >= 0 s, got {delay}")
        self.delay = float(delay)
        if (right is None) != (left is None):
            raise SimulationError("give both right and left break points, or neither")
        self.schedule = _schedules(deadzone_schedule, self.m)
        if self.schedule is not None:
            if right is not None:
                raise SimulationError("give the dead zone's right/left break points or a "
                                      "deadzone_schedule, not both")
            r0 = [sc.at(0.0) for sc in self.schedule]
            right = np.stack([r for r, _ in r0])
            left = np.stack([lf for _, lf in r0])
        self.has_dead_zone = right is not None
        m = self.m
        if right is None:
            right = np.zeros(m)
            left = np.zeros(m)
        r = np.asarray(right, dtype=float)
        l_ = np.asarray(left, dtype=float)
        for name, a in (("right", r), ("left", l_)):
            if a.shape[-1:] != (m,) or a.ndim > 2:
                raise SimulationError(
                    f"dead-zone {name} must have shape ({m},) or (batch, {m}), got {a.shape}"
                )
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise SimulationError(
                    f"dead-zone {name} break points must be finite magnitudes >= 0, got "
                    f"{a.tolist()}"
                )
        self.right = np.atleast_2d(r)
        self.left = np.atleast_2d(l_)
        self.alpha = {
            k: _per_scenario(v, k)
            for k, v in (("alpha_M", alpha_M), ("alpha_C", alpha_C), ("alpha_K", alpha_K),
                         ("alpha_tau", alpha_tau))
        }
        if np.any(self.alpha["alpha_M"] <= -1):
            raise SimulationError("alpha_M must be > -1 (the mass must stay positive)")
        if np.any(self.alpha["alpha_tau"] < -1):
            raise SimulationError("alpha_tau must be >= -1 (the delay cannot be negative)")
        self.saturation = _saturation(saturation, self.m)
        self.backlash = _backlash(backlash, self.m)
        extra = [*(self.saturation or ()), *(self.backlash or ())]
        sizes = {a.shape[0] for a in (self.right, self.left, *self.alpha.values(), *extra)}
        if delay_variation is not None and not isinstance(delay_variation, dly.DelayVariation):
            raise SimulationError("delay_variation must be a DelayVariation, got "
                                  f"{type(delay_variation).__name__}")
        self.delay_variation = delay_variation
        if delay_variation is not None:
            sizes.add(delay_variation.batch)
        sizes -= {1}
        if len(sizes) > 1:
            raise SimulationError(f"per-scenario plant parameters disagree on the batch: {sizes}")
        self.batch = sizes.pop() if sizes else 1

    def schedule_table(self, times: np.ndarray, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """The drifting dead zone's break points at ``times``: two (len, m, batch) arrays."""
        sch = self.schedule
        assert sch is not None
        rl = [sc.at(times) for sc in sch]
        r = np.stack([a for a, _ in rl], axis=-1)
        lf = np.stack([b for _, b in rl], axis=-1)
        return (np.ascontiguousarray(np.broadcast_to(r, (len(times), self.m, batch))),
                np.ascontiguousarray(np.broadcast_to(lf, (len(times), self.m, batch))))

    @property
    def varies(self) -> bool:
        """Whether the linear dynamics differ between scenarios."""
        return any(self.alpha[k].size > 1 for k in ("alpha_M", "alpha_C", "alpha_K"))

    def scenario_system(self, b: int) -> SecondOrderSystem:
        """The true linear system of scenario ``b``."""
        def a(k: str) -> float:
            arr = self.alpha[k]
            return float(arr[b if arr.size > 1 else 0])

        if a("alpha_M") == a("alpha_C") == a("alpha_K") == 0.0:
            return self.system
        return self.system.with_changes(
            alpha_M=a("alpha_M"), alpha_C=a("alpha_C"), alpha_K=a("alpha_K")
        )

    def true_delay(self, batch: int) -> np.ndarray:
        """True delay of each scenario [s], shape (batch,)."""
        return np.broadcast_to(self.delay * (1.0 + self.alpha["alpha_tau"]), (batch,)).copy()

    def delay_split(self, h: float, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """The true delay as ``(D, eps)`` base steps: ``tau_true = (D + eps) h``, ``0 <= eps < 1``.

        A fraction within 1e-9 of a whole step is that step (so a delay that is a multiple
        of ``h`` in decimal, 5 s at 0.01 s, stays exactly 500 steps).
        """
        steps = self.true_delay(batch) / h
        D = np.floor(steps + 1e-9)
        eps = steps - D
        eps[np.abs(eps) < 1e-9] = 0.0
        return D.astype(np.int64), eps

    def zoh_split(self, h: float, eps: np.ndarray,
                  Bd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Input matrices of a step whose input switches at ``eps h`` (a fractional delay).

        Over ``[t, t + h)`` the delayed command is the older one ``u[j-D-1]`` until
        ``t + eps h`` and ``u[j-D]`` after, so, exactly, ``xi+ = Ad xi + G0 u[j-D] +
        G1 u[j-D-1]`` with ``G0 = Gamma((1 - eps) h)``, ``G1 = Gamma(h) - G0`` and
        ``Gamma(s) = int_0^s e^(A r) dr Bu`` (the ZOH input matrix over ``s``). Returns
        ``G0``, ``G1`` of shape (batch, 2n, m); a scenario with ``eps = 0`` gets
        ``G0 = Bd`` of :meth:`zoh` and ``G1 = 0``. ``Bd``: :meth:`zoh`'s, when computed
        already.
        """
        batch = eps.shape[0]
        N, m = 2 * self.n, self.m
        if Bd is None:
            _, Bd = self.zoh(h, batch)
        G0 = np.array(Bd[:, :, :m])
        G1 = np.zeros_like(G0)
        done: dict[tuple[int, float], np.ndarray] = {}  # one expm per system and fraction
        for b in np.flatnonzero(eps > 0):
            s = int(b) if self.varies else 0
            g0 = done.get((s, float(eps[b])))
            if g0 is None:
                A, Bu = self.continuous(s)
                aug = np.zeros((N + m, N + m))
                aug[:N, :N], aug[:N, N:] = A, Bu[:, :m]
                g0 = done[(s, float(eps[b]))] = sla.expm(aug * ((1.0 - eps[b]) * h))[:N, N:]
            G1[b] = G0[b] - g0
            G0[b] = g0
        return G0, G1

    def continuous(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """``xi' = A xi + Bu [u_bar; d]`` of scenario ``b`` (``d``: a force, shape (n,))."""
        sys_ = self.scenario_system(b)
        A, Bs = sys_.first_order()
        n = self.n
        Bdist = np.vstack([np.zeros((n, n)), np.linalg.inv(sys_.M)])
        return A, np.hstack([Bs, Bdist])

    def _continuous_stack(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`continuous` of scenarios ``0:count`` stacked, with the same arithmetic.

        The scaled matrices are those of :meth:`scenario_system` (``M (1 + alpha_M)``,
        ``C (1 + alpha_C) + 0 I``, ``K (1 + alpha_K)``; the nominal ones where every
        alpha is 0) and the stacked solves run LAPACK on each scenario as the single
        ones do, so the result equals ``continuous(b)`` bit for bit.
        """
        sys_ = self.system
        n, m = self.n, self.m
        M0, C0, K0, B0 = sys_.M, sys_.C, sys_.K, sys_.B

        def alpha(k: str) -> np.ndarray:
            a = self.alpha[k]
            return a if a.size > 1 else np.broadcast_to(a, (count,))

        aM, aC, aK = alpha("alpha_M")[:count], alpha("alpha_C")[:count], alpha("alpha_K")[:count]
        nominal = ((aM == 0.0) & (aC == 0.0) & (aK == 0.0))[:, None, None]
        M = np.where(nominal, M0, M0 * (1 + aM)[:, None, None])
        C = np.where(nominal, C0, C0 * (1 + aC)[:, None, None] + 0.0 * np.eye(n))
        K = np.where(nominal, K0, K0 * (1 + aK)[:, None, None])
        Bb = np.broadcast_to(B0, (count, n, m))
        A = np.zeros((count, 2 * n, 2 * n))
        A[:, :n, n:] = np.eye(n)
        A[:, n:, :n] = -np.linalg.solve(M, K)
        A[:, n:, n:] = -np.linalg.solve(M, C)
        Bu = np.zeros((count, 2 * n, m + n))
        Bu[:, n:, :m] = np.linalg.solve(M, Bb)
        Bu[:, n:, m:] = np.linalg.inv(M)
        return A, Bu

    def zoh(self, h: float, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH matrices at ``h``: ``Ad`` (batch, 2n, 2n), ``Bd`` (batch, 2n, m + n)."""
        N = 2 * self.n
        count = batch if self.varies else 1
        A, Bu = self._continuous_stack(count)
        p = Bu.shape[2]
        aug = np.zeros((count, N + p, N + p))
        aug[:, :N, :N] = A
        aug[:, :N, N:] = Bu
        E = sla.expm(aug * h)  # one stacked call for every scenario
        Ads = list(E[:, :N, :N])
        Bds = list(E[:, :N, N:])
        Ad = np.broadcast_to(np.stack(Ads), (batch, N, N))
        Bd = np.broadcast_to(np.stack(Bds), (batch, N, Bds[0].shape[1]))
        return Ad, Bd


def _per_input(value: Any, m: int, name: str) -> np.ndarray:
    """An actuator parameter as a (1|batch, m) float array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape[-1:] != (m,) or a.ndim > 2:
        raise SimulationError(f"{name} must have shape ({m},) or (batch, {m}), got {a.shape}")
    return np.atleast_2d(a)


def _saturation(value: Any, m: int) -> tuple[np.ndarray, np.ndarray] | None:
    if value is None:
        return None
    up, lo = (value.upper, value.lower) if isinstance(value, Saturation) else value
    up, lo = _per_input(up, m, "saturation upper"), _per_input(lo, m, "saturation lower")
    try:
        saturation_limits(up, lo)
    except ReceptanceError as exc:
        raise SimulationError(str(exc)) from None
    return up, lo


def _backlash(value: Any, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    if value is None:
        return None
    if isinstance(value, Backlash):
        value = (value.right, value.left, value.initial)
    right, left, *rest = value
    y0 = rest[0] if rest else 0.0
    out = (_per_input(right, m, "backlash right"), _per_input(left, m, "backlash left"),
           _per_input(y0, m, "backlash initial"))
    for name, a in zip(("right", "left", "initial"), out, strict=True):
        if not np.all(np.isfinite(a)):
            raise SimulationError(f"backlash {name} must be finite, got {a.tolist()}")
        if name != "initial" and np.any(a < 0):
            raise SimulationError(f"backlash {name} width is negative ({a.min():.6g}); widths "
                                  "are magnitudes >= 0 (the gap is right + left)")
    return out


def _schedules(value: Any, m: int) -> list[DeadZoneSchedule] | None:
    if value is None:
        return None
    sch = [value] if isinstance(value, DeadZoneSchedule) else list(value)
    for sc in sch:
        if not isinstance(sc, DeadZoneSchedule):
            raise SimulationError("deadzone_schedule must be a DeadZoneSchedule or one per "
                                  f"scenario, got {type(sc).__name__}")
        if sc.m not in (1, m):
            raise SimulationError(f"a dead-zone schedule has {sc.m} inputs; the plant has {m}")
    if any(sc.m != m for sc in sch):
        sch = [_widen(sc, m) for sc in sch]
    return sch


def _widen(sc: DeadZoneSchedule, m: int) -> DeadZoneSchedule:
    """A one-input schedule repeated for ``m`` inputs."""
    if sc.m == m:
        return sc
    return DeadZoneSchedule(sc.kind, sc.times, np.repeat(sc.right, m, axis=1),
                            np.repeat(sc.left, m, axis=1))


def _signal(fn: Callable[[float], Any] | None, t: float, batch: int, width: int, name: str):
    if fn is None:
        return None
    val = np.asarray(fn(t), dtype=float)
    try:
        return np.broadcast_to(val, (batch, width))
    except ValueError:
        raise SimulationError(
            f"{name}(t) returned shape {val.shape}; give ({width},) or (batch, {width})"
        ) from None


def simulate(
    plant: TruePlant,
    controller: Any,
    *,
    t_final: float,
    h: float,
    x0: Any,
    xdot0: Any,
    batch: int | None = None,
    noise: NoiseSpec | None = None,
    input_disturbance: Callable[[float], Any] | None = None,
    output_disturbance: Callable[[float], Any] | None = None,
    record_every: float | None = None,
    method: Literal["exact", "reference"] = "exact",
    divergence_limit: float = 1e6,
    progress: bool = False,
    info: dict[str, Any] | None = None,
    engine: Literal["auto", "numpy", "compiled", "specialised"] = "auto",
) -> Result:
    """Run the closed loop of ``plant`` and ``controller`` for every scenario.

    Parameters
    ----------
    plant : TruePlant
    controller : Controller
        Called every ``controller.dt`` (a whole multiple of ``h``); reset here.
    t_final : float
        Duration [s]: a whole number (>= 1) of base steps ``h`` (to 1e-9 relative); the
        run ends exactly at ``t_final``. Any other value raises :class:`SimulationError`
        (never rounded to a neighbouring step count).
    h : float
        Base step [s].
    x0, xdot0 : array_like, shape (n,) or (batch, n)
        Initial state (finite).
    batch : int, optional
        Number of scenarios (default: from the plant and the initial state).
    noise : NoiseSpec, optional
        Sensor noise on ``x`` and ``x'``.
    input_disturbance : callable, optional
        ``t -> d`` force of shape (n,) or (batch, n), held over each base step, entering
        as ``M x'' + C x' + K x = B u_bar(t - tau) + d(t)``.
    output_disturbance : callable, optional
        ``t -> w`` of shape (2n,) or (batch, 2n) added to the measured ``[x; x']``.
    record_every : float, optional
        Recording period [s], a whole multiple of ``h`` (default: ``controller.Ts``).
    method : {"exact", "reference"}
        ``"reference"`` integrates the plant with ``solve_ivp`` (RK45, ``rtol = 1e-11``).
    divergence_limit : float
        A scenario diverges when ``max |xi|`` exceeds this times
        ``max(1, max |x0|, max |xdot0|)``.
    progress : bool
        Show a rich progress bar.
    info : dict, optional
        Stored in :attr:`Result.info`.
    engine : {"auto", "numpy", "compiled", "specialised"}
        Which rendering of the loop (:mod:`receptance.simulation.loop`, one description
        of every equation) runs; all give the same numbers. ``"compiled"`` (alias
        ``"specialised"``): numba, written out for the controller's structure, compiled
        once per structure (seconds) and cached on disk, parallel over scenarios; it runs
        a :class:`~receptance.control.controller.Controller` whose blocks it knows and
        ``method="exact"``. ``"numpy"``: the same statements run by Python (per scenario,
        or on numpy vectors for 8 or more scenarios); it also runs any controller object
        with ``reset``/``step`` and ``method="reference"``. ``"auto"`` (default):
        compiled when the structure is compiled already or the run has at least
        :data:`AUTO_COMPILE_WORK` scenario-steps, else numpy; a structure not compiled
        yet runs on numpy while a background process compiles it, up to
        :data:`COLD_INTERPRET_WORK` scenario-steps (:mod:`~receptance.simulation.background`;
        ``info["compiling"]`` names the module). :attr:`Result.info` ``["engine"]`` says
        which ran.

    Returns
    -------
    Result
    """
    if not isinstance(plant, TruePlant):
        raise SimulationError(f"plant must be a TruePlant (TruePlant(system, delay, ...)), got "
                              f"{type(plant).__name__}")
    if not (callable(getattr(controller, "reset", None))
            and callable(getattr(controller, "step", None))):
        raise SimulationError("controller must be a Controller (build_controller(case)) or an "
                              f"object with reset() and step(), got {type(controller).__name__}")
    n, m = plant.n, plant.m
    N = 2 * n
    if not np.isfinite(h) or h <= 0:
        raise SimulationError(f"the base step h must be a positive number of seconds, got {h}")
    if not np.isfinite(t_final) or t_final <= 0:
        raise SimulationError(f"t_final must be > 0 s, got {t_final}")
    if method not in ("exact", "reference"):
        raise SimulationError(f"method must be 'exact' or 'reference', got {method!r}")
    if engine not in ("auto", "numpy", "compiled", "specialised"):
        raise SimulationError(
            f"engine must be 'auto', 'numpy' or 'compiled' ('specialised'), got {engine!r}")
    steps_of(controller.Ts, h, "the controller sample time Ts")
    c_steps = steps_of(controller.dt, h, "the controller period")
    if c_steps < 1:
        raise SimulationError("the controller period must be >= h")
    x0 = numeric(x0, "x0", SimulationError)
    xdot0 = numeric(xdot0, "xdot0", SimulationError)
    for name, a in (("x0", x0), ("xdot0", xdot0)):
        if a.shape[-1:] != (n,) or a.ndim > 2:
            raise SimulationError(f"{name} must have shape ({n},) or (batch, {n}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise SimulationError(f"{name} contains NaN or inf; give a finite initial state")
    sizes = {plant.batch, x0.shape[0] if x0.ndim == 2 else 1,
             xdot0.shape[0] if xdot0.ndim == 2 else 1} - {1}
    if batch is not None:
        sizes |= {int(batch)} - {1}
    if len(sizes) > 1:
        raise SimulationError(f"the scenario counts disagree: {sorted(sizes)}")
    B = sizes.pop() if sizes else 1
    rec_steps = steps_of(controller.Ts if record_every is None else record_every, h,
                         "record_every")
    rec_steps = max(rec_steps, 1)
    total = steps_of(t_final, h, "t_final")
    if total < 1:
        raise SimulationError(f"t_final = {t_final:.12g} s is shorter than one base step "
                              f"h = {h:.12g} s; nothing would be simulated")
    n_rec = total // rec_steps + 1
    line = float(np.max(plant.true_delay(B))) / h + 2
    check_memory(8.0 * B * (line * m + n_rec * (4 * n + 6 * m))
                 + (8.0 * (total + 1 + (t_final / noise.sample_time + 1) * N * B)
                    if noise is not None else 0.0),
                 f"a run of {total} steps ({B} scenario(s), a delay line of {line:.3g} steps"
                 + (f", {t_final / noise.sample_time:.3g} noise samples per channel)"
                    if noise is not None else ")"),
                 "shorten t_final or the delay, or lengthen the step or record_every",
                 SimulationError)

    # true plant
    Ad, Bd = plant.zoh(h, B)
    D, eps = plant.delay_split(h, B)
    right = np.ascontiguousarray(np.broadcast_to(plant.right, (B, m)))
    left = np.ascontiguousarray(np.broadcast_to(plant.left, (B, m)))
    xi = np.empty((B, N))
    xi[:, :n] = np.broadcast_to(x0, (B, n))
    xi[:, n:] = np.broadcast_to(xdot0, (B, n))
    limit = divergence_limit * max(1.0, float(np.max(np.abs(xi))))

    controller.reset(B)
    pack = _pack_of(controller, B)
    if pack is None and engine in ("compiled", "specialised"):
        raise SimulationError(
            f"engine={engine!r} cannot run this loop: the controller is a "
            f"{type(controller).__name__} whose blocks the compiled loop does not know; "
            "use engine='numpy' or 'auto'")
    if method == "reference" and engine in ("compiled", "specialised"):
        raise SimulationError(f"engine={engine!r} cannot run method='reference' (solve_ivp "
                              "steps the plant); use engine='numpy' or 'auto'")
    run = _Run(plant, controller, pack, Ad=Ad, Bd=Bd, D=D, eps=eps, right=right, left=left,
               xi=xi,
               h=h, total=total, c_steps=c_steps, rec_steps=rec_steps, n_rec=n_rec,
               t_final=t_final, noise=noise, input_disturbance=input_disturbance,
               output_disturbance=output_disturbance, method=method)
    loop = run.choose(engine)
    out = run.go(loop, limit, progress)
    out.info.update({"method": method, **(info or {})})
    return out


def _pack_of(controller: Any, batch: int) -> Any:
    """The packed state of a :class:`Controller` whose blocks the loop knows, else ``None``."""
    if type(controller) is not Controller:
        return None
    return controller.pack or compiled.pack_controller(controller, batch)


class _Hook:
    """A controller object of the user's, called back by the interpreted loop.

    ``rows`` holds the values the loop carries between calls (``v``, ``u_hat``, ``u_bar``,
    estimates, ``omega``, ``x_f``, ``x_f'``), scenario-last.
    """

    def __init__(self, controller: Any, B: int, n: int, m: int) -> None:
        self.ctl = controller
        self.n = n
        self.needs_ubar = bool(getattr(controller, "needs_ubar", False))
        self.rows = [np.zeros((m, B)) for _ in range(6)] + [np.zeros((n, B)) for _ in range(2)]

    def __call__(self, k: int, me: tuple, ubar: tuple) -> tuple:
        n = self.n
        meas = np.stack(me, axis=1)
        u = self.ctl.step(meas[:, :n], meas[:, n:], np.stack(ubar, axis=1)
                          if self.needs_ubar else None)
        u = np.asarray(u, dtype=float)
        xf, xdf = self.ctl.predicted_state
        est = self.ctl.estimates
        om = self.ctl.omega
        zeros = np.zeros_like(u)
        r, lft = (zeros, zeros) if est is None else (np.asarray(est[0]), np.asarray(est[1]))
        return (u.T, np.asarray(self.ctl.v).T, r.T, lft.T,
                (zeros if om is None else np.asarray(om)).T, np.asarray(xf).T,
                np.asarray(xdf).T)


class _Run:
    """The arrays of one :func:`simulate` call and the loop that advances them."""

    def __init__(self, plant: TruePlant, controller: Any, pack: Any, *, Ad: np.ndarray,
                 Bd: np.ndarray, D: np.ndarray, eps: np.ndarray, right: np.ndarray,
                 left: np.ndarray,
                 xi: np.ndarray, h: float, total: int, c_steps: int, rec_steps: int,
                 n_rec: int, t_final: float, noise: NoiseSpec | None,
                 input_disturbance: Any, output_disturbance: Any, method: str) -> None:
        B, N = xi.shape
        n, m = plant.n, plant.m
        self.plant, self.controller, self.pack = plant, controller, pack
        self.B, self.n, self.m, self.h = B, n, m, float(h)
        self.total, self.c_steps, self.rec_steps, self.n_rec = total, c_steps, rec_steps, n_rec
        self.D, self.eps, self.right, self.left = D, eps, right, left
        self.din_fn, self.dout_fn = input_disturbance, output_disturbance
        self.tv = None
        if plant.delay_variation is not None:  # the pieces of each step carry the fractions
            if method == "reference":
                raise SimulationError("method='reference' does not run a time-varying delay; "
                                      "use method='exact' (exact for the packets' arrivals)")
            self.tv = self._delay_pieces(Bd, total)
            eps = np.zeros_like(eps)
        frac = bool(np.any(eps > 0))  # a true delay that is not a whole number of steps
        shared = not plant.varies and not (frac and np.ptp(eps) > 0)
        # plant matrices scenario-last: (N, N, 1) shared or (N, N, B); writeable C copies
        # everywhere (one compiled signature for every run)
        sl = slice(0, 1) if shared else slice(None)
        Bu = np.array(Bd[:, :, :m])
        Bp = np.zeros((B, N, m if frac else 0))
        if frac:
            Bu, Bp = plant.zoh_split(h, eps, Bd)
        PAd = np.array(np.moveaxis(np.broadcast_to(Ad, (B, N, N))[sl], 0, -1), order="C")
        PBu = np.array(np.moveaxis(Bu[sl], 0, -1), order="C")
        PBp = np.array(np.moveaxis(Bp[sl], 0, -1), order="C")
        PBd = np.array(np.moveaxis(Bd[sl, :, m:], 0, -1), order="C")
        L = int(D.max()) + (2 if frac else 1)
        if self.tv is not None:
            L = max(L, self.tv[0].max_offset + 1)
        self.state = (np.array(xi.T, order="C"), np.zeros((m, B)), np.zeros((L, m, B)))
        self.plant_arrays = (PAd, PBu, PBp, PBd, np.array(D, dtype=np.int64),
                             np.array(right.T, order="C"), np.array(left.T, order="C"))
        if noise is not None and noise.power > 0:
            n_noise = int(np.floor(t_final / noise.sample_time + _WHOLE)) + 1
            streams, sidx = noise.streams(n_noise, N, B)
            nidx = np.minimum((np.arange(total + 1) / (noise.sample_time / h) + _WHOLE)
                              .astype(np.int64), n_noise - 1)
        else:
            streams, sidx, nidx = (np.zeros((1, 1, N)), np.zeros(B, np.int64),
                                   np.zeros(0, np.int64))
        self.noise = (streams, nidx, sidx)
        ratio = int(getattr(controller, "ratio", 1))
        n_samples = total // (c_steps * ratio) + 1
        exc = np.zeros(n_samples)
        if pack is not None and controller.excitation is not None:
            exc[:] = [float(controller.excitation(s * controller.Ts)) for s in range(n_samples)]
        self.exc = exc
        self.flags = (np.zeros(B, dtype=np.bool_), np.full(B, np.nan),
                      np.full(B, -1, dtype=np.int64))
        self.rec = {k: np.zeros((n_rec, B, w)) for k, w in (
            ("x", n), ("xdot", n), ("v", m), ("u_hat", m), ("u_bar", m), ("x_f", n),
            ("xdot_f", n), ("right", m), ("left", m), ("omega", m))}
        self.act = self._actuator_arrays(plant, B)
        kw = dict(shared=shared, has_noise=nidx.shape[0] > 0, frac=frac,
                  dout=output_disturbance is not None, din=input_disturbance is not None,
                  reference=method == "reference",
                  **({"tv": self.tv[0].pieces} if self.tv is not None else {}))
        if self.act is not None:
            kw.update(psat=plant.saturation is not None, pbl=plant.backlash is not None,
                      pdzs=plant.schedule is not None)
        self.hook = None
        if pack is None:
            self.hook = _Hook(controller, B, n, m)
            self.st = lp.opaque_structure(n, m, estimates=controller.estimates is not None,
                                          omega=controller.omega is not None, **kw)
        else:
            self.st = lp.structure(pack, **kw)
        self.ref = self._reference_step() if method == "reference" else None

    def _truth(self, side: int, t_end: float) -> np.ndarray:
        """The true break points (0: right, 1: left) as (B, m), for the result.

        A drifting dead zone (issue 14) gives those at the run's last recorded time.
        """
        if self.plant.schedule is None:
            return (self.right if side == 0 else self.left).copy()
        table = self.plant.schedule_table(np.array([float(t_end)]), self.B)[side]
        return np.array(table[0].T)

    @staticmethod
    def _actuator_arrays(plant: TruePlant, B: int) -> tuple | None:
        """``(sat_hi, sat_lo, bl_r, bl_l, bl_y)`` scenario-last (m, B); None without them."""
        if plant.saturation is None and plant.backlash is None and plant.schedule is None:
            return None
        m = plant.m

        def cols(a: Any) -> np.ndarray:
            return np.array(np.broadcast_to(a, (B, m)).T, order="C")

        empty = np.zeros((m, B))
        hi, lo = (empty, empty) if plant.saturation is None else map(cols, plant.saturation)
        br, bl, y0 = ((empty, empty, empty.copy()) if plant.backlash is None
                      else map(cols, plant.backlash))
        return (hi, lo, br, bl, y0)

    def _delay_pieces(self, Bd: np.ndarray, total: int) -> tuple:
        """A time-varying delay: ``(packet plan, systems, mean delay in steps)`` of the run."""
        plant, B, h, c = self.plant, self.B, self.h, self.c_steps
        var = plant.delay_variation
        t = np.arange(total // c + 1) * (c * h)  # packets: one per controller call
        scale = np.broadcast_to(1.0 + plant.alpha["alpha_tau"], (B,)).astype(float)
        tau = var.delays(t, plant.true_delay(B), scale)
        packets = dly.plan(tau, c * h, h, c, total, var.order)
        m = self.m
        count = B if plant.varies else 1
        systems = [(A, Bu[:, :m]) for A, Bu in (plant.continuous(b) for b in range(count))]
        self.Bd_u = np.array(np.broadcast_to(Bd[:, :, :m], (B, Bd.shape[1], m)))
        return packets, systems, tau.mean(axis=1) / h

    def _delay_args(self, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray]:
        """Line offsets and piece matrices of the steps ``j0:j1`` (``dq``, ``dg``)."""
        packets, systems, _ = self.tv
        dq, start, live = packets.rows(j0, j1)
        dg = dly.piece_matrices(start, live, self.h, self.Bd_u, systems)
        return dq, dg

    def _reference_step(self) -> Any:
        """The plant over one base step by ``solve_ivp`` (vectors over scenarios)."""
        from scipy.integrate import solve_ivp

        plant, B, h = self.plant, self.B, self.h
        conts = [plant.continuous(b if plant.varies else 0) for b in range(B)]
        zeros = np.zeros(self.n)

        eps = self.eps

        def step(xs: tuple, us: tuple, ds: tuple, ups: tuple = ()) -> np.ndarray:
            x = np.stack(xs)
            u = np.stack(us)
            d = np.stack(ds) if ds else None
            up = np.stack(ups) if ups else None  # the older input, until eps h
            out = np.empty_like(x)
            for b in range(B):
                A, Bu = conts[b]
                db = zeros if d is None else d[:, b]
                y = x[:, b]
                pieces = [(0.0, h, u[:, b])]
                if up is not None and eps[b] > 0:
                    pieces = [(0.0, eps[b] * h, up[:, b]), (eps[b] * h, h, u[:, b])]
                for t0, t1, ub in pieces:
                    f = Bu @ np.concatenate([ub, db])
                    y = solve_ivp(lambda _t, y, A=A, f=f: A @ y + f, (t0, t1), y,
                                  method="RK45", rtol=1e-11, atol=1e-13).y[:, -1]
                out[:, b] = y
            return out

        return step

    def choose(self, engine: str) -> Any:
        """The rendering that runs: compiled (numba) or interpreted (see :func:`simulate`)."""
        B, work = self.B, self.B * self.total
        asked = engine in ("compiled", "specialised")
        if engine != "numpy":
            loop = None
            # the cache may decide only where it changes no number: AUTO_USES_CACHE off,
            # the rendering and its width follow from the run's size alone
            cached = AUTO_USES_CACHE
            if B >= 8 and (cached or work >= WIDE_WORK):
                # 4 scenarios side by side: when compiled before or for long runs
                loop = lp.compiled_loop(self.st, batch=B, compile_new=work >= WIDE_WORK)
            if loop is None and (asked or cached or work >= AUTO_COMPILE_WORK):
                new = asked or work >= AUTO_COMPILE_WORK
                later = (new and not asked and cached and work <= COLD_INTERPRET_WORK
                         and background.enabled())
                loop = lp.compiled_loop(self.st, batch=1, compile_new=new and not later)
                if loop is None and later:  # interpreted now; compiled for the next run
                    path = lp.loop_file(self.st, batch=1)
                    if path is not None and background.schedule(path, self._args(0, 0, 0.0)):
                        self.compiling = str(path)
            if loop is None and asked:
                raise SimulationError(
                    f"engine={engine!r}: this controller's step is too large to write out "
                    f"(over loop.MAX_TERMS = {lp.MAX_TERMS} matrix entries) or no folder "
                    "is writable; use engine='numpy'")
            if loop is not None:
                try:
                    loop.prepare(*self._args(0, 0, 0.0))
                except Exception as exc:  # noqa: BLE001 - a generator bug must not stop a run
                    if asked:
                        raise SimulationError(
                            f"engine={engine!r}: the generated loop {loop.path} failed to "
                            f"compile ({type(exc).__name__}: {exc}); use engine='numpy' and "
                            "report this structure") from exc
                    self.kernel_error = f"{type(exc).__name__}: {exc}"
                    loop = None
            if loop is not None:
                return loop
        return lp.interpreted_loop(self.st, batch=B)

    def _args(self, j0: int, j1: int, limit: float) -> tuple:
        """The driver's arguments for the steps ``j0:j1``."""
        B, n, h = self.B, self.n, self.h

        def table(fn: Any, width: int, name: str) -> np.ndarray:
            """``fn(t)`` at the steps ``j0:j1``, (steps, width, B); empty without ``fn``."""
            if fn is None or j1 <= j0:
                return np.zeros((0, width, B))
            if callable(getattr(fn, "table", None)):  # a disturbance.Force: all at once
                return fn.table(np.arange(j0, j1) * h, B)
            return np.stack([_signal(fn, j * h, B, width, name).T for j in range(j0, j1)])

        dout = table(self.dout_fn, 2 * n, "output_disturbance")
        din = table(self.din_fn, n, "input_disturbance")
        pk = self.pack
        S, P, I = (pk.S, pk.P, pk.I) if pk is not None else (
            np.zeros((1, B)), np.zeros(1), np.zeros(1, dtype=np.int64))
        r = self.rec
        streams, nidx, sidx = self.noise
        args = ((j0, j1, self.total, self.c_steps, self.rec_steps), h, float(limit),
                self.state, self.plant_arrays, (streams, nidx, sidx, dout, din),
                (S, P, I, self.exc),
                (r["x"], r["xdot"], r["v"], r["u_hat"], r["u_bar"], r["x_f"], r["xdot_f"],
                 r["right"], r["left"], r["omega"]), self.flags, (self.hook, self.ref)
                if (self.hook is not None or self.ref is not None) else None)
        if self.tv is not None:
            args = (*args, self._delay_args(j0, j1))
        if self.act is None:
            return args
        m = self.m
        if self.plant.schedule is not None and j1 > j0:
            dzr, dzl = self.plant.schedule_table(np.arange(j0, j1) * h, B)
        else:
            dzr = dzl = np.zeros((0, m, B))
        return (*args[:10], (*self.act, dzr, dzl), *args[10:])

    def go(self, loop: Any, limit: float, progress: bool) -> Result:
        """Advance every scenario to ``t_final`` (or until all diverged); the result."""
        B, total, h = self.B, self.total, self.h
        div, div_at, div_step = self.flags
        chunk = max(1, min(total + 1, 4096))
        if self.tv is not None:  # the pieces' matrices of a chunk: at most ~16 MB
            G = self.tv[0].pieces * 2 * self.n * self.m * B
            chunk = max(1, min(chunk, 2_000_000 // G))
        bar = task = None
        if progress:
            from rich.progress import Progress

            bar = Progress(transient=True)
            bar.start()
            task = bar.add_task("simulating", total=total)
        j_last = total
        try:
            for j0 in range(0, total + 1, chunk):
                j1 = min(total + 1, j0 + chunk)
                _run_blocks(loop, B, self._args(j0, j1, limit))
                if bar is not None:
                    bar.update(task, completed=j1 - 1)
                if div.all():  # stop at the step where the last scenario diverged
                    j_last = int(div_step.max())
                    break
                j_last = j1 - 1
        finally:
            if bar is not None:
                bar.stop()
        k_rec = j_last // self.rec_steps + 1 if div.all() else self.n_rec
        if self.pack is not None:
            self.pack.calls = min(j_last, total) // self.c_steps + 1
            if self.pack is self.controller.pack:  # its own pack: copy into its blocks
                self.controller.sync()
            else:  # packed here (compiled=False): load the run's state into the objects
                compiled.write_back(self.controller, self.pack)
        rec = {k: v[:k_rec] for k, v in self.rec.items()}
        t_rec = np.arange(self.n_rec) * self.rec_steps * h
        has = self.plant.has_dead_zone
        info: dict[str, Any] = {"engine": "compiled" if loop.kind == "compiled" else "numpy",
                                "kernel": loop.kind}
        if getattr(self, "kernel_error", None):
            info["kernel_error"] = self.kernel_error
        if loop.kind != "compiled" and getattr(self, "compiling", None):
            info["compiling"] = self.compiling  # in the background, for the next run
        return Result(
            t=t_rec[:k_rec],
            true_right=self._truth(0, t_rec[k_rec - 1]) if has else np.zeros((B, self.m)),
            true_left=self._truth(1, t_rec[k_rec - 1]) if has else np.zeros((B, self.m)),
            diverged=div.copy(),
            diverged_at=div_at,
            h=float(h),
            Ts=float(self.controller.Ts),
            delay_steps=self.D + self.eps if self.tv is None else self.tv[2],
            info=info,
            **rec,
        )


#: scenario-steps from which ``engine="auto"`` compiles a structure not compiled before
#: (numba, 2-9 s once; cached on disk, so every later run of the structure takes
#: milliseconds); shorter runs are interpreted (Python: ~13 us per scenario-step)
AUTO_COMPILE_WORK = 20_000
#: scenario-steps up to which ``engine="auto"`` runs a structure not compiled yet interpreted
#: (at ~20 us per scenario-step: seconds, less than numba's 5-10 s compile) while a
#: low-priority process compiles it for the next run
#: (:mod:`receptance.simulation.background`); longer runs compile first, as before. Only
#: with :data:`AUTO_USES_CACHE` (the cache then decides, the numbers being the same)
COLD_INTERPRET_WORK = 250_000
#: ``engine="auto"`` runs a structure compiled before (in this process or on disk) however
#: short the run; ``False``: the rendering follows from the run's size alone, so a fresh and
#: a used cache run the same paths (the test suite's setting; the numbers are the same
#: either way)
AUTO_USES_CACHE = True
#: scenario-steps from which a batch of 8 or more compiles the loop with 4 scenarios side
#: by side when that is not compiled yet (~20 s instead of ~4 s; 1.7-2x faster per
#: scenario); once compiled it is used for every batch of 8 or more
WIDE_WORK = 10_000_000


_pool: Any = None
_pool_size = 0


def _threads() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def _run_blocks(loop: Any, B: int, args: tuple) -> None:
    """``loop`` over every scenario; compiled batches split among the CPUs' threads.

    The compiled loop releases the GIL; the threads are kept between calls (starting them
    for every chunk of steps cost ~2 ms a chunk).
    """
    global _pool, _pool_size
    threads = max(1, min(_threads(), B)) if loop.kind == "compiled" and B >= 8 else 1
    if threads == 1:
        loop(0, B, *args)
        return
    if _pool is None or _pool_size < threads:
        from concurrent.futures import ThreadPoolExecutor

        _pool = ThreadPoolExecutor(threads, thread_name_prefix="receptance-loop")
        _pool_size = threads
    edges = np.linspace(0, B, threads + 1).round().astype(int)
    futs = [_pool.submit(loop, int(a), int(b), *args)
            for a, b in zip(edges[:-1], edges[1:], strict=True)]
    for f in futs:
        f.result()
