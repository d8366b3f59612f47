"""Thresholds ``ε`` (eq. 39) and ``ε_s`` (eq. 52) from a formula instead of trial — the
open problem of the paper's conclusion — and the same for the LPJTS threshold on ``|ρ|``.

Both thresholds act on ``r = 1/κ(A)``. Where ``r > 2ε`` the law is the classical model,
which divides the kernel component of the platform's wrench by ``e2 = r e1``; where
``r < ε`` it uses the kernel-free (extended, projected) model. Each bound is evaluated at
every planned crossing and the tightest kept (``ε = ε_s`` throughout, as the paper and the
campaigns use them). Inputs: the plan, the gains ``Kp = ωn²``, ``Kd = 2ζωn``, the period
``T``, the encoder count ``Δ`` and delay ``d``, the torque limit ``τ_lim`` (the robot's
``torque_limit``, else :data:`DEFAULT_TORQUE_LIMIT`), the declared uncertainty ``U_k``
(``controller.uncertainty``) and, for ``robust_tracking``, its adaptation (γ, λ).

**Lower end — the torque the law demands in the band (T1).** In the band
``ε ≤ r ≤ 2ε`` the classical ``ẍ = −A⁻¹(Bu + b)`` divides the command's kinematic
inconsistency ``δ = u2ᵀ(B u + b)`` by ``e2`` and ``τ = τ_a − B A⁻ᵀ m ẍ`` divides the
platform's inertial wrench by ``e2`` once more, scaled by ``σ σ_s = (r/ε − 1)²``:
``|τ − τ*| ≈ m ‖B u2‖ σ σ_s |δ| / e2²``, largest at ``r = 2ε`` for a given ``δ``. On the
plan ``δ = O(e2)``; what makes it finite is the state the law *sees* being off the plan:

- the encoders: ``±Δ/2`` on each angle, ``±Δ/T`` on each backward-difference rate;
- the delay, for a law that does not predict it: angles ``dT`` old, rates ``dT + T/2``;
- the tracking error the declared uncertainty leaves at that instant (U), and inside the
  window the error the law's own dropped torque builds there (W);
- and, through the estimator, the amplification of all of these: ``x`` is the forward
  geometry of the seen angles (near the locus a count moves it ``≈ √(2 l2 Δ)`` along
  ``ker A``) and ``ẋ = −A⁻¹B q̇`` has its kernel component ``u2ᵀB δq̇ / e2``, which enters
  ``b`` (quadratic in the velocities) and so ``δ``.

At first order, with the point-mass model and ``δ = ‖u2ᵀB‖ δu`` fixed, (T1) would be
``ε_min = (b/(2 e1)) sqrt(m δu/(τ_lim − τ_plan))`` (the former closed form); but ``δ``
depends on ``ε`` through ``e2`` (the estimator) and on where the band is (the error
there), so the tool evaluates the law itself
(:func:`band_peak_torque`): at the instants where the plan's ``r`` passes
``f · 2ε`` (:data:`BAND_POINTS`, ``f`` from 0.6 to 2: the seen state may be ahead of or
behind the plan), for each corner of the declared box (below, with (C) and (W); with
``coast_kernel=False``, every sign of each joint's angle and rate error of the box (U)
instead), each angle and rate then off by ``±`` an encoder count, the state the
controller would see (forward-geometry branch nearest the plan, ``ẋ`` blended by ``σ`` as
:class:`blocks.state_estimator.FiveBarStateEstimator` does) and the command
``u = q̈_d + Kp(q_d − q) + Kd(q̇_d − q̇)`` formed from the plan, and requires

    ``max |τ_j| ≤ τ_lim``                                                (T1)

``ε_min`` is the lower end of the widest range of ``ε`` where (T1) holds
(:func:`admissible_range`; for the paper's law (W) grows with ``ε`` and (T1) can bind at
the upper end too). Sampling adds a floor: the band is crossed at the plan's rate ``ṙ``
and must hold at least one tick, ``ε ≥ ṙ T``.

(U) **The error at the window, not the error far from it.** Under computed torque a
relative error ``δ̃_k`` of base parameter ``k`` (regressor column ``Y_k``: ``Z1 q̈1``,
``Z2 q̈2``, the platform's torque, ``f1``, ``f2``) leaves ``ë + Kd ė + Kp e = M⁻¹ Y_k δ̃_k``
with ``M⁻¹`` the true joint mobility (:func:`joint_mobility`, finite on the locus and
losing rank along ``B u2``: the robot cannot err along the direction the law divides
by ``e2``). With ``h`` the impulse response of the outer loop:

    ``e_U(t) = Σ_k B_k |(h * a_k)(t)|,  ė_U(t) = Σ_k B_k |(ḣ * a_k)(t)|,
    a_k = M⁻¹ Y Φ e_k``                                                  (U)

with ``B_k = U_k/(1 − U_k)`` (a model scale in ``[1 − U, 1 + U]``) and ``Φ = I`` for the
paper's law. The previous version used the static far-from-locus error
``max |M⁻¹ Δτ_U| / ωn²`` (or no tracking error at all, only the count); measured on the
second trajectory that put ``ε_min`` below the swept success range.

(R) **The adapted law's residual.** ``robust_tracking`` adapts ``δ`` by
``δ̇ = γ Yᵀ s``, ``s = ė + λ e``, where ``σ_s = 1``. For an adaptation slow against the
loop (averaging), ``s ≈ (λ/Kp) M⁻¹ Y δ̃`` (the static gain of ``(p + λ)/(p² + Kd p + Kp)``),
so the parameter error left at ``t`` is ``δ̃(t) = Φ(t) δ̃(0)`` with

    ``Φ̇ = −γ (λ/Kp) Yᵀ M⁻¹ Y Φ``   where ``r ≥ 2ε``,   ``Φ̇ = 0`` inside   (R)

(:func:`adaptation_residual`): the parameters the plan excites before the window are
learnt at the rate ``γ λ Y_kᵀ M⁻¹ Y_k / Kp`` (friction in about 0.1 s on the paper's
plan, the inertias slower), and (U) with this ``Φ`` is the adapted law's error at the
crossing (3.7 mrad at the paper's first crossing against 10 mrad without adaptation,
0.1 mrad at its second). (R) ignores the box of (A), which only helps.

(W) **The window's own error.** Inside ``r < 2ε`` the projection drops the kernel
component of the feedback; the torque ``Δτ_ε = τ_ε − τ*`` the law drops on the plan
accelerates the joints by ``M⁻¹ Δτ_ε`` and builds, open loop from the window's entry,
``e_W(t) = ∫_{t_in}^{t} (t − s) a(s) ds`` (:func:`open_loop_window_profile`); its
component along ``u2ᵀB`` (the one the feedback does not correct) adds to (U) at the exit
side of the band. Negligible for ``robust_tracking`` (share projection), a few mrad for
the paper's law.

(C) **The platform coasting through the window.** Inside the window the platform's
motion along the kernel direction ``v2`` of ``A`` is neither actuated (``J_T2ᵀ`` loses
rank) nor fed back (``σ σ_s = 0``): its error ``P = v2ᵀ(x − x_d)`` coasts, ``P̈ = 0``,
from its state at the band's entry (``r = 2ε`` before the crossing, ``t_in``), where (U)
still holds. The joints see it through the loop closure to second order: with ``A``'s
rows ``(x − E_i)ᵀ`` the constraint ``½|x − E_i|² = ½ l2_i²`` has the Hessian ``I`` in
``x``, so along ``v2`` and projected on ``u2``

    ``D e_k = e2 P + ½ c P²,   D = |u2ᵀB|,  c = u2·(1, 1)``                (C)

with ``e_k = k̂·(q_d − q)`` the joints' error along the unit kernel row
``k̂ = u2ᵀB/D``, ``e2 = u2ᵀ A v2`` signed (``u2``, ``v2`` oriented continuously along the
plan, so ``e2`` changes sign at the crossing) and ``P = P_in + Ṗ_in (t − t_in)``
(:func:`coasted_corner_errors`; ``P_in``, ``Ṗ_in`` from (U)'s ``e_k``, ``ė_k`` at
``t_in`` through the linear part). After the band's exit the outer loop takes the
excess over (U) back with its free response. Both matter: near the crossing ``e2 → 0``
and ``½ c P²`` carries ``e_k``; the plan's ``e2``, ``D`` and ``c`` change along the
window (``D`` by 16 % on the paper's second crossing). Measured on the worst corner of
the box (model scales 1.1, 0.9, 1.1 and friction 0.8, ideal encoders, ε = 0.09, the
paper's second crossing): ``P`` grows at a constant 44 mm/s from 1.9 to 7.2 mm and the
joints' ``u2ᵀB δq`` follows (C) to 2.4e-6 m² (3 % of its range) where ``e2 P`` alone is off by
up to a factor 2. The first version of (C) linearized ``e2 = ṡ τ`` and held ``D``: it
overshot the measured exit rate by 1.3-1.5×.

(C) depends on the signs of the parameters' errors together, so (T1) is evaluated on the
corners of the declared box as the model can be wrong: each proximal inertia, the
platform's mass and one friction scale for both joints (``model_scale``), each at ±its
bound (16 corners), each with its (U) outside the window, (C) inside and after it, and
the window's own error (W) (the robot's acceleration ``M⁻¹(τ_ε − τ*)`` builds
``q − q_d``). Checked against the closed loop on those 16 corners, with 2^17-count
encoders and one sample of delay (``tests/models/test_thresholds.py``): the paper's law
keeps every corner within 3 N·m from ε = 0.09 on the paper's plan (one corner over at
0.085, five at 0.08) and 0.08 on the second trajectory (three over at 0.075), where the
tool gives 0.092 and 0.082; ``robust_tracking`` keeps all 32 (delay 0 and 1) at 0.042,
where the tool gives 0.046. The box (U) with independent signs per joint, angle and rate
(``coast_kernel=False``, the previous default) gave 0.064 and 0.058 for the paper's law:
below the swept transition, because it has the loop correct the kernel error inside the
window.

**Upper end — the error of the kernel-free model over the window it opens (T2).** On
the plan (``u = q̈_d``, no feedback) the law with threshold ``ε`` differs from ``τ*`` only
inside ``r < 2ε``; the window is wide enough to err when the error (W) reaches the error
the model uncertainty already costs, ``e_b = max |M⁻¹ Δτ_U| / ωn²`` (with
``Δτ_U = Σ_k U_k |Y_k|``):

    ``ε_max = max {ε : max_t |e_W(t)| ≤ e_b}``                          (T2)

(bisection on ``log ε``). The paper's projection drops the actuator-side torque too and
reaches ``e_b`` at ``ε ≈ 0.15`` on the paper's plan, where ``robust_tracking``'s share
projection stays below it up to ``ε ≈ 0.3`` (then (T3) binds).

The window is also where the loop is open along the kernel. A window no longer than the
outer loop's settling time ``T_s`` (2 % of the peak of ``h``; ``ωn T_s ≈ 6.6`` critically
damped) is a transient the loop already has; ``r`` passes through the band at the plan's
rate ``ṙ``, so the window ``r < 2ε`` lasts ``4ε/ṙ``:

    ``ε_max = min(ε_max(T2), ṙ T_s / 4)``                               (T3)

**Recommended** value (E): the admissible ``ε`` with the least predicted worst-case joint
error, the largest ``|q_d − q|`` over the corners of (C) near every crossing, compared on
:data:`RECOMMENDATION_POINTS` log-spaced values of the interval (``predicted_error`` in
the result); errors within :data:`RECOMMENDATION_TOLERANCE` (1 %) of the least are equal,
and the narrowest of them wins (:func:`least_predicted_error`). A longer window lets the
platform coast longer, so on the shipped plans it grows with ``ε`` and the recommendation
is ``ε_min``; the torque bound there is the worst corner's, 2-9 % above the closed loop's
on the paper's plans (see (C)). The swept errors agree: on ``second_crossing.yaml`` the
paper's law's median max joint error is 7.0 mrad at ε = 0.075 and 14.9 at 0.1, so the
geometric mean of the ends (the previous rule) cost twice the best. With
``coast_kernel=False`` the recommendation is that geometric mean. An empty interval
(``ε_min ≥ ε_max``) is reported as such, with the recommendation at ``ε_min`` (the torque
bound is the hard one).

**Validity, measured** (20 perturbed draws of ``epsilon_sweep`` /
``second_crossing_epsilon_sweep``, the tool given the draws' worst sensors, 2^17 counts
and one sample of delay; success = crossing as planned with peak torque ≤ 3 N·m): see
the README's table (the intervals lie inside the swept success ranges and cover half of
them or more; the recommended values run through the 100 draws of the robustness
campaigns).

**LPJTS** (:func:`lpjts_thresholds`): the same bounds on ``|ρ|`` [m], ``Jd``'s singular
value ``|ρ|`` in place of ``e2`` (the classical ``θ̈ = u⊥·e/ρ`` and the projection's
``σ_s w_p,θ/ρ`` divide the slot's inertial torque ``I_θ θ̈`` twice by ``ρ``); (T1) by
:func:`lpjts_band_peak_torque` (the seen state: the plan one delay earlier, the slider
off by the uncertainty's error along the slot, the encoders' counts, ``(θ, ρ)`` from the
slot encoder); (T2), (T3) as above, (T2) with the slotted robot's joint mobility
(:func:`slot_joint_mobility`: near the pivot the slot's inertia ``I_θ/ρ²`` takes the
motion across the slot). What was wrong: (T1) had only the encoders' count in ``δu`` and
no delay, so with ideal encoders it fell to the sampling floor (0.19 mm), where the law
demands 660 N·m; and (T2) divided the dropped torque by ``Z`` alone, which overstates the
window's error near the pivot (2.4 mm where the error starts to grow at about 5 mm).
Measured on ``lpjts_epsilon_sweep`` (20 draws of ``lpjts_robustness``): within 3 N·m from
5 mm (2.5 mm: 5 of 20, peak 7.7 N·m; (T1) predicts 8.2 N·m there for the worst sensors,
2^12-count slot encoder and one sample of delay, and ``ε_min`` = 5.1 mm); the median error
is 3.5 mrad at 5 mm and 11.8 at 7.5 mm, (T2) ends the interval at 7.1 mm.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from models.control.computed_torque import JointGains, five_bar_torque
from models.control.lpjts import lpjts_torque, planned_lpjts_torque
from models.control.tracking import ModelUncertainty, tracking_lags
from models.estimation.forward_geometry import end_effector_velocity_estimate, select_branch
from models.mechanisms.slotted_five_bar import SlottedState

#: Torque limit [N·m] when the robot declares none (the paper's actuators reach about
#: 2.5 N·m on its experiment; the laws' campaigns peak at 2.53).
DEFAULT_TORQUE_LIMIT = 3.0
#: Plan time [s] added before and after each planned crossing window for the bounds (a
#: large ε opens a window r < 2ε longer than the planned one).
WINDOW_MARGIN = 0.2
#: Points of the admissible interval, log-spaced, where (E) compares the predicted error.
RECOMMENDATION_POINTS = 9
#: (E)'s resolution: predicted errors within this fraction of the least one are equal
#: (below the accuracy of the bounds that make them), and the narrowest window wins.
RECOMMENDATION_TOLERANCE = 0.01
#: Search range of the thresholds (the σ transition needs 0 < ε < 0.5).
SEARCH_RANGE = (1e-3, 0.49)


def least_predicted_error(candidates, errors) -> float:
    """(E): the smallest of the ``candidates`` (increasing ``ε``) whose predicted error is
    within :data:`RECOMMENDATION_TOLERANCE` of the least of ``errors``: the narrowest
    window among the equally good (it keeps the least of the path on the kernel-free
    model, which the bounds count only through (W))."""
    errors = np.asarray(errors, float)
    best = float(errors.min())
    return float(candidates[int(np.argmax(errors <= best * (1.0 + RECOMMENDATION_TOLERANCE)))])


@dataclass(frozen=True, kw_only=True)
class LoopSpecification:
    """What the bounds depend on besides the plan: gains, control period [s], encoder
    counts per revolution (0 = ideal), transport delay [samples], whether the law
    predicts the delay away, torque limit [N·m], the declared model uncertainty and, for
    an adaptive law, its adaptation gain γ [1/(N·m·rad)] (0: none), error filter λ [1/s]
    (``None``: ``ωn``) and learning margin on ``1/κ`` (``None``: where ``σ_s = 1``)."""

    gains: JointGains
    period: float
    counts_per_revolution: int
    delay_samples: int
    predicts_delay: bool
    torque_limit: float
    uncertainty: ModelUncertainty
    adaptation_gain: float = 0.0
    error_filter: float | None = None
    learning_margin: float | None = None
    #: Apply (C) on the corners of the declared box (the default); ``False``: the
    #: closed-loop (U) with independent signs per joint, angle and rate.
    coast_kernel: bool = True

    @property
    def natural_frequency(self) -> float:
        return math.sqrt(self.gains.kp)

    @property
    def damping_ratio(self) -> float:
        return self.gains.kd / (2.0 * self.natural_frequency)

    @property
    def filter_rate(self) -> float:
        """λ [1/s] of the adaptation's error ``s = ė + λ e``."""
        return self.natural_frequency if self.error_filter is None else float(self.error_filter)

    def measurement_lags(self) -> tuple[float, float]:
        """``(angle, rate)`` [s]: how old the law's view of ``q`` and ``q̇`` is, ``d T`` and
        ``d T + T/2`` for quantized encoders (the backward difference is the mean rate over
        the last period, :func:`models.control.tracking.tracking_lags`); ``(0, 0)`` when
        the law predicts the measurement to the present ((P))."""
        if self.predicts_delay:
            return 0.0, 0.0
        return tracking_lags(period=self.period, delay_samples=self.delay_samples,
                             quantized=self.counts_per_revolution > 0)

    @property
    def count(self) -> float:
        """One encoder count [rad] (0 for an ideal encoder)."""
        return 0.0 if self.counts_per_revolution == 0 else 2 * math.pi / self.counts_per_revolution


