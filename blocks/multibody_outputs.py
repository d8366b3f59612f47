"""The analytic plant's output ports computed from a five-bar MultibodyPlant."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from models.mechanisms.five_bar import FiveBar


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
    Not designed for a plant other than the one built by
    :func:`diagrams.multibody_five_bar.build_multibody_five_bar`.

    Float only: a plain ``LeafSystem`` (its inputs are lists of float ``RigidTransform`` and
    ``SpatialVelocity``), so Drake refuses ``ToAutoDiffXd()`` and ``ToSymbolic()`` ("does not
    support scalar conversion"), and with it the conversion of the MultibodyPlant adapter:
    linearize the analytic plant instead.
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
