"""The closed loop of the paper's experiment as one Drake Diagram, built from a scenario."""

from __future__ import annotations

from dataclasses import dataclass, field

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.five_bar_plant import FiveBarPlant
from blocks.joint_encoder import JointEncoder
from blocks.state_estimator import FiveBarStateEstimator
from blocks.trajectory_source import FiveBarTrajectorySource
from models.config.scenario import Scenario
from models.planning.trajectory import CrossingTrajectory, HoldPosition

#: Logged signals: name → (subsystem, output port).
LOGGED_SIGNALS = {
    "joint_state": ("five_bar_plant", "joint_state"),
    "end_effector_state": ("five_bar_plant", "end_effector_state"),
    "assembly_mode": ("five_bar_plant", "assembly_mode"),
    "measured_joint_state": ("joint_encoder", "measured_joint_state"),
    "desired_state": ("trajectory_source", "desired_state"),
    "desired_acceleration": ("trajectory_source", "desired_acceleration"),
    "desired_end_effector_state": ("trajectory_source", "desired_end_effector_state"),
    "planned_assembly_mode": ("trajectory_source", "planned_assembly_mode"),
    "estimated_end_effector_state": ("state_estimator", "estimated_end_effector_state"),
    "estimated_assembly_mode": ("state_estimator", "assembly_mode"),
    "actuation": ("controller", "actuation"),
    "demanded_actuation": ("controller", "demanded_actuation"),
    "sigma": ("controller", "sigma"),
    "sigma_s": ("controller", "sigma_s"),
    "inverse_condition": ("controller", "inverse_condition"),
}


@dataclass
class FiveBarClosedLoop:
    """A built closed loop: the Diagram, its named subsystems and loggers."""

    diagram: Diagram
    scenario: Scenario
    trajectory: CrossingTrajectory | HoldPosition
    subsystems: dict = field(default_factory=dict)
    loggers: dict = field(default_factory=dict)

    def subsystem(self, name: str):
        return self.diagram.GetSubsystemByName(name)


def build_five_bar_diagram(scenario: Scenario, *, trajectory=None, log_period=None,
                           plant=None, log_signals: bool = True,
                           robot=None) -> FiveBarClosedLoop:
    """Wire trajectory source → controller → plant → encoder → estimator → controller.

    ``trajectory`` defaults to the scenario's plan (validated); a
    :class:`models.planning.trajectory.HoldPosition` regulates at a point. ``log_period`` [s]
    defaults to the control period (1 ms when continuous). ``plant`` overrides the
    plant system (it must have the ports of :class:`blocks.five_bar_plant.FiveBarPlant`);
    by default the scenario's ``simulation.plant`` chooses. ``log_signals=False`` leaves
    the loggers out (analysis). ``robot`` overrides the scenario's robot (plant and
    estimator; the controller's model is ``robot`` scaled by the scenario's model_scale).

    Subsystem names: ``trajectory_source``, ``five_bar_plant``, ``joint_encoder``,
    ``state_estimator``, ``controller``, and ``log_multiplexer`` with ``signal_log`` logging
    every entry of :data:`LOGGED_SIGNALS` (see :func:`add_loggers`).
    """
    trajectory = trajectory if trajectory is not None else scenario.validate()
    robot = robot or scenario.five_bar()
    controller_config = scenario.controller
    period = controller_config.period
    start = trajectory.position(0.0)
    builder = DiagramBuilder()
    subsystems = {}

    def add(system, name):
        system.set_name(name)
        subsystems[name] = builder.AddSystem(system)
        return subsystems[name]

    source = add(FiveBarTrajectorySource(trajectory=trajectory), "trajectory_source")
    if plant is None:
        plant = _make_plant(scenario, robot, start)
    plant = add(plant, "five_bar_plant")
    q_start = robot.inverse_geometry(start)
    encoder = add(JointEncoder(period=period,
                               counts_per_revolution=scenario.sensors.encoder_counts_per_revolution,
                               delay_samples=scenario.sensors.delay_samples,
                               initial_joint_state=(*q_start, 0.0, 0.0)), "joint_encoder")
    estimator = add(FiveBarStateEstimator(robot=robot, period=period,
                                          initial_assembly_mode=trajectory.initial_assembly_mode,
                                          initial_end_effector_position=start,
                                          epsilon=controller_config.epsilon,
                                          kernel_velocity=scenario.estimator.kernel_velocity,
                                          ambiguity_distance=scenario.estimator.ambiguity_distance,
                                          max_anchor_age=scenario.estimator.max_anchor_age),
                    "state_estimator")
    controller = add(SingularityRobustComputedTorqueController(
        law=scenario.control_law(robot), period=period,
        torque_limit=controller_config.torque_limit), "controller")

    connect_five_bar_loop(builder, source=source, plant=plant, encoder=encoder,
                          estimator=estimator, controller=controller)
    loggers = add_loggers(builder, subsystems, LOGGED_SIGNALS if log_signals else {},
                          log_period or (period if period > 0.0 else 1e-3))
    diagram = builder.Build()
    diagram.set_name(f"five_bar_closed_loop[{scenario.name}]")
    return FiveBarClosedLoop(diagram=diagram, scenario=scenario, trajectory=trajectory,
                             subsystems=subsystems, loggers=loggers)


