"""Desired active-joint, platform and passive-joint references of a planned arch through
the LPJTS singularity of the slotted five-bar."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.planning.lpjts_trajectory import ArchTrajectory
from models.scalar import value_of

_OUTPUTS = (("desired_state", 4), ("desired_acceleration", 2),
            ("desired_end_effector_state", 4), ("desired_end_effector_acceleration", 2),
            ("desired_passive_joint_state", 4), ("desired_passive_joint_acceleration", 2),
            ("planned_assembly_mode", 1))


@TemplateSystem.define("SlottedFiveBarTrajectorySource_", T_list=SCALAR_TYPES)
def SlottedFiveBarTrajectorySource_(T):
    class Impl(LeafSystem_[T]):
        """Reference signals of a planned arch
    (:class:`models.planning.lpjts_trajectory.ArchTrajectory`)
        as functions of time.

        .. pydrake_system::

            name: SlottedFiveBarTrajectorySource
            output_ports:
            - desired_state
            - desired_acceleration
            - desired_end_effector_state
            - desired_end_effector_acceleration
            - desired_passive_joint_state
            - desired_passive_joint_acceleration
            - planned_assembly_mode

        The arch is planned in ``q_d = (θ, ρ)``; the other references follow through the
        mechanism's maps (:meth:`ArchTrajectory.reference`): ``x = A3 + ρ u(θ)``,
        ``ẋ = Jd q̇_d``, ``ẍ = Jd q̈_d − d``, ``q_a = IGM(x)``, ``q̇_a = −B⁻¹A ẋ``,
        ``q̈_a = −B⁻¹(A ẍ + b)``.

        Ports (same names and layouts as :class:`blocks.trajectory_source.FiveBarTrajectorySource`
        for the first four and the last): ``desired_state`` ``[q_d; q̇_d]`` of the active
        joints [rad, rad/s] (4); ``desired_acceleration`` ``q̈_d`` [rad/s²] (2);
        ``desired_end_effector_state`` ``[x_d; ẋ_d]`` [m, m/s] (4);
        ``desired_end_effector_acceleration`` ``ẍ_d`` [m/s²] (2);
        ``desired_passive_joint_state`` ``[θ_d, ρ_d, θ̇_d, ρ̇_d]`` [rad, m, rad/s, m/s] (4);
        ``desired_passive_joint_acceleration`` ``(θ̈_d, ρ̈_d)`` [rad/s², m/s²] (2);
        ``planned_assembly_mode`` (1): the five-bar's, constant along an arch. Outputs depend
        on time only; the robot is held at rest before 0 and after the arch. On AutoDiffXd the
        time's value is used (no time derivatives).
        """

        def _construct(self, *, trajectory: ArchTrajectory, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.trajectory = trajectory
            self._last_time, self._last_values = None, None
            for index, (name, size) in enumerate(_OUTPUTS):
                self.DeclareVectorOutputPort(
                    name, size, lambda context, output, i=index:
                    output.SetFromVector(self._values(context)[i]),
                    prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, trajectory=other.trajectory, converter=converter)

        def _values(self, context):
            t = value_of(context.get_time())
            if t != self._last_time:
                r = self.trajectory.reference(t)
                self._last_values = (
                    np.concatenate([r.q, r.q_dot]), r.q_ddot, np.concatenate([r.x, r.x_dot]),
                    r.x_ddot, np.concatenate([r.passive, r.passive_velocity]),
                    r.passive_acceleration,
                    np.array([float(self.trajectory.report.assembly_mode)]))
                self._last_time = t
            return self._last_values

        def desired_state_at(self, time: float) -> list:
            """``[q_d; q̇_d]`` of the active joints at ``time`` [s] (what a monitor compares
            the robot with, as :meth:`FiveBarTrajectorySource.desired_state_at`)."""
            if time != self._last_time:
                r = self.trajectory.reference(time)
                return [*r.q.tolist(), *r.q_dot.tolist()]
            return self._last_values[0].tolist()

    return Impl


SlottedFiveBarTrajectorySource = SlottedFiveBarTrajectorySource_[None]
