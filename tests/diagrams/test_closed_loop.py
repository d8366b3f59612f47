"""The paper's experiment end to end: robust CTC crosses twice, classical blows up, PD lags."""

import json
import re

import numpy as np
import pytest

from diagrams.run import main
from diagrams.simulation import simulate
from models.config.scenario import ScenarioError, load_scenario

PERTURBED = """
name: perturbed
controller: {model_scale: {inertia: [1.1, 1.1], mass: 0.9, friction: 0.8}}
sensors: {encoder_counts_per_revolution: 131072, delay_samples: 1}
"""


@pytest.fixture(scope="module")
def runs():
    results = {}
    for kind in ("robust", "classical", "pd"):
        scenario = load_scenario()
        scenario.controller.kind = kind
        results[kind] = simulate(scenario)
    results["perturbed"] = simulate(load_scenario(data=PERTURBED))
    return results


@pytest.mark.slow
def test_robust_crosses_twice_with_bounded_smooth_torque(runs):
    metrics = runs["robust"].metrics
    assert metrics["success"] and metrics["failure"] is None
    assert metrics["crossings"] == 2
    np.testing.assert_allclose(metrics["crossing_times"], [0.35, 1.15], atol=0.01)
    assert metrics["peak_torque_Nm"] < 3.0
    assert metrics["max_torque_jump_Nm"] < 0.5  # friction feed-forward removed
    assert max(metrics["leg_end_errors_m"]) < 5e-3
    assert metrics["assembly_mode_estimate_errors"] == 0
    log = runs["robust"].log
    sigma = log["sigma"][:, 0]
    assert sigma.min() == 0.0 and sigma.max() == 1.0  # the blending really engaged


@pytest.mark.slow
def test_classical_ctc_blows_up_at_the_crossing(runs):
    metrics = runs["classical"].metrics
    assert metrics["peak_demanded_torque_Nm"] > 10.0 or metrics["failure"] is not None
    assert not metrics["success"]
    # It failed at a crossing, not anywhere else, and the log up to then was kept.
    log = runs["classical"].log
    assert log["t"][-1] == pytest.approx(metrics["simulated_time_s"], abs=2e-3)
    assert min(abs(metrics["simulated_time_s"] - t) for t in (0.35, 1.15)) < 0.02


@pytest.mark.slow
def test_pd_crosses_with_much_larger_error(runs):
    pd, robust = runs["pd"].metrics, runs["robust"].metrics
    # PD crosses twice but misses the end of the return leg: the failure says so.
    assert pd["crossings"] == 2 and not pd["success"]
    assert re.fullmatch(r"leg 2 ended \d\.\d\d mm from its end point \(limit 5 mm\)",
                        pd["failure"]), pd["failure"]
    assert pd["leg_end_errors_m"][1] > 5e-3 >= pd["leg_end_errors_m"][0]
    assert pd["max_joint_error_rad"] > 5 * robust["max_joint_error_rad"]
    assert pd["rms_joint_error_rad"] > 5 * robust["rms_joint_error_rad"]


@pytest.mark.slow
def test_perturbed_model_and_sensors_still_succeed(runs):
    metrics = runs["perturbed"].metrics
    assert metrics["success"], metrics["failure"]
    assert metrics["crossings"] == 2
    assert metrics["peak_torque_Nm"] < 3.0


BAD_SCENARIOS = [
    ("controler: {kind: robust}", "unknown"),
    ("trajectory: {legs: [{start: [0.0, 0.15], end: [0.0, 0.3], duration: 0.7}]}",
     "out of reach"),
    ("""trajectory:
  legs:
    - start: [0.0, 0.15]
      end: [0.0, 0.02]
      duration: 0.7
      crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1,
                 velocity: [0.0, -0.374], acceleration: [1.5, 1.25]}
""", "off the admissible direction"),
    ("controller: {natural_frequency: -30.0}", "natural_frequency"),
    ("controller: {damping_ratio: 0.0}", "damping_ratio"),
    ("controller: {epsilon: 0.5}", "epsilon"),
    ("controller: {epsilon_s: 0.0}", "epsilon_s"),
    ("controller: {kind: lqr}", "kind"),
    ("sensors: {delay_samples: -1}", "delay_samples"),
]


