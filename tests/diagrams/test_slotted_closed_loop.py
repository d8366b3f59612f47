"""Closed loop of the slotted five-bar through its LPJTS singularity (Six et al. 2017,
§3.3): the robust law crosses, the classical law's demand blows up, the criterion-violating
arch is crossed with bounded torque at a reported tracking cost, and without the wrench
projection the torque spikes. Oracles: the exact inverse dynamics on the plan, the
plant's own physics at ρ = 0, the log itself."""

import json

import numpy as np
import pytest

from diagrams.run import main
from diagrams.simulation import simulate
from diagrams.slotted_five_bar_diagram import (
    build_slotted_five_bar_diagram,
    planned_inverse_dynamics,
)
from models.config.sections import ScenarioError
from models.config.slotted_scenario import (
    LPJTS_SCENARIO,
    SCENARIO_DIRECTORY,
    ArchConfig,
    SlottedControllerConfig,
    SlottedScenario,
    SlottedSensorConfig,
    load_slotted_scenario,
)

SHIPPED = {name: SCENARIO_DIRECTORY / f"{name}.yaml" for name in (
    "lpjts_arch", "lpjts_arch_violating", "lpjts_arch_classical", "lpjts_arch_no_projection")}
VIOLATING = ArchConfig(violating=True, crossing_angular_acceleration=10.0)
EXTRA = {
    "slot_share": SlottedScenario(controller=SlottedControllerConfig(projection="slot_share")),
    "violating_slot_share": SlottedScenario(
        trajectory=VIOLATING, controller=SlottedControllerConfig(projection="slot_share")),
    "theta_from_reference": SlottedScenario(
        sensors=SlottedSensorConfig(theta_source="reference")),
}
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def runs():
    results = {name: simulate(load_slotted_scenario(path))
               for name, path in SHIPPED.items()}
    results.update({name: simulate(scenario) for name, scenario in EXTRA.items()})
    return results


def _rho_sign_changes(log):
    rho = log["passive_joint_state"][:, 1]
    signs = np.sign(rho[rho != 0.0])
    return int(np.count_nonzero(np.diff(signs)))


def _exact_peak(result):
    """Peak of the exact inverse dynamics (12) on the planned arch, at 0.1 ms."""
    trajectory = result.closed_loop.trajectory
    times = np.arange(0.0, trajectory.duration, 1e-4)
    torque = planned_inverse_dynamics(trajectory, times)
    return float(np.nanmax(np.abs(torque)))


# --------------------------------------------------------------------------- robust
@pytest.mark.parametrize("name", ["lpjts_arch", "slot_share", "theta_from_reference"])
def test_robust_law_crosses_once_ends_within_a_millimetre_with_the_model_torque(runs, name):
    result = runs[name]
    metrics, log = result.metrics, result.log
    assert result.failure is None and metrics["success"]
    assert _rho_sign_changes(log) == 1 == metrics["crossings"]
    assert abs(metrics["crossing_times"][0] - 0.3) < 2e-3
    assert metrics["end_error_m"] < 1e-3
    exact = _exact_peak(result)
    peak = np.max(np.abs(log["actuation"]))
    assert peak <= 1.1 * exact, (peak, exact)
    assert metrics["inverse_dynamics_peak_torque_Nm"] == pytest.approx(exact, rel=0.02)
    # σ_p and σ_s went to 0 over the pivot (the singular model was not used there).
    assert log["sigma_p"].min() == 0.0 and log["sigma_s"].min() == 0.0


def test_metrics_are_those_of_the_log(runs):
    result = runs["lpjts_arch"]
    log, metrics = result.log, result.metrics
    assert metrics["peak_torque_Nm"] == np.max(np.abs(log["actuation"]))
    assert metrics["peak_demanded_torque_Nm"] == np.max(np.abs(log["demanded_actuation"]))
    assert metrics["min_inverse_condition"] == pytest.approx(
        np.min(np.abs(log["passive_joint_state"][:, 1])), abs=2e-4)
    error = np.linalg.norm(log["desired_end_effector_state"][:, :2]
                           - log["end_effector_state"][:, :2], axis=1)
    assert metrics["max_cartesian_error_m"] == error.max()
    assert metrics["assembly_mode_estimate_errors"] == 0


