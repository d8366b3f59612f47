"""Scenario schema of the slotted five-bar (LPJTS case): one closed-loop run along an arch
through the pivot ``A3``, loadable from YAML.

Dataclasses read by :mod:`models.config.loading` (unknown keys and wrong types are
refused, naming the key), as :mod:`models.config.scenario` for the five-bar, on the shared
sections of :mod:`models.config.sections`; ``mechanism: slotted_five_bar`` at the top of
a file selects this schema. Every field has a default, so ``SlottedScenario()`` is the
respecting arch of :class:`models.planning.lpjts_trajectory.ArchSpecification` under the
robust law. Shipped files: ``models/scenarios/lpjts_arch*.yaml``. Units: rad, m, s, N·m.

:meth:`SlottedScenario.validate` checks every value (the message names the key, the value
and the limit), plans the arch and returns the frozen setup, before anything is simulated.
"""


from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from models.config.loading import parse_yaml_mapping, read_yaml_mapping, typed_from_data
from models.config.scenario import (
    SCENARIO_DIRECTORY,
    ParameterUncertaintyConfig,
    RobotConfig,
    TrackingConfig,
)
from models.config.sections import (
    ControllerSection,
    ModelScaleConfig,
    ScenarioError,
    ScenarioSetup,
    SensorSection,
    SimulationSection,
    VisualizationSection,
    check_blend_threshold,
    check_choice,
    check_integer,
    check_positive,
    check_range,
    check_vector,
    planned,
)
from models.control.computed_torque import JointGains
from models.control.lpjts import (
    LPJTS_CONTROLLER_KINDS,
    LPJTS_PROJECTIONS,
    SlottedControlLaw,
    SlottedTrackingLaw,
)
from models.control.tracking import tracking_lags
from models.mechanisms.slotted_five_bar import THETA_SOURCES, SlottedFiveBar
from models.planning.lpjts_trajectory import ArchSpecification, ArchTrajectory

MECHANISM = "slotted_five_bar"
LPJTS_SCENARIO = SCENARIO_DIRECTORY / "lpjts_arch.yaml"

_PROTOTYPE = SlottedFiveBar.issue_prototype()
_ARCH = ArchSpecification()


@dataclass
class SlottedRobotConfig:
    """The five-bar (:class:`models.config.scenario.RobotConfig`, the paper's prototype) and the
    guide: ``pivot`` ``A3`` [m], ``slot_inertia`` ``I3`` about the pivot [kg·m²],
    ``slider_mass`` ``m_s`` [kg]."""

    five_bar: RobotConfig = field(default_factory=RobotConfig)
    pivot: list[float] = field(default_factory=lambda: list(_PROTOTYPE.pivot))
    slot_inertia: float = _PROTOTYPE.slot_inertia
    slider_mass: float = _PROTOTYPE.slider_mass


@dataclass
class ArchConfig:
    """:class:`models.planning.lpjts_trajectory.ArchSpecification` fields (rad, m, s; ``None``: the
    plain quintic's value at ``t_s``), ``violating`` to plan an arch with
    ``crossing_angular_acceleration ≠ 0`` deliberately, and the planner's margins."""

    start_angle: float = _ARCH.start_angle
    end_angle: float = _ARCH.end_angle
    start_offset: float = _ARCH.start_offset
    end_offset: float = _ARCH.end_offset
    duration: float = _ARCH.duration
    crossing_time: float = _ARCH.crossing_time
    half_window: float = _ARCH.half_window
    crossing_angle: float | None = None
    crossing_angular_velocity: float | None = None
    crossing_radial_velocity: float | None = None
    crossing_radial_acceleration: float = 0.0
    crossing_angular_acceleration: float = 0.0
    violating: bool = False
    type1_margin: float = 0.05
    type2_margin: float = 0.1

    def plan(self, robot: SlottedFiveBar) -> ArchTrajectory:
        """Check the margins, then plan the arch (:class:`ArchTrajectory`)."""
        check_range("trajectory.type1_margin", self.type1_margin, 0.0, 0.49)
        check_range("trajectory.type2_margin", self.type2_margin, 0.0, 0.49)
        check_range("trajectory.duration", self.duration, 1e-3, 600.0, "s")
        try:
            return ArchTrajectory(robot, self.specification(), violating=self.violating,
                                  type1_margin=self.type1_margin,
                                  type2_margin=self.type2_margin)
        except ValueError as error:
            raise ScenarioError(f"trajectory: {error}") from None

    def specification(self) -> ArchSpecification:
        return ArchSpecification(**{name: getattr(self, name)
                                    for name in ArchSpecification.__dataclass_fields__})


@dataclass
class SlottedModelScaleConfig(ModelScaleConfig):
    """Multiplicative errors of the controller's model: the five-bar's
    (:class:`~models.config.sections.ModelScaleConfig`) and the guide's ``I3``, ``m_s``."""

    slot_inertia: float = 1.0
    slider_mass: float = 1.0


