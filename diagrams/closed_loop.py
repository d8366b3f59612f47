"""What every mechanism's closed loop shares: the built loop, its loggers, the Simulator
configured from the scenario, the run, and the metrics common to all mechanisms.

A mechanism's builder (:func:`diagrams.five_bar_diagram.build_five_bar_diagram`,
:func:`diagrams.slotted_five_bar_diagram.build_slotted_five_bar_diagram`) adds its
subsystems with ``builder.AddNamedSystem`` under the names of
:data:`ROLE_SUBSYSTEMS` (``trajectory_source``, ``controller``) and the plant's own name,
logs its signals with :func:`add_loggers` and returns a :class:`ClosedLoop`. From there
:func:`run_closed_loop` simulates it (Drake's ``SimulatorConfig`` from the scenario,
applied with ``ApplySimulatorConfig``, and a monitor that stops a diverging run with its
log kept), and :func:`common_metrics` computes the keys every ``metrics.json`` has.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, EventStatus
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from models.config.sections import ScenarioSetup
from models.control.computed_torque import wrap_angle

#: Tolerance on where each leg must end [m] for ``success``.
LEG_END_TOLERANCE_M = 5e-3
#: The monitor checks the torque demand every step, the tracking error every this many.
MONITOR_TRACKING_EVERY = 10
#: How often (in integrator steps) the monitor reports progress.
PROGRESS_EVERY = 500
#: Subsystem names every mechanism's loop uses (the plant's is the loop's ``plant_name``).
ROLE_SUBSYSTEMS = ("trajectory_source", "controller")


@dataclass
class ClosedLoop:
    """A built closed loop: the Diagram, the validated setup it was built from, the name
    of its plant subsystem, the layout of its log (see :func:`add_loggers`) and the
    ``Meshcat`` it draws in (``None`` without live visualization). Subsystems are found
    through the Diagram (:meth:`subsystem`)."""

    diagram: Diagram
    setup: ScenarioSetup
    plant_name: str
    loggers: dict = field(default_factory=dict)
    meshcat: Any = None
    #: ``{signal: function(log) → (n, size) array}``: signals of the log computed after
    #: the run from the logged ones (:func:`logged`) instead of evaluated at every tick.
    derived_signals: dict = field(default_factory=dict)

    def subsystem(self, name: str):
        return self.diagram.GetSubsystemByName(name)

    @property
    def plant(self):
        return self.subsystem(self.plant_name)

    @property
    def scenario(self):
        return self.setup.scenario

    @property
    def trajectory(self):
        return self.setup.trajectory


@dataclass
class SimulationResult:
    """What one run produced: the setup, the loop, the logs, the metrics, and why it
    stopped early (if so)."""

    setup: ScenarioSetup
    closed_loop: ClosedLoop
    log: dict
    metrics: dict
    failure: str | None = None
    extras: dict = field(default_factory=dict)

    @property
    def scenario(self):
        return self.setup.scenario

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])


# ----------------------------------------------------------------------------- logging
def add_loggers(builder, signals: dict, period: float) -> dict:
    """Log each ``signal: (subsystem name, port)`` of ``signals`` whose subsystem the
    builder holds, every ``period`` [s]: the ports are gathered by a ``Multiplexer``
    (``log_multiplexer``) into one ``VectorLogSink`` (``signal_log``); one logging event
    per sample instead of one per signal, about 30 µs a tick cheaper at 1 kHz. Returns
    ``{signal: (logger, start, size)}``, the slice of the logged vector each signal is;
    :func:`logged` reads them back."""
    ports = [(signal, builder.GetSubsystemByName(name).GetOutputPort(port))
             for signal, (name, port) in signals.items() if builder.HasSubsystemNamed(name)]
    if not ports:
        return {}
    multiplexer = builder.AddNamedSystem("log_multiplexer",
                                         Multiplexer([port.size() for _, port in ports]))
    for index, (_, port) in enumerate(ports):
        builder.Connect(port, multiplexer.get_input_port(index))
    logger = LogVectorOutput(multiplexer.get_output_port(), builder, period)
    logger.set_name("signal_log")
    layout, start = {}, 0
    for signal, port in ports:
        layout[signal] = (logger, start, port.size())
        start += port.size()
    return layout


def logged(closed_loop: ClosedLoop, context) -> dict:
    """The logs as arrays: ``{"t": (n,), signal: (n, size)}`` (rows are samples), with the
    loop's :attr:`ClosedLoop.derived_signals` computed from them."""
    data = {}
    for signal, (logger, start, size) in closed_loop.loggers.items():
        log = logger.FindLog(context)
        data.setdefault("t", log.sample_times().copy())
        data[signal] = log.data()[start:start + size].T.copy()
    if data:
        for signal, derive in closed_loop.derived_signals.items():
            data[signal] = derive(data)
    return data