# --------------------------------------------------------------------------- classical
def test_classical_demand_blows_up_at_the_crossing_behind_the_clamp(runs):
    result = runs["lpjts_arch_classical"]
    log, metrics = result.log, result.metrics
    limit = result.scenario.controller.torque_limit
    exact = _exact_peak(runs["lpjts_arch"])
    assert np.max(np.abs(log["actuation"])) <= limit  # the clamp hides it ...
    demand = np.max(np.abs(log["demanded_actuation"]), axis=1)
    assert demand.max() > 100.0 * exact  # ... the demand shows it
    t_peak = log["t"][np.argmax(demand)]
    assert abs(t_peak - 0.3) < 5e-3
    assert not metrics["success"] and "torque demand" in metrics["failure"]
    # Far from the pivot the classical law is the robust one (σ = 1 there).
    early = int(np.count_nonzero(log["t"] < 0.2))
    np.testing.assert_allclose(log["demanded_actuation"][:early],
                               runs["lpjts_arch"].log["demanded_actuation"][:early], atol=1e-9)


# --------------------------------------------------------------------------- violating
def test_violating_arch_is_crossed_with_bounded_torque(runs):
    result = runs["lpjts_arch_violating"]
    metrics, log = result.metrics, result.log
    assert result.closed_loop.trajectory.report.violates_criterion
    assert metrics["success"] and _rho_sign_changes(log) == 1
    assert metrics["end_error_m"] < 1e-3
    respecting_peak = _exact_peak(runs["lpjts_arch"])
    assert metrics["peak_demanded_torque_Nm"] < 2.0 * respecting_peak
    assert metrics["inverse_dynamics_peak_torque_Nm"] is None or np.isnan(
        metrics["inverse_dynamics_peak_torque_Nm"])  # unbounded: not a reference


def test_violating_arch_loses_tracking_that_no_bounded_torque_could_keep(runs):
    """At ρ = 0 the plant's θ̈ is 0 whatever the torque (M_s = diag(I3, ·), the actuators
    have no lever on the slot there); the arch asks for θ̈ = 10 rad/s². The run reports the
    tracking loss this costs, and the loss is in θ, where the plan is infeasible."""
    result = runs["lpjts_arch_violating"]
    log, metrics = result.log, result.metrics
    t, theta_dot = log["t"], log["passive_joint_state"][:, 2]
    k = int(np.argmin(np.abs(t - metrics["crossing_times"][0])))
    measured_theta_ddot = (theta_dot[k + 1] - theta_dot[k - 1]) / (t[k + 1] - t[k - 1])
    assert abs(measured_theta_ddot) < 0.3 * 10.0
    theta_error = log["desired_passive_joint_state"][:, 0] - log["passive_joint_state"][:, 0]
    assert metrics["max_theta_error_rad"] == np.max(np.abs(theta_error))
    # With the projection that models the respecting arch best (slot share), the violating
    # arch costs several times the θ error of the respecting one.
    lost = runs["violating_slot_share"].metrics["max_theta_error_rad"]
    assert lost > 3.0 * runs["slot_share"].metrics["max_theta_error_rad"]
    for key in ("max_cartesian_error_m", "crossing_window_max_cartesian_error_m",
                "max_theta_error_rad", "max_rho_error_m", "end_error_m"):
        assert np.isfinite(metrics[key]) and metrics[key] > 0.0


