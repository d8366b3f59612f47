"""Switches the references to a safe hold, or to a slower second attempt, when a planned
crossing is not validated."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from models.estimation.crossing_validation import SUPERVISOR_REACTIONS
from models.estimation.forward_geometry import (
    end_effector_estimate,
    end_effector_velocity_estimate,
)
from models.mechanisms.five_bar import FiveBar
from models.planning.hold import hold_duration, hold_reference
from models.planning.trajectory import CrossingTrajectory, Leg, TrajectoryError, time_scaled

#: Entries of ``supervisor_state`` (:class:`CrossingSupervisor`).
SUPERVISOR_STATE_SIZE = 16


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
        - verdict_window
        - desired_end_effector_state
        output_ports:
        - desired_state
        - desired_acceleration
        - estimated_end_effector_state
        - supervisor_state
        - desired_end_effector_state
        - law_selection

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

    ``reaction = "replan"``: the same stop, then, once the joints are back at rest and the
    validator has decided the mode they rest in, a second attempt at the failed crossing
    (at most ``max_retries`` of them): the failed crossing's leg re-planned from rest at
    ``x_r = FG_m(q)`` of the measured joints, through the same crossing to the same end,
    with the plan's legs after it, all ``retry_time_scale`` = s times slower
    (:func:`models.planning.trajectory.time_scaled`: velocities / s, accelerations / s²,
    windows × s; the inertial torques and the model's error on them scale as 1/s², which
    is what a crossing prevented by the torque limit or bounced back by the model error
    asks for). The planner checks the retry as any plan (reach, Type 1 margin, the crossing
    criterion, one sign change per window, the torque limit); a retry it refuses leaves the
    robot held (:meth:`retry_plan` says why). While the retry runs, its references replace
    the plan's, ``desired_end_effector_state`` (to the estimator; the plan's otherwise) is
    the retry's, and the
    end-effector estimate is the validated mode's branch outside the retry's windows, the
    branch nearest the retry's desired position inside them and until the validator decides
    after each (``x`` and ``ẋ`` as for the hold). After each retry window the validated mode
    is compared with the retry's planned one: equal, the retry goes on (``retry windows
    validated`` counts it); opposite, the robot is stopped and held again from there
    (``t_h``, ``x_h`` are then that detection's), or retried again while retries remain.
    The simulation must last long enough for the slower retry (``simulation.duration``).
    ``law_selection`` (1) is 0, then 1 from the first retry attempt on (to the controller,
    when it has a ``retry_law``: another law for the retries, ``supervisor.retry_epsilon``,
    ``retry_epsilon_s``, ``retry_natural_frequency``); from then on the supervisor's own σ
    blend of ``ẋ`` uses ``retry_epsilon`` (default ``epsilon``), as the retry law does.

    Ports: ``desired_state`` ``[q_d; q̇_d]`` [rad, rad/s] (4), ``desired_acceleration``
    [rad/s²] (2), ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4),
    ``measured_joint_state`` ``[q; q̇]`` (4), ``crossing_validated`` (1),
    ``validated_assembly_mode`` (1), ``verdict_window`` (1) the validator's window index,
    ``desired_end_effector_state`` ``[x_d; ẋ_d]`` (4) the plan's; outputs the same
    references (direct feedthrough; ``desired_end_effector_state`` depends on that input,
    the state and time only) and ``supervisor_state``
    ``[active, t_h, x_h, y_h, mode, t_s, q_s1, q_s2, q̇_s1, q̇_s2, T_s, retries, t_r, k,
    validated, t_v]`` (16): ``active`` 0 tracking the plan, 1 stopping or holding, 2
    following a retry; ``t_h`` [s] the detection (NaN before), ``x_h`` [m] the end-effector
    there in the validated mode (from the start of a retry, its start ``x_r``); ``mode``
    the mode held (during a retry, the mode it started in); ``t_s`` [s] the start of the
    current stop, from ``q_s`` [rad] at ``q̇_s`` [rad/s], lasting ``T_s`` [s]; ``retries``
    the attempts made (planned or refused), ``t_r`` [s] the start of the last planned one
    (NaN if none), ``k`` the failed planned crossing (0-based, NaN before), ``validated``
    the retry's windows validated so far, ``t_v`` [s] the last retry verdict (NaN before).
    Discrete state ``supervisor_state``, updated every ``period``. Float only (a switch on
    values). ``robot`` is the controller's model of the robot (the loop's builder passes
    it): the supervisor sees the robot through the encoders and that model only, as the
    validator. ``plan``: the planned :class:`~models.planning.trajectory.CrossingTrajectory`
    (``replan`` needs it).
    """

    #: Default ``a_s`` [rad/s²] of eq. (1) of :mod:`models.planning.hold`.
    DEFAULT_STOP_DECELERATION = 200.0

    def __init__(self, *, robot: FiveBar, reaction: str = "none", period: float = 0.001,
                 epsilon: float = 0.1, stop_deceleration: float = DEFAULT_STOP_DECELERATION,
                 plan: CrossingTrajectory | None = None, retry_time_scale: float = 2.0,
                 max_retries: int = 1, retry_epsilon: float | None = None):
        LeafSystem.__init__(self)
        if reaction not in SUPERVISOR_REACTIONS:
            raise ValueError(f"reaction = {reaction!r} is not one of {SUPERVISOR_REACTIONS}")
        if not float(period) > 0.0:
            raise ValueError(f"the supervisor needs a sampling period > 0 s, got {period}")
        if not float(stop_deceleration) > 0.0:
            raise ValueError(f"stop_deceleration must be > 0 rad/s², got {stop_deceleration}")
        if reaction == "replan" and not isinstance(plan, CrossingTrajectory):
            raise ValueError("reaction = 'replan' needs the plan (a CrossingTrajectory) to "
                             "re-plan its failed crossing")
        if not (np.isfinite(retry_time_scale) and retry_time_scale >= 1.0):
            raise ValueError(f"retry_time_scale = {retry_time_scale} must be a finite factor "
                             "≥ 1 (the retry runs that many times slower)")
        if not (isinstance(max_retries, int) and max_retries >= 0):
            raise ValueError(f"max_retries = {max_retries!r} must be an integer ≥ 0")
        self.robot, self.reaction, self.epsilon = robot, reaction, float(epsilon)
        self.retry_epsilon = self.epsilon if retry_epsilon is None else float(retry_epsilon)
        self.stop_deceleration = float(stop_deceleration)
        self.plan, self.retry_time_scale = plan, float(retry_time_scale)
        self.max_retries = int(max_retries)
        self._retry_plans = {}  # (k, x_r): the retry's plan or the planner's refusal
        for name, size in (("desired_state", 4), ("desired_acceleration", 2),
                           ("estimated_end_effector_state", 4), ("measured_joint_state", 4),
                           ("crossing_validated", 1), ("validated_assembly_mode", 1),
                           ("verdict_window", 1), ("desired_end_effector_state", 4)):
            self.DeclareVectorInputPort(name, size)
        initial = np.full(SUPERVISOR_STATE_SIZE, np.nan)
        initial[[0, 4, 11, 14]] = 0.0
        self._state = self.DeclareDiscreteState(BasicVector(initial))
        if reaction != "none":
            self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        for name, size, calc in (("desired_state", 4, self._desired_state),
                                 ("desired_acceleration", 2, self._desired_acceleration),
                                 ("estimated_end_effector_state", 4, self._end_effector)):
            self.DeclareVectorOutputPort(name, size, calc)
        self.DeclareStateOutputPort("supervisor_state", self._state)
        self.DeclareVectorOutputPort(
            "desired_end_effector_state", 4, self._desired_end_effector,
            prerequisites_of_calc={
                self.input_port_ticket(self.GetInputPort("desired_end_effector_state")
                                       .get_index()),
                self.xd_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort(
            "law_selection", 1, lambda context, output: output.SetAtIndex(
                0, float(self._retried(context.get_discrete_state(self._state).value()))),
            prerequisites_of_calc={self.xd_ticket()})

    @staticmethod
    def _retried(state) -> bool:
        """Whether a retry has been attempted (``law_selection`` 1 from then on)."""
        return state[11] > 0.5

    def _holding(self, context):
        state = context.get_discrete_state(self._state).value()
        return state if state[0] > 0.5 else None

    def _stop(self, new, context, mode):
        """Start a stop in ``mode`` from the measured state now (fills ``new``)."""
        measured = self.GetInputPort("measured_joint_state").Eval(context)
        q, q_dot = measured[:2], measured[2:]
        if np.isnan(new[2]):
            new[2:4] = self.robot.forward_geometry(q, mode)
        new[0], new[4], new[5] = 1.0, float(mode), context.get_time()
        new[6:8], new[8:10] = q, q_dot
        new[10] = hold_duration(q_dot, self.stop_deceleration)

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state).value()
        mode = int(self.GetInputPort("validated_assembly_mode").Eval(context)[0])
        if mode not in (1, -1):
            return
        t = context.get_time()
        new = state.copy()
        if state[0] > 1.5:  # following a retry
            plan = self.retry_plan(state)
            windows = [c.window for c in plan.crossings]
            done = int(state[14])
            if done >= len(windows) or t - state[12] + 1e-9 < windows[done][1]:
                return
            planned = plan.assembly_mode(windows[done][1])
            new[15] = t
            if mode == planned:
                new[14] = done + 1
            else:  # bounced back again: stop and hold (or retry) from here
                new[1], new[2:4], new[13] = t, np.nan, state[13] + done
                self._stop(new, context, mode)
        elif state[0] > 0.5:  # stopping or holding
            if mode != int(state[4]):
                # The robot went through the locus before it stopped: stop again from here.
                self._stop(new, context, mode)
            elif (self.reaction == "replan" and int(state[11]) < self.max_retries
                  and t + 1e-9 >= state[5] + state[10] and not np.isnan(state[13])):
                self._start_retry(new, context, mode)
            else:
                return
        elif self.GetInputPort("crossing_validated").Eval(context)[0] > -0.5:
            return
        else:
            new[1] = t
            new[13] = self.GetInputPort("verdict_window").Eval(context)[0]
            self._stop(new, context, mode)
        discrete_state.get_mutable_vector(self._state).set_value(new)

    def _start_retry(self, new, context, mode):
        q = self.GetInputPort("measured_joint_state").Eval(context)[:2]
        new[11] += 1.0
        new[2:4] = self.robot.forward_geometry(q, mode)  # the retry's start, x_r
        new[12] = context.get_time()
        if isinstance(self.retry_plan(new), CrossingTrajectory):
            new[0], new[14], new[15] = 2.0, 0.0, np.nan
        else:  # refused by the planner: held where it is
            new[12] = np.nan

    def retry_plan(self, state) -> CrossingTrajectory | str:
        """The retry's plan for a ``supervisor_state`` (time from its start ``t_r``), or
        the planner's refusal (a message): the failed crossing ``k``'s leg from rest at
        ``x_r`` (entries 2-3 when the retry started) and the legs after it, time-scaled."""
        k = int(state[13])
        key = (k, float(state[2]), float(state[3]))
        found = self._retry_plans.get(key)
        if found is None:
            plan = self.plan
            legs = [index for index, leg in enumerate(plan.legs) if leg.crossing is not None]
            first = legs[k]
            failed = plan.legs[first]
            retry = [Leg(start=key[1:], end=failed.end, duration=failed.duration,
                         crossing=failed.crossing), *plan.legs[first + 1:]]
            try:
                found = CrossingTrajectory(
                    robot=plan.robot, legs=[time_scaled(leg, self.retry_time_scale)
                                            for leg in retry],
                    criterion_tolerance_deg=plan.criterion_tolerance_deg,
                    locus_tolerance=plan.locus_tolerance, type1_margin=plan.type1_margin,
                    check_period=plan.check_period)
            except (TrajectoryError, ValueError) as error:
                found = (f"the planner refused the retry from ({key[1]:.4f}, {key[2]:.4f}) m: "
                         f"{error}")
            self._retry_plans[key] = found
        return found

    def _retry_references(self, state, t):
        """``(x_d, ẋ_d, ẍ_d, q_d, q̇_d, q̈_d)`` of the running retry at ``t``."""
        return self.retry_plan(state).references(t - state[12])

    def stop_reference(self, state, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, q̇_d, q̈_d)`` of the hold (:func:`models.planning.hold.hold_reference`)
        at ``t`` for a ``supervisor_state``."""
        return hold_reference(state[6:8], state[8:10], state[10], t - state[5])

    def _joint_reference(self, state, t):
        if state[0] > 1.5:
            return self._retry_references(state, t)[3:]
        return self.stop_reference(state, t)

    def held_state_at(self, context, time: float) -> list | None:
        """``[q_d; q̇_d]`` of the hold or the retry at ``time`` [s] while the supervisor
        acts, else ``None`` (the plan's references pass through): what a monitor compares
        the robot with between samples."""
        hold = self._holding(context)
        if hold is None:
            return None
        q_d, q_dot_d, _ = self._joint_reference(hold, time)
        return [*q_d.tolist(), *q_dot_d.tolist()]

    def _desired_state(self, context, output):
        hold = self._holding(context)
        if hold is None:
            output.SetFromVector(self.GetInputPort("desired_state").Eval(context))
            return
        q_d, q_dot_d, _ = self._joint_reference(hold, context.get_time())
        output.SetFromVector(np.concatenate([q_d, q_dot_d]))

    def _desired_acceleration(self, context, output):
        hold = self._holding(context)
        output.SetFromVector(self.GetInputPort("desired_acceleration").Eval(context)
                             if hold is None else self._joint_reference(
                                 hold, context.get_time())[2])

    def _desired_end_effector(self, context, output):
        state = context.get_discrete_state(self._state).value()
        if state[0] > 1.5:
            x_d, x_dot_d = self._retry_references(state, context.get_time())[:2]
            output.SetFromVector(np.concatenate([x_d, x_dot_d]))
        else:  # the plan's (the hold replaces the estimator's estimate anyway)
            output.SetFromVector(self.GetInputPort("desired_end_effector_state").Eval(context))

    def _end_effector(self, context, output):
        hold = self._holding(context)
        estimate = self.GetInputPort("estimated_end_effector_state").Eval(context)
        if hold is None:
            output.SetFromVector(estimate)
            return
        measured = self.GetInputPort("measured_joint_state").Eval(context)
        q, q_dot = measured[:2], measured[2:]
        mode = int(hold[4])
        if hold[0] > 1.5:
            t = context.get_time()
            x_d, x_dot_d = self._retry_references(hold, t)[:2]
            plan = self.retry_plan(hold)
            done = int(hold[14])
            if done < len(plan.crossings) and t - hold[12] + 1e-9 >= plan.crossings[done].window[0]:
                # In the window, or after it until the validator decides: the branch
                # nearest the retry's desired position.
                x0, x1, x_dot0, x_dot1, _, _ = end_effector_estimate(
                    self.robot, q, q_dot, x_d, x_dot_d, self.retry_epsilon)
                output.SetFromVector(np.array([x0, x1, x_dot0, x_dot1]))
                return
            mode = plan.assembly_mode(t - hold[12])
            reference = x_dot_d
        else:
            reference = (0.0, 0.0)
        x = self.robot.forward_geometry(q, mode)
        x_dot, _ = end_effector_velocity_estimate(
            self.robot, x, q, q_dot, reference,
            self.retry_epsilon if self._retried(hold) else self.epsilon)
        output.SetFromVector(np.concatenate([x, x_dot]))
