"""The crossing supervisor's hold: stop a moving joint and bring it back to where it was.

When a planned crossing is not validated, the supervisor
(:class:`blocks.crossing_supervisor.CrossingSupervisor`) latches the measured joints
``q_h`` and rates ``q̇_h`` at the detection ``t_h`` and holds the end-effector *there*, in
the actual assembly mode. The joints still move at ``q̇_h``: a step of the reference to
``q_h`` would be a step of the tracking error (a torque jump) with an overshoot of about
``|q̇_h|/(ω e)``, and a reference that only brakes comes to rest a braking distance
``≈ ¾ q̇_h²/a_s`` beyond ``q_h`` (10 mm of end-effector travel from 0.6 m/s). Per joint,
with ``u = (t − t_s)/T_s``, the reference is

    q_d = q_s + q̇_s T_s φ(u),   q̇_d = q̇_s φ'(u),   q̈_d = q̇_s φ''(u)/T_s   (u ≤ 1),
    q_d = q_s, q̇_d = q̈_d = 0                                              (u > 1),
    φ(u) = u (1 − u)³ (1 + 3u) = u − 6u³ + 8u⁴ − 3u⁵,
    T_s = Φ max_j |q̇_s,j| / a_s,   Φ = max_[0,1] |φ''| = 3.94023…                (1)

from ``(t_s, q_s, q̇_s) = (t_h, q_h, q̇_h)``. ``φ`` is the quintic with ``φ(0) = 0``,
``φ'(0) = 1``, ``φ''(0) = 0`` (the reference starts at the measured position and velocity
with no acceleration step) and ``φ(1) = φ'(1) = φ''(1) = 0`` (it ends at rest *at*
``q_s``, with no acceleration step). ``φ ≥ 0`` on ``[0, 1]``: the joint goes out by at most
``φ(1/3) q̇_s T_s = (16/81) q̇_s T_s`` and comes back without overshooting ``q_s``. The
deceleration never exceeds ``a_s`` [rad/s²] (the scenario key
``supervisor.stop_deceleration``), so the torque of the stop is bounded by the model's
inertia times ``a_s`` plus the hold's feedback. Joint space: the joints fix the end-effector
in the actual mode, so the end-effector returns to ``x_h = FG_m(q_h)``, and the stop needs
no inverse geometry near the locus.
"""

from __future__ import annotations

import math

import numpy as np


def hold_profile(u: float) -> tuple[float, float, float]:
    """``(φ, φ', φ'')`` of eq. (1) at ``u`` clipped to ``[0, 1]`` (0 for ``u ≥ 1``)."""
    u = min(max(u, 0.0), 1.0)
    u2 = u * u
    return (u - 6.0 * u * u2 + 8.0 * u2 * u2 - 3.0 * u * u2 * u2,
            1.0 - 18.0 * u2 + 32.0 * u * u2 - 15.0 * u2 * u2,
            -36.0 * u + 96.0 * u2 - 60.0 * u * u2)


#: ``u`` where ``|φ''|`` peaks: the smaller root of ``φ''' = −36 + 192u − 180u² = 0``.
_PEAK_DECELERATION_AT = (192.0 - math.sqrt(192.0**2 - 4.0 * 180.0 * 36.0)) / 360.0
#: ``Φ = max_[0,1] |φ''|`` of eq. (1) (the other extremum, ``φ''`` at the larger root, is
#: +1.95).
PROFILE_PEAK_ACCELERATION = abs(hold_profile(_PEAK_DECELERATION_AT)[2])


def hold_duration(start_velocity, stop_deceleration: float) -> float:
    """``T_s`` [s] of eq. (1): the fastest profile whose deceleration stays within
    ``stop_deceleration`` [rad/s²] on every joint from ``start_velocity`` [rad/s]."""
    return PROFILE_PEAK_ACCELERATION * float(np.max(np.abs(start_velocity))) / stop_deceleration


def hold_reference(start_position, start_velocity, duration: float, elapsed: float):
    """``(q_d, q̇_d, q̈_d)`` of eq. (1), ``elapsed`` [s] after the start of a hold of
    ``duration`` ``T_s`` [s] from ``start_position`` ``q_s`` [rad] at ``start_velocity``
    ``q̇_s`` [rad/s] (arrays; at rest at ``q_s`` when ``T_s`` is 0)."""
    q0, v0 = np.asarray(start_position, float), np.asarray(start_velocity, float)
    if not duration > 0.0:
        return q0.copy(), np.zeros_like(q0), np.zeros_like(q0)
    phi, phi_dot, phi_ddot = hold_profile(elapsed / duration)
    return q0 + v0 * (duration * phi), v0 * phi_dot, v0 * (phi_ddot / duration)
