"""Oracles for the arch planner through the LPJTS of the slotted five-bar: boundary and
crossing conditions, C² continuity by finite differences, references consistent with the
mechanism's maps, and refusals naming the value and the limit."""

import math

import numpy as np
import numpy.polynomial.polynomial as P
import pytest

from models.mechanisms.slotted_five_bar import SlottedFiveBar
from models.planning.lpjts_trajectory import (
    DEFAULT_VIOLATION,
    ArchSpecification,
    ArchTrajectory,
    violating_arch,
)
from models.planning.trajectory import TrajectoryError


def central(f, t, step, order=1):
    fp2, fp1 = np.asarray(f(t + 2 * step)), np.asarray(f(t + step))
    fm1, fm2 = np.asarray(f(t - step)), np.asarray(f(t - 2 * step))
    if order == 1:
        return (-fp2 + 8 * fp1 - 8 * fm1 + fm2) / (12 * step)
    f0 = np.asarray(f(t))
    return (-fp2 + 16 * fp1 - 30 * f0 + 16 * fm1 - fm2) / (12 * step**2)


@pytest.fixture(scope="module")
def mechanism():
    return SlottedFiveBar()


CROSSINGS = [
    ArchSpecification(),
    ArchSpecification(crossing_time=0.26, half_window=0.04),
    ArchSpecification(crossing_time=0.36, crossing_radial_acceleration=0.3),
    ArchSpecification(start_angle=0.2, end_angle=-0.9, start_offset=-0.02, end_offset=0.035,
                      duration=0.5, crossing_time=0.22, half_window=0.03),
]
CROSSING_IDS = ["default", "early", "late-accelerating", "reversed"]


@pytest.mark.parametrize("spec", CROSSINGS, ids=CROSSING_IDS)
def test_arch_meets_its_boundary_and_crossing_conditions(mechanism, spec):
    arch = ArchTrajectory(mechanism, spec)
    start, end = arch.passive(0.0), arch.passive(arch.duration)
    np.testing.assert_allclose(start[0], (spec.start_angle, spec.start_offset), atol=1e-15)
    np.testing.assert_allclose(end[0], (spec.end_angle, spec.end_offset), atol=1e-13)
    for t in (0.0, 1e-9, arch.duration - 1e-9, arch.duration, arch.duration + 1.0):
        _, velocity, acceleration = arch.passive(t)
        assert np.abs(velocity).max() < 1e-6 and np.abs(acceleration).max() < 1e-4
    position, velocity, acceleration = arch.passive(arch.crossing_time)
    assert position[1] == 0.0  # ρ(t_s) = 0 exactly: the pin over the pivot
    assert acceleration[0] == 0.0  # θ̈(t_s) = 0 exactly: the criterion
    assert velocity[1] != 0.0
    np.testing.assert_allclose(arch.reference(arch.crossing_time).x, mechanism.pivot,
                               atol=1e-15)
    report = arch.report
    assert report.rho_sign_changes == 1 and not report.violates_criterion
    assert report.minimum_type2_inverse_condition >= arch.type2_margin
    assert report.minimum_type1_proximity >= arch.type1_margin
    assert report.crossing_time == spec.crossing_time


def test_default_arch_is_the_issue_example(mechanism):
    """θ −60° → +60°, ρ +30 → −30 mm in 0.6 s: x from (15, 104) mm up to A3 and down to
    (−15, 104) mm; the symmetric crossing takes the plain quintic's mid velocities."""
    arch = ArchTrajectory(mechanism)
    np.testing.assert_allclose(arch.reference(0.0).x, (0.015, 0.13 - 0.015 * math.sqrt(3)),
                               atol=1e-15)
    np.testing.assert_allclose(arch.reference(0.6).x, (-0.015, 0.13 - 0.015 * math.sqrt(3)),
                               atol=1e-14)
    theta_s, omega_s, alpha, v_s, a_s = arch.report.crossing_state
    assert theta_s == pytest.approx(0.0, abs=1e-14) and alpha == 0.0 and a_s == 0.0
    assert omega_s == pytest.approx(1.875 * (2 * math.pi / 3) / 0.6, rel=1e-12)
    assert v_s == pytest.approx(1.875 * -0.06 / 0.6, rel=1e-12)
    heights = arch.sample(np.linspace(0.0, 0.6, 61))["x"][:, 1]
    assert heights.max() == pytest.approx(0.13, abs=1e-15)  # the apex is A3
    assert arch.report.assembly_mode == 1


@pytest.mark.parametrize("spec", CROSSINGS, ids=CROSSING_IDS)
def test_arch_is_twice_continuously_differentiable(mechanism, spec):
    arch = ArchTrajectory(mechanism, spec)
    joins = [arch.pieces[1][0], arch.pieces[1][1]]
    for (t0, t1, left), (_, _, right) in zip(arch.pieces[:-1], arch.pieces[1:], strict=True):
        # C² at the joins: both polynomials (evaluated here by numpy) agree to 2nd order.
        for order in (0, 1, 2):
            a = P.polyval(t1 - t0, P.polyder(left, order))
            b = P.polyval(0.0, P.polyder(right, order))
            np.testing.assert_allclose(a, b, atol=1e-12 * (1 + np.abs(b).max()))
    times = np.concatenate([np.linspace(0.01, arch.duration - 0.01, 23),
                            [arch.crossing_time, joins[0] - 0.003, joins[1] + 0.003]])
    for t in [t for t in times if min(abs(t - j) for j in joins) > 1e-3]:  # jerk jumps
        position = lambda s: arch.passive(s)[0]  # noqa: E731
        velocity = lambda s: arch.passive(s)[1]  # noqa: E731
        _, v, a = arch.passive(t)
        np.testing.assert_allclose(central(position, t, 1e-4), v, atol=1e-7 * (1 + abs(v).max()))
        np.testing.assert_allclose(central(velocity, t, 1e-4), a, atol=1e-6 * (1 + abs(a).max()))