def impulse_response(t: np.ndarray, gains: JointGains) -> np.ndarray:
    """``h(t)`` of ``1/(p² + Kd p + Kp)`` (t ≥ 0): critically, under- or over-damped."""
    wn = math.sqrt(gains.kp)
    zeta = gains.kd / (2.0 * wn)
    t = np.asarray(t, float)
    if abs(zeta - 1.0) < 1e-9:
        return t * np.exp(-wn * t)
    if zeta < 1.0:
        wd = wn * math.sqrt(1.0 - zeta * zeta)
        return np.exp(-zeta * wn * t) * np.sin(wd * t) / wd
    root = wn * math.sqrt(zeta * zeta - 1.0)
    a, b = zeta * wn - root, zeta * wn + root
    return (np.exp(-a * t) - np.exp(-b * t)) / (b - a)


def impulse_response_rate(t: np.ndarray, gains: JointGains) -> np.ndarray:
    """``ḣ(t)``, the time derivative of :func:`impulse_response` (``ḣ(0) = 1``)."""
    wn = math.sqrt(gains.kp)
    zeta = gains.kd / (2.0 * wn)
    t = np.asarray(t, float)
    if abs(zeta - 1.0) < 1e-9:
        return (1.0 - wn * t) * np.exp(-wn * t)
    if zeta < 1.0:
        wd = wn * math.sqrt(1.0 - zeta * zeta)
        return np.exp(-zeta * wn * t) * (np.cos(wd * t) - zeta * wn / wd * np.sin(wd * t))
    root = wn * math.sqrt(zeta * zeta - 1.0)
    a, b = zeta * wn - root, zeta * wn + root
    return (b * np.exp(-b * t) - a * np.exp(-a * t)) / (b - a)


