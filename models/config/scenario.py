"""The five-bar's scenario schema: what one simulation of the paper's robot is made of.

Dataclasses read from YAML by :mod:`models.config.loading` (unknown keys and wrong types
are refused, naming the key), as Drake's ``examples/hardware_sim`` schemas. Every field
has the paper's value as default, so ``Scenario()`` is the paper's experiment and a YAML
file only states what differs. The shipped default is ``models/scenarios/paper.yaml``.
The controller, sensor and simulation sections extend the shared ones of
:mod:`models.config.sections`.

:meth:`Scenario.validate` checks every value (the message names the key, the value and
the limit), plans the trajectory and returns the frozen
:class:`~models.config.sections.ScenarioSetup`, before anything is simulated.
"""


import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from models.config.loading import parse_yaml_mapping, read_yaml_mapping, typed_from_data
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
    check_nonnegative,
    check_positive,
    check_range,
    check_vector,
    planned,
)
from models.control.computed_torque import CONTROLLER_KINDS as LAW_KINDS
from models.control.computed_torque import ControlLaw, JointGains
from models.control.tracking import ModelUncertainty, TrackingControlLaw, tracking_lags
from models.control.tvlqr import (
    DEFAULT_HOLD_HORIZON,
    DEFAULT_INPUT_WEIGHTS,
    DEFAULT_STATE_WEIGHTS,
    SOLVERS,
    LqrWeights,
)
from models.estimation.crossing_validation import KINEMATIC_CUES, SUPERVISOR_REACTIONS
from models.estimation.forward_geometry import KERNEL_VELOCITY_SOURCES
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import Crossing, CrossingTrajectory, Leg, paper_legs

MECHANISM = "five_bar"
SCENARIO_DIRECTORY = Path(__file__).resolve().parents[1] / "scenarios"
PAPER_SCENARIO = SCENARIO_DIRECTORY / "paper.yaml"
PLANT_KINDS = ("analytic", "multibody")
#: ``controller.kind`` values: the computed-torque laws and the time-varying LQR.
CONTROLLER_KINDS = (*LAW_KINDS, "tvlqr")
#: Longest leg a scenario may plan [s] (the planner samples each leg finely).
MAX_LEG_DURATION = 600.0
MAX_LEGS = 100
CONTROLLER_MODELS = ("full", "lumped")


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
        """The robot, every entry checked (shape and finiteness here, physics in
        :class:`FiveBar`)."""
        if not isinstance(self.base_joints, list) or len(self.base_joints) != 2:
            raise ScenarioError(f"robot.base_joints = {self.base_joints!r} must be two "
                                "points [[x, y], [x, y]] [m]")
        for index, point in enumerate(self.base_joints):
            check_vector(f"robot.base_joints[{index}]", point, 2, "m")
        for name in ("proximal_lengths", "distal_lengths", "proximal_inertias",
                     "coulomb_friction", "friction_offsets", "proximal_masses",
                     "proximal_com_distances", "distal_masses", "distal_com_distances",
                     "distal_inertias", "gravity", "viscous_friction"):
            check_vector(f"robot.{name}", getattr(self, name), 2)
        if self.torque_limit is not None:
            check_positive("robot.torque_limit", self.torque_limit, "N·m")
        if not isinstance(self.working_mode, list) or len(self.working_mode) != 2 \
                or any(w not in (1, -1) for w in self.working_mode):
            raise ScenarioError(f"robot.working_mode = {self.working_mode!r} must be two "
                                "signs, each +1 or -1")
        check_positive("robot.end_effector_mass", self.end_effector_mass, "kg")
        check_nonnegative("robot.friction_smoothing_velocity",
                          self.friction_smoothing_velocity, "rad/s")
        try:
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
        except ValueError as error:
            raise ScenarioError(f"robot: {error}") from None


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
        check_vector(f"{label}.point", self.point, 2, "m")
        check_vector(f"{label}.velocity", self.velocity, 2, "m/s")
        check_positive(f"{label}.half_window", self.half_window, "s")
        if not math.isfinite(self.time):
            raise ScenarioError(f"{label}.time = {self.time} must be finite [s]")
        if (self.acceleration is None) == (self.acceleration_magnitude is None):
            raise ScenarioError(f"{label}: give exactly one of acceleration (vector) and "
                                "acceleration_magnitude (scalar along the admissible direction)")
        if self.acceleration is not None:
            acceleration = tuple(check_vector(f"{label}.acceleration", self.acceleration, 2,
                                              "m/s²"))
        else:
            if not math.isfinite(self.acceleration_magnitude):
                raise ScenarioError(f"{label}.acceleration_magnitude = "
                                    f"{self.acceleration_magnitude} must be finite [m/s²]")
            acceleration = self.acceleration_magnitude
        return Crossing(point=tuple(self.point), time=self.time, half_window=self.half_window,
                        velocity=tuple(self.velocity), acceleration=acceleration)


