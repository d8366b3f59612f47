"""The LPJTS-robust computed-torque law of the slotted five-bar (Six et al. 2017, §3.3):
the mechanism-specific closed form of :func:`models.control.generic.lpjts_computed_torque`,
as :mod:`models.control.computed_torque` is for the five-bar's Type 2 law.

:func:`lpjts_torque` evaluates the robust or classical law at one state;
:func:`planned_lpjts_torque` on a planned passive motion (the inverse dynamics of the
plan); :class:`SlottedControlLaw` is the configured law a controller block calls every
tick, :class:`SlottedTrackingLaw` its ``robust_tracking`` (the slot_share projection, the
delay prediction and the adapted model correction of :mod:`models.control.tracking`).
The mechanism's geometry and dynamics live in :mod:`models.mechanisms.slotted_five_bar`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from models.control.computed_torque import JointGains, outer_loop_acceleration
from models.control.generic import check_threshold, proximity_blend
from models.control.tracking import (
    ModelUncertainty,
    check_adaptation,
    corrected_step,
    error_filter_rate,
    predicted_measurement,
)
from models.mechanisms.slotted_five_bar import SlottedFiveBar, SlottedState
from models.scalar import cos, sin, value_of

LPJTS_CONTROLLER_KINDS = ("robust", "classical", "robust_tracking")
#: Wrench projections of the robust law: ``"paper"`` (eqs. 49-52 transposed to ``Jd``: the
#: whole θ component of ``w_p`` scaled by ``σ_s``), ``"slot_share"`` (only the slot's own
#: share ``−τ_d,θ`` of it scaled, the five-bar's cross-slot wrench kept), ``"none"``
#: (``σ_s = 1``: the σ_p blend without projection, to show what the projection is for).
LPJTS_PROJECTIONS = ("paper", "slot_share", "none")


class LPJTSComputedTorque(NamedTuple):
    """Torque and diagnostics of one evaluation of an LPJTS law.

    ``torque`` [N·m] (2,); ``sigma_p``, ``sigma_s`` in [0, 1] (1 = classical model);
    ``inverse_condition`` ``1/κ(Jd) = |ρ|`` [m]; ``passive_acceleration`` the model's
    ``(θ̈, ρ̈)`` [rad/s², m/s²]; ``platform_acceleration`` ``ẍ`` [m/s²] (eq. 29);
    ``passive_wrench`` ``w_p`` of eq. (23) [N·m, N] (θ and ρ components; near ``ρ = 0`` the
    θ component is ``≈ −q̇_dsᵀ τ_d``, the criterion); ``dropped_wrench`` the part of the θ
    component removed by the projection, ``(1 − σ_s) w_p,θ`` [N·m] (0 for the classical law).
    """

    torque: np.ndarray
    sigma_p: object
    sigma_s: object
    inverse_condition: object
    passive_acceleration: np.ndarray
    platform_acceleration: np.ndarray
    passive_wrench: np.ndarray
    dropped_wrench: object



def _abs(value):
    return value if value_of(value) >= 0.0 else -value


def lpjts_torque(robot: SlottedFiveBar, *, kind: str, state: SlottedState, u, q_dot_desired,
                 epsilon_p: float = 0.005, epsilon_s: float = 0.005,
                 friction_smoothing_velocity: float | None = None,
                 projection: str = "paper") -> LPJTSComputedTorque:
    """Torque of the selected law at ``state`` for commanded active acceleration ``u``
    [rad/s²] (eq. 55); friction on the desired joint velocity ``q_dot_desired``.

    ``kind="robust"`` (eqs. 46-48 evaluated at ``u``; closed form of
    :func:`models.control.generic.lpjts_computed_torque`), with ``e = ẍ + d``:

    - ``ẍ = −A⁻¹(B u + b)`` (29) (``A`` regular: the five-bar's Type 2 locus is not
      on the motion);
    - ``σ_p = σ(|ρ|, ε_p)``, ``σ_s = σ(|ρ|, ε_s)`` (eqs. 39/52 on ``1/κ(Jd) = |ρ|`` [m]);
    - passive acceleration (42): ``ρ̈ = u·e``; ``θ̈ = σ_p θ̈_c + (1 − σ_p) θ̈_e`` with
      the classical ``θ̈_c = u⊥·e / ρ`` (30) and the extended (40)-(41), whose extra row is
      the criterion ``I_θ θ̈ + c_θ = 0``: ``θ̈_e = (ρ u⊥·e − I_θ c_θ)/(ρ² + I_θ²)``
      (least squares of rows in m/s² and N·m: unit dependent, exact when consistent);
    - ``τ_a = Z u + f``, ``τ_d``, ``w_x = m ẍ`` (9-11);
    - ``w_p = −τ_d + Jdᵀ w_T2`` with ``w_T2 = J_da⁻ᵀ(τ_a − Bᵀ A⁻ᵀ w_x) = Aᵀ B⁻¹ τ_a − m ẍ``
      (eq. 23; ``J_da = A⁻¹ B``);
    - projected solve of ``J_pᵀ τ = w_p``: ``μ = J_da⁻ᵀ τ`` (the actuators' force on the
      platform) has ``u·μ = w_p,ρ`` and ``u⊥·μ = σ_s w_p,θ / ρ`` — dropped, not divided,
      when ``σ_s = 0`` — and ``τ = B A⁻ᵀ μ``.

    ``projection`` (robust law only, :data:`LPJTS_PROJECTIONS`): ``"paper"`` as above;
    ``"slot_share"``: ``u⊥·μ = u⊥·w_T2 − σ_s τ_d,θ / ρ`` (``w_p,θ = −τ_d,θ + ρ u⊥·w_T2``:
    only the slot's own share is scaled, the five-bar's cross-slot wrench ``u⊥·w_T2``,
    which needs no division, is kept); ``"none"``: ``σ_s = 1`` (no projection; raises
    ``ZeroDivisionError`` at ``ρ = 0``, spikes near it). All three equal the classical
    model where ``σ_s = 1``.

    ``kind="classical"``: ``σ_p = σ_s = 1`` everywhere (``Jd⁻¹``, eq. 12); raises
    ``ZeroDivisionError`` at ``ρ = 0`` and diverges as ``1/(t − t_s)`` near it unless
    ``θ̈(t_s) = 0``. Scalar-generic; thresholds are not validated here (see
    :class:`SlottedControlLaw`).
    """
    fb = robot.five_bar
    theta, rho = state.theta, state.rho
    theta_dot, rho_dot = state.theta_dot, state.rho_dot
    r1x, r1y, r2x, r2y, b11, b22, bias1, bias2 = fb.loop_closure_terms(
        state.x, state.q, state.x_dot, state.q_dot)
    det = r1x * r2y - r1y * r2x
    if value_of(det) == 0.0 or value_of(b11) == 0.0 or value_of(b22) == 0.0:
        raise ValueError(f"the LPJTS law needs A and B regular (det A = {value_of(det):.3g} "
                         f"m², B = diag({value_of(b11):.3g}, {value_of(b22):.3g}) m²)")
    if projection not in LPJTS_PROJECTIONS:
        raise ValueError(f"unknown LPJTS projection {projection!r}; expected one of "
                         f"{LPJTS_PROJECTIONS}")
    abs_rho = _abs(rho)
    if kind == "classical":
        if value_of(rho) == 0.0:
            raise ZeroDivisionError("classical computed torque divides by det Jd = −ρ = 0 "
                                    "(the pin is over the pivot A3)")
        sigma_p = sigma_s = 1.0
    elif kind == "robust":
        sigma_p = proximity_blend(abs_rho, epsilon_p)
        if projection == "none":
            if value_of(rho) == 0.0:
                raise ZeroDivisionError("without the wrench projection the law divides by "
                                        "det Jd = −ρ = 0 (the pin is over the pivot A3)")
            sigma_s = 1.0
        else:
            sigma_s = proximity_blend(abs_rho, epsilon_s)
    else:
        raise ValueError(f"unknown LPJTS controller kind {kind!r}; expected robust or "
                         "classical (robust_tracking is SlottedTrackingLaw)")
    z1, z2 = fb.proximal_inertias
    m = fb.end_effector_mass
    f1, f2 = fb.friction_terms(q_dot_desired, friction_smoothing_velocity)
    # Eq. (29): ẍ = −A⁻¹ (B u + b).
    g1, g2 = b11 * u[0] + bias1, b22 * u[1] + bias2
    xdd0, xdd1 = -(r2y * g1 - r1y * g2) / det, -(r1x * g2 - r2x * g1) / det
    c, s = cos(theta), sin(theta)
    radial, transverse = rho * theta_dot * theta_dot, -2.0 * rho_dot * theta_dot
    e0 = xdd0 + radial * c - transverse * s  # e = ẍ + d
    e1 = xdd1 + radial * s + transverse * c
    e_along, e_across = c * e0 + s * e1, -s * e0 + c * e1
    inertia, ms, c_theta, c_rho = robot.passive_dynamics_terms(rho, theta_dot, rho_dot)
    # Eq. (42): blend of the classical (30) and extended (40) passive accelerations.
    theta_ddot = (rho * e_across - inertia * c_theta) / (rho * rho + inertia * inertia)
    if value_of(sigma_p) > 0.0:
        theta_ddot = sigma_p * (e_across / rho) + (1.0 - sigma_p) * theta_ddot
    rho_ddot = e_along
    # Eqs. (9)-(11), (23).
    tau_d0, tau_d1 = inertia * theta_ddot + c_theta, ms * rho_ddot + c_rho
    t1, t2 = (z1 * u[0] + f1) / b11, (z2 * u[1] + f2) / b22
    w0, w1 = r1x * t1 + r2x * t2 - m * xdd0, r1y * t1 + r2y * t2 - m * xdd1  # w_T2
    w_across = -s * w0 + c * w1
    wp_theta = -tau_d0 + rho * w_across
    wp_rho = -tau_d1 + c * w0 + s * w1
    # Projected solve of J_pᵀ τ = w_p: μ = u w_p,ρ + u⊥ σ_s w_p,θ / ρ, τ = B A⁻ᵀ μ.
    if projection == "slot_share" and kind == "robust":
        dropped = -(1.0 - sigma_s) * tau_d0
        mu_across = w_across
        if value_of(sigma_s) > 0.0:
            mu_across = w_across - sigma_s * tau_d0 / rho
    else:
        dropped = (1.0 - sigma_s) * wp_theta
        if value_of(sigma_s) > 0.0:
            mu_across = sigma_s * wp_theta / rho
        else:
            mu_across = 0.0 * wp_theta
    mu0, mu1 = c * wp_rho - s * mu_across, s * wp_rho + c * mu_across
    nu1, nu2 = (r2y * mu0 - r2x * mu1) / det, (r1x * mu1 - r1y * mu0) / det
    return LPJTSComputedTorque(
        torque=np.array([b11 * nu1, b22 * nu2]), sigma_p=sigma_p, sigma_s=sigma_s,
        inverse_condition=abs_rho, passive_acceleration=np.array([theta_ddot, rho_ddot]),
        platform_acceleration=np.array([xdd0, xdd1]),
        passive_wrench=np.array([wp_theta, wp_rho]),
        dropped_wrench=dropped)

def planned_lpjts_torque(robot: SlottedFiveBar, passive, passive_velocity,
                         passive_acceleration, *, kind: str = "classical",
                         epsilon_p: float = 0.005, epsilon_s: float = 0.005,
                         friction_smoothing_velocity: float | None = None,
                         projection: str = "paper") -> LPJTSComputedTorque:
    """The selected law for a planned motion ``(θ, ρ)`` and its derivatives: the state
    from :meth:`SlottedFiveBar.state`, ``u = q̈_a`` from
    :meth:`SlottedFiveBar.active_acceleration`, friction on the planned ``q̇_a``.
    ``kind="classical"`` is the exact inverse dynamics (12) away from ``ρ = 0``."""
    state = robot.state(passive, passive_velocity)
    u = robot.active_acceleration(state, passive_acceleration)
    return lpjts_torque(robot, kind=kind, state=state, u=u, q_dot_desired=state.q_dot,
                        epsilon_p=epsilon_p, epsilon_s=epsilon_s,
                        friction_smoothing_velocity=friction_smoothing_velocity,
                        projection=projection)


@dataclass(frozen=True)
class SlottedControlLaw:
    """A configured joint-space law for the slotted five-bar: the controller's model,
    ``kind`` (``"robust"`` or ``"classical"``), PD gains of eq. (55), thresholds
    ``epsilon_p`` (eq. 42) and ``epsilon_s`` (projection) on ``1/κ(Jd) = |ρ|`` **in metres**
    (default 5 mm), ``projection`` of the robust law (:data:`LPJTS_PROJECTIONS`, default the
    paper's), validated once. :meth:`torque` is the per-tick call."""

    model: SlottedFiveBar
    kind: str = "robust"
    gains: JointGains = JointGains.from_natural_frequency(30.0, 1.0)
    epsilon_p: float = 0.005
    epsilon_s: float = 0.005
    friction_smoothing_velocity: float | None = None
    projection: str = "paper"

    #: The kinds this class evaluates (``robust_tracking``: :class:`SlottedTrackingLaw`).
    KINDS = ("robust", "classical")

    def __post_init__(self):
        if self.projection not in LPJTS_PROJECTIONS:
            raise ValueError(f"projection {self.projection!r} is not one of "
                             f"{LPJTS_PROJECTIONS}")
        if self.kind not in self.KINDS:
            raise ValueError(f"controller kind {self.kind!r} is not one of {self.KINDS}")
        check_threshold("epsilon_p [m]", self.epsilon_p)
        check_threshold("epsilon_s [m]", self.epsilon_s)
        if self.gains.kp <= 0.0 or self.gains.kd <= 0.0:
            raise ValueError(f"gains must be positive, got Kp={self.gains.kp}, Kd={self.gains.kd}")

    def torque(self, *, state: SlottedState, q_d, q_dot_d, q_ddot_d) -> LPJTSComputedTorque:
        """Eq. (55) ``u = q̈_d + Kd(q̇_d − q̇) + Kp(q_d − q)`` then the selected inverse
        dynamics at the estimated ``state``."""
        u = outer_loop_acceleration(state.q, state.q_dot, q_d, q_dot_d, q_ddot_d, self.gains)
        return lpjts_torque(
            self.model, kind=self.kind, state=state, u=u, q_dot_desired=q_dot_d,
            epsilon_p=self.epsilon_p, epsilon_s=self.epsilon_s,
            friction_smoothing_velocity=self.friction_smoothing_velocity,
            projection=self.projection)


@dataclass(frozen=True)
class SlottedTrackingLaw(SlottedControlLaw):
    """``kind="robust_tracking"`` on the slotted five-bar: the five-bar's tracking law
    (:mod:`models.control.tracking`) where it applies to this mechanism.

    - (S), the share projection, is the ``slot_share`` projection of :func:`lpjts_torque`
      (its origin): only the slot's own share of the dropped wrench is scaled by ``σ_s``.
    - (P), the delay prediction, brings the active joints' sample to the present over
      ``position_lag``, ``velocity_lag`` [s] with the plan's ``q̈_d``; the passive state
      and the platform's are used as estimated (as the five-bar's law uses ``x``).
    - (A), the adapted model correction: the law is linear in its parameters, ``τ = Z u +
      f(q̇_d) + τ_r`` with ``τ_r`` the platform's and the guide's share (``m``, ``I3``,
      ``m_s``: exactly what is left of :func:`lpjts_torque`'s torque once ``Z u + f`` is
      taken out, since ``θ̈`` and ``ẍ`` do not depend on ``Z`` or ``f``). The columns
      ``Y = [(Z1 u1, 0), (0, Z2 u2), τ_r, (f1, 0), (0, f2)]`` and the gradient law
      ``δ̇ = γ Yᵀ s`` on the box of ``uncertainty`` are the five-bar's (γ default 300:
      the arch leaves (A) a fifth of the paper plan's time to learn,
      :class:`models.config.slotted_scenario.SlottedTrackingConfig`)
      (:func:`models.control.tracking.adapted_correction`); ``uncertainty.mass`` bounds the
      one scale ``τ_r`` carries for ``m``, ``I3`` and ``m_s`` together. (A) runs where
      ``σ_s = 1`` (``|ρ| ≥ 2 ε_s``) or ``|ρ| ≥ learning_margin`` [m], and holds ``δ``
      inside the window.

    Equals the ``robust`` law with ``projection="slot_share"`` when ``δ = 0`` and both
    lags are 0 (so the classical law where ``σ_p = σ_s = 1``). The correction ``δ`` (5,
    :data:`models.control.tracking.CORRECTION_NAMES`, ``mass`` standing for ``τ_r``'s
    scale) is the law's state: :meth:`step` is the per-tick call."""

    kind: str = "robust_tracking"
    projection: str = "slot_share"
    adaptation_gain: float = 300.0
    error_filter: float | None = None
    uncertainty: ModelUncertainty = ModelUncertainty(mass=0.2)
    position_lag: float = 0.0
    velocity_lag: float = 0.0
    learning_margin: float | None = None

    KINDS = ("robust_tracking",)

    def __post_init__(self):
        super().__post_init__()
        if self.projection != "slot_share":
            raise ValueError(f"robust_tracking uses the slot_share projection, got "
                             f"projection {self.projection!r}")
        check_adaptation(self.adaptation_gain, self.filter_rate, self.gains)
        if not (self.position_lag >= 0.0 and self.velocity_lag >= 0.0):
            raise ValueError(f"lags must be ≥ 0 s, got {self.position_lag}, "
                             f"{self.velocity_lag}")
        object.__setattr__(self, "_bounds", self.uncertainty.correction_bounds())

    @property
    def filter_rate(self) -> float:
        return error_filter_rate(self.gains, self.error_filter)

    def torque(self, *, state: SlottedState, q_d, q_dot_d, q_ddot_d,
               correction=None) -> LPJTSComputedTorque:
        """The torque of :meth:`step` (``correction`` δ, default 0)."""
        return self.step(state=state, q_d=q_d, q_dot_d=q_dot_d, q_ddot_d=q_ddot_d,
                         correction=correction, period=0.0)[0]

    def step(self, *, state: SlottedState, q_d, q_dot_d, q_ddot_d, correction, period):
        """``(LPJTSComputedTorque, δ_next)``: the torque ``τ_S + Σ δ_k Y_k`` with the
        current correction ``δ`` (5; ``None`` = 0) and δ after one explicit-Euler step of
        (A) over ``period`` [s] (held inside the window or when ``period = 0``)."""
        q, q_dot = predicted_measurement(state.q, state.q_dot, q_ddot_d, self.position_lag,
                                         self.velocity_lag)
        if q is not state.q:
            state = state._replace(q=np.array(q), q_dot=np.array(q_dot))
        u = outer_loop_acceleration(q, q_dot, q_d, q_dot_d, q_ddot_d, self.gains)
        fb = self.model.five_bar
        base = lpjts_torque(self.model, kind="robust", state=state, u=u,
                            q_dot_desired=q_dot_d, epsilon_p=self.epsilon_p,
                            epsilon_s=self.epsilon_s,
                            friction_smoothing_velocity=self.friction_smoothing_velocity,
                            projection="slot_share")
        z1, z2 = fb.proximal_inertias
        f1, f2 = fb.friction_terms(q_dot_d, self.friction_smoothing_velocity)
        y00, y11 = z1 * u[0], z2 * u[1]
        # τ_r, the platform's and the guide's share: the rest of the torque.
        r0, r1 = base.torque[0] - y00 - f1, base.torque[1] - y11 - f2
        return corrected_step(self, base, (y00, y11, r0, r1, f1, f2), correction, u=u,
                              q_dot=q_dot, q_dot_d=q_dot_d, q_ddot_d=q_ddot_d, period=period)
