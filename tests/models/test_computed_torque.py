"""The joint-space laws of models.control.computed_torque: the robust law against the classical one
(away from the locus) and against the generic numpy route of models.control.generic
(everywhere), its consistency on the locus, continuity through a crossing, boundedness
where the classical law blows up; the σ transition and the validation errors."""

import math
import re

import numpy as np
import pytest

from models.control.computed_torque import (
    CONTROLLER_KINDS,
    ControlLaw,
    JointGains,
    five_bar_torque,
    outer_loop_acceleration,
    wrap_angle,
)
from models.control.generic import check_threshold, proximity_blend, type2_computed_torque
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory
from models.scalar import value_of

# ----------------------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def paper_plan():
    return paper_trajectory(FiveBar.paper_prototype())


def _state(robot, x, rng, speed=0.3, accel=5.0):
    """A loop-consistent estimated state at ``x`` with random ẋ, u and q̇_d."""
    q = robot.inverse_geometry(x)
    x_dot = rng.normal(0, speed, 2)
    q_dot = robot.joint_velocity(x, q, x_dot)
    u = rng.normal(0, accel, 2)
    q_dot_d = q_dot + rng.normal(0, 0.1, 2)
    return dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=u, q_dot_d=q_dot_d)


def _generic(robot, state, epsilon=0.1, epsilon_s=0.1, smoothing=None):
    A, B = robot.kinematic_matrices(state["x"], state["q"])
    b = robot.acceleration_bias(state["x"], state["q"], state["x_dot"], state["q_dot"])
    m = robot.end_effector_mass
    return type2_computed_torque(A=A, B=B, b=b, Z=np.diag(robot.proximal_inertias),
                                 M_x=m * np.eye(2),
                                 friction=robot.friction_torque(state["q_dot_d"], smoothing),
                                 u=state["u"], epsilon=epsilon, epsilon_s=epsilon_s)


def _relative(a, b):
    return np.linalg.norm(np.subtract(a, b)) / max(np.linalg.norm(b), 1e-300)


