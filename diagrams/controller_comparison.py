"""The controllers side by side (issue 15): robust CTC, TVLQR, PD, classical CTC.

Over a campaign's ``runs.csv`` (``models/scenarios/campaigns/controller_comparison.yaml``:
the four kinds on the same perturbation draws) :func:`comparison_table` gives, per kind,
the success rate and the median / 95th percentile / max of the maximum joint and
Cartesian tracking errors, the peak torque and the torque smoothness (largest jump of
the torque between two ticks, friction feed-forward removed). Errors and jumps are over
the runs that simulated to the end (a stopped run's numbers describe a divergence, not a
tracking); the peak torque is over all runs. :func:`controller_tick_microseconds` times
one tick of each controller block (its update), :func:`tvlqr_solve_times` the offline
solves of the TVLQR. Figures: :func:`plot_comparison`.

    python -m diagrams.controller_comparison out/campaigns/controller_comparison/runs.csv
    python -m diagrams.controller_comparison --ticks --solve-times
"""

from __future__ import annotations

import argparse
import copy
import math
import time
import timeit

import matplotlib.pyplot as plt
import numpy as np

from blocks.five_bar_plant import FiveBarPlant
from diagrams.campaign import read_campaign_rows
from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.tvlqr import solve_with_drake
from models.config.scenario import Scenario
from models.control import tvlqr

KINDS = ("robust", "tvlqr", "pd", "classical")
#: (column of runs.csv, label, scale to the unit in the label, over completed runs only?)
METRICS = (
    ("max_joint_error_rad", "max |q_d − q| [mrad]", 1e3, True),
    ("max_cartesian_error_m", "max |x_d − x| [mm]", 1e3, True),
    ("peak_torque_Nm", "peak |τ| [N·m]", 1.0, False),
    ("max_torque_jump_Nm", "max |Δτ| per tick [N·m]", 1.0, True),
)


def _triple(values) -> tuple[float, float, float]:
    values = np.asarray([v for v in values if math.isfinite(v)], float)
    if not values.size:
        return (math.nan, math.nan, math.nan)
    return (float(np.median(values)), float(np.percentile(values, 95)), float(values.max()))


def comparison_table(rows: list[dict], kinds=KINDS) -> list[dict]:
    """One dict per kind present in ``rows``: ``kind``, ``runs``, ``successes``,
    ``success_rate``, ``completed`` and, for each of :data:`METRICS`, ``column:
    (median, p95, max)`` in the label's unit."""
    table = []
    for kind in [k for k in kinds if any(r["kind"] == k for r in rows)]:
        members = [r for r in rows if r["kind"] == kind]
        completed = [r for r in members if not r["failure"]]
        entry = {"kind": kind, "runs": len(members),
                 "successes": sum(bool(r["success"]) for r in members),
                 "completed": len(completed)}
        entry["success_rate"] = entry["successes"] / len(members)
        for column, _, scale, completed_only in METRICS:
            entry[column] = _triple(scale * float(r[column])
                                    for r in (completed if completed_only else members))
        table.append(entry)
    return table


def format_table(table: list[dict], ticks: dict | None = None) -> str:
    """The table as Markdown (med / p95 / max), with µs per tick when ``ticks`` is given."""
    header = ["kind", "success", "completed"] + [label for _, label, _, _ in METRICS]
    if ticks:
        header.append("µs per tick")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for entry in table:
        cells = [entry["kind"], f"{entry['successes']}/{entry['runs']}",
                 f"{entry['completed']}/{entry['runs']}"]
        for column, _, _, _ in METRICS:
            cells.append(" / ".join("–" if math.isnan(v) else f"{v:.3g}"
                                    for v in entry[column]))
        if ticks:
            cells.append(f"{ticks.get(entry['kind'], math.nan):.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def controller_tick_microseconds(kinds=KINDS, *, t: float = 0.2, number: int = 500,
                                 repeat: int = 5) -> dict:
    """µs of one controller update (the block's law on its inputs, as at every 1 kHz
    tick) per kind, on the paper's scenario at time ``t``: best of ``repeat`` means of
    ``number`` calls, so it is the code's cost, not the machine's load."""
    results = {}
    for kind in kinds:
        scenario = Scenario()
        scenario.controller.kind = kind
        closed_loop = build_five_bar_diagram(scenario, log_signals=False)
        context = closed_loop.diagram.CreateDefaultContext()
        context.SetTime(t)
        controller = closed_loop.subsystem("controller")
        controller_context = controller.GetMyContextFromRoot(context)
        for index in range(controller.num_input_ports()):  # freeze the inputs
            port = controller.get_input_port(index)
            port.FixValue(controller_context, port.Eval(controller_context).copy())

        def tick(controller=controller, controller_context=controller_context):
            controller._compute(controller_context)

        tick()
        results[kind] = min(timeit.repeat(tick, number=number, repeat=repeat)) / number * 1e6
    return results


