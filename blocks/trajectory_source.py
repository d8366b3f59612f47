"""Desired joint and end-effector references from a planned trajectory."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.sampled_law import check_period, next_sample_time
from blocks.scalar_types import SCALAR_TYPES
from models.planning.trajectory import CrossingTrajectory, HoldPosition
from models.scalar import value_of

#: The reference ports, in the order of :meth:`FiveBarTrajectorySource._table_values`.
REFERENCE_PORTS = ("desired_state", "desired_acceleration", "desired_end_effector_state",
                   "desired_end_effector_acceleration")
REFERENCE_SIZES = (4, 2, 4, 2)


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

        ``period = 0`` (the default): the four reference ports are functions of the
        context's time, evaluated whenever they are read (continuous-time analysis,
        ``Linearize``). ``period > 0``: a *sampled* reference generator for consumers that
        read it at the sample instants ``k·period`` (a controller sampled with the same
        period, as in the closed loop): at each sample, and at initialization, a discrete
        update writes the references of the *next* sample instant (the one Drake's
        Simulator will stop at, :func:`blocks.sampled_law.next_sample_time`) into discrete
        state, and the four ports are that state (no Python call when they are read). The
        value read at a sample instant, before that instant's updates, is then exactly
        the continuous one; between samples a port holds the reference of the coming
        sample. Initialization writes the references of the first sample at or after the
        start (the Simulator fires the periodic events due at its initial time). The
        state's default is the reference at ``t = 0``, what the other blocks'
        initialization events read when the run starts at 0. ``planned_assembly_mode``
        is a function of time in both cases.
        """

        def _construct(self, *, trajectory: CrossingTrajectory | HoldPosition,
                       period: float = 0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not all(callable(getattr(trajectory, name, None))
                       for name in ("reference_table", "assembly_mode")):
                raise ValueError("FiveBarTrajectorySource: trajectory must be a planned "
                                 "CrossingTrajectory or HoldPosition (with reference_table(t) "
                                 f"and assembly_mode(t)), got "
                                 f"{type(trajectory).__name__}")
            self.trajectory = trajectory
            self.period = check_period(period)
            self._last_time, self._last_values = None, None
            time_only = {self.time_ticket()}
            if self.period > 0.0:
                self._groups = [
                    self.DeclareDiscreteState(BasicVector_[T](np.array(values)))
                    for values in self._table_values(self.trajectory.reference_table(0.0))]
                self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._prepare)
                self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
            for index, name in enumerate(REFERENCE_PORTS):
                if self.period > 0.0:
                    self.DeclareStateOutputPort(name, self._groups[index])
                    continue
                self.DeclareVectorOutputPort(
                    name, REFERENCE_SIZES[index], lambda context, output, i=index:
                    output.SetFromVector(self._values(context)[i]),
                    prerequisites_of_calc=time_only)
            self.DeclareVectorOutputPort(
                "planned_assembly_mode", 1, lambda context, output: output.SetFromVector(
                    [float(self.trajectory.assembly_mode(value_of(context.get_time())))]),
                prerequisites_of_calc=time_only)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, trajectory=other.trajectory, period=other.period,
                            converter=converter)

        @staticmethod
        def _table_values(table):
            """The four ports' vectors from a reference table (rows x, ẋ, ẍ, q, q̇, q̈)."""
            return table[3:5].reshape(4), table[5], table[0:2].reshape(4), table[2]

        def _values(self, context):
            t = value_of(context.get_time())
            if t != self._last_time:
                self._last_values = self._table_values(self.trajectory.reference_table(t))
                self._last_time = t
            return self._last_values

        def _prepare(self, context, discrete_state):
            """At a sample: write the references of the next sample instant."""
            self._write(discrete_state, next_sample_time(value_of(context.get_time()),
                                                         self.period))

        def _initialize(self, context, discrete_state):
            """At initialization: write the references of the first sample instant at or
            after the context's time (the Simulator fires the periodic events due at its
            initial time, as Drake finds them: from just before that time)."""
            start = value_of(context.get_time())
            self._write(discrete_state, next_sample_time(math.nextafter(start, -math.inf),
                                                         self.period))

        def _write(self, discrete_state, sample: float):
            for group, values in zip(self._groups, self._table_values(
                    self.trajectory.reference_table(sample)), strict=True):
                discrete_state.set_value(group, values)

        def desired_state_at(self, time: float) -> list:
            """``[q_d; q̇_d]`` of the plan at ``time`` [s] (a function of time whatever the
            ``period``: what a monitor compares the robot with between samples)."""
            return self.trajectory.reference_table(time)[3:5].reshape(4).tolist()

    return Impl


FiveBarTrajectorySource = FiveBarTrajectorySource_[None]
