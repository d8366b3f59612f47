"""The two-branch crossing test: its model against a second route, its statistic, its
marginal likelihood, its SPRT, and the cases where the kinematic guess is wrong."""

import math
from dataclasses import replace

import numpy as np
import pytest
from pydrake.systems.framework import BasicVector

from blocks.state_estimator import FiveBarStateEstimator
from models.estimation.crossing_validation import (
    RECKONING_HORIZON,
    CrossingModeTest,
    ValidationSettings,
    _Evidence,
    branch_prediction,
    locus_margin,
    locus_reachable,
    point_mass_joint_acceleration,
    reckoning_models,
    reckoning_start,
    reckoning_step,
    second_difference_weights,
    wald_threshold,
)
from models.estimation.forward_geometry import (
    branch_separation_at_margin,
    calibration_position_error,
    locus_margin_tolerance,
    quantize_angles,
)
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


# ------------------------------------------------------------- the reckoned cue (eq. 5b)
# A held-torque sequence that carries the end-effector from 10 mm above the locus, at
# 0.3 m/s towards it, through it (mode +1 to −1) and 8 mm beyond.
RECKONING_START = (S - 0.01 * DIRECTION, 0.3 * DIRECTION)
RECKONING_TORQUES = [np.array([0.05 * math.sin(2 * math.pi * k / 40),
                               -0.04 * math.cos(2 * math.pi * k / 40)]) for k in range(60)]


def _held_torque_path(robot, start, torques, period=PERIOD):
    """End-effector states ``[x, ẋ]`` at every period under ``torques`` held over each one
    (``robot``'s forward dynamics, DOP853 at rtol 1e-12): the plant's route."""
    from scipy.integrate import solve_ivp
    states = [np.concatenate(start)]
    for tau in torques:
        solution = solve_ivp(lambda t, s, tau=tau: np.concatenate(
            [s[2:], robot.forward_dynamics(s[:2], s[2:], tau)]), (0.0, period), states[-1],
            method="DOP853", rtol=1e-12, atol=1e-14)
        states.append(solution.y[:, -1])
    return np.array(states)


def _reckon(model, start, torques, settings):
    """The reckoned states ``(x̂, ẋ̂, e_x, e_v)`` from an exact entry, ``None`` after a stop."""
    state, states, secants = (*start, 0.0, 0.0), [], reckoning_models(model)
    for tau in torques:
        state = None if state is None else reckoning_step(model, state, tau,
                                                          settings=settings, secants=secants)
        states.append(state)
    return states


def test_reckoning_through_the_locus_is_the_plants_motion():
    """With the exact model, RK4 at 1 ms through the locus (the path changes mode) follows
    the adaptive solver of the same dynamics to 1e-8 m; its error bound grows, but stays
    below the branches' separation at the end."""
    truth = _held_torque_path(ROBOT, RECKONING_START, RECKONING_TORQUES)
    modes = [ROBOT.assembly_mode(s[:2]) for s in truth]
    assert modes[0] == 1 and modes[-1] == -1
    states = _reckon(ROBOT, RECKONING_START, RECKONING_TORQUES, ValidationSettings())
    np.testing.assert_allclose([s[0] for s in states], truth[1:, :2], rtol=0, atol=1e-8)
    np.testing.assert_allclose([s[1] for s in states], truth[1:, 2:], rtol=0, atol=1e-6)
    errors = [s[2] for s in states]
    assert np.all(np.diff(errors) > 0.0)
    x_plus, x_minus, _ = ROBOT.forward_geometry_branches(ROBOT.inverse_geometry(truth[-1, :2]))
    assert errors[-1] < 0.5 * np.linalg.norm(x_plus - x_minus)


def _plant_off_by(signs, settings):
    """The robot with each of ``Z_1``, ``Z_2``, ``m`` off by ``ρ_M`` and its friction by
    ``ρ_f`` (relative to the model, the prior's deviations), signs ``(±1 | 0, ...)``."""
    return ROBOT.with_model_scale(
        inertia=(1.0 + settings.inertia_error * signs[0],
                 1.0 + settings.inertia_error * signs[1]),
        mass=1.0 + settings.inertia_error * signs[2],
        friction=1.0 + settings.friction_error * signs[3])


ONE_DEVIATION = [tuple(sign if i == j else 0 for i in range(4)) for j in range(4)
                 for sign in (1, -1)]
