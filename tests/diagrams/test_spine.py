"""The spine every mechanism shares: one read, one parse, one validation and one plan per
CLI run; the registry's dispatch; the frozen setup; Drake's SimulatorConfig applied; keys
of one plant refused for the other."""

import collections
import dataclasses

import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

import diagrams.mechanisms as mechanisms
from diagrams.closed_loop import configure_simulator
from diagrams.run import main
from models.config import loading
from models.config.scenario import PAPER_SCENARIO, Scenario, load_scenario
from models.config.sections import ScenarioError, ScenarioSetup
from models.config.slotted_scenario import LPJTS_SCENARIO, SlottedScenario
from models.mechanisms.interface import ParallelRobot
from models.planning.lpjts_trajectory import ArchTrajectory
from models.planning.trajectory import CrossingTrajectory


@pytest.fixture
def counts(monkeypatch):
    """Counts file reads, YAML parses, validations and trajectory plans."""
    counter = collections.Counter()

    def counting(name, function):
        def wrapper(*args, **kwargs):
            counter[name] += 1
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(mechanisms, "read_config_text",
                        counting("read", loading.read_config_text))
    monkeypatch.setattr(mechanisms, "parse_yaml_mapping",
                        counting("parse", loading.parse_yaml_mapping))
    for schema in (Scenario, SlottedScenario):
        monkeypatch.setattr(schema, "validate", counting("validate", schema.validate))
    for planner in (CrossingTrajectory, ArchTrajectory):
        monkeypatch.setattr(planner, "__post_init__",
                            counting("plan", planner.__post_init__))
    return counter


@pytest.mark.slow
@pytest.mark.parametrize("scenario_file", [PAPER_SCENARIO, LPJTS_SCENARIO],
                         ids=["five_bar", "slotted_five_bar"])
def test_one_cli_run_reads_parses_validates_and_plans_once(scenario_file, counts, tmp_path):
    status = main(["--scenario", str(scenario_file), "--out", str(tmp_path / "out"),
                   "--no-figures", "--no-replay"])
    assert status == 0
    assert dict(counts) == {"read": 1, "parse": 1, "validate": 1, "plan": 1}


@pytest.mark.parametrize("text, schema", [
    ("name: x\n", Scenario),
    ("mechanism: five_bar\n", Scenario),
    ("mechanism: slotted_five_bar\n", SlottedScenario),
])
def test_the_mechanism_key_selects_the_schema(text, schema):
    scenario = mechanisms.load_scenario_file(text=text)
    assert type(scenario) is schema
    assert mechanisms.mechanism_of(scenario).schema is schema


def test_every_registered_mechanism_validates_its_default_scenario():
    for name, entry in mechanisms.MECHANISMS.items():
        setup = mechanisms.load_scenario_file(entry.default_scenario).validate()
        assert isinstance(setup, ScenarioSetup) and setup.mechanism == name
        closed_loop = entry.build(setup)
        assert closed_loop.plant.get_name() == closed_loop.plant_name
        for role in ("trajectory_source", "controller"):
            assert closed_loop.subsystem(role).get_name() == role


def test_unknown_mechanism_names_the_known_ones():
    with pytest.raises(ScenarioError, match=r"mechanism = 'delta' is not one of "
                                            r"\('five_bar', 'slotted_five_bar'\)"):
        mechanisms.load_scenario_file(text="mechanism: delta\n")


def test_the_setup_is_frozen_and_owns_its_scenario():
    scenario = load_scenario()
    setup = scenario.validate()
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.robot = None
    scenario.controller.epsilon = 0.3
    assert setup.controller.epsilon == 0.1 and setup.law.epsilon == 0.1


@pytest.mark.parametrize("integrator", ["runge_kutta3", "runge_kutta5", "radau3"])
def test_the_simulation_section_is_drakes_simulator_config(integrator):
    scenario = load_scenario(data=f"simulation: {{integrator: {integrator}, accuracy: 1e-7, "
                                  "max_step: 0.0005}\n")
    config = scenario.simulation.simulator_config()
    assert (config.integration_scheme, config.accuracy, config.max_step_size) == (
        integrator, 1e-7, 0.0005)
    closed_loop = mechanisms.mechanism_of(scenario).build(scenario.validate())
    integrator_object = configure_simulator(closed_loop).get_integrator()
    # The other route: Drake's own flag parser on a fresh simulator of the same diagram.
    reference = ResetIntegratorFromFlags(Simulator(closed_loop.diagram), integrator, 0.0005)
    assert type(integrator_object) is type(reference)
    assert integrator_object.get_fixed_step_mode() is False
    assert integrator_object.get_target_accuracy() == 1e-7
    assert integrator_object.get_maximum_step_size() == 0.0005


@pytest.mark.parametrize("text, message", [
    ("simulation: {plant: multibody, type1_margin: 0.02}",
     r"simulation\.type1_margin = 0\.02 does not apply to simulation\.plant = 'multibody'"),
    ("simulation: {multibody_time_step: 0.002}",
     r"simulation\.multibody_time_step = 0\.002 applies to simulation\.plant = 'multibody'"),
    ("simulation: {plant: multibody, multibody_time_step: 1.0}",
     r"simulation\.multibody_time_step = 1\.0 must be in \[1e-05, 0\.01\] s"),
])
def test_keys_of_one_plant_are_refused_for_the_other(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text).validate()


def test_the_multibody_time_step_reaches_the_plant():
    setup = load_scenario(data="simulation: {plant: multibody, multibody_time_step: 0.0005}"
                          ).validate()
    closed_loop = mechanisms.mechanism_of(setup).build(setup)
    multibody = closed_loop.plant.GetSubsystemByName("plant")
    assert multibody.time_step() == 0.0005


@pytest.mark.parametrize("mechanism", ["five_bar", "slotted_five_bar"])
def test_every_registered_mechanism_implements_the_parallel_robot_interface(mechanism):
    entry = mechanisms.MECHANISMS[mechanism]
    setup = mechanisms.load_scenario_file(entry.default_scenario).validate()
    for robot in (setup.robot, setup.controller_model):
        assert isinstance(robot, ParallelRobot)
