"""The benchmark's instruments (diagrams.benchmark, diagrams.callback_timing): the floor
is the loop's own Diagram with every Python block emptied (same systems, ports and wiring;
nothing moves); the callback timer changes no result, leaves pydrake as it found it, times
every block's callbacks and accounts for the whole run; the instruction counter counts the
scenario's own run and says why when it cannot count; the model timings cover every law.
Timings themselves are not asserted (speed is measured by ``make bench``, never by a timed
test)."""

import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import LeafSystem

from diagrams.benchmark import bench_models, hollow_diagram
from diagrams.callback_timing import (
    REST,
    TIMED_DECLARATIONS,
    TOTAL,
    CallbackTimer,
    advance_once,
    by_block,
    collected_instructions,
    count_instructions,
    main,
    time_callbacks,
    time_derivatives,
    timing_declared_callbacks,
)
from diagrams.five_bar_diagram import build_five_bar_diagram
from models.config.scenario import load_scenario


def _wiring(diagram):
    return sorted((writer.get_name(), writer.get_output_port(out).get_name(),
                   reader.get_name(), reader.get_input_port(inp).get_name())
                  for (reader, inp), (writer, out) in diagram.connection_map().items())


def test_the_floor_is_the_loop_with_empty_blocks():
    closed_loop = build_five_bar_diagram(load_scenario().validate())
    floor = hollow_diagram(closed_loop)
    loop = closed_loop.diagram
    assert sorted(s.get_name() for s in floor.GetSystems()) == \
        sorted(s.get_name() for s in loop.GetSystems())
    assert _wiring(floor) == _wiring(loop)
    for system in loop.GetSystems():
        copy_ = floor.GetSubsystemByName(system.get_name())
        for index in range(system.num_output_ports()):
            assert copy_.GetOutputPort(system.get_output_port(index).get_name()).size() == \
                system.get_output_port(index).size()
        assert copy_.num_continuous_states() == system.num_continuous_states()
    # Empty callbacks: the floor's plant does not move, while the loop's does.
    plant_name = closed_loop.plant_name
    for diagram, moves in ((floor, False), (loop, True)):
        simulator = Simulator(diagram)
        plant = diagram.GetSubsystemByName(plant_name)
        context = plant.GetMyContextFromRoot(simulator.get_context())
        start = context.get_continuous_state_vector().CopyToVector()
        simulator.AdvanceTo(0.3)
        end = context.get_continuous_state_vector().CopyToVector()
        assert (not np.array_equal(start, end)) == moves


def test_the_model_timings_cover_every_law():
    results = bench_models(number=2, repeat=1)
    assert {label.split(" (")[0] for label in results} == {
        "ControlLaw.sampled_torque robust", "ControlLaw.torque robust",
        "five_bar_torque robust", "five_bar_torque classical", "FiveBar.forward_dynamics"}
    assert all(math.isfinite(value) and value > 0.0 for value in results.values())


def _final_state(diagram, duration):
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    return simulator.get_context().get_continuous_state_vector().CopyToVector()


def test_timing_the_callbacks_changes_no_result_and_restores_pydrake():
    declared = {name: getattr(LeafSystem, name) for name, *_ in TIMED_DECLARATIONS}
    declared["DeclareCacheEntry"] = LeafSystem.DeclareCacheEntry
    setup = load_scenario().validate()
    timer = CallbackTimer()
    with timing_declared_callbacks(timer):
        timed = build_five_bar_diagram(setup).diagram
    restore = time_derivatives(timed, timer)
    try:
        timed_state = _final_state(timed, 0.3)
    finally:
        for cls, method in restore:
            cls.DoCalcTimeDerivatives = method
    assert timer.calls, "nothing was timed"
    assert {name: getattr(LeafSystem, name) for name in declared} == declared
    untimed = build_five_bar_diagram(load_scenario().validate()).diagram
    np.testing.assert_array_equal(timed_state, _final_state(untimed, 0.3))


