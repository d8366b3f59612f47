"""Command line: simulate one scenario and write its results.

    python -m diagrams.run [--scenario FILE.yaml | --scenario-text YAML] [--set KEY=VALUE ...]
                           [--out DIR] [--overwrite] [--no-figures] [--no-replay] [--quiet]
                           [--meshcat]

Default scenario: the paper's (``models/scenarios/paper.yaml``); default output ``out/``.
``--set controller.epsilon=0.05`` overrides one key (repeatable; the value is YAML and is
checked like the file). Writes into ``--out``, atomically (a staging directory beside it,
renamed into place at the end; see :mod:`diagrams.outputs`): ``metrics.json`` (with the
run's provenance), ``scenario.yaml`` (the resolved scenario: ``--scenario
OUT/scenario.yaml`` reproduces ``log.npz`` byte for byte), ``log.npz``, ``log.csv``,
the figures and ``replay.html`` (Meshcat recording). A ``--out`` that already holds
files is refused unless ``--overwrite``, which replaces it as a whole.

Before anything is simulated, the scenario is checked (every key, value and limit), its
cost is bounded (``simulation.max_steps`` and the memory its log needs) and the output
location is proven writable. Long runs print their progress (simulated time, real-time
factor, ETA) to stderr unless ``--quiet``. SIGINT (Ctrl+C) or SIGTERM during the run stop
it: the log so far is written, with ``failure`` saying so.

Exit status: 0 success; 1 the run did not succeed (diverged, missed a crossing: the
reason is ``failure`` in ``metrics.json``); 2 invalid input (scenario, flags, output
location: one line on stderr naming the key or flag, the value and the limit; nothing
simulated); 130 / 143 interrupted by SIGINT / SIGTERM (outputs written).

The file's top-level ``mechanism`` (default ``five_bar``) selects the schema, builder,
metrics and figures through the registry (:mod:`diagrams.mechanisms`). The slotted
five-bar (``mechanism: slotted_five_bar``, e.g. ``models/scenarios/lpjts_arch.yaml``) is
the LPJTS case: crossings are the sign changes of ρ, the figures are ``arch_path.png`` and
``time_series.png``, and ``replay.html`` also shows the guide.

``--meshcat`` sets the scenario's ``visualization.meshcat``: the run is drawn live in
Meshcat, whose URL is printed before it starts (from a terminal, the run then waits for
Enter before exiting, which closes the viewer).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from pathlib import Path

from diagrams.mechanisms import load_scenario_file, mechanism_of
from diagrams.outputs import (
    discard_staging,
    prepare_output_directory,
    publish_output_directory,
    write_outputs,
)
from diagrams.simulation import simulate
from models.config.loading import ConfigError
from models.config.scenario import PAPER_SCENARIO

#: Exit status of a run stopped by a signal: 128 + the signal's number, as shells report.
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
#: Seconds between two progress lines (and before the first).
PROGRESS_INTERVAL = 2.0

SUMMARY_KEYS = (
    ("success", "", "{}"), ("crossings", "", "{}"), ("crossing_times", "s", "{}"),
    ("max_joint_error_rad", "rad", "{:.3g}"), ("rms_joint_error_rad", "rad", "{:.3g}"),
    ("max_cartesian_error_m", "m", "{:.3g}"), ("peak_torque_Nm", "N·m", "{:.3g}"),
    ("max_torque_jump_Nm", "N·m", "{:.3g}"), ("final_position_error_m", "m", "{:.3g}"),
    ("failure", "", "{}"), ("wall_time_s", "s", "{:.3g}"),
    ("simulated_time_s", "s", "{:.3g}"), ("real_time_factor", "", "{:.3g}"),
)


def summary_table(metrics: dict) -> str:
    rows = []
    for key, unit, fmt in SUMMARY_KEYS:
        value = metrics.get(key)
        if isinstance(value, list):
            text = "[" + ", ".join(f"{v:.4f}" for v in value) + "]"
        else:
            try:
                text = fmt.format(value)
            except (TypeError, ValueError):
                text = str(value)
        rows.append(f"  {key:<24s} {text} {unit}".rstrip())
    return "\n".join(rows)


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line (its default also prints usage)."""

    def error(self, message):
        self.exit(2, f"invalid arguments: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="python -m diagrams.run", description=__doc__,
                             formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scenario", type=Path, default=None,
                        help="scenario YAML file (default: the paper's)")
    source.add_argument("--scenario-text", default=None, help="the scenario as YAML text")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one key, e.g. controller.epsilon=0.05 (repeatable)")
    parser.add_argument("--out", default="out", help="output directory")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an --out that already holds a run, as a whole")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-replay", action="store_true", help="skip replay.html")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--meshcat", action="store_true",
                        help="draw the run live in Meshcat (visualization.meshcat: true)")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    command = ["python", "-m", "diagrams.run", *(sys.argv[1:] if argv is None else argv)]
    staging = None
    try:
        scenario_path = (args.scenario if args.scenario is not None or args.scenario_text
                         is not None else PAPER_SCENARIO)
        overrides = [*args.set, *(["visualization.meshcat=true"] if args.meshcat else [])]
        scenario = load_scenario_file(scenario_path if args.scenario_text is None else None,
                                      text=args.scenario_text, overrides=overrides)
        setup = scenario.validate()
        staging = prepare_output_directory(args.out, overwrite=args.overwrite)
    except ConfigError as error:
        discard_staging(staging)
        print(f"invalid input: {error}", file=sys.stderr)
        return 2
    try:
        closed_loop = mechanism_of(setup).build(setup)
        if closed_loop.meshcat is not None:
            print(f"Meshcat: {closed_loop.meshcat.web_url()}", flush=True)
        with _stop_on_signals() as stop:
            result = simulate(setup, closed_loop=closed_loop, stop_requested=stop.reason,
                              progress=None if args.quiet else _Progress(setup).report)
        if not args.no_replay and mechanism_of(setup).write_replay is None:
            print(f"replay.html skipped: the {setup.mechanism} mechanism has no Meshcat "
                  "scene")
        paths = write_outputs(result, staging, figures=not args.no_figures,
                              replay=not args.no_replay, command=command)
        publish_output_directory(staging, args.out, overwrite=args.overwrite)
    except ConfigError as error:
        discard_staging(staging)
        print(f"invalid input: {error}", file=sys.stderr)
        return 2
    except (Exception, KeyboardInterrupt, SystemExit) as error:  # no traceback for a user
        discard_staging(staging)
        print(f"error: the run could not be completed: {type(error).__name__}: {error}",
              file=sys.stderr)
        return 1
    location = Path(args.out)
    print(f"scenario {result.scenario.name!r} "
          f"({args.scenario or ('--scenario-text' if args.scenario_text else scenario_path)}),"
          f" controller {result.scenario.controller.kind}:")
    print(summary_table(result.metrics))
    print("wrote " + ", ".join(str(location / Path(p).name) for p in paths.values()))
    if closed_loop.meshcat is not None and sys.stdin.isatty():
        input(f"Meshcat still at {closed_loop.meshcat.web_url()}: press Enter to exit")
    if stop.signal is not None:
        return SIGNAL_EXIT[stop.signal]
    return 0 if result.success else 1


