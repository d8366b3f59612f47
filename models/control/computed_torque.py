"""Joint-space computed-torque laws for the five-bar (Six et al. 2017, §3-§4).

The robot's model is the five-bar as a tree cut at the end-effector (see
:mod:`models.mechanisms.five_bar`): with the commanded joint acceleration ``q̈ = u``,

    τ_a = M_qq u + M_qx ẍ + g_q + f(q̇_d),     w_x = M_xq u + M_xx ẍ + c_x + g_x,

``M_qq`` diagonal, row i of ``M_qx`` ``k_i t_iᵀ``, ``M_xx = m I`` a scalar ``m``; ``c_x`` uses
the measured ``q̇`` (like the loop-closure bias ``b``). The paper's robot (eq. 56) is the
case ``M_qq = Z``, ``M_qx = 0``, ``m = m3R``, ``c_x = g_x = g_q = 0``, and takes a shorter
path with the same formulas. Three laws share one signature (:func:`five_bar_torque`),
selected by ``kind``:

- ``"robust"`` — the paper's contribution. With ``A = U Σ Vᵀ`` (closed-form 2×2 SVD,
  :func:`models.scalar.svd_2x2`; ``v1, v2`` right singular vectors, ``e1 ≥ e2``),
  ``1/κ = e2/e1``, ``σ = σ(1/κ, ε)``, ``σ_s = σ(1/κ, ε_s)`` (eqs. 39, 52):

  * platform acceleration, eq. (38): the blend ``σ ẍ_classical + (1 − σ) ẍ_extended`` of
    ``ẍ_classical = −A⁻¹(B u + b)`` (26) and the least-squares solution of the extended
    loop closure (35) ``[A; ẋ_sᵀ M_ax] ẍ = −[B u + b; ẋ_sᵀ c_ax]`` with ``ẋ_s = v2``; its
    last row is the criterion ``v2ᵀ w_x = 0`` (eq. 34) of the full model, so
    ``M_ax = M_xx = m I`` and ``c_ax = M_xq u + c_x + g_x`` (0 for the paper's robot). In the
    singular basis: ``v1ᵀẍ = −v1ᵀAᵀ(Bu + b)/e1²`` and
    ``v2ᵀẍ = −σ p2/e2² − (1 − σ)(p2 + m v2ᵀc_ax)/(e2² + m²)`` with ``p2 = v2ᵀAᵀ(Bu + b)``
    (no division by ``e2`` when ``σ = 0``);
  * wrench, eq. (60) with the full terms: ``w_T2 = J_T2ᵀ τ_a − w_x``, ``J_T2 = B⁻¹A``
    (paper's robot: ``J_T2ᵀ (Z u + f) − m ẍ``);
  * projected solve of ``J_T2ᵀ τ = w_T2`` (eqs. 49-52):
    ``τ = B A [v1v1ᵀ/e1² + σ_s v2v2ᵀ/e2²] w_T2`` — the ``v2`` component of ``Vᵀ w_T2`` is
    scaled by ``σ_s`` and dropped (not divided) when ``σ_s = 0``. This is the continuous
    limit of eqs. (49)-(52); see :func:`models.control.generic.projected_type2_torque`.
- ``"robust_tracking"`` — the robust law with the *share* projection: the same ``ẍ``
  (38) and the same ``σ_s``, but only the platform's wrench ``w_x`` is projected, the
  actuator side ``τ_a`` is kept whole. Since ``J_T2ᵀ τ = w_T2 = J_T2ᵀ τ_a − w_x`` reads
  ``τ = τ_a − B A⁻ᵀ w_x`` and ``v2ᵀ J_T2ᵀ τ_a = e2 u2ᵀ B⁻¹ τ_a`` needs no division:
  ``τ = τ_a − B A [v1v1ᵀ/e1² + σ_s v2v2ᵀ/e2²] w_x`` (the LPJTS ``slot_share`` of
  :mod:`models.control.lpjts` transposed to Type 2). Equal to ``"robust"`` where
  ``σ_s = 1``; bounded where ``σ_s = 0``. The model-error adaptation that completes it is
  :mod:`models.control.tracking`.
- ``"classical"`` — classical CTC, eq. (12) with ``A⁻¹`` everywhere (explicit 2×2
  adjugate inverse, no projection): ``ẍ = −A⁻¹(Bu + b)``, ``τ = B A⁻ᵀ w_T2``. Blows up near
  a Type 2 singularity.
- ``"pd"`` — decentralized PD with friction compensation, ``τ = M_qq(Kd ė + Kp e) +
  f(q̇_d)`` (the feed-forward ``q̈_d``, the coupling and gravity are left out).

Units: angles [rad], lengths [m], torques [N·m]. Friction is evaluated on the *desired*
joint velocity (the sign of a measured one chatters at rest). All functions are
scalar-generic (float, AutoDiffXd); on floats one call of the robust law costs a few µs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from models.compiled import all_floats, float_kernel
from models.control.generic import check_threshold, proximity_blend_kernel
from models.mechanisms.five_bar import (
    FiveBar,
    arm_geometry_kernel,
    friction_kernel,
    velocity_bias_kernel,
)
from models.scalar import cos, sin, svd_2x2_kernel, unpack2, value_of

CONTROLLER_KINDS = ("robust", "robust_tracking", "classical", "pd")


class ComputedTorque(NamedTuple):
    """Torque and diagnostics of one evaluation of a law.

    ``torque`` [N·m] (2,); ``sigma``, ``sigma_s`` in [0, 1] (1 = classical model);
    ``inverse_condition`` ``1/κ(A)`` and ``kernel_direction`` unit ``ẋ_s`` (2,) (for every
    law); ``platform_acceleration`` the model's ``ẍ`` [m/s²] (2,; NaN for PD);
    ``dropped_wrench`` the part of ``v2ᵀ w_T2`` [N] removed by the projection,
    ``(1 − σ_s) v2ᵀ w_T2`` (0 for classical/PD; ``(1 − σ_s) v2ᵀ(−w_x)`` for
    robust_tracking); ``platform_torque`` the platform's share ``−B A⁻ᵀ w_x`` of the
    torque, projected (robust_tracking only, else ``None``).
    """

    torque: np.ndarray
    sigma: float
    sigma_s: float
    inverse_condition: float
    kernel_direction: np.ndarray
    platform_acceleration: np.ndarray
    dropped_wrench: float
    platform_torque: np.ndarray | None = None


@dataclass(frozen=True)
class JointGains:
    """Diagonal PD gains of eq. (55) from a natural frequency ω [rad/s] and a damping ratio
    ζ: ``Kp = ω²``, ``Kd = 2ζω`` (error dynamics ``s² + Kd s + Kp``)."""

    kp: float
    kd: float

    @classmethod
    def from_natural_frequency(cls, natural_frequency: float, damping_ratio: float):
        omega, zeta = float(natural_frequency), float(damping_ratio)
        if not (math.isfinite(omega) and omega > 0.0):
            raise ValueError(f"natural_frequency must be positive [rad/s], got {natural_frequency}")
        if not (math.isfinite(zeta) and zeta > 0.0):
            raise ValueError(f"damping_ratio must be positive, got {damping_ratio}")
        return cls(kp=omega * omega, kd=2.0 * zeta * omega)


def wrap_angle(angle):
    """Wrap an angle difference to ``(−π, π]`` (floats and AutoDiffXd)."""
    v = angle if type(angle) is float else value_of(angle)
    if -math.pi < v <= math.pi:
        return angle
    return angle - 2.0 * math.pi * math.ceil((v - math.pi) / (2.0 * math.pi))


def outer_loop_acceleration(q, q_dot, q_d, q_dot_d, q_ddot_d, gains: JointGains):
    """Eq. (55): ``u = q̈_d + Kd (q̇_d − q̇) + Kp (q_d − q)`` [rad/s²] (angle error wrapped)."""
    kp, kd = gains.kp, gains.kd
    return (q_ddot_d[0] + kd * (q_dot_d[0] - q_dot[0]) + kp * wrap_angle(q_d[0] - q[0]),
            q_ddot_d[1] + kd * (q_dot_d[1] - q_dot[1]) + kp * wrap_angle(q_d[1] - q[1]))


#: The kernel's code of each law kind (:func:`computed_torque_kernel`).
KIND_CODES = {"pd": 0, "classical": 1, "robust": 2, "robust_tracking": 3}


def computed_torque_kernel(geometry, dynamics, kind, x0, x1, xd0, xd1, q0, q1, qd0, qd1,
                           u0, u1, v0, v1, epsilon, epsilon_s, smoothing):
    """Kernel (:mod:`models.compiled`) of :func:`five_bar_torque`: ``(τ1, τ2, σ, σ_s, 1/κ,
    ẋ_s,x, ẋ_s,y, ẍ1, ẍ2, dropped wrench, platform τ1, platform τ2, status)`` for the law
    ``kind`` (:data:`KIND_CODES`) at the estimate ``(x, ẋ, q, q̇)`` with ``u`` (eq. 55) and
    ``q̇_d = v``; ``status`` 0 when the torque holds, 1 at a Type 1 singularity (``B_ii =
    0``), 2 for the classical law on the Type 2 locus (``det A = 0``). The formulas are the
    module docstring's; ``geometry``, ``dynamics``: the model's
    :attr:`~models.mechanisms.five_bar.FiveBar.geometry_kernel_constants` and
    :attr:`~models.mechanisms.five_bar.FiveBar.dynamics_kernel_constants`; ``smoothing``
    the friction's ``v`` (``tanh(q̇/v)`` for ``sign``, exact sign at 0)."""
    (_, _, point_mass, z1, z2, m_point, mq1_, mq2_, k1_, k2_, m_xx, n1, n2, m_g, gx, gy,
     _, _, _, _, _, _, _, _) = dynamics
    nan = math.nan
    zero = 0.0 * u0
    f1, f2 = friction_kernel(dynamics, v0, v1, smoothing)  # on the desired joint rates
    # A, B (eq. 1), b (eq. 26) at the estimate and the closed-form SVD of A.
    c1, s1, c2, s2 = cos(q0), sin(q0), cos(q1), sin(q1)
    r1x, r1y, r2x, r2y, b11, b22 = arm_geometry_kernel(geometry, x0, x1, c1, s1, c2, s2)
    bias1, bias2 = velocity_bias_kernel(geometry, c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0,
                                        xd1, qd0, qd1)
    e1_sq, e1, e2, c, s, det = svd_2x2_kernel(r1x, r1y, r2x, r2y)
    inverse_condition = e2 / e1
    if point_mass:
        mq1, mq2, m = z1, z2, m_point
        ta1, ta2 = mq1 * u0 + f1, mq2 * u1 + f2
        k1x = k1y = k2x = k2y = wx1 = wx2 = zero
    else:
        # The tree's terms (FiveBar.lagrangian_scalars) without their ẍ part:
        # τ_a = M_qq u + g_q + f and w_x = M_xq u + c_x + g_x.
        mq1, mq2, m = mq1_, mq2_, m_xx
        k1x, k1y, k2x, k2y = -k1_ * s1, k1_ * c1, -k2_ * s2, k2_ * c2
        h1 = -(k1_ * qd0 * qd0) * c1 - (k2_ * qd1 * qd1) * c2 - m_g * gx
        h2 = -(k1_ * qd0 * qd0) * s1 - (k2_ * qd1 * qd1) * s2 - m_g * gy
        gq1, gq2 = -n1 * (-gx * s1 + gy * c1), -n2 * (-gx * s2 + gy * c2)
        ta1, ta2 = mq1 * u0 + gq1 + f1, mq2 * u1 + gq2 + f2
        wx1, wx2 = k1x * u0 + k2x * u1 + h1, k1y * u0 + k2y * u1 + h2
    if kind == 0:  # PD: no model inversion; 1/κ and the kernel reported as diagnostics
        return (mq1 * u0 + f1, mq2 * u1 + f2, 1.0, 1.0, inverse_condition, -s, c, nan, nan,
                zero, nan, nan, 0.0)
    if b11 == 0.0 or b22 == 0.0:
        return nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, 1.0
    g1, g2 = b11 * u0 + bias1, b22 * u1 + bias2  # B u + b
    if kind == 1:
        if det == 0.0:
            return nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, 2.0
        # ẍ = −A⁻¹ (B u + b), adjugate form.
        xdd1 = -(r2y * g1 - r1y * g2) / det
        xdd2 = -(r1x * g2 - r2x * g1) / det
        sigma = sigma_s = 1.0
    else:
        sigma = proximity_blend_kernel(inverse_condition, epsilon)  # eq. (39)
        sigma_s = proximity_blend_kernel(inverse_condition, epsilon_s)  # eq. (52)
        # Aᵀ (B u + b) in the right singular basis, then the blend (38) of A⁻¹ and of the
        # extended system (35) [A; M_xx v2ᵀ] ẍ = −[B u + b; v2ᵀ(M_xq u + c_x + g_x)].
        h1_, h2_ = r1x * g1 + r2x * g2, r1y * g1 + r2y * g2
        p1, p2 = c * h1_ + s * h2_, -s * h1_ + c * h2_  # v1ᵀh, v2ᵀh
        e2_sq = e2 * e2
        k2 = 1.0 / (e2_sq + m * m)
        if not point_mass:
            extended = k2 * (p2 + m * (-s * wx1 + c * wx2))
            a2 = (sigma * p2 / e2_sq + (1.0 - sigma) * extended if sigma > 0.0
                  else extended)
        else:
            if sigma > 0.0:
                k2 = sigma / e2_sq + (1.0 - sigma) * k2
            a2 = k2 * p2
        a1 = p1 / e1_sq
        xdd1, xdd2 = -(c * a1 - s * a2), -(s * a1 + c * a2)
    # w_T2 = J_T2ᵀ τ_a − w_x (eqs. 17, 60), J_T2 = B⁻¹A, with the ẍ terms of τ_a and w_x.
    if not point_mass:
        ta1, ta2 = ta1 + k1x * xdd1 + k1y * xdd2, ta2 + k2x * xdd1 + k2y * xdd2
        wx1, wx2 = wx1 + m * xdd1, wx2 + m * xdd2
    else:
        wx1, wx2 = m * xdd1, m * xdd2
    t1, t2 = ta1 / b11, ta2 / b22
    w1, w2 = r1x * t1 + r2x * t2 - wx1, r1y * t1 + r2y * t2 - wx2
    if kind == 1:
        # τ = B A⁻ᵀ w (B diagonal).
        mu1, mu2 = (r2y * w1 - r2x * w2) / det, (r1x * w2 - r1y * w1) / det
        return (b11 * mu1, b22 * mu2, 1.0, 1.0, inverse_condition, -s, c, xdd1, xdd2,
                0.0 * w1, nan, nan, 0.0)
    if kind == 3:
        # Share projection: τ = τ_a − B A [v1v1ᵀ/e1² + σ_s v2v2ᵀ/e2²] w_x.
        ws1, ws2 = -(c * wx1 + s * wx2), s * wx1 - c * wx2  # Vᵀ(−w_x)
        n1_ = ws1 / e1_sq
        n2_ = sigma_s * ws2 / (e2 * e2) if sigma_s > 0.0 else 0.0 * ws2
        y1, y2 = c * n1_ - s * n2_, s * n1_ + c * n2_
        px1, px2 = b11 * (r1x * y1 + r1y * y2), b22 * (r2x * y1 + r2y * y2)
        return (ta1 + px1, ta2 + px2, sigma, sigma_s, inverse_condition, -s, c, xdd1, xdd2,
                (1.0 - sigma_s) * ws2, px1, px2, 0.0)
    # Projected solve of J_T2ᵀ τ = w_T2 (eqs. 49-52).
    ws1, ws2 = c * w1 + s * w2, -s * w1 + c * w2  # Vᵀ w_T2
    n1_ = ws1 / e1_sq
    n2_ = sigma_s * ws2 / (e2 * e2) if sigma_s > 0.0 else 0.0 * ws2
    y1, y2 = c * n1_ - s * n2_, s * n1_ + c * n2_  # (AᵀA)⁻¹ with projection, applied to w
    mu1, mu2 = r1x * y1 + r1y * y2, r2x * y1 + r2y * y2  # μ = A y
    return (b11 * mu1, b22 * mu2, sigma, sigma_s, inverse_condition, -s, c, xdd1, xdd2,
            (1.0 - sigma_s) * ws2, nan, nan, 0.0)


