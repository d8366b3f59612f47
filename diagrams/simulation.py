"""Run a scenario through Drake's Simulator; metrics of a singularity-crossing run."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from diagrams.five_bar_diagram import FiveBarClosedLoop, build_five_bar_diagram, logged
from models.config.scenario import Scenario
from models.control.computed_torque import wrap_angle

#: Tolerance on where each leg must end [m] for ``success``.
LEG_END_TOLERANCE_M = 5e-3
#: The monitor checks the torque demand every step, the tracking error every this many.
MONITOR_TRACKING_EVERY = 10


@dataclass
class SimulationResult:
    """What one run produced: the logs, the metrics, and why it stopped early (if so)."""

    scenario: Scenario
    closed_loop: FiveBarClosedLoop
    log: dict
    metrics: dict
    failure: str | None = None
    extras: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])


def configure_simulator(closed_loop: FiveBarClosedLoop) -> Simulator:
    """A Simulator with the scenario's integrator, accuracy and step limit, and a monitor
    that stops a diverging run (tracking error or torque demand beyond the scenario's
    guards) with ``EventStatus.Failed``, so the log up to that point survives."""
    scenario = closed_loop.scenario
    sim_config = scenario.simulation
    simulator = Simulator(closed_loop.diagram)
    integrator = ResetIntegratorFromFlags(simulator, sim_config.integrator, sim_config.max_step)
    if not integrator.get_fixed_step_mode():
        integrator.set_target_accuracy(sim_config.accuracy)
    plant = closed_loop.subsystem("five_bar_plant")
    source = closed_loop.subsystem("trajectory_source")
    controller = closed_loop.subsystem("controller")
    joint_port = plant.GetOutputPort("joint_state")
    desired_port = source.GetOutputPort("desired_state")
    demand_port = controller.GetOutputPort("demanded_actuation")
    max_error, max_torque = sim_config.max_joint_error_rad, sim_config.max_torque_Nm
    steps = [0]

    def monitor(root_context):
        demand = demand_port.Eval(controller.GetMyContextFromRoot(root_context))
        peak = float(np.max(np.abs(demand)))
        if not peak <= max_torque:
            return EventStatus.Failed(None, f"torque demand {peak:.3g} N·m exceeds "
                                      f"simulation.max_torque_Nm = {max_torque:.3g} N·m")
        steps[0] += 1
        if steps[0] % MONITOR_TRACKING_EVERY:  # the tracking check evaluates the references
            return EventStatus.Succeeded()
        q = joint_port.Eval(plant.GetMyContextFromRoot(root_context))
        q_d = desired_port.Eval(source.GetMyContextFromRoot(root_context))
        error = max(abs(wrap_angle(q_d[0] - q[0])), abs(wrap_angle(q_d[1] - q[1])))
        if not error <= max_error:
            return EventStatus.Failed(None, f"joint tracking error {error:.3g} rad exceeds "
                                      f"simulation.max_joint_error_rad = {max_error:.3g} rad")
        return EventStatus.Succeeded()

    # EventStatus.Failed(None, ...): naming a Python system there crashes pydrake 1.51
    # (segmentation fault while formatting the message); the message says who failed.
    simulator.set_monitor(monitor)
    return simulator


def simulate(scenario: Scenario, *, duration: float | None = None,
             closed_loop: FiveBarClosedLoop | None = None) -> SimulationResult:
    """Validate and build the scenario (unless ``closed_loop`` is given), simulate it for
    ``duration`` (default ``simulation.duration``) and return logs and metrics.

    A run that diverges, or whose blocks raise (Type 1 singularity, non-finite torque,
    leaving the workspace), stops there: the result keeps the log up to that time and
    ``failure`` says why. Invalid scenarios raise :class:`models.config.scenario.ScenarioError`
    before anything is simulated.
    """
    closed_loop = closed_loop or build_five_bar_diagram(scenario)
    run = run_closed_loop(closed_loop, duration)
    metrics = compute_metrics(closed_loop, run.log, failure=run.failure,
                              wall_time=run.wall_time, simulated_time=run.simulated_time)
    return SimulationResult(scenario=scenario, closed_loop=closed_loop, log=run.log,
                            metrics=metrics, failure=run.failure,
                            extras={"integrator_steps": run.integrator_steps})


@dataclass
class ClosedLoopRun:
    """The raw outcome of :func:`run_closed_loop`."""

    log: dict
    failure: str | None
    wall_time: float
    simulated_time: float
    integrator_steps: int


def run_closed_loop(closed_loop, duration: float | None = None) -> ClosedLoopRun:
    """Simulate a built closed loop (any mechanism whose subsystems follow the names of
    :func:`configure_simulator`) for ``duration`` (default the scenario's), stopping on
    divergence or a block's error, and collect its logs."""
    duration = closed_loop.scenario.simulation.duration if duration is None else float(duration)
    simulator = configure_simulator(closed_loop)
    failure = None
    wall_start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(duration)
    except (RuntimeError, ValueError, ArithmeticError, SystemExit) as error:
        # SystemExit: Drake's internal assertions surface in Python as SystemExit
        # (DESIGN.md §7); the run is over either way and its log is still worth keeping.
        reason = str(error) or type(error).__name__
        failure = f"stopped at t = {simulator.get_context().get_time():.4f} s: {reason}"
    wall_time = time.perf_counter() - wall_start
    context = simulator.get_context()
    return ClosedLoopRun(log=logged(closed_loop, context), failure=failure, wall_time=wall_time,
                         simulated_time=context.get_time(),
                         integrator_steps=simulator.get_integrator().get_num_steps_taken())


def sign_changes(times: np.ndarray, values: np.ndarray) -> list[float]:
    """Times where ``values`` changes sign (linear interpolation between samples)."""
    crossings = []
    for k in np.nonzero(np.sign(values[1:]) * np.sign(values[:-1]) < 0)[0]:
        v0, v1 = values[k], values[k + 1]
        crossings.append(float(times[k] + (times[k + 1] - times[k]) * v0 / (v0 - v1)))
    return crossings


def compute_metrics(closed_loop: FiveBarClosedLoop, log: dict, *, failure, wall_time: float,
                    simulated_time: float) -> dict:
    """The metrics contract of the CLI's ``metrics.json`` (see README)."""
    scenario, trajectory = closed_loop.scenario, closed_loop.trajectory
    robot = scenario.five_bar()
    t = log["t"]
    x = log["end_effector_state"][:, :2]
    q = log["joint_state"][:, :2]
    q_d = log["desired_state"][:, :2]
    x_d = log["desired_end_effector_state"][:, :2]
    joint_error = np.vectorize(wrap_angle)(q_d - q) if len(t) else np.zeros((0, 2))
    cartesian_error = np.linalg.norm(x_d - x, axis=1)
    det_a = np.array([robot.det_A(p) for p in x]) if len(t) else np.zeros(0)
    crossing_times = sign_changes(t, det_a)
    planned = list(trajectory.crossing_times)
    tau = log["actuation"]
    # Torque minus the friction feed-forward (evaluated on q̇_d as the controller does),
    # whose sign flips at velocity reversals by design.
    model = scenario.controller_model()
    feed_forward = np.array([model.friction_torque(
        v, scenario.controller.friction_smoothing_velocity) for v in log["desired_state"][:, 2:]])
    jumps = np.abs(np.diff(tau - feed_forward, axis=0)).max(axis=1) if len(t) > 1 else np.zeros(0)
    leg_end_errors = []
    for (_, t_end), leg in zip(getattr(trajectory, "leg_times", []),
                               getattr(trajectory, "legs", []), strict=False):
        if t_end <= simulated_time + 1e-9 and len(t):
            index = int(np.argmin(np.abs(t - t_end)))
            leg_end_errors.append(float(np.linalg.norm(x[index] - np.asarray(leg.end))))
        else:
            leg_end_errors.append(math.inf)
    crossings_as_planned = len(crossing_times) == len(planned) and all(
        abs(tc - tp) <= _window(trajectory, k)
        for k, (tc, tp) in enumerate(zip(crossing_times, planned, strict=True)))
    final_target = trajectory.position(simulated_time if math.isinf(trajectory.duration)
                                       else trajectory.duration)
    estimated_mode = log["estimated_assembly_mode"][:, 0]
    true_mode = log["assembly_mode"][:, 0]
    inverse_condition = log["inverse_condition"][:, 0]
    clear = np.isfinite(inverse_condition) & (inverse_condition > 0.02)
    success = (failure is None and crossings_as_planned
               and all(e <= LEG_END_TOLERANCE_M for e in leg_end_errors))
    return {
        "success": bool(success),
        "crossings": len(crossing_times),
        "planned_crossings": len(planned),
        "crossing_times": crossing_times,
        "planned_crossing_times": planned,
        "max_joint_error_rad": max_or_nan(np.abs(joint_error)),
        "rms_joint_error_rad": float(np.sqrt(np.mean(joint_error**2))) if len(t) else math.nan,
        "max_cartesian_error_m": max_or_nan(cartesian_error),
        "peak_torque_Nm": max_or_nan(np.abs(tau)),
        "peak_demanded_torque_Nm": max_or_nan(np.abs(log["demanded_actuation"])),
        "max_torque_jump_Nm": max_or_nan(jumps),
        "final_position_error_m": (float(np.linalg.norm(x[-1] - final_target)) if len(t)
                                   else math.nan),
        "leg_end_errors_m": leg_end_errors,
        "assembly_mode_estimate_errors": int(np.sum((estimated_mode != true_mode) & clear)),
        "min_inverse_condition": min_or_nan(inverse_condition[np.isfinite(inverse_condition)]),
        "failure": failure,
        "wall_time_s": float(wall_time),
        "simulated_time_s": float(simulated_time),
        "real_time_factor": float(simulated_time / wall_time) if wall_time > 0 else math.nan,
    }


def _window(trajectory, index: int) -> float:
    crossings = getattr(trajectory, "crossings", [])
    if index < len(crossings):
        window = crossings[index].window
        return 0.5 * (window[1] - window[0])
    return 0.0


def max_or_nan(values) -> float:
    """``max`` of an array, NaN when it is empty (a run stopped before its first sample)."""
    values = np.asarray(values)
    return float(values.max()) if values.size else math.nan


def min_or_nan(values) -> float:
    """``min`` of an array, NaN when it is empty."""
    values = np.asarray(values)
    return float(values.min()) if values.size else math.nan
