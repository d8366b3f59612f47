"""The paper's generic inverse-dynamic model of a parallel robot, valid through Type 2
singularities (Six et al. 2017, §2-§3), for any matrices ``A, B, Jx, Ja, Jd``.

Notation of the paper: platform coordinates ``x`` (n_dof), active joints ``q_a`` (n_dof),
passive joints ``q_d`` (n_d). Loop closures ``A ẋ + B q̇_a = 0`` (1),
``Jx ẋ − Ja q̇_a − Jd q̇_d = 0`` (2), and their derivatives ``A ẍ + B q̈_a + b = 0`` (26).
Lagrangian terms: ``τ_a`` (3), ``τ_d`` (4), ``w_x`` (5).

These are float-only, dimension-generic reference implementations built on
``numpy.linalg`` (SVD, pseudo-inverse). The five-bar's closed-form fast path
(:mod:`models.computed_torque`) is one instance of them and is tested against them.
"""

from __future__ import annotations

import numpy as np

from models.scalar import value_of


def proximity_blend(inverse_condition, epsilon: float):
    """Transition function of eqs. (39) and (52) on ``r = 1/κ``.

    ``σ = 1`` if ``r > 2ε``, ``(1 − κε)/(κε) = r/ε − 1`` if ``ε ≤ r ≤ 2ε``, ``0`` if
    ``r < ε``: continuous and piecewise linear in ``r``. Scalar-generic (float or AutoDiffXd).
    """
    ratio = inverse_condition / epsilon
    r = value_of(ratio)
    if r >= 2.0:
        return 1.0 + 0.0 * ratio
    if r <= 1.0:
        return 0.0 * ratio
    return ratio - 1.0


def check_threshold(name: str, epsilon: float) -> float:
    """Thresholds of eqs. (39)/(52) must satisfy ``0 < ε < 0.5`` (so that the blending band
    ``[ε, 2ε]`` lies inside the range ``(0, 1]`` of ``1/κ``)."""
    value = float(epsilon)
    if not 0.0 < value < 0.5:
        raise ValueError(f"{name} = {epsilon!r} is outside the open interval (0, 0.5) of the "
                         "σ transition (eq. 39): 1/κ lies in (0, 1], the band is [ε, 2ε]")
    return value


