"""The scenario schema of models.config.scenario: the shipped paper.yaml is Scenario(), bad files
are refused naming the key, YAML round trips."""

import dataclasses

import numpy as np
import pytest
import yaml

from models.config.loading import ConfigError, typed_from_data
from models.config.scenario import (
    PAPER_SCENARIO,
    LegConfig,
    RobotConfig,
    Scenario,
    ScenarioError,
    load_scenario,
)
from models.control.computed_torque import ControlLaw
from models.planning.trajectory import paper_legs, paper_trajectory


def test_paper_yaml_is_the_default_scenario():
    assert PAPER_SCENARIO.is_file()
    assert load_scenario() == Scenario()
    assert load_scenario(PAPER_SCENARIO) == Scenario()
    assert load_scenario(data=PAPER_SCENARIO.read_text()) == Scenario()


def test_paper_scenario_validates_to_the_paper_trajectory():
    plan = load_scenario().validate().trajectory
    reference = paper_trajectory()
    np.testing.assert_allclose(plan.crossing_times, reference.crossing_times, rtol=1e-12)
    np.testing.assert_allclose(plan.crossing_times, [0.35, 1.15], atol=5e-3)
    # The schema's default legs are Table 2 with the B→A erratum.
    scenario = Scenario()
    for config, leg in zip(scenario.trajectory.legs, paper_legs(), strict=True):
        assert tuple(config.start) == leg.start and tuple(config.end) == leg.end
        assert tuple(config.crossing.velocity) == leg.crossing.velocity
        assert tuple(config.crossing.acceleration) == leg.crossing.acceleration
    assert scenario.trajectory.legs[1].crossing.velocity == [0.0, 0.374]


def test_derived_objects_carry_the_configured_values():
    scenario = load_scenario(data="""
controller:
  kind: classical
  natural_frequency: 20.0
  damping_ratio: 0.5
  epsilon: 0.05
  model_scale: {inertia: [1.1, 0.9], mass: 1.2, friction: 0.5}
""")
    setup = scenario.validate()
    law = setup.law
    assert setup.controller_model is law.model
    assert isinstance(law, ControlLaw) and law.kind == "classical" and law.epsilon == 0.05
    assert law.gains.kp == pytest.approx(400.0) and law.gains.kd == pytest.approx(20.0)
    robot = scenario.robot.to_five_bar()
    np.testing.assert_allclose(law.model.proximal_inertias,
                               np.multiply(robot.proximal_inertias, (1.1, 0.9)))
    assert law.model.end_effector_mass == pytest.approx(1.2 * robot.end_effector_mass)
    np.testing.assert_allclose(law.model.coulomb_friction,
                               np.multiply(robot.coulomb_friction, 0.5))


LEG1 = "{start: [0.0, 0.15], end: [0.0, 0.02], duration: 0.7, crossing: %s}"
CROSSING = "{point: [-0.048, 0.067], time: 0.35, half_window: 0.1, velocity: [0.0, -0.374], %s}"


