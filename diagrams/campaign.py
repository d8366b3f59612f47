"""Run a campaign on a pool of worker processes or a Dask cluster: one row per run, as CSV.

    python -m diagrams.campaign FILE.yaml [--out DIR] [--workers N] [--runs N]
        [--scheduler local[:N] | tcp://host:port] [--max-runs N] [--overwrite] [--quiet]

The campaign (:mod:`models.config.campaign`; shipped ones in
``models/scenarios/campaigns/``) is read with the mechanism registry
(:func:`load_campaign`: base scenarios of any registered mechanism) and expanded in the
parent process into runs, each a run id and the full scenario as YAML text. Workers
(:mod:`diagrams.campaign_worker`) load that text, validate it (planning each robot and
trajectory once per worker), build their own Diagram and simulate it; nothing Drake
crosses a process boundary. Each worker returns a flat row of plain values.

Where runs execute (:mod:`diagrams.campaign_backends`, any ``concurrent.futures``
executor): by default ``--workers`` spawned processes on this machine; with
``--scheduler local[:N]`` a Dask ``LocalCluster``; with ``--scheduler tcp://host:port``
the Dask cluster of that scheduler. Same seed, same rows, whatever the backend and the
number of workers. ``--workers`` is capped at the number of runs and at the machine's
CPUs; the summary reports the workers used.

Outputs in ``--out`` (default ``out/campaigns/<name>/``; a folder that already holds a
``runs.csv`` is refused unless ``--overwrite``):

- ``runs.csv``: one row per run. Rows are appended and flushed as runs finish (so a
  killed campaign keeps them), then the file is rewritten sorted by run id. Same campaign
  and seed → the same file for any backend and number of workers, **byte for byte except
  the last column, ``wall_time_s``** (the only timing-dependent value).
  :func:`read_campaign` loads it into a pandas DataFrame.
- ``summary.json`` and ``summary.txt``: per controller kind and grid point, the success
  rate, percentiles of the tracking error and of the peak torque, the most common
  reasons of failure; the throughput (runs per second per worker) and the share of the
  runs' time spent outside ``Simulator.AdvanceTo``.
- ``success_rate.png``, ``distributions.png``, ``grid.png`` (:mod:`diagrams.campaign_figures`).
- ``campaign.yaml``: the resolved campaign (self-contained: base scenarios inline).

A run that raises (invalid scenario, an exception in a block, even a worker process that
dies) is a row with ``success = False`` and its ``failure`` text, never a crash of the
campaign. Ctrl+C (SIGINT) stops the campaign: no run starts, the runs in progress finish,
every finished row is kept in ``runs.csv`` and the summary, then ``KeyboardInterrupt`` is
re-raised (exit status 130). SIGTERM stops it now: the workers are stopped (the local
pool's processes killed, a ``LocalCluster`` closed; the runs in progress are lost), the
finished rows and the summary are written, then :class:`CampaignTerminated` is raised
(exit status 143).

Limits: at most :data:`models.config.campaign.MAX_RUNS` runs (``--max-runs``). Exit
status of the CLI: 0 when every run was executed (whatever their success: failures are
data), 2 for an invalid campaign or command line (one line on stderr, nothing run),
130 when interrupted, 143 when terminated.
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
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from pathlib import Path

import numpy as np
import pandas as pd

from diagrams.campaign_backends import Backend, DaskCluster, GivenExecutor, LocalPool
from diagrams.campaign_figures import write_campaign_figures
from diagrams.campaign_worker import (
    ADVANCE_TIME,
    METRIC_COLUMNS,
    TIMING_COLUMN,
    _failed_metrics,
    normalize_failure,
    run_campaign_row,
)
from diagrams.mechanisms import scenario_from_mapping
from diagrams.outputs import jsonable
from models.config import campaign as campaign_config
from models.config.campaign import (
    IDENTITY_COLUMNS,
    MAX_RUNS,
    Campaign,
    CampaignError,
    CampaignRun,
    check_budget,
    expand_campaign,
    format_value,
)
from models.config.loading import ConfigError

__all__ = ["METRIC_COLUMNS", "TIMING_COLUMN", "CampaignTerminated", "load_campaign", "main",
           "normalize_failure", "read_campaign", "read_campaign_rows", "run_campaign",
           "run_campaign_row"]

CSV_NAME, SUMMARY_JSON_NAME, SUMMARY_TEXT_NAME = "runs.csv", "summary.json", "summary.txt"
PERCENTILES = (50, 95, 100)
#: Failure reasons reported per group in the summary.
MOST_COMMON_REASONS = 3
#: How often the scheduler checks for Ctrl+C and SIGTERM while runs are in progress [s].
INTERRUPT_POLL_S = 0.1


class CampaignTerminated(Exception):
    """The campaign was stopped by SIGTERM (its finished rows and summary are written)."""


def load_campaign(filename: str | Path | None = None, *, data: str | None = None,
                  directory: str | Path | None = None) -> Campaign:
    """:func:`models.config.campaign.load_campaign` with the mechanism registry's
    scenario converter: base scenarios of any registered mechanism."""
    return campaign_config.load_campaign(filename, data=data, directory=directory,
                                         scenario_from_mapping=scenario_from_mapping)


# ----------------------------------------------------------------------------- campaign
def run_campaign(campaign: Campaign, *, out_dir: str | Path, workers: int = 1,
                 progress: bool = True, runs: int | None = None,
                 run_function: Callable[[CampaignRun], dict] = run_campaign_row,
                 scheduler: str | None = None, executor: Executor | None = None,
                 overwrite: bool = False, max_runs: int = MAX_RUNS,
                 figures: bool = True) -> Path:
    """Run every run of ``campaign``; returns the path of ``runs.csv`` in ``out_dir``
    (created), next to the summary, the figures and ``campaign.yaml``.

    Where: ``executor`` (any ``concurrent.futures.Executor``, owned by the caller,
    ``workers`` runs in flight), else ``scheduler`` (Dask: ``local[:N]`` or
    ``tcp://host:port``), else a local pool of ``workers`` spawned processes (capped at
    the number of runs and the CPUs). ``runs`` overrides the number of random samples
    (the first ones of the full campaign). ``progress`` prints runs done, failures and
    the time left on stderr. ``run_function`` (a picklable module-level function
    ``CampaignRun → row``) is the worker's job; tests replace it. An ``out_dir`` holding a
    ``runs.csv`` is refused unless ``overwrite``; more than ``max_runs`` runs are refused.
    Ctrl+C keeps every finished row, writes the summary of those, then re-raises
    ``KeyboardInterrupt``; SIGTERM stops the workers, writes the same and raises
    :class:`CampaignTerminated`.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"workers = {workers!r} must be an integer ≥ 1")
    check_budget(campaign, runs=runs, max_runs=max_runs)
    planned = expand_campaign(campaign, runs=runs, max_runs=max_runs)
    out_dir = Path(out_dir)
    csv_path = out_dir / CSV_NAME
    if csv_path.exists() and not overwrite:
        raise CampaignError(f"{out_dir} already holds a campaign's {CSV_NAME}: choose "
                            "another --out or pass --overwrite")
    used = min(workers, len(planned), os.cpu_count() or 1)
    columns = campaign_columns(planned)
    ran = campaign if runs is None else dataclasses.replace(campaign, runs=int(runs))
    with contextlib.ExitStack() as stack:
        if executor is not None:
            backend: Backend = GivenExecutor(executor, slots=min(workers, len(planned)))
        elif scheduler is not None:
            backend = stack.enter_context(DaskCluster(scheduler, workers=used))
        else:
            backend = LocalPool(used)
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "campaign.yaml").write_text(ran.to_yaml())  # reruns exactly these runs
        rows, stopped, wall_time = _run_streaming(
            planned, backend=backend, run_function=run_function, csv_path=csv_path,
            columns=columns, progress=progress)
    rows.sort(key=lambda row: int(row["run_id"]))
    write_rows(csv_path, rows, columns)
    summary = summarize_campaign(rows, campaign=campaign, planned_runs=len(planned))
    summary.update(backend=backend.name, workers=backend.slots, wall_time_s=wall_time,
                   interrupted=stopped is not None, stopped_by=stopped or "",
                   **throughput(rows, wall_time=wall_time, workers=backend.slots))
    (out_dir / SUMMARY_JSON_NAME).write_text(json.dumps(jsonable(summary), indent=2) + "\n")
    (out_dir / SUMMARY_TEXT_NAME).write_text(format_summary(summary) + "\n")
    if figures:
        write_campaign_figures(rows, out_dir, grid_axes=list(campaign.grid))
    if stopped is not None and progress:
        print(f"{stopped}: kept {len(rows)} of {len(planned)} runs in {csv_path}",
              file=sys.stderr)
    if stopped == "SIGTERM":
        raise CampaignTerminated(f"terminated: kept {len(rows)} of {len(planned)} runs")
    if stopped == "SIGINT":
        raise KeyboardInterrupt
    return csv_path


