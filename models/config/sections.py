"""The scenario sections every mechanism shares, their checks, and the frozen setup a
validated scenario becomes.

A mechanism's schema (:mod:`models.config.scenario` for the five-bar,
:mod:`models.config.slotted_scenario` for the slotted five-bar) is a dataclass with a
``robot``, a ``trajectory`` of its own, and the sections defined here, extended where the
mechanism has more to say:

- :class:`ControllerSection`: the law's kind, the outer-loop gains of eq. (55)
  (``Kp = ω²``, ``Kd = 2ζω``), the control period, the torque limit, the feed-forward
  friction's smoothing and the controller's model error (:class:`ModelScaleConfig`);
- :class:`SensorSection`: encoder quantization, transport delay and zero offsets;
- :class:`SimulationSection`: duration, Drake's integrator settings (turned into a
  ``pydrake.systems.analysis.SimulatorConfig`` by
  :meth:`SimulationSection.simulator_config`) and the divergence guards.

Each section's ``check`` raises :class:`ScenarioError` naming the key, the value and the
limit. A scenario's ``validate()`` runs every check and plans the trajectory **once**,
returning a :class:`ScenarioSetup`: the immutable bundle (robot, controller's model, law,
plan, and a private copy of the resolved scenario) that builders, metrics, figures,
replays and campaigns consume without calling back into the scenario. ``validate(plans=)``
takes a memo (:func:`planned`) so that a campaign worker plans each robot and trajectory
once.
"""

# No ``from __future__ import annotations``: yaml_dump_typed needs real annotations.
import copy
import math
import os
from dataclasses import dataclass, field
from typing import Any

from pydrake.systems.analysis import SimulatorConfig

from models.config.loading import ConfigError
from models.control.generic import check_threshold

#: A scenario that cannot be simulated; raised before the simulation starts.
ScenarioError = ConfigError

#: Drake integrators a scenario may name (``SimulatorConfig.integration_scheme``).
INTEGRATORS = ("runge_kutta3", "runge_kutta5", "radau3", "implicit_euler")


# ----------------------------------------------------------------------------- checks
def check_positive(name: str, value, unit: str = "") -> float:
    """``value`` as a float, refused unless finite and > 0."""
    if not _finite(value) or not float(value) > 0.0:
        suffix = f" [{unit}]" if unit else ""
        raise ScenarioError(f"{name} = {value!r} must be positive and finite{suffix}")
    return float(value)


def check_nonnegative(name: str, value, unit: str = "", note: str = "") -> float:
    """``value`` as a float, refused unless finite and ≥ 0."""
    if not _finite(value) or not float(value) >= 0.0:
        suffix = f" {unit}" if unit else ""
        raise ScenarioError(f"{name} = {value!r} must be ≥ 0{suffix}{note}")
    return float(value)


def check_range(name: str, value, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float, refused unless finite and in ``[low, high]``."""
    if not _finite(value) or not low <= float(value) <= high:
        suffix = f" {unit}" if unit else ""
        raise ScenarioError(f"{name} = {value!r} must be in [{low}, {high}]{suffix}")
    return float(value)


def check_integer(name: str, value, low: int, high: int) -> int:
    """``value`` refused unless an integer in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f"{name} = {value!r} must be an integer in [{low}, {high}]")
    return value


def check_choice(name: str, value, choices) -> str:
    if value not in choices:
        raise ScenarioError(f"{name} = {value!r} is not one of {tuple(choices)}")
    return value


def check_vector(name: str, value, size: int, unit: str = "") -> list[float]:
    """``value`` refused unless a list of ``size`` finite numbers."""
    if not isinstance(value, list | tuple) or len(value) != size \
            or not all(_finite(v) for v in value):
        suffix = f" [{unit}]" if unit else ""
        raise ScenarioError(f"{name} = {value!r} must be a list of {size} finite "
                            f"numbers{suffix}")
    return [float(v) for v in value]


def check_blend_threshold(name: str, value) -> float:
    """A threshold of the proximity blend (eqs. 39, 52), in (0, 0.5)."""
    try:
        return check_threshold(name, value)
    except (TypeError, ValueError) as error:
        raise ScenarioError(str(error)) from None