@dataclass
class LegConfig:
    start: list[float] = field(default_factory=lambda: [0.0, 0.15])
    end: list[float] = field(default_factory=lambda: [0.0, 0.02])
    duration: float = 0.7
    crossing: CrossingConfig | None = None

    def to_leg(self, label: str) -> Leg:
        """The checked :class:`Leg` (``label`` names the leg in messages)."""
        check_vector(f"{label}.start", self.start, 2, "m")
        check_vector(f"{label}.end", self.end, 2, "m")
        check_range(f"{label}.duration", self.duration, 1e-3, MAX_LEG_DURATION, "s")
        crossing = (None if self.crossing is None
                    else self.crossing.to_crossing(f"{label}.crossing"))
        return Leg(start=tuple(self.start), end=tuple(self.end), duration=self.duration,
                   crossing=crossing)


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
    """Legs from rest to rest, one after the other; the planner's tolerances: the
    acceleration's angle from the admissible direction at a crossing
    (``criterion_tolerance_deg``, in (0, 10]), the crossing point's distance from the
    Type 2 locus (``locus_tolerance`` [m], in (0, 5 mm]) and the Type 1 margin of the path
    (``type1_margin``, in [0, 0.5))."""

    legs: list[LegConfig] = field(default_factory=_paper_leg_configs)
    criterion_tolerance_deg: float = 1.0
    locus_tolerance: float = 1e-3
    type1_margin: float = 0.05

    def plan(self, robot: FiveBar) -> CrossingTrajectory:
        """Check the legs and tolerances, then plan (:class:`CrossingTrajectory`)."""
        check_range("trajectory.criterion_tolerance_deg", self.criterion_tolerance_deg,
                    1e-6, 10.0, "deg")
        check_range("trajectory.locus_tolerance", self.locus_tolerance, 1e-9, 5e-3, "m")
        check_range("trajectory.type1_margin", self.type1_margin, 0.0, 0.49)
        if not self.legs:
            raise ScenarioError("trajectory.legs is empty: give at least one leg")
        check_integer("number of trajectory.legs", len(self.legs), 1, MAX_LEGS)
        legs = [leg.to_leg(f"trajectory.legs[{index}]") for index, leg in enumerate(self.legs)]
        try:
            return CrossingTrajectory(robot, legs,
                                      criterion_tolerance_deg=self.criterion_tolerance_deg,
                                      locus_tolerance=self.locus_tolerance,
                                      type1_margin=self.type1_margin)
        except ValueError as error:
            raise ScenarioError(f"trajectory: {error}") from None


@dataclass
class TvlqrConfig:
    """``controller.kind: tvlqr`` (:mod:`models.control.tvlqr`): diagonal LQR weights
    ``state_weights`` of Q on ``[x, y, ẋ, ẏ]`` [1/m², 1/m², s²/m², s²/m²] and
    ``input_weights`` of R on ``τ`` [1/(N·m)²] (defaults: rest poles near the computed
    torque's ω = 30 rad/s); ``solver``: riccati (SciPy) | drake
    (``FiniteHorizonLinearQuadraticRegulator``); ``hold_horizon`` [s]: the horizon when
    the reference is a held position."""

    state_weights: list[float] = field(default_factory=lambda: list(DEFAULT_STATE_WEIGHTS))
    input_weights: list[float] = field(default_factory=lambda: list(DEFAULT_INPUT_WEIGHTS))
    solver: str = "riccati"
    hold_horizon: float = DEFAULT_HOLD_HORIZON

    def check(self):
        try:
            LqrWeights(state=tuple(self.state_weights), input=tuple(self.input_weights))
        except (TypeError, ValueError) as error:
            raise ScenarioError(f"controller.tvlqr: {error}") from None
        check_choice("controller.tvlqr.solver", self.solver, SOLVERS)
        check_positive("controller.tvlqr.hold_horizon", self.hold_horizon, "s")


