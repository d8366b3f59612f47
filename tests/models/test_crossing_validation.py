"""The two-branch crossing test: its model against a second route, its statistic, its
marginal likelihood, its SPRT, and the cases where the kinematic guess is wrong."""

import math

import numpy as np
import pytest
from pydrake.systems.framework import BasicVector

from blocks.state_estimator import FiveBarStateEstimator
from models.estimation.crossing_validation import (
    CrossingModeTest,
    ValidationSettings,
    _Evidence,
    branch_prediction,
    point_mass_joint_acceleration,
    second_difference_weights,
    wald_threshold,
)
from models.estimation.forward_geometry import quantize_angles
from models.mechanisms.five_bar import FiveBar

ROBOT = FiveBar.paper_prototype()
VERTICAL = FiveBar.vertical_prototype()


@pytest.mark.parametrize("mode", [1, -1])
@pytest.mark.parametrize("x, q_dot, tau", [
    ((0.0, 0.15), (0.5, -0.3), (0.4, -0.2)),
    ((-0.03, 0.04), (-1.0, 0.2), (-0.3, 0.6)),
    ((0.02, 0.1), (0.0, 0.0), (0.1, 0.1)),
])
def test_end_effector_route_equals_the_joint_space_closed_form(x, q_dot, tau, mode):
    """Eq. (1) through the plant's forward dynamics and ``(Z + m KᵀK) q̈ = τ − f + m KᵀA⁻¹b``
    give the same q̈ and the same inverse mass on either branch."""
    q = ROBOT.inverse_geometry(x)
    prediction = branch_prediction(ROBOT, q, q_dot, tau, mode)
    np.testing.assert_allclose(prediction.acceleration,
                               point_mass_joint_acceleration(ROBOT, q, q_dot, tau, mode),
                               rtol=1e-9, atol=1e-9)
    k = -np.linalg.solve(*ROBOT.kinematic_matrices(prediction.position, q))
    mass = np.diag(ROBOT.proximal_inertias) + ROBOT.end_effector_mass * k.T @ k
    np.testing.assert_allclose(prediction.inverse_mass, np.linalg.inv(mass), rtol=1e-7)


@pytest.mark.parametrize("robot", [ROBOT, VERTICAL], ids=["paper", "vertical"])
def test_the_two_branches_predict_different_accelerations(robot):
    x_plus = (0.03, 0.06) if robot is ROBOT else (0.06, 0.10)
    q = robot.inverse_geometry(x_plus)
    plus = branch_prediction(robot, q, (0.0, 0.0), (0.6, -0.5), 1).acceleration
    minus = branch_prediction(robot, q, (0.0, 0.0), (0.6, -0.5), -1).acceleration
    assert np.linalg.norm(plus - minus) > 0.1 * np.linalg.norm(plus)


