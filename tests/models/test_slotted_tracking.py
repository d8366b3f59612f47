"""robust_tracking on the slotted five-bar (models/control/lpjts.py, SlottedTrackingLaw):
with no correction and no lag it is the robust law with the slot_share projection (so the
classical law where σ_p = σ_s = 1); the model correction is the classical law of the
corrected model; finite over the pivot; the adaptation stays in its box and holds in the
window; the delay prediction is the law at the predicted state."""

from dataclasses import replace

import numpy as np
import pytest

from models.control.lpjts import SlottedControlLaw, SlottedTrackingLaw, lpjts_torque
from models.control.tracking import CORRECTION_NAMES, ModelUncertainty
from models.mechanisms.slotted_five_bar import SlottedFiveBar

EPSILON = 0.005
# (θ [rad], ρ [m], θ̇ [rad/s], ρ̇ [m/s]): over the pivot, in the σ = 0 band, blending,
# and away from the pivot on both sides.
STATES = [(0.3, 0.0, 2.0, -0.3), (0.1, 1e-4, 6.5, -0.19), (-0.4, 7e-3, -2.0, 0.25),
          (-1.0, 0.03, 0.5, 0.0), (0.9, -0.025, -1.5, 0.3)]
AWAY = [s for s in STATES if abs(s[1]) >= 2 * EPSILON]


@pytest.fixture(scope="module")
def mechanism():
    return SlottedFiveBar()


def _references(mechanism, state, seed):
    """The estimated state and references a little off it (the plan's ``q̈_d`` random)."""
    rng = np.random.default_rng(seed)
    full = mechanism.state(state[:2], state[2:])
    return full, dict(q_d=full.q + rng.normal(0, 0.01, 2),
                      q_dot_d=full.q_dot + rng.normal(0, 0.1, 2),
                      q_ddot_d=rng.normal(0, 5.0, 2))


