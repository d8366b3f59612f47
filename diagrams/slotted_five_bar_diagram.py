"""The slotted five-bar's closed loop (LPJTS case) as one Drake Diagram, built from a
:class:`models.config.slotted_scenario.SlottedScenario`; its simulation, metrics and outputs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from blocks.joint_encoder import JointEncoder
from blocks.slot_state_estimator import SlotStateEstimator
from blocks.slotted_computed_torque_controller import SlottedComputedTorqueController
from blocks.slotted_five_bar_plant import SlottedFiveBarPlant
from blocks.slotted_trajectory_source import SlottedFiveBarTrajectorySource
from blocks.state_estimator import FiveBarStateEstimator
from diagrams.five_bar_diagram import add_loggers, connect_five_bar_loop
from diagrams.outputs import LOG_COLUMNS, log_columns, write_outputs
from diagrams.simulation import (
    LEG_END_TOLERANCE_M,
    SimulationResult,
    max_or_nan,
    min_or_nan,
    run_closed_loop,
    sign_changes,
)
from models.config.slotted_scenario import SlottedScenario
from models.control.computed_torque import wrap_angle
from models.planning.lpjts_trajectory import ArchTrajectory

#: Logged signals: name → (subsystem, output port). ``measured_slot_state`` only with the
#: slot encoder.
LOGGED_SIGNALS = {
    "joint_state": ("five_bar_plant", "joint_state"),
    "end_effector_state": ("five_bar_plant", "end_effector_state"),
    "assembly_mode": ("five_bar_plant", "assembly_mode"),
    "passive_joint_state": ("five_bar_plant", "passive_joint_state"),
    "measured_joint_state": ("joint_encoder", "measured_joint_state"),
    "measured_slot_state": ("slot_encoder", "measured_joint_state"),
    "desired_state": ("trajectory_source", "desired_state"),
    "desired_acceleration": ("trajectory_source", "desired_acceleration"),
    "desired_end_effector_state": ("trajectory_source", "desired_end_effector_state"),
    "desired_passive_joint_state": ("trajectory_source", "desired_passive_joint_state"),
    "planned_assembly_mode": ("trajectory_source", "planned_assembly_mode"),
    "estimated_end_effector_state": ("state_estimator", "estimated_end_effector_state"),
    "estimated_assembly_mode": ("state_estimator", "assembly_mode"),
    "estimated_passive_joint_state": ("slot_state_estimator", "estimated_passive_joint_state"),
    "actuation": ("controller", "actuation"),
    "demanded_actuation": ("controller", "demanded_actuation"),
    "sigma_p": ("controller", "sigma_p"),
    "sigma_s": ("controller", "sigma_s"),
    "inverse_condition": ("controller", "inverse_condition"),
}

_SHARED_COLUMNS = {"joint_state", "end_effector_state", "assembly_mode", "measured_joint_state",
                   "desired_state", "desired_acceleration", "desired_end_effector_state",
                   "planned_assembly_mode", "estimated_end_effector_state",
                   "estimated_assembly_mode", "actuation", "demanded_actuation", "sigma_s"}
_PASSIVE = [("theta", "rad"), ("rho", "m"), ("theta_dot", "rad/s"), ("rho_dot", "m/s")]
#: CSV/npz columns: (column name, unit, logged signal, index): the five-bar's where the
#: signal is the same, then the passive joints and the LPJTS diagnostics.
LOG_COLUMNS_SLOTTED = (
    [c for c in LOG_COLUMNS if c[2] in _SHARED_COLUMNS or c[2] == "t"]
    + [(n, u, "passive_joint_state", i) for i, (n, u) in enumerate(_PASSIVE)]
    + [("measured_theta", "rad", "measured_slot_state", 0),
       ("measured_theta_dot", "rad/s", "measured_slot_state", 1)]
    + [(f"desired_{n}", u, "desired_passive_joint_state", i) for i, (n, u) in enumerate(_PASSIVE)]
    + [(f"estimated_{n}", u, "estimated_passive_joint_state", i)
       for i, (n, u) in enumerate(_PASSIVE)]
    + [("sigma_p", "1", "sigma_p", 0), ("inverse_condition_Jd", "m", "inverse_condition", 0)]
)


@dataclass
class SlottedClosedLoop:
    """A built closed loop: the Diagram, its named subsystems and loggers."""

    diagram: Diagram
    scenario: SlottedScenario
    trajectory: ArchTrajectory
    subsystems: dict = field(default_factory=dict)
    loggers: dict = field(default_factory=dict)

    def subsystem(self, name: str):
        return self.diagram.GetSubsystemByName(name)


def build_slotted_five_bar_diagram(scenario: SlottedScenario, *, trajectory=None,
                                   log_period=None, log_signals: bool = True,
                                   robot=None) -> SlottedClosedLoop:
    """Wire trajectory source → controller → plant → encoders → estimators → controller.

    ``trajectory`` defaults to the scenario's arch (validated). ``log_period`` [s] defaults
    to the control period (1 ms when continuous); ``log_signals=False`` leaves the loggers
    out. ``robot`` overrides the scenario's mechanism (plant and estimators; the
    controller's model is ``robot`` scaled by ``controller.model_scale``).

    Subsystem names: ``trajectory_source``, ``five_bar_plant`` (the
    :class:`SlottedFiveBarPlant`; the five-bar diagram's names, so
    :func:`diagrams.simulation.configure_simulator` and its divergence monitor apply
    unchanged), ``joint_encoder``, ``slot_joint_state`` (``[θ, θ̇]`` of the plant's
    ``passive_joint_state``) and ``slot_encoder`` (a one-joint
    :class:`blocks.joint_encoder.JointEncoder`), both absent with
    ``sensors.theta_source = reference``,
    ``state_estimator`` (the five-bar's FGM estimator), ``slot_state_estimator``,
    ``controller``, and the loggers of :func:`diagrams.five_bar_diagram.add_loggers` for
    :data:`LOGGED_SIGNALS`.
    """
    trajectory = trajectory if trajectory is not None else scenario.validate()
    robot = robot or scenario.slotted_five_bar()
    config, sensors = scenario.controller, scenario.sensors
    period = config.period
    start = trajectory.reference(0.0)
    builder = DiagramBuilder()
    subsystems = {}

    def add(system, name):
        system.set_name(name)
        subsystems[name] = builder.AddSystem(system)
        return subsystems[name]

    source = add(SlottedFiveBarTrajectorySource(trajectory=trajectory), "trajectory_source")
    plant = add(SlottedFiveBarPlant(robot=robot, initial_passive_position=start.passive),
                "five_bar_plant")
    encoder = add(JointEncoder(period=period,
                               counts_per_revolution=sensors.encoder_counts_per_revolution,
                               delay_samples=sensors.delay_samples,
                               initial_joint_state=(*start.q, 0.0, 0.0)), "joint_encoder")
    estimator = add(FiveBarStateEstimator(
        robot=robot.five_bar, period=period,
        initial_assembly_mode=trajectory.report.assembly_mode,
        initial_end_effector_position=start.x), "state_estimator")
    slot_estimator = add(SlotStateEstimator(robot=robot, theta_source=sensors.theta_source,
                                            epsilon=sensors.theta_epsilon),
                         "slot_state_estimator")
    controller = add(SlottedComputedTorqueController(
        law=scenario.control_law(robot), period=period, torque_limit=config.torque_limit),
        "controller")

    connect_five_bar_loop(builder, source=source, plant=plant, encoder=encoder,
                          estimator=estimator, controller=controller)
    connect = builder.Connect
    connect(estimator.GetOutputPort("estimated_end_effector_state"),
            slot_estimator.GetInputPort("estimated_end_effector_state"))
    if sensors.theta_source == "slot_encoder":
        selector = np.zeros((2, 4))
        selector[0, 0] = selector[1, 2] = 1.0
        slot_joint = add(MatrixGain(selector), "slot_joint_state")  # [θ, θ̇] of [θ, ρ, θ̇, ρ̇]
        slot_encoder = add(JointEncoder(period=period,
                                        counts_per_revolution=sensors.slot_counts_per_revolution,
                                        delay_samples=sensors.delay_samples,
                                        initial_joint_state=(start.passive[0], 0.0), num_joints=1),
                           "slot_encoder")
        connect(plant.GetOutputPort("passive_joint_state"), slot_joint.get_input_port())
        connect(slot_joint.get_output_port(), slot_encoder.GetInputPort("joint_state"))
        connect(slot_encoder.GetOutputPort("measured_joint_state"),
                slot_estimator.GetInputPort("measured_slot_state"))
    else:
        connect(source.GetOutputPort("desired_passive_joint_state"),
                slot_estimator.GetInputPort("desired_passive_joint_state"))
    connect(slot_estimator.GetOutputPort("estimated_passive_joint_state"),
            controller.GetInputPort("estimated_passive_joint_state"))

    loggers = add_loggers(builder, subsystems, LOGGED_SIGNALS if log_signals else {},
                          log_period or (period if period > 0.0 else 1e-3))
    diagram = builder.Build()
    diagram.set_name(f"slotted_five_bar_closed_loop[{scenario.name}]")
    return SlottedClosedLoop(diagram=diagram, scenario=scenario, trajectory=trajectory,
                             subsystems=subsystems, loggers=loggers)


# --------------------------------------------------------------------------- simulation
def simulate_slotted(scenario: SlottedScenario, *, duration: float | None = None,
                     closed_loop: SlottedClosedLoop | None = None) -> SimulationResult:
    """Validate and build the scenario (unless ``closed_loop`` is given), simulate it for
    ``duration`` (default ``simulation.duration``) and return logs and
    :func:`compute_slotted_metrics`, as :func:`diagrams.simulation.simulate` for the
    five-bar (same simulator configuration and divergence monitor).

    A run that diverges, or whose blocks raise (non-finite or unbounded torque, leaving the
    workspace), stops there: the result keeps the log up to that time and ``failure`` says
    why. Invalid scenarios raise :class:`models.config.scenario.ScenarioError` first.
    """
    closed_loop = closed_loop or build_slotted_five_bar_diagram(scenario)
    run = run_closed_loop(closed_loop, duration)
    metrics = compute_slotted_metrics(closed_loop, run.log, failure=run.failure,
                                      wall_time=run.wall_time,
                                      simulated_time=run.simulated_time)
    return SimulationResult(scenario=scenario, closed_loop=closed_loop, log=run.log,
                            metrics=metrics, failure=run.failure,
                            extras={"integrator_steps": run.integrator_steps})


def planned_inverse_dynamics(trajectory: ArchTrajectory, times, *, kind: str = "classical",
                             projection: str = "paper", epsilon_p: float = 0.005,
                             epsilon_s: float = 0.005) -> np.ndarray:
    """The law ``kind`` evaluated on the planned motion (zero tracking error) at ``times``:
    torques (n, 2) [N·m]. ``kind="classical"`` is the exact inverse dynamics (12); it is
    NaN at a sample exactly over the pivot, where it divides by ``ρ = 0``."""
    robot = trajectory.robot
    rows = []
    for t in times:
        p, v, a = trajectory.passive(float(t))
        try:
            result = robot.inverse_dynamics(p, v, a, kind=kind, projection=projection,
                                            epsilon_p=epsilon_p, epsilon_s=epsilon_s)
            rows.append(np.asarray(result.torque, float))
        except ZeroDivisionError:
            rows.append(np.full(2, np.nan))
    return np.array(rows).reshape(-1, 2)


def compute_slotted_metrics(closed_loop: SlottedClosedLoop, log: dict, *, failure,
                            wall_time: float, simulated_time: float) -> dict:
    """The metrics of ``metrics.json`` for the slotted five-bar: the five-bar's keys where
    they mean the same (crossings are now sign changes of ``ρ``; ``min_inverse_condition``
    is ``min 1/κ(Jd) = min |ρ|`` [m]), plus:

    - ``max_theta_error_rad``, ``max_rho_error_m``: passive-joint tracking;
    - ``inverse_dynamics_peak_torque_Nm``: peak of the exact inverse dynamics (12) on the
      planned arch at the log times (``None`` for a criterion-violating arch, where it is
      unbounded), and ``peak_torque_ratio`` = ``peak_torque_Nm`` over it;
    - ``planned_robust_peak_torque_Nm``: the controller's law on the planned arch;
    - ``crossing_window_max_cartesian_error_m``: tracking lost over the crossing window
      ``[t_s − half_window, t_s + half_window]`` and after it until the arch's end;
    - ``end_error_m``: ``|x(T) − x_d(T)|`` at the arch's end ``T``.
    """
    scenario, trajectory = closed_loop.scenario, closed_loop.trajectory
    spec, config = trajectory.specification, scenario.controller
    t = log["t"]
    n = len(t)
    x, x_d = log["end_effector_state"][:, :2], log["desired_end_effector_state"][:, :2]
    q, q_d = log["joint_state"][:, :2], log["desired_state"][:, :2]
    passive, passive_d = log["passive_joint_state"], log["desired_passive_joint_state"]
    joint_error = np.vectorize(wrap_angle)(q_d - q) if n else np.zeros((0, 2))
    cartesian_error = np.linalg.norm(x_d - x, axis=1)
    theta_error = np.abs(passive_d[:, 0] - passive[:, 0])
    rho_error = np.abs(passive_d[:, 1] - passive[:, 1])
    crossing_times = sign_changes(t, passive[:, 1])
    planned = [trajectory.crossing_time]
    tau, demand = log["actuation"], log["demanded_actuation"]
    model = scenario.controller_model().five_bar
    feed_forward = np.array([model.friction_torque(v, config.friction_smoothing_velocity)
                             for v in log["desired_state"][:, 2:]]).reshape(-1, 2)
    jumps = np.abs(np.diff(tau - feed_forward, axis=0)).max(axis=1) if n > 1 else np.zeros(0)
    arch_end = trajectory.duration
    if n and arch_end <= simulated_time + 1e-9:
        end_index = int(np.argmin(np.abs(t - arch_end)))
        end_error = float(np.linalg.norm(x[end_index] - trajectory.reference(arch_end).x))
    else:
        end_error = math.inf
    final_target = trajectory.reference(arch_end).x
    window = (trajectory.crossing_time - spec.half_window <= t) & (t <= arch_end)
    planned_times = t[t <= arch_end] if n else np.zeros(0)
    violating = trajectory.report.violates_criterion
    exact = planned_inverse_dynamics(trajectory, planned_times) if not violating else None
    exact_peak = max_or_nan(np.abs(exact[np.isfinite(exact)])) if exact is not None else math.nan
    planned_robust = planned_inverse_dynamics(
        trajectory, planned_times, kind=config.kind, projection=config.projection,
        epsilon_p=config.epsilon_p, epsilon_s=config.epsilon_s)
    peak = max_or_nan(np.abs(tau))
    crossings_as_planned = (len(crossing_times) == 1
                            and abs(crossing_times[0] - planned[0]) <= spec.half_window)
    success = failure is None and crossings_as_planned and end_error <= LEG_END_TOLERANCE_M
    inverse_condition = log["inverse_condition"][:, 0]
    return {
        "success": bool(success),
        "mechanism": scenario.mechanism,
        "projection": config.projection,
        "theta_source": scenario.sensors.theta_source,
        "violates_criterion": bool(violating),
        "crossings": len(crossing_times),
        "planned_crossings": 1,
        "crossing_times": crossing_times,
        "planned_crossing_times": planned,
        "max_joint_error_rad": max_or_nan(np.abs(joint_error)),
        "rms_joint_error_rad": float(np.sqrt(np.mean(joint_error**2))) if n else math.nan,
        "max_cartesian_error_m": max_or_nan(cartesian_error),
        "max_theta_error_rad": max_or_nan(theta_error),
        "max_rho_error_m": max_or_nan(rho_error),
        "crossing_window_max_cartesian_error_m": max_or_nan(cartesian_error[window]),
        "peak_torque_Nm": peak,
        "peak_demanded_torque_Nm": max_or_nan(np.abs(demand)),
        "inverse_dynamics_peak_torque_Nm": exact_peak,
        "peak_torque_ratio": peak / exact_peak if exact_peak > 0 else math.nan,
        "planned_robust_peak_torque_Nm": max_or_nan(np.abs(planned_robust[np.isfinite(
            planned_robust)])),
        "max_torque_jump_Nm": max_or_nan(jumps),
        "end_error_m": end_error,
        "final_position_error_m": (float(np.linalg.norm(x[-1] - final_target)) if n
                                   else math.nan),
        "leg_end_errors_m": [end_error],
        "assembly_mode_estimate_errors": int(np.sum(log["estimated_assembly_mode"][:, 0]
                                                    != log["assembly_mode"][:, 0])),
        "min_inverse_condition": min_or_nan(inverse_condition[np.isfinite(inverse_condition)]),
        "failure": failure,
        "wall_time_s": float(wall_time),
        "simulated_time_s": float(simulated_time),
        "real_time_factor": float(simulated_time / wall_time) if wall_time > 0 else math.nan,
    }


# --------------------------------------------------------------------------- outputs
def slotted_log_columns(log: dict) -> tuple[list[str], np.ndarray]:
    """:func:`diagrams.outputs.log_columns` with :data:`LOG_COLUMNS_SLOTTED`."""
    return log_columns(log, LOG_COLUMNS_SLOTTED)


def write_slotted_outputs(result: SimulationResult, out_dir: Path, *,
                          figures: bool = True) -> dict:
    """Write ``metrics.json``, ``log.npz``, ``log.csv`` and the figures
    (``arch_path.png``, ``time_series.png``) into ``out_dir``; returns ``{kind: path}``.
    No ``replay.html`` (the Meshcat replay draws the five-bar only)."""
    from diagrams.slotted_figures import write_slotted_figures

    return write_outputs(result, out_dir, figures=figures, layout=LOG_COLUMNS_SLOTTED,
                         figure_writer=write_slotted_figures)


