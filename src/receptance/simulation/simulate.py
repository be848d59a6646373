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

By default (``engine="auto"``) the whole loop runs in the compiled kernel of
:mod:`receptance.simulation.kernel` (the controller's blocks packed into flat arrays, blocks of
scenarios in parallel threads) whenever it knows every block; it gives the numbers of
the step-by-step numpy loop (``engine="numpy"``, which calls ``controller.step``) to
rounding, including divergence handling and the recorded arrays.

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

from receptance.errors import SimulationError
from receptance.models.system import SecondOrderSystem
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
    ) -> None:
        self.system = system
        self.n, self.m = system.n, system.m
        if not np.isfinite(delay) or delay < 0:
            raise SimulationError(f"the delay must be >= 0 s, got {delay}")
        self.delay = float(delay)
        if (right is None) != (left is None):
            raise SimulationError("give both right and left break points, or neither")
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
        sizes = {a.shape[0] for a in (self.right, self.left, *self.alpha.values())} - {1}
        if len(sizes) > 1:
            raise SimulationError(f"per-scenario plant parameters disagree on the batch: {sizes}")
        self.batch = sizes.pop() if sizes else 1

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
    engine: Literal["auto", "numpy", "compiled", "generic", "specialised"] = "auto",
) -> Result:
    """Run the closed loop of ``plant`` and ``controller`` for every scenario.

    Parameters
    ----------
    plant : TruePlant
    controller : Controller
        Called every ``controller.dt`` (a whole multiple of ``h``); reset here.
    t_final : float
        Duration [s].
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
    engine : {"auto", "numpy", "compiled", "generic", "specialised"}
        ``"compiled"``: the whole loop in one compiled kernel, parallel over the
        scenarios, with the same numbers as the numpy loop (to rounding); it runs a
        :class:`~receptance.control.controller.Controller` whose blocks it knows
        (continuous/discrete FSP or none; UIO, reference [15], fixed or no break points),
        ``method="exact"`` and no disturbance callables. Two compiled kernels give the
        same numbers bit for bit: the generic one (:mod:`receptance.simulation.kernel`) and one
        written out for the controller's structure (:mod:`receptance.simulation.kernel_gen`, 2-5x
        faster, compiled once per structure in seconds and cached on disk). The
        specialised kernel runs when it is already compiled or the run is long (at least
        ``kernel_gen.SPECIALISE_MIN_WORK`` scenario-steps); ``"specialised"`` and
        ``"generic"`` ask for one. ``"numpy"``: the step-by-step loop that calls
        ``controller.step``. ``"auto"`` (default): compiled when supported.
        :attr:`Result.info` ``["engine"]`` and ``["kernel"]`` say which ran.

    Returns
    -------
    Result
    """
    n, m = plant.n, plant.m
    N = 2 * n
    if not np.isfinite(h) or h <= 0:
        raise SimulationError(f"the base step h must be a positive number of seconds, got {h}")
    if not np.isfinite(t_final) or t_final <= 0:
        raise SimulationError(f"t_final must be > 0 s, got {t_final}")
    if method not in ("exact", "reference"):
        raise SimulationError(f"method must be 'exact' or 'reference', got {method!r}")
    if engine not in ("auto", "numpy", "compiled", "generic", "specialised"):
        raise SimulationError(
            "engine must be 'auto', 'numpy', 'compiled', 'generic' or 'specialised', "
            f"got {engine!r}")
    steps_of(controller.Ts, h, "the controller sample time Ts")
    c_steps = steps_of(controller.dt, h, "the controller period")
    if c_steps < 1:
        raise SimulationError("the controller period must be >= h")
    steps_of(plant.delay, h, "the nominal delay")
    x0 = np.asarray(x0, dtype=float)
    xdot0 = np.asarray(xdot0, dtype=float)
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
    total = int(round(t_final / h))
    n_rec = total // rec_steps + 1

    # true plant
    Ad, Bd = plant.zoh(h, B)
    shared = not plant.varies
    AdT = np.ascontiguousarray(Ad[0].T)
    BuT = np.ascontiguousarray(Bd[0][:, :m].T)
    BdistT = np.ascontiguousarray(Bd[0][:, m:].T)
    tau_true = plant.true_delay(B)
    D = np.rint(tau_true / h).astype(int)
    right = np.ascontiguousarray(np.broadcast_to(plant.right, (B, m)))
    left = np.ascontiguousarray(np.broadcast_to(plant.left, (B, m)))
    L = int(D.max()) + 1
    line = np.zeros((L, B, m))
    rows = np.arange(B)

    xi = np.empty((B, N))
    xi[:, :n] = np.broadcast_to(x0, (B, n))
    xi[:, n:] = np.broadcast_to(xdot0, (B, n))
    scale = max(1.0, float(np.max(np.abs(xi))))
    limit = divergence_limit * scale

    controller.reset(B)
    pack = None
    if engine != "numpy":
        why = _compiled_unsupported(controller, method, input_disturbance, output_disturbance)
        if why is None:
            from receptance.control import compiled

            pack = controller.pack or compiled.pack_controller(controller, B)
            if pack is None:
                why = "a controller block the kernel does not know"
        if why is not None and engine in ("compiled", "generic", "specialised"):
            raise SimulationError(f"engine={engine!r} cannot run this loop: {why}; "
                                  "use engine='numpy' or 'auto'")
    if pack is not None:
        return _simulate_compiled(
            pack, controller, Ad=Ad, Bd=Bd, shared=shared, D=D, right=right, left=left,
            xi=xi, limit=limit, noise=noise, t_final=t_final, h=h, c_steps=c_steps,
            rec_steps=rec_steps, total=total, n_rec=n_rec, has_dead_zone=plant.has_dead_zone,
            progress=progress, info={"engine": "compiled", "method": method, **(info or {})},
            kernel_choice={"generic": "generic", "specialised": "specialised"}.get(
                engine, "auto"),
        )

    noise_vals = None
    noise_steps = 1
    if noise is not None and noise.power > 0:
        n_noise = int(np.floor(t_final / noise.sample_time + _WHOLE)) + 1
        noise_vals = noise.samples(n_noise, N, B)
        noise_steps = noise.sample_time / h

    rec = {k: np.zeros((n_rec, B, w)) for k, w in (
        ("x", n), ("xdot", n), ("v", m), ("u_hat", m), ("u_bar", m), ("x_f", n),
        ("xdot_f", n), ("right", m), ("left", m), ("omega", m))}
    t_rec = np.arange(n_rec) * rec_steps * h
    diverged = np.zeros(B, dtype=bool)
    diverged_at = np.full(B, np.nan)
    u_hat = np.zeros((B, m))
    ubar_act = np.zeros((B, m))
    needs_ubar = getattr(controller, "needs_ubar", False)

    ref_fun = None
    if method == "reference":
        from scipy.integrate import solve_ivp

        conts = [plant.continuous(b if plant.varies else 0) for b in range(B)]

        def ref_fun(xi_now: np.ndarray, u_in: np.ndarray, d_in: np.ndarray) -> np.ndarray:
            out = np.empty_like(xi_now)
            for b in range(B):
                A, Bu = conts[b]
                f = Bu @ np.concatenate([u_in[b], d_in[b]])
                sol = solve_ivp(lambda _t, y, A=A, f=f: A @ y + f, (0.0, h), xi_now[b],
                                method="RK45", rtol=1e-11, atol=1e-13)
                out[b] = sol.y[:, -1]
            return out

    bar = None
    if progress:
        from rich.progress import Progress

        bar = Progress(transient=True)
        bar.start()
        task = bar.add_task("simulating", total=total)

    zeros_d = np.zeros((B, n))
    k_rec = 0
    j_end = total
    try:
        for j in range(total + 1):
            t = j * h
            # ---- sensors
            meas = xi
            if noise_vals is not None:
                meas = xi + noise_vals[min(int(j / noise_steps + _WHOLE), len(noise_vals) - 1)]
            if output_disturbance is not None:
                meas = meas + _signal(output_disturbance, t, B, N, "output_disturbance")
            # ---- controller
            if j % c_steps == 0:
                u = controller.step(meas[:, :n], meas[:, n:], ubar_act if needs_ubar else None)
                if not np.all(np.isfinite(u)):
                    u = np.where(np.isfinite(u), u, 0.0)
                u_hat = u
                ubar_act = u_hat - np.minimum(np.maximum(u_hat, -left), right)
            # ---- record
            if j % rec_steps == 0:
                _record(rec, k_rec, xi, controller, u_hat, ubar_act, n)
                k_rec += 1
            if j == total:
                break
            # ---- delay line and plant
            pos = j % L
            line[pos] = ubar_act
            applied = line[(pos - D) % L, rows]
            dist = _signal(input_disturbance, t, B, n, "input_disturbance")
            if ref_fun is not None:
                xi_new = ref_fun(xi, applied, zeros_d if dist is None else dist)
            elif shared:
                xi_new = xi @ AdT
                xi_new += applied @ BuT
                if dist is not None:
                    xi_new += dist @ BdistT
            else:
                xi_new = np.einsum("bij,bj->bi", Ad, xi)
                xi_new += np.einsum("bij,bj->bi", Bd[:, :, :m], applied)
                if dist is not None:
                    xi_new += np.einsum("bij,bj->bi", Bd[:, :, m:], dist)
            bad = ~np.all(np.abs(xi_new) <= limit, axis=1)  # catches NaN too
            if diverged.any():
                xi_new[diverged] = xi[diverged]
            newly = bad & ~diverged
            if newly.any():
                diverged_at[newly] = t + h
                diverged |= newly
                xi_new[newly] = xi[newly]
                if diverged.all():
                    j_end = j + 1
                    break
            xi = xi_new
            if bar is not None and j % 1000 == 0:
                bar.update(task, completed=j)
    finally:
        if bar is not None:
            bar.stop()
    if diverged.all() and j_end < total:
        # the run stops: keep what was recorded up to the divergence
        pass
    rec = {k: v[:k_rec] for k, v in rec.items()}
    return Result(
        t=t_rec[:k_rec],
        true_right=right.copy() if plant.has_dead_zone else np.zeros((B, m)),
        true_left=left.copy() if plant.has_dead_zone else np.zeros((B, m)),
        diverged=diverged,
        diverged_at=diverged_at,
        h=float(h),
        Ts=float(controller.Ts),
        delay_steps=D,
        info={"engine": "numpy", "method": method, **(info or {})},
        **rec,
    )


