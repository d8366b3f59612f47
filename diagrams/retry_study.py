"""Would a second attempt have crossed? Re-run each failed crossing from where the hold
stopped the robot, with the same robot, controller and sensors.

A crossing the validator declares failed leaves the robot, under ``supervisor.reaction:
hold``, at rest in its actual assembly mode near the detection point (the planned mode
not reached). A *retry* would re-plan the failed leg from there: the same crossing (point,
time in the leg, window, velocity, acceleration) and the same end, from rest at the point
where the hold ended, followed by the plan's remaining legs. This study builds that plan
for every failed run of a campaign (:func:`retry_scenario`; the planner's checks apply,
and a retry they refuse is reported with their message), simulates it with the run's
robot, controller model, gains, thresholds and encoders, and reports what the retry did:
whether it crossed as planned and was validated, and the peak torque it needed.

It answers what a second attempt (a ``replan`` reaction) would have to change to be
worth making. ``--retry-set KEY=VALUE`` changes a scenario key for the retry (the
controller's thresholds, say), ``--time-scale s`` runs the retried legs ``s`` times
slower (:func:`time_scaled_leg`). Measured on ``crossing_validation.yaml`` (numbers in the
README): the same crossing retried the same way mostly fails again, since the failure
comes from the controller (a threshold below the model error's) or from the torque limit,
not from the approach; raising the thresholds recovers the bounce-backs, slowing the legs
recovers most of the torque-limited ones.

    python -m diagrams.retry_study models/scenarios/campaigns/crossing_validation.yaml \\
        [--rows out/campaigns/crossing_validation/rows.json] [--runs N] [--workers 2] \\
        [--retry-set controller.epsilon=0.1 ...] [--out retries.json]

``--rows``: the rows of that campaign's run (:mod:`diagrams.crossing_campaign`), to
simulate only the runs that failed there; without it every run is simulated first.
"""

from __future__ import annotations

import argparse
import copy
import json
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml

from diagrams.campaign import load_campaign
from diagrams.mechanisms import load_scenario_file
from diagrams.outputs import jsonable
from diagrams.simulation import simulate
from models.config.campaign import expand_campaign
from models.config.loading import (
    ConfigError,
    apply_override,
    parse_yaml_mapping,
    typed_from_data,
)
from models.config.scenario import LegConfig
from models.planning.trajectory import TrajectoryError, check_time_scale, time_scaled


def time_scaled_leg(leg: dict, scale: float, *, label: str = "leg") -> dict:
    """A leg of a scenario mapping run ``scale`` times slower
    (:func:`models.planning.trajectory.time_scaled`), as a mapping again."""
    crossing = leg.get("crossing")
    magnitude = bool(crossing) and crossing.get("acceleration_magnitude") is not None
    scaled = time_scaled(typed_from_data(LegConfig, leg, path=label).to_leg(label), scale)
    mapping = dict(leg, duration=scaled.duration)
    if scaled.crossing is not None:
        c = scaled.crossing
        mapping["crossing"] = dict(crossing, time=c.time, half_window=c.half_window,
                                   velocity=list(c.velocity))
        mapping["crossing"]["acceleration_magnitude" if magnitude else "acceleration"] = (
            c.acceleration if magnitude else list(c.acceleration))
    return mapping


