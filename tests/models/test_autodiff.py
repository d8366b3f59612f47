"""AutoDiffXd support: the float and AutoDiffXd routes return the same values, and the
AutoDiffXd derivatives match finite differences (plant and control laws, away from the
singularities and from the kinks of σ)."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff

from models.control.computed_torque import ControlLaw, five_bar_torque
from models.mechanisms.five_bar import FiveBar

ROBOTS = {
    "vertical": FiveBar.vertical_prototype(),
    "paper": FiveBar.paper_prototype(),
    "asymmetric": FiveBar(base_joints=((-0.05, 0.01), (0.07, 0.0)), proximal_lengths=(0.1, 0.08),
                          distal_lengths=(0.09, 0.1), working_mode=(-1, 1)),
}


def _autodiff(values):
    return InitializeAutoDiff(np.asarray(values, float)).flatten()


def _value_and_gradient(outputs):
    outputs = np.array([o if isinstance(o, AutoDiffXd) else AutoDiffXd(float(o))
                        for o in outputs], dtype=object)
    return ExtractValue(outputs).flatten(), ExtractGradient(outputs)


def _check(function, z, oracles, *, step=1e-6, rtol=1e-6):
    """``function`` maps a flat input vector (float or AutoDiffXd) to a flat output list."""
    z = np.asarray(z, float)
    expected = np.asarray(function(z), float)
    value, gradient = _value_and_gradient(function(_autodiff(z)))
    np.testing.assert_allclose(value, expected, rtol=1e-14, atol=1e-15 * np.abs(expected).max())
    fd = oracles.jacobian(lambda y: np.asarray(function(y), float), z, step=step)
    assert gradient.shape == fd.shape
    scale = np.abs(fd).max()
    noise = 1e-8 * np.abs(expected).max()  # FD rounding ~ eps |f| / step
    np.testing.assert_allclose(gradient, fd, rtol=rtol, atol=rtol * scale + noise)
    assert scale > 0.0
    return gradient


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_on_autodiff(name, oracles):
    robot = ROBOTS[name]
    rng = np.random.default_rng(31)
    for x in oracles.sample(robot, 6, seed=31, min_inverse_condition=0.05):
        z = np.concatenate([x, rng.normal(0, 0.3, 2), rng.normal(0, 1.0, 2)])
        gradient = _check(lambda v: list(robot.forward_dynamics(v[0:2], v[2:4], v[4:6])), z,
                          oracles)
        # ∂ẍ/∂τ = M_x⁻¹ Jᵀ (a closed form of the same model).
        jac = robot.inverse_geometry_jacobian(x)
        np.testing.assert_allclose(gradient[:, 4:6],
                                   np.linalg.solve(robot.mass_matrix(x), jac.T), rtol=1e-9)


def _torque_function(robot, kind, **options):
    def function(v):
        out = five_bar_torque(robot, kind=kind, x=v[0:2], x_dot=v[2:4], q=v[4:6], q_dot=v[6:8],
                              u=v[8:10], q_dot_d=v[10:12], **options)
        return [*out.torque, *out.platform_acceleration, out.sigma, out.sigma_s]
    return function


def _torque_input(robot, x, rng):
    q = robot.inverse_geometry(x)
    x_dot = rng.normal(0, 0.3, 2)
    q_dot = robot.joint_velocity(x, q, x_dot)
    return np.concatenate([x, x_dot, q, q_dot, rng.normal(0, 5.0, 2),
                           q_dot + rng.normal(0, 0.2, 2)])


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("region, low, high", [("sigma_one", 0.25, 1.0),
                                               ("blending_band", 0.12, 0.18)])
def test_robust_law_on_autodiff(name, region, low, high, oracles):
    robot = ROBOTS[name]
    rng = np.random.default_rng(32)
    function = _torque_function(robot, "robust")
    for x in oracles.sample(robot, 5, seed=32, min_type1=0.05, min_inverse_condition=low,
                            max_inverse_condition=high):
        z = _torque_input(robot, x, rng)
        gradient = _check(function, z, oracles)
        if region == "blending_band":  # σ varies: its gradient is 1/ε ∂(1/κ)/∂x ≠ 0
            assert np.abs(gradient[4, 0:2]).max() > 1.0 and np.abs(gradient[5, 0:2]).max() > 1.0
        else:
            assert gradient[4:6].shape == (2, 12) and np.all(gradient[4:6] == 0.0)


@pytest.mark.parametrize("kind", ["classical", "pd"])
def test_other_laws_on_autodiff(kind, oracles):
    robot = ROBOTS["paper"]
    rng = np.random.default_rng(33)
    function = _torque_function(robot, kind)
    for x in oracles.sample(robot, 3, seed=33, min_inverse_condition=0.1):
        z = _torque_input(robot, x, rng)
        if kind == "pd":
            def torque_only(v):
                return function(v)[:2]
            _check(torque_only, z, oracles)
        else:
            _check(function, z, oracles)


def test_control_law_tick_on_autodiff(oracles):
    robot = ROBOTS["paper"]
    law = ControlLaw(model=robot)
    rng = np.random.default_rng(34)
    x = oracles.sample(robot, 1, seed=34, min_inverse_condition=0.3)[0]
    q = robot.inverse_geometry(x)
    x_dot = rng.normal(0, 0.3, 2)
    q_dot = robot.joint_velocity(x, q, x_dot)
    z = np.concatenate([x, x_dot, q, q_dot, q + 0.01, q_dot + 0.1, rng.normal(0, 5, 2)])

    def function(v):
        return list(law.torque(x=v[0:2], x_dot=v[2:4], q=v[4:6], q_dot=v[6:8], q_d=v[8:10],
                               q_dot_d=v[10:12], q_ddot_d=v[12:14]).torque)

    gradient = _check(function, z, oracles)
    # ∂τ/∂q̈_d = ∂τ/∂u, and ∂τ/∂q_d = Kp ∂τ/∂u (eq. 55).
    np.testing.assert_allclose(gradient[:, 8:10], law.gains.kp * gradient[:, 12:14], rtol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_inverse_geometry_gradient_is_its_jacobian(name, oracles):
    robot = ROBOTS[name]
    for x in oracles.sample(robot, 5, seed=35):
        value, gradient = _value_and_gradient(robot.inverse_geometry(_autodiff(x)))
        np.testing.assert_allclose(value, robot.inverse_geometry(x), rtol=1e-15)
        np.testing.assert_allclose(gradient, robot.inverse_geometry_jacobian(x), rtol=1e-12)


def test_type2_measures_on_autodiff(oracles):
    robot = ROBOTS["paper"]
    for x in oracles.sample(robot, 5, seed=36, min_inverse_condition=0.05):
        def function(v):
            m = robot.type2_measures(v, robot.inverse_geometry(v))
            return [m.det_A, *m.singular_values, m.inverse_condition, *m.admissible_direction]
        _check(function, x, oracles)


INPUT_SLICES = {"x": slice(0, 2), "x_dot": slice(2, 4), "q": slice(4, 6), "q_dot": slice(6, 8),
                "u": slice(8, 10), "q_dot_d": slice(10, 12)}


@pytest.mark.parametrize("active", [("x",), ("u",), ("q", "q_dot"), ("q_dot_d",),
                                    ("x", "x_dot", "q_dot_d")])
def test_robust_law_with_mixed_float_and_autodiff_inputs(active, oracles):
    """Only some arguments carry derivatives, the others are plain float arrays."""
    robot = ROBOTS["paper"]
    rng = np.random.default_rng(37)
    x = oracles.sample(robot, 1, seed=37, min_inverse_condition=0.12,
                       max_inverse_condition=0.18)[0]
    z = _torque_input(robot, x, rng)
    z[10:12] = (0.02, -0.03)  # q̇_d inside the tanh's linear range: friction has a slope
    names = [name for name in INPUT_SLICES if name in active]
    indices = np.concatenate([np.arange(12)[INPUT_SLICES[name]] for name in names])

    def partial_function(w):
        arguments = {name: z[s] for name, s in INPUT_SLICES.items()}
        for k, name in enumerate(names):
            arguments[name] = w[2 * k:2 * k + 2]
        out = five_bar_torque(robot, kind="robust", **arguments)
        return [*out.torque, *out.platform_acceleration, out.sigma, out.sigma_s]

    gradient = _check(partial_function, z[indices], oracles)
    full = _torque_function(robot, "robust")
    np.testing.assert_allclose(partial_function(z[indices]), full(z), rtol=1e-15)
    _, full_gradient = _value_and_gradient(full(_autodiff(z)))
    np.testing.assert_allclose(gradient, full_gradient[:, indices], rtol=1e-12, atol=1e-14)