def _locus_normal(robot, s):
    gradient = np.array([(robot.det_A(s + e) - robot.det_A(s - e)) / 2e-7
                         for e in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
    return gradient / np.linalg.norm(gradient)


ROBOTS = {
    "paper": FiveBar.paper_prototype(),
    "asymmetric": FiveBar(base_joints=((-0.05, 0.01), (0.07, 0.0)), proximal_lengths=(0.1, 0.08),
                          distal_lengths=(0.09, 0.1), working_mode=(1, -1),
                          proximal_inertias=(0.02, 0.01), end_effector_mass=0.3),
    "other_mode": FiveBar(working_mode=(-1, 1)),
}

# ----------------------------------------------------------------------------- routes


@pytest.mark.parametrize("name", ROBOTS)
def test_robust_equals_classical_where_sigma_is_one(name, oracles):
    robot = ROBOTS[name]
    rng = np.random.default_rng(21)
    for x in oracles.sample(robot, 25, seed=21, min_type1=0.05, min_inverse_condition=0.2001):
        state = _state(robot, x, rng)
        robust = five_bar_torque(robot, kind="robust", **state)
        classical = five_bar_torque(robot, kind="classical", **state)
        assert robust.sigma == 1.0 and robust.sigma_s == 1.0 and robust.dropped_wrench == 0.0
        assert _relative(robust.torque, classical.torque) < 1e-12
        assert _relative(robust.platform_acceleration, classical.platform_acceleration) < 1e-12
        assert robust.inverse_condition == classical.inverse_condition


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("epsilon, epsilon_s", [(0.1, 0.1), (0.05, 0.15), (0.2, 0.02)])
def test_robust_equals_the_generic_route_everywhere(name, epsilon, epsilon_s, oracles):
    robot = ROBOTS[name]
    rng = np.random.default_rng(22)
    points = []
    for low, high in [(0.0, epsilon), (epsilon, 2 * epsilon), (2 * epsilon, 1.0),
                      (0.0, epsilon_s), (epsilon_s, 2 * epsilon_s)]:
        points += oracles.sample(robot, 6, seed=int(1e4 * (low + high)), min_type1=0.05,
                                 min_inverse_condition=low, max_inverse_condition=high)
    on_locus = [x for line in robot.type2_locus(samples=300) for x in line[::10]
                if robot.type1_proximity(x) > 0.05]
    assert len(on_locus) >= 3
    points += on_locus[:6]
    sigmas = set()
    for x in points:
        state = _state(robot, x, rng)
        fast = five_bar_torque(robot, kind="robust", epsilon=epsilon, epsilon_s=epsilon_s,
                               **state)
        generic = _generic(robot, state, epsilon, epsilon_s)
        assert fast.sigma == pytest.approx(generic["sigma"], abs=1e-12)
        assert fast.sigma_s == pytest.approx(generic["sigma_s"], abs=1e-12)
        assert fast.inverse_condition == pytest.approx(generic["inverse_condition"],
                                                       rel=1e-9, abs=1e-15)
        assert _relative(fast.platform_acceleration, generic["platform_acceleration"]) < 1e-9
        assert _relative(fast.torque, generic["torque"]) < 1e-9
        sigmas.update({("σ", _region(fast.sigma)), ("σs", _region(fast.sigma_s))})
    assert sigmas == {(k, r) for k in ("σ", "σs") for r in ("zero", "band", "one")}


def _region(sigma):
    return "zero" if sigma == 0.0 else ("one" if sigma == 1.0 else "band")


@pytest.mark.parametrize("smoothing", [None, 0.0, 0.2])
def test_friction_is_evaluated_on_the_desired_velocity(smoothing, oracles):
    robot = FiveBar.paper_prototype()
    rng = np.random.default_rng(23)
    for x in oracles.sample(robot, 5, seed=23, min_inverse_condition=0.05):
        state = _state(robot, x, rng)
        fast = five_bar_torque(robot, kind="robust", friction_smoothing_velocity=smoothing,
                               **state)
        assert _relative(fast.torque, _generic(robot, state, smoothing=smoothing)["torque"]) < 1e-9
        # Changing the *measured* velocity's sign alone does not flip the friction term.
        frictionless = FiveBar(coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0))
        difference = (fast.torque - five_bar_torque(frictionless, kind="robust",
                                                    **state).torque)
        if fast.sigma_s == 1.0:  # away from the projection the friction passes through
            np.testing.assert_allclose(difference, robot.friction_torque(state["q_dot_d"],
                                                                         smoothing),
                                       rtol=1e-9)


# ----------------------------------------------------------------------------- the locus


@pytest.mark.parametrize("speed", [(0.0, -0.374), (0.1, 0.2), (0.0, 0.0)])
@pytest.mark.parametrize("magnitude", [2.05, -1.0, 0.0])
def test_robust_law_is_consistent_on_the_locus(paper_plan, speed, magnitude):
    """At S projected on the locus, with u of a motion whose ẍ respects criterion (59),
    the law is finite and solves J_T2ᵀ τ = w_T2 exactly."""
    robot = paper_plan.robot
    s = paper_plan.project_on_locus((-0.048, 0.067))
    q = robot.inverse_geometry(s)
    measures = robot.type2_measures(s, q)
    assert measures.inverse_condition < 1e-12
    x_dot = np.asarray(speed, float)
    x_ddot = magnitude * measures.admissible_direction
    q_dot = robot.joint_velocity(s, q, x_dot)
    u = robot.joint_acceleration(s, q, x_dot, q_dot, x_ddot)
    out = five_bar_torque(robot, kind="robust", x=s, x_dot=x_dot, q=q, q_dot=q_dot, u=u,
                          q_dot_d=q_dot)
    assert out.sigma == 0.0 and out.sigma_s == 0.0
    assert np.all(np.isfinite(out.torque))
    np.testing.assert_allclose(out.platform_acceleration, x_ddot, atol=1e-9)
    A, B = robot.kinematic_matrices(s, q)
    J_T2 = np.linalg.solve(B, A)
    tau_a = np.asarray(robot.proximal_inertias) * u + robot.friction_torque(q_dot)
    wrench = J_T2.T @ tau_a - robot.end_effector_mass * x_ddot
    np.testing.assert_allclose(J_T2.T @ out.torque, wrench, rtol=1e-9,
                               atol=1e-9 * np.abs(wrench).max())
    assert abs(out.dropped_wrench) < 1e-9 * np.abs(wrench).max() + 1e-15
    # And the torque moves the plant with that very acceleration (forward dynamics).
    np.testing.assert_allclose(robot.forward_dynamics(s, x_dot, out.torque), x_ddot,
                               atol=1e-8 * max(1.0, abs(magnitude)))


def _torques_across(plan, t_center, half_width, count, kind="robust"):
    times = np.union1d(np.linspace(t_center - half_width, t_center + half_width, count),
                       [t_center])
    robot = plan.robot
    torques = []
    for t in times:
        x, x_dot, _ = plan.cartesian(t)
        q, q_dot, q_ddot = plan.joint(t)
        torques.append(five_bar_torque(robot, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot,
                                       u=q_ddot, q_dot_d=q_dot).torque)
    return times, np.array(torques)


@pytest.mark.parametrize("crossing", [0, 1])
def test_robust_torque_is_continuous_through_the_paper_crossings(paper_plan, crossing):
    t_c = paper_plan.crossing_times[crossing]
    half = 0.02  # σ goes 1 → 0 → 1 inside this span
    coarse_t, coarse = _torques_across(paper_plan, t_c, half, 401)
    fine_t, fine = _torques_across(paper_plan, t_c, half, 1601)
    step_coarse, step_fine = np.diff(coarse_t).max(), np.diff(fine_t).max()
    jump_coarse = np.abs(np.diff(coarse, axis=0)).max()
    jump_fine = np.abs(np.diff(fine, axis=0)).max()
    # Lipschitz: the largest successive difference shrinks with the step (a jump would not).
    lipschitz = jump_coarse / step_coarse
    assert jump_fine <= 1.5 * lipschitz * step_fine
    assert jump_fine < 0.4 * jump_coarse
    # At the singular instant itself: no jump between t_c − δ, t_c and t_c + δ.
    _, near = _torques_across(paper_plan, t_c, 1e-9, 3)
    assert np.abs(np.diff(near, axis=0)).max() < 10 * lipschitz * 1e-9 + 1e-12
    assert np.abs(coarse).max() < 2.0  # N·m, the paper's torque range


@pytest.mark.parametrize("perturbation", [(0.5, 0.0), (0.0, -0.5), (1.0, 1.0), (-2.0, 0.3)])
def test_robust_stays_bounded_where_classical_blows_up(paper_plan, perturbation):
    """Sweep across the locus along its normal, with u off the criterion-respecting value."""
    robot = paper_plan.robot
    s = paper_plan.project_on_locus((-0.048, 0.067))
    normal = _locus_normal(robot, s)
    direction = robot.type2_measures(s, robot.inverse_geometry(s)).admissible_direction
    x_dot, x_ddot = np.array([0.0, -0.374]), 2.05 * direction
    offsets = [1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 0.0, -1e-6, -1e-5, -1e-4, -1e-3, -1e-2]
    robust, classical = {}, {}
    for offset in offsets:
        x = s + offset * normal
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        u = robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot) + np.asarray(perturbation)
        state = dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=u, q_dot_d=q_dot)
        robust[offset] = np.abs(five_bar_torque(robot, kind="robust", **state).torque).max()
        classical[offset] = np.abs(five_bar_torque(robot, kind="classical", **state).torque).max()
    far = max(robust[1e-2], robust[-1e-2])
    assert max(robust.values()) <= 1.5 * far
    for offset in offsets:
        assert np.isfinite(robust[offset])
        if abs(offset) <= 1e-4:
            assert classical[offset] >= 100.0 * robust[offset]
    assert classical[1e-6] >= 1e4 * classical[1e-2]


