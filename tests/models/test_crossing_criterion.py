"""The generalized crossing criterion (eqs. 17-18) of the planner: at a Type 2 point the
wrench along ker A vanishes whatever the torques, so the forward dynamics itself draws the
line of admissible accelerations; the planner's line must be that line, reduce to eq. (59)
for the paper's robot, and refuse what is off it or beyond the torque limit."""

import math
from dataclasses import replace

import numpy as np
import pytest

from models.config.scenario import SCENARIO_DIRECTORY, load_scenario
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import Crossing, CrossingTrajectory, Leg, TrajectoryError

VERTICAL = FiveBar.vertical_prototype()
ROBOTS = {
    "vertical": VERTICAL,
    "vertical_tilted_gravity": replace(VERTICAL, gravity=(3.0, -9.3)),
    "paper": FiveBar.paper_prototype(),
}
VERTICAL_S = (0.06, 0.17860571)


def _locus_points(robot, count=6):
    points = [x for line in robot.type2_locus(samples=400) for x in line[::20]
              if robot.type1_proximity(x) > 0.1]
    assert len(points) >= count
    return points[:: max(1, len(points) // count)][:count]


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_on_the_locus_lies_on_the_criterion_line(name):
    """On the locus, ``row·ẍ + offset = 0`` for every torque: the criterion is what the
    plant's own dynamics impose there (independent oracle: FiveBar.forward_dynamics)."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(17)
    for x in _locus_points(robot):
        planner = CrossingTrajectory.__new__(CrossingTrajectory)
        planner.robot = robot
        x = planner.project_on_locus(x)
        for _ in range(3):
            x_dot, tau = rng.normal(0.0, 0.4, 2), rng.normal(0.0, 1.5, 2)
            row, offset, n = robot.type2_criterion(x, x_dot)
            x_ddot = robot.forward_dynamics(x, x_dot, tau)
            scale = np.abs(row).max() * np.abs(x_ddot).max() + abs(offset)
            assert abs(row @ x_ddot + offset) < 1e-7 * scale
            assert row @ n > 0.0


def test_paper_criterion_is_eq59_exactly():
    robot = ROBOTS["paper"]
    for x in _locus_points(robot):
        row, offset, n = robot.type2_criterion(x, np.array([0.1, -0.3]))
        assert offset == 0.0
        np.testing.assert_array_equal(row, robot.end_effector_mass * n)


def _leg(robot, velocity, acceleration, point=VERTICAL_S):
    return Leg(start=(0.06, 0.10), end=(0.06, 0.32), duration=0.8,
               crossing=Crossing(point=point, time=0.24, half_window=0.02, velocity=velocity,
                                 acceleration=acceleration))


@pytest.mark.parametrize("speed", [0.6, 0.9, 1.2])
@pytest.mark.parametrize("magnitude", [-2.0, 0.0, 1.5])
def test_planned_acceleration_is_on_the_line_and_the_crossing_torque_produces_it(speed,
                                                                                 magnitude):
    plan = CrossingTrajectory(VERTICAL, [_leg(VERTICAL, (0.0, speed), magnitude)])
    crossing = plan.crossings[0]
    x_ddot = crossing.acceleration
    np.testing.assert_allclose(x_ddot, crossing.admissible_offset
                               + magnitude * crossing.admissible_direction, rtol=1e-15)
    row, offset, _ = VERTICAL.type2_criterion(crossing.locus_point, crossing.velocity)
    assert abs(row @ x_ddot + offset) < 1e-9 * abs(offset)
    # Gravity and the distal links' inertia move the line off the origin.
    assert np.linalg.norm(crossing.admissible_offset) > 5.0
    # The torque the planner reports moves the plant with exactly that acceleration.
    np.testing.assert_allclose(
        VERTICAL.forward_dynamics(crossing.locus_point, crossing.velocity,
                                  crossing.crossing_torque), x_ddot, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(plan.cartesian(crossing.time)[2], x_ddot, rtol=1e-12)


def test_the_line_depends_on_the_crossing_velocity():
    offsets = [VERTICAL.type2_criterion(np.array(VERTICAL_S), np.array(v))[1]
               for v in ((0.0, 0.0), (0.0, 0.9), (0.4, 0.9))]
    assert offsets[1] != pytest.approx(offsets[0], rel=1e-3)
    assert offsets[2] != pytest.approx(offsets[1], rel=1e-3)


@pytest.mark.parametrize("degrees", [3.0, -8.0])
def test_vector_off_the_line_is_refused_with_value_and_limit(degrees):
    plan = CrossingTrajectory(VERTICAL, [_leg(VERTICAL, (0.0, 0.9), 1.0)])
    crossing = plan.crossings[0]
    angle = math.radians(degrees)
    rotation = np.array([[math.cos(angle), -math.sin(angle)],
                         [math.sin(angle), math.cos(angle)]])
    relative = crossing.acceleration - crossing.admissible_offset
    off_line = crossing.admissible_offset + rotation @ relative
    with pytest.raises(TrajectoryError, match=rf"{abs(degrees):.2f}° off the admissible "
                                              r"direction .* residual .* N\); limit 1\.00°"):
        CrossingTrajectory(VERTICAL, [_leg(VERTICAL, (0.0, 0.9), tuple(off_line))])
    # On the line, as a vector, it is accepted.
    accepted = CrossingTrajectory(VERTICAL, [_leg(VERTICAL, (0.0, 0.9),
                                                  tuple(crossing.acceleration))])
    assert accepted.crossings[0].criterion_angle_deg < 1e-6


def test_crossing_beyond_the_torque_limit_is_refused_naming_value_and_limit():
    with pytest.raises(TrajectoryError, match=r"needs \[.*\] N·m at the crossing, beyond the "
                                              r"torque limit 2 N·m \(on the admissible line, "
                                              r"magnitude .* m/s² needs none\)"):
        CrossingTrajectory(VERTICAL, [_leg(VERTICAL, (0.0, 0.9), 8.0)])
    # Without a stated limit the same plan is accepted.
    unlimited = replace(VERTICAL, torque_limit=None)
    plan = CrossingTrajectory(unlimited, [_leg(unlimited, (0.0, 0.9), 8.0)])
    assert np.abs(plan.crossings[0].crossing_torque).max() > 2.0


def test_shipped_vertical_scenario_plans_two_consistent_crossings():
    scenario = load_scenario(SCENARIO_DIRECTORY / "vertical_five_bar.yaml")
    setup = scenario.validate()
    assert setup.robot == VERTICAL
    plan = setup.trajectory
    assert len(plan.crossings) == 2
    for crossing in plan.crossings:
        assert abs(crossing.criterion_residual) < 1e-9
        assert np.abs(crossing.crossing_torque).max() <= VERTICAL.torque_limit


FOLD_ELBOW = np.array([0.06, math.sqrt(0.2**2 - 0.06**2)])
FOLD_S = FOLD_ELBOW + (0.0, -0.15)  # lowest point of the folded branch


def test_folded_branch_criterion_at_its_lowest_point():
    """The shipped vertical crossing: elbows coincident, ker A horizontal. By mirror
    symmetry the line of admissible accelerations is vertical through 0; the plant's own
    dynamics lie on it, and holding there costs 1.06 N·m: the proximal links' weight
    (0.39 N·m) plus half the hanging 22.4 N at the 0.06 m lever arm of the elbow."""
    plan = CrossingTrajectory(VERTICAL, [Leg(
        start=(0.06, 0.10), end=(0.06, 0.035), duration=1.0,
        crossing=Crossing(point=tuple(FOLD_S), time=0.5, half_window=0.02,
                          velocity=(0.0, -0.05), acceleration=0.0))])
    crossing = plan.crossings[0]
    np.testing.assert_allclose(crossing.locus_point, FOLD_S, atol=1e-12)
    np.testing.assert_allclose(crossing.admissible_offset, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(crossing.admissible_direction), (0.0, 1.0), atol=1e-12)
    q = VERTICAL.inverse_geometry(FOLD_S)
    np.testing.assert_allclose(VERTICAL.kinematic_matrices(FOLD_S, q)[0],
                               [[0.0, -0.15], [0.0, -0.15]], atol=1e-12)
    for tau in ((1.0, -1.0), (0.3, 0.8), (-2.0, 1.5)):
        x_ddot = VERTICAL.forward_dynamics(FOLD_S, crossing.velocity, tau)
        row, offset, _ = VERTICAL.type2_criterion(FOLD_S, crossing.velocity)
        assert abs(row @ x_ddot + offset) < 1e-9
    weight = 9.81 * (2 * 0.8925 + 0.5)
    lever = 0.2 * math.cos(math.radians(72.5424))
    hold = 1.2093 * 9.81 * 0.11 * math.cos(math.radians(72.5424)) + 0.5 * weight * lever
    at_rest = plan.crossings[0].crossing_torque  # at 0.05 m/s: the velocity terms are small
    assert hold == pytest.approx(1.064, abs=1e-3)
    np.testing.assert_allclose(np.abs(at_rest), hold, rtol=0.05)


def test_crossing_the_folded_branch_flips_the_assembly_mode_not_the_working_mode():
    """Above the fold the elbows stand apart one way, below the other way (they pass
    through each other); the inverse geometry of the working mode is continuous and the
    two forward-geometry solutions stay far apart (they do not merge at this locus)."""
    above, below = FOLD_S + (0.0, 0.002), FOLD_S - (0.0, 0.002)
    modes = [VERTICAL.assembly_mode(x) for x in (above, below)]
    assert modes[0] == -modes[1] != 0
    q_above, q_below = VERTICAL.inverse_geometry(above), VERTICAL.inverse_geometry(below)
    assert np.abs(q_above - q_below).max() < 0.07  # 16.7 rad per metre × 4 mm
    (e1a, e2a), (e1b, e2b) = VERTICAL.elbows(q_above), VERTICAL.elbows(q_below)
    assert (e2a[0] - e1a[0]) * (e2b[0] - e1b[0]) < 0.0
    for x, q in ((above, q_above), (below, q_below)):
        x_plus, x_minus, clamped = VERTICAL.forward_geometry_branches(q)
        assert not clamped and np.linalg.norm(x_plus - x_minus) > 0.29
        chosen = VERTICAL.forward_geometry(q, VERTICAL.assembly_mode(x))
        np.testing.assert_allclose(chosen, x, atol=1e-12)


def test_a_crossing_point_far_from_the_locus_is_refused_with_the_point():
    """On the folded circle but outside the arc the working mode reaches: det A ≠ 0 there
    and the nearest-point search leaves the workspace; the message names the given point."""
    point = (0.135, 0.0611)
    with pytest.raises(TrajectoryError, match=r"leg 1 crossing: point \[0\.135 +0\.0611\] is "
                                              r"not near the Type 2 locus of the working mode "
                                              r"\(1, -1\) \(det A = .* m² there"):
        CrossingTrajectory(VERTICAL, [Leg(start=(0.11, 0.09), end=point, duration=1.0,
                                          crossing=Crossing(point=point, time=0.5,
                                                            half_window=0.02,
                                                            velocity=(0.05, -0.05),
                                                            acceleration=0.0))])