def settling_time(gains: JointGains, fraction: float = 0.02) -> float:
    """The time [s] after which the impulse response ``h`` of the outer loop stays below
    ``fraction`` of its peak (critically damped: ``ωn t ≈ 6.64`` for 2 %)."""
    wn = math.sqrt(gains.kp)
    t = np.linspace(0.0, 40.0 / wn, 40001)
    h = np.abs(impulse_response(t, gains))
    above = np.nonzero(h > fraction * h.max())[0]
    return float(t[above[-1]])


def open_loop_window_profile(times, acceleration_error, inside):
    """``(e, ė)`` per sample and joint [rad, rad/s]: ``∫_{t_in}^{t} (t − s) a(s) ds`` and
    ``∫_{t_in}^{t} a(s) ds`` over each run of samples where ``inside`` holds (the window,
    entered at ``t_in``), 0 elsewhere: the error an acceleration error ``a`` [rad/s², rows
    per joint] builds with no feedback, as inside the window where the projection drops
    the kernel component of the feedback too."""
    times = np.asarray(times, float)
    a = np.asarray(acceleration_error, float)
    dt = float(times[1] - times[0])
    inside = np.asarray(inside, bool)
    error, rate = np.zeros_like(a), np.zeros_like(a)
    index, n = 0, len(times)
    while index < n:
        if not inside[index]:
            index += 1
            continue
        end = index
        while end < n and inside[end]:
            end += 1
        t, seg = times[index:end].reshape(-1, *([1] * (a.ndim - 1))), a[index:end]
        first, moment = np.cumsum(seg, axis=0) * dt, np.cumsum(t * seg, axis=0) * dt
        error[index:end], rate[index:end] = t * first - moment, first
        index = end
    return error, rate


def open_loop_window_error(times, acceleration_error, inside) -> float:
    """``max_t |∫_{t_in}^{t} (t − s) a(s) ds|`` [rad] of :func:`open_loop_window_profile`."""
    return float(np.abs(open_loop_window_profile(times, acceleration_error, inside)[0]).max())


def _bisect_log(predicate, low: float, high: float, iterations: int = 30) -> float:
    """Largest ``x`` in ``[low, high]`` with ``predicate(x)`` true, assuming it is true
    below some point and false above (``low`` if false at ``low``, ``high`` if true
    there)."""
    if not predicate(low):
        return low
    if predicate(high):
        return high
    a, b = math.log(low), math.log(high)
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        if predicate(math.exp(mid)):
            a = mid
        else:
            b = mid
    return math.exp(a)


