"""Command line: the thresholds ε (eq. 39) and ε_s (eq. 52) of a scenario, from the
formula of :mod:`models.control.thresholds` instead of trial.

    python -m diagrams.thresholds [--scenario FILE.yaml] [--set KEY=VALUE ...]
                                  [--kind robust|robust_tracking] [--no-coast-kernel]

Prints JSON: ``{"epsilon": {"min", "max", "recommended", "empty"}, "epsilon_s": {...},
"kind", the budget terms, "crossings": [...]}`` for the five-bar, or ``{"epsilon_p",
"epsilon_s", ...}`` on ``|ρ|`` [m] for the slotted five-bar. Computed from the planned
trajectory, the gains, the period, the encoders, the torque limit
(``robot.torque_limit``, else the default) and ``controller.uncertainty``. Exit status 2
for an invalid scenario.
"""

from __future__ import annotations

import argparse
import json
import sys

from diagrams.mechanisms import load_scenario_file
from models.config.sections import ScenarioError
from models.control.thresholds import lpjts_thresholds, select_thresholds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.thresholds",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: paper)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one key (repeatable)")
    parser.add_argument("--kind", choices=("robust", "robust_tracking"), default=None,
                        help="the law to select for (default: the scenario's)")
    parser.add_argument("--coast-kernel", action=argparse.BooleanOptionalAction, default=True,
                        help="five-bar: (T1) on the corners of the declared box with (C), "
                             "the platform coasting through the window, and (E), the "
                             "least predicted error (default); --no-coast-kernel: the "
                             "closed-loop box (U) and the geometric mean")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario_file(args.scenario, overrides=args.set)
        if args.kind is not None:
            scenario.controller.kind = args.kind
        setup = scenario.validate()
    except ScenarioError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if setup.mechanism == "five_bar":
        result = select_thresholds(setup, coast_kernel=args.coast_kernel)
    else:
        result = lpjts_thresholds(setup)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
