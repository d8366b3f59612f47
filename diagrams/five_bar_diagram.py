"""The closed loop of the paper's experiment as one Drake Diagram, built from a validated
five-bar setup; its metrics and log columns."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.crossing_supervisor import CrossingSupervisor
from blocks.crossing_validator import CrossingValidator
from blocks.five_bar_plant import FiveBarPlant
from blocks.joint_encoder import JointEncoder
from blocks.state_estimator import FiveBarStateEstimator
from blocks.trajectory_source import FiveBarTrajectorySource
from diagrams.closed_loop import ClosedLoop, ClosedLoopRun, add_loggers, common_metrics
from diagrams.multibody_five_bar import build_multibody_five_bar
from diagrams.tvlqr import make_tvlqr_controller
from diagrams.validation_metrics import (
    crossing_validation_records,
    retry_record,
    validation_failure,
)
from diagrams.visualization import add_closed_loop_visualizer
from models.config.scenario import Scenario
from models.config.sections import ScenarioSetup
from models.estimation.crossing_validation import ValidationSettings
from models.estimation.forward_geometry import (
    branch_separation_at_margin,
    locus_margin_tolerance,
)

#: The plant subsystem's name.
PLANT_NAME = "five_bar_plant"

def loop_signals(plant_name: str, diagnostics=("sigma", "sigma_s")) -> dict:
    """The signals every five-bar-based loop logs: name → (subsystem, output port), for a
    plant named ``plant_name`` and the controller's ``diagnostics`` ports (besides its
    torques and ``inverse_condition``)."""
    return {
        "joint_state": (plant_name, "joint_state"),
        "end_effector_state": (plant_name, "end_effector_state"),
        "assembly_mode": (plant_name, "assembly_mode"),
        "measured_joint_state": ("joint_encoder", "measured_joint_state"),
        "desired_state": ("trajectory_source", "desired_state"),
        "desired_acceleration": ("trajectory_source", "desired_acceleration"),
        "desired_end_effector_state": ("trajectory_source", "desired_end_effector_state"),
        "planned_assembly_mode": ("trajectory_source", "planned_assembly_mode"),
        "estimated_end_effector_state": ("state_estimator", "estimated_end_effector_state"),
        "estimated_assembly_mode": ("state_estimator", "assembly_mode"),
        "actuation": ("controller", "actuation"),
        "demanded_actuation": ("controller", "demanded_actuation"),
        **{name: ("controller", name) for name in diagnostics},
        "inverse_condition": ("controller", "inverse_condition"),
    }


#: Signals of the log computed after the run from the logged ones and the plan
#: (:func:`derived_signals`) rather than evaluated at every tick only to be logged; the
#: blocks keep their ports. The references are functions of time: the sampled trajectory
#: source holds, once a sample's updates are done, the next sample's references, so its
#: ports are not what a logger sampling after those updates should record.
DERIVED_SIGNALS = ("assembly_mode", "planned_assembly_mode", "desired_state",
                   "desired_acceleration", "desired_end_effector_state")

#: Logged signals of the five-bar's loop: name → (subsystem, output port); those of the
#: crossing validator and supervisor only when they are in the loop.
LOGGED_SIGNALS = {
    **{name: port for name, port in loop_signals(PLANT_NAME).items()
       if name not in DERIVED_SIGNALS},
    "crossing_validated": ("crossing_validator", "crossing_validated"),
    "validated_assembly_mode": ("crossing_validator", "validated_assembly_mode"),
    "validation_confidence": ("crossing_validator", "confidence"),
    "validation_log_likelihood_ratio": ("crossing_validator", "log_likelihood_ratio"),
    "verdict_window": ("crossing_validator", "verdict_window"),
    "supervisor_state": ("crossing_supervisor", "supervisor_state"),
}

_JOINTS = [("q11", "rad"), ("q21", "rad"), ("q11_dot", "rad/s"), ("q21_dot", "rad/s")]
_END_EFFECTOR = [("x", "m"), ("y", "m"), ("x_dot", "m/s"), ("y_dot", "m/s")]
#: CSV/npz columns: (column name, unit, logged signal, index in the signal's vector).
LOG_COLUMNS = (
    [("t", "s", "t", None)]
    + [(n, u, "joint_state", i) for i, (n, u) in enumerate(_JOINTS)]
    + [(n, u, "end_effector_state", i) for i, (n, u) in enumerate(_END_EFFECTOR)]
    + [("assembly_mode", "1", "assembly_mode", 0)]
    + [(f"measured_{n}", u, "measured_joint_state", i) for i, (n, u) in enumerate(_JOINTS)]
    + [(f"desired_{n}", u, "desired_state", i) for i, (n, u) in enumerate(_JOINTS)]
    + [(f"desired_{n}", "rad/s^2", "desired_acceleration", i)
       for i, n in enumerate(["q11_ddot", "q21_ddot"])]
    + [(f"desired_{n}", u, "desired_end_effector_state", i)
       for i, (n, u) in enumerate(_END_EFFECTOR)]
    + [("planned_assembly_mode", "1", "planned_assembly_mode", 0)]
    + [(f"estimated_{n}", u, "estimated_end_effector_state", i)
       for i, (n, u) in enumerate(_END_EFFECTOR)]
    + [("estimated_assembly_mode", "1", "estimated_assembly_mode", 0)]
    + [("tau11", "N*m", "actuation", 0), ("tau21", "N*m", "actuation", 1),
       ("demanded_tau11", "N*m", "demanded_actuation", 0),
       ("demanded_tau21", "N*m", "demanded_actuation", 1),
       ("sigma", "1", "sigma", 0), ("sigma_s", "1", "sigma_s", 0),
       ("inverse_condition", "1", "inverse_condition", 0)]
    # The crossing validator and the supervisor (sampled loops; the writers keep only
    # the columns whose signal was logged).
    + [("crossing_validated", "1", "crossing_validated", 0),
       ("validated_assembly_mode", "1", "validated_assembly_mode", 0),
       ("validation_confidence", "1", "validation_confidence", 0),
       ("validation_log_likelihood_ratio", "1", "validation_log_likelihood_ratio", 0),
       ("verdict_window", "1", "verdict_window", 0)]
    + [(f"supervisor_{n}", u, "supervisor_state", i) for i, (n, u) in enumerate(
        [("active", "1"), ("hold_time", "s"), ("hold_x", "m"), ("hold_y", "m"),
         ("hold_mode", "1")])]
)


def build_five_bar_diagram(setup: ScenarioSetup | Scenario, *, plant=None,
                           log_signals: bool = True, log_period: float | None = None,
                           meshcat=None) -> ClosedLoop:
    """Wire trajectory source → controller → plant → encoder → estimator → controller.

    ``setup``: a validated setup (:meth:`models.config.scenario.Scenario.validate`); a
    :class:`Scenario` is validated here. ``plant`` overrides the plant system (it must
    have the ports of :class:`blocks.five_bar_plant.FiveBarPlant`); by default
    ``simulation.plant`` chooses. ``log_signals=False`` leaves the loggers out
    (analysis). ``log_period`` [s] defaults to the control period (1 ms when continuous).

    Subsystem names: ``trajectory_source``, ``five_bar_plant``, ``joint_encoder``,
    ``state_estimator``, ``controller``, and ``log_multiplexer`` with ``signal_log``
    logging every entry of :data:`LOGGED_SIGNALS` (and ``model_correction``, the
    ``robust_tracking`` law's δ, when the controller has it; not a ``log.csv`` column).

    With ``visualization.meshcat`` (or a ``meshcat`` given) the run is drawn live
    (:func:`diagrams.visualization.add_closed_loop_visualizer`; the loop's ``meshcat``).
    """
    if isinstance(setup, Scenario):
        setup = setup.validate()
    scenario, robot, trajectory = setup.scenario, setup.robot, setup.trajectory
    period = setup.period
    start = trajectory.position(0.0)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory_source",
                                    FiveBarTrajectorySource(trajectory=trajectory,
                                                            period=period))
    visualize = meshcat is not None or scenario.visualization.meshcat
    plant = builder.AddNamedSystem(PLANT_NAME, plant if plant is not None
                                   else _make_plant(setup, start, scene_graph=visualize))
    q_start = robot.inverse_geometry(start)
    sensors = setup.sensors
    encoder = builder.AddNamedSystem("joint_encoder", JointEncoder(
        period=period, counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples, initial_joint_state=(*q_start, 0.0, 0.0),
        offsets=sensors.encoder_offsets))
    estimator_config = scenario.estimator
    estimator = builder.AddNamedSystem("state_estimator", FiveBarStateEstimator(
        robot=setup.controller_model, period=period,
        initial_assembly_mode=trajectory.initial_assembly_mode,
        initial_end_effector_position=start, epsilon=setup.controller.epsilon,
        kernel_velocity=estimator_config.kernel_velocity,
        ambiguity_distance=ambiguity_distance(setup),
        max_anchor_age=estimator_config.max_anchor_age))
    if setup.controller.kind == "tvlqr":
        controller = builder.AddNamedSystem("controller", make_tvlqr_controller(setup))
    else:
        controller = builder.AddNamedSystem(
            "controller", SingularityRobustComputedTorqueController(
                law=setup.law, period=period, torque_limit=setup.controller.torque_limit,
                retry_law=setup.retry_law))
    supervisor = (_add_crossing_validation(builder, setup, encoder=encoder,
                                           controller=controller)
                  if setup.scenario.supervisor.validation else None)
    connect_five_bar_loop(builder, source=source, plant=plant, encoder=encoder,
                          estimator=estimator, controller=controller, supervisor=supervisor)
    signals = dict(LOGGED_SIGNALS)
    if encoder.is_pass_through:  # what the encoder would copy (see connect_five_bar_loop)
        signals["measured_joint_state"] = (PLANT_NAME, "joint_state")
    if controller.HasOutputPort("model_correction"):  # robust_tracking's δ
        signals["model_correction"] = ("controller", "model_correction")
    loggers = add_loggers(builder, signals if log_signals else {},
                          log_period or setup.log_period)
    if visualize:
        meshcat = add_closed_loop_visualizer(builder, setup=setup, plant=plant,
                                             meshcat=meshcat).meshcat
    diagram = builder.Build()
    diagram.set_name(f"five_bar_closed_loop[{setup.name}]")
    return ClosedLoop(diagram=diagram, setup=setup, plant_name=PLANT_NAME, loggers=loggers,
                      meshcat=meshcat, derived_signals=derived_signals(setup))


def locus_tolerance(setup: ScenarioSetup) -> float:
    """The largest error [m] of the controller model's locus margin that the declared
    calibration bounds (``controller.uncertainty`` ``geometry``, ``encoder_offset``; both 0
    by default) allow, (G) of :mod:`models.estimation.forward_geometry`."""
    declared = setup.controller.uncertainty
    return locus_margin_tolerance(setup.controller_model, geometry=declared.geometry,
                                  encoder_offset=declared.encoder_offset)


def ambiguity_distance(setup: ScenarioSetup) -> float:
    """The estimator's ambiguity distance [m]: ``estimator.ambiguity_distance``, widened to
    the branch separation the model shows where the robot may be on its own locus
    (:func:`locus_tolerance`; without calibration bounds, the key's value)."""
    tolerance = locus_tolerance(setup)
    widest = branch_separation_at_margin(setup.controller_model, tolerance) \
        if tolerance > 0.0 else 0.0
    return max(float(setup.scenario.estimator.ambiguity_distance), widest)


def derived_signals(setup: ScenarioSetup) -> dict:
    """The :data:`DERIVED_SIGNALS` as functions of the log (see
    :attr:`diagrams.closed_loop.ClosedLoop.derived_signals`), the same values the ports
    give: the plant's ``assembly_mode`` ``sign det A`` of the logged end-effector and
    joint state, the source's ``planned_assembly_mode`` and references the plan's at the
    sample times (:meth:`CrossingTrajectory.reference_table`, the function of time the
    source's ports sample)."""
    robot, trajectory = setup.robot, setup.trajectory

    def assembly_mode(log):
        x, q = log["end_effector_state"][:, :2], log["joint_state"][:, :2]
        return np.sign(robot.det_A_samples(x, q)).reshape(-1, 1)

    def planned_assembly_mode(log):
        return np.array([float(trajectory.assembly_mode(t))
                         for t in log["t"].tolist()]).reshape(-1, 1)

    tables = {}

    def references(rows):
        def derive(log):
            t = log["t"]
            if tables.get("t") is not t:  # one pass over the plan for the three signals
                tables["t"] = t
                tables["rows"] = np.array([trajectory.reference_table(v)
                                           for v in t.tolist()]).reshape(-1, 6, 2)
            return tables["rows"][:, rows].reshape(len(t), 2 * (rows.stop - rows.start))
        return derive

    return {"assembly_mode": assembly_mode, "planned_assembly_mode": planned_assembly_mode,
            "desired_state": references(slice(3, 5)),
            "desired_acceleration": references(slice(5, 6)),
            "desired_end_effector_state": references(slice(0, 2))}


def _add_crossing_validation(builder, setup: ScenarioSetup, *, encoder, controller):
    """The crossing validator (``crossing_validator``: encoders and commanded torque only,
    on the controller's model) and, when ``supervisor.reaction`` is not none, the
    supervisor (``crossing_supervisor``) it drives; returns the supervisor or ``None``."""
    trajectory, sensors = setup.trajectory, setup.sensors
    crossings = list(getattr(trajectory, "crossings", []))
    margin = setup.scenario.supervisor.acceleration_margin
    tolerance = locus_tolerance(setup)
    cue = setup.scenario.supervisor.kinematic_cue
    if cue == "auto":  # the reckoned cue, unless calibration bounds would silence it
        cue = "ballistic" if tolerance > 0.0 else "reckoned"
    validator = builder.AddNamedSystem("crossing_validator", CrossingValidator(
        model=setup.controller_model, windows=[c.window for c in crossings],
        planned_modes=[trajectory.assembly_mode(c.window[1]) for c in crossings],
        period=setup.period, counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples,
        initial_assembly_mode=trajectory.initial_assembly_mode,
        settings=ValidationSettings(
            period=setup.period, counts_per_revolution=sensors.encoder_counts_per_revolution,
            locus_tolerance=tolerance,
            calibration_geometry=setup.controller.uncertainty.geometry,
            calibration_encoder_offset=setup.controller.uncertainty.encoder_offset,
            **({} if cue == "reckoned" else {"reckoning_llr_limit": 0.0})),
        acceleration_bound=(margin * trajectory.peak_joint_acceleration(setup.period)
                            if margin > 0.0 and crossings else None)))
    builder.Connect(encoder.GetOutputPort("measured_joint_state"),
                    validator.GetInputPort("measured_joint_state"))
    builder.Connect(controller.GetOutputPort("actuation"), validator.GetInputPort("actuation"))
    reaction = setup.scenario.supervisor.reaction
    if reaction == "none":
        return None
    law = setup.retry_law  # the retries' law (None: the controller's; never with a TVLQR)
    supervisor = builder.AddNamedSystem("crossing_supervisor", CrossingSupervisor(
        robot=setup.controller_model, reaction=reaction, period=setup.period,
        epsilon=setup.controller.epsilon,
        stop_deceleration=setup.scenario.supervisor.stop_deceleration, plan=trajectory,
        retry_time_scale=setup.scenario.supervisor.retry_time_scale,
        max_retries=setup.scenario.supervisor.max_retries,
        retry_epsilon=None if law is None else law.epsilon))
    for name in ("crossing_validated", "validated_assembly_mode", "verdict_window"):
        builder.Connect(validator.GetOutputPort(name), supervisor.GetInputPort(name))
    if law is not None:
        builder.Connect(supervisor.GetOutputPort("law_selection"),
                        controller.GetInputPort("law_selection"))
    return supervisor


def connect_five_bar_loop(builder, *, source, plant, encoder, estimator, controller,
                          supervisor=None):
    """The wiring every five-bar-based loop shares, by port name: plant → encoder →
    estimator → controller → plant, with the references of ``source`` to the estimator
    (desired end-effector state) and the controller (desired joint state and acceleration).
    A ``supervisor`` (:class:`blocks.crossing_supervisor.CrossingSupervisor`) sits between
    the references and the end-effector estimate on one side and the controller and the
    estimator's desired end-effector state on the other (it also reads the measured
    joints; it passes the plan's references on until it acts).

    Pure copies are wired around (same values, one Python call a tick less each): the
    readers of the encoder's ``measured_joint_state`` read the plant's ``joint_state``
    when the encoder is ideal without offsets (``JointEncoder.is_pass_through``), and the
    controller's ``estimated_state`` (the estimator's copy of its measured joints) reads
    the measured joint state itself.
    """
    connect = builder.Connect
    connect(plant.GetOutputPort("joint_state"), encoder.GetInputPort("joint_state"))
    measured = (plant.GetOutputPort("joint_state") if encoder.is_pass_through
                else encoder.GetOutputPort("measured_joint_state"))
    connect(measured, estimator.GetInputPort("measured_joint_state"))
    connect(measured, controller.GetInputPort("estimated_state"))
    references = source if supervisor is None else supervisor
    end_effector = estimator if supervisor is None else supervisor
    connect(references.GetOutputPort("desired_end_effector_state"),
            estimator.GetInputPort("desired_end_effector_state"))
    if supervisor is not None:
        connect(measured, supervisor.GetInputPort("measured_joint_state"))
        connect(estimator.GetOutputPort("estimated_end_effector_state"),
                supervisor.GetInputPort("estimated_end_effector_state"))
        for name in ("desired_state", "desired_acceleration", "desired_end_effector_state"):
            connect(source.GetOutputPort(name), supervisor.GetInputPort(name))
    connect(end_effector.GetOutputPort("estimated_end_effector_state"),
            controller.GetInputPort("estimated_end_effector_state"))
    for name in ("desired_state", "desired_acceleration"):
        connect(references.GetOutputPort(name), controller.GetInputPort(name))
    connect(controller.GetOutputPort("actuation"), plant.GetInputPort("actuation"))


def _make_plant(setup: ScenarioSetup, start, *, scene_graph: bool = False):
    simulation = setup.simulation
    if simulation.plant == "multibody":
        return build_multibody_five_bar(robot=setup.robot, initial_end_effector_position=start,
                                        time_step=simulation.plant_time_step(),
                                        scene_graph=scene_graph)
    return FiveBarPlant(robot=setup.robot, initial_end_effector_position=start,
                        type1_margin=simulation.plant_type1_margin())


def five_bar_metrics(closed_loop: ClosedLoop, log: dict, run: ClosedLoopRun) -> dict:
    """The metrics of ``metrics.json`` for the five-bar (:func:`common_metrics`):
    crossings are the sign changes of the true ``det A``, each within its window's half
    width of the planned sign change; the assembly-mode estimate is compared where
    ``1/κ(A) > 0.02`` (on the locus both modes are the same point)."""
    setup = closed_loop.setup
    robot, trajectory = setup.robot, setup.trajectory
    n = len(log["t"])
    x = log["end_effector_state"][:, :2]
    det_a = robot.det_A_samples(x) if n else np.zeros(0)
    crossings = getattr(trajectory, "crossings", [])
    planned = [(c.sign_change_time, 0.5 * (c.window[1] - c.window[0])) for c in crossings]
    leg_ends = [(t_end, leg.end) for (_, t_end), leg in zip(
        getattr(trajectory, "leg_times", []), getattr(trajectory, "legs", []), strict=False)]
    duration = trajectory.duration
    final_target = trajectory.position(run.simulated_time if np.isinf(duration) else duration)
    inverse_condition = log["inverse_condition"][:, 0]
    metrics = common_metrics(
        closed_loop, log, run, crossing_signal=det_a, planned_crossings=planned,
        leg_ends=leg_ends, final_target=final_target, friction_model=setup.controller_model,
        clear_of_singularity=np.isfinite(inverse_condition) & (inverse_condition > 0.02))
    if not setup.scenario.supervisor.validation:
        return metrics
    records = crossing_validation_records(trajectory, log)
    metrics["crossing_validation"] = records
    supervisor = (closed_loop.subsystem("crossing_supervisor")
                  if closed_loop.diagram.HasSubsystemNamed("crossing_supervisor") else None)
    retry = retry_record(supervisor, log)
    if retry is not None:
        section = (setup.scenario.supervisor.retry_controller(setup.controller)
                   or setup.controller)
        retry.update(epsilon=section.epsilon, epsilon_s=section.epsilon_s,
                     natural_frequency=section.natural_frequency)
    if setup.scenario.supervisor.reaction == "replan":
        metrics["retry"] = retry
        for record in records:  # the robot follows the retry's plan there, not this one
            record["superseded_by_retry"] = bool(
                retry is not None and retry["start_time_s"] is not None
                and record["crossing"] > retry["crossing"])
    not_validated = validation_failure(records, log, retry)
    if not_validated is not None:
        metrics["success"] = False
        metrics["failure"] = (not_validated if metrics["failure"] is None
                              else f"{not_validated}; {metrics['failure']}")
    return metrics
