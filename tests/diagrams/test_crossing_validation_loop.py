"""Closed loop: the validator confirms successful crossings without changing the run,
flags a bounce-back, the supervisor holds the end-effector in the actual mode, and under
replan attempts the crossing again, slower, validated from the joints (the plant's mode
only compared)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from blocks.crossing_supervisor import CrossingSupervisor
from diagrams.campaign import load_campaign
from diagrams.mechanisms import load_scenario_file, mechanism_of
from diagrams.simulation import simulate
from models.config.campaign import expand_campaign
from models.mechanisms.five_bar import FiveBar
from models.planning.hold import PROFILE_PEAK_ACCELERATION
from models.planning.trajectory import CrossingTrajectory, Leg, paper_legs, time_scaled

CAMPAIGN = (Path(__file__).resolve().parents[2] / "models" / "scenarios" / "campaigns"
            / "crossing_validation.yaml")

BOUNCE = Path(__file__).with_name("bounce_back.yaml")


@pytest.fixture(scope="module")
def runs():
    return {"paper": simulate(load_scenario_file(overrides=["supervisor.validation=true"])),
            "paper_without_validator": simulate(load_scenario_file()),
            **{reaction: simulate(load_scenario_file(
                BOUNCE, overrides=[f"supervisor.reaction={reaction}"]))
               for reaction in ("none", "hold")},
            # The same bounce-back under the low-gain controller (ω = 12 rad/s): the robot
            # still moves at 0.21 m/s when the failure is found.
            "hold_low_gain": simulate(load_scenario_file(
                BOUNCE, overrides=["controller.natural_frequency=12.0"]))}


def test_successful_crossings_are_validated_and_metrics_unchanged(runs):
    metrics = runs["paper"].metrics
    assert metrics["success"] and metrics["failure"] is None
    assert metrics["crossing_times"] == pytest.approx([0.3465, 1.1484], abs=1e-4)
    assert metrics["peak_torque_Nm"] == pytest.approx(2.4667, abs=1e-4)
    assert metrics["max_joint_error_rad"] == pytest.approx(5.015e-3, abs=1e-5)
    without = runs["paper_without_validator"].metrics
    assert "crossing_validation" not in without  # off by default: today's loop
    for key in ("crossing_times", "max_joint_error_rad", "peak_torque_Nm", "success"):
        assert metrics[key] == without[key]
    for record in metrics["crossing_validation"]:
        assert record["validated"] and record["validated_mode"] == record["true_mode"]
        assert record["validated_mode"] == record["planned_mode"]
        assert 0.0 < record["latency_s"] <= 0.05 and record["confidence"] > 0.9999


@pytest.mark.parametrize("reaction", ["none", "hold"])
def test_bounce_back_is_flagged_with_the_true_mode(runs, reaction):
    metrics = runs[reaction].metrics
    first, second = metrics["crossing_validation"]
    assert first["validated"] and first["validated_mode"] == first["true_mode"] == -1
    assert second["validated"] is False
    assert second["validated_mode"] == second["true_mode"] == -1
    assert second["latency_s"] <= 0.05
    assert "crossing 2 not validated" in metrics["failure"] and not metrics["success"]


def test_hold_keeps_the_end_effector_where_the_failure_was_found(runs):
    log = runs["hold"].log
    state = log["supervisor_state"][-1]
    assert state[0] == 1.0 and state[4] == -1.0
    after = log["t"] >= state[1]
    drift = np.linalg.norm(log["end_effector_state"][after, :2] - state[2:4], axis=1)
    assert drift.max() < 5e-3 and drift[-1] < 5e-4  # back at the detection point
    assert np.abs(log["actuation"][after]).max() < 5.0
    assert "supervisor held the end-effector" in runs["hold"].metrics["failure"]


def test_without_a_reaction_the_loop_is_todays(runs):
    """reaction none: no supervisor in the diagram, the plan is tracked."""
    closed_loop = runs["none"].closed_loop
    assert not closed_loop.diagram.HasSubsystemNamed("crossing_supervisor")
    assert closed_loop.diagram.HasSubsystemNamed("crossing_validator")
    assert "no reaction" in runs["none"].metrics["failure"]
    assert runs["none"].metrics["final_position_error_m"] > 0.05


def _drift(log):
    state = log["supervisor_state"][-1]
    after = log["t"] >= state[1]
    return (np.linalg.norm(log["end_effector_state"][after, :2] - state[2:4], axis=1),
            np.abs(log["actuation"][after]).max())


@pytest.mark.slow
def test_low_gain_hold_stops_smoothly_and_returns_to_the_detection_point(runs):
    """ω = 12 rad/s, the robot at 0.21 m/s at the detection: the hold's reference
    (deceleration ≤ 200 rad/s²) goes out less than 3 mm and ends within 0.5 mm of the
    detection point (measured 2.3 and 0.21 mm; a reference that only braked parked the
    robot 2.2 mm away, the step to standstill 4.0 mm away after a 4.4 mm overshoot), at
    rest, torque bounded."""
    log = runs["hold_low_gain"].log
    metrics = runs["hold_low_gain"].metrics
    assert "crossing 2 not validated" in metrics["failure"]
    assert np.linalg.norm(log["end_effector_state"][
        np.searchsorted(log["t"], log["supervisor_state"][-1, 1]), 2:]) > 0.15
    drift, torque = _drift(log)
    assert drift[-1] < 5e-4 and drift.max() < 3e-3
    assert np.linalg.norm(log["end_effector_state"][-1, 2:]) < 1e-3
    assert torque < 4.0


ROBOT = FiveBar.paper_prototype()


def _supervisor_context(supervisor, *, q, q_dot=(0.0, 0.0), validated=0.0, mode=0.0,
                        window=1.0, t=0.0):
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


def _step(supervisor, context):
    update = supervisor.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update.get_vector().CopyToVector())


def test_stop_reference_starts_at_the_measured_velocity_and_decelerates_boundedly():
    supervisor = CrossingSupervisor(robot=ROBOT, reaction="hold", stop_deceleration=200.0)
    q, q_dot = ROBOT.inverse_geometry([-0.03, 0.12]), np.array([1.5, -0.6])
    context = _supervisor_context(supervisor, q=q, q_dot=q_dot, validated=-1, mode=1, t=0.4)
    _step(supervisor, context)
    state = supervisor.GetOutputPort("supervisor_state").Eval(context)
    assert state[0] == 1.0 and state[1] == 0.4 and state[4] == 1.0
    np.testing.assert_allclose(state[2:4], ROBOT.forward_geometry(q, 1))
    duration = state[10]
    assert duration == pytest.approx(PROFILE_PEAK_ACCELERATION * 1.5 / 200.0)
    times = 0.4 + np.linspace(0.0, 1.2 * duration, 241)
    refs = [supervisor.stop_reference(state, t) for t in times]
    positions = np.array([r[0] for r in refs])
    np.testing.assert_allclose(refs[0][1], q_dot)
    np.testing.assert_allclose(refs[0][2], 0.0, atol=1e-12)
    assert np.abs([r[2] for r in refs]).max() <= 200.0 * (1 + 1e-9)
    np.testing.assert_allclose(positions[-1], q)  # back where the failure was found
    np.testing.assert_allclose(refs[-1][1], 0.0, atol=1e-12)
    # Velocity consistent with the positions (finite differences).
    np.testing.assert_allclose(np.gradient(positions, times, axis=0)[1:-1],
                               np.array([r[1] for r in refs])[1:-1], atol=2e-2)


def test_stop_restarts_in_the_new_mode_when_the_robot_runs_through_the_locus():
    supervisor = CrossingSupervisor(robot=ROBOT, reaction="hold")
    q = ROBOT.inverse_geometry([-0.03, 0.12])
    context = _supervisor_context(supervisor, q=q, q_dot=[0.5, 0.0], validated=-1, mode=1)
    _step(supervisor, context)
    first = supervisor.GetOutputPort("supervisor_state").Eval(context).copy()
    # Undecided near the locus: nothing changes.
    supervisor.GetInputPort("validated_assembly_mode").FixValue(context, [0.0])
    context.SetTime(0.05)
    _step(supervisor, context)
    np.testing.assert_array_equal(supervisor.GetOutputPort("supervisor_state").Eval(context),
                                  first)
    supervisor.GetInputPort("validated_assembly_mode").FixValue(context, [-1.0])
    supervisor.GetInputPort("measured_joint_state").FixValue(context,
                                                             np.r_[q + 0.01, -0.2, 0.1])
    context.SetTime(0.1)
    _step(supervisor, context)
    second = supervisor.GetOutputPort("supervisor_state").Eval(context)
    assert second[4] == -1.0 and second[5] == 0.1 and second[1] == first[1]
    np.testing.assert_array_equal(second[2:4], first[2:4])     # the detection point stays
    np.testing.assert_allclose(second[6:8], q + 0.01)
    # The new stop starts from the restart's measured state and comes back to it.
    start = supervisor.stop_reference(second, 0.1)
    np.testing.assert_allclose(np.r_[start[0], start[1]], np.r_[q + 0.01, -0.2, 0.1])
    assert second[10] == pytest.approx(PROFILE_PEAK_ACCELERATION * 0.2 / 200.0)
    np.testing.assert_allclose(supervisor.stop_reference(second, 0.1 + second[10])[0], q + 0.01)
    np.testing.assert_allclose(supervisor.stop_reference(second, 0.5)[0], q + 0.01)


@pytest.mark.slow
def test_a_slow_second_crossing_is_validated_within_50_ms_of_its_window():
    """Campaign run 0073 (ω = 12 rad/s, the controller's model wrong by up to 10 %, its
    friction ×0.8…1.2): the second crossing lags the plan by 39 ms, near the robot's
    slowest; with the inertia error as white noise per block and the model's errors
    relearned after each visit of the locus it was validated 56 ms after its window. The
    inertial nuisance carried across the locus decides it within 50 ms, correctly."""
    run = next(r for r in expand_campaign(load_campaign(CAMPAIGN)) if r.run_id == "0073")
    metrics = simulate(load_scenario_file(text=run.scenario_yaml)).metrics
    # Both crossings inside their windows (the run misses its last leg's end by 6.5 mm
    # under these gains, which is not the validator's business).
    assert len(metrics["crossing_times"]) == 2 and "not validated" not in metrics["failure"]
    for t, record in zip(metrics["crossing_times"], metrics["crossing_validation"],
                         strict=True):
        assert record["window_s"][0] <= t <= record["window_s"][1]
    assert metrics["crossing_times"][1] - metrics["planned_crossing_times"][1] > 0.035
    for record in metrics["crossing_validation"]:
        assert record["validated"] and record["validated_mode"] == record["true_mode"]
    assert metrics["crossing_validation"][1]["latency_s"] <= 0.05


@pytest.mark.slow
def test_a_hold_far_from_the_abandoned_plan_is_not_a_divergence():
    """Campaign run 0067 (ε = 0.02, ω = 12 rad/s): the first crossing bounces back and is
    declared failed 25 ms before its window's end; the held joints end more than 1 rad
    (``simulation.max_joint_error_rad``) from the plan they abandoned. The divergence guard
    measures the error against the hold, so the run goes on to its end (it stopped at
    0.88 s when the guard read the plan) and the second window is decided too."""
    run = next(r for r in expand_campaign(load_campaign(CAMPAIGN)) if r.run_id == "0067")
    result = simulate(load_scenario_file(text=run.scenario_yaml))
    log, metrics = result.log, result.metrics
    assert metrics["simulated_time_s"] == pytest.approx(1.6)
    assert "stopped" not in metrics["failure"]
    first, second = metrics["crossing_validation"]
    assert first["early"] and first["latency_s"] < 0 and first["validated"] is False
    assert second["validated_mode"] == second["true_mode"]
    plan_error = np.abs(log["desired_state"][:, :2] - log["joint_state"][:, :2]).max()
    assert plan_error > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("cue", ["reckoned", "ballistic"])
def test_a_late_crossing_is_validated_as_the_robot_leaves_the_locus(cue):
    """Campaign run 0153 (ε = 0.1, ω = 12 rad/s, model 2-20 % off, 2^17 counts, one sample
    of delay): the soft loop crosses the locus 16 ms before its second window ends and
    leaves the ambiguous region a few ms after it. The cue reckoned through the region
    (eq. 5b) validates the crossing as it leaves, within 10 ms of the window's end; the
    ballistic cue (eq. 5, at most half the threshold) leaves it to the blocks' inertial
    contrast, which builds slowly after a slow crossing: 77 ms. Same mode either way."""
    run = next(r for r in expand_campaign(load_campaign(CAMPAIGN)) if r.run_id == "0153")
    metrics = simulate(load_scenario_file(text=run.scenario_yaml, overrides=[
        f"supervisor.kinematic_cue={cue}", "simulation.duration=1.35"])).metrics
    second = metrics["crossing_validation"][1]
    assert second["validated"] and second["validated_mode"] == second["true_mode"] == 1
    if cue == "reckoned":
        assert 0.0 < second["latency_s"] <= 0.01
    else:
        assert second["latency_s"] == pytest.approx(0.077, abs=2e-3)


@pytest.mark.parametrize("uncertainty, cue, reckoned", [
    ("{}", "auto", True),
    ("{geometry: 0.0002, encoder_offset: 0.000872665}", "auto", False),
    ("{geometry: 0.0002, encoder_offset: 0.000872665}", "reckoned", True),
    ("{}", "ballistic", False),
])
def test_the_kinematic_cue_key_sets_the_validators_cue(uncertainty, cue, reckoned):
    """``supervisor.kinematic_cue``: ``auto`` is the reckoned cue without calibration
    bounds and the ballistic one with them; the declared bounds reach the validator's
    settings either way (they widen the reckoned cue where it is asked for)."""
    setup = load_scenario_file(text="controller: {model_robot: {}, uncertainty: "
                               + uncertainty + "}\nsupervisor: {validation: true, "
                               f"kinematic_cue: {cue}}}\n").validate()
    validator = mechanism_of(setup).build(setup).subsystem("crossing_validator")
    settings = validator.settings
    assert (settings.reckoning_llr_limit > 0.0) is reckoned
    declared = setup.controller.uncertainty
    assert (settings.calibration_geometry, settings.calibration_encoder_offset) == (
        declared.geometry, declared.encoder_offset)


# Draw 0 of calibration_robustness (seed 2017): geometry within 0.2 mm of the nominal
# model's, encoder zeros within 0.05°. Along the joints of the robot's crossing the model's
# locus margin stays above 0.3 mm: its 1/κ gate never restarts the test, and at the second
# crossing the evidence of the leg before it (the unplanned mode by then) declares the
# crossing failed before its window ends, though the robot crossed.
CALIBRATION_ERROR = """
robot: {base_joints: [[-0.05906915650010897, -2.3233419161650917e-05],
                      [0.05905769403447004, 0.00017790178699189746]],
        proximal_lengths: [0.08993390506962798, 0.08989180825574883],
        distal_lengths: [0.09004342589514416, 0.08981236505863562]}