def admissible_range(admissible, low: float, high: float, *, points: int = 16,
                     iterations: int = 10) -> tuple[float, float]:
    """The widest run ``[a, b] ⊂ [low, high]`` (on a log scale) where ``admissible(ε)``
    holds: scanned on ``points`` log-spaced values, each end then refined by bisection
    on ``log ε`` against its failing neighbour. ``(high, high)`` when it holds nowhere."""
    grid = np.geomspace(low, high, points)
    ok = [bool(admissible(float(e))) for e in grid]
    best, start = None, None
    for i, good in enumerate([*ok, False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if best is None or grid[i - 1] / grid[start] > grid[best[1]] / grid[best[0]]:
                best = (start, i - 1)
            start = None
    if best is None:
        return float(high), float(high)
    first, last = best
    a, b = float(grid[first]), float(grid[last])
    if first > 0:
        bad, good = math.log(grid[first - 1]), math.log(a)
        for _ in range(iterations):
            mid = 0.5 * (bad + good)
            bad, good = (bad, mid) if admissible(math.exp(mid)) else (mid, good)
        a = math.exp(good)
    if last < points - 1:
        good, bad = math.log(b), math.log(grid[last + 1])
        for _ in range(iterations):
            mid = 0.5 * (bad + good)
            good, bad = (mid, bad) if admissible(math.exp(mid)) else (good, mid)
        b = math.exp(good)
    return a, b


def interval(lower: float, upper: float) -> dict:
    """``{"min", "max", "recommended", "empty"}``: geometric mean when not empty."""
    empty = not lower < upper
    recommended = lower if empty else math.sqrt(lower * upper)
    return {"min": float(lower), "max": float(upper), "recommended": float(recommended),
            "empty": bool(empty)}


# ----------------------------------------------------------------------------- Type 2
def joint_mobility(A, B, inertia, platform_mass) -> np.ndarray:
    """``M⁻¹`` [1/(kg·m²)] of the true joint-space inertia ``M = Z + m Bᵀ A⁻ᵀ A⁻¹ B`` of
    the paper's model, in the form finite on the locus:
    ``M⁻¹ = B⁻¹ A Aᵀ (K A Aᵀ + m I)⁻¹ B⁻ᵀ`` with ``K = B⁻ᵀ Z B⁻¹`` (as ``e2 → 0`` it
    loses rank: a torque along ``B u2`` no longer moves the joints)."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    b_inv = np.diag(1.0 / np.diag(B))
    K = b_inv.T @ np.diag(inertia) @ b_inv
    AAt = A @ A.T
    return b_inv @ AAt @ np.linalg.inv(K @ AAt + platform_mass * np.eye(2)) @ b_inv.T


def adaptation_residual(regressor, mobility, learning, *, gain: float, filter_rate: float,
                        kp: float, dt: float) -> np.ndarray:
    """``Φ(t)`` (rows ``(n, 5, 5)``) of (R): the share of the initial parameter error
    ``δ̃(0)`` the adaptation (A) has left at each sample, ``δ̃(t) = Φ(t) δ̃(0)``, from
    ``Φ̇ = −γ (λ/Kp) Yᵀ M⁻¹ Y Φ`` (explicit Euler over ``dt``, as the law steps (A)) where
    ``learning`` holds and ``Φ̇ = 0`` elsewhere (the law holds δ there). ``gain = 0``:
    ``Φ = I`` (no adaptation, the paper's law)."""
    Y, W = np.asarray(regressor, float), np.asarray(mobility, float)
    n, _, k = Y.shape
    phi = np.empty((n, k, k))
    current = np.eye(k)
    rate = gain * filter_rate / kp * dt
    for i in range(n):
        phi[i] = current
        if rate > 0.0 and learning[i]:
            current = current - rate * (Y[i].T @ W[i] @ Y[i]) @ current
    return phi


def error_response(times, acceleration, gains: JointGains) -> tuple[np.ndarray, np.ndarray]:
    """``(e, ė)`` of ``ë + Kd ė + Kp e = a`` from rest: ``e = h * a``, ``ė = ḣ * a`` on the
    uniform grid ``times`` (``acceleration`` rows per sample, any trailing shape;
    trapezoidal weight at the present sample, where ``ḣ(0) = 1``)."""
    times = np.asarray(times, float)
    a = np.asarray(acceleration, float)
    dt, n = float(times[1] - times[0]), len(times)
    lags = np.arange(n) * dt
    h, h_dot = impulse_response(lags, gains) * dt, impulse_response_rate(lags, gains) * dt
    h[0], h_dot[0] = 0.5 * h[0], 0.5 * h_dot[0]  # trapezoidal at the present sample
    flat = a.reshape(n, -1)
    e, e_dot = np.empty_like(flat), np.empty_like(flat)
    for column in range(flat.shape[1]):
        e[:, column] = np.convolve(flat[:, column], h)[:n]
        e_dot[:, column] = np.convolve(flat[:, column], h_dot)[:n]
    return e.reshape(a.shape), e_dot.reshape(a.shape)


def uncertainty_error(times, regressor, mobility, residual, bounds, gains: JointGains):
    """``(e_U, ė_U)`` [rad, rad/s] per sample and joint (U): the worst tracking error the
    declared uncertainty leaves at each instant, ``Σ_k B_k |h * a_k|`` with
    ``a_k = M⁻¹ Y Φ e_k`` (the robot's response to a relative error of one in parameter
    ``k`` as the adaptation leaves it) and ``B_k = U_k/(1 − U_k)`` the box of (A); the sign
    of each parameter's error is the worst for each joint separately."""
    a = parameter_accelerations(regressor, mobility, residual)
    e, e_dot = error_response(times, a, gains)
    b = np.asarray(bounds, float)
    return np.abs(e) @ b, np.abs(e_dot) @ b


def parameter_accelerations(regressor, mobility, residual) -> np.ndarray:
    """``a_k = M⁻¹ Y Φ e_k`` [rad/s²] per sample, joint and parameter ``(n, 2, 5)``: the
    joints' acceleration error a relative error of one in parameter ``k`` at the start
    causes, as the adaptation leaves it (``Φ``, :func:`adaptation_residual`)."""
    return np.einsum("nij,njk,nkl->nil", mobility, regressor, residual)


def coasted_corner_errors(times, responses, rates, frame, *, crossing_time: float,
                          eps: float, rate: float, gains: JointGains, weights):
    """(C): the joints' error ``e = q_d − q`` and its rate [rad, rad/s], rows
    ``(corners, n, 2)``, for each corner ``w`` of the declared box (``weights`` rows, the
    signed relative parameter errors), from the per-parameter responses ``(e_p, ė_p)`` of
    (U) (rows ``(n, 2, 5)``): ``e = Σ_p w_p e_p`` except that from the band's entry
    ``t_in`` (``r = 2ε`` before the crossing) to its exit ``t_out`` the component along the
    unit kernel row ``k̂`` is the coasting platform's,

        ``D e_k = e2 P + ½ c P²,   P = P_in + Ṗ_in (t − t_in)``

    (``P_in``, ``Ṗ_in`` from the entry state through the linear part), and after the exit
    the outer loop's free response from the excess it leaves at ``t_out``. ``frame``: the
    plan's ``rows`` ``k̂`` (n, 2), ``D = |u2ᵀB|`` [m²], the signed ``e2 = u2ᵀ A v2`` [m] and
    ``c = u2·(1, 1)`` (n,), ``u2`` and ``v2`` oriented continuously along the plan."""
    times = np.asarray(times, float)
    e, e_dot = np.asarray(responses, float), np.asarray(rates, float)
    w = np.asarray(weights, float)
    rows, D, e2, c = (np.asarray(frame[k], float) for k in ("rows", "D", "e2", "c"))
    E = np.einsum("npk,ck->cnp", e, w)
    V = np.einsum("npk,ck->cnp", e_dot, w)
    n = len(times)
    span = 2.0 * eps / rate
    first = int(np.searchsorted(times, crossing_time - span))
    last = int(np.searchsorted(times, crossing_time + span, side="right")) - 1
    if first >= n or last <= first:
        return E, V
    dt = float(times[1] - times[0])
    e2_rate, D_rate = np.gradient(e2, dt), np.gradient(D, dt)
    along = np.einsum("nj,cnj->cn", rows, E)              # k̂·e per corner
    along_rate = np.einsum("nj,cnj->cn", rows, V)
    N_in = D[first] * along[:, first]
    N_rate_in = D[first] * along_rate[:, first] + D_rate[first] * along[:, first]
    P_in = N_in / e2[first]
    P_rate = (N_rate_in - e2_rate[first] * P_in) / e2[first]
    window = np.arange(first, last + 1)
    P = P_in[:, None] + (times[window] - times[first])[None, :] * P_rate[:, None]
    N = e2[window] * P + 0.5 * c[window] * P**2
    N_rate = e2_rate[window] * P + (e2[window] + c[window] * P) * P_rate[:, None]
    coasted = N / D[window]
    coasted_rate = N_rate / D[window] - N * D_rate[window] / D[window] ** 2
    k = rows[window]
    E[:, window] += k[None] * (coasted - along[:, window])[:, :, None]
    V[:, window] += k[None] * (coasted_rate - along_rate[:, window])[:, :, None]
    later = np.arange(last + 1, n)
    if len(later):
        lag = times[later] - times[last]
        h, h_dot = impulse_response(lag, gains), impulse_response_rate(lag, gains)
        excess = coasted[:, -1] - along[:, last]
        excess_rate = coasted_rate[:, -1] - along_rate[:, last]
        decay = np.outer(excess, h_dot + gains.kd * h) + np.outer(excess_rate, h)
        decay_rate = np.outer(excess, -gains.kp * h) + np.outer(excess_rate, h_dot)
        E[:, later] += rows[later][None] * decay[:, :, None]
        V[:, later] += rows[later][None] * decay_rate[:, :, None]
    return E, V


def _plan_samples(trajectory, times):
    return [trajectory.references(float(t)) for t in times]


def _regressor(model, sample, smoothing, z) -> tuple[np.ndarray, np.ndarray]:
    """``(Y, τ*)`` at a plan sample: the regressor of (A) (columns ``Z1 q̈1``, ``Z2 q̈2``,
    the platform's torque, ``f1``, ``f2``) and the exact inverse dynamics ``τ*``."""
    x, x_dot, _, q, q_dot, q_ddot = sample
    exact = five_bar_torque(model, kind="robust_tracking", x=x, x_dot=x_dot, q=q,
                            q_dot=q_dot, u=q_ddot, q_dot_d=q_dot, epsilon=1e-4,
                            epsilon_s=1e-4, friction_smoothing_velocity=smoothing)
    f = model.friction_torque(q_dot, smoothing)
    p = exact.platform_torque
    Y = np.array([[z[0] * q_ddot[0], 0.0, p[0], f[0], 0.0],
                  [0.0, z[1] * q_ddot[1], p[1], 0.0, f[1]]])
    return Y, np.asarray(exact.torque, float)


#: Signs of the worst-case measurement and tracking errors of (T1): each joint's angle and
#: rate error independently ±.
_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=4)))
#: Where (T1) looks in the band, as fractions of ``2ε`` on each side of a crossing: its
#: outer edge (where ``σ σ_s / r²`` peaks for a given inconsistency) and inwards.
BAND_POINTS = (2.0, 1.75, 1.5, 1.25, 1.0, 0.9, 0.8, 0.7, 0.6)