# ----------------------------------------------------------------------------- σ (eq. 39)


@pytest.mark.parametrize("epsilon", [0.01, 0.1, 0.25, 0.49])
def test_proximity_blend_closed_form_and_continuity(epsilon):
    def paper_form(r):  # eq. (39) written with κ = 1/r
        kappa = 1.0 / r
        if r > 2 * epsilon:
            return 1.0
        if r < epsilon:
            return 0.0
        return (1.0 - kappa * epsilon) / (kappa * epsilon)

    for r in np.concatenate([np.linspace(1e-6, 1.0, 997), [epsilon, 2 * epsilon]]):
        assert proximity_blend(r, epsilon) == pytest.approx(paper_form(r), abs=1e-12)
    assert proximity_blend(0.0, epsilon) == 0.0
    for edge, value in ((epsilon, 0.0), (2 * epsilon, 1.0)):
        for side in (-1.0, 1.0):
            assert abs(proximity_blend(edge * (1 + side * 1e-9), epsilon) - value) < 1e-8
    mid = np.linspace(1.05 * epsilon, 1.95 * epsilon, 11)
    slopes = np.diff([proximity_blend(r, epsilon) for r in mid]) / np.diff(mid)
    np.testing.assert_allclose(slopes, 1.0 / epsilon, rtol=1e-9)