def retry_scenario(scenario: dict, *, failed_crossing: int, start, overrides=(),
                   time_scale: float = 1.0) -> dict:
    """The scenario (a loaded YAML mapping, not modified) of a second attempt at the
    planned crossing ``failed_crossing`` (0-based; the legs without a crossing before it
    are counted out) from rest at ``start`` [m]: its leg re-planned from ``start``, the
    legs after it as planned, no supervisor reaction (the study observes the retry), the
    duration the legs' plus the original's margin after the plan; ``overrides``:
    ``"dotted.key=value"`` assignments applied to the retry last (``--retry-set``: what a
    second attempt would change, say ``controller.epsilon=0.1``)."""
    retry = copy.deepcopy(scenario)
    legs = retry["trajectory"]["legs"]
    crossing_legs = [i for i, leg in enumerate(legs) if leg.get("crossing")]
    if not 0 <= failed_crossing < len(crossing_legs):
        raise ConfigError(f"failed_crossing = {failed_crossing}: the plan has "
                          f"{len(crossing_legs)} crossing(s)")
    first = crossing_legs[failed_crossing]
    planned = sum(float(leg["duration"]) for leg in legs)
    margin = max(0.0, float(retry.get("simulation", {}).get("duration", planned)) - planned)
    retry["trajectory"]["legs"] = [
        time_scaled_leg(leg, time_scale, label=f"trajectory.legs[{first + offset}]")
        for offset, leg in enumerate(
            [dict(legs[first], start=[float(v) for v in start])] + legs[first + 1:])]
    retry.setdefault("supervisor", {})["reaction"] = "none"
    retry["supervisor"]["validation"] = True
    retry.setdefault("simulation", {})["duration"] = margin + sum(
        float(leg["duration"]) for leg in retry["trajectory"]["legs"])
    retry["name"] = f"{scenario.get('name', 'run')}-retry"
    for assignment in overrides:
        apply_override(retry, assignment, flag="--retry-set")
    return retry


def retry_one(run_id: str, scenario_yaml: str, overrides=(), time_scale: float = 1.0) -> dict:
    """One failed run and its retry (a worker's job; plain data in and out)."""
    record = {"run_id": run_id}
    try:
        first = simulate(load_scenario_file(text=scenario_yaml))
    except Exception as error:  # a study is data: one bad run must not lose the others
        return {**record, "error": f"{type(error).__name__}: {error}"}
    metrics, log = first.metrics, first.log
    failed = next((r["crossing"] for r in metrics.get("crossing_validation", [])
                   if r["validated"] is False), None)
    supervisor = log.get("supervisor_state")
    holding = supervisor is not None and len(supervisor) > 0 and supervisor[-1, 0] > 0.5
    record.update(success=metrics["success"], failed_crossing=failed, holding=bool(holding))
    if failed is None or not holding:
        return record  # nothing to retry: crossed, or not held at rest
    end = log["end_effector_state"][-1]
    record.update(start=end[:2].tolist(), start_speed_m_s=float(np.linalg.norm(end[2:])),
                  start_true_mode=int(log["assembly_mode"][-1, 0]))
    try:
        retried = simulate(load_scenario_file(text=yaml.safe_dump(retry_scenario(
            parse_yaml_mapping(scenario_yaml), failed_crossing=failed, start=end[:2],
            overrides=overrides, time_scale=time_scale), sort_keys=False)))
    except Exception as error:  # the planner refused the retry, or it broke down
        return {**record, "retry": "refused", "retry_failure": f"{type(error).__name__}: "
                                                               f"{error}"}
    retry_metrics = retried.metrics
    records = retry_metrics.get("crossing_validation", [])
    crossed = bool(records) and records[0]["true_mode"] == records[0]["planned_mode"]
    record.update(
        retry="crossed" if crossed else "failed",
        retry_success=retry_metrics["success"], retry_failure=retry_metrics["failure"],
        retry_validated=[r["validated"] for r in records],
        retry_validated_equals_true=all(r["validated_mode"] in (None, r["true_mode"])
                                        for r in records),
        retry_peak_torque_Nm=retry_metrics["peak_torque_Nm"],
        peak_torque_Nm=metrics["peak_torque_Nm"])
    return record


