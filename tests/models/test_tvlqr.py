"""The time-varying LQR's math: the time-invariant limit, the law, the disk cache."""

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from blocks.five_bar_plant import FiveBarPlant
from diagrams.campaign import load_campaign
from models.config.campaign import CAMPAIGN_DIRECTORY, expand_campaign
from models.config.scenario import ScenarioError, load_scenario
from models.control import tvlqr
from models.control.tvlqr import LqrWeights, TvlqrSchedule
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import HoldPosition

ROBOT = FiveBar.paper_prototype()
WEIGHTS = {"default": LqrWeights(),
           "soft": LqrWeights(state=(1e4, 2e4, 10.0, 30.0), input=(2.0, 0.5))}


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(tvlqr.CACHE_ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))


def _drake_algebraic_gain(point, weights):
    """Drake's infinite-horizon LQR of the frictionless plant System at rest at ``point``
    (Drake linearizes the block itself: an oracle independent of linearize_dynamics)."""
    plant = FiveBarPlant(robot=tvlqr.linearization_model(ROBOT),
                         initial_end_effector_position=point)
    context = plant.CreateDefaultContext()
    plant.GetInputPort("actuation").FixValue(context, np.zeros(2))
    return LinearQuadraticRegulator(plant, context, weights.Q, weights.R).D() * -1.0


