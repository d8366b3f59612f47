"""The TVLQR controller from a scenario, and Drake's finite-horizon LQR solve.

:func:`solve_with_drake` runs ``pydrake.systems.controllers.
FiniteHorizonLinearQuadraticRegulator`` on a :class:`blocks.five_bar_plant.FiveBarPlant`
of the controller's (frictionless) model along the nominal: Drake linearizes the System
with AutoDiffXd along ``x0(t)``, ``u0(t)`` and integrates the Riccati equation. It is the
reference the SciPy solve of :func:`models.control.tvlqr.solve_riccati` is tested
against, and ``controller.tvlqr.solver: drake`` selects it (slower: every Riccati step
evaluates the Python plant on AutoDiffXd; see the README for the measured times).

:func:`tvlqr_schedule` and :func:`make_tvlqr_controller` turn a scenario into the
schedule (cached on disk, :func:`models.control.tvlqr.cached_schedule`) and the block.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.controllers import (
    FiniteHorizonLinearQuadraticRegulator,
    FiniteHorizonLinearQuadraticRegulatorOptions,
)
from pydrake.trajectories import PiecewisePolynomial

from blocks.five_bar_plant import FiveBarPlant
from blocks.tvlqr_controller import TvlqrController
from models.config.sections import ScenarioSetup
from models.control.tvlqr import (
    DEFAULT_STEP,
    LqrWeights,
    Nominal,
    TvlqrSchedule,
    cached_schedule,
    final_cost,
    linearization_model,
    nominal_along,
    solve_riccati,
)
from models.mechanisms.five_bar import FiveBar


def solve_with_drake(model: FiveBar, nominal: Nominal, weights: LqrWeights, *,
                     plant=None, accuracy: float = 1e-4,
                     max_step: float = 0.1) -> TvlqrSchedule:
    """Drake's ``FiniteHorizonLinearQuadraticRegulator`` along ``nominal``: the plant
    System (default a :class:`FiveBarPlant` of :func:`linearization_model` of ``model``),
    ``x0`` the cubic Hermite of the nominal state (its derivative is the plan's),
    ``u0`` the first-order hold of the rigid-body nominal torque, ``Qf`` of
    :func:`final_cost`; Drake's default integrator (RK3) at ``accuracy`` and ``max_step``.
    ``K(t)`` is sampled at the nominal's times; the schedule's torque is the nominal's,
    friction included."""
    start = time.perf_counter()
    times = nominal.times
    if plant is None:
        plant = FiveBarPlant(robot=linearization_model(model),
                             initial_end_effector_position=nominal.state[0, :2],
                             type1_margin=0.0)
    context = plant.CreateDefaultContext()
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.x0 = PiecewisePolynomial.CubicHermite(times, nominal.state.T,
                                                  nominal.state_derivative.T)
    options.u0 = PiecewisePolynomial.FirstOrderHold(times, nominal.rigid_body_torque.T)
    options.Qf = final_cost(model, nominal, weights)
    options.input_port_index = plant.GetInputPort("actuation").get_index()
    config = options.simulator_config
    config.accuracy = accuracy
    config.max_step_size = max_step
    options.simulator_config = config
    result = FiniteHorizonLinearQuadraticRegulator(plant, context, times[0], times[-1],
                                                   weights.Q, weights.R, options)
    gain = np.array([result.K.value(t) for t in times])
    cost_to_go = np.array([result.S.value(t) for t in times])
    return TvlqrSchedule(step=nominal.step, gain=gain, state=nominal.state.copy(),
                         torque=nominal.torque.copy(),
                         solve_time_s=time.perf_counter() - start, cost_to_go=cost_to_go)


def _solver(name: str):
    return {"riccati": solve_riccati, "drake": solve_with_drake}[name]


def tvlqr_schedule(setup: ScenarioSetup, *, use_cache: bool = True) -> TvlqrSchedule:
    """The schedule of a validated five-bar setup (``controller.tvlqr``) along its
    trajectory, for the controller's model (the robot scaled by ``model_scale``), sampled
    at the control period (1 ms when continuous)."""
    c, trajectory, model = setup.controller, setup.trajectory, setup.controller_model
    config = c.tvlqr
    step = c.period if c.period > 0.0 else DEFAULT_STEP
    nominal = nominal_along(trajectory, model, step=step, epsilon=c.epsilon,
                            epsilon_s=c.epsilon_s,
                            friction_smoothing_velocity=c.friction_smoothing_velocity,
                            horizon=config.hold_horizon if not np.isfinite(
                                trajectory.duration) else None)
    weights = LqrWeights(state=tuple(config.state_weights), input=tuple(config.input_weights))
    return cached_schedule(model, nominal, weights, solver=config.solver,
                           solve=_solver(config.solver), use_cache=use_cache)


def make_tvlqr_controller(setup: ScenarioSetup, *, use_cache: bool = True) -> TvlqrController:
    """The :class:`TvlqrController` of a validated five-bar setup."""
    c = setup.controller
    return TvlqrController(schedule=tvlqr_schedule(setup, use_cache=use_cache),
                           model=setup.controller_model, period=c.period,
                           torque_limit=c.torque_limit)