_computed_torque_on_floats = float_kernel(computed_torque_kernel)


def five_bar_torque(robot: FiveBar, *, kind: str, x, x_dot, q, q_dot, u, q_dot_d,
                    epsilon: float = 0.1, epsilon_s: float = 0.1,
                    friction_smoothing_velocity: float | None = None) -> ComputedTorque:
    """Torque of the selected law at the estimated state ``(x, ẋ, q, q̇)`` for commanded
    joint acceleration ``u`` (eq. 55) and desired joint velocity ``q̇_d`` (friction).

    For ``kind="pd"`` pass ``u = Kd ė + Kp e`` (no feed-forward): the law is ``M_qq u + f``.
    The robot's model (:class:`~models.mechanisms.five_bar.FiveBar`) decides the terms: the
    paper's point-mass model takes the short path (``M_qx = 0``, ``M_xx = m``, no gravity),
    any other the full (q, x) Lagrangian of the module docstring. One kernel,
    :func:`computed_torque_kernel`: compiled on Python floats (:mod:`models.compiled`), as
    written on AutoDiffXd.
    """
    code = KIND_CODES.get(kind)
    if code is None:
        raise ValueError(f"unknown controller kind {kind!r}; expected one of {CONTROLLER_KINDS}")
    # Vectors unpacked once into scalars (Python floats for float arrays).
    x0, x1 = unpack2(x)
    q0, q1 = unpack2(q)
    xd0, xd1 = unpack2(x_dot)
    qd0, qd1 = unpack2(q_dot)
    u0, u1 = unpack2(u)
    v0, v1 = unpack2(q_dot_d)
    (tau1, tau2, sigma, sigma_s, inverse_condition, kx, ky, xdd1, xdd2, dropped, px1, px2,
     _) = _torque_kernel_values(robot, code, (x0, x1, xd0, xd1, q0, q1, qd0, qd1, u0, u1,
                                              v0, v1), epsilon, epsilon_s,
                                friction_smoothing_velocity)
    return ComputedTorque(np.array([tau1, tau2]), sigma, sigma_s, inverse_condition,
                          np.array([kx, ky]), np.array([xdd1, xdd2]), dropped,
                          np.array([px1, px2]) if code == 3 else None)


