"""The crossing-validation campaign: run a campaign file's runs and summarize what the
validator decided against what the plant did.

The runs come from :func:`models.config.campaign.expand_campaign` (today's parameter
names); each runs in a spawned worker from its scenario YAML text
(:func:`diagrams.simulation.simulate`) and returns one row: its parameters, the run's
``success``/``failure``, the true crossings, the ``crossing_validation`` records of
``metrics.json``, the peak torque with where it happened, the hold's drift and, under
``reaction: replan``, what the retry did (``retry_*``). :func:`summarize` computes
the statistics the issue asks for (validated mode = true mode in every decided record,
successes flagged as failures, detection latency after the window).

    python -m diagrams.crossing_campaign models/scenarios/campaigns/crossing_validation.yaml \\
        --out out/campaigns/crossing_validation --workers 2 [--runs N]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from diagrams.campaign import load_campaign
from diagrams.mechanisms import load_scenario_file
from diagrams.simulation import simulate
from diagrams.validation_metrics import undecided_since
from models.config.campaign import expand_campaign


def run_one(run_id: str, scenario_yaml: str, parameters: dict) -> dict:
    """One campaign row (a worker's job; plain data in, plain data out)."""
    row = {"run_id": run_id, **parameters}
    try:
        result = simulate(load_scenario_file(text=scenario_yaml))
    except Exception as error:  # a campaign is data: one bad run must not lose the others
        row.update(error=f"{type(error).__name__}: {error}")
        return row
    metrics, log = result.metrics, result.log
    tau = np.abs(log["actuation"]).max(axis=1)
    peak = int(np.argmax(tau)) if len(tau) else 0
    supervisor = log.get("supervisor_state")
    # Held at the end (1); a supervisor following a retry (2) holds no point.
    holding = supervisor is not None and len(supervisor) and 0.5 < supervisor[-1, 0] < 1.5
    hold = {}
    if holding:
        after = log["t"] >= supervisor[-1, 1]
        drift = np.linalg.norm(log["end_effector_state"][after, :2] - supervisor[-1, 2:4],
                               axis=1)
        hold = {"hold_time_s": float(supervisor[-1, 1]), "hold_drift_m": float(drift[-1]),
                "hold_excursion_m": float(drift.max()),
                "hold_final_speed_m_s": float(np.linalg.norm(
                    log["end_effector_state"][-1, 2:4])),
                "hold_restarts": int(round(float(supervisor[-1, 5] > supervisor[-1, 1]))),
                "hold_ends_undecided": undecided_since(log) is not None,
                "hold_peak_torque_Nm": float(np.abs(log["actuation"][after]).max())}
    row.update(
        success=metrics["success"], failure=metrics["failure"],
        crossings=metrics["crossings"], crossing_times=metrics["crossing_times"],
        planned_crossing_times=metrics["planned_crossing_times"],
        crossing_validation=metrics.get("crossing_validation", []),
        peak_torque_Nm=metrics["peak_torque_Nm"],
        peak_torque_time_s=float(log["t"][peak]) if len(tau) else math.nan,
        peak_torque_inverse_condition=(float(log["inverse_condition"][peak, 0]) if len(tau)
                                       else math.nan),
        peak_demanded_torque_Nm=metrics["peak_demanded_torque_Nm"],
        simulated_time_s=metrics["simulated_time_s"], holding=bool(holding), **hold)
    retry = metrics.get("retry")
    if retry is not None:  # reaction: replan
        windows = retry["windows_s"]
        row.update(
            retry_outcome=retry["outcome"], retry_validated=retry["validated"],
            retry_windows=len(windows), retry_validated_mode=retry["validated_mode"],
            retry_true_mode=retry["true_mode_at_verdict"],
            retry_latency_s=(retry["verdict_time_s"] - windows[retry["validated"] - 1][1]
                             if retry["outcome"] == "crossed" else None),
            retry_peak_torque_Nm=retry["peak_torque_Nm"],
            retry_epsilon=retry.get("epsilon"), retry_epsilon_s=retry.get("epsilon_s"),
            retry_natural_frequency=retry.get("natural_frequency"),
            retry_final_distance_m=float(np.linalg.norm(
                log["end_effector_state"][-1, :2] - np.asarray(
                    result.closed_loop.setup.trajectory.legs[-1].end))))
    return row


def run_campaign(path, *, runs: int | None = None, workers: int = 2) -> list[dict]:
    """Every row of the campaign at ``path`` (the first ``runs`` samples), in run order."""
    expanded = expand_campaign(load_campaign(path), runs=runs)
    if workers <= 1:
        return [run_one(r.run_id, r.scenario_yaml, r.parameters) for r in expanded]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(run_one, r.run_id, r.scenario_yaml, r.parameters)
                   for r in expanded]
        return [future.result() for future in futures]


def crossed_as_planned(row: dict) -> bool:
    """The plant's ``det A`` changed sign as planned, each crossing inside its window
    (the truth, for scoring; the criterion of ``success``)."""
    times, planned = row.get("crossing_times", []), row.get("planned_crossing_times", [])
    windows = [record["window_s"] for record in row.get("crossing_validation", [])]
    return len(times) == len(planned) == len(windows) and all(
        start <= t <= end for t, (start, end) in zip(times, windows, strict=True))