# ----------------------------------------------------------------------------- simulation
def configure_simulator(closed_loop: ClosedLoop, *, stop_requested=None,
                        progress=None) -> Simulator:
    """A Simulator with the scenario's ``SimulatorConfig`` (integrator, accuracy, step
    limit; :meth:`models.config.sections.SimulationSection.simulator_config`) and a monitor
    that stops a diverging run (tracking error or torque demand beyond the scenario's
    guards) with ``EventStatus.Failed``, so the log up to that point survives. The tracking
    error is measured against the references the controller receives: the plan's, or the
    crossing supervisor's hold once it holds.

    ``stop_requested()`` (optional) is asked at every step: a non-empty text (e.g.
    ``"interrupted by SIGINT"``) stops the run the same way. ``progress(t)`` (optional) is
    called every :data:`PROGRESS_EVERY` steps with the simulated time."""
    simulation = closed_loop.setup.simulation
    simulator = Simulator(closed_loop.diagram)
    ApplySimulatorConfig(simulation.simulator_config(closed_loop.setup.period), simulator)
    plant = closed_loop.plant
    # The references the controller tracks: the plan's at the step's time (a sampled
    # source's port holds the next sample's), or the supervisor's hold once it holds (the
    # distance to the abandoned plan is then no divergence).
    desired_state_at = closed_loop.subsystem("trajectory_source").desired_state_at
    supervisor = (closed_loop.subsystem("crossing_supervisor")
                  if closed_loop.diagram.HasSubsystemNamed("crossing_supervisor") else None)
    controller = closed_loop.subsystem("controller")
    joint_port = plant.GetOutputPort("joint_state")
    demand_port = controller.GetOutputPort("demanded_actuation")
    max_error, max_torque = simulation.max_joint_error_rad, simulation.max_torque_Nm
    steps = [0]
    # The monitor is called at every step with the Simulator's root context: its
    # subsystems' contexts are looked up once per root context, not at every call.
    contexts = {}

    def subcontexts(root_context):
        key = id(root_context)
        found = contexts.get(key)
        if found is None or found[0] is not root_context:
            found = (root_context, *(system.GetMyContextFromRoot(root_context)
                                     for system in (controller, plant)),
                     None if supervisor is None else supervisor.GetMyContextFromRoot(
                         root_context))
            contexts.clear()
            contexts[key] = found
        return found[1:]

    def monitor(root_context):
        if stop_requested is not None:
            reason = stop_requested()
            if reason:
                return EventStatus.Failed(None, reason)
        controller_context, plant_context, supervisor_context = subcontexts(root_context)
        demand0, demand1 = demand_port.Eval(controller_context).tolist()
        peak = max(abs(demand0), abs(demand1))
        if not peak <= max_torque:
            return EventStatus.Failed(None, f"torque demand {peak:.3g} N·m exceeds "
                                      f"simulation.max_torque_Nm = {max_torque:.3g} N·m")
        steps[0] += 1
        if progress is not None and steps[0] % PROGRESS_EVERY == 0:
            progress(root_context.get_time())
        if steps[0] % MONITOR_TRACKING_EVERY:  # the tracking check evaluates the references
            return EventStatus.Succeeded()
        q = joint_port.Eval(plant_context).tolist()
        t = root_context.get_time()
        q_d = None if supervisor is None else supervisor.held_state_at(supervisor_context, t)
        if q_d is None:
            q_d = desired_state_at(t)
        error = max(abs(wrap_angle(q_d[0] - q[0])), abs(wrap_angle(q_d[1] - q[1])))
        if not error <= max_error:
            return EventStatus.Failed(None, f"joint tracking error {error:.3g} rad exceeds "
                                      f"simulation.max_joint_error_rad = {max_error:.3g} rad")
        return EventStatus.Succeeded()

    # EventStatus.Failed(None, ...): naming a Python system there crashes pydrake 1.51
    # (segmentation fault while formatting the message); the message says who failed.
    simulator.set_monitor(monitor)
    return simulator