def band_times(times, r, crossing_index: int, eps: float) -> list[float]:
    """The instants [s] on each side of the crossing at sample ``crossing_index`` where the
    plan's ``1/κ`` passes ``f · 2ε`` for ``f`` in :data:`BAND_POINTS` (linear
    interpolation between samples; sides that never reach it are skipped)."""
    found = []
    n = len(r)
    for step in (-1, 1):
        for fraction in BAND_POINTS:
            target = fraction * 2.0 * eps
            k = crossing_index
            while 0 <= k + step < n and r[k] < target:
                k += step
            if r[k] < target or k == crossing_index:
                continue
            inner = k - step
            w = (target - r[inner]) / (r[k] - r[inner])
            found.append(float(times[inner] + w * (times[k] - times[inner])))
    return found


def _seen_plan(trajectory, t, lag, rate_lag):
    """The plan at ``t`` and what the loop sees of it: ``(x_seen, q_seen, q̇_seen)`` one
    measurement lag earlier (``lag`` for the angles, ``rate_lag`` for the rates) and the
    references ``(ẋ_d, q_d, q̇_d, q̈_d)`` at ``t``."""
    _, x_dot_d, _, q_d, q_dot_d, q_ddot_d = trajectory.references(t)
    x_seen, _, _, q_seen, _, _ = trajectory.references(t - lag)
    q_dot_seen = trajectory.references(t - rate_lag)[4]
    return (x_seen, q_seen, q_dot_seen), (x_dot_d, q_d, q_dot_d, q_ddot_d)


def _seen_state_torque(*, robot, model, kind, references, x_seen, q, q_dot, eps,
                       gains: JointGains, smoothing) -> float:
    """The largest ``|τ_j|`` [N·m] the law ``kind`` with ``ε = ε_s = eps`` demands when it
    sees the joints ``(q, q̇)`` against ``references = (ẋ_d, q_d, q̇_d, q̈_d)``, with the
    estimator's end-effector state: the forward-geometry branch nearest ``x_seen``, and
    ``ẋ = −A⁻¹B q̇`` with its ``ker A`` component blended with the plan's by ``σ``."""
    x_dot_d, q_d, q_dot_d, q_ddot_d = references
    x = select_branch(robot, q, x_seen).position
    x_dot, _ = end_effector_velocity_estimate(robot, x, q, q_dot, x_dot_d, eps)
    u = q_ddot_d + gains.kp * (q_d - q) + gains.kd * (q_dot_d - q_dot)
    tau = five_bar_torque(model, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=u,
                          q_dot_d=q_dot_d, epsilon=eps, epsilon_s=eps,
                          friction_smoothing_velocity=smoothing).torque
    return float(np.abs(tau).max())


def band_peak_torque(*, robot, model, kind, trajectory, instants, times, eps,
                     spec: LoopSpecification, error, error_rate, smoothing) -> float:
    """(T1): the largest ``|τ_j|`` [N·m] the law ``kind`` with ``ε = ε_s = eps`` demands
    at the plan's ``instants`` (in the band, :func:`band_times`) when the state it sees is
    the plan's (one delay earlier unless the law predicts it away) off by
    ``±(e_U + Δ/2)`` in each joint angle and ``±(ė_U + Δ/T)`` in each joint rate
    (``error``, ``error_rate``: (U) on the grid ``times``), with the estimator's
    end-effector state (:func:`_seen_state_torque`)."""
    period = spec.period if spec.period > 0.0 else 1e-3
    lag, rate_lag = spec.measurement_lags()
    worst = 0.0
    for t in instants:
        (x_seen, q_seen, q_dot_seen), references = _seen_plan(trajectory, t, lag, rate_lag)
        angle = np.array([np.interp(t, times, error[:, j]) for j in (0, 1)]) \
            + 0.5 * spec.count
        rate = np.array([np.interp(t, times, error_rate[:, j]) for j in (0, 1)]) \
            + spec.count / period
        for signs in _SIGNS:
            worst = max(worst, _seen_state_torque(
                robot=robot, model=model, kind=kind, references=references, x_seen=x_seen,
                q=q_seen + signs[:2] * angle, q_dot=q_dot_seen + signs[2:] * rate, eps=eps,
                gains=spec.gains, smoothing=smoothing))
    return worst


