"""The computed-torque laws with the full (q, x) model: the closed forms against the
generic numpy route of models.control.generic (tree with the loop cut at the platform),
and their reduction to the paper's point-mass law."""

from dataclasses import replace

import numpy as np
import pytest

from models.control.computed_torque import five_bar_torque
from models.control.generic import coupled_type2_computed_torque, type2_computed_torque
from models.mechanisms.five_bar import FiveBar

VERTICAL = FiveBar.vertical_prototype()
GENERAL = {
    "vertical": VERTICAL,
    "asymmetric": FiveBar(base_joints=((-0.01, 0.005), (0.13, -0.01)),
                          proximal_lengths=(0.19, 0.21), distal_lengths=(0.16, 0.14),
                          proximal_inertias=(0.021, 0.019), end_effector_mass=0.3,
                          coulomb_friction=(0.05, 0.02), friction_offsets=(0.01, -0.02),
                          proximal_masses=(1.1, 1.3), proximal_com_distances=(0.1, 0.12),
                          distal_masses=(0.7, 0.9), distal_com_distances=(0.05, 0.09),
                          distal_inertias=(1.5e-3, 2.8e-3), gravity=(1.2, -9.7),
                          viscous_friction=(0.01, 0.03)),
}
PAPER_LIKE = {
    "paper": FiveBar.paper_prototype(),
    "paper_other_mode": FiveBar(working_mode=(-1, 1)),
    "paper_asymmetric": FiveBar(base_joints=((-0.05, 0.01), (0.07, 0.0)),
                                proximal_lengths=(0.1, 0.08), distal_lengths=(0.09, 0.1),
                                proximal_inertias=(0.02, 0.01), end_effector_mass=0.3),
}


def _state(robot, x, rng):
    q = robot.inverse_geometry(x)
    x_dot = rng.normal(0, 0.3, 2)
    q_dot = robot.joint_velocity(x, q, x_dot)
    return dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=rng.normal(0, 5.0, 2),
                q_dot_d=q_dot + rng.normal(0, 0.1, 2))


def _points(robot, oracles, epsilon):
    points = []
    for k, (low, high) in enumerate([(0.0, epsilon), (epsilon, 2 * epsilon),
                                     (2 * epsilon, 1.0)]):
        points += oracles.sample(robot, 6, seed=40 + k, min_type1=0.05,
                                 min_inverse_condition=low, max_inverse_condition=high)
    points += [x for line in robot.type2_locus(samples=300) for x in line[::15]
               if robot.type1_proximity(x) > 0.05][:5]
    return points


def _generic(robot, state, epsilon, epsilon_s):
    x, q, x_dot, q_dot = state["x"], state["q"], state["x_dot"], state["q_dot"]
    A, B = robot.kinematic_matrices(x, q)
    terms = robot.lagrangian_terms(q, q_dot)
    friction = robot.friction_torque(state["q_dot_d"])
    return coupled_type2_computed_torque(
        A=A, B=B, b=robot.acceleration_bias(x, q, x_dot, q_dot),
        M_qq=np.diag(terms.joint_inertia), M_qx=np.array(terms.coupling).reshape(2, 2),
        M_xx=terms.platform_mass * np.eye(2), c_q=np.add(terms.joint_gravity, friction),
        c_x=np.array(terms.platform_bias), u=state["u"], epsilon=epsilon, epsilon_s=epsilon_s)


def _relative(a, b):
    return np.linalg.norm(np.subtract(a, b)) / max(np.linalg.norm(b), 1e-300)


@pytest.mark.parametrize("name", GENERAL)
@pytest.mark.parametrize("epsilon, epsilon_s", [(0.1, 0.1), (0.05, 0.15)])
def test_full_model_robust_law_equals_the_generic_route(name, epsilon, epsilon_s, oracles):
    robot = GENERAL[name]
    assert not robot.is_point_mass_model
    rng = np.random.default_rng(5)
    regions = set()
    for x in _points(robot, oracles, epsilon):
        state = _state(robot, x, rng)
        fast = five_bar_torque(robot, kind="robust", epsilon=epsilon, epsilon_s=epsilon_s,
                               **state)
        generic = _generic(robot, state, epsilon, epsilon_s)
        assert fast.sigma == pytest.approx(generic["sigma"], abs=1e-12)
        assert _relative(fast.platform_acceleration, generic["platform_acceleration"]) < 1e-9
        assert _relative(fast.torque, generic["torque"]) < 1e-9
        regions.add("zero" if fast.sigma == 0 else ("one" if fast.sigma == 1 else "band"))
    assert regions == {"zero", "band", "one"}


@pytest.mark.parametrize("name", GENERAL)
def test_full_model_classical_law_is_the_inverse_dynamics(name, oracles):
    """Classical CTC with ``u = q̈`` of a planned motion is eq. (12) of the full model,
    :meth:`FiveBar.inverse_dynamics` (an independent form: λ = A⁻ᵀ w_x)."""
    robot = GENERAL[name]
    rng = np.random.default_rng(6)
    for x in oracles.sample(robot, 10, seed=6, min_type1=0.05, min_inverse_condition=0.05):
        x_dot, x_ddot = rng.normal(0, 0.3, 2), rng.normal(0, 3.0, 2)
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        u = robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot)
        law = five_bar_torque(robot, kind="classical", x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=u,
                              q_dot_d=q_dot)
        np.testing.assert_allclose(law.platform_acceleration, x_ddot, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(law.torque, robot.inverse_dynamics(x, x_dot, x_ddot),
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", PAPER_LIKE)
@pytest.mark.parametrize("kind", ["robust", "classical", "pd"])
def test_the_full_law_reduces_to_the_paper_law(name, kind, oracles):
    """On the paper's numbers the full-model path (forced by a zero-effect distal mass)
    and the point-mass path agree to 1e-12, and both equal today's generic law
    (``τ_a = Z u + f``, ``w_x = m ẍ``)."""
    robot = PAPER_LIKE[name]
    full = replace(robot, distal_masses=(1e-300, 1e-300))
    assert robot.is_point_mass_model and not full.is_point_mass_model
    rng = np.random.default_rng(7)
    min_condition = 0.0 if kind != "classical" else 0.05
    for x in oracles.sample(robot, 12, seed=7, min_type1=0.05,
                            min_inverse_condition=min_condition):
        state = _state(robot, x, rng)
        short = five_bar_torque(robot, kind=kind, **state)
        long = five_bar_torque(full, kind=kind, **state)
        assert _relative(long.torque, short.torque) < 1e-12
        if kind == "robust":
            A, B = robot.kinematic_matrices(x, state["q"])
            b = robot.acceleration_bias(x, state["q"], state["x_dot"], state["q_dot"])
            today = type2_computed_torque(
                A=A, B=B, b=b, Z=np.diag(robot.proximal_inertias),
                M_x=robot.end_effector_mass * np.eye(2),
                friction=robot.friction_torque(state["q_dot_d"]), u=state["u"],
                epsilon=0.1, epsilon_s=0.1)
            assert _relative(short.torque, today["torque"]) < 1e-9
            assert _relative(long.platform_acceleration, short.platform_acceleration) < 1e-12
