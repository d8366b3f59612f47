"""Thresholds ``ε`` (eq. 39) and ``ε_s`` (eq. 52) from a formula instead of trial — the
open problem of the paper's conclusion — and the same for the LPJTS threshold on ``|ρ|``.

Both thresholds act on ``r = 1/κ(A)``. Where ``r > 2ε`` the law is the classical model,
which divides the kernel component of the platform's wrench by ``e2 = r e1``; where
``r < ε`` it uses the kernel-free (extended, projected) model. Two bounds follow, each
evaluated at every planned crossing and the tightest kept (``ε = ε_s`` throughout, as the
paper and the campaigns use them):

**Lower end — the torque a bounded tracking error demands.** A command ``u`` that is not
the plan's (tracking error, sensors) is inconsistent with the loop closure along the
kernel: the classical ``ẍ = −A⁻¹(Bu + b)`` has ``v2ᵀ ẍ = −u2ᵀ(Bu + b)/e2``, and the
platform's inertial wrench along ``v2`` is divided by ``e2`` once more in
``τ = τ_a − B A⁻ᵀ m ẍ``: the inconsistent part ``δu`` costs
``|τ| ≈ m b² |δu| / e2²`` (``b = max B_ii``). In the band ``ε ≤ r ≤ 2ε`` the factors
``σ σ_s = (r/ε − 1)²`` make ``σ σ_s / r²`` largest at ``r = 2ε``, so the peak is
``m b² |δu| / (4 ε² e1²)``. It must fit in the torque the plan leaves,
``τ_lim − τ_plan``:

    ``ε_min = (b / (2 e1)) · sqrt(m |δu| / (τ_lim − τ_plan))``          (T1)

(``b |δu|`` is ``‖u2ᵀB‖₁ |δu|`` when each joint's error is at its worst).

``|δu| = Kp e_b + Kd ė_b`` is the outer loop's answer to the bounded error: the error a
model error leaves under computed torque, ``e_b = Δτ/(Z ωn²)`` with ``Δτ = U_Z Z |q̈_d| +
U_f |f| + U_m |τ_platform|`` (declared ``controller.uncertainty``, maxima over the plan)
plus the encoder's half count and the delay's ``|q̇_d| d T`` (when the law does not
predict it away); ``ė_b = ωn e_b + Δ/T`` (the backward difference of one count).
``τ_lim``: the robot's ``torque_limit``, else :data:`DEFAULT_TORQUE_LIMIT`. The
closed form above is the paper robot's far from the locus; the tool evaluates the same
expression on the plan at ``r = 2ε`` on both sides of each crossing, with the command's
actual kinematic inconsistency there (``|u2ᵀ(B u + b)|`` for the command a late sample
gives, when the law does not predict the delay) and the uncertainty's acceleration error
along the kernel ``|u2ᵀ B M⁻¹ Δτ|`` (``O(e2)``: the robot's own motion is consistent).
Sampling adds a floor: the band ``[ε, 2ε]`` is crossed at the rate ``ṙ`` of the plan and
must hold at least one tick, ``ε ≥ ṙ T`` (else ``σ`` jumps from 1 to 0 between two
ticks).

**Upper end — the error of the kernel-free model over the window it opens.** Evaluated on
the plan itself (``u = q̈_d``, no feedback), the law with threshold ``ε`` differs from the
exact inverse dynamics ``τ*`` (the classical law, consistent on the plan) only inside
``r < 2ε``: ``Δτ_ε(t) = τ_ε(t) − τ*(t)``, the torque the projection drops (and, inside
``r < ε``, the extended model's ``ẍ`` error). It accelerates the joints by
``a = M⁻¹ Δτ_ε`` (``M⁻¹`` the true joint mobility :func:`joint_mobility`, finite on the
locus, so a torque the robot cannot turn into motion costs nothing). Inside the window the
projection drops the kernel component of the feedback as well, so the error builds open
loop from the window's entry ``t_in``: ``e_ε(t) = ∫_{t_in}^{t} (t − s) a(s) ds``
(:func:`open_loop_window_error`). The window is wide enough to err when that error reaches
the error the model uncertainty already costs, ``e_b = max |M⁻¹ Δτ_U| / ωn²``:

    ``ε_max = max {ε : max_t |e_ε(t)| ≤ e_b}``                          (T2)

(bisection on ``log ε``; ``e_ε`` grows with ``ε``). The law's own structure enters: the
paper's projection drops the actuator-side torque too and reaches ``e_b`` at
``ε ≈ 0.15`` on the paper's plan, where ``robust_tracking``'s share projection stays below
it up to ``ε ≈ 0.3`` (then (T3) binds).

The window is also where the loop is open along the kernel: the projection drops the
kernel part of the *feedback* and the estimator takes the kernel velocity from the plan
(:class:`blocks.state_estimator.FiveBarStateEstimator`, same ``ε``). An error that enters
it is corrected only after it. A window no longer than the outer loop's settling time
``T_s`` (2 % of the peak of ``h``; ``ωn T_s ≈ 6.6`` critically damped) is a transient the
loop already has; ``1/κ`` passes through the band at the rate ``ṙ = |d(1/κ)/dt|`` of the
plan, so the window ``r < 2ε`` lasts ``4ε/ṙ``:

    ``ε_max = min(ε_max(T2), ṙ T_s / 4)``                               (T3)

**Recommended** value: the geometric mean ``sqrt(ε_min ε_max)``, the point farthest from
both ends in ratio. An empty interval (``ε_min > ε_max``) is reported as such, with the
recommendation at ``ε_min`` (the torque bound is the hard one).

**What (T1) leaves out.** The feedback's own inconsistency: near the locus the outer loop
asks ``Kp e + Kd ė`` along the kernel of the joints, which the robot cannot realize there.
On a perturbed draw of the second trajectory at ``ε = 0.034`` it is 3 to 8 times the
encoder term (error 3.5 mrad, 0.13 rad/s at the window's exit), and the peak torque
reaches 5 N·m against the 3 N·m the bound was solved for. Bounding it with the declared
uncertainty's error ``e_b`` (no credit for an adaptation) moves ``ε_min`` to about 0.27
on the paper's plan, an empty interval; a bound on the adapted law's residual error at
the crossing is what is missing.

**LPJTS** (:func:`lpjts_thresholds`): the same two bounds on ``|ρ|`` [m], with ``Jd``'s
singular value ``|ρ|`` in place of ``e2``: the slot's inertia ``I_θ`` divided by ``ρ``
once in ``θ̈ = u⊥·e/ρ`` and once in ``μ = σ_s w_p,θ/ρ``; (T1) becomes
``ρ_min = (1/2) sqrt(I_θ |δa| / ((τ_lim − τ_plan)/‖J‖))`` with ``δa`` the platform
acceleration inconsistency ``‖A⁻¹B‖ |δu|`` and ``‖J‖ = ‖B A⁻ᵀ‖`` mapping the platform
force to joint torque; (T2) as above on the slotted plan. Measured on the shipped arch
(ideal encoders, nominal model): the upper end (2.4 mm) is where the error starts to grow
(0.34 mrad at 2.4 mm, 2.3 at 5 mm, 34 at 10 mm), but with ideal encoders (T1) has no
noise and falls to the sampling floor (0.19 mm), where the law demands 660 N·m; the
torque stays within 3 N·m only from about 1.5-2.4 mm. The sampled loop's own command
inconsistency (the zero-order hold's), which (T1) does not model, sets that end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.control.computed_torque import JointGains, five_bar_torque
from models.control.lpjts import planned_lpjts_torque
from models.control.tracking import ModelUncertainty

#: Torque limit [N·m] when the robot declares none (the paper's actuators reach about
#: 2.5 N·m on its experiment; the laws' campaigns peak at 2.53).
DEFAULT_TORQUE_LIMIT = 3.0
#: Plan time [s] added before and after each planned crossing window for the bounds (a
#: large ε opens a window r < 2ε longer than the planned one).
WINDOW_MARGIN = 0.2
#: Search range of the thresholds (the σ transition needs 0 < ε < 0.5).
SEARCH_RANGE = (1e-3, 0.49)


@dataclass(frozen=True)
class LoopSpecification:
    """What the bounds depend on besides the plan: gains, control period [s], encoder
    counts per revolution (0 = ideal), transport delay [samples], whether the law
    predicts the delay away, torque limit [N·m] and the declared model uncertainty."""

    gains: JointGains
    period: float
    counts_per_revolution: int
    delay_samples: int
    predicts_delay: bool
    torque_limit: float
    uncertainty: ModelUncertainty

    @property
    def natural_frequency(self) -> float:
        return math.sqrt(self.gains.kp)

    @property
    def damping_ratio(self) -> float:
        return self.gains.kd / (2.0 * self.natural_frequency)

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


def settling_time(gains: JointGains, fraction: float = 0.02) -> float:
    """The time [s] after which the impulse response ``h`` of the outer loop stays below
    ``fraction`` of its peak (critically damped: ``ωn t ≈ 6.64`` for 2 %)."""
    wn = math.sqrt(gains.kp)
    t = np.linspace(0.0, 40.0 / wn, 40001)
    h = np.abs(impulse_response(t, gains))
    above = np.nonzero(h > fraction * h.max())[0]
    return float(t[above[-1]])


def torque_lower_bound(*, platform_mass: float, b: float, e1: float, command_error: float,
                       torque_margin: float) -> float:
    """(T1): ``(b / (2 e1)) sqrt(m |δu| / margin)`` [1]."""
    if torque_margin <= 0.0:
        return math.inf
    return b / (2.0 * e1) * math.sqrt(platform_mass * command_error / torque_margin)


def error_budget(spec: LoopSpecification, *, inertia, max_acceleration, max_friction,
                 max_platform_torque, max_joint_velocity) -> tuple[float, float, float]:
    """``(e_b [rad], ė_b [rad/s], |δu| [rad/s²])`` of (T1)/(T2) for the smallest proximal
    inertia ``inertia`` and the plan's maxima (per joint, the worst joint)."""
    u = spec.uncertainty
    delta_tau = (u.inertia * inertia * max_acceleration + u.friction * max_friction
                 + u.mass * max_platform_torque)
    wn = spec.natural_frequency
    e_b = delta_tau / (inertia * wn * wn) + 0.5 * spec.count
    if not spec.predicts_delay:
        e_b += max_joint_velocity * spec.delay_samples * spec.period
    e_dot_b = wn * e_b + (spec.count / spec.period if spec.period > 0.0 else 0.0)
    return e_b, e_dot_b, spec.gains.kp * e_b + spec.gains.kd * e_dot_b


