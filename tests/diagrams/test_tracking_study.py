"""diagrams/tracking_study.py: the draws are the campaign's, the summaries and ranges are
what they say, and robust_tracking beats the paper's law on a few perturbed draws."""

import math

import numpy as np
import pytest

from diagrams.simulation import simulate
from diagrams.tracking_study import (
    log_coverage,
    perturbed_scenarios,
    run_metrics,
    success_range,
    summarize,
)
from models.config.scenario import load_scenario

PAPER_ROBUSTNESS = "models/scenarios/campaigns/paper_robustness.yaml"


def _summary(runs, successes):
    return {"runs": runs, "successes": successes}


@pytest.mark.parametrize("sweep, expected", [
    ({0.02: _summary(2, 1), 0.05: _summary(2, 2), 0.1: _summary(2, 2), 0.2: _summary(2, 1)},
     (0.05, 0.1)),
    ({0.02: _summary(2, 2), 0.05: _summary(2, 1), 0.1: _summary(2, 2), 0.4: _summary(2, 2)},
     (0.1, 0.4)),
    ({0.1: _summary(2, 0)}, (math.nan, math.nan)),
])
def test_success_range_is_the_widest_run_of_full_success(sweep, expected):
    low, high = success_range(sweep)
    if math.isnan(expected[0]):
        assert math.isnan(low) and math.isnan(high)
    else:
        assert (low, high) == expected


@pytest.mark.parametrize("interval, success, expected", [
    ((0.05, 0.2), (0.05, 0.2), 1.0), ((0.1, 0.2), (0.05, 0.2), 0.5),
    ((0.01, 0.03), (0.05, 0.2), 0.0), ((0.02, 1.0), (0.05, 0.2), 1.0)])
def test_log_coverage(interval, success, expected):
    assert log_coverage(interval, success) == pytest.approx(expected)


def test_tracking_beats_the_paper_law_on_perturbed_draws():
    robust = summarize(run_metrics(perturbed_scenarios(PAPER_ROBUSTNESS, kind="robust",
                                                       runs=3)))
    tracking = perturbed_scenarios(PAPER_ROBUSTNESS, kind="robust_tracking", runs=3)
    assert [s.controller.model_scale.friction for s in tracking] == [
        s.controller.model_scale.friction
        for s in perturbed_scenarios(PAPER_ROBUSTNESS, kind="robust", runs=3)]
    summary = summarize(run_metrics(tracking), torque_limit=2.53)
    assert summary["successes"] == summary["runs"] == 3
    assert summary["successes_within_limit"] == 3
    assert summary["max_mrad"] <= 0.5 * robust["median_mrad"]


def test_nominal_paper_scenario_and_the_learned_friction():
    """The issue's nominal numbers at ωn = 30, ζ = 1, and δ learning a friction error:
    the model's friction is 0.8 of the truth, so the true one is 1/0.8 = 1.25 times it."""
    scenario = load_scenario()
    scenario.controller.kind = "robust_tracking"
    metrics = simulate(scenario).metrics
    assert metrics["success"]
    assert metrics["max_cartesian_error_m"] <= 0.3e-3
    assert metrics["peak_torque_Nm"] <= 2.5
    scenario.controller.model_scale.friction = 0.8
    result = simulate(scenario)
    friction = result.log["model_correction"][-1, 3:]
    np.testing.assert_allclose(friction, 0.25, atol=0.06)
    assert result.metrics["max_joint_error_rad"] < 0.5 * simulate(
        scenario_with_kind(scenario, "robust")).metrics["max_joint_error_rad"]


def scenario_with_kind(scenario, kind):
    copy = load_scenario(data=scenario.to_yaml())
    copy.controller.kind = kind
    return copy
