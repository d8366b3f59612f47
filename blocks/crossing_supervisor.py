"""Switches the references to a safe hold when a planned crossing is not validated."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from models.estimation.crossing_validation import SUPERVISOR_REACTIONS
from models.estimation.forward_geometry import end_effector_velocity_estimate
from models.mechanisms.five_bar import FiveBar
from models.planning.hold import hold_duration, hold_reference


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
    ``reaction = "hold"``: at the first sample ``t_h`` where ``crossing_validated`` is −1
    (the validator found the robot in the other assembly mode than planned: after the
    window, or within it once the joints can no longer reach the locus in time), the
    supervisor latches the measured joints ``q_h``, ``q̇_h`` and the validated mode ``m``
    (``x_h = FG_m(q_h)``, reported) and holds the end-effector at ``x_h``: the joints stop
    with a bounded deceleration and come back to ``q_h`` (eq. 1 of
    :mod:`models.planning.hold`). A step to standstill while the robot still moves would be
    a jump of the tracking error, i.e. of the torque, and the robot would overshoot the
    hold point by about ``|v|/(ω e)``, or run on through the locus; a reference that only
    brakes would park the robot a braking distance beyond ``x_h``. The reference starts
    with the measured velocity and no acceleration step, its deceleration never exceeds
    ``a_s`` = ``stop_deceleration`` [rad/s²], it goes out by at most ``(16/81) q̇_h T_s``
    and is back at rest at ``q_h`` after ``T_s = Φ max_j |q̇_h,j| / a_s`` (``Φ = 3.94``),
    then holds ``q_h``, ``q̇_d = q̈_d = 0``. Joint space: the joints fix the end-effector in
    the actual mode, and the stop needs no inverse geometry near the locus. The
    estimator's end-effector state is replaced by the validated branch's, ``x = FG_m(q)``,
    ``ẋ`` from ``q̇`` (kernel component blended towards 0 by ``σ(1/κ, ε)``), so the
    controller's assembly-mode-dependent model is the actual mode's.
    If the validator's mode turns to ``−m`` during the hold (the robot's momentum carried
    it through the locus before it stopped), the stop restarts from the measured state
    then, in the new mode, and comes back to where the restart found it (``mode`` and
    ``t_s`` of ``supervisor_state`` say so; ``x_h`` stays the point of the detection). The
    torque is that of a computed-torque stop and hold, saturated by the controller's
    ``torque_limit`` when one is set.

    Ports: ``desired_state`` ``[q_d; q̇_d]`` [rad, rad/s] (4), ``desired_acceleration``
    [rad/s²] (2), ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4),
    ``measured_joint_state`` ``[q; q̇]`` (4), ``crossing_validated`` (1),
    ``validated_assembly_mode`` (1); outputs the same three references (direct
    feedthrough) and ``supervisor_state``
    ``[active, t_h, x_h, y_h, mode, t_s, q_s1, q_s2, q̇_s1, q̇_s2, T_s]`` (11): ``active`` 1
    once holding, ``t_h`` [s] the detection (NaN before), ``t_s`` [s] the start of the
    current stop, from ``q_s`` [rad] at ``q̇_s`` [rad/s], lasting ``T_s`` [s]. Discrete
    state: ``supervisor_state``, updated every ``period``. Float only (a switch on values).
    ``robot`` is the controller's model of the robot (the loop's builder passes it): the
    supervisor sees the robot through the encoders and that model only, as the validator.
    """

    #: Default ``a_s`` [rad/s²] of eq. (1) of :mod:`models.planning.hold`.
    DEFAULT_STOP_DECELERATION = 200.0

    def __init__(self, *, robot: FiveBar, reaction: str = "none", period: float = 0.001,
                 epsilon: float = 0.1, stop_deceleration: float = DEFAULT_STOP_DECELERATION):
        LeafSystem.__init__(self)
        if reaction not in SUPERVISOR_REACTIONS:
            raise ValueError(f"reaction = {reaction!r} is not one of {SUPERVISOR_REACTIONS}")
        if not float(period) > 0.0:
            raise ValueError(f"the supervisor needs a sampling period > 0 s, got {period}")
        if not float(stop_deceleration) > 0.0:
            raise ValueError(f"stop_deceleration must be > 0 rad/s², got {stop_deceleration}")
        self.robot, self.reaction, self.epsilon = robot, reaction, float(epsilon)
        self.stop_deceleration = float(stop_deceleration)
        for name, size in (("desired_state", 4), ("desired_acceleration", 2),
                           ("estimated_end_effector_state", 4), ("measured_joint_state", 4),
                           ("crossing_validated", 1), ("validated_assembly_mode", 1)):
            self.DeclareVectorInputPort(name, size)
        self._state = self.DeclareDiscreteState(
            BasicVector(np.array([0.0] + [np.nan] * 3 + [0.0] + [np.nan] * 6)))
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
        mode = int(self.GetInputPort("validated_assembly_mode").Eval(context)[0])
        if mode not in (1, -1):
            return
        if state[0] > 0.5:
            if mode == int(state[4]):
                return
            # The robot went through the locus before it stopped: stop again from here.
            new = state.copy()
        elif self.GetInputPort("crossing_validated").Eval(context)[0] > -0.5:
            return
        else:
            new = np.full(11, np.nan)
            new[0], new[1] = 1.0, context.get_time()
        measured = self.GetInputPort("measured_joint_state").Eval(context)
        q, q_dot = measured[:2], measured[2:]
        if np.isnan(new[2]):
            new[2:4] = self.robot.forward_geometry(q, mode)
        new[4], new[5], new[6:8], new[8:10] = float(mode), context.get_time(), q, q_dot
        new[10] = hold_duration(q_dot, self.stop_deceleration)
        discrete_state.get_mutable_vector(self._state).set_value(new)

    def stop_reference(self, state, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, q̇_d, q̈_d)`` of the hold (:func:`models.planning.hold.hold_reference`)
        at ``t`` for a ``supervisor_state``."""
        return hold_reference(state[6:8], state[8:10], state[10], t - state[5])

    def held_state_at(self, context, time: float) -> list | None:
        """``[q_d; q̇_d]`` of the hold at ``time`` [s] while the supervisor holds, else
        ``None`` (the plan's references pass through): what a monitor compares the robot
        with between samples."""
        hold = self._holding(context)
        if hold is None:
            return None
        q_d, q_dot_d, _ = self.stop_reference(hold, time)
        return [*q_d.tolist(), *q_dot_d.tolist()]

    def _desired_state(self, context, output):
        hold = self._holding(context)
        if hold is None:
            output.SetFromVector(self.GetInputPort("desired_state").Eval(context))
            return
        q_d, q_dot_d, _ = self.stop_reference(hold, context.get_time())
        output.SetFromVector(np.concatenate([q_d, q_dot_d]))

    def _desired_acceleration(self, context, output):
        hold = self._holding(context)
        output.SetFromVector(self.GetInputPort("desired_acceleration").Eval(context)
                             if hold is None else self.stop_reference(hold,
                                                                      context.get_time())[2])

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
