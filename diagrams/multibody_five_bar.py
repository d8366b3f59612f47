"""The five-bar as a Drake MultibodyPlant, behind the ports of the analytic plant.

:func:`build_multibody_five_bar` returns a Diagram with exactly the ports of
``blocks.five_bar_plant.FiveBarPlant``, so either plant can sit in the same closed loop:

- input ``actuation``: the two base-joint torques ``τ = (τ11, τ21)`` [N·m];
- output ``joint_state``: ``[q11, q21, q̇11, q̇21]`` [rad, rad/s], the base joints' angles,
  i.e. the absolute angles of the proximal links from the x axis;
- output ``end_effector_state``: ``[x, y, ẋ, ẏ]`` [m, m/s], the ``end_effector`` body's
  origin (the tip of ``distal_1``) from the plant's kinematics;
- output ``assembly_mode``: ``[sign det A]`` (±1; 0 exactly on the locus, as the analytic
  plant) with ``A`` built from that end-effector point and the elbows of the measured
  ``q``.

Inside: the SDF of :func:`models.mechanisms.five_bar_sdf.five_bar_sdf` (two serial arms) on a
discrete MultibodyPlant with a SAP-family solver, the loop closed by a ball constraint
between the two distal tips (``AddBallConstraint`` needs a SAP-family discrete solver), and
:class:`FiveBarActuatorFriction`, which subtracts the friction of eq. (58),
``f = f_c ⊙ tanh(q̇/v) + f_off`` (:meth:`FiveBar.friction_torque`, smoothed by
``robot.friction_smoothing_velocity``) evaluated on the plant's base-joint velocities, so
both plants are the same physical model: ``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f) + Jᵀ Z B⁻¹ b``.

Differences from the analytic plant, by construction of the discrete model: the plant
samples ``actuation`` at the start of each step (zero-order hold) and integrates with a
first-order scheme, so its trajectories differ from the continuous model by O(time_step);
the ball constraint is compliant (SAP's near-rigid regime), so the two distal tips drift
apart, by about 0.4 µm at 1 ms (∝ time_step², the end-effector mass being shared by the two
tips, see :mod:`models.mechanisms.five_bar_sdf`); the distal links carry
:data:`models.mechanisms.five_bar_sdf.NEGLIGIBLE_MASS`. Measured against the analytic model under
the same torque history (tests/diagrams/test_multibody_five_bar.py): end-effector paths
within about 0.13 mm at 1 ms, halving with the step; about nine tenths of it come from
the friction torque being evaluated on the joint velocities at the start of each step
(explicit, while the plant's own step is implicit), the rest from the first-order step.
Gravity: for a robot with ``gravity = (0, 0)`` (the paper's, horizontal) Drake's default
``(0, 0, −9.81)`` stays: it is along the joint axes and produces no generalized force. A
robot in the vertical plane (``robot.gravity`` non-zero) gets ``(g_x, g_y, 0)``. Viscous
actuator friction is part of :meth:`FiveBar.friction_torque`, so the friction block adds
it too; the links' real inertias come from the SDF generator.

Not designed for: scalar types other than double, linearization through the constraint
(use the analytic plant), Type 1 configurations (the ball constraint holds, but
``assembly_mode`` and the initial-state helper use the inverse geometry).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
)

from blocks.actuator_friction import FiveBarActuatorFriction
from blocks.multibody_outputs import FiveBarMultibodyOutputs
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.five_bar_sdf import (
    ACTUATED_JOINTS,
    DISTAL_LINKS,
    END_EFFECTOR_LINK,
    distal_tip_in_distal_frame,
    five_bar_sdf,
    multibody_joint_configuration,
)

PLANT_NAME = "plant"
FRICTION_NAME = "actuator_friction"
OUTPUTS_NAME = "multibody_outputs"
SCENE_GRAPH_NAME = "scene_graph"
DEFAULT_DIAGRAM_NAME = "multibody_five_bar"
CONTACT_APPROXIMATIONS = {
    "sap": DiscreteContactApproximation.kSap,
    "similar": DiscreteContactApproximation.kSimilar,
    "lagged": DiscreteContactApproximation.kLagged,
}


def build_multibody_five_bar(*, robot: FiveBar, time_step: float = 1e-3,
                             initial_end_effector_position=(0.0, 0.15),
                             contact_approximation: str = "sap",
                             load_radius: float | None = None,
                             name: str = DEFAULT_DIAGRAM_NAME,
                             scene_graph: bool = False) -> Diagram:
    """A Diagram with the ports of ``FiveBarPlant`` around a discrete MultibodyPlant.

    ``time_step`` [s] is the plant's period (SAP needs a discrete plant);
    ``initial_end_effector_position`` [m] sets the plant's default joint angles (so a
    default context starts there, at rest; change it per context with
    :func:`set_multibody_five_bar_state`); ``contact_approximation`` is one of ``sap``,
    ``similar``, ``lagged`` (the SAP family); ``load_radius`` [m] makes the load a sphere on
