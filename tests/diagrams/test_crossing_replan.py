"""reaction: replan: the supervisor stops the robot, then attempts the failed crossing again,
slower, and validates the attempt from the joints (the plant's mode only compared)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from blocks.crossing_supervisor import CrossingSupervisor
from diagrams.campaign import load_campaign
from diagrams.mechanisms import load_scenario_file
from diagrams.simulation import simulate
from models.config.campaign import expand_campaign
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import CrossingTrajectory, Leg, paper_legs, time_scaled

ROBOT = FiveBar.paper_prototype()
PLAN = CrossingTrajectory(robot=ROBOT, legs=paper_legs())
CAMPAIGN = (Path(__file__).resolve().parents[2] / "models" / "scenarios" / "campaigns"
            / "crossing_validation.yaml")


def _context(supervisor, *, q, q_dot=(0.0, 0.0), validated=0.0, mode=0.0, window=1.0,
             t=0.0):
    context = supervisor.CreateDefaultContext()
    context.SetTime(t)
    for name, value in (("desired_state", np.zeros(4)), ("desired_acceleration", np.zeros(2)),
                        ("estimated_end_effector_state", np.zeros(4)),
                        ("measured_joint_state", np.r_[q, q_dot]),
                        ("crossing_validated", [validated]), ("validated_assembly_mode", [mode]),
                        ("verdict_window", [window]),
                        ("desired_end_effector_state", [0.1, 0.2, 0.3, 0.4])):
        supervisor.GetInputPort(name).FixValue(context, np.asarray(value, float))
    return context


def _step(supervisor, context, t):
    context.SetTime(t)
    update = supervisor.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update.get_vector().CopyToVector())
    return supervisor.GetOutputPort("supervisor_state").Eval(context).copy()


def _fix(supervisor, context, **values):
    for name, value in values.items():
        supervisor.GetInputPort(name).FixValue(context, np.atleast_1d(np.asarray(value, float)))


def test_replan_stops_then_retries_the_failed_leg_slower_from_where_it_rests():
    """Crossing 2 found failed (mode −1 kept) at 1.2 s: the stop as for the hold; once back
    at rest, the retry is the second leg from rest at FG₋(q), 2× slower
    (models.planning.trajectory.time_scaled), its references start at the measured joints,
    and its window's verdict either counts (planned mode) or stops the robot again."""
    supervisor = CrossingSupervisor(robot=ROBOT, reaction="replan", plan=PLAN,
                                    retry_time_scale=2.0, max_retries=1)
    q = ROBOT.inverse_geometry([-0.037, 0.050])
    context = _context(supervisor, q=q, q_dot=(0.4, -0.2), validated=-1.0, mode=-1.0, t=1.2)
    state = _step(supervisor, context, 1.2)
    assert state[0] == 1.0 and state[13] == 1.0 and state[11] == 0.0
    np.testing.assert_array_equal(
        supervisor.GetOutputPort("desired_end_effector_state").Eval(context),
        [0.1, 0.2, 0.3, 0.4])  # the plan's while stopping, as for the hold
    # Still stopping: no retry before the stop's end.
    _fix(supervisor, context, measured_joint_state=np.r_[q, 0.0, 0.0])
    np.testing.assert_array_equal(_step(supervisor, context, 1.2 + 0.5 * state[10]), state)
    t_r = 1.2 + state[10] + 0.001
    retry = _step(supervisor, context, t_r)
    assert retry[0] == 2.0 and retry[11] == 1.0 and retry[12] == t_r and retry[14] == 0.0
    np.testing.assert_allclose(retry[2:4], ROBOT.forward_geometry(q, -1))
    expected = CrossingTrajectory(robot=ROBOT, legs=[time_scaled(Leg(
        start=tuple(retry[2:4]), end=PLAN.legs[1].end, duration=PLAN.legs[1].duration,
        crossing=PLAN.legs[1].crossing), 2.0)])
    plan = supervisor.retry_plan(retry)
    assert plan.duration == pytest.approx(1.4) and plan.crossings[0].window == pytest.approx(
        expected.crossings[0].window)
    for t in (0.0, 0.3, 0.9, 1.5):
        np.testing.assert_allclose(
            supervisor.GetOutputPort("desired_state").Eval(
                _at(context, t_r + t)), np.r_[expected.joint(t)[0], expected.joint(t)[1]],
            atol=1e-12)
    np.testing.assert_allclose(supervisor.GetOutputPort("desired_state").Eval(
        _at(context, t_r))[:2], q, atol=1e-9)  # starts where the robot rests
    np.testing.assert_allclose(
        supervisor.GetOutputPort("desired_end_effector_state").Eval(_at(context, t_r + 0.5)),
        np.r_[expected.cartesian(0.5)[0], expected.cartesian(0.5)[1]], atol=1e-12)
    end = t_r + plan.crossings[0].window[1]
    np.testing.assert_array_equal(_step(supervisor, context, end - 0.01), retry)  # in window
    # The verdict: the planned mode (+1) counts; the old one (−1) stops the robot again.
    _fix(supervisor, context, validated_assembly_mode=1.0)
    crossed = _step(supervisor, context.Clone(), end)
    assert crossed[0] == 2.0 and crossed[14] == 1.0 and crossed[15] == end
    _fix(supervisor, context, validated_assembly_mode=-1.0,
         measured_joint_state=np.r_[q + 0.01, 0.3, 0.1])
    again = _step(supervisor, context, end)
    assert again[0] == 1.0 and again[1] == end and again[4] == -1.0 and again[14] == 0.0
    np.testing.assert_allclose(again[2:4], ROBOT.forward_geometry(q + 0.01, -1))
    # No retry left (max_retries = 1): held.
    np.testing.assert_array_equal(_step(supervisor, context, end + again[10] + 0.01), again)


