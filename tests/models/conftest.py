"""Shared oracles for the models/ tests: finite-difference stencils, independent loop
closure, workspace samplers. Exposed as fixtures (the tests folders have no __init__.py)."""

import math

import numpy as np
import pytest

from models.mechanisms.five_bar import FiveBar

WORKING_MODES = [(1, -1), (1, 1), (-1, 1), (-1, -1)]


def central_derivative(f, t, order: int = 1, step: float = 1e-4):
    """Fourth-order central finite difference of ``f`` (scalar or array valued) at ``t``."""
    fp2, fp1 = np.asarray(f(t + 2 * step)), np.asarray(f(t + step))
    fm1, fm2 = np.asarray(f(t - step)), np.asarray(f(t - 2 * step))
    if order == 1:
        return (-fp2 + 8.0 * fp1 - 8.0 * fm1 + fm2) / (12.0 * step)
    if order == 2:
        f0 = np.asarray(f(t))
        return (-fp2 + 16.0 * fp1 - 30.0 * f0 + 16.0 * fm1 - fm2) / (12.0 * step**2)
    raise ValueError(order)


def fd_jacobian(f, x, step: float = 1e-6):
    """Jacobian of ``f`` at ``x`` by fourth-order central differences, columns per input."""
    x = np.asarray(x, float)
    columns = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = 1.0
        columns.append(central_derivative(lambda s, e=e: f(x + s * e), 0.0, 1, step))
    return np.column_stack(columns)


def loop_closure(robot: FiveBar, x, q):
    """Independent ``h_i = ½(|x − E_i|² − l2_i²)``, the elbows built from the base joints
    and the proximal angles."""
    h = []
    for arm in (0, 1):
        base = np.asarray(robot.base_joints[arm])
        elbow = base + robot.proximal_lengths[arm] * np.array([np.cos(q[arm]), np.sin(q[arm])])
        r = np.asarray(x, float) - elbow
        h.append(0.5 * (r @ r - robot.distal_lengths[arm] ** 2))
    return np.array(h)


