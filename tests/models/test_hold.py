"""The supervisor's hold (models.planning.hold, eq. 1): closed-form boundary values,
finite differences, the deceleration bound and the return to the start."""

import numpy as np
import pytest

from models.planning.hold import (
    PROFILE_PEAK_ACCELERATION,
    hold_duration,
    hold_profile,
    hold_reference,
)

GRID = np.linspace(0.0, 1.0, 20001)


@pytest.mark.parametrize(("u", "expected"), [
    (0.0, (0.0, 1.0, 0.0)),        # starts at the measured position and rate, no jerk step
    (1.0, (0.0, 0.0, 0.0)),        # back at the start, at rest, no acceleration step
    (1.0 / 3.0, (16.0 / 81.0, 0.0, -32.0 / 9.0)),  # the farthest point of the excursion
    (2.0, (0.0, 0.0, 0.0)),        # held after the stop
    (-1.0, (0.0, 1.0, 0.0)),       # clipped before it
])
def test_profile_closed_form_values(u, expected):
    np.testing.assert_allclose(hold_profile(u), expected, atol=1e-14)


def test_profile_derivatives_are_its_finite_differences():
    values = np.array([hold_profile(u) for u in GRID])
    for order in (0, 1):
        np.testing.assert_allclose(np.gradient(values[:, order], GRID)[1:-1],
                                   values[1:-1, order + 1], atol=1e-6)


def test_profile_never_overshoots_the_start_and_its_peak_deceleration_is_the_constant():
    values = np.array([hold_profile(u) for u in GRID])
    assert values[:, 0].min() >= 0.0
    assert values[:, 0].max() == pytest.approx(16.0 / 81.0, rel=1e-8)
    assert np.abs(values[:, 2]).max() == pytest.approx(PROFILE_PEAK_ACCELERATION, rel=1e-8)
    assert PROFILE_PEAK_ACCELERATION == pytest.approx(3.94023, abs=1e-5)


@pytest.mark.parametrize("velocity", [[1.5, -0.6], [-4.0, 9.0], [0.0, 0.3]])
def test_reference_decelerates_within_the_bound_and_rests_at_the_start(velocity):
    q0, v0, deceleration = np.array([0.3, -1.2]), np.array(velocity), 150.0
    duration = hold_duration(v0, deceleration)
    times = np.linspace(0.0, 1.1 * duration, 4401)
    refs = [hold_reference(q0, v0, duration, t) for t in times]
    positions, rates, accelerations = (np.array([r[i] for r in refs]) for i in range(3))
    np.testing.assert_allclose(rates[0], v0)
    np.testing.assert_allclose(accelerations[0], 0.0, atol=1e-12)
    # The fastest profile within the bound: the busier joint reaches it.
    assert np.abs(accelerations).max() == pytest.approx(deceleration, rel=1e-4)
    assert np.abs(accelerations).max() <= deceleration * (1 + 1e-12)
    np.testing.assert_allclose(positions[-1], q0, atol=1e-15)
    np.testing.assert_allclose(rates[-1], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.abs(positions - q0).max(axis=0),
                               16.0 / 81.0 * np.abs(v0) * duration, rtol=1e-6)
    np.testing.assert_allclose(np.gradient(positions, times, axis=0)[1:-1], rates[1:-1],
                               atol=1e-3 * max(1.0, np.abs(v0).max()))


def test_a_joint_at_rest_is_held_where_it_is():
    q, rate, acceleration = hold_reference([0.1, 0.2], [0.0, 0.0], 0.0, 0.05)
    np.testing.assert_array_equal(q, [0.1, 0.2])
    np.testing.assert_array_equal(np.r_[rate, acceleration], 0.0)
