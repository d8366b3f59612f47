"""Actuator friction of the five-bar for a plant that does not model it (MultibodyPlant)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from models.mechanisms.five_bar import FiveBar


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

    Float only: a plain ``LeafSystem``, so Drake refuses ``ToAutoDiffXd()`` and
    ``ToSymbolic()`` ("does not support scalar conversion"), and so does the whole
    MultibodyPlant adapter around it: the multibody loop cannot be linearized (use the
    analytic :class:`blocks.five_bar_plant.FiveBarPlant`, which converts to AutoDiffXd).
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
