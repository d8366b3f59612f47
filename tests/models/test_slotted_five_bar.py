"""Oracles for the slotted five-bar (LPJTS) and the generic LPJTS formulas.

Finite differences for every Jacobian and bias; the reduced plant in (θ, ρ) against the
multiplier form on all coordinates and against Euler-Lagrange on a kinetic energy built
independently (AutoDiff of the IGM); energy conservation through ρ = 0; closed forms at the
pivot; the robust law against the generic numpy formulas and against the classical law.
"""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from scipy.integrate import solve_ivp

from models.control.computed_torque import JointGains, outer_loop_acceleration
from models.control.generic import (
    classical_inverse_dynamics,
    classical_passive_computed_torque,
    constrained_forward_dynamics,
    criterion_row_terms,
    lpjts_computed_torque,
    lpjts_measures,
    lpjts_wrench,
    minimum_norm_lpjts_torque,
    passive_active_jacobian,
    projected_lpjts_torque,
)
from models.control.lpjts import SlottedControlLaw, lpjts_torque, planned_lpjts_torque
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.slotted_five_bar import SlottedFiveBar, five_bar_model_terms
from models.planning.lpjts_trajectory import ArchTrajectory, violating_arch

EPSILON = 0.005  # default ε_p = ε_s [m]

# (θ [rad], ρ [m], θ̇ [rad/s], ρ̇ [m/s]): over the pivot, inside the σ = 0 band, in the
# blending band, and away from the singularity, on both sides of the pivot.
STATES = [
    (0.3, 0.0, 2.0, -0.3),
    (-0.7, 0.0, -4.0, 0.2),
    (0.1, 1e-4, 6.5, -0.19),
    (1.0, -3e-3, 1.0, 0.1),
    (-0.4, 7e-3, -2.0, 0.25),
    (0.5, -0.0085, 3.0, -0.05),
    (-1.0, 0.03, 0.5, 0.0),
    (0.9, -0.025, -1.5, 0.3),
]
STATE_IDS = [f"rho={s[1] * 1e3:+.1f}mm" for s in STATES]


def central(f, t, step, order=1):
    """Fourth-order central difference of ``f`` at ``t``."""
    fp2, fp1 = np.asarray(f(t + 2 * step)), np.asarray(f(t + step))
    fm1, fm2 = np.asarray(f(t - step)), np.asarray(f(t - 2 * step))
    if order == 1:
        return (-fp2 + 8 * fp1 - 8 * fm1 + fm2) / (12 * step)
    f0 = np.asarray(f(t))
    return (-fp2 + 16 * fp1 - 30 * f0 + 16 * fm1 - fm2) / (12 * step**2)


def cross(a, b):
    """z component of the planar cross product."""
    return float(a[0] * b[1] - a[1] * b[0])


def jacobian(f, x, step=1e-6):
    x = np.asarray(x, float)
    return np.column_stack([central(lambda h, e=e: f(x + h * e), 0.0, step)
                            for e in np.eye(len(x))])


