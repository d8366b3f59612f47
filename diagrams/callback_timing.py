"""Where a tick's time goes: every Python callback of a loop's blocks, timed.

    python -m diagrams.benchmark --per-block                 # this checkout
    cd OTHER_CHECKOUT && PYTHONPATH=. python THIS_CHECKOUT/diagrams/callback_timing.py
    python -m diagrams.callback_timing --instructions [--floor]  # counted, not timed

The timer needs no list of the blocks' methods: while the loop is built, it wraps each
Python callback as its block declares it (``LeafSystem.DeclareVectorOutputPort``,
``DeclareAbstractOutputPort``, the periodic discrete and unrestricted update events, the
``calc`` of a ``ValueProducer`` given to ``DeclareCacheEntry``) and every Python
``DoCalcTimeDerivatives``. So it times any mechanism's blocks, and any commit's the same
way (it uses only ``models.config.scenario.load_scenario``,
``diagrams.five_bar_diagram.build_five_bar_diagram`` and, with ``--campaign-run``, the
campaign loaders): the before and after of a change are measured by one instrument.

The time of a callback excludes the callbacks it triggers (an upstream output port
evaluated inside it is counted where it is computed). ``Drake and the rest`` is the run's
wall time minus all callbacks: the framework (events, caching, integrator), the port
copies into C++ and the log sinks. Timing a call adds about 0.2 µs to it: compare rows
with each other and across commits, not with ``make bench``'s totals. Wall clock: run it
on a quiet machine (each repeat is built and planned afresh; the repeat with the least
total is kept). Initialization events are not timed (once a run). ``--untimed`` runs the
same loop with nothing wrapped: the whole tick's µs and the real-time factor, comparable
across commits.

``--instructions`` counts instead of timing: it runs the loop once in a child process under
valgrind's callgrind, which counts the machine instructions executed inside
``Simulator::AdvanceTo`` (the Python interpreter, pybind11, NumPy, Drake and the compiled
kernels alike). The count does not depend on what else the machine is doing, so two
commits are compared without interleaving (``--floor``: the same Diagram with empty blocks,
:func:`diagrams.benchmark.hollow_diagram`). It needs valgrind (Debian's ``valgrind``) and
takes about four minutes, nearly all of it pydrake's import under valgrind.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import shutil
import subprocess
import sys
import tempfile
import time
import types

#: ``LeafSystem`` declarations whose callback (positional index, keyword) is timed.
TIMED_DECLARATIONS = (
    ("DeclareVectorOutputPort", 2, "calc"),
    ("DeclareAbstractOutputPort", 2, "calc"),
    ("DeclarePeriodicDiscreteUpdateEvent", 2, "update"),
    ("DeclarePeriodicUnrestrictedUpdateEvent", 2, "update"),
)
#: The row of everything that is not a Python callback, and the run's total.
REST, TOTAL = "Drake and the rest", "total"
#: callgrind counts only inside the Simulator's ``AdvanceTo`` (not the import, the build or
#: ``Initialize``).
CALLGRIND_OPTIONS = ("--tool=callgrind", "--collect-atstart=no",
                     "--toggle-collect=*Simulator*AdvanceTo*")


class CallbackTimer:
    """Accumulates the exclusive wall time and the calls of each timed callback, by
    ``"system name: callback"`` (the output port's name, ``periodic update``,
    ``cache entry`` or ``derivatives``)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._nested: list[float] = []

    def clear(self):
        self.seconds.clear()
        self.calls.clear()

    def wrap(self, function, system, what: str):
        """``function`` timed under ``system``'s name (read at the first call: names are
        set after construction)."""
        label = None

        def timed(*args):
            nonlocal label
            if label is None:
                label = f"{system.get_name() or type(system).__name__}: {what}"
            self._nested.append(0.0)
            start = time.perf_counter()
            try:
                return function(*args)
            finally:
                elapsed = time.perf_counter() - start
                inner = self._nested.pop()
                self.seconds[label] = self.seconds.get(label, 0.0) + elapsed - inner
                self.calls[label] = self.calls.get(label, 0) + 1
                if self._nested:
                    self._nested[-1] += elapsed

        timed.timed_callback = True
        return timed


