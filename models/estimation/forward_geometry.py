"""End-effector state from joint encoders: the five-bar's forward geometric model selected
by assembly mode, and the velocity with its unobservable kernel component.

Branch selection: the two forward-geometry solutions merge on the Type 2 locus. Choosing
the solution nearest the *previous estimate* fails there (the old branch stays closest
and the estimate mirrors back); the estimator chooses the solution nearest a
*prediction* ``x_a + (t − t_a) ẋ_a``, whose side of the locus tells whether the robot has
crossed. The anchor ``(x_a, ẋ_a, t_a)`` is the last estimate whose two solutions were at
least an ambiguity distance apart: with quantized encoders the solutions near the locus
never quite merge (they stay about ``sqrt(2 l2 δ)`` apart for an elbow error ``δ``), and
a prediction re-anchored on the chosen branch at every sample would advance by less than
that gap per sample and snap back to the old branch.

Calibration error widens that gap. The model's branches merge where *its* distal circles
are tangent, at the locus margin ``δ(q) = min(l2₁ + l2₂ − d, d − |l2₁ − l2₂|) = 0``
(``d = |E₂ − E₁|``, the elbows ``E_i = A_i + l1_i (cos q_i, sin q_i)``); the robot's
merge where the true geometry's do. With each base-joint coordinate and each link
length within ``g`` [m] of the model's and each encoder zero within ``o`` [rad], each
elbow moves by at most ``√2 g + g + l1_i o`` and ``l2₁ + l2₂`` by at most ``2g``, so

    ``|δ_true(q) − δ_model(q)| ≤ 4g + 2√2 g + (l1₁ + l1₂) o``                          (G)

(:func:`locus_margin_tolerance`). A robot crossing its locus therefore shows the model's
branches no closer than the separation at ``δ_model`` equal to that bound
(:func:`branch_separation_at_margin`; about ``2 sqrt(l2 δ)``: 23 mm for ``g = 0.2`` mm,
``o = 0.05°`` on the paper's robot), and an ambiguity distance below it lets the
prediction, re-anchored at every sample, follow the branch that bounces off the model's
locus while the robot goes through its own.

Velocity: ``A ẋ = −B q̇`` determines ``ẋ`` except, near the locus, its component along the
kernel direction ``v2`` of ``A`` (``v2ᵀẋ = u2ᵀ(−B q̇)/e2`` divides by the vanishing singular
value ``e2``). That component is taken from a reference velocity ``ẋ_r`` and blended with
``σ(1/κ, ε)`` of eq. (39): ``v2ᵀẋ = σ · u2ᵀ(−Bq̇)/e2 + (1 − σ) · v2ᵀẋ_r``. The reference is
the previous estimate (the free motion along ``ker A`` keeps its velocity) or the desired
velocity (paper §3.4: valid while tracking is reliable); see
:class:`blocks.state_estimator.FiveBarStateEstimator`. Scalar-generic (float, AutoDiffXd).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from models.compiled import all_floats, float_kernel
from models.control.generic import proximity_blend_kernel
from models.mechanisms.five_bar import (
    FiveBar,
    arm_geometry_kernel,
    elbows_kernel,
    forward_geometry_kernel,
)
from models.scalar import cos, sin, sqrt, svd_2x2_kernel, unpack2, value_of

#: Where the velocity component along ``ker A`` comes from near the locus: ``held`` (the
#: previous estimate's) or ``desired`` (the reference's, paper §3.4).
KERNEL_VELOCITY_SOURCES = ("held", "desired")


class BranchChoice(NamedTuple):
    """The forward-geometry solution chosen by :func:`select_branch`.

    ``position`` [m] (2,); ``assembly_mode`` ±1; ``clamped``: the distal circles missed
    each other (both branches are the tangent point); ``separation`` [m]: the distance
    between the two solutions, ``2h``, which vanishes on the Type 2 locus. Below the
    resolution the encoders give it near the locus (square-root sensitivity: an elbow
    error ``δ`` moves the solutions by about ``sqrt(2 l2 δ)``) the choice is ambiguous.
    """

    position: np.ndarray
    assembly_mode: int
    clamped: bool
    separation: float


def branch_choice_kernel(geometry, q0, q1, p0, p1):
    """Kernel (:mod:`models.compiled`) of :func:`select_branch`: ``(x0, x1, mode, clamped,
    separation, status)`` of the forward-geometry solution nearest the prediction ``p``
    (``status`` the forward geometry's: 1 where the elbows coincide). Clamped (the distal
    circles miss each other, both branches the tangent point): the side of the elbows'
    line the prediction is on decides (sign of det A at the prediction), not a tie-break
    towards +1. ``geometry``: the robot's
    :attr:`~models.mechanisms.five_bar.FiveBar.geometry_kernel_constants`."""
    xp0, xp1, xm0, xm1, clamped, status = forward_geometry_kernel(geometry, q0, q1)
    if status != 0.0:
        return xp0, xp1, 0.0, clamped, 0.0, status
    if clamped == 1.0:
        e1x, e1y, e2x, e2y = elbows_kernel(geometry, cos(q0), sin(q0), cos(q1), sin(q1))
        side = (e2x - e1x) * (p1 - e1y) - (e2y - e1y) * (p0 - e1x)
        return xp0, xp1, 1.0 if side >= 0.0 else -1.0, 1.0, 0.0 * side, 0.0
    dx, dy = xp0 - xm0, xp1 - xm1
    separation = sqrt(dx * dx + dy * dy)
    d_plus = (xp0 - p0) ** 2 + (xp1 - p1) ** 2
    d_minus = (xm0 - p0) ** 2 + (xm1 - p1) ** 2
    if d_plus <= d_minus:
        return xp0, xp1, 1.0, 0.0, separation, 0.0
    return xm0, xm1, -1.0, 0.0, separation, 0.0


_branch_choice_on_floats = float_kernel(branch_choice_kernel)


def locus_margin_tolerance(robot: FiveBar, *, geometry: float, encoder_offset: float) -> float:
    """(G) of the module docstring [m]: the largest change of the locus margin ``δ(q)``
    when each base-joint coordinate and each link length of ``robot`` is off by at most
    ``geometry`` [m] and each encoder zero by at most ``encoder_offset`` [rad]."""
    if not (geometry >= 0.0 and encoder_offset >= 0.0):
        raise ValueError(f"geometry = {geometry} m and encoder_offset = {encoder_offset} rad "
                         "must be ≥ 0")
    l1 = sum(float(v) for v in robot.proximal_lengths)
    return float((4.0 + 2.0 * math.sqrt(2.0)) * geometry + l1 * encoder_offset)


def calibration_position_error(robot: FiveBar, x, q, *, geometry: float,
                               encoder_offset: float) -> float:
    """The largest change [m], to first order, of the forward-geometry point ``x`` of the
    joints ``q`` when each base-joint coordinate and link length is off by at most
    ``geometry`` [m] and each encoder zero by at most ``encoder_offset`` [rad]: the loop
    closures ``|x − E_i|² = l2_i²`` give ``r_iᵀ dx = r_iᵀ dE_i + l2_i dl2_i`` (``r_i = x −
    E_i``, the rows of ``A``), with ``|r_iᵀ dE_i| ≤ l2_i (√2 g + g + l1_i o)``, so ``|dx| ≤
    |(l2_i ((2 + √2) g + l1_i o))_i| / σ_min(A)``. It grows without bound at the Type 2
    locus, where ``A`` loses rank."""
    if not (geometry >= 0.0 and encoder_offset >= 0.0):
        raise ValueError(f"geometry = {geometry} m and encoder_offset = {encoder_offset} rad "
                         "must be ≥ 0")
    if geometry == 0.0 and encoder_offset == 0.0:
        return 0.0
    a_matrix, _ = robot.kinematic_matrices(x, q)
    smallest = float(np.linalg.svd(np.asarray(a_matrix, float), compute_uv=False)[-1])
    rows = [float(l2) * ((2.0 + math.sqrt(2.0)) * geometry + float(l1) * encoder_offset)
            for l1, l2 in zip(robot.proximal_lengths, robot.distal_lengths, strict=True)]
    return math.inf if smallest == 0.0 else math.hypot(*rows) / smallest


def branch_separation_at_margin(robot: FiveBar, margin: float) -> float:
    """The distance [m] between the two forward-geometry solutions where the locus margin
    is ``margin`` [m] on the aligned side (elbows ``d = l2₁ + l2₂ − margin`` apart): twice
    the height ``h`` of the triangle of sides ``l2₁``, ``l2₂``, ``d`` (``2 sqrt(l2 δ)`` near
    the locus for equal distal links). Beyond the folded side's reach, the largest."""
    a, b = (float(v) for v in robot.distal_lengths)
    d = max(a + b - float(margin), abs(a - b), 1e-300)
    along = (d * d + a * a - b * b) / (2.0 * d)
    return float(2.0 * math.sqrt(max(a * a - along * along, 0.0)))


