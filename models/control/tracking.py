"""``robust_tracking``: the singularity-robust computed torque that keeps tracking through
a Type 2 crossing under model error (issue 13).

The paper's law (:mod:`models.control.computed_torque`, ``kind="robust"``) loses accuracy
in three places, each measured on the paper's scenario at ωn = 30 rad/s:

1. **The projection drops feasible torque.** Eqs. (49)-(52) scale by ``σ_s`` the whole
   ``v2`` component of ``w_T2 = J_T2ᵀ τ_a − w_x``. With ``A = U Σ Vᵀ`` the solve of
   ``J_T2ᵀ τ = w_T2`` (``J_T2 = B⁻¹ A``) is ``τ = τ_a − B A⁻ᵀ w_x``: only the platform's
   wrench ``w_x`` is divided by ``e2`` (``A⁻ᵀ = U Σ⁻¹ Vᵀ``); the actuator side contributes
   ``v2ᵀ J_T2ᵀ τ_a = e2 u2ᵀ B⁻¹ τ_a``, whose quotient by ``e2`` is the bounded
   ``u2ᵀ B⁻¹ τ_a``. Scaling it by ``σ_s`` removes, inside the window, the torque that
   accelerates the proximal links and overcomes friction along ``u2``: the nominal
   joint error of 5 mrad (2.2 mm). The **share projection** scales only what needs the
   division:

   ``τ = τ_a − B A [v1 v1ᵀ/e1² + σ_s v2 v2ᵀ/e2²] w_x``       (S)

   equal to the paper's law where ``σ_s = 1``, bounded where ``σ_s = 0`` (the ``v2`` part
   of ``w_x`` is dropped, not divided), continuous in between (``σ_s`` is). This is the
   LPJTS ``slot_share`` (:mod:`models.control.lpjts`) transposed to Type 2. Nominal
   error 0.13 mm: the accuracy of the unprojected law, with the bounded torque of the
   projected one (:func:`models.control.computed_torque.five_bar_torque`,
   ``kind="robust_tracking"``).

2. **Model error is not a singularity problem.** On the perturbed draws of
   ``paper_robustness`` (±10 % on ``Z_ii`` and ``m``, ±20 % on friction) the error of
   the robust law peaks *outside* the window: a torque error ``Δτ`` under computed torque
   leaves ``ë + Kd ė + Kp e = M⁻¹ Δτ``, i.e. ``|e| ≈ |Δτ|/(Z ωn²)``: 20 % of 0.43 N·m of
   Coulomb friction alone is ``0.086/(0.0142·900) ≈ 6.7 mrad``. At fixed gains only
   compensating ``Δτ`` reduces it. The model is linear in its base parameters:

   ``τ(θ) = Σ_k θ_k Y_k``, ``Y = [(Z1 u1, 0), (0, Z2 u2), τ_x, (f1, 0), (0, f2)]``

   with ``τ_x = −B A [⋯] w_x`` the platform's share of (S) (``∝ m``) and ``f_i`` the model's
   friction torques. The law applies ``τ = τ_S + Σ_k δ_k Y_k`` with relative corrections
   ``δ`` (the true parameter is ``(1 + δ_k)`` times the model's) adapted by the gradient
   law on the filtered tracking error ``s = ė + λ e``:

   ``δ̇ = γ Yᵀ s``, projected on the box ``|δ_k| ≤ U_k/(1 − U_k)``       (A)

   (``U_k`` the declared relative uncertainty of the parameter). Why it converges: with
   ``δ`` fixed the closed loop is ``M(ë + Kd ė + Kp e) = −Y δ̃``; the error ``s`` is the
   output of ``(p + λ)/(p² + Kd p + Kp)`` driven by ``−M⁻¹ Y δ̃``, strictly positive real
   for ``0 < λ < Kd`` (here ``λ = ωn``, ``Kd = 2ζωn``), so ``V = ½ δ̃ᵀ γ⁻¹ δ̃ +`` (the SPR
   storage) decreases along (A) (Kalman-Yakubovich; the weighting by ``M⁻¹`` is the usual
   approximation of adaptive computed torque). The box keeps ``δ`` bounded whatever the
   excitation, so the applied torque stays bounded by the projected law's bound times
   ``1 + max U/(1 − U)``.

   **Learning away from the locus.** Near the locus ``M`` is nearly singular along the
   kernel and the joint error there is the underactuated direction's, not a parameter
   error: (A) runs only where ``σ_s = 1`` and holds ``δ`` inside the window, where the
   corrections learned before it keep compensating (they are parameters, not a
   disturbance estimate, so they stay valid through the crossing).

3. **The measurement is late.** With the correct model (``δ`` set to the truth) the
   error of the perturbed draws is 15.7 mrad with one sample of transport delay and
   3.6 mrad without: the loop regulates ``q(t − dT)`` onto ``q_d(t)``, so the robot leads
   its plan by ``q̇_d dT`` (15 rad/s × 1 ms). The delay is known (``sensors``), so the
   law predicts the measurement to the present before eq. (55):

   ``q̂ = q_m + h_q q̇_m + ½ h_q² q̈_d``, ``q̂̇ = q̇_m + h_v q̈_d``       (P)

   with ``h_q = d T`` and ``h_v = d T + T/2`` for a backward-difference velocity
   (:func:`tracking_lags`); the plan's ``q̈_d`` replaces the unknown acceleration (its
   error is ``O(h² |ë|)``, nanoradians). The gains, the period and the sensors are the
   paper's; only what the controller does with the sample changes.

The estimate ``δ`` is the law's state: the controller block
(:class:`blocks.computed_torque_controller.SingularityRobustComputedTorqueController`)
keeps it as discrete state (output ``model_correction``) and calls :meth:`step` each
tick. Scalar-generic (float, AutoDiffXd); about 10 µs a tick on floats.

The slotted five-bar's ``robust_tracking`` (:class:`models.control.lpjts.SlottedTrackingLaw`)
is the same three pieces on its LPJTS law: (S) is its ``slot_share`` projection, (P) and
(A) are :func:`predicted_measurement`, :func:`filtered_tracking_error` and
:func:`adapted_correction` below, with the platform's and the guide's share of the torque
as the third column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.control.computed_torque import (
    ComputedTorque,
    ControlLaw,
    JointGains,
    five_bar_torque,
)
from models.control.computed_torque import outer_loop_acceleration as _outer_loop
from models.scalar import unpack2, value_of

#: The corrected base parameters, in the order of ``δ`` and of ``Y``'s columns.
CORRECTION_NAMES = ("inertia_1", "inertia_2", "mass", "friction_1", "friction_2")


@dataclass(frozen=True)
class ModelUncertainty:
    """Declared relative bounds on the controller's model error, each in [0, 1):
    ``inertia`` on ``Z_ii``, ``mass`` on the platform's mass, ``friction`` on the
    friction torques (the paper_robustness campaign draws inside 0.1, 0.1, 0.2)."""

    inertia: float = 0.1
    mass: float = 0.1
    friction: float = 0.2

    def __post_init__(self):
        for name in ("inertia", "mass", "friction"):
            value = float(getattr(self, name))
            if not 0.0 <= value < 1.0:
                raise ValueError(f"uncertainty.{name} = {value} must be in [0, 1)")

    def correction_bounds(self) -> tuple:
        """``U/(1 − U)`` per entry of ``δ``: the largest ``|1/s − 1|`` for a model scale
        ``s ∈ [1 − U, 1 + U]`` (true = model / s)."""
        i, m, f = (u / (1.0 - u) for u in (self.inertia, self.mass, self.friction))
        return (i, i, m, f, f)


@dataclass(frozen=True)
class TrackingControlLaw(ControlLaw):
    """``kind="robust_tracking"``: the share projection (S) with the adaptation (A) of the
    module docstring. ``adaptation_gain`` γ [1/(N·m·rad)]; ``error_filter`` λ [1/s] of
    ``s = ė + λ e`` (``None``: ``ωn = √Kp``; must be below ``Kd``); ``uncertainty`` the
    box of (A). ``adaptation_gain = 0`` leaves the share projection alone.
    ``position_lag``, ``velocity_lag`` [s]: the known age of the measured ``q`` and
    ``q̇`` (transport delay; a backward-difference velocity is half a period older), over
    which (P) predicts them (:func:`tracking_lags`). ``learning_margin``: (A) runs where
    ``1/κ ≥ learning_margin`` (``None``: where ``σ_s = 1``, i.e. ``1/κ ≥ 2 ε_s``)."""

    kind: str = "robust_tracking"
    adaptation_gain: float = 20.0
    error_filter: float | None = None
    uncertainty: ModelUncertainty = ModelUncertainty()
    position_lag: float = 0.0
    velocity_lag: float = 0.0
    learning_margin: float | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.kind != "robust_tracking":
            raise ValueError(f"TrackingControlLaw is kind 'robust_tracking', got {self.kind!r}")
        check_adaptation(self.adaptation_gain, self.filter_rate, self.gains)
        object.__setattr__(self, "_bounds", self.uncertainty.correction_bounds())

    @property
    def filter_rate(self) -> float:
        return error_filter_rate(self.gains, self.error_filter)

    def torque(self, *, x, x_dot, q, q_dot, q_d, q_dot_d, q_ddot_d,
               correction=None) -> ComputedTorque:
        """The torque of :meth:`step` (``correction`` δ, default 0)."""
        return self.step(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q_d, q_dot_d=q_dot_d,
                         q_ddot_d=q_ddot_d, correction=correction, period=0.0)[0]

    def step(self, *, x, x_dot, q, q_dot, q_d, q_dot_d, q_ddot_d, correction, period):
        """``(ComputedTorque, δ_next)``: the torque ``τ_S + Σ δ_k Y_k`` with the current
        correction ``δ`` (5; ``None`` = 0) and δ after one explicit-Euler step of (A) over
        ``period`` [s] (held where ``σ_s < 1`` or ``period = 0``)."""
        q, q_dot, q_d = unpack2(q), unpack2(q_dot), unpack2(q_d)
        q_dot_d, q_ddot_d = unpack2(q_dot_d), unpack2(q_ddot_d)
        q, q_dot = predicted_measurement(q, q_dot, q_ddot_d, self.position_lag,
                                         self.velocity_lag)
        u = _outer_loop(q, q_dot, q_d, q_dot_d, q_ddot_d, self.gains)
        model = self.model
        base = five_bar_torque(model, kind="robust_tracking", x=x, x_dot=x_dot, q=q,
                               q_dot=q_dot, u=u, q_dot_d=q_dot_d, epsilon=self.epsilon,
                               epsilon_s=self.epsilon_s,
                               friction_smoothing_velocity=self.friction_smoothing_velocity)
        z1, z2 = model.proximal_inertias
        f1, f2 = model.friction_scalars(q_dot_d[0], q_dot_d[1],
                                        self.friction_smoothing_velocity)
        y20, y21 = base.platform_torque.tolist()  # platform (mass) column
        return corrected_step(self, base, (z1 * u[0], z2 * u[1], y20, y21, f1, f2),
                              correction, u=u, q_dot=q_dot, q_dot_d=q_dot_d,
                              q_ddot_d=q_ddot_d, period=period)


def corrected_step(law, base, columns, correction, *, u, q_dot, q_dot_d, q_ddot_d, period):
    """The end of a ``robust_tracking`` law's :meth:`step`, for either mechanism:
    ``(base, δ_next)`` with ``base.torque`` corrected by ``δ`` in place
    (:func:`apply_correction`) and ``δ`` stepped by (A) over ``period`` where the law
    :func:`learns` (held otherwise, or when ``period = 0``). ``law`` gives γ, λ, the
    gains, the learning margin and the box (``_bounds``); ``columns`` as in
    :func:`adapted_correction`; ``u`` the outer loop's command and ``q̇`` the (predicted)
    rate it was computed from."""
    d = apply_correction(base.torque, correction, columns)
    rate = law.adaptation_gain * period
    if rate == 0.0 or not learns(base.sigma_s, base.inverse_condition, law.learning_margin):
        return base, d
    error = filtered_tracking_error(u, q_dot, q_dot_d, q_ddot_d, law.gains, law.filter_rate)
    return base, adapted_correction(d, columns, error, rate, law._bounds)


def error_filter_rate(gains: JointGains, error_filter: float | None) -> float:
    """λ of ``s = ė + λ e`` [1/s]: ``error_filter``, default ``ωn = √Kp``."""
    return float(gains.kp ** 0.5 if error_filter is None else error_filter)


def check_adaptation(adaptation_gain: float, filter_rate: float, gains: JointGains) -> None:
    """``ValueError`` unless γ ≥ 0 (finite) and ``0 < λ < Kd`` (strict positive realness
    of ``(p + λ)/(p² + Kd p + Kp)``, what (A)'s convergence argument needs)."""
    if not (np.isfinite(adaptation_gain) and adaptation_gain >= 0.0):
        raise ValueError(f"adaptation_gain must be ≥ 0, got {adaptation_gain}")
    if not 0.0 < filter_rate < gains.kd:
        raise ValueError(f"error_filter λ = {filter_rate} must be in (0, Kd = {gains.kd}) "
                         "(strict positive realness of (p + λ)/(p² + Kd p + Kp))")


def apply_correction(torque, correction, columns) -> tuple:
    """``τ ← τ + Σ δ_k Y_k`` in place on the law's torque (2,), with ``columns`` as in
    :func:`adapted_correction`; returns ``δ`` as a tuple (``None``: zeros, the given
    model)."""
    d = (0.0,) * len(CORRECTION_NAMES) if correction is None else tuple(correction)
    y00, y11, y20, y21, f1, f2 = columns
    t0, t1 = torque[0], torque[1]
    torque[0] = t0 + d[0] * y00 + d[2] * y20 + d[3] * f1
    torque[1] = t1 + d[1] * y11 + d[2] * y21 + d[4] * f2
    return d


def learns(sigma_s, inverse_condition, learning_margin: float | None) -> bool:
    """Whether (A) runs: where ``σ_s = 1`` (``learning_margin`` ``None``), else where
    ``1/κ ≥ learning_margin``; inside the window it holds ``δ``."""
    if learning_margin is None:
        return not value_of(sigma_s) < 1.0
    return not value_of(inverse_condition) < learning_margin


def predicted_measurement(q, q_dot, q_ddot_d, position_lag: float, velocity_lag: float):
    """(P): the measured ``(q, q̇)`` (pairs) brought to the present over their known ages
    ``position_lag``, ``velocity_lag`` [s] with the plan's ``q̈_d``; unchanged when both
    are 0."""
    hq, hv = position_lag, velocity_lag
    if not (hq > 0.0 or hv > 0.0):
        return q, q_dot
    half = 0.5 * hq * hq
    return ((q[0] + hq * q_dot[0] + half * q_ddot_d[0],
             q[1] + hq * q_dot[1] + half * q_ddot_d[1]),
            (q_dot[0] + hv * q_ddot_d[0], q_dot[1] + hv * q_ddot_d[1]))


def filtered_tracking_error(u, q_dot, q_dot_d, q_ddot_d, gains: JointGains, rate: float):
    """``s = ė + λ e`` of (A) (``rate`` λ), with ``e = (u − q̈_d − Kd ė)/Kp`` the wrapped
    angle error of eq. (55) that ``u`` was computed with."""
    kp, kd = gains.kp, gains.kd
    ed0, ed1 = q_dot_d[0] - q_dot[0], q_dot_d[1] - q_dot[1]
    return (ed0 + rate * (u[0] - q_ddot_d[0] - kd * ed0) / kp,
            ed1 + rate * (u[1] - q_ddot_d[1] - kd * ed1) / kp)


def adapted_correction(correction, columns, error, rate: float, bounds) -> tuple:
    """One explicit-Euler step of (A), ``δ ← clip(δ + γT Yᵀ s)`` on the box ``bounds``:
    ``columns = (Z1 u1, Z2 u2, τ_x,1, τ_x,2, f1, f2)``, the nonzero entries of
    ``Y = [(Z1 u1, 0), (0, Z2 u2), τ_x, (f1, 0), (0, f2)]``; ``error`` ``s``; ``rate``
    ``γ T``."""
    d0, d1, d2, d3, d4 = correction
    y00, y11, y20, y21, f1, f2 = columns
    s0, s1 = error
    b0, b1, b2, b3, b4 = bounds
    return (_clip(d0 + rate * y00 * s0, b0), _clip(d1 + rate * y11 * s1, b1),
            _clip(d2 + rate * (y20 * s0 + y21 * s1), b2),
            _clip(d3 + rate * f1 * s0, b3), _clip(d4 + rate * f2 * s1, b4))


def tracking_lags(*, period: float, delay_samples: int, quantized: bool) -> tuple:
    """``(position_lag, velocity_lag)`` [s] of (P) for encoders read every ``period`` with
    ``delay_samples`` of transport delay: ``d T`` for the angle, plus ``T/2`` for the
    backward-difference velocity of a quantized encoder (its value is the mean rate over
    the last period)."""
    lag = delay_samples * period
    return lag, lag + (0.5 * period if quantized else 0.0)


def _clip(value, bound: float):
    if type(value) is float:
        return bound if value > bound else (-bound if value < -bound else value)
    v = value_of(value)
    if v > bound:
        return bound + 0.0 * value
    if v < -bound:
        return -bound + 0.0 * value
    return value
