"""Closed loop: the validator confirms successful crossings without changing the run,
flags a bounce-back, and the supervisor holds the end-effector in the actual mode (the
plant's mode only compared)."""

import numpy as np
import pytest

from diagrams.mechanisms import load_scenario_file
from diagrams.simulation import simulate

BOUNCE = """
name: bounce
controller: {epsilon: 0.02, epsilon_s: 0.02,
             model_scale: {inertia: [1.1, 1.1], mass: 0.9, friction: 0.8}}
sensors: {encoder_counts_per_revolution: 131072, delay_samples: 1}
supervisor: {validation: true, reaction: REACTION}
"""


@pytest.fixture(scope="module")
def runs():
    return {"paper": simulate(load_scenario_file(overrides=["supervisor.validation=true"])),
            "paper_without_validator": simulate(load_scenario_file()),
            **{reaction: simulate(load_scenario_file(text=BOUNCE.replace("REACTION", reaction)))
               for reaction in ("none", "hold")}}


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
    assert drift.max() < 5e-3
    assert np.abs(log["actuation"][after]).max() < 5.0
    assert "supervisor held the end-effector" in runs["hold"].metrics["failure"]


def test_without_a_reaction_the_loop_is_todays(runs):
    """reaction none: no supervisor in the diagram, the plan is tracked."""
    closed_loop = runs["none"].closed_loop
    assert not closed_loop.diagram.HasSubsystemNamed("crossing_supervisor")
    assert closed_loop.diagram.HasSubsystemNamed("crossing_validator")
    assert "no reaction" in runs["none"].metrics["failure"]
    assert runs["none"].metrics["final_position_error_m"] > 0.05
