"""Benchmark: the whole default scenario through ``diagrams.simulation.simulate``.

Reports wall time and real-time factor (best of several runs, one process, one core) and
checks that the integrator setting used for speed does not change the answer: the joint
trajectories of the default run against a run with a 10× tighter accuracy and step.

    python benchmarks/bench_simulation.py [--repeats N]
"""

from __future__ import annotations

import argparse
import copy

import numpy as np

from diagrams.simulation import simulate
from models.computed_torque import wrap_angle
from models.scenario import load_scenario


def bench_simulation(repeats: int = 5) -> dict:
    scenario = load_scenario()
    runs = [simulate(scenario) for _ in range(repeats)]
    best = min(runs, key=lambda r: r.metrics["wall_time_s"])
    tight = copy.deepcopy(scenario)
    tight.simulation.accuracy = scenario.simulation.accuracy / 10.0
    tight.simulation.max_step = scenario.simulation.max_step / 10.0
    reference = simulate(tight)
    q, q_ref = best.log["joint_state"][:, :2], reference.log["joint_state"][:, :2]
    n = min(len(q), len(q_ref))
    difference = np.max(np.abs(np.vectorize(wrap_angle)(q[:n] - q_ref[:n])))
    return {
        "wall_time_s": best.metrics["wall_time_s"],
        "median_wall_time_s": float(np.median([r.metrics["wall_time_s"] for r in runs])),
        "real_time_factor": best.metrics["real_time_factor"],
        "integrator_steps": best.extras["integrator_steps"],
        "tight_integrator_steps": reference.extras["integrator_steps"],
        "joint_difference_vs_tight_rad": float(difference),
        "success": best.metrics["success"],
    }


def print_simulation(result: dict) -> None:
    print("\ndefault scenario (1.6 s simulated, 1 kHz control), best of the runs")
    print("-" * 48)
    for key, value in result.items():
        print(f"{key:34s} {value:.4g}" if isinstance(value, float) else f"{key:34s} {value}")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    result = bench_simulation(args.repeats)
    print_simulation(result)
    return result


if __name__ == "__main__":
    main()
