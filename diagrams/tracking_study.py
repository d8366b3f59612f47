"""The studies of ``robust_tracking`` (issue 13): a law on the perturbed draws of a campaign
file, and the ε sweep, run one scenario after the other through
:func:`diagrams.simulation.simulate` (the draws are the campaign's: same seed, same
samples, see :func:`models.config.campaign.expand_campaign`), summarized as the report
quotes them.

    python -m diagrams.tracking_study models/scenarios/campaigns/paper_robustness.yaml \\
        --kind robust_tracking [--epsilon 0.1] [--runs 12]
    python -m diagrams.tracking_study models/scenarios/campaigns/epsilon_sweep.yaml \\
        --kind robust_tracking --sweep [--runs 20]

prints one JSON summary (median / p95 / max of the max joint error [mrad], success count,
peak torque [N·m]); ``--sweep`` one per ε of the campaign's grid.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from diagrams.campaign import load_campaign
from diagrams.mechanisms import load_scenario_file
from diagrams.simulation import simulate
from models.config.campaign import expand_campaign


def threshold_key(scenario) -> str:
    """The controller key the thresholds' study sets with ``ε_s``: ``epsilon`` (five-bar,
    on ``1/κ(A)``) or ``epsilon_p`` (slotted five-bar, on ``|ρ|`` [m])."""
    return "epsilon_p" if hasattr(scenario.controller, "epsilon_p") else "epsilon"


def perturbed_scenarios(campaign_file, *, kind: str, epsilon: float | None = None,
                        runs: int | None = None) -> list:
    """One scenario per random sample of the campaign (its first ``runs`` samples, each
    grid point), with ``controller.kind = kind`` and, if given, the threshold
    (:func:`threshold_key`) and ``ε_s`` set to ``epsilon``."""
    scenarios, seen = [], set()
    for run in expand_campaign(load_campaign(campaign_file), runs=runs):
        key = (run.parameters["sample"], run.parameters["grid_point"])
        if key in seen:
            continue
        seen.add(key)
        scenario = load_scenario_file(text=run.scenario_yaml)
        scenario.controller.kind = kind
        if epsilon is not None:
            setattr(scenario.controller, threshold_key(scenario), float(epsilon))
            scenario.controller.epsilon_s = float(epsilon)
        scenarios.append(scenario)
    return scenarios


def run_metrics(scenarios) -> list[dict]:
    """The metrics of each scenario's run (:func:`simulate`), in order."""
    return [simulate(scenario).metrics for scenario in scenarios]


def summarize(metrics: list[dict], *, torque_limit: float | None = None) -> dict:
    """``runs``, ``successes`` (and, with ``torque_limit``, ``successes_within_limit``:
    success with a peak torque at most the limit), ``median``/``p95``/``max`` of the max
    joint error [mrad] and the peak torque over the runs [N·m]."""
    errors = np.array([m["max_joint_error_rad"] for m in metrics], float) * 1e3
    summary = {"runs": len(metrics), "successes": int(sum(m["success"] for m in metrics)),
               "median_mrad": float(np.nanmedian(errors)),
               "p95_mrad": float(np.nanpercentile(errors, 95)),
               "max_mrad": float(np.nanmax(errors)),
               "peak_torque_Nm": float(np.nanmax([m["peak_torque_Nm"] for m in metrics]))}
    if torque_limit is not None:
        summary["successes_within_limit"] = int(sum(
            m["success"] and m["peak_torque_Nm"] <= torque_limit for m in metrics))
    return summary


def epsilon_sweep(sweep_file, *, kind: str, runs: int | None = None,
                  torque_limit: float | None = None) -> dict[float, dict]:
    """:func:`summarize` per threshold of the sweep campaign's grid (``ε = ε_s``, or
    ``ε_p = ε_s`` on the slotted five-bar)."""
    by_epsilon: dict[float, list] = {}
    for scenario in perturbed_scenarios(sweep_file, kind=kind, runs=runs):
        threshold = getattr(scenario.controller, threshold_key(scenario))
        by_epsilon.setdefault(threshold, []).append(scenario)
    return {eps: summarize(run_metrics(group), torque_limit=torque_limit)
            for eps, group in sorted(by_epsilon.items())}


def success_range(sweep: dict[float, dict], *, key: str = "successes") -> tuple:
    """``(low, high)``: the widest run of consecutive swept ε where every run succeeded
    (``key``: ``successes`` or ``successes_within_limit``); ``(nan, nan)`` if none."""
    runs, current = [], []
    for eps, summary in sorted(sweep.items()):
        if summary[key] == summary["runs"]:
            current.append(eps)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    if not runs:
        return (math.nan, math.nan)
    widest = max(runs, key=lambda r: math.log(r[-1] / r[0]))
    return (widest[0], widest[-1])


def log_coverage(interval: tuple, success: tuple) -> float:
    """Fraction of the success range ``(low, high)`` covered by ``interval`` on a log
    scale (0 when disjoint)."""
    low, high = max(interval[0], success[0]), min(interval[1], success[1])
    if not high > low or not success[1] > success[0]:
        return 0.0
    return math.log(high / low) / math.log(success[1] / success[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.tracking_study",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("campaign")
    parser.add_argument("--kind", default="robust_tracking")
    parser.add_argument("--epsilon", type=float, default=None)
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--sweep", action="store_true")
    parser.add_argument("--torque-limit", type=float, default=3.0)
    args = parser.parse_args(argv)
    if args.sweep:
        result = {str(eps): summary for eps, summary in epsilon_sweep(
            args.campaign, kind=args.kind, runs=args.runs,
            torque_limit=args.torque_limit).items()}
    else:
        result = summarize(run_metrics(perturbed_scenarios(
            args.campaign, kind=args.kind, epsilon=args.epsilon, runs=args.runs)),
            torque_limit=args.torque_limit)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
