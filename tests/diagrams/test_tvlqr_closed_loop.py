"""The TVLQR in the loop: Drake's finite-horizon solve agrees with the SciPy one, frozen-time
linearization gives eig(A − BK), and the paper's return trip crosses twice."""

import copy

import numpy as np
import pytest
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import Linearize

from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.linearization import analysis_scenario, frictionless
from diagrams.simulation import simulate
from diagrams.tvlqr import solve_with_drake, tvlqr_schedule
from models.config.scenario import Scenario
from models.control import tvlqr
from models.mechanisms.five_bar import FiveBar


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv(tvlqr.CACHE_ENVIRONMENT_VARIABLE,
                       str(tmp_path_factory.getbasetemp() / "tvlqr_cache"))


def _tvlqr_scenario(**controller):
    scenario = Scenario()
    scenario.controller.kind = "tvlqr"
    for key, value in controller.items():
        setattr(scenario.controller, key, value)
    return scenario


@pytest.mark.slow
def test_drake_finite_horizon_lqr_matches_the_scipy_riccati_solve():
    robot = FiveBar.paper_prototype()
    scenario = Scenario()
    scenario.trajectory.legs = scenario.trajectory.legs[:1]  # A → B: one crossing
    plan = scenario.validate().trajectory
    nominal = tvlqr.nominal_along(plan, robot, step=0.002)
    weights = tvlqr.LqrWeights()
    scipy_solution = tvlqr.solve_riccati(robot, nominal, weights)
    drake_solution = solve_with_drake(robot, nominal, weights)
    scale = np.abs(scipy_solution.gain).max()
    assert np.abs(drake_solution.gain - scipy_solution.gain).max() < 1e-3 * scale
    np.testing.assert_allclose(drake_solution.cost_to_go, scipy_solution.cost_to_go,
                               rtol=1e-3, atol=1e-3 * np.abs(scipy_solution.cost_to_go).max())
    # At the crossing the input matrix loses rank, and the gain with it.
    crossing = scipy_solution.index(plan.crossings[0].sign_change_time)
    singular_values = np.linalg.svd(scipy_solution.gain[crossing], compute_uv=False)
    assert singular_values[1] < 0.05 * singular_values[0]


# Frozen times well clear of the two crossings (0.347 s and 1.149 s, windows ± 0.1 s).
FROZEN_TIMES = [0.0, 0.1, 0.6, 0.8, 1.3, 1.4]


@pytest.mark.parametrize("t", FROZEN_TIMES)
def test_frozen_time_linearization_has_the_riccati_closed_loop_poles(t):
    scenario = analysis_scenario(_tvlqr_scenario())
    robot = frictionless(scenario.robot.to_five_bar())  # what the Riccati equation is solved on
    closed_loop = build_five_bar_diagram(
        scenario.setup_for(robot, scenario.trajectory.plan(robot)), log_signals=False)
    schedule = closed_loop.subsystem("controller").schedule
    k = schedule.index(t)
    diagram = closed_loop.diagram
    context = diagram.CreateDefaultContext()
    context.SetTime(t)
    plant = closed_loop.subsystem("five_bar_plant")
    plant.SetEndEffectorState(plant.GetMyMutableContextFromRoot(context),
                              schedule.state[k, :2], schedule.state[k, 2:])
    measures = robot.type2_measures(schedule.state[k, :2],
                                    robot.inverse_geometry(schedule.state[k, :2]))
    assert measures.inverse_condition > 2 * scenario.controller.epsilon  # σ = 1 there
    linear = Linearize(diagram, context, input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput,
                       equilibrium_check_tolerance=np.inf)
    A, B = tvlqr.linearize_dynamics(robot, schedule.state[k], schedule.torque[k])
    expected = np.linalg.eigvals(A - B @ schedule.gain[k])
    actual = np.linalg.eigvals(linear.A())
    np.testing.assert_allclose(np.sort_complex(actual), np.sort_complex(expected), rtol=1e-8,
                               atol=1e-8)
    np.testing.assert_allclose(linear.A(), A - B @ schedule.gain[k], rtol=1e-8, atol=1e-6)
    assert np.all(expected.real < 0.0)


def test_schedule_is_sampled_at_the_control_period_and_uses_the_controller_model():
    scenario = _tvlqr_scenario(period=0.002)
    scenario.controller.model_scale.mass = 1.1
    setup = scenario.validate()
    schedule = tvlqr_schedule(setup)
    assert schedule.step == 0.002
    assert len(schedule.state) == int(round(setup.trajectory.duration / 0.002)) + 1
    exact = copy.deepcopy(scenario)
    exact.controller.model_scale.mass = 1.0
    assert not np.allclose(tvlqr_schedule(exact.validate()).gain, schedule.gain)


@pytest.mark.slow
def test_tvlqr_crosses_twice_with_bounded_torque():
    result = simulate(_tvlqr_scenario())
    metrics = result.metrics
    assert metrics["success"], metrics["failure"]
    assert metrics["crossings"] == 2
    assert metrics["peak_torque_Nm"] < 3.0
    assert metrics["max_torque_jump_Nm"] < 0.5
    assert metrics["max_cartesian_error_m"] < 3e-3
    assert np.all(result.log["sigma"] == 1.0)
