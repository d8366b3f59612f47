"""The planar five-bar of Six et al. (2017): geometry, kinematics, singularities, dynamics.

Conventions (SI units; the plane may be horizontal or vertical, gravity is a field):

- Active joints ``q = (q11, q21)`` [rad]: absolute angles of the proximal links from the
  x axis. Elbows ``E_i = A_i1 + l1_i u_i`` with ``u_i = (cos q_i, sin q_i)`` and
  ``t_i = (−sin q_i, cos q_i)``. End-effector ``x = (x, y)`` [m] with ``|x − E_i| = l2_i``.
- Loop closure ``h_i = ½(|x − E_i|² − l2_i²) = 0`` gives ``A ẋ + B q̇ = 0`` (eq. 1) with row
  i of ``A`` equal to ``(x − E_i)ᵀ`` and ``B = diag(−l1_i (x − E_i)·t_i)``,
  and ``A ẍ + B q̈ + b = 0`` (eq. 26) with
  ``b_i = |ẋ − l1_i q̇_i t_i|² + l1_i q̇_i² (x − E_i)·u_i``.
- Working mode (inverse-geometry branch) ``w``:
  ``q_i = atan2(x − A_i1) + w_i acos((l1² + r² − l2²)/(2 l1 r))``; the paper uses ``(+1, −1)``.
  Assembly mode (forward-geometry branch): ``sign det A``. Crossing a Type 2 singularity
  flips the assembly mode; the working mode stays.
- Type 2: ``det A = 0`` (distal links aligned), proximity ``1/κ(A)``. Type 1 (workspace
  boundary): ``B_ii = 0`` (proximal and distal link of arm i aligned).

Dynamics: the general model and its derivation
----------------------------------------------

Bodies: proximal link i (mass ``m1_i``, centre of mass at ``d1_i`` from ``A_i1`` along the
link, inertia ``Z_i`` about the base joint, the field ``proximal_inertias``); distal link i
(mass ``m2_i``, centre of mass at ``d2_i`` from the elbow, inertia ``I2_i`` about it; write
``ρ_i = d2_i/l2_i`` and ``j_i = I2_i/l2_i²``); a load point mass ``m3`` at ``x``
(``end_effector_mass``). Gravity is the vector ``g`` (``(0, −9.81)`` for a vertical plane).

*Kinetic energy in (q, x).* The distal link is a rigid bar with end points ``E_i`` (speed
``Ė_i = l1_i q̇_i t_i``) and ``x``; its centre of mass moves at ``(1 − ρ_i) Ė_i + ρ_i ẋ`` and
its angular rate satisfies ``ω_i² l2_i² = |ẋ − Ė_i|²`` (the relative velocity of the ends of a
bar of fixed length is perpendicular to it). So ``½ m2 |v_c|² + ½ I2 ω²`` is
``½ α_i |Ė_i|² + γ_i Ė_i·ẋ + ½ β_i |ẋ|²`` with
``α_i = m2_i (1 − ρ_i)² + j_i``, ``β_i = m2_i ρ_i² + j_i``, ``γ_i = m2_i ρ_i (1 − ρ_i) − j_i``
(``α β − γ² = m2 j ≥ 0``: a positive bar), and

    T(q, x, q̇, ẋ) = ½ q̇ᵀ M_qq q̇ + q̇ᵀ M_qx ẋ + ½ M_xx |ẋ|²,
    M_qq = diag(Z_i + α_i l1_i²),  row i of M_qx = k_i t_iᵀ with k_i = γ_i l1_i,
    M_xx = m3 + β_1 + β_2 (a scalar times the identity).

*Potential energy.* ``V = −gᵀ Σ_i [m1_i (A_i1 + d1_i u_i) + m2_i ((1 − ρ_i) E_i + ρ_i x)]
− m3 gᵀ x``, i.e. ``V = −gᵀ (Σ_i n_i u_i + m_g x) + const`` with first moments
``n_i = m1_i d1_i + m2_i (1 − ρ_i) l1_i`` and ``m_g = m3 + Σ_i m2_i ρ_i``. Hence
``g_q,i = ∂V/∂q_i = −n_i gᵀ t_i`` and ``g_x = ∂V/∂x = −m_g g``.

*Equations of the tree with the loop cut at x* (Lagrange with the multiplier ``λ`` of
``h = 0``, whose gradients are ``B`` in q and ``A`` in x; ``f`` the actuator friction):

    τ + Bᵀλ = M_qq q̈ + M_qx ẍ + c_q + g_q + f,      c_q = 0,
    Aᵀλ     = M_xq q̈ + M_xx ẍ + c_x + g_x,          c_x = −Σ_i k_i q̇_i² u_i

(``∂T/∂q_i = −k_i q̇_i u_i·ẋ`` cancels the ``k_i ṫ_i·ẋ`` of ``d/dt ∂T/∂q̇_i``, so ``c_q = 0``;
``d/dt ∂T/∂ẋ`` gives ``c_x``). The paper's robot (eq. 56) is the case ``m2 = I2 = 0``,
``g = 0``: ``τ = Z q̈ + f − Bᵀλ``, ``Aᵀλ = m ẍ``.

*Reduced dynamics in x* (regular through Type 2, ``B`` invertible away from Type 1): with
``J = −B⁻¹A`` the loop closure gives ``q̇ = J ẋ`` and ``q̈ = J ẍ − B⁻¹b``. Premultiplying
the q rows by ``Jᵀ`` and adding the x rows removes ``λ`` (``JᵀBᵀ + Aᵀ = 0``):

    M(x) ẍ = Jᵀ(τ − f − g_q) + (Jᵀ M_qq + M_xq) B⁻¹ b − c_x − g_x,
    M(x)   = M_xx I + Jᵀ M_qq J + Jᵀ M_qx + M_xq J,

positive definite (``½ ẋᵀ M ẋ`` is the kinetic energy). For the paper's robot this is
``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f) + Jᵀ Z B⁻¹ b``.

Friction (eq. 58 plus a viscous term) ``f = f_c ⊙ sign(q̇) + f_off + f_v ⊙ q̇`` [N·m].

Every method runs on floats and on ``AutoDiffXd`` (closed-form 2×2 algebra, see
:mod:`models.scalar`); the arrays they return have dtype ``float`` or ``object``.
Angles from :meth:`FiveBar.inverse_geometry` lie in ``(−π, 2π)``; they are continuous over
any path that keeps ``y`` above the base line (true for the paper's workspace).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from models.compiled import float_constants, float_kernel
from models.scalar import (
    acos,
    atan2,
    checked2,
    cos,
    sin,
    sqrt,
    svd_2x2,
    tanh,
    unpack2,
    value_of,
)

_cos, _sin = math.cos, math.sin


# ------------------------------------------------------------------- per-tick kernels
# Scalar arithmetic written once (models.compiled): run as written on AutoDiffXd, compiled
# on floats. ``geometry`` is FiveBar.geometry_kernel_constants, ``dynamics``
# FiveBar.dynamics_kernel_constants (their float_* copies on the compiled route).
def arm_angle_kernel(ax, ay, l1, l2, inner, outer, w, x0, x1):
    """``(q, reached)`` of one arm (base ``(ax, ay)``, lengths ``l1, l2``, reach
    ``(inner, outer)``, working mode ``w``): ``q = atan2(d_y, d_x) + w acos((l1² + r² −
    l2²)/(2 l1 r))`` with ``d = x − A``, ``r = |d|``; ``reached`` False (and ``q`` not
    computed) when ``r`` is outside ``(inner, outer)``."""
    dx, dy = x0 - ax, x1 - ay
    r = sqrt(dx * dx + dy * dy)
    if not inner < r < outer:
        return 0.0 * x0, False
    return atan2(dy, dx) + w * acos((l1 * l1 + r * r - l2 * l2) / (2.0 * l1 * r)), True


float_kernel(arm_angle_kernel)


def inverse_geometry_kernel(geometry, x0, x1):
    """``(q0, q1, status)``: the working mode's inverse geometry (:func:`arm_angle_kernel`
    for each arm); ``status`` 1 or 2 when that arm cannot reach ``x``, else 0."""
    (a1x, a1y, l1a, l2a, inner_a, outer_a, w_a, a2x, a2y, l1b, l2b, inner_b, outer_b,
     w_b) = geometry
    q0, reached = arm_angle_kernel(a1x, a1y, l1a, l2a, inner_a, outer_a, w_a, x0, x1)
    if not reached:
        return q0, q0, 1.0
    q1, reached = arm_angle_kernel(a2x, a2y, l1b, l2b, inner_b, outer_b, w_b, x0, x1)
    if not reached:
        return q1, q1, 2.0
    return q0, q1, 0.0


float_kernel(inverse_geometry_kernel)


def arm_direction_kernel(ax, ay, l1, l2, inner, outer, w, x0, x1):
    """``(cos q, sin q, reached)`` of one arm's inverse geometry without its angles: with
    ``d = x − A = r (cos φ, sin φ)``, the elbow's ``c = cos α`` and ``q = φ + w α``,
    ``cos q = (d_x c − w d_y sin α)/r``, ``sin q = (d_y c + w d_x sin α)/r``,
    ``sin α = √(1 − c²)``; ``reached`` as in :func:`arm_angle_kernel`."""
    dx, dy = x0 - ax, x1 - ay
    r_sq = dx * dx + dy * dy
    r = sqrt(r_sq)
    if not inner < r < outer:
        return 0.0 * x0, 0.0 * x0, False
    c = (l1 * l1 + r_sq - l2 * l2) / (2.0 * l1 * r)
    ws = w * sqrt(1.0 - c * c)
    return (dx * c - dy * ws) / r, (dy * c + dx * ws) / r, True


float_kernel(arm_direction_kernel)


def joint_directions_kernel(geometry, x0, x1):
    """``(cos q11, sin q11, cos q21, sin q21, status)`` of the inverse geometry without its
    angles (:func:`arm_direction_kernel` for each arm); ``status`` as
    :func:`inverse_geometry_kernel`'s."""
    (a1x, a1y, l1a, l2a, inner_a, outer_a, w_a, a2x, a2y, l1b, l2b, inner_b, outer_b,
     w_b) = geometry
    c1, s1, reached = arm_direction_kernel(a1x, a1y, l1a, l2a, inner_a, outer_a, w_a, x0, x1)
    if not reached:
        return c1, c1, c1, c1, 1.0
    c2, s2, reached = arm_direction_kernel(a2x, a2y, l1b, l2b, inner_b, outer_b, w_b, x0, x1)
    if not reached:
        return c2, c2, c2, c2, 2.0
    return c1, s1, c2, s2, 0.0