def tvlqr_solve_times(*, with_drake: bool = True, with_friction: bool = False) -> dict:
    """Wall time [s] of the TVLQR solves along the paper's plan (no cache): the nominal,
    the SciPy Riccati solve, Drake's ``FiniteHorizonLinearQuadraticRegulator`` on the
    frictionless plant block (what ``solver: drake`` does) and, with ``with_friction``,
    on the plant with its smoothed friction (the first probe's configuration)."""
    setup = Scenario().validate()
    plan, model = setup.trajectory, setup.controller_model
    start = time.perf_counter()
    nominal = tvlqr.nominal_along(plan, model)
    times = {"nominal_s": time.perf_counter() - start}
    weights = tvlqr.LqrWeights()
    times["riccati_scipy_s"] = tvlqr.solve_riccati(model, nominal, weights).solve_time_s
    if with_drake:
        times["drake_frictionless_plant_s"] = solve_with_drake(model, nominal,
                                                               weights).solve_time_s
    if with_friction:
        plant = FiveBarPlant(robot=model, initial_end_effector_position=plan.position(0.0),
                             type1_margin=0.0)
        friction_nominal = copy.copy(nominal)
        object.__setattr__(friction_nominal, "friction", np.zeros_like(nominal.friction))
        times["drake_plant_with_friction_s"] = solve_with_drake(
            model, friction_nominal, weights, plant=plant).solve_time_s
    return times


def plot_comparison(table: list[dict], rows: list[dict], ticks: dict | None = None):
    """Success rate, error, torque and smoothness distributions per kind (box plots over
    the completed runs; peak torque over all runs, log scale). Returns the Figure."""

    kinds = [entry["kind"] for entry in table]
    panels = 2 + len(METRICS) - 1 + (1 if ticks else 0)
    figure, axes = plt.subplots(1, panels, figsize=(3.2 * panels, 3.4))
    axes[0].bar(kinds, [100 * e["success_rate"] for e in table], color="tab:blue")
    axes[0].set_ylabel("success [%]")
    axes[0].set_ylim(0, 105)
    for axis, (column, label, scale, completed_only) in zip(axes[1:], METRICS, strict=False):
        data = []
        for kind in kinds:
            members = [r for r in rows if r["kind"] == kind
                       and (not completed_only or not r["failure"])]
            values = [scale * float(r[column]) for r in members]
            data.append([v for v in values if math.isfinite(v)] or [math.nan])
        axis.boxplot(data, tick_labels=kinds, whis=(5, 95))
        axis.set_title(label, fontsize=9)
        if column == "peak_torque_Nm":
            axis.set_yscale("log")
    if ticks:
        axes[-1].bar(kinds, [ticks.get(k, math.nan) for k in kinds], color="tab:gray")
        axes[-1].set_title("µs per controller tick", fontsize=9)
    for axis in axes:
        axis.tick_params(axis="x", labelrotation=30, labelsize=8)
    figure.tight_layout()
    return figure


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.controller_comparison",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("runs_csv", nargs="?", help="a controller_comparison runs.csv")
    parser.add_argument("--ticks", action="store_true", help="time one tick per controller")
    parser.add_argument("--solve-times", action="store_true", help="time the TVLQR solves")
    parser.add_argument("--with-friction", action="store_true",
                        help="with --solve-times: also Drake on the plant with friction")
    args = parser.parse_args(argv)
    ticks = controller_tick_microseconds() if args.ticks else None
    if args.runs_csv:
        print(format_table(comparison_table(read_campaign_rows(args.runs_csv)), ticks))
    elif ticks:
        for kind, microseconds in ticks.items():
            print(f"{kind:10s} {microseconds:7.1f} µs per tick")
    if args.solve_times:
        for key, value in tvlqr_solve_times(with_friction=args.with_friction).items():
            print(f"{key:32s} {value:7.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