@contextlib.contextmanager
def timing_declared_callbacks(timer: CallbackTimer):
    """While active, every block declared wraps its callbacks with ``timer``; on exit
    ``LeafSystem`` and the ``ValueProducer`` names are restored (the wrapped callbacks of
    the blocks built inside stay wrapped)."""
    import pydrake.all  # noqa: F401  (every module that adds LeafSystem overloads, first)
    import pydrake.systems.framework as framework
    from pydrake.systems.framework import LeafSystem

    restore = []
    pending = []  # cache-entry calcs made before DeclareCacheEntry names their system
    real_value_producer = framework.ValueProducer

    def value_producer(*, allocate, calc):
        holder = {"system": None}
        pending.append(holder)
        lazy = _LazySystem(holder)
        return real_value_producer(allocate=allocate,
                                   calc=timer.wrap(calc, lazy, "cache entry"))

    def declaring(name, position, keyword):
        original = getattr(LeafSystem, name)

        def declare(system, *args, **kwargs):
            args = list(args)
            what = args[0] if "OutputPort" in name and args else \
                kwargs.get("name", "periodic update")
            if len(args) > position and callable(args[position]):
                args[position] = timer.wrap(args[position], system, what)
            elif callable(kwargs.get(keyword)):
                kwargs[keyword] = timer.wrap(kwargs[keyword], system, what)
            return original(system, *args, **kwargs)

        restore.append((LeafSystem, name, original))
        setattr(LeafSystem, name, declare)

    for name, position, keyword in TIMED_DECLARATIONS:
        declaring(name, position, keyword)
    original_cache_entry = LeafSystem.DeclareCacheEntry

    def declare_cache_entry(system, *args, **kwargs):
        for holder in pending:
            holder["system"] = system
        pending.clear()
        return original_cache_entry(system, *args, **kwargs)

    restore.append((LeafSystem, "DeclareCacheEntry", original_cache_entry))
    LeafSystem.DeclareCacheEntry = declare_cache_entry
    # The blocks' modules imported ValueProducer by name: patch those names too.
    for module in [framework, *list(sys.modules.values())]:
        if getattr(module, "ValueProducer", None) is real_value_producer:
            restore.append((module, "ValueProducer", real_value_producer))
            module.ValueProducer = value_producer
    try:
        yield timer
    finally:
        for owner, name, original in reversed(restore):
            setattr(owner, name, original)


class _LazySystem:
    """The system a cache entry's calc belongs to, known once it is declared."""

    def __init__(self, holder):
        self._holder = holder

    def get_name(self):
        system = self._holder["system"]
        return "?" if system is None else system.get_name()


def time_derivatives(diagram, timer: CallbackTimer) -> list:
    """Wrap the Python ``DoCalcTimeDerivatives`` of ``diagram``'s systems' classes (the
    nearest override in each one's MRO) with ``timer``, once per class; returns
    ``(class, original)`` pairs to restore."""
    restore = []
    for system in diagram.GetSystems():
        for cls in type(system).__mro__:
            method = cls.__dict__.get("DoCalcTimeDerivatives")
            if method is None:
                continue
            # A Python override only: wrapping pydrake's own (an instancemethod on a
            # binding class) would make the C++ trampoline call the wrapper back.
            if isinstance(method, types.FunctionType) and \
                    not getattr(method, "timed_callback", False):
                timed = timer.wrap(method, system, "derivatives")
                restore.append((cls, method))
                cls.DoCalcTimeDerivatives = timed
            break
    return restore


def default_setup(campaign_run: int | None = None):
    """The default scenario, or run ``campaign_run`` of ``paper_robustness``, validated
    (planned afresh)."""
    if campaign_run is None:
        from models.config.scenario import load_scenario
        return load_scenario().validate()
    from diagrams.campaign import load_campaign
    from diagrams.mechanisms import load_scenario_file
    from models.config.campaign import CAMPAIGN_DIRECTORY, expand_campaign
    run = expand_campaign(load_campaign(CAMPAIGN_DIRECTORY / "paper_robustness.yaml"))[
        campaign_run]
    return load_scenario_file(text=run.scenario_yaml).validate()


def _simulator_config(setup):
    try:
        return setup.simulation.simulator_config(setup.period)
    except TypeError:  # commits before the control period was an argument
        return setup.simulation.simulator_config()


