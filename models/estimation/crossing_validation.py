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

from models.mechanisms.five_bar import FiveBar, Type1SingularityError, elbows_kernel

#: What the closed loop does when a planned crossing is not validated (scenario key
#: ``supervisor.reaction``): ``none`` keep tracking the plan (the loop without a
#: supervisor), ``hold`` hold the end-effector where it is, in the validated mode,
#: ``replan`` hold, then attempt the failed crossing again, slower.
SUPERVISOR_REACTIONS = ("none", "hold", "replan")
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
    ℓ_k as a fraction of the threshold (0 switches the kinematic cue off),
    ``max_acceleration`` a_max [m/s²],
    ``position_noise`` σ_0 [m] and ``velocity_baseline`` [samples] of the kinematic cue
    (eq. 5); ``locus_tolerance`` [m] the largest error of the model's locus margin ``δ``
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

    @property
    def threshold(self) -> float:
        return wald_threshold(self.alpha)

    @property
    def angle_step(self) -> float:
        counts = self.counts_per_revolution
        return 0.0 if counts == 0 else 2.0 * math.pi / counts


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
                                 _entry=self._entry, _inside=self._inside)
        clone._history = list(self._history)
        clone._positions = list(self._positions)
        clone._predicted = {h: list(v) for h, v in self._predicted.items()}
        clone._evidence = {h: e.copy() for h, e in self._evidence.items()}
        clone._scaled = self._scaled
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
        region (0 without an entry state), unclipped."""
        if self._entry is None:
            return 0.0
        s = self.settings
        t_in, x_in, v_in = self._entry
        elapsed = self._samples * s.period - t_in
        prediction = x_in + elapsed * v_in
        sigma = 0.5 * s.max_acceleration * elapsed**2 + s.position_noise
        try:
            x_plus, x_minus, _ = self.model.forward_geometry_branches(q)
        except ValueError:
            return 0.0
        return float((np.sum((prediction - x_minus) ** 2) - np.sum((prediction - x_plus) ** 2))
                     / (2.0 * sigma**2))

    def _enter(self):
        """Remember where (and on which branch) the robot entered the ambiguous region."""
        if self.decision != 0:
            self._mode_before = self.decision
        elif self._mode_before == 0:
            self._mode_before = self.initial_mode
        s = self.settings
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
        self._entry = ((self._samples - 1) * s.period, newest, (newest - oldest) / baseline)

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
        if self._entry is not None and s.kinematic_llr_limit > 0.0:
            # The kinematic cue (eq. 5): its strongest value since the robot left.
            limit = s.kinematic_llr_limit * s.threshold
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
