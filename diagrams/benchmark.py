"""Benchmarks (run on demand, not tests): ``make bench`` = ``python -m diagrams.benchmark``.

Speed targets are measured here, never in timed tests that would flake on a shared
machine. Two sections:

- the per-tick model functions on floats, timed with :mod:`timeit` (best of several
  repeats, so the number is the cost of the code, not of the machine's other load): the
  robust computed-torque law through :meth:`ControlLaw.torque` (eq. 55 + the law) and
  :func:`five_bar_torque` directly (target ≤ 10 µs a tick), the classical law, and
  :meth:`FiveBar.forward_dynamics` (one derivative evaluation of the plant). Inputs are
  NumPy float arrays, as a block receives them, on the paper's trajectory away from the
  locus (σ = 1) and at its crossing (σ = 0);
- the whole default scenario through :func:`diagrams.simulation.simulate`: wall time and
  real-time factor (best of several runs, one process), and the accuracy check against a
  run with a 10× tighter integrator accuracy and step (joint trajectories).
"""

from __future__ import annotations

import argparse
import copy
import timeit

import numpy as np

from diagrams.simulation import simulate
from models.config.scenario import load_scenario
from models.control.computed_torque import ControlLaw, five_bar_torque, wrap_angle
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory


def best_microseconds(function, *, number: int = 2000, repeat: int = 7) -> float:
    """Best-of-``repeat`` mean time of one call [µs]."""
    function()  # warm up (caches, lazy imports)
    return min(timeit.repeat(function, number=number, repeat=repeat)) / number * 1e6


def _tick_inputs(plan, t: float) -> dict:
    x, x_dot, _ = plan.cartesian(t)
    q, q_dot, q_ddot = plan.joint(t)
    return dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q + 1e-3, q_dot_d=q_dot + 1e-2,
                q_ddot_d=q_ddot)


def bench_models(*, number: int = 2000, repeat: int = 7) -> dict:
    """``{label: µs per call}`` for the per-tick model functions on floats."""
    robot = FiveBar.paper_prototype()
    plan = paper_trajectory(robot)
    law = ControlLaw(model=robot, kind="robust")
    results = {}
    for where, t in (("σ=1", 0.2), ("on locus", plan.crossing_times[0])):
        state = _tick_inputs(plan, t)
        direct = dict(x=state["x"], x_dot=state["x_dot"], q=state["q"], q_dot=state["q_dot"],
                      u=state["q_ddot_d"], q_dot_d=state["q_dot_d"])
        results[f"ControlLaw.torque robust ({where})"] = best_microseconds(
            lambda state=state: law.torque(**state), number=number, repeat=repeat)
        results[f"five_bar_torque robust ({where})"] = best_microseconds(
            lambda direct=direct: five_bar_torque(robot, kind="robust", **direct),
            number=number, repeat=repeat)
    state = _tick_inputs(plan, 0.2)
    direct = dict(x=state["x"], x_dot=state["x_dot"], q=state["q"], q_dot=state["q_dot"],
                  u=state["q_ddot_d"], q_dot_d=state["q_dot_d"])
    results["five_bar_torque classical (σ=1)"] = best_microseconds(
        lambda: five_bar_torque(robot, kind="classical", **direct), number=number, repeat=repeat)
    tau = law.torque(**state).torque
    results["FiveBar.forward_dynamics"] = best_microseconds(
        lambda: robot.forward_dynamics(state["x"], state["x_dot"], tau), number=number,
        repeat=repeat)
    return results


def print_table(title: str, results: dict) -> None:
    width = max(len(label) for label in results)
    print(f"\n{title}")
    print(f"{'':-<{width + 12}}")
    for label, microseconds in results.items():
        print(f"{label:<{width}}  {microseconds:7.2f} µs")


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.benchmark",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeat", type=int, default=7, help="repeats (best is kept)")
    parser.add_argument("--simulation-repeats", type=int, default=5,
                        help="runs of the default scenario (best is kept); 0 skips it")
    args = parser.parse_args(argv)
    print_table("models (per call, floats)", bench_models(number=args.number,
                                                           repeat=args.repeat))
    if args.simulation_repeats > 0:
        print_simulation(bench_simulation(args.simulation_repeats))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