@dataclass
class ClosedLoopRun:
    """The raw outcome of :func:`run_closed_loop`."""

    log: dict
    failure: str | None
    wall_time: float
    simulated_time: float
    integrator_steps: int


def run_closed_loop(closed_loop: ClosedLoop, duration: float | None = None, *,
                    stop_requested=None, progress=None) -> ClosedLoopRun:
    """Simulate a built closed loop for ``duration`` (default the scenario's), stopping on
    divergence, a block's error or ``stop_requested`` (see :func:`configure_simulator`),
    and collect its logs. A run that stops early logs one last sample at the time it
    stopped, so its metrics see the state its failure describes."""
    duration = closed_loop.setup.simulation.duration if duration is None else float(duration)
    simulator = configure_simulator(closed_loop, stop_requested=stop_requested,
                                    progress=progress)
    failure = None
    wall_start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(duration)
    except (RuntimeError, ValueError, ArithmeticError, SystemExit) as error:
        # SystemExit: Drake's internal assertions surface in Python as SystemExit; the
        # run is over either way and its log is still worth keeping.
        reason = _stop_reason(str(error)) or type(error).__name__
        failure = f"stopped at t = {simulator.get_context().get_time():.4f} s: {reason}"
    wall_time = time.perf_counter() - wall_start
    context = simulator.get_context()
    if failure is not None and closed_loop.loggers:
        try:  # the state that stopped the run may be one the outputs cannot evaluate
            closed_loop.diagram.ForcedPublish(context)
        except (RuntimeError, ValueError, ArithmeticError, SystemExit):
            pass
    return ClosedLoopRun(log=logged(closed_loop, context), failure=failure, wall_time=wall_time,
                         simulated_time=context.get_time(),
                         integrator_steps=simulator.get_integrator().get_num_steps_taken())


def _stop_reason(text: str) -> str:
    """The monitor's own message out of the Simulator's wrapping of it."""
    match = re.search(r"because System failed with message: ?(.*)$", text, flags=re.S)
    return match.group(1).strip().strip('"') if match else text


# ----------------------------------------------------------------------------- metrics
def sign_changes(times: np.ndarray, values: np.ndarray) -> list[float]:
    """Times where ``values`` changes sign (linear interpolation between samples)."""
    crossings = []
    for k in np.nonzero(np.sign(values[1:]) * np.sign(values[:-1]) < 0)[0]:
        v0, v1 = values[k], values[k + 1]
        crossings.append(float(times[k] + (times[k + 1] - times[k]) * v0 / (v0 - v1)))
    return crossings


def _missed_criterion(crossing_times, planned_crossings, leg_end_errors) -> str:
    """Why a run that ran to its end did not succeed."""
    for index, error in enumerate(leg_end_errors):
        if math.isinf(error):
            return f"the simulation ended before leg {index + 1} did"
    if len(crossing_times) != len(planned_crossings):
        return (f"crossed {len(crossing_times)} times instead of the planned "
                f"{len(planned_crossings)}")
    for index, (actual, (planned, tolerance)) in enumerate(
            zip(crossing_times, planned_crossings, strict=True)):
        if abs(actual - planned) > tolerance:
            return (f"crossing {index + 1} at t = {actual:.4f} s, outside its window "
                    f"({planned:.4f} ± {tolerance:.4f} s)")
    for index, error in enumerate(leg_end_errors):
        if not error <= LEG_END_TOLERANCE_M:
            return (f"leg {index + 1} ended {error * 1e3:.2f} mm from its end point (limit "
                    f"{LEG_END_TOLERANCE_M * 1e3:g} mm)")
    return "not successful"


def max_or_nan(values) -> float:
    """``max`` of an array, NaN when it is empty (a run stopped before its first sample)."""
    values = np.asarray(values)
    return float(values.max()) if values.size else math.nan


def min_or_nan(values) -> float:
    """``min`` of an array, NaN when it is empty."""
    values = np.asarray(values)
    return float(values.min()) if values.size else math.nan