# --------------------------------------------------------------------------- projection
def test_without_the_projection_the_torque_spikes_at_the_crossing(runs):
    spiking, projected = runs["lpjts_arch_no_projection"], runs["lpjts_arch"]
    assert spiking.log["sigma_s"].min() == 1.0 and projected.log["sigma_s"].min() == 0.0
    demand = np.max(np.abs(spiking.log["demanded_actuation"]), axis=1)
    assert demand.max() > 10.0 * projected.metrics["peak_demanded_torque_Nm"]
    assert abs(spiking.log["t"][np.argmax(demand)] - 0.3) < 3e-3
    assert _rho_sign_changes(spiking.log) == 1


# --------------------------------------------------------------------------- scenarios, CLI
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_scenarios_load_and_validate(name):
    scenario = load_slotted_scenario(SHIPPED[name])
    assert scenario.name == name and scenario.mechanism == "slotted_five_bar"
    arch = scenario.validate().trajectory
    assert arch.report.violates_criterion == (name == "lpjts_arch_violating")
    assert SHIPPED["lpjts_arch"] == LPJTS_SCENARIO


def test_continuous_time_controller_also_crosses():
    scenario = SlottedScenario(controller=SlottedControllerConfig(period=0.0))
    closed_loop = build_slotted_five_bar_diagram(scenario)
    assert closed_loop.diagram.GetSubsystemByName("controller").num_discrete_state_groups() == 0
    result = simulate(scenario, duration=0.4, closed_loop=closed_loop)
    assert result.failure is None and result.metrics["crossings"] == 1


@pytest.mark.slow
@pytest.mark.parametrize("sensors", [
    "{slot_counts_per_revolution: 4096}",
    "{slot_counts_per_revolution: 131072, encoder_counts_per_revolution: 131072,"
    " delay_samples: 1}",
])
def test_quantized_and_delayed_encoders_still_cross(sensors):
    scenario = load_slotted_scenario(data=f"sensors: {sensors}\n")
    closed_loop = build_slotted_five_bar_diagram(scenario)
    encoder = closed_loop.diagram.GetSubsystemByName("slot_encoder")
    assert encoder.counts_per_revolution == scenario.sensors.slot_counts_per_revolution
    result = simulate(scenario, closed_loop=closed_loop)
    assert result.failure is None and result.metrics["crossings"] == 1
    assert result.metrics["final_position_error_m"] < 1e-3
    assert result.metrics["peak_torque_Nm"] < 2.0
    # The estimator saw quantized slot angles: multiples of the count.
    step = 2 * np.pi / scenario.sensors.slot_counts_per_revolution
    theta = result.log["measured_slot_state"][:, 0] / step
    np.testing.assert_allclose(theta, np.round(theta), atol=1e-6)


#: A perturbed slotted robot as lpjts_robustness draws them (the controller's model wrong
#: on every parameter the adaptation corrects), 2^17-count encoders and one sample of delay.
PERTURBED = ("controller: {model_scale: {inertia: [1.08, 0.93], mass: 1.07, friction: 0.82,"
             " slot_inertia: 1.15, slider_mass: 0.85}}\n"
             "sensors: {encoder_counts_per_revolution: 131072, slot_counts_per_revolution:"
             " 16384, delay_samples: 1}\n")


def test_tracking_law_without_adaptation_and_prediction_is_the_slot_share_law():
    """Two routes through the closed loop: robust_tracking with γ = 0 and no delay
    prediction, and the robust law with the slot_share projection, give the same run."""
    tracking = simulate(load_slotted_scenario(data=PERTURBED.replace(
        "controller: {", "controller: {kind: robust_tracking, tracking: {adaptation_gain: "
        "0.0, predict_delay: false}, ", 1)))
    share = simulate(load_slotted_scenario(data=PERTURBED.replace(
        "controller: {", "controller: {projection: slot_share, ", 1)))
    for name in ("joint_state", "actuation", "passive_joint_state"):
        np.testing.assert_array_equal(tracking.log[name], share.log[name])


