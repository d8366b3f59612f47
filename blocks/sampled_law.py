"""What every sampled control-law block shares: its period and torque-limit checks, the
law's inputs declared by name, the outputs held by zero-order hold (or direct feedthrough
in continuous time), saturation and the divergence check.

A law block (:class:`blocks.computed_torque_controller.SingularityRobustComputedTorqueController`,
:class:`blocks.slotted_computed_torque_controller.SlottedComputedTorqueController`)
calls :func:`declare_sampled_law` in its constructor and returns :func:`law_outputs` from
the function that evaluates its law. The outputs are always ``actuation`` (2, saturated at
``±torque_limit``), ``demanded_actuation`` (2, before saturation) and the law's diagnostics,
one scalar each. The laws themselves live in ``models/control/``.
"""

from __future__ import annotations

import math

import numpy as np

from models.control.tracking import CORRECTION_NAMES
from models.scalar import value_of

_isfinite = math.isfinite

TORQUE_OUTPUTS = (("actuation", 2), ("demanded_actuation", 2))
#: The extra output (and discrete state group) of a ``robust_tracking`` law, declared
#: after its diagnostics: its model correction δ.
CORRECTION_OUTPUT = (("model_correction", len(CORRECTION_NAMES)),)


def held_correction(system, context, diagnostics) -> list | None:
    """The correction δ a sampled ``robust_tracking`` block holds (its
    :data:`CORRECTION_OUTPUT` group, after :data:`TORQUE_OUTPUTS` and ``diagnostics``);
    ``None`` in continuous time (δ stays 0)."""
    if not system.period > 0.0:
        return None
    group = len(TORQUE_OUTPUTS) + len(diagnostics)
    return context.get_discrete_state(group).CopyToVector().tolist()


class ControllerDivergenceError(RuntimeError):
    """The law produced a non-finite torque (non-finite inputs or a singular model)."""


def check_period(period) -> float:
    """``period`` [s] as a float, refused unless finite and ≥ 0 (0 = continuous)."""
    value = float(period)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"period must be ≥ 0 s (0 = continuous), got {period}")
    return value


def next_sample_time(time: float, period: float) -> float:
    """The first sample instant ``k·period`` after ``time`` [s], computed as Drake computes
    the next time of a periodic event of offset 0 (Drake's ``GetNextSampleTime``):
    ``k = ⌈time/period⌉``, one more if ``k·period ≤ time``. A block that prepares at one
    sample the value another block reads at the next gets exactly the instant at which the
    Simulator will stop (not ``time + period``, which differs by round-off)."""
    k = math.ceil(time / period)
    sample = 0.0 + k * period
    if sample <= time:
        sample = 0.0 + (k + 1) * period
    return sample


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


def require_finite_inputs(system, context, **named_values):
    """Raise :class:`ControllerDivergenceError` naming the block, the time and the input
    port whose values are not all finite (a NaN estimate must not reach the law)."""
    for port, values in named_values.items():
        if not all(map(_isfinite, values)):
            name = system.get_name() or type(system).__name__
            raise ControllerDivergenceError(
                f"{name}: input {port} = {values} is not finite at t = "
                f"{value_of(context.get_time()):.4f} s")


def require_finite_torque(system, context, demand, inputs):
    """Raise :class:`ControllerDivergenceError` (naming the block, time and the inputs)
    unless every entry of ``demand`` is finite. ``inputs``: a text, or a function
    returning it (formatted only when the check fails: formatting arrays every tick costs
    more than the law)."""
    if not all(math.isfinite(value_of(v)) for v in demand):
        described = inputs() if callable(inputs) else inputs
        name = system.get_name() or type(system).__name__
        raise ControllerDivergenceError(
            f"{name}: non-finite torque {[value_of(v) for v in demand]} at t = "
            f"{value_of(context.get_time()):.4f} s ({described})")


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
        bounds = np.cumsum([0] + [size for _, size in outputs]).tolist()
        parts = [(group, slice(start, stop))
                 for group, start, stop in zip(groups, bounds[:-1], bounds[1:], strict=True)]

        def update(context, discrete_state):
            values = compute(context)
            for group, part in parts:
                discrete_state.set_value(group, values[part])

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


def declare_sampled_law(system, vector_type, *, law, law_type, period, torque_limit,
                        inputs, diagnostics, compute):
    """Check and store ``law`` (an instance of ``law_type``), ``period`` and
    ``torque_limit`` on ``system`` (as ``law``, ``period``, ``torque_limit``), declare the
    vector ``inputs`` (``(name, size)``; their ports are kept, in order, as
    ``system.law_input_ports``) and the outputs :data:`TORQUE_OUTPUTS` + ``diagnostics``
    computed by ``compute(context)`` (see :func:`declare_law_outputs`)."""
    if not isinstance(law, law_type):
        raise ValueError(f"{type(system).__name__}: law must be a {law_type.__name__}, got "
                         f"{type(law).__name__}")
    system.law = law
    system.period = check_period(period)
    system.torque_limit = check_torque_limit(torque_limit)
    system.law_input_ports = [system.DeclareVectorInputPort(name, size)
                              for name, size in inputs]
    declare_law_outputs(system, vector_type, TORQUE_OUTPUTS + tuple(diagnostics), compute,
                        system.period)


def law_outputs(system, context, demand, diagnostics, inputs) -> np.ndarray:
    """The output vector ``[τ (2), τ demanded (2), diagnostics...]``: ``demand`` checked
    finite (the message names ``inputs``, a text or a function returning it), saturated at
    the block's torque limit."""
    require_finite_torque(system, context, demand, inputs)
    actuation = saturate(demand, system.torque_limit)
    zero = 0.0 * demand[0]
    return np.array([actuation[0], actuation[1], demand[0], demand[1],
                     *(value + zero for value in diagnostics)])
