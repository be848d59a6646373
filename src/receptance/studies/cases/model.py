"""The typed case: one frozen dataclass per table of a case file.

A case file is validated once, at the door (:meth:`Case.from_raw`): every key against
:data:`~receptance.studies.cases.schema.SCHEMA` (one value at a time), then the keys
against each other (lengths against ``n`` and ``m``, required combinations). What comes
out is a :class:`Case` whose tables are attributes: ``case.plant.delay``,
``case.plant.dead_zone`` (a :class:`DeadZoneSpec` or None), ``case.compensation.kind``,
``case.simulation.noise``. Arrays in it are read-only.

The field names of each spec are the keys of its table, so a dotted key of a case file
(``simulation.model_error.alpha_K``) reads as the attribute path
``case.simulation.model_error.alpha_K``. Dotted keys stay the user-facing language of
changes (:meth:`Case.with_changes`, ``--set KEY=VALUE``): a changed case is re-validated
from its raw TOML.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from receptance.control.adaptive import BacklashInverse, SaturationHandling
from receptance.errors import CaseFileError, ReceptanceError, SimulationError
from receptance.simulation.delay import DelayVariation
from receptance.simulation.disturbance import InputDisturbance
from receptance.studies.cases.matfile import resolve_plant_matrices
from receptance.studies.cases.schema import SCHEMA, children, plain, validate_raw

if TYPE_CHECKING:
    from receptance.models.system import SecondOrderSystem

__all__ = [
    "Case",
    "CompensationSpec",
    "DeadZoneSpec",
    "DesignSpec",
    "ExcitationSpec",
    "ModelErrorSpec",
    "PlantSpec",
    "PredictorSpec",
    "SensorNoiseSpec",
    "SimulationSpec",
]


@dataclass(frozen=True, eq=False)
class DeadZoneSpec:
    """``[plant.dead_zone]``: the true dead zone (the controller does not know it).

    Attributes
    ----------
    right : ndarray
        Right break points ``b_r >= 0``, one per input.
    left : ndarray
        Left break points as magnitudes ``b_l >= 0``: the dead band is ``-left <= u <= right``.
    """

    right: np.ndarray
    left: np.ndarray


@dataclass(frozen=True, eq=False)
class PlantSaturationSpec:
    """``[plant.saturation]``: the true actuator's saturation after the dead zone (issue 14).

    Attributes
    ----------
    upper, lower : ndarray
        Signed limits per input, ``lower < 0 < upper``.
    """

    upper: np.ndarray
    lower: np.ndarray


@dataclass(frozen=True, eq=False)
class PlantBacklashSpec:
    """``[plant.backlash]``: the true actuator's backlash (play operator) after the saturation.

    Attributes
    ----------
    right : ndarray
        Width on the pushing side per input, ``>= 0``.
    left : ndarray or None
        Width on the pulling side (None: ``right``).
    initial : ndarray or None
        The output before the first step (None: 0).
    """

    right: np.ndarray
    left: np.ndarray | None
    initial: np.ndarray | None


@dataclass(frozen=True, eq=False)
class DeadZoneScheduleSpec:
    """``[plant.dead_zone_schedule]``: the true dead zone drifts from ``[plant.dead_zone]``.

    Attributes
    ----------
    kind : {"step", "ramp", "sinusoid", "table"}
    time : float
        Step time, or the ramp's start [s].
    end_time : float or None
        The ramp's end [s].
    right_end, left_end : ndarray or None
        Break points after the step / ramp. Every ``left_*`` key left out takes the
        ``right_*`` value.
    frequency : float or None
        Sinusoid [Hz]; ``phase`` [rad].
    right_amplitude, left_amplitude : ndarray or None
        Sinusoid amplitudes (<= the mean, the ``[plant.dead_zone]`` values).
    times : ndarray or None
        Table times [s], strictly increasing.
    right_table, left_table : ndarray or None
        Table rows, one per time, one column per input.
    """

    kind: str
    time: float
    end_time: float | None
    right_end: np.ndarray | None
    left_end: np.ndarray | None
    frequency: float | None
    phase: float
    right_amplitude: np.ndarray | None
    left_amplitude: np.ndarray | None
    times: np.ndarray | None
    right_table: np.ndarray | None
    left_table: np.ndarray | None

    def schedule(self, right: np.ndarray, left: np.ndarray) -> Any:
        """The drifting dead zone's schedule, starting from ``right, left``.

        ``right, left`` are the ``[plant.dead_zone]`` values; the result is a
        :class:`~receptance.control.nonlinear.actuators.DeadZoneSchedule`.

        Raises
        ------
        CaseFileError
            A key the kind needs is missing, or the schedule is invalid.
        """
        # imported here: the control floor's nonlinear package loads scipy
        from receptance.control.nonlinear.actuators import DeadZoneSchedule

        def need(key: str) -> Any:
            value = getattr(self, key)
            if value is None:
                raise CaseFileError(f"key 'plant.dead_zone_schedule.{key}': required for kind "
                                    f"'{self.kind}'")
            return value

        try:
            if self.kind == "step":
                r1 = need("right_end")
                l1 = r1 if self.left_end is None else self.left_end
                return DeadZoneSchedule.step(self.time, right, r1, left, l1)
            if self.kind == "ramp":
                r1 = need("right_end")
                l1 = r1 if self.left_end is None else self.left_end
                return DeadZoneSchedule.ramp(self.time, need("end_time"), right, r1, left, l1)
            if self.kind == "sinusoid":
                ra = need("right_amplitude")
                la = ra if self.left_amplitude is None else self.left_amplitude
                return DeadZoneSchedule.sinusoid(need("frequency"), right, ra, left, la,
                                                 phase=self.phase)
            rt = need("right_table")
            lt = rt if self.left_table is None else self.left_table
            return DeadZoneSchedule.table(need("times"), rt, lt)
        except ReceptanceError as exc:
            if isinstance(exc, CaseFileError):
                raise
            raise CaseFileError(f"[plant.dead_zone_schedule]: {exc}") from None


@dataclass(frozen=True, eq=False)
class DelayVariationSpec:
    """``[plant.delay_variation]``: a true delay that varies in time (issue 15).

    Attributes
    ----------
    kind : {"constant", "step", "ramp", "sine", "jitter", "table"}
    amplitude, time, duration, frequency, phase : float
        [s], [s], [s], [Hz], [rad] (:class:`receptance.simulation.delay.DelayVariation`).
    seed : int
        Jitter draws.
    times, delays : ndarray or None
        The table: strictly increasing times [s], delays >= 0 [s].
    order : {"newest", "fifo"}
        Out-of-order packets: newest-wins or first-in-first-out.
    """

    kind: str
    amplitude: float
    time: float
    duration: float
    frequency: float
    phase: float
    seed: int
    times: np.ndarray | None
    delays: np.ndarray | None
    order: str

    def variation(self) -> DelayVariation:
        """The plant side's :class:`~receptance.simulation.delay.DelayVariation`."""
        table = None if self.kind != "table" else (
            () if self.times is None or self.delays is None else (self.times, self.delays))
        return DelayVariation(self.kind, amplitude=self.amplitude, time=self.time,
                              duration=self.duration, frequency=self.frequency,
                              phase=self.phase, seed=self.seed, table=table, order=self.order)


