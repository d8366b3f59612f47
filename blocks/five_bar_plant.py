"""The five-bar's dynamics as a continuous-time Drake system, in end-effector coordinates."""

from __future__ import annotations

from math import isfinite

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector_,
    LeafSystem_,
    NumericParameterIndex,
    ValueProducer,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.mechanisms.five_bar import FiveBar
from models.scalar import checked2, value_of


@TemplateSystem.define("FiveBarPlant_", T_list=SCALAR_TYPES)
def FiveBarPlant_(T):
    class Impl(LeafSystem_[T]):
        """The planar five-bar robot (Six et al. 2017, eq. 56), simulated in end-effector
        coordinates, which stay regular through Type 2 singularities.

        .. pydrake_system::

            name: FiveBarPlant
            input_ports:
            - actuation
            output_ports:
            - joint_state
            - end_effector_state
            - assembly_mode

        Continuous state ``[x, y, ẋ, ẏ]`` [m, m/s]. Dynamics
        (:meth:`~models.mechanisms.five_bar.FiveBar.forward_dynamics`), with ``J = −B⁻¹A``
        (``q̇ = J ẋ``): ``M ẍ = Jᵀ(τ − f − g_q) + (Jᵀ M_qq + M_xq) B⁻¹ b − c_x − g_x``,
        ``M = M_xx I + Jᵀ M_qq J + Jᵀ M_qx + M_xq J`` (the paper's robot:
        ``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f(q̇)) + Jᵀ Z B⁻¹ b``), friction of eq. (58) with
        ``sign`` smoothed as ``tanh(q̇/v)`` (``v = friction_smoothing_velocity``) plus the
        robot's viscous term, gravity in the plane of the robot.

        Ports: ``actuation`` ``τ = (τ11, τ21)`` [N·m]; ``joint_state``
        ``[q11, q21, q̇11, q̇21]`` [rad, rad/s] (what the encoders see: inverse geometry of
        the robot's working mode, ``q̇ = J ẋ``); ``end_effector_state`` ``[x, y, ẋ, ẏ]``;
        ``assembly_mode`` ``[sign det A]`` (±1, 0 exactly on the locus). No output is
        direct-feedthrough.

        Numeric parameter 0: the dynamic parameters of
        :meth:`~models.mechanisms.five_bar.FiveBar.dynamic_parameter_vector` (a context may vary
        them;
        on AutoDiffXd their values are used, without derivatives). The geometry and the
        general model's fields (link masses, centres of mass, distal inertias, gravity,
        viscous friction) are fixed at construction.

        Limits: raises :class:`~models.mechanisms.five_bar.Type1SingularityError` when the state
        comes
        within ``type1_margin`` (sine of a proximal–distal angle) of the workspace
        boundary, and ``ValueError`` if it leaves the workspace: end-effector coordinates
        break down there. Not designed for: link flexibility, joint limits.
        """

        def _construct(self, *, robot: FiveBar | None = None,
                       initial_end_effector_position=(0.0, 0.15), type1_margin: float = 1e-3,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.robot = robot or FiveBar.paper_prototype()
            self.type1_margin = float(type1_margin)
            self.initial_end_effector_position = tuple(float(v) for v in
                                                       initial_end_effector_position)
            self.robot.inverse_geometry(self.initial_end_effector_position)  # reachable?
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](self.robot.dynamic_parameter_vector()))
            # The robot of the context's parameters, rebuilt only when they change.
            self._robot_cache = self.DeclareCacheEntry(
                description="the robot with the context's dynamic parameters",
                value_producer=ValueProducer(
                    allocate=lambda: AbstractValue.Make(self.robot),
                    calc=lambda context, value: value.set_value(self._robot_of(context))),
                prerequisites_of_calc={
                    self.numeric_parameter_ticket(NumericParameterIndex(self._parameter_index))})
            state_index = self.DeclareContinuousState(
                BasicVector_[T](np.array([*self.initial_end_effector_position, 0.0, 0.0])),
                2, 2, 0)
            self._actuation = self.DeclareVectorInputPort("actuation", 2)
            self._is_float = T is float
            self._default_parameters = self.robot.dynamic_parameter_vector().tolist()
            self._joint_state = self.DeclareVectorOutputPort(
                "joint_state", 4, self._calc_joint_state,
                prerequisites_of_calc={self.xc_ticket()})
            self.DeclareStateOutputPort("end_effector_state", state_index)
            # From the joint state (cached by Drake): one inverse geometry per state for both.
            self.DeclareVectorOutputPort("assembly_mode", 1, self._calc_assembly_mode,
                                         prerequisites_of_calc={self.xc_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, robot=other.robot,
                            initial_end_effector_position=other.initial_end_effector_position,
                            type1_margin=other.type1_margin, converter=converter)

        # ------------------------------------------------------------- helpers
        def robot_in(self, context) -> FiveBar:
            """The robot with the context's dynamic parameters (a Drake cache entry that
            depends on them only)."""
            return self._robot_cache.Eval(context)

        def _robot_of(self, context) -> FiveBar:
            values = [value_of(v) for v in
                      context.get_numeric_parameter(self._parameter_index).CopyToVector()]
            if values == self._default_parameters:
                return self.robot
            return self.robot.with_dynamic_parameters(values)

        def SetEndEffectorState(self, context, position, velocity=(0.0, 0.0)):
            """Set the continuous state from an end-effector point [m] and velocity [m/s]."""
            self.robot.inverse_geometry(position)
            context.SetContinuousState(np.concatenate([position, velocity]))

        # ------------------------------------------------------------- dynamics
        def DoCalcTimeDerivatives(self, context, derivatives):
            x0, x1, xd0, xd1 = context.get_continuous_state_vector().CopyToVector().tolist()
            tau0, tau1 = self._actuation.Eval(context).tolist()
            if not (self._is_float and isfinite(tau0) and isfinite(tau1)):
                tau0, tau1 = checked2([tau0, tau1],
                                      f"{self.get_name()} actuation: joint torques τ [N·m]")
            xdd0, xdd1 = self._robot_cache.Eval(context).forward_dynamics_scalars(
                x0, x1, xd0, xd1, tau0, tau1, self.type1_margin)
            derivatives.SetFromVector(np.array([xd0, xd1, xdd0, xdd1]))

        def _calc_joint_state(self, context, output):
            s = context.get_continuous_state_vector().CopyToVector().tolist()
            q, q_dot, _ = self.robot.joint_motion(s[:2], s[2:])
            output.SetFromVector(np.array(q + q_dot))

        def _calc_assembly_mode(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()[:2]
            q = self._joint_state.Eval(context)[:2]
            output.SetFromVector(np.array([float(self.robot.assembly_mode(x, q))]))

    return Impl


FiveBarPlant = FiveBarPlant_[None]