def sample_workspace(robot: FiveBar, count: int, seed: int, *, min_type1: float = 0.2,
                     min_inverse_condition: float = 0.0, max_inverse_condition: float = 1.0):
    """Random reachable points above the base line, clear of Type 1, with ``1/κ(A)`` in
    the requested range."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(2000 * count):
        x = np.array([rng.uniform(-0.17, 0.17), rng.uniform(0.01, 0.18)])
        if not robot.is_reachable(x):
            continue
        q = robot.inverse_geometry(x)
        if robot.type1_proximity(x, q) < min_type1:
            continue
        inverse_condition = robot.type2_measures(x, q).inverse_condition
        if not min_inverse_condition <= inverse_condition <= max_inverse_condition:
            continue
        points.append(x)
        if len(points) == count:
            return points
    raise AssertionError(f"could only sample {len(points)} of {count} configurations")


# ------------------------------------------------------------- tree model oracle
# An independent model of the five-bar for the tests: two serial arms in tree coordinates
# ``θ = (q1, φ1, q2, φ2)`` (``φ_i`` the distal links' absolute angles), each body with its
# own mass, centre of mass and inertia, the loop closed by the cut-joint constraint
# ``tip_1(θ) = tip_2(θ)`` with Lagrange multipliers (a KKT solve). Nothing here uses the
# (q, x) Lagrangian of :mod:`models.mechanisms.five_bar`; only the geometry (inverse
# geometry for the initial configuration) is shared.


def _u(a):
    return np.array([math.cos(a), math.sin(a)])


def _t(a):
    return np.array([-math.sin(a), math.cos(a)])


def tree_state(robot, x, x_dot):
    """``(θ, θ̇)`` of the end-effector state ``(x, ẋ)``."""
    x, x_dot = np.asarray(x, float), np.asarray(x_dot, float)
    q = robot.inverse_geometry(x)
    q_dot = robot.joint_velocity(x, q, x_dot)
    theta, theta_dot = np.zeros(4), np.zeros(4)
    for arm in (0, 1):
        l1 = robot.proximal_lengths[arm]
        elbow = np.asarray(robot.base_joints[arm]) + l1 * _u(q[arm])
        r = x - elbow
        r_dot = x_dot - l1 * q_dot[arm] * _t(q[arm])
        theta[2 * arm], theta[2 * arm + 1] = q[arm], math.atan2(r[1], r[0])
        theta_dot[2 * arm] = q_dot[arm]
        theta_dot[2 * arm + 1] = (r[0] * r_dot[1] - r[1] * r_dot[0]) / float(r @ r)
    return theta, theta_dot


def _bodies(robot, theta, theta_dot):
    """Per body: (mass, rotational inertia about its CoM, CoM Jacobian 2×4, CoM velocity-
    product acceleration J̇θ̇, angle column index)."""
    bodies = []
    for arm in (0, 1):
        iq, ip = 2 * arm, 2 * arm + 1
        q, phi = theta[iq], theta[ip]
        qd, phid = theta_dot[iq], theta_dot[ip]
        l1, l2 = robot.proximal_lengths[arm], robot.distal_lengths[arm]
        m1, d1 = robot.proximal_masses[arm], robot.proximal_com_distances[arm]
        z_c = robot.proximal_inertias[arm] - m1 * d1 * d1
        jac = np.zeros((2, 4))
        jac[:, iq] = d1 * _t(q)
        bodies.append((m1, z_c, jac, -d1 * qd * qd * _u(q), iq))
        m2, d2 = robot.distal_masses[arm], robot.distal_com_distances[arm]
        jac = np.zeros((2, 4))
        jac[:, iq], jac[:, ip] = l1 * _t(q), d2 * _t(phi)
        bodies.append((m2, robot.distal_inertias[arm], jac,
                       -l1 * qd * qd * _u(q) - d2 * phid * phid * _u(phi), ip))
    q, phi, qd, phid = theta[0], theta[1], theta_dot[0], theta_dot[1]
    l1, l2 = robot.proximal_lengths[0], robot.distal_lengths[0]
    jac = np.zeros((2, 4))
    jac[:, 0], jac[:, 1] = l1 * _t(q), l2 * _t(phi)
    tip_bias = -l1 * qd * qd * _u(q) - l2 * phid * phid * _u(phi)
    bodies.append((robot.end_effector_mass, 0.0, jac, tip_bias, None))
    return bodies, jac, tip_bias


def tree_mass_matrix(robot, theta, theta_dot):
    bodies, _, _ = _bodies(robot, theta, theta_dot)
    mass = np.zeros((4, 4))
    for m, inertia, jac, _, angle in bodies:
        mass += m * jac.T @ jac
        if angle is not None:
            mass[angle, angle] += inertia
    return mass


def tree_forward_dynamics(robot, x, x_dot, tau, friction):
    """``ẍ`` from the KKT system ``[M −Gᵀ; G 0][θ̈; λ] = [Q − h; −Ġθ̇]``."""
    theta, theta_dot = tree_state(robot, x, x_dot)
    bodies, tip_jac, tip_bias = _bodies(robot, theta, theta_dot)
    g = np.asarray(robot.gravity, float)
    mass, bias = np.zeros((4, 4)), np.zeros(4)
    for m, inertia, jac, velocity_product, angle in bodies:
        mass += m * jac.T @ jac
        bias += m * jac.T @ (velocity_product - g)
        if angle is not None:
            mass[angle, angle] += inertia
    # Constraint tip_1 − tip_2 = 0.
    constraint = np.zeros((2, 4))
    constraint_bias = np.zeros(2)
    for arm, sign in ((0, 1.0), (1, -1.0)):
        iq, ip = 2 * arm, 2 * arm + 1
        l1, l2 = robot.proximal_lengths[arm], robot.distal_lengths[arm]
        constraint[:, iq] = sign * l1 * _t(theta[iq])
        constraint[:, ip] = sign * l2 * _t(theta[ip])
        constraint_bias += sign * (-l1 * theta_dot[iq] ** 2 * _u(theta[iq])
                                   - l2 * theta_dot[ip] ** 2 * _u(theta[ip]))
    generalized = np.zeros(4)
    generalized[0], generalized[2] = tau[0] - friction[0], tau[1] - friction[1]
    kkt = np.zeros((6, 6))
    kkt[:4, :4], kkt[:4, 4:], kkt[4:, :4] = mass, -constraint.T, constraint
    solution = np.linalg.solve(kkt, np.concatenate([generalized - bias, -constraint_bias]))
    return tip_jac @ solution[:4] + tip_bias


def tree_energy(robot, x, x_dot):
    """Kinetic plus potential energy of the tree at ``(x, ẋ)`` [J]."""
    theta, theta_dot = tree_state(robot, x, x_dot)
    bodies, _, _ = _bodies(robot, theta, theta_dot)
    kinetic = 0.5 * theta_dot @ tree_mass_matrix(robot, theta, theta_dot) @ theta_dot
    g = np.asarray(robot.gravity, float)
    potential = 0.0
    for arm in (0, 1):
        a = np.asarray(robot.base_joints[arm], float)
        q, phi = theta[2 * arm], theta[2 * arm + 1]
        l1 = robot.proximal_lengths[arm]
        potential -= robot.proximal_masses[arm] * g @ (
            a + robot.proximal_com_distances[arm] * _u(q))
        potential -= robot.distal_masses[arm] * g @ (
            a + l1 * _u(q) + robot.distal_com_distances[arm] * _u(phi))
    potential -= robot.end_effector_mass * g @ np.asarray(x, float)
    return kinetic + potential


@pytest.fixture(params=WORKING_MODES, ids=lambda w: f"w={w[0]:+d},{w[1]:+d}")
def any_mode_robot(request) -> FiveBar:
    return FiveBar(working_mode=request.param)


@pytest.fixture
def robot() -> FiveBar:
    return FiveBar.paper_prototype()


@pytest.fixture
def oracles():
    """The helpers above as one namespace."""

    class Oracles:
        derivative = staticmethod(central_derivative)
        jacobian = staticmethod(fd_jacobian)
        loop_closure = staticmethod(loop_closure)
        sample = staticmethod(sample_workspace)
        tree_forward_dynamics = staticmethod(tree_forward_dynamics)
        tree_energy = staticmethod(tree_energy)

    return Oracles
