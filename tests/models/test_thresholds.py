"""models/control/thresholds.py against closed forms: the outer loop's impulse response, its
rate and settling time, the step response (U) builds on, the adaptation residual (R) of a
constant regressor, the open-loop window error of a constant acceleration, the
mobilities, (T1)'s exact evaluation on a consistent plan, (T3)'s window
length, the interval's recommendation; the tool on the paper's plan brackets the paper's
ε = 0.1 and its lower end is where perturbed runs start to exceed the torque limit; the
scenario keys robust_tracking adds."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from diagrams.thresholds import main as thresholds_main
from models.config.scenario import load_scenario
from models.config.sections import ScenarioError
from models.control.computed_torque import JointGains
from models.control.thresholds import (
    LoopSpecification,
    adaptation_residual,
    admissible_range,
    band_peak_torque,
    coasted_corner_errors,
    error_response,
    impulse_response,
    impulse_response_rate,
    interval,
    joint_mobility,
    least_predicted_error,
    open_loop_window_profile,
    select_thresholds,
    settling_time,
    slot_joint_mobility,
)
from models.control.tracking import ModelUncertainty, TrackingControlLaw
from models.mechanisms.five_bar import FiveBar


@pytest.mark.parametrize("errors, expected", [
    ([3.0, 2.0, 1.0, 4.0], 2),           # a strict least error
    ([1.0, 1.0, 1.0], 0),                # flat: the narrowest window
    ([1.005, 1.0, 1.2], 0),              # within 1 % of the least: equal, narrowest wins
    ([1.02, 1.0, 1.2], 1),               # 2 % above it: not equal
    ([2.0, 1.0, 1.0, 1.005], 1),         # ties after the start: the first of them
])
def test_recommendation_is_the_narrowest_window_among_the_least_errors(errors, expected):
    candidates = np.geomspace(0.05, 0.2, len(errors))
    assert least_predicted_error(candidates, errors) == candidates[expected]


@pytest.mark.parametrize("omega, zeta", [(30.0, 1.0), (20.0, 0.7), (40.0, 1.5)])
def test_impulse_response_closed_forms(omega, zeta):
    gains = JointGains.from_natural_frequency(omega, zeta)
    t = np.linspace(0.0, 60.0 / omega, 600001)
    h = impulse_response(t, gains)
    assert np.trapezoid(h, t) == pytest.approx(1.0 / gains.kp, rel=1e-4)  # static gain
    # h solves h'' + Kd h' + Kp h = 0 with h(0) = 0, h'(0) = 1.
    dt = t[1] - t[0]
    assert h[0] == 0.0 and (h[1] - h[0]) / dt == pytest.approx(1.0, rel=1e-3)
    second = (h[2:] - 2 * h[1:-1] + h[:-2]) / dt**2
    first = (h[2:] - h[:-2]) / (2 * dt)
    residual = second + gains.kd * first + gains.kp * h[1:-1]
    assert np.abs(residual).max() < 1e-4 * np.abs(second).max()


@pytest.mark.parametrize("omega, zeta", [(30.0, 1.0), (20.0, 0.7), (40.0, 1.5)])
def test_impulse_response_rate_is_its_derivative(omega, zeta):
    gains = JointGains.from_natural_frequency(omega, zeta)
    t = np.linspace(0.0, 10.0 / omega, 200001)
    rate = impulse_response_rate(t, gains)
    assert rate[0] == pytest.approx(1.0)
    np.testing.assert_allclose(rate[1:-1], np.gradient(impulse_response(t, gains), t)[1:-1],
                               atol=1e-5)


def test_error_response_of_a_step_is_the_closed_form():
    """(U) from rest under a constant acceleration a, critically damped:
    e = a/Kp (1 − (1 + ωt) e^{−ωt}), ė = a t e^{−ωt}."""
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    t = np.arange(0.0, 0.5, 1e-4)
    a = np.column_stack([np.full_like(t, 2.0), np.full_like(t, -0.5)])
    e, e_dot = error_response(t, a, gains)
    w = 30.0
    for j, value in enumerate((2.0, -0.5)):
        np.testing.assert_allclose(e[:, j], value / w**2 * (1 - (1 + w * t) * np.exp(-w * t)),
                                   atol=2e-3 * abs(value) / w**2)
        np.testing.assert_allclose(e_dot[:, j], value * t * np.exp(-w * t),
                                   atol=2e-3 * abs(value) / w)


def test_adaptation_residual_of_a_constant_regressor():
    """(R) with a constant Y and M⁻¹: Φ(n dt) = (I − dt γ λ/Kp G)ⁿ, G = Yᵀ M⁻¹ Y, close to
    exp(−γ λ/Kp G t); held where it does not learn; identity without adaptation."""
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(2, 5)) * 0.3
    W = np.array([[40.0, 5.0], [5.0, 30.0]])
    n, dt, gamma, lam, kp = 400, 1e-3, 20.0, 30.0, 900.0
    learning = np.ones(n, bool)
    learning[200:] = False
    phi = adaptation_residual(np.repeat(Y[None], n, 0), np.repeat(W[None], n, 0), learning,
                              gain=gamma, filter_rate=lam, kp=kp, dt=dt)
    G = Y.T @ W @ Y
    step = np.eye(5) - dt * gamma * lam / kp * G
    np.testing.assert_allclose(phi[150], np.linalg.matrix_power(step, 150), atol=1e-12)
    np.testing.assert_array_equal(phi[-1], phi[200])
    values, vectors = np.linalg.eigh(G)
    exact = vectors @ np.diag(np.exp(-gamma * lam / kp * values * 0.2)) @ vectors.T
    np.testing.assert_allclose(phi[200], exact, atol=5e-3)
    none = adaptation_residual(np.repeat(Y[None], n, 0), np.repeat(W[None], n, 0), learning,
                               gain=0.0, filter_rate=lam, kp=kp, dt=dt)
    np.testing.assert_array_equal(none, np.repeat(np.eye(5)[None], n, 0))


def test_open_loop_window_profile_of_a_constant_acceleration():
    """Inside the window e = a (t − t_in)²/2, ė = a (t − t_in); 0 outside."""
    t = np.arange(0.0, 1.0, 1e-4)
    inside = (t >= 0.3) & (t < 0.5)
    e, e_dot = open_loop_window_profile(t, np.full((len(t), 2), 3.0), inside)
    s = np.where(inside, t - 0.3, 0.0)
    np.testing.assert_allclose(e[:, 0], 1.5 * s**2, atol=1e-4)
    np.testing.assert_allclose(e_dot[:, 1], 3.0 * s, atol=1e-3)
    assert not e[~inside].any()


def test_joint_mobility_is_the_inverse_inertia_and_finite_on_the_locus():
    robot = FiveBar.paper_prototype()
    z, m = np.array(robot.proximal_inertias), robot.end_effector_mass
    x = np.array([0.0, 0.15])
    q = robot.inverse_geometry(x)
    A, B = robot.kinematic_matrices(x, q)
    J = np.linalg.solve(A, B)
    M = np.diag(z) + m * J.T @ J
    np.testing.assert_allclose(joint_mobility(A, B, z, m), np.linalg.inv(M), rtol=1e-9)
    # On the locus (det A = 0): finite, and a torque along B u2 no longer moves the joints.
    A_singular = np.array([[1.0, 2.0], [0.5, 1.0]]) * 0.1
    u2 = np.linalg.svd(A_singular)[0][:, 1]
    W = joint_mobility(A_singular, B, z, m)
    assert np.isfinite(W).all()
    assert np.linalg.norm(W @ B @ u2) < 1e-12 * np.linalg.norm(W) * np.linalg.norm(B)


def test_slot_joint_mobility_is_the_inverse_inertia_and_loses_the_cross_slot_motion():
    from models.config.slotted_scenario import SlottedScenario

    setup = SlottedScenario().validate()
    model, arch = setup.controller_model, setup.trajectory
    fb = model.five_bar
    ref = arch.reference(0.1)
    A, B = fb.kinematic_matrices(ref.x, ref.q)
    J = -np.linalg.solve(A, B)
    theta, rho = ref.passive
    along = np.array([np.cos(theta), np.sin(theta)])
    across = np.array([-along[1], along[0]])
    mass = fb.end_effector_mass + model.slider_mass
    Mx = mass * np.eye(2) + model.slot_inertia / rho**2 * np.outer(across, across)
    M = np.diag(fb.proximal_inertias) + J.T @ Mx @ J
    np.testing.assert_allclose(slot_joint_mobility(model, ref), np.linalg.inv(M), rtol=1e-9)
    at_pivot = arch.reference(arch.crossing_time)
    W = slot_joint_mobility(model, at_pivot)
    A, B = fb.kinematic_matrices(at_pivot.x, at_pivot.q)
    J = -np.linalg.solve(A, B)
    theta = at_pivot.passive[0]
    across = np.array([-np.sin(theta), np.cos(theta)])
    assert np.isfinite(W).all()
    assert abs(across @ J @ W @ J.T @ across) < 1e-9 * np.linalg.norm(J @ W @ J.T)


def _coasting_case(curvature):
    """A synthetic plan frame: ``e2 = ṡ (t − t_s)`` through the crossing at 0.5 s, constant
    ``D`` and ``k̂``, and random per-parameter responses of (U)."""
    t = np.arange(0.0, 1.0, 1e-3)
    rng = np.random.default_rng(5)
    e, e_dot = 1e-3 * rng.normal(size=(len(t), 2, 5)), 1e-2 * rng.normal(size=(len(t), 2, 5))
    rate_of_e2, D = 0.45, 7e-3
    frame = {"rows": np.tile([0.6, -0.8], (len(t), 1)), "D": np.full(len(t), D),
             "e2": rate_of_e2 * (t - 0.5), "c": np.full(len(t), curvature)}
    weights = np.array([[0.1, -0.1, 0.1, 0.25, 0.25], [-0.1, -0.1, 0.1, -0.25, -0.25]])
    return t, e, e_dot, frame, weights, rate_of_e2, D


@pytest.mark.parametrize("curvature", [0.0, 1.3])
def test_coasted_corner_errors_closed_form(curvature):
    """(C) on a frame where it has a closed form: inside the window the platform's error
    coasts, ``D e_k = e2 P + ½ c P²`` with ``P = P_in + Ṗ_in (t − t_in)`` from the entry
    state through the linear part, ``e2 = ṡ (t − t_s)``; before the window and across
    ``k̂`` everything is (U)'s; after the exit the excess decays with the loop's free
    response and is gone after ten settling times."""
    t, e, e_dot, frame, weights, rate_of_e2, D = _coasting_case(curvature)
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    eps, rate = 0.06, 3.5
    errors, rates = coasted_corner_errors(t, e, e_dot, frame, crossing_time=0.5, eps=eps,
                                          rate=rate, gains=gains, weights=weights)
    plain = np.einsum("npk,ck->cnp", e, weights)
    plain_rate = np.einsum("npk,ck->cnp", e_dot, weights)
    k, across = np.array([0.6, -0.8]), np.array([0.8, 0.6])
    first = int(np.searchsorted(t, 0.5 - 2 * eps / rate))
    last = int(np.searchsorted(t, 0.5 + 2 * eps / rate, side="right")) - 1
    np.testing.assert_array_equal(errors[:, :first], plain[:, :first])
    np.testing.assert_allclose(errors @ across, plain @ across, atol=1e-15)
    for corner in range(len(weights)):
        entry, entry_rate = plain[corner, first] @ k, plain_rate[corner, first] @ k
        e2_in = rate_of_e2 * (t[first] - 0.5)
        P_in = D * entry / e2_in
        P_rate = (D * entry_rate - rate_of_e2 * P_in) / e2_in
        window = np.arange(first, last + 1)
        P = P_in + (t[window] - t[first]) * P_rate
        expected = (rate_of_e2 * (t[window] - 0.5) * P + 0.5 * curvature * P**2) / D
        np.testing.assert_allclose(errors[corner, window] @ k, expected, rtol=1e-12,
                                   atol=1e-15)
        expected_rate = (rate_of_e2 * P + (rate_of_e2 * (t[window] - 0.5)
                                          + curvature * P) * P_rate) / D
        np.testing.assert_allclose(rates[corner, window] @ k, expected_rate, rtol=1e-12,
                                   atol=1e-15)
        # After the exit: continuous, then back to (U).
        excess = errors[corner, last] @ k - plain[corner, last] @ k
        after = errors[corner, last + 1] @ k - plain[corner, last + 1] @ k
        assert abs(after - excess) < 0.05 * abs(excess) + 1e-4
        late = t > t[last] + 10 * settling_time(gains)
        np.testing.assert_allclose(errors[corner, late], plain[corner, late],
                                   atol=1e-6 * abs(excess) + 1e-12)


def test_admissible_range_finds_the_ends():
    a, b = admissible_range(lambda e: 0.03 <= e <= 0.2, 0.01, 0.4)
    assert a == pytest.approx(0.03, rel=2e-3) and b == pytest.approx(0.2, rel=2e-3)
    assert admissible_range(lambda e: False, 0.01, 0.4) == (0.4, 0.4)
    assert admissible_range(lambda e: True, 0.01, 0.4) == pytest.approx((0.01, 0.4))


def test_band_torque_on_the_plan_is_the_exact_inverse_dynamics():
    """(T1) with nothing off the plan (ideal encoders, no delay, no uncertainty): at
    1/κ = 2ε (σ = σ_s = 1) the law is the classical model, exact on a consistent plan."""
    scenario = load_scenario()
    scenario.controller.kind = "robust_tracking"
    setup = scenario.validate()
    robot, model, trajectory = setup.robot, setup.controller_model, setup.trajectory
    spec = LoopSpecification(gains=setup.law.gains, period=1e-3, counts_per_revolution=0,
                             delay_samples=0, predicts_delay=True, torque_limit=3.0,
                             uncertainty=ModelUncertainty(inertia=0.0, mass=0.0,
                                                          friction=0.0))
    t = 0.30
    x, x_dot, _, q, q_dot, q_ddot = trajectory.references(t)
    A, _ = robot.kinematic_matrices(x, q)
    singular = np.linalg.svd(A, compute_uv=False)
    eps = 0.5 * singular[1] / singular[0]
    zero = np.zeros((2, 2))
    peak = band_peak_torque(robot=robot, model=model, kind="robust_tracking",
                            trajectory=trajectory, instants=[t], times=np.array([0.0, 1.0]),
                            eps=eps, spec=spec, error=zero, error_rate=zero,
                            smoothing=setup.controller.friction_smoothing_velocity)
    classical = load_scenario()
    classical.controller.kind = "classical"
    exact = classical.validate().law.torque(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q,
                                            q_dot_d=q_dot, q_ddot_d=q_ddot).torque
    assert peak == pytest.approx(float(np.abs(exact).max()), rel=1e-9)


def test_critically_damped_peak_and_settling_time():
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    # h = t e^{−ωt}: peak 1/(e ω) at 1/ω; 2 % of the peak at ω t e^{1 − ω t} = 0.02.
    assert impulse_response(np.array([1 / 30.0]), gains)[0] == pytest.approx(1 / (math.e * 30))
    root = brentq(lambda s: s * math.exp(1.0 - s) - 0.02, 1.5, 20.0)
    assert settling_time(gains) == pytest.approx(root / 30.0, rel=1e-3)


def test_interval_recommends_the_geometric_mean():
    chosen = interval(0.05, 0.2)
    assert chosen["recommended"] == pytest.approx(0.1) and not chosen["empty"]
    assert interval(0.3, 0.2) == {"min": 0.3, "max": 0.2, "recommended": 0.3, "empty": True}


@pytest.mark.parametrize("kind", ["robust", "robust_tracking"])
def test_tool_on_the_paper_plan(kind):
    """With the campaign's sensors the interval brackets the paper's ε = 0.1, the window
    bound (T3) is ṙ T_s / 4 exactly, and at the lower end the band's torque is the limit."""
    scenario = load_scenario()
    scenario.controller.kind = kind
    scenario.sensors.encoder_counts_per_revolution = 131072
    scenario.sensors.delay_samples = 1
    result = select_thresholds(scenario.validate())
    eps = result["epsilon"]
    assert eps["min"] < 0.1 < eps["max"] and not eps["empty"]
    assert result["epsilon_s"] == eps
    for crossing in result["crossings"]:
        assert crossing["epsilon_max_settling"] == pytest.approx(
            crossing["inverse_condition_rate"] * result["settling_time_s"] / 4.0)
        assert crossing["peak_torque_at_min_Nm"] <= result["torque_limit_Nm"] * (1 + 1e-6)
        if crossing["epsilon_min_torque"] > crossing["epsilon_min_sampling"]:
            assert crossing["peak_torque_at_min_Nm"] == pytest.approx(
                result["torque_limit_Nm"], rel=0.02)
    # (E): the least predicted worst-case error over the interval.
    predicted = result["predicted_error"]
    best = int(np.argmin(predicted["max_joint_error_rad"]))
    assert eps["recommended"] == pytest.approx(predicted["epsilon"][best])
    assert predicted["epsilon"][0] == pytest.approx(eps["min"])
    assert predicted["epsilon"][-1] == pytest.approx(eps["max"])
    assert all(0.0 < v < 0.1 for v in predicted["max_joint_error_rad"])


