"""The crossing planner of models.planning.trajectory: Table 2 (with its erratum), C² joins,
the criterion, the refusals, and the joint references by finite differences."""

import dataclasses
import math

import numpy as np
import pytest

from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import (
    CrossingTrajectory,
    Leg,
    TrajectoryError,
    paper_legs,
    paper_trajectory,
    quintic_coefficients,
    time_scaled,
)

S = (-0.048, 0.067)


@pytest.fixture(scope="module")
def plan():
    return paper_trajectory(FiveBar.paper_prototype())


class UncheckedTrajectory(CrossingTrajectory):
    """The planner's pieces without its path validation (to inspect a refused plan)."""

    def _check_path(self):
        self.sign_change_times, self.initial_assembly_mode = [], 1


def _det_sign_changes(robot, trajectory, t0, t1, step=1e-4):
    times = np.arange(t0, t1, step)
    dets = np.array([robot.det_A(trajectory.position(t)) for t in times])
    changes = np.nonzero(np.sign(dets[1:]) != np.sign(dets[:-1]))[0]
    return times[changes]


def _with_crossing(leg, **changes):
    return dataclasses.replace(leg, crossing=dataclasses.replace(leg.crossing, **changes))


# ----------------------------------------------------------------------------- Table 2


def test_paper_trajectory_crosses_twice_near_the_table_times(plan):
    assert plan.duration == pytest.approx(1.4)
    assert len(plan.crossings) == 2
    np.testing.assert_allclose(plan.crossing_times, [0.35, 1.15], atol=5e-3)
    # Our own sampling of det A sees exactly those two sign changes.
    changes = _det_sign_changes(plan.robot, plan, 0.0, plan.duration)
    np.testing.assert_allclose(changes, plan.crossing_times, atol=2e-4)
    for crossing, (tsi, tso), v_y in zip(plan.crossings, [(0.25, 0.45), (1.05, 1.25)],
                                         [-0.374, 0.374], strict=True):
        np.testing.assert_allclose(crossing.window, (tsi, tso), atol=1e-12)
        assert crossing.window[0] <= crossing.sign_change_time <= crossing.window[1]
        assert crossing.locus_distance < 1e-3
        assert crossing.criterion_angle_deg < 1.0
        x, x_dot, _ = plan.cartesian(crossing.time)
        np.testing.assert_allclose(x, S, atol=1e-15)
        np.testing.assert_allclose(x_dot, (0.0, v_y), atol=1e-14)
    assert plan.initial_assembly_mode == plan.robot.assembly_mode(plan.position(0.0))
    for t in (0.1, 0.7, 1.39):
        assert plan.assembly_mode(t) == plan.robot.assembly_mode(plan.position(t))
    np.testing.assert_allclose(plan.position(0.0), (0.0, 0.15), atol=1e-15)
    np.testing.assert_allclose(plan.position(0.7), (0.0, 0.02), atol=1e-15)
    np.testing.assert_allclose(plan.position(1.4), (0.0, 0.15), atol=1e-15)


@pytest.mark.parametrize("t", [0.27, 0.35, 0.44, 1.06, 1.15, 1.24])
def test_constant_acceleration_on_the_crossing_windows(plan, t):
    """Eq. (61) on [tsi, tso]: x = S + v_s (t − ts) + ½ a_s (t − ts)²."""
    ts, v, a = ((0.35, (0.0, -0.374), (2.0, 0.469)) if t < 0.7
                else (1.15, (0.0, 0.374), (1.0, 0.234)))
    x, x_dot, x_ddot = plan.cartesian(t)
    dt = t - ts
    np.testing.assert_allclose(x, np.add(S, np.multiply(v, dt)) + 0.5 * np.multiply(a, dt**2),
                               atol=1e-15)
    np.testing.assert_allclose(x_dot, np.add(v, np.multiply(a, dt)), atol=1e-14)
    np.testing.assert_allclose(x_ddot, a, atol=1e-13)


