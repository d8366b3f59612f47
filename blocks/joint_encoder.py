"""Incremental joint encoders: quantization, transport delay, backward-difference velocity."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.estimation.forward_geometry import quantize_angle, quantize_angles


@TemplateSystem.define("JointEncoder_", T_list=SCALAR_TYPES)
def JointEncoder_(T):
    class Impl(LeafSystem_[T]):
        """Joint encoders sampled with the controller.

        .. pydrake_system::

            name: JointEncoder
            input_ports:
            - joint_state
            output_ports:
            - measured_joint_state

        ``joint_state`` and ``measured_joint_state`` are ``[q; q̇]`` [rad, rad/s] for
        ``num_joints`` joints (default 2: ``[q11, q21, q̇11, q̇21]``; 1 for a passive slot
        encoder ``[θ, θ̇]``). With ``counts_per_revolution = 0`` and ``delay_samples = 0`` the
        block is an ideal sensor (direct feedthrough, stateless). Otherwise it samples
        every ``period`` seconds:

        - ``offsets`` [rad] (one per joint, default 0): a constant error of each
          encoder's zero, added to the true angle (before quantization); an ideal encoder
          with offsets stays stateless, ``q + offsets``;
        - angles quantized to ``Δ = 2π/counts_per_revolution`` (round to nearest);
        - velocity: with quantization, the backward difference of quantized angles over
          one period ``(q_k − q_{k−1})/T`` (what a real drive computes); without it, the
          true velocity;
        - ``delay_samples = d``: the sample of ``d`` periods ago (``d = 0`` is direct
          feedthrough of the current sample; ``d ≥ 1`` is not).

        Discrete state: the last ``d + 1`` samples ``[q; q̇]``, newest first. Its default
        is ``initial_joint_state`` (the robot's start; other blocks' initialization events
        read it before this block's own initialization refills it from the input). With
        ``d ≥ 1`` the output depends on those samples only: a second state group holds it,
        computed when the samples shift, and ``measured_joint_state`` is that group (a
        state output port, read without a Python call).
        """

        def _construct(self, *, period: float = 0.001, counts_per_revolution: int = 0,
                       delay_samples: int = 0, initial_joint_state=None,
                       num_joints: int = 2, offsets=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            for name, value in (("counts_per_revolution", counts_per_revolution),
                                ("delay_samples", delay_samples), ("num_joints", num_joints)):
                if isinstance(value, bool) or not isinstance(value, int | np.integer) \
                        or value < 0:
                    raise ValueError(f"JointEncoder: {name} = {value!r} must be an integer "
                                     "≥ 0")
            if not (math.isfinite(float(period)) and float(period) >= 0.0):
                raise ValueError(f"JointEncoder: period = {period!r} must be ≥ 0 s")
            self.period = float(period)
            self.counts_per_revolution = int(counts_per_revolution)
            self.delay_samples = int(delay_samples)
            self.num_joints = n = int(num_joints)
            if n < 1:
                raise ValueError(f"num_joints = {num_joints} must be ≥ 1")
            self.initial_joint_state = (
                (0.0,) * 2 * n if initial_joint_state is None
                else tuple(float(v) for v in initial_joint_state))
            if len(self.initial_joint_state) != 2 * n:
                raise ValueError(f"initial_joint_state needs {2 * n} entries [q; q̇], got "
                                 f"{len(self.initial_joint_state)}")
            self.offsets = (0.0,) * n if offsets is None else tuple(float(v) for v in offsets)
            if len(self.offsets) != n or not all(np.isfinite(self.offsets)):
                raise ValueError(f"offsets = {offsets} must be {n} finite angles [rad]")
            self.has_offsets = any(v != 0.0 for v in self.offsets)
            self._offset_vector = np.concatenate([self.offsets, np.zeros(n)])
            self._input = self.DeclareVectorInputPort("joint_state", 2 * n)
            self.is_ideal = self.counts_per_revolution == 0 and self.delay_samples == 0
            #: The output is the input itself (ideal, no offsets): a diagram may wire the
            #: input's source straight to the readers of ``measured_joint_state``.
            self.is_pass_through = self.is_ideal and not self.has_offsets
            if self.is_ideal:
                self.DeclareVectorOutputPort(
                    "measured_joint_state", 2 * n,
                    lambda context, output: output.SetFromVector(
                        self._offset(self.get_input_port().Eval(context))),
                    prerequisites_of_calc={self.all_input_ports_ticket()})
                return
            if not self.period > 0.0:
                raise ValueError(f"a quantized or delayed encoder needs a sampling period > 0 "
                                 f"s, got {period}")
            true_initial = self._offset(np.asarray(self.initial_joint_state))
            initial = np.concatenate([quantize_angles(true_initial[:n],
                                                      self.counts_per_revolution),
                                      true_initial[n:]])
            buffer = np.tile(initial, self.delay_samples + 1)
            self._buffer = self.DeclareDiscreteState(BasicVector_[T](buffer))
            self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._shift)
            self.DeclareInitializationDiscreteUpdateEvent(self._fill)
            if self.delay_samples > 0:
                self._held = self.DeclareDiscreteState(
                    BasicVector_[T](np.array(self._measurement(buffer.tolist()))))
                self.DeclareStateOutputPort("measured_joint_state", self._held)
                return
            self.DeclareVectorOutputPort("measured_joint_state", 2 * n, self._calc_measured,
                                         prerequisites_of_calc={
                                             self.xd_ticket(), self.all_input_ports_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, period=other.period,
                            counts_per_revolution=other.counts_per_revolution,
                            delay_samples=other.delay_samples,
                            initial_joint_state=other.initial_joint_state,
                            num_joints=other.num_joints, offsets=other.offsets,
                            converter=converter)

        def _offset(self, joint_state):
            """``[q + offsets; q̇]`` (the input itself when every offset is 0)."""
            return joint_state + self._offset_vector if self.has_offsets else joint_state

        def _sample(self, context) -> list:
            """``[quantized q + offsets; q̇]`` of the input, as a list of scalars."""
            sample = self._offset(self._input.Eval(context)).tolist()
            n, counts = self.num_joints, self.counts_per_revolution
            return [quantize_angle(v, counts) for v in sample[:n]] + sample[n:]

        def _fill(self, context, discrete_state):
            self._store(discrete_state, self._sample(context) * (self.delay_samples + 1))

        def _shift(self, context, discrete_state):
            buffer = context.get_discrete_state(self._buffer).CopyToVector().tolist()
            self._store(discrete_state, self._sample(context) + buffer[:-2 * self.num_joints])

        def _store(self, discrete_state, buffer: list):
            """The samples ``buffer`` (newest first) and, with a delay, the output they give."""
            discrete_state.set_value(self._buffer, np.array(buffer))
            if self.delay_samples > 0:
                discrete_state.set_value(self._held, np.array(self._measurement(buffer)))

        def _measurement(self, buffer: list, newest: list | None = None) -> list:
            """``[q; q̇]`` measured from the samples ``buffer`` (newest first): the sample of
            ``d`` periods ago (``newest``, the current one, when ``d = 0``) and its
            velocity (the backward difference with the sample before it when quantized)."""
            d, n = self.delay_samples, self.num_joints
            width = 2 * n
            if newest is None:
                newest = buffer[width * (d - 1):width * d]
            previous = buffer[width * d:width * (d + 1)]
            if self.counts_per_revolution > 0:
                velocity = [(a - b) / self.period for a, b in zip(newest[:n], previous[:n],
                                                                  strict=True)]
            else:
                velocity = newest[n:]
            return newest[:n] + velocity

        def _calc_measured(self, context, output):
            """``d = 0``: the current sample, with the previous one for the velocity."""
            buffer = context.get_discrete_state(self._buffer).CopyToVector().tolist()
            output.SetFromVector(np.array(self._measurement(buffer, self._sample(context))))

    return Impl


JointEncoder = JointEncoder_[None]
