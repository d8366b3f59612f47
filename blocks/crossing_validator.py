"""Validates each planned Type 2 crossing from the encoders and the commanded torque."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from models.estimation.crossing_validation import (
    CrossingModeTest,
    ValidationSettings,
    locus_reachable,
)
from models.mechanisms.five_bar import FiveBar


class _Memory:
    """The block's abstract state: the running test, the last measured sample, the torque
    history (to pair a delayed encoder with the torque applied then) and the per-window
    verdicts ``{window index: (validated mode, time [s], confidence, early)}`` (``early``:
    declared before the window's end)."""

    def __init__(self, test: CrossingModeTest):
        self.test = test
        self.previous = None
        self.torques = []
        self.verdicts = {}

    def copy(self) -> _Memory:
        clone = _Memory(self.test.copy())
        clone.previous = self.previous
        clone.torques = list(self.torques)
        clone.verdicts = dict(self.verdicts)
        return clone

    def __deepcopy__(self, memo):  # Drake clones abstract state with deepcopy
        return self.copy()


class CrossingValidator(LeafSystem):
    """Decides after each planned crossing window whether the assembly mode changed, from
    proprioception only (:mod:`models.estimation.crossing_validation`).

    .. pydrake_system::

        name: CrossingValidator
        input_ports:
        - measured_joint_state
        - actuation
        output_ports:
        - crossing_validated
        - validated_assembly_mode
        - confidence
        - log_likelihood_ratio
        - verdict_window

    Every ``period`` the measured joint state of the previous sample is paired with the
    torque commanded on the interval that followed it (``delay_samples`` of encoder
    transport delay are compensated by a torque history) and fed to the two-branch
    sequential test :class:`~models.estimation.crossing_validation.CrossingModeTest`, run
    on ``model`` (the controller's model: the validator knows no more than the
    controller). The plant's state is never read.

    Ports: ``measured_joint_state`` ``[q; q̇]`` [rad, rad/s] (4); ``actuation`` ``τ``
    [N·m] (2), the torque the controller commanded (its zero-order-hold output);
    ``validated_assembly_mode`` (1): the test's decision ±1, 0 while undecided (near the
    locus, or not enough evidence); ``confidence`` (1): posterior probability of the
    leading mode, in [0.5, 1]; ``log_likelihood_ratio`` (1): Λ, positive for mode +1;
    ``crossing_validated`` (1), for the last planned window
    that has ended or been found failed early: +1 the mode after it is the planned one,
    −1 it is not (the crossing failed), 0 not decided yet; ``verdict_window`` (1) the index
    of that window (−1 before the first). A window's verdict is the first decision taken
    at or after its end (evidence collected during the window counts when it came after
    the robot's last visit of the locus) and is then latched (:meth:`verdicts`).

    Early failure (``acceleration_bound`` given): during a window, as soon as the test has
    decided the mode opposite to the planned one and the joints of the sample it last saw
    cannot reach the Type 2 locus before the window's end with ``|q̈_i| ≤
    acceleration_bound[i]`` (eq. 8 of :mod:`models.estimation.crossing_validation`,
    :func:`~models.estimation.crossing_validation.locus_reachable`, the encoder's step as
    the angle error, its delay added to the horizon), the window's verdict is −1 at once:
    the mode can change only at the locus, so the crossing cannot happen in its window
    any more. Never early for a validated crossing (its verdict waits for the window's
    end, as before). All outputs come from the discrete state (no direct feedthrough).

    ``windows``: the planned crossing windows ``[(t_start, t_end), ...]`` [s];
    ``planned_modes``: the planned assembly mode after each; ``initial_assembly_mode``
    the mode the robot starts in (the kinematic cue's branch before its first visit of
    the locus); ``acceleration_bound`` ``(a_1, a_2)`` [rad/s²] or ``None`` (no early
    failure). Float only (the state is a Python object; the test branches on values).
    """

    def __init__(self, *, model: FiveBar, windows, planned_modes, period: float = 0.001,
                 counts_per_revolution: int = 0, delay_samples: int = 0,
                 initial_assembly_mode: int = 1, settings: ValidationSettings | None = None,
                 acceleration_bound=None):
        LeafSystem.__init__(self)
        self.model = model
        self.windows = [tuple(float(v) for v in w) for w in windows]
        self.planned_modes = [int(m) for m in planned_modes]
        if len(self.windows) != len(self.planned_modes):
            raise ValueError(f"one planned mode per window: {len(self.windows)} windows, "
                             f"{len(self.planned_modes)} modes")
        if any(m not in (1, -1) for m in self.planned_modes):
            raise ValueError(f"planned modes must be ±1, got {self.planned_modes}")
        self.period = float(period)
        if not self.period > 0.0:
            raise ValueError(f"the crossing validator needs a sampling period > 0 s, got {period}")
        self.delay_samples = int(delay_samples)
        self.initial_assembly_mode = int(initial_assembly_mode)
        if self.delay_samples < 0:
            raise ValueError(f"delay_samples = {delay_samples} must be ≥ 0")
        self.acceleration_bound = (None if acceleration_bound is None else tuple(
            float(a) for a in np.broadcast_to(np.asarray(acceleration_bound, float), (2,))))
        if self.acceleration_bound is not None and not all(
                a > 0.0 for a in self.acceleration_bound):
            raise ValueError(f"acceleration_bound must be > 0 rad/s², got {acceleration_bound}")
        self.settings = settings or ValidationSettings(
            period=self.period, counts_per_revolution=int(counts_per_revolution))
        self.DeclareVectorInputPort("measured_joint_state", 4)
        self.DeclareVectorInputPort("actuation", 2)
        self._memory = self.DeclareAbstractState(AbstractValue.Make(self._fresh()))
        self._outputs = self.DeclareDiscreteState(BasicVector(np.array([0.0, 0.0, 0.5, 0.0, -1.0])))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._update)
        for index, name in enumerate(("crossing_validated", "validated_assembly_mode",
                                      "confidence", "log_likelihood_ratio",
                                      "verdict_window")):
            self.DeclareVectorOutputPort(
                name, 1, lambda context, output, i=index: output.SetFromVector(
                    context.get_discrete_state(self._outputs).value()[i:i + 1]),
                prerequisites_of_calc={self.xd_ticket()})

    def _fresh(self) -> _Memory:
        return _Memory(CrossingModeTest(model=self.model, settings=self.settings,
                                        initial_mode=self.initial_assembly_mode))

    def _update(self, context, state):
        memory = context.get_abstract_state(int(self._memory)).get_value().copy()
        t = context.get_time()
        measured = self.get_input_port(0).Eval(context).copy()
        tau = self.get_input_port(1).Eval(context).copy()
        # τ read now was applied on [t − T, t]; the encoder's sample is from t − d T.
        memory.torques.append(tau)
        memory.torques = memory.torques[-(self.delay_samples + 1):]
        fed = None
        if memory.previous is not None and len(memory.torques) == self.delay_samples + 1:
            fed = memory.previous
            memory.test.update(fed[:2], fed[2:], memory.torques[0])
        memory.previous = measured
        decision = memory.test.decision
        confidence = memory.test.confidence
        verdict, window = 0.0, -1.0
        for k, (start, end) in enumerate(self.windows):
            if t + 1e-9 < end:
                if (t + 1e-9 >= start and k not in memory.verdicts and fed is not None
                        and decision == -self.planned_modes[k]
                        and self._cannot_reach_locus(fed, end - t)):
                    memory.verdicts[k] = (decision, t, confidence, True)
                if k in memory.verdicts:
                    verdict, window = -1.0, float(k)
                break
            if k not in memory.verdicts and decision != 0:
                memory.verdicts[k] = (decision, t, confidence, False)
            verdict = (0.0 if k not in memory.verdicts
                       else (1.0 if memory.verdicts[k][0] == self.planned_modes[k] else -1.0))
            window = float(k)
        state.get_mutable_abstract_state(int(self._memory)).set_value(memory)
        state.get_mutable_discrete_state(int(self._outputs)).set_value(
            np.array([verdict, float(decision), confidence, memory.test.llr, window]))

    def _cannot_reach_locus(self, sample, remaining: float) -> bool:
        """Eq. (8) from the sample the test last saw (taken ``(1 + delay)`` periods ago)."""
        if self.acceleration_bound is None:
            return False
        horizon = remaining + (1 + self.delay_samples) * self.period
        return not locus_reachable(self.model, sample[:2], sample[2:], horizon,
                                   self.acceleration_bound, period=self.period,
                                   angle_error=self.settings.angle_step,
                                   margin_tolerance=self.settings.locus_tolerance)

    def verdicts(self, context) -> dict:
        """``{window index: (validated mode, decision time [s], confidence, early)}`` so
        far."""
        return dict(context.get_abstract_state(int(self._memory)).get_value().verdicts)

    def test_state(self, context) -> CrossingModeTest:
        """The running sequential test (read only)."""
        return context.get_abstract_state(int(self._memory)).get_value().test
