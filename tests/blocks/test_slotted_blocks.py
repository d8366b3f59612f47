"""The slotted five-bar's blocks against models.mechanisms.slotted_five_bar (FixValue on the ports).

Port lists, feedthrough and AutoDiff conversion of these blocks are checked with the other
blocks' in test_port_contracts.py.
"""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from blocks.sampled_law import ControllerDivergenceError
from blocks.slot_state_estimator import SlotStateEstimator
from blocks.slotted_computed_torque_controller import SlottedComputedTorqueController
from blocks.slotted_five_bar_plant import SlottedFiveBarPlant
from blocks.slotted_trajectory_source import SlottedFiveBarTrajectorySource
from models.control.computed_torque import JointGains
from models.control.lpjts import LPJTS_PROJECTIONS, SlottedControlLaw, SlottedTrackingLaw
from models.control.tracking import CORRECTION_NAMES
from models.mechanisms.slotted_five_bar import SlottedFiveBar
from models.planning.lpjts_trajectory import ArchTrajectory, violating_arch

ROBOT = SlottedFiveBar.issue_prototype()
ARCH = ArchTrajectory(ROBOT)

# (θ [rad], ρ [m], θ̇ [rad/s], ρ̇ [m/s]): over the pivot, in the σ = 0 band, in the blend,
# away from it, both signs of ρ.
STATES = [(0.3, 0.0, 2.0, -0.3), (0.1, 1e-3, 6.5, -0.19), (1.0, -7e-3, 1.0, 0.1),
          (-1.0, 0.03, 0.5, 0.0), (0.9, -0.025, -1.5, 0.3)]
IDS = [f"rho={s[1] * 1e3:+.0f}mm" for s in STATES]


def _derivatives(plant, context):
    return plant.EvalTimeDerivatives(context).CopyToVector()


# --------------------------------------------------------------------------- plant
@pytest.mark.parametrize("state", STATES, ids=IDS)
def test_plant_derivatives_and_outputs_equal_the_model(state):
    plant = SlottedFiveBarPlant(robot=ROBOT)
    context = plant.CreateDefaultContext()
    plant.SetPassiveState(context, state[:2], state[2:])
    torque = np.array([0.3, -0.2])
    plant.get_input_port().FixValue(context, torque)
    expected = ROBOT.forward_dynamics(state[:2], state[2:], torque)
    np.testing.assert_allclose(_derivatives(plant, context), [*state[2:], *expected],
                               rtol=1e-13, atol=1e-13)
    full = ROBOT.state(state[:2], state[2:])
    outputs = {name: plant.GetOutputPort(name).Eval(context) for name in
               ("joint_state", "end_effector_state", "assembly_mode", "passive_joint_state")}
    np.testing.assert_allclose(outputs["joint_state"], [*full.q, *full.q_dot], rtol=1e-13)
    np.testing.assert_allclose(outputs["end_effector_state"], [*full.x, *full.x_dot],
                               rtol=1e-13, atol=1e-15)
    assert outputs["assembly_mode"][0] == ROBOT.five_bar.assembly_mode(full.x)
    np.testing.assert_array_equal(outputs["passive_joint_state"], state)


@pytest.mark.parametrize("index, scale", [(8, 3.0), (9, 0.2), (2, 1.5), (0, 2.0)])
def test_plant_parameters_in_the_context_change_the_dynamics(index, scale):
    plant = SlottedFiveBarPlant(robot=ROBOT)
    context = plant.CreateDefaultContext()
    state, torque = STATES[1], np.array([0.1, 0.4])
    plant.SetPassiveState(context, state[:2], state[2:])
    plant.get_input_port().FixValue(context, torque)
    nominal = _derivatives(plant, context).copy()
    values = ROBOT.dynamic_parameter_vector()
    values[index] *= scale
    context.get_mutable_numeric_parameter(0).SetFromVector(values)
    changed = ROBOT.with_dynamic_parameters(values)
    np.testing.assert_allclose(_derivatives(plant, context)[2:],
                               changed.forward_dynamics(state[:2], state[2:], torque),
                               rtol=1e-13)
    assert not np.allclose(_derivatives(plant, context), nominal)


