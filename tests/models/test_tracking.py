"""robust_tracking (models/control/tracking.py): the share projection equals the classical
law where σ = σ_s = 1, is finite and exact on the locus, continuous through it and bounded
where the unprojected law is not; the model correction is the classical law of the
corrected model; the adaptation stays in its box and holds near the locus; the delay
prediction is the law at the predicted state; AutoDiffXd goes through."""

import math
from dataclasses import replace

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from models.control.computed_torque import ControlLaw, JointGains, five_bar_torque
from models.control.tracking import (
    CORRECTION_NAMES,
    ModelUncertainty,
    TrackingControlLaw,
    tracking_lags,
)
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory

ROBOTS = {
    "paper": FiveBar.paper_prototype(),
    "asymmetric": FiveBar(base_joints=((-0.05, 0.01), (0.07, 0.0)),
                          proximal_lengths=(0.1, 0.08), distal_lengths=(0.09, 0.1),
                          working_mode=(1, -1), proximal_inertias=(0.02, 0.01),
                          end_effector_mass=0.3),
    "other_mode": FiveBar(working_mode=(-1, 1)),
    "vertical": FiveBar.vertical_prototype(),
}


@pytest.fixture(scope="module")
def paper_plan():
    return paper_trajectory(FiveBar.paper_prototype())


def _states(robot, count, seed, *, min_inverse_condition):
    """Random loop-consistent states with ``1/κ(A)`` above ``min_inverse_condition``."""
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < count:
        x = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.02, 0.3)])
        if not robot.is_reachable(x):
            continue
        q = robot.inverse_geometry(x)
        if robot.type1_proximity(x, q) < 0.2:
            continue
        if robot.type2_measures(x, q).inverse_condition < min_inverse_condition:
            continue
        x_dot = rng.normal(0, 0.3, 2)
        q_dot = robot.joint_velocity(x, q, x_dot)
        states.append(dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=rng.normal(0, 5.0, 2),
                           q_dot_d=q_dot + rng.normal(0, 0.1, 2)))
    return states