@dataclass
class ParameterUncertaintyConfig:
    """Declared bounds of the controller's relative error on its dynamic parameters, each
    in [0, 0.95] (:class:`models.control.tracking.ModelUncertainty`): ``inertia`` on
    ``Z_ii``, ``mass`` on the platform's mass, ``friction`` on the friction torques. They
    bound the adaptation of ``robust_tracking`` and enter the threshold selection
    (``python -m diagrams.thresholds``)."""

    inertia: float = 0.1
    mass: float = 0.1
    friction: float = 0.2

    def to_uncertainty(self) -> ModelUncertainty:
        for name in ("inertia", "mass", "friction"):
            check_range(f"controller.uncertainty.{name}", getattr(self, name), 0.0, 0.95)
        return ModelUncertainty(inertia=self.inertia, mass=self.mass, friction=self.friction)


@dataclass
class UncertaintyConfig(ParameterUncertaintyConfig):
    """The five-bar's declared bounds: the dynamic parameters'
    (:class:`ParameterUncertaintyConfig`) and its calibration's: ``geometry`` [m] on each
    base-joint coordinate and each link length of the controller's model, ``encoder_offset``
    [rad] on each encoder's zero (default 0: exact); the estimator widens its ambiguity
    distance to the branch separation they allow at the locus
    (:func:`models.estimation.forward_geometry.locus_margin_tolerance`)."""

    geometry: float = 0.0
    encoder_offset: float = 0.0

    #: Largest calibration bounds accepted [m], [rad] (errors, not another robot).
    MAX_GEOMETRY = 0.005
    MAX_ENCODER_OFFSET = 0.1

    def to_uncertainty(self) -> ModelUncertainty:
        uncertainty = super().to_uncertainty()
        check_range("controller.uncertainty.geometry", self.geometry, 0.0, self.MAX_GEOMETRY,
                    "m")
        check_range("controller.uncertainty.encoder_offset", self.encoder_offset, 0.0,
                    self.MAX_ENCODER_OFFSET, "rad")
        return uncertainty


@dataclass
class TrackingConfig:
    """``controller.kind: robust_tracking`` (:mod:`models.control.tracking`):
    ``adaptation_gain`` γ [1/(N·m·rad)] of the model-correction law (0: share projection
    and delay prediction only); ``error_filter`` λ [1/s] of ``s = ė + λ e`` (null: ωn;
    must be below ``Kd = 2ζωn``); ``predict_delay``: bring the encoder sample to the
    present over the sensors' known delay."""

    adaptation_gain: float = 20.0
    error_filter: float | None = None
    predict_delay: bool = True

    def check(self):
        check_nonnegative("controller.tracking.adaptation_gain", self.adaptation_gain,
                          "1/(N·m·rad)")
        if self.error_filter is not None:
            check_positive("controller.tracking.error_filter", self.error_filter, "1/s")


@dataclass
class FiveBarModelScaleConfig(ModelScaleConfig):
    """Multiplicative errors of the controller's model
    (:class:`~models.config.sections.ModelScaleConfig`) and, for a robot with massive
    links, ``link_mass`` on the links' masses and distal inertias and ``center_of_mass``
    on their centre-of-mass distances (:meth:`FiveBar.with_model_scale`)."""

    link_mass: float = 1.0
    center_of_mass: float = 1.0