a bearing (:func:`~models.mechanisms.five_bar_sdf.five_bar_sdf`). Subsystems: ``plant``
    (the MultibodyPlant, reachable with ``GetSubsystemByName("plant")``),
    ``actuator_friction`` (:class:`FiveBarActuatorFriction`), ``multibody_outputs``
    (:class:`FiveBarMultibodyOutputs`).

    ``scene_graph=True`` registers the plant's (visual) geometry with a ``SceneGraph``
    inside the diagram (``AddMultibodyPlantSceneGraph``: the same
    ``MultibodyPlant(time_step)``; subsystem ``scene_graph``) and exports its
    ``query_object`` output, so the plant's own poses can drive a ``MeshcatVisualizer``
    (:func:`diagrams.visualization.add_five_bar_visualizer`); the dynamics are unchanged
    (no collision geometry).
    """
    time_step = float(time_step)
    if not (math.isfinite(time_step) and time_step > 0.0):
        raise ValueError(f"time_step must be positive (a discrete plant is needed for the "
                         f"ball constraint), got {time_step}")
    if contact_approximation not in CONTACT_APPROXIMATIONS:
        raise ValueError(f"contact_approximation must be one of "
                         f"{sorted(CONTACT_APPROXIMATIONS)}, got {contact_approximation!r}")
    builder = DiagramBuilder()
    if scene_graph:
        plant, scene = AddMultibodyPlantSceneGraph(builder, time_step)
        scene.set_name(SCENE_GRAPH_NAME)
    else:
        plant = builder.AddSystem(MultibodyPlant(time_step))
    plant.set_name(PLANT_NAME)
    plant.set_discrete_contact_approximation(CONTACT_APPROXIMATIONS[contact_approximation])
    (model,) = Parser(plant).AddModelsFromString(
        five_bar_sdf(robot, load_radius=load_radius), "sdf")
    if robot.gravity != (0.0, 0.0):  # a robot in the vertical plane: gravity in x-y
        plant.mutable_gravity_field().set_gravity_vector([*robot.gravity, 0.0])
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    distal_bodies = [plant.GetBodyByName(link, model) for link in DISTAL_LINKS]
    plant.AddBallConstraint(distal_bodies[0], distal_tip_in_distal_frame(robot, 0),
                            distal_bodies[1], distal_tip_in_distal_frame(robot, 1))
    plant.Finalize()
    for joint_name, (angle, _) in multibody_joint_configuration(
            robot=robot, end_effector_position=initial_end_effector_position).items():
        if plant.HasJointNamed(joint_name, model):
            plant.GetJointByName(joint_name, model).set_default_angle(angle)

    base_joints = [plant.GetJointByName(joint, model) for joint in ACTUATED_JOINTS]
    outputs = builder.AddSystem(FiveBarMultibodyOutputs(
        robot=robot, num_plant_states=plant.num_multibody_states(),
        position_indices=[joint.position_start() for joint in base_joints],
        velocity_indices=[plant.num_positions() + joint.velocity_start()
                          for joint in base_joints],
        end_effector_body_index=int(plant.GetBodyByName(END_EFFECTOR_LINK, model).index())))
    outputs.set_name(OUTPUTS_NAME)
    friction = builder.AddSystem(FiveBarActuatorFriction(robot=robot))
    friction.set_name(FRICTION_NAME)

    builder.Connect(plant.get_state_output_port(), outputs.GetInputPort("plant_state"))
    builder.Connect(plant.get_body_poses_output_port(), outputs.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    outputs.GetInputPort("body_spatial_velocities"))
    builder.Connect(outputs.GetOutputPort("joint_state"), friction.GetInputPort("joint_state"))
    _connect_actuation(builder, plant, friction, base_joints)

    builder.ExportInput(friction.GetInputPort("actuation"), "actuation")
    for port in ("joint_state", "end_effector_state", "assembly_mode"):
        builder.ExportOutput(outputs.GetOutputPort(port), port)
    if scene_graph:
        builder.ExportOutput(scene.get_query_output_port(), "query_object")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def _connect_actuation(builder, plant, friction, base_joints):
    """The plant's actuation vector is ordered by actuator index; check it is
    ``(base_joint_1, base_joint_2)`` rather than assume it."""
    order = [plant.get_joint_actuator(index).joint().name()
             for index in plant.GetJointActuatorIndices()]
    expected = [joint.name() for joint in base_joints]
    if order != expected:
        raise RuntimeError(f"unexpected actuator order {order}, expected {expected}")
    builder.Connect(friction.GetOutputPort("net_actuation"), plant.get_actuation_input_port())


def multibody_plant_of(multibody_five_bar: Diagram) -> MultibodyPlant:
    """The MultibodyPlant inside a diagram built by :func:`build_multibody_five_bar`."""
    return multibody_five_bar.GetSubsystemByName(PLANT_NAME)


def set_multibody_five_bar_state(*, multibody_five_bar: Diagram, root_context: Context,
                                 robot: FiveBar, end_effector_position,
                                 end_effector_velocity=(0.0, 0.0),
                                 assembly_mode: int | None = None) -> None:
    """Put the plant inside ``multibody_five_bar`` at end-effector point ``x`` [m] moving
    at ``ẋ`` [m/s] (joint values of :func:`multibody_joint_configuration`).

    ``root_context`` is the context of the outermost diagram (``multibody_five_bar``'s own
    when simulated alone). In the robot's working mode ``x`` fixes the configuration, so
    the assembly mode follows from it; ``assembly_mode`` (±1), when given, is checked
    against ``sign det A`` at ``x`` and a mismatch raises ``ValueError``: the point lies
    on the other side of the Type 2 locus than the caller believes.
    """
    x = np.asarray(end_effector_position, dtype=float).reshape(2)
    if assembly_mode is not None:
        if assembly_mode not in (1, -1):
            raise ValueError(f"assembly_mode must be +1 or -1, got {assembly_mode!r}")
        det = robot.det_A(x)
        actual = 1 if det >= 0.0 else -1
        if actual != assembly_mode:
            raise ValueError(
                f"end-effector point {x} m has assembly mode {actual:+d} (det A = {det:.3g} "
                f"m²) in working mode {robot.working_mode}, not the requested "
                f"{assembly_mode:+d}")
    plant = multibody_plant_of(multibody_five_bar)
    plant_context = plant.GetMyMutableContextFromRoot(root_context)
    for joint_name, (angle, rate) in multibody_joint_configuration(
            robot=robot, end_effector_position=x,
            end_effector_velocity=end_effector_velocity).items():
        if not plant.HasJointNamed(joint_name):
            continue
        joint = plant.GetJointByName(joint_name)
        joint.set_angle(plant_context, angle)
        joint.set_angular_rate(plant_context, rate)


def distal_tip_positions(*, multibody_five_bar: Diagram, root_context: Context,
                         robot: FiveBar) -> np.ndarray:
    """World positions (rows, 3 columns) [m] of the tips of ``distal_1`` and ``distal_2``,
    the two points the ball constraint keeps together."""
    plant = multibody_plant_of(multibody_five_bar)
    plant_context = plant.GetMyContextFromRoot(root_context)
    tips = []
    for arm in (0, 1):
        body = plant.GetBodyByName(DISTAL_LINKS[arm])
        pose = plant.EvalBodyPoseInWorld(plant_context, body)
        tips.append(pose.multiply(np.array(distal_tip_in_distal_frame(robot, arm))))
    return np.array(tips)


def loop_closure_error(*, multibody_five_bar: Diagram, root_context: Context,
                       robot: FiveBar) -> float:
    """Distance [m] between the two distal tips (0 for a perfectly closed loop)."""
    tips = distal_tip_positions(multibody_five_bar=multibody_five_bar,
                                root_context=root_context, robot=robot)
    return float(np.linalg.norm(tips[0] - tips[1]))


__all__ = [
    "FiveBarActuatorFriction",
    "FiveBarMultibodyOutputs",
    "build_multibody_five_bar",
    "distal_tip_positions",
    "loop_closure_error",
    "multibody_joint_configuration",
    "multibody_plant_of",
    "set_multibody_five_bar_state",
]
