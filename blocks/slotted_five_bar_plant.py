"""The slotted five-bar's dynamics (LPJTS case) as a continuous-time Drake system, in the
passive coordinates (θ, ρ) of the slot."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.mechanisms.slotted_five_bar import SlottedFiveBar
from models.scalar import value_of


@TemplateSystem.define("SlottedFiveBarPlant_", T_list=SCALAR_TYPES)
def SlottedFiveBarPlant_(T):
    class Impl(LeafSystem_[T]):
        """The paper's five-bar with a passive slotted guide pivoted at ``A3`` (Six et al.
        2017, §2.3.2; :mod:`models.mechanisms.slotted_five_bar`), simulated in the passive
    coordinates
        ``(θ, ρ)``, which stay regular through the LPJTS singularity ``ρ = 0``.

        .. pydrake_system::

            name: SlottedFiveBarPlant
            input_ports:
            - actuation
            output_ports:
            - joint_state
            - end_effector_state
            - assembly_mode
            - passive_joint_state

        Continuous state ``[θ, ρ, θ̇, ρ̇]`` [rad, m, rad/s, m/s]: slot angle and signed slider
        offset from the pivot. Dynamics (:meth:`SlottedFiveBar.forward_dynamics`), with
        ``K = ∂q_a/∂(θ, ρ) = −B⁻¹ A Jd``, ``k_a = B⁻¹(A d − b)``:
        ``M_s q̈_d = Kᵀ(τ − f(q̇_a) − Z k_a) + (−2 (m + m_s) ρ ρ̇ θ̇, (m + m_s) ρ θ̇²)``,
        ``M_s = Kᵀ Z K + diag((m + m_s) ρ² + I3, m + m_s) ⪰ diag(I3, m_s)``; actuator friction
        of eq. (58) with ``sign`` smoothed as ``tanh(q̇/v)``; the guide is frictionless.

        Ports: ``actuation`` ``τ = (τ11, τ21)`` [N·m]; ``joint_state``
        ``[q11, q21, q̇11, q̇21]`` [rad, rad/s] (the active encoders' view: five-bar IGM of
        ``x``, ``q̇ = −B⁻¹A ẋ``); ``end_effector_state`` ``[x, y, ẋ, ẏ]`` [m, m/s] with
        ``x = A3 + ρ u(θ)``, ``ẋ = ρ̇ u + ρ θ̇ u⊥``; ``assembly_mode`` ``[sign det A]`` of the
        five-bar (±1; the arch keeps it constant); ``passive_joint_state`` the state
        ``[θ, ρ, θ̇, ρ̇]``. Same ports as :class:`blocks.five_bar_plant.FiveBarPlant` plus the
        last. No output is direct-feedthrough.

        Numeric parameter 0: :meth:`SlottedFiveBar.dynamic_parameter_vector` (the five-bar's
        eight, then ``I3`` [kg·m²], ``m_s`` [kg]; a context may vary them; on AutoDiffXd
        their values are used, without derivatives). Geometry (five-bar, ``A3``) is fixed at
        construction.

        Limits: raises ``ValueError`` if the platform leaves the five-bar's workspace or
        reaches its Type 1 boundary (``B`` singular); the five-bar's own Type 2 locus is
        regular for these coordinates but not for the LPJTS law. Not designed for: gravity,
        friction in the slot or at the pivot, a slider with rotational inertia.
        """

        def _construct(self, *, robot: SlottedFiveBar | None = None,
                       initial_passive_position=(-1.0471975511965976, 0.03), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.robot = robot or SlottedFiveBar.issue_prototype()
            self.initial_passive_position = tuple(float(v) for v in initial_passive_position)
            if len(self.initial_passive_position) != 2:
                raise ValueError(f"initial_passive_position must be (θ [rad], ρ [m]), got "
                                 f"{initial_passive_position!r}")
            self.robot.state(self.initial_passive_position, (0.0, 0.0))  # reachable?
            self._robot_for = {}
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](self.robot.dynamic_parameter_vector()))
            self.DeclareContinuousState(
                BasicVector_[T](np.array([*self.initial_passive_position, 0.0, 0.0])), 2, 2, 0)
            self.DeclareVectorInputPort("actuation", 2)
            state_only = {self.xc_ticket()}
            self.DeclareVectorOutputPort("joint_state", 4, self._calc_joint_state,
                                         prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("end_effector_state", 4, self._calc_end_effector_state,
                                         prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("assembly_mode", 1, self._calc_assembly_mode,
                                         prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort(
                "passive_joint_state", 4,
                lambda context, output: output.SetFromVector(
                    context.get_continuous_state_vector().CopyToVector()),
                prerequisites_of_calc=state_only)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, robot=other.robot,
                            initial_passive_position=other.initial_passive_position,
                            converter=converter)

        # ------------------------------------------------------------- helpers
        def robot_in(self, context) -> SlottedFiveBar:
            """The mechanism with the context's dynamic parameters (cached by value)."""
            values = context.get_numeric_parameter(self._parameter_index).CopyToVector()
            values = tuple(value_of(v) for v in values)
            robot = self._robot_for.get(values)
            if robot is None:
                robot = self.robot.with_dynamic_parameters(values)
                self._robot_for = {values: robot}
            return robot

        def SetPassiveState(self, context, position, velocity=(0.0, 0.0)):
            """Set the continuous state from ``(θ, ρ)`` [rad, m] and ``(θ̇, ρ̇)``."""
            self.robot.state(position, velocity)
            context.SetContinuousState(np.concatenate([position, velocity]))

        def _state(self, context):
            s = context.get_continuous_state_vector().CopyToVector().tolist()
            return self.robot.state(s[:2], s[2:])

        # ------------------------------------------------------------- dynamics
        def DoCalcTimeDerivatives(self, context, derivatives):
            s = context.get_continuous_state_vector().CopyToVector().tolist()
            tau = self.get_input_port(0).Eval(context).tolist()
            acceleration = self.robot_in(context).forward_dynamics(s[:2], s[2:], tau)
            derivatives.get_mutable_vector().SetFromVector(
                np.array([s[2], s[3], acceleration[0], acceleration[1]]))

        def _calc_joint_state(self, context, output):
            state = self._state(context)
            output.SetFromVector(np.array([*state.q, *state.q_dot]))

        def _calc_end_effector_state(self, context, output):
            state = self._state(context)
            output.SetFromVector(np.array([*state.x, *state.x_dot]))

        def _calc_assembly_mode(self, context, output):
            s = context.get_continuous_state_vector().CopyToVector().tolist()
            x = self.robot.platform_point(s[0], s[1])
            output.SetFromVector(np.array([float(self.robot.five_bar.assembly_mode(x)) + 0.0
                                           * s[0]]))

    return Impl


SlottedFiveBarPlant = SlottedFiveBarPlant_[None]