@pytest.mark.parametrize("epsilon", [0.05, 0.1, 0.2])
@pytest.mark.parametrize("name", ROBOTS)
def test_share_projection_equals_classical_where_sigma_is_one(name, epsilon):
    robot = ROBOTS[name]
    for state in _states(robot, 8, 13, min_inverse_condition=2.0 * epsilon + 1e-3):
        share = five_bar_torque(robot, kind="robust_tracking", epsilon=epsilon,
                                epsilon_s=epsilon, **state)
        classical = five_bar_torque(robot, kind="classical", **state)
        assert share.sigma == 1.0 and share.sigma_s == 1.0
        np.testing.assert_allclose(share.torque, classical.torque, rtol=1e-12, atol=1e-12)
        robust = five_bar_torque(robot, kind="robust", epsilon=epsilon, epsilon_s=epsilon,
                                 **state)
        np.testing.assert_allclose(share.torque, robust.torque, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("correction", [(0.1, -0.05, 0.08, -0.15, 0.2),
                                        (-0.09, 0.11, -0.1, 0.25, -0.2)])
@pytest.mark.parametrize("name", ["paper", "asymmetric"])
def test_corrected_law_is_the_classical_law_of_the_corrected_model(name, correction):
    """Oracle: where σ = 1 the torque is linear in Z, m and f, so ``τ_S + Σ δ_k Y_k`` is
    the classical law of the model whose parameters are scaled by ``1 + δ``."""
    robot = ROBOTS[name]
    d = correction
    corrected = replace(robot, **{
                           "proximal_inertias": (robot.proximal_inertias[0] * (1 + d[0]),
                                                 robot.proximal_inertias[1] * (1 + d[1])),
                           "end_effector_mass": robot.end_effector_mass * (1 + d[2]),
                           "coulomb_friction": (robot.coulomb_friction[0] * (1 + d[3]),
                                                robot.coulomb_friction[1] * (1 + d[4])),
                           "friction_offsets": (robot.friction_offsets[0] * (1 + d[3]),
                                                robot.friction_offsets[1] * (1 + d[4]))})
    law = TrackingControlLaw(model=robot, uncertainty=ModelUncertainty(0.5, 0.5, 0.5))
    classical = ControlLaw(model=corrected, kind="classical")
    rng = np.random.default_rng(3)
    for state in _states(robot, 6, 5, min_inverse_condition=0.25):
        q_d = state["q"] + rng.normal(0, 0.01, 2)
        args = dict(x=state["x"], x_dot=state["x_dot"], q=state["q"], q_dot=state["q_dot"],
                    q_d=q_d, q_dot_d=state["q_dot_d"], q_ddot_d=state["u"])
        ours = law.torque(**args, correction=d)
        theirs = classical.torque(**args)
        np.testing.assert_allclose(ours.torque, theirs.torque, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("speed", [(0.0, -0.374), (0.1, 0.2), (0.0, 0.0)])
@pytest.mark.parametrize("magnitude", [2.05, -1.0, 0.0])
def test_share_law_is_finite_and_exact_on_the_locus(paper_plan, speed, magnitude):
    """At an exact singular configuration, with a criterion-respecting motion, the share
    law is finite, solves ``J_T2ᵀ τ = w_T2`` and moves the plant with that ``ẍ``."""
    robot = paper_plan.robot
    s = paper_plan.project_on_locus((-0.048, 0.067))
    q = robot.inverse_geometry(s)
    measures = robot.type2_measures(s, q)
    assert measures.inverse_condition < 1e-12
    x_dot = np.asarray(speed, float)
    x_ddot = magnitude * measures.admissible_direction
    q_dot = robot.joint_velocity(s, q, x_dot)
    u = robot.joint_acceleration(s, q, x_dot, q_dot, x_ddot)
    out = five_bar_torque(robot, kind="robust_tracking", x=s, x_dot=x_dot, q=q, q_dot=q_dot,
                          u=u, q_dot_d=q_dot)
    assert out.sigma == 0.0 and out.sigma_s == 0.0 and np.all(np.isfinite(out.torque))
    A, B = robot.kinematic_matrices(s, q)
    J_T2 = np.linalg.solve(B, A)
    tau_a = np.asarray(robot.proximal_inertias) * u + robot.friction_torque(q_dot)
    wrench = J_T2.T @ tau_a - robot.end_effector_mass * x_ddot
    np.testing.assert_allclose(J_T2.T @ out.torque, wrench, rtol=1e-9,
                               atol=1e-9 * np.abs(wrench).max())
    np.testing.assert_allclose(robot.forward_dynamics(s, x_dot, out.torque), x_ddot,
                               atol=1e-8 * max(1.0, abs(magnitude)))
    # Oracle (numpy SVD): τ = τ_a − B A v1v1ᵀ/e1² w_x; the paper's law also drops the
    # actuator side along u2: τ_paper = τ − B u2 u2ᵀ B⁻¹ τ_a.
    U, singular, Vt = np.linalg.svd(A)
    v1, u2 = Vt[0], U[:, 1]
    w_x = robot.end_effector_mass * x_ddot
    expected = tau_a - B @ A @ np.outer(v1, v1) @ w_x / singular[0] ** 2
    np.testing.assert_allclose(out.torque, expected, rtol=1e-9, atol=1e-12)
    paper = five_bar_torque(robot, kind="robust", x=s, x_dot=x_dot, q=q, q_dot=q_dot, u=u,
                            q_dot_d=q_dot)
    kept = B @ u2 * (u2 @ np.linalg.solve(B, tau_a))
    np.testing.assert_allclose(paper.torque, out.torque - kept, rtol=1e-9, atol=1e-12)


def _torques_across(plan, t_center, half_width, count):
    times = np.union1d(np.linspace(t_center - half_width, t_center + half_width, count),
                       [t_center])
    robot = plan.robot
    torques = []
    for t in times:
        x, x_dot, _ = plan.cartesian(t)
        q, q_dot, q_ddot = plan.joint(t)
        torques.append(five_bar_torque(robot, kind="robust_tracking", x=x, x_dot=x_dot, q=q,
                                       q_dot=q_dot, u=q_ddot, q_dot_d=q_dot).torque)
    return times, np.array(torques)


@pytest.mark.parametrize("crossing", [0, 1])
def test_share_law_is_continuous_through_the_paper_crossings(paper_plan, crossing):
    t_c = paper_plan.crossing_times[crossing]
    coarse_t, coarse = _torques_across(paper_plan, t_c, 0.06, 401)
    fine_t, fine = _torques_across(paper_plan, t_c, 0.06, 1601)
    lipschitz = np.abs(np.diff(coarse, axis=0)).max() / np.diff(coarse_t).max()
    jump_fine = np.abs(np.diff(fine, axis=0)).max()
    assert jump_fine <= 1.5 * lipschitz * np.diff(fine_t).max()
    _, near = _torques_across(paper_plan, t_c, 1e-9, 3)
    assert np.abs(np.diff(near, axis=0)).max() < 10 * lipschitz * 1e-9 + 1e-12
    assert np.abs(coarse).max() < 2.5


@pytest.mark.parametrize("perturbation", [(0.5, 0.0), (0.0, -0.5), (1.0, 1.0), (-2.0, 0.3)])
def test_share_law_is_bounded_where_the_unprojected_law_is_not(paper_plan, perturbation):
    """Across the locus with an inconsistent command (a model error's): the share law
    stays bounded; without projection and blend (``ε = ε_s → 0``: the kernel component
    divided wherever ``e2 ≠ 0``) the same law diverges as ``1/e2²``."""
    robot = paper_plan.robot
    s = paper_plan.project_on_locus((-0.048, 0.067))
    gradient = np.array([(robot.det_A(s + e) - robot.det_A(s - e)) / 2e-7
                         for e in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
    normal = gradient / np.linalg.norm(gradient)
    direction = robot.type2_measures(s, robot.inverse_geometry(s)).admissible_direction
    x_dot, x_ddot = np.array([0.0, -0.374]), 2.05 * direction
    offsets = [1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, -1e-6, -1e-5, -1e-4, -1e-3, -1e-2]
    share, unprojected = {}, {}
    for offset in offsets:
        x = s + offset * normal
        q = robot.inverse_geometry(x)
        q_dot = robot.joint_velocity(x, q, x_dot)
        u = robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot) + np.asarray(perturbation)
        state = dict(x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=u, q_dot_d=q_dot)
        share[offset] = np.abs(five_bar_torque(robot, kind="robust_tracking",
                                               **state).torque).max()
        unprojected[offset] = np.abs(five_bar_torque(robot, kind="robust_tracking",
                                                     epsilon=1e-12, epsilon_s=1e-12,
                                                     **state).torque).max()
    far = max(share[1e-2], share[-1e-2])
    assert max(share.values()) <= 1.5 * far
    for offset in offsets:
        if abs(offset) <= 1e-4:
            assert unprojected[offset] >= 100.0 * share[offset]
    assert unprojected[1e-6] >= 1e4 * unprojected[1e-2]


def _args(plan, t, error=0.01):
    x, x_dot, _, q, q_dot, q_ddot = plan.references(t)
    return dict(x=x, x_dot=x_dot, q=q - error, q_dot=q_dot, q_d=q, q_dot_d=q_dot,
                q_ddot_d=q_ddot)


def test_adaptation_moves_toward_less_error_stays_boxed_and_holds_near_the_locus(paper_plan):
    law = TrackingControlLaw(model=paper_plan.robot, adaptation_gain=1e4)
    bounds = law.uncertainty.correction_bounds()
    correction = (0.0,) * len(CORRECTION_NAMES)
    for _ in range(200):  # robot lagging its plan (e > 0): more friction, more inertia
        _, correction = law.step(**_args(paper_plan, 0.2), correction=correction, period=1e-3)
    assert all(abs(c) <= b + 1e-15 for c, b in zip(correction, bounds, strict=True))
    assert correction[3] == pytest.approx(bounds[3]) and correction[4] > 0.0
    t_s = paper_plan.crossing_times[0]
    result, held = law.step(**_args(paper_plan, t_s), correction=correction, period=1e-3)
    assert result.sigma_s < 1.0 and held == tuple(correction)
    _, unchanged = law.step(**_args(paper_plan, 0.2), correction=correction, period=0.0)
    assert unchanged == tuple(correction)


@pytest.mark.parametrize("lags", [(1e-3, 1.5e-3), (2e-3, 2e-3)])
def test_delay_prediction_is_the_law_at_the_predicted_state(paper_plan, lags):
    hq, hv = lags
    predicting = TrackingControlLaw(model=paper_plan.robot, position_lag=hq, velocity_lag=hv)
    plain = TrackingControlLaw(model=paper_plan.robot)
    args = _args(paper_plan, 0.2)
    q, q_dot, a = np.asarray(args["q"]), np.asarray(args["q_dot"]), args["q_ddot_d"]
    predicted = dict(args, q=q + hq * q_dot + 0.5 * hq * hq * a, q_dot=q_dot + hv * a)
    np.testing.assert_allclose(predicting.torque(**args).torque,
                               plain.torque(**predicted).torque, rtol=1e-12, atol=1e-12)
    assert tracking_lags(period=1e-3, delay_samples=1, quantized=True) == (1e-3, 1.5e-3)
    assert tracking_lags(period=1e-3, delay_samples=0, quantized=False) == (0.0, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(kind="robust"), "robust_tracking"),
    (dict(adaptation_gain=-1.0), "adaptation_gain"),
    (dict(error_filter=60.0), "error_filter"),
    (dict(uncertainty=ModelUncertainty(inertia=0.1, mass=0.1, friction=0.2),
          error_filter=0.0), "error_filter"),
])
def test_tracking_law_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TrackingControlLaw(model=FiveBar.paper_prototype(), **kwargs)
    with pytest.raises(ValueError, match="uncertainty"):
        ModelUncertainty(inertia=1.0)


def test_tracking_law_goes_through_autodiff(paper_plan):
    """Scalar-generic: AutoDiffXd in, its value equals the float law's, and the
    derivative with respect to q matches a central difference."""
    law = TrackingControlLaw(model=paper_plan.robot, position_lag=1e-3, velocity_lag=1.5e-3)
    args = _args(paper_plan, 0.25)
    correction = (0.05, -0.05, 0.02, -0.1, 0.1)
    float_result, float_next = law.step(**args, correction=correction, period=1e-3)
    q0 = AutoDiffXd(args["q"][0], np.array([1.0]))
    ad_args = dict(args, q=[q0, AutoDiffXd(args["q"][1], np.zeros(1))])
    ad_result, ad_next = law.step(**ad_args, correction=correction, period=1e-3)
    values = np.array([v.value() for v in ad_result.torque])
    np.testing.assert_allclose(values, float_result.torque, rtol=1e-12)
    np.testing.assert_allclose([v.value() for v in ad_next], float_next, rtol=1e-12)
    step = 1e-6

    def torque_at(offset):
        return law.step(**dict(args, q=[args["q"][0] + offset, args["q"][1]]),
                        correction=correction, period=1e-3)[0].torque

    numeric = (torque_at(step) - torque_at(-step)) / (2 * step)
    derivative = np.array([v.derivatives()[0] for v in ad_result.torque])
    np.testing.assert_allclose(derivative, numeric, rtol=1e-5, atol=1e-6)
    assert math.isfinite(float(ad_next[3].value()))


def test_error_filter_defaults_to_the_natural_frequency():
    law = TrackingControlLaw(model=FiveBar.paper_prototype(),
                             gains=JointGains.from_natural_frequency(25.0, 1.0))
    assert law.filter_rate == pytest.approx(25.0)