def window_error(times, acceleration_error, gains: JointGains) -> float:
    """``max_t |∫ h(t − s) a(s) ds|`` [rad] on a uniform grid ``times`` (rows of
    ``acceleration_error`` ``a = M⁻¹ Δτ`` [rad/s²] per joint), extended by ``5/ωn`` after
    the grid so the response to the window's last error is seen."""
    dt = float(times[1] - times[0])
    tail = int(math.ceil(5.0 / math.sqrt(gains.kp) / dt))
    n = len(times) + tail
    h = impulse_response(np.arange(n) * dt, gains) * dt
    worst = 0.0
    for joint in range(acceleration_error.shape[1]):
        f = np.concatenate([acceleration_error[:, joint], np.zeros(tail)])
        worst = max(worst, float(np.abs(np.convolve(f, h)[:n]).max()))
    return worst


def open_loop_window_error(times, acceleration_error, inside) -> float:
    """``max_t |∫_{t_in}^{t} (t − s) a(s) ds|`` [rad] over each run of samples where
    ``inside`` holds (the window, entered at ``t_in``): the error an acceleration error
    ``a`` [rad/s², rows per joint] builds with no feedback, as inside the window where the
    projection drops the kernel component of the feedback too."""
    times = np.asarray(times, float)
    a = np.asarray(acceleration_error, float)
    dt = float(times[1] - times[0])
    worst, index, n = 0.0, 0, len(times)
    inside = np.asarray(inside, bool)
    while index < n:
        if not inside[index]:
            index += 1
            continue
        end = index
        while end < n and inside[end]:
            end += 1
        t, seg = times[index:end, None], a[index:end]
        first, moment = np.cumsum(seg, axis=0) * dt, np.cumsum(t * seg, axis=0) * dt
        worst = max(worst, float(np.abs(t * first - moment).max()))
        index = end
    return worst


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