def _run_streaming(planned, *, backend, run_function, csv_path, columns, progress):
    """Execute ``planned``, appending each finished row to ``csv_path`` (flushed);
    returns ``(rows, stopped, wall time)``, ``stopped`` being None, "SIGINT" or
    "SIGTERM"."""
    rows: list[dict] = []
    failures = [0]
    wall_start = time.perf_counter()
    stopped = None
    with csv_path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        stream.flush()

        def record(row: dict):
            rows.append(row)
            failures[0] += not row["success"]
            writer.writerow(_format_row(row, columns))
            stream.flush()
            if progress:
                print(_progress_line(row, finished=len(rows), total=len(planned),
                                     failures=failures[0],
                                     elapsed=time.perf_counter() - wall_start),
                      file=sys.stderr, flush=True)

        try:
            _execute(planned, backend=backend, run_function=run_function, record=record)
        except KeyboardInterrupt:
            stopped = "SIGINT"
        except CampaignTerminated:
            stopped = "SIGTERM"
    return rows, stopped, time.perf_counter() - wall_start


def campaign_columns(planned: list[CampaignRun]) -> list[str]:
    """``runs.csv`` columns: identity, parameters (in the campaign's order; the union
    over the runs, for campaigns over several mechanisms), metrics, ``wall_time_s``
    last."""
    parameter_columns = list(dict.fromkeys(name for run in planned for name in run.parameters))
    identity = [c for c in IDENTITY_COLUMNS if c == "run_id" or c in parameter_columns]
    rest = [c for c in parameter_columns if c not in identity]
    return identity + rest + list(METRIC_COLUMNS) + [TIMING_COLUMN]