@dataclass
class SlottedTrackingConfig(TrackingConfig):
    """``controller.kind: robust_tracking`` on the slotted five-bar
    (:class:`~models.config.scenario.TrackingConfig`), with its own default
    ``adaptation_gain`` γ = 300 (the five-bar's is 20): the arch leaves (A) about 0.2 s
    away from the pivot (``|ρ| ≥ 2 ε_s``) before the window, against about 1 s on the
    paper's plan. Measured on the 30 draws of ``lpjts_robustness`` at ``ε_p = ε_s =
    5.13 mm``: γ = 20 / 100 / 300 / 1000 give a max joint error median 2.41 / 1.36 / 1.05
    / 2.15 mrad and p95 6.36 / 3.35 / 2.29 / 3.25 mrad. Higher, (A) learns the encoders'
    quantization and the delay's residual as a model error: on the exact model with
    2^17-count encoders, a 2^12-count slot encoder and one sample of delay the error is
    0.46 / 0.89 / 2.72 mrad at γ = 20 / 300 / 1000."""

    adaptation_gain: float = 300.0


@dataclass
class SlottedUncertaintyConfig(ParameterUncertaintyConfig):
    """The slotted controller's declared bounds
    (:class:`~models.config.scenario.ParameterUncertaintyConfig`), ``mass`` on the
    platform's and the guide's share of the torque (``m``, ``I3``, ``m_s`` together),
    default 0.2 as ``lpjts_robustness`` draws the guide."""

    mass: float = 0.2


@dataclass
class SlottedControllerConfig(ControllerSection):
    """The slotted five-bar's controller (:class:`~models.config.sections.ControllerSection`):
    ``kind`` robust | classical | robust_tracking (its options in ``tracking``, its bounds
    in ``uncertainty``; always the slot_share projection, so ``projection`` must be left
    at its default or be slot_share). ``epsilon_p``/``epsilon_s``: thresholds of eq. (42)
    and of the projection on ``1/κ(Jd) = |ρ|`` **in metres** (default 5 mm).
    ``projection``: paper (eqs. 49-52, default) | slot_share (scale only the slot's own
    share of the dropped wrench) | none (``σ_s ≡ 1``, to show what the projection is
    for)."""

    model_scale: SlottedModelScaleConfig = field(default_factory=SlottedModelScaleConfig)
    epsilon_p: float = 0.005
    epsilon_s: float = 0.005
    projection: str = "paper"
    tracking: SlottedTrackingConfig = field(default_factory=SlottedTrackingConfig)
    uncertainty: SlottedUncertaintyConfig = field(default_factory=SlottedUncertaintyConfig)

    #: The kinds a scenario of this mechanism may name (campaigns check theirs at load).
    KINDS = LPJTS_CONTROLLER_KINDS


@dataclass
class SlottedSensorConfig(SensorSection):
    """Active encoders as :class:`~models.config.sections.SensorSection`. ``theta_source``:
    slot_encoder (a passive encoder on the slot pivot, default; ``slot_counts_per_revolution``
    quantizes it, 0 = ideal, and it shares ``delay_samples``) | reference (no slot encoder:
    θ from the platform estimate, from the desired θ near the pivot where it is
    unobservable); ``theta_epsilon`` [m] of that blend."""

    slot_counts_per_revolution: int = 0
    theta_source: str = "slot_encoder"
    theta_epsilon: float = 0.005

    def check(self, period: float):
        super().check(period)
        check_integer("sensors.slot_counts_per_revolution", self.slot_counts_per_revolution,
                      0, self.MAX_COUNTS)
        if period == 0.0 and self.slot_counts_per_revolution > 0:
            raise ScenarioError("sensors: quantization and delay need a sampled controller "
                                "(controller.period > 0)")
        check_choice("sensors.theta_source", self.theta_source, THETA_SOURCES)
        check_blend_threshold("sensors.theta_epsilon [m]", self.theta_epsilon)


@dataclass
class SlottedSimulationConfig(SimulationSection):
    """The shared simulation section (:class:`~models.config.sections.SimulationSection`);
    default ``duration``: the arch and 0.2 s of rest."""

    duration: float = 0.8


