"""Cartesian trajectories that cross the five-bar's Type 2 locus (paper §4.2, Table 2).

A trajectory is a sequence of *legs*, each from rest at ``start`` to rest at ``end`` in
``duration`` seconds. A leg with a :class:`Crossing` is made of three C² pieces:

1. a fifth-degree polynomial per coordinate from rest at the start to the state of the
   crossing segment at ``tsi = ts − half_window``;
2. on ``[tsi, tso]`` a constant acceleration through the crossing point S at ``ts``:
   ``x(t) = S + v_s (t − ts) + ½ a_s (t − ts)²`` (eq. 61);
3. a fifth-degree polynomial from the state at ``tso`` to rest at the end.

A leg without a crossing is one rest-to-rest quintic. The planner checks what the
controller relies on, and refuses a plan with a message naming the value and the limit:

- every sample is reachable and stays clear of Type 1 singularities (workspace boundary);
- the crossing point lies on the Type 2 locus (distance reported, default limit 1 mm);
- the dynamic criterion (Table 1, eqs. 17-18): at the crossing the wrench along
  ``n = ker A`` vanishes, ``nᵀ w_x = 0``. With the full model that is an affine condition
  on the acceleration given the crossing velocity and gravity,
  ``row·ẍ + offset = 0`` (:meth:`FiveBar.type2_criterion`): the admissible accelerations
  form one line ``ẍ = ẍ_0 + a d``, ``ẍ_0 = −offset row/|row|²`` the one nearest zero and
  ``d ⊥ row`` (oriented from elbow 1 towards elbow 2). For the paper's robot ``ẍ_0 = 0``
  and ``d`` is the direction of the aligned distal links: eq. (59), ``ẍ ⊥ ker A``.
  ``acceleration`` may be a vector (the angle between ``ẍ − ẍ_0`` and ``d`` must be below
  ``criterion_tolerance_deg``) or a scalar ``a`` along the line;
- the line always exists (``row·n = M_xx > 0``: the paper's proof of eq. 37), so what can
  make a crossing inconsistent is the chosen acceleration: when the robot states a
  ``torque_limit``, the torque the crossing needs (the robust law's limit there, the
  projected solve of ``J_T2ᵀ τ = w_T2``, which on the locus is one scalar ``v1ᵀ w_T2``
  times a fixed vector) must stay within it; a crossing that exceeds it is refused with
  the value, the limit and the magnitude ``a`` on the line that needs no torque;
- ``det A`` changes sign exactly once on a crossing leg, inside its window, and never on
  a plain leg (the B→A velocity printed in Table 2 fails this: it crosses four times).

Times are absolute in the evaluation methods; ``Crossing.time`` is relative to its leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.control.generic import projected_type2_torque, type2_wrench
from models.mechanisms.five_bar import FiveBar

#: How many times :meth:`CrossingTrajectory.references` remembers (twenty seconds of
#: references at 1 kHz; about 1 kB each).
MAX_MEMOIZED_REFERENCES = 20_000


@dataclass(frozen=True)
class Crossing:
    """Crossing of the Type 2 locus within a leg.

    ``point`` S [m]; ``time`` ts [s] from the leg's start; ``half_window`` [s] so that the
    constant-acceleration segment is ``[ts − half_window, ts + half_window]``;
    ``velocity`` v_s [m/s]; ``acceleration`` a_s: a vector [m/s²] or a scalar ``a``
    [m/s²] along the admissible line, ``ẍ = ẍ_0 + a d`` (module docstring).
    """

    point: tuple
    time: float
    half_window: float
    velocity: tuple
    acceleration: object


@dataclass(frozen=True)
class Leg:
    start: tuple
    end: tuple
    duration: float
    crossing: Crossing | None = None


@dataclass(frozen=True)
class PlannedCrossing:
    """What the planner established about one crossing (absolute times).

    The admissible accelerations are ``admissible_offset + a admissible_direction``
    [m/s²]; ``criterion_residual`` ``nᵀ w_x`` [N] of the planned acceleration (0 on the
    line); ``crossing_torque`` [N·m] the torque the robust law's limit needs at the
    crossing for it (friction included)."""

    leg: int
    time: float
    window: tuple[float, float]
    point: np.ndarray
    locus_point: np.ndarray
    locus_distance: float
    velocity: np.ndarray
    acceleration: np.ndarray
    admissible_direction: np.ndarray
    criterion_angle_deg: float
    sign_change_time: float
    admissible_offset: np.ndarray = None
    criterion_residual: float = 0.0
    crossing_torque: np.ndarray = None


class TrajectoryError(ValueError):
    """A planned trajectory that the robot or the controller cannot follow."""


def paper_legs() -> list[Leg]:
    """Table 2 as legs, with the B→A erratum: Table 2 prints ``(0, −0.374)``, which
    crosses the locus three more times; the velocity that crosses once is ``(0, +0.374)``."""
    s = (-0.048, 0.067)
    return [
        Leg(start=(0.0, 0.15), end=(0.0, 0.02), duration=0.7,
            crossing=Crossing(point=s, time=0.35, half_window=0.1, velocity=(0.0, -0.374),
                              acceleration=(2.0, 0.469))),
        Leg(start=(0.0, 0.02), end=(0.0, 0.15), duration=0.7,
            crossing=Crossing(point=s, time=0.45, half_window=0.1, velocity=(0.0, 0.374),
                              acceleration=(1.0, 0.234))),
    ]


def quintic_coefficients(p0, v0, a0, p1, v1, a1, duration: float) -> np.ndarray:
    """Coefficients ``c[k]`` (rows, k = 0..5) of ``p(τ) = Σ c_k τ^k`` on ``[0, T]`` matching
    position, velocity and acceleration at both ends (vectors allowed)."""
    p0, v0, a0, p1, v1, a1 = (np.asarray(v, float) for v in (p0, v0, a0, p1, v1, a1))
    T = float(duration)
    d = p1 - p0 - v0 * T - 0.5 * a0 * T**2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10.0 * d - 4.0 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15.0 * d + 7.0 * dv * T - da * T**2) / T**4
    c5 = (6.0 * d - 3.0 * dv * T + 0.5 * da * T**2) / T**5
    return np.array([p0, v0, 0.5 * a0, c3, c4, c5])


@dataclass(frozen=True)
class _Piece:
    t0: float
    t1: float
    coefficients: np.ndarray  # (degree+1, 2), in τ = t − t0

    def __post_init__(self):
        c = np.asarray(self.coefficients, float)
        k = np.arange(len(c))[:, None]
        # Horner tables per coordinate, highest degree first, as Python floats (fast path).
        object.__setattr__(self, "_tables", tuple(
            (c[::-1, axis].tolist(), (k[1:] * c[1:])[::-1, axis].tolist(),
             (k[2:] * (k[2:] - 1) * c[2:])[::-1, axis].tolist()) for axis in (0, 1)))

    def values(self, t: float) -> list:
        """``[[x, ẋ, ẍ], [y, ẏ, ÿ]]`` at absolute time ``t`` (Horner), Python floats."""
        tau = t - self.t0
        out = []
        for table in self._tables:
            values = []
            for coefficients in table:
                acc = 0.0
                for c in coefficients:
                    acc = acc * tau + c
                values.append(acc)
            out.append(values)
        return out

    def evaluate(self, t: float):
        (px, vx, ax), (py, vy, ay) = self.values(t)
        return np.array([px, py]), np.array([vx, vy]), np.array([ax, ay])


@dataclass
class CrossingTrajectory:
    """A validated multi-leg trajectory for ``robot``, evaluated at any absolute time.

    Before ``t = 0`` and after the last leg the reference holds the rest point.
    """

    robot: FiveBar
    legs: list
    criterion_tolerance_deg: float = 1.0
    locus_tolerance: float = 1e-3
    type1_margin: float = 0.05
    check_period: float = 5e-4
    pieces: list = field(init=False, repr=False)
    crossings: list = field(init=False)
    leg_times: list = field(init=False)
    _references_memo: dict = field(init=False, repr=False, compare=False,
                                   default_factory=dict)

    def __post_init__(self):
        if not self.legs:
            raise TrajectoryError("a trajectory needs at least one leg")
        self.pieces, self.crossings, self.leg_times = [], [], []
        t = 0.0
        previous_end = None
        for index, leg in enumerate(self.legs):
            start, end = _point(leg.start, f"leg {index + 1} start"), _point(leg.end,
                                                                             f"leg {index + 1} end")
            if previous_end is not None and np.linalg.norm(start - previous_end) > 1e-9:
                raise TrajectoryError(
                    f"leg {index + 1} starts at {start} but leg {index} ended at {previous_end}")
            duration = float(leg.duration)
            if not (math.isfinite(duration) and duration > 0.0):
                raise TrajectoryError(f"leg {index + 1} duration must be positive, got "
                                      f"{leg.duration}")
            for name, p in (("start", start), ("end", end)):
                if not self.robot.is_reachable(p):
                    _raise_unreachable(self.robot, p, f"leg {index + 1} {name}")
            if leg.crossing is None:
                self.pieces.append(_Piece(t, t + duration, quintic_coefficients(
                    start, (0, 0), (0, 0), end, (0, 0), (0, 0), duration)))
            else:
                self._plan_crossing(index, leg, start, end, t, duration)
            self.leg_times.append((t, t + duration))
            t += duration
            previous_end = end
        self._check_path()

    # ----------------------------------------------------------------- planning
    def _plan_crossing(self, index, leg, start, end, t0, duration):
        crossing = leg.crossing
        label = f"leg {index + 1} crossing"
        point = _point(crossing.point, f"{label} point")
        ts, half = float(crossing.time), float(crossing.half_window)
        if not half > 0.0:
            raise TrajectoryError(f"{label}: half_window must be positive, got {half}")
        if not (half < ts < duration - half):
            raise TrajectoryError(
                f"{label}: window [{ts - half:.4g}, {ts + half:.4g}] s must lie strictly "
                f"inside the leg [0, {duration:.4g}] s")
        if not self.robot.is_reachable(point):
            _raise_unreachable(self.robot, point, f"{label} point")
        try:
            locus_point = self.project_on_locus(point)
        except ValueError as error:  # the Newton steps left the workspace
            raise TrajectoryError(
                f"{label}: point {point} is not near the Type 2 locus of the working mode "
                f"{self.robot.working_mode} (det A = {self.robot.det_A(point):.3g} m² there; "
                f"the search for the nearest locus point left the workspace: {error})"
            ) from None
        distance = float(np.linalg.norm(locus_point - point))
        if distance > self.locus_tolerance:
            raise TrajectoryError(
                f"{label}: point {point} is {distance * 1e3:.3f} mm from the Type 2 locus "
                f"(nearest locus point {locus_point}); limit {self.locus_tolerance * 1e3:.3f} mm")
        q = self.robot.inverse_geometry(locus_point)
        measures = self.robot.type2_measures(locus_point, q)
        velocity = _point(crossing.velocity, f"{label} velocity")
        row, offset, _ = self.robot.type2_criterion(locus_point, velocity, q)
        norm = float(np.linalg.norm(row))
        if self.robot.is_point_mass_model:  # eq. (59) as printed: ẍ ⊥ ker A
            direction, particular = measures.admissible_direction, np.zeros(2)
        else:
            direction = np.array([row[1], -row[0]]) / norm
            if direction @ measures.admissible_direction < 0.0:
                direction = -direction
            particular = -offset * row / (norm * norm)
        if np.ndim(crossing.acceleration) == 0:
            acceleration = particular + float(crossing.acceleration) * direction
            angle = 0.0
        else:
            acceleration = _point(crossing.acceleration, f"{label} acceleration")
            relative = acceleration - particular
            size = np.linalg.norm(relative)
            if size == 0.0:
                angle = 0.0
            else:
                cosine = min(1.0, abs(float(relative @ direction)) / size)
                angle = math.degrees(math.acos(cosine))
            if angle > self.criterion_tolerance_deg:
                raise TrajectoryError(
                    f"{label}: acceleration {acceleration} m/s² is {angle:.2f}° off the "
                    f"admissible direction {direction} through {particular} m/s² (criterion "
                    f"of eqs. 17-18, eq. 59 for the paper's robot: no wrench along ker A at "
                    f"the crossing; residual {float(row @ acceleration + offset):.3g} N); "
                    f"limit {self.criterion_tolerance_deg:.2f}°")
        torque_of = _crossing_torque(self.robot, locus_point, q, velocity)
        torque = torque_of(acceleration)
        limit = self.robot.torque_limit
        if limit is not None and float(np.abs(torque).max()) > limit:
            tau0, tau1 = torque_of(particular), torque_of(particular + direction)
            slope = tau1 - tau0
            k = int(np.argmax(np.abs(slope)))
            free = -tau0[k] / slope[k] if slope[k] != 0.0 else math.nan
            raise TrajectoryError(
                f"{label}: acceleration {acceleration} m/s² needs {torque} N·m at the "
                f"crossing, beyond the torque limit {limit:.3g} N·m (on the admissible line, "
                f"magnitude {free:.4g} m/s² needs none)")
        tsi, tso = t0 + ts - half, t0 + ts + half
        window_piece = _Piece(tsi, tso, np.array([point - velocity * half
                                                  + 0.5 * acceleration * half**2,
                                                  velocity - acceleration * half,
                                                  0.5 * acceleration]))
        p_in, v_in, a_in = window_piece.evaluate(tsi)
        p_out, v_out, a_out = window_piece.evaluate(tso)
        self.pieces.append(_Piece(t0, tsi, quintic_coefficients(
            start, (0, 0), (0, 0), p_in, v_in, a_in, tsi - t0)))
        self.pieces.append(window_piece)
        self.pieces.append(_Piece(tso, t0 + duration, quintic_coefficients(
            p_out, v_out, a_out, end, (0, 0), (0, 0), t0 + duration - tso)))
        self.crossings.append(PlannedCrossing(
            leg=index, time=t0 + ts, window=(tsi, tso), point=point, locus_point=locus_point,
            locus_distance=distance, velocity=velocity, acceleration=acceleration,
            admissible_direction=direction, criterion_angle_deg=angle,
            sign_change_time=math.nan, admissible_offset=particular,
            criterion_residual=float(row @ acceleration + offset), crossing_torque=torque))

    def project_on_locus(self, point, iterations: int = 30) -> np.ndarray:
        """Nearest point of the Type 2 locus (Newton steps on ``det A(x) = 0`` along its
        gradient, central differences)."""
        x = np.array(point, float)
        step = 1e-7
        for _ in range(iterations):
            value = self.robot.det_A(x)
            gradient = np.array([
                (self.robot.det_A(x + (step, 0)) - self.robot.det_A(x - (step, 0))) / (2 * step),
                (self.robot.det_A(x + (0, step)) - self.robot.det_A(x - (0, step))) / (2 * step)])
            correction = value * gradient / (gradient @ gradient)
            x = x - correction
            if np.linalg.norm(correction) < 1e-13:
                break
        return x

    def _check_path(self):
        t_end = self.duration
        times = np.union1d(np.arange(0.0, t_end, self.check_period),
                           [p.t0 for p in self.pieces] + [t_end])
        dets = np.empty(len(times))
        for k, t in enumerate(times):
            x = self.position(t)
            try:
                q = self.robot.inverse_geometry(x)
            except ValueError as error:
                raise TrajectoryError(f"at t = {t:.4f} s: {error}") from None
            proximity = self.robot.type1_proximity(x, q)
            if proximity < self.type1_margin:
                raise TrajectoryError(
                    f"at t = {t:.4f} s the path x = {x} comes within a Type 1 singularity "
                    f"(workspace boundary): sin(proximal, distal) = {proximity:.4f} below the "
                    f"margin {self.type1_margin}")
            dets[k] = self.robot.det_A(x, q)
        changes = np.nonzero(np.sign(dets[1:]) * np.sign(dets[:-1]) < 0)[0]
        change_times = [self._bisect_sign_change(times[i], times[i + 1]) for i in changes]
        planned = []
        for index, (t0, t1) in enumerate(self.leg_times):
            in_leg = [t for t in change_times if t0 <= t < t1]
            crossing = next((c for c in self.crossings if c.leg == index), None)
            expected = 0 if crossing is None else 1
            if len(in_leg) != expected:
                listed = ", ".join(f"{t:.4f}" for t in in_leg) or "none"
                hint = (" (check the sign of the crossing velocity)" if expected else "")
                raise TrajectoryError(
                    f"leg {index + 1} crosses the Type 2 locus {len(in_leg)} times "
                    f"(t = {listed} s), planned {expected}{hint}")
            if crossing is not None:
                t_change = in_leg[0]
                if not crossing.window[0] <= t_change <= crossing.window[1]:
                    raise TrajectoryError(
                        f"leg {index + 1} crosses the Type 2 locus at t = {t_change:.4f} s, "
                        f"outside its crossing window {crossing.window}")
                planned.append(PlannedCrossing(**{**crossing.__dict__,
                                                  "sign_change_time": t_change}))
        self.crossings = planned
        self.initial_assembly_mode = int(np.sign(dets[0]))
        self.sign_change_times = change_times

    def _bisect_sign_change(self, ta: float, tb: float) -> float:
        fa = self.robot.det_A(self.position(ta))
        for _ in range(50):
            tm = 0.5 * (ta + tb)
            fm = self.robot.det_A(self.position(tm))
            if np.sign(fm) == np.sign(fa):
                ta, fa = tm, fm
            else:
                tb = tm
        return 0.5 * (ta + tb)

    # ----------------------------------------------------------------- evaluation
    @property
    def duration(self) -> float:
        return self.leg_times[-1][1]

    @property
    def crossing_times(self) -> list[float]:
        """Times [s] at which the planned path crosses the Type 2 locus (sign of det A)."""
        return [c.sign_change_time for c in self.crossings]

    def _piece(self, t: float) -> _Piece:
        for piece in self.pieces:
            if t < piece.t1:
                return piece
        return self.pieces[-1]

    def cartesian(self, t: float):
        """``(x_d, ẋ_d, ẍ_d)`` [m, m/s, m/s²] at absolute time ``t``."""
        if t <= 0.0:
            return self.pieces[0].evaluate(0.0)[0], np.zeros(2), np.zeros(2)
        if t >= self.duration:
            return self.pieces[-1].evaluate(self.duration)[0], np.zeros(2), np.zeros(2)
        return self._piece(t).evaluate(t)

    def position(self, t: float) -> np.ndarray:
        return self.cartesian(t)[0]

    def joint(self, t: float):
        """``(q_d, q̇_d, q̈_d)`` from the inverse geometry: ``q̇_d = −B⁻¹A ẋ_d``,
        ``q̈_d = −B⁻¹(A ẍ_d + b)``."""
        return self.references(t)[3:]

    def reference_table(self, t: float) -> np.ndarray:
        """The references at ``t`` as one read-only 6 × 2 array, rows ``x_d, ẋ_d, ẍ_d, q_d,
        q̇_d, q̈_d`` (the per-tick call of the trajectory source), memoized by time: the
        plan is a pure function of time, and every run that shares it (a campaign's worker
        plans once) asks for it at the same tick times. At most
        :data:`MAX_MEMOIZED_REFERENCES` times are kept."""
        found = self._references_memo.get(t)
        if found is not None:
            return found
        if t <= 0.0:
            (px, _, _), (py, _, _) = self.pieces[0].values(0.0)
            vx = vy = ax = ay = 0.0
        elif t >= self.duration:
            (px, _, _), (py, _, _) = self.pieces[-1].values(self.duration)
            vx = vy = ax = ay = 0.0
        else:
            (px, vx, ax), (py, vy, ay) = self._piece(t).values(t)
        q, q_dot, q_ddot = self.robot.joint_motion((px, py), (vx, vy), (ax, ay))
        found = np.array([[px, py], [vx, vy], [ax, ay], q, q_dot, q_ddot])
        found.flags.writeable = False
        if len(self._references_memo) < MAX_MEMOIZED_REFERENCES:
            self._references_memo[t] = found
        return found

    def references(self, t: float):
        """``(x_d, ẋ_d, ẍ_d, q_d, q̇_d, q̈_d)`` at ``t`` in one pass: the rows of
        :meth:`reference_table` (read-only)."""
        return tuple(self.reference_table(t))

    def assembly_mode(self, t: float) -> int:
        """Planned assembly mode: the initial one, flipped at each planned crossing."""
        flips = sum(1 for tc in self.sign_change_times if tc <= t)
        return self.initial_assembly_mode * (-1) ** flips

    def sample(self, times) -> dict:
        """Arrays of the references at ``times``: keys ``t, x, x_dot, x_ddot, q, q_dot,
        q_ddot, det_A, assembly_mode``."""
        rows = {k: [] for k in ("x", "x_dot", "x_ddot", "q", "q_dot", "q_ddot", "det_A",
                                "assembly_mode")}
        for t in times:
            x, xd, xdd = self.cartesian(t)
            q, qd, qdd = self.joint(t)
            for key, value in zip(rows, (x, xd, xdd, q, qd, qdd, self.robot.det_A(x, q),
                                         self.assembly_mode(t)), strict=True):
                rows[key].append(value)
        return {"t": np.asarray(times, float), **{k: np.array(v) for k, v in rows.items()}}

    def peak_joint_acceleration(self, period: float) -> np.ndarray:
        """``max_t |q̈_d,i(t)|`` [rad/s²] per joint over the plan, sampled every ``period``
        [s]."""
        times = np.arange(0.0, self.duration + 0.5 * period, period)
        return np.abs(np.array([self.joint(t)[2] for t in times])).max(axis=0)


def check_time_scale(scale) -> float:
    """``scale`` as a float, refused (:class:`TrajectoryError`) unless finite and > 0."""
    s = float(scale)
    if not (math.isfinite(s) and s > 0.0):
        raise TrajectoryError(f"time scale = {scale} must be a finite factor > 0")
    return s


def time_scaled(leg: Leg, scale: float) -> Leg:
    """``leg`` run ``scale`` = s times slower: ``x_s(t) = x(t/s)``. The duration, the
    crossing's time and half window × s, its velocity / s, its acceleration / s² (vector or
    scalar along the admissible line). Every piece of a leg is a polynomial in time fixed by
    its end states, so the scaled leg's plan is the original's at ``t/s``, velocities / s,
    accelerations / s². The crossing criterion's line ``ẍ_0 + a d`` scales with it when
    ``ẍ_0 = 0`` (no gravity, the paper's robot); with gravity the planner checks the scaled
    acceleration as any other. Slower is what a robot whose torque limit or model error made
    a crossing fail asks for: the inertial torques and the model's error on them scale as
    1/s², friction does not."""
    s = check_time_scale(scale)
    crossing = leg.crossing
    if crossing is not None:
        acceleration = (float(crossing.acceleration) / s**2
                        if np.ndim(crossing.acceleration) == 0
                        else tuple(float(a) / s**2 for a in crossing.acceleration))
        crossing = Crossing(point=tuple(crossing.point), time=float(crossing.time) * s,
                            half_window=float(crossing.half_window) * s,
                            velocity=tuple(float(v) / s for v in crossing.velocity),
                            acceleration=acceleration)
    return Leg(start=tuple(leg.start), end=tuple(leg.end), duration=float(leg.duration) * s,
               crossing=crossing)


def paper_trajectory(robot: FiveBar | None = None) -> CrossingTrajectory:
    """The paper's return trip A → B → A crossing S twice (Table 2 with the erratum)."""
    return CrossingTrajectory(robot or FiveBar.paper_prototype(), paper_legs())


def _crossing_torque(robot: FiveBar, x, q, x_dot):
    """``ẍ ↦ τ`` at a Type 2 point crossed at ``ẋ``: the robust law's limit (σ = σ_s = 0),
    i.e. the projected solve of ``J_T2ᵀ τ = w_T2`` (eqs. 49-52) with the full model's
    ``τ_a`` and ``w_x`` for ``q̈ = −B⁻¹(Aẍ + b)`` and friction on ``q̇``."""
    A, B = robot.kinematic_matrices(x, q)
    q_dot = robot.joint_velocity(x, q, x_dot)
    friction = robot.friction_torque(q_dot)
    terms = robot.lagrangian_terms(q, q_dot)
    coupling = np.array(terms.coupling, float).reshape(2, 2)

    def torque(x_ddot):
        q_ddot = robot.joint_acceleration(x, q, x_dot, q_dot, x_ddot)
        tau_a = (np.multiply(terms.joint_inertia, q_ddot) + coupling @ x_ddot
                 + np.asarray(terms.joint_gravity, float) + friction)
        w_x = coupling.T @ q_ddot + terms.platform_mass * x_ddot + np.asarray(
            terms.platform_bias, float)
        return projected_type2_torque(A, B, type2_wrench(A, B, tau_a, w_x), 0.0)

    return torque


def _raise_unreachable(robot: FiveBar, point, name: str):
    """Raise a TrajectoryError with the inverse geometry's message (arm and limits)."""
    try:
        robot.inverse_geometry(point)
    except ValueError as error:
        raise TrajectoryError(f"{name}: {error}") from None
    raise TrajectoryError(f"{name}: point {point} is out of reach")


def _point(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise TrajectoryError(f"{name} must be a finite 2-vector, got {value!r}")
    return array


@dataclass
class HoldPosition:
    """A constant reference: the robot at rest at ``point`` (for regulation and for
    linearization about an equilibrium). Same evaluation interface as
    :class:`CrossingTrajectory`."""

    robot: FiveBar
    point: tuple
    duration: float = 0.0

    def __post_init__(self):
        self.point = _point(self.point, "hold point")
        self._q = self.robot.inverse_geometry(self.point)
        self.initial_assembly_mode = self.robot.assembly_mode(self.point, self._q)
        if self.initial_assembly_mode == 0:
            raise TrajectoryError(f"hold point {self.point} lies on the Type 2 locus: the "
                                  "assembly mode is undefined there")
        self.crossings, self.sign_change_times = [], []

    crossing_times = property(lambda self: [])

    def cartesian(self, t: float):
        return self.point.copy(), np.zeros(2), np.zeros(2)

    def position(self, t: float) -> np.ndarray:
        return self.point.copy()

    def joint(self, t: float):
        return self._q.copy(), np.zeros(2), np.zeros(2)

    def references(self, t: float):
        return (*self.cartesian(t), *self.joint(t))

    def reference_table(self, t: float) -> np.ndarray:
        """:meth:`CrossingTrajectory.reference_table`: the rest point, its joint angles,
        zero rates (read-only)."""
        table = np.zeros((6, 2))
        table[0], table[3] = self.point, self._q
        table.flags.writeable = False
        return table

    def assembly_mode(self, t: float) -> int:
        return self.initial_assembly_mode
