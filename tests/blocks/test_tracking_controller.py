"""The controller block with a robust_tracking law: the correction δ is its discrete state
(output ``model_correction``), each tick applies the held δ and stores the law's next one;
continuous time keeps δ = 0; AutoDiffXd conversion keeps the state."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from models.control.tracking import CORRECTION_NAMES, TrackingControlLaw
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory

ROBOT = FiveBar.paper_prototype()
TRAJECTORY = paper_trajectory(ROBOT)
LAW = TrackingControlLaw(model=ROBOT, adaptation_gain=200.0, position_lag=1e-3,
                         velocity_lag=1.5e-3)


def _inputs(t, error=(0.01, -0.02)):
    q_d, q_dot_d, q_ddot_d = TRAJECTORY.joint(t)
    x, x_dot, _ = TRAJECTORY.cartesian(t)
    return dict(estimated_state=np.concatenate([q_d + np.asarray(error), q_dot_d * 0.9]),
                desired_state=np.concatenate([q_d, q_dot_d]),
                desired_acceleration=q_ddot_d,
                estimated_end_effector_state=np.concatenate([x, x_dot]))


def _fix(system, context, inputs):
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)


def _law_args(inputs):
    s, d = inputs["estimated_state"], inputs["desired_state"]
    x = inputs["estimated_end_effector_state"]
    return dict(x=x[:2], x_dot=x[2:], q=s[:2], q_dot=s[2:], q_d=d[:2], q_dot_d=d[2:],
                q_ddot_d=inputs["desired_acceleration"])


def test_sampled_block_applies_the_held_correction_and_stores_the_next(
        check_held_correction):
    controller = SingularityRobustComputedTorqueController(law=LAW, period=1e-3)
    assert controller.GetOutputPort("model_correction").size() == len(CORRECTION_NAMES)
    inputs = _inputs(0.2)
    check_held_correction(
        controller, lambda context: _fix(controller, context, inputs),
        lambda correction: LAW.step(**_law_args(inputs), correction=correction, period=1e-3))


@pytest.mark.parametrize("t", [0.1, 0.3486])
def test_continuous_block_keeps_the_correction_at_zero(t):
    controller = SingularityRobustComputedTorqueController(law=LAW, period=0.0)
    context = controller.CreateDefaultContext()
    inputs = _inputs(t)
    _fix(controller, context, inputs)
    expected = LAW.torque(**_law_args(inputs))
    np.testing.assert_allclose(controller.GetOutputPort("actuation").Eval(context),
                               expected.torque, rtol=1e-12)
    np.testing.assert_array_equal(controller.GetOutputPort("model_correction").Eval(context),
                                  np.zeros(len(CORRECTION_NAMES)))


def test_autodiff_conversion_keeps_the_correction_state():
    controller = SingularityRobustComputedTorqueController(law=LAW, period=1e-3)
    converted = controller.ToAutoDiffXd()
    context = converted.CreateDefaultContext()
    assert context.num_discrete_state_groups() == controller.CreateDefaultContext() \
        .num_discrete_state_groups()
    inputs = _inputs(0.2)
    for name, value in inputs.items():
        converted.GetInputPort(name).FixValue(
            context, np.array([AutoDiffXd(v, np.ones(1)) for v in value]))
    state = converted.EvalUniquePeriodicDiscreteUpdate(context)
    values = [v.value() for v in state.get_vector(0).CopyToVector()]
    assert np.all(np.isfinite(values))