def test_table2_printed_return_velocity_is_refused():
    robot = FiveBar.paper_prototype()
    legs = paper_legs()
    printed = [legs[0], _with_crossing(legs[1], velocity=(0.0, -0.374))]
    with pytest.raises(TrajectoryError, match=r"leg 2 crosses the Type 2 locus 3 times "
                                              r"\(t = .*\), planned 1 \(check the sign of the "
                                              r"crossing velocity\)"):
        CrossingTrajectory(robot, printed)
    # Sampling det A along that unvalidated path: 1 crossing on leg 1, 3 on leg 2.
    unchecked = UncheckedTrajectory(robot, printed)
    assert len(_det_sign_changes(robot, unchecked, 0.0, 0.7)) == 1
    assert len(_det_sign_changes(robot, unchecked, 0.7, 1.4)) == 3


def test_c2_at_every_piece_join(plan):
    joins = [p.t0 for p in plan.pieces[1:]]
    assert len(joins) == 5  # 3 pieces per crossing leg
    for t in joins:
        before, after = plan.cartesian(t - 1e-9), plan.cartesian(t + 1e-9)
        for order, (a, b) in enumerate(zip(before, after, strict=True)):
            assert np.abs(a - b).max() < (1e-9, 1e-8, 1e-6)[order]
    # The polynomials themselves agree at the join to rounding.
    for left, right in zip(plan.pieces[:-1], plan.pieces[1:], strict=True):
        assert left.t1 == right.t0
        for a, b in zip(left.evaluate(left.t1), right.evaluate(right.t0), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)


def test_cartesian_references_are_derivatives_of_each_other(plan, oracles):
    d = oracles.derivative
    for t in np.linspace(0.013, 1.387, 40):
        x, x_dot, x_ddot = plan.cartesian(t)
        np.testing.assert_allclose(d(plan.position, t, step=1e-5), x_dot, atol=1e-8)
        np.testing.assert_allclose(d(lambda s: plan.cartesian(s)[1], t, step=1e-5), x_ddot,
                                   atol=1e-6)