@pytest.mark.parametrize("span", [1, 2, 5, 10])
def test_second_difference_weights_are_exact_for_piecewise_constant_acceleration(span):
    rng = np.random.default_rng(span)
    accelerations = rng.normal(size=2 * span)
    period, q, v = 1e-3, [0.3], 0.7
    for a in accelerations:  # exact integration, constant acceleration per interval
        q.append(q[-1] + period * v + 0.5 * period**2 * a)
        v += period * a
    measured = q[-1] - 2.0 * q[span] + q[0]
    weights = second_difference_weights(span)
    assert weights.sum() == pytest.approx(span**2)
    assert measured == pytest.approx(period**2 * weights @ accelerations, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("alpha, expected", [(1e-4, math.log(0.9999 / 1e-4)),
                                             (0.01, math.log(0.99 / 0.01))])
def test_wald_threshold(alpha, expected):
    assert wald_threshold(alpha) == pytest.approx(expected)


@pytest.mark.parametrize("blocks, prior", [(1, 0.2), (4, 0.2), (7, 0.05)])
def test_marginal_likelihood_equals_the_joint_gaussian(blocks, prior):
    """Eq. (4) (information form, β integrated out) equals the log density of all blocks'
    residuals under their joint covariance ``R + G ρ² Gᵀ``."""
    rng = np.random.default_rng(blocks)
    evidence = _Evidence()
    residuals, variances, sensitivities = [], [], []
    for _ in range(blocks):
        r, var, g = rng.normal(size=2), rng.uniform(0.5, 2.0, 2), rng.normal(size=(2, 2))
        evidence.add(r, var, g)
        residuals.append(r), variances.append(var), sensitivities.append(g)
    r, g = np.concatenate(residuals), np.vstack(sensitivities)
    covariance = np.diag(np.concatenate(variances)) + prior**2 * g @ g.T
    _, logdet = np.linalg.slogdet(2.0 * np.pi * covariance)
    expected = -0.5 * (r @ np.linalg.solve(covariance, r) + logdet)
    assert evidence.log_likelihood(prior) == pytest.approx(expected, rel=1e-10)


# --------------------------------------------------------------------- synthetic motions
S = np.array([-0.048, 0.067])          # the paper's crossing point, on the locus
DIRECTION = np.array([0.0, -1.0])      # approach from above (mode +1), as in the paper
PERIOD = 1e-3


def _quintic(t, duration, start, end):
    """Rest-to-rest quintic from ``start`` to ``end``: (s, ṡ, s̈)."""
    u = np.clip(t / duration, 0.0, 1.0)
    d = end - start
    return (start + d * (10 * u**3 - 15 * u**4 + 6 * u**5),
            d * (30 * u**2 - 60 * u**3 + 30 * u**4) / duration,
            d * (60 * u - 180 * u**2 + 120 * u**3) / duration**2)


def _motion(approach, stall, departure_side, leave=0.25, distance=0.04):
    """An end-effector motion on the line through S: from ``S − distance·DIRECTION``
    (mode +1) to S at rest in ``approach`` s, ``stall`` s at rest on the locus, then to
    ``S + side·distance·DIRECTION`` in ``leave`` s (side +1: across, −1: back). Samples
    ``(t, q, q̇, τ, true mode)`` at 1 kHz with the torque of the true inverse dynamics."""
    total = approach + stall + leave
    samples = []
    for t in np.arange(0.0, total + 0.5 * PERIOD, PERIOD):
        if t <= approach:
            s, sd, sdd = _quintic(t, approach, -distance, 0.0)
        elif t <= approach + stall:
            s, sd, sdd = 0.0, 0.0, 0.0
        else:
            s, sd, sdd = _quintic(t - approach - stall, leave, 0.0, departure_side * distance)
        x, x_dot, x_ddot = S + s * DIRECTION, sd * DIRECTION, sdd * DIRECTION
        q, q_dot, _ = ROBOT.joint_motion(x, x_dot, x_ddot)
        try:
            tau = ROBOT.inverse_dynamics(x, x_dot, x_ddot)
        except ValueError:  # on the locus itself (gated out by the test anyway)
            tau = np.zeros(2)
        samples.append((t, np.array(q), np.array(q_dot), tau, ROBOT.assembly_mode(x)))
    return samples


def _measure(samples, counts):
    """Quantized angles and backward-difference velocities, as the encoder gives them."""
    measured, previous = [], None
    for _, q, q_dot, _, _ in samples:
        quantized = quantize_angles(q, counts)
        velocity = q_dot if previous is None or counts == 0 else (quantized - previous) / PERIOD
        measured.append((quantized, velocity))
        previous = quantized
    return measured


def _kinematic_guess(samples, measured):
    """The estimator's assembly mode (the kinematic prediction) at every sample, the
    block stepped by hand, its desired velocity that of the plan (crossing)."""
    estimator = FiveBarStateEstimator(robot=ROBOT, period=PERIOD, initial_assembly_mode=1,
                                      initial_end_effector_position=S - 0.04 * DIRECTION)
    context = estimator.CreateDefaultContext()
    plan = _motion(0.2, 0.0, 1)
    modes = []
    for k, ((t, *_), (q, q_dot)) in enumerate(zip(samples, measured, strict=True)):
        context.SetTime(t)
        estimator.GetInputPort("measured_joint_state").FixValue(context, np.r_[q, q_dot])
        planned = plan[min(k, len(plan) - 1)]
        x_d = ROBOT.forward_geometry(planned[1], planned[4])
        estimator.GetInputPort("desired_end_effector_state").FixValue(
            context, np.r_[x_d, 0.0, 0.0])
        if k == 0:
            estimator.ExecuteInitializationEvents(context)
        modes.append(int(estimator.GetOutputPort("assembly_mode").Eval(context)[0]))
        update = estimator.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(BasicVector(update.get_vector().CopyToVector()).value())
    return modes


def _validate(samples, measured, model, counts):
    """The test run on the samples; ``decisions`` lists the decisions taken since its last
    restart (the robot's last visit of the locus), as the block's verdict sees them."""
    test = CrossingModeTest(model=model, settings=ValidationSettings(
        period=PERIOD, counts_per_revolution=counts), initial_mode=1)
    decisions = []
    for (_, _, _, tau, _), (q, q_dot) in zip(samples, measured, strict=True):
        restarts = test.restarts
        test.update(q, q_dot, tau)
        if test.restarts != restarts:
            decisions = []
        if test.decision != 0:
            decisions.append(test.decision)
    test.decisions = decisions
    return test


CASES = {  # name: (approach [s], stall [s], side)
    "stall_then_back": (0.2, 0.12, -1),
    "stall_then_across": (0.2, 0.12, 1),
    "slow_approach_bounce": (0.4, 0.0, -1),
}


@pytest.mark.parametrize("counts", [0, 2**17])
@pytest.mark.parametrize("case", sorted(CASES))
def test_dynamic_cue_finds_the_true_mode(case, counts):
    """After a stall on the locus longer than the estimator's max_anchor_age (50 ms) or a
    bounce after a slow approach, the validator's decision is the plant's mode, with the
    controller's model 10 % wrong (the true mode only compared)."""
    samples = _motion(*CASES[case])
    measured = _measure(samples, counts)
    model = ROBOT.with_model_scale(inertia=(1.1, 0.9), mass=0.9, friction=1.2)
    test = _validate(samples, measured, model, counts)
    # The verdict is the first decision after the last visit of the locus; no later one
    # may contradict it.
    assert test.decisions and set(test.decisions) == {samples[-1][4]}


@pytest.mark.parametrize("case", ["stall_then_across", "slow_approach_bounce"])
def test_the_kinematic_prediction_alone_picks_the_wrong_branch(case):
    """The construction is meaningful: the estimator (prediction from its last
    unambiguous anchor, the plan's velocity) ends in the wrong mode, the validator not."""
    samples = _motion(*CASES[case])
    measured = _measure(samples, 2**17)
    guess = _kinematic_guess(samples, measured)
    assert guess[-1] != samples[-1][4]
    assert set(_validate(samples, measured, ROBOT, 2**17).decisions) == {samples[-1][4]}
