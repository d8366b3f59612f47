"""Scenario schema of the slotted five-bar (LPJTS case): one closed-loop run along an arch
through the pivot ``A3``, loadable from YAML.

Dataclasses read by ``pydrake.common.yaml.yaml_load_typed`` (unknown keys are refused), as
:mod:`models.config.scenario` for the five-bar; ``mechanism: slotted_five_bar`` at the top of a
file selects this schema in the CLI. Every field has a default, so ``SlottedScenario()`` is
the respecting arch of :class:`models.planning.lpjts_trajectory.ArchSpecification` under the robust
law. Shipped files: ``models/scenarios/lpjts_arch*.yaml``. Units: rad, m, s, N·m.

:meth:`SlottedScenario.validate` checks every value (the message names the key, the value
and the limit) and plans the arch, before anything is simulated.
"""


from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from models.config.scenario import (
    INTEGRATORS,
    SCENARIO_DIRECTORY,
    RobotConfig,
    ScenarioError,
    check_controller_config,
    check_positive,
    load_typed_yaml,
)
from models.control.computed_torque import JointGains
from models.control.generic import check_threshold
from models.mechanisms.slotted_five_bar import (
    LPJTS_CONTROLLER_KINDS,
    LPJTS_PROJECTIONS,
    SlottedControlLaw,
    SlottedFiveBar,
)
from models.planning.lpjts_trajectory import ArchSpecification, ArchTrajectory

MECHANISM = "slotted_five_bar"
LPJTS_SCENARIO = SCENARIO_DIRECTORY / "lpjts_arch.yaml"
THETA_SOURCES = ("slot_encoder", "reference")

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

    def specification(self) -> ArchSpecification:
        return ArchSpecification(**{name: getattr(self, name)
                                    for name in ArchSpecification.__dataclass_fields__})


@dataclass
class SlottedModelScaleConfig:
    """Multiplicative errors of the controller's model: ``Z`` per joint, ``m``, friction,
    ``I3``, ``m_s``."""

    inertia: list[float] = field(default_factory=lambda: [1.0, 1.0])
    mass: float = 1.0
    friction: float = 1.0
    slot_inertia: float = 1.0
    slider_mass: float = 1.0


@dataclass
class SlottedControllerConfig:
    """``kind``: robust | classical. Gains of eq. (55): ``Kp = ω²``, ``Kd = 2ζω``.
    ``epsilon_p``/``epsilon_s``: thresholds of eq. (42) and of the projection on
    ``1/κ(Jd) = |ρ|`` **in metres** (default 5 mm). ``projection``: paper (eqs. 49-52,
    default) | slot_share (scale only the slot's own share of the dropped wrench) | none
    (``σ_s ≡ 1``, to show what the projection is for). ``period`` [s]: 0 = continuous time.
    ``torque_limit`` [N·m] saturates the output (the demand is logged unsaturated)."""

    kind: str = "robust"
    natural_frequency: float = 30.0
    damping_ratio: float = 1.0
    epsilon_p: float = 0.005
    epsilon_s: float = 0.005
    projection: str = "paper"
    period: float = 0.001
    model_scale: SlottedModelScaleConfig = field(default_factory=SlottedModelScaleConfig)
    torque_limit: float | None = None
    friction_smoothing_velocity: float | None = None


@dataclass
class SlottedSensorConfig:
    """Active encoders as :class:`models.config.scenario.SensorConfig`. ``theta_source``:
    slot_encoder (a passive encoder on the slot pivot, default; ``slot_counts_per_revolution``
    quantizes it, 0 = ideal, and it shares ``delay_samples``) | reference (no slot encoder:
    θ from the platform estimate, from the desired θ near the pivot where it is
    unobservable); ``theta_epsilon`` [m] of that blend."""

    encoder_counts_per_revolution: int = 0
    delay_samples: int = 0
    slot_counts_per_revolution: int = 0
    theta_source: str = "slot_encoder"
    theta_epsilon: float = 0.005