def _plan_samples(trajectory, times):
    return [trajectory.references(float(t)) for t in times]


def _uncertain_torque(model, sample, uncertainty: ModelUncertainty, smoothing, z):
    """Per joint, the worst torque error ``U_Z Z |q̈| + U_f |f| + U_m |τ_platform|`` of the
    declared uncertainty at a plan sample (``τ_platform`` from the share law)."""
    x, x_dot, _, q, q_dot, q_ddot = sample
    result = five_bar_torque(model, kind="robust_tracking", x=x, x_dot=x_dot, q=q,
                             q_dot=q_dot, u=q_ddot, q_dot_d=q_dot, epsilon=1e-4,
                             epsilon_s=1e-4, friction_smoothing_velocity=smoothing)
    return (uncertainty.inertia * z * np.abs(q_ddot)
            + uncertainty.friction * np.abs(model.friction_torque(q_dot, smoothing))
            + uncertainty.mass * np.abs(result.platform_torque))


def type2_thresholds(*, robot, model, trajectory, spec: LoopSpecification, kind: str,
                     friction_smoothing_velocity=None) -> dict:
    """The interval of (T1)-(T2) for the five-bar plan ``trajectory`` of ``robot``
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
    mobility = [joint_mobility(*robot.kinematic_matrices(s[0], s[3]), z, m) for s in samples]
    uncertain = [_uncertain_torque(model, s, spec.uncertainty, smoothing, z) for s in samples]
    # e_b: the error the declared model uncertainty leaves under computed torque.
    e_b = max(float(np.abs(w @ d).max()) for w, d in zip(mobility, uncertain, strict=True)) \
        / (wn * wn) + 0.5 * spec.count
    planned = max(float(np.abs(_exact_torque(model, s, smoothing)).max()) for s in samples)
    margin = spec.torque_limit - planned
    noise = spec.gains.kd * (spec.count / period if spec.count else 0.0) \
        + spec.gains.kp * 0.5 * spec.count
    settle = settling_time(spec.gains)
    lower, upper, details = SEARCH_RANGE[0], SEARCH_RANGE[1], []
    for crossing in trajectory.crossings:
        lo, hi = crossing.window
        lo, hi = max(0.0, lo - WINDOW_MARGIN), min(trajectory.duration, hi + WINDOW_MARGIN)
        grid = np.arange(lo, hi + period / 2, period)
        plan = _plan_samples(trajectory, grid)
        exact = np.array([_exact_torque(model, s, smoothing) for s in plan])
        lag = 0.0 if spec.predicts_delay else spec.delay_samples * period
        local = [_kernel_terms(robot, model, s, trajectory.references(float(t) - lag)
                               if lag > 0.0 else s, spec, smoothing, z, m)
                 for t, s in zip(grid, plan, strict=True)]
        r = np.array([t[0] for t in local])

        def peak_torque(eps, r=r, local=local):
            """(T1) at ``r = 2ε`` on both sides of the crossing, the worse one."""
            worst, middle = 0.0, int(np.argmin(r))
            for indices in (np.arange(0, middle + 1), np.arange(middle, len(r))):
                k = int(indices[np.argmin(np.abs(r[indices] - 2.0 * eps))])
                _, e1, bu2, bu2_sum, inconsistency = local[k]
                e2 = 2.0 * eps * e1
                worst = max(worst, m * bu2 * (bu2_sum * noise + inconsistency) / (e2 * e2))
            return worst

        eps_torque = 1.0 / _bisect_log(lambda inv: peak_torque(1.0 / inv) <= margin,
                                       1.0 / SEARCH_RANGE[1], 1.0 / SEARCH_RANGE[0])
        rate = _inverse_condition_rate(robot, trajectory, crossing.sign_change_time, period)
        eps_min = max(eps_torque, rate * period)
        weights = [joint_mobility(*robot.kinematic_matrices(s[0], s[3]), z, m) for s in plan]

        def small_enough(eps, plan=plan, exact=exact, grid=grid, weights=weights, r=r):
            law = np.array([_law_torque(model, kind, s[0], s[1], s[3], s[4], s[5], eps,
                                        smoothing) for s in plan])
            acceleration = np.array([w @ d for w, d in zip(weights, law - exact, strict=True)])
            return open_loop_window_error(grid, acceleration, r < 2.0 * eps) <= e_b

        eps_plan = _bisect_log(small_enough, *SEARCH_RANGE, iterations=16)
        eps_settle = rate * settle / 4.0
        eps_max = min(eps_plan, eps_settle)
        details.append({"time": float(crossing.sign_change_time),
                        "inverse_condition_rate": rate,
                        "epsilon_min": float(eps_min), "epsilon_max": float(eps_max),
                        "epsilon_min_torque": float(eps_torque),
                        "epsilon_min_sampling": float(rate * period),
                        "epsilon_max_plan_error": float(eps_plan),
                        "epsilon_max_settling": float(eps_settle),
                        "peak_torque_at_min_Nm": float(peak_torque(eps_min))})
        lower, upper = max(lower, eps_min), min(upper, eps_max)
    chosen = interval(lower, upper)
    for d in details:
        d["window_at_recommended_s"] = 4.0 * chosen["recommended"] / d["inverse_condition_rate"]
    return {"epsilon": chosen, "epsilon_s": dict(chosen), "kind": kind,
            "error_budget_rad": e_b, "sensor_inconsistency_rad_s2": noise,
            "torque_limit_Nm": spec.torque_limit, "planned_peak_torque_Nm": planned,
            "torque_margin_Nm": margin, "settling_time_s": settle, "crossings": details}


def _kernel_terms(robot, model, sample, measured, spec, smoothing, z, m):
    """``(1/κ, e1, ‖B u2‖, ‖u2ᵀB‖₁, |u2ᵀ(B u + b)| + |u2ᵀ B M⁻¹ Δτ|)`` at a plan sample:
    the factors of (T1) (``‖u2ᵀB‖₁ |δu|``: each joint's count error at its worst),
    evaluated where the law sees the robot (``measured``: the plan one delay
    earlier for a law that does not predict it, else the sample itself). The first term
    is the kinematic inconsistency of the command ``u = q̈_d + Kp Δq + Kd Δq̇`` formed from
    the late sample with the loop closure at that sample (0 up to ``O(e2)`` on time), the
    second the uncertainty's acceleration error along the kernel."""
    x, x_dot, _, q, q_dot, q_ddot = measured
    A, B = robot.kinematic_matrices(x, q)
    U, singular, _ = np.linalg.svd(A)
    u2 = U[:, 1]
    row = u2 @ B
    _, _, _, q_now, q_dot_now, q_ddot_now = sample
    u = (q_ddot_now + spec.gains.kp * (q_now - q) + spec.gains.kd * (q_dot_now - q_dot))
    bias = robot.acceleration_bias(x, q, x_dot, q_dot)
    kinematic = abs(float(row @ u + u2 @ bias))
    mobility = joint_mobility(A, B, z, m)
    model_error = float(np.abs(row @ mobility) @ _uncertain_torque(model, measured,
                                                                    spec.uncertainty,
                                                                    smoothing, z))
    return (float(singular[1] / singular[0]), float(singular[0]), float(np.linalg.norm(row)),
            float(np.abs(row).sum()), kinematic + model_error)


def _law_torque(model, kind, x, x_dot, q, q_dot, q_ddot, eps, smoothing):
    return five_bar_torque(model, kind=kind, x=x, x_dot=x_dot, q=q, q_dot=q_dot, u=q_ddot,
                           q_dot_d=q_dot, epsilon=eps, epsilon_s=eps,
                           friction_smoothing_velocity=smoothing).torque


def _exact_torque(model, sample, smoothing):
    """The consistent inverse dynamics on the plan: the share law with a vanishing
    threshold (on a consistent plan the division by ``e2`` is exact; only within
    ``1/κ < 2·10⁻⁴`` of the locus, a fraction of a tick, is the kernel term dropped)."""
    x, x_dot, _, q, q_dot, q_ddot = sample
    return _law_torque(model, "robust_tracking", x, x_dot, q, q_dot, q_ddot, 1e-4, smoothing)


def _inverse_condition_rate(robot, trajectory, t_s, dt) -> float:
    """``|d(1/κ)/dt|`` [1/s] through the crossing (central difference over ``±dt``)."""
    values = []
    for t in (t_s - dt, t_s + dt):
        x, _, _, q, _, _ = trajectory.references(t)
        A, _ = robot.kinematic_matrices(x, q)
        singular = np.linalg.svd(A, compute_uv=False)
        values.append(singular[1] / singular[0])
    return float(sum(values) / (2.0 * dt))


def loop_specification(setup) -> LoopSpecification:
    """The :class:`LoopSpecification` of a validated five-bar setup: its gains, period,
    encoders, whether its law predicts the delay (``robust_tracking`` with
    ``tracking.predict_delay``), the robot's torque limit (else
    :data:`DEFAULT_TORQUE_LIMIT`) and ``controller.uncertainty``."""
    c, sensors = setup.controller, setup.sensors
    predicts = c.kind == "robust_tracking" and c.tracking.predict_delay
    u = c.uncertainty
    return LoopSpecification(
        gains=setup.law.gains, period=c.period,
        counts_per_revolution=sensors.encoder_counts_per_revolution,
        delay_samples=sensors.delay_samples, predicts_delay=predicts,
        torque_limit=float(setup.robot.torque_limit or DEFAULT_TORQUE_LIMIT),
        uncertainty=ModelUncertainty(inertia=u.inertia, mass=u.mass, friction=u.friction))


def select_thresholds(setup) -> dict:
    """(T1)-(T3) for a validated five-bar setup (:meth:`Scenario.validate`), for its law
    (``robust`` unless the scenario's kind is ``robust_tracking``)."""
    kind = "robust_tracking" if setup.controller.kind == "robust_tracking" else "robust"
    return type2_thresholds(robot=setup.robot, model=setup.controller_model,
                            trajectory=setup.trajectory, spec=loop_specification(setup),
                            kind=kind,
                            friction_smoothing_velocity=setup.controller.friction_smoothing_velocity)


# ----------------------------------------------------------------------------- LPJTS
def lpjts_thresholds(setup, *, uncertainty: ModelUncertainty | None = None) -> dict:
    """(T1)-(T3) on ``|ρ|`` [m] for a validated slotted five-bar setup (``ε_p = ε_s``).

    (T1): the classical ``θ̈ = u⊥·e/ρ`` and the projection's ``σ_s w_p,θ/ρ`` divide the
    slot's inertial torque ``I_θ θ̈`` twice by ``ρ``; a command inconsistency ``δu`` (the
    encoders' count, as for Type 2) costs ``‖B A⁻ᵀ u⊥‖ I_θ |u⊥·A⁻¹B δu| / ρ²``, largest
    at ``|ρ| = 2ε``: ``ε_min = ½ sqrt(‖B A⁻ᵀ u⊥‖ I_θ ‖u⊥ᵀ A⁻¹ B‖ |δu| / margin)``.
    (T2): the plan's dropped torque through the outer loop with the proximal inertia
    ``Z`` (conservative: the slot adds inertia) against the uncertainty's error ``e_b``.
    (T3): the window ``|ρ| < 2ε`` lasts ``4ε/|ρ̇(t_s)|`` ≤ the settling time.
    """
    from_setup = setup.scenario.controller
    robot, model, arch = setup.robot, setup.controller_model, setup.trajectory
    unc = uncertainty or ModelUncertainty()
    spec = LoopSpecification(
        gains=setup.law.gains, period=from_setup.period,
        counts_per_revolution=setup.sensors.encoder_counts_per_revolution,
        delay_samples=setup.sensors.delay_samples, predicts_delay=False,
        torque_limit=float(robot.five_bar.torque_limit or DEFAULT_TORQUE_LIMIT),
        uncertainty=unc)
    period = spec.period if spec.period > 0.0 else 1e-3
    projection = setup.law.projection if setup.law.projection != "none" else "paper"
    fb = model.five_bar
    z = np.asarray(fb.proximal_inertias, float)
    times = np.arange(0.0, arch.duration, period)
    t_s = arch.crossing_time
    exact, refs = [], []
    for t in times:
        p, v, a = arch.passive(float(t))
        refs.append((p, v, a))
        exact.append(_planned_slot_torque(model, p, v, a, 1e-6, projection))
    exact = np.array(exact)
    acc = np.array([np.abs(arch.reference(float(t)).q_ddot).max() for t in times])
    friction = max(float(np.abs(fb.friction_torque(arch.reference(float(t)).q_dot)).max())
                   for t in times)
    wn = spec.natural_frequency
    e_b = (unc.inertia * float(z.max()) * float(acc.max()) + unc.friction * friction) \
        / (float(z.min()) * wn * wn) + 0.5 * spec.count
    margin = spec.torque_limit - float(np.percentile(np.abs(exact).max(axis=1), 99))
    noise = spec.gains.kd * (spec.count / period if spec.count else 0.0) \
        + spec.gains.kp * 0.5 * spec.count
    state = arch.state(t_s)
    A, B = fb.kinematic_matrices(state.x, state.q)
    theta = state.theta
    across = np.array([-math.sin(theta), math.cos(theta)])
    to_torque = float(np.linalg.norm(B @ np.linalg.solve(A.T, across)))
    to_slot = float(np.linalg.norm(across @ np.linalg.solve(A, B)))
    inertia = float(model.slot_inertia)
    rho_rate = abs(float(arch.passive(t_s)[1][1]))
    eps_torque = 0.5 * math.sqrt(to_torque * inertia * to_slot * noise / margin) \
        if margin > 0.0 else math.inf
    eps_min = max(eps_torque, rho_rate * period)
    window = (times > t_s - 0.25) & (times < t_s + 0.25)
    grid = times[window]
    plan = [refs[i] for i in np.nonzero(window)[0]]

    def small_enough(eps):
        law = np.array([_planned_slot_torque(model, p, v, a, eps, projection)
                        for p, v, a in plan])
        return window_error(grid, (law - exact[window]) / z, spec.gains) <= e_b

    eps_plan = _bisect_log(small_enough, 1e-5, 0.049, iterations=16)
    settle = settling_time(spec.gains)
    eps_max = min(eps_plan, rho_rate * settle / 4.0)
    chosen = interval(eps_min, eps_max)
    return {"epsilon_p": chosen, "epsilon_s": dict(chosen), "unit": "m",
            "projection": projection, "error_budget_rad": e_b,
            "sensor_inconsistency_rad_s2": noise, "torque_limit_Nm": spec.torque_limit,
            "torque_margin_Nm": margin, "settling_time_s": settle,
            "crossing": {"time": float(t_s), "rho_rate_m_s": rho_rate,
                         "epsilon_min": float(eps_min), "epsilon_min_torque": eps_torque,
                         "epsilon_min_sampling": rho_rate * period,
                         "epsilon_max_plan_error": eps_plan,
                         "epsilon_max_settling": rho_rate * settle / 4.0}}


def _planned_slot_torque(model, p, v, a, eps, projection):
    return planned_lpjts_torque(model, p, v, a, kind="robust", epsilon_p=eps, epsilon_s=eps,
                                projection=projection).torque
