"""The validator's records, failure text and campaign summary from a run's logs
(diagrams.validation_metrics), on synthetic logs whose answers are known."""

import numpy as np
import pytest

from diagrams.crossing_campaign import summarize
from diagrams.validation_metrics import undecided_since, validation_failure

T = np.arange(6) * 1e-3


@pytest.mark.parametrize(("modes", "expected"), [
    ([1, 1, 1, -1, -1, -1], None),         # ends decided
    ([1, 1, 0, 0, 0, 0], T[2]),            # undecided from the first 0 of the last run
    ([1, 0, 0, -1, 0, 0], T[4]),           # an earlier undecided stretch does not count
    ([0, 0, 0, 0, 0, 0], T[0]),            # never decided
    ([0, 0, 0, 0, 0, 1], None),
])
def test_undecided_since_is_the_start_of_the_final_undecided_stretch(modes, expected):
    log = {"t": T, "validated_assembly_mode": np.array(modes, float)[:, None]}
    assert undecided_since(log) == expected


def test_a_loop_without_validator_is_never_undecided():
    assert undecided_since({"t": T}) is None


def _failed_record():
    return {"crossing": 1, "validated": False, "early": False, "latency_s": 1e-3,
            "detection_time_s": 1.251, "validated_mode": -1, "planned_mode": 1,
            "confidence": 1.0}


@pytest.mark.parametrize(("final_mode", "says_undecided"), [(0.0, True), (-1.0, False)])
def test_a_hold_that_ends_undecided_says_so(final_mode, says_undecided):
    supervisor = np.zeros((6, 11))
    supervisor[:, 0], supervisor[:, 1:4] = 1.0, (1.25, -0.037, 0.070)
    modes = np.array([-1, -1, -1, 0, 0, final_mode], float)[:, None]
    text = validation_failure([_failed_record()], {
        "t": T, "supervisor_state": supervisor, "validated_assembly_mode": modes})
    assert text.startswith("crossing 2 not validated at t = 1.2510 s (1 ms after its window)")
    assert "supervisor held the end-effector at (-0.0370, 0.0700) m" in text
    assert ("cannot tell the assembly mode" in text) is says_undecided
    if says_undecided:
        assert "from t = 0.0030 s to the end" in text


def _row(run_id, *, crossed, validated, drift=None, undecided=False):
    window = [1.05, 1.25]
    row = {"run_id": run_id, "epsilon": 0.1, "peak_torque_Nm": 2.0,
           "peak_torque_inverse_condition": 0.5,
           "crossing_times": [1.2] if crossed else [],
           "planned_crossing_times": [1.15],
           "crossing_validation": [{"crossing": 0, "window_s": window, "validated": validated,
                                    "validated_mode": 1 if validated else -1,
                                    "true_mode": 1 if crossed else -1, "latency_s": 0.004,
                                    "early": False}],
           "holding": drift is not None}
    if drift is not None:
        row.update(hold_drift_m=drift, hold_excursion_m=2 * drift, hold_peak_torque_Nm=3.0,
                   hold_restarts=0, hold_ends_undecided=undecided)
    return row


def test_campaign_summary_counts_the_holds():
    rows = [_row("0000", crossed=True, validated=True),
            _row("0001", crossed=False, validated=False, drift=0.5e-3),
            _row("0002", crossed=False, validated=False, drift=1.5e-3),
            _row("0003", crossed=False, validated=False, drift=15e-3, undecided=True)]
    summary = summarize(rows)
    assert summary["failed_to_cross"] == 3 and summary["holds"] == 3
    assert summary["wrong_decisions"] == [] and summary["successes_flagged_as_failures"] == []
    assert summary["hold_drift_median_m"] == 1.5e-3 and summary["hold_drift_max_m"] == 15e-3
    assert summary["holds_drifting_over_5mm"] == 1 and summary["hold_excursion_max_m"] == 30e-3
    assert summary["holds_ending_undecided"] == ["0003"]
    assert "retries" not in summary  # no replan reaction: no retry statistics


def _retried(run_id, outcome, *, validated_mode, true_mode, latency=None, torque=1.0,
             distance=1e-4):
    row = _row(run_id, crossed=False, validated=False, drift=0.5e-3)
    row.update(retry_outcome=outcome, retry_validated=int(outcome == "crossed"),
               retry_windows=1, retry_validated_mode=validated_mode, retry_true_mode=true_mode,
               retry_latency_s=latency, retry_peak_torque_Nm=torque,
               retry_final_distance_m=distance)
    return row


def test_campaign_summary_counts_the_retries():
    rows = [_row("0000", crossed=True, validated=True),
            _retried("0001", "crossed", validated_mode=1, true_mode=1, latency=0.04),
            _retried("0002", "crossed", validated_mode=1, true_mode=1, latency=0.02,
                     torque=3.0, distance=3e-4),
            _retried("0003", "failed", validated_mode=-1, true_mode=-1),
            _retried("0004", "failed", validated_mode=-1, true_mode=1),
            _retried("0005", "refused", validated_mode=None, true_mode=None)]
    # Row 0001's first crossing failed; the record of its second planned window (then
    # driven by the retry's plan, not this one) is not scored, whatever it says.
    rows[1]["crossing_validation"][0]["crossing"] = 0
    rows[1]["crossing_validation"].append({
        "crossing": 1, "window_s": [1.05, 1.25], "validated": False, "validated_mode": -1,
        "true_mode": 1, "latency_s": 0.3, "early": False})
    summary = summarize(rows)
    assert summary["wrong_decisions"] == [] and summary["latency_max_s"] == 0.004
    assert summary["records"] == 6 and summary["holds"] == 3  # held: 0003-0005
    assert summary["retries"] == 5
    assert summary["retry_outcomes"] == {"crossed": 2, "failed": 2, "refused": 1}
    assert summary["retry_wrong_verdicts"] == ["0004"]
    assert summary["crossed_retry_latency_s"] == {"median": 0.03, "max": 0.04}
    assert summary["crossed_retry_peak_torque_Nm"] == {"median": 2.0, "max": 3.0}
    assert summary["crossed_retry_final_distance_m"]["max"] == 3e-4
