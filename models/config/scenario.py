"""Scenario schema: what one simulation of the five-bar is made of, loadable from YAML.

Dataclasses read by ``pydrake.common.yaml.yaml_load_typed`` (unknown keys are refused),
as Drake's ``examples/hardware_sim``. Every field has the paper's value as default, so
``Scenario()`` is the paper's experiment and a YAML file only states what differs.
The shipped default is ``models/scenarios/paper.yaml``.

:meth:`Scenario.validate` checks every value (the message names the key, the value and
the limit) and plans the trajectory, before anything is simulated.
"""


import math
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from models.control.computed_torque import CONTROLLER_KINDS, ControlLaw, JointGains
from models.control.generic import check_threshold
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import Crossing, CrossingTrajectory, Leg, paper_legs

SCENARIO_DIRECTORY = Path(__file__).resolve().parents[1] / "scenarios"
PAPER_SCENARIO = SCENARIO_DIRECTORY / "paper.yaml"
PLANT_KINDS = ("analytic", "multibody")
KERNEL_VELOCITY_SOURCES = ("held", "desired")
CONTROLLER_MODELS = ("full", "lumped")
INTEGRATORS = ("runge_kutta3", "runge_kutta5", "radau3", "implicit_euler")


class ScenarioError(ValueError):
    """A scenario that cannot be simulated; raised before the simulation starts."""


_PAPER = FiveBar.paper_prototype()


@dataclass
class RobotConfig:
    """:class:`models.mechanisms.five_bar.FiveBar` fields (defaults: the paper's prototype)."""

    base_joints: list[list[float]] = field(
        default_factory=lambda: [list(row) for row in _PAPER.base_joints])
    proximal_lengths: list[float] = field(default_factory=lambda: list(_PAPER.proximal_lengths))
    distal_lengths: list[float] = field(default_factory=lambda: list(_PAPER.distal_lengths))
    working_mode: list[int] = field(default_factory=lambda: list(_PAPER.working_mode))
    proximal_inertias: list[float] = field(
        default_factory=lambda: list(_PAPER.proximal_inertias))
    end_effector_mass: float = _PAPER.end_effector_mass
    coulomb_friction: list[float] = field(default_factory=lambda: list(_PAPER.coulomb_friction))
    friction_offsets: list[float] = field(default_factory=lambda: list(_PAPER.friction_offsets))
    friction_smoothing_velocity: float = _PAPER.friction_smoothing_velocity
    proximal_masses: list[float] = field(default_factory=lambda: list(_PAPER.proximal_masses))
    proximal_com_distances: list[float] = field(
        default_factory=lambda: list(_PAPER.proximal_com_distances))
    distal_masses: list[float] = field(default_factory=lambda: list(_PAPER.distal_masses))
    distal_com_distances: list[float] = field(
        default_factory=lambda: list(_PAPER.distal_com_distances))
    distal_inertias: list[float] = field(default_factory=lambda: list(_PAPER.distal_inertias))
    gravity: list[float] = field(default_factory=lambda: list(_PAPER.gravity))
    viscous_friction: list[float] = field(default_factory=lambda: list(_PAPER.viscous_friction))
    torque_limit: float | None = _PAPER.torque_limit

    def to_five_bar(self) -> FiveBar:
        return FiveBar(base_joints=tuple(tuple(r) for r in self.base_joints),
                       proximal_lengths=tuple(self.proximal_lengths),
                       distal_lengths=tuple(self.distal_lengths),
                       working_mode=tuple(self.working_mode),
                       proximal_inertias=tuple(self.proximal_inertias),
                       end_effector_mass=self.end_effector_mass,
                       coulomb_friction=tuple(self.coulomb_friction),
                       friction_offsets=tuple(self.friction_offsets),
                       friction_smoothing_velocity=self.friction_smoothing_velocity,
                       proximal_masses=tuple(self.proximal_masses),
                       proximal_com_distances=tuple(self.proximal_com_distances),
                       distal_masses=tuple(self.distal_masses),
                       distal_com_distances=tuple(self.distal_com_distances),
                       distal_inertias=tuple(self.distal_inertias),
                       gravity=tuple(self.gravity),
                       viscous_friction=tuple(self.viscous_friction),
                       torque_limit=self.torque_limit)