@dataclass(frozen=True, eq=False)
class InputDisturbanceSpec:
    """``[simulation.input_disturbance]``: a force through the actuator's channel (issue 15).

    Attributes
    ----------
    kind : {"step", "sine", "noise", "table"}
    amplitude : ndarray or None
        One per input (None: 1).
    time, frequency, phase, power, sample_time : float
        (:class:`receptance.simulation.disturbance.InputDisturbance`).
    seed : int
    times : ndarray or None
    values : ndarray or None
        Table rows, one per time, one column per input.
    """

    kind: str
    amplitude: np.ndarray | None
    time: float
    frequency: float
    phase: float
    power: float
    sample_time: float
    seed: int
    times: np.ndarray | None
    values: np.ndarray | None

    def disturbance(self) -> InputDisturbance:
        """The plant side's :class:`~receptance.simulation.disturbance.InputDisturbance`."""
        return InputDisturbance(self.kind, amplitude=1.0 if self.amplitude is None
                                else self.amplitude, time=self.time, frequency=self.frequency,
                                phase=self.phase, power=self.power,
                                sample_time=self.sample_time, seed=self.seed,
                                times=self.times, values=self.values)


@dataclass(frozen=True, eq=False)
class PlantSpec:
    """``[plant]``: the nominal model, its delay and units, the true dead zone.

    Attributes
    ----------
    M, C, K : ndarray or None
        Mass, damping, stiffness (``n x n``); None when the plant is only ``frf``.
    B : ndarray or None
        Input matrix (``n x m``); None with ``frf`` (read from the file).
    delay : float
        Input delay ``tau`` [s].
    units : str
        Documentation of the units used (``"SI"``).
    dof_units, input_units : tuple of str or None
        Units of each displacement / input as given (see :attr:`Case.dof_units`).
    frf : str or None
        Path of measured FRFs to design from (relative to the case file).
    frf_n_modes : int or None
        Modes to identify from ``frf`` (None: the identification chooses).
    frf_symmetric : bool
        Identify a symmetric modal model.
    frf_band : ndarray or None
        ``[f_min, f_max]`` [Hz] of the lines identified (None: automatic).
    frf_weighting : str
        pLSCF weighting (``"channel"``, ``"none"``, ``"relative"``).
    frf_max_order : int or None
        Highest pLSCF order (None: automatic).
    frf_dofs : ndarray or None
        The DoFs ``plant.frf`` measures (checked against the file; see
        :func:`~receptance.models.frf.data.read_frf_csv`).
    dead_zone : DeadZoneSpec or None
        The true dead zone, or None without ``[plant.dead_zone]``.
    matrices : str or None
        MATLAB file of the ``M, C, K, B`` not given (read when the case is loaded;
        ``M = "model.mat:VAR"`` names one variable, see :mod:`.matfile`).
    delay_variation : DelayVariationSpec or None
    saturation, backlash, dead_zone_schedule : optional
        The true actuator beyond the dead zone (issue 14): ``[plant.saturation]``,
        ``[plant.backlash]``, ``[plant.dead_zone_schedule]``; :meth:`actuator_kwargs`.
    """

    M: np.ndarray | None
    C: np.ndarray | None
    K: np.ndarray | None
    B: np.ndarray | None
    delay: float
    units: str
    dof_units: tuple[str, ...] | None
    input_units: tuple[str, ...] | None
    frf: str | None
    frf_n_modes: int | None
    frf_symmetric: bool
    dead_zone: DeadZoneSpec | None
    frf_band: np.ndarray | None = None
    frf_weighting: str = "channel"
    frf_max_order: int | None = None
    frf_dofs: np.ndarray | None = None
    delay_variation: DelayVariationSpec | None = None
    saturation: PlantSaturationSpec | None = None
    backlash: PlantBacklashSpec | None = None
    dead_zone_schedule: DeadZoneScheduleSpec | None = None
    matrices: str | None = None

    def actuator_kwargs(self) -> dict[str, Any]:
        """The actuator keywords of :class:`~receptance.simulation.simulate.TruePlant`.

        ``saturation``, ``backlash``, ``deadzone_schedule``: only those given (issue 14).
        """
        kw: dict[str, Any] = {}
        if self.saturation is not None:
            kw["saturation"] = (self.saturation.upper, self.saturation.lower)
        if self.backlash is not None:
            b = self.backlash
            kw["backlash"] = (b.right, b.right if b.left is None else b.left,
                              0.0 if b.initial is None else b.initial)
        if self.dead_zone_schedule is not None and self.dead_zone is not None:
            kw["deadzone_schedule"] = self.dead_zone_schedule.schedule(self.dead_zone.right,
                                                                       self.dead_zone.left)
        return kw