def common_metrics(closed_loop: ClosedLoop, log: dict, run: ClosedLoopRun, *,
                   crossing_signal: np.ndarray, planned_crossings: list[tuple[float, float]],
                   leg_ends: list[tuple[float, np.ndarray]], final_target: np.ndarray,
                   friction_model, clear_of_singularity: np.ndarray | None = None) -> dict:
    """The ``metrics.json`` keys every mechanism has (see README), from its log.

    ``crossing_signal``: the logged quantity whose sign changes are the crossings
    (``det A`` for Type 2, ``ρ`` for LPJTS). ``planned_crossings``: ``(time, tolerance)``
    [s] of each planned crossing (a crossing counts as planned within ``tolerance`` of
    ``time``). ``leg_ends``: ``(time, end point)`` of each leg. ``final_target``: where
    the motion ends. ``friction_model``: the controller's model, whose
    ``friction_torque(q̇_d, smoothing)`` is removed from the torque before measuring its
    jumps (the feed-forward's sign flips at velocity reversals by design).
    ``clear_of_singularity``: samples where the assembly-mode estimate is meaningful (all
    when ``None``).
    """
    setup, failure, simulated_time = closed_loop.setup, run.failure, run.simulated_time
    t = log["t"]
    n = len(t)
    x, x_d = log["end_effector_state"][:, :2], log["desired_end_effector_state"][:, :2]
    q, q_d = log["joint_state"][:, :2], log["desired_state"][:, :2]
    joint_error = np.vectorize(wrap_angle)(q_d - q) if n else np.zeros((0, 2))
    cartesian_error = np.linalg.norm(x_d - x, axis=1)
    crossing_times = sign_changes(t, crossing_signal) if n else []
    planned = [time_ for time_, _ in planned_crossings]
    tau = log["actuation"]
    smoothing = setup.controller.friction_smoothing_velocity
    feed_forward = np.array([friction_model.friction_torque(v, smoothing)
                             for v in log["desired_state"][:, 2:]]).reshape(-1, 2)
    jumps = np.abs(np.diff(tau - feed_forward, axis=0)).max(axis=1) if n > 1 else np.zeros(0)
    leg_end_errors = []
    for t_end, end in leg_ends:
        if n and t_end <= simulated_time + 1e-9:
            index = int(np.argmin(np.abs(t - t_end)))
            leg_end_errors.append(float(np.linalg.norm(x[index] - np.asarray(end))))
        else:
            leg_end_errors.append(math.inf)
    crossings_as_planned = len(crossing_times) == len(planned) and all(
        abs(tc - tp) <= tolerance
        for tc, (tp, tolerance) in zip(crossing_times, planned_crossings, strict=True))
    estimated_mode = log["estimated_assembly_mode"][:, 0]
    true_mode = log["assembly_mode"][:, 0]
    clear = np.ones(n, bool) if clear_of_singularity is None else clear_of_singularity
    inverse_condition = log["inverse_condition"][:, 0]
    success = (failure is None and crossings_as_planned
               and all(e <= LEG_END_TOLERANCE_M for e in leg_end_errors))
    if failure is None and not success:
        failure = _missed_criterion(crossing_times, planned_crossings, leg_end_errors)
    return {
        "success": bool(success),
        "mechanism": setup.mechanism,
        "crossings": len(crossing_times),
        "planned_crossings": len(planned),
        "crossing_times": crossing_times,
        "planned_crossing_times": planned,
        "max_joint_error_rad": max_or_nan(np.abs(joint_error)),
        "rms_joint_error_rad": float(np.sqrt(np.mean(joint_error**2))) if n else math.nan,
        "max_cartesian_error_m": max_or_nan(cartesian_error),
        "peak_torque_Nm": max_or_nan(np.abs(tau)),
        "peak_demanded_torque_Nm": max_or_nan(np.abs(log["demanded_actuation"])),
        "max_torque_jump_Nm": max_or_nan(jumps),
        "final_position_error_m": (float(np.linalg.norm(x[-1] - final_target)) if n
                                   else math.nan),
        "leg_end_errors_m": leg_end_errors,
        "assembly_mode_estimate_errors": int(np.sum((estimated_mode != true_mode) & clear)),
        "min_inverse_condition": min_or_nan(inverse_condition[np.isfinite(inverse_condition)]),
        "failure": failure,
        "wall_time_s": float(run.wall_time),
        "simulated_time_s": float(simulated_time),
        "real_time_factor": (float(simulated_time / run.wall_time) if run.wall_time > 0
                             else math.nan),
    }