def relative_error(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


@pytest.fixture(scope="module")
def mechanism():
    return SlottedFiveBar()


@pytest.fixture(scope="module")
def frictionless():
    return SlottedFiveBar(five_bar=FiveBar(coulomb_friction=(0.0, 0.0),
                                           friction_offsets=(0.0, 0.0)))


def path(state, acceleration=(3.0, -0.7)):
    """A smooth passive motion through ``state`` at t = 0: ``s(t) = s0 + v t + ½ a t²``."""
    s0, v = np.array(state[:2]), np.array(state[2:])
    a = np.asarray(acceleration, float)
    return lambda t: s0 + v * t + 0.5 * a * t * t, a


# --------------------------------------------------------------------------- construction
def test_construction_validates_its_parameters():
    with pytest.raises(ValueError, match="out of reach"):
        SlottedFiveBar(pivot=(0.0, 0.5))
    with pytest.raises(ValueError, match="slot_inertia"):
        SlottedFiveBar(slot_inertia=0.0)
    with pytest.raises(ValueError, match="slider_mass"):
        SlottedFiveBar(slider_mass=-1.0)
    with pytest.raises(ValueError, match="pivot"):
        SlottedFiveBar(pivot=(0.0,))
    robot = SlottedFiveBar()
    assert robot.pivot == (0.0, 0.13) and robot.five_bar == FiveBar.paper_prototype()


# --------------------------------------------------------------------------- configuration
@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_configuration_maps_close_both_loops(mechanism, state):
    theta, rho = state[:2]
    full = mechanism.state(state[:2], state[2:])
    offset = full.x - np.array(mechanism.pivot)
    np.testing.assert_allclose(offset, rho * np.array([math.cos(theta), math.sin(theta)]),
                               atol=1e-15)
    fb = mechanism.five_bar
    for arm in (0, 1):  # |x − E_i| = l2_i, with E_i from the definitions
        elbow = np.asarray(fb.base_joints[arm]) + fb.proximal_lengths[arm] * np.array(
            [math.cos(full.q[arm]), math.sin(full.q[arm])])
        assert abs(np.linalg.norm(full.x - elbow) - fb.distal_lengths[arm]) < 1e-13


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_passive_coordinates_invert_the_platform_map(mechanism, state):
    theta, rho = state[:2]
    x = mechanism.platform_point(theta, rho)
    if rho == 0.0:
        assert mechanism.passive_coordinates(x, theta_reference=0.123) == (0.123, 0.0)
        with pytest.raises(ZeroDivisionError):
            mechanism.passive_velocity_from_platform(theta, rho, (0.1, 0.0))
        return
    for reference, expected in ((theta + 0.4, (theta, rho)),
                                (theta + math.pi - 0.3, (theta + math.pi, -rho)),
                                (theta - 2 * math.pi, (theta - 2 * math.pi, rho))):
        np.testing.assert_allclose(mechanism.passive_coordinates(x, reference), expected,
                                   atol=1e-13)
    x_dot = mechanism.platform_velocity(*state)
    np.testing.assert_allclose(mechanism.passive_velocity_from_platform(theta, rho, x_dot),
                               state[2:], rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- Jacobians
@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_Jd_is_the_jacobian_of_the_slot_closure(mechanism, state):
    theta, rho = state[:2]
    Jx, Ja, Jd = mechanism.closure_jacobians(theta, rho)
    fd = jacobian(lambda s: mechanism.platform_point(*s), (theta, rho))
    np.testing.assert_allclose(Jd, fd, atol=1e-10)
    np.testing.assert_array_equal(Jx, np.eye(2))
    np.testing.assert_array_equal(Ja, np.zeros((2, 2)))
    assert np.linalg.det(Jd) == pytest.approx(-rho, abs=1e-15)


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_first_order_closures_by_finite_differences(mechanism, state):
    """Eqs. (1), (2), (22) and ``q̇_a = K q̇_d`` along a motion, ``x(t)`` and ``q_a(t)``
    differentiated numerically through the IGM."""
    s, _ = path(state)
    x_of = lambda t: mechanism.platform_point(*s(t))  # noqa: E731
    q_of = lambda t: mechanism.five_bar.inverse_geometry(x_of(t))  # noqa: E731
    x_dot, q_dot = central(x_of, 0.0, 1e-5), central(q_of, 0.0, 1e-5)
    full = mechanism.state(state[:2], state[2:])
    A, B = mechanism.kinematic_matrices(full.x, full.q)
    Jx, Ja, Jd = mechanism.closure_jacobians(*state[:2])
    Jda = mechanism.active_passive_jacobian(full.x, full.q)
    s_dot = np.array(state[2:])
    scale = 1.0 + np.abs(q_dot).max()
    assert np.abs(A @ x_dot + B @ q_dot).max() < 1e-10
    assert np.abs(Jx @ x_dot - Ja @ q_dot - Jd @ s_dot).max() < 1e-10
    assert np.abs(Jda @ q_dot + Jd @ s_dot).max() < 1e-9 * scale
    np.testing.assert_allclose(mechanism.reduced_jacobian(state[:2]) @ s_dot, q_dot,
                               atol=1e-9 * scale)
    np.testing.assert_allclose(full.x_dot, x_dot, atol=1e-10)
    np.testing.assert_allclose(full.q_dot, q_dot, atol=1e-9 * scale)
    np.testing.assert_allclose(Jda, np.linalg.solve(A, B), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_second_order_closures_by_finite_differences(mechanism, state):
    """Eqs. (26), (27) (the biases ``b`` and ``d``) and ``q̈_a`` along a motion."""
    s, a = path(state)
    x_of = lambda t: mechanism.platform_point(*s(t))  # noqa: E731
    q_of = lambda t: mechanism.five_bar.inverse_geometry(x_of(t))  # noqa: E731
    x_ddot = central(x_of, 0.0, 1e-4, order=2)
    q_ddot = central(q_of, 0.0, 1e-4, order=2)
    full = mechanism.state(state[:2], state[2:])
    A, B = mechanism.kinematic_matrices(full.x, full.q)
    b = mechanism.acceleration_bias(full.x, full.q, full.x_dot, full.q_dot)
    _, _, Jd = mechanism.closure_jacobians(*state[:2])
    d = mechanism.passive_bias(*state)
    scale = 1.0 + np.abs(q_ddot).max()
    assert np.abs(A @ x_ddot + B @ q_ddot + b).max() < 1e-6 * scale
    np.testing.assert_allclose(x_ddot, Jd @ a - d, atol=1e-6)
    np.testing.assert_allclose(mechanism.platform_acceleration(*state, *a), x_ddot, atol=1e-6)
    np.testing.assert_allclose(mechanism.active_acceleration(full, a), q_ddot,
                               atol=1e-6 * scale)


def independent_kinetic_energy(robot: SlottedFiveBar, passive, passive_velocity):
    """``T`` from the bodies, with ``∂x/∂q_d`` and ``∂q_a/∂q_d`` by AutoDiff of the maps
    (no A, B, Jd, K): ``½ q̇ᵀZq̇ + ½ (m + m_s)|ẋ|² + ½ I3 θ̇²``. Returns ``(T, Jq, Jxs, q̇)``."""
    s = InitializeAutoDiff(np.asarray(passive, float)).flatten()
    theta, rho = s
    x = np.array([robot.pivot[0] + rho * theta.cos(), robot.pivot[1] + rho * theta.sin()])
    q = robot.five_bar.inverse_geometry(x)
    Jxs, Jq = ExtractGradient(x), ExtractGradient(q)
    v = np.asarray(passive_velocity, float)
    x_dot, q_dot = Jxs @ v, Jq @ v
    z = np.diag(robot.five_bar.proximal_inertias)
    mass = robot.five_bar.end_effector_mass + robot.slider_mass
    energy = 0.5 * (q_dot @ z @ q_dot + mass * x_dot @ x_dot + robot.slot_inertia * v[0] ** 2)
    return energy, Jq, Jxs, q_dot


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_kinetic_energy_and_mass_matrix_agree_with_the_bodies(mechanism, state):
    energy, Jq, Jxs, _ = independent_kinetic_energy(mechanism, state[:2], state[2:])
    assert mechanism.kinetic_energy(state[:2], state[2:]) == pytest.approx(energy, rel=1e-12)
    M = mechanism.mass_matrix(state[:2])
    v = np.array(state[2:])
    assert 0.5 * v @ M @ v == pytest.approx(energy, rel=1e-12)
    np.testing.assert_allclose(mechanism.reduced_jacobian(state[:2]), Jq, rtol=1e-11,
                               atol=1e-12)
    # M_s ⪰ diag(I3, m_s): the (θ, ρ) plant never loses inertia, ρ = 0 included.
    floor = np.diag([mechanism.slot_inertia, mechanism.slider_mass])
    assert np.linalg.eigvalsh(M - floor).min() > -1e-15


# --------------------------------------------------------------------------- plant
@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
@pytest.mark.parametrize("torque", [(0.0, 0.0), (0.4, -0.3), (-1.2, 0.8)])
def test_reduced_dynamics_equal_the_multiplier_form(mechanism, state, torque):
    """(θ, ρ) plant by projection vs eqs. (6)-(11), (26)-(27) on all six coordinates."""
    s_ddot = mechanism.forward_dynamics(state[:2], state[2:], torque)
    full = mechanism.state(state[:2], state[2:])
    multiplier = constrained_forward_dynamics(mechanism.model_terms(full), torque)
    assert relative_error(s_ddot, multiplier["passive_acceleration"]) < 1e-10
    assert relative_error(mechanism.active_acceleration(full, s_ddot),
                          multiplier["active_acceleration"]) < 1e-10
    assert relative_error(mechanism.platform_acceleration(*state, *s_ddot),
                          multiplier["platform_acceleration"]) < 1e-10


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_reduced_dynamics_equal_euler_lagrange_of_the_energy(mechanism, state):
    """``d/dt ∂T/∂ṡ − ∂T/∂s = Jqᵀ(τ − f)`` with T from :func:`independent_kinetic_energy`
    and its derivatives in ``s`` by finite differences."""
    torque = np.array([0.3, -0.5])
    s, v = np.array(state[:2]), np.array(state[2:])
    energy = lambda p: independent_kinetic_energy(mechanism, p, v)[0]  # noqa: E731

    def momentum(p):
        _, Jq, Jxs, _ = independent_kinetic_energy(mechanism, p, v)
        return mass_of(Jq, Jxs) @ v

    def mass_of(Jq, Jxs):
        z = np.diag(mechanism.five_bar.proximal_inertias)
        mass = mechanism.five_bar.end_effector_mass + mechanism.slider_mass
        return Jq.T @ z @ Jq + mass * Jxs.T @ Jxs + np.diag([mechanism.slot_inertia, 0.0])

    _, Jq, Jxs, q_dot = independent_kinetic_energy(mechanism, s, v)
    generalized = Jq.T @ (torque - mechanism.five_bar.friction_torque(q_dot))
    dT_ds = jacobian(lambda p: np.array([energy(p)]), s, step=1e-5)[0]
    dp_ds = jacobian(momentum, s, step=1e-5)
    expected = np.linalg.solve(mass_of(Jq, Jxs), generalized - dp_ds @ v + dT_ds)
    assert relative_error(mechanism.forward_dynamics(s, v, torque), expected) < 1e-7


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_power_balance(mechanism, state):
    """``dT/dt = (τ − f(q̇_a))·q̇_a`` along the plant's own acceleration."""
    torque = np.array([-0.6, 0.9])
    s, v = np.array(state[:2]), np.array(state[2:])
    a = mechanism.forward_dynamics(s, v, torque)
    power = lambda t: mechanism.kinetic_energy(s + v * t + 0.5 * a * t * t,  # noqa: E731
                                               v + a * t)
    q_dot = mechanism.state(s, v).q_dot
    expected = (torque - mechanism.five_bar.friction_torque(q_dot)) @ q_dot
    assert central(power, 0.0, 1e-6) == pytest.approx(expected, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("state", [s for s in STATES if s[1] == 0.0])
def test_slot_spins_freely_over_the_pivot(mechanism, state):
    """Closed form at ρ = 0: the pin force has no moment about A3, so θ̈ = 0 whatever the
    torques and velocities (the slot's angular momentum I3 θ̇ is stationary)."""
    for torque in ((0.0, 0.0), (2.0, -1.0), (-0.5, -3.0)):
        theta_ddot, _ = mechanism.forward_dynamics(state[:2], state[2:], torque)
        assert abs(theta_ddot) < 1e-12


@pytest.mark.parametrize("initial", [(0.3, 0.02, 2.0, -0.3), (-0.8, -0.015, -3.0, 0.25),
                                     (1.2, 0.004, 0.0, -0.12)])
def test_free_frictionless_motion_conserves_energy_through_the_pivot(frictionless, initial):
    rhs = lambda t, y: [y[2], y[3], *frictionless.forward_dynamics(  # noqa: E731
        y[:2], y[2:], (0.0, 0.0))]
    solution = solve_ivp(rhs, (0.0, 0.25), initial, method="DOP853", rtol=1e-12,
                         atol=1e-14)
    assert solution.status == 0
    rho = solution.y[1]
    assert np.count_nonzero(np.diff(np.sign(rho)) != 0) >= 1, "the motion must cross ρ = 0"
    energy = np.array([frictionless.kinetic_energy(y[:2], y[2:]) for y in solution.y.T])
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-10


def test_five_bar_is_an_instance_of_the_generic_form():
    """The five-bar alone through the generic multiplier form and eq. (12) reproduces
    :meth:`FiveBar.forward_dynamics` and :meth:`FiveBar.inverse_dynamics`."""
    five_bar = FiveBar.paper_prototype()
    rng = np.random.default_rng(4)
    for x in ((0.0, 0.13), (0.03, 0.1), (-0.04, 0.15)):
        x = np.asarray(x)
        x_dot, x_ddot, torque = rng.normal(size=2) * 0.3, rng.normal(size=2), rng.normal(size=2)
        q = five_bar.inverse_geometry(x)
        q_dot = five_bar.joint_velocity(x, q, x_dot)
        terms = five_bar_model_terms(five_bar, x, q, x_dot, q_dot)
        forward = constrained_forward_dynamics(terms, torque)
        assert relative_error(forward["platform_acceleration"],
                              five_bar.forward_dynamics(x, x_dot, torque)) < 1e-10
        q_ddot = five_bar.joint_acceleration(x, q, x_dot, q_dot, x_ddot)
        tau_a, _, w_x = terms.lagrangian_terms(x_ddot, q_ddot)
        assert relative_error(classical_inverse_dynamics(terms.A, terms.B, tau_a, w_x),
                              five_bar.inverse_dynamics(x, x_dot, x_ddot)) < 1e-12


# --------------------------------------------------------------------------- LPJTS measures
@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
def test_lpjts_measures_closed_form_equals_the_svd(mechanism, state):
    theta, rho = state[:2]
    closed = mechanism.lpjts_measures(theta, rho)
    full = mechanism.state(state[:2], state[2:])
    _, _, Jd = mechanism.closure_jacobians(theta, rho)
    generic = lpjts_measures(Jd, np.linalg.solve(*mechanism.kinematic_matrices(full.x, full.q)))
    assert closed.inverse_condition == pytest.approx(abs(rho), abs=1e-15)
    assert generic.inverse_condition == pytest.approx(abs(rho), abs=1e-14)
    assert abs(closed.kernel_direction @ generic.kernel_direction) == pytest.approx(1.0)
    assert abs(closed.left_kernel_direction @ generic.left_kernel_direction) == pytest.approx(1.0)
    np.testing.assert_allclose(closed.kernel_direction, (1.0, 0.0))
    assert closed.actuation_coupling == pytest.approx(generic.actuation_coupling, rel=1e-12)
    assert closed.kind == generic.kind == "fold"


@pytest.mark.parametrize("theta", [-1.0, 0.0, 0.6])
def test_the_pivot_is_a_fold(mechanism, theta):
    """At ρ = 0: ``J_daᵀ u_n ≠ 0``, the platform may only move along the slot, and the
    active velocities are overconstrained by ``u_nᵀ J_da q̇_a = 0``."""
    measures = mechanism.lpjts_measures(theta, 0.0)
    assert measures.kind == "fold" and measures.actuation_coupling > 0.1
    u = np.array([math.cos(theta), math.sin(theta)])
    x = mechanism.platform_point(theta, 0.0)
    q = mechanism.five_bar.inverse_geometry(x)
    Jda = mechanism.active_passive_jacobian(x, q)
    for passive_velocity in ((1.0, 0.0), (-3.0, 0.2), (0.5, -0.1)):
        full = mechanism.state((theta, 0.0), passive_velocity)
        assert abs(cross(full.x_dot, u)) < 1e-15  # ẋ ∥ u(θ)
        assert abs(measures.left_kernel_direction @ Jda @ full.q_dot) < 1e-13
    # The kernel motion: slot spinning, actuators and platform at rest.
    spinning = mechanism.state((theta, 0.0), measures.kernel_direction)
    assert np.abs(spinning.x_dot).max() == 0.0 and np.abs(spinning.q_dot).max() < 1e-15


def synthetic_passive_system(kind: str, s: float, seed: int = 7):
    """A 2-dof robot with three passive joints: ``Jd = R1 diag(s, 1, 2) R2ᵀ`` loses rank at
    ``s = 0`` with ``u_n = R1[:, 0]``. Fold: generic ``J_da``; bifurcation: ``J_daᵀ u_n = 0``.
    """
    rng = np.random.default_rng(seed)
    R1, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R2, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Jd = R1 @ np.diag([s, 1.0, 2.0]) @ R2.T
    A = np.eye(2) + 0.3 * rng.normal(size=(2, 2))
    B = np.diag([0.8, -1.1])
    Jx = rng.normal(size=(3, 2))
    Jda = rng.normal(size=(3, 2))
    if kind == "bifurcation":
        u_n = R1[:, 0]
        Jda = Jda - np.outer(u_n, u_n @ Jda)
    Ja = Jda - Jx @ np.linalg.solve(A, B)
    return A, B, Jx, Ja, Jd, rng


@pytest.mark.parametrize("kind", ["fold", "bifurcation"])
def test_classification_predicts_the_torque_degeneracy(kind):
    """The classifier's verdict at ``s = 0`` against eq. (12) with a passive effort
    violating the criterion: a fold's torque grows as ``1/s``, a bifurcation's stays
    bounded."""
    A, B, Jx, Ja, Jd0, _ = synthetic_passive_system(kind, 0.0)
    assert passive_active_jacobian(A, B, Jx, Ja).shape == (3, 2)
    assert lpjts_measures(Jd0, passive_active_jacobian(A, B, Jx, Ja)).kind == kind
    magnitudes = []
    for s in (1e-3, 1e-6):
        A, B, Jx, Ja, Jd, _ = synthetic_passive_system(kind, s)
        tau_d = np.array([0.3, -0.2, 0.5])  # q̇_dsᵀ τ_d ≠ 0
        torque = classical_inverse_dynamics(A, B, np.array([0.1, 0.2]), np.array([0.4, -0.3]),
                                            Jx=Jx, Ja=Ja, Jd=Jd, tau_d=tau_d)
        magnitudes.append(np.linalg.norm(torque))
    growth = magnitudes[1] / magnitudes[0]
    if kind == "fold":
        assert growth == pytest.approx(1e3, rel=1e-2)
    else:
        assert growth == pytest.approx(1.0, abs=1e-3)


def test_square_only_formulas_refuse_non_square_Jda():
    A, B, Jx, Ja, Jd, _ = synthetic_passive_system("fold", 0.5)
    Jda = passive_active_jacobian(A, B, Jx, Ja)
    with pytest.raises(ValueError, match="n_d = n_dof"):
        projected_lpjts_torque(Jd, Jda, np.ones(3), 1.0)
    with pytest.raises(ValueError, match="n_d = n_dof"):
        criterion_row_terms(np.ones((3, 5)), np.ones(3), Jda, Jd, np.ones(3))


# --------------------------------------------------------------------------- laws
def random_command(seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=2) * 20.0, rng.normal(size=2) * 2.0


@pytest.mark.parametrize("state", [s for s in STATES if abs(s[1]) > 2 * EPSILON],
                         ids=[i for s, i in zip(STATES, STATE_IDS, strict=True)
                              if abs(s[1]) > 2 * EPSILON])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_robust_law_equals_the_classical_model_away_from_the_pivot(mechanism, state, seed):
    u, q_dot_desired = random_command(seed)
    full = mechanism.state(state[:2], state[2:])
    robust = lpjts_torque(mechanism, kind="robust", state=full, u=u,
                                       q_dot_desired=q_dot_desired)
    classical = lpjts_torque(mechanism, kind="classical", state=full, u=u,
                                          q_dot_desired=q_dot_desired)
    assert robust.sigma_p == robust.sigma_s == 1.0
    assert relative_error(robust.torque, classical.torque) < 1e-12
    # Against eq. (12) written generically (A⁻¹, Jd⁻¹ by numpy).
    generic = classical_passive_computed_torque(
        mechanism.model_terms(full, friction_velocity=q_dot_desired), u)
    assert relative_error(classical.torque, generic["torque"]) < 1e-12
    assert relative_error(classical.passive_acceleration, generic["passive_acceleration"]) < 1e-12


def test_projected_and_minimum_norm_solutions_agree_off_the_singularity(mechanism):
    """With ``Jd`` regular, eq. (24), the projected solve (σ_s = 1) and ``J_p⁻ᵀ w_p`` agree."""
    full = mechanism.state((0.4, 0.02), (1.0, -0.1))
    terms = mechanism.model_terms(full)
    Jda = passive_active_jacobian(terms.A, terms.B, terms.Jx, terms.Ja)
    w_p = np.array([0.02, -0.7])
    direct = np.linalg.solve(np.linalg.solve(Jda, terms.Jd).T, w_p)
    assert relative_error(projected_lpjts_torque(terms.Jd, Jda, w_p, 1.0), direct) < 1e-12
    assert relative_error(minimum_norm_lpjts_torque(terms.Jd, Jda, w_p), direct) < 1e-12


@pytest.mark.parametrize("state", STATES, ids=STATE_IDS)
@pytest.mark.parametrize("seed", [0, 3])
def test_fast_law_equals_the_generic_formulas(mechanism, state, seed):
    """Closed form vs eqs. (29), (40)-(42), (9)-(11), (23), projection — numpy, SVD, pinv."""
    u, q_dot_desired = random_command(seed)
    full = mechanism.state(state[:2], state[2:])
    fast = lpjts_torque(mechanism, kind="robust", state=full, u=u,
                                     q_dot_desired=q_dot_desired)
    generic = lpjts_computed_torque(mechanism.model_terms(full, friction_velocity=q_dot_desired),
                                    u, epsilon_p=EPSILON, epsilon_s=EPSILON)
    assert fast.sigma_p == pytest.approx(generic["sigma_p"], abs=1e-12)
    assert fast.sigma_s == pytest.approx(generic["sigma_s"], abs=1e-12)
    assert fast.inverse_condition == pytest.approx(generic["inverse_condition"], abs=1e-15)
    assert relative_error(fast.torque, generic["torque"]) < 1e-12
    assert relative_error(fast.passive_acceleration, generic["passive_acceleration"]) < 1e-12
    assert relative_error(fast.passive_wrench, generic["wrench"]) < 1e-12


@pytest.mark.parametrize("rho", [0.0, 0.002, 0.006, 0.0075, 0.01, 0.02])
def test_blending_functions_on_the_slider_offset(mechanism, rho):
    """σ = 1 above 2ε, ``|ρ|/ε − 1`` between, 0 below ε (eqs. 39/52 on 1/κ(Jd) = |ρ|)."""
    full = mechanism.state((0.2, -rho), (1.0, 0.1))
    law = lpjts_torque(mechanism, kind="robust", state=full, u=(1.0, 1.0),
                                    q_dot_desired=(0.0, 0.0))
    expected = min(1.0, max(0.0, rho / EPSILON - 1.0))
    assert law.sigma_p == pytest.approx(expected) and law.sigma_s == pytest.approx(expected)
    assert law.dropped_wrench == pytest.approx((1.0 - expected) * law.passive_wrench[0])


@pytest.mark.parametrize("edge", [EPSILON, 2 * EPSILON])
def test_robust_torque_is_continuous_across_the_band_edges(mechanism, edge):
    torques = []
    for rho in (edge * (1 - 1e-9), edge * (1 + 1e-9)):
        full = mechanism.state((0.4, rho), (2.0, -0.2))
        torques.append(lpjts_torque(mechanism, kind="robust", state=full, u=(5.0, -3.0),
                                                 q_dot_desired=(0.1, 0.1)).torque)
    assert np.abs(torques[0] - torques[1]).max() < 1e-6


@pytest.mark.parametrize("state", [s for s in STATES if s[1] != 0.0],
                         ids=[i for s, i in zip(STATES, STATE_IDS, strict=True) if s[1] != 0.0])
def test_classical_law_inverts_the_plant(mechanism, state):
    """Inverse dynamics (12) then the (θ, ρ) plant: the actuators get ``q̈_a = u``."""
    u, _ = random_command(5)
    full = mechanism.state(state[:2], state[2:])
    law = lpjts_torque(mechanism, kind="classical", state=full, u=u, q_dot_desired=full.q_dot)
    s_ddot = mechanism.forward_dynamics(state[:2], state[2:], law.torque)
    assert relative_error(mechanism.active_acceleration(full, s_ddot), u) < 1e-8
    np.testing.assert_allclose(s_ddot, law.passive_acceleration, rtol=1e-8, atol=1e-8)


def test_classical_law_refuses_the_pivot(mechanism):
    full = mechanism.state((0.2, 0.0), (1.0, 0.1))
    with pytest.raises(ZeroDivisionError, match="ρ = 0"):
        lpjts_torque(mechanism, kind="classical", state=full, u=(0.0, 0.0),
                                  q_dot_desired=(0.0, 0.0))
    with pytest.raises(ValueError, match="unknown"):
        lpjts_torque(mechanism, kind="pd", state=full, u=(0.0, 0.0), q_dot_desired=(0.0, 0.0))


@pytest.fixture(scope="module")
def arches(mechanism):
    return {"respecting": ArchTrajectory(mechanism), "violating": violating_arch(mechanism)}


def test_robust_law_over_the_pivot_reproduces_the_planned_motion(mechanism, arches):
    """At t_s on the criterion-respecting arch, the robust torque (σ_p = σ_s = 0) drives the
    plant at exactly the planned accelerations: the dropped wrench is an overconstraint."""
    arch = arches["respecting"]
    reference = arch.reference(arch.crossing_time)
    full = mechanism.state(reference.passive, reference.passive_velocity)
    assert full.rho == 0.0
    law = lpjts_torque(mechanism, kind="robust", state=full, u=reference.q_ddot,
                                    q_dot_desired=full.q_dot)
    assert law.sigma_p == law.sigma_s == 0.0
    s_ddot = mechanism.forward_dynamics(reference.passive, reference.passive_velocity,
                                        law.torque)
    np.testing.assert_allclose(s_ddot, reference.passive_acceleration, atol=1e-10)
    assert relative_error(mechanism.active_acceleration(full, s_ddot), reference.q_ddot) < 1e-10


def test_classical_limit_and_robust_torque_differ_by_an_overconstraint(mechanism, arches):
    """On the respecting arch the classical torque has a finite limit at t_s; it differs
    from the robust one, and from the minimum-norm solution (24), by an element of
    ``ker J_pᵀ = span(J_daᵀ u_n)``."""
    arch = arches["respecting"]
    ts = arch.crossing_time
    limit = 0.5 * sum(planned_lpjts_torque(mechanism, *arch.passive(ts + h)).torque
                      for h in (-1e-6, 1e-6))
    robust = planned_lpjts_torque(mechanism, *arch.passive(ts), kind="robust").torque
    full = arch.state(ts)
    measures = mechanism.lpjts_measures(full.theta, full.rho, full.x, full.q)
    overconstraint = measures.torque_coupling / np.linalg.norm(measures.torque_coupling)
    difference = limit - robust
    assert np.linalg.norm(difference) > 1e-3  # the two choices really differ
    assert abs(cross(difference, overconstraint)) < 1e-6 * np.linalg.norm(difference)
    terms = mechanism.model_terms(full)
    Jda = passive_active_jacobian(terms.A, terms.B, terms.Jx, terms.Ja)
    reference = arch.reference(ts)
    generic = lpjts_computed_torque(terms, reference.q_ddot, epsilon_p=EPSILON,
                                    epsilon_s=EPSILON)
    tau_a, tau_d, w_x = terms.lagrangian_terms(generic["platform_acceleration"],
                                               reference.q_ddot, generic["passive_acceleration"])
    minimum_norm = minimum_norm_lpjts_torque(terms.Jd, Jda,
                                             lpjts_wrench(terms.A, terms.B, terms.Jd, Jda,
                                                          tau_a, tau_d, w_x))
    assert abs(cross(minimum_norm - robust, overconstraint)) < 1e-9


def test_classical_law_diverges_as_inverse_time_on_the_violating_arch(mechanism, arches):
    """Closed form: ``(t − t_s) τ → −B A⁻ᵀ u⊥ I3 α / v_s`` on a violating arch; bounded on
    the respecting one; the robust law stays bounded on both."""
    arch = arches["violating"]
    ts = arch.crossing_time
    theta_s, _, alpha, v_s, _ = arch.report.crossing_state
    full = arch.state(ts)
    A, B = mechanism.kinematic_matrices(full.x, full.q)
    u_perp = np.array([-math.sin(theta_s), math.cos(theta_s)])
    predicted = -B @ np.linalg.solve(A.T, u_perp) * mechanism.slot_inertia * alpha / v_s
    for h in (-1e-6, 1e-6):
        torque = planned_lpjts_torque(mechanism, *arch.passive(ts + h)).torque
        np.testing.assert_allclose(h * torque, predicted, rtol=1e-3)
    respecting = arches["respecting"]
    near = [planned_lpjts_torque(mechanism, *respecting.passive(ts + h)).torque
            for h in (-1e-3, -1e-6, 1e-6, 1e-3)]
    assert max(np.abs(t).max() for t in near) < 2.0
    for trajectory in arches.values():
        robust = [planned_lpjts_torque(mechanism, *trajectory.passive(t), kind="robust").torque
                  for t in np.linspace(ts - 0.02, ts + 0.02, 81)]
        assert max(np.abs(t).max() for t in robust) < 2.0


def test_control_law_is_the_outer_loop_then_the_selected_law(mechanism, arches):
    arch = arches["respecting"]
    t = arch.crossing_time + 0.01
    reference = arch.reference(t)
    full = mechanism.state(reference.passive + (0.01, 0.001), reference.passive_velocity)
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    law = SlottedControlLaw(model=mechanism, gains=gains)
    result = law.torque(state=full, q_d=reference.q, q_dot_d=reference.q_dot,
                        q_ddot_d=reference.q_ddot)
    u = outer_loop_acceleration(full.q, full.q_dot, reference.q, reference.q_dot,
                                reference.q_ddot, gains)
    expected = lpjts_torque(mechanism, kind="robust", state=full, u=u,
                                         q_dot_desired=reference.q_dot)
    np.testing.assert_array_equal(result.torque, expected.torque)
    with pytest.raises(ValueError, match="epsilon_p"):
        SlottedControlLaw(model=mechanism, epsilon_p=0.6)
    with pytest.raises(ValueError, match="kind"):
        SlottedControlLaw(model=mechanism, kind="pd")


# --------------------------------------------------------------------------- AutoDiffXd
@pytest.mark.parametrize("state", [STATES[0], STATES[3], STATES[4], STATES[6]],
                         ids=[STATE_IDS[0], STATE_IDS[3], STATE_IDS[4], STATE_IDS[6]])
def test_plant_and_law_run_on_autodiff(mechanism, state):
    """Values equal the float path; gradients equal central differences."""
    y = np.array([*state, 0.2, -0.4])

    def plant(v):
        return mechanism.forward_dynamics(v[:2], v[2:4], v[4:])

    def law(v):
        full = mechanism.state(v[:2], v[2:4])
        return lpjts_torque(mechanism, kind="robust", state=full, u=20.0 * v[4:],
                                         q_dot_desired=full.q_dot).torque

    for function in (plant, law):
        output = function(InitializeAutoDiff(y).flatten())
        np.testing.assert_allclose(ExtractValue(output).ravel(), function(y), rtol=1e-14)
        gradient = ExtractGradient(output)
        numeric = jacobian(function, y, step=1e-7)
        assert np.abs(gradient - numeric).max() < 1e-6 * (1.0 + np.abs(gradient).max())