class _StopRequest:
    """The first SIGINT/SIGTERM received while a run is simulated."""

    def __init__(self):
        self.signal = None

    def handle(self, signum, frame):
        if self.signal is None:
            self.signal = signal.Signals(signum)

    def reason(self) -> str | None:
        if self.signal is None:
            return None
        return f"interrupted by {self.signal.name} (the log up to here is kept)"


@contextlib.contextmanager
def _stop_on_signals():
    """SIGINT and SIGTERM ask the running simulation to stop (its monitor sees the
    request at the next step); the previous handlers come back afterwards."""
    request = _StopRequest()
    previous = {}
    for signum in SIGNAL_EXIT:
        try:
            previous[signum] = signal.signal(signum, request.handle)
        except ValueError:  # not the main thread: signals stay as they are
            pass
    try:
        yield request
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


class _Progress:
    """Progress lines on stderr for runs that last more than a few seconds."""

    def __init__(self, setup):
        self.duration = setup.simulation.duration
        self.start = time.perf_counter()
        self.next_report = self.start + PROGRESS_INTERVAL

    def report(self, simulated_time: float):
        now = time.perf_counter()
        if now < self.next_report or simulated_time <= 0.0:
            return
        self.next_report = now + PROGRESS_INTERVAL
        elapsed = now - self.start
        factor = simulated_time / elapsed
        remaining = (self.duration - simulated_time) / factor if factor > 0 else float("inf")
        print(f"  t = {simulated_time:.3f} / {self.duration:g} s simulated, "
              f"{factor:.2f}× real time, ETA {remaining:.0f} s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