def _execute(planned: list[CampaignRun], *, backend: Backend, run_function, record) -> None:
    """Run ``planned`` on ``backend``, at most ``backend.slots`` runs in flight (so that
    the runs lost with a dying worker are known: on a restartable backend they are rerun
    one by one in fresh processes, and the one that kills its process again is recorded
    as such).

    Ctrl+C (SIGINT) only sets a flag, checked between runs: no new run starts, the runs in
    progress finish and are recorded, then ``KeyboardInterrupt`` is raised. (Raising it
    wherever the signal lands could lose a run between its submission and its
    bookkeeping.) A second Ctrl+C raises at once. SIGTERM sets another flag: the workers
    are stopped at once (``backend.terminate``), then :class:`CampaignTerminated` is
    raised.
    """
    slots = backend.slots
    queue = collections.deque(planned)
    in_flight: dict[Future, CampaignRun] = {}
    with _stop_flags() as (interrupted, terminated):
        pool = backend.new_executor()
        try:
            while (in_flight or (queue and not interrupted.is_set())) \
                    and not terminated.is_set():
                while queue and len(in_flight) < slots and not interrupted.is_set():
                    run = queue.popleft()
                    in_flight[pool.submit(run_function, run)] = run
                done, _ = wait(in_flight, timeout=INTERRUPT_POLL_S,
                               return_when=FIRST_COMPLETED)
                if terminated.is_set():
                    break
                lost = []
                for future in done:
                    run = in_flight.pop(future)
                    outcome = _outcome(future, run, lost_errors=backend.lost)
                    if outcome is None:
                        lost.append(run)
                    else:
                        record(outcome)
                if lost:  # the pool is broken: every run in flight is lost with it
                    for future, run in list(in_flight.items()):
                        outcome = _outcome(future, run, timeout=None,
                                           lost_errors=backend.lost)
                        if outcome is None:
                            lost.append(run)
                        else:
                            record(outcome)
                    in_flight.clear()
                    backend.shutdown(pool)
                    if interrupted.is_set():  # e.g. Ctrl+C reached a starting worker
                        break
                    for run in sorted(lost, key=lambda r: int(r.run_id)):
                        record(_run_isolated(run, backend=backend, run_function=run_function))
                    pool = backend.new_executor()
        finally:
            if terminated.is_set():
                backend.terminate(pool)
            else:
                backend.shutdown(pool)
        if terminated.is_set():
            raise CampaignTerminated
        if interrupted.is_set():
            raise KeyboardInterrupt