@pytest.mark.parametrize("weights", sorted(WEIGHTS))
@pytest.mark.parametrize("point", [(0.0, 0.15), (0.03, 0.12), (-0.02, 0.04)])
def test_gain_far_from_the_final_time_is_the_algebraic_riccati_gain(point, weights):
    weights = WEIGHTS[weights]
    hold = HoldPosition(ROBOT, point)
    nominal = tvlqr.nominal_along(hold, ROBOT, step=0.01, horizon=1.5)
    # Qf = 0: the gain starts from zero at tf and must converge backwards in time.
    schedule = tvlqr.solve_riccati(ROBOT, nominal, weights, terminal_cost=np.zeros((4, 4)))
    assert np.allclose(schedule.gain[-1], 0.0)
    scipy_gain = tvlqr.algebraic_gain(ROBOT, nominal.state[0], nominal.rigid_body_torque[0],
                                      weights)
    drake_gain = _drake_algebraic_gain(point, weights)
    assert np.allclose(scipy_gain, drake_gain, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(schedule.gain[0], drake_gain, rtol=1e-5, atol=1e-4)
    # With the default Qf (the algebraic solution) the gain is that everywhere.
    held = tvlqr.solve_riccati(ROBOT, nominal, weights)
    np.testing.assert_allclose(held.gain, np.broadcast_to(drake_gain, held.gain.shape),
                               rtol=1e-5, atol=1e-4)


def test_algebraic_gain_at_rest_places_the_poles_near_the_computed_torque():
    nominal = tvlqr.nominal_along(HoldPosition(ROBOT, (0.0, 0.15)), ROBOT, horizon=0.01)
    A, B = tvlqr.linearize_dynamics(tvlqr.linearization_model(ROBOT), nominal.state[0],
                                    nominal.rigid_body_torque[0])
    K = tvlqr.algebraic_gain(ROBOT, nominal.state[0], nominal.rigid_body_torque[0],
                             LqrWeights())
    poles = np.linalg.eigvals(A - B @ K)
    assert np.all(poles.real < -20.0) and np.all(poles.real > -45.0)


def test_law_is_nominal_torque_minus_gain_times_state_error():
    rng = np.random.default_rng(15)
    schedule = TvlqrSchedule(step=0.01, gain=rng.normal(size=(5, 2, 4)),
                             state=rng.normal(size=(5, 4)), torque=rng.normal(size=(5, 2)))
    x = rng.normal(size=4)
    for t, k in [(0.0, 0), (0.0149, 1), (0.02, 2), (0.03 - 1e-12, 3), (7.0, 4)]:
        expected = schedule.torque[k] - schedule.gain[k] @ (x - schedule.state[k])
        np.testing.assert_allclose(tvlqr.tvlqr_torque(schedule, t, x), expected)


def test_nominal_torque_is_the_inverse_dynamics_away_from_the_locus():
    from models.planning.trajectory import paper_trajectory

    plan = paper_trajectory(ROBOT)
    nominal = tvlqr.nominal_along(plan, ROBOT, step=0.05)
    for k, t in enumerate(nominal.times):
        x, x_dot, x_ddot = plan.cartesian(t)
        if ROBOT.type2_measures(x, ROBOT.inverse_geometry(x)).inverse_condition > 0.2:
            np.testing.assert_allclose(nominal.torque[k],
                                       ROBOT.inverse_dynamics(x, x_dot, x_ddot), atol=1e-9)
    assert np.all(np.isfinite(nominal.torque))


def test_cache_hit_returns_identical_arrays_and_skips_the_solve(tmp_path):
    calls = []

    def counting_solve(model, nominal, weights):
        calls.append(1)
        return tvlqr.solve_riccati(model, nominal, weights)

    nominal = tvlqr.nominal_along(HoldPosition(ROBOT, (0.0, 0.12)), ROBOT, step=0.01,
                                  horizon=0.3)
    first = tvlqr.cached_schedule(ROBOT, nominal, LqrWeights(), solve=counting_solve)
    second = tvlqr.cached_schedule(ROBOT, nominal, LqrWeights(), solve=counting_solve)
    assert len(calls) == 1 and not first.from_cache and second.from_cache
    for name in ("gain", "state", "torque", "cost_to_go"):
        assert np.array_equal(getattr(first, name), getattr(second, name))
    assert second.step == first.step
    cached = list((tmp_path / "cache").iterdir())
    assert len(cached) == 1 and cached[0].suffix == ".npz"  # no temporary left behind
    # Another Q, another model, another plan: misses.
    tvlqr.cached_schedule(ROBOT, nominal, WEIGHTS["soft"], solve=counting_solve)
    tvlqr.cached_schedule(ROBOT.with_model_scale(mass=1.1), nominal, LqrWeights(),
                          solve=counting_solve)
    other = tvlqr.nominal_along(HoldPosition(ROBOT, (0.0, 0.13)), ROBOT, step=0.01,
                                horizon=0.3)
    tvlqr.cached_schedule(ROBOT, other, LqrWeights(), solve=counting_solve)
    assert len(calls) == 4
    assert len(list((tmp_path / "cache").iterdir())) == 4


def test_weights_are_validated():
    with pytest.raises(ValueError, match="positive"):
        LqrWeights(state=(1.0, 1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="4 state and 2 input"):
        LqrWeights(state=(1.0, 1.0))


@pytest.mark.parametrize("text, message", [
    ("controller: {kind: tvlqr, tvlqr: {state_weights: [1.0, 1.0, 0.0, 1.0]}}", "positive"),
    ("controller: {kind: tvlqr, tvlqr: {input_weights: [1.0]}}", "4 state and 2 input"),
    ("controller: {kind: tvlqr, tvlqr: {solver: ode45}}", "solver"),
    ("controller: {kind: lqr}", "tvlqr"),
])
def test_scenario_refuses_bad_tvlqr_settings(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text).validate()


def test_tvlqr_is_a_campaign_kind_and_the_comparison_campaign_expands():
    campaign = load_campaign(CAMPAIGN_DIRECTORY / "controller_comparison.yaml")
    robustness = load_campaign(CAMPAIGN_DIRECTORY / "paper_robustness.yaml")
    assert campaign.kinds == ["robust", "tvlqr", "pd", "classical"]
    assert campaign.seed == robustness.seed and campaign.runs == robustness.runs >= 100
    assert campaign.random == robustness.random  # the same perturbation draws
    runs = expand_campaign(campaign)
    assert len(runs) == 4 * campaign.runs
    same_draw = [r.parameters for r in runs[:4]]
    assert {p["kind"] for p in same_draw} == set(campaign.kinds)
    assert len({p["mass_scale"] for p in same_draw}) == 1