CORNERS = [(1, 1, 1, 1), (1, -1, 1, -1), (-1, 1, -1, 1), (-1, -1, -1, -1), (1, 1, -1, -1),
           (-1, -1, 1, 1), (1, 1, 1, -1), (-1, -1, -1, 1)]


@pytest.mark.parametrize("signs", ONE_DEVIATION + CORNERS)
def test_reckoning_error_scale_covers_the_plants_deviation(signs):
    """``e_x`` is the error's scale for the prior's deviations (the parameters' effects
    combined as independent 1σ errors): with the plant off the model by one deviation
    the reckoned end-effector stays within ``e_x`` of the plant's; at a corner of the
    prior's box (all four at once, a 2σ event) within ``2 e_x``."""
    settings = ValidationSettings()
    truth = _held_torque_path(_plant_off_by(signs, settings), RECKONING_START,
                              RECKONING_TORQUES)
    states = _reckon(ROBOT, RECKONING_START, RECKONING_TORQUES, settings)
    assert all(s is not None for s in states)
    scale = 1.0 if sum(map(abs, signs)) == 1 else 2.0
    errors = [np.linalg.norm(s[0] - x) for s, x in zip(states, truth[1:, :2], strict=True)]
    assert all(e <= scale * s[2] for e, s in zip(errors, states, strict=True))
    assert max(errors) > 1e-5  # the plant is off


def test_reckoning_stops_where_its_bound_passes_the_horizon():
    """Under a torque far beyond the robot's (150 N·m held) the bound grows with the
    acceleration and with its own feedback through ``∂ẍ/∂x``, ``∂ẍ/∂ẋ``; the reckoning
    stops at the first period where it would pass ``RECKONING_HORIZON``, and stays
    stopped: the cue falls silent instead of pointing anywhere."""
    settings = ValidationSettings()
    states = _reckon(ROBOT, RECKONING_START, [np.array([150.0, -150.0])] * 40, settings)
    ran = [s for s in states if s is not None]
    assert 5 < len(ran) < 40 and all(s is None for s in states[len(ran):])
    assert ran[-1][2] <= RECKONING_HORIZON
    last = reckoning_step(ROBOT, (*ran[-1][:2], 0.0, 0.0), np.array([150.0, -150.0]),
                          settings=settings, secants=reckoning_models(ROBOT))
    assert last is not None  # the stop is the bound's, not the dynamics'


def test_reckoning_entry_errors_come_from_the_encoder_step():
    """``e_x`` at the entry is the angle noise through ``∂x/∂q`` (it grows near the locus,
    where ``∂x/∂q`` does), ``e_v`` that over the baseline plus the mean-velocity bias."""
    settings = ValidationSettings(counts_per_revolution=2**17)
    x, v = RECKONING_START
    tau = RECKONING_TORQUES[0]
    entries = []
    for offset in (0.03, 0.01):
        point = S - offset * DIRECTION
        q = ROBOT.inverse_geometry(point)
        entries.append(reckoning_start(ROBOT, point, v, q, tau, baseline=0.005,
                                       settings=settings))
    far, near = entries
    assert near[2] > far[2] > 0.0
    step = 2.0 * math.pi / 2**17 / math.sqrt(12.0)
    q = ROBOT.inverse_geometry(S - 0.01 * DIRECTION)
    jacobian = np.column_stack([ROBOT.end_effector_velocity(S - 0.01 * DIRECTION, q, unit)
                                for unit in np.eye(2)])
    assert near[2] == pytest.approx(step * np.linalg.norm(jacobian), rel=1e-12)
    bias = 0.5 * 0.005 * np.linalg.norm(ROBOT.forward_dynamics(S - 0.01 * DIRECTION, v, tau))
    assert near[3] == pytest.approx(math.sqrt(2.0) * near[2] / 0.005 + bias, rel=1e-12)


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