@dataclass
class SlottedSimulationConfig:
    """``duration`` [s] (default: the arch and 0.2 s of rest); integrator and its target
    accuracy; divergence guards stop the run (log kept). Same keys as
    :class:`models.config.scenario.SimulationConfig` where they mean the same."""

    duration: float = 0.8
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-5
    max_step: float = 1e-3
    max_joint_error_rad: float = 1.0
    max_torque_Nm: float = 1e3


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

    # ------------------------------------------------------------- derived objects
    def slotted_five_bar(self) -> SlottedFiveBar:
        r = self.robot
        try:
            return SlottedFiveBar(five_bar=r.five_bar.to_five_bar(), pivot=tuple(r.pivot),
                                  slot_inertia=r.slot_inertia, slider_mass=r.slider_mass)
        except ValueError as error:
            raise ScenarioError(f"robot: {error}") from None

    def five_bar(self):
        """The five-bar alone (:class:`models.mechanisms.five_bar.FiveBar`)."""
        return self.slotted_five_bar().five_bar

    def controller_model(self, robot: SlottedFiveBar | None = None) -> SlottedFiveBar:
        """The controller's model: ``robot`` (default the scenario's) scaled by
        ``controller.model_scale``."""
        s = self.controller.model_scale
        return (robot or self.slotted_five_bar()).with_model_scale(
            inertia=s.inertia, mass=s.mass, friction=s.friction, slot_inertia=s.slot_inertia,
            slider_mass=s.slider_mass)

    def control_law(self, robot: SlottedFiveBar | None = None) -> SlottedControlLaw:
        c = self.controller
        return SlottedControlLaw(
            model=self.controller_model(robot), kind=c.kind,
            gains=JointGains.from_natural_frequency(c.natural_frequency, c.damping_ratio),
            epsilon_p=c.epsilon_p, epsilon_s=c.epsilon_s, projection=c.projection,
            friction_smoothing_velocity=c.friction_smoothing_velocity)

    def plan(self) -> ArchTrajectory:
        t = self.trajectory
        try:
            return ArchTrajectory(self.slotted_five_bar(), t.specification(),
                                  violating=t.violating, type1_margin=t.type1_margin,
                                  type2_margin=t.type2_margin)
        except ValueError as error:
            raise ScenarioError(f"trajectory: {error}") from None

    def validate(self) -> ArchTrajectory:
        """Check every value, then plan; returns the planned arch."""
        c, s, sim = self.controller, self.sensors, self.simulation
        if self.mechanism != MECHANISM:
            raise ScenarioError(f"mechanism = {self.mechanism!r}: this schema is the "
                                f"{MECHANISM!r}'s")
        if c.kind not in LPJTS_CONTROLLER_KINDS:
            raise ScenarioError(f"controller.kind = {c.kind!r} is not one of "
                                f"{LPJTS_CONTROLLER_KINDS}")
        if c.projection not in LPJTS_PROJECTIONS:
            raise ScenarioError(f"controller.projection = {c.projection!r} is not one of "
                                f"{LPJTS_PROJECTIONS}")
        if c.kind == "classical" and c.projection != "paper":
            raise ScenarioError(f"controller.projection = {c.projection!r} applies to the "
                                "robust law only (the classical law never projects)")
        for name in ("epsilon_p", "epsilon_s"):
            _threshold(f"controller.{name}", getattr(c, name))
        check_controller_config(c, extra_scales=("slot_inertia", "slider_mass"))
        if s.encoder_counts_per_revolution < 0:
            raise ScenarioError(f"sensors.encoder_counts_per_revolution = "
                                f"{s.encoder_counts_per_revolution} must be ≥ 0 (0 = ideal)")
        if s.slot_counts_per_revolution < 0:
            raise ScenarioError(f"sensors.slot_counts_per_revolution = "
                                f"{s.slot_counts_per_revolution} must be ≥ 0 (0 = ideal)")
        if s.delay_samples < 0:
            raise ScenarioError(f"sensors.delay_samples = {s.delay_samples} must be ≥ 0")
        if c.period == 0.0 and (s.delay_samples > 0 or s.encoder_counts_per_revolution > 0
                                or s.slot_counts_per_revolution > 0):
            raise ScenarioError("sensors: quantization and delay need a sampled controller "
                                "(controller.period > 0)")
        if s.theta_source not in THETA_SOURCES:
            raise ScenarioError(f"sensors.theta_source = {s.theta_source!r} is not one of "
                                f"{THETA_SOURCES}")
        _threshold("sensors.theta_epsilon", s.theta_epsilon)
        check_positive("simulation.duration", sim.duration, "s")
        check_positive("simulation.accuracy", sim.accuracy, "")
        check_positive("simulation.max_step", sim.max_step, "s")
        check_positive("simulation.max_joint_error_rad", sim.max_joint_error_rad, "rad")
        check_positive("simulation.max_torque_Nm", sim.max_torque_Nm, "N·m")
        if sim.integrator not in INTEGRATORS:
            raise ScenarioError(f"simulation.integrator = {sim.integrator!r} is not one of "
                                f"{INTEGRATORS}")
        if len(self.robot.pivot) != 2:
            raise ScenarioError(f"robot.pivot needs 2 entries [m], got {self.robot.pivot}")
        check_positive("robot.slot_inertia", self.robot.slot_inertia, "kg·m²")
        self.slotted_five_bar()
        try:
            self.control_law()
        except ValueError as error:
            raise ScenarioError(f"controller: {error}") from None
        arch = self.plan()
        if sim.duration < arch.duration:
            raise ScenarioError(f"simulation.duration = {sim.duration} s is shorter than the "
                                f"arch (trajectory.duration = {arch.duration} s)")
        return arch

    # ------------------------------------------------------------- YAML
    def to_yaml(self) -> str:
        return yaml_dump_typed(self)


def _threshold(name: str, value):
    try:
        check_threshold(f"{name} [m]", value)
    except (TypeError, ValueError) as error:
        raise ScenarioError(str(error)) from None


def load_slotted_scenario(filename: str | Path | None = None, *,
                          data: str | None = None) -> SlottedScenario:
    """Load a slotted five-bar scenario from a YAML file (or text); with neither, the
    shipped respecting arch (``models/scenarios/lpjts_arch.yaml``). Keys absent from the
    file keep their defaults; unknown keys are refused. Raises :class:`ScenarioError`
    naming the file and the problem."""
    return load_typed_yaml(SlottedScenario, filename if filename is not None or data is not None
                           else LPJTS_SCENARIO, data=data)


def scenario_mechanism(filename: str | Path | None = None, *, data: str | None = None) -> str:
    """The top-level ``mechanism`` key of a scenario file (``five_bar`` when absent), read
    without a schema so the CLI can pick one. Raises :class:`ScenarioError` for a missing
    or unreadable file."""
    from pydrake.common.yaml import yaml_load

    source = str(filename) if filename is not None else "<text>"
    try:
        if filename is not None:
            if not Path(filename).is_file():
                raise ScenarioError(f"scenario file {source} does not exist")
            content = yaml_load(filename=str(filename))
        else:
            content = yaml_load(data=data)
    except ScenarioError:
        raise
    except (RuntimeError, ValueError, TypeError) as error:
        raise ScenarioError(f"{source}: {error}") from None
    if not isinstance(content, dict):
        return "five_bar"
    mechanism = content.get("mechanism", "five_bar")
    if not isinstance(mechanism, str):
        raise ScenarioError(f"{source}: mechanism = {mechanism!r} must be a string")
    return mechanism
