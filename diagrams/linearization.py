"""Linearization of the five-bar closed loop with Drake's ``Linearize``, away from and
towards the Type 2 singularity.

Computed-torque control linearizes the error dynamics exactly: with a perfect model and
no friction, each joint's error obeys ``ë + Kd ė + Kp e = 0``, so the closed loop about
any regular equilibrium has the eigenvalues of ``s² + Kd s + Kp`` (twice, one pair per
joint), independently of the configuration. The functions here check that with Drake
(AutoDiffXd through every block), discretize the sampled-data loop, and map how the
poles move once σ < 1 near the singularity, where the estimator and the extended loop
closure deliberately depart from the exact model.

Drake refuses to linearize a diagram that mixes discrete and continuous state, so the
continuous-time configuration of the controller and estimator (``period = 0``) is used,
and the 1 kHz loop is composed by hand (:func:`sampled_closed_loop`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.framework import DiagramBuilder, InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import Linearize

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.five_bar_plant import FiveBarPlant
from blocks.state_estimator import FiveBarStateEstimator
from blocks.trajectory_source import FiveBarTrajectorySource
from diagrams.closed_loop import ClosedLoop
from diagrams.five_bar_diagram import build_five_bar_diagram
from models.config.scenario import Scenario
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import HoldPosition


def frictionless(robot: FiveBar) -> FiveBar:
    """The robot without friction (the exact-cancellation case of computed torque)."""
    return replace(robot, coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0))


def analysis_scenario(scenario: Scenario | None = None) -> Scenario:
    """A copy of ``scenario`` (default the paper's) with continuous-time controller and
    estimator and ideal sensors: the configuration Drake can linearize."""
    analysis = copy.deepcopy(scenario or Scenario())
    analysis.controller.period = 0.0
    analysis.sensors.encoder_counts_per_revolution = 0
    analysis.sensors.delay_samples = 0
    analysis.check()
    return analysis


def error_dynamics_roots(natural_frequency: float, damping_ratio: float) -> np.ndarray:
    """Roots of ``s² + Kd s + Kp`` with ``Kp = ω²``, ``Kd = 2ζω``."""
    kd, kp = 2.0 * damping_ratio * natural_frequency, natural_frequency**2
    return np.roots([1.0, kd, kp])


@dataclass
class ClosedLoopLinearization:
    """Continuous-time linearization about a held equilibrium ``point``.

    ``A`` (4×4) in the plant's coordinates ``[x, y, ẋ, ẏ]``; ``eigenvalues`` sorted;
    ``inverse_condition`` ``1/κ(A)`` and ``sigma``, ``sigma_s`` of the controller there.
    """

    point: np.ndarray
    A: np.ndarray
    eigenvalues: np.ndarray
    inverse_condition: float
    sigma: float
    sigma_s: float
    closed_loop: ClosedLoop


def linearize_closed_loop(point, *, scenario: Scenario | None = None,
                          with_friction: bool = False) -> ClosedLoopLinearization:
    """Linearize plant + estimator + controller (continuous time) holding ``point`` [m].

    The equilibrium is the robot at rest at ``point`` with the controller's reference held
    there (:class:`models.planning.trajectory.HoldPosition`). Friction is removed unless
    ``with_friction`` (the plant's smoothed Coulomb friction adds damping ``f_c/v`` the
    controller does not cancel, since it compensates friction on the desired velocity).
    """
    scenario = analysis_scenario(scenario)
    robot = scenario.robot.to_five_bar()
    if not with_friction:
        robot = frictionless(robot)
    closed_loop = build_five_bar_diagram(scenario.setup_for(robot, HoldPosition(robot, point)),
                                         log_signals=False)
    diagram = closed_loop.diagram
    context = diagram.CreateDefaultContext()
    linear = Linearize(diagram, context, input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput,
                       equilibrium_check_tolerance=1e-9)
    controller = closed_loop.subsystem("controller")
    controller_context = controller.GetMyContextFromRoot(context)

    def read(port):
        return float(controller.GetOutputPort(port).Eval(controller_context)[0])

    return ClosedLoopLinearization(
        point=np.asarray(point, float), A=linear.A(), eigenvalues=_sorted(np.linalg.eigvals(
            linear.A())), inverse_condition=read("inverse_condition"), sigma=read("sigma"),
        sigma_s=read("sigma_s"), closed_loop=closed_loop)


def linearize_plant(point, *, robot: FiveBar | None = None, velocity=(0.0, 0.0),
                    torque=(0.0, 0.0)):
    """Open-loop linearization of :class:`blocks.five_bar_plant.FiveBarPlant` about the
    state ``(point, velocity)`` and input ``torque``, from ``actuation`` to
    ``joint_state``. Regular on the Type 2 locus (end-effector coordinates). Returns
    Drake's ``LinearSystem`` (``A``, ``B``, ``C``, ``D``); the state is not required to
    be an equilibrium (``f0`` is the drift there)."""
    plant = FiveBarPlant(robot=robot or FiveBar.paper_prototype(),
                         initial_end_effector_position=point)
    plant.set_name("five_bar_plant")
    context = plant.CreateDefaultContext()
    plant.SetEndEffectorState(context, np.asarray(point, float), np.asarray(velocity, float))
    plant.GetInputPort("actuation").FixValue(context, np.asarray(torque, float))
    return Linearize(plant, context, input_port_index=plant.GetInputPort("actuation").get_index(),
                     output_port_index=plant.GetOutputPort("joint_state").get_index(),
                     equilibrium_check_tolerance=np.inf)


@dataclass
class SampledClosedLoop:
    """The 1 kHz loop linearized piecewise: ``x_{k+1} = M x_k`` with
    ``M = Ad + Bd K C`` (ZOH plant ``(Ad, Bd)`` from ``DiscreteTimeApproximation``, joint
    output ``C``, and ``K`` the controller-and-estimator gain from the joint state to
    the torque, applied during the period that starts at the sample as the Simulator
    does)."""

    period: float
    M: np.ndarray
    eigenvalues: np.ndarray
    continuous_eigenvalues: np.ndarray
    gain: np.ndarray


def sampled_closed_loop(point, *, scenario: Scenario | None = None,
                        period: float | None = None) -> SampledClosedLoop:
    """Discrete-time linearization of the sampled loop (frictionless) about ``point``."""
    base = scenario or Scenario()
    period = base.controller.period if period is None else float(period)
    if not period > 0.0:
        raise ValueError(f"the sampled loop needs a period > 0 s, got {period}")
    analysis = analysis_scenario(base)
    robot = frictionless(analysis.robot.to_five_bar())
    plant = linearize_plant(point, robot=robot)
    discrete_plant = DiscreteTimeApproximation(plant, period)
    gain = _controller_gain(point, analysis, robot)
    M = discrete_plant.A() + discrete_plant.B() @ gain @ plant.C()
    continuous = linearize_closed_loop(point, scenario=base)
    return SampledClosedLoop(period=period, M=M, eigenvalues=_sorted(np.linalg.eigvals(M)),
                             continuous_eigenvalues=continuous.eigenvalues, gain=gain)


def _controller_gain(point, scenario: Scenario, robot: FiveBar) -> np.ndarray:
    """``K = ∂τ/∂[q; q̇]`` of estimator + controller (continuous configuration) holding
    ``point``: Drake's ``Linearize`` of that stateless chain (its ``D`` matrix)."""
    hold = HoldPosition(robot, point)
    builder = DiagramBuilder()
    source = builder.AddSystem(FiveBarTrajectorySource(trajectory=hold))
    source.set_name("trajectory_source")
    estimator = builder.AddSystem(FiveBarStateEstimator(
        robot=robot, period=0.0, initial_assembly_mode=hold.initial_assembly_mode,
        epsilon=scenario.controller.epsilon))
    estimator.set_name("state_estimator")
    controller = builder.AddSystem(SingularityRobustComputedTorqueController(
        law=scenario.setup_for(robot, hold).law, period=0.0))
    controller.set_name("controller")
    builder.ExportInput(estimator.GetInputPort("measured_joint_state"), "measured_joint_state")
    builder.Connect(source.GetOutputPort("desired_end_effector_state"),
                    estimator.GetInputPort("desired_end_effector_state"))
    for name in ("estimated_state", "estimated_end_effector_state"):
        builder.Connect(estimator.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("desired_state", "desired_acceleration"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    builder.ExportOutput(controller.GetOutputPort("actuation"), "actuation")
    chain = builder.Build()
    chain.set_name("estimator_and_controller")
    context = chain.CreateDefaultContext()
    q = robot.inverse_geometry(point)
    chain.get_input_port().FixValue(context, np.array([q[0], q[1], 0.0, 0.0]))
    return Linearize(chain, context).D()


def pole_map(points, *, scenario: Scenario | None = None) -> list[ClosedLoopLinearization]:
    """Continuous closed-loop linearizations at each point (e.g. along a line towards the
    Type 2 locus): how the poles move with ``1/κ(A)`` once σ, σ_s < 1."""
    return [linearize_closed_loop(p, scenario=scenario) for p in points]


def _sorted(eigenvalues: np.ndarray) -> np.ndarray:
    return np.array(sorted(eigenvalues, key=lambda z: (round(z.real, 9), z.imag)))
