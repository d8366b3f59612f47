"""End-effector state from joint encoders: the five-bar's forward geometric model selected
by assembly mode, and the velocity with its unobservable kernel component (DESIGN.md §5).

Branch selection: the two forward-geometry solutions merge on the Type 2 locus. Choosing
the solution nearest the *previous estimate* fails there (the old branch stays closest
and the estimate mirrors back); the estimator chooses the solution nearest the
*prediction* ``x_prev + Δt ẋ_prev``, whose side of the locus tells whether the robot has
crossed.

Velocity: ``A ẋ = −B q̇`` determines ``ẋ`` except, near the locus, its component along the
kernel direction ``v2`` of ``A`` (``v2ᵀẋ = u2ᵀ(−B q̇)/e2`` divides by the vanishing singular
value ``e2``). That component is taken from the desired end-effector velocity (paper §3.4:
valid while tracking is reliable) and blended with ``σ(1/κ, ε)`` of eq. (39):
``v2ᵀẋ = σ · u2ᵀ(−Bq̇)/e2 + (1 − σ) · v2ᵀẋ_d``. Scalar-generic (float, AutoDiffXd).
"""

from __future__ import annotations

import numpy as np

from models.five_bar import FiveBar
from models.parallel_robot import proximity_blend
from models.scalar import sqrt, symmetric_2x2_eigen, unpack2, value_of


def select_branch(robot: FiveBar, q, prediction) -> tuple[np.ndarray, int, bool]:
    """The forward-geometry solution nearest ``prediction``: ``(x, assembly_mode, clamped)``."""
    xp0, xp1, xm0, xm1, clamped = robot.forward_geometry_scalars(*unpack2(q))
    p0, p1 = value_of(prediction[0]), value_of(prediction[1])
    d_plus = (value_of(xp0) - p0) ** 2 + (value_of(xp1) - p1) ** 2
    d_minus = (value_of(xm0) - p0) ** 2 + (value_of(xm1) - p1) ** 2
    if d_plus <= d_minus:
        return np.array([xp0, xp1]), 1, clamped
    return np.array([xm0, xm1]), -1, clamped


def end_effector_velocity_estimate(robot: FiveBar, x, q, q_dot, x_dot_desired,
                                   epsilon: float) -> tuple[np.ndarray, float]:
    """``(ẋ, σ)``: the end-effector velocity from ``q̇``, its kernel component blended with
    the desired velocity's by ``σ(1/κ(A), ε)``. ``σ = 1`` is ``−A⁻¹Bq̇`` exactly."""
    r1x, r1y, r2x, r2y, b11, b22, _, _ = robot.loop_closure_terms(x, q)
    g1, g2 = -b11 * q_dot[0], -b22 * q_dot[1]  # A ẋ = g
    lam_max, _, (c, s) = symmetric_2x2_eigen(r1x * r1x + r2x * r2x, r1x * r1y + r2x * r2y,
                                             r1y * r1y + r2y * r2y)
    e1_sq = lam_max
    e1 = sqrt(e1_sq)
    det = r1x * r2y - r1y * r2x
    e2 = (det if value_of(det) >= 0.0 else -det) / e1
    sigma = proximity_blend(e2 / e1, epsilon)
    # Aᵀ g in the right singular basis: v_iᵀ Aᵀ g = e_i u_iᵀ g.
    h1, h2 = r1x * g1 + r2x * g2, r1y * g1 + r2y * g2
    along_v1 = (c * h1 + s * h2) / e1_sq
    along_v2 = -s * x_dot_desired[0] + c * x_dot_desired[1]
    if value_of(sigma) > 0.0:
        observed = (-s * h1 + c * h2) / (e2 * e2)
        along_v2 = sigma * observed + (1.0 - sigma) * along_v2
    return np.array([c * along_v1 - s * along_v2, s * along_v1 + c * along_v2]), sigma


def quantize_angles(q, counts_per_revolution: int):
    """Encoder quantization: ``Δ round(q/Δ)`` with ``Δ = 2π/counts`` (0 counts = ideal)."""
    if counts_per_revolution == 0:
        return q
    step = 2.0 * np.pi / counts_per_revolution
    return np.array([step * np.round(value_of(v) / step) + 0.0 * v for v in q])
