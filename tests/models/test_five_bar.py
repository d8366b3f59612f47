"""Geometry and kinematics of models.mechanisms.five_bar, checked against the definitions
of its module docstring by finite differences, independent formulas and round trips."""

import math
from functools import partial

import numpy as np
import pytest

from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import CrossingTrajectory, paper_legs

# ----------------------------------------------------------------------------- IGM


def test_inverse_geometry_closes_the_loop_in_its_working_mode(any_mode_robot, oracles):
    robot = any_mode_robot
    for x in oracles.sample(robot, 25, seed=1, min_type1=0.02):
        q = robot.inverse_geometry(x)
        np.testing.assert_allclose(oracles.loop_closure(robot, x, q), 0.0, atol=1e-15)
        for arm in (0, 1):
            base = np.asarray(robot.base_joints[arm])
            bearing = math.atan2(x[1] - base[1], x[0] - base[0])
            elbow_angle = math.remainder(q[arm] - bearing, 2 * math.pi)
            assert np.sign(elbow_angle) == robot.working_mode[arm]
        assert np.all((-math.pi < q) & (q < 2 * math.pi))


def test_inverse_geometry_jacobian_matches_finite_differences(any_mode_robot, oracles):
    robot = any_mode_robot
    for x in oracles.sample(robot, 20, seed=2):
        jac = robot.inverse_geometry_jacobian(x)
        fd = oracles.jacobian(robot.inverse_geometry, x, step=1e-5)
        np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-7 * np.abs(jac).max())


@pytest.mark.parametrize("x", [(0.3, 0.3), (-0.059, 0.0), (-0.2, 0.05), (0.0, 0.19)])
def test_inverse_geometry_names_an_unreachable_point(robot, x):
    assert not robot.is_reachable(x)
    with pytest.raises(ValueError, match=rf"point x = \({x[0]:.6g}, {x[1]:.6g}\) m is out of "
                                         r"reach of arm \d"):
        robot.inverse_geometry(x)


def test_inverse_geometry_accepts_any_working_mode_argument(robot, oracles):
    x = oracles.sample(robot, 1, seed=3)[0]
    for mode in [(1, -1), (1, 1), (-1, 1), (-1, -1)]:
        np.testing.assert_array_equal(robot.inverse_geometry(x, mode),
                                      FiveBar(working_mode=mode).inverse_geometry(x))


# ----------------------------------------------------------------------------- A, B, b