def _finite(value) -> bool:
    try:
        return not isinstance(value, bool) and math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def available_memory_bytes() -> float:
    """Physical memory available now [bytes] (the total when the system does not say)."""
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        pages = -1
    if pages <= 0:
        try:
            pages = os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            return math.inf
    return float(pages) * os.sysconf("SC_PAGE_SIZE")


# ----------------------------------------------------------------------------- sections
@dataclass
class ModelScaleConfig:
    """Multiplicative errors of the controller's model: the proximal inertias ``Z`` per
    joint, the end-effector mass ``m``, the friction torques."""

    inertia: list[float] = field(default_factory=lambda: [1.0, 1.0])
    mass: float = 1.0
    friction: float = 1.0

    def check(self, prefix: str = "controller.model_scale"):
        check_vector(f"{prefix}.inertia", self.inertia, 2)
        for index, value in enumerate(self.inertia):
            check_positive(f"{prefix}.inertia[{index}]", value)
        for name, value in self.scales().items():
            check_positive(f"{prefix}.{name}", value)

    def scales(self) -> dict:
        """The scalar scales by name (every field but ``inertia``)."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__
                if name != "inertia"}


@dataclass
class ControllerSection:
    """``kind``: the law (each mechanism lists its own). Gains of eq. (55): ``Kp = ω²``,
    ``Kd = 2ζω`` (``natural_frequency`` [rad/s], ``damping_ratio``). ``period`` [s]: 0 =
    continuous time (analysis). ``torque_limit`` [N·m] saturates the output (none by
    default; the unsaturated demand is logged). ``friction_smoothing_velocity`` [rad/s] of
    the feed-forward friction (None = the robot's). ``model_scale``: the controller's
    model error."""

    kind: str = "robust"
    natural_frequency: float = 30.0
    damping_ratio: float = 1.0
    period: float = 0.001
    model_scale: ModelScaleConfig = field(default_factory=ModelScaleConfig)
    torque_limit: float | None = None
    friction_smoothing_velocity: float | None = None

    #: Bounds a demanding user will not need to exceed: a period below 10 µs is a run of
    #: 10⁵ Python ticks per simulated second.
    MIN_PERIOD = 1e-5
    MAX_NATURAL_FREQUENCY = 1e4

    def check(self, kinds):
        check_choice("controller.kind", self.kind, kinds)
        check_positive("controller.natural_frequency", self.natural_frequency, "rad/s")
        if self.natural_frequency > self.MAX_NATURAL_FREQUENCY:
            raise ScenarioError(f"controller.natural_frequency = {self.natural_frequency} "
                                f"must be ≤ {self.MAX_NATURAL_FREQUENCY:g} rad/s")
        check_positive("controller.damping_ratio", self.damping_ratio)
        check_nonnegative("controller.period", self.period, "s", " (0 = continuous)")
        if 0.0 < self.period < self.MIN_PERIOD:
            raise ScenarioError(f"controller.period = {self.period} s is below the "
                                f"smallest supported period {self.MIN_PERIOD:g} s")
        if self.torque_limit is not None:
            check_positive("controller.torque_limit", self.torque_limit, "N·m")
        if self.friction_smoothing_velocity is not None:
            check_nonnegative("controller.friction_smoothing_velocity",
                              self.friction_smoothing_velocity, "rad/s")
        self.model_scale.check()


@dataclass
class SensorSection:
    """Encoders: ``encoder_counts_per_revolution`` (0 = ideal) quantizes ``q``; with
    quantization the velocity is the backward difference of quantized angles over one
    control period; ``delay_samples`` control periods of transport delay;
    ``encoder_offsets`` [rad]: a constant error of each active encoder's zero (its
    calibration), added to the true angle before quantization (default 0: exact)."""

    encoder_counts_per_revolution: int = 0
    delay_samples: int = 0
    encoder_offsets: list[float] = field(default_factory=lambda: [0.0, 0.0])

    MAX_COUNTS = 1 << 40
    MAX_DELAY_SAMPLES = 1000
    #: Largest encoder offset accepted [rad] (a calibration error, not a mounting flip).
    MAX_ENCODER_OFFSET = 0.1

    def check(self, period: float):
        check_integer("sensors.encoder_counts_per_revolution",
                      self.encoder_counts_per_revolution, 0, self.MAX_COUNTS)
        check_integer("sensors.delay_samples", self.delay_samples, 0, self.MAX_DELAY_SAMPLES)
        check_vector("sensors.encoder_offsets", self.encoder_offsets, 2, "rad")
        for index, offset in enumerate(self.encoder_offsets):
            check_range(f"sensors.encoder_offsets[{index}]", offset,
                        -self.MAX_ENCODER_OFFSET, self.MAX_ENCODER_OFFSET, "rad")
        if period == 0.0 and (self.delay_samples > 0 or self.quantized()):
            raise ScenarioError("sensors: quantization and delay need a sampled controller "
                                "(controller.period > 0)")

    def quantized(self) -> bool:
        return self.encoder_counts_per_revolution > 0


@dataclass
class SimulationSection:
    """``duration`` [s]; Drake's integrator (``integrator``, one of :data:`INTEGRATORS`),
    its target ``accuracy`` and ``max_step`` [s] (see :meth:`simulator_config`);
    ``fixed_step``: integrate without error control at steps of one control period
    instead (opt-in, see :meth:`simulator_config`); divergence guards that stop the run
    with its log kept: ``max_joint_error_rad``, ``max_torque_Nm``; ``max_steps``: the
    budget of integrator steps a run may need (see :meth:`check_cost`; default 2,000,000,
    about 7 minutes at the paper run's speed).

    ``max_step`` defaults to 2 ms, *above* the default 1 ms control period, on purpose:
    the control events already end a step at every period, and a step limit equal to the
    period makes the integrator aim at ``t + period``, which time round-off puts one ULP
    short of the event once ``t`` is large enough (after ``t ≈ 1 s`` at 1 kHz); the gap is
    then a step of its own (the paper run took about 290 steps of 2e-16 s, 15 % of its
    derivative evaluations). Every shipped scenario gives the same metrics either way
    (joint angles within 2e-14 rad)."""

    duration: float = 1.6
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-5
    max_step: float = 2e-3
    fixed_step: bool = False
    max_joint_error_rad: float = 1.0
    max_torque_Nm: float = 1e3
    max_steps: int = 2_000_000

    MIN_MAX_STEP = 1e-6
    #: Bytes one logged sample costs (about 45 float columns, logged, copied and written).
    LOG_BYTES_PER_SAMPLE = 45 * 8 * 4
    #: Integrator steps per second of wall time measured on the paper's run (order of
    #: magnitude; only used to say how long a refused run would have taken).
    STEPS_PER_WALL_SECOND = 5000.0

    def check(self):
        check_positive("simulation.duration", self.duration, "s")
        check_choice("simulation.integrator", self.integrator, INTEGRATORS)
        check_range("simulation.accuracy", self.accuracy, 1e-12, 1.0)
        check_positive("simulation.max_step", self.max_step, "s")
        if self.max_step < self.MIN_MAX_STEP:
            raise ScenarioError(f"simulation.max_step = {self.max_step} s is below the "
                                f"smallest supported step {self.MIN_MAX_STEP:g} s")
        check_positive("simulation.max_joint_error_rad", self.max_joint_error_rad, "rad")
        check_positive("simulation.max_torque_Nm", self.max_torque_Nm, "N·m")
        check_integer("simulation.max_steps", self.max_steps, 1, 10**12)
        if not isinstance(self.fixed_step, bool):
            raise ScenarioError(f"simulation.fixed_step = {self.fixed_step!r} must be true or "
                                "false")

    def check_cost(self, period: float):
        """Refuse, before anything runs, a run whose cost exceeds the step budget
        ``max_steps`` (at least ``duration / min(max_step, period)`` integrator steps) or
        whose log cannot fit in half of this machine's available memory; refuse
        ``fixed_step`` without a sampled controller (its step is the control period)."""
        if self.fixed_step and not period > 0.0:
            raise ScenarioError("simulation.fixed_step = true needs a sampled controller "
                                "(controller.period > 0): the step is the control period")
        step = min(self.max_step, period) if period > 0.0 else self.max_step
        steps = self.duration / step
        if steps > self.max_steps:
            hours = steps / self.STEPS_PER_WALL_SECOND / 3600.0
            raise ScenarioError(
                f"simulation.duration = {self.duration:g} s at a step of {step:g} s is "
                f"{steps:.3g} integrator steps (about {hours:.2g} h), over the budget "
                f"simulation.max_steps = {self.max_steps}; raise simulation.max_steps to run "
                "it anyway")
        log_period = period if period > 0.0 else 1e-3
        log_bytes = self.duration / log_period * self.LOG_BYTES_PER_SAMPLE
        available = available_memory_bytes()
        if log_bytes > 0.5 * available:
            raise ScenarioError(
                f"simulation.duration = {self.duration:g} s logged every {log_period:g} s "
                f"needs about {log_bytes / 2**30:.3g} GiB, more than half of the "
                f"{available / 2**30:.3g} GiB available on this machine")

    def simulator_config(self, period: float = 0.0) -> SimulatorConfig:
        """Drake's ``SimulatorConfig`` of this section (applied with
        ``ApplySimulatorConfig``): error-controlled integration at ``accuracy`` with
        steps of at most ``max_step``; no publishing at every step (the loggers sample at
        the control period).

        With ``fixed_step`` (``period`` [s], the control period, must then be > 0): the
        ``integrator`` without error control, one step per control period (the step
        limit is a hair above the period so that every step ends on the control event,
        never one ULP short of it). On the paper run RK3 this way takes 1600 steps
        instead of 1685 and stays within 5e-7 rad of a runge_kutta5 run at accuracy
        1e-9, as the default does (``make bench`` measures both)."""
        if self.fixed_step:
            if not period > 0.0:
                raise ScenarioError("simulation.fixed_step = true needs the control period "
                                    "(controller.period > 0)")
            return SimulatorConfig(integration_scheme=self.integrator,
                                   max_step_size=period * (1.0 + 1e-6),
                                   accuracy=self.accuracy, use_error_control=False,
                                   start_time=0.0, target_realtime_rate=0.0,
                                   publish_every_time_step=False)
        return SimulatorConfig(integration_scheme=self.integrator,
                               max_step_size=self.max_step, accuracy=self.accuracy,
                               use_error_control=True, start_time=0.0,
                               target_realtime_rate=0.0, publish_every_time_step=False)


@dataclass
class VisualizationSection:
    """``meshcat``: draw the run live in Meshcat (the robot from its SDF, the Type 2 locus,
    the planned path); Drake prints the viewer's URL (:mod:`diagrams.visualization`)."""

    meshcat: bool = False