def band_peak_torque_corners(*, robot, model, kind, trajectory, instants, times, eps,
                             spec: LoopSpecification, errors, rates, smoothing) -> float:
    """(T1) on signed errors: as :func:`band_peak_torque`, the seen joints the plan's (one
    delay earlier unless predicted) minus each corner's ``e = q_d − q`` and its rate
    (``errors``, ``rates``: rows ``(corners, n, 2)`` on ``times``), each rate then off by
    ``±Δ/T`` (both signs per joint) and each angle by ``Δ/2`` away from the plan (the
    count is a fraction of a percent of the corners' angle errors)."""
    period = spec.period if spec.period > 0.0 else 1e-3
    lag, rate_lag = spec.measurement_lags()
    rate_noise = np.array(list(itertools.product((-1.0, 1.0), repeat=2))) * (
        spec.count / period)
    dt = float(times[1] - times[0])
    worst = 0.0
    for t in instants:
        (x_seen, q_seen, q_dot_seen), references = _seen_plan(trajectory, t, lag, rate_lag)
        i = min(max(int((t - times[0]) // dt), 0), len(times) - 2)
        f = (t - times[i]) / dt
        e_now = (1.0 - f) * errors[:, i] + f * errors[:, i + 1]
        v_now = (1.0 - f) * rates[:, i] + f * rates[:, i + 1]
        for e, v in zip(e_now, v_now, strict=True):
            q = q_seen - e - np.sign(e) * (0.5 * spec.count)
            for offset in rate_noise:
                worst = max(worst, _seen_state_torque(
                    robot=robot, model=model, kind=kind, references=references,
                    x_seen=x_seen, q=q, q_dot=q_dot_seen - v + offset, eps=eps,
                    gains=spec.gains, smoothing=smoothing))
    return worst


def type2_thresholds(*, robot, model, trajectory, spec: LoopSpecification, kind: str,
                     friction_smoothing_velocity=None) -> dict:
    """The interval of (T1)-(T3) for the five-bar plan ``trajectory`` of ``robot``
    tracked by the law ``kind`` (robust | robust_tracking) on the controller's ``model``.
    Returns ``{"epsilon": {...}, "epsilon_s": {...}, "crossings": [per crossing: the
    terms of the bounds], ...}``."""
    period = spec.period if spec.period > 0.0 else 1e-3
    smoothing = friction_smoothing_velocity
    z = np.asarray(model.proximal_inertias, float)
    m = float(model.end_effector_mass)
    wn = spec.natural_frequency
    times = np.arange(0.0, trajectory.duration, period)
    samples = _plan_samples(trajectory, times)
    mobility, regressor, exact_all, r, kernel, rows = [], [], [], [], [], []
    frame = {"D": [], "e2": [], "c": []}
    v2_previous = None
    for s in samples:
        A, B = robot.kinematic_matrices(s[0], s[3])
        mobility.append(joint_mobility(A, B, z, m))
        U, singular, Vt = np.linalg.svd(A)
        r.append(singular[1] / singular[0])
        u2, v2 = U[:, 1], Vt[1]
        row = u2 @ B  # u2ᵀB: the joint direction the projection leaves open loop
        if rows and row @ rows[-1] < 0.0:  # one orientation along the plan (for (C))
            u2, row = -u2, -row
        if v2_previous is not None and v2 @ v2_previous < 0.0:
            v2 = -v2
        v2_previous = v2
        frame["D"].append(float(np.linalg.norm(row)))
        frame["e2"].append(float(u2 @ A @ v2))
        frame["c"].append(float(u2.sum()))
        row = row / np.linalg.norm(row)
        rows.append(row)
        kernel.append(np.outer(row, row))
        Y, exact = _regressor(model, s, smoothing, z)
        regressor.append(Y)
        exact_all.append(exact)
    mobility, regressor, r = np.array(mobility), np.array(regressor), np.array(r)
    kernel, rows = np.array(kernel), np.array(rows)
    frame = {"rows": rows, **{k: np.array(v) for k, v in frame.items()}}
    bounds = np.asarray(spec.uncertainty.correction_bounds(), float)
    # e_b of (T2): the error the declared uncertainty costs at its worst instant.
    u = spec.uncertainty
    weights = np.array([u.inertia, u.inertia, u.mass, u.friction, u.friction])
    uncertain = np.abs(regressor) @ weights
    e_b = float(np.abs(np.einsum("nij,nj->ni", mobility, uncertain)).max()) / (wn * wn) \
        + 0.5 * spec.count
    planned = float(np.abs(np.array(exact_all)).max())
    # The corners of the declared box as the model's scales can be wrong: each proximal
    # inertia, the platform's mass and one friction scale for both joints
    # (``model_scale.friction``), each at ±its bound.
    corners = np.array([(a, b, m_, f, f) for a, b, m_, f in
                        itertools.product((-1.0, 1.0), repeat=4)]) * bounds
    adapts = spec.adaptation_gain > 0.0
    cache: dict[float, tuple] = {}

    def responses_at(eps):
        """The per-parameter responses ``(h * a_p, ḣ * a_p)`` of (U), rows ``(n, 2, 5)``,
        with the adaptation learning where it does at ``eps`` (see (R))."""
        key = eps if adapts else 0.0
        if key not in cache:
            learning = r >= (2.0 * eps if spec.learning_margin is None else spec.learning_margin)
            residual = adaptation_residual(regressor, mobility, learning,
                                           gain=spec.adaptation_gain,
                                           filter_rate=spec.filter_rate, kp=spec.gains.kp,
                                           dt=period)
            cache[key] = error_response(
                times, parameter_accelerations(regressor, mobility, residual), spec.gains)
        return cache[key]

    def uncertainty_at(eps):
        """(U) as a box: per joint, the worst sign of each parameter's error."""
        e, e_dot = responses_at(eps)
        return np.abs(e) @ bounds, np.abs(e_dot) @ bounds

    settle = settling_time(spec.gains)
    lower, upper, details = SEARCH_RANGE[0], SEARCH_RANGE[1], []
    coasted_errors = []  # per crossing, with (C): ε → the corners' largest joint error
    for crossing in trajectory.crossings:
        lo, hi = crossing.window
        lo, hi = max(0.0, lo - WINDOW_MARGIN), min(trajectory.duration, hi + WINDOW_MARGIN)
        near = np.nonzero((times >= lo) & (times <= hi + period / 2))[0]
        middle = int(np.argmin(np.abs(times - crossing.sign_change_time)))
        rate = _inverse_condition_rate(robot, trajectory, crossing.sign_change_time, period)
        grid = times[near]
        plan = [samples[i] for i in near]
        exact = np.array([exact_all[i] for i in near])
        weights_near = mobility[near]

        def window_profile(eps, plan=plan, exact=exact, grid=grid, weights=weights_near,
                           r=r[near]):
            """(W): the error the law's dropped torque builds on the plan, open loop in
            the window ``r < 2ε``."""
            law = np.array([_law_torque(model, kind, s[0], s[1], s[3], s[4], s[5], eps,
                                        smoothing) for s in plan])
            acceleration = np.einsum("nij,nj->ni", weights, law - exact)
            return open_loop_window_profile(grid, acceleration, r < 2.0 * eps)

        def small_enough(eps):
            return float(np.abs(window_profile(eps)[0]).max()) <= e_b

        eps_plan = _bisect_log(small_enough, *SEARCH_RANGE, iterations=16)
        eps_settle = rate * settle / 4.0
        eps_max = min(eps_plan, eps_settle)

        def coasted_corners(eps, *, near=near, t_s=crossing.sign_change_time, rate=rate,
                            window_profile=window_profile):
            """Each corner's error and rate with (C) and the window's own error (W): the
            robot's acceleration ``M⁻¹(τ_ε − τ*)`` builds ``q − q_d``."""
            e, e_dot = responses_at(eps)
            errors, rates = coasted_corner_errors(times, e, e_dot, frame, crossing_time=t_s,
                                                  eps=eps, rate=rate, gains=spec.gains,
                                                  weights=corners)
            window, window_rate = window_profile(eps)
            errors[:, near] -= np.einsum("nij,nj->ni", kernel[near], window)[None]
            rates[:, near] -= np.einsum("nij,nj->ni", kernel[near], window_rate)[None]
            return errors, rates

        if spec.coast_kernel:
            coasted_errors.append(
                lambda eps, near=near, corners_of=coasted_corners: float(
                    np.abs(corners_of(eps)[0][:, near]).max()))

        def peak_torque(eps, middle=middle, near=near):
            """(T1): with (C) on each corner of the box, or on the (U) box with (W)."""
            common = dict(robot=robot, model=model, kind=kind, trajectory=trajectory,
                          instants=band_times(times, r, middle, eps), times=times, eps=eps,
                          spec=spec, smoothing=smoothing)
            if spec.coast_kernel:
                errors, rates = coasted_corners(eps)
                return band_peak_torque_corners(errors=errors, rates=rates, **common)
            error, error_rate = uncertainty_at(eps)
            # (W): the error the law's dropped torque builds in the window, open loop along
            # u2ᵀB (the feedback acts on the rest).
            window, window_rate = window_profile(eps)
            error[near] += np.abs(np.einsum("nij,nj->ni", kernel[near], window))
            error_rate[near] += np.abs(np.einsum("nij,nj->ni", kernel[near], window_rate))
            return band_peak_torque(error=error, error_rate=error_rate, **common)

        # (T1) between the sampling floor and the upper end: the widest range of ε where
        # the band's torque fits the limit (it can bind at both ends: for the paper's law
        # the window's own error, (W), grows with ε).
        floor = max(SEARCH_RANGE[0], rate * period)
        eps_torque, eps_torque_max = admissible_range(
            lambda eps: peak_torque(eps) <= spec.torque_limit, floor, eps_max)
        eps_min = max(eps_torque, rate * period)
        eps_max = min(eps_max, eps_torque_max)
        error, error_rate = uncertainty_at(eps_min)
        at = middle
        details.append({"time": float(crossing.sign_change_time),
                        "inverse_condition_rate": rate,
                        "epsilon_min": float(eps_min), "epsilon_max": float(eps_max),
                        "epsilon_min_torque": float(eps_torque),
                        "epsilon_max_torque": float(eps_torque_max),
                        "epsilon_min_sampling": float(rate * period),
                        "epsilon_max_plan_error": float(eps_plan),
                        "epsilon_max_settling": float(eps_settle),
                        "uncertainty_error_at_crossing_rad": float(np.max(error[at])),
                        "uncertainty_error_rate_at_crossing_rad_s": float(
                            np.max(error_rate[at])),
                        "peak_torque_at_min_Nm": float(peak_torque(eps_min))})
        lower, upper = max(lower, eps_min), min(upper, eps_max)
    chosen = interval(lower, upper)
    predicted = None
    if coasted_errors and not chosen["empty"]:
        # (E): the admissible ε with the least predicted worst-case joint error.
        grid = np.geomspace(lower, upper, RECOMMENDATION_POINTS)
        errors = [max(f(float(eps)) for f in coasted_errors) for eps in grid]
        chosen["recommended"] = least_predicted_error(grid, errors)
        predicted = {"epsilon": [float(v) for v in grid], "max_joint_error_rad": errors}
    for d in details:
        d["window_at_recommended_s"] = 4.0 * chosen["recommended"] / d["inverse_condition_rate"]
    return {"epsilon": chosen, "epsilon_s": dict(chosen), "kind": kind,
            "error_budget_rad": e_b, "torque_limit_Nm": spec.torque_limit,
            "planned_peak_torque_Nm": planned, "settling_time_s": settle,
            "crossings": details, **({"predicted_error": predicted} if predicted else {})}


def _law_torque(model, kind, x, x_dot, q, q_dot, q_ddot, eps, smoothing):
    return five_bar_torque(model, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=q_ddot,
                           q_dot_d=q_dot, epsilon=eps, epsilon_s=eps,
                           friction_smoothing_velocity=smoothing).torque


def _inverse_condition_rate(robot, trajectory, t_s, dt) -> float:
    """``|d(1/κ)/dt|`` [1/s] through the crossing (central difference over ``±dt``)."""
    values = []
    for t in (t_s - dt, t_s + dt):
        x, _, _, q, _, _ = trajectory.references(t)
        A, _ = robot.kinematic_matrices(x, q)
        singular = np.linalg.svd(A, compute_uv=False)
        values.append(singular[1] / singular[0])
    return float(sum(values) / (2.0 * dt))


def predicts_delay(controller) -> bool:
    """Whether the scenario's law brings the encoder sample to the present (``robust_tracking``
    with ``tracking.predict_delay``, either mechanism)."""
    return controller.kind == "robust_tracking" and controller.tracking.predict_delay


def loop_specification(setup, *, coast_kernel: bool = True) -> LoopSpecification:
    """The :class:`LoopSpecification` of a validated five-bar setup: its gains, period,
    encoders, whether its law predicts the delay (``robust_tracking`` with
    ``tracking.predict_delay``), its adaptation (``robust_tracking``: γ, λ and where it
    learns), the robot's torque limit (else :data:`DEFAULT_TORQUE_LIMIT`) and
    ``controller.uncertainty``."""
    c, sensors = setup.controller, setup.sensors
    tracking = c.kind == "robust_tracking"
    predicts = predicts_delay(c)
    law = setup.law
    return LoopSpecification(
        gains=law.gains, period=c.period,
        counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples, predicts_delay=predicts,
        torque_limit=float(setup.robot.torque_limit or DEFAULT_TORQUE_LIMIT),
        uncertainty=c.uncertainty.to_uncertainty(),
        adaptation_gain=float(law.adaptation_gain) if tracking else 0.0,
        error_filter=law.filter_rate if tracking else None,
        learning_margin=law.learning_margin if tracking else None,
        coast_kernel=coast_kernel)


def select_thresholds(setup, *, coast_kernel: bool = True) -> dict:
    """(T1)-(T3) and (E) for a validated five-bar setup (:meth:`Scenario.validate`), for its
    law (``robust`` unless the scenario's kind is ``robust_tracking``); ``coast_kernel``
    ``False``: (T1) on the closed-loop box (U) instead of the corners with (C), and the
    geometric-mean recommendation."""
    kind = "robust_tracking" if setup.controller.kind == "robust_tracking" else "robust"
    spec = loop_specification(setup, coast_kernel=coast_kernel)
    return type2_thresholds(robot=setup.robot, model=setup.controller_model,
                            trajectory=setup.trajectory, spec=spec,
                            kind=kind,
                            friction_smoothing_velocity=setup.controller.friction_smoothing_velocity)


# ----------------------------------------------------------------------------- LPJTS
def lpjts_thresholds(setup, *, uncertainty: ModelUncertainty | None = None) -> dict:
    """(T1)-(T3) on ``|ρ|`` [m] for a validated slotted five-bar setup (``ε_p = ε_s``).

    (T1) as for Type 2 (:func:`lpjts_band_peak_torque`): the law's torque at ``|ρ|`` in
    the band, at the state the controller sees (the plan one delay earlier, off by the
    active encoders' count plus the uncertainty's error (U) and by the slot encoder's
    count), against the torque limit. (U) here is the conservative ``h * |a|`` with
    ``a = Δτ_U / Z`` (the slot adds inertia; ``Δτ_U`` the declared uncertainty on the
    proximal inertias, the friction and the rest of the plan's torque). (T2): the error
    the plan's dropped torque builds open loop in the window ``|ρ| < 2ε`` through the
    slotted robot's mobility (:func:`slot_joint_mobility`) against ``e_b``. (T3): the
    window lasts ``4ε/|ρ̇(t_s)|`` ≤ the settling time. (E): the recommendation is the
    admissible ``ε`` with the least predicted error, (U) at the crossing plus (W).
    ``uncertainty``: default the scenario's ``controller.uncertainty`` (``mass`` there
    bounds the platform's and the guide's share of the torque, the "rest" above).
    """
    from_setup = setup.scenario.controller
    robot, model, arch = setup.robot, setup.controller_model, setup.trajectory
    sensors = setup.sensors
    unc = uncertainty or from_setup.uncertainty.to_uncertainty()
    spec = LoopSpecification(
        gains=setup.law.gains, period=from_setup.period,
        counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples,
        predicts_delay=predicts_delay(from_setup),
        torque_limit=float(robot.five_bar.torque_limit or DEFAULT_TORQUE_LIMIT),
        uncertainty=unc)
    period = spec.period if spec.period > 0.0 else 1e-3
    projection = setup.law.projection if setup.law.projection != "none" else "paper"
    fb = model.five_bar
    z = np.asarray(fb.proximal_inertias, float)
    times = np.arange(0.0, arch.duration, period)
    t_s = arch.crossing_time
    exact, refs, rest, q_ddot, friction = [], [], [], [], []
    for t in times:
        p, v, a = arch.passive(float(t))
        refs.append((p, v, a))
        exact.append(_planned_slot_torque(model, p, v, a, 1e-6, projection))
        reference = arch.reference(float(t))
        f = fb.friction_torque(reference.q_dot)
        q_ddot.append(reference.q_ddot)
        friction.append(f)
        rest.append(exact[-1] - z * reference.q_ddot - f)
    exact, q_ddot, friction, rest = (np.array(v) for v in (exact, q_ddot, friction, rest))
    wn = spec.natural_frequency
    e_b = (unc.inertia * float(z.max()) * float(np.abs(q_ddot).max())
           + unc.friction * float(np.abs(friction).max())) / (float(z.min()) * wn * wn) \
        + 0.5 * spec.count
    bounds = unc.correction_bounds()
    uncertain = (bounds[0] * z * np.abs(q_ddot) + bounds[3] * np.abs(friction)
                 + bounds[2] * np.abs(rest)) / z
    lags = np.arange(len(times)) * period
    h = impulse_response(lags, spec.gains) * period
    h_dot = np.abs(impulse_response_rate(lags, spec.gains)) * period
    n = len(times)
    error = np.stack([np.convolve(uncertain[:, j], h)[:n] for j in (0, 1)], axis=1)
    error_rate = np.stack([np.convolve(uncertain[:, j], h_dot)[:n] for j in (0, 1)], axis=1)
    rho = np.array([abs(float(p[1])) for p, _, _ in refs])
    middle = int(np.argmin(np.abs(times - t_s)))
    slot_count = (2 * math.pi / sensors.slot_counts_per_revolution
                  if sensors.slot_counts_per_revolution else 0.0)
    rho_rate = abs(float(arch.passive(t_s)[1][1]))
    window = (times > t_s - 0.25) & (times < t_s + 0.25)
    grid = times[window]
    plan = [refs[i] for i in np.nonzero(window)[0]]

    weights = [slot_joint_mobility(model, arch.reference(float(t)))
               for t in grid]
    inside_of = rho[window]

    def window_error(eps):
        """(W) of the plan's dropped torque, open loop in the window ``|ρ| < 2ε``."""
        law = np.array([_planned_slot_torque(model, p, v, a, eps, projection)
                        for p, v, a in plan])
        acceleration = np.array([w @ d for w, d in zip(weights, law - exact[window],
                                                        strict=True)])
        return open_loop_window_error(grid, acceleration, inside_of < 2.0 * eps)

    def small_enough(eps):
        return window_error(eps) <= e_b

    eps_plan = _bisect_log(small_enough, 1e-5, 0.049, iterations=16)
    settle = settling_time(spec.gains)
    eps_max = min(eps_plan, rho_rate * settle / 4.0)

    def fits(eps):
        peak = lpjts_band_peak_torque(
            robot=robot, model=model, arch=arch, instants=band_times(times, rho, middle, eps),
            times=times, eps=eps, projection=projection, spec=spec, slot_count=slot_count,
            theta_source=sensors.theta_source, error=error, error_rate=error_rate)
        return peak <= spec.torque_limit

    floor = max(1e-5, rho_rate * period)
    eps_torque, eps_torque_max = admissible_range(fits, floor, eps_max)
    eps_min = max(eps_torque, rho_rate * period)
    eps_max = min(eps_max, eps_torque_max)
    chosen = interval(eps_min, eps_max)
    predicted = None
    if not chosen["empty"]:
        # (E): the least predicted error, (U) at the crossing plus the window's (W).
        candidates = np.geomspace(eps_min, eps_max, RECOMMENDATION_POINTS)
        errors = [float(error[middle].max()) + window_error(float(eps)) for eps in candidates]
        chosen["recommended"] = least_predicted_error(candidates, errors)
        predicted = {"epsilon": [float(v) for v in candidates], "max_joint_error_rad": errors}
    return {"epsilon_p": chosen, "epsilon_s": dict(chosen), "unit": "m",
            **({"predicted_error": predicted} if predicted else {}),
            "projection": projection, "error_budget_rad": e_b,
            "torque_limit_Nm": spec.torque_limit, "settling_time_s": settle,
            "crossing": {"time": float(t_s), "rho_rate_m_s": rho_rate,
                         "epsilon_min": float(eps_min), "epsilon_min_torque": eps_torque,
                         "epsilon_max_torque": eps_torque_max,
                         "epsilon_min_sampling": rho_rate * period,
                         "epsilon_max_plan_error": eps_plan,
                         "epsilon_max_settling": rho_rate * settle / 4.0,
                         "uncertainty_error_at_crossing_rad": float(error[middle].max())}}


def slot_joint_mobility(model, reference) -> np.ndarray:
    """``M⁻¹`` [1/(kg·m²)] of the slotted five-bar's active joints at a plan sample: with
    ``ẋ = J q̇`` (``J = −A⁻¹B``) the platform, slider and slot add the Cartesian inertia
    ``M_x = m' I + (I_θ/ρ²) u⊥u⊥ᵀ`` (``m' = m + m_s``), so ``M = Z + Jᵀ M_x J`` and, in the
    form finite at ``ρ = 0``, ``M⁻¹ = Z⁻¹ − Z⁻¹Jᵀ (M_x⁻¹ + J Z⁻¹ Jᵀ)⁻¹ J Z⁻¹`` with
    ``M_x⁻¹ = (uuᵀ)/m' + u⊥u⊥ᵀ/(m' + I_θ/ρ²)`` (the slot's inertia takes the motion across
    the slot near the pivot: a torque there no longer moves the joints)."""
    fb = model.five_bar
    A, B = fb.kinematic_matrices(reference.x, reference.q)
    J = -np.linalg.solve(A, B)
    theta, rho = float(reference.passive[0]), float(reference.passive[1])
    along = np.array([math.cos(theta), math.sin(theta)])
    across = np.array([-along[1], along[0]])
    mass = float(fb.end_effector_mass) + float(model.slider_mass)
    across_mass = mass + float(model.slot_inertia) / max(rho * rho, 1e-300)
    mx_inv = np.outer(along, along) / mass + np.outer(across, across) / across_mass
    z_inv = np.diag(1.0 / np.asarray(fb.proximal_inertias, float))
    return z_inv - z_inv @ J.T @ np.linalg.solve(mx_inv + J @ z_inv @ J.T, J @ z_inv)


#: Signs of the worst-case errors of the LPJTS (T1): slider position and rate, active
#: angles and rates, slot angle and rate.
_SLOT_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=8)))