def _coincident_elbows(q0, q1):
    return ValueError(f"coincident elbows at q = ({value_of(q0)}, {value_of(q1)}): "
                      "forward geometry undefined")


def select_branch(robot: FiveBar, q, prediction) -> BranchChoice:
    """The forward-geometry solution nearest ``prediction`` (one kernel,
    :func:`branch_choice_kernel`: compiled on Python floats, as written on AutoDiffXd;
    the prediction enters by its value)."""
    q0, q1 = unpack2(q)
    p0, p1 = value_of(prediction[0]), value_of(prediction[1])
    if all_floats((q0, q1)):
        kernel, geometry = _branch_choice_on_floats, robot.float_geometry_constants
    else:
        kernel, geometry = branch_choice_kernel, robot.geometry_kernel_constants
    x0, x1, mode, clamped, separation, status = kernel(geometry, q0, q1, p0, p1)
    if status != 0.0:
        raise _coincident_elbows(q0, q1)
    return BranchChoice(np.array([x0, x1]), int(mode), clamped == 1.0, value_of(separation))


def velocity_estimate_kernel(geometry, x0, x1, q0, q1, qd0, qd1, reference0, reference1,
                             epsilon):
    """Kernel (:mod:`models.compiled`) of :func:`end_effector_velocity_estimate`:
    ``(ẋ0, ẋ1, σ)``. With ``A = U Σ Vᵀ`` at ``(x, q)`` and ``A ẋ = g = −B q̇``: along ``v1``
    ``v1ᵀẋ = v1ᵀAᵀg/e1²``; along the kernel direction ``v2`` the blend
    ``σ v2ᵀAᵀg/e2² + (1 − σ) v2ᵀẋ_ref`` with ``σ = σ(e2/e1, ε)`` (eq. 39), so no division by
    ``e2`` where ``σ = 0``. ``geometry``: the robot's
    :attr:`~models.mechanisms.five_bar.FiveBar.geometry_kernel_constants`."""
    r1x, r1y, r2x, r2y, b11, b22 = arm_geometry_kernel(geometry, x0, x1, cos(q0), sin(q0),
                                                       cos(q1), sin(q1))
    g1, g2 = -b11 * qd0, -b22 * qd1  # A ẋ = g
    e1_sq, e1, e2, c, s, _ = svd_2x2_kernel(r1x, r1y, r2x, r2y)
    sigma = proximity_blend_kernel(e2 / e1, epsilon)  # eq. (39)
    # Aᵀ g in the right singular basis: v_iᵀ Aᵀ g = e_i u_iᵀ g.
    h1, h2 = r1x * g1 + r2x * g2, r1y * g1 + r2y * g2
    along_v1 = (c * h1 + s * h2) / e1_sq
    along_v2 = -s * reference0 + c * reference1
    if sigma > 0.0:
        observed = (-s * h1 + c * h2) / (e2 * e2)
        along_v2 = sigma * observed + (1.0 - sigma) * along_v2
    return c * along_v1 - s * along_v2, s * along_v1 + c * along_v2, sigma