@pytest.mark.parametrize("state", STATES, ids=[f"rho={s[1] * 1e3:+.1f}mm" for s in STATES])
@pytest.mark.parametrize("seed", [0, 1])
def test_uncorrected_law_is_the_robust_slot_share_law(mechanism, state, seed):
    """Two routes: the tracking law with δ = 0 and no lag, and the robust law with the
    slot_share projection (over the pivot too), and the classical law where σ = 1."""
    full, refs = _references(mechanism, state, seed)
    tracking = SlottedTrackingLaw(model=mechanism)
    robust = SlottedControlLaw(model=mechanism, projection="slot_share")
    ours, theirs = tracking.torque(state=full, **refs), robust.torque(state=full, **refs)
    np.testing.assert_array_equal(ours.torque, theirs.torque)
    assert np.all(np.isfinite(ours.torque))
    if abs(state[1]) >= 2 * EPSILON:
        classical = SlottedControlLaw(model=mechanism, kind="classical").torque(
            state=full, **refs)
        assert ours.sigma_p == ours.sigma_s == 1.0
        np.testing.assert_allclose(ours.torque, classical.torque, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("correction", [(0.1, -0.05, 0.15, -0.15, 0.2),
                                        (-0.09, 0.11, -0.2, 0.25, -0.2)])
@pytest.mark.parametrize("state", AWAY, ids=[f"rho={s[1] * 1e3:+.1f}mm" for s in AWAY])
def test_corrected_law_is_the_classical_law_of_the_corrected_model(mechanism, state,
                                                                   correction):
    """Oracle: where σ_p = σ_s = 1 the torque is ``Z u + f + τ_r`` with ``τ_r`` linear in
    ``(m, I3, m_s)`` together, so ``τ_S + Σ δ_k Y_k`` is the classical law of the model
    with ``Z_ii``, the friction of each joint and the platform-and-guide masses scaled by
    ``1 + δ``."""
    d = correction
    fb = mechanism.five_bar
    corrected = replace(
        mechanism, slot_inertia=mechanism.slot_inertia * (1 + d[2]),
        slider_mass=mechanism.slider_mass * (1 + d[2]),
        five_bar=replace(fb, proximal_inertias=(fb.proximal_inertias[0] * (1 + d[0]),
                                                fb.proximal_inertias[1] * (1 + d[1])),
                         end_effector_mass=fb.end_effector_mass * (1 + d[2]),
                         coulomb_friction=(fb.coulomb_friction[0] * (1 + d[3]),
                                           fb.coulomb_friction[1] * (1 + d[4])),
                         friction_offsets=(fb.friction_offsets[0] * (1 + d[3]),
                                           fb.friction_offsets[1] * (1 + d[4]))))
    full, refs = _references(mechanism, state, 4)
    law = SlottedTrackingLaw(model=mechanism, uncertainty=ModelUncertainty(0.5, 0.5, 0.5))
    classical = SlottedControlLaw(model=corrected, kind="classical")
    np.testing.assert_allclose(law.torque(state=full, **refs, correction=d).torque,
                               classical.torque(state=full, **refs).torque,
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("state", STATES[:3], ids=["pivot", "rho=+0.1mm", "rho=+7.0mm"])
def test_correction_is_finite_and_affine_in_the_window(mechanism, state):
    """Over the pivot and in the window the correction only adds ``Σ δ_k Y_k`` to the
    bounded share law: finite, and affine in ``δ`` (the columns do not depend on it)."""
    full, refs = _references(mechanism, state, 2)
    law = SlottedTrackingLaw(model=mechanism)
    base = law.torque(state=full, **refs).torque
    a = np.array([0.1, -0.1, 0.2, -0.25, 0.25])
    b = np.array([-0.05, 0.08, -0.1, 0.2, 0.1])

    def shift(d):
        return law.torque(state=full, **refs, correction=tuple(d)).torque - base

    assert np.all(np.isfinite(base)) and np.all(np.isfinite(shift(a)))
    np.testing.assert_allclose(shift(a + b), shift(a) + shift(b), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(shift(-a), -shift(a), rtol=1e-12, atol=1e-13)
    assert np.max(np.abs(shift(a))) > 0.0


def test_adaptation_stays_boxed_and_holds_in_the_window(mechanism):
    away = mechanism.state(AWAY[0][:2], AWAY[0][2:])
    lagging = dict(q_d=away.q + 0.01, q_dot_d=away.q_dot + 0.1, q_ddot_d=np.zeros(2))
    law = SlottedTrackingLaw(model=mechanism, adaptation_gain=1e4)
    bounds = law.uncertainty.correction_bounds()
    correction = (0.0,) * len(CORRECTION_NAMES)
    for _ in range(300):
        _, correction = law.step(state=away, **lagging, correction=correction, period=1e-3)
    assert all(abs(c) <= b + 1e-15 for c, b in zip(correction, bounds, strict=True))
    assert any(abs(c) == pytest.approx(b) for c, b in zip(correction, bounds, strict=True))
    over = mechanism.state(STATES[0][:2], STATES[0][2:])
    result, held = law.step(state=over, q_d=over.q + 0.01, q_dot_d=over.q_dot,
                            q_ddot_d=np.zeros(2), correction=correction, period=1e-3)
    assert result.sigma_s < 1.0 and held == tuple(correction)
    _, unchanged = law.step(state=away, **lagging, correction=correction, period=0.0)
    assert unchanged == tuple(correction)


@pytest.mark.parametrize("lags", [(1e-3, 1.5e-3), (2e-3, 2e-3)])
def test_delay_prediction_is_the_law_at_the_predicted_state(mechanism, lags):
    hq, hv = lags
    full, refs = _references(mechanism, AWAY[1], 6)
    a = refs["q_ddot_d"]
    predicted = full._replace(q=full.q + hq * full.q_dot + 0.5 * hq * hq * a,
                              q_dot=full.q_dot + hv * a)
    ours = SlottedTrackingLaw(model=mechanism, position_lag=hq, velocity_lag=hv)
    plain = SlottedTrackingLaw(model=mechanism)
    np.testing.assert_allclose(ours.torque(state=full, **refs).torque,
                               plain.torque(state=predicted, **refs).torque,
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(projection="paper"), "slot_share"),
    (dict(kind="robust"), "robust_tracking"),
    (dict(adaptation_gain=-1.0), "adaptation_gain"),
    (dict(error_filter=60.0), "error_filter"),
    (dict(position_lag=-1e-3), "lags"),
])
def test_slotted_tracking_law_validation(mechanism, kwargs, message):
    with pytest.raises(ValueError, match=message):
        SlottedTrackingLaw(model=mechanism, **kwargs)
    with pytest.raises(ValueError, match="robust_tracking"):
        lpjts_torque(mechanism, kind="robust_tracking",
                     state=mechanism.state(AWAY[0][:2], AWAY[0][2:]), u=(0.0, 0.0),
                     q_dot_desired=(0.0, 0.0))
    with pytest.raises(ValueError, match="kind"):
        SlottedControlLaw(model=mechanism, kind="robust_tracking")