def _at(context, t):
    context.SetTime(t)
    return context


def test_a_retry_the_planner_refuses_leaves_the_robot_held():
    """Resting on the other side of the locus than the failed leg's start, the retry would
    cross twice: the planner refuses it, the supervisor keeps holding and says why."""
    supervisor = CrossingSupervisor(robot=ROBOT, reaction="replan", plan=PLAN)
    q = ROBOT.inverse_geometry([-0.048, 0.10])  # above the locus, in mode +1
    context = _context(supervisor, q=q, validated=-1.0, mode=1.0, window=1.0, t=1.25)
    state = _step(supervisor, context, 1.25)
    held = _step(supervisor, context, 1.26)
    assert held[0] == 1.0 and held[11] == 1.0 and np.isnan(held[12])
    message = supervisor.retry_plan(held)
    assert isinstance(message, str) and "the planner refused the retry" in message
    np.testing.assert_array_equal(held[4:11], state[4:11])  # the hold goes on


@pytest.mark.parametrize("keywords, match", [
    ({"reaction": "replan"}, "reaction = 'replan' needs the plan"),
    ({"reaction": "replan", "plan": PLAN, "retry_time_scale": 0.5}, "retry_time_scale = 0.5"),
    ({"reaction": "replan", "plan": PLAN, "max_retries": -1}, "max_retries = -1"),
])
def test_bad_replan_settings_are_refused(keywords, match):
    with pytest.raises(ValueError, match=match):
        CrossingSupervisor(robot=ROBOT, **keywords)


def _campaign_run(run_id: str, **supervisor) -> dict:
    run = next(r for r in expand_campaign(load_campaign(CAMPAIGN)) if r.run_id == run_id)
    scenario = yaml.safe_load(run.scenario_yaml)
    scenario["supervisor"].update(supervisor)
    scenario["simulation"]["duration"] = 3.2
    return simulate(load_scenario_file(text=yaml.safe_dump(scenario)))


@pytest.mark.slow
def test_a_crossing_the_torque_limit_prevented_is_crossed_on_the_slower_retry():
    """Campaign run 0004 (1 N·m torque limit, ε = 0.1, ω = 30 rad/s, model within 10 %):
    the second crossing bounces back. Under replan the robot stops, comes back, and the
    second leg run twice slower crosses within the same 1 N·m; the validator confirms it
    from the joints (the plant agrees) and the robot ends at the plan's end point."""
    result = _campaign_run("0004", reaction="replan")
    metrics, log = result.metrics, result.log
    retry = metrics["retry"]
    assert retry["outcome"] == "crossed" and retry["validated"] == 1
    assert retry["true_mode_at_verdict"] == 1 and int(log["assembly_mode"][-1, 0]) == 1
    assert retry["peak_torque_Nm"] <= 1.0 + 1e-9
    assert 0.0 < retry["verdict_time_s"] - retry["windows_s"][0][1] <= 0.05
    np.testing.assert_allclose(log["end_effector_state"][-1, :2], (0.0, 0.15), atol=1e-3)
    assert "attempted crossing 2 again" in metrics["failure"] and not metrics["success"]
    assert "its 1 crossing(s) validated" in metrics["failure"]


@pytest.mark.slow
def test_a_retry_that_bounces_back_again_is_held_where_it_was_found():
    """Campaign run 0011 (ε = 0.02 under model error, ω = 12 rad/s, no torque limit): the
    slower retry bounces back too; the validator finds it at the window's end and the
    robot is held there, in the mode it never left, with no further attempt
    (max_retries = 1)."""
    result = _campaign_run("0011", reaction="replan")
    metrics, log = result.metrics, result.log
    retry = metrics["retry"]
    assert retry["outcome"] == "failed" and retry["true_mode_at_verdict"] == -1
    state = log["supervisor_state"][-1]
    assert state[0] == 1.0 and state[11] == 1.0 and state[1] == retry["verdict_time_s"]
    after = log["t"] >= state[1]
    drift = np.linalg.norm(log["end_effector_state"][after, :2] - state[2:4], axis=1)
    assert drift[-1] < 1e-3 and int(log["assembly_mode"][-1, 0]) == -1
    assert "not validated at t =" in metrics["failure"].split("again from")[1]
