"""The vertical five-bar end to end (models/scenarios/vertical_five_bar.yaml): the robust
law with the full model crosses twice within its torque limit; the classical law fails;
the robust law on the paper's simplified model of the same robot (distal masses lumped at
the tip, no gravity) does much worse; model error on the new mass properties reaches the
controller through controller.model_scale, also from a campaign."""

import numpy as np
import pytest

from diagrams.campaign import run_campaign_row
from diagrams.simulation import simulate
from models.config.campaign import Campaign, expand_campaign
from models.config.scenario import SCENARIO_DIRECTORY, load_scenario
from models.mechanisms.five_bar import FiveBar

VERTICAL_SCENARIO = SCENARIO_DIRECTORY / "vertical_five_bar.yaml"
VARIANTS = {
    "robust": {},
    "classical": {"kind": "classical"},
    "lumped": {"model": "lumped"},
}


@pytest.fixture(scope="module")
def runs():
    results = {}
    for name, changes in VARIANTS.items():
        scenario = load_scenario(VERTICAL_SCENARIO)
        for key, value in changes.items():
            setattr(scenario.controller, key, value)
        results[name] = simulate(scenario)
    return results


@pytest.mark.slow
def test_robust_full_model_crosses_twice_within_its_torque_limit(runs):
    scenario = load_scenario(VERTICAL_SCENARIO)
    metrics, log = runs["robust"].metrics, runs["robust"].log
    assert metrics["success"] and metrics["failure"] is None
    assert metrics["crossings"] == 2
    plan = scenario.validate().trajectory
    np.testing.assert_allclose(metrics["crossing_times"], plan.crossing_times, atol=0.01)
    assert np.abs(log["actuation"]).max() <= scenario.controller.torque_limit
    assert max(metrics["leg_end_errors_m"]) < 5e-3
    assert metrics["max_cartesian_error_m"] < 5e-3
    sigma = log["sigma"][:, 0]
    assert sigma.min() == 0.0 and sigma.max() == 1.0


@pytest.mark.slow
def test_classical_ctc_fails_on_the_vertical_robot(runs):
    metrics = runs["classical"].metrics
    assert not metrics["success"]
    assert metrics["failure"] is not None or metrics["peak_demanded_torque_Nm"] > 10.0


@pytest.mark.slow
def test_the_papers_simplified_model_does_much_worse(runs):
    full, lumped = runs["robust"].metrics, runs["lumped"].metrics
    print(f"\nfull model: max joint error {full['max_joint_error_rad']:.4g} rad, max Cartesian "
          f"error {full['max_cartesian_error_m']:.4g} m, peak torque "
          f"{full['peak_torque_Nm']:.3g} N·m, success {full['success']}"
          f"\nlumped model: max joint error {lumped['max_joint_error_rad']:.4g} rad, max "
          f"Cartesian error {lumped['max_cartesian_error_m']:.4g} m, peak torque "
          f"{lumped['peak_torque_Nm']:.3g} N·m, success {lumped['success']}")
    assert not lumped["success"]
    assert lumped["max_joint_error_rad"] > 10.0 * full["max_joint_error_rad"]
    assert lumped["max_cartesian_error_m"] > 10.0 * full["max_cartesian_error_m"]


def test_lumped_controller_model_is_the_papers_simplification():
    scenario = load_scenario(VERTICAL_SCENARIO)
    scenario.controller.model = "lumped"
    model = scenario.validate().controller_model
    robot = FiveBar.vertical_prototype()
    assert model == robot.lumped_model()
    assert model.is_point_mass_model and model.gravity == (0.0, 0.0)
    assert model.end_effector_mass == pytest.approx(robot.end_effector_mass
                                                    + sum(robot.distal_masses))


@pytest.mark.parametrize("link_mass, center_of_mass", [(1.2, 1.0), (0.8, 1.1), (1.0, 0.9)])
def test_model_scale_scales_the_link_masses_and_centres_of_mass(link_mass, center_of_mass):
    scenario = load_scenario(VERTICAL_SCENARIO)
    scenario.controller.model_scale.link_mass = link_mass
    scenario.controller.model_scale.center_of_mass = center_of_mass
    setup = scenario.validate()
    robot, model = setup.robot, setup.law.model
    for name in ("proximal_masses", "distal_masses", "distal_inertias"):
        np.testing.assert_allclose(getattr(model, name),
                                   np.multiply(getattr(robot, name), link_mass), rtol=1e-15)
    for name in ("proximal_com_distances", "distal_com_distances"):
        np.testing.assert_allclose(getattr(model, name),
                                   np.multiply(getattr(robot, name), center_of_mass),
                                   rtol=1e-15)
    # The simulated robot is untouched; the gravity the controller compensates changes.
    assert robot == FiveBar.vertical_prototype()
    x = np.array([0.06, 0.25])
    hold_robot = robot.inverse_dynamics(x, np.zeros(2), np.zeros(2))
    hold_model = model.inverse_dynamics(x, np.zeros(2), np.zeros(2))
    assert (np.abs(hold_model - hold_robot).max() > 1e-3) == (
        (link_mass, center_of_mass) != (1.0, 1.0))


@pytest.mark.slow
def test_campaign_rows_on_the_vertical_robot_with_link_mass_error():
    base = load_scenario(VERTICAL_SCENARIO)
    campaign = Campaign(name="vertical_mass_error", scenarios=[base], kinds=["robust"],
                        grid={"link_mass_scale": [0.95, 1.05], "center_of_mass_scale": [1.05]})
    runs = expand_campaign(campaign)
    assert len(runs) == 2
    rows = [run_campaign_row(run) for run in runs]
    for row, scale in zip(rows, (0.95, 1.05), strict=True):
        assert row["link_mass_scale"] == scale and row["center_of_mass_scale"] == 1.05
        model = load_scenario(data=runs[rows.index(row)].scenario_yaml).validate() \
            .controller_model
        assert model.distal_masses == pytest.approx((0.8925 * scale, 0.8925 * scale))
        print(f"\nlink mass ×{scale}, centres of mass ×1.05: success {row['success']}, "
              f"crossings {row['crossings']}, max joint error {row['max_joint_error_rad']:.4g}"
              f" rad")
        assert row["crossings"] == 2
