"""The slotted five-bar's closed loop (LPJTS case) as one Drake Diagram, built from a
:class:`models.config.slotted_scenario.SlottedScenario`; its simulation, metrics and outputs."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from blocks.joint_encoder import JointEncoder
from blocks.slot_state_estimator import SlotStateEstimator
from blocks.slotted_computed_torque_controller import SlottedComputedTorqueController
from blocks.slotted_five_bar_plant import SlottedFiveBarPlant
from blocks.slotted_trajectory_source import SlottedFiveBarTrajectorySource
from blocks.state_estimator import FiveBarStateEstimator
from diagrams.closed_loop import (
    ClosedLoop,
    ClosedLoopRun,
    add_loggers,
    common_metrics,
    max_or_nan,
)
from diagrams.five_bar_diagram import LOG_COLUMNS, connect_five_bar_loop, loop_signals
from diagrams.visualization import add_closed_loop_visualizer
from models.config.sections import ScenarioSetup
from models.config.slotted_scenario import SlottedScenario
from models.control.lpjts import planned_lpjts_torque
from models.planning.lpjts_trajectory import ArchTrajectory

#: The plant subsystem's name.
PLANT_NAME = "slotted_five_bar_plant"

#: Logged signals: name → (subsystem, output port). ``measured_slot_state`` only with the
#: slot encoder.
LOGGED_SIGNALS = {
    **loop_signals(PLANT_NAME, diagnostics=("sigma_p", "sigma_s")),
    "passive_joint_state": (PLANT_NAME, "passive_joint_state"),
    "measured_slot_state": ("slot_encoder", "measured_joint_state"),
    "desired_passive_joint_state": ("trajectory_source", "desired_passive_joint_state"),
    "estimated_passive_joint_state": ("slot_state_estimator", "estimated_passive_joint_state"),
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


def build_slotted_five_bar_diagram(setup: ScenarioSetup | SlottedScenario, *,
                                   log_signals: bool = True,
                                   log_period: float | None = None,
                                   meshcat=None) -> ClosedLoop:
    """Wire trajectory source → controller → plant → encoders → estimators → controller.

    ``setup``: a validated setup (:meth:`SlottedScenario.validate`; a scenario is
    validated here). ``log_period`` [s] defaults to the control period (1 ms when
    continuous); ``log_signals=False`` leaves the loggers out.

    Subsystem names: ``trajectory_source``, ``slotted_five_bar_plant``
    (:class:`SlottedFiveBarPlant`), ``joint_encoder``, ``slot_joint_state`` (``[θ, θ̇]``
    of the plant's ``passive_joint_state``) and ``slot_encoder`` (a one-joint
    :class:`blocks.joint_encoder.JointEncoder`), both absent with
    ``sensors.theta_source = reference``, ``state_estimator`` (the five-bar's FGM
    estimator), ``slot_state_estimator``, ``controller``, and the loggers of
    :func:`diagrams.closed_loop.add_loggers` for :data:`LOGGED_SIGNALS` (and
    ``model_correction``, the correction δ, for a ``robust_tracking`` controller).

    With ``visualization.meshcat`` (or a ``meshcat`` given) the run is drawn live, the
    guide turning with the plant's ``θ``
    (:func:`diagrams.visualization.add_closed_loop_visualizer`; the loop's ``meshcat``).
    """
    if isinstance(setup, SlottedScenario):
        setup = setup.validate()
    robot, trajectory, sensors = setup.robot, setup.trajectory, setup.sensors
    period = setup.period
    start = trajectory.reference(0.0)
    builder = DiagramBuilder()
    add = builder.AddNamedSystem
    source = add("trajectory_source", SlottedFiveBarTrajectorySource(trajectory=trajectory))
    plant = add(PLANT_NAME, SlottedFiveBarPlant(robot=robot,
                                                initial_passive_position=start.passive))
    encoder = add("joint_encoder", JointEncoder(
        period=period, counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples, initial_joint_state=(*start.q, 0.0, 0.0),
        offsets=sensors.encoder_offsets))
    estimator = add("state_estimator", FiveBarStateEstimator(
        robot=robot.five_bar, period=period,
        initial_assembly_mode=trajectory.report.assembly_mode,
        initial_end_effector_position=start.x))
    slot_estimator = add("slot_state_estimator", SlotStateEstimator(
        robot=robot, theta_source=sensors.theta_source, epsilon=sensors.theta_epsilon))
    controller = add("controller", SlottedComputedTorqueController(
        law=setup.law, period=period, torque_limit=setup.controller.torque_limit))

    connect_five_bar_loop(builder, source=source, plant=plant, encoder=encoder,
                          estimator=estimator, controller=controller)
    connect = builder.Connect
    connect(estimator.GetOutputPort("estimated_end_effector_state"),
            slot_estimator.GetInputPort("estimated_end_effector_state"))
    if sensors.theta_source == "slot_encoder":
        selector = np.zeros((2, 4))
        selector[0, 0] = selector[1, 2] = 1.0
        slot_joint = add("slot_joint_state", MatrixGain(selector))  # [θ, θ̇] of [θ, ρ, θ̇, ρ̇]
        slot_encoder = add("slot_encoder", JointEncoder(
            period=period, counts_per_revolution=sensors.slot_counts_per_revolution,
            delay_samples=sensors.delay_samples, initial_joint_state=(start.passive[0], 0.0),
            num_joints=1))
        connect(plant.GetOutputPort("passive_joint_state"), slot_joint.get_input_port())
        connect(slot_joint.get_output_port(), slot_encoder.GetInputPort("joint_state"))
        connect(slot_encoder.GetOutputPort("measured_joint_state"),
                slot_estimator.GetInputPort("measured_slot_state"))
    else:
        connect(source.GetOutputPort("desired_passive_joint_state"),
                slot_estimator.GetInputPort("desired_passive_joint_state"))
    connect(slot_estimator.GetOutputPort("estimated_passive_joint_state"),
            controller.GetInputPort("estimated_passive_joint_state"))

    signals = dict(LOGGED_SIGNALS)
    if controller.HasOutputPort("model_correction"):  # robust_tracking's δ
        signals["model_correction"] = ("controller", "model_correction")
    loggers = add_loggers(builder, signals if log_signals else {},
                          log_period or setup.log_period)
    if meshcat is not None or setup.scenario.visualization.meshcat:
        meshcat = add_closed_loop_visualizer(builder, setup=setup, plant=plant,
                                             meshcat=meshcat).meshcat
    diagram = builder.Build()
    diagram.set_name(f"slotted_five_bar_closed_loop[{setup.name}]")
    return ClosedLoop(diagram=diagram, setup=setup, plant_name=PLANT_NAME, loggers=loggers,
                      meshcat=meshcat)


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
            result = planned_lpjts_torque(robot, p, v, a, kind=kind, projection=projection,
                                            epsilon_p=epsilon_p, epsilon_s=epsilon_s)
            rows.append(np.asarray(result.torque, float))
        except ZeroDivisionError:
            rows.append(np.full(2, np.nan))
    return np.array(rows).reshape(-1, 2)


def slotted_metrics(closed_loop: ClosedLoop, log: dict, run: ClosedLoopRun) -> dict:
    """The metrics of ``metrics.json`` for the slotted five-bar: the common keys
    (:func:`diagrams.closed_loop.common_metrics`; crossings are the sign changes of ``ρ``;
    ``min_inverse_condition`` is ``min 1/κ(Jd) = min |ρ|`` [m]), plus:

    - ``projection``, ``theta_source``, ``violates_criterion``: what was run;
    - ``max_theta_error_rad``, ``max_rho_error_m``: passive-joint tracking;
    - ``inverse_dynamics_peak_torque_Nm``: peak of the exact inverse dynamics (12) on the
      planned arch at the log times (``None`` for a criterion-violating arch, where it is
      unbounded), and ``peak_torque_ratio`` = ``peak_torque_Nm`` over it;
    - ``planned_robust_peak_torque_Nm``: the controller's law on the planned arch;
    - ``crossing_window_max_cartesian_error_m``: tracking lost over the crossing window
      ``[t_s − half_window, t_s + half_window]`` and after it until the arch's end;
    - ``end_error_m``: ``|x(T) − x_d(T)|`` at the arch's end ``T``.
    """
    setup = closed_loop.setup
    trajectory, config = setup.trajectory, setup.controller
    spec = trajectory.specification
    t = log["t"]
    passive, passive_d = log["passive_joint_state"], log["desired_passive_joint_state"]
    arch_end = trajectory.duration
    metrics = common_metrics(
        closed_loop, log, run, crossing_signal=passive[:, 1],
        planned_crossings=[(trajectory.crossing_time, spec.half_window)],
        leg_ends=[(arch_end, trajectory.reference(arch_end).x)],
        final_target=trajectory.reference(arch_end).x,
        friction_model=setup.controller_model)
    cartesian_error = np.linalg.norm(log["desired_end_effector_state"][:, :2]
                                     - log["end_effector_state"][:, :2], axis=1)
    window = (trajectory.crossing_time - spec.half_window <= t) & (t <= arch_end)
    planned_times = t[t <= arch_end]
    violating = trajectory.report.violates_criterion
    exact = planned_inverse_dynamics(trajectory, planned_times) if not violating else None
    exact_peak = max_or_nan(np.abs(exact[np.isfinite(exact)])) if exact is not None else math.nan
    law = setup.law
    # On the plan (no tracking error, δ = 0, nothing to predict) robust_tracking is the
    # robust law with its slot_share projection.
    planned_robust = planned_inverse_dynamics(
        trajectory, planned_times, kind="classical" if law.kind == "classical" else "robust",
        projection=law.projection, epsilon_p=config.epsilon_p, epsilon_s=config.epsilon_s)
    peak = metrics["peak_torque_Nm"]
    metrics.update({
        "projection": law.projection,
        "theta_source": setup.sensors.theta_source,
        "violates_criterion": bool(violating),
        "max_theta_error_rad": max_or_nan(np.abs(passive_d[:, 0] - passive[:, 0])),
        "max_rho_error_m": max_or_nan(np.abs(passive_d[:, 1] - passive[:, 1])),
        "crossing_window_max_cartesian_error_m": max_or_nan(cartesian_error[window]),
        "inverse_dynamics_peak_torque_Nm": exact_peak,
        "peak_torque_ratio": peak / exact_peak if exact_peak > 0 else math.nan,
        "planned_robust_peak_torque_Nm": max_or_nan(np.abs(planned_robust[np.isfinite(
            planned_robust)])),
        "end_error_m": metrics["leg_end_errors_m"][0],
    })
    return metrics