@pytest.mark.parametrize("value", [0.0, 0.5, -0.1, 0.7, math.nan, math.inf])
def test_check_threshold_refuses_values_outside_the_open_interval(value):
    with pytest.raises(ValueError, match=r"epsilon_s = .* outside the open interval \(0, 0\.5\)"):
        check_threshold("epsilon_s", value)


def test_check_threshold_returns_valid_values():
    assert check_threshold("epsilon", 0.1) == 0.1


@pytest.mark.parametrize("omega, zeta, message", [
    (0.0, 1.0, "natural_frequency must be positive"),
    (-3.0, 1.0, "natural_frequency must be positive"),
    (math.nan, 1.0, "natural_frequency must be positive"),
    (math.inf, 1.0, "natural_frequency must be positive"),
    (30.0, 0.0, "damping_ratio must be positive"),
    (30.0, -0.5, "damping_ratio must be positive"),
    (30.0, math.nan, "damping_ratio must be positive"),
])
def test_joint_gains_refuse_bad_values(omega, zeta, message):
    with pytest.raises(ValueError, match=message):
        JointGains.from_natural_frequency(omega, zeta)


@pytest.mark.parametrize("omega, zeta", [(30.0, 1.0), (5.0, 0.3), (100.0, 2.0)])
def test_joint_gains_give_the_requested_error_dynamics(omega, zeta):
    gains = JointGains.from_natural_frequency(omega, zeta)
    # e(t) of ë + Kd ė + Kp e = 0 decays like the standard second-order system (ω, ζ).
    roots = np.roots([1.0, gains.kd, gains.kp])
    np.testing.assert_allclose(np.prod(np.abs(roots)), omega**2, rtol=1e-9)
    np.testing.assert_allclose(-np.sum(roots.real), 2.0 * zeta * omega, rtol=1e-9)
    assert gains.kp == pytest.approx(omega**2) and gains.kd == pytest.approx(2 * zeta * omega)


@pytest.mark.parametrize("kwargs, message", [
    (dict(kind="adaptive"), "controller kind 'adaptive' is not one of"),
    (dict(epsilon=0.0), "epsilon = 0.0 is outside"),
    (dict(epsilon_s=0.6), "epsilon_s = 0.6 is outside"),
    (dict(gains=JointGains(kp=0.0, kd=1.0)), "gains must be positive"),
    (dict(gains=JointGains(kp=1.0, kd=-1.0)), "gains must be positive"),
])
def test_control_law_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ControlLaw(model=FiveBar.paper_prototype(), **kwargs)


def test_unknown_kind_and_type1_are_refused():
    robot = FiveBar.paper_prototype()
    state = dict(x=(0.0, 0.1), x_dot=(0.0, 0.0), q=robot.inverse_geometry((0.0, 0.1)),
                 q_dot=(0.0, 0.0), u=(0.0, 0.0), q_dot_d=(0.0, 0.0))
    with pytest.raises(ValueError, match="unknown controller kind 'fast'"):
        five_bar_torque(robot, kind="fast", **state)
    boundary = dict(state, x=(0.121, 0.0), q=(0.0, 2.0))  # arm 1 stretched, B11 = 0
    for kind in ("robust", "classical"):
        with pytest.raises(ValueError, match="Type 1 singularity"):
            five_bar_torque(robot, kind=kind, **boundary)


# ----------------------------------------------------------------------------- eq. (55), PD