@contextlib.contextmanager
def _stop_flags():
    """Two flags, set by SIGINT (a second SIGINT raises KeyboardInterrupt) and SIGTERM
    while the block runs. Left alone if a signal is ignored or this is not the main
    thread (then Ctrl+C raises where it lands, as usual)."""
    interrupted, terminated = threading.Event(), threading.Event()

    def on_interrupt(signum, frame):
        if interrupted.is_set():
            raise KeyboardInterrupt
        interrupted.set()

    def on_terminate(signum, frame):
        terminated.set()

    installed = []
    for signum, handler in ((signal.SIGINT, on_interrupt), (signal.SIGTERM, on_terminate)):
        try:
            previous = signal.getsignal(signum)
            if previous is not signal.SIG_IGN:
                signal.signal(signum, handler)
                installed.append((signum, previous))
        except ValueError:  # not the main thread
            pass
    try:
        yield interrupted, terminated
    finally:
        for signum, previous in installed:
            signal.signal(signum, previous)


def _outcome(future: Future, run: CampaignRun, *, timeout: float | None = 0,
             lost_errors: tuple = ()) -> dict | None:
    """The row of a finished future; None if its worker process died."""
    try:
        return future.result(timeout=timeout)
    except lost_errors:
        return None
    except Exception as error:  # e.g. a row that does not pickle, a Dask KilledWorker
        return {"run_id": run.run_id, **run.parameters,
                **_failed_metrics(f"{type(error).__name__}: {error}"), TIMING_COLUMN: 0.0}


def _run_isolated(run: CampaignRun, *, backend: Backend, run_function) -> dict:
    pool = backend.new_executor(1)
    try:
        outcome = _outcome(pool.submit(run_function, run), run, timeout=None,
                           lost_errors=backend.lost)
    finally:
        backend.shutdown(pool)
    if outcome is None:
        failure = ("worker process died while simulating this run (e.g. a crash inside "
                   "Drake); rerun it alone with python -m diagrams.run to see why")
        outcome = {"run_id": run.run_id, **run.parameters, **_failed_metrics(failure),
                   TIMING_COLUMN: 0.0}
    return outcome


def throughput(rows: list[dict], *, wall_time: float, workers: int) -> dict:
    """Runs per second (per worker), and the share of the runs' own time spent outside
    ``Simulator.AdvanceTo`` (loading, validating, planning, building, metrics)."""
    run_time = sum(float(r.get(TIMING_COLUMN) or 0.0) for r in rows)
    advance = [float(r[ADVANCE_TIME]) for r in rows if r.get(ADVANCE_TIME) is not None]
    timed = sum(float(r.get(TIMING_COLUMN) or 0.0) for r in rows
                if r.get(ADVANCE_TIME) is not None)
    rate = len(rows) / wall_time if wall_time > 0 else math.nan
    return {"runs_per_second": rate, "runs_per_second_per_worker": rate / max(1, workers),
            "run_time_s": run_time,
            "share_outside_advance": (1.0 - sum(advance) / timed) if timed > 0 else math.nan}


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
        if summary.get("runs_per_second_per_worker") is not None:
            header += (f" ({summary['runs_per_second_per_worker']:.2f} runs/s/worker, "
                       f"{100 * summary['share_outside_advance']:.0f} % of run time outside "
                       "AdvanceTo)")
    if summary.get("interrupted"):
        header += " (INTERRUPTED)"
    width = max([10] + [len(group["kind"]) for group in summary["groups"]])
    lines = [header,
             "  max |q_d - q| [mrad]: median/95th/max over completed runs (no failure); "
             "peak |tau| [N·m] over all runs",
             f"  {'kind':<{width}s} {'grid point':<24s} {'runs':>5s} {'success':>8s} "
             f"{'|q_d-q| mrad':>20s} {'peak |tau| N·m':>20s}"]
    for group in summary["groups"]:
        error = group["max_joint_error_rad_completed"]
        torque = group["peak_torque_Nm"]
        lines.append(
            f"  {group['kind']:<{width}s} {group['grid_point'] or 'all':<24s} "
            f"{group['runs']:>5d} "
            f"{100 * group['success_rate']:>7.1f}% "
            f"{_triple(error, 1e3, '{:.3g}'):>20s} {_triple(torque, 1.0, '{:.3g}'):>20s}")
        for reason in group["reasons"]:
            lines.append(f"      {reason['runs']:>4d} × {reason['reason']}")
    return "\n".join(lines)


