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
