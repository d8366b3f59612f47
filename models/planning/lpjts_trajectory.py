"""Arch trajectories through the LPJTS singularity of the slotted five-bar (pin over the
pivot ``A3``), planned in the passive coordinates ``q_d = (θ, ρ)``.

A rest-to-rest motion ``(θ0, ρ0) → (θf, ρf)`` in ``duration`` seconds with ``ρ0, ρf`` of
opposite signs, so the pin passes over ``A3`` once, at the chosen time ``t_s``. With
``ρ0 > 0 > ρf`` and ``θ`` increasing, the platform draws an arch whose apex is ``A3``
(e.g. θ from −60° to +60° while ρ goes from +30 mm to −30 mm: ``x`` from (15, 104) mm up to
``A3`` = (0, 130) mm and down to (−15, 104) mm). Three C² pieces, as the Type 2 planner
(:mod:`models.planning.trajectory`):

1. a fifth-degree polynomial per coordinate from rest to the state of the crossing window
   at ``t_si = t_s − half_window``;
2. on ``[t_si, t_so]`` the crossing segment, ``τ = t − t_s``:
   ``θ = θ_s + ω_s τ + ½ α τ²``, ``ρ = v_s τ + ½ a_s τ²`` — so ``ρ(t_s) = 0`` exactly and
   ``θ̈ ≡ α`` on the window;
3. a fifth-degree polynomial from the state at ``t_so`` to rest.

The LPJTS criterion (Table 1, ``q̇_dsᵀ τ_d = 0`` with ``q̇_ds = (1, 0)`` at ``ρ = 0``) reads
``I3 θ̈(t_s) = 0``: the planner refuses ``α ≠ 0`` unless ``violating=True`` is passed
(a deliberately violating arch, for which the classical inverse dynamics diverges as
``1/(t − t_s)``). ``θ`` is then linear on the window (odd-symmetric about ``t_s`` up to the
constant), which also keeps ``θ̈/ρ`` bounded and smooth through ``t_s``.

References follow through the maps of :class:`models.mechanisms.slotted_five_bar.SlottedFiveBar`:
``x = A3 + ρ u(θ)``, ``ẋ = Jd q̇_d``, ``ẍ = Jd q̈_d − d`` and the five-bar's IGM,
``q̇_a = −B⁻¹A ẋ``, ``q̈_a = −B⁻¹(A ẍ + b)``. The planner checks every sample (period
``check_period``): reachable, clear of Type 1 (``type1_margin`` on
:meth:`FiveBar.type1_proximity`), clear of the five-bar's Type 2 locus (``1/κ(A) ≥
type2_margin``, one assembly mode), and ``ρ`` changes sign exactly once, at ``t_s``.
Units: rad, m, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from models.mechanisms.slotted_five_bar import SlottedFiveBar, SlottedState
from models.planning.trajectory import TrajectoryError, quintic_coefficients

#: θ̈ on the crossing window [rad/s²] of :func:`violating_arch` by default.
DEFAULT_VIOLATION = 10.0


@dataclass(frozen=True)
class ArchSpecification:
    """What the user asks for (rad, m, s).

    ``start_angle``/``end_angle`` θ0, θf; ``start_offset``/``end_offset`` ρ0, ρf (opposite
    signs); ``duration`` T; ``crossing_time`` t_s in (half_window, T − half_window);
    ``half_window`` of the crossing segment. Crossing state: ``crossing_angle`` θ_s,
    ``crossing_angular_velocity`` ω_s, ``crossing_radial_velocity`` v_s default (``None``)
    to the values at ``t_s`` of the plain rest-to-rest quintic from start to end;
    ``crossing_radial_acceleration`` a_s [m/s²]; ``crossing_angular_acceleration`` α
    [rad/s²], θ̈ on the window: 0 respects the criterion.
    """

    start_angle: float = -math.pi / 3.0
    end_angle: float = math.pi / 3.0
    start_offset: float = 0.03
    end_offset: float = -0.03
    duration: float = 0.6
    crossing_time: float = 0.3
    half_window: float = 0.05
    crossing_angle: float | None = None
    crossing_angular_velocity: float | None = None
    crossing_radial_velocity: float | None = None
    crossing_radial_acceleration: float = 0.0
    crossing_angular_acceleration: float = 0.0


class ArchReference(NamedTuple):
    """References at one time: passive ``(θ, ρ)`` and derivatives, platform ``x``, active
    ``q_a`` (each position, velocity, acceleration; arrays of shape (2,))."""

    passive: np.ndarray
    passive_velocity: np.ndarray
    passive_acceleration: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_ddot: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray


@dataclass(frozen=True)
class ArchReport:
    """What the planner established (values over the checked samples).

    ``crossing_time`` t_s [s]; ``crossing_state`` ``(θ_s, ω_s, α, v_s, a_s)``;
    ``rho_sign_changes`` (1 when valid); ``minimum_type1_proximity``;
    ``minimum_type2_inverse_condition`` ``min 1/κ(A)``; ``assembly_mode`` of the five-bar
    (sign det A, constant); ``violates_criterion``.
    """

    crossing_time: float
    crossing_state: tuple
    rho_sign_changes: int
    minimum_type1_proximity: float
    minimum_type2_inverse_condition: float
    assembly_mode: int
    violates_criterion: bool


def _evaluate(coefficients: np.ndarray, tau: float):
    """Position, velocity, acceleration of ``Σ c_k τ^k`` (rows ``c_k``, vector valued)."""
    powers = tau ** np.arange(len(coefficients))
    k = np.arange(len(coefficients))
    p = powers @ coefficients
    v = (k[1:] * powers[:-1]) @ coefficients[1:]
    a = (k[2:] * (k[2:] - 1) * powers[:-2]) @ coefficients[2:]
    return p, v, a


@dataclass
class ArchTrajectory:
    """A validated arch through ``A3`` for ``robot``; evaluate at any time (held at rest
    before 0 and after ``duration``). Raises :class:`models.planning.trajectory.TrajectoryError`
    naming the value and the limit when a check fails."""

    robot: SlottedFiveBar
    specification: ArchSpecification = field(default_factory=ArchSpecification)
    violating: bool = False
    type1_margin: float = 0.05
    type2_margin: float = 0.1
    check_period: float = 5e-4
    pieces: list = field(init=False, repr=False)
    report: ArchReport = field(init=False)

    def __post_init__(self):
        spec = self.specification
        values = {name: getattr(spec, name) for name in spec.__dataclass_fields__}
        for name, value in values.items():
            if value is not None and not math.isfinite(float(value)):
                raise TrajectoryError(f"{name} must be finite, got {value!r}")
        T, ts, half = float(spec.duration), float(spec.crossing_time), float(spec.half_window)
        if not T > 0.0:
            raise TrajectoryError(f"duration must be positive [s], got {T}")
        if not half > 0.0:
            raise TrajectoryError(f"half_window must be positive [s], got {half}")
        if not half < ts < T - half:
            raise TrajectoryError(
                f"crossing window [{ts - half:.4g}, {ts + half:.4g}] s must lie strictly inside "
                f"the motion [0, {T:.4g}] s")
        if not spec.start_offset * spec.end_offset < 0.0:
            raise TrajectoryError(
                f"start_offset {spec.start_offset} m and end_offset {spec.end_offset} m must "
                "have opposite signs for the pin to pass over the pivot A3 once")
        alpha = float(spec.crossing_angular_acceleration)
        if alpha != 0.0 and not self.violating:
            raise TrajectoryError(
                f"crossing_angular_acceleration θ̈(t_s) = {alpha} rad/s² violates the LPJTS "
                "criterion q̇_dsᵀ τ_d = I3 θ̈(t_s) = 0 (Table 1); pass violating=True to build "
                "this arch deliberately")
        if alpha == 0.0 and self.violating:
            raise TrajectoryError("violating=True needs crossing_angular_acceleration ≠ 0 "
                                  "(θ̈ on the crossing window, rad/s²)")
        start = np.array([spec.start_angle, spec.start_offset], float)
        end = np.array([spec.end_angle, spec.end_offset], float)
        plain = quintic_coefficients(start, (0, 0), (0, 0), end, (0, 0), (0, 0), T)
        plain_p, plain_v, _ = _evaluate(plain, ts)
        theta_s = plain_p[0] if spec.crossing_angle is None else float(spec.crossing_angle)
        omega_s = (plain_v[0] if spec.crossing_angular_velocity is None
                   else float(spec.crossing_angular_velocity))
        v_s = (plain_v[1] if spec.crossing_radial_velocity is None
               else float(spec.crossing_radial_velocity))
        a_s = float(spec.crossing_radial_acceleration)
        if v_s == 0.0:
            raise TrajectoryError("crossing_radial_velocity must be nonzero [m/s]: with ρ̇(t_s) "
                                  "= 0 the pin only touches the pivot")
        window = np.array([[theta_s, 0.0], [omega_s, v_s], [0.5 * alpha, 0.5 * a_s]])
        tsi, tso = ts - half, ts + half
        p_in, v_in, a_in = _evaluate(window, -half)
        p_out, v_out, a_out = _evaluate(window, half)
        self._crossing_time = ts
        self._duration = T
        self.pieces = [
            (0.0, tsi, quintic_coefficients(start, (0, 0), (0, 0), p_in, v_in, a_in, tsi)),
            (tsi, tso, np.array([p_in, v_in, 0.5 * a_in])),
            (tso, T, quintic_coefficients(p_out, v_out, a_out, end, (0, 0), (0, 0), T - tso)),
        ]
        self._window = window
        self.report = self._check((theta_s, omega_s, alpha, v_s, a_s))

    # ----------------------------------------------------------------- checks
    def _check(self, crossing_state) -> ArchReport:
        fb = self.robot.five_bar
        times = np.union1d(np.arange(0.0, self.duration, self.check_period),
                           [p[0] for p in self.pieces] + [self.crossing_time, self.duration])
        rhos, type1, type2, modes = [], [], [], []
        for t in times:
            (theta, rho), _, _ = self.passive(t)
            x = self.robot.platform_point(theta, rho)
            try:
                q = fb.inverse_geometry(x)
            except ValueError as error:
                raise TrajectoryError(f"at t = {t:.4f} s: {error}") from None
            proximity = fb.type1_proximity(x, q)
            if proximity < self.type1_margin:
                raise TrajectoryError(
                    f"at t = {t:.4f} s the platform x = {x} m comes within a Type 1 singularity "
                    f"of the five-bar: sin(proximal, distal) = {proximity:.4f} below the margin "
                    f"{self.type1_margin}")
            measures = fb.type2_measures(x, q)
            if measures.inverse_condition < self.type2_margin:
                raise TrajectoryError(
                    f"at t = {t:.4f} s the platform x = {x} m comes near the five-bar's Type 2 "
                    f"locus: 1/κ(A) = {measures.inverse_condition:.4f} below the margin "
                    f"{self.type2_margin} (the LPJTS law assumes A regular)")
            rhos.append(rho)
            type1.append(proximity)
            type2.append(measures.inverse_condition)
            modes.append(measures.assembly_mode)
        if len(set(modes)) != 1:
            first = next(k for k, mode in enumerate(modes) if mode != modes[0])
            raise TrajectoryError(
                f"the arch changes the five-bar's assembly mode from {modes[0]:+d} to "
                f"{modes[first]:+d} near t = {times[first]:.4f} s (it crosses the Type 2 locus)")
        signs = np.sign(np.asarray(rhos))
        nonzero = signs != 0.0
        changes = np.nonzero(np.diff(signs[nonzero]) != 0.0)[0]
        change_times = [(times[nonzero][i], times[nonzero][i + 1]) for i in changes]
        if len(changes) != 1 or not (change_times[0][0] <= self.crossing_time
                                     <= change_times[0][1]):
            listed = ", ".join(f"[{a:.4f}, {b:.4f}]" for a, b in change_times) or "none"
            raise TrajectoryError(
                f"ρ changes sign {len(changes)} times (between t = {listed} s); planned once, "
                f"at t_s = {self.crossing_time:.4f} s (check the sign of the crossing radial "
                "velocity and the radial acceleration)")
        return ArchReport(crossing_time=self.crossing_time, crossing_state=crossing_state,
                          rho_sign_changes=1, minimum_type1_proximity=float(min(type1)),
                          minimum_type2_inverse_condition=float(min(type2)),
                          assembly_mode=int(modes[0]), violates_criterion=self.violating)

    # ----------------------------------------------------------------- evaluation
    @property
    def duration(self) -> float:
        return self._duration

    @property
    def crossing_time(self) -> float:
        """``t_s`` [s], when ``ρ = 0`` (the pin over the pivot)."""
        return self._crossing_time

    def passive(self, t: float):
        """``(q_d, q̇_d, q̈_d)`` with ``q_d = (θ, ρ)`` [rad, m] at time ``t`` [s]."""
        if t <= 0.0:
            return _evaluate(self.pieces[0][2], 0.0)[0], np.zeros(2), np.zeros(2)
        if t >= self.duration:
            t0, _, c = self.pieces[-1]
            return _evaluate(c, self.duration - t0)[0], np.zeros(2), np.zeros(2)
        if self.pieces[1][0] <= t <= self.pieces[1][1]:  # window: exact around t_s
            return _evaluate(self._window, t - self.crossing_time)
        for t0, t1, c in self.pieces:
            if t < t1:
                return _evaluate(c, t - t0)
        t0, _, c = self.pieces[-1]
        return _evaluate(c, t - t0)

    def state(self, t: float) -> SlottedState:
        """The planned :class:`SlottedState` at ``t``."""
        p, v, _ = self.passive(t)
        return self.robot.state(p, v)

    def reference(self, t: float) -> ArchReference:
        """All references at ``t`` through the mechanism's maps."""
        p, v, a = self.passive(t)
        state = self.robot.state(p, v)
        x_ddot = self.robot.platform_acceleration(p[0], p[1], v[0], v[1], a[0], a[1])
        q_ddot = self.robot.five_bar.joint_acceleration(state.x, state.q, state.x_dot,
                                                        state.q_dot, x_ddot)
        return ArchReference(p, v, a, state.x, state.x_dot, x_ddot, state.q, state.q_dot,
                             q_ddot)

    def joint(self, t: float):
        """``(q_d, q̇_d, q̈_d)`` of the *active* joints (the controller's references)."""
        r = self.reference(t)
        return r.q, r.q_dot, r.q_ddot

    def sample(self, times) -> dict:
        """Arrays of the references at ``times``: key ``t`` and the fields of
        :class:`ArchReference`."""
        rows = [self.reference(t) for t in times]
        return {"t": np.asarray(times, float),
                **{name: np.array([getattr(r, name) for r in rows])
                   for name in ArchReference._fields}}


def violating_arch(robot: SlottedFiveBar | None = None, *,
                   angular_acceleration: float = DEFAULT_VIOLATION, **overrides
                   ) -> ArchTrajectory:
    """The default arch with ``θ̈ = angular_acceleration`` on the crossing window (violates
    the criterion; for tests and demonstrations of the classical law's divergence)."""
    spec = ArchSpecification(**{**overrides, "crossing_angular_acceleration":
                                float(angular_acceleration)})
    return ArchTrajectory(robot or SlottedFiveBar(), spec, violating=True)
