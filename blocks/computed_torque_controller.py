"""The singularity-robust joint-space computed-torque controller (Six et al. 2017)."""

from __future__ import annotations

from math import isfinite

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from blocks.sampled_law import (
    CORRECTION_OUTPUT,
    declare_sampled_law,
    held_correction,
    law_outputs,
    require_finite_inputs,
)
from blocks.scalar_types import SCALAR_TYPES
from models.control.computed_torque import ControlLaw
from models.control.tracking import TrackingControlLaw
from models.scalar import value_of

_INPUTS = (("estimated_state", 4), ("desired_state", 4), ("desired_acceleration", 2),
           ("estimated_end_effector_state", 4))
#: The extra input of a block given a ``retry_law``.
_SELECTION_INPUT = (("law_selection", 1),)
_DIAGNOSTICS = (("sigma", 1), ("sigma_s", 1), ("inverse_condition", 1))


@TemplateSystem.define("SingularityRobustComputedTorqueController_", T_list=SCALAR_TYPES)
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
            - law_selection (with a retry_law)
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

        - ``robust_tracking`` (a :class:`~models.control.tracking.TrackingControlLaw`):
          the share projection, the adapted model correction ``δ`` and the delay
          prediction of :mod:`models.control.tracking`. One more output,
          ``model_correction`` ``δ`` (5, :data:`~models.control.tracking.CORRECTION_NAMES`),
          is the law's discrete state: each tick uses the held ``δ`` and stores the next
          (starts at 0 = the given model). With ``period = 0`` it stays 0 (no adaptation).

        Friction feed-forward ``f`` is evaluated on the desired joint velocity.

        Ports: ``estimated_state`` ``[q; q̇]`` [rad, rad/s] (4); ``desired_state``
        ``[q_d; q̇_d]`` (4); ``desired_acceleration`` ``q̈_d`` [rad/s²] (2);
        ``estimated_end_effector_state`` ``[x; ẋ]`` [m, m/s] (4, from the estimator);
        ``actuation`` ``τ`` [N·m] (2), saturated at ``±torque_limit`` if one is given;
        ``demanded_actuation`` the torque before saturation (2); ``sigma``, ``sigma_s``
        (1 each, in [0, 1]; 1 for classical/PD); ``inverse_condition`` ``1/κ(A)`` (1; for
        every law, a diagnostic of the estimated configuration).

        ``retry_law`` (optional, a law of the same class as ``law``, e.g. other thresholds
        ε, ε_s): the block then has a fifth input, ``law_selection`` (1), and evaluates
        ``law`` while it is below 0.5 and ``retry_law`` from then on (the crossing
        supervisor's output of that name: 1 from the first retry attempt on). A
        ``robust_tracking`` block keeps one correction ``δ`` across the switch (the model's
        error does not change with the thresholds).

        ``period > 0``: sampled with zero-order hold (discrete state holding the outputs,
        updated every ``period`` and at initialization); no output is direct-feedthrough.
        ``period = 0``: continuous time, every output direct-feedthrough (for Linearize).

        Raises :class:`~blocks.sampled_law.ControllerDivergenceError` when the torque is
        not finite. Not designed for: Type 1 singularities, gravity, a model with
        passive-joint dynamics (see the LPJTS law for that).
        """

        def _construct(self, *, law: ControlLaw, period: float = 0.001,
                       torque_limit: float | None = None, retry_law: ControlLaw | None = None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._tracking = isinstance(law, TrackingControlLaw)
            if retry_law is not None and type(retry_law) is not type(law):
                raise ValueError(f"SingularityRobustComputedTorqueController: retry_law must "
                                 f"be a {type(law).__name__} as law is, got "
                                 f"{type(retry_law).__name__}")
            self.retry_law = retry_law
            declare_sampled_law(self, BasicVector_[T], law=law, law_type=ControlLaw,
                                period=period, torque_limit=torque_limit,
                                inputs=_INPUTS + (() if retry_law is None else _SELECTION_INPUT),
                                diagnostics=_DIAGNOSTICS + (CORRECTION_OUTPUT if self._tracking
                                                            else ()),
                                compute=self._compute)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, law=other.law, period=other.period,
                            torque_limit=other.torque_limit, retry_law=other.retry_law,
                            converter=converter)

        def active_law(self, context) -> ControlLaw:
            """The law evaluated in ``context``: ``law``, or ``retry_law`` once
            ``law_selection`` is ≥ 0.5."""
            if self.retry_law is not None and value_of(
                    self.law_input_ports[-1].Eval(context)[0]) >= 0.5:
                return self.retry_law
            return self.law

        def _compute(self, context) -> np.ndarray:
            """``[τ (2), τ demanded (2), σ, σ_s, 1/κ]`` from the inputs."""
            state, desired, q_ddot_d, end_effector = (
                port.Eval(context).tolist() for port in self.law_input_ports[:4])
            # AutoDiffXd values are checked by the torque's own check; floats in one pass,
            # the port named when one is not finite.
            if T is float and not all(map(isfinite, state + desired + q_ddot_d + end_effector)):
                require_finite_inputs(self, context, estimated_state=state,
                                      desired_state=desired, desired_acceleration=q_ddot_d,
                                      estimated_end_effector_state=end_effector)
            law = self.law if self.retry_law is None else self.active_law(context)
            if self._tracking:
                return self._compute_tracking(context, law, state, desired, q_ddot_d,
                                              end_effector)
            tau11, tau21, sigma, sigma_s, inverse_condition = law.sampled_torque(
                state, desired, q_ddot_d, end_effector)
            return law_outputs(self, context, (tau11, tau21), (sigma, sigma_s, inverse_condition),
                               lambda: f"estimated state {state}, end-effector {end_effector}")

        def _compute_tracking(self, context, law, state, desired, q_ddot_d, end_effector):
            """``[τ, τ demanded, σ, σ_s, 1/κ, δ_next]`` with the held correction ``δ``."""
            correction = held_correction(self, context, _DIAGNOSTICS)
            result, following = law.step(
                x=end_effector[:2], x_dot=end_effector[2:], q=state[:2], q_dot=state[2:],
                q_d=desired[:2], q_dot_d=desired[2:], q_ddot_d=q_ddot_d,
                correction=correction, period=self.period)
            return law_outputs(self, context, result.torque,
                               (result.sigma, result.sigma_s, result.inverse_condition,
                                *following),
                               lambda: f"estimated state {state}, end-effector {end_effector}")

    return Impl


SingularityRobustComputedTorqueController = SingularityRobustComputedTorqueController_[None]