def test_plant_on_autodiff_has_the_float_values():
    plant = SlottedFiveBarPlant(robot=ROBOT)
    converted = plant.ToAutoDiffXd()
    values = []
    for system in (plant, converted):
        context = system.CreateDefaultContext()
        context.SetContinuousState(np.array(STATES[1], dtype=float))
        system.get_input_port().FixValue(context, np.array([0.2, 0.1]))
        derivatives = system.EvalTimeDerivatives(context).CopyToVector()
        values.append(np.array([getattr(v, "value", lambda v=v: v)() for v in derivatives]))
    np.testing.assert_allclose(values[1], values[0], rtol=1e-14)


def test_plant_refuses_a_start_out_of_reach():
    with pytest.raises(ValueError):
        SlottedFiveBarPlant(robot=ROBOT, initial_passive_position=(0.0, 0.5))


# --------------------------------------------------------------------------- source
@pytest.mark.parametrize("t", [-0.1, 0.05, 0.27, 0.3, 0.33, 0.6, 0.9])
def test_source_outputs_are_the_arch_references(t):
    source = SlottedFiveBarTrajectorySource(trajectory=ARCH)
    context = source.CreateDefaultContext()
    context.SetTime(t)
    r = ARCH.reference(t)
    expected = {"desired_state": [*r.q, *r.q_dot], "desired_acceleration": r.q_ddot,
                "desired_end_effector_state": [*r.x, *r.x_dot],
                "desired_end_effector_acceleration": r.x_ddot,
                "desired_passive_joint_state": [*r.passive, *r.passive_velocity],
                "desired_passive_joint_acceleration": r.passive_acceleration,
                "planned_assembly_mode": [ARCH.report.assembly_mode]}
    for name, value in expected.items():
        np.testing.assert_array_equal(source.GetOutputPort(name).Eval(context), value)


# --------------------------------------------------------------------------- estimator
def _estimate(estimator, state, desired=(0.0, 0.0, 0.0, 0.0), slot=None):
    context = estimator.CreateDefaultContext()
    full = ROBOT.state(state[:2], state[2:])
    estimator.GetInputPort("estimated_end_effector_state").FixValue(
        context, np.array([*full.x, *full.x_dot]))
    if slot is not None:
        estimator.GetInputPort("measured_slot_state").FixValue(context, np.array(slot))
    else:
        estimator.GetInputPort("desired_passive_joint_state").FixValue(context,
                                                                       np.array(desired))
    return estimator.GetOutputPort("estimated_passive_joint_state").Eval(context)


@pytest.mark.parametrize("state", STATES, ids=IDS)
def test_slot_encoder_estimate_recovers_the_state_through_the_pivot(state):
    estimator = SlotStateEstimator(robot=ROBOT)
    estimate = _estimate(estimator, state, slot=(state[0], state[2]))
    np.testing.assert_allclose(estimate, state, atol=1e-14)