@dataclass
class ControllerConfig(ControllerSection):
    """The five-bar's controller (:class:`models.config.sections.ControllerSection`):
    ``kind`` robust | robust_tracking (its options in ``tracking``, its bounds in
    ``uncertainty``) | classical | pd | tvlqr (the peer method, its weights in ``tvlqr``);
    ``epsilon``/``epsilon_s``: thresholds of eqs. (39)/(52), in (0, 0.5); the
    estimator's σ blend uses the same ``epsilon``, and ``tvlqr`` the robust law's for its
    nominal torque. ``model``: full (the robot's own model) | lumped (the paper's
    simplified model of it, :meth:`FiveBar.lumped_model`: distal masses at the tip, no
    gravity). ``model_robot``: the robot the controller, the estimator and the planner
    believe in (its geometry: a calibration), ``model_scale`` applied on top; ``None``
    (default): the simulated ``robot`` itself."""

    model_scale: FiveBarModelScaleConfig = field(default_factory=FiveBarModelScaleConfig)

    epsilon: float = 0.1
    epsilon_s: float = 0.1
    tvlqr: TvlqrConfig = field(default_factory=TvlqrConfig)
    model: str = "full"
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    model_robot: RobotConfig | None = None

    #: The kinds a scenario of this mechanism may name (campaigns check theirs at load).
    KINDS = CONTROLLER_KINDS


@dataclass
class SensorConfig(SensorSection):
    """The five-bar's encoders (:class:`models.config.sections.SensorSection`)."""


@dataclass
class EstimatorConfig:
    """The forward-geometry estimator (:class:`blocks.state_estimator.FiveBarStateEstimator`):
    ``kernel_velocity`` desired | held: where the velocity component along ``ker A`` comes
    from near the locus; ``ambiguity_distance`` [m]: branch solutions closer than this do
    not re-anchor the prediction (at most ``max_anchor_age`` [s]); widened to the branch
    separation the declared calibration bounds ``controller.uncertainty.geometry`` and
    ``encoder_offset`` allow at the locus
    (:func:`diagrams.five_bar_diagram.ambiguity_distance`)."""

    kernel_velocity: str = "desired"
    ambiguity_distance: float = 0.002
    max_anchor_age: float = 0.05