@pytest.mark.parametrize("text, message", [
    ("controller: {kindd: robust}", r"unknown key controller\.kindd \(known keys of controller: "),
    ("simulaton: {duration: 1.0}", r"unknown key simulaton \(known keys: controller"),
    ("trajectory: {legs: [{start: [0, 0.15], end: [0, 0.1], duration: 0.5, speed: 1}]}",
     r"unknown key trajectory\.legs\[0\]\.speed"),
    ("trajectory: {legs: [{start: [0.3, 0.3], end: [0.0, 0.15], duration: 0.5}]}",
     r"trajectory: leg 1 start: point x = \(0\.3, 0\.3\) m is out of reach"),
    ("trajectory: {legs: [%s]}" % (LEG1 % (CROSSING % "acceleration: [2.0, -0.469]")),
     r"trajectory: leg 1 crossing: acceleration .* off the admissible direction"),
    ("trajectory: {legs: [%s]}" % (LEG1 % (CROSSING % "acceleration_magnitude: 2.0, "
                                                      "acceleration: [2.0, 0.469]")),
     r"legs\[0\]\.crossing: give exactly one of acceleration"),
    ("trajectory: {legs: [%s]}" % (LEG1 % (CROSSING % "time: 0.35")),
     r"line 1: duplicate key 'time'"),
    ("trajectory: {legs: [%s]}" % (LEG1 % CROSSING.replace(", %s}", "}")),
     r"legs\[0\]\.crossing: give exactly one of acceleration"),
    ("controller: {natural_frequency: 0.0}", r"controller\.natural_frequency = 0\.0 must be "
                                             r"positive and finite \[rad/s\]"),
    ("controller: {damping_ratio: -1.0}", r"controller\.damping_ratio = -1\.0 must be positive"),
    ("controller: {epsilon: 0.5}", r"controller\.epsilon = 0\.5 is outside the open interval"),
    ("controller: {epsilon_s: 0.0}", r"controller\.epsilon_s = 0\.0 is outside"),
    ("controller: {epsilon_s: -0.1}", r"controller\.epsilon_s = -0\.1 is outside"),
    ("sensors: {delay_samples: -1}",
     r"sensors\.delay_samples = -1 must be an integer in \[0, 1000\]"),
    ("sensors: {encoder_counts_per_revolution: -4}",
     r"sensors\.encoder_counts_per_revolution = -4 must be an integer in \[0, "),
    ("controller: {period: 0.0}\nsensors: {delay_samples: 2}",
     r"quantization and delay need a sampled controller"),
    ("controller: {period: -0.001}", r"controller\.period = -0\.001 must be ≥ 0 s"),
    ("controller: {kind: adaptive}", r"controller\.kind = 'adaptive' is not one of"),
    ("controller: {torque_limit: 0.0}", r"controller\.torque_limit = 0\.0 must be positive"),
    ("controller: {friction_smoothing_velocity: -1.0}",
     r"controller\.friction_smoothing_velocity = -1\.0 must be ≥ 0"),
    ("controller: {model_scale: {mass: 0.0}}", r"controller\.model_scale\.mass = 0\.0 must be"),
    ("controller: {model_scale: {inertia: [1.0, -1.0]}}",
     r"controller\.model_scale\.inertia\[1\] = -1\.0 must be positive"),
    ("controller: {model_scale: {inertia: [1.0]}}",
     r"controller\.model_scale\.inertia = \[1\.0\] must be a list of 2"),
    ("simulation: {duration: 0.0}",
     r"simulation\.duration = 0\.0 must be positive and finite \[s\]"),
    ("simulation: {max_step: -1.0}", r"simulation\.max_step = -1\.0 must be positive"),
    ("simulation: {plant: mujoco}", r"simulation\.plant = 'mujoco' is not one of"),
    ("simulation: {integrator: euler}", r"simulation\.integrator = 'euler' is not one of"),
    ("mechanism: slotted_five_bar", r"mechanism = 'slotted_five_bar'"),
    ("robot: {proximal_lengths: [0.09, 0.0]}", r"robot: proximal_lengths must be positive"),
    ("robot: {working_mode: [1]}",
     r"robot\.working_mode = \[1\] must be two signs, each \+1 or -1"),
    ("sensors: {delay_samples: 1.5}", r"delay_samples"),
])
def test_bad_scenarios_are_refused_naming_the_key(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text).validate()


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.yaml")


def _modified() -> Scenario:
    scenario = Scenario(name="variant")
    scenario.controller.kind = "pd"
    scenario.controller.torque_limit = 2.5
    scenario.controller.friction_smoothing_velocity = 0.0
    scenario.sensors.encoder_counts_per_revolution = 4096
    scenario.sensors.delay_samples = 1
    scenario.simulation.integrator = "radau3"
    scenario.trajectory.legs[0].crossing = dataclasses.replace(
        scenario.trajectory.legs[0].crossing, acceleration=None, acceleration_magnitude=2.05)
    scenario.trajectory.legs.append(LegConfig(start=[0.0, 0.15], end=[0.02, 0.13],
                                              duration=0.4, crossing=None))
    return scenario


@pytest.mark.parametrize("make", [Scenario, _modified], ids=["default", "modified"])
def test_yaml_round_trip(make, tmp_path):
    scenario = make()
    text = scenario.to_yaml()
    assert load_scenario(data=text) == scenario
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    again = load_scenario(path)
    assert again == scenario and again.to_yaml() == text


def test_modified_scenario_validates():
    plan = _modified().validate().trajectory
    assert len(plan.legs) == 3 and len(plan.crossings) == 2
    assert plan.sign_change_times == plan.crossing_times  # the plain third leg: no crossing
    np.testing.assert_allclose(plan.crossings[0].acceleration,
                               2.05 * plan.crossings[0].admissible_direction, rtol=1e-15)