def _triple(values: dict, scale: float, fmt: str) -> str:
    return "/".join("-" if math.isnan(values[k]) else fmt.format(scale * values[k])
                    for k in ("median", "p95", "max"))



def read_campaign(directory: str | Path) -> pd.DataFrame:
    """The rows of a campaign's ``runs.csv`` (``directory`` or the file itself) as a
    pandas DataFrame: one row per run, numbers as numbers, ``success`` as bool, text
    columns as strings, ``crossing_times_s`` as a list of floats per run."""
    path = Path(directory)
    if path.is_dir():
        path = path / CSV_NAME
    rows = read_campaign_rows(path)
    frame = pd.DataFrame.from_records(rows)
    if "crossing_times_s" in frame:
        frame["crossing_times_s"] = [
            [float(t) for t in str(text).split()] for text in frame["crossing_times_s"]]
    return frame


def _progress_line(row: dict, *, finished: int, total: int, failures: int,
                   elapsed: float) -> str:
    width = len(str(total))
    status = (f"success {row['max_joint_error_rad']:.3g} rad" if row["success"]
              else f"FAILED: {row['reason'][:70]}")
    eta = elapsed / finished * (total - finished)
    point = f" {row['grid_point']}" if row.get("grid_point") else ""
    return (f"[{finished:>{width}d}/{total}, {failures} failed, {elapsed:.0f} s, "
            f"~{eta:.0f} s left] run {row['run_id']} {row.get('kind', '')}{point} {status}")


# ----------------------------------------------------------------------------- CLI
class _Parser(argparse.ArgumentParser):
    """Command-line errors as one line and exit status 2 (no usage dump)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def main(argv=None) -> int:
    parser = _Parser(prog="python -m diagrams.campaign", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("campaign", type=Path, help="campaign YAML file")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: out/campaigns/<name>)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: the number of CPUs; capped at the "
                             "number of runs and the CPUs)")
    parser.add_argument("--scheduler", default=None,
                        help="run on Dask: local[:N] (a LocalCluster of N workers) or the "
                             "address of a running scheduler, tcp://host:port")
    parser.add_argument("--runs", type=int, default=None,
                        help="number of random samples, overriding the file's (the first "
                             "ones of the full campaign), for quick looks")
    parser.add_argument("--max-runs", type=int, default=MAX_RUNS,
                        help=f"refuse campaigns of more runs (default {MAX_RUNS})")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the results already in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    out_dir = None
    try:
        if args.workers < 1:
            raise CampaignError(f"--workers = {args.workers} must be ≥ 1")
        campaign = load_campaign(args.campaign)
        check_budget(campaign, runs=args.runs, max_runs=args.max_runs)
        if args.runs is not None:
            expand_campaign(campaign, runs=args.runs, max_runs=args.max_runs)
        out_dir = args.out or Path("out") / "campaigns" / campaign.name
        csv_path = run_campaign(campaign, out_dir=out_dir, workers=args.workers,
                                progress=not args.quiet, runs=args.runs,
                                scheduler=args.scheduler, overwrite=args.overwrite,
                                max_runs=args.max_runs)
    except KeyboardInterrupt:
        _print_summary(out_dir)
        return 130
    except CampaignTerminated:
        _print_summary(out_dir)
        return 143
    except (ConfigError, OSError) as error:
        text = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"invalid campaign: {text}", file=sys.stderr)
        return 2
    _print_summary(out_dir)
    print(f"wrote {csv_path}, {out_dir / SUMMARY_JSON_NAME}, {out_dir / SUMMARY_TEXT_NAME}")
    return 0


def _print_summary(out_dir: Path | None) -> None:
    path = None if out_dir is None else out_dir / SUMMARY_TEXT_NAME
    if path is not None and path.exists():
        print(path.read_text())


if __name__ == "__main__":
    sys.exit(main())