@dataclass
class SupervisorConfig:
    """What the closed loop does when the crossing validator
    (:class:`blocks.crossing_validator.CrossingValidator`, from encoders and the commanded
    torque only) finds that a planned crossing did not happen. ``validation``: put the
    validator in the loop (its records ``crossing_validation`` in ``metrics.json``; off by
    default: it costs about as much per tick as the rest of the loop). ``reaction`` none
    (keep tracking the plan: the loop without a supervisor, exactly) or hold (hold the
    end-effector where it was when the failure was detected, in the actual assembly mode;
    :class:`blocks.crossing_supervisor.CrossingSupervisor`; needs ``validation``).
    ``stop_deceleration`` [rad/s²]: the hold stops the joints from their measured velocity
    with at most this deceleration and brings them back to where they were at the detection
    (eq. 1 of :mod:`models.planning.hold`), then holds them there. ``acceleration_margin``:
    a crossing is declared failed before its window ends as soon as the robot is found in
    the unplanned mode with joints that cannot reach the Type 2 locus in time unless they
    accelerate beyond this factor times the plan's peak joint acceleration (per joint; eq. 8
    of :mod:`models.estimation.crossing_validation`); 0 waits for the window's end.
    ``kinematic_cue``: the validator's continuity cue, ``reckoned`` (the end-effector's
    dynamics on the controller's model integrated through the ambiguous region under the
    commanded torque, eq. 5b of :mod:`models.estimation.crossing_validation`; it may decide
    when the dynamic cue does not disagree), ``ballistic`` (a constant-velocity
    extrapolation within an assumed acceleration bound, eq. 5; never decides alone) or
    ``auto`` (the default: reckoned, unless ``controller.uncertainty`` declares calibration
    bounds, whose forward-geometry error near the locus would silence it: ballistic).
    ``reaction`` replan: hold as above, then, back at rest in a decided mode, attempt the
    failed crossing again from there, with the plan's legs after it, ``retry_time_scale``
    (in [1, 10]) times slower, at most ``max_retries`` (0-5) times
    (:class:`blocks.crossing_supervisor.CrossingSupervisor`; ``simulation.duration`` must
    leave the slower retry the time it needs). The retries' law, from the first retry
    attempt on (each key null: the controller's value; only with ``reaction: replan`` and a
    ``robust`` or ``robust_tracking`` controller): ``retry_epsilon``, ``retry_epsilon_s``
    the thresholds ε, ε_s of eqs. (39)/(52), in (0, 0.5) (a crossing that bounced back under
    a low ε, the law's full inverse model close to the locus where the model's error is
    amplified, is retried with the wider blend band); ``retry_natural_frequency`` ω [rad/s]
    of the gains (``Kp = ω²``, ``Kd = 2ζω``, the controller's ζ): a soft loop that lags
    behind the plan and fails at the locus is retried stiffer."""

    validation: bool = False
    reaction: str = "none"
    stop_deceleration: float = 200.0
    acceleration_margin: float = 2.0
    kinematic_cue: str = "auto"
    retry_time_scale: float = 2.0
    max_retries: int = 1
    retry_epsilon: float | None = None
    retry_epsilon_s: float | None = None
    retry_natural_frequency: float | None = None

    #: The controller kinds whose law the ``retry_*`` law keys change.
    RETRY_LAW_KINDS = ("robust", "robust_tracking")
    #: The ``retry_*`` law keys and the controller keys they stand for in the retries.
    RETRY_LAW_KEYS = {"retry_epsilon": "epsilon", "retry_epsilon_s": "epsilon_s",
                      "retry_natural_frequency": "natural_frequency"}

    def retry_controller(self, controller):
        """The controller section the retries run (``controller`` with the ``retry_*`` law
        keys that are set), or ``None`` when none is (the retries keep the controller's
        law)."""
        changes = {key: float(getattr(self, name))
                   for name, key in self.RETRY_LAW_KEYS.items() if getattr(self, name) is not None}
        return dataclasses.replace(controller, **changes) if changes else None

    def check_retry_law(self, controller_kind: str):
        for name in self.RETRY_LAW_KEYS:
            value = getattr(self, name)
            if value is None:
                continue
            if name == "retry_natural_frequency":
                check_range(f"supervisor.{name}", value, 1e-3,
                            ControllerConfig.MAX_NATURAL_FREQUENCY, "rad/s")
            else:
                check_blend_threshold(f"supervisor.{name}", value)
            if self.reaction != "replan":
                raise ScenarioError(f"supervisor.{name} = {value} applies to supervisor."
                                    f"reaction = 'replan' only (got {self.reaction!r}); "
                                    "remove the key")
            if controller_kind not in self.RETRY_LAW_KINDS:
                raise ScenarioError(f"supervisor.{name} = {value} needs a controller of the "
                                    f"kinds {self.RETRY_LAW_KINDS}, got controller.kind = "
                                    f"{controller_kind!r}")


@dataclass
class SimulationConfig(SimulationSection):
    """The five-bar's simulation (:class:`models.config.sections.SimulationSection`) and
    its plant: ``plant`` analytic (end-effector coordinates, :class:`FiveBarPlant`) or
    multibody (Drake's MultibodyPlant from SDF). Keys of one plant only, refused for the
    other: ``type1_margin`` (analytic: stop when ``min |B_ii| / (l1 l2)`` falls below it;
    default 0.01) and ``multibody_time_step`` [s] (multibody: the discrete plant's step;
    default 1 ms)."""

    plant: str = "analytic"
    type1_margin: float | None = None
    multibody_time_step: float | None = None

    DEFAULT_TYPE1_MARGIN = 0.01
    DEFAULT_MULTIBODY_TIME_STEP = 1e-3

    def check(self):
        super().check()
        check_choice("simulation.plant", self.plant, PLANT_KINDS)
        if self.plant == "multibody" and self.type1_margin is not None:
            raise ScenarioError(f"simulation.type1_margin = {self.type1_margin} does not "
                                "apply to simulation.plant = 'multibody' (the multibody "
                                "plant has no Type 1 guard); remove the key")
        if self.plant == "analytic" and self.multibody_time_step is not None:
            raise ScenarioError(f"simulation.multibody_time_step = "
                                f"{self.multibody_time_step} applies to simulation.plant = "
                                "'multibody' only; remove the key")
        if self.type1_margin is not None:
            check_range("simulation.type1_margin", self.type1_margin, 0.0, 0.5)
        if self.multibody_time_step is not None:
            check_range("simulation.multibody_time_step", self.multibody_time_step, 1e-5,
                        0.01, "s")

    def plant_type1_margin(self) -> float:
        return self.DEFAULT_TYPE1_MARGIN if self.type1_margin is None else self.type1_margin

    def plant_time_step(self) -> float:
        return (self.DEFAULT_MULTIBODY_TIME_STEP if self.multibody_time_step is None
                else self.multibody_time_step)