def _torque_kernel_values(robot: FiveBar, code: int, scalars: tuple, epsilon, epsilon_s,
                          friction_smoothing_velocity: float | None) -> tuple:
    """:func:`computed_torque_kernel`'s values for the law ``code`` at ``scalars`` ``(x, ẋ,
    q, q̇, u, q̇_d)`` (12 scalars; friction smoothing ``None``: the robot's): its float route
    when they are all Python floats, else the generic one; its status turned into the
    project's errors."""
    smoothing = (robot.friction_smoothing_velocity if friction_smoothing_velocity is None
                 else friction_smoothing_velocity)
    if all_floats(scalars):
        values = _computed_torque_on_floats(robot.float_geometry_constants,
                                            robot.float_dynamics_constants, code, *scalars,
                                            float(epsilon), float(epsilon_s),
                                            float(smoothing))
    else:
        values = computed_torque_kernel(robot.geometry_kernel_constants,
                                        robot.dynamics_kernel_constants, code, *scalars,
                                        float(epsilon), float(epsilon_s), float(smoothing))
    status = values[-1]
    if status == 1.0:
        raise ValueError(f"computed torque undefined at a Type 1 singularity, x = "
                         f"{[value_of(v) for v in scalars[:2]]}")
    if status == 2.0:
        raise ZeroDivisionError("classical computed torque divides by det A = 0 "
                                f"at x = {[value_of(v) for v in scalars[:2]]}")
    return values