@pytest.mark.parametrize("text, message", BAD_SCENARIOS)
def test_bad_scenario_fails_before_simulation(text, message, tmp_path, capsys):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text).validate()
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message.split()[0] in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_cli_writes_metrics_logs_and_figures(tmp_path):
    out = tmp_path / "out"
    assert main(["--out", str(out), "--no-replay"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("success", "crossings", "crossing_times", "max_joint_error_rad",
                "rms_joint_error_rad", "max_cartesian_error_m", "peak_torque_Nm",
                "final_position_error_m", "failure", "wall_time_s", "simulated_time_s",
                "real_time_factor"):
        assert key in metrics
    assert metrics["success"] is True and metrics["crossings"] == 2
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "tau11 [N*m]" in header and "sigma_s [1]" in header
    table = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    npz = np.load(out / "log.npz")
    np.testing.assert_allclose(table[:, 0], npz["t"])
    np.testing.assert_allclose(table[:, header.index("tau11 [N*m]")], npz["actuation"][:, 0],
                               rtol=1e-9)
    for figure in ("cartesian_path.png", "time_series.png"):
        assert (out / figure).stat().st_size > 10_000


@pytest.mark.slow
def test_diverging_run_stops_and_keeps_its_log(tmp_path):
    path = tmp_path / "classical.yaml"
    path.write_text("name: classical\ncontroller: {kind: classical}\n")
    out = tmp_path / "out"
    assert main(["--scenario", str(path), "--out", str(out), "--no-replay"]) == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False and "exceeds" in metrics["failure"]
    assert np.load(out / "log.npz")["t"][-1] == pytest.approx(metrics["simulated_time_s"],
                                                               abs=2e-3)


@pytest.mark.slow
def test_multibody_plant_scenario_crosses_twice_from_the_cli(tmp_path):
    """The controller on a plant it was not derived from (SDF + SAP ball constraint)."""
    from models.config.scenario import SCENARIO_DIRECTORY

    out = tmp_path / "multibody"
    scenario_file = SCENARIO_DIRECTORY / "paper_multibody.yaml"
    assert load_scenario(scenario_file).simulation.plant == "multibody"
    assert main(["--scenario", str(scenario_file), "--out", str(out), "--no-figures"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["crossings"] == 2
    np.testing.assert_allclose(metrics["crossing_times"], [0.35, 1.15], atol=0.01)
    assert metrics["peak_torque_Nm"] < 3.0
    assert (out / "replay.html").stat().st_size > 100_000


# A draw of the paper's robustness campaign (seed 2017, sample 24) whose quantized FGM
# solutions never merge at the second crossing: re-anchoring the prediction on the chosen
# branch at every sample (ambiguity_distance 0) keeps the old assembly mode for a leg.
QUANTIZED_CROSSING = """
controller: {model_scale: {inertia: [0.9119026284863019, 0.96375255019609],
                           mass: 1.0451738109997069, friction: 0.9062914789303784}}
sensors: {encoder_counts_per_revolution: 131072, delay_samples: 0}
"""


@pytest.mark.slow
@pytest.mark.parametrize("estimator, mirrored", [
    ("{}", False),
    ("{kernel_velocity: held}", False),
    ("{ambiguity_distance: 0.0}", True),
])
def test_estimator_follows_a_quantized_crossing_only_with_an_anchored_prediction(estimator,
                                                                                 mirrored):
    metrics = simulate(load_scenario(data=QUANTIZED_CROSSING + f"estimator: {estimator}\n")
                       ).metrics
    assert metrics["crossings"] == 2
    if mirrored:
        assert metrics["assembly_mode_estimate_errors"] > 100  # a whole leg mirrored
    else:
        assert metrics["assembly_mode_estimate_errors"] == 0
        assert metrics["max_joint_error_rad"] < 0.02


# Draw 4 of calibration_robustness (seed 2017): the simulated robot's geometry within
# 0.2 mm of the paper's, encoder zeros within 0.05°, the controller on the nominal model.
# At the first crossing the model's branches come no closer than about 3 mm (the robot
# goes through its own locus, not the model's): with the default 2 mm ambiguity the
# prediction re-anchors at every sample and follows the branch that bounces off the
# model's locus, up to 148 mm from the robot for the whole middle leg.
CALIBRATION_ERROR = """
robot: {base_joints: [[-0.05897766842299328, 9.201384894634467e-05],
                      [0.05910982721790168, 0.0001852478132457306]],
        proximal_lengths: [0.09007721784149969, 0.08989596614971923],
        distal_lengths: [0.09011172464103197, 0.09010530276059431]}
sensors: {encoder_counts_per_revolution: 131072,
          encoder_offsets: [-0.00047235312215344964, 0.0006456666928882831]}
"""


@pytest.mark.slow
@pytest.mark.parametrize("uncertainty, mirrored", [
    ("{}", True),
    ("{geometry: 0.0002, encoder_offset: 0.000872665}", False),
])
def test_declared_calibration_bounds_keep_the_estimator_on_the_robots_branch(uncertainty,
                                                                             mirrored):
    """With the calibration bounds declared, the estimator's ambiguity distance is the
    branch separation they allow at the locus (23 mm here) and its mode is wrong only in
    the ambiguous region; without them a whole leg is mirrored."""
    metrics = simulate(load_scenario(
        data=CALIBRATION_ERROR + "controller: {model_robot: {}, uncertainty: "
        + uncertainty + "}\n")).metrics
    assert metrics["crossings"] == 2
    if mirrored:
        assert metrics["assembly_mode_estimate_errors"] > 500
    else:
        assert metrics["assembly_mode_estimate_errors"] < 40
        assert metrics["max_joint_error_rad"] < 0.01