@dataclass(frozen=True, eq=False)
class DesignSpec:
    """``[design]``: how the gains ``F``, ``G`` are found.

    Attributes
    ----------
    method : {"partial", "full", "given"}
    move, to : ndarray or None
        Partial: open-loop poles to move and their targets (complex).
    poles : ndarray or None
        Full: the targets (complex).
    alpha : ndarray or None
        One ``m``-vector per target, shape ``(targets, m)``.
    delay_aware : bool
        Design for the delayed loop without predictor (reference [32]).
    domain : {"continuous", "sampled"}
    Ts : float or None
        Sample time of a sampled design [s].
    F, G : ndarray or None
        Given: the gains, ``(m, n)``.
    """

    method: str
    move: np.ndarray | None
    to: np.ndarray | None
    poles: np.ndarray | None
    alpha: np.ndarray | None
    delay_aware: bool
    domain: str
    Ts: float | None
    F: np.ndarray | None
    G: np.ndarray | None


@dataclass(frozen=True, eq=False)
class PredictorSpec:
    """``[predictor]``: the finite spectrum assignment predictor.

    Attributes
    ----------
    kind : {"continuous", "discrete", "none"}
    tau_f : float or None
        Continuous: filter time constant [s].
    resonances : ndarray or None
        Continuous: frequencies ``w_i`` [rad/s] where ``1 - phi(jw) e^{-jw tau} = 0``.
    delta : float
        Continuous: added damping of the perturbed receptance ``H_delta``.
    a : float or None
        Discrete: filter pole.
    Ts : float or None
        Discrete: sample time [s].
    """

    kind: str
    tau_f: float | None
    resonances: np.ndarray | None
    delta: float
    a: float | None
    Ts: float | None


@dataclass(frozen=True, eq=False)
class ExcitationSpec:
    """``[compensation.excitation]``: a square wave added to ``v``.

    Attributes
    ----------
    amplitude : float
    frequency : float
        [Hz].
    duration : float
        [s]; ``inf``: the whole run.
    """

    amplitude: float
    frequency: float
    duration: float