def test_without_coasting_the_tool_is_the_closed_loop_box():
    """``coast_kernel=False``: no predicted error, the geometric mean, and a lower end
    below the coasting one (the box lets the loop correct the kernel error in the
    window)."""
    scenario = load_scenario()
    scenario.sensors.encoder_counts_per_revolution = 131072
    scenario.sensors.delay_samples = 1
    setup = scenario.validate()
    box = select_thresholds(setup, coast_kernel=False)
    eps = box["epsilon"]
    assert "predicted_error" not in box
    assert eps["recommended"] == pytest.approx(math.sqrt(eps["min"] * eps["max"]))
    assert eps["min"] < select_thresholds(setup)["epsilon"]["min"]


def test_cli_prints_the_intervals(capsys):
    assert thresholds_main(["--kind", "robust_tracking", "--set", "sensors.delay_samples=1",
                            "--set", "sensors.encoder_counts_per_revolution=131072"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("epsilon", "epsilon_s"):
        assert set(result[key]) >= {"min", "max", "recommended"}
    assert thresholds_main(["--set", "controller.uncertainty.mass=1.5"]) == 2


def test_lpjts_tool_on_the_arch(capsys):
    assert thresholds_main(["--scenario", "models/scenarios/lpjts_arch.yaml"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert 0.0 < result["epsilon_p"]["min"] < result["epsilon_p"]["max"] < 0.05
    assert result["unit"] == "m"
    # (E): the window's error grows with ε_p, so the least predicted error is at ε_min.
    predicted = result["predicted_error"]
    assert np.all(np.diff(predicted["max_joint_error_rad"]) > 0.0)
    assert result["epsilon_p"]["recommended"] == pytest.approx(result["epsilon_p"]["min"])


def test_lpjts_tool_reads_the_declared_uncertainty(capsys):
    """A larger declared error on the platform's and the guide's share widens (U), so
    (T1) needs a wider window (ε_min up); (T2)'s budget does not depend on it."""
    def declared(mass):
        assert thresholds_main(["--scenario", "models/scenarios/lpjts_arch.yaml", "--set",
                                f"controller.uncertainty.mass={mass}"]) == 0
        return json.loads(capsys.readouterr().out)["epsilon_p"]

    small, large = declared(0.05), declared(0.4)
    assert large["min"] > small["min"]
    assert large["max"] == pytest.approx(small["max"])


def test_robust_tracking_scenario_keys():
    scenario = load_scenario()
    scenario.controller.kind = "robust_tracking"
    scenario.sensors.encoder_counts_per_revolution = 131072
    scenario.sensors.delay_samples = 1
    scenario.controller.uncertainty.friction = 0.3
    law = scenario.validate().law
    assert isinstance(law, TrackingControlLaw)
    assert (law.position_lag, law.velocity_lag) == (1e-3, 1.5e-3)
    assert law.uncertainty.friction == 0.3
    scenario.controller.tracking.predict_delay = False
    assert scenario.validate().law.position_lag == 0.0
    scenario.controller.tracking.error_filter = 100.0  # ≥ Kd = 60
    with pytest.raises(ScenarioError, match="error_filter"):
        scenario.validate()
    scenario.controller.tracking.error_filter = None
    scenario.controller.uncertainty.inertia = 0.99
    with pytest.raises(ScenarioError, match="uncertainty.inertia"):
        scenario.validate()


@pytest.mark.slow
def test_paper_plan_interval_against_perturbed_runs():
    """The interval for robust_tracking on the paper's plan, against the first perturbed
    draw of paper_robustness (one sample of delay, 2^17 counts, the campaign's worst
    sensors, as the tool is given): at both ends the run crosses as planned within the
    torque limit; at 0.6 ε_min (the swept transition lies between 0.04 and 0.045, see
    epsilon_sweep.yaml) the band's torque exceeds it."""
    from diagrams.simulation import simulate
    from diagrams.tracking_study import perturbed_scenarios

    scenario = load_scenario()
    scenario.controller.kind = "robust_tracking"
    scenario.sensors.encoder_counts_per_revolution = 131072
    scenario.sensors.delay_samples = 1
    result = select_thresholds(scenario.validate())
    eps, limit = result["epsilon"], result["torque_limit_Nm"]
    campaign = "models/scenarios/campaigns/paper_robustness.yaml"

    def run(value):
        (draw,) = perturbed_scenarios(campaign, kind="robust_tracking", epsilon=value, runs=1)
        assert draw.sensors.delay_samples == 1
        return simulate(draw).metrics

    for value in (eps["min"], eps["max"]):
        metrics = run(value)
        assert metrics["success"] and metrics["peak_torque_Nm"] <= limit, (value, metrics)
    assert run(0.6 * eps["min"])["peak_torque_Nm"] > limit


@pytest.mark.slow
def test_paper_law_lower_end_against_the_closed_loop_on_the_corners_of_the_box():
    """The tool's ε_min for the paper's law on the paper's plan (2^17 counts, one sample
    of delay, the declared box inertias and mass ±10 %, friction ±20 %) against the closed
    loop on the box's 16 corners (``model_scale`` at its bounds, one friction scale): at
    ε_min every corner crosses as planned within the torque limit; at 0.9 ε_min one at
    least does not (the tool is conservative by less than 10 %)."""
    import itertools

    from diagrams.simulation import simulate

    scenario = load_scenario()
    scenario.sensors.encoder_counts_per_revolution = 131072
    scenario.sensors.delay_samples = 1
    result = select_thresholds(scenario.validate())
    limit, eps_min = result["torque_limit_Nm"], result["epsilon"]["min"]

    def corners(eps):
        for inertia_1, inertia_2, mass, friction in itertools.product(
                (0.9, 1.1), (0.9, 1.1), (0.9, 1.1), (0.8, 1.2)):
            run = load_scenario()
            run.sensors.encoder_counts_per_revolution = 131072
            run.sensors.delay_samples = 1
            run.controller.epsilon = run.controller.epsilon_s = eps
            run.controller.model_scale.inertia = [inertia_1, inertia_2]
            run.controller.model_scale.mass = mass
            run.controller.model_scale.friction = friction
            metrics = simulate(run).metrics
            yield metrics["success"] and metrics["peak_torque_Nm"] <= limit

    assert all(corners(eps_min))
    assert not all(corners(0.9 * eps_min))
