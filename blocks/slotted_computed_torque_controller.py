"""The LPJTS-robust joint-space computed-torque controller of the slotted five-bar (Six et
al. 2017, §3.3)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.sampled_law import (
    CORRECTION_OUTPUT,
    ControllerDivergenceError,
    declare_sampled_law,
    held_correction,
    law_outputs,
)
from blocks.scalar_types import SCALAR_TYPES
from models.control.lpjts import SlottedControlLaw, SlottedTrackingLaw
from models.mechanisms.slotted_five_bar import SlottedState
from models.scalar import value_of

_INPUTS = (("estimated_state", 4), ("desired_state", 4), ("desired_acceleration", 2),
           ("estimated_end_effector_state", 4), ("estimated_passive_joint_state", 4))
_DIAGNOSTICS = (("sigma_p", 1), ("sigma_s", 1), ("inverse_condition", 1))


@TemplateSystem.define("SlottedComputedTorqueController_", T_list=SCALAR_TYPES)
def SlottedComputedTorqueController_(T):
    class Impl(LeafSystem_[T]):
        """Joint-space computed-torque control of the slotted five-bar that stays finite
        through the LPJTS singularity ``ρ = 0`` (Six et al. 2017, eqs. 40-43, 46-48, the
        wrench projection as eqs. 49-52).

        .. pydrake_system::

            name: SlottedComputedTorqueController
            input_ports:
            - estimated_state
            - desired_state
            - desired_acceleration
            - estimated_end_effector_state
            - estimated_passive_joint_state
            output_ports:
            - actuation
            - demanded_actuation
            - sigma_p
            - sigma_s
            - inverse_condition

        Outer loop, eq. (55): ``u = q̈_d + Kd (q̇_d − q̇) + Kp (q_d − q)`` on the active
        joints, then the law of ``law.kind`` (:meth:`SlottedFiveBar.computed_torque`):

        - ``robust``: ``ẍ = −A⁻¹(B u + b)`` (29); passive accelerations blended by
          ``σ_p = σ(1/κ(Jd), ε_p)`` between the classical (30) and the extended loop closure
          whose extra row is the criterion ``q̇_dsᵀ τ_d = 0`` (40-42); Lagrangian terms
          (9-11), wrench ``w_p`` (23), and the projected solve of ``J_pᵀ τ = w_p`` whose
          component along ``q̇_ds`` is scaled by ``σ_s = σ(1/κ(Jd), ε_s)``
          (``law.projection``: ``paper`` (default), ``slot_share``, or ``none`` = ``σ_s ≡ 1``);
        - ``classical``: eq. (12) with ``Jd⁻¹`` (blows up at the crossing unless the
          criterion holds);
        - ``robust_tracking`` (a :class:`~models.control.lpjts.SlottedTrackingLaw`): the
          ``slot_share`` projection, the delay prediction and the adapted model correction
          ``δ``. One more output, ``model_correction`` ``δ`` (5,
          :data:`~models.control.tracking.CORRECTION_NAMES`), is the law's discrete state:
          each tick uses the held ``δ`` and stores the next (starts at 0 = the given
          model). With ``period = 0`` it stays 0 (no adaptation).

        ``1/κ(Jd) = |ρ|`` **in metres** (default ``ε_p = ε_s = 5 mm``). Friction
        feed-forward on the desired joint velocity.

        Ports: ``estimated_state`` ``[q; q̇]`` of the active joints [rad, rad/s] (4);
        ``desired_state`` ``[q_d; q̇_d]`` (4); ``desired_acceleration`` ``q̈_d`` [rad/s²]
        (2); ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4);
        ``estimated_passive_joint_state`` ``[θ, ρ, θ̇, ρ̇]`` [rad, m, rad/s, m/s] (4, from
        :class:`blocks.slot_state_estimator.SlotStateEstimator`); ``actuation`` ``τ`` [N·m]
        (2), saturated at ``±torque_limit`` if one is given; ``demanded_actuation`` the
        torque before saturation (2; a saturation hides the classical law's blow-up, the
        demand shows it); ``sigma_p``, ``sigma_s`` (1 each, in [0, 1]; 1 for classical);
        ``inverse_condition`` ``1/κ(Jd) = |ρ|`` [m] (1).

        ``period > 0``: sampled with zero-order hold (discrete state holding the outputs,
        updated every ``period`` and at initialization); no output is direct-feedthrough.
        ``period = 0``: continuous time, every output direct-feedthrough. The sampling,
        saturation and divergence check are those of
        :class:`blocks.computed_torque_controller.SingularityRobustComputedTorqueController`.

        Raises :class:`ControllerDivergenceError` when the torque is not finite or the law
        divides by ``ρ = 0`` (classical, or no projection, exactly over the pivot). Not
        designed for: the five-bar's Type 2 locus on the motion (the law assumes ``A``
        regular), Type 1 singularities, gravity.
        """

        def _construct(self, *, law: SlottedControlLaw, period: float = 0.001,
                       torque_limit: float | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._tracking = isinstance(law, SlottedTrackingLaw)
            declare_sampled_law(self, BasicVector_[T], law=law, law_type=SlottedControlLaw,
                                period=period, torque_limit=torque_limit, inputs=_INPUTS,
                                diagnostics=_DIAGNOSTICS + (CORRECTION_OUTPUT if self._tracking
                                                            else ()),
                                compute=self._compute)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, law=other.law, period=other.period,
                            torque_limit=other.torque_limit, converter=converter)

        def _compute(self, context) -> np.ndarray:
            """``[τ (2), τ demanded (2), σ_p, σ_s, 1/κ(Jd)]`` from the inputs."""
            joints, desired, q_ddot_d, platform, passive = (
                port.Eval(context).tolist() for port in self.law_input_ports)
            state = SlottedState(theta=passive[0], rho=passive[1], theta_dot=passive[2],
                                 rho_dot=passive[3], x=np.array(platform[:2]),
                                 x_dot=np.array(platform[2:]), q=np.array(joints[:2]),
                                 q_dot=np.array(joints[2:]))

            def details():
                return f"joints {joints}, passive {passive}"

            following = ()
            try:
                if self._tracking:
                    result, following = self.law.step(
                        state=state, q_d=desired[:2], q_dot_d=desired[2:], q_ddot_d=q_ddot_d,
                        correction=held_correction(self, context, _DIAGNOSTICS),
                        period=self.period)
                else:
                    result = self.law.torque(state=state, q_d=desired[:2],
                                             q_dot_d=desired[2:], q_ddot_d=q_ddot_d)
            except ZeroDivisionError as error:
                raise ControllerDivergenceError(
                    f"{self.get_name() or type(self).__name__}: {error} at t = "
                    f"{value_of(context.get_time()):.4f} s ({details()})") from None
            return law_outputs(self, context, result.torque,
                               (result.sigma_p, result.sigma_s, result.inverse_condition,
                                *following), details)

    return Impl


SlottedComputedTorqueController = SlottedComputedTorqueController_[None]
