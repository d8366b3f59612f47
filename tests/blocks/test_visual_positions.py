"""FiveBarVisualPositions puts the SDF model where the plant's outputs say the robot is.

Oracle: the SDF's own kinematics (a MultibodyPlant of the model at the block's output)
must put both distal tips on the logged end-effector point (the loop the SDF leaves open
is closed by the angles), the proximal links at the encoder angles, and the slot guide
along ``θ`` through the pivot."""

import math

import numpy as np
import pytest
from pydrake.geometry import SceneGraph

from blocks.visual_positions import FiveBarVisualPositions
from diagrams.visualization import add_visual_five_bar_plant
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.five_bar_sdf import (
    ACTUATED_JOINTS,
    DISTAL_LINKS,
    END_EFFECTOR_LINK,
    PASSIVE_JOINTS,
    SLOT_JOINT,
    SLOT_LINK,
    distal_tip_in_distal_frame,
)
from models.mechanisms.slotted_five_bar import SlottedFiveBar

PAPER = FiveBar.paper_prototype()
ASYMMETRIC = FiveBar(base_joints=((-0.05, 0.01), (0.07, -0.01)), proximal_lengths=(0.08, 0.1),
                     distal_lengths=(0.095, 0.085), working_mode=(1, -1))
SLOTTED = SlottedFiveBar.issue_prototype()


def _block_and_plant(robot):
    plant = add_visual_five_bar_plant(SceneGraph(), robot)
    slotted = hasattr(robot, "pivot")
    block = FiveBarVisualPositions(
        robot=getattr(robot, "five_bar", robot), num_positions=plant.num_positions(),
        position_indices={name: plant.GetJointByName(name).position_start()
                          for name in (*ACTUATED_JOINTS, *PASSIVE_JOINTS)},
        slot_position_index=plant.GetJointByName(SLOT_JOINT).position_start() if slotted
        else None)
    return block, plant


def _world_point(plant, context, body_name, point=(0.0, 0.0, 0.0)):
    pose = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(body_name))
    return pose.multiply(np.asarray(point, float))


def _evaluate(block, end_effector_state, joint_state=None, passive_joint_state=None):
    context = block.CreateDefaultContext()
    block.GetInputPort("end_effector_state").FixValue(context, end_effector_state)
    if joint_state is not None:
        block.GetInputPort("joint_state").FixValue(context, joint_state)
    if passive_joint_state is not None:
        block.GetInputPort("passive_joint_state").FixValue(context, passive_joint_state)
    return block.GetOutputPort("multibody_positions").Eval(context)


@pytest.mark.parametrize("robot_name, robot, x", [
    ("paper", PAPER, (0.0, 0.15)),
    ("paper", PAPER, (-0.048, 0.067)),   # on the Type 2 locus: distal links aligned
    ("paper", PAPER, (0.0, 0.02)),       # the other assembly mode
    ("paper", PAPER, (0.03, 0.1)),
    ("asymmetric", ASYMMETRIC, (0.01, 0.12)),
    ("asymmetric", ASYMMETRIC, (0.02, 0.05)),
])
def test_both_distal_tips_reach_the_end_effector_point(robot_name, robot, x):
    block, plant = _block_and_plant(robot)
    positions = _evaluate(block, [*x, 0.3, -0.2])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, positions)
    for arm in (0, 1):
        tip = _world_point(plant, context, DISTAL_LINKS[arm],
                           distal_tip_in_distal_frame(robot, arm))
        np.testing.assert_allclose(tip[:2], x, atol=1e-12, err_msg=f"{robot_name} arm {arm}")
    np.testing.assert_allclose(_world_point(plant, context, END_EFFECTOR_LINK)[:2], x,
                               atol=1e-12)
    # The proximal angles are the working mode's inverse geometry.
    q = robot.inverse_geometry(x)
    for arm, joint in enumerate(ACTUATED_JOINTS):
        assert plant.GetJointByName(joint).get_angle(context) == pytest.approx(q[arm], abs=1e-12)


def test_joint_state_when_connected_sets_the_proximal_angles():
    block, plant = _block_and_plant(PAPER)
    x = np.array([0.01, 0.12])
    q = PAPER.inverse_geometry(x) + 2.0 * math.pi  # a logged encoder may count turns
    positions = _evaluate(block, [*x, 0.0, 0.0], joint_state=[*q, 0.0, 0.0])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, positions)
    for arm, joint in enumerate(ACTUATED_JOINTS):
        assert plant.GetJointByName(joint).get_angle(context) == pytest.approx(q[arm])
    for arm in (0, 1):
        tip = _world_point(plant, context, DISTAL_LINKS[arm],
                           distal_tip_in_distal_frame(PAPER, arm))
        np.testing.assert_allclose(tip[:2], x, atol=1e-12)


@pytest.mark.parametrize("theta, rho", [(-1.0, 0.03), (0.0, 0.0), (0.7, -0.02)])
def test_slot_guide_turns_with_theta_through_the_pivot(theta, rho):
    block, plant = _block_and_plant(SLOTTED)
    x = SLOTTED.platform_point(theta, rho)
    positions = _evaluate(block, [*x, 0.0, 0.0], passive_joint_state=[theta, rho, 0.0, 0.0])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, positions)
    pose = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(SLOT_LINK))
    np.testing.assert_allclose(pose.translation()[:2], SLOTTED.pivot, atol=1e-12)
    axis = pose.rotation().matrix()[:2, 0]
    np.testing.assert_allclose(axis, [math.cos(theta), math.sin(theta)], atol=1e-12)
    # The pin (end-effector) lies on the guide's axis, ρ from the pivot.
    np.testing.assert_allclose(_world_point(plant, context, END_EFFECTOR_LINK)[:2],
                               SLOTTED.pivot + rho * axis, atol=1e-12)


def test_a_point_out_of_reach_is_refused_by_name():
    block, _ = _block_and_plant(PAPER)
    with pytest.raises(ValueError, match="reach"):
        _evaluate(block, [0.0, 0.5, 0.0, 0.0])


def test_output_is_direct_feedthrough_of_every_input():
    block, _ = _block_and_plant(SLOTTED)
    for index in range(block.num_input_ports()):
        assert block.HasDirectFeedthrough(index, 0)