float_kernel(joint_directions_kernel)


def arm_geometry_kernel(geometry, x0, x1, c1, s1, c2, s2):
    """``(r1x, r1y, r2x, r2y, B11, B22)`` of eq. (1) from ``cos q_i, sin q_i``:
    ``A = [r1ᵀ; r2ᵀ]``, ``r_i = x − E_i``, ``E_i = A_i1 + l1_i (cos q_i, sin q_i)``,
    ``B_ii = −l1_i (r_i,y cos q_i − r_i,x sin q_i)``."""
    (a1x, a1y, l1a, _, _, _, _, a2x, a2y, l1b, _, _, _, _) = geometry
    r1x, r1y = x0 - a1x - l1a * c1, x1 - a1y - l1a * s1
    r2x, r2y = x0 - a2x - l1b * c2, x1 - a2y - l1b * s2
    return r1x, r1y, r2x, r2y, -l1a * (r1y * c1 - r1x * s1), -l1b * (r2y * c2 - r2x * s2)


float_kernel(arm_geometry_kernel)


def velocity_bias_kernel(geometry, c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0, xd1, qd0, qd1):
    """``(b1, b2)`` of ``A ẍ + B q̈ + b = 0`` (eq. 26): ``b_i = |ẋ − Ė_i|² + l1_i q̇_i²
    r_iᵀ(cos q_i, sin q_i)``."""
    (_, _, l1a, _, _, _, _, _, _, l1b, _, _, _, _) = geometry
    w1x, w1y = xd0 + l1a * qd0 * s1, xd1 - l1a * qd0 * c1
    w2x, w2y = xd0 + l1b * qd1 * s2, xd1 - l1b * qd1 * c2
    return (w1x * w1x + w1y * w1y + l1a * qd0 * qd0 * (r1x * c1 + r1y * s1),
            w2x * w2x + w2y * w2y + l1b * qd1 * qd1 * (r2x * c2 + r2y * s2))


float_kernel(velocity_bias_kernel)


def friction_kernel(dynamics, qd0, qd1, smoothing):
    """``(f1, f2)`` of eq. (58) plus the viscous term: ``f_c tanh(q̇/v) + f_off`` when
    ``v = smoothing > 0``, the exact sign at ``v = 0``, ``+ f_v q̇``."""
    (_, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, coulomb1, coulomb2, offset1, offset2, _,
     viscous, viscous1, viscous2) = dynamics
    if smoothing > 0.0:
        f1 = coulomb1 * tanh(qd0 / smoothing) + offset1
        f2 = coulomb2 * tanh(qd1 / smoothing) + offset2
    else:
        sign1 = 1.0 if qd0 > 0.0 else (-1.0 if qd0 < 0.0 else 0.0)
        sign2 = 1.0 if qd1 > 0.0 else (-1.0 if qd1 < 0.0 else 0.0)
        f1 = coulomb1 * sign1 + offset1 + 0.0 * qd0
        f2 = coulomb2 * sign2 + offset2 + 0.0 * qd1
    if viscous:
        return f1 + viscous1 * qd0, f2 + viscous2 * qd1
    return f1, f2


_friction_on_floats = float_kernel(friction_kernel)


def end_effector_acceleration_kernel(geometry, dynamics, x0, x1, xd0, xd1, tau0, tau1,
                                     type1_margin):
    """Kernel of :meth:`FiveBar.forward_dynamics_scalars`: ``(ẍ0, ẍ1, status)`` with
    ``status`` 0 when the result holds, 1 or 2 when that arm cannot reach ``x`` and 3
    within ``type1_margin`` of a Type 1 singularity (then ``ẍ`` is not computed).

    The module docstring's dynamics: ``cos q_i, sin q_i`` of the inverse geometry
    (:func:`joint_directions_kernel`), ``A``, ``B`` (eq. 1), ``J = −B⁻¹A``, ``q̇ = J ẋ``,
    ``b`` (eq. 26), the friction, then
    ``M ẍ = Jᵀ(τ − f − g_q) + (Jᵀ M_qq + M_xq) B⁻¹ b − c_x − g_x`` solved by Cramer's
    rule (the paper's point-mass robot: ``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f) + Jᵀ Z B⁻¹ b``)."""
    (type1_scale_a, type1_scale_b, point_mass, z1, z2, m, mq1, mq2, k1, k2, m_xx, n1, n2,
     m_g, gx, gy, _, _, _, _, smoothing, _, _, _) = dynamics
    zero = 0.0 * x0
    c1, s1, c2, s2, status = joint_directions_kernel(geometry, x0, x1)
    if status != 0.0:
        return zero, zero, status
    r1x, r1y, r2x, r2y, b11, b22 = arm_geometry_kernel(geometry, x0, x1, c1, s1, c2, s2)
    p1, p2 = abs(b11) / type1_scale_a, abs(b22) / type1_scale_b
    if not (p1 if p1 < p2 else p2) > type1_margin:
        return zero, zero, 3.0
    # J = −B⁻¹ A (rows), q̇ = J ẋ.
    j11, j12, j21, j22 = -r1x / b11, -r1y / b11, -r2x / b22, -r2y / b22
    qd1 = j11 * xd0 + j12 * xd1
    qd2 = j21 * xd0 + j22 * xd1
    bias1, bias2 = velocity_bias_kernel(geometry, c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0,
                                        xd1, qd1, qd2)
    f1, f2 = friction_kernel(dynamics, qd1, qd2, smoothing)
    if point_mass:
        # Joint-space generalized force: τ − f + Z B⁻¹ b, mapped by Jᵀ.
        g1 = tau0 - f1 + z1 * bias1 / b11
        g2 = tau1 - f2 + z2 * bias2 / b22
        rhs1, rhs2 = j11 * g1 + j21 * g2, j12 * g1 + j22 * g2
        m11 = m + z1 * j11 * j11 + z2 * j21 * j21
        m12 = z1 * j11 * j12 + z2 * j21 * j22
        m22 = m + z1 * j12 * j12 + z2 * j22 * j22
    else:
        beta1, beta2 = bias1 / b11, bias2 / b22  # B⁻¹ b
        # Rows of M_qx: k_i t_iᵀ, t_i = (−sin q_i, cos q_i).
        t1x, t1y, t2x, t2y = -k1 * s1, k1 * c1, -k2 * s2, k2 * c2
        g1 = tau0 - f1 + n1 * (-gx * s1 + gy * c1) + mq1 * beta1  # τ − f − g_q + M_qq B⁻¹b
        g2 = tau1 - f2 + n2 * (-gx * s2 + gy * c2) + mq2 * beta2
        w1, w2 = k1 * qd1 * qd1, k2 * qd2 * qd2  # −c_x = Σ k_i q̇_i² u_i
        rhs1 = (j11 * g1 + j21 * g2 + t1x * beta1 + t2x * beta2 + w1 * c1 + w2 * c2
                + m_g * gx)
        rhs2 = (j12 * g1 + j22 * g2 + t1y * beta1 + t2y * beta2 + w1 * s1 + w2 * s2
                + m_g * gy)
        m11 = m_xx + mq1 * j11 * j11 + mq2 * j21 * j21 + 2.0 * (j11 * t1x + j21 * t2x)
        m12 = (mq1 * j11 * j12 + mq2 * j21 * j22 + j11 * t1y + j21 * t2y + j12 * t1x
               + j22 * t2x)
        m22 = m_xx + mq1 * j12 * j12 + mq2 * j22 * j22 + 2.0 * (j12 * t1y + j22 * t2y)
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det, 0.0


_end_effector_acceleration_on_floats = float_kernel(end_effector_acceleration_kernel)