def connect_five_bar_loop(builder, *, source, plant, encoder, estimator, controller):
    """The wiring every five-bar-based loop shares, by port name: plant → encoder →
    estimator → controller → plant, with the references of ``source`` to the estimator
    (desired end-effector state) and the controller (desired joint state and acceleration).
    """
    connect = builder.Connect
    connect(plant.GetOutputPort("joint_state"), encoder.GetInputPort("joint_state"))
    connect(encoder.GetOutputPort("measured_joint_state"),
            estimator.GetInputPort("measured_joint_state"))
    connect(source.GetOutputPort("desired_end_effector_state"),
            estimator.GetInputPort("desired_end_effector_state"))
    for name in ("estimated_state", "estimated_end_effector_state"):
        connect(estimator.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("desired_state", "desired_acceleration"):
        connect(source.GetOutputPort(name), controller.GetInputPort(name))
    connect(controller.GetOutputPort("actuation"), plant.GetInputPort("actuation"))


def add_loggers(builder, subsystems: dict, signals: dict, period: float) -> dict:
    """Log each ``signal: (subsystem, port)`` of ``signals`` whose subsystem is in
    ``subsystems`` every ``period`` [s]: the ports are gathered by a ``Multiplexer``
    (``log_multiplexer``) into one ``VectorLogSink`` (``signal_log``); one logging event
    per sample instead of one per signal, about 30 µs a tick cheaper at 1 kHz. Returns
    ``{signal: (logger, start, size)}``, the slice of the logged vector each signal is;
    :func:`logged` reads them back."""
    ports = [(signal, subsystems[name].GetOutputPort(port))
             for signal, (name, port) in signals.items() if name in subsystems]
    if not ports:
        return {}
    multiplexer = builder.AddSystem(Multiplexer([port.size() for _, port in ports]))
    multiplexer.set_name("log_multiplexer")
    for index, (_, port) in enumerate(ports):
        builder.Connect(port, multiplexer.get_input_port(index))
    logger = LogVectorOutput(multiplexer.get_output_port(), builder, period)
    logger.set_name("signal_log")
    layout, start = {}, 0
    for signal, port in ports:
        layout[signal] = (logger, start, port.size())
        start += port.size()
    return layout


def _make_plant(scenario: Scenario, robot, start):
    if scenario.simulation.plant == "multibody":
        from diagrams.multibody_five_bar import build_multibody_five_bar

        return build_multibody_five_bar(robot=robot, initial_end_effector_position=start)
    return FiveBarPlant(robot=robot, initial_end_effector_position=start,
                        type1_margin=scenario.simulation.type1_margin)


def logged(closed_loop: FiveBarClosedLoop, context) -> dict:
    """The logs as arrays: ``{"t": (n,), signal: (n, size)}`` (rows are samples)."""
    data = {}
    for signal, (logger, start, size) in closed_loop.loggers.items():
        log = logger.FindLog(context)
        data.setdefault("t", log.sample_times().copy())
        data[signal] = log.data()[start:start + size].T.copy()
    return data
