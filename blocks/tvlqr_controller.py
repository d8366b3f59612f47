"""Time-varying LQR tracking of a singularity-crossing plan (Bordalba, Porta, Ros 2018)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.sampled_law import (
    TORQUE_OUTPUTS,
    check_period,
    check_torque_limit,
    declare_law_outputs,
    law_outputs,
)
from blocks.scalar_types import SCALAR_TYPES
from models.control.tvlqr import TvlqrSchedule, tvlqr_torque
from models.mechanisms.five_bar import FiveBar
from models.scalar import value_of

_OUTPUTS = (*TORQUE_OUTPUTS, ("sigma", 1), ("sigma_s", 1), ("inverse_condition", 1))
_INPUTS = (("estimated_state", 4), ("desired_state", 4), ("desired_acceleration", 2),
           ("estimated_end_effector_state", 4))


@TemplateSystem.define("TvlqrController_", T_list=SCALAR_TYPES)
def TvlqrController_(T):
    class Impl(LeafSystem_[T]):
        """Finite-horizon LQR state feedback around the planned motion, in end-effector
        coordinates (no inverse dynamics in the loop; regular at Type 2 singularities).

        .. pydrake_system::

            name: TvlqrController
            input_ports:
            - estimated_state
            - desired_state
            - desired_acceleration
            - estimated_end_effector_state
            output_ports:
            - actuation
            - demanded_actuation
            - sigma
            - sigma_s
            - inverse_condition

        Law (:func:`models.control.tvlqr.tvlqr_torque`): ``τ = u0(t) − K(t) (x̂ − x0(t))``
        with ``x̂ = [x; ẋ]`` the ``estimated_end_effector_state`` and ``K`` (2×4),
        ``x0`` (4), ``u0`` (2) the samples of ``schedule`` (a
        :class:`models.control.tvlqr.TvlqrSchedule`: the Riccati gain, the plan's state
        and the nominal torque, solved offline; ``diagrams.tvlqr`` builds it from a
        scenario). The sample in force at ``t`` is ``floor(t / schedule.step)``, the last
        one after the horizon.

        Ports: ``estimated_state`` ``[q; q̇]`` [rad, rad/s] (4; only ``q``, for
        ``1/κ``); ``desired_state`` (4) and ``desired_acceleration`` (2) are declared for
        the same wiring as :class:`SingularityRobustComputedTorqueController` and unused
        (the reference is inside the schedule); ``estimated_end_effector_state``
        ``[x, y, ẋ, ẏ]`` [m, m/s] (4); ``actuation`` ``τ`` [N·m] (2), saturated at
        ``±torque_limit`` if one is given; ``demanded_actuation`` before saturation (2);
        ``sigma``, ``sigma_s`` 1 (no model blending, as for PD); ``inverse_condition``
        ``1/κ(A)`` of the estimated configuration (a diagnostic, from ``model``).

        ``period > 0``: sampled with zero-order hold (discrete state holding the outputs,
        updated every ``period`` and at initialization); no output is direct-feedthrough.
        ``period = 0``: continuous time, every output direct-feedthrough (for Linearize);
        the schedule is still read by zero-order hold at ``schedule.step``.

        Raises :class:`blocks.sampled_law.ControllerDivergenceError` when
        the torque is not finite. Not designed for: leaving the plan's neighbourhood (the
        gain is that of the linearization about the plan), Type 1 singularities.
        """

        def _construct(self, *, schedule: TvlqrSchedule, model: FiveBar | None = None,
                       period: float = 0.001, torque_limit: float | None = None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.schedule = schedule
            self.model = model or FiveBar.paper_prototype()
            self.period = check_period(period)
            self.torque_limit = check_torque_limit(torque_limit)
            ports = {name: self.DeclareVectorInputPort(name, size) for name, size in _INPUTS}
            self._state_port = ports["estimated_state"]
            self._end_effector_port = ports["estimated_end_effector_state"]
            self._is_float = T is float
            # The schedule as Python floats: the same arithmetic, in the same order, as
            # tvlqr_torque, whatever the arrays' memory layout (BLAS would round a
            # freshly solved and a cached schedule differently in the last bit).
            self._rows = list(zip(schedule.gain.tolist(), schedule.state.tolist(),
                                  schedule.torque.tolist(), strict=True)) if T is float else []
            declare_law_outputs(self, BasicVector_[T], _OUTPUTS, self._compute, self.period)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, schedule=other.schedule, model=other.model,
                            period=other.period, torque_limit=other.torque_limit,
                            converter=converter)

        def _compute(self, context) -> np.ndarray:
            """``[τ (2), τ demanded (2), σ = 1, σ_s = 1, 1/κ]`` from the inputs."""
            state = self._state_port.Eval(context)
            end_effector = self._end_effector_port.Eval(context)
            t = value_of(context.get_time())
            if self._is_float:  # the per-tick path, on Python floats (see _rows)
                gain, nominal_state, nominal_torque = self._rows[self.schedule.index(t)]
                error = [v - w for v, w in zip(end_effector.tolist(), nominal_state,
                                               strict=True)]
                demand = np.array([nominal_torque[i] - sum(g * e for g, e in zip(
                    gain[i], error, strict=True)) for i in range(2)])
                position, angles = end_effector[:2].tolist(), state[:2].tolist()
            else:
                demand = tvlqr_torque(self.schedule, t, end_effector)
                position = [value_of(v) for v in end_effector[:2]]
                angles = [value_of(v) for v in state[:2]]
            inverse_condition = self.model.type2_measures(position, angles).inverse_condition
            return law_outputs(self, context, demand, (1.0, 1.0, inverse_condition),
                               lambda: f"end-effector {end_effector}")

    return Impl


TvlqrController = TvlqrController_[None]
