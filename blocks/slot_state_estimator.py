"""Passive-joint state (θ, ρ) of the slotted five-bar from the platform estimate and a slot
encoder, or from the platform estimate and the reference."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.control.generic import check_threshold
from models.mechanisms.slotted_five_bar import SlottedFiveBar

#: Where the slot angle θ comes from.
THETA_SOURCES = ("slot_encoder", "reference")


@TemplateSystem.define("SlotStateEstimator_", T_list=SCALAR_TYPES)
def SlotStateEstimator_(T):
    class Impl(LeafSystem_[T]):
        """Estimates the passive-joint state ``[θ, ρ, θ̇, ρ̇]`` of the slotted five-bar
        (:mod:`models.mechanisms.slotted_five_bar`). Used after
        :class:`blocks.state_estimator.FiveBarStateEstimator`, which gives the platform
        ``x, ẋ`` from the active encoders (five-bar FGM selected by assembly mode).

        .. pydrake_system::

            name: SlotStateEstimator
            input_ports:
            - estimated_end_effector_state
            - measured_slot_state
            - desired_passive_joint_state
            output_ports:
            - estimated_passive_joint_state

        ``theta_source = "slot_encoder"`` (default): θ, θ̇ from a passive encoder on the slot
        pivot; ``ρ = u(θ)·(x − A3)``, ``ρ̇ = u(θ)·ẋ``
        (:meth:`SlottedFiveBar.passive_state_from_slot_encoder`), valid through ``ρ = 0``.

        ``theta_source = "reference"``: no slot encoder. θ is read from ``x`` (the
        representation ``(θ, ρ)`` or ``(θ + π, −ρ)`` nearest the desired θ), but at the
        pivot ``A3`` it is unobservable from ``x`` (as ``ker A`` from ``q̇`` at Type 2), so θ
        and θ̇ are blended with the desired ones by ``σ(|x − A3|, ε)`` of eq. (39)
        (:meth:`SlottedFiveBar.passive_state_from_reference`; paper §3.4: valid while
        tracking is reliable).

        Ports: ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4);
        ``measured_slot_state`` ``[θ, θ̇]`` [rad, rad/s] (2), read only with the slot
        encoder; ``desired_passive_joint_state`` ``[θ_d, ρ_d, θ̇_d, ρ̇_d]`` (4), read only
        with ``theta_source = "reference"`` (the port that is not read may be left
        unconnected); ``estimated_passive_joint_state`` ``[θ, ρ, θ̇, ρ̇]`` [rad, m, rad/s,
        m/s] (4). Stateless; the output is direct-feedthrough. ``epsilon`` [m] (default
        5 mm, as the LPJTS law's thresholds). Not designed for: slot encoder noise models
        (quantize upstream), the five-bar's Type 2 locus (the FGM estimator handles it).
        """

        def _construct(self, *, robot: SlottedFiveBar | None = None,
                       theta_source: str = "slot_encoder", epsilon: float = 0.005,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if theta_source not in THETA_SOURCES:
                raise ValueError(f"theta_source {theta_source!r} is not one of {THETA_SOURCES}")
            self.robot = robot or SlottedFiveBar.issue_prototype()
            self.theta_source = theta_source
            self.epsilon = check_threshold("epsilon [m]", epsilon)
            self.DeclareVectorInputPort("estimated_end_effector_state", 4)
            self.DeclareVectorInputPort("measured_slot_state", 2)
            self.DeclareVectorInputPort("desired_passive_joint_state", 4)
            self.DeclareVectorOutputPort("estimated_passive_joint_state", 4, self._calc,
                                         prerequisites_of_calc={self.all_input_ports_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, robot=other.robot, theta_source=other.theta_source,
                            epsilon=other.epsilon, converter=converter)

        def _calc(self, context, output):
            platform = self.GetInputPort("estimated_end_effector_state").Eval(context).tolist()
            x, x_dot = platform[:2], platform[2:]
            if self.theta_source == "slot_encoder":
                theta, theta_dot = self.GetInputPort("measured_slot_state").Eval(context).tolist()
                estimate = self.robot.passive_state_from_slot_encoder(x, x_dot, theta, theta_dot)
            else:
                desired = self.GetInputPort("desired_passive_joint_state").Eval(context).tolist()
                estimate = self.robot.passive_state_from_reference(
                    x, x_dot, desired[0], desired[2], self.epsilon)[:4]
            output.SetFromVector(np.array(estimate))

    return Impl


SlotStateEstimator = SlotStateEstimator_[None]