# ----------------------------------------------------------------------------- setup
@dataclass(frozen=True)
class ScenarioSetup:
    """A validated scenario: everything later stages need, computed once.

    ``scenario`` is a private deep copy of the validated scenario (so editing the
    caller's object afterwards cannot change a setup already built); ``robot`` the
    simulated mechanism; ``controller_model`` the mechanism as the controller knows it
    (``controller.model_scale`` applied); ``law`` the control law on that model;
    ``trajectory`` the plan; ``retry_law`` the law a crossing supervisor's retries switch
    to (``None``: they keep ``law``). Sections are read through the properties.
    """

    scenario: Any
    robot: Any
    controller_model: Any
    law: Any
    trajectory: Any
    retry_law: Any = None

    @property
    def mechanism(self) -> str:
        return self.scenario.mechanism

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def controller(self):
        return self.scenario.controller

    @property
    def sensors(self):
        return self.scenario.sensors

    @property
    def simulation(self):
        return self.scenario.simulation

    @property
    def period(self) -> float:
        return self.scenario.controller.period

    @property
    def log_period(self) -> float:
        """The logging period [s]: the control period (1 ms when continuous)."""
        return self.period if self.period > 0.0 else 1e-3

    @classmethod
    def of(cls, scenario, **derived) -> "ScenarioSetup":
        return cls(scenario=copy.deepcopy(scenario), **derived)


# ----------------------------------------------------------------------------- plan memo
#: Plans a memo keeps (the oldest is dropped beyond): a campaign sweeping the robot plans
#: every run anew, one sweeping only the controller or sensors plans once per worker.
MAX_MEMOIZED_PLANS = 16


def planned(plans: dict | None, key: tuple, plan):
    """``plan()`` (the robot and the trajectory of a scenario), memoized in ``plans``
    under ``key``: the scenario's mechanism and the ``repr`` of every section the plan
    depends on (dataclasses of numbers and lists: equal reprs, equal sections). Robots
    and plans are immutable once built, so runs may share them. ``plans=None``: no
    memo."""
    if plans is None:
        return plan()
    if key not in plans:
        while len(plans) >= MAX_MEMOIZED_PLANS:
            plans.pop(next(iter(plans)))
        plans[key] = plan()
    return plans[key]