def joint_motion_kernel(geometry, x0, x1, xd0, xd1, xdd0, xdd1):
    """Kernel of :meth:`FiveBar.joint_motion`: ``(q0, q1, q̇0, q̇1, q̈0, q̈1, status)``,
    ``status`` as :func:`inverse_geometry_kernel`'s, or 3 at a Type 1 singularity
    (``B_ii = 0``): the inverse geometry, then ``q̇ = −B⁻¹A ẋ`` and ``q̈ = −B⁻¹(A ẍ + b)``
    (eqs. 1, 26)."""
    zero = 0.0 * x0
    q0, q1, status = inverse_geometry_kernel(geometry, x0, x1)
    if status != 0.0:
        return zero, zero, zero, zero, zero, zero, status
    c1, s1, c2, s2 = cos(q0), sin(q0), cos(q1), sin(q1)
    r1x, r1y, r2x, r2y, b11, b22 = arm_geometry_kernel(geometry, x0, x1, c1, s1, c2, s2)
    if b11 == 0.0 or b22 == 0.0:
        return q0, q1, zero, zero, zero, zero, 3.0
    qd0, qd1 = -(r1x * xd0 + r1y * xd1) / b11, -(r2x * xd0 + r2y * xd1) / b22
    bias1, bias2 = velocity_bias_kernel(geometry, c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0,
                                        xd1, qd0, qd1)
    return (q0, q1, qd0, qd1, -(r1x * xdd0 + r1y * xdd1 + bias1) / b11,
            -(r2x * xdd0 + r2y * xdd1 + bias2) / b22, 0.0)


_joint_motion_on_floats = float_kernel(joint_motion_kernel)


def elbows_kernel(geometry, c1, s1, c2, s2):
    """Kernel of :meth:`FiveBar.elbows`: ``(E1x, E1y, E2x, E2y)`` [m], the elbows
    ``E_i = A_i1 + l1_i (cos q_i, sin q_i)`` from ``cos q_i``, ``sin q_i`` (plain arithmetic:
    floats, AutoDiffXd or NumPy arrays of angles' cosines and sines alike)."""
    (a1x, a1y, l1a, _, _, _, _, a2x, a2y, l1b, _, _, _, _) = geometry
    return a1x + l1a * c1, a1y + l1a * s1, a2x + l1b * c2, a2y + l1b * s2


float_kernel(elbows_kernel)


def forward_geometry_kernel(geometry, q0, q1):
    """Kernel of :meth:`FiveBar.forward_geometry_scalars`:
    ``(x₊0, x₊1, x₋0, x₋1, clamped, status)``, ``status`` 1 when the elbows coincide
    (forward geometry undefined), else 0. The end-effector lies on the two distal circles
    around the elbows ``E_i = A_i1 + l1_i (cos q_i, sin q_i)``, ``d = |E2 − E1|``: at
    ``a = (l2_1² − l2_2² + d²)/(2d)`` along ``E1E2`` and ``±h``, ``h = √(l2_1² − a²)``, across
    it; ``h²≤ 0`` (circles apart) is *clamped* to ``h = 0``."""
    (_, _, _, l2a, _, _, _, _, _, _, l2b, _, _, _) = geometry
    e1x, e1y, e2x, e2y = elbows_kernel(geometry, cos(q0), sin(q0), cos(q1), sin(q1))
    dx, dy = e2x - e1x, e2y - e1y
    d2 = dx * dx + dy * dy
    if d2 < 1e-24:
        return d2, d2, d2, d2, 0.0, 1.0
    d = sqrt(d2)
    ex, ey = dx / d, dy / d
    a = (l2a * l2a - l2b * l2b + d2) / (2.0 * d)
    h2 = l2a * l2a - a * a
    clamped = h2 <= 0.0
    h = 0.0 * h2 if clamped else sqrt(h2)
    mx, my = e1x + a * ex, e1y + a * ey
    return mx - h * ey, my + h * ex, mx + h * ey, my - h * ex, 1.0 if clamped else 0.0, 0.0


_forward_geometry_on_floats = float_kernel(forward_geometry_kernel)


def det_a_kernel(geometry, x0, x1, q0, q1, from_inverse_geometry):
    """Kernel of :meth:`FiveBar.det_A` on floats: ``(det A, status)``, ``q`` from
    :func:`inverse_geometry_kernel` (its ``status``) when ``from_inverse_geometry``, else
    ``(q0, q1)``."""
    if from_inverse_geometry:
        q0, q1, status = inverse_geometry_kernel(geometry, x0, x1)
        if status != 0.0:
            return 0.0, status
    r1x, r1y, r2x, r2y, _, _ = arm_geometry_kernel(geometry, x0, x1, cos(q0), sin(q0),
                                                   cos(q1), sin(q1))
    return r1x * r2y - r1y * r2x, 0.0


_det_a_on_floats = float_kernel(det_a_kernel)


