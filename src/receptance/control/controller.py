"""The assembled discrete-time controller: predictor, state feedback, excitation, inverse.

Floor 2. One object, :class:`Controller`, with ``reset(batch)`` and
``step(x, xdot, ubar=None) -> u_hat`` called every :attr:`Controller.dt`. It knows
nothing of simulation: the same object runs a simulated loop and a real one.

At each call (time ``t = k dt``):

1. the predictor turns the measurement into the predicted state ``x_f, x_f'``
   (every ``dt``: a continuous FSP runs at the base step ``h``);
2. at the sample instants ``t = j Ts`` (every ``Ts / dt`` calls) the estimator observes
   (UIO: the measured ``xi = [x; x']``; reference [15]: the measured dead-zone output
   ``ubar``), the virtual control ``v = F x_f' + G x_f`` (+ excitation) is computed from
   the predicted state and held over ``[j Ts, (j+1) Ts)`` (ERRATA E9), and the dead-zone
   inverse maps it to the command ``u_hat`` with the current break-point estimates;
3. the predictor is advanced with the held ``v`` (the predictor model is driven by ``v``,
   as in eqs. 2.46-2.49; ERRATA E16).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from receptance.control import compiled, export, program
from receptance.control.adaptive import (
    BacklashInverse,
    FixedBreakPoints,
    Reference15Estimator,
    SaturationHandling,
    SquareWave,
    UIOEstimator,
)
from receptance.errors import DesignError, SimulationError, numeric

__all__ = ["Controller", "INVERSES"]

#: Dead-zone inverses a :class:`Controller` can apply.
INVERSES = ("smooth", "exact", "none")

Estimator = UIOEstimator | Reference15Estimator | FixedBreakPoints


def _gain(a: Any, m: int, n: int, name: str) -> np.ndarray:
    g = np.asarray(a, dtype=float)
    if g.ndim == 1 and m == 1:
        g = g[None, :]
    if g.shape != (m, n):
        raise DesignError(f"{name} must have shape (m, n) = ({m}, {n}), got {g.shape}")
    if not np.all(np.isfinite(g)):
        raise DesignError(f"{name} contains NaN or inf")
    return g


def _ro(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


class Controller:
    """Predictor + state feedback + excitation + adaptive dead-zone inverse.

    Parameters
    ----------
    F, G : array_like, shape (m, n)
        Feedback gains, ``v = F x_f' + G x_f``.
    Ts : float
        Sample period of the feedback, the estimator and the inverse [s].
    predictor : Predictor, optional
        Anything with the :class:`receptance.control.predictor.Predictor` protocol (``dt``,
        ``reset``, ``predict``, ``update``). ``None``: the measured state is fed back.
        Its ``dt`` sets :attr:`dt` and must divide ``Ts``.
    estimator : UIOEstimator, Reference15Estimator or FixedBreakPoints, optional
        Source of the break-point estimates used by the inverse.
    inverse : {"smooth", "exact", "none"}
        ``"smooth"``: anti-chattering ``v + sat(beta v)`` (eqs. 3.3-3.4, the default);
        ``"exact"``: eq. (3.2); ``"none"``: ``u_hat = v``.
    beta : float
        Saturation slope of the smooth inverse.
    excitation : SquareWave or callable, optional
        ``t -> value`` added to ``v`` on every input.
    saturation : SaturationHandling, optional
        ``v`` clipped to the actuator's range before the inverses and held clipped, so the
        predictor's model and the UIO see the command the actuator applies (anti-windup for
        the FSP); its limits adapt from the UIO's ``omega`` when its gain is > 0.
    backlash : BacklashInverse, optional
        The backlash inverse between the saturation handling and the dead-zone inverse
        (the chain inverts the plant's ``backlash(sat(dead_zone(u)))``); its widths adapt
        from the UIO's ``omega`` when its gain is > 0.
    compiled : bool, optional
        ``True`` (the default): when the kernel knows every block, one compiled call per
        :meth:`step` runs the predictor, the estimator, the feedback and the inverse on
        packed arrays (:mod:`receptance.control.program`: the controller's equations of
        :mod:`receptance.control.blocks`, the same description the simulation loop runs,
        compiled by numba once per structure; same numbers as the numpy blocks to
        rounding). The
        kernel knows a block whose class declares a ``kernel_kind``: :class:`NoPredictor
        <receptance.control.predictor.NoPredictor>`, ``ContinuousFSP``, ``DiscreteFSP``,
        :class:`UIOEstimator`, :class:`Reference15Estimator`, :class:`FixedBreakPoints`
        (a subclass must declare its own). The controller then owns the runtime state:
        :attr:`v`, :attr:`estimates`, ..., :meth:`state` read the packed arrays, the
        predictor and estimator objects keep the design, and :meth:`sync` copies the
        runtime state into them. With any other block the numpy blocks run, as with
        ``False``: each object advances its own state. :attr:`engine` says which runs.
        (:func:`receptance.simulation.simulate.simulate` chooses its own engine: it
        packs the controller for its compiled loop whatever ``compiled`` is.)

    Attributes
    ----------
    dt : float
        Period at which :meth:`step` must be called [s].
    compiled : bool
        The ``compiled`` asked for (:attr:`engine`: what runs).

    Notes
    -----
    :meth:`state` and :meth:`load_state` give and take the whole runtime state (the
    controller's, its predictor's and its estimator's) as a dict of arrays, the same for
    both engines: a state saved from one engine continues in the other.
    """

    def __init__(
        self,
        F: Any,
        G: Any,
        Ts: float,
        *,
        predictor: Any = None,
        estimator: Estimator | None = None,
        inverse: Literal["smooth", "exact", "none"] = "smooth",
        beta: float = 1e6,
        excitation: SquareWave | Any = None,
        compiled: bool | None = None,
        saturation: SaturationHandling | None = None,
        backlash: BacklashInverse | None = None,
    ) -> None:
        F = numeric(F, "F", DesignError)
        G = numeric(G, "G", DesignError)
        if F.ndim == 1:
            F = F[None, :]
        if G.ndim == 1:
            G = G[None, :]
        if F.ndim != 2 or F.size == 0:
            raise DesignError(f"F must be an (m, n) gain matrix, got shape {F.shape}")
        m, n = F.shape
        self.F = _gain(F, m, n, "F")
        self.G = _gain(G, m, n, "G")
        self.n, self.m = n, m
        if not np.isfinite(Ts) or Ts <= 0:
            raise SimulationError(f"Ts must be a positive sample period [s], got {Ts}")
        self.Ts = float(Ts)
        if inverse not in INVERSES:
            raise DesignError(f"inverse must be one of {INVERSES}, got {inverse!r}")
        if inverse != "none" and estimator is None:
            raise DesignError(
                f"the {inverse} dead-zone inverse needs break points: give an estimator "
                "(UIOEstimator, Reference15Estimator or FixedBreakPoints) or inverse='none'"
            )
        if not np.isfinite(beta) or beta <= 0:
            raise DesignError(f"beta must be > 0, got {beta}")
        self.inverse = inverse
        self.beta = float(beta)
        self.predictor = predictor
        self.estimator = estimator
        if estimator is not None and getattr(estimator, "m", m) != m:
            raise DesignError(f"the estimator has {estimator.m} inputs, the gains have {m}")
        for name in ("Ts",):
            est_Ts = getattr(estimator, name, None)
            if est_Ts is not None and abs(est_Ts - self.Ts) > 1e-12 * self.Ts:
                raise DesignError(
                    f"the estimator runs at Ts = {est_Ts} s but the controller at {self.Ts} s; "
                    "use one sample period"
                )
        if predictor is not None:
            if predictor.n != n or predictor.m != m:
                raise DesignError(
                    f"the predictor is for n={predictor.n}, m={predictor.m}; gains give "
                    f"n={n}, m={m}"
                )
            self.dt = float(predictor.dt)
        else:
            self.dt = self.Ts
        ratio = self.Ts / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise SimulationError(
                f"Ts = {self.Ts} s is not a whole multiple of the predictor period "
                f"{self.dt} s; choose Ts = integer * dt"
            )
        self.ratio = int(round(ratio))
        self.excitation = excitation
        self.saturation, self.backlash = saturation, backlash
        uio = getattr(estimator, "kind", None) == "uio"
        for name, block in (("saturation", saturation), ("backlash", backlash)):
            if block is None:
                continue
            if block.m != m:
                raise DesignError(f"the {name} block has {block.m} inputs, the gains have {m}")
            if block.adaptive and not uio:
                raise DesignError(
                    f"the adaptive {name} block learns from the UIO's omega: give a "
                    "UIOEstimator, or a zero gain (fixed values)"
                )
            block.bind(self.Ts, estimator.d + 1 if uio else 1)
        self._FT = np.ascontiguousarray(self.F.T)
        self._GT = np.ascontiguousarray(self.G.T)
        self._kind = getattr(estimator, "kind", "none")
        self.compiled = True if compiled is None else bool(compiled)
        self._pack: Any = None
        self._program: Any = None
        # the batch of per-scenario (batch, m) starting values (estimator, compensation)
        rows = [] if estimator is None else [estimator.right.shape[0]]
        self.reset(max(rows + [b.oldest().shape[0] for b in self._compensation()], default=1))

    # ---------------------------------------------------------------- runtime
    def reset(self, batch: int = 1) -> None:
        """Start again for ``batch`` scenarios (zero predictor, initial estimates)."""
        batch = int(batch)
        if batch < 1:
            raise SimulationError(f"batch must be >= 1, got {batch}")
        self.batch = batch
        if self.predictor is not None:
            self.predictor.reset(batch)
        if self.estimator is not None:
            self.estimator.reset(batch)
        for block in self._compensation():
            block.reset(batch)
        self._k = 0
        self._v = np.zeros((batch, self.m))
        self._u = np.zeros((batch, self.m))
        self._xf = np.zeros((batch, self.n))
        self._xdf = np.zeros((batch, self.n))
        self._xi = np.zeros((batch, 2 * self.n))
        self._exc = 0.0
        self._pack = None
        if self.compiled:
            self._pack = compiled.pack_controller(self, batch)
            self._noubar = np.zeros((batch, 0))
        self._program = None  # the rendered step (cached per structure, see program.py)

    @property
    def needs_ubar(self) -> bool:
        """Whether :meth:`step` needs the measured dead-zone output ``ubar``."""
        return bool(getattr(self.estimator, "needs_ubar", False))

    def step(self, x: np.ndarray, xdot: np.ndarray, ubar: np.ndarray | None = None) -> np.ndarray:
        """One call: measurement in, command ``u_hat`` (batch, m) out, held over ``dt``.

        Parameters
        ----------
        x, xdot : ndarray, shape (batch, n)
            Measured displacements and velocities now.
        ubar : ndarray, shape (batch, m), optional
            Measured dead-zone output of the command held until now (needed by the
            reference [15] estimator only).
        """
        k = self._k
        if self._pack is not None:
            return self._step_packed(k, x, xdot, ubar)
        if self.predictor is not None:
            xf, xdf = self.predictor.predict(x, xdot)
        else:
            xf, xdf = x, xdot
        if k % self.ratio == 0:
            est = self.estimator
            kind = self._kind
            sat, bl = self.saturation, self.backlash
            if kind == "uio":
                n = self.n
                xi = self._xi
                xi[:, :n] = x
                xi[:, n:] = xdot
                gate = sat.unclipped() if sat is not None else None
                side = None if bl is None else bl.delayed_output(est.delayed_command())
                if est.observe(xi, gate, side):  # the compensation blocks learn from omega too
                    if sat is not None:
                        sat.adapt(est.applied(), None if bl is None else (bl.right, bl.left))
                    if bl is not None:
                        bl.adapt(est.omega, gate)
            elif kind == "reference15":
                est.observe(ubar)
            if self.excitation is not None:
                self._exc = float(self.excitation((k // self.ratio) * self.Ts))
            v, u = self._feedback_numpy(xf, xdf, est)
            if kind in ("uio", "reference15"):
                est.push(v)
            if bl is not None:
                bl.push()
            self._v = v
            self._u = u
            self._xf = xf
            self._xdf = xdf
        if self.predictor is not None:
            self.predictor.update(self._v)
        self._k = k + 1
        return self._u

    def _step_packed(self, k: int, x: Any, xdot: Any, ubar: Any) -> np.ndarray:
        """:meth:`step` as one compiled call on the packed state."""

        B, n, m = self.batch, self.n, self.m
        x = np.ascontiguousarray(x, dtype=float)
        xdot = np.ascontiguousarray(xdot, dtype=float)
        for name, a in (("x", x), ("xdot", xdot)):
            if a.shape != (B, n):
                raise SimulationError(
                    f"{name} has shape {a.shape}, expected (batch, {n}) = ({B}, {n}); "
                    "call reset(batch) to change the batch"
                )
        exc = 0.0
        if k % self.ratio == 0:
            if self._kind == "reference15":
                if ubar is None:
                    raise SimulationError(
                        "the reference [15] scheme needs the measured dead-zone output: "
                        "call step(x, xdot, ubar=...)"
                    )
                ubar = np.ascontiguousarray(ubar, dtype=float)
                if ubar.shape != (B, m):
                    raise SimulationError(f"ubar has shape {ubar.shape}, expected ({B}, {m})")
            else:
                ubar = self._noubar
            if self.excitation is not None:
                exc = self._exc = float(self.excitation((k // self.ratio) * self.Ts))
        else:
            ubar = self._noubar
        pk = self._pack
        if self._program is None:  # rendered (and compiled, once per structure) on first use
            self._program = (program.controller_step(pk, compiled=True)
                             or program.controller_step(pk, compiled=False))
        u = np.empty((B, m))
        self._program(pk.S, pk.P, pk.I, k, exc, x, xdot, ubar, u)
        self._k = k + 1
        pk.calls = k + 1
        return u

    def _feedback_numpy(
        self, xf: np.ndarray, xdf: np.ndarray, est: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """``v = F x_f' + G x_f`` (+ excitation) and the inverse ``u_hat``, in numpy."""
        v = xdf @ self._FT
        v += xf @ self._GT
        if self.excitation is not None:
            v += self._exc
        if self.saturation is not None:  # held clipped: the model sees what is applied
            bl = self.backlash
            v, side = self.saturation.limit(v, None if bl is None else (bl.right, bl.left))
            self.saturation.push(side)
        w = v if self.backlash is None else self.backlash.apply(
            v, self._v, None if self.saturation is None else side)
        if self.inverse == "smooth":
            r, lft = est.right, est.left
            u = w + np.minimum(np.maximum(self.beta * w, -lft), r)
        elif self.inverse == "exact":
            r, lft = est.right, est.left
            u = w + np.where(w > 0, r, 0.0) - np.where(w < 0, lft, 0.0)
        else:
            u = w
        return v, u

    def _compensation(self) -> list[Any]:
        return [b for b in (self.saturation, self.backlash) if b is not None]

    def sync(self) -> None:
        """Copy the compiled runtime state into the predictor and estimator objects.

        With the compiled engine :meth:`step` advances packed arrays, and the views of
        this controller read them; the predictor's and the estimator's ``state()`` and
        views show that state after ``sync()`` (a copy: the next step moves on without
        them). A no-op for the numpy blocks. :func:`receptance.simulation.simulate.simulate`
        loads the state of its compiled run into the controller at the end.
        """
        if self._pack is not None:
            self._load(self.state())

    # ----------------------------------------------------------- state protocol
    def state(self) -> dict[str, np.ndarray]:
        """The whole runtime state, copies; :meth:`load_state` takes it back.

        The same keys and shapes for both engines (the compiled one reads its packed
        arrays).

        Returns
        -------
        dict of str to ndarray
            ``"calls"``: calls of :meth:`step` since the reset, int of shape ();
            ``"v"``, ``"u_hat"``: held virtual control and command (batch, m);
            ``"x_f"``, ``"xdot_f"``: the predicted state they were computed from
            (batch, n); ``"excitation"``: the excitation in ``v``, float of shape ();
            ``"predictor.<key>"`` and ``"estimator.<key>"``: the entries of the
            predictor's and the estimator's ``state()`` (none without the block).

        Raises
        ------
        SimulationError
            If the predictor or the estimator has no ``state()`` (a custom block).
        """
        if self._pack is not None:
            return compiled.unpack_state(self, self._pack)
        out = {"calls": np.array(self._k), "v": np.array(self._v, dtype=float),
               "u_hat": np.array(self._u, dtype=float), "x_f": np.array(self._xf, dtype=float),
               "xdot_f": np.array(self._xdf, dtype=float), "excitation": np.array(self._exc)}
        for name, block in self._blocks():
            if block is not None:
                out.update({f"{name}.{k}": v for k, v in self._block_state(name, block).items()})
        return out

    def _blocks(self) -> tuple[tuple[str, Any], ...]:
        return (("predictor", self.predictor), ("estimator", self.estimator),
                ("saturation", self.saturation), ("backlash", self.backlash))

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state` (same keys and shapes, this batch; either engine's).

        Raises
        ------
        SimulationError
            If a key is missing or unknown or a shape is not that of the batch (call
            :meth:`reset` with the batch of the state first), or, for the compiled engine,
            a state no call sequence from a reset reaches.
        """
        self._load(state)
        if self._pack is not None:
            compiled.pack_state(self, self._pack, state)

    @staticmethod
    def _block_state(name: str, block: Any) -> dict[str, np.ndarray]:
        if not callable(getattr(block, "state", None)):
            raise SimulationError(
                f"the {name} ({type(block).__name__}) has no state(); the controller state "
                "needs the state protocol of its blocks (state() and load_state())"
            )
        return block.state()

    def _load(self, state: dict[str, Any]) -> None:
        """:meth:`load_state` into this object and its blocks (not the packed arrays)."""
        own = ("calls", "v", "u_hat", "x_f", "xdot_f", "excitation")
        parts: dict[str, dict[str, Any]] = {name: {} for name, _ in self._blocks()}
        unknown = []
        for key, value in state.items():
            name, _, sub = key.partition(".")
            if sub and name in parts and getattr(self, name) is not None:
                parts[name][sub] = value
            elif key not in own:
                unknown.append(key)
        missing = [k for k in own if k not in state]
        if unknown or missing:
            raise SimulationError(f"Controller.load_state: missing keys {missing}, unknown "
                                  f"keys {unknown}")
        B, n, m = self.batch, self.n, self.m
        arrays = {}
        for key, width in (("v", m), ("u_hat", m), ("x_f", n), ("xdot_f", n)):
            a = np.array(state[key], dtype=float)
            if a.shape != (B, width):
                raise SimulationError(f"Controller.load_state: {key!r} has shape {a.shape}, "
                                      f"expected ({B}, {width}) (call reset(batch) first)")
            arrays[key] = a
        for name, block in self._blocks():
            if block is not None:
                if not callable(getattr(block, "load_state", None)):
                    raise SimulationError(f"the {name} ({type(block).__name__}) has no "
                                          "load_state()")
                block.load_state(parts[name])
        self._k = int(state["calls"])
        self._v, self._u = arrays["v"], arrays["u_hat"]
        self._xf, self._xdf = arrays["x_f"], arrays["xdot_f"]
        self._exc = float(state["excitation"])

    # ----------------------------------------------------------------- export
    def export(self, out_dir: Any, format: str = "c", *, name: str = "ctrl",
               precision: str = "double", meta: dict[str, Any] | None = None) -> list[Any]:
        """Write what runs in the loop as C99 (``name.h``, ``name.c``), JSON or MAT.

        The export starts from the reset state of one scenario; see
        :func:`receptance.control.export.export` and docs/export.md.

        Parameters
        ----------
        out_dir : path-like
            Folder (created if missing).
        format : {"c", "json", "mat"}
        name : str
            File stem, a C identifier (the C names' prefix).
        precision : {"double", "float"}
            C only; ``float`` is not bit for bit with this controller.
        meta : dict, optional
            Where it came from (case, design, units), written into the files.

        Returns
        -------
        list of pathlib.Path
        """
        return export.export(self, out_dir, format, name=name, precision=precision, meta=meta)

    @staticmethod
    def from_export(path: Any, *, compiled: bool = True) -> Any:
        """A controller read back from a JSON or MAT export: the same commands, bit for bit.

        Returns an :class:`receptance.control.export.ExportedController` (``reset``,
        ``step``); see :func:`receptance.control.export.load_export`.
        """
        return export.load_export(path, compiled=compiled)

    # ------------------------------------------------------------------ views
    @property
    def engine(self) -> Literal["compiled", "numpy"]:
        """What :meth:`step` runs: the packed kernel or the numpy blocks (see ``compiled``)."""
        return "compiled" if self._pack is not None else "numpy"

    @property
    def pack(self) -> Any:
        """The packed arrays the compiled :meth:`step` advances, or ``None`` (numpy blocks).

        A :class:`receptance.control.compiled.ControllerPack`; the simulation's compiled
        loop runs on it.
        """
        return self._pack

    def _packed(self, field: str, width: int) -> np.ndarray:
        return _ro(self._pack.rows(getattr(compiled, field), width))

    @property
    def v(self) -> np.ndarray:
        """Virtual control held now (incl. excitation), shape (batch, m) (read-only)."""
        if self._pack is not None:
            return self._packed("S_HV", self.m)
        return _ro(self._v)

    @property
    def u_hat(self) -> np.ndarray:
        """Command held now, shape (batch, m) (read-only)."""
        if self._pack is not None:
            return self._packed("S_HU", self.m)
        return _ro(self._u)

    @property
    def predicted_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x_f, x_f')`` used for the held ``v``, each (batch, n) (read-only)."""
        if self._pack is not None:
            return self._packed("S_HXF", self.n), self._packed("S_HXDF", self.n)
        return _ro(np.asarray(self._xf)), _ro(np.asarray(self._xdf))

    @property
    def estimates(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(right, left)`` break-point estimates (batch, m) used now, or ``None``."""
        if self.estimator is None:
            return None
        if self._pack is not None:
            return self._packed("S_R", self.m), self._packed("S_L", self.m)
        return self.estimator.right, self.estimator.left

    @property
    def omega(self) -> np.ndarray | None:
        """Last observer signal ``omega`` (batch, m), or ``None`` without an adaptive law."""
        if self._kind in ("uio", "reference15"):
            if self._pack is not None:
                return self._packed("S_OM", self.m)
            return self.estimator.omega
        return None

    @property
    def excitation_value(self) -> float:
        """Excitation added to the held ``v``."""
        return self._exc

    def __repr__(self) -> str:
        pred = type(self.predictor).__name__ if self.predictor is not None else "none"
        return (
            f"Controller(n={self.n}, m={self.m}, Ts={self.Ts:g}, dt={self.dt:g}, "
            f"predictor={pred}, estimator={self._kind}, inverse={self.inverse})"
        )
