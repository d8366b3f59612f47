"""models/control/thresholds.py against closed forms: the outer loop's impulse response
and settling time, the window error of a constant acceleration, (T1)'s closed form,
(T3)'s window length, the interval's recommendation; the tool on the paper's plan brackets
the paper's ε = 0.1; the scenario keys robust_tracking adds."""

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
    impulse_response,
    interval,
    select_thresholds,
    settling_time,
    torque_lower_bound,
    window_error,
)
from models.control.tracking import TrackingControlLaw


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


def test_critically_damped_peak_and_settling_time():
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    # h = t e^{−ωt}: peak 1/(e ω) at 1/ω; 2 % of the peak at ω t e^{1 − ω t} = 0.02.
    assert impulse_response(np.array([1 / 30.0]), gains)[0] == pytest.approx(1 / (math.e * 30))
    root = brentq(lambda s: s * math.exp(1.0 - s) - 0.02, 1.5, 20.0)
    assert settling_time(gains) == pytest.approx(root / 30.0, rel=1e-3)


@pytest.mark.parametrize("acceleration", [0.5, -2.0])
def test_window_error_of_a_constant_acceleration_is_its_static_error(acceleration):
    gains = JointGains.from_natural_frequency(30.0, 1.0)
    times = np.arange(0.0, 2.0, 1e-3)
    error = window_error(times, np.full((len(times), 2), acceleration), gains)
    assert error == pytest.approx(abs(acceleration) / gains.kp, rel=2e-3)


@pytest.mark.parametrize("m, b, e1, du, margin", [(0.537, 0.0081, 0.127, 3.0, 0.5),
                                                  (1.0, 0.01, 0.1, 10.0, 2.0)])
def test_torque_lower_bound_is_the_peak_of_the_band(m, b, e1, du, margin):
    """(T1): at ε_min the band's peak torque m b² |δu| σσ_s/e2² (largest at r = 2ε) is the
    margin."""
    eps = torque_lower_bound(platform_mass=m, b=b, e1=e1, command_error=du,
                             torque_margin=margin)
    r = np.linspace(eps, 2 * eps, 10001)
    peak = (m * b * b * du * ((r / eps - 1.0) ** 2) / (r * e1) ** 2).max()
    assert peak == pytest.approx(margin, rel=1e-6)
    assert torque_lower_bound(platform_mass=m, b=b, e1=e1, command_error=du,
                              torque_margin=0.0) == math.inf


def test_interval_recommends_the_geometric_mean():
    chosen = interval(0.05, 0.2)
    assert chosen["recommended"] == pytest.approx(0.1) and not chosen["empty"]
    assert interval(0.3, 0.2) == {"min": 0.3, "max": 0.2, "recommended": 0.3, "empty": True}


@pytest.mark.parametrize("kind", ["robust", "robust_tracking"])
def test_tool_on_the_paper_plan(kind):
    """With the campaign's sensors the interval brackets the paper's ε = 0.1, the window
    bound (T3) is ṙ T_s / 4 exactly, and the lower end meets the torque margin."""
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
        assert crossing["peak_torque_at_min_Nm"] <= result["torque_margin_Nm"] * (1 + 1e-6)
    assert eps["recommended"] == pytest.approx(math.sqrt(eps["min"] * eps["max"]))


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