@dataclass
class CrossingConfig:
    """A Type 2 crossing inside a leg; ``time`` is relative to the leg's start. Give either
    ``acceleration`` (vector, m/s²) or ``acceleration_magnitude`` (along the admissible
    direction, oriented from elbow 1 to elbow 2)."""

    point: list[float] = field(default_factory=lambda: [-0.048, 0.067])
    time: float = 0.35
    half_window: float = 0.1
    velocity: list[float] = field(default_factory=lambda: [0.0, -0.374])
    acceleration: list[float] | None = None
    acceleration_magnitude: float | None = None

    def to_crossing(self, label: str) -> Crossing:
        if (self.acceleration is None) == (self.acceleration_magnitude is None):
            raise ScenarioError(f"{label}: give exactly one of acceleration (vector) and "
                                "acceleration_magnitude (scalar along the admissible direction)")
        acceleration = (self.acceleration_magnitude if self.acceleration is None
                        else tuple(self.acceleration))
        return Crossing(point=tuple(self.point), time=self.time, half_window=self.half_window,
                        velocity=tuple(self.velocity), acceleration=acceleration)


@dataclass
class LegConfig:
    start: list[float] = field(default_factory=lambda: [0.0, 0.15])
    end: list[float] = field(default_factory=lambda: [0.0, 0.02])
    duration: float = 0.7
    crossing: CrossingConfig | None = None


def _paper_leg_configs() -> list[LegConfig]:
    configs = []
    for leg in paper_legs():
        c = leg.crossing
        configs.append(LegConfig(
            start=list(leg.start), end=list(leg.end), duration=leg.duration,
            crossing=CrossingConfig(point=list(c.point), time=c.time, half_window=c.half_window,
                                    velocity=list(c.velocity),
                                    acceleration=list(c.acceleration))))
    return configs


@dataclass
class TrajectoryConfig:
    legs: list[LegConfig] = field(default_factory=_paper_leg_configs)
    criterion_tolerance_deg: float = 1.0
    locus_tolerance: float = 1e-3
    type1_margin: float = 0.05


@dataclass
class ModelScaleConfig:
    """Multiplicative errors of the controller's model: ``Z`` per joint, ``m``, friction;
    ``link_mass`` on the links' masses and distal inertias, ``center_of_mass`` on their
    centre-of-mass distances (:meth:`FiveBar.with_model_scale`)."""

    inertia: list[float] = field(default_factory=lambda: [1.0, 1.0])
    mass: float = 1.0
    friction: float = 1.0
    link_mass: float = 1.0
    center_of_mass: float = 1.0


@dataclass
class ControllerConfig:
    """``kind``: robust | classical | pd. Gains of eq. (55): ``Kp = ω²``, ``Kd = 2ζω``.
    ``epsilon``/``epsilon_s``: thresholds of eqs. (39)/(52), in (0, 0.5). ``period`` [s]:
    0 = continuous time (analysis). ``torque_limit`` [N·m] saturates the output (none by
    default). ``friction_smoothing_velocity`` [rad/s] of the feed-forward friction (None =
    the robot's). ``model``: full (the robot's own model) | lumped (the paper's simplified
    model of it, :meth:`FiveBar.lumped_model`: distal masses at the tip, no gravity)."""

    kind: str = "robust"
    natural_frequency: float = 30.0
    damping_ratio: float = 1.0
    epsilon: float = 0.1
    epsilon_s: float = 0.1
    period: float = 0.001
    model_scale: ModelScaleConfig = field(default_factory=ModelScaleConfig)
    torque_limit: float | None = None
    friction_smoothing_velocity: float | None = None
    model: str = "full"


@dataclass
class SensorConfig:
    """Encoders: ``encoder_counts_per_revolution`` (0 = ideal) quantizes ``q``; with
    quantization the velocity is the backward difference of quantized angles over one
    control period; ``delay_samples`` control periods of transport delay."""

    encoder_counts_per_revolution: int = 0
    delay_samples: int = 0


@dataclass
class EstimatorConfig:
    """The forward-geometry estimator (:class:`blocks.state_estimator.FiveBarStateEstimator`):
    ``kernel_velocity`` desired | held: where the velocity component along ``ker A`` comes
    from near the locus; ``ambiguity_distance`` [m]: branch solutions closer than this do
    not re-anchor the prediction (at most ``max_anchor_age`` [s])."""

    kernel_velocity: str = "desired"
    ambiguity_distance: float = 0.002
    max_anchor_age: float = 0.05


