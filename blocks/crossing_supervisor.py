"""Switches the references to a safe hold when a planned crossing is not validated."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from models.estimation.crossing_validation import SUPERVISOR_REACTIONS
from models.estimation.forward_geometry import end_effector_velocity_estimate
from models.mechanisms.five_bar import FiveBar


class CrossingSupervisor(LeafSystem):
    """Stops tracking a plan that no longer matches the robot.

    .. pydrake_system::

        name: CrossingSupervisor
        input_ports:
        - desired_state
        - desired_acceleration
        - estimated_end_effector_state
        - measured_joint_state
        - crossing_validated
        - validated_assembly_mode
        output_ports:
        - desired_state
        - desired_acceleration
        - estimated_end_effector_state
        - supervisor_state

    ``reaction = "none"``: every output is its input. (The five-bar builder does not
    even insert the block then, so the loop is exactly the one without a supervisor.)
    ``reaction = "hold"``: at the first sample where ``crossing_validated`` is −1 (the
    validator found the robot in the other assembly mode than planned), the supervisor
    latches the hold point ``x_h = FG_m(q)`` of the measured joints in the *validated*
    mode ``m`` and from then on outputs the joint references of holding it,
    ``q_d = IGM(x_h)`` (the inverse geometry, in the working mode; the assembly mode only
    decides where ``x_h`` is), ``q̇_d = q̈_d = 0``, and replaces the estimator's end-effector
    state by the validated branch's, ``x = FG_m(q)``, ``ẋ`` from ``q̇`` (kernel component
    blended towards 0 by ``σ(1/κ, ε)``), so the controller's assembly-mode-dependent model
    is the actual mode's. The torque is that of a computed-torque hold at rest (bounded
    by the gains times the tracking error at the switch) and saturated by the
    controller's ``torque_limit`` when one is set.

    Ports: ``desired_state`` ``[q_d; q̇_d]`` [rad, rad/s] (4), ``desired_acceleration``
    [rad/s²] (2), ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4),
    ``measured_joint_state`` ``[q; q̇]`` (4), ``crossing_validated`` (1),
    ``validated_assembly_mode`` (1); outputs the same three references (direct
    feedthrough) and ``supervisor_state`` ``[active, t_h, x_h, y_h, mode]`` (5):
    ``active`` 1 once holding, ``t_h`` [s] when it started (NaN before). Discrete state:
    ``supervisor_state``, updated every ``period``. Float only (a switch on values).
    """

    def __init__(self, *, robot: FiveBar, reaction: str = "none", period: float = 0.001,
                 epsilon: float = 0.1):
        LeafSystem.__init__(self)
        if reaction not in SUPERVISOR_REACTIONS:
            raise ValueError(f"reaction = {reaction!r} is not one of {SUPERVISOR_REACTIONS}")
        if not float(period) > 0.0:
            raise ValueError(f"the supervisor needs a sampling period > 0 s, got {period}")
        self.robot, self.reaction, self.epsilon = robot, reaction, float(epsilon)
        for name, size in (("desired_state", 4), ("desired_acceleration", 2),
                           ("estimated_end_effector_state", 4), ("measured_joint_state", 4),
                           ("crossing_validated", 1), ("validated_assembly_mode", 1)):
            self.DeclareVectorInputPort(name, size)
        self._state = self.DeclareDiscreteState(
            BasicVector(np.array([0.0, np.nan, np.nan, np.nan, 0.0])))
        if reaction == "hold":
            self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        for name, size, calc in (("desired_state", 4, self._desired_state),
                                 ("desired_acceleration", 2, self._desired_acceleration),
                                 ("estimated_end_effector_state", 4, self._end_effector)):
            self.DeclareVectorOutputPort(name, size, calc)
        self.DeclareStateOutputPort("supervisor_state", self._state)

    def _holding(self, context):
        state = context.get_discrete_state(self._state).value()
        return state if state[0] > 0.5 else None

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state).value()
        if state[0] > 0.5 or self.GetInputPort("crossing_validated").Eval(context)[0] > -0.5:
            return
        mode = int(self.GetInputPort("validated_assembly_mode").Eval(context)[0])
        if mode not in (1, -1):
            return
        q = self.GetInputPort("measured_joint_state").Eval(context)[:2]
        x = self.robot.forward_geometry(q, mode)
        discrete_state.get_mutable_vector(self._state).set_value(
            np.array([1.0, context.get_time(), x[0], x[1], float(mode)]))

    def _desired_state(self, context, output):
        hold = self._holding(context)
        if hold is None:
            output.SetFromVector(self.GetInputPort("desired_state").Eval(context))
            return
        output.SetFromVector(np.concatenate([self.robot.inverse_geometry(hold[2:4]),
                                             np.zeros(2)]))

    def _desired_acceleration(self, context, output):
        hold = self._holding(context)
        output.SetFromVector(self.GetInputPort("desired_acceleration").Eval(context)
                             if hold is None else np.zeros(2))

    def _end_effector(self, context, output):
        hold = self._holding(context)
        estimate = self.GetInputPort("estimated_end_effector_state").Eval(context)
        if hold is None:
            output.SetFromVector(estimate)
            return
        measured = self.GetInputPort("measured_joint_state").Eval(context)
        q, q_dot = measured[:2], measured[2:]
        x = self.robot.forward_geometry(q, int(hold[4]))
        x_dot, _ = end_effector_velocity_estimate(self.robot, x, q, q_dot, (0.0, 0.0),
                                                  self.epsilon)
        output.SetFromVector(np.concatenate([x, x_dot]))