@pytest.mark.parametrize("state", [s for s in STATES if abs(s[1]) > 0.01], ids=str)
@pytest.mark.parametrize("offset", [0.4, -1.2])
def test_reference_estimate_reads_theta_from_the_platform_away_from_the_pivot(state, offset):
    """The desired θ only picks the representation (θ, ρ) or (θ + π, −ρ)."""
    estimator = SlotStateEstimator(robot=ROBOT, theta_source="reference")
    desired = (state[0] + offset, 0.0, state[2] + 5.0, 0.0)
    np.testing.assert_allclose(_estimate(estimator, state, desired=desired), state,
                               rtol=1e-12, atol=1e-12)
    flipped = (state[0] + math.pi + offset, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(_estimate(estimator, state, desired=flipped),
                               (state[0] + math.pi, -state[1], state[2], -state[3]),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("state", [s for s in STATES if abs(s[1]) < 0.005], ids=str)
def test_reference_estimate_takes_theta_from_the_reference_at_the_pivot(state):
    """|x − A3| < ε: θ and θ̇ unobservable from x, taken from the reference; ρ, ρ̇ along it."""
    estimator = SlotStateEstimator(robot=ROBOT, theta_source="reference", epsilon=0.005)
    desired = (state[0] + 0.05, 0.0, state[2] - 1.0, 0.0)
    estimate = _estimate(estimator, state, desired=desired)
    assert estimate[0] == desired[0] and estimate[2] == desired[2]
    full = ROBOT.state(state[:2], state[2:])
    u = np.array([math.cos(desired[0]), math.sin(desired[0])])
    np.testing.assert_allclose(estimate[[1, 3]], [u @ (full.x - ROBOT.pivot), u @ full.x_dot],
                               atol=1e-15)


def test_estimator_refuses_an_unknown_theta_source():
    with pytest.raises(ValueError, match="theta_source"):
        SlotStateEstimator(robot=ROBOT, theta_source="guess")


# --------------------------------------------------------------------------- controller
def _controller_inputs(t, trajectory=ARCH, error=(0.01, -0.02), passive_error=(0.02, 1e-4)):
    r = trajectory.reference(t)
    passive = r.passive + np.asarray(passive_error)
    velocity = 0.9 * r.passive_velocity
    state = ROBOT.state(passive, velocity)
    return state, dict(
        estimated_state=np.array([*(state.q + np.asarray(error)), *state.q_dot]),
        desired_state=np.array([*r.q, *r.q_dot]), desired_acceleration=r.q_ddot,
        estimated_end_effector_state=np.array([*state.x, *state.x_dot]),
        estimated_passive_joint_state=np.array([*passive, *velocity]))


def _fix(system, context, inputs):
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)


LAWS = [("robust", p) for p in LPJTS_PROJECTIONS] + [("classical", "paper")]


@pytest.mark.parametrize("kind, projection", LAWS)
@pytest.mark.parametrize("t", [0.1, 0.28, 0.2995, 0.31, 0.5])
def test_continuous_controller_outputs_equal_the_law(kind, projection, t):
    law = SlottedControlLaw(model=ROBOT, kind=kind, projection=projection,
                            gains=JointGains.from_natural_frequency(25.0, 0.9))
    controller = SlottedComputedTorqueController(law=law, period=0.0)
    context = controller.CreateDefaultContext()
    state, inputs = _controller_inputs(t)
    _fix(controller, context, inputs)
    s, d = inputs["estimated_state"], inputs["desired_state"]
    expected = law.torque(state=state._replace(q=s[:2], q_dot=s[2:]), q_d=d[:2],
                          q_dot_d=d[2:], q_ddot_d=inputs["desired_acceleration"])
    output = {name: controller.GetOutputPort(name).Eval(context) for name in
              ("actuation", "demanded_actuation", "sigma_p", "sigma_s", "inverse_condition")}
    np.testing.assert_allclose(output["actuation"], expected.torque, rtol=1e-12)
    np.testing.assert_array_equal(output["demanded_actuation"], output["actuation"])
    assert output["sigma_p"][0] == expected.sigma_p
    assert output["sigma_s"][0] == expected.sigma_s
    assert output["inverse_condition"][0] == pytest.approx(abs(state.rho), abs=1e-15)


def test_sampled_controller_holds_its_output_between_ticks():
    controller = SlottedComputedTorqueController(law=SlottedControlLaw(model=ROBOT),
                                                 period=0.01)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    _fix(controller, context, _controller_inputs(0.1)[1])
    simulator.AdvanceTo(0.001)
    first = controller.GetOutputPort("actuation").Eval(context).copy()
    _fix(controller, context, _controller_inputs(0.5, error=(0.05, 0.05))[1])
    simulator.AdvanceTo(0.009)
    np.testing.assert_array_equal(controller.GetOutputPort("actuation").Eval(context), first)
    simulator.AdvanceTo(0.0101)
    assert not np.allclose(controller.GetOutputPort("actuation").Eval(context), first)


def test_torque_limit_saturates_the_actuation_but_not_the_demand():
    law = SlottedControlLaw(model=ROBOT, kind="classical")
    controller = SlottedComputedTorqueController(law=law, period=0.0, torque_limit=0.5)
    context = controller.CreateDefaultContext()
    _fix(controller, context, _controller_inputs(0.2995, trajectory=violating_arch(ROBOT))[1])
    demand = controller.GetOutputPort("demanded_actuation").Eval(context)
    assert np.max(np.abs(demand)) > 0.5
    np.testing.assert_allclose(controller.GetOutputPort("actuation").Eval(context),
                               np.clip(demand, -0.5, 0.5))


@pytest.mark.parametrize("kind, projection", [("classical", "paper"), ("robust", "none")])
def test_a_law_that_divides_by_rho_over_the_pivot_raises_a_divergence(kind, projection):
    law = SlottedControlLaw(model=ROBOT, kind=kind, projection=projection)
    controller = SlottedComputedTorqueController(law=law, period=0.0)
    controller.set_name("controller")
    context = controller.CreateDefaultContext()
    _fix(controller, context, _controller_inputs(0.3, passive_error=(0.0, 0.0))[1])
    with pytest.raises(ControllerDivergenceError, match="controller: .*ρ = 0"):
        controller.GetOutputPort("actuation").Eval(context)
    robust = SlottedComputedTorqueController(law=SlottedControlLaw(model=ROBOT), period=0.0)
    robust_context = robust.CreateDefaultContext()
    _fix(robust, robust_context, _controller_inputs(0.3, passive_error=(0.0, 0.0))[1])
    assert np.all(np.isfinite(robust.GetOutputPort("actuation").Eval(robust_context)))


def test_controller_refuses_the_five_bar_law():
    from models.control.computed_torque import ControlLaw

    with pytest.raises(ValueError, match="SlottedControlLaw"):
        SlottedComputedTorqueController(law=ControlLaw(model=ROBOT.five_bar))


SLOTTED_TRACKING = SlottedTrackingLaw(model=ROBOT, adaptation_gain=200.0, position_lag=1e-3,
                                      velocity_lag=1.5e-3)


def _tracking_args(state, inputs):
    s, d = inputs["estimated_state"], inputs["desired_state"]
    return dict(state=state._replace(q=s[:2], q_dot=s[2:]), q_d=d[:2], q_dot_d=d[2:],
                q_ddot_d=inputs["desired_acceleration"])


def test_sampled_tracking_controller_applies_the_held_correction_and_stores_the_next(
        check_held_correction):
    controller = SlottedComputedTorqueController(law=SLOTTED_TRACKING, period=1e-3)
    assert controller.GetOutputPort("model_correction").size() == len(CORRECTION_NAMES)
    state, inputs = _controller_inputs(0.1)
    args = _tracking_args(state, inputs)
    check_held_correction(
        controller, lambda context: _fix(controller, context, inputs),
        lambda correction: SLOTTED_TRACKING.step(**args, correction=correction, period=1e-3))


@pytest.mark.parametrize("t", [0.1, 0.2995])
def test_continuous_tracking_controller_keeps_the_correction_at_zero(t):
    controller = SlottedComputedTorqueController(law=SLOTTED_TRACKING, period=0.0)
    context = controller.CreateDefaultContext()
    state, inputs = _controller_inputs(t)
    _fix(controller, context, inputs)
    expected = SLOTTED_TRACKING.torque(**_tracking_args(state, inputs))
    np.testing.assert_allclose(controller.GetOutputPort("actuation").Eval(context),
                               expected.torque, rtol=1e-12)
    np.testing.assert_array_equal(controller.GetOutputPort("model_correction").Eval(context),
                                  np.zeros(len(CORRECTION_NAMES)))