@dataclass
class Scenario:
    """One five-bar simulation. ``mechanism`` names the schema (other mechanisms, such as
    the slotted five-bar of the LPJTS case, have schemas of their own)."""

    name: str = "paper"
    mechanism: str = MECHANISM
    robot: RobotConfig = field(default_factory=RobotConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    visualization: VisualizationSection = field(default_factory=VisualizationSection)

    # ------------------------------------------------------------- validation
    def check(self):
        """Check every value that needs no planning (the message names the key, the value
        and the limit)."""
        c = self.controller
        check_choice("mechanism", self.mechanism, (MECHANISM,))
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name = {self.name!r} must be a non-empty string")
        c.check(CONTROLLER_KINDS)
        for name in ("epsilon", "epsilon_s"):
            check_blend_threshold(f"controller.{name}", getattr(c, name))
        c.tvlqr.check()
        c.tracking.check()
        c.uncertainty.to_uncertainty()
        check_choice("controller.model", c.model, CONTROLLER_MODELS)
        self.sensors.check(c.period)
        e = self.estimator
        check_choice("estimator.kernel_velocity", e.kernel_velocity, KERNEL_VELOCITY_SOURCES)
        check_nonnegative("estimator.ambiguity_distance", e.ambiguity_distance, "m")
        check_positive("estimator.max_anchor_age", e.max_anchor_age, "s")
        check_choice("supervisor.reaction", self.supervisor.reaction, SUPERVISOR_REACTIONS)
        check_range("supervisor.stop_deceleration", self.supervisor.stop_deceleration, 1.0,
                    1e4, "rad/s^2")
        check_range("supervisor.acceleration_margin", self.supervisor.acceleration_margin,
                    0.0, 100.0)
        check_choice("supervisor.kinematic_cue", self.supervisor.kinematic_cue, KINEMATIC_CUES)
        check_range("supervisor.retry_time_scale", self.supervisor.retry_time_scale, 1.0, 10.0)
        check_integer("supervisor.max_retries", self.supervisor.max_retries, 0, 5)
        self.supervisor.check_retry_law(c.kind)
        if self.supervisor.reaction != "none" and not self.supervisor.validation:
            raise ScenarioError(f"supervisor.reaction = {self.supervisor.reaction!r} needs "
                                "supervisor.validation = true (it acts on the validator)")
        if self.supervisor.validation and c.period == 0.0:
            raise ScenarioError("supervisor.validation = true needs a sampled controller "
                                "(controller.period > 0): the crossing validator samples")
        self.simulation.check()
        self.simulation.check_cost(c.period)

    def validate(self, *, plans: dict | None = None) -> ScenarioSetup:
        """Check every value, then build the robot, the controller's model and law and
        plan the trajectory, once; returns the frozen :class:`ScenarioSetup`. Raises
        :class:`ScenarioError` naming the key, the value and the limit. ``plans``: a memo
        (:func:`models.config.sections.planned`) reused when the robot and trajectory
        sections are those of an earlier call (campaign workers pass one)."""
        self.check()
        model_robot = self.controller.model_robot
        believed = self.robot if model_robot is None else model_robot
        key = (MECHANISM, repr(believed), repr(self.trajectory))
        nominal, plan = planned(plans, key, lambda: self._plan(model_robot is not None))
        robot = nominal if model_robot is None else self.robot.to_five_bar()
        return self.setup_for(robot, plan, nominal=nominal)

    def _plan(self, calibrated: bool):
        """The robot the controller believes in (``controller.model_robot`` when
        ``calibrated``, else the simulated one) and the trajectory planned on it."""
        if not calibrated:
            robot = self.robot.to_five_bar()
            return robot, self.trajectory.plan(robot)
        try:
            nominal = self.controller.model_robot.to_five_bar()
        except ScenarioError as error:
            raise ScenarioError(f"controller.model_robot: {error}") from None
        return nominal, self.trajectory.plan(nominal)

    def setup_for(self, robot: FiveBar, trajectory, *,
                  nominal: FiveBar | None = None) -> ScenarioSetup:
        """The setup of this checked scenario for ``robot`` and ``trajectory`` (analysis
        uses it for a frictionless robot held at a point,
        :class:`models.planning.trajectory.HoldPosition`): the controller's model is
        ``nominal`` (default ``robot``; with ``controller.model: lumped`` its simplified
        model) scaled by ``controller.model_scale``, the law this section's (for ``tvlqr``,
        the robust law: it gives the TVLQR's nominal torque)."""
        c = self.controller
        scale = c.model_scale
        believed = robot if nominal is None else nominal
        if c.model == "lumped":
            believed = believed.lumped_model()
        model = believed.with_model_scale(inertia=scale.inertia, mass=scale.mass,
                                          friction=scale.friction, link_mass=scale.link_mass,
                                          center_of_mass=scale.center_of_mass)
        law = self._law(c, model, "controller")
        retry = self.supervisor.retry_controller(c)
        return ScenarioSetup.of(
            self, robot=robot, controller_model=model, law=law, trajectory=trajectory,
            retry_law=None if retry is None else self._law(retry, model,
                                                           "supervisor (the retries' law)"))

    def _law(self, c: ControllerConfig, model: FiveBar, label: str) -> ControlLaw:
        """The law of controller section ``c`` on ``model`` (``label`` names the section
        in messages)."""
        try:
            common = dict(model=model,
                          gains=JointGains.from_natural_frequency(c.natural_frequency,
                                                                  c.damping_ratio),
                          epsilon=c.epsilon, epsilon_s=c.epsilon_s,
                          friction_smoothing_velocity=c.friction_smoothing_velocity)
            if c.kind == "robust_tracking":
                lags = (tracking_lags(period=c.period,
                                      delay_samples=self.sensors.delay_samples,
                                      quantized=self.sensors.quantized())
                        if c.tracking.predict_delay else (0.0, 0.0))
                return TrackingControlLaw(**common, adaptation_gain=c.tracking.adaptation_gain,
                                          error_filter=c.tracking.error_filter,
                                          uncertainty=c.uncertainty.to_uncertainty(),
                                          position_lag=lags[0], velocity_lag=lags[1])
            return ControlLaw(**common, kind="robust" if c.kind == "tvlqr" else c.kind)
        except ValueError as error:
            raise ScenarioError(f"{label}: {error}") from None

    # ------------------------------------------------------------- YAML
    def to_yaml(self) -> str:
        return yaml_dump_typed(self)


def load_scenario(filename: str | Path | None = None, *, data: str | None = None) -> Scenario:
    """Load a five-bar scenario from a YAML file (or text); with neither, the paper's
    scenario. Keys absent from the file keep the paper's values; unknown keys are
    refused. Raises :class:`ScenarioError` naming the file, the key and the problem."""
    if filename is None and data is None:
        filename = PAPER_SCENARIO
    if filename is not None:
        content, source = read_yaml_mapping(filename), str(filename)
    else:
        content, source = parse_yaml_mapping(data), "<text>"
    try:
        return typed_from_data(Scenario, content)
    except ScenarioError as error:
        raise ScenarioError(f"{source}: {error}") from None