def advance_seconds(diagram, duration: float, config) -> tuple[float, float]:
    """``(wall, CPU)`` seconds of ``Initialize`` and ``AdvanceTo(duration)`` of a bare
    Simulator of ``diagram`` with ``config`` (no monitor, as ``make bench``)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    simulator = Simulator(diagram)
    ApplySimulatorConfig(config, simulator)
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - wall, time.process_time() - cpu


def _advance(setup, diagram) -> float:
    """Wall seconds of :func:`advance_seconds` with the scenario's duration and config."""
    return advance_seconds(diagram, setup.simulation.duration, _simulator_config(setup))[0]


def time_untimed(repeats: int = 5, campaign_run: int | None = None) -> dict:
    """The same runs as :func:`time_callbacks` with nothing wrapped: ``us_per_tick`` and
    ``real_time_factor`` of the best of ``repeats`` (each built and planned afresh), the
    commit-independent measure of a whole tick."""
    from diagrams.five_bar_diagram import build_five_bar_diagram

    best = None
    for _ in range(max(int(repeats), 1)):
        setup = default_setup(campaign_run)
        wall = _advance(setup, build_five_bar_diagram(setup).diagram)
        best = wall if best is None else min(best, wall)
    ticks = setup.simulation.duration / setup.period
    return {"us_per_tick": best / ticks * 1e6,
            "real_time_factor": setup.simulation.duration / best}


def time_callbacks(repeats: int = 5, campaign_run: int | None = None) -> dict:
    """``{"system: callback": (µs per tick, calls per tick)}`` plus :data:`REST` and
    :data:`TOTAL` (µs per tick, calls 0) for the default scenario (or a
    ``paper_robustness`` run), the repeat with the least total of ``repeats``."""
    from diagrams.five_bar_diagram import build_five_bar_diagram

    timer = CallbackTimer()
    best = None
    for _ in range(max(int(repeats), 1)):
        setup = default_setup(campaign_run)
        with timing_declared_callbacks(timer):
            diagram = build_five_bar_diagram(setup).diagram
        restore = time_derivatives(diagram, timer)
        try:
            timer.clear()
            wall = _advance(setup, diagram)
        finally:
            for cls, method in restore:
                cls.DoCalcTimeDerivatives = method
        ticks = setup.simulation.duration / setup.period
        rows = {label: (seconds / ticks * 1e6, timer.calls[label] / ticks)
                for label, seconds in timer.seconds.items()}
        rows[REST] = (wall / ticks * 1e6 - sum(us for us, _ in rows.values()), 0.0)
        rows[TOTAL] = (wall / ticks * 1e6, 0.0)
        if best is None or rows[TOTAL][0] < best[TOTAL][0]:
            best = rows
    return best


def by_block(rows: dict) -> dict:
    """µs per tick summed by system (the part of a label before ``": "``), with
    :data:`REST` (they sum to the total)."""
    blocks: dict[str, float] = {}
    for label, (us, _) in rows.items():
        if label == TOTAL:
            continue
        block = label.split(": ")[0]
        blocks[block] = blocks.get(block, 0.0) + us
    return blocks


def print_callbacks(rows: dict) -> None:
    print("\nµs per tick by callback (exclusive of the callbacks it triggers)")
    print("-" * 72)
    for label, (us, calls) in sorted(rows.items(), key=lambda item: -item[1][0]):
        if label in (REST, TOTAL):
            continue
        print(f"{label:52s} {us:8.2f}  {calls:5.2f} calls")
    print(f"{REST:52s} {rows[REST][0]:8.2f}")
    print(f"{TOTAL:52s} {rows[TOTAL][0]:8.2f}")
    print("\nµs per tick by block")
    print("-" * 72)
    for block, us in sorted(by_block(rows).items(), key=lambda item: -item[1]):
        print(f"{block:52s} {us:8.2f}")
    print(f"{TOTAL:52s} {rows[TOTAL][0]:8.2f}")


