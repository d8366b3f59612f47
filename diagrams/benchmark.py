"""Benchmarks (run on demand, not tests): ``make bench`` = ``python -m diagrams.benchmark``.

Speed targets are measured here, never in timed tests that would flake on a shared
machine. Two sections:

- the per-tick model functions on floats, timed with :mod:`timeit` (best of several
  repeats, so the number is the cost of the code, not of the machine's other load): the
  robust computed-torque law through :meth:`ControlLaw.sampled_torque` (the controller
  block's per-tick call: eq. 55 + the law on the input lists), through
  :meth:`ControlLaw.torque` (the same on arrays, with the full :class:`ComputedTorque`)
  and :func:`five_bar_torque` directly, the classical law, and
  :meth:`FiveBar.forward_dynamics` (one derivative evaluation of the plant). Inputs are
  on the paper's trajectory away from the locus (σ = 1) and at its crossing (σ = 0);
- the whole default scenario (:func:`bench_simulation`): its real-time factor and µs a
  tick (best of several runs, wall and CPU time of ``AdvanceTo``), interleaved with the
  same Diagram of empty blocks (the framework's floor, :func:`hollow_diagram`) and with
  the opt-in fixed-step integrator; the accuracy of both against a runge_kutta5 run at
  accuracy 1e-9 (joint trajectories); and a campaign's throughput
  (:func:`bench_campaign`, runs per CPU second).

``--per-block`` instead times every Python callback of the default run's blocks
(:mod:`diagrams.callback_timing`, an instrument that also runs on other commits): where a
tick's time goes.
"""

from __future__ import annotations

import argparse
import copy
import time
import timeit

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from diagrams.callback_timing import advance_seconds, print_callbacks, time_callbacks
from diagrams.campaign import load_campaign
from diagrams.campaign_worker import run_campaign_row
from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.simulation import simulate
from models.config.campaign import CAMPAIGN_DIRECTORY, expand_campaign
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
        lists = [[float(v) for v in values] for values in (
            (*state["q"], *state["q_dot"]), (*state["q_d"], *state["q_dot_d"]),
            state["q_ddot_d"], (*state["x"], *state["x_dot"]))]
        results[f"ControlLaw.sampled_torque robust ({where})"] = best_microseconds(
            lambda lists=lists: law.sampled_torque(*lists), number=number, repeat=repeat)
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


