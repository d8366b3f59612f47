"""The benchmark's instruments (diagrams.benchmark): the floor is the loop's own Diagram
with every Python block emptied (same systems, ports and wiring; nothing moves), the
per-block timer names methods the blocks have and accounts for the whole run, and the
model timings cover every law. Timings themselves are not asserted (speed is measured
by ``make bench``, never by a timed test)."""

import importlib
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.benchmark import BLOCK_CALLBACKS, bench_blocks, bench_models, hollow_diagram
from diagrams.five_bar_diagram import build_five_bar_diagram
from models.config.scenario import load_scenario


@pytest.mark.parametrize("label, module, name, method", BLOCK_CALLBACKS)
def test_the_per_block_timer_names_methods_the_blocks_have(label, module, name, method):
    block = getattr(importlib.import_module(module), name)
    assert callable(getattr(block, method, None)), f"{label}: {name}.{method} is gone"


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


@pytest.mark.slow
def test_the_per_block_rows_account_for_the_whole_run():
    row = bench_blocks(repeats=1)
    labels = {label for label, *_ in BLOCK_CALLBACKS}
    # The default loop's encoder is ideal and wired around: its callbacks never run.
    assert set(row) == (labels - {"encoder: sample shift", "encoder: measurement"}) | {
        "Drake and the rest", "total"}
    assert all(value > 0.0 for value in row.values())
    assert sum(v for k, v in row.items() if k != "total") == pytest.approx(row["total"],
                                                                         rel=1e-9)