def test_kinematic_matrices_are_the_partial_derivatives_of_the_loop_closure(any_mode_robot,
                                                                            oracles):
    robot = any_mode_robot
    rng = np.random.default_rng(4)
    for x in oracles.sample(robot, 10, seed=4):
        q = robot.inverse_geometry(x) + rng.normal(0.0, 0.05, 2)  # off the closure too
        A, B = robot.kinematic_matrices(x, q)
        h_of_x = partial(lambda y, q: oracles.loop_closure(robot, y, q), q=q)
        h_of_q = partial(lambda p, x: oracles.loop_closure(robot, x, p), x=x)
        np.testing.assert_allclose(A, oracles.jacobian(h_of_x, x), rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(B, oracles.jacobian(h_of_q, q), rtol=1e-8, atol=1e-12)
        assert B[0, 1] == 0.0 and B[1, 0] == 0.0


def _arbitrary_motion(x0, q0, seed):
    """A smooth motion in (x, q) that ignores the loop closure."""
    rng = np.random.default_rng(seed)
    v, a, j = rng.normal(0, 0.3, 2), rng.normal(0, 2.0, 2), rng.normal(0, 10.0, 2)
    w, alpha, omega = rng.normal(0, 3.0, 2), rng.normal(0, 20.0, 2), rng.uniform(5, 20, 2)

    def x(t):
        return x0 + v * t + 0.5 * a * t**2 + j * t**3 / 6.0

    def q(t):
        return q0 + w * t + 0.5 * alpha * t**2 + 0.1 * np.sin(omega * t)

    return x, q


def test_first_and_second_order_loop_closure_along_arbitrary_motions(any_mode_robot, oracles):
    """ḣ = A ẋ + B q̇ and d/dt (A ẋ + B q̇) = A ẍ + B q̈ + b for any smooth (x(t), q(t))."""
    robot = any_mode_robot
    d = oracles.derivative
    for seed, x0 in enumerate(oracles.sample(robot, 10, seed=5)):
        x, q = _arbitrary_motion(x0, robot.inverse_geometry(x0), seed)

        def first_order(t, x=x, q=q):
            A, B = robot.kinematic_matrices(x(t), q(t))
            return A @ d(x, t) + B @ d(q, t)

        t = 0.01
        xt, qt, xd, qd = x(t), q(t), d(x, t), d(q, t)
        A, B = robot.kinematic_matrices(xt, qt)
        h_dot = d(lambda s, x=x, q=q: oracles.loop_closure(robot, x(s), q(s)), t)
        np.testing.assert_allclose(A @ xd + B @ qd, h_dot, rtol=1e-7, atol=1e-11)
        b = robot.acceleration_bias(xt, qt, xd, qd)
        second = A @ d(x, t, 2) + B @ d(q, t, 2) + b
        np.testing.assert_allclose(second, d(first_order, t), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(
            second, d(lambda s, x=x, q=q: oracles.loop_closure(robot, x(s), q(s)), t, 2,
                      step=1e-3), rtol=1e-5, atol=1e-8)


def test_joint_maps_along_a_closed_motion(any_mode_robot, oracles):
    """q(t) = IGM(x(t)): A ẋ + B q̇ = 0, A ẍ + B q̈ + b = 0, q̇ = −B⁻¹Aẋ, q̈ = −B⁻¹(Aẍ + b)."""
    robot = any_mode_robot
    d = oracles.derivative
    rng = np.random.default_rng(6)
    for x0 in oracles.sample(robot, 10, seed=6):
        v, a = rng.normal(0, 0.3, 2), rng.normal(0, 3.0, 2)

        def x(t, x0=x0, v=v, a=a):
            return x0 + v * t + 0.5 * a * t**2

        def q(t, x=x):
            return robot.inverse_geometry(x(t))

        t = 0.0
        xt, xd, xdd = x(t), d(x, t), d(x, t, 2)
        qt = q(t)
        qd_fd, qdd_fd = d(q, t, step=1e-5), d(q, t, 2, step=1e-4)
        A, B = robot.kinematic_matrices(xt, qt)
        scale = np.abs(B @ qd_fd).max()
        np.testing.assert_allclose(A @ xd + B @ qd_fd, 0.0, atol=1e-8 * scale)
        qd = robot.joint_velocity(xt, qt, xd)
        np.testing.assert_allclose(qd, qd_fd, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(qd, -np.linalg.solve(B, A @ xd), rtol=1e-12)
        qdd = robot.joint_acceleration(xt, qt, xd, qd, xdd)
        np.testing.assert_allclose(qdd, qdd_fd, rtol=1e-5, atol=1e-6 * np.abs(qdd).max())
        b = robot.acceleration_bias(xt, qt, xd, qd)
        np.testing.assert_allclose(A @ xdd + B @ qdd + b, 0.0, atol=1e-12 * np.abs(b).max())
        np.testing.assert_allclose(robot.end_effector_velocity(xt, qt, qd), xd, rtol=1e-9)


def test_end_effector_velocity_refuses_the_type2_locus(robot):
    trajectory = CrossingTrajectory(robot, paper_legs())
    x = trajectory.project_on_locus((-0.048, 0.067))
    with pytest.raises(ValueError, match="not observable"):
        robot.end_effector_velocity(x, robot.inverse_geometry(x), (0.1, 0.2))


# ----------------------------------------------------------------------------- FGM


@pytest.fixture(scope="module")
def workspace_grid():
    return [np.array([x, y]) for x in np.linspace(-0.17, 0.17, 35)
            for y in np.linspace(0.005, 0.2, 40)]


def test_forward_geometry_inverts_inverse_geometry_on_a_grid(any_mode_robot, workspace_grid,
                                                             oracles):
    robot = any_mode_robot
    modes_seen = set()
    checked = 0
    for x in workspace_grid:
        if not robot.is_reachable(x):
            continue
        q = robot.inverse_geometry(x)
        measures = robot.type2_measures(x, q)
        if robot.type1_proximity(x, q) < 1e-3 or measures.inverse_condition < 1e-6:
            continue
        mode = robot.assembly_mode(x, q)
        assert mode == measures.assembly_mode == np.sign(np.linalg.det(
            robot.kinematic_matrices(x, q)[0]))
        np.testing.assert_allclose(robot.forward_geometry(q, mode), x, atol=1e-12)
        other = robot.forward_geometry(q, -mode)
        np.testing.assert_allclose(oracles.loop_closure(robot, other, q), 0.0, atol=1e-14)
        assert robot.assembly_mode(other, q) == -mode
        modes_seen.add(mode)
        checked += 1
    assert modes_seen == {1, -1}
    assert checked > 300


def _elbow_angles_at_distance(robot, q1, distance):
    """q21 putting elbow 2 at ``distance`` from elbow 1 (one of the two solutions)."""
    e1 = robot.elbows((q1, 0.0))[0]
    a2 = np.asarray(robot.base_joints[1])
    l1 = robot.proximal_lengths[1]
    v = e1 - a2
    dist = np.hypot(*v)
    c = (l1**2 + dist**2 - distance**2) / (2 * l1 * dist)
    return math.atan2(v[1], v[0]) - math.acos(c)


@pytest.mark.parametrize("distal, gap_kind", [
    ((0.09, 0.09), "stretched"), ((0.09, 0.07), "stretched"), ((0.07, 0.1), "stretched"),
    ((0.09, 0.07), "folded"), ((0.07, 0.1), "folded"),  # equal links never fold apart
])
def test_forward_geometry_clamps_to_the_tangent_point(distal, gap_kind):
    robot = FiveBar(distal_lengths=distal)
    l2a, l2b = distal
    if gap_kind == "stretched":
        gap, delta = l2a + l2b, 1e-7  # circles just apart
    else:
        gap, delta = abs(l2a - l2b), -1e-7  # one circle just inside the other
    q1 = 1.0
    q = (q1, _elbow_angles_at_distance(robot, q1, gap + delta))
    e1, e2 = robot.elbows(q)
    assert abs(np.hypot(*(e2 - e1)) - (gap + delta)) < 1e-12
    x_plus, x_minus, clamped = robot.forward_geometry_branches(q)
    assert clamped
    assert np.all(np.isfinite(x_plus)) and np.all(np.isfinite(x_minus))
    np.testing.assert_array_equal(x_plus, x_minus)
    # On the line of elbows, at the radical-axis distance a from elbow 1 ...
    d = np.hypot(*(e2 - e1))
    a = (l2a**2 - l2b**2 + d**2) / (2 * d)
    np.testing.assert_allclose(x_plus, e1 + a * (e2 - e1) / d, atol=1e-15)
    # ... which is the limit of the two intersections as the circles become tangent.
    q_touch = (q1, _elbow_angles_at_distance(robot, q1, gap - 1e-12 * np.sign(delta)))
    touch_plus, touch_minus, touch_clamped = robot.forward_geometry_branches(q_touch)
    assert not touch_clamped
    for touch in (touch_plus, touch_minus):
        assert np.hypot(*(touch - x_plus)) < 1e-5
    # The tangent point is at distance l2_i from elbow i up to a few times the gap error.
    assert abs(np.hypot(*(x_plus - e1)) - l2a) < 10 * abs(delta)
    assert abs(np.hypot(*(x_plus - e2)) - l2b) < 10 * abs(delta)


def test_forward_geometry_rejects_bad_assembly_mode_and_coincident_elbows(robot):
    with pytest.raises(ValueError, match="assembly_mode must be"):
        robot.forward_geometry((1.0, 2.0), 0)
    twin = FiveBar(base_joints=((0.0, 0.0), (0.0, 0.0)))
    with pytest.raises(ValueError, match="coincident elbows"):
        twin.forward_geometry_branches((1.0, 1.0))


# ----------------------------------------------------------------------------- singularities


def test_type2_measures_agree_with_numpy_svd(any_mode_robot, oracles):
    robot = any_mode_robot
    for x in oracles.sample(robot, 30, seed=7, min_type1=0.05):
        q = robot.inverse_geometry(x)
        m = robot.type2_measures(x, q)
        A, _ = robot.kinematic_matrices(x, q)
        s = np.linalg.svd(A, compute_uv=False)
        np.testing.assert_allclose(m.singular_values, s, rtol=1e-10)
        np.testing.assert_allclose(m.inverse_condition, s[1] / s[0], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(m.det_A, np.linalg.det(A), rtol=1e-10)
        np.testing.assert_allclose(np.linalg.norm(A @ m.kernel_direction), s[1],
                                   rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(A @ m.admissible_direction), s[0], rtol=1e-10)
        assert abs(m.kernel_direction @ m.admissible_direction) < 1e-15
        assert m.assembly_mode == np.sign(np.linalg.det(A))


def test_admissible_direction_on_the_locus_is_the_distal_line_and_the_paper_slope(robot):
    """On the locus the distal links align; eq. (59): ÿ = ẍ tan(q_i1 + q_i2); with Table 2
    accelerations tan θ = 0.469/2 = 0.2345 at S."""
    trajectory = CrossingTrajectory(robot, paper_legs())
    s = trajectory.project_on_locus((-0.048, 0.067))
    assert np.hypot(*(s - (-0.048, 0.067))) < 1e-3  # S lies on the locus (sub-mm)
    q = robot.inverse_geometry(s)
    m = robot.type2_measures(s, q)
    e1, e2 = robot.elbows(q)
    assert m.inverse_condition < 1e-12
    link1, link2 = (s - e1) / np.hypot(*(s - e1)), (e2 - s) / np.hypot(*(e2 - s))
    np.testing.assert_allclose(m.admissible_direction, link1, atol=1e-9)
    np.testing.assert_allclose(m.admissible_direction, link2, atol=1e-9)
    slope = m.admissible_direction[1] / m.admissible_direction[0]
    assert math.degrees(abs(math.atan(slope) - math.atan(0.469 / 2.0))) < 1.0
    assert math.degrees(abs(math.atan(slope) - math.atan(0.234 / 1.0))) < 1.0


def test_type1_proximity_is_the_sine_of_the_proximal_distal_angle(any_mode_robot, oracles):
    robot = any_mode_robot
    for x in oracles.sample(robot, 20, seed=8, min_type1=0.0):
        q = robot.inverse_geometry(x)
        sines = []
        for arm, elbow in enumerate(robot.elbows(q)):
            proximal = elbow - np.asarray(robot.base_joints[arm])
            distal = x - elbow
            cross = proximal[0] * distal[1] - proximal[1] * distal[0]
            sines.append(abs(cross) / (np.hypot(*proximal) * np.hypot(*distal)))
        np.testing.assert_allclose(robot.type1_proximity(x, q), min(sines), rtol=1e-9,
                                   atol=1e-15)


def test_type1_singularity_on_the_boundary(robot):
    # Arm 1 stretched: q11 along the bearing, x at l1 + l2 from A11.
    angle = 1.2
    x = np.asarray(robot.base_joints[0]) + 0.18 * np.array([np.cos(angle), np.sin(angle)])
    q = (angle, robot.inverse_geometry(x + (0.0, -1e-6))[1])
    assert robot.type1_proximity(x, q) < 1e-12
    assert robot.is_type1(x, q)
    assert not robot.is_type1(x + (0.0, -0.01))
    # Arm 1 stretched along the x axis: B11 = 0 exactly, the joint maps refuse it.
    x, q = (0.121, 0.0), (0.0, 2.0)
    assert robot.kinematic_matrices(x, q)[1][0, 0] == 0.0
    for call in (lambda: robot.joint_velocity(x, q, (0.1, 0.0)),
                 lambda: robot.joint_acceleration(x, q, (0.1, 0.0), (0.0, 0.0), (0.0, 0.0)),
                 lambda: robot.inverse_geometry_jacobian(x, q)):
        with pytest.raises(ValueError, match=r"Type 1 singularity .* x = \[0.121 0.   \]"):
            call()


def test_type2_locus_samples_lie_on_the_locus(robot):
    polylines = robot.type2_locus(samples=400)
    assert polylines
    points = np.vstack(polylines)
    assert len(points) > 50
    for x in points[::5]:
        q = robot.inverse_geometry(x)
        assert robot.type2_measures(x, q).inverse_condition < 1e-6


def test_type2_locus_has_the_folded_branch_of_equal_distal_links():
    """Equal distal links: det A = 0 also with the elbows coincident, at the upper
    intersection E of the proximal circles; the locus then holds an arc of the circle of
    radius l2 about E, all of it at one q, with ker A its tangent."""
    robot = FiveBar.vertical_prototype()
    elbow = np.array([0.06, math.sqrt(0.2**2 - 0.06**2)])
    arcs = [line for line in robot.type2_locus(samples=720)
            if np.allclose(np.hypot(*(line - elbow).T), 0.15, atol=1e-12)]
    assert len(arcs) == 1 and len(arcs[0]) > 20
    lowest = arcs[0][np.argmin(arcs[0][:, 1])]
    np.testing.assert_allclose(lowest, elbow + (0.0, -0.15), atol=1e-3)  # 1.3 mm samples
    for x in arcs[0][::7]:
        q = robot.inverse_geometry(x)
        np.testing.assert_allclose(robot.elbows(q), [elbow, elbow], atol=1e-9)
        measures = robot.type2_measures(x, q)
        assert measures.inverse_condition < 1e-6
        assert abs(measures.kernel_direction @ (x - elbow)) < 1e-9


def test_workspace_boundary_samples_are_type1(robot):
    for line in robot.workspace_boundary(samples=180):
        for x in line[1:-1:7]:
            radii = [np.hypot(*(x - np.asarray(a))) for a in robot.base_joints]
            assert min(abs(r - lim) for r, arm in zip(radii, (0, 1), strict=True)
                       for lim in robot.reach_limits(arm)) < 1e-12


# ----------------------------------------------------------------------------- construction


@pytest.mark.parametrize("kwargs, message", [
    (dict(proximal_lengths=(0.09, 0.0)), "proximal_lengths must be positive"),
    (dict(distal_lengths=(0.09,)), "distal_lengths must have 2 entries"),
    (dict(proximal_inertias=(0.01, -1.0)), "proximal_inertias must be positive"),
    (dict(working_mode=(1, 0)), "working_mode entries must be"),
    (dict(end_effector_mass=0.0), "end_effector_mass must be positive"),
    (dict(coulomb_friction=(-0.1, 0.0)), "coulomb_friction must be non-negative"),
    (dict(friction_smoothing_velocity=0.0), "friction_smoothing_velocity must be positive"),
    (dict(base_joints=((-1.0, 0.0), (1.0, 0.0))), "empty workspace"),
    (dict(base_joints=((0.0, float("nan")), (1.0, 0.0))), "must be finite"),
    (dict(proximal_lengths="ab"), "must be a pair of numbers"),
])
def test_five_bar_rejects_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FiveBar(**kwargs)


def test_model_scale_scales_the_dynamic_parameters(robot):
    scaled = robot.with_model_scale(inertia=(2.0, 0.5), mass=1.5, friction=0.0)
    np.testing.assert_allclose(scaled.proximal_inertias, (0.0266, 0.0071))
    assert scaled.end_effector_mass == pytest.approx(0.8055)
    assert scaled.coulomb_friction == (0.0, 0.0) and scaled.friction_offsets == (0.0, 0.0)
    assert scaled.base_joints == robot.base_joints