# ----------------------------------------------------------------------------- the run
class HollowBlock(LeafSystem):
    """A stand-in for one Python block of a loop: the same ports, state and periodic
    update, every callback empty (derivatives zero, outputs left as allocated; the ports
    that are state output ports in the block stay state output ports). A Diagram of these
    wired as the loop (:func:`hollow_diagram`) is the framework's floor: what a tick costs
    with no block code at all."""

    def __init__(self, block, context):
        super().__init__()
        self.set_name(block.get_name())
        for index in range(block.num_input_ports()):
            port = block.get_input_port(index)
            self.DeclareVectorInputPort(port.get_name(), port.size())
        outputs = [block.get_output_port(i) for i in range(block.num_output_ports())]
        continuous = block.num_continuous_states()
        state_index = None
        if continuous:
            state_index = self.DeclareContinuousState(BasicVector(np.zeros(continuous)),
                                                      continuous // 2, continuous // 2, 0)
        sizes = [context.get_discrete_state(g).size()
                 for g in range(block.num_discrete_state_groups())]
        groups = [self.DeclareDiscreteState(size) for size in sizes]
        if groups:
            event = block.GetUniquePeriodicDiscreteUpdateAttribute()
            self.DeclarePeriodicDiscreteUpdateEvent(event.period_sec(), event.offset_sec(),
                                                    self._nothing)
        # A sampled law holds each output in a state group of its own (zero-order hold).
        held = len(groups) == len(outputs) and [p.size() for p in outputs] == sizes
        for index, port in enumerate(outputs):
            if held:
                self.DeclareStateOutputPort(port.get_name(), groups[index])
            elif state_index is not None and port.get_name() == "end_effector_state":
                self.DeclareStateOutputPort(port.get_name(), state_index)
            else:
                self.DeclareVectorOutputPort(port.get_name(), port.size(), self._nothing)

    def _nothing(self, context, value):
        pass


class HollowPlant(HollowBlock):
    """A :class:`HollowBlock` with continuous state: its derivatives are zero (a separate
    class, so that the stateless stand-ins are not called for derivatives either)."""

    def __init__(self, block, context):
        super().__init__(block, context)
        self._zero = np.zeros(block.num_continuous_states())

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.SetFromVector(self._zero)


def hollow_diagram(closed_loop):
    """The Diagram of ``closed_loop`` with every Python block replaced by a
    :class:`HollowBlock` (Drake's own systems, the multiplexer and the log sink, kept as
    new copies), wired the same way."""
    diagram = closed_loop.diagram
    context = diagram.CreateDefaultContext()
    builder = DiagramBuilder()
    copies = {}
    for system in diagram.GetSystems():
        if isinstance(system, Multiplexer):
            copy_ = Multiplexer([system.get_input_port(i).size()
                                 for i in range(system.num_input_ports())])
        elif isinstance(system, VectorLogSink):
            copy_ = VectorLogSink(system.get_input_port().size(),
                                  closed_loop.setup.log_period)
        else:
            hollow = HollowPlant if system.num_continuous_states() else HollowBlock
            copy_ = hollow(system, system.GetMyContextFromRoot(context))
        copies[system.get_name()] = builder.AddNamedSystem(system.get_name(), copy_)
    for (reader, input_index), (writer, output_index) in diagram.connection_map().items():
        builder.Connect(copies[writer.get_name()].get_output_port(output_index),
                        copies[reader.get_name()].get_input_port(input_index))
    return builder.Build()


def _joint_difference(log, reference) -> float:
    q, q_ref = log["joint_state"][:, :2], reference["joint_state"][:, :2]
    n = min(len(q), len(q_ref))
    return float(np.max(np.abs(np.vectorize(wrap_angle)(q[:n] - q_ref[:n]))))


def bench_campaign(runs: int) -> dict:
    """Runs per CPU second of :func:`diagrams.campaign_worker.run_campaign_row` (one core,
    this process, the worker's plan memo) on the first ``runs`` runs of
    ``paper_robustness`` (robust, classical and PD in turn)."""
    campaign = load_campaign(CAMPAIGN_DIRECTORY / "paper_robustness.yaml")
    planned = expand_campaign(campaign)[:runs]
    cpu = time.process_time()
    for run in planned:
        run_campaign_row(run)
    cpu = time.process_time() - cpu
    return {"campaign_runs": len(planned), "campaign_cpu_s": cpu,
            "campaign_runs_per_cpu_second": len(planned) / cpu}


def bench_simulation(repeats: int = 5, campaign_runs: int = 12) -> dict:
    """The default scenario: real-time factor (best of ``repeats``, wall and CPU time of
    ``AdvanceTo``), interleaved with the same Diagram of hollow blocks (the floor) and
    with the opt-in fixed-step integrator; accuracy of both against a runge_kutta5 run at
    accuracy 1e-9 (max joint-angle difference over the logged samples); campaign
    throughput (:func:`bench_campaign`)."""
    setup = load_scenario().validate()
    duration = setup.simulation.duration
    fixed = copy.deepcopy(setup.scenario)
    fixed.simulation.fixed_step = True
    fixed_setup = fixed.validate()
    reference = copy.deepcopy(setup.scenario)
    reference.simulation.integrator, reference.simulation.accuracy = "runge_kutta5", 1e-9
    config = setup.simulation.simulator_config(setup.period)
    floor = hollow_diagram(build_five_bar_diagram(setup))
    times = {"default": [], "floor": [], "fixed_step": []}
    fixed_config = fixed_setup.simulation.simulator_config(setup.period)
    for _ in range(repeats):
        # Each repeat validates and plans afresh: the plan's memoized references
        # (CrossingTrajectory.references) are cold, as in a single run.
        times["default"].append(advance_seconds(
            build_five_bar_diagram(setup.scenario.validate()).diagram, duration, config))
        times["floor"].append(advance_seconds(floor, duration, config))
        times["fixed_step"].append(advance_seconds(
            build_five_bar_diagram(fixed.validate()).diagram, duration, fixed_config))
    default, fixed_run = simulate(setup), simulate(fixed_setup)
    tight = simulate(reference.validate())
    result = {}
    for name, samples in times.items():
        wall, cpu = min(w for w, _ in samples), min(c for _, c in samples)
        result[f"{name}_real_time_factor"] = duration / wall
        result[f"{name}_real_time_factor_cpu"] = duration / cpu
        result[f"{name}_us_per_tick"] = cpu / (duration / setup.period) * 1e6
    result.update({
        "integrator_steps": default.extras["integrator_steps"],
        "fixed_step_integrator_steps": fixed_run.extras["integrator_steps"],
        "reference_integrator_steps": tight.extras["integrator_steps"],
        "joint_difference_vs_reference_rad": _joint_difference(default.log, tight.log),
        "fixed_step_joint_difference_vs_reference_rad": _joint_difference(fixed_run.log,
                                                                          tight.log),
        "success": default.metrics["success"] and fixed_run.metrics["success"],
    })
    if campaign_runs > 0:
        result.update(bench_campaign(campaign_runs))
    return result


def print_simulation(result: dict) -> None:
    print("\ndefault scenario (1.6 s simulated, 1 kHz control): best of the runs, "
          "interleaved with its floor and the fixed-step run")
    print("-" * 64)
    for key, value in result.items():
        print(f"{key:46s} {value:.4g}" if isinstance(value, float) else f"{key:46s} {value}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.benchmark",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeat", type=int, default=7, help="repeats (best is kept)")
    parser.add_argument("--simulation-repeats", type=int, default=10,
                        help="runs of the default scenario (best is kept); 0 skips it")
    parser.add_argument("--campaign-runs", type=int, default=12,
                        help="runs of paper_robustness timed for the throughput; 0 skips it")
    parser.add_argument("--per-block", action="store_true",
                        help="only the µs per tick of each block's callbacks "
                             "(diagrams.callback_timing)")
    parser.add_argument("--campaign-run", type=int, default=None,
                        help="with --per-block: run N of paper_robustness instead of the "
                             "default scenario")
    args = parser.parse_args(argv)
    if args.per_block:
        print_callbacks(time_callbacks(max(args.simulation_repeats, 1), args.campaign_run))
        return 0
    print_table("models (per call, floats)", bench_models(number=args.number,
                                                           repeat=args.repeat))
    if args.simulation_repeats > 0:
        print_simulation(bench_simulation(args.simulation_repeats, args.campaign_runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