@dataclass
class SimulationConfig:
    """``duration`` [s]; ``plant``: analytic (end-effector coordinates) or multibody;
    integrator and its target accuracy; divergence guards stop the run (log kept)."""

    duration: float = 1.6
    plant: str = "analytic"
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-5
    max_step: float = 1e-3
    max_joint_error_rad: float = 1.0
    max_torque_Nm: float = 1e3
    type1_margin: float = 0.01


@dataclass
class Scenario:
    """One five-bar simulation. ``mechanism`` names the schema (other mechanisms, such as
    the slotted five-bar of the LPJTS case, have schemas of their own)."""

    name: str = "paper"
    mechanism: str = "five_bar"
    robot: RobotConfig = field(default_factory=RobotConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    # ------------------------------------------------------------- derived objects
    def five_bar(self) -> FiveBar:
        try:
            return self.robot.to_five_bar()
        except ValueError as error:
            raise ScenarioError(f"robot: {error}") from None

    def controller_model(self, robot: FiveBar | None = None) -> FiveBar:
        """The controller's model: ``robot`` (default the scenario's) scaled by
        ``controller.model_scale``."""
        scale = self.controller.model_scale
        robot = robot or self.five_bar()
        if self.controller.model == "lumped":
            robot = robot.lumped_model()
        return robot.with_model_scale(inertia=scale.inertia, mass=scale.mass,
                                      friction=scale.friction, link_mass=scale.link_mass,
                                      center_of_mass=scale.center_of_mass)

    def control_law(self, robot: FiveBar | None = None) -> ControlLaw:
        c = self.controller
        return ControlLaw(model=self.controller_model(robot), kind=c.kind,
                          gains=JointGains.from_natural_frequency(c.natural_frequency,
                                                                  c.damping_ratio),
                          epsilon=c.epsilon, epsilon_s=c.epsilon_s,
                          friction_smoothing_velocity=c.friction_smoothing_velocity)

    def plan(self) -> CrossingTrajectory:
        legs = []
        for index, leg in enumerate(self.trajectory.legs):
            crossing = (None if leg.crossing is None
                        else leg.crossing.to_crossing(f"trajectory.legs[{index}].crossing"))
            legs.append(Leg(start=tuple(leg.start), end=tuple(leg.end), duration=leg.duration,
                            crossing=crossing))
        t = self.trajectory
        try:
            return CrossingTrajectory(self.five_bar(), legs,
                                      criterion_tolerance_deg=t.criterion_tolerance_deg,
                                      locus_tolerance=t.locus_tolerance,
                                      type1_margin=t.type1_margin)
        except ValueError as error:
            raise ScenarioError(f"trajectory: {error}") from None

    def validate(self) -> CrossingTrajectory:
        """Check every value, then plan; returns the planned trajectory."""
        c, s, sim = self.controller, self.sensors, self.simulation
        if self.mechanism != "five_bar":
            raise ScenarioError(f"mechanism = {self.mechanism!r}: this schema is the five-bar's")
        if c.kind not in CONTROLLER_KINDS:
            raise ScenarioError(f"controller.kind = {c.kind!r} is not one of {CONTROLLER_KINDS}")
        for name in ("epsilon", "epsilon_s"):
            try:
                check_threshold(f"controller.{name}", getattr(c, name))
            except ValueError as error:
                raise ScenarioError(str(error)) from None
        check_controller_config(c, extra_scales=("link_mass", "center_of_mass"))
        if c.model not in CONTROLLER_MODELS:
            raise ScenarioError(f"controller.model = {c.model!r} is not one of "
                                f"{CONTROLLER_MODELS}")
        if s.encoder_counts_per_revolution < 0:
            raise ScenarioError(f"sensors.encoder_counts_per_revolution = "
                                f"{s.encoder_counts_per_revolution} must be ≥ 0 (0 = ideal)")
        if s.delay_samples < 0:
            raise ScenarioError(f"sensors.delay_samples = {s.delay_samples} must be ≥ 0")
        if c.period == 0.0 and (s.delay_samples > 0 or s.encoder_counts_per_revolution > 0):
            raise ScenarioError("sensors: quantization and delay need a sampled controller "
                                "(controller.period > 0)")
        e = self.estimator
        if e.kernel_velocity not in KERNEL_VELOCITY_SOURCES:
            raise ScenarioError(f"estimator.kernel_velocity = {e.kernel_velocity!r} is not one "
                                f"of {KERNEL_VELOCITY_SOURCES}")
        if not (math.isfinite(e.ambiguity_distance) and e.ambiguity_distance >= 0.0):
            raise ScenarioError(f"estimator.ambiguity_distance = {e.ambiguity_distance} must be "
                                "≥ 0 m")
        check_positive("estimator.max_anchor_age", e.max_anchor_age, "s")
        check_positive("simulation.duration", sim.duration, "s")
        check_positive("simulation.accuracy", sim.accuracy, "")
        check_positive("simulation.max_step", sim.max_step, "s")
        check_positive("simulation.max_joint_error_rad", sim.max_joint_error_rad, "rad")
        check_positive("simulation.max_torque_Nm", sim.max_torque_Nm, "N·m")
        if sim.plant not in PLANT_KINDS:
            raise ScenarioError(f"simulation.plant = {sim.plant!r} is not one of {PLANT_KINDS}")
        if sim.integrator not in INTEGRATORS:
            raise ScenarioError(f"simulation.integrator = {sim.integrator!r} is not one of "
                                f"{INTEGRATORS}")
        self.five_bar()
        try:
            self.control_law()
        except ValueError as error:
            raise ScenarioError(f"controller: {error}") from None
        return self.plan()

    # ------------------------------------------------------------- YAML
    def to_yaml(self) -> str:
        return yaml_dump_typed(self)


def check_controller_config(c, extra_scales: tuple[str, ...] = ()):
    """The checks every mechanism's controller section shares: gains, period, torque limit,
    friction smoothing, and the positive model scales (``inertia``, ``mass``, ``friction``
    and the ``extra_scales`` fields of ``c.model_scale``)."""
    check_positive("controller.natural_frequency", c.natural_frequency, "rad/s")
    check_positive("controller.damping_ratio", c.damping_ratio, "")
    if not (math.isfinite(c.period) and c.period >= 0.0):
        raise ScenarioError(f"controller.period = {c.period} must be ≥ 0 s (0 = continuous)")
    if c.torque_limit is not None:
        check_positive("controller.torque_limit", c.torque_limit, "N·m")
    if c.friction_smoothing_velocity is not None and not c.friction_smoothing_velocity >= 0:
        raise ScenarioError("controller.friction_smoothing_velocity = "
                            f"{c.friction_smoothing_velocity} must be ≥ 0 rad/s")
    scale = c.model_scale
    if len(scale.inertia) != 2:
        raise ScenarioError(f"controller.model_scale.inertia needs 2 entries, got "
                            f"{scale.inertia}")
    for name, value in (("inertia[0]", scale.inertia[0]), ("inertia[1]", scale.inertia[1]),
                        ("mass", scale.mass), ("friction", scale.friction),
                        *((field_name, getattr(scale, field_name)) for field_name in extra_scales)):
        check_positive(f"controller.model_scale.{name}", value, "")


def load_scenario(filename: str | Path | None = None, *, data: str | None = None) -> Scenario:
    """Load a scenario from a YAML file (or text); with neither, the paper's scenario.

    Keys absent from the file keep the paper's values; unknown keys are refused.
    Raises :class:`ScenarioError` naming the file and the problem.
    """
    return load_typed_yaml(Scenario, filename if filename is not None or data is not None
                           else PAPER_SCENARIO, data=data)


def load_typed_yaml(schema, filename: str | Path | None = None, *, data: str | None = None):
    """``yaml_load_typed`` of a file or text into ``schema`` (a scenario dataclass), every
    loading error turned into a :class:`ScenarioError` naming the file."""
    source = str(filename) if filename is not None else "<text>"
    try:
        if filename is not None:
            if not Path(filename).is_file():
                raise ScenarioError(f"scenario file {source} does not exist")
            return yaml_load_typed(schema=schema, filename=str(filename))
        return yaml_load_typed(schema=schema, data=data)
    except ScenarioError:
        raise
    except (RuntimeError, ValueError, TypeError) as error:
        raise ScenarioError(f"{source}: {error}") from None


def check_positive(name: str, value, unit: str):
    try:
        ok = math.isfinite(float(value)) and float(value) > 0.0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        suffix = f" [{unit}]" if unit else ""
        raise ScenarioError(f"{name} = {value!r} must be positive{suffix}")
