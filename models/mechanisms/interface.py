"""The parallel-robot interface: what a mechanism provides to the laws, the estimator, the
planner and the spine, written down once.

A mechanism of this toolkit is a frozen dataclass (:class:`models.mechanisms.five_bar.FiveBar`,
:class:`models.mechanisms.slotted_five_bar.SlottedFiveBar`) that satisfies
:class:`ParallelRobot`. Its generalized coordinates for simulation are the platform's
(``x``), which stay regular through Type 2 singularities; its actuated joints are ``q``.
The generic formulas of the paper (:mod:`models.control.generic`) consume the terms it
returns in the form of :class:`models.control.generic.ParallelRobotTerms`:

- kinematics ``A ẋ + B q̇ = 0`` and ``A ẍ + B q̈ + b = 0`` (paper eqs. 1, 26):
  :meth:`ParallelRobot.kinematic_matrices` gives ``(A, B)`` and
  :meth:`ParallelRobot.acceleration_bias` gives ``b``;
- with passive-joint dynamics (LPJTS, eq. 2) also ``Jx, Ja, Jd`` and ``d``;
- dynamics: the Lagrangian terms of eqs. (9)-(11) (``model_terms`` on the slotted
  five-bar; the five-bar's closed forms in :mod:`models.control.computed_torque`), the
  forward dynamics in platform coordinates for the plant, the kinetic energy for tests;
- the actuators' friction torque ``f(q̇)`` (evaluated by the laws on the desired
  velocity) and :meth:`ParallelRobot.with_model_scale`, the mechanism as a controller with
  a wrong model knows it;
- the singular directions: the smallest singular value's right vector of ``A`` (Type 2)
  or of ``Jd`` (LPJTS), which the extended loop closure (eqs. 35-38, 40-42) and the
  wrench projection (eqs. 49-52) need.

A new mechanism (a 3-DOF planar robot, say) implements this protocol in
``models/mechanisms/``, its law in ``models/control/``, its planner in
``models/planning/``, its schema in ``models/config/`` and its entry in
``diagrams/mechanisms.py``; see the README's "Adding a mechanism".
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ParallelRobot(Protocol):
    """What every mechanism provides (shapes for ``n`` degrees of freedom: ``x`` and ``q``
    of size ``n``)."""

    def kinematic_matrices(self, x, q) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` (n×n each) of the loop closure ``A ẋ + B q̇ = 0``."""

    def acceleration_bias(self, x, q, x_dot, q_dot) -> np.ndarray:
        """``b`` (n) of ``A ẍ + B q̈ + b = 0``."""

    def friction_torque(self, q_dot, smoothing_velocity: float | None = None) -> np.ndarray:
        """The actuators' friction torques (n) [N·m] at joint velocity ``q_dot``."""

    def with_model_scale(self, **scales) -> ParallelRobot:
        """The mechanism with its dynamic parameters multiplied by ``scales`` (the
        controller's model error)."""

    def forward_dynamics(self, *state_and_torque, **options) -> np.ndarray:
        """Accelerations of the simulation coordinates under the given torques."""

    def kinetic_energy(self, *state):
        """Kinetic energy [J] (energy-conservation oracles)."""