def smallest_singular_direction(matrix: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``(v_min, e_max, e_min)``: right singular vector of the smallest singular value."""
    _, singular_values, vt = np.linalg.svd(np.asarray(matrix, dtype=float))
    return vt[-1], singular_values[0], singular_values[-1]


def extended_platform_acceleration(A, B, b, M_ax, c_ax, q_ddot_a, sigma: float) -> np.ndarray:
    """Platform acceleration valid in and out of a Type 2 singularity, eq. (38):

    ``ẍ = −(σ A⁻¹B + (1 − σ) Ae⁺Be) q̈_a − σ A⁻¹ b − (1 − σ) Ae⁺ be`` with the extended
    loop closure (35): ``Ae = [A; ẋ_sᵀ M_ax]``, ``Be = [B; 0]``, ``be = [b; ẋ_sᵀ c_ax]``,
    ``ẋ_s`` the kernel direction of ``A`` (smallest right singular vector).
    ``A⁻¹`` is not formed when ``σ = 0``.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    b, q_ddot_a = np.asarray(b, float), np.asarray(q_ddot_a, float)
    x_s, _, _ = smallest_singular_direction(A)
    A_e = np.vstack([A, x_s @ np.asarray(M_ax, float)])
    B_e = np.vstack([B, np.zeros((1, B.shape[1]))])
    b_e = np.append(b, x_s @ np.asarray(c_ax, float))
    extended = -np.linalg.pinv(A_e) @ (B_e @ q_ddot_a + b_e)
    if sigma == 0.0:
        return extended
    classical = -np.linalg.solve(A, B @ q_ddot_a + b)
    return sigma * classical + (1.0 - sigma) * extended


def projected_type2_torque(A, B, w_T2, sigma_s: float) -> np.ndarray:
    """Solve ``J_T2ᵀ τ = w_T2`` (eq. 17, ``J_T2 = B⁻¹A``) with the wrench projection of
    eqs. (49)-(52).

    With ``A = U Σ Vᵀ``: ``J_T2ᵀ τ = w`` reads ``Σ Uᵀ μ = Vᵀ w`` for ``μ = B⁻ᵀ τ``. The
    last component of ``w_s = Vᵀ w`` (the one along ``ker A``) is multiplied by ``σ_s``.
    Where ``σ_s = 0`` that component of ``Uᵀμ`` is set to zero instead of dividing ``0`` by
    a vanishing singular value: the returned torque is the limit of eqs. (49)-(52) as the
    robot approaches the locus, which keeps ``τ`` continuous through the singular point.
    (The minimum-norm solution of eq. (18) differs from it *at* the point by an element of
    ``ker J_T2ᵀ``, an internal overconstraint that does not move the robot.)
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    U, singular_values, Vt = np.linalg.svd(A)
    w_s = Vt @ np.asarray(w_T2, float)
    w_s[-1] *= sigma_s
    coefficients = np.zeros_like(w_s)
    nonzero = w_s != 0.0
    coefficients[nonzero] = w_s[nonzero] / singular_values[nonzero]
    mu = U @ coefficients
    return B.T @ mu


def minimum_norm_type2_torque(A, B, w_T2) -> np.ndarray:
    """Eq. (18): ``τ = (J_T2ᵀ)⁺ w_T2``, the minimum-norm torque (for reference)."""
    J_T2 = np.linalg.solve(np.asarray(B, float), np.asarray(A, float))
    return np.linalg.pinv(J_T2.T) @ np.asarray(w_T2, float)


def classical_inverse_dynamics(A, B, tau_a, w_x, *, Jx=None, Ja=None, Jd=None,
                               tau_d=None) -> np.ndarray:
    """Eq. (12): ``τ = τ_a − Jaᵀ Jd⁻ᵀ τ_d − Bᵀ A⁻ᵀ w_d``, ``w_d = w_x + Jxᵀ Jd⁻ᵀ τ_d``.

    Requires regular ``A`` and ``Jd``. Without passive-joint terms it is
    ``τ_a − Bᵀ A⁻ᵀ w_x``.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    tau = np.asarray(tau_a, float).copy()
    w_d = np.asarray(w_x, float).copy()
    if tau_d is not None:
        lam_2 = np.linalg.solve(np.asarray(Jd, float).T, np.asarray(tau_d, float))
        tau -= np.asarray(Ja, float).T @ lam_2
        w_d += np.asarray(Jx, float).T @ lam_2
    return tau - B.T @ np.linalg.solve(A.T, w_d)


def type2_wrench(A, B, tau_a, w_x) -> np.ndarray:
    """``w_T2 = J_T2ᵀ τ_a − w_x`` (eq. 17 without passive-joint dynamics, as eq. 60)."""
    J_T2 = np.linalg.solve(np.asarray(B, float), np.asarray(A, float))
    return J_T2.T @ np.asarray(tau_a, float) - np.asarray(w_x, float)


def type2_computed_torque(*, A, B, b, Z, M_x, friction, u, epsilon, epsilon_s) -> dict:
    """The singularity-robust computed torque for a robot whose Lagrangian terms are
    ``τ_a = Z q̈_a + f`` and ``w_x = M_x ẍ`` (no passive-joint dynamics): eqs. (38), (60),
    (49)-(52), with ``σ``/``σ_s`` from eq. (39) on ``1/κ(A)``.

    Returns a dict with ``torque``, ``sigma``, ``sigma_s``, ``inverse_condition``,
    ``platform_acceleration``, ``wrench``.
    """
    _, e_max, e_min = smallest_singular_direction(A)
    inverse_condition = e_min / e_max
    sigma = proximity_blend(inverse_condition, epsilon)
    sigma_s = proximity_blend(inverse_condition, epsilon_s)
    u = np.asarray(u, float)
    x_ddot = extended_platform_acceleration(A, B, b, M_x, np.zeros(len(u)), u, sigma)
    tau_a = np.asarray(Z, float) @ u + np.asarray(friction, float)
    wrench = type2_wrench(A, B, tau_a, np.asarray(M_x, float) @ x_ddot)
    return dict(torque=projected_type2_torque(A, B, wrench, sigma_s), sigma=sigma,
                sigma_s=sigma_s, inverse_condition=inverse_condition,
                platform_acceleration=x_ddot, wrench=wrench)
