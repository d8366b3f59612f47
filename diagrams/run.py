"""Command line: simulate one scenario and write its results.

    python -m diagrams.run [--scenario FILE.yaml] [--out DIR] [--no-figures] [--no-replay]
                           [--meshcat]

Default scenario: the paper's (``models/scenarios/paper.yaml``); default output ``out/``.
Writes ``metrics.json``, ``log.npz``, ``log.csv``, ``cartesian_path.png``,
``time_series.png`` and ``replay.html`` (Meshcat recording), prints a summary, and exits
with status 0 on success, 1 when the run did not succeed (diverged or missed a crossing),
2 when the scenario is invalid (nothing simulated).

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
import sys
from pathlib import Path

from diagrams.mechanisms import load_scenario_file, mechanism_of
from diagrams.outputs import write_outputs
from diagrams.simulation import simulate
from models.config.scenario import PAPER_SCENARIO
from models.config.sections import ScenarioError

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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", type=Path, default=PAPER_SCENARIO,
                        help="scenario YAML file (default: the paper's)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-replay", action="store_true", help="skip replay.html")
    parser.add_argument("--meshcat", action="store_true",
                        help="draw the run live in Meshcat (visualization.meshcat: true)")
    args = parser.parse_args(argv)
    try:
        result, paths = run_scenario_file(args.scenario, args.out, figures=not args.no_figures,
                                          replay=not args.no_replay, meshcat=args.meshcat)
    except ScenarioError as error:
        print(f"invalid scenario: {error}", file=sys.stderr)
        return 2
    print(f"scenario {result.scenario.name!r} ({args.scenario}), controller "
          f"{result.scenario.controller.kind}:")
    print(summary_table(result.metrics))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    if result.closed_loop.meshcat is not None and sys.stdin.isatty():
        input(f"Meshcat still at {result.closed_loop.meshcat.web_url()}: press Enter to exit")
    return 0 if result.success else 1


def run_scenario_file(path: Path, out_dir: Path, *, figures: bool = True,
                      replay: bool = True, meshcat: bool = False):
    """Load (one read, one parse), validate (once), simulate and write one scenario file;
    returns (result, paths). ``meshcat`` sets ``visualization.meshcat``."""
    scenario = load_scenario_file(path)
    if meshcat:
        scenario.visualization.meshcat = True
    setup = scenario.validate()
    closed_loop = mechanism_of(setup).build(setup)
    if closed_loop.meshcat is not None:
        print(f"Meshcat: {closed_loop.meshcat.web_url()}", flush=True)
    result = simulate(setup, closed_loop=closed_loop)
    if replay and mechanism_of(setup).write_replay is None:
        print(f"replay.html skipped: the {setup.mechanism} mechanism has no Meshcat scene")
    paths = write_outputs(result, out_dir, figures=figures, replay=replay)
    return result, paths


if __name__ == "__main__":
    sys.exit(main())
