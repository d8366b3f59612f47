"""Per-tick costs of the models (a script, not a test): ``python benchmarks/run_benchmarks.py``.

Times with :mod:`timeit` (best of several repeats, so the number is the cost of the code,
not of the machine's other load) one evaluation of

- the robust computed-torque law, through :meth:`ControlLaw.torque` (eq. 55 + the law) and
  :func:`five_bar_torque` directly, on floats (target ≤ 10 µs a tick);
- the classical law, for comparison;
- the plant's :meth:`FiveBar.forward_dynamics` (one derivative evaluation);

then the whole default scenario through ``diagrams.simulation.simulate``
(:mod:`bench_simulation`: wall time, real-time factor, and the accuracy check against a
10× tighter integrator).

Inputs are NumPy arrays of float64, as a Drake block receives them from its ports, taken on
the paper's trajectory (Table 2) both away from the Type 2 locus (σ = 1) and at its crossing
(σ = 0). Sections are functions returning ``{label: microseconds}``; :func:`main` prints them.
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from models.computed_torque import ControlLaw, five_bar_torque  # noqa: E402
from models.five_bar import FiveBar  # noqa: E402
from models.trajectory import paper_trajectory  # noqa: E402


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeat", type=int, default=7, help="repeats (best is kept)")
    parser.add_argument("--simulation-repeats", type=int, default=5,
                        help="runs of the default scenario (best is kept); 0 skips it")
    args = parser.parse_args(argv)
    print_table("models (per call, floats)", bench_models(number=args.number,
                                                           repeat=args.repeat))
    if args.simulation_repeats > 0:
        from bench_simulation import bench_simulation, print_simulation

        print_simulation(bench_simulation(args.simulation_repeats))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
