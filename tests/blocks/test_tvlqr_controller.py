"""The TVLQR block: u0 − K(x − x0) on hand-picked inputs, zero-order hold, saturation."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from blocks.sampled_law import ControllerDivergenceError
from blocks.tvlqr_controller import TvlqrController
from models.control.tvlqr import TvlqrSchedule, tvlqr_torque
from models.mechanisms.five_bar import FiveBar

ROBOT = FiveBar.paper_prototype()
X = np.array([0.0, 0.15])
Q = ROBOT.inverse_geometry(X)
# Hand-picked schedule: three samples 10 ms apart.
SCHEDULE = TvlqrSchedule(
    step=0.01,
    gain=np.array([[[100.0, 0.0, 5.0, 0.0], [0.0, 200.0, 0.0, 10.0]],
                   [[50.0, 10.0, 1.0, 2.0], [-10.0, 50.0, 3.0, 4.0]],
                   [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]]),
    state=np.array([[0.0, 0.15, 0.0, 0.0], [0.001, 0.149, 0.1, -0.1], [0.0, 0.15, 0.0, 0.0]]),
    torque=np.array([[0.1, -0.2], [0.3, 0.4], [0.5, 0.6]]))
# (time, end-effector state, expected torque), worked by hand.
CASES = [
    (0.0, [0.001, 0.15, 0.0, 0.0], [0.1 - 0.1, -0.2]),
    (0.0, [0.0, 0.149, 0.0, 0.02], [0.1, -0.2 + 0.2 - 0.2]),
    (0.015, [0.002, 0.149, 0.1, -0.1], [0.3 - 0.05, 0.4 + 0.01]),
    (0.015, [0.001, 0.149, 0.2, 0.0], [0.3 - 0.1 - 0.2, 0.4 - 0.3 - 0.4]),
    (5.0, [0.01, 0.1, 1.0, 1.0], [0.5, 0.6]),
]


def _fixed_context(block, t, end_effector):
    context = block.CreateDefaultContext()
    context.SetTime(t)
    block.GetInputPort("estimated_state").FixValue(context, [*Q, 0.0, 0.0])
    block.GetInputPort("desired_state").FixValue(context, np.full(4, 9.0))  # unused
    block.GetInputPort("desired_acceleration").FixValue(context, np.full(2, 9.0))
    block.GetInputPort("estimated_end_effector_state").FixValue(context, end_effector)
    return context


@pytest.mark.parametrize("t, end_effector, expected", CASES)
def test_continuous_output_is_u0_minus_gain_times_error(t, end_effector, expected):
    block = TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.0)
    context = _fixed_context(block, t, end_effector)
    np.testing.assert_allclose(block.GetOutputPort("actuation").Eval(context), expected,
                               atol=1e-12)
    np.testing.assert_allclose(block.GetOutputPort("demanded_actuation").Eval(context),
                               expected, atol=1e-12)
    assert block.GetOutputPort("sigma").Eval(context)[0] == 1.0
    assert block.GetOutputPort("sigma_s").Eval(context)[0] == 1.0
    assert block.GetOutputPort("inverse_condition").Eval(context)[0] == pytest.approx(
        ROBOT.type2_measures(end_effector[:2], Q).inverse_condition)


@pytest.mark.parametrize("t, end_effector, expected", CASES)
def test_sampled_output_is_held_from_the_last_update(t, end_effector, expected):
    block = TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.005)
    simulator = Simulator(block)
    context = simulator.get_mutable_context()
    fixed = _fixed_context(block, t, end_effector)
    context.SetTime(t)
    for index in range(block.num_input_ports()):
        block.get_input_port(index).FixValue(context, block.get_input_port(index).Eval(fixed))
    simulator.AdvanceTo(t + 0.001)  # past the tick at t
    np.testing.assert_allclose(block.GetOutputPort("actuation").Eval(context), expected,
                               atol=1e-12)
    new_state = [0.0, 0.151, 0.3, 0.0]
    block.GetInputPort("estimated_end_effector_state").FixValue(context, new_state)
    simulator.AdvanceTo(t + 0.004)  # before the next tick: zero-order hold
    np.testing.assert_allclose(block.GetOutputPort("actuation").Eval(context), expected,
                               atol=1e-12)
    simulator.AdvanceTo(t + 0.0051)
    np.testing.assert_allclose(block.GetOutputPort("actuation").Eval(context),
                               tvlqr_torque(SCHEDULE, t + 0.005, np.array(new_state)),
                               atol=1e-12)


def test_torque_limit_saturates_actuation_not_demand():
    block = TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.0, torque_limit=0.25)
    context = _fixed_context(block, 0.015, [0.001, 0.149, 0.2, 0.0])
    np.testing.assert_allclose(block.GetOutputPort("demanded_actuation").Eval(context),
                               [0.0, -0.3], atol=1e-12)
    np.testing.assert_allclose(block.GetOutputPort("actuation").Eval(context), [0.0, -0.25],
                               atol=1e-12)


def test_non_finite_state_raises():

    block = TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.0)
    context = _fixed_context(block, 0.0, [0.0, 0.15, np.nan, 0.0])
    with pytest.raises(ControllerDivergenceError):
        block.GetOutputPort("actuation").Eval(context)


def test_autodiff_output_has_minus_gain_as_jacobian():
    from pydrake.autodiffutils import InitializeAutoDiff

    block = TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.0).ToAutoDiffXd()
    context = block.CreateDefaultContext()
    context.SetTime(0.015)
    block.GetInputPort("estimated_state").FixValue(context, InitializeAutoDiff(
        np.array([*Q, 0.0, 0.0]), num_derivatives=4, deriv_num_start=0).ravel() * 1.0)
    end_effector = InitializeAutoDiff(np.array([0.001, 0.149, 0.1, -0.1])).ravel()
    block.GetInputPort("desired_state").FixValue(context, end_effector * 0.0)
    block.GetInputPort("desired_acceleration").FixValue(context, end_effector[:2] * 0.0)
    block.GetInputPort("estimated_end_effector_state").FixValue(context, end_effector)
    torque = block.GetOutputPort("actuation").Eval(context)
    jacobian = np.array([v.derivatives() for v in torque])
    np.testing.assert_allclose(jacobian, -SCHEDULE.gain[1])
