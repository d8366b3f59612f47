"""The retry study: a failed crossing re-planned from where the hold stopped the robot."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from diagrams.mechanisms import load_scenario_file
from diagrams.retry_study import main, retry_one, retry_scenario, run_study, summarize
from models.config.campaign import CAMPAIGN_DIRECTORY
from models.config.loading import ConfigError, parse_yaml_mapping

SMOKE = CAMPAIGN_DIRECTORY / "smoke.yaml"

# ε = 0.02 under a 10-20 % model error: the second crossing bounces back, the hold stops
# the robot.
BOUNCE = Path(__file__).with_name("bounce_back.yaml")


def _paper_scenario() -> dict:
    return parse_yaml_mapping(load_scenario_file(BOUNCE).to_yaml())


@pytest.mark.parametrize("failed_crossing, kept_legs", [(0, 2), (1, 1)])
def test_the_retry_replans_the_failed_leg_from_the_hold_and_keeps_the_rest(failed_crossing,
                                                                            kept_legs):
    scenario = _paper_scenario()
    legs = scenario["trajectory"]["legs"]
    retry = retry_scenario(scenario, failed_crossing=failed_crossing, start=(-0.03, 0.05))
    assert scenario["trajectory"]["legs"] == legs  # the run's own scenario is untouched
    new = retry["trajectory"]["legs"]
    assert len(new) == kept_legs and new[0]["start"] == [-0.03, 0.05]
    assert new[0]["crossing"] == legs[failed_crossing]["crossing"]  # the same crossing
    assert new[0]["end"] == legs[failed_crossing]["end"] and new[1:] == legs[failed_crossing + 1:]
    margin = scenario["simulation"]["duration"] - sum(leg["duration"] for leg in legs)
    assert retry["simulation"]["duration"] == pytest.approx(
        margin + sum(leg["duration"] for leg in new))
    assert retry["supervisor"]["reaction"] == "none" and retry["supervisor"]["validation"]
    load_scenario_file(text=yaml.safe_dump(retry, sort_keys=False))  # a valid scenario


def test_a_slower_retry_plans_the_time_scaled_legs():
    """The retry's legs, s = 2 times slower, plan to the time-scaled plan of the model
    (:func:`models.planning.trajectory.time_scaled`): the scenario route and the planner's
    agree."""
    scenario = _paper_scenario()
    retry = retry_scenario(scenario, failed_crossing=0, start=scenario["trajectory"]["legs"][
        0]["start"], time_scale=2.0)
    slow = load_scenario_file(text=yaml.safe_dump(retry, sort_keys=False)).validate()
    nominal = load_scenario_file(BOUNCE).validate()
    assert slow.trajectory.duration == pytest.approx(2.0 * nominal.trajectory.duration)
    for t in np.linspace(0.0, nominal.trajectory.duration, 29):
        x, x_dot, x_ddot = nominal.trajectory.cartesian(t)
        xs, xs_dot, xs_ddot = slow.trajectory.cartesian(2.0 * t)
        np.testing.assert_allclose(np.r_[xs, 2.0 * xs_dot, 4.0 * xs_ddot],
                                   np.r_[x, x_dot, x_ddot], atol=1e-9)


@pytest.mark.parametrize("scale", ["0", "-2", "nan"])
def test_a_bad_time_scale_is_refused_before_any_run(scale, capsys):
    assert main([str(SMOKE), "--time-scale", scale, "--workers", "1"]) == 2
    assert "--time-scale: time scale =" in capsys.readouterr().err


def test_a_crossing_that_does_not_exist_is_refused_by_name():
    with pytest.raises(ConfigError, match="failed_crossing = 2: the plan has 2 crossing"):
        retry_scenario(_paper_scenario(), failed_crossing=2, start=(0.0, 0.1))


@pytest.mark.slow
def test_the_bounce_back_retried_the_same_way_bounces_back_again():
    """The hold leaves the robot at rest in mode −1 near the locus; the second attempt at
    the same crossing, same controller, bounces back as the first did (the failure is the
    controller's under this model error, not the approach's), and the validator says so
    from the joints, in agreement with the plant."""
    record = retry_one("bounce", load_scenario_file(BOUNCE).to_yaml())
    assert record["failed_crossing"] == 1 and record["holding"] and not record["success"]
    assert record["start_true_mode"] == -1 and record["start_speed_m_s"] < 5e-3
    assert record["retry"] == "failed" and record["retry_validated"] == [False]
    assert record["retry_validated_equals_true"]
    assert "crossing 1 not validated" in record["retry_failure"]
    assert np.isfinite(record["retry_peak_torque_Nm"])


def test_summary_counts_the_outcomes():
    records = [
        {"run_id": "a", "success": True, "failed_crossing": None, "holding": False},
        {"run_id": "b", "retry": "failed", "retry_validated": [False],
         "retry_validated_equals_true": True, "retry_peak_torque_Nm": 3.0,
         "peak_torque_Nm": 2.0},
        {"run_id": "c", "retry": "crossed", "retry_validated": [True, True],
         "retry_validated_equals_true": True, "retry_peak_torque_Nm": 60.0,
         "peak_torque_Nm": 10.0},
        {"run_id": "d", "retry": "crossed", "retry_validated": [True],
         "retry_validated_equals_true": False, "retry_peak_torque_Nm": 8.0,
         "peak_torque_Nm": 4.0},
        {"run_id": "e", "retry": "refused", "retry_failure": "TrajectoryError: …"},
        {"run_id": "f", "error": "ValueError: …"},
    ]
    summary = summarize(records)
    assert summary["runs"] == 6 and summary["errors"] == 1 and summary["failed_and_held"] == 4
    assert (summary["retry_crossed"], summary["retry_failed_again"],
            summary["retry_refused_by_planner"]) == (2, 1, 1)
    assert summary["retry_crossed_and_validated"] == 2
    assert summary["retry_wrong_validations"] == ["d"]
    assert summary["crossed_retry_peak_torque_Nm"] == {"median": 34.0, "max": 60.0}
    assert summary["crossed_retry_first_attempt_peak_torque_Nm"] == {"median": 7.0,
                                                                     "max": 10.0}


def test_a_campaign_without_the_hold_is_refused_naming_the_key(tmp_path, capsys):
    campaign = SMOKE  # its runs have no supervisor
    with pytest.raises(ConfigError, match="supervisor.reaction = 'none', the study needs "
                                          "'hold'"):
        run_study(campaign, workers=1)
    assert main([str(campaign), "--workers", "1"]) == 2
    assert "supervisor.reaction = 'none'" in capsys.readouterr().err


@pytest.mark.parametrize("content", [None, "{not json", "[]"])
def test_rows_that_cannot_be_read_are_refused(tmp_path, content):
    campaign = SMOKE
    rows = tmp_path / "rows.json"
    if content is not None:
        rows.write_text(content)
    if content == "[]":  # readable, no failed run: nothing to study
        assert run_study(campaign, rows_path=rows, workers=1) == []
        return
    with pytest.raises(ConfigError, match="--rows .*cannot read the campaign's rows"):
        run_study(campaign, rows_path=rows, workers=1)


def test_the_output_is_written_whole(tmp_path, monkeypatch):
    import diagrams.retry_study as study

    monkeypatch.setattr(study, "run_study", lambda *a, **k: [
        {"run_id": "x", "retry": "failed", "retry_validated": [False],
         "retry_validated_equals_true": True, "retry_peak_torque_Nm": 1.0,
         "peak_torque_Nm": 1.0}])
    out = tmp_path / "retries.json"
    assert main(["unused.yaml", "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["summary"]["retry_failed_again"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["retries.json"]  # no staging left