@dataclass
class SlottedScenario:
    """One slotted five-bar simulation (``mechanism: slotted_five_bar``)."""

    name: str = "lpjts_arch"
    mechanism: str = MECHANISM
    robot: SlottedRobotConfig = field(default_factory=SlottedRobotConfig)
    trajectory: ArchConfig = field(default_factory=ArchConfig)
    controller: SlottedControllerConfig = field(default_factory=SlottedControllerConfig)
    sensors: SlottedSensorConfig = field(default_factory=SlottedSensorConfig)
    simulation: SlottedSimulationConfig = field(default_factory=SlottedSimulationConfig)
    visualization: VisualizationSection = field(default_factory=VisualizationSection)

    # ------------------------------------------------------------- validation
    def validate(self, *, plans: dict | None = None) -> ScenarioSetup:
        """Check every value, build the mechanism, the controller's model and law, plan
        the arch, once; returns the frozen :class:`ScenarioSetup`. ``plans``: a memo of
        robots and arches (:func:`models.config.sections.planned`)."""
        c, r = self.controller, self.robot
        check_choice("mechanism", self.mechanism, (MECHANISM,))
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name = {self.name!r} must be a non-empty string")
        c.check(LPJTS_CONTROLLER_KINDS)
        check_choice("controller.projection", c.projection, LPJTS_PROJECTIONS)
        if c.kind == "classical" and c.projection != "paper":
            raise ScenarioError(f"controller.projection = {c.projection!r} applies to the "
                                "robust law only (the classical law never projects)")
        if c.kind == "robust_tracking" and c.projection == "none":
            raise ScenarioError("controller.projection = 'none' does not apply to "
                                "robust_tracking (it always uses slot_share: leave the key "
                                "out or set slot_share)")
        c.tracking.check()
        uncertainty = c.uncertainty.to_uncertainty()
        for name in ("epsilon_p", "epsilon_s"):
            check_blend_threshold(f"controller.{name} [m]", getattr(c, name))
        self.sensors.check(c.period)
        self.simulation.check()
        self.simulation.check_cost(c.period)
        check_vector("robot.pivot", r.pivot, 2, "m")
        check_positive("robot.slot_inertia", r.slot_inertia, "kg·m²")
        check_positive("robot.slider_mass", r.slider_mass, "kg")
        robot, arch = planned(plans, (MECHANISM, repr(r), repr(self.trajectory)), self._plan)
        s = c.model_scale
        model = robot.with_model_scale(inertia=s.inertia, mass=s.mass, friction=s.friction,
                                       slot_inertia=s.slot_inertia, slider_mass=s.slider_mass)
        try:
            common = dict(
                model=model,
                gains=JointGains.from_natural_frequency(c.natural_frequency, c.damping_ratio),
                epsilon_p=c.epsilon_p, epsilon_s=c.epsilon_s,
                friction_smoothing_velocity=c.friction_smoothing_velocity)
            if c.kind == "robust_tracking":
                sensors = self.sensors
                lags = (tracking_lags(period=c.period, delay_samples=sensors.delay_samples,
                                      quantized=sensors.quantized())
                        if c.tracking.predict_delay else (0.0, 0.0))
                law = SlottedTrackingLaw(**common, adaptation_gain=c.tracking.adaptation_gain,
                                         error_filter=c.tracking.error_filter,
                                         uncertainty=uncertainty, position_lag=lags[0],
                                         velocity_lag=lags[1])
            else:
                law = SlottedControlLaw(**common, kind=c.kind, projection=c.projection)
        except ValueError as error:
            raise ScenarioError(f"controller: {error}") from None
        if self.simulation.duration < arch.duration:
            raise ScenarioError(f"simulation.duration = {self.simulation.duration} s is "
                                f"shorter than the arch (trajectory.duration = "
                                f"{arch.duration} s)")
        return ScenarioSetup.of(self, robot=robot, controller_model=model, law=law,
                                trajectory=arch)

    def _plan(self):
        """The mechanism (from the checked robot section) and its arch."""
        r = self.robot
        five_bar = r.five_bar.to_five_bar()
        try:
            robot = SlottedFiveBar(five_bar=five_bar, pivot=tuple(r.pivot),
                                   slot_inertia=r.slot_inertia, slider_mass=r.slider_mass)
        except ValueError as error:
            raise ScenarioError(f"robot: {error}") from None
        return robot, self.trajectory.plan(robot)

    # ------------------------------------------------------------- YAML
    def to_yaml(self) -> str:
        return yaml_dump_typed(self)


def load_slotted_scenario(filename: str | Path | None = None, *,
                          data: str | None = None) -> SlottedScenario:
    """Load a slotted five-bar scenario from a YAML file (or text); with neither, the
    shipped respecting arch (``models/scenarios/lpjts_arch.yaml``). Keys absent from the
    file keep their defaults; unknown keys are refused. Raises :class:`ScenarioError`
    naming the file, the key and the problem."""
    if filename is None and data is None:
        filename = LPJTS_SCENARIO
    if filename is not None:
        content, source = read_yaml_mapping(filename), str(filename)
    else:
        content, source = parse_yaml_mapping(data), "<text>"
    try:
        return typed_from_data(SlottedScenario, content)
    except ScenarioError as error:
        raise ScenarioError(f"{source}: {error}") from None
