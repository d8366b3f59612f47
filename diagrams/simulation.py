"""Run a scenario of any registered mechanism through Drake's Simulator.

:func:`simulate` validates a scenario once (or takes a setup already validated), builds
the mechanism's closed loop through the registry (:mod:`diagrams.mechanisms`), runs it
(:func:`diagrams.closed_loop.run_closed_loop`) and computes the mechanism's metrics.
"""

from __future__ import annotations

from diagrams.closed_loop import (
    LEG_END_TOLERANCE_M,
    ClosedLoop,
    SimulationResult,
    run_closed_loop,
)
from diagrams.mechanisms import mechanism_of
from models.config.sections import ScenarioSetup

__all__ = ["LEG_END_TOLERANCE_M", "SimulationResult", "simulate"]


def simulate(scenario_or_setup, *, duration: float | None = None,
             closed_loop: ClosedLoop | None = None, stop_requested=None,
             progress=None) -> SimulationResult:
    """Validate (a scenario; a :class:`ScenarioSetup` is used as it is) and build (unless
    ``closed_loop`` is given) the closed loop, simulate it for ``duration`` (default
    ``simulation.duration``) and return logs and metrics.

    A run that diverges, or whose blocks raise (Type 1 singularity, non-finite torque,
    leaving the workspace), stops there: the result keeps the log up to that time and
    ``failure`` says why. ``stop_requested`` and ``progress``: see
    :func:`diagrams.closed_loop.configure_simulator`. Invalid scenarios raise
    :class:`models.config.sections.ScenarioError` before anything is simulated.
    """
    if closed_loop is not None:
        setup = closed_loop.setup
    elif isinstance(scenario_or_setup, ScenarioSetup):
        setup = scenario_or_setup
    else:
        setup = scenario_or_setup.validate()
    mechanism = mechanism_of(setup)
    closed_loop = closed_loop or mechanism.build(setup)
    run = run_closed_loop(closed_loop, duration, stop_requested=stop_requested,
                          progress=progress)
    metrics = mechanism.metrics(closed_loop, run.log, run)
    return SimulationResult(setup=setup, closed_loop=closed_loop, log=run.log,
                            metrics=metrics, failure=run.failure,
                            extras={"integrator_steps": run.integrator_steps})