@dataclass(frozen=True, eq=False)
class SaturationHandlingSpec:
    """``[compensation.saturation]``: ``v`` clipped to the actuator's range (issue 14).

    Attributes
    ----------
    upper, lower : ndarray
        Signed limits ``lower < 0 < upper``, one per input (initial estimates when adapting).
    gain : ndarray or None
        Adaptation gain [1/s] per input from the UIO's ``omega`` (None: 0, fixed limits).
    """

    upper: np.ndarray
    lower: np.ndarray
    gain: np.ndarray | None

    def block(self) -> SaturationHandling:
        """The controller's :class:`~receptance.control.adaptive.SaturationHandling`."""
        return SaturationHandling(self.upper, self.lower,
                                  gain=0.0 if self.gain is None else self.gain)


@dataclass(frozen=True, eq=False)
class BacklashInverseSpec:
    """``[compensation.backlash]``: the backlash inverse (issue 14).

    Attributes
    ----------
    right, left : ndarray
        Widths ``>= 0`` per input (``left`` absent: ``right``); initial estimates when adapting.
    gain : ndarray or None
        Adaptation gain [1/s] per input from the UIO's ``omega`` (None: 0, fixed widths).
    """

    right: np.ndarray
    left: np.ndarray | None
    gain: np.ndarray | None

    def block(self) -> BacklashInverse:
        """The controller's :class:`~receptance.control.adaptive.BacklashInverse`."""
        return BacklashInverse(self.right, self.left,
                               gain=0.0 if self.gain is None else self.gain)


@dataclass(frozen=True, eq=False)
class CompensationSpec:
    """``[compensation]``: dead-zone compensation.

    Attributes
    ----------
    kind : {"uio", "reference15", "inverse", "none"}
    Ts : float or None
        Sample time of the observer and control law [s].
    beta : float
        Anti-chattering slope of ``gamma(v) = v + sat(beta v)``.
    gain_right, gain_left : ndarray or None
        Adaptation gains ``K_r``, ``K_l``, one per input.
    initial_right, initial_left : ndarray or None
        Initial estimates (magnitudes), one per input.
    forgetting : float or None
        UIO only: the tracking law's forgetting factor ``0 < lambda < 1`` (a drifting dead
        zone; replaces ``gain_right``/``gain_left`` by ``(1 - lambda) / Ts``); None: the
        dissertation's law.
    excitation : ExcitationSpec or None
        Persistent excitation, or None.
    saturation : SaturationHandlingSpec or None
        The saturation handling (anti-windup for the FSP), or None.
    backlash : BacklashInverseSpec or None
        The backlash inverse, or None.
    """

    kind: str
    Ts: float | None
    beta: float
    gain_right: np.ndarray | None
    gain_left: np.ndarray | None
    initial_right: np.ndarray | None
    initial_left: np.ndarray | None
    excitation: ExcitationSpec | None
    forgetting: float | None = None
    saturation: SaturationHandlingSpec | None = None
    backlash: BacklashInverseSpec | None = None


@dataclass(frozen=True, eq=False)
class SensorNoiseSpec:
    """``[simulation.noise]``: band-limited white noise on every sensor.

    Attributes
    ----------
    power : float
        Noise power ``P`` (variance ``P / sample_time``).
    sample_time : float
        Hold time ``T`` [s].
    seed : int
    """

    power: float
    sample_time: float
    seed: int


@dataclass(frozen=True, eq=False)
class ModelErrorSpec:
    """``[simulation.model_error]``: relative errors of the true plant (default 0).

    Attributes
    ----------
    alpha_M, alpha_C, alpha_K, alpha_tau : float
        The true plant is ``M(1+alpha_M)``, ``C(1+alpha_C)``, ``K(1+alpha_K)`` with
        delay ``tau(1+alpha_tau)``.
    """

    alpha_M: float = 0.0
    alpha_C: float = 0.0
    alpha_K: float = 0.0
    alpha_tau: float = 0.0


@dataclass(frozen=True, eq=False)
class SimulationSpec:
    """``[simulation]``: horizon, base step, initial state, noise and model error.

    Attributes
    ----------
    t_final : float
        Horizon [s].
    step : float
        Base step ``h`` [s].
    x0, xdot0 : ndarray or None
        Initial displacement and velocity (None: zeros).
    noise : SensorNoiseSpec or None
    model_error : ModelErrorSpec
        Always present (zeros when the table is not given).
    """

    t_final: float
    step: float
    x0: np.ndarray | None
    xdot0: np.ndarray | None
    noise: SensorNoiseSpec | None
    model_error: ModelErrorSpec
    input_disturbance: InputDisturbanceSpec | None = None


#: Table path -> the spec class that holds it (its fields: the table's keys, then its
#: sub-tables by name).
SPECS: dict[str, type] = {
    "plant": PlantSpec,
    "plant.dead_zone": DeadZoneSpec,
    "design": DesignSpec,
    "predictor": PredictorSpec,
    "compensation": CompensationSpec,
    "compensation.excitation": ExcitationSpec,
    "compensation.saturation": SaturationHandlingSpec,
    "compensation.backlash": BacklashInverseSpec,
    "simulation": SimulationSpec,
    "simulation.noise": SensorNoiseSpec,
    "simulation.model_error": ModelErrorSpec,
    "plant.delay_variation": DelayVariationSpec,
    "plant.saturation": PlantSaturationSpec,
    "plant.backlash": PlantBacklashSpec,
    "plant.dead_zone_schedule": DeadZoneScheduleSpec,
    "simulation.input_disturbance": InputDisturbanceSpec,
}