def run_study(campaign_path, *, rows_path=None, runs: int | None = None, workers: int = 2,
              overrides=(), time_scale: float = 1.0) -> list[dict]:
    """The records of :func:`retry_one` for the campaign's runs (those failed in
    ``rows_path``'s rows when given), in run order; ``overrides`` as in
    :func:`retry_scenario`, checked on the first run before any simulation."""
    try:  # the arguments first, before the campaign's runs
        check_time_scale(time_scale)
    except TrajectoryError as error:
        raise ConfigError(f"--time-scale: {error}") from None
    expanded = expand_campaign(load_campaign(campaign_path), runs=runs)
    if rows_path is not None:
        try:
            rows = json.loads(Path(rows_path).read_text())
        except (OSError, ValueError) as error:
            raise ConfigError(f"--rows {rows_path}: cannot read the campaign's rows: "
                              f"{error}") from None
        failed = {row["run_id"] for row in rows
                  if isinstance(row, dict) and row.get("success") is False}
        expanded = [run for run in expanded if run.run_id in failed]
    for run in expanded:
        reaction = parse_yaml_mapping(run.scenario_yaml).get("supervisor", {}).get("reaction")
        if reaction != "hold":
            raise ConfigError(f"run {run.run_id}: supervisor.reaction = {reaction!r}, the "
                              "study needs 'hold' (a retry starts where the hold stopped "
                              "the robot)")
    overrides = tuple(overrides)
    if expanded and (overrides or time_scale != 1.0):
        # A bad assignment or a retry the planner refuses outright, before any simulation.
        scenario = parse_yaml_mapping(expanded[0].scenario_yaml)
        start = next(leg for leg in scenario["trajectory"]["legs"] if leg.get("crossing"))[
            "start"]  # the leg as planned, retried with the changes
        retried = retry_scenario(scenario, failed_crossing=0, start=start,
                                 overrides=overrides, time_scale=time_scale)
        load_scenario_file(text=yaml.safe_dump(retried, sort_keys=False))
    if workers <= 1:
        return [retry_one(run.run_id, run.scenario_yaml, overrides, time_scale)
                for run in expanded]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(retry_one, run.run_id, run.scenario_yaml, overrides,
                               time_scale) for run in expanded]
        return [future.result() for future in futures]


def summarize(records: list[dict]) -> dict:
    """How the retries ended: failed runs held at rest (``retried``), retries that crossed
    (and were validated), failed again, or were refused by the planner; the peak torque of
    the crossing retries against that of the failed first attempts; wrong validations."""
    retried = [r for r in records if "retry" in r]
    crossed = [r for r in retried if r["retry"] == "crossed"]

    def torques(group, key):
        values = [r[key] for r in group]
        return ({"median": float(np.median(values)), "max": float(np.max(values))}
                if values else None)

    return {
        "runs": len(records), "errors": sum("error" in r for r in records),
        "failed_and_held": len(retried),
        "retry_crossed": len(crossed),
        "retry_crossed_and_validated": sum(all(r["retry_validated"][:1]) for r in crossed),
        "retry_failed_again": sum(r["retry"] == "failed" for r in retried),
        "retry_refused_by_planner": sum(r["retry"] == "refused" for r in retried),
        "retry_wrong_validations": [r["run_id"] for r in retried
                                    if r.get("retry_validated_equals_true") is False],
        "crossed_retry_peak_torque_Nm": torques(crossed, "retry_peak_torque_Nm"),
        "crossed_retry_first_attempt_peak_torque_Nm": torques(crossed, "peak_torque_Nm"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.retry_study",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("campaign")
    parser.add_argument("--rows", default=None)
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--retry-set", action="append", default=[], metavar="KEY=VALUE",
                        help="what the second attempt changes (a scenario key, repeatable)")
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="run the retried legs this many times slower")
    parser.add_argument("--out", default=None, help="JSON file for the records and summary")
    args = parser.parse_args(argv)
    try:
        records = run_study(args.campaign, rows_path=args.rows, runs=args.runs,
                            workers=args.workers, overrides=args.retry_set,
                            time_scale=args.time_scale)
    except ConfigError as error:
        print(f"retry_study: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("retry_study: interrupted, nothing written", file=sys.stderr)
        return 130
    summary = summarize(records)
    if args.out is not None:
        out = Path(args.out)
        staging = out.with_name(f".{out.name}.partial")
        staging.write_text(json.dumps(jsonable({"summary": summary, "records": records}),
                                      indent=1) + "\n")
        staging.replace(out)  # atomic: a reader never sees half a file
    print(json.dumps(jsonable(summary), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
