"""SingularityRobustComputedTorqueController against models.control.computed_torque."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.sampled_law import ControllerDivergenceError
from models.control.computed_torque import ControlLaw, JointGains
from models.control.tracking import TrackingControlLaw
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory

ROBOT = FiveBar.paper_prototype()
TRAJECTORY = paper_trajectory(ROBOT)


def _inputs(t, error=(0.01, -0.02)):
    """Estimated and desired signals at time t of the paper trajectory, with an error."""
    q_d, q_dot_d, q_ddot_d = TRAJECTORY.joint(t)
    x, x_dot, _ = TRAJECTORY.cartesian(t)
    q = q_d + np.asarray(error)
    q_dot = q_dot_d * 0.9
    return dict(estimated_state=np.concatenate([q, q_dot]),
                desired_state=np.concatenate([q_d, q_dot_d]),
                desired_acceleration=q_ddot_d,
                estimated_end_effector_state=np.concatenate([x, x_dot]))


def _fix(controller, context, inputs):
    for name, value in inputs.items():
        controller.GetInputPort(name).FixValue(context, value)


@pytest.mark.parametrize("kind", ["robust", "classical", "pd"])
@pytest.mark.parametrize("t", [0.1, 0.33, 0.3486, 0.9])
def test_continuous_outputs_equal_the_law(kind, t):
    law = ControlLaw(model=ROBOT, kind=kind, gains=JointGains.from_natural_frequency(30.0, 0.8))
    controller = SingularityRobustComputedTorqueController(law=law, period=0.0)
    context = controller.CreateDefaultContext()
    inputs = _inputs(t)
    _fix(controller, context, inputs)
    s, d = inputs["estimated_state"], inputs["desired_state"]
    x = inputs["estimated_end_effector_state"]
    expected = law.torque(x=x[:2], x_dot=x[2:], q=s[:2], q_dot=s[2:], q_d=d[:2], q_dot_d=d[2:],
                          q_ddot_d=inputs["desired_acceleration"])
    np.testing.assert_allclose(controller.GetOutputPort("actuation").Eval(context),
                               expected.torque, rtol=1e-12)
    assert controller.GetOutputPort("sigma").Eval(context)[0] == expected.sigma
    assert controller.GetOutputPort("sigma_s").Eval(context)[0] == expected.sigma_s


def test_sampled_controller_holds_its_output_between_ticks():
    law = ControlLaw(model=ROBOT)
    controller = SingularityRobustComputedTorqueController(law=law, period=0.01)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    _fix(controller, context, _inputs(0.1))
    simulator.AdvanceTo(0.001)  # past the tick at t = 0
    first = controller.GetOutputPort("actuation").Eval(context).copy()
    _fix(controller, context, _inputs(0.9, error=(0.05, 0.05)))
    simulator.AdvanceTo(0.009)  # before the next tick: zero-order hold
    np.testing.assert_array_equal(controller.GetOutputPort("actuation").Eval(context), first)
    simulator.AdvanceTo(0.0101)
    assert not np.allclose(controller.GetOutputPort("actuation").Eval(context), first)


def test_torque_limit_saturates_actuation_but_not_the_demand():
    law = ControlLaw(model=ROBOT, kind="classical")
    controller = SingularityRobustComputedTorqueController(law=law, period=0.0, torque_limit=0.5)
    context = controller.CreateDefaultContext()
    _fix(controller, context, _inputs(0.3486, error=(0.05, -0.05)))
    demand = controller.GetOutputPort("demanded_actuation").Eval(context)
    actuation = controller.GetOutputPort("actuation").Eval(context)
    assert np.max(np.abs(demand)) > 0.5
    np.testing.assert_allclose(actuation, np.clip(demand, -0.5, 0.5))


def test_non_finite_input_raises_instead_of_returning_nan():
    controller = SingularityRobustComputedTorqueController(law=ControlLaw(model=ROBOT),
                                                           period=0.0)
    controller.set_name("controller")
    context = controller.CreateDefaultContext()
    inputs = _inputs(0.1)
    inputs["estimated_state"][2] = np.nan
    _fix(controller, context, inputs)
    with pytest.raises(ControllerDivergenceError,
                       match=r"controller: input estimated_state = \[.*nan.*\] is not finite"):
        controller.GetOutputPort("actuation").Eval(context)


@pytest.mark.parametrize("kwargs, message", [
    (dict(period=-0.001), "period"),
    (dict(period=0.001, torque_limit=0.0), "torque_limit"),
    (dict(period=0.001, retry_law=TrackingControlLaw(model=ROBOT)),
     "retry_law must be a ControlLaw as law is, got TrackingControlLaw"),
])
def test_bad_configuration_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SingularityRobustComputedTorqueController(law=ControlLaw(model=ROBOT), **kwargs)


@pytest.mark.parametrize("law_type", [ControlLaw, TrackingControlLaw])
@pytest.mark.parametrize("t", [0.30, 0.33, 0.37])
def test_law_selection_switches_to_the_retry_law(law_type, t):
    """Near the locus (1/κ inside ε = 0.1's blend band, outside ε = 0.02's) the two
    thresholds give different torques; the block gives the nominal law's for a selection
    below 0.5 and the retry law's from 0.5 on, each equal to the law evaluated directly."""
    nominal = law_type(model=ROBOT, epsilon=0.02, epsilon_s=0.02)
    retry = law_type(model=ROBOT, epsilon=0.1, epsilon_s=0.1)
    controller = SingularityRobustComputedTorqueController(law=nominal, period=0.0,
                                                           retry_law=retry)
    context = controller.CreateDefaultContext()
    inputs = _inputs(t)
    _fix(controller, context, inputs)
    s, d = inputs["estimated_state"], inputs["desired_state"]
    x = inputs["estimated_end_effector_state"]
    arguments = dict(x=x[:2], x_dot=x[2:], q=s[:2], q_dot=s[2:], q_d=d[:2], q_dot_d=d[2:],
                     q_ddot_d=inputs["desired_acceleration"])
    torques = {}
    for selection, law in ((0.0, nominal), (0.49, nominal), (0.5, retry), (1.0, retry)):
        controller.GetInputPort("law_selection").FixValue(context, [selection])
        assert controller.active_law(context) is law
        expected = (law.step(**arguments, correction=None, period=0.0)[0]
                    if law_type is TrackingControlLaw else law.torque(**arguments))
        torques[selection] = controller.GetOutputPort("actuation").Eval(context).copy()
        np.testing.assert_allclose(torques[selection], expected.torque, rtol=1e-12, atol=1e-15)
        assert controller.GetOutputPort("sigma").Eval(context)[0] == expected.sigma
    assert controller.GetOutputPort("sigma").Eval(context)[0] < 1.0  # ε = 0.1 blends here
    assert not np.allclose(torques[0.0], torques[1.0], rtol=1e-6)