def _typed(values: dict[str, dict[str, Any] | None], path: str) -> Any:
    """The spec of table ``path`` (with its sub-tables) from validated values, or None."""
    conv = values[path]
    if conv is None:
        return None
    kids = {kid: _typed(values, f"{path}.{kid}") for kid in children(path)}
    return SPECS[path](**conv, **kids)


@dataclass(frozen=True)
class Case:
    """A validated case file.

    Attributes
    ----------
    name : str
    description : str
    source : str
        Built-in name or file path it came from.
    raw : dict
        The TOML content after overrides (what ``receptance show`` prints).
    plant : PlantSpec
    design : DesignSpec
    predictor : PredictorSpec
    compensation : CompensationSpec
    simulation : SimulationSpec
    """

    name: str
    description: str
    source: str
    raw: dict[str, Any] = field(repr=False)
    plant: PlantSpec = field(repr=False)
    design: DesignSpec = field(repr=False)
    predictor: PredictorSpec = field(repr=False)
    compensation: CompensationSpec = field(repr=False)
    simulation: SimulationSpec = field(repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_raw(
        cls,
        raw: dict[str, Any],
        source: str = "<string>",
        *,
        name: str | None = None,
        description: str | None = None,
        cache: dict[str, Any] | None = None,
    ) -> Case:
        """Validate a raw TOML dict into a case (every key, then the keys together).

        Parameters
        ----------
        raw : dict
            The TOML content (after overrides).
        source : str
            Built-in name or path (relative ``plant.frf`` paths are read from its folder).
        name, description : str, optional
            Instead of the file's own (default: its ``name``, else the stem of ``source``).
        cache : dict, optional
            Identified FRF model to reuse (:meth:`with_changes` when the FRF is untouched).

        Returns
        -------
        Case

        Raises
        ------
        CaseFileError
            A key is unknown, of the wrong kind or shape, or keys do not fit together.
        """
        values = validate_raw(raw)
        values["plant"] = resolve_plant_matrices(values["plant"] or {}, source)
        top = values[""]
        assert top is not None
        case = cls(
            name=name if name is not None else (top["name"] or Path(source).stem),
            description=description if description is not None else top["description"],
            source=source,
            raw=raw,
            plant=_typed(values, "plant"),
            design=_typed(values, "design"),
            predictor=_typed(values, "predictor"),
            compensation=_typed(values, "compensation"),
            simulation=_typed(values, "simulation"),
            _cache={} if cache is None else cache,
        )
        _check_consistency(case)
        return case

    def value(self, key: str) -> Any:
        """The validated value of a dotted case key, read through the typed attributes.

        For code that handles keys a user gave (sweep axes, batch overrides); code that
        knows its key reads the attribute (``case.simulation.model_error.alpha_K``).

        Parameters
        ----------
        key : str
            A key of :data:`SCHEMA`, e.g. ``"simulation.model_error.alpha_K"``.

        Returns
        -------
        Any
            The value with its default filled in; None when its table (``plant.dead_zone``,
            ``simulation.noise``, ``compensation.excitation``) is absent.

        Raises
        ------
        CaseFileError
            ``key`` is not a case key.
        """
        path, _, leaf = key.rpartition(".")
        if leaf not in SCHEMA.get(path, {}):
            raise CaseFileError(f"{key!r} is not a case key (see docs/case-files.md)")
        node: Any = self
        for part in key.split(".")[:-1]:
            node = getattr(node, part)
            if node is None:
                return None
        return getattr(node, leaf) if path else getattr(self, leaf)

    # ---------------------------------------------------------------- derived models
    @property
    def system(self) -> SecondOrderSystem:
        """The nominal plant ``M, C, K, B`` (or, without them, the measured model's equivalent)."""
        from receptance.models.system import SecondOrderSystem

        p = self.plant
        if p.M is None:
            try:
                return self.measured_model.to_system()
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf: {exc}") from None
        try:
            return SecondOrderSystem(p.M, p.C, p.K, p.B)
        except ReceptanceError as exc:
            raise CaseFileError(f"[plant]: {exc}") from None

    @property
    def frf_path(self) -> Path | None:
        """Path of the measured FRFs (relative paths are read from the case file's folder)."""
        f = self.plant.frf
        if f is None:
            return None
        path = Path(f)
        if not path.is_absolute() and Path(self.source).is_file():
            path = Path(self.source).parent / path
        return path

    @property
    def measured_model(self) -> Any:
        """The modal model identified from ``plant.frf`` (cached), or None without one."""
        if self.frf_path is None:
            return None
        cached = self._cache.get("fit")
        if cached is None:
            from receptance.models.frf.identify import identify, read_frf

            p = self.plant
            try:
                kw: dict[str, Any] = {} if p.B is None else {"B": p.B}
                if p.frf_dofs is not None:
                    kw["dofs"] = p.frf_dofs
                data = read_frf(self.frf_path, **kw)
                band = None
                if p.frf_band is not None:
                    if len(p.frf_band) != 2:
                        raise CaseFileError(
                            "key 'plant.frf_band': give [f_min, f_max] in Hz, got "
                            f"{len(p.frf_band)} numbers"
                        )
                    band = (float(p.frf_band[0]), float(p.frf_band[1]))
                cached = identify(data, n_modes=p.frf_n_modes, symmetric=p.frf_symmetric,
                                  band=band, weighting=p.frf_weighting,
                                  max_order=p.frf_max_order)
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf ({self.frf_path}): {exc}") from None
            self._cache["fit"] = cached
        return cached.model

    def with_changes(self, changes: dict[str, Any]) -> Case:
        """This case with dotted keys changed (``None`` removes a key or a whole table).

        Parameters
        ----------
        changes : dict
            ``{"plant.delay": 0.0, "compensation.kind": "none", "plant.dead_zone": None}``;
            numpy values are converted to plain TOML values.

        Returns
        -------
        Case
            Validated like a case file; same name and source (relative FRF paths still work).

        Raises
        ------
        CaseFileError
            A change makes the case invalid.
        """
        if not changes:
            return self
        raw = copy.deepcopy(self.raw)
        for key, value in changes.items():
            parts = key.split(".")
            node = raw
            for part in parts[:-1]:
                nxt = node.setdefault(part, {})
                if not isinstance(nxt, dict):
                    raise CaseFileError(f"change {key!r}: '{part}' is a value, not a table")
                node = nxt
            if value is None:
                node.pop(parts[-1], None)
            else:
                node[parts[-1]] = plain(value)
        touches_frf = any(k.startswith(("plant.frf", "plant.B")) for k in changes)
        return Case.from_raw(
            raw,
            self.source,
            name=self.name,
            description=self.description,
            cache={} if touches_frf else self._cache,
        )

    @property
    def controller_model(self) -> SecondOrderSystem:
        """The nominal model the runtime blocks (predictor, UIO) use.

        The measured model's equivalent ``M, C, K`` when ``plant.frf`` is given (so the whole
        controller comes from measured data), else the plant.
        """
        model = self.measured_model
        if model is None:
            return self.system
        cached = self._cache.get("controller_model")
        if cached is None:
            try:
                cached = model.to_system()
            except ReceptanceError as exc:
                raise CaseFileError(f"plant.frf: {exc}") from None
            self._cache["controller_model"] = cached
        return cached

    @property
    def design_model(self) -> Any:
        """What the gains and predictor are designed from: the measured model, else the plant."""
        model = self.measured_model
        return self.system if model is None else model

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return int(self.system.n)

    @property
    def m(self) -> int:
        """Inputs."""
        return int(self.system.m)

    @property
    def dof_units(self) -> list[str]:
        """Unit of each displacement (default ``m``)."""
        given = self.plant.dof_units
        return list(given) if given is not None else ["m"] * self.n

    @property
    def input_units(self) -> list[str]:
        """Unit of each input (default ``N``)."""
        given = self.plant.input_units
        return list(given) if given is not None else ["N"] * self.m

    @property
    def delay(self) -> float:
        """Input delay ``tau`` [s] (``plant.delay``)."""
        return float(self.plant.delay)


def _need_len(key: str, val: np.ndarray | None, length: int, what: str) -> None:
    if val is not None and np.asarray(val).shape != (length,):
        raise CaseFileError(
            f"key '{key}': expected {length} values (one per {what}), "
            f"got {np.asarray(val).size}"
        )


def _check_consistency(case: Case) -> None:
    """Cross-key checks: vector lengths against n and m, required combinations."""
    p = case.plant
    missing = [k for k in ("M", "C", "K", "B") if getattr(p, k) is None]
    if p.frf is None and missing:
        raise CaseFileError(
            f"missing key 'plant.{missing[0]}' (a matrix); give M, C, K, B or plant.frf"
        )
    mck = [k for k in missing if k != "B"]
    if p.frf is not None and 0 < len(mck) < 3:
        raise CaseFileError(
            "with plant.frf give all of M, C, K (the true plant) or none of them; "
            f"missing {', '.join('plant.' + k for k in mck)}"
        )
    if p.frf is not None and (case.frf_path is None or not case.frf_path.is_file()):
        raise CaseFileError(f"key 'plant.frf': no file {case.frf_path}")
    sys_ = case.system  # validates M, C, K, B together
    n, m = sys_.n, sys_.m
    if case.delay < 0:
        raise CaseFileError(f"key 'plant.delay': must be >= 0, got {case.delay}")
    for key, units, length, what in (
        ("dof_units", p.dof_units, n, "degree of freedom"),
        ("input_units", p.input_units, m, "input"),
    ):
        if units is not None and len(units) != length:
            raise CaseFileError(
                f"key 'plant.{key}': expected {length} strings (one per {what}), got {len(units)}"
            )
    dz = p.dead_zone
    if dz is not None:
        for key, value in (("right", dz.right), ("left", dz.left)):
            _need_len(f"plant.dead_zone.{key}", value, m, "input")
            if np.any(value < 0):
                raise CaseFileError(
                    f"key 'plant.dead_zone.{key}': break points are magnitudes >= 0 "
                    "(the dead band is -left <= u <= right)"
                )
    d = case.design
    if d.method == "partial":
        if d.move is None or d.to is None:
            raise CaseFileError(
                "design.method = 'partial' needs keys 'design.move' and 'design.to'"
            )
        if d.move.size != d.to.size:
            raise CaseFileError(
                f"keys 'design.move' and 'design.to' must have the same length, got "
                f"{d.move.size} and {d.to.size}"
            )
        if d.alpha is not None and d.alpha.shape != (d.to.size, m):
            raise CaseFileError(
                f"key 'design.alpha': expected {d.to.size} vectors of length m={m}, "
                f"got shape {d.alpha.shape}"
            )
    elif d.method == "full":
        if d.poles is None:
            raise CaseFileError("design.method = 'full' needs key 'design.poles'")
    elif d.method == "given":
        for key, gain in (("F", d.F), ("G", d.G)):
            if gain is None:
                raise CaseFileError(f"design.method = 'given' needs key 'design.{key}'")
            if gain.shape != (m, n):
                raise CaseFileError(
                    f"key 'design.{key}': expected shape ({m}, {n}), got {gain.shape}"
                )
    if d.domain == "sampled" and (d.Ts is None or d.Ts <= 0):
        raise CaseFileError("design.domain = 'sampled' needs a positive 'design.Ts'")
    for key, Ts in (("design.Ts", d.Ts), ("predictor.Ts", case.predictor.Ts),
                    ("compensation.Ts", case.compensation.Ts)):
        if Ts is not None and not Ts > 0:
            raise CaseFileError(f"key '{key}': a sample time must be > 0 s, got {Ts:g}")
    pr = case.predictor
    if pr.kind == "continuous":
        for key in ("tau_f", "resonances"):
            if getattr(pr, key) is None:
                raise CaseFileError(f"predictor.kind = 'continuous' needs key 'predictor.{key}'")
    if pr.kind == "discrete":
        for key in ("a", "Ts"):
            if getattr(pr, key) is None:
                raise CaseFileError(f"predictor.kind = 'discrete' needs key 'predictor.{key}'")
    c = case.compensation
    if c.kind in ("uio", "reference15"):
        for key in ("Ts", "gain_right", "gain_left"):
            if getattr(c, key) is None:
                raise CaseFileError(
                    f"compensation.kind = '{c.kind}' needs key 'compensation.{key}'"
                )
    if c.kind == "inverse" and dz is None and c.initial_right is None:
        raise CaseFileError(
            "compensation.kind = 'inverse' needs 'compensation.initial_right'/'initial_left' "
            "(the fixed break points to invert)"
        )
    for key in ("gain_right", "gain_left", "initial_right", "initial_left"):
        _need_len(f"compensation.{key}", getattr(c, key), m, "input")
    _check_compensation_blocks(c, m)
    s = case.simulation
    _need_len("simulation.x0", s.x0, n, "degree of freedom")
    _need_len("simulation.xdot0", s.xdot0, n, "degree of freedom")
    for key, value in (("t_final", s.t_final), ("step", s.step)):
        if value <= 0:
            raise CaseFileError(f"key 'simulation.{key}': must be > 0, got {value}")
    _check_delay_and_disturbance(case, m)
    _check_actuator(case, m)
    ratio = float(s.t_final) / float(s.step)
    whole = round(ratio)
    if whole < 1 or abs(ratio - whole) > 1e-9 * max(1.0, ratio):
        raise CaseFileError(
            f"key 'simulation.t_final': {s.t_final:.12g} s is not a whole number (>= 1) of "
            f"base steps simulation.step = {s.step:.12g} s (ratio {ratio:.12g}); give a "
            "t_final that the step divides"
        )


def spec_fields(path: str) -> list[str]:
    """Field names of the spec of table ``path`` (its keys, then its sub-tables).

    Parameters
    ----------
    path : str
        A table path of :data:`SPECS` (``"plant"``, ``"simulation.noise"``).

    Returns
    -------
    list of str
    """
    return [f.name for f in fields(SPECS[path])]


def _check_compensation_blocks(c: CompensationSpec, m: int) -> None:
    """``compensation.forgetting``, ``[compensation.saturation]``, ``[compensation.backlash]``."""
    if c.forgetting is not None:
        if c.kind != "uio":
            raise CaseFileError(f"key 'compensation.forgetting': the tracking law is the UIO's "
                                f"(compensation.kind = 'uio'), got kind '{c.kind}'")
        if not 0.0 < c.forgetting < 1.0:
            raise CaseFileError(f"key 'compensation.forgetting': must be 0 < lambda < 1, got "
                                f"{c.forgetting:g}")
    for name, spec, keys in (("saturation", c.saturation, ("upper", "lower", "gain")),
                             ("backlash", c.backlash, ("right", "left", "gain"))):
        if spec is None:
            continue
        for key in keys:
            _need_len(f"compensation.{name}.{key}", getattr(spec, key), m, "input")
        try:
            block = spec.block()
        except ReceptanceError as exc:
            raise CaseFileError(f"[compensation.{name}]: {exc}") from None
        if block.adaptive and c.kind != "uio":
            raise CaseFileError(
                f"key 'compensation.{name}.gain': the {name} adapts from the UIO's omega "
                f"(compensation.kind = 'uio'), got kind '{c.kind}'; give gain = [0] or none"
            )
        if c.Ts is not None and block.adaptive:
            try:
                block.bind(c.Ts, 1)
            except ReceptanceError as exc:
                raise CaseFileError(f"key 'compensation.{name}.gain': {exc}") from None


def _check_delay_and_disturbance(case: Case, m: int) -> None:
    """``plant.delay_variation`` and ``simulation.input_disturbance`` as the plant takes them."""
    s = case.simulation
    dv = case.plant.delay_variation
    if dv is not None:
        try:
            var = dv.variation()
            t = np.arange(0.0, s.t_final + 1e-9, s.step)
            scale = np.array([1.0 + s.model_error.alpha_tau])
            var.delays(t, case.delay * scale, scale)
        except SimulationError as exc:
            raise CaseFileError(f"[plant.delay_variation]: {exc}") from None
    dist = s.input_disturbance
    if dist is not None:
        _need_len("simulation.input_disturbance.amplitude", dist.amplitude, m, "input")
        if dist.values is not None and dist.values.shape[1] not in (1, m):
            raise CaseFileError(f"key 'simulation.input_disturbance.values': rows of 1 or "
                                f"{m} values (one per input), got {dist.values.shape[1]}")
        try:
            dist.disturbance()
        except SimulationError as exc:
            raise CaseFileError(f"[simulation.input_disturbance]: {exc}") from None


def _check_actuator(case: Case, m: int) -> None:
    """``[plant.saturation]``, ``[plant.backlash]``, ``[plant.dead_zone_schedule]`` (issue 14)."""
    p = case.plant
    if p.saturation is not None:
        for key in ("upper", "lower"):
            _need_len(f"plant.saturation.{key}", getattr(p.saturation, key), m, "input")
        up, lo = np.asarray(p.saturation.upper), np.asarray(p.saturation.lower)
        if np.any(up <= 0) or np.any(lo >= 0):
            raise CaseFileError("[plant.saturation]: the limits are signed and must bracket "
                                f"zero (lower < 0 < upper), got upper={up.tolist()}, "
                                f"lower={lo.tolist()}")
    if p.backlash is not None:
        for key in ("right", "left", "initial"):
            _need_len(f"plant.backlash.{key}", getattr(p.backlash, key), m, "input")
        for key in ("right", "left"):
            w = getattr(p.backlash, key)
            if w is not None and np.any(np.asarray(w) < 0):
                raise CaseFileError(f"key 'plant.backlash.{key}': widths are magnitudes >= 0, "
                                    f"got {np.asarray(w).tolist()}")
    sch = p.dead_zone_schedule
    if sch is not None:
        if p.dead_zone is None:
            raise CaseFileError("[plant.dead_zone_schedule] drifts from [plant.dead_zone]: give "
                                "[plant.dead_zone] (the break points at t = 0) too")
        for key in ("right_end", "left_end", "right_amplitude", "left_amplitude"):
            _need_len(f"plant.dead_zone_schedule.{key}", getattr(sch, key), m, "input")
        for key in ("right_table", "left_table"):
            tab = getattr(sch, key)
            if tab is not None and tab.shape[1] != m:
                raise CaseFileError(f"key 'plant.dead_zone_schedule.{key}': rows of {m} values "
                                    f"(one per input), got {tab.shape[1]}")
        sch.schedule(p.dead_zone.right, p.dead_zone.left)
