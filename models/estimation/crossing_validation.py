"""Validate a Type 2 crossing from proprioception only: encoders and the commanded torque.

The two forward-geometry branches ``x₊(q)``, ``x₋(q)`` of the same joint angles are two
joint-space dynamic models of the same joints: the end-effector's mass (and, on the
general robot, the distal links') sits at mirrored points, so under the torque the
controller actually commanded the two branches predict different joint accelerations

    a_h = −B_h⁻¹(A_h ẍ_h + b_h),   ẍ_h = FD(x_h, ẋ_h, τ),   ẋ_h = −A_h⁻¹B_h q̇           (1)

(``FD`` the robot's forward dynamics, :meth:`FiveBar.forward_dynamics`, including its
friction; ``b_h`` the bias of ``A ẍ + B q̈ + b = 0``). ``a_h`` is affine in ``τ``: its
Jacobian is the branch's joint-space inverse mass ``M_h⁻¹`` (for the paper's robot
``M_h = Z + m K_hᵀK_h``, ``K_h = −A_h⁻¹B_h``; :func:`point_mass_joint_acceleration` is that
closed form, a second route the tests compare). The measured joints obey one of them. The
prediction does not use the estimator's branch choice: it is a cue independent of the
kinematic guess.

Statistic. Encoders give quantized angles ``q_k`` (step ``δ = 2π/counts``) every ``T``.
A second difference of positions over a span of ``N`` samples needs no velocity and is
linear in the accelerations on the intervals ``[t_i, t_{i+1}]`` (constant per interval):

    Δ²q_k = q_k − 2 q_{k−N} + q_{k−2N} = T² Σ_{i=k−2N}^{k−1} w_i a_i,
    w_i = i − (k − 2N) + ½ (first half),  w_i = k − i − ½ (second half),  Σ w_i = N²   (2)

The residual of branch ``h`` on one block of ``2N`` intervals is
``r_h = Δ²q − T² Σ w_i a_{h,i}`` (per joint), with variance ``R_h``: the quantization of
three independent angles, ``(1 + 4 + 1) δ²/12 = δ²/2``, plus the model's uncertainty on
``a_h`` other than the nuisance parameters below (fully correlated over the block):

    R_h = δ²/2 + (T² Σ w_i σ_{a,h,i})²,   σ_{a,h} = |M_h⁻¹| σ_τ + ρ_w |a_h|               (3)

with ``σ_τ,j = f_c,j sech²(q̇_j/v) min(1, σ_v/v)`` (the friction's sensitivity to the
backward-difference velocity noise ``σ_v = δ/T`` near a velocity reversal), ``ρ_w`` the
relative error of the model left white (below) and ``|M⁻¹|`` taken row-wise.

The model's errors, friction and inertia, are not noise but *nuisance parameters*
common to all blocks: the true friction is ``(1 + β_j) f_j(q̇)`` per joint and the true
proximal inertias and load mass are ``(1 + θ_i)`` times the model's, with unknown relative
errors ``β ~ 𝒩(0, ρ_f² I)``, ``θ ~ 𝒩(0, ρ_M² I)``. To first order ``a_h`` moves by
``−M_h⁻¹ diag(f) β + S_h θ`` (``S_h = ∂a_h/∂θ``, a secant over a 5 % change of each
parameter, :func:`scaled_models`), so ``r_h = G_h ν + e`` with ``ν = (β, θ)`` (5) and
``G_h = T² Σ w_i [−M_{h,i}⁻¹ diag(f_i), S_{h,i}]``. Integrating ``ν ~ 𝒩(μ_0, P_0⁻¹)`` out
(a Gaussian mixture likelihood, exact for this linearized model) gives, after ``n`` blocks,

    ln p(r | h) = −½ Σ_b (r_bᵀR_b⁻¹r_b + ln|2πR_b|) − ½ μ_0ᵀP_0μ_0
                  + ½ (η + P_0μ_0)ᵀ Λ⁻¹ (η + P_0μ_0) − ½ ln(|Λ| / |P_0|),
    Λ = P_0 + Σ_b G_bᵀR_b⁻¹G_b,   η = Σ_b G_bᵀR_b⁻¹r_b                                  (4)

so a model error that shifts every block the same way is learned rather than mistaken
for the other branch. ``R_b`` then keeps, of the model's uncertainty, only a small white
part ``ρ_w |a_h|`` (``white_inertia_error``: the linearization, unmodelled effects) in
place of ``ρ_M |a_h|`` of eq. (3). (The first versions treated the inertia error as white
noise per block, ``σ_a`` of eq. (3) with ``ρ_M = 0.1``: the inertial contrast between the
branches just after a slow crossing, a few per cent of ``a_h``, was drowned in it.)

The errors are the same on both sides of the locus. When the evidence restarts (below)
while a mode ``m`` is decided, the posterior of ``ν`` under ``m``,

    P_1 = P_0 + Σ_b G_{m,b}ᵀR_b⁻¹G_{m,b},   μ_1 = P_1⁻¹ (P_0μ_0 + η_m)                     (6)

becomes the prior of the next segment, for both branches (``carry_nuisance``): by the
second crossing of the paper's trajectory, the second of motion before it has identified
the friction errors to about 0.01 and the inertia errors to a few hundredths, and the
branches' contrast after the locus is no longer shared with an unknown friction scale.
The carried prior rests on a decision, so on an error probability α; an undecided segment
leaves the prior as it was.

Sequential probability ratio test (Wald). ``Λ_n = ln p(r | +) − ln p(r | −)`` is the
log-likelihood ratio of the blocks since the last restart; its increments are clipped to
``±ℓ_max`` (default half the threshold, so no single block, a model outlier, decides). The
decision is ``+1`` when ``Λ ≥ ln((1 − β)/α)``, ``−1`` when ``Λ ≤ −ln((1 − β)/α)``
(symmetric errors ``α = β``); until then undecided. The confidence of the current leader
is the posterior with equal priors, ``1/(1 + e^{−|Λ|})``.

Near the Type 2 locus ``ẋ = K_h q̇`` (and so ``a_h``) is not observable and both branches
coincide: a sample with ``1/κ(A) < inverse_condition_gate`` drops the current block and
restarts ``Λ`` (the mode can change there). A decision therefore always rests on motion
after the robot's last visit of the locus.

The kinematic cue, a bounded prior. Where the robot entered that region (time ``t_in``)
its branch was the last decided mode, its position ``x_in`` and velocity ``v_in`` (a
difference over ``velocity_baseline`` samples on that branch) are known from the joints.
Where it leaves (``t_out``, ``Δt = t_out − t_in``) continuity predicts
``p = x_in + Δt v_in`` within ``σ_k = ½ a_max Δt² + σ_0`` for any motion whose
acceleration stays below ``a_max``; the two branches' positions ``x_±(q_out)`` give

    Λ_k = (|p − x₋|² − |p − x₊|²) / (2 σ_k²),   Λ ← clip(Λ_k, ±ℓ_k)                      (5)

and ``Λ = Λ_dyn + Λ_k*`` with ``Λ_k*`` the clipped cue of largest magnitude since the
robot left (the branches separate as it moves away, while ``σ_k`` grows). ``ℓ_k``
(default half the threshold) is below the threshold, so the kinematic cue never decides
alone: the dynamic cue must agree with at
least ``threshold − ℓ_k``, and overrules a wrong kinematic cue with ``threshold + ℓ_k``.
A robot that stalls in the ambiguous region (``Δt`` long) gets ``σ_k`` large and a cue
near 0. This is what the crossings after a slow approach needed: there the dynamic
contrast builds slowly (the end-effector's inertial torques are small), while the
branches have long separated beyond the encoder resolution.

The kinematic cue reckoned through the region (the default, ``reckoning_llr_limit > 0``).
Inside the region the joints cannot tell the branches apart, but the end-effector's own
dynamics are regular there (the plant integrates them: ``ẍ = FD(x, ẋ, τ)`` in
end-effector coordinates, :meth:`FiveBar.forward_dynamics`) and the torque applied is
known. So from the entry state ``(x_in, v_in)`` the model is integrated under the torques
the controller commanded (RK4 per period, torque held), which carries the end-effector
through the locus, or back, as the dynamics take it: ``p(t) = x̂(t)``, against the
ballistic ``x_in + Δt v_in``. The scale ``e_x`` of its error is propagated with it,

    ė_x = e_v,   ė_v = (Σ_i (ρ_i ∂ẍ/∂ν_i)²)^½ + ρ_w |ẍ̂| + |∂ẍ/∂x| e_x + |∂ẍ/∂ẋ| e_v     (5b)

(``ν`` the relative errors of ``Z_1, Z_2, m`` and of the friction's scale, through
secants as in eq. 4, with the prior deviations ``ρ_M``, ``ρ_f``; ``ρ_w`` the white part;
the last two terms the reckoned state's own error fed back through the dynamics,
Frobenius norms of secant Jacobians: pessimistic where the smoothed friction is steep, at
a joint's velocity reversal, where the scale can grow past the horizon while the actual
error stays small), from ``e_x(t_in)`` the entry point's own error
``e_b`` (below) and ``e_v(t_in)`` that of the velocity's difference over
``velocity_baseline`` samples plus the bias ``½ b T |ẍ|`` of a mean velocity. Eq. (5)
then uses ``p = x̂`` and ``σ_k = e_x + e_b``, clipped to ``±ℓ_r``
(``reckoning_llr_limit``, default the whole threshold), with ``e_b`` the branch points'
own error where they are read (:func:`branch_position_error`, the larger of the two): the
angles' noise through ``∂x/∂q`` (a few hundredths of a millimetre at 2^17 counts where
the robot leaves the region) and the forward geometry's error the declared calibration
bounds allow, ``|dx| ≤ |(l2_i ((2 + √2) g + l1_i o))_i| / σ_min(A)`` to first order (0
without bounds; the same two terms start ``e_x`` at the entry). No floor ``σ_0``: every
error the cue knows of is in ``e_x`` and ``e_b``. The calibration term,
which near the locus is many millimetres (about 25 mm at ``1/κ = 0.03`` for ±0.2 mm
and ±0.05° on the paper's robot): under such bounds the cue is all but silent, and the
loop's default (``supervisor.kinematic_cue: auto``) uses the ballistic cue there instead,
whose half-threshold prior helps the dynamic cue without ever deciding alone. Where the
model's dynamics are
undefined, or once ``e_x`` exceeds :data:`RECKONING_HORIZON`, the reckoning stops and the
cue keeps its strongest value; it stops too once the test has decided.

Why it may reach the threshold when the ballistic cue may not: its ``σ_k`` is not an
assumed acceleration bound (``a_max``, about 7 times what slow crossings show) but the
model's own error, the same nuisance deviations the dynamic cue integrates out, so its
ratio is a likelihood ratio like the blocks'. It still never decides *against* the
dynamic cue: at ``ℓ_r`` equal to the threshold a decision needs ``Λ_dyn ≥ 0`` on its
side, and a wrong cue is overruled by twice the threshold. What it buys: on
``crossing_validation.yaml`` the slow second crossings at ω = 12 rad/s, which the blocks
decided 57-77 ms after their window (the robot leaves the region a few ms after the
window and the branches' inertial contrast builds slowly), are decided as soon as the
robot leaves (run 0153: at the exit the reckoned position, 39 ms after the entry with
the model 2-20 % off, is 0.3 mm from the branch the plant is on and 5.5 mm from the
other). Where the torque is not what moved the robot (a torque that is not the one
applied, huge near the locus), the feedback terms of eq. (5b) blow the scale up and the
reckoning stops: the cue falls silent rather than wrong. ``e_x`` is a scale, not a bound:
the parameters' effects combine as independent 1σ errors, so a plant off by every
deviation at once (a 2σ event) is reckoned within ``2 e_x``, and the tests check both.

Declaring a failure before the window ends. The assembly mode can change only where
the distal circles are tangent, i.e. where the joints reach the joint-space image of the
Type 2 locus: with the elbows ``E_i(q_i) = A_i + l1_i (cos q_i, sin q_i)`` and
``d = |E_2 − E_1|``, the *locus margin*

    δ(q) = min(l2_1 + l2_2 − d, d − |l2_1 − l2_2|) ≥ 0,   δ = 0 ⇔ det A = 0              (7)

(both branches exist for δ ≥ 0; the second term is the folded alignment). ``d`` is
``l1_i``-Lipschitz in ``q_i`` (``|∂d/∂q_i| = |(E_2 − E_1)·∂E/∂q_i|/d ≤ l1_i``), so ``δ`` is
too. If the joints' accelerations stay within ``|q̈_i| ≤ a_i`` on ``[t_m, t_m + s]``, the
measured angle is within ``e_q`` (the encoder step) of the true one and the
backward-difference velocity within ``e_v = 2 e_q/T + ½ a_i T``, the joints at
``t_m + s`` are within ``r_i(s) = e_q + e_v s + ½ a_i s²`` of the ballistic
``q̂(s) = q_m + s q̇_m`` joint by joint, hence

    δ(q(t_m + s)) ≥ δ(q̂(s)) − Σ_i l1_i r_i(s)                                            (8)

checked on the grid ``s_k = kT`` up to the horizon, each interval covered by the
``Σ l1_i |q̇_m,i| T`` that ``δ(q̂)`` can lose along it (:func:`locus_reachable`). When
the right-hand side stays positive up to the window's end, no crossing can happen in the
window any more: if the test has then decided the mode opposite to the planned one (a
Wald decision since the robot's last visit of the locus, error probability α), the
crossing has failed with the same error probability, and the validator says so at once
instead of at the window's end (:class:`blocks.crossing_validator.CrossingValidator`,
``acceleration_bound``). The bound ``a_i`` is an assumption on the closed loop, not a
probability: the diagram gives twice the plan's peak joint acceleration (the loop tracks
the plan's joints; a robot that would need more to reach the locus in time is one the
controller is not driving there). Checked on the campaign ``crossing_validation.yaml``:
155 of its 156 failures declared 1-31 ms (median 18) before the window's end, and no run
crosses differently from the loop that waits for the window's end; on another seed with
``reaction: none`` (the verdict changes nothing, 96 runs), none of the 61 early verdicts
has a crossing in its window. Near the locus ``δ`` grows like the square of the branches'
separation, so the bound certifies "no return" only late in a fast bounce-back (the
end-effector then moves at about 0.5-0.7 m/s, against 0.9 m/s at the window's end).

Plain Python/numpy on floats; :class:`CrossingModeTest` is the per-sample state machine
the block :class:`blocks.crossing_validator.CrossingValidator` wraps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.estimation.forward_geometry import calibration_position_error
from models.mechanisms.five_bar import FiveBar, Type1SingularityError, elbows_kernel

#: What the closed loop does when a planned crossing is not validated (scenario key
#: ``supervisor.reaction``): ``none`` keep tracking the plan (the loop without a
#: supervisor), ``hold`` hold the end-effector where it is, in the validated mode,
#: ``replan`` hold, then attempt the failed crossing again, slower.
SUPERVISOR_REACTIONS = ("none", "hold", "replan")
#: The validator's kinematic continuity cue (scenario key ``supervisor.kinematic_cue``):
#: ``reckoned`` the end-effector's dynamics integrated through the ambiguous region under
#: the commanded torque (eq. 5b), ``ballistic`` a constant-velocity extrapolation within
#: an acceleration bound (eq. 5, the first version), ``auto`` the reckoned cue unless
#: calibration bounds are declared (there its scale, widened by the forward geometry's
#: error they allow near the locus, silences it), else the ballistic one.
KINEMATIC_CUES = ("auto", "reckoned", "ballistic")
#: How the test treats the friction model's error (:class:`ValidationSettings`).
FRICTION_TREATMENTS = ("nuisance", "noise")


def wald_threshold(alpha: float, beta: float | None = None) -> float:
    """``ln((1 − β)/α)``: the upper SPRT threshold for error probabilities α (wrong +),
    β (wrong −); β defaults to α (then the lower threshold is its negative)."""
    beta = alpha if beta is None else beta
    if not (0.0 < alpha < 0.5 and 0.0 < beta < 0.5):
        raise ValueError(f"error probabilities must lie in (0, 0.5), got α = {alpha}, β = {beta}")
    return math.log((1.0 - beta) / alpha)


@dataclass(frozen=True)
class BranchPrediction:
    """What branch ``h`` predicts at one sample: ``acceleration`` ``a_h`` [rad/s²] (2,),
    ``inverse_mass`` ``M_h⁻¹ = ∂a_h/∂τ`` [1/(kg·m²)] (2, 2) and ``friction`` ``f(q̇)``
    [N·m] (2,) (both ``None`` near the locus), ``inverse_condition`` ``1/κ(A_h)``,
    ``position`` ``x_h`` [m]; ``parameter_sensitivity`` ``S_h = ∂a_h/∂θ`` [rad/s²] (2, 3)
    for the relative errors ``θ`` of the two proximal inertias and the load's mass (when
    :func:`branch_prediction` got the scaled models, else ``None``)."""

    acceleration: np.ndarray | None
    inverse_mass: np.ndarray | None
    friction: np.ndarray | None
    inverse_condition: float
    position: np.ndarray
    parameter_sensitivity: np.ndarray | None = None


#: The step of the secant ``S_h`` (relative parameter change).
PARAMETER_STEP = 0.05
#: The reckoned position's error scale [m] beyond which the reckoning stops (eq. 5b): its
#: cue could no longer tell branches apart that the encoders resolve.
RECKONING_HORIZON = 0.02
#: The secant steps of the reckoning's ``∂ẍ/∂x`` [m] and ``∂ẍ/∂ẋ`` [m/s].
RECKONING_POSITION_STEP, RECKONING_VELOCITY_STEP = 1e-6, 1e-5


def scaled_models(model: FiveBar, step: float = PARAMETER_STEP) -> tuple:
    """``model`` with each of ``θ`` (proximal inertias ``Z_1``, ``Z_2``, load mass ``m``)
    scaled by ``1 + step``: the secants of ``S_h``."""
    return (model.with_model_scale(inertia=(1.0 + step, 1.0)),
            model.with_model_scale(inertia=(1.0, 1.0 + step)),
            model.with_model_scale(mass=1.0 + step))


def _inverse_condition(model: FiveBar, x, q) -> float:
    r1x, r1y, r2x, r2y, _, _ = model.arm_terms(x, q)
    singular = np.linalg.svd(np.array([[r1x, r1y], [r2x, r2y]]), compute_uv=False)
    return float(singular[1] / singular[0])


def branch_acceleration(model: FiveBar, x, q, q_dot, tau) -> np.ndarray:
    """``a_h`` of eq. (1) at the branch point ``x`` (end-effector route)."""
    x_dot = model.end_effector_velocity(x, q, q_dot)
    x_ddot = model.forward_dynamics(x, x_dot, tau)
    return model.joint_acceleration(x, q, x_dot, q_dot, x_ddot)


def branch_prediction(model: FiveBar, q, q_dot, tau, mode: int, *,
                      min_inverse_condition: float = 1e-6,
                      scaled: tuple | None = None) -> BranchPrediction | None:
    """Eq. (1) on branch ``mode`` (±1). ``None`` when the forward geometry is undefined
    (coincident elbows) or at a Type 1 singularity; ``acceleration`` ``None`` when
    ``1/κ(A) < min_inverse_condition`` (at the locus ``K_h`` is undefined). ``scaled``
    (:func:`scaled_models`) adds ``parameter_sensitivity``."""
    q = np.asarray(q, float)
    try:
        x = model.forward_geometry(q, mode)
        inverse_condition = _inverse_condition(model, x, q)
        if inverse_condition < min_inverse_condition:
            return BranchPrediction(None, None, None, inverse_condition, np.asarray(x, float))
        tau = np.asarray(tau, float)
        a = branch_acceleration(model, x, q, q_dot, tau)
        inverse_mass = np.column_stack(
            [branch_acceleration(model, x, q, q_dot, tau + unit) - a for unit in np.eye(2)])
        sensitivity = None if scaled is None else np.column_stack(
            [(branch_acceleration(other, x, q, q_dot, tau) - a) / PARAMETER_STEP
             for other in scaled])
    except (ValueError, Type1SingularityError):
        return None
    return BranchPrediction(a, inverse_mass, model.friction_torque(q_dot), inverse_condition,
                            np.asarray(x, float), sensitivity)


def point_mass_joint_acceleration(model: FiveBar, q, q_dot, tau, mode: int) -> np.ndarray:
    """The paper's robot's joint-space form of eq. (1), a second route:
    ``(Z + m KᵀK) q̈ = τ − f(q̇) + m Kᵀ A⁻¹ b`` with ``K = −A⁻¹B``, ``ẋ = K q̇``: the
    loop closure gives ``ẍ = K q̈ − A⁻¹b`` and the virtual work of ``τ`` on the joints is
    ``τ − f = Z q̈ + Kᵀ m ẍ``. Only for point-mass models (``model.is_point_mass_model``)."""
    if not model.is_point_mass_model:
        raise ValueError("the joint-space closed form needs the paper's point-mass model")
    x = model.forward_geometry(q, mode)
    a_mat, b_mat = model.kinematic_matrices(x, q)
    a_inv = np.linalg.inv(a_mat)
    k = -a_inv @ b_mat
    x_dot = k @ np.asarray(q_dot, float)
    b = model.acceleration_bias(x, q, x_dot, q_dot)
    m = model.end_effector_mass
    mass = np.diag(model.proximal_inertias) + m * k.T @ k
    rhs = np.asarray(tau, float) - model.friction_torque(q_dot) + m * k.T @ (a_inv @ b)
    return np.linalg.solve(mass, rhs)


def locus_margin(model: FiveBar, q) -> np.ndarray:
    """``δ(q)`` of eq. (7) [m] for joint angles ``q`` (2,) or rows ``(n, 2)``: how far the
    elbows' distance is from the distal links' alignment (0 on the Type 2 locus)."""
    q = np.asarray(q, float)
    rows = np.atleast_2d(q)
    l2a, l2b = model.distal_lengths
    e1x, e1y, e2x, e2y = elbows_kernel(model.geometry_kernel_constants, np.cos(rows[:, 0]),
                                       np.sin(rows[:, 0]), np.cos(rows[:, 1]),
                                       np.sin(rows[:, 1]))
    d = np.hypot(e2x - e1x, e2y - e1y)
    margin = np.minimum(l2a + l2b - d, d - abs(l2a - l2b))
    return margin if q.ndim > 1 else margin[0]


def locus_reachable(model: FiveBar, q, q_dot, horizon: float, acceleration_bound, *,
                    period: float, angle_error: float = 0.0,
                    margin_tolerance: float = 0.0) -> bool:
    """Whether the joints measured at ``(q, q̇)`` could reach the Type 2 locus (``δ = 0``)
    within ``horizon`` [s] with ``|q̈_i| ≤ acceleration_bound[i]`` [rad/s²] (eq. 8):
    ``angle_error`` [rad] bounds the angle's measurement error, ``period`` [s] the
    backward difference's span, ``margin_tolerance`` [m] the model margin's calibration
    error (the robot's locus may lie where the model's ``δ`` is that large). ``False``
    means: not before ``t + horizon``, whatever the joints do within the bound."""
    q = np.asarray(q, float)
    q_dot = np.asarray(q_dot, float)
    bound = np.broadcast_to(np.asarray(acceleration_bound, float), (2,))
    lengths = np.asarray(model.proximal_lengths, float)
    steps = max(int(math.ceil(max(horizon, 0.0) / period - 1e-9)), 0)
    s = np.arange(steps + 1) * period
    predicted = locus_margin(model, q + s[:, None] * q_dot)
    later = s + period                            # the end of each grid interval
    velocity_error = 2.0 * angle_error / period + 0.5 * bound * period
    spread = (angle_error + later[:, None] * velocity_error
              + 0.5 * later[:, None] ** 2 * bound) @ lengths
    along = float(np.abs(q_dot) @ lengths) * period
    return bool(np.any(predicted - along - spread <= margin_tolerance))


def second_difference_weights(span: int) -> np.ndarray:
    """``w_i`` of eq. (2) for the ``2·span`` intervals of one block, oldest first."""
    n = int(span)
    first = np.arange(n) + 0.5
    return np.concatenate([first, first[::-1]])


@dataclass(frozen=True)
class ValidationSettings:
    """Parameters of the test (module docstring).

    ``period`` T [s]; ``counts_per_revolution`` (0 = ideal encoder); ``span`` N [samples];
    ``alpha`` the symmetric SPRT error probability; ``block_llr_limit`` ℓ_max as a fraction
    of the threshold; ``inertia_error`` ρ_M, ``friction_error`` ρ_f (relative, the prior
    standard deviations of the inertial nuisance θ and of the friction nuisance β, eq. 4);
    ``white_inertia_error`` ρ_w (the model's relative error left white per block with the
    nuisance treatment); ``carry_nuisance`` (eq. 6); ``inverse_condition_gate`` the 1/κ
    below which evidence is dropped (and Λ restarts); ``min_angle_noise`` [rad] the floor
    of the angle noise for ideal encoders; ``friction_treatment``: ``nuisance`` (eq. 4,
    the default) or ``noise`` (the first version's test: the friction error
    ``ρ_f |M⁻¹| |f|`` and the inertia error ``ρ_M |a_h|`` added to ``σ_a`` block by block
    as if independent, no nuisance; kept to show why it was slow); ``kinematic_llr_limit``
    ℓ_k as a fraction of the threshold (the ballistic cue of eq. 5; 0 switches it off),
    ``max_acceleration`` a_max [m/s²],
    ``position_noise`` σ_0 [m] and ``velocity_baseline`` [samples] of the kinematic cue
    (eq. 5); ``reckoning_llr_limit`` ℓ_r as a fraction of the threshold, in [0, 1], of
    the cue reckoned through the ambiguous region (eq. 5b; 0: the ballistic cue of eq. 5,
    bounded by ``kinematic_llr_limit`` and ``max_acceleration``, the first version);
    ``calibration_geometry`` [m] and ``calibration_encoder_offset`` [rad] the declared
    calibration bounds, which widen that cue's ``σ_k`` by the forward geometry's error
    they allow at the entry and where it is read
    (:func:`models.estimation.forward_geometry.calibration_position_error`);
    ``locus_tolerance`` [m] the largest error of the model's locus margin ``δ``
    (eq. 7) its calibration allows (:func:`models.estimation.forward_geometry.\
locus_margin_tolerance`; 0: exact geometry): samples with ``δ ≤ locus_tolerance`` may be
    at the robot's locus and restart Λ as the 1/κ gate does, and eq. (8) must keep ``δ``
    above it.
    """

    period: float = 0.001
    counts_per_revolution: int = 0
    span: int = 5
    alpha: float = 1e-4
    block_llr_limit: float = 0.5
    inertia_error: float = 0.1
    friction_error: float = 0.2
    white_inertia_error: float = 0.02
    carry_nuisance: bool = True
    inverse_condition_gate: float = 0.03
    min_angle_noise: float = 1e-6
    friction_treatment: str = "nuisance"
    kinematic_llr_limit: float = 0.5
    max_acceleration: float = 5.0
    position_noise: float = 5e-4
    velocity_baseline: int = 5
    locus_tolerance: float = 0.0
    reckoning_llr_limit: float = 1.0
    calibration_geometry: float = 0.0
    calibration_encoder_offset: float = 0.0

    def __post_init__(self):
        if self.friction_treatment not in FRICTION_TREATMENTS:
            raise ValueError(f"friction_treatment = {self.friction_treatment!r} is not one of "
                             f"{FRICTION_TREATMENTS}")
        if not self.period > 0.0:
            raise ValueError(f"period must be > 0 s, got {self.period}")
        if not (isinstance(self.span, int) and self.span >= 1):
            raise ValueError(f"span must be an integer ≥ 1, got {self.span!r}")
        wald_threshold(self.alpha)
        for name in ("inertia_error", "friction_error", "min_angle_noise",
                     "white_inertia_error"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.kinematic_llr_limit < 1.0:
            raise ValueError(f"kinematic_llr_limit must be in [0, 1), got "
                             f"{self.kinematic_llr_limit}")
        if not self.locus_tolerance >= 0.0:
            raise ValueError(f"locus_tolerance must be ≥ 0 m, got {self.locus_tolerance}")
        if not 0.0 < self.block_llr_limit <= 1.0:
            raise ValueError(f"block_llr_limit must be in (0, 1], got {self.block_llr_limit}")
        for name in ("calibration_geometry", "calibration_encoder_offset"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be ≥ 0, got {getattr(self, name)}")
        if not 0.0 <= self.reckoning_llr_limit <= 1.0:
            raise ValueError(f"reckoning_llr_limit must be in [0, 1], got "
                             f"{self.reckoning_llr_limit}")

    @property
    def threshold(self) -> float:
        return wald_threshold(self.alpha)

    @property
    def angle_step(self) -> float:
        counts = self.counts_per_revolution
        return 0.0 if counts == 0 else 2.0 * math.pi / counts


def reckoning_models(model: FiveBar) -> tuple:
    """The secant models of eq. (5b): :func:`scaled_models` (``Z_1``, ``Z_2``, ``m``) and
    ``model`` with its friction scaled by ``1 + PARAMETER_STEP``."""
    return (*scaled_models(model), model.with_model_scale(friction=1.0 + PARAMETER_STEP))


def branch_position_error(model: FiveBar, x, q, *, settings: ValidationSettings) -> float:
    """The error [m] of the forward-geometry point ``x`` of the measured joints ``q``: the
    angles' noise (``δ/√12``, or ``min_angle_noise`` for ideal encoders) through ``∂x/∂q =
    −A⁻¹B`` (Frobenius norm), plus the declared calibration's
    (:func:`models.estimation.forward_geometry.calibration_position_error`). Raises
    ``ValueError`` on the locus, where ``∂x/∂q`` is undefined."""
    s = settings
    angle_noise = max(s.angle_step / math.sqrt(12.0), s.min_angle_noise)
    columns = [model.end_effector_velocity(x, q, unit) for unit in np.eye(2)]
    return (angle_noise * math.sqrt(sum(float(c @ c) for c in columns))
            + calibration_position_error(model, x, q, geometry=s.calibration_geometry,
                                         encoder_offset=s.calibration_encoder_offset))


def reckoning_start(model: FiveBar, position, velocity, q, tau, *, baseline: float,
                    settings: ValidationSettings) -> tuple | None:
    """The reckoned state ``(x̂, ẋ̂, e_x, e_v)`` at an entry (eq. 5b): ``position`` [m] on
    the branch the robot is known to be on at the joints ``q``, ``velocity`` [m/s] a
    difference over ``baseline`` [s]; ``e_x`` the entry point's
    :func:`branch_position_error`,
    ``e_v`` that of the difference plus the bias ``½ baseline |ẍ|`` of a mean velocity
    (``ẍ`` under ``tau``). ``None`` where ``∂x/∂q`` or the dynamics are undefined."""
    try:
        position_error = branch_position_error(model, position, q, settings=settings)
        acceleration = model.forward_dynamics(position, velocity, tau)
    except (ValueError, Type1SingularityError):
        return None
    velocity_error = (math.sqrt(2.0) * position_error / baseline
                      + 0.5 * baseline * float(np.linalg.norm(acceleration)))
    return (np.asarray(position, float), np.asarray(velocity, float), position_error,
            velocity_error)


def reckoning_step(model: FiveBar, state: tuple, tau, *, settings: ValidationSettings,
                   secants: tuple) -> tuple | None:
    """One period ``T`` of eq. (5b) from ``state = (x̂, ẋ̂, e_x, e_v)`` under the torque
    ``tau`` [N·m] held over it: RK4 on the end-effector's forward dynamics of ``model``,
    and the growth of its error scale (``secants``: :func:`reckoning_models`). ``None`` where
    the dynamics are undefined (a Type 1 singularity, outside the workspace) or once
    ``e_x`` exceeds :data:`RECKONING_HORIZON`."""
    s = settings
    period = s.period
    x, v, position_error, velocity_error = state
    dynamics = model.forward_dynamics
    try:
        a1 = dynamics(x, v, tau)
        v2 = v + 0.5 * period * a1
        a2 = dynamics(x + 0.5 * period * v, v2, tau)
        v3 = v + 0.5 * period * a2
        a3 = dynamics(x + 0.5 * period * v2, v3, tau)
        v4 = v + period * a3
        a4 = dynamics(x + period * v3, v4, tau)
        # The errors θ (Z_1, Z_2, m) and the friction's scale, through their secants.
        effects = [(other.forward_dynamics(x, v, tau) - a1) / PARAMETER_STEP
                   for other in secants]
        # How the reckoned state's own error feeds back: ∂ẍ/∂x and ∂ẍ/∂ẋ (secants).
        position_gain = math.sqrt(sum(float(d @ d) for d in (
            (dynamics(x + RECKONING_POSITION_STEP * unit, v, tau) - a1)
            / RECKONING_POSITION_STEP for unit in np.eye(2))))
        velocity_gain = math.sqrt(sum(float(d @ d) for d in (
            (dynamics(x, v + RECKONING_VELOCITY_STEP * unit, tau) - a1)
            / RECKONING_VELOCITY_STEP for unit in np.eye(2))))
    except (ValueError, Type1SingularityError):
        return None
    spreads = [s.inertia_error] * 3 + [s.friction_error]
    acceleration_error = (math.sqrt(sum(float(e @ e) * r * r
                                        for e, r in zip(effects, spreads, strict=True)))
                          + s.white_inertia_error * float(np.linalg.norm(a1))
                          + position_gain * position_error + velocity_gain * velocity_error)
    position_error += period * velocity_error + 0.5 * period**2 * acceleration_error
    velocity_error += period * acceleration_error
    if position_error > RECKONING_HORIZON:
        return None
    return (x + period / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + period / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4), position_error, velocity_error)


@dataclass
class _Evidence:
    """The sufficient statistics of eq. (4) for one branch, and the nuisance's Gaussian
    prior ``𝒩(μ_0, P_0⁻¹)`` (``None``: ``μ_0 = 0``, ``P_0 = I/ρ²``, given at evaluation)."""

    quadratic: float = 0.0              # Σ rᵀR⁻¹r + ln|2πR|
    information: np.ndarray = None      # Σ GᵀR⁻¹G
    score: np.ndarray = None            # η = Σ GᵀR⁻¹r
    prior_mean: np.ndarray | None = None
    prior_precision: np.ndarray | None = None

    def add(self, residual, variance, sensitivity):
        self.quadratic += float(np.sum(residual**2 / variance + np.log(2.0 * math.pi * variance)))
        weighted = sensitivity.T / variance       # Gᵀ R⁻¹ (R diagonal)
        if self.information is None:
            size = sensitivity.shape[1]
            self.information, self.score = np.zeros((size, size)), np.zeros(size)
        self.information = self.information + weighted @ sensitivity
        self.score = self.score + weighted @ residual

    def copy(self) -> _Evidence:
        return _Evidence(self.quadratic, *(None if v is None else v.copy() for v in (
            self.information, self.score, self.prior_mean, self.prior_precision)))

    def prior(self, prior_std, size: int) -> tuple[np.ndarray, np.ndarray]:
        if self.prior_precision is not None:
            return self.prior_mean, self.prior_precision
        std = np.broadcast_to(np.asarray(prior_std, float), (size,))
        return np.zeros(size), np.diag(1.0 / std**2)

    def posterior(self, prior_std, size: int) -> tuple[np.ndarray, np.ndarray]:
        """``(μ_1, P_1)``: the nuisance's posterior after these blocks (eq. 6)."""
        mean, precision = self.prior(prior_std, size)
        if self.information is None:
            return mean, precision
        posterior = precision + self.information
        return np.linalg.solve(posterior, precision @ mean + self.score), posterior

    def log_likelihood(self, prior_std) -> float:
        if self.information is None:
            return -0.5 * self.quadratic
        mean, precision = self.prior(prior_std, self.score.size)
        posterior = precision + self.information
        centred = self.score + precision @ mean
        _, logdet_posterior = np.linalg.slogdet(posterior)
        _, logdet_prior = np.linalg.slogdet(precision)
        return float(-0.5 * self.quadratic - 0.5 * mean @ precision @ mean
                     + 0.5 * centred @ np.linalg.solve(posterior, centred)
                     - 0.5 * (logdet_posterior - logdet_prior))