def test_adaptation_cuts_the_error_on_the_perturbed_robot():
    """(A) learns the model error away from the pivot: on a perturbed model the adapted
    law's joint error is less than half the same law's with γ = 0 (on all 30 draws of
    lpjts_robustness it is lower), one crossing, the correction moved, bounded torque."""
    def run(gain):
        return simulate(load_slotted_scenario(data=PERTURBED.replace(
            "controller: {", "controller: {kind: robust_tracking, tracking: {adaptation_gain: "
            f"{gain}}}, ", 1)))

    fixed, adapted = run(0.0), run(300.0)
    for result in (fixed, adapted):
        assert result.failure is None and result.metrics["crossings"] == 1
    assert np.all(fixed.log["model_correction"] == 0.0)
    assert np.any(adapted.log["model_correction"] != 0.0)
    ours, theirs = (r.metrics["max_joint_error_rad"] for r in (adapted, fixed))
    assert ours < 0.5 * theirs, (ours, theirs)
    assert adapted.metrics["peak_torque_Nm"] < 2.0


BAD = [
    ("sensors: {slot_counts_per_revolution: -1}", "sensors.slot_counts_per_revolution = -1"),
    ("controller: {kind: pd}", "controller.kind = 'pd' is not one of"),
    ("controller: {projection: half}", "controller.projection = 'half'"),
    ("controller: {kind: classical, projection: none}", "applies to the robust law only"),
    ("controller: {epsilon_p: 0.7}", "epsilon_p"),
    ("controller: {period: -1.0}", "controller.period = -1.0"),
    ("sensors: {theta_source: magic}", "sensors.theta_source = 'magic'"),
    ("trajectory: {crossing_angular_acceleration: 5.0}", "violates the LPJTS criterion"),
    ("trajectory: {start_offset: -0.03}", "opposite signs"),
    ("robot: {pivot: [0.0, 0.5]}", "out of reach"),
    ("simulation: {duration: 0.3}", "shorter than the arch"),
    ("controller: {gain: 3}", "gain"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m for _, m in BAD])
def test_bad_slotted_scenario_fails_before_simulation(text, message, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(f"mechanism: slotted_five_bar\n{text}\n")
    assert main(["--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(ScenarioError, match="mechanism"):
        load_slotted_scenario(data="mechanism: five_bar").validate()


def test_unknown_mechanism_is_refused(tmp_path, capsys):
    path = tmp_path / "other.yaml"
    path.write_text("mechanism: delta_robot\n")
    assert main(["--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "delta_robot" in capsys.readouterr().err


@pytest.mark.parametrize("name, status", [("lpjts_arch", 0), ("lpjts_arch_classical", 1)])
def test_cli_runs_the_lpjts_scenario_and_writes_its_outputs(name, status, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--scenario", str(SHIPPED[name]), "--out", str(out)]) == status
    printed = capsys.readouterr().out
    assert f"scenario {name!r}" in printed and "replay.html skipped" not in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["mechanism"] == "slotted_five_bar" and metrics["scenario"] == name
    # The classical run is stopped just after the plant passed ρ = 0: its log ends with the
    # state at the stop (one sample past the last periodic one), which has crossed.
    assert metrics["crossings"] == 1
    if status:
        assert metrics["failure"].startswith(f"stopped at t = {metrics['simulated_time_s']:.4f}")
    assert metrics["success"] is (status == 0)
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    for column in ("t [s]", "rho [m]", "theta [rad]", "tau11 [N*m]", "demanded_tau21 [N*m]",
                   "sigma_p [1]", "sigma_s [1]", "inverse_condition_Jd [m]",
                   "measured_theta [rad]"):
        assert column in header
    table = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    log = np.load(out / "log.npz")
    np.testing.assert_allclose(table[:, header.index("rho [m]")],
                               log["passive_joint_state"][:, 1], rtol=1e-9, atol=1e-12)
    for figure in ("arch_path.png", "time_series.png"):
        assert (out / figure).stat().st_size > 10_000
    # The replay is the live scene recorded, with the guide (tests/diagrams/test_visualization.py).
    assert (out / "replay.html").stat().st_size > 100_000