sensors: {encoder_counts_per_revolution: 131072,
          encoder_offsets: [-3.67068276402704e-05, 0.0004615062645033078]}
supervisor: {validation: true}
"""


@pytest.mark.slow
@pytest.mark.parametrize("uncertainty, wrong", [
    ("{}", True),
    ("{geometry: 0.0002, encoder_offset: 0.000872665}", False),
])
def test_declared_calibration_bounds_keep_the_validator_right(uncertainty, wrong):
    """With the calibration bounds declared, samples whose model margin is within their
    tolerance restart the test (the robot may be on its own locus there) and both
    crossings are validated with the true mode within 50 ms; without them the second is
    declared failed with the wrong mode."""
    metrics = simulate(load_scenario_file(
        text=CALIBRATION_ERROR + "controller: {model_robot: {}, uncertainty: "
        + uncertainty + "}\n")).metrics
    records = metrics["crossing_validation"]
    assert [r["true_mode"] for r in records] == [r["planned_mode"] for r in records]
    if wrong:
        assert records[1]["validated_mode"] != records[1]["true_mode"]
    else:
        assert all(r["validated_mode"] == r["true_mode"] for r in records)
        assert all(0.0 < r["latency_s"] <= 0.05 for r in records)


# reaction: replan: the supervisor stops the robot, then attempts the failed crossing
# again, slower, and validates the attempt from the joints.
PLAN = CrossingTrajectory(robot=ROBOT, legs=paper_legs())


def _step_at(supervisor, context, t):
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
    context = _supervisor_context(supervisor, q=q, q_dot=(0.4, -0.2), validated=-1.0,
                                  mode=-1.0, t=1.2)
    state = _step_at(supervisor, context, 1.2)
    assert state[0] == 1.0 and state[13] == 1.0 and state[11] == 0.0
    assert supervisor.GetOutputPort("law_selection").Eval(context)[0] == 0.0  # the plan's law
    np.testing.assert_array_equal(
        supervisor.GetOutputPort("desired_end_effector_state").Eval(context),
        [0.1, 0.2, 0.3, 0.4])  # the plan's while stopping, as for the hold
    # Still stopping: no retry before the stop's end.
    _fix(supervisor, context, measured_joint_state=np.r_[q, 0.0, 0.0])
    np.testing.assert_array_equal(_step_at(supervisor, context, 1.2 + 0.5 * state[10]), state)
    t_r = 1.2 + state[10] + 0.001
    retry = _step_at(supervisor, context, t_r)
    assert retry[0] == 2.0 and retry[11] == 1.0 and retry[12] == t_r and retry[14] == 0.0
    assert supervisor.GetOutputPort("law_selection").Eval(context)[0] == 1.0  # the retry's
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
    np.testing.assert_array_equal(_step_at(supervisor, context, end - 0.01), retry)  # in window
    # The verdict: the planned mode (+1) counts; the old one (−1) stops the robot again.
    _fix(supervisor, context, validated_assembly_mode=1.0)
    crossed = _step_at(supervisor, context.Clone(), end)
    assert crossed[0] == 2.0 and crossed[14] == 1.0 and crossed[15] == end
    _fix(supervisor, context, validated_assembly_mode=-1.0,
         measured_joint_state=np.r_[q + 0.01, 0.3, 0.1])
    again = _step_at(supervisor, context, end)
    assert again[0] == 1.0 and again[1] == end and again[4] == -1.0 and again[14] == 0.0
    np.testing.assert_allclose(again[2:4], ROBOT.forward_geometry(q + 0.01, -1))
    # No retry left (max_retries = 1): held, with the retry's law.
    np.testing.assert_array_equal(_step_at(supervisor, context, end + again[10] + 0.01), again)
    assert supervisor.GetOutputPort("law_selection").Eval(context)[0] == 1.0


def _at(context, t):
    context.SetTime(t)
    return context


def test_a_retry_the_planner_refuses_leaves_the_robot_held():
    """Resting on the other side of the locus than the failed leg's start, the retry would
    cross twice: the planner refuses it, the supervisor keeps holding and says why."""
    supervisor = CrossingSupervisor(robot=ROBOT, reaction="replan", plan=PLAN)
    q = ROBOT.inverse_geometry([-0.048, 0.10])  # above the locus, in mode +1
    context = _supervisor_context(supervisor, q=q, validated=-1.0, mode=1.0, window=1.0, t=1.25)
    state = _step_at(supervisor, context, 1.25)
    held = _step_at(supervisor, context, 1.26)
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
    assert 0.0 <= retry["verdict_time_s"] - retry["windows_s"][0][1] <= 0.05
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


@pytest.mark.slow
def test_a_bounce_back_is_crossed_when_the_retry_widens_the_blend_band():
    """Campaign run 0010 (ε = ε_s = 0.02 under model error, ω = 30 rad/s, no torque limit):
    the slower retry with the controller's ε bounces back again; with
    supervisor.retry_epsilon = retry_epsilon_s = 0.1 (the controller switches to that law
    at the retry's start, law_selection) the same retry crosses, is validated from the
    joints (the plant agrees), needs a fraction of the torque, and ends at the plan's end."""
    runs = {label: _campaign_run("0010", reaction="replan", **keys) for label, keys in (
        ("controller's ε", {}), ("ε = 0.1", {"retry_epsilon": 0.1, "retry_epsilon_s": 0.1}))}
    same, widened = (runs[label].metrics["retry"] for label in runs)
    assert same["outcome"] == "failed" and same["true_mode_at_verdict"] == -1
    assert (same["epsilon"], same["epsilon_s"]) == (0.02, 0.02)
    assert widened["outcome"] == "crossed" and widened["true_mode_at_verdict"] == 1
    assert (widened["epsilon"], widened["epsilon_s"]) == (0.1, 0.1)
    assert widened["peak_torque_Nm"] < 0.5 * same["peak_torque_Nm"]
    log = runs["ε = 0.1"].log
    assert int(log["assembly_mode"][-1, 0]) == 1
    np.testing.assert_allclose(log["end_effector_state"][-1, :2], (0.0, 0.15), atol=1e-3)
    # Before the retry the loop is the one with the controller's ε, bit for bit.
    before = log["t"] < widened["start_time_s"]
    np.testing.assert_array_equal(log["actuation"][before],
                                  runs["controller's ε"].log["actuation"][before])


@pytest.mark.slow
def test_a_soft_loop_that_failed_is_retried_stiffer():
    """Campaign run 0011 (ε = 0.02 under model error, ω = 12 rad/s): the retry with the
    controller's law bounces back and is held (the test above); so does one at ε = 0.1
    (the retry study). With supervisor.retry_natural_frequency = 30 rad/s as well the same
    retry crosses, is validated from the joints (the plant agrees) and ends at the plan's
    end point, within about the torque of the paper's crossings."""
    result = _campaign_run("0011", reaction="replan", retry_epsilon=0.1, retry_epsilon_s=0.1,
                           retry_natural_frequency=30.0)
    retry, log = result.metrics["retry"], result.log
    assert (retry["epsilon"], retry["epsilon_s"], retry["natural_frequency"]) == (0.1, 0.1, 30.0)
    assert retry["outcome"] == "crossed" and retry["true_mode_at_verdict"] == 1
    assert retry["peak_torque_Nm"] < 2.0
    assert int(log["assembly_mode"][-1, 0]) == 1
    np.testing.assert_allclose(log["end_effector_state"][-1, :2], (0.0, 0.15), atol=1e-3)