def lpjts_band_peak_torque(*, robot, model, arch, instants, times, eps, projection,
                           spec: LoopSpecification, slot_count: float, theta_source: str,
                           error, error_rate) -> float:
    """(T1) of the LPJTS law: the largest ``|τ_j|`` [N·m] the robust law with
    ``ε_p = ε_s = eps`` demands at the plan's ``instants`` when the state it sees is

    - the robot's: the plan one delay earlier (rates ``T/2`` older for quantized
      encoders), the slider off by ``±|u·A⁻¹B| e_U`` and ``±|u·A⁻¹B| ė_U`` (the
      uncertainty's joint error (U) along the slot; across it, near the pivot, the slot's
      inertia ``I_θ/ρ²`` leaves the robot no error the encoders would not see), made
      consistent by :meth:`SlottedFiveBar.state`;
    - read through the encoders: active joints off by ``±Δ/2``, ``±Δ/T``, slot angle by
      ``±Δ_s/2``, ``±Δ_s/T`` (``slot_count`` Δ_s), the platform from the five-bar's
      forward geometry (branch nearest the plan) and ``ẋ = −A⁻¹B q̇``, ``(θ, ρ)`` from the
      slot encoder (``theta_source = "reference"``: from ``x``, blended with the plan's
      near the pivot), as :class:`blocks.slot_state_estimator.SlotStateEstimator` does.
    """
    fb = robot.five_bar
    kp, kd = spec.gains.kp, spec.gains.kd
    period = spec.period if spec.period > 0.0 else 1e-3
    lag, rate_lag = spec.measurement_lags()
    angle_noise, rate_noise = 0.5 * spec.count, spec.count / period
    worst = 0.0
    for t in instants:
        now = arch.reference(t)
        p, _, _ = arch.passive(t - lag)
        _, v, _ = arch.passive(t - rate_lag)
        A, B = fb.kinematic_matrices(now.x, now.q)
        theta = float(now.passive[0])
        along = abs(float(np.array([math.cos(theta), math.sin(theta)])
                          @ np.linalg.solve(A, B) @ np.ones(2)))
        slide = along * max(np.interp(t, times, error[:, j]) for j in (0, 1))
        slide_rate = along * max(np.interp(t, times, error_rate[:, j]) for j in (0, 1))
        for signs in _SLOT_SIGNS:
            true = robot.state((p[0], p[1] + signs[0] * slide),
                               (v[0], v[1] + signs[1] * slide_rate))
            q = np.asarray(true.q) + signs[2:4] * angle_noise
            q_dot = np.asarray(true.q_dot) + signs[4:6] * rate_noise
            x = select_branch(fb, q, true.x).position
            x_dot = fb.end_effector_velocity(x, q, q_dot)
            if theta_source == "reference":
                th, rho, th_dot, rho_dot, _ = robot.passive_state_from_reference(
                    x, x_dot, now.passive[0], now.passive_velocity[0], eps)
            else:
                th, rho, th_dot, rho_dot = robot.passive_state_from_slot_encoder(
                    x, x_dot, true.theta + signs[6] * 0.5 * slot_count,
                    true.theta_dot + signs[7] * slot_count / period)
            state = SlottedState(th, rho, th_dot, rho_dot, x, x_dot, q, q_dot)
            u = now.q_ddot + kp * (now.q - q) + kd * (now.q_dot - q_dot)
            tau = lpjts_torque(model, kind="robust", state=state, u=u,
                               q_dot_desired=now.q_dot, epsilon_p=eps, epsilon_s=eps,
                               projection=projection).torque
            worst = max(worst, float(np.abs(tau).max()))
    return worst


def _planned_slot_torque(model, p, v, a, eps, projection):
    return planned_lpjts_torque(model, p, v, a, kind="robust", epsilon_p=eps, epsilon_s=eps,
                                projection=projection).torque
