"""The general five-bar model (distal links with mass and inertia, gravity, viscous
friction) against independent oracles: a tree model with cut-joint multipliers (KKT),
the Euler–Lagrange equation by finite differences of the energies, energy conservation
through the Type 2 locus, and the reduction to the paper's base-parameter model."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.mechanisms.five_bar import FiveBar

VERTICAL = FiveBar.vertical_prototype()
ROBOTS = {
    "vertical": VERTICAL,
    "vertical_frictionless": replace(VERTICAL, viscous_friction=(0.0, 0.0)),
    "paper": FiveBar.paper_prototype(),
    # Every parameter different per arm, gravity tilted in the plane, Coulomb and viscous.
    "asymmetric": FiveBar(base_joints=((-0.01, 0.005), (0.13, -0.01)),
                          proximal_lengths=(0.19, 0.21), distal_lengths=(0.16, 0.14),
                          working_mode=(1, -1), proximal_inertias=(0.021, 0.019),
                          end_effector_mass=0.3, coulomb_friction=(0.05, 0.02),
                          friction_offsets=(0.01, -0.02), proximal_masses=(1.1, 1.3),
                          proximal_com_distances=(0.1, 0.12), distal_masses=(0.7, 0.9),
                          distal_com_distances=(0.05, 0.09), distal_inertias=(1.5e-3, 2.8e-3),
                          gravity=(1.2, -9.7), viscous_friction=(0.01, 0.03)),
}


def _states(robot, count, seed, oracles):
    rng = np.random.default_rng(seed)
    for x in oracles.sample(robot, count, seed=seed, min_inverse_condition=0.02):
        yield x, rng.normal(0.0, 0.5, 2), rng.uniform(-2.0, 2.0, 2)


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_agrees_with_the_tree_kkt_route(name, oracles):
    robot = ROBOTS[name]
    for x, x_dot, tau in _states(robot, 12, 3, oracles):
        q = robot.inverse_geometry(x)
        friction = robot.friction_torque(robot.joint_velocity(x, q, x_dot))
        expected = oracles.tree_forward_dynamics(robot, x, x_dot, tau, friction)
        actual = robot.forward_dynamics(x, x_dot, tau)
        np.testing.assert_allclose(actual, expected, rtol=1e-10,
                                   atol=1e-10 * np.abs(expected).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_energies_agree_with_the_tree(name, oracles):
    robot = ROBOTS[name]
    for x, x_dot, _ in _states(robot, 6, 5, oracles):
        total = robot.kinetic_energy(x, x_dot) + robot.potential_energy(x)
        assert total == pytest.approx(oracles.tree_energy(robot, x, x_dot), rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("name", ["vertical", "asymmetric"])
def test_forward_dynamics_is_the_euler_lagrange_equation_of_the_energies(name, oracles):
    """``d/dt ∂T/∂ẋ − ∂T/∂x + ∂V/∂x = Jᵀ(τ − f)`` with ``T`` = :meth:`kinetic_energy` and
    ``V`` = :meth:`potential_energy`, every derivative by finite differences."""
    robot = ROBOTS[name]
    for x, x_dot, tau in _states(robot, 5, 7, oracles):
        x_ddot = robot.forward_dynamics(x, x_dot, tau)

        def momentum(s, x=x, x_dot=x_dot, x_ddot=x_ddot):
            position, velocity = x + s * x_dot + 0.5 * s * s * x_ddot, x_dot + s * x_ddot
            return oracles.jacobian(lambda v: np.array([robot.kinetic_energy(position, v)]),
                                    velocity, step=1e-4)[0]

        rate = oracles.derivative(momentum, 0.0, step=1e-4)
        d_kinetic = oracles.jacobian(
            lambda y, x_dot=x_dot: np.array([robot.kinetic_energy(y, x_dot)]), x, step=1e-6)[0]
        d_potential = oracles.jacobian(lambda y: np.array([robot.potential_energy(y)]), x,
                                       step=1e-6)[0]
        q = robot.inverse_geometry(x)
        friction = robot.friction_torque(robot.joint_velocity(x, q, x_dot))
        generalized = robot.inverse_geometry_jacobian(x, q).T @ (tau - friction)
        residual = rate - d_kinetic + d_potential - generalized
        scale = np.abs(rate).max() + np.abs(d_potential).max() + np.abs(generalized).max()
        assert np.abs(residual).max() < 1e-6 * scale


@pytest.mark.parametrize("name", ["vertical", "asymmetric"])
def test_lagrangian_terms_by_finite_differences(name, oracles):
    """``g_q = ∂V/∂q`` and ``g_x = ∂V/∂x`` of ``V(q, x)`` (q and x independent), and the
    (q, x) kinetic energy ``½ q̇ᵀM_qq q̇ + q̇ᵀM_qx ẋ + ½M_xx|ẋ|²`` on admissible velocities
    equals the reduced ``½ẋᵀMẋ``; ``c_x`` is ``d/dt(M_xq q̇) `` along the motion."""
    robot = ROBOTS[name]
    for x, x_dot, _ in _states(robot, 4, 11, oracles):
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        terms = robot.lagrangian_terms(q, q_dot)
        at_rest = robot.lagrangian_terms(q, (0.0, 0.0))
        dv_dq = oracles.jacobian(lambda p, x=x: np.array([robot.potential_energy(x, p)]), q)[0]
        dv_dx = oracles.jacobian(lambda y, q=q: np.array([robot.potential_energy(y, q)]), x)[0]
        np.testing.assert_allclose(terms.joint_gravity, dv_dq, rtol=1e-8,
                                   atol=1e-8 * np.abs(dv_dq).max())
        np.testing.assert_allclose(at_rest.platform_bias, dv_dx, rtol=1e-8,
                                   atol=1e-8 * np.abs(dv_dx).max())
        coupling = np.array(terms.coupling).reshape(2, 2)
        kinetic = (0.5 * q_dot @ np.diag(terms.joint_inertia) @ q_dot + q_dot @ coupling @ x_dot
                   + 0.5 * terms.platform_mass * x_dot @ x_dot)
        assert kinetic == pytest.approx(robot.kinetic_energy(x, x_dot), rel=1e-12)
        # c_x = Σ k_i q̇_i² (−u_i): the derivative of M_xq q̇ at constant q̇ through q(t).
        rate = oracles.derivative(
            lambda s, q=q, q_dot=q_dot: np.array(robot.lagrangian_terms(
                q + s * q_dot, q_dot).coupling).reshape(2, 2).T @ q_dot, 0.0, step=1e-5)
        np.testing.assert_allclose(np.subtract(terms.platform_bias, at_rest.platform_bias),
                                   rate, rtol=1e-7, atol=1e-10)


def _crossing_start(robot):
    """A point 8 mm below the Type 2 locus on the vertical through the base midpoint."""
    mid = 0.5 * (robot.base_joints[0][0] + robot.base_joints[1][0])
    low, high = 0.15, 0.25
    assert np.sign(robot.det_A(np.array([mid, low]))) != np.sign(
        robot.det_A(np.array([mid, high])))
    for _ in range(60):
        middle = 0.5 * (low + high)
        if np.sign(robot.det_A(np.array([mid, middle]))) == np.sign(
                robot.det_A(np.array([mid, low]))):
            low = middle
        else:
            high = middle
    return np.array([mid, low - 0.008])


@pytest.mark.parametrize("velocity", [(0.0, 0.9), (0.2, 1.0), (-0.3, 1.2)])
def test_free_motion_with_gravity_conserves_energy_through_the_locus(velocity):
    """Frictionless, no torque: kinetic + potential energy constant to 1e-9 J over 0.1 s
    (tight integrator), while ``det A`` changes sign on the way."""
    robot = ROBOTS["vertical_frictionless"]
    x0 = _crossing_start(robot)

    def rhs(_, s):
        return np.concatenate([s[2:], robot.forward_dynamics(s[:2], s[2:], (0.0, 0.0))])

    solution = solve_ivp(rhs, (0.0, 0.1), np.concatenate([x0, velocity]), method="DOP853",
                         rtol=1e-13, atol=1e-15, dense_output=True)
    assert solution.success
    times = np.linspace(0.0, 0.1, 201)
    states = solution.sol(times).T
    energy = [robot.kinetic_energy(s[:2], s[2:]) + robot.potential_energy(s[:2])
              for s in states]
    assert np.abs(np.subtract(energy, energy[0])).max() < 1e-9
    signs = np.sign([robot.det_A(s[:2]) for s in states])
    assert signs[0] != signs[-1]
    assert robot.kinetic_energy(x0, velocity) > 0.01 * abs(energy[0])


@pytest.mark.parametrize("name", ["vertical", "asymmetric", "paper"])
def test_inverse_dynamics_inverts_forward_dynamics(name, oracles):
    robot = ROBOTS[name]
    for x, x_dot, tau in _states(robot, 6, 13, oracles):
        x_ddot = robot.forward_dynamics(x, x_dot, tau)
        np.testing.assert_allclose(robot.inverse_dynamics(x, x_dot, x_ddot), tau, rtol=1e-9,
                                   atol=1e-11)


def test_the_paper_robot_is_the_point_mass_model_and_lumping_is_idempotent():
    paper = FiveBar.paper_prototype()
    assert paper.is_point_mass_model and not VERTICAL.is_point_mass_model
    assert paper.lumped_model() == paper
    lumped = VERTICAL.lumped_model()
    assert lumped.is_point_mass_model
    assert lumped.end_effector_mass == pytest.approx(0.5 + 2 * 0.8925)
    assert lumped.gravity == (0.0, 0.0) and lumped.proximal_inertias == VERTICAL.proximal_inertias
    # The general path on the paper's numbers is the short one (same floats to rounding).
    general = replace(paper, distal_masses=(1e-300, 0.0))
    assert not general.is_point_mass_model
    rng = np.random.default_rng(2)
    for x in [np.array([0.0, 0.12]), np.array([-0.03, 0.09]), np.array([0.02, 0.14])]:
        x_dot, tau = rng.normal(0, 0.4, 2), rng.normal(0, 1, 2)
        np.testing.assert_allclose(general.forward_dynamics(x, x_dot, tau),
                                   paper.forward_dynamics(x, x_dot, tau), rtol=1e-13,
                                   atol=1e-13)


def test_vertical_prototype_parameters():
    robot = VERTICAL
    assert robot.base_joints == ((0.0, 0.0), (0.12, 0.0))
    assert robot.proximal_com_inertias == pytest.approx((7.0e-3, 7.0e-3), rel=1e-12)
    assert robot.gravity == (0.0, -9.81) and robot.torque_limit == 2.0
    # Static holding torque is gravity's: τ = inverse dynamics at rest.
    x = np.array([0.06, 0.22])
    tau = robot.inverse_dynamics(x, np.zeros(2), np.zeros(2))
    q = robot.inverse_geometry(x)
    # Virtual work: τ·δq = δV for every admissible δx (δq = J δx).
    grad_v = np.array([(robot.potential_energy(x + e) - robot.potential_energy(x - e)) / 2e-7
                       for e in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
    np.testing.assert_allclose(robot.inverse_geometry_jacobian(x, q).T @ tau, grad_v,
                               rtol=1e-6, atol=1e-6 * np.abs(grad_v).max())


@pytest.mark.parametrize("field, value, message", [
    ("distal_masses", (-0.1, 0.0), "distal_masses must be non-negative"),
    ("distal_inertias", (0.0, -1e-3), "distal_inertias must be non-negative"),
    ("viscous_friction", (-0.01, 0.0), "viscous_friction must be non-negative"),
    ("gravity", (0.0, float("nan")), "gravity must be finite"),
    ("torque_limit", 0.0, "torque_limit must be positive"),
])
def test_bad_dynamic_fields_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        replace(VERTICAL, **{field: value})
