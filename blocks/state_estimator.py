"""End-effector state estimation from encoders: forward geometry selected by assembly mode."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.control.generic import check_threshold
from models.estimation.forward_geometry import (
    KERNEL_VELOCITY_SOURCES,
    end_effector_estimate,
)
from models.mechanisms.five_bar import FiveBar
from models.scalar import value_of


@TemplateSystem.define("FiveBarStateEstimator_", T_list=SCALAR_TYPES)
def FiveBarStateEstimator_(T):
    class Impl(LeafSystem_[T]):
        """Estimates the end-effector state and the assembly mode from the joint encoders
        (paper §3.4; the branch choice is explained in models.estimation.forward_geometry).

        .. pydrake_system::

            name: FiveBarStateEstimator
            input_ports:
            - measured_joint_state
            - desired_end_effector_state
            output_ports:
            - estimated_state
            - estimated_end_effector_state
            - assembly_mode

        Position: of the two forward-geometry solutions (circles of radius ``l2_i`` about
        the elbows) the one nearest the *prediction* ``x_a + (t − t_a) ẋ_a`` is chosen, so
        the estimate follows the robot through a Type 2 crossing (the nearest to the
        previous estimate would mirror back). The anchor ``(x_a, ẋ_a, t_a)`` is the last
        estimate whose two solutions were at least ``ambiguity_distance`` [m] apart (at
        most ``max_anchor_age`` [s] old): quantized encoders keep the solutions about
        ``sqrt(2 l2 δ)`` apart near the locus (0.8 mm for 2^17 counts), more than the
        robot moves in one period, so re-anchoring on the chosen branch at every sample
        would snap back to the old branch (see :mod:`models.estimation.forward_geometry`).
    Circles that
        miss each other (noise near the singularity) are clamped to the tangent point,
        never NaN; the prediction's side of the elbows' line then gives the mode.

        Velocity: ``ẋ = −A⁻¹B q̇`` with the component along ``ker A``, unobservable near the
        locus, blended by ``σ(1/κ(A), ε)`` of eq. (39) with a reference
        (:func:`models.estimation.forward_geometry.end_effector_velocity_estimate`):
        ``kernel_velocity="desired"`` (default) takes it from the desired end-effector
        velocity (paper §3.4, valid while tracking is reliable); ``"held"`` (sampled
        estimator only) takes the kernel component of the anchor estimate, the velocity
        the platform's free motion along ``ker A`` had when it was last resolved. The
        continuous-time estimator always uses the desired one.

        Ports: ``measured_joint_state`` ``[q; q̇]`` [rad, rad/s] (4);
        ``desired_end_effector_state`` ``[x_d; ẋ_d]`` [m, m/s] (4);
        ``estimated_state`` ``[q; q̇]`` (4), the measured joint state passed on for the
        controller; ``estimated_end_effector_state`` ``[x; ẋ]`` (4); ``assembly_mode`` (1),
        ±1. All outputs are direct-feedthrough.

        ``period > 0``: discrete state ``[x_a, ẋ_a, t_a, mode]`` (6) updated every
        ``period`` (unless ambiguous, see above) and at initialization, where
        ``initial_assembly_mode`` picks the first branch. Its default holds
        ``initial_end_effector_position`` at rest, so that other blocks' initialization
        events (which read it before this block's own) see the right branch.
        ``period = 0`` (continuous-time analysis): stateless, the prediction is the desired
        end-effector position (valid while tracking is reliable).
        """

        def _construct(self, *, robot: FiveBar | None = None, period: float = 0.001,
                       initial_assembly_mode: int = 1, initial_end_effector_position=None,
                       epsilon: float = 0.1, kernel_velocity: str = "desired",
                       ambiguity_distance: float = 0.002, max_anchor_age: float = 0.05,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if initial_assembly_mode not in (1, -1):
                raise ValueError(f"initial_assembly_mode must be +1 or -1, got "
                                 f"{initial_assembly_mode!r}")
            self.robot = robot or FiveBar.paper_prototype()
            self.period = float(period)
            if self.period < 0.0:
                raise ValueError(f"period must be ≥ 0 s, got {period}")
            self.initial_assembly_mode = int(initial_assembly_mode)
            self.initial_end_effector_position = (
                None if initial_end_effector_position is None
                else tuple(float(v) for v in initial_end_effector_position))
            self.epsilon = check_threshold("epsilon", epsilon)
            if kernel_velocity not in KERNEL_VELOCITY_SOURCES:
                raise ValueError(f"kernel_velocity = {kernel_velocity!r} is not one of "
                                 f"{KERNEL_VELOCITY_SOURCES}")
            self.kernel_velocity = kernel_velocity
            self.ambiguity_distance = float(ambiguity_distance)
            self.max_anchor_age = float(max_anchor_age)
            if not (self.ambiguity_distance >= 0.0 and self.max_anchor_age > 0.0):
                raise ValueError(f"ambiguity_distance = {ambiguity_distance} m must be ≥ 0 and "
                                 f"max_anchor_age = {max_anchor_age} s > 0")
            self._measured = self.DeclareVectorInputPort("measured_joint_state", 4)
            self._desired = self.DeclareVectorInputPort("desired_end_effector_state", 4)
            tickets = {self.all_input_ports_ticket()}
            if self.period > 0.0:
                initial = np.zeros(6)
                initial[:2] = self.initial_end_effector_position or (0.0, 0.0)
                initial[5] = self.initial_assembly_mode
                self._memory = self.DeclareDiscreteState(BasicVector_[T](initial))
                self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._remember)
                self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
                tickets |= {self.xd_ticket(), self.time_ticket()}
            self.DeclareVectorOutputPort(
                "estimated_state", 4,
                lambda context, output: output.SetFromVector(self._measured.Eval(context)),
                prerequisites_of_calc={self.all_input_ports_ticket()})
            # One evaluation of the estimate per context change, shared by both outputs.
            self._estimate_cache = self.DeclareCacheEntry(
                description="end-effector estimate [x, y, ẋ, ẏ, mode, branch separation]",
                value_producer=ValueProducer(
                    allocate=lambda: AbstractValue.Make(np.zeros(6)),
                    calc=lambda context, value: value.set_value(self._estimate(context))),
                prerequisites_of_calc=tickets)
            self.DeclareVectorOutputPort(
                "estimated_end_effector_state", 4,
                lambda context, output: output.SetFromVector(
                    self._estimate_cache.Eval(context)[:4]),
                prerequisites_of_calc={self._estimate_cache.ticket()})
            self.DeclareVectorOutputPort(
                "assembly_mode", 1,
                lambda context, output: output.SetFromVector(
                    self._estimate_cache.Eval(context)[4:5]),
                prerequisites_of_calc={self._estimate_cache.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, robot=other.robot, period=other.period,
                            initial_assembly_mode=other.initial_assembly_mode,
                            initial_end_effector_position=other.initial_end_effector_position,
                            epsilon=other.epsilon, kernel_velocity=other.kernel_velocity,
                            ambiguity_distance=other.ambiguity_distance,
                            max_anchor_age=other.max_anchor_age, converter=converter)

        def _estimate(self, context, prediction=None):
            """``[x, y, ẋ, ẏ, mode]`` from the inputs and the remembered estimate."""
            measured = self._measured.Eval(context).tolist()
            desired = self._desired.Eval(context).tolist()
            kernel_reference = desired[2:]
            if self.period > 0.0:
                memory = context.get_discrete_state(self._memory).CopyToVector().tolist()
                if self.kernel_velocity == "held":
                    kernel_reference = memory[2:4]
                if prediction is None:
                    elapsed = context.get_time() - memory[4]
                    prediction = (memory[0] + elapsed * memory[2], memory[1] + elapsed * memory[3])
            elif prediction is None:
                prediction = desired[:2]
            x0, x1, x_dot0, x_dot1, mode, separation = end_effector_estimate(
                self.robot, measured[:2], measured[2:], prediction, kernel_reference,
                self.epsilon)
            return np.array([x0, x1, x_dot0, x_dot1, mode + 0.0 * x0, separation + 0.0 * x0])

        def _initialize(self, context, discrete_state):
            measured = self._measured.Eval(context)
            x = self.robot.forward_geometry(measured[:2], self.initial_assembly_mode)
            self._store(context, discrete_state, self._estimate(context, prediction=x))

        def _remember(self, context, discrete_state):
            """Re-anchor the prediction on the current estimate unless the branch choice is
            ambiguous (solutions closer than ``ambiguity_distance``), for at most
            ``max_anchor_age`` seconds."""
            estimate = self._estimate_cache.Eval(context).tolist()
            anchored = context.get_discrete_state(self._memory).GetAtIndex(4)
            age = value_of(context.get_time() - anchored)
            if value_of(estimate[5]) >= self.ambiguity_distance or age >= self.max_anchor_age:
                self._store(context, discrete_state, estimate)

        def _store(self, context, discrete_state, estimate):
            """The memory ``[x, y, ẋ, ẏ, time, mode]`` of ``estimate = [x, y, ẋ, ẏ, mode, …]``."""
            discrete_state.set_value(np.array([*estimate[:4], context.get_time(), estimate[4]]))

        def remembered_assembly_mode(self, context) -> int:
            """The assembly mode kept in the state (period > 0)."""
            return int(value_of(context.get_discrete_state(self._memory).CopyToVector()[5]))

    return Impl


FiveBarStateEstimator = FiveBarStateEstimator_[None]