def _record(rec: dict[str, np.ndarray], k: int, xi: np.ndarray, controller: Any,
            u_hat: np.ndarray, ubar: np.ndarray, n: int) -> None:
    rec["x"][k] = xi[:, :n]
    rec["xdot"][k] = xi[:, n:]
    rec["v"][k] = controller.v
    rec["u_hat"][k] = u_hat
    rec["u_bar"][k] = ubar
    xf, xdf = controller.predicted_state
    rec["x_f"][k] = xf
    rec["xdot_f"][k] = xdf
    est = controller.estimates
    if est is not None:
        rec["right"][k] = est[0]
        rec["left"][k] = est[1]
    om = controller.omega
    if om is not None:
        rec["omega"][k] = om


def _compiled_unsupported(controller: Any, method: str, input_disturbance: Any,
                          output_disturbance: Any) -> str | None:
    """Why the compiled kernel cannot run this loop (``None`` when it can)."""
    from receptance.control.controller import Controller

    if type(controller) is not Controller:
        return f"the controller is a {type(controller).__name__}, not a Controller"
    if method != "exact":
        return f"method={method!r}"
    if input_disturbance is not None or output_disturbance is not None:
        return "disturbance callables"
    return None


def _simulate_compiled(pack: Any, controller: Any, *, Ad: np.ndarray, Bd: np.ndarray,
                       shared: bool, D: np.ndarray, right: np.ndarray, left: np.ndarray,
                       xi: np.ndarray, limit: float, noise: NoiseSpec | None, t_final: float,
                       h: float, c_steps: int, rec_steps: int, total: int, n_rec: int,
                       has_dead_zone: bool, progress: bool, info: dict[str, Any],
                       kernel_choice: str = "auto") -> Result:
    """The loop of :func:`simulate` in the compiled kernel (same numbers as the numpy loop)."""
    from receptance.control import compiled
    from receptance.simulation import kernel

    B, N = xi.shape
    n, m = N // 2, right.shape[1]
    ratio = int(controller.ratio)
    # plant matrices scenario-last: (N, N, 1) shared or (N, N, B)
    # (writeable C copies everywhere: one compiled signature for every run)
    PAd = np.array(np.moveaxis(Ad[:1] if shared else Ad, 0, -1), order="C")
    PBu = np.array(np.moveaxis(Bd[:1, :, :m] if shared else Bd[:, :, :m], 0, -1), order="C")
    L = int(D.max()) + 1
    st = {
        "xi": np.array(xi.T, order="C"), "xnew": np.zeros((N, B)), "uhat": np.zeros((m, B)),
        "tline": np.zeros((L, m, B)), "app": np.zeros((m, B)), "gtmp": np.zeros((N, B)),
        "okr": np.zeros(B),
    }
    if noise is not None and noise.power > 0:
        n_noise = int(np.floor(t_final / noise.sample_time + _WHOLE)) + 1
        streams, sidx = noise.streams(n_noise, N, B)
        noise_steps = noise.sample_time / h
        nidx = np.minimum((np.arange(total + 1) / noise_steps + _WHOLE).astype(np.int64),
                          n_noise - 1)
    else:
        streams, sidx, nidx = np.zeros((1, 1, N)), np.zeros(B, np.int64), np.zeros(0, np.int64)
    n_samples = total // (c_steps * ratio) + 1
    exc = np.zeros(n_samples)
    if controller.excitation is not None:
        Ts = controller.Ts
        exc[:] = [float(controller.excitation(s * Ts)) for s in range(n_samples)]
    div = np.zeros(B, dtype=np.bool_)
    div_at = np.full(B, np.nan)
    div_step = np.full(B, -1, dtype=np.int64)
    rec = {k: np.zeros((n_rec, B, w)) for k, w in (
        ("x", n), ("xdot", n), ("v", m), ("u_hat", m), ("u_bar", m), ("x_f", n),
        ("xdot_f", n), ("right", m), ("left", m), ("omega", m))}
    rights = np.array(right.T, order="C")
    lefts = np.array(left.T, order="C")
    args = (total, c_steps, rec_steps, float(h), float(limit), st["xi"], st["xnew"],
            st["uhat"], st["tline"], st["app"], st["gtmp"], st["okr"],
            np.array(D, dtype=np.int64), rights, lefts, PAd, PBu, int(shared), streams, nidx,
            sidx, exc, div, div_at, div_step, rec["x"], rec["xdot"], rec["v"], rec["u_hat"],
            rec["u_bar"], rec["x_f"], rec["xdot_f"], rec["right"], rec["left"], rec["omega"],
            pack.S, pack.P, pack.I)
    loop = None
    if kernel_choice != "generic":
        from receptance.simulation import kernel_gen

        # writing out and compiling a new structure costs seconds: worth it when asked
        # for, or for a long run; once compiled (cached on disk) it is always used
        loop = kernel_gen.specialised_loop(
            pack, shared=bool(shared), has_noise=bool(nidx.shape[0] > 0), batch=B,
            compile_new=kernel_choice == "specialised"
            or B * total >= kernel_gen.SPECIALISE_MIN_WORK)
        if loop is None and kernel_choice == "specialised":
            raise SimulationError(
                "engine='specialised': this controller's step is too large to write out "
                f"(over kernel_gen.MAX_TERMS = {kernel_gen.MAX_TERMS} matrix entries) or no "
                "folder is writable; use engine='compiled'")
        if loop is not None:
            try:
                loop.prepare(0, 0, *args)
            except Exception as exc:  # noqa: BLE001 - a generator bug must not stop a run
                if kernel_choice == "specialised":
                    raise SimulationError(
                        f"engine='specialised': the generated kernel {loop.path} failed to "
                        f"compile ({type(exc).__name__}: {exc}); use engine='compiled' and "
                        "report this structure") from exc
                info["kernel_error"] = f"{type(exc).__name__}: {exc}"
                loop = None
    info["kernel"] = "specialised" if loop is not None else "generic"
    chunk = max(1, min(total + 1, 4096))
    bar = None
    if progress:
        from rich.progress import Progress

        bar = Progress(transient=True)
        bar.start()
        task = bar.add_task("simulating", total=total)
    j_last = total
    try:
        for j0 in range(0, total + 1, chunk):
            j1 = min(total + 1, j0 + chunk)
            kernel.run_blocks(j0, j1, *args, loop=loop)
            if bar is not None:
                bar.update(task, completed=j1 - 1)
            if div.all():  # numpy stops at the step where the last scenario diverged
                j_last = int(div_step.max())
                break
            j_last = j1 - 1
    finally:
        if bar is not None:
            bar.stop()
    k_rec = j_last // rec_steps + 1 if div.all() else n_rec
    pack.calls = min(j_last, total) // c_steps + 1
    compiled.write_back(controller, pack)
    rec = {k: v[:k_rec] for k, v in rec.items()}
    t_rec = np.arange(n_rec) * rec_steps * h
    return Result(
        t=t_rec[:k_rec],
        true_right=right.copy() if has_dead_zone else np.zeros((B, m)),
        true_left=left.copy() if has_dead_zone else np.zeros((B, m)),
        diverged=div.copy(),
        diverged_at=div_at,
        h=float(h),
        Ts=float(controller.Ts),
        delay_steps=D,
        info=info,
        **rec,
    )