def _pair(values, name: str, kind=float) -> tuple:
    try:
        items = tuple(kind(v) for v in values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a pair of numbers, got {values!r}") from error
    if len(items) != 2:
        raise ValueError(f"{name} must have 2 entries, got {len(items)}: {values!r}")
    if not all(math.isfinite(v) for v in items):
        raise ValueError(f"{name} must be finite, got {values!r}")
    return items


class Type1SingularityError(ValueError):
    """The configuration reached (or came within a margin of) a Type 1 singularity."""


@dataclass(frozen=True)
class Type2Measures:
    """Proximity to a Type 2 singularity at one configuration.

    ``singular_values`` are ``(e_max, e_min)`` of ``A`` [m]; ``inverse_condition`` is
    ``1/κ(A) = e_min/e_max`` (0 on the locus, 1 for an isotropic configuration);
    ``kernel_direction`` is the unit right singular vector of ``e_min`` (``ẋ_s`` of eq. 35,
    the uncontrolled platform direction on the locus); ``admissible_direction`` is its
    perpendicular, the only platform acceleration direction allowed at the crossing
    (criterion of Table 1 / eq. 59), oriented from elbow 1 towards elbow 2.
    """

    det_A: float
    singular_values: tuple[float, float]
    inverse_condition: float
    kernel_direction: np.ndarray
    admissible_direction: np.ndarray
    assembly_mode: int


class LagrangianTerms(NamedTuple):
    """Terms of the five-bar's (q, x) Lagrangian at one state (module docstring), scalars.

    ``joint_inertia`` ``diag M_qq`` [kg·m²]; ``coupling`` ``M_qx`` row-major
    ``(k_1 t_1x, k_1 t_1y, k_2 t_2x, k_2 t_2y)`` [kg·m]; ``platform_mass`` ``M_xx`` [kg]
    (times the identity); ``platform_bias`` ``c_x + g_x`` [N]; ``joint_gravity`` ``g_q``
    [N·m]. The tree's equations: ``τ_a = M_qq q̈ + M_qx ẍ + g_q + f`` and
    ``w_x = M_xq q̈ + M_xx ẍ + c_x + g_x`` (``c_q = 0``).
    """

    joint_inertia: tuple
    coupling: tuple
    platform_mass: float
    platform_bias: tuple
    joint_gravity: tuple


@dataclass(frozen=True)
class FiveBar:
    """A planar five-bar robot: geometry and dynamic parameters (module docstring).

    Fields (SI units): ``base_joints`` rows ``A11``, ``A21`` [m]; ``proximal_lengths``
    ``l1_i`` [m]; ``distal_lengths`` ``l2_i`` [m]; ``working_mode`` ``(w1, w2)`` each ±1;
    ``proximal_inertias`` ``Z_i`` (paper: ``zz11R, zz21R``) [kg·m²], the proximal links'
    inertia about their base joint; ``end_effector_mass`` ``m3`` (paper: ``m3R``) [kg], the
    load point mass at ``x``; ``coulomb_friction`` ``(fs11, fs21)`` [N·m];
    ``friction_offsets`` ``(foff11, foff21)`` [N·m]; ``friction_smoothing_velocity``
    [rad/s]: the plant replaces ``sign(q̇)`` by ``tanh(q̇/v)`` with this ``v`` so
    integrators see a smooth right-hand side.

    The general model's fields default to the paper's robot (whose base parameters
    already lump the distal links into ``Z`` and ``m3``, in a horizontal plane):
    ``proximal_masses`` ``m1_i`` [kg] and ``proximal_com_distances`` ``d1_i`` [m] from the
    base joint (they only enter the potential energy: ``Z`` is about the joint);
    ``distal_masses`` ``m2_i`` [kg], ``distal_com_distances`` ``d2_i`` [m] from the elbow and
    ``distal_inertias`` ``I2_i`` [kg·m²] about the centre of mass; ``gravity`` ``g``
    [m/s²] in the plane of the robot; ``viscous_friction`` ``f_v`` [N·m·s/rad] per actuated
    joint; ``torque_limit`` [N·m] of the actuators (``None``: not stated), used by the
    planner to refuse crossings no admissible acceleration can perform.
    """

    base_joints: tuple = ((-0.059, 0.0), (0.059, 0.0))
    proximal_lengths: tuple = (0.09, 0.09)
    distal_lengths: tuple = (0.09, 0.09)
    working_mode: tuple = (1, -1)
    proximal_inertias: tuple = (0.0133, 0.0142)
    end_effector_mass: float = 0.537
    coulomb_friction: tuple = (0.345, 0.430)
    friction_offsets: tuple = (0.0855, 0.0)
    friction_smoothing_velocity: float = 0.05
    proximal_masses: tuple = (0.0, 0.0)
    proximal_com_distances: tuple = (0.0, 0.0)
    distal_masses: tuple = (0.0, 0.0)
    distal_com_distances: tuple = (0.0, 0.0)
    distal_inertias: tuple = (0.0, 0.0)
    gravity: tuple = (0.0, 0.0)
    viscous_friction: tuple = (0.0, 0.0)
    torque_limit: float | None = None

    def __post_init__(self):
        setattr_ = object.__setattr__
        try:
            rows = tuple(_pair(row, "base_joints row") for row in self.base_joints)
        except TypeError as error:
            raise ValueError(f"base_joints must be 2×2, got {self.base_joints!r}") from error
        if len(rows) != 2:
            raise ValueError(f"base_joints must have 2 rows (A11, A21), got {len(rows)}")
        setattr_(self, "base_joints", rows)
        for name in ("proximal_lengths", "distal_lengths", "proximal_inertias"):
            values = _pair(getattr(self, name), name)
            if min(values) <= 0.0:
                raise ValueError(f"{name} must be positive, got {values}")
            setattr_(self, name, values)
        for name in ("coulomb_friction", "friction_offsets", "proximal_com_distances",
                     "distal_com_distances", "gravity"):
            setattr_(self, name, _pair(getattr(self, name), name))
        for name in ("proximal_masses", "distal_masses", "distal_inertias", "viscous_friction"):
            values = _pair(getattr(self, name), name)
            if min(values) < 0.0:
                raise ValueError(f"{name} must be non-negative, got {values}")
            setattr_(self, name, values)
        if self.torque_limit is not None:
            limit = float(self.torque_limit)
            if not (math.isfinite(limit) and limit > 0.0):
                raise ValueError(f"torque_limit must be positive [N·m], got {self.torque_limit}")
            setattr_(self, "torque_limit", limit)
        if min(self.coulomb_friction) < 0.0:
            raise ValueError(f"coulomb_friction must be non-negative, got {self.coulomb_friction}")
        modes = _pair(self.working_mode, "working_mode")
        if any(m not in (-1.0, 1.0) for m in modes):
            raise ValueError(f"working_mode entries must be +1 or -1, got {self.working_mode}")
        setattr_(self, "working_mode", tuple(int(m) for m in modes))
        mass = float(self.end_effector_mass)
        if not mass > 0.0:
            raise ValueError(f"end_effector_mass must be positive, got {self.end_effector_mass}")
        setattr_(self, "end_effector_mass", mass)
        smoothing = float(self.friction_smoothing_velocity)
        if not smoothing > 0.0:
            raise ValueError(
                f"friction_smoothing_velocity must be positive [rad/s], got {smoothing}")
        setattr_(self, "friction_smoothing_velocity", smoothing)
        (a1x, a1y), (a2x, a2y) = rows
        base_distance = math.hypot(a2x - a1x, a2y - a1y)
        reach = [p + d for p, d in zip(self.proximal_lengths, self.distal_lengths, strict=True)]
        if base_distance >= reach[0] + reach[1]:
            raise ValueError(
                f"empty workspace: base joints {base_distance:.4g} m apart, arms reach only "
                f"{reach[0]:.4g} + {reach[1]:.4g} m")
        # Constants of the per-tick paths, unpacked once (plain attributes, not fields).
        (l1a, l1b), (l2a, l2b) = self.proximal_lengths, self.distal_lengths
        setattr_(self, "_arm_constants", tuple(
            (ax, ay, l1, l2, *self.reach_limits(arm))
            for arm, ((ax, ay), l1, l2) in enumerate(zip(rows, (l1a, l1b), (l2a, l2b),
                                                         strict=True))))
        setattr_(self, "_type1_scales", (l1a * l2a, l1b * l2b))
        setattr_(self, "_dynamics_constants", self._lagrangian_constants())
        # The paper's base-parameter model (eq. 56) keeps its short per-tick path.
        mq1, mq2, k1, k2, _, n1, n2, m_g, gx, gy = self._dynamics_constants
        setattr_(self, "is_point_mass_model",
                 k1 == 0.0 and k2 == 0.0 and self.gravity == (0.0, 0.0)
                 and mq1 == self.proximal_inertias[0] and mq2 == self.proximal_inertias[1]
                 and m_g == self.end_effector_mass
                 and sum(self.distal_masses) + sum(self.distal_inertias) == 0.0)
        setattr_(self, "_has_viscous_friction", self.viscous_friction != (0.0, 0.0))
        # The constants of the per-tick kernels (all floats, see models.compiled); the
        # float_* copies are the ones their compiled float route takes.
        (arm_a, arm_b), (w_a, w_b) = self._arm_constants, self.working_mode
        setattr_(self, "geometry_kernel_constants",
                 tuple(float(v) for v in (*arm_a, w_a, *arm_b, w_b)))
        setattr_(self, "float_geometry_constants",
                 float_constants(self.geometry_kernel_constants))
        setattr_(self, "dynamics_kernel_constants", tuple(float(v) for v in (
            *self._type1_scales, self.is_point_mass_model,
            *self.proximal_inertias, self.end_effector_mass, *self._dynamics_constants,
            *self.coulomb_friction, *self.friction_offsets,
            self.friction_smoothing_velocity, self._has_viscous_friction,
            *self.viscous_friction)))
        setattr_(self, "float_dynamics_constants",
                 float_constants(self.dynamics_kernel_constants))

    def _lagrangian_constants(self):
        """``(M_qq,1, M_qq,2, k_1, k_2, M_xx, n_1, n_2, m_g, g_x, g_y)`` of the module
        docstring's Lagrangian (constants of the robot)."""
        out_q, out_k, out_n = [], [], []
        m_xx = self.end_effector_mass
        m_g = self.end_effector_mass
        for arm in (0, 1):
            l1, l2 = self.proximal_lengths[arm], self.distal_lengths[arm]
            m2, d2, i2 = (self.distal_masses[arm], self.distal_com_distances[arm],
                          self.distal_inertias[arm])
            rho, j = d2 / l2, i2 / (l2 * l2)
            alpha = m2 * (1.0 - rho) ** 2 + j
            beta = m2 * rho * rho + j
            gamma = m2 * rho * (1.0 - rho) - j
            out_q.append(self.proximal_inertias[arm] + alpha * l1 * l1)
            out_k.append(gamma * l1)
            out_n.append(self.proximal_masses[arm] * self.proximal_com_distances[arm]
                         + m2 * (1.0 - rho) * l1)
            m_xx += beta
            m_g += m2 * rho
        return (*out_q, *out_k, m_xx, *out_n, m_g, *self.gravity)

    @property
    def joint_inertias(self) -> tuple[float, float]:
        """``diag M_qq`` [kg·m²]: ``Z_i`` plus the distal links' share ``α_i l1_i²``."""
        return self._dynamics_constants[0:2]

    @property
    def coupling_coefficients(self) -> tuple[float, float]:
        """``k_i = γ_i l1_i`` [kg·m]: row i of ``M_qx`` is ``k_i t_iᵀ``."""
        return self._dynamics_constants[2:4]

    @property
    def platform_mass(self) -> float:
        """``M_xx = m3 + β_1 + β_2`` [kg] (the x block of the (q, x) mass matrix)."""
        return self._dynamics_constants[4]

    # ----------------------------------------------------------------- construction
    @classmethod
    def paper_prototype(cls) -> FiveBar:
        """The paper's robot: base joints at (∓0.059, 0) m, all links 0.09 m, working mode
        (+1, −1), base parameters of §4.1 (distal links lumped into ``Z`` and ``m3``),
        friction of eq. (58), horizontal plane."""
        return cls()

    @classmethod
    def vertical_prototype(cls) -> FiveBar:
        """A five-bar in the vertical plane with real distal links: the robot of
        Bordalba, Porta and Ros (IROS 2018), parameters published with their collocation
        code. Base joints at (0, 0) and (0.12, 0) m; proximal links 0.20 m, 1.2093 kg,
        centre of mass 0.11 m from the base joint, ``I_zz = 7.0e-3`` kg·m² about it (so
        ``Z = 7.0e-3 + 1.2093·0.11²``); distal links 0.15 m, 0.8925 kg, centre of mass
        0.0746 m from the elbow, ``I_zz = 2.3e-3`` kg·m²; a 0.5 kg load at the distal tip;
        gravity 9.81 m/s² along −y; viscous friction 0.0176 N·m·s/rad on each actuated
        joint, no Coulomb term; actuators ±2 N·m. Working mode (+1, −1): elbows outwards,
        end-effector above the base."""
        m1, d1, i1 = 1.2093, 0.11, 7.0e-3
        z = i1 + m1 * d1 * d1
        return cls(base_joints=((0.0, 0.0), (0.12, 0.0)), proximal_lengths=(0.20, 0.20),
                   distal_lengths=(0.15, 0.15), working_mode=(1, -1),
                   proximal_inertias=(z, z), end_effector_mass=0.5,
                   coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0),
                   proximal_masses=(m1, m1), proximal_com_distances=(d1, d1),
                   distal_masses=(0.8925, 0.8925), distal_com_distances=(0.0746, 0.0746),
                   distal_inertias=(2.3e-3, 2.3e-3), gravity=(0.0, -9.81),
                   viscous_friction=(0.0176, 0.0176), torque_limit=2.0)

    @property
    def proximal_com_inertias(self) -> tuple[float, float]:
        """Proximal links' inertia about their centre of mass, ``Z_i − m1_i d1_i²``
        [kg·m²]."""
        return tuple(z - m * d * d for z, m, d in zip(
            self.proximal_inertias, self.proximal_masses, self.proximal_com_distances,
            strict=True))

    def lumped_model(self) -> FiveBar:
        """The paper's simplified model of this robot (eq. 56 form): each distal link's
        mass moved to the end-effector point, its rotational inertia dropped, gravity
        ignored; proximal links and friction kept. The paper's robot is its own."""
        return replace(self, end_effector_mass=self.end_effector_mass + sum(self.distal_masses),
                       distal_masses=(0.0, 0.0), distal_inertias=(0.0, 0.0),
                       distal_com_distances=(0.0, 0.0), gravity=(0.0, 0.0))

    def with_model_scale(self, *, inertia=(1.0, 1.0), mass: float = 1.0,
                         friction: float = 1.0, link_mass: float = 1.0,
                         center_of_mass: float = 1.0) -> FiveBar:
        """A copy whose dynamic parameters are scaled (a controller's imperfect model):
        ``inertia`` per joint on ``Z``, ``mass`` on the load ``m3``, ``friction`` on every
        friction coefficient, ``link_mass`` on the links' masses ``m1, m2`` and the distal
        inertias ``I2``, ``center_of_mass`` on the centre-of-mass distances ``d1, d2``."""
        inertia = _pair(inertia, "inertia scale")
        link_mass, center_of_mass = float(link_mass), float(center_of_mass)
        return replace(
            self,
            proximal_inertias=tuple(z * s for z, s in zip(self.proximal_inertias, inertia,
                                                          strict=True)),
            end_effector_mass=self.end_effector_mass * float(mass),
            coulomb_friction=tuple(c * float(friction) for c in self.coulomb_friction),
            friction_offsets=tuple(c * float(friction) for c in self.friction_offsets),
            viscous_friction=tuple(c * float(friction) for c in self.viscous_friction),
            proximal_masses=tuple(m * link_mass for m in self.proximal_masses),
            distal_masses=tuple(m * link_mass for m in self.distal_masses),
            distal_inertias=tuple(i * link_mass for i in self.distal_inertias),
            proximal_com_distances=tuple(d * center_of_mass
                                         for d in self.proximal_com_distances),
            distal_com_distances=tuple(d * center_of_mass for d in self.distal_com_distances),
        )

    DYNAMIC_PARAMETER_NAMES = ("zz11R", "zz21R", "m3R", "fs11", "fs21", "foff11", "foff21",
                               "friction_smoothing_velocity")

    def dynamic_parameter_vector(self) -> np.ndarray:
        """The dynamic parameters as a vector, layout :attr:`DYNAMIC_PARAMETER_NAMES`
        (kg·m², kg·m², kg, N·m ×4, rad/s): what a Drake block declares as numeric
        Parameters."""
        return np.array([*self.proximal_inertias, self.end_effector_mass,
                         *self.coulomb_friction, *self.friction_offsets,
                         self.friction_smoothing_velocity])

    def with_dynamic_parameters(self, vector) -> FiveBar:
        """A copy with the dynamic parameters of :meth:`dynamic_parameter_vector`."""
        v = [value_of(p) for p in vector]
        if len(v) != len(self.DYNAMIC_PARAMETER_NAMES):
            raise ValueError(f"expected {len(self.DYNAMIC_PARAMETER_NAMES)} dynamic parameters "
                             f"{self.DYNAMIC_PARAMETER_NAMES}, got {len(v)}")
        return replace(self, proximal_inertias=(v[0], v[1]), end_effector_mass=v[2],
                       coulomb_friction=(v[3], v[4]), friction_offsets=(v[5], v[6]),
                       friction_smoothing_velocity=v[7])

    # ----------------------------------------------------------------- geometry
    def elbows(self, q) -> np.ndarray:
        """Elbow positions ``E_1``, ``E_2`` (rows) [m] for joint angles ``q``."""
        e1x, e1y, e2x, e2y = elbows_kernel(self.geometry_kernel_constants, cos(q[0]),
                                           sin(q[0]), cos(q[1]), sin(q[1]))
        return np.array([[e1x, e1y], [e2x, e2y]])

    def reach_limits(self, arm: int) -> tuple[float, float]:
        """Inner and outer radius [m] of arm ``arm``'s (0 or 1) annulus around its base."""
        l1, l2 = self.proximal_lengths[arm], self.distal_lengths[arm]
        return abs(l1 - l2), l1 + l2

    def is_reachable(self, x) -> bool:
        for arm in (0, 1):
            r = math.hypot(value_of(x[0]) - self.base_joints[arm][0],
                           value_of(x[1]) - self.base_joints[arm][1])
            inner, outer = self.reach_limits(arm)
            if not inner < r < outer:
                return False
        return True

    def inverse_geometry(self, x, working_mode=None) -> np.ndarray:
        """Joint angles ``q`` [rad] reaching end-effector point ``x`` [m].

        ``working_mode`` (w1, w2) defaults to the robot's; any of the four may be asked
        for. Raises ``ValueError`` naming the point when an arm cannot reach it.
        """
        checked2(x, "end-effector point x [m]")
        return np.array(self._joint_angles(x, working_mode))

    def _joint_angles(self, x, working_mode=None) -> list:
        """:meth:`inverse_geometry` as a list of two scalars (the per-tick path;
        :func:`inverse_geometry_kernel`)."""
        x0, x1 = unpack2(x)
        geometry = self.geometry_kernel_constants
        if working_mode is not None and tuple(working_mode) != self.working_mode:
            geometry = (*geometry[:6], float(working_mode[0]), *geometry[7:13],
                        float(working_mode[1]))
        q0, q1, status = inverse_geometry_kernel(geometry, x0, x1)
        if status != 0.0:
            arm = int(status) - 1
            ax, ay, _, _, inner, outer = self._arm_constants[arm]
            r = math.hypot(value_of(x0) - ax, value_of(x1) - ay)
            raise ValueError(
                f"point x = ({value_of(x0):.6g}, {value_of(x1):.6g}) m is out of reach "
                f"of arm {arm + 1}: its distance {r:.6g} m to A{arm + 1}1 lies "
                f"outside the open interval ({inner:.6g}, {outer:.6g}) m")
        return [q0, q1]

    def _joint_directions(self, x0, x1) -> tuple:
        """``(cos q11, sin q11, cos q21, sin q21)`` of :meth:`inverse_geometry` at ``(x0,
        x1)`` without its ``atan2`` and ``acos`` (:func:`joint_directions_kernel`). Same
        reach check and message as the inverse geometry; scalar-generic."""
        c1, s1, c2, s2, status = joint_directions_kernel(self.geometry_kernel_constants, x0,
                                                         x1)
        if status != 0.0:
            self._joint_angles((x0, x1))  # raises, naming the point and the arm
        return c1, s1, c2, s2

    def forward_geometry_branches(self, q) -> tuple[np.ndarray, np.ndarray, bool]:
        """Both forward-geometry solutions ``(x_plus, x_minus, clamped)``.

        ``x_plus`` has assembly mode +1 (``det A > 0``), ``x_minus`` has −1. When the two
        distal circles miss each other (measurement noise near the singularity, or an
        impossible ``q``) the intersection is *clamped*: the offset from the line of
        elbows is set to zero, so both branches return the point of that line at the
        radical-axis distance ``a = (l2_1² − l2_2² + d²)/(2d)`` from elbow 1, which is the
        tangent point in the limit and the continuous extension of the two solutions.
        ``clamped`` tells that this happened. Coincident elbows raise ``ValueError``.
        """
        xp0, xp1, xm0, xm1, clamped = self.forward_geometry_scalars(*unpack2(q))
        return np.array([xp0, xp1]), np.array([xm0, xm1]), clamped

    def forward_geometry_scalars(self, q0, q1):
        """:meth:`forward_geometry_branches` on scalars:
        ``(x_plus_0, x_plus_1, x_minus_0, x_minus_1, clamped)``. One kernel,
        :func:`forward_geometry_kernel`: compiled on Python floats, as written on
        AutoDiffXd."""
        if type(q0) is float and type(q1) is float:
            kernel, geometry = _forward_geometry_on_floats, self.float_geometry_constants
        else:
            kernel, geometry = forward_geometry_kernel, self.geometry_kernel_constants
        xp0, xp1, xm0, xm1, clamped, status = kernel(geometry, q0, q1)
        if status != 0.0:
            raise ValueError(f"coincident elbows at q = ({value_of(q0)}, {value_of(q1)}): "
                             "forward geometry undefined")
        return xp0, xp1, xm0, xm1, clamped == 1.0

    def forward_geometry(self, q, assembly_mode: int) -> np.ndarray:
        """End-effector point for joint angles ``q`` in assembly mode ±1 (= sign det A)."""
        if assembly_mode not in (1, -1):
            raise ValueError(f"assembly_mode must be +1 or -1, got {assembly_mode!r}")
        checked2(q, "joint angles q [rad]")
        x_plus, x_minus, _ = self.forward_geometry_branches(q)
        return x_plus if assembly_mode == 1 else x_minus

    # ----------------------------------------------------------------- kinematics
    def arm_terms(self, x, q):
        """Scalars shared by the kinematic matrices: ``(r1x, r1y, r2x, r2y, B11, B22)`` with
        ``r_i = x − E_i`` [m] and ``B_ii`` [m²]. The per-tick fast path of the models."""
        return self.loop_closure_terms(x, q)[:6]

    def loop_closure_terms(self, x, q, x_dot=None, q_dot=None):
        """One pass over the trigonometry for the per-tick callers:
        ``(r1x, r1y, r2x, r2y, B11, B22, b1, b2)`` (``b`` = 0 without velocities)."""
        x0, x1 = unpack2(x)
        q0, q1 = unpack2(q)
        if x_dot is None:
            return self.loop_closure_scalars(x0, x1, q0, q1)
        xd0, xd1 = unpack2(x_dot)
        qd0, qd1 = unpack2(q_dot)
        return self.loop_closure_scalars(x0, x1, q0, q1, xd0, xd1, qd0, qd1)

    def loop_closure_scalars(self, x0, x1, q0, q1, xd0=None, xd1=None, qd0=None, qd1=None):
        """:meth:`loop_closure_terms` on scalars (the per-tick path of the laws):
        ``(r1x, r1y, r2x, r2y, B11, B22, b1, b2)``, ``b`` = 0 without velocities."""
        c1, s1, c2, s2, r1x, r1y, r2x, r2y, b11, b22 = self._arm_vectors(x0, x1, q0, q1)
        if xd0 is None:
            return r1x, r1y, r2x, r2y, b11, b22, 0.0, 0.0
        b1, b2 = self._velocity_bias(c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0, xd1, qd0, qd1)
        return r1x, r1y, r2x, r2y, b11, b22, b1, b2

    def _arm_vectors(self, x0, x1, q0, q1):
        """``(c1, s1, c2, s2, r1x, r1y, r2x, r2y, B11, B22)`` with ``c_i, s_i`` the cosine
        and sine of ``q_i`` and ``r_i = x − E_i`` (eq. 1)."""
        if type(q0) is float and type(q1) is float:
            return self._arm_geometry(x0, x1, _cos(q0), _sin(q0), _cos(q1), _sin(q1))
        return self._arm_geometry(x0, x1, cos(q0), sin(q0), cos(q1), sin(q1))

    def _arm_geometry(self, x0, x1, c1, s1, c2, s2):
        """:meth:`_arm_vectors` from the cosines and sines of the joint angles
        (:func:`arm_geometry_kernel`)."""
        return (c1, s1, c2, s2,
                *arm_geometry_kernel(self.geometry_kernel_constants, x0, x1, c1, s1, c2, s2))

    def _velocity_bias(self, c1, s1, c2, s2, r1x, r1y, r2x, r2y, xd0, xd1, qd0, qd1):
        """``(b1, b2)`` of eq. (26) from :meth:`_arm_vectors` and the velocities
        (:func:`velocity_bias_kernel`)."""
        return velocity_bias_kernel(self.geometry_kernel_constants, c1, s1, c2, s2, r1x, r1y,
                                    r2x, r2y, xd0, xd1, qd0, qd1)

    def kinematic_matrices(self, x, q) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the first-order loop closure ``A ẋ + B q̇ = 0`` (eq. 1)."""
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        zero = 0.0 * b11
        return np.array([[r1x, r1y], [r2x, r2y]]), np.array([[b11, zero], [zero, b22]])

    def bias_terms(self, x, q, x_dot, q_dot):
        """``(b1, b2)`` of ``A ẍ + B q̈ + b = 0`` as scalars."""
        return self.loop_closure_terms(x, q, x_dot, q_dot)[6:]

    def acceleration_bias(self, x, q, x_dot, q_dot) -> np.ndarray:
        """``b`` of the second-order loop closure ``A ẍ + B q̈ + b = 0`` (eq. 26) [m²/s²]."""
        return np.array(self.bias_terms(x, q, x_dot, q_dot))

    def joint_motion(self, x, x_dot, x_ddot=None) -> tuple[list, list, list | None]:
        """``(q, q̇, q̈)`` of an end-effector motion in one pass (the per-tick path of the
        plant's outputs and the references): inverse geometry, ``q̇ = −B⁻¹A ẋ`` and, when
        ``x_ddot`` is given, ``q̈ = −B⁻¹(A ẍ + b)``; lists of scalars. One kernel,
        :func:`joint_motion_kernel`: compiled on Python floats, as written on AutoDiffXd."""
        x0, x1 = unpack2(x)
        xd0, xd1 = unpack2(x_dot)
        xdd0, xdd1 = (0.0, 0.0) if x_ddot is None else unpack2(x_ddot)
        if type(x0) is float and type(x1) is float and type(xd0) is float \
                and type(xd1) is float and type(xdd0) is float and type(xdd1) is float:
            kernel, geometry = _joint_motion_on_floats, self.float_geometry_constants
        else:
            kernel, geometry = joint_motion_kernel, self.geometry_kernel_constants
        q0, q1, qd0, qd1, qdd0, qdd1, status = kernel(geometry, x0, x1, xd0, xd1, xdd0, xdd1)
        if status != 0.0:
            if status < 3.0:
                self._joint_angles((x0, x1))  # raises, naming the point and the arm
            b11, b22 = self._arm_vectors(x0, x1, q0, q1)[8:]
            self._check_type1(b11, b22, (x0, x1))  # raises at B_ii = 0
        return [q0, q1], [qd0, qd1], (None if x_ddot is None else [qdd0, qdd1])

    def joint_velocity(self, x, q, x_dot) -> np.ndarray:
        """``q̇ = −B⁻¹ A ẋ`` [rad/s] (defined away from Type 1)."""
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        self._check_type1(b11, b22, x)
        return np.array([-(r1x * x_dot[0] + r1y * x_dot[1]) / b11,
                         -(r2x * x_dot[0] + r2y * x_dot[1]) / b22])

    def joint_acceleration(self, x, q, x_dot, q_dot, x_ddot) -> np.ndarray:
        """``q̈ = −B⁻¹ (A ẍ + b)`` [rad/s²]."""
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        self._check_type1(b11, b22, x)
        b1, b2 = self.bias_terms(x, q, x_dot, q_dot)
        return np.array([-(r1x * x_ddot[0] + r1y * x_ddot[1] + b1) / b11,
                         -(r2x * x_ddot[0] + r2y * x_ddot[1] + b2) / b22])

    def end_effector_velocity(self, x, q, q_dot) -> np.ndarray:
        """``ẋ = −A⁻¹ B q̇`` [m/s]; raises ``ValueError`` at a Type 2 singularity, where the
        component along ``ker A`` is not determined by ``q̇``."""
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        det = r1x * r2y - r1y * r2x
        scale = (r1x * r1x + r1y * r1y + r2x * r2x + r2y * r2y)
        if abs(value_of(det)) <= 1e-12 * value_of(scale):
            raise ValueError(f"ẋ is not observable from q̇ at the Type 2 singularity "
                             f"x = {np.asarray(x, dtype=float)} (det A = {value_of(det):.3g})")
        g1, g2 = -b11 * q_dot[0], -b22 * q_dot[1]
        return np.array([(r2y * g1 - r1y * g2) / det, (r1x * g2 - r2x * g1) / det])

    def inverse_geometry_jacobian(self, x, q=None) -> np.ndarray:
        """``∂q/∂x = −B⁻¹ A`` (the IGM's Jacobian ``J``, so that ``q̇ = J ẋ``)."""
        q = self.inverse_geometry(x) if q is None else q
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        self._check_type1(b11, b22, x)
        return np.array([[-r1x / b11, -r1y / b11], [-r2x / b22, -r2y / b22]])

    # ----------------------------------------------------------------- singularities
    def type2_measures(self, x, q) -> Type2Measures:
        """det A, singular values, ``1/κ(A)``, kernel and admissible directions."""
        r1x, r1y, r2x, r2y, _, _ = self.arm_terms(x, q)
        _, e_max, e_min, c, s, det = svd_2x2(r1x, r1y, r2x, r2y)
        admissible = np.array([c, s])
        if value_of(c * r1x + s * r1y) < 0.0:  # orient from elbow 1 towards elbow 2
            admissible = -admissible
        return Type2Measures(
            det_A=det, singular_values=(e_max, e_min), inverse_condition=e_min / e_max,
            kernel_direction=np.array([-admissible[1], admissible[0]]),
            admissible_direction=admissible,
            assembly_mode=1 if value_of(det) >= 0.0 else -1)

    def type2_criterion(self, x, x_dot, q=None) -> tuple[np.ndarray, float, np.ndarray]:
        """``(row, offset, n)`` of the dynamic criterion at a Type 2 configuration ``x``
        crossed at velocity ``ẋ``: the wrench along ``n = ker A`` (unit) vanishes,
        ``nᵀ w_x = 0`` with ``w_x = M_xq q̈ + M_xx ẍ + c_x + g_x`` and ``q̈ = −B⁻¹(Aẍ + b)``
        (``nᵀ J_T2ᵀ τ_a = 0`` there, so torques and friction drop out), i.e. the affine
        condition ``row·ẍ + offset = 0`` [N] with ``row = M_xx nᵀ − nᵀM_xq B⁻¹A`` [kg] and
        ``offset = nᵀ(c_x + g_x) − nᵀM_xq B⁻¹b`` [N]. For the paper's robot ``row = m nᵀ``
        and ``offset = 0``: ``ẍ ⊥ ker A``, eq. (59)."""
        q = self.inverse_geometry(x) if q is None else q
        q_dot = self.joint_velocity(x, q, x_dot)
        r1x, r1y, r2x, r2y, b11, b22, bias1, bias2 = self.loop_closure_terms(x, q, x_dot, q_dot)
        n = self.type2_measures(x, q).kernel_direction
        terms = self.lagrangian_terms(q, q_dot)
        k1x, k1y, k2x, k2y = terms.coupling
        # nᵀ M_xq = (nᵀ column 1 of M_xq, nᵀ column 2): M_xq = M_qxᵀ has columns k_i t_i.
        nk1, nk2 = n[0] * k1x + n[1] * k1y, n[0] * k2x + n[1] * k2y
        row = np.array([terms.platform_mass * n[0] - nk1 * r1x / b11 - nk2 * r2x / b22,
                        terms.platform_mass * n[1] - nk1 * r1y / b11 - nk2 * r2y / b22])
        h1, h2 = terms.platform_bias
        offset = n[0] * h1 + n[1] * h2 - nk1 * bias1 / b11 - nk2 * bias2 / b22
        return row, offset, n

    def det_A(self, x, q=None):
        """``det A`` at ``x`` (``q`` from the inverse geometry when omitted) [m²]."""
        q = self.inverse_geometry(x) if q is None else q
        r1x, r1y, r2x, r2y, _, _ = self.arm_terms(x, q)
        return r1x * r2y - r1y * r2x

    def det_A_samples(self, x, q=None) -> np.ndarray:
        """:meth:`det_A` at every row of ``x`` (n × 2) [m²], ``q`` (n × 2) from the inverse
        geometry of the working mode when omitted: a log's thousands of samples on floats,
        through the compiled :func:`det_a_kernel` (the same floats as :meth:`det_A` row by
        row). Raises like :meth:`inverse_geometry` at the first unreachable row."""
        x = np.asarray(x, dtype=float).reshape(-1, 2).tolist()
        given = q is not None
        q = np.asarray(q, dtype=float).reshape(-1, 2).tolist() if given else [(0.0, 0.0)] * len(x)
        geometry, out = self.float_geometry_constants, np.empty(len(x))
        for k, ((x0, x1), (q0, q1)) in enumerate(zip(x, q, strict=True)):
            out[k], status = _det_a_on_floats(geometry, x0, x1, q0, q1, not given)
            if status != 0.0:
                self._joint_angles((x0, x1))  # raises, naming the point and the arm
        return out

    def assembly_mode(self, x, q=None) -> int:
        """Assembly mode ±1 = sign det A (0 exactly on the Type 2 locus)."""
        return int(np.sign(value_of(self.det_A(x, q))))

    def type1_proximity(self, x, q=None) -> float:
        """``min_i |B_ii|/(l1_i l2_i)`` = sine of the smaller proximal–distal angle
        (0 on the workspace boundary, a Type 1 singularity)."""
        q = self.inverse_geometry(x) if q is None else q
        _, _, _, _, b11, b22 = self.arm_terms(x, q)
        (l1a, l1b), (l2a, l2b) = self.proximal_lengths, self.distal_lengths
        return min(abs(value_of(b11)) / (l1a * l2a), abs(value_of(b22)) / (l1b * l2b))

    def is_type1(self, x, q=None, tolerance: float = 1e-9) -> bool:
        return self.type1_proximity(x, q) <= tolerance

    def _check_type1(self, b11, b22, x, margin: float = 0.0):
        """Raise ``Type1SingularityError`` when ``|B_ii|/(l1_i l2_i) ≤ margin``."""
        if type(b11) is float and type(b22) is float:  # fast exit, same test
            scale_a, scale_b = self._type1_scales
            p1, p2 = abs(b11) / scale_a, abs(b22) / scale_b
            if (p1 if p1 < p2 else p2) > margin:
                return
        (l1a, l1b), (l2a, l2b) = self.proximal_lengths, self.distal_lengths
        proximity = min(abs(value_of(b11)) / (l1a * l2a), abs(value_of(b22)) / (l1b * l2b))
        if proximity <= margin:
            raise Type1SingularityError(
                f"Type 1 singularity (workspace boundary) at x = "
                f"{np.asarray([value_of(v) for v in x])} m: sin(proximal, distal) = "
                f"{proximity:.3g}, limit {margin:.3g} (B = diag({value_of(b11):.3g}, "
                f"{value_of(b22):.3g}) m²)")

    def type2_locus(self, samples: int = 2000) -> list[np.ndarray]:
        """Sampled Type 2 locus of the robot's working mode, as polylines (n×2 arrays).

        On the locus both distal links lie on one line, so the elbows are
        ``l2_1 + l2_2`` (links stretched) or ``|l2_1 − l2_2|`` (folded) apart; for each
        ``q11`` both solutions ``q21`` are found and kept when the inverse geometry of the
        working mode returns that very configuration. With equal distal lengths the folded
        branch is the elbows coinciding, possible only at the intersections ``E`` of the
        two proximal circles: there every point of the circle of radius ``l2`` about ``E``
        has the same ``q`` (the folded distal pair swings freely about the common elbow,
        ``ker A`` is the circle's tangent); the arcs the working mode reaches are kept.
        """
        l2a, l2b = self.distal_lengths
        (a2x, a2y) = self.base_joints[1]
        l1b = self.proximal_lengths[1]
        polylines = []
        for gap, sign_along in ((l2a + l2b, 1.0), (abs(l2a - l2b), -1.0)):
            if gap < 1e-12:
                polylines.extend(self._coincident_elbow_locus(samples))
                continue
            for branch in (1.0, -1.0):
                points = []
                for q1 in np.linspace(-math.pi, math.pi, samples):
                    e1 = self.elbows((q1, 0.0))[0]
                    vx, vy = e1[0] - a2x, e1[1] - a2y
                    dist = math.hypot(vx, vy)
                    c = (l1b * l1b + dist * dist - gap * gap) / (2.0 * l1b * dist)
                    if dist < 1e-12 or abs(c) > 1.0:
                        points.append(None)
                        continue
                    q2 = math.atan2(vy, vx) + branch * math.acos(c)
                    e2 = self.elbows((q1, q2))[1]
                    ux, uy = (e2[0] - e1[0]) / gap, (e2[1] - e1[1]) / gap
                    x = np.array([e1[0] + sign_along * l2a * ux, e1[1] + sign_along * l2a * uy])
                    try:
                        q_igm = self.inverse_geometry(x)
                    except ValueError:
                        points.append(None)
                        continue
                    mismatch = np.abs(np.angle(np.exp(1j * (q_igm - (q1, q2)))))
                    points.append(x if mismatch.max() < 1e-6 else None)
                polylines.extend(_split_polylines(points))
        return polylines

    def _coincident_elbow_locus(self, samples: int) -> list[np.ndarray]:
        """The folded Type 2 branch of equal distal links (:meth:`type2_locus`): arcs of
        the circles of radius ``l2`` about the points where the elbows can coincide."""
        (a1x, a1y), (a2x, a2y) = self.base_joints
        (l1a, l1b), l2 = self.proximal_lengths, self.distal_lengths[0]
        dx, dy = a2x - a1x, a2y - a1y
        d = math.hypot(dx, dy)
        along = (l1a * l1a - l1b * l1b + d * d) / (2.0 * d)
        if d < 1e-12 or l1a * l1a - along * along <= 0.0:
            return []
        height = math.sqrt(l1a * l1a - along * along)
        polylines = []
        for side in (1.0, -1.0):
            ex = a1x + (along * dx - side * height * dy) / d
            ey = a1y + (along * dy + side * height * dx) / d
            q = np.array([math.atan2(ey - a1y, ex - a1x), math.atan2(ey - a2y, ex - a2x)])
            points = []
            for angle in np.linspace(-math.pi, math.pi, samples):
                x = np.array([ex + l2 * math.cos(angle), ey + l2 * math.sin(angle)])
                try:
                    q_igm = self.inverse_geometry(x)
                except ValueError:
                    points.append(None)
                    continue
                mismatch = np.abs(np.angle(np.exp(1j * (q_igm - q))))
                points.append(x if mismatch.max() < 1e-6 else None)
            polylines.extend(_split_polylines(points))
        return polylines

    def workspace_boundary(self, samples: int = 720) -> list[np.ndarray]:
        """Type 1 boundaries as polylines: arcs of each arm's reach circles
        (``|x − A_i1| = l1_i ± l2_i``) lying inside the other arm's annulus."""
        polylines = []
        for arm in (0, 1):
            cx, cy = self.base_joints[arm]
            other = 1 - arm
            ox, oy = self.base_joints[other]
            inner_o, outer_o = self.reach_limits(other)
            for radius in self.reach_limits(arm):
                if radius < 1e-12:
                    continue
                points = []
                for angle in np.linspace(-math.pi, math.pi, samples):
                    px, py = cx + radius * math.cos(angle), cy + radius * math.sin(angle)
                    r = math.hypot(px - ox, py - oy)
                    points.append(np.array([px, py]) if inner_o <= r <= outer_o else None)
                polylines.extend(_split_polylines(points))
        return polylines

    # ----------------------------------------------------------------- dynamics
    def friction_torque(self, q_dot, smoothing_velocity: float | None = None) -> np.ndarray:
        """Friction (eq. 58) [N·m]: ``f_c ⊙ sign(q̇) + f_off``. ``smoothing_velocity``
        ``v > 0`` replaces ``sign`` by ``tanh(q̇/v)``; ``0`` keeps the exact sign; ``None``
        uses :attr:`friction_smoothing_velocity`."""
        checked2(q_dot, "joint velocities q̇ [rad/s]")
        return np.array(self.friction_terms(q_dot, smoothing_velocity))

    def friction_terms(self, q_dot, smoothing_velocity: float | None = None):
        """:meth:`friction_torque` as a tuple of two scalars."""
        qd0, qd1 = unpack2(q_dot)
        return self.friction_scalars(qd0, qd1, smoothing_velocity)

    def friction_scalars(self, qd0, qd1, smoothing_velocity=None):
        """:meth:`friction_torque` of the joint rates ``qd0, qd1`` as two scalars (the
        per-tick path of the laws; :func:`friction_kernel`, compiled on Python floats)."""
        v = self.friction_smoothing_velocity if smoothing_velocity is None else smoothing_velocity
        if type(qd0) is float and type(qd1) is float:
            return _friction_on_floats(self.float_dynamics_constants, qd0, qd1, float(v))
        return friction_kernel(self.dynamics_kernel_constants, qd0, qd1, float(v))

    def lagrangian_terms(self, q, q_dot) -> LagrangianTerms:
        """The (q, x) Lagrangian's terms at joint angles ``q`` and rates ``q̇`` (module
        docstring): the tree's equations ``τ + Bᵀλ = M_qq q̈ + M_qx ẍ + g_q + f`` and
        ``Aᵀλ = M_xq q̈ + M_xx ẍ + c_x + g_x``. See :class:`LagrangianTerms`."""
        q0, q1 = unpack2(q)
        qd0, qd1 = unpack2(q_dot)
        return self.lagrangian_scalars(q0, q1, qd0, qd1)

    def lagrangian_scalars(self, q0, q1, qd0, qd1) -> LagrangianTerms:
        """:meth:`lagrangian_terms` on scalars (the per-tick path)."""
        mq1, mq2, k1, k2, m_xx, n1, n2, m_g, gx, gy = self._dynamics_constants
        if type(q0) is float and type(q1) is float:
            c1, s1, c2, s2 = _cos(q0), _sin(q0), _cos(q1), _sin(q1)
        else:
            c1, s1, c2, s2 = cos(q0), sin(q0), cos(q1), sin(q1)
        w1, w2 = k1 * qd0 * qd0, k2 * qd1 * qd1
        return LagrangianTerms(
            joint_inertia=(mq1, mq2),
            coupling=(-k1 * s1, k1 * c1, -k2 * s2, k2 * c2),
            platform_mass=m_xx,
            platform_bias=(-w1 * c1 - w2 * c2 - m_g * gx, -w1 * s1 - w2 * s2 - m_g * gy),
            joint_gravity=(-n1 * (-gx * s1 + gy * c1), -n2 * (-gx * s2 + gy * c2)))

    def mass_matrix(self, x, q=None) -> np.ndarray:
        """Inertia in end-effector coordinates [kg], ``M = M_xx I + Jᵀ M_qq J + Jᵀ M_qx +
        M_xq J`` with ``J = −B⁻¹A`` (paper's robot: ``m I + Jᵀ Z J``); positive definite away
        from Type 1, regular through Type 2."""
        q = self.inverse_geometry(x) if q is None else q
        jac = self.inverse_geometry_jacobian(x, q)
        terms = self.lagrangian_terms(q, (0.0, 0.0))
        k = np.array(terms.coupling).reshape(2, 2)
        return (terms.platform_mass * np.eye(2) + jac.T @ np.diag(terms.joint_inertia) @ jac
                + jac.T @ k + k.T @ jac)

    def forward_dynamics(self, x, x_dot, tau, type1_margin: float = 0.0) -> np.ndarray:
        """End-effector acceleration ``ẍ`` [m/s²] for joint torques ``tau`` [N·m]:
        ``M ẍ = Jᵀ(τ − f − g_q) + (Jᵀ M_qq + M_xq) B⁻¹ b − c_x − g_x`` (module docstring;
        paper's robot: ``(m I + Jᵀ Z J) ẍ = Jᵀ(τ − f) + Jᵀ Z B⁻¹ b``) with the smoothed
        friction.

        Regular through Type 2 singularities. Raises :class:`Type1SingularityError` at a
        Type 1 singularity (``B_ii = 0``, or within ``type1_margin`` of it, measured as in
        :meth:`type1_proximity`), where end-effector coordinates break down.
        """
        x0, x1 = checked2(x, "end-effector position x [m]")
        xd0, xd1 = checked2(x_dot, "end-effector velocity ẋ [m/s]")
        tau0, tau1 = checked2(tau, "joint torques τ [N·m]")
        return np.array(self.forward_dynamics_scalars(x0, x1, xd0, xd1, tau0, tau1,
                                                      type1_margin))

    def forward_dynamics_scalars(self, x0, x1, xd0, xd1, tau0, tau1, type1_margin=0.0):
        """:meth:`forward_dynamics` on scalars, ``(ẍ0, ẍ1)``: the per-step path of the
        plant, whose state and input are finite by construction (no input checks, no
        array). One kernel, :func:`end_effector_acceleration_kernel`: compiled on Python
        floats (:mod:`models.compiled`), as written on ``AutoDiffXd``."""
        if type(x0) is float and type(x1) is float and type(xd0) is float \
                and type(xd1) is float and type(tau0) is float and type(tau1) is float:
            kernel = _end_effector_acceleration_on_floats
            geometry, dynamics = self.float_geometry_constants, self.float_dynamics_constants
        else:
            kernel = end_effector_acceleration_kernel
            geometry, dynamics = self.geometry_kernel_constants, self.dynamics_kernel_constants
        xdd0, xdd1, status = kernel(geometry, dynamics, x0, x1, xd0, xd1, tau0, tau1,
                                    type1_margin)
        if status == 0.0:
            return xdd0, xdd1
        if status < 3.0:
            self._joint_angles((x0, x1))  # raises, naming the point and the arm
        _, _, _, _, _, _, _, _, b11, b22 = self._arm_geometry(
            x0, x1, *self._joint_directions(x0, x1))
        self._check_type1(b11, b22, (x0, x1), type1_margin)  # raises, naming the margin
        raise AssertionError("unreachable: the kernel and the checks disagree")

    def inverse_dynamics(self, x, x_dot, x_ddot, smoothing_velocity: float | None = None):
        """Classical inverse dynamics (eq. 12) [N·m] for a planned end-effector motion:
        ``τ = τ_a − Bᵀλ`` with ``Aᵀλ = w_x``, the tree's terms ``τ_a = M_qq q̈ + M_qx ẍ +
        g_q + f(q̇)`` and ``w_x = M_xq q̈ + M_xx ẍ + c_x + g_x`` (paper's robot, eq. 56:
        ``τ = Z q̈ + f − Bᵀλ``, ``Aᵀλ = m ẍ``). Undefined on the Type 2 locus unless the
        criterion holds; this form divides by ``det A`` and raises there."""
        checked2(x_dot, "end-effector velocity ẋ [m/s]")
        checked2(x_ddot, "end-effector acceleration ẍ [m/s²]")
        q = self.inverse_geometry(x)
        q_dot = self.joint_velocity(x, q, x_dot)
        q_ddot = self.joint_acceleration(x, q, x_dot, q_dot, x_ddot)
        r1x, r1y, r2x, r2y, b11, b22 = self.arm_terms(x, q)
        det = r1x * r2y - r1y * r2x
        if value_of(det) == 0.0:
            raise ValueError(f"classical inverse dynamics is undefined on the Type 2 locus "
                             f"(det A = 0 at x = {np.asarray(x, dtype=float)})")
        terms = self.lagrangian_terms(q, q_dot)
        (mq1, mq2), (t1x, t1y, t2x, t2y) = terms.joint_inertia, terms.coupling
        m_xx, (h1, h2), (gq1, gq2) = terms.platform_mass, terms.platform_bias, terms.joint_gravity
        w1 = t1x * q_ddot[0] + t2x * q_ddot[1] + m_xx * x_ddot[0] + h1
        w2 = t1y * q_ddot[0] + t2y * q_ddot[1] + m_xx * x_ddot[1] + h2
        # λ = A⁻ᵀ w.
        lam1, lam2 = (r2y * w1 - r2x * w2) / det, (r1x * w2 - r1y * w1) / det
        f1, f2 = self.friction_terms(q_dot, smoothing_velocity)
        return np.array([mq1 * q_ddot[0] + t1x * x_ddot[0] + t1y * x_ddot[1] + gq1 + f1
                         - b11 * lam1,
                         mq2 * q_ddot[1] + t2x * x_ddot[0] + t2y * x_ddot[1] + gq2 + f2
                         - b22 * lam2])

    def kinetic_energy(self, x, x_dot):
        """``½ ẋᵀ M ẋ`` [J]."""
        x_dot = np.asarray(x_dot)
        return 0.5 * x_dot @ self.mass_matrix(x) @ x_dot

    def potential_energy(self, x, q=None):
        """Gravity's potential ``V = −gᵀ Σ_bodies m p_c`` [J] (zero at the base-joint level
        for ``g`` along −y; 0 without gravity)."""
        q = self.inverse_geometry(x) if q is None else q
        (a1x, a1y), (a2x, a2y) = self.base_joints
        gx, gy = self.gravity
        total = 0.0 * x[0]
        elbows = self.elbows(q)
        for arm, (ax, ay) in enumerate(((a1x, a1y), (a2x, a2y))):
            m1, d1 = self.proximal_masses[arm], self.proximal_com_distances[arm]
            m2, rho = (self.distal_masses[arm],
                       self.distal_com_distances[arm] / self.distal_lengths[arm])
            ux, uy = cos(q[arm]), sin(q[arm])
            ex, ey = elbows[arm]
            px = m1 * (ax + d1 * ux) + m2 * ((1.0 - rho) * ex + rho * x[0])
            py = m1 * (ay + d1 * uy) + m2 * ((1.0 - rho) * ey + rho * x[1])
            total = total - (gx * px + gy * py)
        return total - self.end_effector_mass * (gx * x[0] + gy * x[1])


def _split_polylines(points) -> list[np.ndarray]:
    """Split a sampled curve with gaps (``None``) into polylines of at least 2 points."""
    polylines, current = [], []
    for p in list(points) + [None]:
        if p is None:
            if len(current) >= 2:
                polylines.append(np.array(current))
            current = []
        else:
            current.append(p)
    return polylines