def test_the_callback_rows_account_for_the_whole_run():
    rows = time_callbacks(repeats=1)
    blocks = by_block(rows)
    # Every Python block of the default loop (its ideal encoder is wired around).
    assert {"five_bar_plant", "trajectory_source", "state_estimator", "controller",
            REST} <= set(blocks)
    assert sum(blocks.values()) == pytest.approx(rows[TOTAL][0], rel=1e-9)
    assert all(us > 0.0 for label, (us, _) in rows.items() if label != "five_bar_plant: "
               "cache entry")
    setup = load_scenario().validate()
    ticks = setup.simulation.duration / setup.period
    # One sample per period (t = 0 through the end); RK3: three derivatives per step, at
    # least one step per period.
    for label in ("controller: periodic update", "trajectory_source: periodic update",
                  "state_estimator: periodic update"):
        assert 1.0 <= rows[label][1] <= 1.0 + 2.0 / ticks, label
    assert rows["five_bar_plant: derivatives"][1] >= 3.0


def test_the_untimed_tick_on_a_campaign_run(capsys):
    # Run 0 of paper_robustness: 2^17-count encoders with a sample of delay (the encoder's
    # shift in the loop), nothing wrapped; µs per tick × real-time factor = the period.
    assert main(["--untimed", "--repeats", "1", "--campaign-run", "0"]) == 0
    found = re.fullmatch(r"([0-9.]+) µs per tick, real-time factor ([0-9.]+) \(best of 1\)",
                         capsys.readouterr().out.strip())
    assert found, "unexpected output"
    us, factor = map(float, found.groups())
    assert us > 0.0 and us * factor == pytest.approx(1e3, rel=0.02)  # period 1 ms [µs]


@pytest.mark.slow
def test_the_counted_run_is_the_scenarios_run():
    # What callgrind counts (--instructions): the whole run of the default scenario, its
    # kernel warm-up changing nothing; on the floor the plant does not move.
    run = advance_once()
    setup = load_scenario().validate()
    assert run["ticks"] == 1600 and run["final_time"] == setup.simulation.duration
    loop = build_five_bar_diagram(setup)
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(setup.simulation.simulator_config(setup.period), simulator)
    simulator.AdvanceTo(setup.simulation.duration)
    plant = loop.diagram.GetSubsystemByName(loop.plant_name)
    np.testing.assert_array_equal(run["final_state"], plant.GetMyContextFromRoot(
        simulator.get_context()).get_continuous_state_vector().CopyToVector())
    floor = hollow_diagram(loop)
    start = floor.GetSubsystemByName(loop.plant_name).GetMyContextFromRoot(
        floor.CreateDefaultContext()).get_continuous_state_vector().CopyToVector()
    np.testing.assert_array_equal(advance_once(floor=True)["final_state"], start)


def test_callgrinds_count_is_read_from_its_report():
    report = ("==16603== Events    : Ir\n==16603== Collected : 1200112053\n==16603== \n"
              "==16603== I   refs:      1,200,112,053\n")
    assert collected_instructions(report) == 1_200_112_053
    with pytest.raises(RuntimeError, match="(?s)no instruction count:\n.*Segmentation"):
        collected_instructions("==1== Process terminating\nSegmentation fault\n")


@pytest.mark.parametrize("valgrind, message", [
    ("true", "callgrind reported no instruction count"),  # ran, counted nothing
    ("false", r"the counted run failed \(1\)"),
    ("no-such-valgrind", "'no-such-valgrind' not found: --instructions needs valgrind"),
])
def test_the_instruction_counter_says_why_it_could_not_count(valgrind, message):
    error = FileNotFoundError if valgrind.startswith("no-such") else RuntimeError
    with pytest.raises(error, match=message):
        count_instructions(valgrind=valgrind)


def test_the_instruction_cli_without_valgrind_is_one_line_and_status_2(monkeypatch, capsys):
    monkeypatch.setattr("diagrams.callback_timing.shutil.which", lambda name: None)
    assert main(["--instructions"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: 'valgrind' not found") and "\n" not in err


def test_floor_without_instructions_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--floor"])
    assert exit_.value.code == 2 and "--floor" in capsys.readouterr().err
