"""Time-varying LQR along a singularity-crossing plan (the peer method of Bordalba, Porta
and Ros, IROS 2018): no inverse dynamics in the loop, an optimal time-varying state
feedback around the planned motion, regular at forward (Type 2) singularities because
the model is simulated in end-effector coordinates.

Everything here is plain Python over :mod:`models` (no Drake System):

- :func:`nominal_along`: the nominal state ``x0(t) = [x_d; ẋ_d]`` [m, m/s] of the plan
  and the nominal torque ``u0(t)`` [N·m], the paper's robust inverse dynamics evaluated
  on the plan itself (zero tracking error, so eq. 55 gives ``u = q̈_d``). It is finite
  through the crossing because the plan respects the criterion (eq. 59) and σ, σ_s blend
  the model there; away from the locus (``1/κ > ε``) it is exactly the classical inverse
  dynamics :meth:`FiveBar.inverse_dynamics`.
- :func:`linearize_dynamics`: ``A = ∂f/∂x``, ``B = ∂f/∂u`` of the model's end-effector
  dynamics ``ẋ = f(x, u)`` (:meth:`FiveBar.forward_dynamics`), by AutoDiffXd, *without
  friction* (:func:`linearization_model`): the Coulomb friction is compensated in ``u0``
  (on the desired velocity, as the computed-torque laws do), and its smoothed slope
  ``f_c/v`` (7 N·m·s/rad at rest for the paper's v = 0.05 rad/s) is a numerical device,
  not damping the robot has; an LQR that counted on it would leave the position
  almost unregulated at rest (closed-loop poles near −2 rad/s with the defaults).
- :func:`solve_riccati`: the finite-horizon LQR, ``min ∫ δxᵀQδx + δuᵀRδu dt +
  δx(tf)ᵀ Qf δx(tf)``, by integrating the differential Riccati equation backwards with
  SciPy, ``−Ṡ = Q + SA + AᵀS − S B R⁻¹ Bᵀ S``, ``S(tf) = Qf``, ``K = R⁻¹BᵀS``. ``Qf`` is
  the algebraic Riccati solution at the final rest (:func:`final_cost`), so the gain does
  not fade at the end of the plan and is held afterwards. Drake's
  ``FiniteHorizonLinearQuadraticRegulator`` solves the same problem on a System
  (``diagrams.tvlqr.solve_with_drake``; the tests compare the two).
- :class:`TvlqrSchedule`: ``K``, ``x0``, ``u0`` sampled every ``step`` seconds, read with
  zero-order hold; :func:`tvlqr_torque` is the per-tick law ``u = u0 − K (x − x0)``.
- :func:`cached_schedule`: the solve cached on disk per (plan, model, Q, R, solver): a
  hash of their values, in :func:`cache_directory`, written atomically.

State layout ``[x, y, ẋ, ẏ]`` (the plant's and the estimator's
``estimated_end_effector_state``), input ``τ = (τ11, τ21)``; SI units.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are

from models.control.computed_torque import ControlLaw
from models.mechanisms.five_bar import FiveBar

#: Default diagonal of Q, ``[x, y, ẋ, ẏ]`` [1/m², 1/m², s²/m², s²/m²] per N·m² of torque
#: (R = 1): with the paper's robot these place the time-invariant closed-loop poles at
#: rest near those of the computed torque's ω = 30 rad/s, ζ = 1.
DEFAULT_STATE_WEIGHTS = (4.0e4, 4.0e4, 1.0e2, 1.0e2)
#: Default diagonal of R [1/(N·m)²].
DEFAULT_INPUT_WEIGHTS = (1.0, 1.0)
#: Spacing of the nominal and of the solved schedule when the controller is continuous [s].
DEFAULT_STEP = 1e-3
#: Horizon of a plan without an end (a held position) [s].
DEFAULT_HOLD_HORIZON = 2.0
#: Environment variable overriding :func:`cache_directory`.
CACHE_ENVIRONMENT_VARIABLE = "SINGULARITY_CROSSING_CACHE"
#: Bumped whenever what is cached changes meaning (part of every cache key).
CACHE_FORMAT = "tvlqr-1"
SOLVERS = ("riccati", "drake")


@dataclass(frozen=True)
class LqrWeights:
    """Diagonal weights: ``state`` (4,) of ``Q`` on ``[x, y, ẋ, ẏ]``, ``input`` (2,) of
    ``R`` on ``τ``; every entry must be positive (``Q ≥ 0`` would do for the Riccati
    equation, but a zero weight leaves a direction of the state unregulated)."""

    state: tuple = DEFAULT_STATE_WEIGHTS
    input: tuple = DEFAULT_INPUT_WEIGHTS

    def __post_init__(self):
        state = tuple(float(v) for v in self.state)
        inputs = tuple(float(v) for v in self.input)
        if len(state) != 4 or len(inputs) != 2:
            raise ValueError(f"LQR weights need 4 state and 2 input entries, got "
                             f"{len(state)} and {len(inputs)}")
        for name, values in (("state", state), ("input", inputs)):
            if not all(math.isfinite(v) and v > 0.0 for v in values):
                raise ValueError(f"LQR {name} weights must be positive, got {list(values)}")
        object.__setattr__(self, "state", state)
        object.__setattr__(self, "input", inputs)

    @property
    def Q(self) -> np.ndarray:
        return np.diag(self.state)

    @property
    def R(self) -> np.ndarray:
        return np.diag(self.input)


@dataclass(frozen=True)
class Nominal:
    """The nominal motion on a uniform grid: ``times`` (N,) [s], ``state`` (N, 4)
    ``[x; ẋ]``, ``state_derivative`` (N, 4) ``[ẋ; ẍ]``, ``torque`` (N, 2) [N·m] and its
    friction feed-forward part ``friction`` (N, 2) [N·m]."""

    times: np.ndarray
    state: np.ndarray
    state_derivative: np.ndarray
    torque: np.ndarray
    friction: np.ndarray

    @property
    def rigid_body_torque(self) -> np.ndarray:
        """``torque − friction``: the nominal torque of :func:`linearization_model`."""
        return self.torque - self.friction

    @property
    def step(self) -> float:
        return float(self.times[1] - self.times[0]) if len(self.times) > 1 else DEFAULT_STEP


def nominal_along(plan, model: FiveBar, *, step: float = DEFAULT_STEP, epsilon: float = 0.1,
                  epsilon_s: float = 0.1, friction_smoothing_velocity: float | None = None,
                  horizon: float | None = None) -> Nominal:
    """Nominal state and torque of ``plan`` (a :class:`CrossingTrajectory` or
    :class:`HoldPosition`) for the controller's ``model``, every ``step`` seconds on
    ``[0, horizon]`` (default the plan's duration; :data:`DEFAULT_HOLD_HORIZON` for a plan
    without end). The torque is the robust law (thresholds ``epsilon``, ``epsilon_s``) at
    zero tracking error."""
    step = float(step)
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"nominal step must be positive [s], got {step}")
    if horizon is None:
        horizon = plan.duration if math.isfinite(plan.duration) else DEFAULT_HOLD_HORIZON
    count = int(round(horizon / step)) + 1
    times = step * np.arange(count)
    law = ControlLaw(model=model, kind="robust", epsilon=epsilon, epsilon_s=epsilon_s,
                     friction_smoothing_velocity=friction_smoothing_velocity)
    state = np.empty((count, 4))
    derivative = np.empty((count, 4))
    torque = np.empty((count, 2))
    friction = np.empty((count, 2))
    for k, t in enumerate(times):
        x, x_dot, x_ddot, q, q_dot, q_ddot = plan.references(float(t))
        state[k] = [*x, *x_dot]
        derivative[k] = [*x_dot, *x_ddot]
        torque[k] = law.torque(x=x, x_dot=x_dot, q=q, q_dot=q_dot, q_d=q, q_dot_d=q_dot,
                               q_ddot_d=q_ddot).torque
        friction[k] = model.friction_torque(q_dot, friction_smoothing_velocity)
    return Nominal(times=times, state=state, state_derivative=derivative, torque=torque,
                   friction=friction)


def linearization_model(model: FiveBar) -> FiveBar:
    """``model`` without friction: the model the Riccati equation is solved on."""
    return replace(model, coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0))


def linearize_dynamics(model: FiveBar, state, torque) -> tuple[np.ndarray, np.ndarray]:
    """``(A (4×4), B (4×2))`` of ``ẋ = [ẋ; forward_dynamics(x, ẋ, τ)]`` at ``(state,
    torque)``, exact (AutoDiffXd), regular on the Type 2 locus."""
    values = np.concatenate([np.asarray(state, float), np.asarray(torque, float)])
    z = [AutoDiffXd(float(v), np.eye(6)[i]) for i, v in enumerate(values)]
    x_ddot = model.forward_dynamics(z[:2], z[2:4], z[4:])
    jacobian = np.zeros((4, 6))
    jacobian[0, 2] = jacobian[1, 3] = 1.0
    jacobian[2] = x_ddot[0].derivatives()
    jacobian[3] = x_ddot[1].derivatives()
    return jacobian[:, :4], jacobian[:, 4:]


def final_cost(model: FiveBar, nominal: Nominal, weights: LqrWeights) -> np.ndarray:
    """``Qf``: the algebraic Riccati solution of the (frictionless) linearization at the
    nominal's last sample (the final rest), so that ``K(tf)`` is the time-invariant LQR
    gain there."""
    A, B = linearize_dynamics(linearization_model(model), nominal.state[-1],
                              nominal.rigid_body_torque[-1])
    return solve_continuous_are(A, B, weights.Q, weights.R)


def algebraic_gain(model: FiveBar, state, torque, weights: LqrWeights) -> np.ndarray:
    """The infinite-horizon LQR gain ``R⁻¹BᵀS`` (2×4) of the frictionless linearization at
    ``(state, torque)`` (``torque`` without its friction part; ``S`` from
    ``scipy.linalg.solve_continuous_are``)."""
    A, B = linearize_dynamics(linearization_model(model), state, torque)
    S = solve_continuous_are(A, B, weights.Q, weights.R)
    return np.linalg.solve(weights.R, B.T @ S)


@dataclass(frozen=True)
class TvlqrSchedule:
    """``gain`` K (N, 2, 4), ``state`` x0 (N, 4), ``torque`` u0 (N, 2) at ``t = k·step``
    (k = 0..N−1), read with zero-order hold (:meth:`index`); held at the last sample after
    the horizon. ``solve_time_s`` is the wall time of the solve that produced it (0 when
    read from the cache); ``cost_to_go`` S (N, 4, 4) when the solver provides it."""

    step: float
    gain: np.ndarray
    state: np.ndarray
    torque: np.ndarray
    solve_time_s: float = 0.0
    cost_to_go: np.ndarray | None = None
    from_cache: bool = False

    def index(self, t: float) -> int:
        """The sample in force at ``t`` [s]: ``floor(t/step)``, exact at the sample times
        (a tolerance of 1e-6 step absorbs the rounding of ``k·period``), clipped."""
        k = int(math.floor(t / self.step + 1e-6))
        return min(max(k, 0), len(self.state) - 1)

    def resampled(self, step: float) -> TvlqrSchedule:
        """The schedule at another spacing (zero-order hold of this one)."""
        step = float(step)
        if step == self.step:
            return self
        horizon = self.step * (len(self.state) - 1)
        indices = [self.index(t) for t in step * np.arange(int(round(horizon / step)) + 1)]
        return TvlqrSchedule(step=step, gain=self.gain[indices], state=self.state[indices],
                             torque=self.torque[indices], solve_time_s=self.solve_time_s,
                             cost_to_go=(None if self.cost_to_go is None
                                         else self.cost_to_go[indices]),
                             from_cache=self.from_cache)


def tvlqr_torque(schedule: TvlqrSchedule, t: float, state) -> np.ndarray:
    """``u = u0(t) − K(t) (x − x0(t))`` [N·m] at time ``t`` for the state ``[x; ẋ]``
    (floats or AutoDiffXd; zero-order hold of the schedule)."""
    k = schedule.index(t)
    error = np.asarray(state) - schedule.state[k]
    gain = schedule.gain[k]
    return np.array([schedule.torque[k][i] - sum(gain[i, j] * error[j] for j in range(4))
                     for i in range(2)])


def solve_riccati(model: FiveBar, nominal: Nominal, weights: LqrWeights, *,
                  terminal_cost=None, rtol: float = 1e-8,
                  atol: float = 1e-6) -> TvlqrSchedule:
    """The finite-horizon LQR along ``nominal`` for ``model`` (its frictionless
    :func:`linearization_model`): the differential Riccati equation integrated backwards
    from ``S(tf) = Qf`` (``terminal_cost``, default :func:`final_cost`) with SciPy's
    RK45, ``A(t)``, ``B(t)`` linear between the exact Jacobians at the nominal's samples.
    The gain is sampled at the nominal's times; the schedule's torque is the nominal's,
    friction included."""
    start = time.perf_counter()
    times = nominal.times
    rigid = linearization_model(model)
    jacobians = [linearize_dynamics(rigid, x, u)
                 for x, u in zip(nominal.state, nominal.rigid_body_torque, strict=True)]
    A_samples = np.array([a for a, _ in jacobians])
    B_samples = np.array([b for _, b in jacobians])
    Q, R_inverse = weights.Q, np.linalg.inv(weights.R)
    step = nominal.step
    last = len(times) - 1

    def interpolate(samples, t):
        s = min(max(t / step, 0.0), float(last))
        k = min(int(s), last - 1) if last > 0 else 0
        w = s - k
        return samples[k] if last == 0 else (1.0 - w) * samples[k] + w * samples[k + 1]

    def riccati(t, s_flat):
        S = s_flat.reshape(4, 4)
        A, B = interpolate(A_samples, t), interpolate(B_samples, t)
        SB = S @ B
        S_dot = -(Q + S @ A + A.T @ S - SB @ R_inverse @ SB.T)
        return S_dot.ravel()

    Qf = (final_cost(model, nominal, weights) if terminal_cost is None
          else np.asarray(terminal_cost, float))
    solution = solve_ivp(riccati, (times[-1], times[0]), Qf.ravel(), method="RK45",
                         t_eval=times[::-1], rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"Riccati integration failed: {solution.message}")
    S = solution.y.T[::-1].reshape(-1, 4, 4)
    S = 0.5 * (S + S.transpose(0, 2, 1))
    gain = np.einsum("ij,njk,nkl->nil", R_inverse, B_samples.transpose(0, 2, 1), S)
    return TvlqrSchedule(step=step, gain=gain, state=nominal.state.copy(),
                         torque=nominal.torque.copy(),
                         solve_time_s=time.perf_counter() - start, cost_to_go=S)


# ----------------------------------------------------------------------------- cache
def cache_directory() -> Path:
    """Where solved schedules are kept: ``$SINGULARITY_CROSSING_CACHE`` if set, else
    ``$XDG_CACHE_HOME/singularity-crossing/tvlqr`` (``~/.cache`` by default)."""
    override = os.environ.get(CACHE_ENVIRONMENT_VARIABLE)
    if override:
        return Path(override).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "singularity-crossing" / "tvlqr"


def cache_key(model: FiveBar, nominal: Nominal, weights: LqrWeights, solver: str) -> str:
    """SHA-256 of everything the solve depends on: the nominal's values (hence the plan
    and the nominal torque's model), the model's geometry and dynamic parameters, Q, R,
    the solver and :data:`CACHE_FORMAT`."""
    digest = hashlib.sha256()
    description = {"format": CACHE_FORMAT, "solver": solver, "model": repr(model),
                   "state_weights": list(weights.state), "input_weights": list(weights.input)}
    digest.update(json.dumps(description, sort_keys=True).encode())
    for array in (nominal.times, nominal.state, nominal.state_derivative, nominal.torque,
                  nominal.friction):
        digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
    return digest.hexdigest()


def load_cached(path: Path) -> TvlqrSchedule | None:
    """The schedule stored at ``path``, or None if absent or unreadable."""
    try:
        with np.load(path) as data:
            return TvlqrSchedule(step=float(data["step"]), gain=data["gain"],
                                 state=data["state"], torque=data["torque"],
                                 cost_to_go=data["cost_to_go"] if "cost_to_go" in data
                                 else None, from_cache=True)
    except (OSError, ValueError, KeyError):
        return None


def store_cached(path: Path, schedule: TvlqrSchedule) -> None:
    """Write ``schedule`` to ``path`` atomically (temporary file in the same directory,
    then ``os.replace``): concurrent campaign workers never read half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"step": np.array(schedule.step), "gain": schedule.gain,
              "state": schedule.state, "torque": schedule.torque}
    if schedule.cost_to_go is not None:
        arrays["cost_to_go"] = schedule.cost_to_go
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            np.savez(file, **arrays)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def cached_schedule(model: FiveBar, nominal: Nominal, weights: LqrWeights, *,
                    solver: str = "riccati", solve=None,
                    use_cache: bool = True) -> TvlqrSchedule:
    """The schedule for ``(model, nominal, weights, solver)``, from the cache when it is
    there, else solved by ``solve(model, nominal, weights)`` (default
    :func:`solve_riccati`) and stored. ``from_cache`` tells which happened."""
    if solver not in SOLVERS:
        raise ValueError(f"TVLQR solver {solver!r} is not one of {SOLVERS}")
    solve = solve or solve_riccati
    path = cache_directory() / f"{cache_key(model, nominal, weights, solver)}.npz"
    if use_cache:
        hit = load_cached(path)
        if hit is not None:
            return hit
    schedule = solve(model, nominal, weights)
    if use_cache:
        store_cached(path, schedule)
    return schedule
