"""FiveBarPlant against the model library, on floats and AutoDiffXd."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from blocks.five_bar_plant import FiveBarPlant
from models.mechanisms.five_bar import FiveBar, Type1SingularityError

ROBOT = FiveBar.paper_prototype()

STATES = [  # [x, y, ẋ, ẏ], one per region: mode +1, near the locus, mode −1
    (0.0, 0.15, 0.1, -0.2),
    (-0.0482, 0.0673, 0.0, -0.374),
    (0.01, 0.03, -0.2, 0.1),
]
TORQUES = [(0.0, 0.0), (0.3, -0.7)]


def _context(plant, state, tau):
    context = plant.CreateDefaultContext()
    context.SetContinuousState(np.asarray(state))
    plant.GetInputPort("actuation").FixValue(context, np.asarray(tau))
    return context


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("tau", TORQUES)
def test_derivatives_and_outputs_equal_the_model(state, tau):
    plant = FiveBarPlant(robot=ROBOT)
    context = _context(plant, state, tau)
    derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
    x, x_dot = np.array(state[:2]), np.array(state[2:])
    np.testing.assert_allclose(derivatives[:2], x_dot)
    np.testing.assert_allclose(derivatives[2:], ROBOT.forward_dynamics(x, x_dot, tau), rtol=1e-12)
    q = ROBOT.inverse_geometry(x)
    joint_state = plant.GetOutputPort("joint_state").Eval(context)
    np.testing.assert_allclose(joint_state[:2], q, rtol=1e-12)
    np.testing.assert_allclose(joint_state[2:], ROBOT.joint_velocity(x, q, x_dot), rtol=1e-12)
    np.testing.assert_array_equal(plant.GetOutputPort("end_effector_state").Eval(context), state)
    assert plant.GetOutputPort("assembly_mode").Eval(context)[0] == ROBOT.assembly_mode(x)


def test_numeric_parameters_change_the_dynamics():
    plant = FiveBarPlant(robot=ROBOT)
    context = _context(plant, STATES[0], TORQUES[1])
    heavier = ROBOT.with_model_scale(mass=2.0, inertia=(1.5, 0.5), friction=0.0)
    context.get_mutable_numeric_parameter(0).SetFromVector(heavier.dynamic_parameter_vector())
    derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
    x, x_dot = np.array(STATES[0][:2]), np.array(STATES[0][2:])
    np.testing.assert_allclose(derivatives[2:], heavier.forward_dynamics(x, x_dot, TORQUES[1]),
                               rtol=1e-12)
    assert not np.allclose(derivatives[2:], ROBOT.forward_dynamics(x, x_dot, TORQUES[1]))


@pytest.mark.parametrize("state", [STATES[0], STATES[2]])
def test_autodiff_derivatives_match_finite_differences(state):
    plant = FiveBarPlant(robot=ROBOT).ToAutoDiffXd()
    values = np.concatenate([state, TORQUES[1]])
    ad = InitializeAutoDiff(values).flatten()
    context = plant.CreateDefaultContext()
    context.SetContinuousState(ad[:4])
    plant.GetInputPort("actuation").FixValue(context, ad[4:])
    gradient = ExtractGradient(plant.EvalTimeDerivatives(context).CopyToVector())
    float_plant = FiveBarPlant(robot=ROBOT)

    def f(v):
        return float_plant.EvalTimeDerivatives(_context(float_plant, v[:4], v[4:])).CopyToVector()

    step = 1e-7
    numeric = np.column_stack([(f(values + step * e) - f(values - step * e)) / (2 * step)
                               for e in np.eye(len(values))])
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-6)
    assert isinstance(context.get_continuous_state_vector().GetAtIndex(0), AutoDiffXd)


def test_type1_singularity_stops_with_a_clear_error():
    plant = FiveBarPlant(robot=ROBOT, type1_margin=0.05)
    # Arm 1 almost stretched: |x − A11| close to l1 + l2 = 0.18 m.
    direction = np.array([np.cos(1.2), np.sin(1.2)])
    x = np.array(ROBOT.base_joints[0]) + 0.17999 * direction
    context = _context(plant, (*x, 0.0, 0.0), (0.0, 0.0))
    with pytest.raises(Type1SingularityError, match="Type 1 singularity.*limit 0.05"):
        plant.EvalTimeDerivatives(context)


def test_unreachable_initial_position_is_refused():
    with pytest.raises(ValueError, match="out of reach"):
        FiveBarPlant(robot=ROBOT, initial_end_effector_position=(0.0, 0.5))