_velocity_estimate_on_floats = float_kernel(velocity_estimate_kernel)


def end_effector_estimate_kernel(geometry, q0, q1, qd0, qd1, p0, p1, reference0, reference1,
                                 epsilon):
    """Kernel (:mod:`models.compiled`) of :func:`end_effector_estimate`: ``(x0, x1, ẋ0,
    ẋ1, mode, separation, status)``, :func:`branch_choice_kernel` then
    :func:`velocity_estimate_kernel` at the chosen point."""
    x0, x1, mode, _, separation, status = branch_choice_kernel(geometry, q0, q1, p0, p1)
    if status != 0.0:
        return x0, x1, 0.0, 0.0, mode, separation, status
    x_dot0, x_dot1, _ = velocity_estimate_kernel(geometry, x0, x1, q0, q1, qd0, qd1,
                                                 reference0, reference1, epsilon)
    return x0, x1, x_dot0, x_dot1, mode, separation, 0.0


_end_effector_estimate_on_floats = float_kernel(end_effector_estimate_kernel)


def end_effector_estimate(robot: FiveBar, q, q_dot, prediction, x_dot_reference,
                          epsilon: float) -> tuple:
    """``(x0, x1, ẋ0, ẋ1, mode, separation)``: :func:`select_branch` at ``prediction``
    then :func:`end_effector_velocity_estimate` at the chosen point, in one kernel
    (:func:`end_effector_estimate_kernel`; the estimator's per-tick call). ``mode`` is
    ±1.0, ``separation`` [m] as in :class:`BranchChoice`."""
    scalars = (*unpack2(q), *unpack2(q_dot), value_of(prediction[0]),
               value_of(prediction[1]), *unpack2(x_dot_reference))
    if all_floats(scalars):
        kernel, geometry = _end_effector_estimate_on_floats, robot.float_geometry_constants
    else:
        kernel, geometry = end_effector_estimate_kernel, robot.geometry_kernel_constants
    *estimate, status = kernel(geometry, *scalars, float(epsilon))
    if status != 0.0:
        raise _coincident_elbows(scalars[0], scalars[1])
    return tuple(estimate)