@pytest.mark.parametrize("spec", CROSSINGS[:2], ids=CROSSING_IDS[:2])
def test_platform_and_joint_references_follow_the_maps(mechanism, spec):
    """``x, q_a`` references against finite differences of the positions, and the five-bar
    loops closed at every sample."""
    arch = ArchTrajectory(mechanism, spec)
    fb = mechanism.five_bar
    joins = np.array([arch.pieces[1][0], arch.pieces[1][1]])
    times = [t for t in np.linspace(0.02, arch.duration - 0.02, 15)
             if np.abs(joins - t).min() > 5e-3]  # the jerk jumps at the joins
    for t in times + [arch.crossing_time]:
        reference = arch.reference(t)
        x_of = lambda s: arch.reference(s).x  # noqa: E731
        q_of = lambda s: arch.reference(s).q  # noqa: E731
        np.testing.assert_allclose(central(x_of, t, 1e-4), reference.x_dot, atol=1e-9)
        np.testing.assert_allclose(central(x_of, t, 1e-3, 2), reference.x_ddot, atol=1e-6)
        np.testing.assert_allclose(central(q_of, t, 1e-4), reference.q_dot, atol=1e-7)
        np.testing.assert_allclose(central(q_of, t, 1e-3, 2), reference.q_ddot, atol=2e-5)
        for arm in (0, 1):
            elbow = np.asarray(fb.base_joints[arm]) + fb.proximal_lengths[arm] * np.array(
                [math.cos(reference.q[arm]), math.sin(reference.q[arm])])
            assert np.linalg.norm(reference.x - elbow) == pytest.approx(
                fb.distal_lengths[arm], abs=1e-13)
        q, q_dot, q_ddot = arch.joint(t)
        np.testing.assert_array_equal(q_ddot, reference.q_ddot)


def test_criterion_is_enforced_unless_the_violation_is_deliberate(mechanism):
    spec = ArchSpecification(crossing_angular_acceleration=5.0)
    with pytest.raises(TrajectoryError, match=r"θ̈\(t_s\) = 5.0 rad/s² violates the LPJTS"):
        ArchTrajectory(mechanism, spec)
    arch = ArchTrajectory(mechanism, spec, violating=True)
    assert arch.report.violates_criterion
    for t in (arch.crossing_time, arch.crossing_time + 0.02, arch.pieces[1][0] + 1e-6):
        assert arch.passive(t)[2][0] == pytest.approx(5.0)
    assert arch.passive(arch.crossing_time)[0][1] == 0.0
    with pytest.raises(TrajectoryError, match="needs crossing_angular_acceleration"):
        ArchTrajectory(mechanism, ArchSpecification(), violating=True)
    default = violating_arch(mechanism)
    assert default.passive(default.crossing_time)[2][0] == DEFAULT_VIOLATION


@pytest.mark.parametrize("overrides, message", [
    (dict(end_offset=0.02), "opposite signs"),
    (dict(crossing_time=0.58), "must lie strictly inside"),
    (dict(half_window=0.0), "half_window must be positive"),
    (dict(duration=-1.0), "duration must be positive"),
    (dict(crossing_radial_velocity=0.0), "must be nonzero"),
    (dict(crossing_radial_velocity=0.1875), r"ρ changes sign 3 times"),
    (dict(start_offset=0.3), "out of reach"),
    (dict(crossing_angle=float("nan")), "must be finite"),
])
def test_bad_specifications_are_refused_with_the_value(mechanism, overrides, message):
    with pytest.raises(TrajectoryError, match=message):
        ArchTrajectory(mechanism, ArchSpecification(**overrides))


def test_a_crossing_that_turns_back_is_refused(mechanism):
    """ρ crosses at t_s, turns back inside the window and crosses again: 3 sign changes,
    the first one at t_s (the count alone must refuse it)."""
    spec = ArchSpecification(crossing_radial_acceleration=10.0)
    with pytest.raises(TrajectoryError, match=r"ρ changes sign 3 times \(between t = \[0.2995"):
        ArchTrajectory(mechanism, spec, type2_margin=0.0)


@pytest.mark.parametrize("margins, message", [
    (dict(type2_margin=0.3), r"1/κ\(A\) = 0.22"),
    (dict(type1_margin=0.97), "Type 1 singularity"),
])
def test_five_bar_singularity_margins_are_checked(mechanism, margins, message):
    """The default arch has min 1/κ(A) ≈ 0.228 and min sin(proximal, distal) ≈ 0.959."""
    with pytest.raises(TrajectoryError, match=message):
        ArchTrajectory(mechanism, ArchSpecification(), **margins)


def test_sample_has_one_row_per_time(mechanism):
    arch = ArchTrajectory(mechanism)
    times = np.linspace(-0.1, 0.7, 9)
    samples = arch.sample(times)
    assert set(samples) == {"t", "passive", "passive_velocity", "passive_acceleration", "x",
                            "x_dot", "x_ddot", "q", "q_dot", "q_ddot"}
    assert all(v.shape == (9, 2) for k, v in samples.items() if k != "t")
    np.testing.assert_array_equal(samples["passive"][0], samples["passive"][1])  # held
