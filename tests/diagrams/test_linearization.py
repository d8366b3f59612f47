"""Closed-loop linearization with Drake: exact error dynamics away from singularities."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.linearization import (
    analysis_scenario,
    error_dynamics_roots,
    frictionless,
    linearize_closed_loop,
    linearize_plant,
    pole_map,
    sampled_closed_loop,
)
from models.config.scenario import Scenario
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import HoldPosition, paper_trajectory

# Equilibria clear of the Type 2 locus (σ = σ_s = 1), in both assembly modes.
EQUILIBRIA = [((0.0, 0.15), 1), ((0.03, 0.13), 1), ((-0.03, 0.12), 1), ((0.0, 0.12), 1),
              ((0.0, 0.02), -1), ((0.02, 0.03), -1), ((-0.01, 0.04), -1), ((0.04, 0.05), -1)]
GAINS = [(30.0, 0.7), (12.0, 0.3)]


def _sorted(values):
    return np.array(sorted(values, key=lambda z: (round(z.real, 6), round(z.imag, 6))))


def _scenario(natural_frequency, damping_ratio):
    scenario = Scenario()
    scenario.controller.natural_frequency = natural_frequency
    scenario.controller.damping_ratio = damping_ratio
    return scenario


@pytest.mark.parametrize("point, mode", EQUILIBRIA)
@pytest.mark.parametrize("natural_frequency, damping_ratio", GAINS)
def test_closed_loop_poles_are_the_error_dynamics_roots(point, mode, natural_frequency,
                                                        damping_ratio):
    result = linearize_closed_loop(point, scenario=_scenario(natural_frequency, damping_ratio))
    robot = FiveBar.paper_prototype()
    assert robot.assembly_mode(point) == mode
    assert result.sigma == 1.0 and result.sigma_s == 1.0
    roots = error_dynamics_roots(natural_frequency, damping_ratio)
    expected = _sorted(np.concatenate([roots, roots]))
    np.testing.assert_allclose(_sorted(result.eigenvalues), expected, atol=1e-6)


def test_friction_smoothing_adds_damping_the_controller_does_not_cancel():
    """The plant's tanh(q̇/v) friction has slope f_c/v at rest, a viscous damping the
    controller (friction on q̇_d) does not cancel: the loop becomes overdamped."""
    point = EQUILIBRIA[0][0]
    damped = linearize_closed_loop(point, scenario=_scenario(30.0, 0.7), with_friction=True)
    assert np.all(np.abs(damped.eigenvalues.imag) < 1e-9)
    assert np.all(damped.eigenvalues.real < 0.0)
    robot = FiveBar.paper_prototype()
    slope = max(robot.coulomb_friction) / robot.friction_smoothing_velocity  # N·m·s
    assert np.min(damped.eigenvalues.real) < -slope / max(robot.proximal_inertias) / 100


@pytest.mark.parametrize("point, mode", EQUILIBRIA[::3])
@pytest.mark.parametrize("period", [0.001, 0.004])
def test_sampled_loop_eigenvalues_are_exp_lambda_T_to_second_order(point, mode, period):
    result = sampled_closed_loop(point, scenario=_scenario(30.0, 0.7), period=period)
    continuous = np.exp(result.continuous_eigenvalues * period)
    magnitude = np.max(np.abs(result.continuous_eigenvalues)) * period
    np.testing.assert_allclose(np.sort(np.abs(result.eigenvalues)), np.sort(np.abs(continuous)),
                               atol=magnitude**2)
    assert np.max(np.abs(result.eigenvalues)) < 1.0
    # Not a coincidence of the tolerance: the error is indeed of second order.
    gap = np.max(np.abs(np.sort(np.abs(result.eigenvalues)) - np.sort(np.abs(continuous))))
    assert gap > 0.01 * magnitude**2


@pytest.mark.slow
def test_sampled_linearization_predicts_the_hybrid_simulation():
    """x_k = M^k x_0 against Drake's Simulator on the real sampled loop (small motion)."""
    point, period = np.array([0.0, 0.15]), 0.001
    scenario = _scenario(30.0, 0.7)
    result = sampled_closed_loop(point, scenario=scenario, period=period)
    robot = frictionless(scenario.robot.to_five_bar())
    closed_loop = build_five_bar_diagram(scenario.setup_for(robot, HoldPosition(robot, point)),
                                         log_signals=False)
    simulator = Simulator(closed_loop.diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    plant = closed_loop.subsystem("five_bar_plant")
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    offset = np.array([1e-5, -2e-5, 1e-4, 0.0])
    plant.SetEndEffectorState(plant_context, point + offset[:2], offset[2:])
    simulator.Initialize()
    state = offset.copy()
    for k in range(1, 61):
        simulator.AdvanceTo(k * period)
        state = result.M @ state
        simulated = plant_context.get_continuous_state_vector().CopyToVector()
        simulated[:2] -= point
        np.testing.assert_allclose(simulated, state, atol=2e-3 * np.abs(offset).max())


def test_poles_move_towards_the_origin_as_sigma_vanishes():
    """Near the locus σ < 1: the extended loop closure gives up the kernel direction's
    acceleration (locally underactuated, paper §4.3), so one pole pair moves to 0."""
    locus_point = paper_trajectory().crossings[0].locus_point
    start = np.array([-0.03, 0.1])
    points = [start + (locus_point - start) * a for a in np.linspace(0.0, 0.9, 8)]
    results = pole_map(points, scenario=_scenario(30.0, 0.7))
    roots = error_dynamics_roots(30.0, 0.7)
    slowest = [np.min(np.abs(r.eigenvalues)) for r in results]
    sigmas = [r.sigma for r in results]
    assert sigmas[0] == 1.0 and sigmas[-1] == 0.0
    assert slowest[0] == pytest.approx(np.abs(roots[0]), rel=1e-9)
    assert slowest[-1] < 1e-6
    assert all(a >= b - 1e-6 for a, b in zip(slowest, slowest[1:], strict=False))
    for r in results:  # the pair along the controlled direction stays exact
        assert np.sum(np.isclose(r.eigenvalues, roots[0], atol=1e-6)) >= 1


def test_plant_linearizes_at_the_singular_configuration():
    locus_point = paper_trajectory().crossings[0].locus_point
    linear = linearize_plant(locus_point)
    assert np.all(np.isfinite(linear.A())) and np.all(np.isfinite(linear.B()))
    # At a Type 2 singularity both actuators push along one line: B's acceleration rows
    # have rank one, and that line is the admissible direction (⊥ ker A).
    acceleration_rows = linear.B()[2:]
    singular_values = np.linalg.svd(acceleration_rows, compute_uv=False)
    assert singular_values[1] < 1e-9 * singular_values[0]
    robot = FiveBar.paper_prototype()
    measures = robot.type2_measures(locus_point, robot.inverse_geometry(locus_point))
    reachable = np.linalg.svd(acceleration_rows)[0][:, 0]
    mass = robot.mass_matrix(locus_point)
    # M_x ẍ = Jᵀτ: the force direction Jᵀτ is ⊥ ker A.
    assert abs((mass @ reachable) @ measures.kernel_direction) < 1e-9 * np.linalg.norm(mass)


def test_analysis_scenario_is_continuous_and_ideal():
    scenario = Scenario()
    scenario.sensors.delay_samples = 1
    analysis = analysis_scenario(scenario)
    assert analysis.controller.period == 0.0 and analysis.sensors.delay_samples == 0
    assert scenario.sensors.delay_samples == 1  # the original is untouched