@dataclass
class CrossingModeTest:
    """Sequential test of the assembly mode from ``(q_k, q̇_k, τ_k)`` samples.

    Feed :meth:`update` once per period with the measured joint state at ``t_k`` and the
    torque applied on ``[t_k, t_{k+1}]`` (the block aligns torque and a delayed encoder).
    ``llr`` is Λ (module docstring); :attr:`decision` ±1 once a threshold is crossed (0
    before); ``blocks`` the number of blocks accumulated since the last restart.
    """

    model: FiveBar
    settings: ValidationSettings = field(default_factory=ValidationSettings)
    llr: float = 0.0
    blocks: int = 0
    restarts: int = 0
    last_contribution: float = 0.0
    initial_mode: int = 1
    dynamic_llr: float = 0.0
    kinematic_llr_term: float = 0.0
    _raw_llr: float = 0.0
    _samples: int = 0
    _mode_before: int = 0
    _entry: tuple | None = None
    _inside: bool = False
    _history: list = field(default_factory=list)
    _positions: list = field(default_factory=list)
    _predicted: dict = field(default_factory=lambda: {1: [], -1: []})
    _evidence: dict = field(default_factory=lambda: {1: _Evidence(), -1: _Evidence()})
    _scaled: tuple | None = None
    _reckoning: tuple | None = None
    _last_torque: np.ndarray | None = None
    _reckoning_models: tuple | None = None

    def copy(self) -> CrossingModeTest:
        """An independent copy (the block keeps one per context state)."""
        clone = CrossingModeTest(model=self.model, settings=self.settings, llr=self.llr,
                                 blocks=self.blocks, restarts=self.restarts,
                                 last_contribution=self.last_contribution,
                                 initial_mode=self.initial_mode,
                                 dynamic_llr=self.dynamic_llr,
                                 kinematic_llr_term=self.kinematic_llr_term,
                                 _raw_llr=self._raw_llr,
                                 _samples=self._samples, _mode_before=self._mode_before,
                                 _entry=self._entry, _inside=self._inside,
                                 _reckoning=self._reckoning, _last_torque=self._last_torque)
        clone._history = list(self._history)
        clone._positions = list(self._positions)
        clone._predicted = {h: list(v) for h, v in self._predicted.items()}
        clone._evidence = {h: e.copy() for h, e in self._evidence.items()}
        clone._scaled = self._scaled
        clone._reckoning_models = self._reckoning_models
        return clone

    @property
    def nuisance(self) -> bool:
        return self.settings.friction_treatment == "nuisance"

    def prior_std(self) -> np.ndarray:
        """The nuisance's prior standard deviations: friction ``β`` (2), then, with the
        nuisance treatment, the inertial ``θ`` (3)."""
        s = self.settings
        return np.array([s.friction_error] * 2 + ([s.inertia_error] * 3 if self.nuisance
                                                   else []))

    @property
    def decision(self) -> int:
        threshold = self.settings.threshold
        return 1 if self.llr >= threshold else (-1 if self.llr <= -threshold else 0)

    @property
    def leader(self) -> int:
        return 1 if self.llr >= 0.0 else -1

    @property
    def confidence(self) -> float:
        """Posterior probability of :attr:`leader` with equal priors."""
        return 1.0 / (1.0 + math.exp(-min(abs(self.llr), 700.0)))

    def velocity_noise_torque(self, q_dot) -> np.ndarray:
        """``σ_τ`` of eq. (3) [N·m]: the friction's sensitivity to velocity noise."""
        s = self.settings
        v = self.model.friction_smoothing_velocity
        sigma_v = s.angle_step / s.period if s.angle_step > 0.0 else 0.0
        sensitivity = min(1.0, sigma_v / v)
        return np.array([self.model.coulomb_friction[j] * sensitivity
                         / math.cosh(min(q_dot[j] / v, 350.0)) ** 2 for j in range(2)])

    def kinematic_llr(self, q) -> float:
        """``Λ_k`` of eq. (5) at the joints ``q`` where the robot leaves the ambiguous
        region (0 without a prediction), unclipped: from the reckoned state (eq. 5b) when
        ``reckoning_llr_limit > 0``, else from the ballistic extrapolation."""
        prediction = self._kinematic_prediction()
        if prediction is None:
            return 0.0
        position, sigma, _ = prediction
        try:
            x_plus, x_minus, _ = self.model.forward_geometry_branches(q)
        except ValueError:
            return 0.0
        if self.settings.reckoning_llr_limit > 0.0:
            # The branches' own error here: the angles' noise and the declared calibration.
            try:
                sigma += max(branch_position_error(self.model, x, q, settings=self.settings)
                             for x in (x_plus, x_minus))
            except ValueError:
                return 0.0
        return float((np.sum((position - x_minus) ** 2) - np.sum((position - x_plus) ** 2))
                     / (2.0 * sigma**2))

    def _kinematic_prediction(self):
        """``(p, σ_k, ℓ_k)`` of the kinematic cue now, or ``None``: the reckoned state
        (eq. 5b, ``None`` once it has stopped) or the ballistic bound (eq. 5)."""
        s = self.settings
        if s.reckoning_llr_limit > 0.0:
            if self._reckoning is None:
                return None
            position, _, position_error, _ = self._reckoning
            return position, position_error, s.reckoning_llr_limit * s.threshold
        if self._entry is None or s.kinematic_llr_limit == 0.0:
            return None
        t_in, x_in, v_in = self._entry
        elapsed = self._samples * s.period - t_in
        return (x_in + elapsed * v_in,
                0.5 * s.max_acceleration * elapsed**2 + s.position_noise,
                s.kinematic_llr_limit * s.threshold)

    def _enter(self):
        """Remember where (and on which branch) the robot entered the ambiguous region,
        and start reckoning its end-effector from there (eq. 5b)."""
        if self.decision != 0:
            self._mode_before = self.decision
        elif self._mode_before == 0:
            self._mode_before = self.initial_mode
        s = self.settings
        self._reckoning = None
        if len(self._history) <= s.velocity_baseline:
            self._entry = None
            return
        try:
            newest = self.model.forward_geometry(self._history[-1], self._mode_before)
            oldest = self.model.forward_geometry(self._history[0], self._mode_before)
        except ValueError:
            self._entry = None
            return
        baseline = (len(self._history) - 1) * s.period
        velocity = (newest - oldest) / baseline
        self._entry = ((self._samples - 1) * s.period, newest, velocity)
        if s.reckoning_llr_limit > 0.0 and self._last_torque is not None:
            self._reckoning = reckoning_start(self.model, newest, velocity, self._history[-1],
                                              self._last_torque, baseline=baseline,
                                              settings=s)
            # The entry is the previous sample's; the torque applied since brings it here.
            self._advance_reckoning(self._last_torque)

    def _advance_reckoning(self, tau):
        """One period of the reckoning (eq. 5b) under the torque applied over it."""
        if self._reckoning is None:
            return
        if self._reckoning_models is None:
            self._reckoning_models = reckoning_models(self.model)
        self._reckoning = reckoning_step(self.model, self._reckoning, tau,
                                         settings=self.settings,
                                         secants=self._reckoning_models)

    def restart(self):
        """Drop the evidence (the robot is at the locus: the mode may change)."""
        if not self._inside:
            self._enter()
            self._inside = True
        std = self.prior_std()
        if self.settings.carry_nuisance and self.decision != 0:
            # The model's errors are the same on both sides of the locus: what the blocks
            # since the last restart taught about them, on the branch decided, is the
            # prior of the blocks after it (eq. 6).
            mean, precision = self._evidence[self.decision].posterior(std, std.size)
        else:
            mean, precision = self._evidence[1].prior(std, std.size)
        self.llr, self._raw_llr, self.blocks = 0.0, 0.0, 0
        self.dynamic_llr = self.kinematic_llr_term = 0.0
        self.restarts += 1
        self._positions = []
        self._predicted = {1: [], -1: []}
        self._evidence = {h: _Evidence(prior_mean=mean, prior_precision=precision)
                          for h in (1, -1)}

    def update(self, q, q_dot, tau) -> int:
        """One sample; returns :attr:`decision` after it."""
        tau = np.asarray(tau, float)
        decision = self._update(q, q_dot, tau)
        if decision != 0:  # decided since the last visit of the locus: the reckoning ends
            self._reckoning = None
        else:
            self._advance_reckoning(tau)
        self._last_torque = tau
        return decision

    def _update(self, q, q_dot, tau) -> int:
        s = self.settings
        q = np.asarray(q, float)
        q_dot = np.asarray(q_dot, float)
        if self.nuisance and self._scaled is None:
            self._scaled = scaled_models(self.model)
        predictions = {h: branch_prediction(self.model, q, q_dot, tau, h,
                                            min_inverse_condition=s.inverse_condition_gate,
                                            scaled=self._scaled if self.nuisance else None)
                       for h in (1, -1)}
        self._samples += 1
        near_locus = s.locus_tolerance > 0.0 and locus_margin(self.model, q) <= s.locus_tolerance
        if near_locus or any(p is None or p.acceleration is None for p in predictions.values()):
            self.restart()
            self._history = []
            return 0
        self._inside = False
        prediction = self._kinematic_prediction()
        if prediction is not None:
            # The kinematic cue (eq. 5): its strongest value since the robot left.
            limit = prediction[2]
            cue = min(max(self.kinematic_llr(q), -limit), limit)
            if abs(cue) > abs(self.kinematic_llr_term):
                self.kinematic_llr_term = cue
            self.llr = self.dynamic_llr + self.kinematic_llr_term
        self._history = (self._history + [q])[-(s.velocity_baseline + 1):]
        self._positions.append(q)
        sigma_tau = self.velocity_noise_torque(q_dot)
        nuisance = self.nuisance
        for h, p in predictions.items():
            friction_effect = p.inverse_mass * p.friction          # M⁻¹ diag(f)
            if nuisance:
                spread = (np.sqrt((p.inverse_mass**2) @ (sigma_tau**2))
                          + s.white_inertia_error * np.abs(p.acceleration))
                # ∂a/∂β = −M⁻¹ diag(f), ∂a/∂θ = S: the effect E with G = −T² Σ w E.
                effect = np.hstack([friction_effect, -p.parameter_sensitivity])
            else:
                spread = (np.sqrt((p.inverse_mass**2) @ (sigma_tau**2))
                          + s.inertia_error * np.abs(p.acceleration)
                          + s.friction_error * np.abs(friction_effect).sum(axis=1))
                effect = np.zeros((2, 2))
            self._predicted[h].append((p.acceleration, spread, effect))
        if len(self._positions) < 2 * s.span + 1:
            return self.decision
        # Block complete: positions q_{k−2N}..q_k (2N+1), predictions a_{k−2N}..a_{k−1}
        # (the newest sample's prediction, a_k, opens the next block).
        positions = self._positions
        measured = positions[-1] - 2.0 * positions[s.span] + positions[0]
        weights = second_difference_weights(s.span) * s.period**2
        quantization = max(s.angle_step**2 / 2.0, s.min_angle_noise**2)
        for h in (1, -1):
            block = self._predicted[h][:2 * s.span]
            accelerations = np.array([a for a, _, _ in block])
            spreads = np.array([spread for _, spread, _ in block])
            sensitivity = -np.tensordot(weights, np.array([g for _, _, g in block]), axes=1)
            residual = measured - weights @ accelerations
            variance = quantization + (weights @ spreads) ** 2
            self._evidence[h].add(residual, variance, sensitivity)
        std = self.prior_std()
        raw = (self._evidence[1].log_likelihood(std) - self._evidence[-1].log_likelihood(std))
        contribution = raw - self._raw_llr
        self._raw_llr = raw
        limit = s.block_llr_limit * s.threshold
        self.last_contribution = contribution
        self.dynamic_llr += min(max(contribution, -limit), limit)
        self.llr = self.dynamic_llr + self.kinematic_llr_term
        self.blocks += 1
        # The next block starts at the last position of this one.
        self._positions = self._positions[-1:]
        self._predicted = {h: v[2 * s.span:] for h, v in self._predicted.items()}
        return self.decision
