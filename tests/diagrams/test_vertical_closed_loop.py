"""The vertical five-bar end to end (models/scenarios/vertical_five_bar.yaml): a return
trip through the folded Type 2 branch (elbows coincident) within the published ±2 N·m.
The robust law with the full model crosses twice and never demands more than 2 N·m; the
classical law diverges at the first crossing; the robust law on the paper's simplified
model of the same robot (distal masses lumped at the tip, no gravity) sags, crosses early
and tracks about 250 times worse; model error on the new mass properties reaches the
controller through controller.model_scale, also from a campaign."""

import numpy as np
import pytest

from diagrams.campaign import run_campaign_row
from diagrams.simulation import simulate
from models.config.campaign import Campaign, expand_campaign
from models.config.scenario import SCENARIO_DIRECTORY, load_scenario
from models.control.computed_torque import five_bar_torque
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
def test_robust_full_model_crosses_twice_within_the_published_2_Nm(runs):
    scenario = load_scenario(VERTICAL_SCENARIO)
    assert scenario.controller.torque_limit == 2.0 == scenario.robot.torque_limit
    metrics, log = runs["robust"].metrics, runs["robust"].log
    assert metrics["success"] and metrics["failure"] is None
    assert metrics["crossings"] == 2
    plan = scenario.validate().trajectory
    np.testing.assert_allclose(metrics["crossing_times"], plan.crossing_times, atol=0.01)
    # Within ±2 N·m, and the law never asked for more (the limit never clips).
    assert np.abs(log["actuation"]).max() <= 2.0
    assert np.abs(log["demanded_actuation"]).max() < 1.6
    assert metrics["peak_demanded_torque_Nm"] < 1.6
    assert max(metrics["leg_end_errors_m"]) < 1e-4
    assert metrics["max_cartesian_error_m"] < 5e-4
    assert metrics["max_joint_error_rad"] < 1e-3
    sigma = log["sigma"][:, 0]
    assert sigma.min() == 0.0 and sigma.max() == 1.0


@pytest.mark.slow
def test_classical_ctc_diverges_at_the_first_crossing(runs):
    metrics = runs["classical"].metrics
    assert not metrics["success"]
    assert metrics["crossings"] <= 1
    assert metrics["failure"] is not None and "torque demand" in metrics["failure"]
    assert metrics["peak_demanded_torque_Nm"] > 100.0


@pytest.mark.slow
def test_the_papers_simplified_model_does_much_worse(runs):
    full, lumped = runs["robust"].metrics, runs["lumped"].metrics
    print(f"\nfull model: max joint error {full['max_joint_error_rad']:.4g} rad, max Cartesian "
          f"error {full['max_cartesian_error_m']:.4g} m, peak torque "
          f"{full['peak_torque_Nm']:.3g} N·m, crossings {full['crossing_times']}, success "
          f"{full['success']}"
          f"\nlumped model: max joint error {lumped['max_joint_error_rad']:.4g} rad, max "
          f"Cartesian error {lumped['max_cartesian_error_m']:.4g} m, peak torque "
          f"{lumped['peak_torque_Nm']:.3g} N·m, crossings {lumped['crossing_times']}, "
          f"success {lumped['success']} ({lumped['failure']})")
    assert not lumped["success"]
    # Gravity left uncompensated: the robot sags and crosses early, outside the window.
    assert "outside its window" in lumped["failure"]
    assert lumped["crossing_times"][0] < full["crossing_times"][0] - 0.03
    assert lumped["max_joint_error_rad"] > 100.0 * full["max_joint_error_rad"]
    assert lumped["max_cartesian_error_m"] > 20.0 * full["max_cartesian_error_m"]


def test_an_exactly_symmetric_crossing_hides_the_classical_singularity():
    """Why the shipped scenario has a model error: on the symmetry line, with mirror-
    symmetric joint states, no wrench acts along ker A (horizontal), so the classical law
    equals the robust one however near the fold; an asymmetric command (what a model
    error or any asymmetry brings) makes it blow up as 1/det A."""
    robot = FiveBar.vertical_prototype()
    for y in (0.0418, 0.0409):
        x, x_dot = np.array([0.06, y]), np.array([0.0, -0.05])
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        np.testing.assert_allclose(q[0] + q[1], np.pi, rtol=1e-14)

        def torque(kind, u, x=x, x_dot=x_dot, q=q, q_dot=q_dot):
            return five_bar_torque(robot, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot,
                                   u=np.array(u), q_dot_d=q_dot).torque

        symmetric = (1.0, -1.0)
        np.testing.assert_allclose(torque("classical", symmetric), torque("robust", symmetric),
                                   rtol=1e-9)
        assert np.abs(torque("classical", (1.0, 1.0))).max() > 5.0
        assert np.abs(torque("robust", (1.0, 1.0))).max() < 1.2


def test_lumped_controller_model_is_the_papers_simplification():
    scenario = load_scenario(VERTICAL_SCENARIO)
    scenario.controller.model = "lumped"
    model = scenario.validate().controller_model
    robot = FiveBar.vertical_prototype()
    assert model == robot.lumped_model().with_model_scale(
        inertia=scenario.controller.model_scale.inertia)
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
