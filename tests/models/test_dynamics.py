"""Dynamics of models.mechanisms.five_bar: the end-effector-coordinate plant against an independent
Lagrange-multiplier route, energy conservation through the Type 2 locus, and the classical
inverse dynamics played open loop."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.control.generic import classical_inverse_dynamics
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import CrossingTrajectory, Leg, paper_legs

FRICTIONLESS = dict(coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0))


def kkt_acceleration(robot: FiveBar, x, x_dot, tau):
    """ẍ from the constrained Lagrangian in (q, x): diag(Z, m I) p̈ = (τ − f, 0) + Cᵀλ,
    C p̈ + b = 0 with C = [B A], solved as one KKT system with numpy.linalg."""
    q = robot.inverse_geometry(x)
    A, B = robot.kinematic_matrices(x, q)
    q_dot = np.linalg.solve(B, -A @ np.asarray(x_dot, float))
    v = robot.friction_smoothing_velocity
    friction = (np.asarray(robot.coulomb_friction) * np.tanh(q_dot / v)
                + np.asarray(robot.friction_offsets))
    b = robot.acceleration_bias(x, q, x_dot, q_dot)
    M = np.diag([*robot.proximal_inertias, robot.end_effector_mass, robot.end_effector_mass])
    C = np.hstack([B, A])
    kkt = np.block([[M, -C.T], [C, np.zeros((2, 2))]])
    rhs = np.concatenate([np.asarray(tau, float) - friction, [0.0, 0.0], -b])
    solution = np.linalg.solve(kkt, rhs)
    return solution[2:4], solution[0:2]


def _locus_point(robot):
    return CrossingTrajectory(robot, paper_legs()).project_on_locus((-0.048, 0.067))


@pytest.mark.parametrize("model", [dict(), FRICTIONLESS,
                                   dict(base_joints=((-0.05, 0.01), (0.07, 0.0)),
                                        proximal_lengths=(0.1, 0.08),
                                        distal_lengths=(0.09, 0.1),
                                        working_mode=(-1, 1), coulomb_friction=(0.2, 0.3),
                                        friction_offsets=(0.05, -0.03),
                                        friction_smoothing_velocity=0.2)],
                         ids=["paper", "frictionless", "asymmetric"])
def test_forward_dynamics_agrees_with_the_kkt_route(model, oracles):
    robot = FiveBar(**model)
    rng = np.random.default_rng(11)
    points = oracles.sample(robot, 20, seed=11, min_type1=0.05)
    points += oracles.sample(robot, 10, seed=12, min_type1=0.05, max_inverse_condition=0.02)
    for x in points:
        x_dot, tau = rng.normal(0, 0.3, 2), rng.normal(0, 1.0, 2)
        x_ddot = robot.forward_dynamics(x, x_dot, tau)
        expected, q_ddot = kkt_acceleration(robot, x, x_dot, tau)
        np.testing.assert_allclose(x_ddot, expected, rtol=1e-10,
                                   atol=1e-10 * np.abs(expected).max())
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        np.testing.assert_allclose(robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot), q_ddot,
                                   rtol=1e-9, atol=1e-9 * np.abs(q_ddot).max())


def test_forward_dynamics_is_regular_on_the_type2_locus(robot):
    x = _locus_point(robot)
    assert robot.type2_measures(x, robot.inverse_geometry(x)).inverse_condition < 1e-12
    for x_dot, tau in [((0.0, 0.0), (0.0, 0.0)), ((0.1, -0.3), (0.5, -0.2))]:
        expected, _ = kkt_acceleration(robot, x, x_dot, tau)
        np.testing.assert_allclose(robot.forward_dynamics(x, x_dot, tau), expected,
                                   rtol=1e-10, atol=1e-12)


def test_forward_dynamics_refuses_the_workspace_boundary(robot):
    with pytest.raises(ValueError, match="out of reach"):
        robot.forward_dynamics((0.121, 0.0), (0.0, 0.0), (0.0, 0.0))


def test_mass_matrix_and_kinetic_energy_match_the_joint_space_sum(any_mode_robot, oracles):
    robot = any_mode_robot
    rng = np.random.default_rng(13)
    for x in oracles.sample(robot, 15, seed=13):
        x_dot = rng.normal(0, 0.5, 2)
        q_dot = robot.joint_velocity(x, robot.inverse_geometry(x), x_dot)
        energy = 0.5 * robot.end_effector_mass * x_dot @ x_dot + 0.5 * np.dot(
            robot.proximal_inertias, q_dot**2)
        np.testing.assert_allclose(robot.kinetic_energy(x, x_dot), energy, rtol=1e-12)
        M = robot.mass_matrix(x)
        np.testing.assert_allclose(M, M.T, rtol=1e-15)
        assert np.linalg.eigvalsh(M).min() >= robot.end_effector_mass * (1 - 1e-12)


def test_passive_motion_through_the_type2_locus_conserves_kinetic_energy():
    robot = FiveBar(**FRICTIONLESS)
    s = _locus_point(robot)
    gradient = np.array([(robot.det_A(s + e) - robot.det_A(s - e)) / 2e-7
                         for e in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
    normal = gradient / np.linalg.norm(gradient)
    x0, v0 = s - 0.004 * normal, 0.1 * normal + 0.03 * np.array([-normal[1], normal[0]])

    def rhs(_, state):
        return np.concatenate([state[2:], robot.forward_dynamics(state[:2], state[2:], (0, 0))])

    solution = solve_ivp(rhs, (0.0, 0.1), np.concatenate([x0, v0]), method="DOP853",
                         rtol=1e-12, atol=1e-14, dense_output=False,
                         t_eval=np.linspace(0.0, 0.1, 201))
    assert solution.success
    dets = [robot.det_A(state[:2]) for state in solution.y.T]
    assert np.sign(dets[0]) != np.sign(dets[-1])  # went through the locus
    energy = np.array([robot.kinetic_energy(state[:2], state[2:]) for state in solution.y.T])
    assert np.abs(energy / energy[0] - 1.0).max() < 1e-9
    # The motion is not trivial: the inertia seen by the platform changes along the way.
    speeds = np.linalg.norm(solution.y[2:], axis=0)
    assert speeds.max() / speeds.min() > 1.03


@pytest.mark.parametrize("start, end, duration", [
    ((0.0, 0.15), (0.04, 0.12), 0.5),
    ((0.02, 0.13), (-0.03, 0.14), 0.4),
    ((0.0, 0.02), (0.03, 0.035), 0.3),  # below the locus, the other assembly mode
])
def test_classical_inverse_dynamics_played_open_loop_reproduces_the_plan(start, end, duration):
    robot = FiveBar.paper_prototype()
    plan = CrossingTrajectory(robot, [Leg(start=start, end=end, duration=duration)])
    assert plan.sign_change_times == []

    def rhs(t, state):
        tau = robot.inverse_dynamics(*plan.cartesian(t), smoothing_velocity=None)
        return np.concatenate([state[2:], robot.forward_dynamics(state[:2], state[2:], tau)])

    times = np.linspace(0.0, duration, 101)
    solution = solve_ivp(rhs, (0.0, duration), np.concatenate([start, (0.0, 0.0)]),
                         method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times)
    assert solution.success
    planned = np.array([np.concatenate(plan.cartesian(t)[:2]) for t in times])
    travel = np.linalg.norm(np.subtract(end, start))
    assert np.abs(solution.y[:2].T - planned[:, :2]).max() < 1e-8 * travel
    assert np.abs(solution.y[2:].T - planned[:, 2:]).max() < 1e-7 * travel / duration


def test_inverse_dynamics_inverts_forward_dynamics(oracles):
    robot = FiveBar.paper_prototype()
    rng = np.random.default_rng(14)
    for x in oracles.sample(robot, 20, seed=14, min_type1=0.05, min_inverse_condition=0.05):
        x_dot, x_ddot = rng.normal(0, 0.3, 2), rng.normal(0, 3.0, 2)
        tau = robot.inverse_dynamics(x, x_dot, x_ddot)
        np.testing.assert_allclose(robot.forward_dynamics(x, x_dot, tau), x_ddot, rtol=1e-10,
                                   atol=1e-10 * np.abs(x_ddot).max())


def test_inverse_dynamics_with_exact_sign_matches_the_generic_eq12(oracles):
    robot = FiveBar.paper_prototype()
    rng = np.random.default_rng(15)
    for x in oracles.sample(robot, 10, seed=15, min_inverse_condition=0.05):
        x_dot, x_ddot = rng.normal(0, 0.3, 2), rng.normal(0, 3.0, 2)
        q = robot.inverse_geometry(x)
        A, B = robot.kinematic_matrices(x, q)
        q_dot = robot.joint_velocity(x, q, x_dot)
        q_ddot = robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot)
        friction = (np.asarray(robot.coulomb_friction) * np.sign(q_dot)
                    + np.asarray(robot.friction_offsets))
        tau_a = np.asarray(robot.proximal_inertias) * q_ddot + friction
        expected = classical_inverse_dynamics(A, B, tau_a, robot.end_effector_mass * x_ddot)
        np.testing.assert_allclose(robot.inverse_dynamics(x, x_dot, x_ddot,
                                                          smoothing_velocity=0.0),
                                   expected, rtol=1e-10)


@pytest.mark.parametrize("q_dot, smoothing, expected", [
    ((0.0, 0.0), None, (0.0855, 0.0)),
    ((0.0, 0.0), 0.0, (0.0855, 0.0)),
    ((1.0, -1.0), 0.0, (0.345 + 0.0855, -0.430)),
    ((-1e-9, 1e-9), 0.0, (-0.345 + 0.0855, 0.430)),
    ((0.05, -0.1), None, (0.345 * np.tanh(1.0) + 0.0855, -0.430 * np.tanh(2.0))),
    ((0.05, -0.1), 0.1, (0.345 * np.tanh(0.5) + 0.0855, -0.430 * np.tanh(1.0))),
])
def test_friction_torque_closed_form(robot, q_dot, smoothing, expected):
    np.testing.assert_allclose(robot.friction_torque(q_dot, smoothing), expected, rtol=1e-15)
    np.testing.assert_allclose(robot.friction_terms(q_dot, smoothing), expected, rtol=1e-15)


@pytest.mark.parametrize("smoothing", [None, 0.0, 0.3])
def test_friction_offsets_of_both_joints(smoothing):
    robot = FiveBar(coulomb_friction=(0.2, 0.3), friction_offsets=(0.05, -0.03),
                    friction_smoothing_velocity=0.1)
    q_dot = np.array([0.04, -0.2])
    v = 0.1 if smoothing is None else smoothing
    sign = np.sign(q_dot) if v == 0.0 else np.tanh(q_dot / v)
    np.testing.assert_allclose(robot.friction_torque(q_dot, smoothing),
                               np.array([0.2, 0.3]) * sign + (0.05, -0.03), rtol=1e-15)