def test_defaults_merge_nested_keys_and_replace_lists():
    """``typed_from_data(..., defaults=)`` merges a nested mapping key by key onto the
    defaults' section and replaces lists; the defaults object is left alone. Oracle: the
    same scenario written out in full."""
    base = load_scenario(data="controller: {natural_frequency: 12.0, epsilon: 0.2}")
    merged = typed_from_data(Scenario, {"controller": {"epsilon_s": 0.3},
                                        "robot": {"proximal_lengths": [0.1, 0.1]}},
                             defaults=base)
    full = load_scenario(data="controller: {natural_frequency: 12.0, epsilon: 0.2, "
                              "epsilon_s: 0.3}\nrobot: {proximal_lengths: [0.1, 0.1]}")
    assert merged == full
    assert base.controller.epsilon_s == 0.1 and base.robot.proximal_lengths == [0.09, 0.09]


@pytest.mark.parametrize("overrides, message", [
    ({"controler": {}}, r"unknown key base_scenario\.controler"),
    ({"controller": {"epsilon": "big"}}, r"base_scenario\.controller\.epsilon = 'big' must be"),
    ({"controller": 3}, r"base_scenario\.controller = 3 must be a mapping"),
])
def test_defaults_merge_names_the_key_path(overrides, message):
    with pytest.raises(ConfigError, match=message):
        typed_from_data(Scenario, overrides, path="base_scenario", defaults=Scenario())


@pytest.mark.parametrize("offsets, message", [
    ([0.0], r"sensors\.encoder_offsets = \[0\.0\] must be a list of 2"),
    ([0.0, 0.2], r"sensors\.encoder_offsets\[1\] = 0\.2 must be in \[-0\.1, 0\.1\] rad"),
])
def test_encoder_offsets_are_checked(offsets, message):
    scenario = load_scenario()
    scenario.sensors.encoder_offsets = offsets
    with pytest.raises(ScenarioError, match=message):
        scenario.validate()


def test_model_robot_is_the_geometry_the_controller_and_planner_believe_in():
    """``controller.model_robot`` equal to ``robot`` changes nothing (oracle: the setup
    without it); a perturbed simulated robot under a nominal model_robot keeps the
    nominal plan and model, and only the simulated robot moves."""
    plain = load_scenario().validate()
    same = load_scenario()
    same.controller.model_robot = RobotConfig()
    same = same.validate()
    assert same.robot == plain.robot and same.controller_model == plain.controller_model
    for t in (0.0, 0.35, 0.8, 1.4):
        for a, b in zip(same.trajectory.joint(t), plain.trajectory.joint(t), strict=True):
            np.testing.assert_array_equal(a, b)
    calibrated = load_scenario()
    calibrated.controller.model_robot = RobotConfig()
    calibrated.robot.proximal_lengths = [0.0902, 0.0899]
    calibrated = calibrated.validate()
    assert calibrated.robot.proximal_lengths == (0.0902, 0.0899)
    assert calibrated.controller_model == plain.controller_model
    np.testing.assert_array_equal(calibrated.trajectory.joint(0.35)[0],
                                  plain.trajectory.joint(0.35)[0])
    broken = load_scenario()
    broken.controller.model_robot = RobotConfig(end_effector_mass=-1.0)
    with pytest.raises(ScenarioError, match=r"controller\.model_robot: robot\.end_effector_mass"):
        broken.validate()


@pytest.mark.parametrize("kind", ["robust", "robust_tracking"])
@pytest.mark.parametrize("keys", [
    {},
    {"retry_epsilon": 0.1},
    {"retry_epsilon_s": 0.15, "retry_natural_frequency": 25.0},
    {"retry_epsilon": 0.1, "retry_epsilon_s": 0.1, "retry_natural_frequency": 30.0},
])
def test_the_retry_law_is_the_controllers_with_the_retry_keys(kind, keys):
    """Two routes: the scenario whose supervisor sets the retry_* keys builds, as its
    retry law, the law of the same scenario with those values as controller keys."""
    controller = {"kind": kind, "epsilon": 0.02, "epsilon_s": 0.02, "natural_frequency": 12.0}
    supervisor = {"validation": True, "reaction": "replan", **keys}
    setup = load_scenario(data=yaml.safe_dump({"controller": controller,
                                               "supervisor": supervisor})).validate()
    if not keys:
        assert setup.retry_law is None
        return
    renamed = {name.removeprefix("retry_"): value for name, value in keys.items()}
    expected = load_scenario(data=yaml.safe_dump(
        {"controller": {**controller, **renamed}})).validate().law
    assert setup.retry_law == expected
    assert type(setup.retry_law) is type(setup.law) and setup.retry_law != setup.law