def summarize(rows: list[dict]) -> dict:
    """The campaign's statistics: runs, failures to cross (the plant's truth), decided
    records, wrong decisions (validated ≠ true mode), successes flagged as failures
    (a record not validated although the plant crossed as planned), undecided records,
    the detection latency after the window (median, max; negative for a failure declared
    before its window's end, counted in ``early_failures``), the holds' drift (the
    end-effector's distance from where it was at the detection: at the end of the run,
    median and max, and how many exceed 5 mm; the largest excursion on the way; the holds
    that end with the mode undecided, the robot stopped near the locus), the peak torque
    per ε and, under ``reaction: replan``, the retries' statistics (:func:`_retry_summary`)."""
    done = [row for row in rows if "error" not in row]
    records = [record for row in done for record in _live(row)]
    decided = [r for r in records if r["validated_mode"] is not None]
    latencies = np.array([r["latency_s"] for r in decided])
    failed_to_cross = [row for row in done if not crossed_as_planned(row)]
    flagged_successes = [row["run_id"] for row in done if crossed_as_planned(row)
                         and any(r["validated"] is False for r in _live(row))]
    wrong = [(row["run_id"], r["crossing"]) for row in done for r in _live(row)
             if r["validated_mode"] is not None and r["validated_mode"] != r["true_mode"]]
    undecided = [(row["run_id"], r["crossing"]) for row in done
                 for r in _live(row) if r["validated_mode"] is None]
    holds = [row for row in done if row.get("holding")
             and row.get("retry_outcome") in (None, "failed", "refused")]
    by_epsilon = {}
    for row in done:
        group = by_epsilon.setdefault(str(row.get("epsilon")), [])
        group.append(row)
    torque = {eps: {"runs": len(group),
                    "peak_torque_Nm_max": max(r["peak_torque_Nm"] for r in group),
                    "peak_torque_Nm_median": float(np.median([r["peak_torque_Nm"]
                                                              for r in group])),
                    "inverse_condition_at_peak_median": float(np.nanmedian(
                        [r["peak_torque_inverse_condition"] for r in group]))}
              for eps, group in by_epsilon.items()}
    return {
        "runs": len(rows), "errors": len(rows) - len(done),
        "failed_to_cross": len(failed_to_cross),
        "records": len(records), "decided": len(decided), "undecided": undecided,
        "wrong_decisions": wrong, "successes_flagged_as_failures": flagged_successes,
        "not_validated": sum(r["validated"] is False for r in decided),
        "early_failures": [(row["run_id"], r["crossing"]) for row in done
                           for r in _live(row) if r.get("early")],
        "latency_median_s": float(np.median(latencies)) if latencies.size else math.nan,
        "latency_max_s": float(latencies.max()) if latencies.size else math.nan,
        "holds": len(holds),
        "hold_drift_median_m": (float(np.median([r["hold_drift_m"] for r in holds]))
                                if holds else math.nan),
        "hold_drift_max_m": max((r["hold_drift_m"] for r in holds), default=math.nan),
        "holds_drifting_over_5mm": sum(r["hold_drift_m"] > 5e-3 for r in holds),
        "hold_excursion_max_m": max((r["hold_excursion_m"] for r in holds),
                                    default=math.nan),
        "holds_restarted": sum(r.get("hold_restarts", 0) for r in holds),
        "holds_ending_undecided": [r["run_id"] for r in holds if r.get("hold_ends_undecided")],
        "hold_peak_torque_max_Nm": max((r["hold_peak_torque_Nm"] for r in holds),
                                       default=math.nan),
        "peak_torque_by_epsilon": torque,
        **_retry_summary(done),
    }


def _live(row: dict) -> list[dict]:
    """The row's records of the windows the robot was driven through: under ``replan`` the
    planned windows after the failed one are the retry's business (``superseded_by_retry``
    in ``metrics.json``; for a row without the flag, the failed window is its first record
    not validated)."""
    records = row["crossing_validation"]
    if row.get("retry_outcome") is None:
        return records
    failed = next((r["crossing"] for r in records if r["validated"] is False), None)
    return [r for r in records if not r.get(
        "superseded_by_retry", failed is not None and r["crossing"] > failed)]


def _retry_summary(rows: list[dict]) -> dict:
    """The ``replan`` reaction's statistics (empty without retries): attempts by outcome,
    retry verdicts that disagree with the plant, the latency of the crossed ones after
    their last window, their peak torque and their end-effector's final distance from the
    plan's end point."""
    retried = [row for row in rows if row.get("retry_outcome") is not None]
    if not retried:
        return {}
    crossed = [row for row in retried if row["retry_outcome"] == "crossed"]
    outcomes = {}
    for row in retried:
        outcomes[row["retry_outcome"]] = outcomes.get(row["retry_outcome"], 0) + 1

    def spread(values):
        return ({"median": float(np.median(values)), "max": float(np.max(values))}
                if values else None)

    return {
        "retries": len(retried), "retry_outcomes": outcomes,
        "retry_wrong_verdicts": [row["run_id"] for row in retried
                                 if row["retry_validated_mode"] is not None
                                 and row["retry_validated_mode"] != row["retry_true_mode"]],
        "crossed_retry_latency_s": spread([row["retry_latency_s"] for row in crossed]),
        "crossed_retry_peak_torque_Nm": spread([row["retry_peak_torque_Nm"]
                                                for row in crossed]),
        "crossed_retry_final_distance_m": spread([row["retry_final_distance_m"]
                                                  for row in crossed]),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("campaign")
    parser.add_argument("--out", required=True)
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    rows = run_campaign(args.campaign, runs=args.runs, workers=args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "rows.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
    summary = summarize(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(json.dumps(summary, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
