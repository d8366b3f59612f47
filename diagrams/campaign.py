"""Run a campaign in parallel worker processes: one row of metrics per run, as CSV.

    python -m diagrams.campaign FILE.yaml [--out DIR] [--workers N] [--runs N]

The campaign (``models.config.campaign``; shipped ones in ``models/scenarios/campaigns/``) is
expanded in the parent process into runs, each a run id and the full scenario as YAML
text. Worker processes (``spawn`` start method) load that text, validate it, build their
own Diagram and simulate it (:func:`diagrams.simulation.simulate`); nothing Drake crosses
a process boundary (DESIGN.md §7). Each worker returns a flat row (plain values).

Outputs in ``--out`` (default ``out/campaigns/<name>/``):

- ``runs.csv``: one row per run. Rows are appended and flushed as runs finish (so a
  killed campaign keeps them), then the file is rewritten sorted by run id. Same campaign
  and seed → the same file for any number of workers, **byte for byte except the last
  column, ``wall_time_s``** (the only timing-dependent value; compare the file without
  it).
- ``summary.json`` and ``summary.txt``: per controller kind and grid point, the success
  rate, percentiles of the tracking error and of the peak torque, and the most common
  reasons of failure.
- ``campaign.yaml``: the resolved campaign (self-contained: base scenarios inline).

A run that raises (invalid scenario, an exception in a block, even a worker process that
dies) is a row with ``success = False`` and its ``failure`` text, never a crash of the
campaign. Ctrl+C stops the campaign: the runs in progress finish, every finished row is
kept in ``runs.csv`` and the summary, then ``KeyboardInterrupt`` is re-raised (the CLI
exits with status 130).

Exit status of the CLI: 0 when every run was executed (whatever their success: failures
are data), 2 for an invalid campaign file, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import dataclasses
import io
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from diagrams.closed_loop import LEG_END_TOLERANCE_M
from diagrams.mechanisms import load_scenario_file
from diagrams.outputs import jsonable
from diagrams.simulation import simulate
from models.config.campaign import (
    IDENTITY_COLUMNS,
    Campaign,
    CampaignError,
    CampaignRun,
    expand_campaign,
    format_value,
    load_campaign,
)
from models.config.sections import ScenarioError

#: Metric columns of ``runs.csv`` after the parameter columns (units in the names; the
#: definitions are :func:`diagrams.simulation.compute_metrics`'s). ``reason`` says why a
#: run did not succeed (the normalized failure, or the success criterion it missed).
METRIC_COLUMNS = (
    "success", "reason", "crossings", "planned_crossings", "crossing_times_s",
    "max_joint_error_rad", "rms_joint_error_rad", "max_cartesian_error_m",
    "peak_torque_Nm", "peak_demanded_torque_Nm", "max_torque_jump_Nm",
    "final_position_error_m", "max_leg_end_error_m", "assembly_mode_estimate_errors",
    "min_inverse_condition", "simulated_time_s", "failure",
)
#: The last column: the only one that depends on the machine's load.
TIMING_COLUMN = "wall_time_s"
CSV_NAME, SUMMARY_JSON_NAME, SUMMARY_TEXT_NAME = "runs.csv", "summary.json", "summary.txt"
PERCENTILES = (50, 95, 100)
#: Failure reasons reported per group in the summary.
MOST_COMMON_REASONS = 3


# ----------------------------------------------------------------------------- one run
def run_campaign_row(run: CampaignRun) -> dict:
    """Simulate one run (in the calling process) and return its flat row.

    Never raises for a bad run: an invalid scenario, an exception while building or
    simulating (including Drake's ``SystemExit`` on assertion failures) becomes
    ``success = False`` with the failure text. Values are plain Python scalars and
    strings, so the row pickles.
    """
    row = {"run_id": run.run_id, **run.parameters}
    wall_start = time.perf_counter()
    try:
        setup = load_scenario_file(text=run.scenario_yaml).validate()
        metrics = simulate(setup).metrics
    except ScenarioError as error:
        row.update(_failed_metrics(f"invalid scenario: {error}"))
    except (Exception, SystemExit) as error:  # a bad run is a row, never a crash
        row.update(_failed_metrics(f"{type(error).__name__}: {error}"))
    else:
        leg_errors = metrics.get("leg_end_errors_m") or [math.nan]
        row.update({
            "success": bool(metrics["success"]),
            "reason": _reason(metrics, leg_end_tolerance=LEG_END_TOLERANCE_M),
            "crossings": int(metrics["crossings"]),
            "planned_crossings": int(metrics["planned_crossings"]),
            "crossing_times_s": " ".join(format_value(float(t))
                                         for t in metrics["crossing_times"]),
            **{key: float(metrics[key]) for key in (
                "max_joint_error_rad", "rms_joint_error_rad", "max_cartesian_error_m",
                "peak_torque_Nm", "peak_demanded_torque_Nm", "max_torque_jump_Nm",
                "final_position_error_m")},
            "max_leg_end_error_m": float(max(leg_errors)),
            "assembly_mode_estimate_errors": int(metrics["assembly_mode_estimate_errors"]),
            "min_inverse_condition": float(metrics["min_inverse_condition"]),
            "simulated_time_s": float(metrics["simulated_time_s"]),
            "failure": metrics["failure"] or "",
        })
    row[TIMING_COLUMN] = time.perf_counter() - wall_start
    return row


def _failed_metrics(failure: str) -> dict:
    values = {column: math.nan for column in METRIC_COLUMNS}
    values.update(success=False, reason=normalize_failure(failure), crossings=0,
                  planned_crossings=0, crossing_times_s="", assembly_mode_estimate_errors=0,
                  simulated_time_s=0.0, failure=failure)
    return values


def _reason(metrics: dict, *, leg_end_tolerance: float) -> str:
    """Why a run did not succeed ('' if it did): its failure, else the missed criterion."""
    if metrics["success"]:
        return ""
    if metrics["failure"]:
        return normalize_failure(metrics["failure"])
    if metrics["crossings"] != metrics["planned_crossings"]:
        return (f"crossed {metrics['crossings']} times instead of "
                f"{metrics['planned_crossings']}")
    if max(metrics["leg_end_errors_m"], default=0.0) > leg_end_tolerance:
        return f"leg end error > {leg_end_tolerance * 1e3:g} mm"
    return "crossing outside its planned window"


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def normalize_failure(failure: str) -> str:
    """A failure text with its numbers replaced by ``#`` and the time prefix removed, so
    that runs failing the same way are counted together (e.g. ``torque demand # N·m
    exceeds simulation.max_torque_Nm = # N·m``, also when the Simulator wraps a monitor's
    message; whitespace runs collapsed). Numbers that name something are kept."""
    text = re.sub(r"^stopped at t = \S+ s: ", "", failure.strip())
    text = re.sub(r"^Simulator stopped at time \S+ because System failed with message: ", "",
                  text).strip().strip('"')
    text = re.sub(r"\s+", " ", text)
    text = _NUMBER.sub(lambda m: m.group(0) if _inside_word(text, m) else "#", text)
    return text[:160]


def _inside_word(text: str, match: re.Match) -> bool:
    """A number that names something (``A11``, ``max_step``, ``Type 1``) is kept."""
    before = text[match.start() - 1] if match.start() > 0 else " "
    return before.isalpha() or before == "_" or text[:match.start()].endswith("Type ")


# ----------------------------------------------------------------------------- campaign
def run_campaign(campaign: Campaign, *, out_dir: str | Path, workers: int = 1,
                 progress: bool = True, runs: int | None = None,
                 run_function: Callable[[CampaignRun], dict] = run_campaign_row) -> Path:
    """Run every run of ``campaign`` in ``workers`` spawned processes; returns the path of
    ``runs.csv`` in ``out_dir`` (created), next to ``summary.json``, ``summary.txt`` and
    ``campaign.yaml``.

    ``runs`` overrides the number of random samples (the first ones of the full
    campaign). ``progress`` prints one line per finished run on stderr.
    ``run_function`` (a picklable module-level function ``CampaignRun → row``) is the
    worker's job; tests replace it. Interrupting (Ctrl+C) keeps every finished row, writes
    the summary of those, then re-raises ``KeyboardInterrupt``.
    """
    if workers < 1:
        raise ValueError(f"workers = {workers} must be ≥ 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    planned = expand_campaign(campaign, runs=runs)
    columns = campaign_columns(planned)
    csv_path = out_dir / CSV_NAME
    ran = campaign if runs is None else dataclasses.replace(campaign, runs=int(runs))
    (out_dir / "campaign.yaml").write_text(ran.to_yaml())  # reruns exactly these runs
    rows: list[dict] = []
    wall_start = time.perf_counter()
    interrupted = False
    with csv_path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        stream.flush()

        def record(row: dict):
            rows.append(row)
            writer.writerow(_format_row(row, columns))
            stream.flush()
            if progress:
                print(_progress_line(row, finished=len(rows), total=len(planned),
                                     elapsed=time.perf_counter() - wall_start),
                      file=sys.stderr, flush=True)

        try:
            _execute(planned, workers=workers, run_function=run_function, record=record)
        except KeyboardInterrupt:
            interrupted = True
    wall_time = time.perf_counter() - wall_start
    rows.sort(key=lambda row: int(row["run_id"]))
    write_rows(csv_path, rows, columns)
    summary = summarize_campaign(rows, campaign=campaign, planned_runs=len(planned))
    summary.update(workers=workers, wall_time_s=wall_time, interrupted=interrupted)
    (out_dir / SUMMARY_JSON_NAME).write_text(json.dumps(jsonable(summary), indent=2) + "\n")
    (out_dir / SUMMARY_TEXT_NAME).write_text(format_summary(summary) + "\n")
    if interrupted:
        if progress:
            print(f"interrupted: kept {len(rows)} of {len(planned)} runs in {csv_path}",
                  file=sys.stderr)
        raise KeyboardInterrupt
    return csv_path


def campaign_columns(planned: list[CampaignRun]) -> list[str]:
    """``runs.csv`` columns: identity, parameters (in the campaign's order), metrics,
    ``wall_time_s`` last."""
    parameter_columns = list(planned[0].parameters) if planned else []
    identity = [c for c in IDENTITY_COLUMNS if c == "run_id" or c in parameter_columns]
    rest = [c for c in parameter_columns if c not in identity]
    return identity + rest + list(METRIC_COLUMNS) + [TIMING_COLUMN]


def _execute(planned: list[CampaignRun], *, workers: int, run_function, record) -> None:
    """Run ``planned`` on a spawn process pool, at most ``workers`` runs in flight (so that
    the runs lost with a dying worker are known: they are rerun one by one in fresh
    processes, and the one that kills its process again is recorded as such).

    Ctrl+C (SIGINT) only sets a flag, checked between runs: no new run starts, the runs in
    progress finish and are recorded, then ``KeyboardInterrupt`` is raised. (Raising it
    wherever the signal lands could lose a run between its submission and its
    bookkeeping.) A second Ctrl+C raises at once.
    """
    context = multiprocessing.get_context("spawn")

    def new_pool(size):
        return ProcessPoolExecutor(max_workers=size, mp_context=context,
                                   initializer=_prepare_worker)

    queue = collections.deque(planned)
    in_flight: dict[Future, CampaignRun] = {}
    with _interrupt_flag() as interrupted:
        pool = new_pool(workers)
        try:
            while in_flight or (queue and not interrupted.is_set()):
                while queue and len(in_flight) < workers and not interrupted.is_set():
                    run = queue.popleft()
                    in_flight[pool.submit(run_function, run)] = run
                done, _ = wait(in_flight, timeout=INTERRUPT_POLL_S,
                               return_when=FIRST_COMPLETED)
                lost = []
                for future in done:
                    run = in_flight.pop(future)
                    outcome = _outcome(future, run)
                    if outcome is None:
                        lost.append(run)
                    else:
                        record(outcome)
                if lost:  # the pool is broken: every run in flight is lost with it
                    for future, run in list(in_flight.items()):
                        outcome = _outcome(future, run, timeout=None)
                        if outcome is None:
                            lost.append(run)
                        else:
                            record(outcome)
                    in_flight.clear()
                    pool.shutdown(wait=True, cancel_futures=True)
                    if interrupted.is_set():  # e.g. Ctrl+C reached a starting worker
                        break
                    for run in sorted(lost, key=lambda r: int(r.run_id)):
                        record(_run_isolated(run, new_pool=new_pool,
                                             run_function=run_function))
                    pool = new_pool(workers)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if interrupted.is_set():
            raise KeyboardInterrupt


#: How often the scheduler checks for Ctrl+C while runs are in progress [s].
INTERRUPT_POLL_S = 0.1


@contextlib.contextmanager
def _interrupt_flag():
    """A flag set by SIGINT while the block runs (second SIGINT: KeyboardInterrupt). Left
    alone if SIGINT is ignored or this is not the main thread (then Ctrl+C raises where it
    lands, as usual)."""
    flag = threading.Event()

    def handler(signum, frame):
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    previous, installed = None, False
    try:
        previous = signal.getsignal(signal.SIGINT)
        if previous is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, handler)
            installed = True
    except ValueError:  # not the main thread
        pass
    try:
        yield flag
    finally:
        if installed:
            signal.signal(signal.SIGINT, previous)


def _outcome(future: Future, run: CampaignRun, *, timeout: float | None = 0) -> dict | None:
    """The row of a finished future; None if its worker process died."""
    try:
        return future.result(timeout=timeout)
    except BrokenProcessPool:
        return None
    except Exception as error:  # e.g. a row that does not pickle
        return {"run_id": run.run_id, **run.parameters,
                **_failed_metrics(f"{type(error).__name__}: {error}"), TIMING_COLUMN: 0.0}


def _run_isolated(run: CampaignRun, *, new_pool, run_function) -> dict:
    pool = new_pool(1)
    try:
        outcome = _outcome(pool.submit(run_function, run), run, timeout=None)
    finally:
        pool.shutdown(wait=True)
    if outcome is None:
        failure = ("worker process died while simulating this run (e.g. a crash inside "
                   "Drake); rerun it alone with python -m diagrams.run to see why")
        outcome = {"run_id": run.run_id, **run.parameters, **_failed_metrics(failure),
                   TIMING_COLUMN: 0.0}
    return outcome


def _prepare_worker():
    """Workers ignore Ctrl+C (the parent stops the campaign and lets them finish) and
    import the simulation once, so that ``wall_time_s`` of their first run does not
    include it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import diagrams.simulation  # noqa: F401


# ----------------------------------------------------------------------------- CSV
def _format_row(row: dict, columns: list[str]) -> dict:
    return {column: format_value(row.get(column, "")) for column in columns}


def write_rows(path: Path, rows: Iterable[dict], columns: list[str]) -> None:
    """Write ``rows`` (in the given order) to ``path`` atomically (temporary file, then
    rename), so an interruption never leaves a half-written table."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow(_format_row(row, columns))
    temporary = path.with_suffix(".csv.tmp")
    with temporary.open("w", newline="") as stream:
        stream.write(buffer.getvalue())
    os.replace(temporary, path)


def read_campaign_rows(path: str | Path) -> list[dict]:
    """Rows of a ``runs.csv``, with numbers as ``int``/``float`` and ``success`` as
    ``bool`` (text columns stay strings)."""
    with Path(path).open(newline="") as stream:
        return [{key: _parse(key, value) for key, value in row.items()}
                for row in csv.DictReader(stream)]


_TEXT_COLUMNS = {"run_id", "kind", "base_scenario", "grid_point", "reason", "failure",
                 "crossing_times_s"}


def _parse(key: str, value: str):
    if key in _TEXT_COLUMNS:
        return value
    if value in ("True", "False"):
        return value == "True"
    for convert in (int, float):
        try:
            return convert(value)
        except ValueError:
            pass
    return value


# ----------------------------------------------------------------------------- summary
def summarize_campaign(rows: list[dict], *, campaign: Campaign,
                       planned_runs: int | None = None) -> dict:
    """Per (controller kind, grid point) group, in run order: runs, successes, success
    rate, percentiles (median, 95th, max) of ``max_joint_error_rad`` over the runs that
    simulated to the end (no failure; 'completed') and over the successful ones, of
    ``peak_torque_Nm`` and ``peak_demanded_torque_Nm`` over all runs, and the most common
    reasons of non-success with their counts."""
    groups: dict[tuple, list[dict]] = {}
    for row in sorted(rows, key=lambda r: int(r["run_id"])):
        groups.setdefault((row.get("kind", ""), row.get("grid_point", "")), []).append(row)
    summary_groups = []
    for (kind, point), members in groups.items():
        successes = sum(bool(r["success"]) for r in members)
        completed = [r for r in members if not r["failure"]]
        successful = [r for r in members if r["success"]]
        reasons = collections.Counter(r["reason"] for r in members if r["reason"])
        summary_groups.append({
            "kind": kind, "grid_point": point, "runs": len(members),
            "successes": successes, "success_rate": successes / len(members),
            "completed": len(completed),
            "max_joint_error_rad_completed": _percentiles(completed, "max_joint_error_rad"),
            "max_joint_error_rad_successful": _percentiles(successful, "max_joint_error_rad"),
            "rms_joint_error_rad_completed": _percentiles(completed, "rms_joint_error_rad"),
            "peak_torque_Nm": _percentiles(members, "peak_torque_Nm"),
            "peak_demanded_torque_Nm": _percentiles(members, "peak_demanded_torque_Nm"),
            "reasons": [{"reason": reason, "runs": count}
                        for reason, count in _most_common(reasons)],
        })
    return {"campaign": campaign.name, "seed": campaign.seed,
            "planned_runs": len(rows) if planned_runs is None else planned_runs,
            "finished_runs": len(rows), "groups": summary_groups}


def _most_common(counter: collections.Counter) -> list[tuple[str, int]]:
    # Ties broken by the text, so the summary does not depend on the finishing order.
    ranked = sorted(counter.items(), key=lambda item: (-item[1], item[0]))
    return ranked[:MOST_COMMON_REASONS]


def _percentiles(rows: list[dict], key: str) -> dict:
    values = np.array([float(r[key]) for r in rows], dtype=float)
    values = values[np.isfinite(values)]
    names = ("median", "p95", "max")
    if not values.size:
        return dict.fromkeys(names, math.nan)
    return {name: float(np.percentile(values, q))
            for name, q in zip(names, PERCENTILES, strict=True)}


def format_summary(summary: dict) -> str:
    """The summary as a fixed-width table (one line per group, then its failure reasons)."""
    header = (f"campaign {summary['campaign']!r}, seed {summary['seed']}: "
              f"{summary['finished_runs']} of {summary['planned_runs']} runs")
    if "wall_time_s" in summary:
        header += (f", {summary['wall_time_s']:.1f} s wall time on "
                   f"{summary['workers']} worker(s)")
    if summary.get("interrupted"):
        header += " (INTERRUPTED)"
    lines = [header,
             "  max |q_d - q| [mrad]: median/95th/max over completed runs (no failure); "
             "peak |tau| [N·m] over all runs",
             f"  {'kind':<10s} {'grid point':<24s} {'runs':>5s} {'success':>8s} "
             f"{'|q_d-q| mrad':>20s} {'peak |tau| N·m':>20s}"]
    for group in summary["groups"]:
        error = group["max_joint_error_rad_completed"]
        torque = group["peak_torque_Nm"]
        lines.append(
            f"  {group['kind']:<10s} {group['grid_point'] or 'all':<24s} {group['runs']:>5d} "
            f"{100 * group['success_rate']:>7.1f}% "
            f"{_triple(error, 1e3, '{:.3g}'):>20s} {_triple(torque, 1.0, '{:.3g}'):>20s}")
        for reason in group["reasons"]:
            lines.append(f"      {reason['runs']:>4d} × {reason['reason']}")
    return "\n".join(lines)


def _triple(values: dict, scale: float, fmt: str) -> str:
    return "/".join("-" if math.isnan(values[k]) else fmt.format(scale * values[k])
                    for k in ("median", "p95", "max"))


def _progress_line(row: dict, *, finished: int, total: int, elapsed: float) -> str:
    width = len(str(total))
    status = (f"success {row['max_joint_error_rad']:.3g} rad" if row["success"]
              else f"FAILED: {row['reason'][:70]}")
    eta = elapsed / finished * (total - finished)
    point = f" {row['grid_point']}" if row.get("grid_point") else ""
    return (f"[{finished:>{width}d}/{total}] run {row['run_id']} {row.get('kind', '')}{point} "
            f"{status} ({elapsed:.0f} s, ~{eta:.0f} s left)")


# ----------------------------------------------------------------------------- CLI
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("campaign", type=Path, help="campaign YAML file")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: out/campaigns/<name>)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: the number of CPUs)")
    parser.add_argument("--runs", type=int, default=None,
                        help="number of random samples, overriding the file's (the first "
                             "ones of the full campaign), for quick looks")
    parser.add_argument("--quiet", action="store_true", help="no per-run progress lines")
    args = parser.parse_args(argv)
    try:
        campaign = load_campaign(args.campaign)
        if args.runs is not None:
            expand_campaign(campaign, runs=args.runs)  # checks the override
    except CampaignError as error:
        print(f"invalid campaign: {error}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"--workers = {args.workers} must be ≥ 1", file=sys.stderr)
        return 2
    out_dir = args.out or Path("out") / "campaigns" / campaign.name
    try:
        csv_path = run_campaign(campaign, out_dir=out_dir, workers=args.workers,
                                progress=not args.quiet, runs=args.runs)
    except KeyboardInterrupt:
        print((out_dir / SUMMARY_TEXT_NAME).read_text())
        return 130
    print((out_dir / SUMMARY_TEXT_NAME).read_text())
    print(f"wrote {csv_path}, {out_dir / SUMMARY_JSON_NAME}, {out_dir / SUMMARY_TEXT_NAME}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