def end_effector_velocity_estimate(robot: FiveBar, x, q, q_dot, x_dot_reference,
                                   epsilon: float) -> tuple[np.ndarray, float]:
    """``(ẋ, σ)``: the end-effector velocity from ``q̇``, its kernel component blended with
    the reference velocity's by ``σ(1/κ(A), ε)``. ``σ = 1`` is ``−A⁻¹Bq̇`` exactly. One
    kernel, :func:`velocity_estimate_kernel`: compiled on Python floats, as written on
    AutoDiffXd."""
    scalars = (*unpack2(x), *unpack2(q), *unpack2(q_dot), *unpack2(x_dot_reference))
    if all_floats(scalars):
        kernel, geometry = _velocity_estimate_on_floats, robot.float_geometry_constants
    else:
        kernel, geometry = velocity_estimate_kernel, robot.geometry_kernel_constants
    x_dot0, x_dot1, sigma = kernel(geometry, *scalars, float(epsilon))
    return np.array([x_dot0, x_dot1]), sigma


def quantize_angle(angle, counts_per_revolution: int):
    """One encoder reading: ``Δ round(q/Δ)`` with ``Δ = 2π/counts`` (0 counts: ``q``
    itself). Scalar-generic: on AutoDiffXd the reading of the value, with zero
    derivatives."""
    if counts_per_revolution == 0:
        return angle
    step = 2.0 * math.pi / counts_per_revolution
    # round() is NumPy's round half to even, exact as an integer; on Python floats it is
    # ten times faster than np.round on a scalar.
    return step * round(value_of(angle) / step) + 0.0 * angle


def quantize_angles(q, counts_per_revolution: int):
    """Encoder quantization of every angle of ``q`` (:func:`quantize_angle`), as an array
    (0 counts = ideal: ``q`` itself)."""
    if counts_per_revolution == 0:
        return q
    return np.array([quantize_angle(v, counts_per_revolution) for v in q])
