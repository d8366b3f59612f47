"""The five-bar as a Drake MultibodyPlant, behind the ports of the analytic plant.

:func:`build_multibody_five_bar` returns a Diagram with exactly the ports of
``blocks.five_bar_plant.FiveBarPlant``, so either plant can sit in the same closed loop:

- input ``actuation``: the two base-joint torques ``τ = (τ11, τ21)`` [N·m];
- output ``joint_state``: ``[q11, q21, q̇11, q̇21]`` [rad, rad/s], the base joints' angles,
  i.e. the absolute angles of the proximal links from the x axis (DESIGN.md §3);
- output ``end_effector_state``: ``[x, y, ẋ, ẏ]`` [m, m/s], the ``end_effector`` body's
  origin (the tip of ``distal_1``) from the plant's kinematics;
- output ``assembly_mode``: ``[sign det A]`` (±1; 0 exactly on the locus, as the analytic
  plant) with ``A`` built from that end-effector point and the elbows of the measured
  ``q``.

Inside: the SDF of :func:`models.five_bar_sdf.five_bar_sdf` (two serial arms) on a
discrete MultibodyPlant with a SAP-family solver, the loop closed by a ball constraint
between the two distal tips (``AddBallConstraint`` needs SAP, DESIGN.md §7), and
:class:`FiveBarActuatorFriction`, which subtracts the friction of eq. (58),
``f = f_c ⊙ tanh(q̇/v) + f_off`` (:meth:`FiveBar.friction_torque`, smoothed by
``robot.friction_smoothing_velocity``) evaluated on the plant's base-joint velocities, so
both plants are the same physical model: ``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f) + Jᵀ Z B⁻¹ b``.

Differences from the analytic plant, by construction of the discrete model: the plant
samples ``actuation`` at the start of each step (zero-order hold) and integrates with a
first-order scheme, so its trajectories differ from the continuous model by O(time_step);
the ball constraint is compliant (SAP's near-rigid regime), so the two distal tips drift
apart, by about 0.4 µm at 1 ms (∝ time_step², the end-effector mass being shared by the two
tips, see :mod:`models.five_bar_sdf`); the distal links carry
:data:`models.five_bar_sdf.NEGLIGIBLE_MASS`. Measured against the analytic model under
the same torque history (tests/diagrams/test_multibody_five_bar.py): end-effector paths
within about 0.13 mm at 1 ms, halving with the step; about nine tenths of it come from
the friction torque being evaluated on the joint velocities at the start of each step
(explicit, while the plant's own step is implicit), the rest from the first-order step.
Gravity keeps Drake's default ``(0, 0, −9.81)``: it is along the joint axes and produces no
generalized force (the robot is horizontal).

Not designed for: scalar types other than double, linearization through the constraint
(use the analytic plant), Type 1 configurations (the ball constraint holds, but
``assembly_mode`` and the initial-state helper use the inverse geometry).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
)

from models.five_bar import FiveBar
from models.five_bar_sdf import (
    ACTUATED_JOINTS,
    DISTAL_LINKS,
    END_EFFECTOR_LINK,
    PASSIVE_JOINTS,
    distal_tip_in_distal_frame,
    five_bar_sdf,
)

PLANT_NAME = "plant"
FRICTION_NAME = "actuator_friction"
OUTPUTS_NAME = "multibody_outputs"
DEFAULT_DIAGRAM_NAME = "multibody_five_bar"
CONTACT_APPROXIMATIONS = {
    "sap": DiscreteContactApproximation.kSap,
    "similar": DiscreteContactApproximation.kSimilar,
    "lagged": DiscreteContactApproximation.kLagged,
}


class FiveBarActuatorFriction(LeafSystem):
    """Joint friction of eq. (58) subtracted from the commanded torques.

    .. pydrake_system::

        name: FiveBarActuatorFriction
        input_ports:
        - actuation
        - joint_state
        output_ports:
        - net_actuation
        - friction_torque

    ``friction_torque`` = ``f(q̇) = f_c ⊙ tanh(q̇/v) + f_off`` [N·m] from
    :meth:`FiveBar.friction_torque` (``v = robot.friction_smoothing_velocity``; paper:
    ``f_c = (0.345, 0.430)``, ``f_off = (0.0855, 0)``), ``q̇`` the last two entries of
    ``joint_state`` ``[q11, q21, q̇11, q̇21]``; ``net_actuation`` = ``τ − f(q̇)``, the torque
    the joint actuators of the MultibodyPlant apply. Both outputs are direct feedthrough
    of their inputs; in a loop with a discrete plant (whose state output does not depend
    on its actuation) this is no algebraic loop. Not designed for exact (non-smoothed)
    Coulomb friction or stiction.
    """

    def __init__(self, *, robot: FiveBar):
        super().__init__()
        self._robot = robot
        self._actuation = self.DeclareVectorInputPort("actuation", 2)
        self._joint_state = self.DeclareVectorInputPort("joint_state", 4)
        self.DeclareVectorOutputPort(
            "net_actuation", 2, self._calc_net_actuation,
            prerequisites_of_calc={self._actuation.ticket(), self._joint_state.ticket()})
        self.DeclareVectorOutputPort(
            "friction_torque", 2, self._calc_friction_torque,
            prerequisites_of_calc={self._joint_state.ticket()})

    def _friction(self, context: Context) -> np.ndarray:
        joint_state = self._joint_state.Eval(context)
        return self._robot.friction_torque(joint_state[2:4])

    def _calc_net_actuation(self, context: Context, output: BasicVector):
        output.SetFromVector(self._actuation.Eval(context) - self._friction(context))

    def _calc_friction_torque(self, context: Context, output: BasicVector):
        output.SetFromVector(self._friction(context))


class FiveBarMultibodyOutputs(LeafSystem):
    """The analytic plant's outputs, read from a five-bar MultibodyPlant.

    .. pydrake_system::

        name: FiveBarMultibodyOutputs
        input_ports:
        - plant_state
        - body_poses
        - body_spatial_velocities
        output_ports:
        - joint_state
        - end_effector_state
        - assembly_mode

    ``plant_state`` is the plant's ``state`` port ``[q_plant; v_plant]``; the base joints'
    entries are picked by their indices (never assumed). ``joint_state`` =
    ``[q11, q21, q̇11, q̇21]`` [rad, rad/s] depends on ``plant_state`` only.
    ``end_effector_state`` = ``[x, y, ẋ, ẏ]`` [m, m/s]: the world x-y position and
    translational velocity of the end-effector body's origin, from the plant's
    ``body_poses`` and ``body_spatial_velocities``. ``assembly_mode`` = ``[sign det A(x, q)]``
    (:meth:`FiveBar.assembly_mode`, ``A`` row i = ``(x − E_i)ᵀ``; 0 exactly on the locus).
    Not designed for a plant other than the one built by :func:`build_multibody_five_bar`.
    """

    def __init__(self, *, robot: FiveBar, num_plant_states: int, position_indices,
                 velocity_indices, end_effector_body_index: int):
        super().__init__()
        self._robot = robot
        self._position_indices = [int(i) for i in position_indices]
        self._velocity_indices = [int(i) for i in velocity_indices]
        self._body = int(end_effector_body_index)
        self._plant_state = self.DeclareVectorInputPort("plant_state", int(num_plant_states))
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        joint_state = self.DeclareVectorOutputPort(
            "joint_state", 4, self._calc_joint_state,
            prerequisites_of_calc={self._plant_state.ticket()})
        self._joint_state_port = joint_state
        self.DeclareVectorOutputPort(
            "end_effector_state", 4, self._calc_end_effector_state,
            prerequisites_of_calc={self._poses.ticket(), self._velocities.ticket()})
        self.DeclareVectorOutputPort(
            "assembly_mode", 1, self._calc_assembly_mode,
            prerequisites_of_calc={self._plant_state.ticket(), self._poses.ticket()})

    def _joint_state(self, context: Context) -> np.ndarray:
        state = self._plant_state.Eval(context)
        return np.concatenate([state[self._position_indices], state[self._velocity_indices]])

    def _end_effector_position(self, context: Context) -> np.ndarray:
        return self._poses.Eval(context)[self._body].translation()[:2]

    def _calc_joint_state(self, context: Context, output: BasicVector):
        output.SetFromVector(self._joint_state(context))

    def _calc_end_effector_state(self, context: Context, output: BasicVector):
        velocity = self._velocities.Eval(context)[self._body].translational()[:2]
        output.SetFromVector(np.concatenate([self._end_effector_position(context), velocity]))

    def _calc_assembly_mode(self, context: Context, output: BasicVector):
        mode = self._robot.assembly_mode(self._end_effector_position(context),
                                         self._joint_state(context)[:2])
        output.SetFromVector([float(mode)])


def multibody_joint_configuration(*, robot: FiveBar, end_effector_position,
                                  end_effector_velocity=(0.0, 0.0)) -> dict:
    """Angles and rates of the four SDF joints that put the end-effector at ``x`` with
    velocity ``ẋ``, in the robot's working mode.

    Returns ``{joint name: (angle [rad], rate [rad/s])}``. Base joints: ``q`` from
    :meth:`FiveBar.inverse_geometry`, ``q̇ = −B⁻¹A ẋ``. Elbow joints: the distal link's
    angle relative to the proximal one, ``θ_i = atan2(x − E_i) − q_i`` (wrapped to
    ``(−π, π]``) and ``θ̇_i = ((x − E_i) × (ẋ − Ė_i))/l2_i² − q̇_i`` with
    ``Ė_i = l1_i q̇_i (−sin q_i, cos q_i)``. Raises ``ValueError`` (naming the point) when
    an arm cannot reach ``x`` and at a Type 1 singularity.
    """
    x = np.asarray(end_effector_position, dtype=float).reshape(2)
    x_dot = np.asarray(end_effector_velocity, dtype=float).reshape(2)
    q = robot.inverse_geometry(x)
    q_dot = robot.joint_velocity(x, q, x_dot)
    elbows = robot.elbows(q)
    configuration = {}
    for arm in (0, 1):
        l1 = robot.proximal_lengths[arm]
        r = x - elbows[arm]
        elbow_velocity = l1 * q_dot[arm] * np.array([-math.sin(q[arm]), math.cos(q[arm])])
        r_dot = x_dot - elbow_velocity
        absolute_angle = math.atan2(r[1], r[0])
        relative_angle = math.remainder(absolute_angle - q[arm], 2.0 * math.pi)
        absolute_rate = (r[0] * r_dot[1] - r[1] * r_dot[0]) / float(r @ r)
        configuration[ACTUATED_JOINTS[arm]] = (float(q[arm]), float(q_dot[arm]))
        configuration[PASSIVE_JOINTS[arm]] = (relative_angle, absolute_rate - q_dot[arm])
    return configuration


def build_multibody_five_bar(*, robot: FiveBar, time_step: float = 1e-3,
                             initial_end_effector_position=(0.0, 0.15),
                             contact_approximation: str = "sap",
                             name: str = DEFAULT_DIAGRAM_NAME) -> Diagram:
    """A Diagram with the ports of ``FiveBarPlant`` around a discrete MultibodyPlant.

    ``time_step`` [s] is the plant's period (SAP needs a discrete plant);
    ``initial_end_effector_position`` [m] sets the plant's default joint angles (so a
    default context starts there, at rest; change it per context with
    :func:`set_multibody_five_bar_state`); ``contact_approximation`` is one of ``sap``,
    ``similar``, ``lagged`` (the SAP family). Subsystems: ``plant``
    (the MultibodyPlant, reachable with ``GetSubsystemByName("plant")``),
    ``actuator_friction`` (:class:`FiveBarActuatorFriction`), ``multibody_outputs``
    (:class:`FiveBarMultibodyOutputs`).
    """
    time_step = float(time_step)
    if not (math.isfinite(time_step) and time_step > 0.0):
        raise ValueError(f"time_step must be positive (a discrete plant is needed for the "
                         f"ball constraint), got {time_step}")
    if contact_approximation not in CONTACT_APPROXIMATIONS:
        raise ValueError(f"contact_approximation must be one of "
                         f"{sorted(CONTACT_APPROXIMATIONS)}, got {contact_approximation!r}")
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    plant.set_name(PLANT_NAME)
    plant.set_discrete_contact_approximation(CONTACT_APPROXIMATIONS[contact_approximation])
    (model,) = Parser(plant).AddModelsFromString(five_bar_sdf(robot), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    distal_bodies = [plant.GetBodyByName(link, model) for link in DISTAL_LINKS]
    plant.AddBallConstraint(distal_bodies[0], distal_tip_in_distal_frame(robot, 0),
                            distal_bodies[1], distal_tip_in_distal_frame(robot, 1))
    plant.Finalize()
    for joint_name, (angle, _) in multibody_joint_configuration(
            robot=robot, end_effector_position=initial_end_effector_position).items():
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