def advance_once(campaign_run: int | None = None, *, floor: bool = False) -> dict:
    """One run of the loop (the default scenario, or run ``campaign_run`` of
    ``paper_robustness``; ``floor``: its Diagram with empty blocks), as
    :func:`count_instructions` counts it: one time-derivative evaluation first, so that the
    compiled kernels are loaded (Numba reads them from its disk cache at their first call)
    before ``AdvanceTo``; then ``Initialize`` and ``AdvanceTo`` the duration. Returns
    ``{"ticks", "final_time", "final_state"}`` (the plant's continuous state)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from diagrams.five_bar_diagram import build_five_bar_diagram

    setup = default_setup(campaign_run)
    closed_loop = build_five_bar_diagram(setup)
    diagram = closed_loop.diagram
    if floor:
        from diagrams.benchmark import hollow_diagram
        diagram = hollow_diagram(closed_loop)
    diagram.EvalTimeDerivatives(diagram.CreateDefaultContext())
    simulator = Simulator(diagram)
    ApplySimulatorConfig(_simulator_config(setup), simulator)
    simulator.Initialize()
    simulator.AdvanceTo(setup.simulation.duration)
    plant = diagram.GetSubsystemByName(closed_loop.plant_name)
    return {"ticks": round(setup.simulation.duration / setup.period),
            "final_time": simulator.get_context().get_time(),
            "final_state": plant.GetMyContextFromRoot(simulator.get_context())
            .get_continuous_state_vector().CopyToVector()}


def collected_instructions(valgrind_report: str) -> int:
    """The instruction count callgrind reports on standard error (``Collected : N``);
    ``RuntimeError`` quoting the report's end when it has none (the child failed)."""
    found = re.findall(r"Collected\s*:\s*([0-9,]+)", valgrind_report)
    if not found:
        tail = "\n".join(valgrind_report.strip().splitlines()[-15:])
        raise RuntimeError(f"callgrind reported no instruction count:\n{tail}")
    return int(found[-1].replace(",", ""))


def count_instructions(campaign_run: int | None = None, *, floor: bool = False,
                       valgrind: str = "valgrind") -> dict:
    """Machine instructions per tick of :func:`advance_once`, counted by callgrind in a
    child process that imports the code this process would (same working directory and
    ``PYTHONPATH``): ``{"instructions", "ticks", "instructions_per_tick"}``. Raises
    ``FileNotFoundError`` when ``valgrind`` is not installed."""
    executable = shutil.which(valgrind)
    if executable is None:
        raise FileNotFoundError(f"{valgrind!r} not found: --instructions needs valgrind "
                                "(Debian: apt-get install valgrind)")
    child = [sys.executable, __file__, "--advance-once"]
    if campaign_run is not None:
        child += ["--campaign-run", str(campaign_run)]
    if floor:
        child.append("--floor")
    with tempfile.TemporaryDirectory() as directory:
        result = subprocess.run(
            [executable, *CALLGRIND_OPTIONS,
             f"--callgrind-out-file={directory}/callgrind.out", *child],
            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"the counted run failed ({result.returncode}):\n"
                           + "\n".join(result.stderr.strip().splitlines()[-15:]))
    instructions = collected_instructions(result.stderr)
    ticks = re.search(r"^ticks (\d+)$", result.stdout, flags=re.M)
    if ticks is None:
        raise RuntimeError(f"the counted run printed no tick count:\n{result.stdout[-2000:]}")
    ticks = int(ticks.group(1))
    return {"instructions": instructions, "ticks": ticks,
            "instructions_per_tick": instructions / ticks}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m diagrams.callback_timing",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs (best is kept)")
    parser.add_argument("--campaign-run", type=int, default=None,
                        help="time run N of paper_robustness instead of the default scenario")
    parser.add_argument("--untimed", action="store_true",
                        help="only the whole tick, nothing wrapped (µs per tick, real-time "
                             "factor)")
    parser.add_argument("--instructions", action="store_true",
                        help="count the machine instructions per tick under valgrind's "
                             "callgrind instead of timing (about four minutes)")
    parser.add_argument("--floor", action="store_true",
                        help="with --instructions: the same Diagram with empty blocks")
    parser.add_argument("--advance-once", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.floor and not (args.instructions or args.advance_once):
        parser.error("--floor counts the empty-block Diagram: it needs --instructions")
    if args.advance_once:  # the child process --instructions counts
        print(f"ticks {advance_once(args.campaign_run, floor=args.floor)['ticks']}")
        return 0
    if args.instructions:
        try:
            result = count_instructions(args.campaign_run, floor=args.floor)
        except (FileNotFoundError, RuntimeError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"{result['instructions_per_tick']:,.0f} instructions per tick "
              f"({result['instructions']:,} in AdvanceTo, {result['ticks']} ticks)")
        return 0
    if args.untimed:
        result = time_untimed(args.repeats, args.campaign_run)
        print(f"{result['us_per_tick']:.1f} µs per tick, real-time factor "
              f"{result['real_time_factor']:.2f} (best of {max(args.repeats, 1)})")
        return 0
    print_callbacks(time_callbacks(args.repeats, args.campaign_run))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