@dataclass(frozen=True)
class ControlLaw:
    """A configured joint-space law: the controller's (possibly imperfect) robot model,
    ``kind``, gains and thresholds, validated once. :meth:`torque` evaluates it;
    :meth:`sampled_torque` is the controller block's per-tick call of the same."""

    model: FiveBar
    kind: str = "robust"
    gains: JointGains = JointGains.from_natural_frequency(30.0, 1.0)
    epsilon: float = 0.1
    epsilon_s: float = 0.1
    friction_smoothing_velocity: float | None = None

    def __post_init__(self):
        if not isinstance(self.model, FiveBar):
            raise ValueError(f"ControlLaw model must be a FiveBar (the controller's model of "
                             f"the robot), got {type(self.model).__name__}")
        if self.kind not in CONTROLLER_KINDS:
            raise ValueError(f"controller kind {self.kind!r} is not one of {CONTROLLER_KINDS}")
        check_threshold("epsilon", self.epsilon)
        check_threshold("epsilon_s", self.epsilon_s)
        if self.gains.kp <= 0.0 or self.gains.kd <= 0.0:
            raise ValueError(f"gains must be positive, got Kp={self.gains.kp}, Kd={self.gains.kd}")

    def torque(self, *, x, x_dot, q, q_dot, q_d, q_dot_d, q_ddot_d) -> ComputedTorque:
        """Eq. (55) then the selected inverse dynamics."""
        q, q_dot, q_d = unpack2(q), unpack2(q_dot), unpack2(q_d)
        q_dot_d = unpack2(q_dot_d)
        u = self._commanded_acceleration(q, q_dot, q_d, q_dot_d, unpack2(q_ddot_d))
        return five_bar_torque(self.model, kind=self.kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot,
                               u=u, q_dot_d=q_dot_d, epsilon=self.epsilon,
                               epsilon_s=self.epsilon_s,
                               friction_smoothing_velocity=self.friction_smoothing_velocity)

    def sampled_torque(self, state, desired, desired_acceleration, end_effector) -> tuple:
        """The controller block's per-tick call: :meth:`torque` on the block's input
        vectors as flat sequences, ``state = [q; q̇]``, ``desired = [q_d; q̇_d]``,
        ``desired_acceleration = q̈_d``, ``end_effector = [x; ẋ]``, returning ``(τ11, τ21,
        σ, σ_s, 1/κ)``. The same outer loop and the same kernel as :meth:`torque`, so the
        same values (the tests check them equal bit for bit), without the arrays of a
        :class:`ComputedTorque`."""
        q0, q1, qd0, qd1 = state
        qd_0, qd_1, vd0, vd1 = desired
        u0, u1 = self._commanded_acceleration((q0, q1), (qd0, qd1), (qd_0, qd_1), (vd0, vd1),
                                              desired_acceleration)
        x0, x1, xd0, xd1 = end_effector
        return _torque_kernel_values(
            self.model, KIND_CODES[self.kind], (x0, x1, xd0, xd1, q0, q1, qd0, qd1, u0, u1,
                                                vd0, vd1),
            self.epsilon, self.epsilon_s, self.friction_smoothing_velocity)[:5]

    def _commanded_acceleration(self, q, q_dot, q_d, q_dot_d, q_ddot_d) -> tuple:
        """Eq. (55), ``u`` (pairs of scalars): the PD law drops the feed-forward ``q̈_d``."""
        if self.kind == "pd":
            q_ddot_d = (0.0 * q_ddot_d[0], 0.0 * q_ddot_d[1])
        return outer_loop_acceleration(q, q_dot, q_d, q_dot_d, q_ddot_d, self.gains)
