"""Garbage in is refused at the public API, never turned into NaN or a silently wrong
result: each row calls one entry point with one bad argument and expects the message to
name the argument, its value and what was expected."""

import math

import numpy as np
import pytest

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.five_bar_plant import FiveBarPlant
from blocks.joint_encoder import JointEncoder
from blocks.sampled_law import ControllerDivergenceError
from blocks.trajectory_source import FiveBarTrajectorySource
from models.control.computed_torque import ControlLaw
from models.mechanisms.five_bar import FiveBar

ROBOT = FiveBar.paper_prototype()
NAN = math.nan
X, X_DOT = np.array([0.0, 0.15]), np.zeros(2)

MODEL_CALLS = [
    ("forward_geometry NaN", lambda: ROBOT.forward_geometry([NAN, 1.5], 1),
     r"joint angles q \[rad\] = \[nan, 1\.5\] must be finite"),
    ("forward_geometry inf", lambda: ROBOT.forward_geometry([1.6, math.inf], -1),
     r"joint angles q \[rad\] = \[1\.6, inf\] must be finite"),
    ("forward_geometry 3 angles", lambda: ROBOT.forward_geometry([1.6, 1.5, 0.0], 1),
     r"joint angles q \[rad\] must have 2 entries, got 3"),
    ("forward_geometry mode", lambda: ROBOT.forward_geometry([1.6, 1.5], 0),
     r"assembly_mode must be \+1 or -1, got 0"),
    ("inverse_geometry 3 coordinates", lambda: ROBOT.inverse_geometry([0.0, 0.15, 7.0]),
     r"end-effector point x \[m\] must have 2 entries, got 3"),
    ("inverse_geometry NaN", lambda: ROBOT.inverse_geometry([NAN, 0.15]),
     r"end-effector point x \[m\] = \[nan, 0\.15\] must be finite"),
    ("inverse_geometry scalar", lambda: ROBOT.inverse_geometry(0.15),
     r"end-effector point x \[m\] must have 2 entries, got 0\.15"),
    ("forward_dynamics NaN position", lambda: ROBOT.forward_dynamics([0.0, NAN], X_DOT,
                                                                     [0.0, 0.0]),
     r"end-effector position x \[m\] = \[0\.0, nan\] must be finite"),
    ("forward_dynamics NaN velocity", lambda: ROBOT.forward_dynamics(X, [NAN, 0.0],
                                                                     [0.0, 0.0]),
     r"end-effector velocity ẋ \[m/s\] = \[nan, 0\.0\] must be finite"),
    ("forward_dynamics NaN torque", lambda: ROBOT.forward_dynamics(X, X_DOT, [NAN, 0.0]),
     r"joint torques τ \[N·m\] = \[nan, 0\.0\] must be finite"),
    ("forward_dynamics 1 torque", lambda: ROBOT.forward_dynamics(X, X_DOT, [0.1]),
     r"joint torques τ \[N·m\] must have 2 entries, got 1"),
    ("inverse_dynamics NaN velocity", lambda: ROBOT.inverse_dynamics(X, [NAN, 0.0], X_DOT),
     r"end-effector velocity ẋ \[m/s\] = \[nan, 0\.0\] must be finite"),
    ("inverse_dynamics NaN acceleration", lambda: ROBOT.inverse_dynamics(X, X_DOT,
                                                                         [0.0, math.inf]),
     r"end-effector acceleration ẍ \[m/s²\] = \[0\.0, inf\] must be finite"),
    ("inverse_dynamics NaN position", lambda: ROBOT.inverse_dynamics([NAN, 0.1], X_DOT,
                                                                     X_DOT),
     r"end-effector point x \[m\] = \[nan, 0\.1\] must be finite"),
    ("friction_torque NaN", lambda: ROBOT.friction_torque([NAN, 0.0]),
     r"joint velocities q̇ \[rad/s\] = \[nan, 0\.0\] must be finite"),
    ("working mode", lambda: FiveBar(working_mode=(5, 0)),
     r"working_mode entries must be \+1 or -1, got \(5, 0\)"),
    ("ControlLaw without model", lambda: ControlLaw(model=None),
     r"ControlLaw model must be a FiveBar .* got NoneType"),
    ("ControlLaw kind", lambda: ControlLaw(model=ROBOT, kind="fast"),
     r"controller kind 'fast' is not one of \('robust', 'robust_tracking', 'classical', "
     r"'pd'\)"),
    ("ControlLaw epsilon", lambda: ControlLaw(model=ROBOT, epsilon=0.7),
     r"epsilon = 0\.7 is outside the open interval"),
    ("trajectory source without plan", lambda: FiveBarTrajectorySource(trajectory=None),
     r"trajectory must be a planned CrossingTrajectory or HoldPosition .* got NoneType"),
    ("encoder fractional delay", lambda: JointEncoder(period=0.001, delay_samples=1.5),
     r"JointEncoder: delay_samples = 1\.5 must be an integer ≥ 0"),
    ("encoder negative counts", lambda: JointEncoder(counts_per_revolution=-4),
     r"JointEncoder: counts_per_revolution = -4 must be an integer ≥ 0"),
    ("controller with a bad period",
     lambda: SingularityRobustComputedTorqueController(law=ControlLaw(model=ROBOT),
                                                       period=-1.0),
     r"period must be ≥ 0 s"),
    ("controller with a foreign law",
     lambda: SingularityRobustComputedTorqueController(law="robust"),
     r"law must be a ControlLaw, got str"),
]


@pytest.mark.parametrize("call, message", [(c, m) for _, c, m in MODEL_CALLS],
                         ids=[name for name, _, _ in MODEL_CALLS])
def test_bad_arguments_are_refused_by_name(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def _controller_context(name, **overrides):
    controller = SingularityRobustComputedTorqueController(law=ControlLaw(model=ROBOT),
                                                           period=0.0)
    if name:
        controller.set_name(name)
    context = controller.CreateDefaultContext()
    q = ROBOT.inverse_geometry(X)
    values = {"estimated_state": [*q, 0.0, 0.0], "desired_state": [*q, 0.0, 0.0],
              "desired_acceleration": [0.0, 0.0],
              "estimated_end_effector_state": [*X, 0.0, 0.0]} | overrides
    for port, value in values.items():
        controller.GetInputPort(port).FixValue(context, np.asarray(value, float))
    return controller, context


@pytest.mark.parametrize("name, port, value, label", [
    ("controller", "estimated_state", [NAN, 1.5, 0.0, 0.0], "controller"),
    ("", "estimated_end_effector_state", [0.0, math.inf, 0.0, 0.0],
     "SingularityRobustComputedTorqueController"),
    ("ctc", "desired_acceleration", [NAN, 0.0], "ctc"),
])
def test_a_non_finite_input_names_the_block_and_the_port(name, port, value, label):
    controller, context = _controller_context(name, **{port: value})
    with pytest.raises(ControllerDivergenceError,
                       match=rf"^{label}[^:]*: input {port} = \[.*\] is not finite at t = "):
        controller.GetOutputPort("actuation").Eval(context)


def test_the_plant_refuses_a_non_finite_torque():
    plant = FiveBarPlant(robot=ROBOT)
    context = plant.CreateDefaultContext()
    plant.GetInputPort("actuation").FixValue(context, [NAN, 0.0])
    with pytest.raises(ValueError, match=r"joint torques τ \[N·m\] = \[nan, 0\.0\] must be "
                                         r"finite"):
        plant.EvalTimeDerivatives(context)
