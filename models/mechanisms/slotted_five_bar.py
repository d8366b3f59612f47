"""The paper's five-bar plus a passive slotted third leg: a mechanism with a real LPJTS
singularity (Six et al. 2017, §2.3.2, §3.1.2, §3.2.2, §3.3).

Mechanism (horizontal plane, SI units, no gravity). The five-bar of
:class:`models.mechanisms.five_bar.FiveBar` (same geometry and base parameters) carries, at its
end-effector pin ``x = P``, a slider of point mass ``m_s`` that runs without friction in the
straight slot of a link pivoted on the base at ``A3`` (inertia ``I3`` about the pivot). The
slot passes through the pivot.

Coordinates (the paper's notation):

- platform ``x = (x, y)`` [m]; active joints ``q_a = (q11, q21)`` [rad] (five-bar IGM);
- passive joints ``q_d = (θ, ρ)``: slot angle [rad] and signed slider position along the
  slot from the pivot [m]; ``u(θ) = (cos θ, sin θ)``, ``u⊥(θ) = (−sin θ, cos θ)``.

Closures: the five-bar's ``A ẋ + B q̇_a = 0`` (eq. 1, ``A, B`` delegated to
:class:`FiveBar`), and ``x − A3 − ρ u(θ) = 0``, whose derivative is eq. (2) with
``Jx = I``, ``Ja = 0``, ``Jd = [ρ u⊥, u]`` (columns θ, ρ), ``det Jd = −ρ``; eq. (27) with
``d = ρ θ̇² u − 2 ρ̇ θ̇ u⊥`` [m/s²]. Hence ``J_da = A⁻¹ B`` and ``n = A⁻¹ b − d`` (eq. 28).

Lagrangian split (eqs. 3-5, 9-11): ``τ_a = Z q̈_a + f`` (proximal inertias and the actuator
friction of eq. 58, :meth:`FiveBar.friction_terms`), ``w_x = m ẍ`` (the five-bar's
end-effector mass), ``τ_d = diag(I3 + m_s ρ², m_s) q̈_d + (2 m_s ρ ρ̇ θ̇, −m_s ρ θ̇²)`` (slot
and slider; the slider is a point, its kinetic energy ``½ m_s |ẋ|²`` is written in polar
coordinates). The guide and the pivot are frictionless.

LPJTS at ``ρ = 0`` (pin over the pivot): ``Jd`` loses rank, ``q̇_ds = (1, 0)`` (the slot
spins with actuators and platform locked), ``u_n = ±u⊥`` (the pin force across the slot).
``J_daᵀ u_n = B A⁻ᵀ u⊥ ≠ 0`` wherever ``A, B`` are regular: a *fold* — at that instant the
platform can only move along the slot, the two actuators overconstrain it, and the
classical inverse dynamics (12) divides by ``ρ``; it stays bounded iff the criterion of
Table 1 holds, ``q̇_dsᵀ τ_d = (I3 + m_s ρ²) θ̈ + 2 m_s ρ ρ̇ θ̇ → I3 θ̈(t_s) = 0``.
``1/κ(Jd) = |ρ|`` **in metres** (the columns of ``Jd`` are in m/rad and 1; in millimetres
the same configuration would read 1000× larger): thresholds ``ε_p, ε_s`` are lengths,
default 5 mm.

Simulation coordinates: ``(θ, ρ)``. Their mass matrix
``M_s = Kᵀ Z K + diag(m ρ² + I3 + m_s ρ², m + m_s)`` (``K = ∂q_a/∂(θ, ρ) = −B⁻¹ A Jd``) is at
least ``diag(I3, m_s)`` everywhere, whereas ``x`` has an effective mass ``I3/ρ²`` across the
slot and ``θ`` is undefined at ``A3``. ``x`` and ``q_a`` follow from ``(θ, ρ)``.

Scalar-generic (float / AutoDiffXd) where the plant and controller will be converted:
:meth:`SlottedFiveBar.forward_dynamics`, :meth:`SlottedFiveBar.computed_torque`,
:meth:`SlottedFiveBar.state`, :meth:`SlottedFiveBar.kinetic_energy`. Matrices for analysis
(:meth:`model_terms`, :meth:`lpjts_measures`) are float.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from models.control.generic import (
    LPJTSMeasures,
    ParallelRobotTerms,
    proximity_blend,
)
from models.mechanisms.five_bar import FiveBar
from models.scalar import atan2, cos, sin, sqrt, value_of

#: Where the slot angle θ comes from: ``slot_encoder`` (a passive encoder on the pivot) or
#: ``reference`` (the platform estimate, the desired θ near the pivot where θ is
#: unobservable); see :meth:`SlottedFiveBar.passive_state_from_slot_encoder` and
#: :meth:`SlottedFiveBar.passive_state_from_reference`.
THETA_SOURCES = ("slot_encoder", "reference")


class SlottedState(NamedTuple):
    """One consistent configuration and velocity of the slotted five-bar.

    ``theta`` [rad], ``rho`` [m], ``theta_dot`` [rad/s], ``rho_dot`` [m/s]: passive
    coordinates; ``x``, ``x_dot`` (2,) [m, m/s]: platform; ``q``, ``q_dot`` (2,) [rad, rad/s]:
    active joints (working mode of the five-bar).
    """

    theta: object
    rho: object
    theta_dot: object
    rho_dot: object
    x: np.ndarray
    x_dot: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray

    @property
    def passive(self) -> tuple:
        return self.theta, self.rho

    @property
    def passive_velocity(self) -> tuple:
        return self.theta_dot, self.rho_dot


def five_bar_model_terms(five_bar: FiveBar, x, q, x_dot, q_dot, *, friction_velocity=None,
                         friction_smoothing_velocity: float | None = None
                         ) -> ParallelRobotTerms:
    """The five-bar alone as an instance of the generic form (no passive-joint dynamics,
    eq. 56): ``A, B, b`` from :class:`FiveBar`, ``M_x = m I``, ``c_x = 0``, ``M_a = Z``,
    ``c_a = f(q̇_f)`` (friction of eq. 58 on ``friction_velocity``, default ``q̇``). Float."""
    A, B = five_bar.kinematic_matrices(x, q)
    b = five_bar.acceleration_bias(x, q, x_dot, q_dot)
    velocity = q_dot if friction_velocity is None else friction_velocity
    friction = five_bar.friction_torque(velocity, friction_smoothing_velocity)
    m = five_bar.end_effector_mass
    return ParallelRobotTerms(A=A, B=B, b=b, mass_x=m * np.eye(2), bias_x=np.zeros(2),
                              mass_a=np.diag(five_bar.proximal_inertias), bias_a=friction)


@dataclass(frozen=True)
class SlottedFiveBar:
    """The five-bar with a passive slotted guide (see the module docstring).

    Fields (SI units): ``five_bar`` the five-bar (geometry, IGM, ``A``, ``B``, ``b``, base
    dynamic parameters, actuator friction); ``pivot`` ``A3`` [m]; ``slot_inertia`` ``I3``
    about the pivot [kg·m²]; ``slider_mass`` ``m_s`` [kg].
    """

    five_bar: FiveBar = field(default_factory=FiveBar.paper_prototype)
    pivot: tuple = (0.0, 0.13)
    slot_inertia: float = 1e-3
    slider_mass: float = 0.05

    def __post_init__(self):
        if not isinstance(self.five_bar, FiveBar):
            raise ValueError(f"five_bar must be a FiveBar, got {type(self.five_bar).__name__}")
        try:
            pivot = tuple(float(v) for v in self.pivot)
        except (TypeError, ValueError) as error:
            raise ValueError(f"pivot must be a pair of numbers [m], got {self.pivot!r}") from error
        if len(pivot) != 2 or not all(math.isfinite(v) for v in pivot):
            raise ValueError(f"pivot must be a finite pair [m], got {self.pivot!r}")
        object.__setattr__(self, "pivot", pivot)
        inertia, mass = float(self.slot_inertia), float(self.slider_mass)
        if not (math.isfinite(inertia) and inertia > 0.0):
            raise ValueError(f"slot_inertia must be positive [kg·m²], got {self.slot_inertia}")
        if not (math.isfinite(mass) and mass >= 0.0):
            raise ValueError(f"slider_mass must be non-negative [kg], got {self.slider_mass}")
        object.__setattr__(self, "slot_inertia", inertia)
        object.__setattr__(self, "slider_mass", mass)
        if not self.five_bar.is_reachable(pivot):
            raise ValueError(f"pivot A3 = {pivot} m is out of reach of the five-bar: the pin "
                             "could never pass over it")

    @classmethod
    def issue_prototype(cls) -> SlottedFiveBar:
        """The paper's five-bar, A3 = (0, 0.13) m, I3 = 1e-3 kg·m², m_s = 0.05 kg."""
        return cls()

    DYNAMIC_PARAMETER_NAMES = FiveBar.DYNAMIC_PARAMETER_NAMES + ("I3", "m_s")

    def dynamic_parameter_vector(self) -> np.ndarray:
        """The five-bar's :meth:`FiveBar.dynamic_parameter_vector` followed by ``I3``
        [kg·m²] and ``m_s`` [kg] (layout :attr:`DYNAMIC_PARAMETER_NAMES`): what a Drake block
        declares as numeric Parameters."""
        return np.array([*self.five_bar.dynamic_parameter_vector(), self.slot_inertia,
                         self.slider_mass])

    def with_dynamic_parameters(self, vector) -> SlottedFiveBar:
        """A copy with the dynamic parameters of :meth:`dynamic_parameter_vector`."""
        values = [value_of(p) for p in vector]
        n = len(FiveBar.DYNAMIC_PARAMETER_NAMES)
        if len(values) != n + 2:
            raise ValueError(f"expected {n + 2} dynamic parameters "
                             f"{self.DYNAMIC_PARAMETER_NAMES}, got {len(values)}")
        return replace(self, five_bar=self.five_bar.with_dynamic_parameters(values[:n]),
                       slot_inertia=values[n], slider_mass=values[n + 1])

    def with_model_scale(self, *, inertia=(1.0, 1.0), mass: float = 1.0,
                         friction: float = 1.0, slot_inertia: float = 1.0,
                         slider_mass: float = 1.0) -> SlottedFiveBar:
        """A copy whose dynamic parameters are scaled (a controller's imperfect model):
        the five-bar's by :meth:`FiveBar.with_model_scale`, ``I3`` and ``m_s`` by
        ``slot_inertia`` and ``slider_mass``."""
        return replace(self, five_bar=self.five_bar.with_model_scale(
            inertia=inertia, mass=mass, friction=friction),
            slot_inertia=self.slot_inertia * float(slot_inertia),
            slider_mass=self.slider_mass * float(slider_mass))

    # ----------------------------------------------------------------- configuration maps
    def platform_point(self, theta, rho) -> np.ndarray:
        """``x = A3 + ρ u(θ)`` [m]."""
        return np.array([self.pivot[0] + rho * cos(theta), self.pivot[1] + rho * sin(theta)])

    def platform_velocity(self, theta, rho, theta_dot, rho_dot) -> np.ndarray:
        """``ẋ = Jd q̇_d = ρ̇ u + ρ θ̇ u⊥`` [m/s]."""
        c, s = cos(theta), sin(theta)
        return np.array([rho_dot * c - rho * theta_dot * s, rho_dot * s + rho * theta_dot * c])

    def platform_acceleration(self, theta, rho, theta_dot, rho_dot, theta_ddot,
                              rho_ddot) -> np.ndarray:
        """``ẍ = Jd q̈_d − d`` (eq. 27 with ``Jx = I``, ``Ja = 0``) [m/s²]."""
        c, s = cos(theta), sin(theta)
        radial = rho_ddot - rho * theta_dot * theta_dot
        transverse = rho * theta_ddot + 2.0 * rho_dot * theta_dot
        return np.array([radial * c - transverse * s, radial * s + transverse * c])

    def state(self, passive, passive_velocity) -> SlottedState:
        """The full state from ``(θ, ρ)``, ``(θ̇, ρ̇)``: ``x = A3 + ρ u``, ``q_a`` from the
        five-bar IGM, ``ẋ = Jd q̇_d``, ``q̇_a = −B⁻¹ A ẋ``. Scalar-generic."""
        theta, rho = passive
        theta_dot, rho_dot = passive_velocity
        x = self.platform_point(theta, rho)
        x_dot = self.platform_velocity(theta, rho, theta_dot, rho_dot)
        q = self.five_bar.inverse_geometry(x)
        q_dot = self.five_bar.joint_velocity(x, q, x_dot)
        return SlottedState(theta, rho, theta_dot, rho_dot, x, x_dot, q, q_dot)

    def passive_coordinates(self, x, theta_reference: float) -> tuple[float, float]:
        """``(θ, ρ)`` of platform point ``x``: of the two representations ``(θ, ρ)`` and
        ``(θ + π, −ρ)`` the one whose θ is nearest ``theta_reference`` (mod 2π, so θ stays
        continuous along a motion). At ``x = A3`` θ is undefined; ``theta_reference`` is
        returned with ``ρ = 0``."""
        rx, ry = float(x[0]) - self.pivot[0], float(x[1]) - self.pivot[1]
        if rx == 0.0 and ry == 0.0:
            return float(theta_reference), 0.0
        angle = math.atan2(ry, rx)
        turns = round((theta_reference - angle) / math.pi)
        theta = angle + turns * math.pi
        rho = rx * math.cos(theta) + ry * math.sin(theta)
        return theta, rho

    def passive_velocity_from_platform(self, theta, rho, x_dot) -> tuple:
        """``q̇_d = Jd⁻¹ ẋ = (u⊥·ẋ / ρ, u·ẋ)``; raises at ``ρ = 0``, where θ̇ is not
        observable from the platform (the LPJTS)."""
        if value_of(rho) == 0.0:
            raise ZeroDivisionError("θ̇ is not observable from ẋ at the LPJTS (ρ = 0)")
        c, s = cos(theta), sin(theta)
        return ((-s * x_dot[0] + c * x_dot[1]) / rho, c * x_dot[0] + s * x_dot[1])

    # ----------------------------------------------------------------- estimation
    def passive_state_from_slot_encoder(self, x, x_dot, theta, theta_dot) -> tuple:
        """``(θ, ρ, θ̇, ρ̇)`` from the platform ``x, ẋ`` (five-bar FGM) and a slot encoder's
        ``θ, θ̇``: ``ρ = u(θ)·(x − A3)``, ``ρ̇ = u(θ)·ẋ`` (valid through ``ρ = 0``: θ is
        measured, not inferred). Scalar-generic."""
        c, s = cos(theta), sin(theta)
        rho = c * (x[0] - self.pivot[0]) + s * (x[1] - self.pivot[1])
        return theta, rho, theta_dot, c * x_dot[0] + s * x_dot[1]

    def passive_state_from_reference(self, x, x_dot, theta_reference, theta_dot_reference,
                                     epsilon: float) -> tuple:
        """``(θ, ρ, θ̇, ρ̇, σ)`` from the platform ``x, ẋ`` alone, θ disambiguated and, near
        the pivot where it is unobservable (like ``ker A`` at Type 2), taken from the
        reference (paper §3.4: valid while tracking is reliable).

        ``θ_x = atan2(x − A3) + kπ`` nearest ``θ_ref``; ``σ = σ(|ρ_x|, ε)`` (eq. 39 on
        ``|ρ_x| = |x − A3|`` [m]); ``θ = σ θ_x + (1 − σ) θ_ref``; ``ρ = u(θ)·(x − A3)``,
        ``ρ̇ = u(θ)·ẋ``; ``θ̇ = σ u⊥(θ)·ẋ / ρ + (1 − σ) θ̇_ref``. With ``σ = 1`` the result is
        :meth:`passive_coordinates` and :meth:`passive_velocity_from_platform` exactly.
        Scalar-generic."""
        rx, ry = x[0] - self.pivot[0], x[1] - self.pivot[1]
        distance = sqrt(rx * rx + ry * ry)
        sigma = proximity_blend(distance, epsilon)
        theta = theta_reference
        if value_of(sigma) > 0.0:
            angle = atan2(ry, rx)
            turns = round((value_of(theta_reference) - value_of(angle)) / math.pi)
            theta = sigma * (angle + turns * math.pi) + (1.0 - sigma) * theta_reference
        c, s = cos(theta), sin(theta)
        rho = c * rx + s * ry
        theta_dot = theta_dot_reference
        if value_of(sigma) > 0.0:
            theta_dot = (sigma * (-s * x_dot[0] + c * x_dot[1]) / rho
                         + (1.0 - sigma) * theta_dot_reference)
        return theta, rho, theta_dot, c * x_dot[0] + s * x_dot[1], sigma

    # ----------------------------------------------------------------- kinematic matrices
    def friction_torque(self, q_dot, smoothing_velocity: float | None = None) -> np.ndarray:
        """The actuators' friction torques [N·m]: the five-bar's (the guide is
        frictionless)."""
        return self.five_bar.friction_torque(q_dot, smoothing_velocity)

    def kinematic_matrices(self, x, q) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of eq. (1), from :meth:`FiveBar.kinematic_matrices`."""
        return self.five_bar.kinematic_matrices(x, q)

    def acceleration_bias(self, x, q, x_dot, q_dot) -> np.ndarray:
        """``b`` of eq. (26) [m²/s²], from :meth:`FiveBar.acceleration_bias`."""
        return self.five_bar.acceleration_bias(x, q, x_dot, q_dot)

    def closure_jacobians(self, theta, rho) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Jx, Ja, Jd)`` of eq. (2): ``Jx = I``, ``Ja = 0``, ``Jd = [ρ u⊥, u]``."""
        c, s = cos(theta), sin(theta)
        zero = 0.0 * c
        return (np.array([[1.0 + zero, zero], [zero, 1.0 + zero]]),
                np.array([[zero, zero], [zero, zero]]),
                np.array([[-rho * s, c], [rho * c, s]]))

    def passive_bias(self, theta, rho, theta_dot, rho_dot) -> np.ndarray:
        """``d = J̇x ẋ − J̇a q̇_a − J̇d q̇_d = ρ θ̇² u − 2 ρ̇ θ̇ u⊥`` of eq. (27) [m/s²]."""
        c, s = cos(theta), sin(theta)
        radial, transverse = rho * theta_dot * theta_dot, -2.0 * rho_dot * theta_dot
        return np.array([radial * c - transverse * s, radial * s + transverse * c])

    def active_passive_jacobian(self, x, q) -> np.ndarray:
        """``J_da = Jx A⁻¹ B + Ja = A⁻¹ B`` (eq. 20), ``J_da q̇_a + Jd q̇_d = 0`` (22)."""
        r1x, r1y, r2x, r2y, b11, b22 = self.five_bar.arm_terms(x, q)
        det = r1x * r2y - r1y * r2x
        return np.array([[r2y * b11 / det, -r1y * b22 / det],
                         [-r2x * b11 / det, r1x * b22 / det]])

    def reduced_jacobian(self, passive) -> np.ndarray:
        """``K = ∂q_a/∂(θ, ρ) = −B⁻¹ A Jd`` [rad/rad, rad/m] (rows q11, q21)."""
        theta, rho = passive
        x = self.platform_point(theta, rho)
        q = self.five_bar.inverse_geometry(x)
        r1x, r1y, r2x, r2y, b11, b22 = self.five_bar.arm_terms(x, q)
        c, s = cos(theta), sin(theta)
        return np.array([[-rho * (c * r1y - s * r1x) / b11, -(c * r1x + s * r1y) / b11],
                         [-rho * (c * r2y - s * r2x) / b22, -(c * r2x + s * r2y) / b22]])

    def lpjts_measures(self, theta, rho, x=None, q=None, *,
                       tolerance: float = 1e-9) -> LPJTSMeasures:
        """Closed-form :class:`LPJTSMeasures` (float). ``Jd = [ρ u⊥, u]`` has orthogonal
        columns: singular values ``|ρ|`` and 1, so ``1/κ(Jd) = |ρ|`` [m] for ``|ρ| ≤ 1 m``,
        kernel direction ``q̇_ds = (1, 0)``, ``u_n = sign(ρ) u⊥`` (``u⊥`` at ``ρ = 0``).
        With the platform point ``x`` (default ``A3 + ρ u``) and ``q`` (default IGM) the
        rank drop is classified from ``J_daᵀ u_n = B A⁻ᵀ u_n``."""
        theta, rho = value_of(theta), value_of(rho)
        c, s = math.cos(theta), math.sin(theta)
        if abs(rho) <= 1.0:
            sign = -1.0 if rho < 0.0 else 1.0
            singular, kernel, left = (1.0, abs(rho)), np.array([1.0, 0.0]), sign * np.array(
                [-s, c])
        else:
            singular, kernel, left = (abs(rho), 1.0), np.array([0.0, 1.0]), np.array([c, s])
        x = self.platform_point(theta, rho) if x is None else np.asarray(x, float)
        q = self.five_bar.inverse_geometry(x) if q is None else np.asarray(q, float)
        Jda = self.active_passive_jacobian(x, q).astype(float)
        coupling = Jda.T @ left
        ratio = float(np.linalg.norm(coupling) / np.linalg.norm(Jda, 2))
        return LPJTSMeasures(singular_values=singular, inverse_condition=singular[1] / singular[0],
                             kernel_direction=kernel, left_kernel_direction=left,
                             torque_coupling=coupling, actuation_coupling=ratio,
                             kind="fold" if ratio > tolerance else "bifurcation")

    # ----------------------------------------------------------------- dynamics
    def passive_dynamics_terms(self, rho, theta_dot, rho_dot):
        """``(I_θ, m_s, c_θ, c_ρ)``: ``τ_d = diag(I_θ, m_s) q̈_d + (c_θ, c_ρ)`` with
        ``I_θ = I3 + m_s ρ²`` [kg·m²], ``c_θ = 2 m_s ρ ρ̇ θ̇`` [N·m], ``c_ρ = −m_s ρ θ̇²`` [N]."""
        ms = self.slider_mass
        return (self.slot_inertia + ms * rho * rho, ms, 2.0 * ms * rho * rho_dot * theta_dot,
                -ms * rho * theta_dot * theta_dot)

    def lagrangian_terms(self, state: SlottedState, x_ddot, q_ddot_a, q_ddot_d, *,
                         friction_velocity=None, friction_smoothing_velocity=None):
        """``(τ_a, τ_d, w_x)`` of eqs. (9)-(11) [N·m; N·m, N; N] (friction on
        ``friction_velocity``, default ``q̇_a``)."""
        z1, z2 = self.five_bar.proximal_inertias
        velocity = state.q_dot if friction_velocity is None else friction_velocity
        f1, f2 = self.five_bar.friction_terms(velocity, friction_smoothing_velocity)
        inertia, ms, c_theta, c_rho = self.passive_dynamics_terms(state.rho, state.theta_dot,
                                                                  state.rho_dot)
        m = self.five_bar.end_effector_mass
        return (np.array([z1 * q_ddot_a[0] + f1, z2 * q_ddot_a[1] + f2]),
                np.array([inertia * q_ddot_d[0] + c_theta, ms * q_ddot_d[1] + c_rho]),
                np.array([m * x_ddot[0], m * x_ddot[1]]))

    def model_terms(self, state: SlottedState, *, friction_velocity=None,
                    friction_smoothing_velocity: float | None = None) -> ParallelRobotTerms:
        """The mechanism as an instance of :class:`ParallelRobotTerms` (float): the
        five-bar's terms (:func:`five_bar_model_terms`) extended with the slot:
        ``Jx = I``, ``Ja = 0``, ``Jd``, ``d``, ``M_a = [Z, 0]``, ``M_d = [0, diag(I_θ, m_s)]``,
        ``c_d = (c_θ, c_ρ)``."""
        x, q = np.asarray(state.x, float), np.asarray(state.q, float)
        five = five_bar_model_terms(self.five_bar, x, q, np.asarray(state.x_dot, float),
                                    np.asarray(state.q_dot, float),
                                    friction_velocity=friction_velocity,
                                    friction_smoothing_velocity=friction_smoothing_velocity)
        theta, rho = value_of(state.theta), value_of(state.rho)
        theta_dot, rho_dot = value_of(state.theta_dot), value_of(state.rho_dot)
        Jx, Ja, Jd = (np.asarray(m, float) for m in self.closure_jacobians(theta, rho))
        inertia, ms, c_theta, c_rho = self.passive_dynamics_terms(rho, theta_dot, rho_dot)
        zeros = np.zeros((2, 2))
        return ParallelRobotTerms(
            A=five.A, B=five.B, b=five.b, mass_x=five.mass_x, bias_x=five.bias_x,
            mass_a=np.hstack([five.mass_a, zeros]), bias_a=five.bias_a, Jx=Jx, Ja=Ja, Jd=Jd,
            d=self.passive_bias(theta, rho, theta_dot, rho_dot),
            mass_d=np.hstack([zeros, np.diag([inertia, ms])]),
            bias_d=np.array([c_theta, c_rho]))

    def mass_matrix(self, passive) -> np.ndarray:
        """``M_s = Kᵀ Z K + diag(m ρ² + I3 + m_s ρ², m + m_s)`` [kg·m², kg·m, kg] in
        ``(θ, ρ)``; ``M_s ⪰ diag(I3, m_s)``."""
        K = self.reduced_jacobian(passive)
        rho = passive[1]
        z1, z2 = self.five_bar.proximal_inertias
        m, ms = self.five_bar.end_effector_mass, self.slider_mass
        m11 = z1 * K[0, 0] * K[0, 0] + z2 * K[1, 0] * K[1, 0] + (m + ms) * rho * rho
        m12 = z1 * K[0, 0] * K[0, 1] + z2 * K[1, 0] * K[1, 1]
        m22 = z1 * K[0, 1] * K[0, 1] + z2 * K[1, 1] * K[1, 1] + m + ms
        return np.array([[m11 + self.slot_inertia, m12], [m12, m22]])

    def forward_dynamics(self, passive, passive_velocity, torque,
                         friction_smoothing_velocity: float | None = None) -> np.ndarray:
        """``(θ̈, ρ̈)`` [rad/s², m/s²] for actuator torques ``torque`` [N·m] (the plant).

        Derived by projection (Lagrange-d'Alembert with ``∂q_a/∂q_d = K``,
        ``∂x/∂q_d = Jd``): ``q̈_a = K q̈_d + k_a`` with ``k_a = B⁻¹(A d − b)``, ``ẍ = Jd q̈_d
        − d``, and ``Kᵀ(Z q̈_a + f − τ) + Jdᵀ m ẍ + τ_d = 0``, i.e.
        ``M_s q̈_d = Kᵀ(τ − f(q̇_a) − Z k_a) + (−2 (m + m_s) ρ ρ̇ θ̇, (m + m_s) ρ θ̇²)``.
        Equal to the multiplier form (:func:`models.control.generic.constrained_forward_dynamics`)
        and regular through ``ρ = 0``. Actuator friction is smoothed
        (:meth:`FiveBar.friction_terms`); the guide is frictionless. Scalar-generic.
        """
        theta, rho = passive
        theta_dot, rho_dot = passive_velocity
        fb = self.five_bar
        c, s = cos(theta), sin(theta)
        x = np.array([self.pivot[0] + rho * c, self.pivot[1] + rho * s])
        xd0, xd1 = rho_dot * c - rho * theta_dot * s, rho_dot * s + rho * theta_dot * c
        q = fb.inverse_geometry(x)
        r1x, r1y, r2x, r2y, b11, b22 = fb.arm_terms(x, q)
        if value_of(b11) == 0.0 or value_of(b22) == 0.0:
            raise ValueError(f"Type 1 singularity of the five-bar at x = "
                             f"{[value_of(v) for v in x]} m (B = diag({value_of(b11):.3g}, "
                             f"{value_of(b22):.3g}) m²)")
        # K = −B⁻¹ A Jd, columns θ (r·u⊥ ρ) and ρ (r·u).
        k11, k12 = -rho * (c * r1y - s * r1x) / b11, -(c * r1x + s * r1y) / b11
        k21, k22 = -rho * (c * r2y - s * r2x) / b22, -(c * r2x + s * r2y) / b22
        q_dot = (k11 * theta_dot + k12 * rho_dot, k21 * theta_dot + k22 * rho_dot)
        bias1, bias2 = fb.bias_terms(x, q, (xd0, xd1), q_dot)
        radial, transverse = rho * theta_dot * theta_dot, -2.0 * rho_dot * theta_dot
        d0, d1 = radial * c - transverse * s, radial * s + transverse * c
        ka1 = (r1x * d0 + r1y * d1 - bias1) / b11
        ka2 = (r2x * d0 + r2y * d1 - bias2) / b22
        f1, f2 = fb.friction_terms(q_dot, friction_smoothing_velocity)
        z1, z2 = fb.proximal_inertias
        total_mass = fb.end_effector_mass + self.slider_mass
        g1, g2 = torque[0] - f1 - z1 * ka1, torque[1] - f2 - z2 * ka2
        rhs1 = k11 * g1 + k21 * g2 - 2.0 * total_mass * rho * rho_dot * theta_dot
        rhs2 = k12 * g1 + k22 * g2 + total_mass * rho * theta_dot * theta_dot
        m11 = z1 * k11 * k11 + z2 * k21 * k21 + total_mass * rho * rho + self.slot_inertia
        m12 = z1 * k11 * k12 + z2 * k21 * k22
        m22 = z1 * k12 * k12 + z2 * k22 * k22 + total_mass
        det = m11 * m22 - m12 * m12
        return np.array([(m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det])

    def active_acceleration(self, state: SlottedState, passive_acceleration) -> np.ndarray:
        """``q̈_a = −B⁻¹(A ẍ + b)`` with ``ẍ = Jd q̈_d − d`` [rad/s²]."""
        x_ddot = self.platform_acceleration(state.theta, state.rho, state.theta_dot,
                                            state.rho_dot, *passive_acceleration)
        return self.five_bar.joint_acceleration(state.x, state.q, state.x_dot, state.q_dot,
                                                x_ddot)

    def kinetic_energy(self, passive, passive_velocity):
        """``½ q̇_aᵀ Z q̇_a + ½ m |ẋ|² + ½ (I3 + m_s ρ²) θ̇² + ½ m_s ρ̇²`` [J], summed body by
        body (``q̇_a`` from :meth:`FiveBar.joint_velocity`), not from :meth:`mass_matrix`."""
        state = self.state(passive, passive_velocity)
        z1, z2 = self.five_bar.proximal_inertias
        m = self.five_bar.end_effector_mass
        inertia, ms, _, _ = self.passive_dynamics_terms(state.rho, state.theta_dot,
                                                        state.rho_dot)
        qd, xd = state.q_dot, state.x_dot
        return 0.5 * (z1 * qd[0] * qd[0] + z2 * qd[1] * qd[1]
                      + m * (xd[0] * xd[0] + xd[1] * xd[1])
                      + inertia * state.theta_dot * state.theta_dot
                      + ms * state.rho_dot * state.rho_dot)