def test_joint_references_by_finite_differences(plan, oracles):
    """q̇_d = d q_d/dt and q̈_d = d q̇_d/dt (IGM, −B⁻¹A ẋ_d, −B⁻¹(A ẍ_d + b))."""
    d = oracles.derivative
    join_times = [p.t0 for p in plan.pieces]
    for t in np.linspace(0.011, 1.389, 60):
        if min(abs(t - tj) for tj in join_times) < 1e-3:
            continue
        q, q_dot, q_ddot = plan.joint(t)
        np.testing.assert_allclose(d(lambda s: plan.joint(s)[0], t, step=1e-5), q_dot,
                                   rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(d(lambda s: plan.joint(s)[1], t, step=1e-5), q_ddot,
                                   rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(plan.robot.inverse_geometry(plan.position(t)), q)


def test_rest_before_and_after(plan):
    for t, point in ((-1.0, (0.0, 0.15)), (0.0, (0.0, 0.15)), (1.4, (0.0, 0.15)),
                     (3.0, (0.0, 0.15))):
        x, x_dot, x_ddot = plan.cartesian(t)
        np.testing.assert_allclose(x, point, atol=1e-15)
        assert not np.any(x_dot) and not np.any(x_ddot)


def test_sample_matches_the_pointwise_evaluation(plan):
    times = np.linspace(0.0, 1.4, 29)
    data = plan.sample(times)
    assert set(data) == {"t", "x", "x_dot", "x_ddot", "q", "q_dot", "q_ddot", "det_A",
                         "assembly_mode"}
    for k, t in enumerate(times):
        x, x_dot, x_ddot = plan.cartesian(t)
        q, q_dot, q_ddot = plan.joint(t)
        for key, value in (("x", x), ("x_dot", x_dot), ("x_ddot", x_ddot), ("q", q),
                           ("q_dot", q_dot), ("q_ddot", q_ddot)):
            np.testing.assert_array_equal(data[key][k], value)
        assert data["assembly_mode"][k] == np.sign(data["det_A"][k])


@pytest.mark.parametrize("boundary", [(0.1, 0.5, -0.3, 0.2, 1.0, 4.0),
                                      (0.0, 0.0, 0.0, 1.0, 0.0, 0.0)])
@pytest.mark.parametrize("duration", [0.25, 1.0, 3.0])
def test_quintic_meets_its_boundary_conditions(boundary, duration):
    p0, v0, a0, p1, v1, a1 = boundary
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, duration)
    polynomial = np.polynomial.Polynomial(c)
    for value, (start, end) in zip((polynomial, polynomial.deriv(), polynomial.deriv(2)),
                                   ((p0, p1), (v0, v1), (a0, a1)), strict=True):
        assert value(0.0) == pytest.approx(start, abs=1e-12)
        assert value(duration) == pytest.approx(end, abs=1e-9)


# ----------------------------------------------------------------------------- criterion


def test_scalar_acceleration_is_the_admissible_direction_times_the_magnitude():
    robot = FiveBar.paper_prototype()
    legs = paper_legs()
    legs = [_with_crossing(legs[0], acceleration=2.05), _with_crossing(legs[1], acceleration=1.0)]
    plan = CrossingTrajectory(robot, legs)
    for crossing, magnitude in zip(plan.crossings, (2.05, 1.0), strict=True):
        locus_point = plan.project_on_locus(crossing.point)
        q = robot.inverse_geometry(locus_point)
        A, _ = robot.kinematic_matrices(locus_point, q)
        direction = crossing.admissible_direction
        # Orthogonal to ker A: ‖A d‖ is the larger singular value; oriented elbow 1 → 2.
        np.testing.assert_allclose(np.linalg.norm(A @ direction),
                                   np.linalg.svd(A, compute_uv=False)[0], rtol=1e-9)
        e1, e2 = robot.elbows(q)
        assert (e2 - e1) @ direction > 0.0
        np.testing.assert_allclose(crossing.acceleration, magnitude * direction, rtol=1e-15)
        np.testing.assert_allclose(plan.cartesian(crossing.time)[2], magnitude * direction,
                                   rtol=1e-12)
        assert crossing.criterion_angle_deg == 0.0
    np.testing.assert_allclose(plan.crossing_times, [0.35, 1.15], atol=5e-3)


@pytest.mark.parametrize("degrees", [10.0, -10.0, 2.5])
def test_acceleration_off_the_admissible_direction_is_refused(degrees):
    robot = FiveBar.paper_prototype()
    probe = CrossingTrajectory(robot, paper_legs())
    direction = probe.crossings[0].admissible_direction
    angle = math.radians(degrees)
    rotation = np.array([[math.cos(angle), -math.sin(angle)],
                         [math.sin(angle), math.cos(angle)]])
    acceleration = 2.05 * rotation @ direction
    legs = paper_legs()
    legs[0] = _with_crossing(legs[0], acceleration=tuple(acceleration))
    with pytest.raises(TrajectoryError, match=rf"leg 1 crossing: acceleration .* is "
                                              rf"{abs(degrees):.2f}° off the admissible "
                                              r"direction .*limit 1\.00°"):
        CrossingTrajectory(robot, legs)
    # A looser tolerance accepts it and reports the angle.
    loose = CrossingTrajectory(robot, legs, criterion_tolerance_deg=abs(degrees) + 0.1)
    assert loose.crossings[0].criterion_angle_deg == pytest.approx(abs(degrees), abs=1e-9)


def _leg1(**changes):
    return _with_crossing(paper_legs()[0], **changes)


@pytest.mark.parametrize("legs, message", [
    ([], "at least one leg"),
    ([Leg(start=(0.0, 0.15), end=(0.3, 0.3), duration=0.7)],
     r"leg 1 end.*point x = \(0\.3, 0\.3\) m is out of reach"),
    ([Leg(start=(0.3, 0.3), end=(0.0, 0.15), duration=0.7)],
     r"leg 1 start.*point x = \(0\.3, 0\.3\) m is out of reach"),
    ([Leg(start=(0.03, 0.003), end=(0.09, 0.003), duration=0.5)],  # passes over A21
     r"comes within a Type 1 singularity .* below the margin 0\.05"),
    ([Leg(start=(-0.09, 0.003), end=(-0.03, 0.003), duration=0.5)],  # passes over A11
     r"at t = 0\.2\d+ s the path x = .* comes within a Type 1 singularity"),
    ([Leg(start=(0.0, 0.15), end=(0.0, 0.02), duration=0.7)],
     r"leg 1 crosses the Type 2 locus 1 times .* planned 0"),
    ([_leg1(point=(0.0, 0.1))], r"leg 1 crossing: point \[0\.  0\.1\] is .* mm from the Type 2 "
                                r"locus .* limit 1\.000 mm"),
    ([_leg1(time=0.05)], r"leg 1 crossing: window \[-0\.05, 0\.15\] s must lie strictly inside "
                         r"the leg \[0, 0\.7\] s"),
    ([_leg1(time=0.65)], r"window \[0\.55, 0\.75\] s must lie strictly inside"),
    ([_leg1(half_window=0.0)], "half_window must be positive"),
    ([_leg1(point=(0.3, 0.3))], r"leg 1 crossing point.*out of reach"),
    ([_leg1(velocity=(0.0, math.nan))], "leg 1 crossing velocity must be a finite 2-vector"),
    ([_leg1(acceleration=(2.0, -0.469))], r"off the admissible direction"),
    ([Leg(start=(0.0, 0.15), end=(0.0, 0.1), duration=0.0)], "duration must be positive"),
    ([Leg(start=(0.0, 0.15), end=(0.02, 0.12), duration=0.5),
      Leg(start=(0.0, 0.12), end=(0.0, 0.15), duration=0.5)], r"leg 2 starts at .* leg 1 ended"),
])
def test_bad_legs_are_refused(legs, message):
    with pytest.raises(TrajectoryError, match=message):
        CrossingTrajectory(FiveBar.paper_prototype(), legs)


def test_crossing_outside_its_window_is_refused():
    """A slow crossing velocity moves the sign change of det A out of a short window."""
    legs = [_leg1(half_window=0.004, velocity=(0.0, -0.05))]
    with pytest.raises(TrajectoryError, match=r"leg 1 crosses the Type 2 locus at t = .* "
                                              r"outside its crossing window"):
        CrossingTrajectory(FiveBar.paper_prototype(), legs)


def test_projection_on_the_locus(plan):
    robot = plan.robot
    locus = np.vstack(robot.type2_locus(samples=4000))
    for start in (S, (-0.05, 0.07), (0.03, 0.06), (0.0, 0.1)):
        x = plan.project_on_locus(start)
        assert robot.type2_measures(x, robot.inverse_geometry(x)).inverse_condition < 1e-12
        # (Nearly) the nearest locus point: Newton steps along ∇ det A are exact to first
        # order in the distance, compared with a dense sampling of the locus.
        distance = np.linalg.norm(np.subtract(start, x))
        nearest = np.linalg.norm(locus - start, axis=1).min()
        assert distance <= 1.01 * nearest + 1e-5


@pytest.mark.parametrize("scale", [0.8, 2.0, 3.0])
def test_a_time_scaled_plan_is_the_plan_at_t_over_s(plan, scale):
    """Closed form: x_s(t) = x(t/s), ẋ_s = ẋ/s, ẍ_s = ẍ/s² at every time (each piece is a
    polynomial fixed by its end states), the crossings at s times their times; the second
    leg's acceleration given as a scalar along the admissible line scales as a vector
    does."""
    robot = FiveBar.paper_prototype()
    legs = paper_legs()
    second = legs[1].crossing
    line = plan.crossings[1].admissible_direction
    magnitude = float(np.dot(np.asarray(second.acceleration), line))
    legs[1] = dataclasses.replace(legs[1], crossing=dataclasses.replace(
        second, acceleration=magnitude))
    plan = CrossingTrajectory(robot=robot, legs=legs)
    scaled = CrossingTrajectory(robot=robot, legs=[time_scaled(leg, scale) for leg in legs])
    assert scaled.duration == pytest.approx(scale * plan.duration)
    np.testing.assert_allclose(scaled.crossing_times, np.multiply(plan.crossing_times, scale),
                               atol=2e-4 * scale)
    for t in np.linspace(0.0, plan.duration, 57):
        x, x_dot, x_ddot = plan.cartesian(t)
        xs, xs_dot, xs_ddot = scaled.cartesian(scale * t)
        np.testing.assert_allclose(xs, x, atol=1e-12)
        np.testing.assert_allclose(xs_dot, x_dot / scale, atol=1e-10)
        np.testing.assert_allclose(xs_ddot, x_ddot / scale**2, atol=1e-8)


@pytest.mark.parametrize("scale", [0.0, -1.0, math.inf, math.nan])
def test_a_time_scale_that_is_not_a_positive_factor_is_refused(scale):
    with pytest.raises(TrajectoryError, match="time scale = .* must be a finite factor > 0"):
        time_scaled(paper_legs()[0], scale)