@pytest.mark.parametrize("robot", [ROBOT, VERTICAL], ids=["paper", "vertical"])
def test_locus_margin_is_the_branches_separation_in_closed_form(robot):
    """δ = l2_1 + l2_2 − d from the elbows, against the forward geometry's two branches:
    for equal distal links ``|x₊ − x₋| = 2h``, ``h² = l2² − (d/2)²``; δ vanishes on the
    Type 2 locus and is positive elsewhere in the workspace."""
    l2 = robot.distal_lengths[0]
    assert robot.distal_lengths[1] == l2
    points = [(0.03, 0.06), (-0.02, 0.12), (0.0, 0.15)] if robot is ROBOT else [
        (0.06, 0.10), (0.0, 0.25), (0.1, 0.2)]
    for x in points:
        q = robot.inverse_geometry(x)
        x_plus, x_minus, _ = robot.forward_geometry_branches(q)
        h = 0.5 * np.linalg.norm(x_plus - x_minus)
        assert locus_margin(robot, q) == pytest.approx(2 * l2 - 2 * math.sqrt(l2**2 - h**2),
                                                       abs=1e-12)
        assert locus_margin(robot, q) > 0.0
    locus = np.concatenate([np.asarray(p) for p in robot.type2_locus(400)])
    on_locus = [robot.inverse_geometry(x) for x in locus[::20] if robot.is_reachable(x)]
    margins = locus_margin(robot, np.array(on_locus))
    assert len(on_locus) > 5 and np.abs(margins).max() < 1e-6