@pytest.mark.parametrize("angle", [0.0, 1.0, -3.0, math.pi, -math.pi, 3.5, -7.0, 20.0])
def test_wrap_angle(angle):
    wrapped = wrap_angle(angle)
    assert -math.pi < wrapped <= math.pi
    assert math.remainder(wrapped - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
def test_control_law_is_eq55_then_the_selected_law(kind, paper_plan):
    law = ControlLaw(model=paper_plan.robot, kind=kind)
    rng = np.random.default_rng(24)
    for t in (0.1, 0.3, 0.6, 1.3):
        x, x_dot, _ = paper_plan.cartesian(t)
        q_d, q_dot_d, q_ddot_d = paper_plan.joint(t)
        q = q_d + rng.normal(0, 0.01, 2) + 2 * math.pi * np.array([1.0, -1.0])  # wrapped
        q_dot = q_dot_d + rng.normal(0, 0.1, 2)
        out = law.torque(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q_d, q_dot_d=q_dot_d,
                         q_ddot_d=q_ddot_d)
        error = np.array([math.remainder(a - b, 2 * math.pi) for a, b in zip(q_d, q,
                                                                             strict=True)])
        feedback = law.gains.kd * (q_dot_d - q_dot) + law.gains.kp * error
        np.testing.assert_allclose(outer_loop_acceleration(q, q_dot, q_d, q_dot_d, q_ddot_d,
                                                           law.gains),
                                   q_ddot_d + feedback, rtol=1e-12, atol=1e-9)
        if kind == "pd":
            expected = (np.asarray(law.model.proximal_inertias) * feedback
                        + law.model.friction_torque(q_dot_d))
            np.testing.assert_allclose(out.torque, expected, rtol=1e-12, atol=1e-12)
        else:
            direct = five_bar_torque(law.model, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot,
                                     u=q_ddot_d + feedback, q_dot_d=q_dot_d)
            np.testing.assert_allclose(out.torque, direct.torque, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
@pytest.mark.parametrize("robot_name", ["paper", "vertical"])
@pytest.mark.parametrize("smoothing", [None, 0.05])
def test_sampled_torque_is_the_torque_bit_for_bit(kind, robot_name, smoothing):
    """The controller block's per-tick call (flat float lists in, five floats out) gives
    :meth:`ControlLaw.torque`'s torque and diagnostics exactly, on and 4 mm off the Type 2
    locus, on floats and on AutoDiffXd (where it takes the generic route)."""
    from pydrake.autodiffutils import AutoDiffXd

    robot = (FiveBar.paper_prototype() if robot_name == "paper"
             else FiveBar.vertical_prototype())
    law = ControlLaw(model=robot, kind=kind, gains=JointGains.from_natural_frequency(20.0, 0.8),
                     epsilon=0.12, epsilon_s=0.07, friction_smoothing_velocity=smoothing)
    rng = np.random.default_rng(7)
    locus = np.concatenate(robot.type2_locus(400))[::60]
    points = [p + d for p in locus for d in ((0.0, 0.0), (4e-3, 0.0), (0.0, 4e-3))]
    points = [x for x in points if robot.is_reachable(x) and robot.type1_proximity(x) > 0.05]
    assert len(points) >= 10
    for x in points:
        q = robot.inverse_geometry(x)
        x_dot = rng.normal(0, 0.3, 2)
        q_dot = robot.joint_velocity(x, q, x_dot)
        q_d, q_dot_d = q + rng.normal(0, 0.01, 2), q_dot + rng.normal(0, 0.1, 2)
        q_ddot_d = rng.normal(0, 5.0, 2)
        state, desired = [*q, *q_dot], [*q_d, *q_dot_d]
        end_effector = [*x, *x_dot]
        inputs = ([float(v) for v in values]
                  for values in (state, desired, q_ddot_d, end_effector))
        try:
            full = law.torque(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q_d, q_dot_d=q_dot_d,
                              q_ddot_d=q_ddot_d)
        except ZeroDivisionError as error:  # the classical law exactly on the locus
            with pytest.raises(ZeroDivisionError, match=re.escape(str(error))):
                law.sampled_torque(*inputs)
            continue
        expected = (*full.torque, full.sigma, full.sigma_s, full.inverse_condition)
        fast = law.sampled_torque(*inputs)
        assert all(type(v) is float for v in fast)
        assert fast == expected  # the same floats, not merely close
        generic = law.sampled_torque(*([AutoDiffXd(float(v)) for v in values]
                                       for values in (state, desired, q_ddot_d, end_effector)))
        np.testing.assert_allclose([value_of(v) for v in generic], expected, rtol=1e-12,
                                   atol=1e-12)


@pytest.mark.parametrize("kind", ["robust", "classical"])
def test_sampled_torque_refuses_what_torque_refuses(kind):
    """At a Type 1 singularity (arm 1 stretched, ``B11 = 0``) both calls raise the law's
    error, naming the point."""
    law = ControlLaw(model=FiveBar.paper_prototype(), kind=kind)
    x, q, rest = (0.121, 0.0), (0.0, 2.0), (0.0, 0.0)
    with pytest.raises(ValueError, match=r"Type 1 singularity, x = \[0.121, 0.0\]"):
        law.torque(x=x, x_dot=rest, q=q, q_dot=rest, q_d=q, q_dot_d=rest, q_ddot_d=rest)
    with pytest.raises(ValueError, match=r"Type 1 singularity, x = \[0.121, 0.0\]"):
        law.sampled_torque([*q, *rest], [*q, *rest], list(rest), [*x, *rest])
