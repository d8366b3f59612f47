"""Incremental joint encoders: quantization, transport delay, backward-difference velocity."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from models.estimation import quantize_angles


@TemplateSystem.define("JointEncoder_")
def JointEncoder_(T):
    class Impl(LeafSystem_[T]):
        """Joint encoders sampled with the controller.

        .. pydrake_system::

            name: JointEncoder
            input_ports:
            - joint_state
            output_ports:
            - measured_joint_state

        ``joint_state`` and ``measured_joint_state`` are ``[q11, q21, q̇11, q̇21]``
        [rad, rad/s]. With ``counts_per_revolution = 0`` and ``delay_samples = 0`` the
        block is an ideal sensor (direct feedthrough, stateless). Otherwise it samples
        every ``period`` seconds:

        - angles quantized to ``Δ = 2π/counts_per_revolution`` (round to nearest);
        - velocity: with quantization, the backward difference of quantized angles over
          one period ``(q_k − q_{k−1})/T`` (what a real drive computes); without it, the
          true velocity;
        - ``delay_samples = d``: the sample of ``d`` periods ago (``d = 0`` is direct
          feedthrough of the current sample; ``d ≥ 1`` is not).

        Discrete state: the last ``d + 1`` samples ``[q; q̇]``, newest first. Its default
        is ``initial_joint_state`` (the robot's start; other blocks' initialization events
        read it before this block's own initialization refills it from the input).
        """

        def _construct(self, *, period: float = 0.001, counts_per_revolution: int = 0,
                       delay_samples: int = 0, initial_joint_state=(0.0, 0.0, 0.0, 0.0),
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if counts_per_revolution < 0 or delay_samples < 0:
                raise ValueError(f"counts_per_revolution = {counts_per_revolution} and "
                                 f"delay_samples = {delay_samples} must be ≥ 0")
            self.period = float(period)
            self.counts_per_revolution = int(counts_per_revolution)
            self.delay_samples = int(delay_samples)
            self.initial_joint_state = tuple(float(v) for v in initial_joint_state)
            self.DeclareVectorInputPort("joint_state", 4)
            self.is_ideal = self.counts_per_revolution == 0 and self.delay_samples == 0
            if self.is_ideal:
                self.DeclareVectorOutputPort(
                    "measured_joint_state", 4,
                    lambda context, output: output.SetFromVector(
                        self.get_input_port().Eval(context)),
                    prerequisites_of_calc={self.all_input_ports_ticket()})
                return
            if not self.period > 0.0:
                raise ValueError(f"a quantized or delayed encoder needs a sampling period > 0 "
                                 f"s, got {period}")
            initial = np.concatenate([quantize_angles(self.initial_joint_state[:2],
                                                      self.counts_per_revolution),
                                      self.initial_joint_state[2:]])
            self._buffer = self.DeclareDiscreteState(
                BasicVector_[T](np.tile(initial, self.delay_samples + 1)))
            self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._shift)
            self.DeclareInitializationDiscreteUpdateEvent(self._fill)
            tickets = {self.xd_ticket()}
            if self.delay_samples == 0:
                tickets.add(self.all_input_ports_ticket())
            self.DeclareVectorOutputPort("measured_joint_state", 4, self._calc_measured,
                                         prerequisites_of_calc=tickets)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, period=other.period,
                            counts_per_revolution=other.counts_per_revolution,
                            delay_samples=other.delay_samples,
                            initial_joint_state=other.initial_joint_state, converter=converter)

        def _sample(self, context):
            sample = self.get_input_port().Eval(context)
            return np.concatenate([quantize_angles(sample[:2], self.counts_per_revolution),
                                   sample[2:]])

        def _fill(self, context, discrete_state):
            discrete_state.set_value(np.tile(self._sample(context), self.delay_samples + 1))

        def _shift(self, context, discrete_state):
            buffer = context.get_discrete_state(self._buffer).CopyToVector()
            discrete_state.set_value(np.concatenate([self._sample(context), buffer[:-4]]))

        def _calc_measured(self, context, output):
            buffer = context.get_discrete_state(self._buffer).CopyToVector()
            d = self.delay_samples
            newest = self._sample(context) if d == 0 else buffer[4 * (d - 1):4 * d]
            previous = buffer[4 * d:4 * d + 4]
            if self.counts_per_revolution > 0:
                velocity = (newest[:2] - previous[:2]) / self.period
            else:
                velocity = newest[2:]
            output.SetFromVector(np.concatenate([newest[:2], velocity]))

    return Impl


JointEncoder = JointEncoder_[None]