def _worst_margin(q, q_dot, bound, horizon, rng, paths=200, period=1e-3):
    """The smallest δ met by random joint motions from ``(q, q̇)`` with piecewise constant
    accelerations ``|q̈_i| ≤ bound[i]`` (bang-bang and uniform draws), exact integration."""
    steps = int(round(horizon / period))
    worst = np.inf
    for k in range(paths):
        if k == 0:
            accelerations = np.zeros((steps, 2))
        elif k < 5:  # constant full acceleration, the four corners
            accelerations = np.tile([(-1) ** k * bound[0], (-1) ** (k // 2) * bound[1]],
                                    (steps, 1))
        else:
            accelerations = rng.uniform(-1.0, 1.0, (steps, 2)) * bound
            if k % 2:
                accelerations = np.sign(accelerations) * bound
        # Exact positions at four instants per interval: q + v t + Σ of the intervals'
        # constant accelerations' contributions.
        velocities = np.vstack([q_dot, q_dot + np.cumsum(accelerations, axis=0) * period])
        positions = np.vstack([q, q + np.cumsum(velocities[:-1] * period
                                                + 0.5 * accelerations * period**2, axis=0)])
        for sub in (0.25, 0.5, 0.75, 1.0):
            dt = sub * period
            inside = positions[:-1] + velocities[:-1] * dt + 0.5 * accelerations * dt**2
            worst = min(worst, float(locus_margin(ROBOT, inside).min()))
    return worst


@pytest.mark.parametrize("seed", range(4))
def test_locus_reachable_is_a_sound_bound(seed):
    """When eq. (8) says the joints cannot reach the locus within the horizon, no joint
    motion within the acceleration bound does (random bang-bang and uniform motions,
    integrated exactly); when a constant-velocity motion reaches it, eq. (8) says it can."""
    rng = np.random.default_rng(seed)
    bound = np.array([300.0, 130.0])
    checked = 0
    while checked < 3:
        x = rng.uniform([-0.06, 0.03], [0.06, 0.15])
        if not ROBOT.is_reachable(x):
            continue
        q, q_dot = ROBOT.inverse_geometry(x), rng.uniform(-4.0, 4.0, 2)
        horizon = rng.uniform(0.01, 0.05)
        if locus_reachable(ROBOT, q, q_dot, horizon, bound, period=1e-3):
            continue
        assert _worst_margin(q, q_dot, bound, horizon, rng) > 0.0
        checked += 1
    # Constant velocity onto the locus: reachable at the time it gets there, not before
    # with a bound too small to matter.
    on_locus = ROBOT.inverse_geometry(S)
    velocity = np.array([2.0, -1.0])
    start = on_locus - 0.03 * velocity
    assert locus_margin(ROBOT, start) > 0.0
    assert locus_reachable(ROBOT, start, velocity, 0.031, 1e-6, period=1e-3)
    assert not locus_reachable(ROBOT, start, velocity, 0.005, 1e-6, period=1e-3)


def _run_validator(samples, window, planned_mode, bound, counts=2**17):
    """The block stepped by hand on exact samples (quantized, no delay): the verdict, the
    window it refers to and the time at every tick."""
    from blocks.crossing_validator import CrossingValidator

    validator = CrossingValidator(model=ROBOT, windows=[window], planned_modes=[planned_mode],
                                  counts_per_revolution=counts, acceleration_bound=bound)
    context = validator.CreateDefaultContext()
    ticks = []
    for (t, _, _, tau, mode), (q, q_dot) in zip(samples, _measure(samples, counts),
                                                 strict=True):
        context.SetTime(t)
        validator.get_input_port(0).FixValue(context, np.r_[q, q_dot])
        validator.get_input_port(1).FixValue(context, tau)
        validator._update(context, context.get_mutable_state())
        out = [validator.GetOutputPort(n).Eval(context)[0]
               for n in ("crossing_validated", "verdict_window")]
        ticks.append((t, *out, mode))
    return validator.verdicts(context), np.array(ticks)


def test_early_failure_fires_once_the_locus_is_out_of_reach_and_never_on_a_crossing():
    """A bounce (back from S after a slow approach) in a window planned to cross: with an
    acceleration bound the failure is declared before the window's end, at a tick where
    the joints can no longer reach the locus in it (eq. 8 re-evaluated on the sample the
    test saw) and they indeed never do; without a bound, at the window's end (today's
    verdict). A crossing late in its window (stall on the locus, then across) is never
    declared early, although the test has the pre-crossing mode decided on the approach."""
    bounce = _motion(0.4, 0.0, -1)
    # The bound holds for the motion: 1.2 times its peak joint acceleration.
    velocities = np.array([s[2] for s in bounce])
    bound = tuple(1.2 * np.abs(np.diff(velocities, axis=0) / PERIOD).max(axis=0))
    window = (0.3, 0.64)
    verdicts, ticks = _run_validator(bounce, window, -1, bound)
    mode, when, _, early = verdicts[0]
    assert mode == 1 and early and window[0] < when < window[1] - 0.01
    first = int(np.argmax(ticks[:, 1] != 0))
    assert ticks[first, 0] == pytest.approx(when) and ticks[first, 1:3].tolist() == [-1, 0]
    # The sample the test saw at that tick (one period earlier) is out of reach by eq. (8),
    # and the true joints stay off the locus for the rest of the window.
    index = int(round(when / PERIOD)) - 1
    q, q_dot = _measure(bounce, 2**17)[index]
    assert not locus_reachable(ROBOT, q, q_dot, window[1] - bounce[index][0], bound,
                               period=PERIOD, angle_error=2 * math.pi / 2**17)
    later = np.array([s[1] for s in bounce if when <= s[0] <= window[1]])
    assert locus_margin(ROBOT, later).min() > 0.0
    late, _ = _run_validator(bounce, window, -1, None)
    assert late[0][0] == 1 and not late[0][3] and late[0][1] >= window[1] - 1e-9

    across = _motion(0.2, 0.12, 1)
    verdicts, ticks = _run_validator(across, (0.05, 0.5), -1, bound)
    assert not verdicts[0][3] and verdicts[0][0] == -1
    assert np.all(ticks[ticks[:, 0] < 0.5, 1] == 0)


def _perturbed(robot, rng, geometry):
    """``robot`` with each base-joint coordinate and link length moved within ±geometry."""
    def moved(values):
        return tuple(float(v) + rng.uniform(-geometry, geometry) for v in values)

    return replace(robot, base_joints=tuple(moved(a) for a in robot.base_joints),
                   proximal_lengths=moved(robot.proximal_lengths),
                   distal_lengths=moved(robot.distal_lengths))


@pytest.mark.parametrize("geometry, offset", [(2e-4, 0.0), (0.0, math.radians(0.05)),
                                              (2e-4, math.radians(0.05)), (1e-3, 2e-3)])
def test_locus_margin_tolerance_bounds_every_calibration_error_in_its_box(geometry, offset):
    """(G): for robots drawn in the box and encoder zeros within ±offset, the true margin at
    the true angles never differs from the model's at the measured ones by more than the
    bound, at points of the workspace and on the model's locus (oracle: sampling); the
    bound is not loose by more than a few times the worst draw."""
    rng = np.random.default_rng(7)
    tolerance = locus_margin_tolerance(ROBOT, geometry=geometry, encoder_offset=offset)
    locus = np.concatenate([np.asarray(p) for p in ROBOT.type2_locus(200)])[::10]
    points = [(0.03, 0.06), (-0.02, 0.12), (0.0, 0.15)] + [
        tuple(x) for x in locus if ROBOT.is_reachable(x)]
    measured = np.array([ROBOT.inverse_geometry(x) for x in points])
    worst = 0.0
    for _ in range(200):
        true_robot = _perturbed(ROBOT, rng, geometry)
        true_angles = measured - rng.uniform(-offset, offset, size=2)
        change = np.abs(locus_margin(true_robot, true_angles) - locus_margin(ROBOT, measured))
        worst = max(worst, float(change.max()))
    assert worst <= tolerance
    assert worst > tolerance / 4.0


@pytest.mark.parametrize("x", [(0.0, 0.15), (-0.03, 0.04), (-0.048, 0.075)])
def test_calibration_position_error_bounds_the_forward_geometry_in_its_box(x):
    """The reckoned cue's calibration term: for robots drawn in the box (±0.2 mm) and
    encoder zeros within ±0.05°, the true robot's forward geometry at the true angles stays
    within the bound of the model's point at the measured ones (oracle: sampling, on the
    same branch), and the bound is not loose by more than a few times the worst draw;
    without bounds it is 0, and it grows towards the locus, where ``A`` loses rank."""
    geometry, offset = 2e-4, math.radians(0.05)
    rng = np.random.default_rng(11)
    q = ROBOT.inverse_geometry(x)
    mode = ROBOT.assembly_mode(np.asarray(x))
    bound = calibration_position_error(ROBOT, np.asarray(x), q, geometry=geometry,
                                       encoder_offset=offset)
    worst = 0.0
    for _ in range(300):
        true_robot = _perturbed(ROBOT, rng, geometry)
        true_angles = np.asarray(q) - rng.uniform(-offset, offset, size=2)
        worst = max(worst, float(np.linalg.norm(
            true_robot.forward_geometry(true_angles, mode) - np.asarray(x))))
    assert worst <= bound
    assert worst > bound / 4.0
    assert calibration_position_error(ROBOT, np.asarray(x), q, geometry=0.0,
                                      encoder_offset=0.0) == 0.0
    near = S - 0.002 * DIRECTION
    assert calibration_position_error(ROBOT, near, ROBOT.inverse_geometry(near),
                                      geometry=geometry, encoder_offset=offset) > 5.0 * bound


def test_locus_margin_tolerance_of_the_distal_lengths_is_exact():
    """Lengthening both distal links by g changes the aligned side's margin by exactly 2g
    (the part ``2g`` of (G)), and nothing is tolerated without an error."""
    g = 2e-4
    q = ROBOT.inverse_geometry((0.0, 0.12))
    longer = replace(ROBOT, distal_lengths=tuple(v + g for v in ROBOT.distal_lengths))
    assert locus_margin(longer, q) - locus_margin(ROBOT, q) == pytest.approx(2 * g, abs=1e-15)
    assert locus_margin_tolerance(ROBOT, geometry=0.0, encoder_offset=0.0) == 0.0
    with pytest.raises(ValueError, match="must be ≥ 0"):
        locus_margin_tolerance(ROBOT, geometry=-1e-4, encoder_offset=0.0)


@pytest.mark.parametrize("x", [(0.03, 0.06), (-0.02, 0.12), (0.0, 0.15), (0.04, 0.1)])
def test_branch_separation_at_margin_is_the_forward_geometrys(x):
    """Two routes: the separation of the two forward-geometry solutions at joints whose
    margin is δ, and the triangle of sides l2₁, l2₂, l2₁ + l2₂ − δ; 0 on the locus."""
    q = ROBOT.inverse_geometry(x)
    x_plus, x_minus, _ = ROBOT.forward_geometry_branches(q)
    assert branch_separation_at_margin(ROBOT, locus_margin(ROBOT, q)) == pytest.approx(
        float(np.linalg.norm(x_plus - x_minus)), abs=1e-12)
    assert branch_separation_at_margin(ROBOT, 0.0) == 0.0


def test_a_margin_within_the_calibration_tolerance_may_be_the_robots_locus():
    """Eq. (8) with a tolerance: joints at rest 1 mm of margin away cannot reach the
    model's locus, but may be on the robot's when the model's margin is uncertain by more;
    a negative tolerance is refused."""
    q = ROBOT.inverse_geometry((0.0, 0.12))
    margin = locus_margin(ROBOT, q)
    assert margin > 1e-3
    kwargs = dict(horizon=0.01, acceleration_bound=1.0, period=1e-3)
    assert not locus_reachable(ROBOT, q, np.zeros(2), **kwargs)
    assert not locus_reachable(ROBOT, q, np.zeros(2), margin_tolerance=0.5 * margin, **kwargs)
    assert locus_reachable(ROBOT, q, np.zeros(2), margin_tolerance=1.01 * margin, **kwargs)
    with pytest.raises(ValueError, match="locus_tolerance must be ≥ 0 m"):
        ValidationSettings(locus_tolerance=-1e-4)
