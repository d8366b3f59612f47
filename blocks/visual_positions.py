"""The positions of the five-bar's SDF model (for drawing it) from the plant's outputs."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from models.mechanisms.five_bar import FiveBar
from models.mechanisms.five_bar_sdf import (
    ACTUATED_JOINTS,
    PASSIVE_JOINTS,
    multibody_joint_configuration,
)


class FiveBarVisualPositions(LeafSystem):
    """Generalized positions of a visual-only MultibodyPlant of the five-bar's SDF
    (:func:`models.mechanisms.five_bar_sdf.five_bar_sdf`), computed from the plant's outputs,
    to feed ``MultibodyPositionToGeometryPose``.

    .. pydrake_system::

        name: FiveBarVisualPositions
        input_ports:
        - end_effector_state
        - joint_state
        - passive_joint_state
        output_ports:
        - multibody_positions

    ``end_effector_state`` ``[x, y, ẋ, ẏ]`` [m, m/s] (only ``x`` is used) puts the model's
    end-effector at ``x``: base joints ``q`` = :meth:`FiveBar.inverse_geometry` of ``x`` in
    the robot's working mode, elbow joints the distal links' angles relative to the
    proximal ones, from the elbow → end-effector directions
    (:func:`~models.mechanisms.five_bar_sdf.multibody_joint_configuration`).
    ``joint_state`` ``[q11, q21, q̇11, q̇21]`` is optional: when connected, ``q`` is taken
    from it (e.g. logged encoder angles) instead of the inverse geometry.
    ``passive_joint_state`` ``[θ, ρ, θ̇, ρ̇]`` (the slotted five-bar's) is required only
    when the model has the slot guide (``slot_position_index`` given): the guide's joint
    angle is ``θ``. ``multibody_positions`` is the plant's position vector, each joint's
    angle at the index the plant gives it (``position_indices``, never assumed); direct
    feedthrough of every input.

    Float only (a drawing aid, not part of any dynamics): ``ToAutoDiffXd()`` and
    ``ToSymbolic()`` are refused by Drake. Raises ``ValueError`` for an end-effector point
    out of reach.
    """

    def __init__(self, *, robot: FiveBar, num_positions: int, position_indices: dict,
                 slot_position_index: int | None = None):
        super().__init__()
        self._robot = robot
        self._indices = {name: int(position_indices[name])
                         for name in (*ACTUATED_JOINTS, *PASSIVE_JOINTS)}
        self._slot_index = None if slot_position_index is None else int(slot_position_index)
        self._end_effector_state = self.DeclareVectorInputPort("end_effector_state", 4)
        self._joint_state = self.DeclareVectorInputPort("joint_state", 4)
        self._passive_joint_state = self.DeclareVectorInputPort("passive_joint_state", 4)
        self.DeclareVectorOutputPort(
            "multibody_positions", int(num_positions), self._calc_positions,
            prerequisites_of_calc={self.all_input_ports_ticket()})

    def _calc_positions(self, context: Context, output: BasicVector):
        x = self._end_effector_state.Eval(context)[:2]
        q = self._joint_state.Eval(context)[:2] if self._joint_state.HasValue(context) else None
        configuration = multibody_joint_configuration(robot=self._robot,
                                                      end_effector_position=x,
                                                      joint_positions=q)
        positions = np.zeros(output.size())
        for name, index in self._indices.items():
            positions[index] = configuration[name][0]
        if self._slot_index is not None:
            positions[self._slot_index] = self._passive_joint_state.Eval(context)[0]
        output.SetFromVector(positions)

