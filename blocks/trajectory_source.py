"""Desired joint and end-effector references from a planned trajectory."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.scalar_types import SCALAR_TYPES
from models.planning.trajectory import CrossingTrajectory, HoldPosition
from models.scalar import value_of


@TemplateSystem.define("FiveBarTrajectorySource_", T_list=SCALAR_TYPES)
def FiveBarTrajectorySource_(T):
    class Impl(LeafSystem_[T]):
        """Reference signals of a planned five-bar trajectory, as functions of time.

        .. pydrake_system::

            name: FiveBarTrajectorySource
            output_ports:
            - desired_state
            - desired_acceleration
            - desired_end_effector_state
            - desired_end_effector_acceleration
            - planned_assembly_mode

        ``trajectory`` is a :class:`models.planning.trajectory.CrossingTrajectory` (Table 2 or any
        validated sequence of legs), a :class:`models.planning.trajectory.HoldPosition`, or any
        object with their ``reference_table(t)`` and ``assembly_mode(t)``. Joint
        references come from the inverse geometry and the loop closures:
        ``q_d = IGM(x_d)``, ``q̇_d = −B⁻¹A ẋ_d``, ``q̈_d = −B⁻¹(A ẍ_d + b)``.

        Ports: ``desired_state`` ``[q_d; q̇_d]`` [rad, rad/s] (4); ``desired_acceleration``
        ``q̈_d`` [rad/s²] (2); ``desired_end_effector_state`` ``[x_d; ẋ_d]`` [m, m/s] (4);
        ``desired_end_effector_acceleration`` ``ẍ_d`` [m/s²] (2);
        ``planned_assembly_mode`` (1): the initial mode flipped at each planned crossing.
        Outputs depend on time only. Before ``t = 0`` and after the last leg the robot is
        held at rest. On AutoDiffXd the time's value is used (no time derivatives).
        """

        def _construct(self, *, trajectory: CrossingTrajectory | HoldPosition, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not all(callable(getattr(trajectory, name, None))
                       for name in ("reference_table", "assembly_mode")):
                raise ValueError("FiveBarTrajectorySource: trajectory must be a planned "
                                 "CrossingTrajectory or HoldPosition (with reference_table(t) "
                                 f"and assembly_mode(t)), got "
                                 f"{type(trajectory).__name__}")
            self.trajectory = trajectory
            self._last_time, self._last_values = None, None
            time_only = {self.time_ticket()}
            for name, size, index in (("desired_state", 4, 0), ("desired_acceleration", 2, 1),
                                      ("desired_end_effector_state", 4, 2),
                                      ("desired_end_effector_acceleration", 2, 3)):
                self.DeclareVectorOutputPort(
                    name, size, lambda context, output, i=index:
                    output.SetFromVector(self._values(context)[i]),
                    prerequisites_of_calc=time_only)
            self.DeclareVectorOutputPort(
                "planned_assembly_mode", 1, lambda context, output: output.SetFromVector(
                    [float(self.trajectory.assembly_mode(value_of(context.get_time())))]),
                prerequisites_of_calc=time_only)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, trajectory=other.trajectory, converter=converter)

        def _values(self, context):
            t = value_of(context.get_time())
            if t != self._last_time:
                table = self.trajectory.reference_table(t)  # rows x, ẋ, ẍ, q, q̇, q̈
                self._last_values = (table[3:5].reshape(4), table[5], table[0:2].reshape(4),
                                     table[2])
                self._last_time = t
            return self._last_values

    return Impl


FiveBarTrajectorySource = FiveBarTrajectorySource_[None]
