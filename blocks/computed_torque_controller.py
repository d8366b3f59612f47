"""The singularity-robust joint-space computed-torque controller (Six et al. 2017)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from models.control.computed_torque import ControlLaw
from models.scalar import value_of

_OUTPUTS = (("actuation", 2), ("demanded_actuation", 2), ("sigma", 1), ("sigma_s", 1),
            ("inverse_condition", 1))


class ControllerDivergenceError(RuntimeError):
    """The law produced a non-finite torque (non-finite inputs or a singular model)."""


# Machinery shared by the computed-torque blocks (this one and
# blocks.slotted_computed_torque_controller): sampling with zero-order hold or direct
# feedthrough, saturation, the divergence check. The laws themselves live in models/.
def check_period(period) -> float:
    """``period`` [s] as a float, refused unless finite and ≥ 0 (0 = continuous)."""
    value = float(period)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"period must be ≥ 0 s (0 = continuous), got {period}")
    return value


def check_torque_limit(torque_limit) -> float | None:
    """``torque_limit`` [N·m] as a float (``None``: no saturation), refused unless > 0."""
    if torque_limit is not None and not float(torque_limit) > 0.0:
        raise ValueError(f"torque_limit must be positive [N·m], got {torque_limit}")
    return None if torque_limit is None else float(torque_limit)


def saturate(demand, torque_limit: float | None) -> np.ndarray:
    """``demand`` clipped to ``±torque_limit`` entry by entry (scalar-generic)."""
    if torque_limit is None:
        return demand
    limit = torque_limit
    return np.array([min(max(value_of(v), -limit), limit) + 0.0 * v
                     if abs(value_of(v)) > limit else v for v in demand])


def require_finite_torque(system, context, demand, inputs: str):
    """Raise :class:`ControllerDivergenceError` (naming the block, time and ``inputs``)
    unless every entry of ``demand`` is finite."""
    if not all(math.isfinite(value_of(v)) for v in demand):
        raise ControllerDivergenceError(
            f"{system.get_name()}: non-finite torque {demand} at t = "
            f"{value_of(context.get_time()):.4f} s ({inputs})")


def declare_law_outputs(system, vector_type, outputs, compute, period: float):
    """Declare the vector ``outputs`` (``(name, size)`` pairs, laid out one after the other
    in the vector ``compute(context)`` returns) on ``system``. ``period > 0``: one discrete
    state group per output holds it (zero-order hold), updated every ``period`` and at
    initialization; each output is that group (a state output port, evaluated without
    calling Python). ``period = 0``: outputs computed from the inputs (direct
    feedthrough)."""
    if period > 0.0:
        groups = [system.DeclareDiscreteState(vector_type(np.zeros(size)))
                  for _, size in outputs]
        bounds = np.cumsum([0] + [size for _, size in outputs])

        def update(context, discrete_state):
            values = compute(context)
            for index, group in enumerate(groups):
                discrete_state.set_value(group, values[bounds[index]:bounds[index + 1]])

        system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
        system.DeclareInitializationDiscreteUpdateEvent(update)
        for (name, _), group in zip(outputs, groups, strict=True):
            system.DeclareStateOutputPort(name, group)
        return
    start = 0
    for name, size in outputs:
        system.DeclareVectorOutputPort(
            name, size, lambda context, output, a=start, b=start + size:
            output.SetFromVector(compute(context)[a:b]),
            prerequisites_of_calc={system.all_input_ports_ticket()})
        start += size


@TemplateSystem.define("SingularityRobustComputedTorqueController_")
def SingularityRobustComputedTorqueController_(T):
    class Impl(LeafSystem_[T]):
        """Joint-space computed-torque control that stays finite through Type 2
        singularities (Six et al. 2017, §3-§4).

        .. pydrake_system::

            name: SingularityRobustComputedTorqueController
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

        Outer loop, eq. (55): ``u = q̈_d + Kd (q̇_d − q̇) + Kp (q_d − q)``, then the law of
        ``law.kind`` (:mod:`models.control.computed_torque`):

        - ``robust``: platform acceleration from the extended loop closure blended by
          ``σ(1/κ(A), ε)`` (eqs. 35-39), inverse dynamics ``J_T2ᵀ τ = w_T2`` (eqs. 17, 60)
          with the wrench projection ``σ_s(1/κ(A), ε_s)`` (eqs. 49-52). Paper: ε = ε_s = 0.1;
        - ``classical``: eq. (12)/(56) with ``A⁻¹`` (blows up near the locus);
        - ``pd``: ``Z (Kd ė + Kp e) + f(q̇_d)``.

        Friction feed-forward ``f`` is evaluated on the desired joint velocity.

        Ports: ``estimated_state`` ``[q; q̇]`` [rad, rad/s] (4); ``desired_state``
        ``[q_d; q̇_d]`` (4); ``desired_acceleration`` ``q̈_d`` [rad/s²] (2);
        ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4, from the estimator);
        ``actuation`` ``τ`` [N·m] (2), saturated at ``±torque_limit`` if one is given;
        ``demanded_actuation`` the torque before saturation (2); ``sigma``, ``sigma_s``
        (1 each, in [0, 1]; 1 for classical/PD); ``inverse_condition`` ``1/κ(A)`` (1; for
        every law, a diagnostic of the estimated configuration).

        ``period > 0``: sampled with zero-order hold (discrete state holding the outputs,
        updated every ``period`` and at initialization); no output is direct-feedthrough.
        ``period = 0``: continuous time, every output direct-feedthrough (for Linearize).

        Raises :class:`ControllerDivergenceError` when the torque is not finite. Not
        designed for: Type 1 singularities, gravity, a model with passive-joint dynamics
        (see the LPJTS law for that).
        """

        def _construct(self, *, law: ControlLaw, period: float = 0.001,
                       torque_limit: float | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.law = law
            self.period = check_period(period)
            self.torque_limit = check_torque_limit(torque_limit)
            for name, size in (("estimated_state", 4), ("desired_state", 4),
                               ("desired_acceleration", 2), ("estimated_end_effector_state", 4)):
                self.DeclareVectorInputPort(name, size)
            declare_law_outputs(self, BasicVector_[T], _OUTPUTS, self._compute, self.period)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, law=other.law, period=other.period,
                            torque_limit=other.torque_limit, converter=converter)

        def _compute(self, context) -> np.ndarray:
            """``[τ (2), τ demanded (2), σ, σ_s, 1/κ]`` from the inputs."""
            state = self.GetInputPort("estimated_state").Eval(context).tolist()
            desired = self.GetInputPort("desired_state").Eval(context).tolist()
            q_ddot_d = self.GetInputPort("desired_acceleration").Eval(context).tolist()
            end_effector = self.GetInputPort("estimated_end_effector_state").Eval(context).tolist()
            result = self.law.torque(x=end_effector[:2], x_dot=end_effector[2:], q=state[:2],
                                     q_dot=state[2:], q_d=desired[:2], q_dot_d=desired[2:],
                                     q_ddot_d=q_ddot_d)
            demand = result.torque
            require_finite_torque(self, context, demand,
                                  f"estimated state {state}, end-effector {end_effector}")
            actuation = saturate(demand, self.torque_limit)
            return np.array([actuation[0], actuation[1], demand[0], demand[1],
                             result.sigma + 0.0 * demand[0], result.sigma_s + 0.0 * demand[0],
                             result.inverse_condition + 0.0 * demand[0]])

    return Impl


SingularityRobustComputedTorqueController = SingularityRobustComputedTorqueController_[None]
