"""The paper's generic inverse-dynamic model of a parallel robot, valid through Type 2
singularities (Six et al. 2017, §2-§3), for any matrices ``A, B, Jx, Ja, Jd``.

Notation of the paper: platform coordinates ``x`` (n_dof), active joints ``q_a`` (n_dof),
passive joints ``q_d`` (n_d). Loop closures ``A ẋ + B q̇_a = 0`` (1),
``Jx ẋ − Ja q̇_a − Jd q̇_d = 0`` (2), and their derivatives ``A ẍ + B q̈_a + b = 0`` (26).
Lagrangian terms: ``τ_a`` (3), ``τ_d`` (4), ``w_x`` (5).

These are float-only, dimension-generic reference implementations built on
``numpy.linalg`` (SVD, pseudo-inverse). The five-bar's closed-form fast path
(:mod:`models.control.computed_torque`) is one instance of them and is tested against them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.compiled import float_kernel


def proximity_blend_kernel(inverse_condition, epsilon):
    """Kernel (:mod:`models.compiled`) of :func:`proximity_blend`."""
    ratio = inverse_condition / epsilon
    if ratio >= 2.0:
        return 1.0 + 0.0 * ratio
    if ratio <= 1.0:
        return 0.0 * ratio
    return ratio - 1.0


float_kernel(proximity_blend_kernel)


def proximity_blend(inverse_condition, epsilon: float):
    """Transition function of eqs. (39) and (52) on ``r = 1/κ``.

    ``σ = 1`` if ``r > 2ε``, ``(1 − κε)/(κε) = r/ε − 1`` if ``ε ≤ r ≤ 2ε``, ``0`` if
    ``r < ε``: continuous and piecewise linear in ``r``. Scalar-generic (float or AutoDiffXd);
    one kernel, :func:`proximity_blend_kernel`.
    """
    return proximity_blend_kernel(inverse_condition, epsilon)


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
    return blended_extended_solve(A, B, b, M_ax, c_ax, q_ddot_a, sigma)


def blended_extended_solve(matrix, coupling, bias, row_mass, row_bias, q_ddot_a,
                           sigma: float, row_coupling=None) -> np.ndarray:
    """The common form of eqs. (38) and (42): ``z`` from ``matrix z = −(coupling q̈_a +
    bias)``, blended by ``σ`` with the least-squares solution of the system extended by
    the kernel row ``k = v_min(matrix)``: ``[matrix; kᵀ row_mass] z = −([coupling;
    kᵀ row_coupling] q̈_a + [bias; kᵀ row_bias])`` (``row_coupling`` 0 unless given: the
    criterion row's dependence on ``q̈_a`` when the Lagrangian couples them).
    ``matrix⁻¹`` is not formed when ``σ = 0``."""
    matrix, coupling = np.asarray(matrix, float), np.asarray(coupling, float)
    bias, q_ddot_a = np.asarray(bias, float), np.asarray(q_ddot_a, float)
    kernel, _, _ = smallest_singular_direction(matrix)
    extended_matrix = np.vstack([matrix, kernel @ np.asarray(row_mass, float)])
    last = (np.zeros(coupling.shape[1]) if row_coupling is None
            else kernel @ np.asarray(row_coupling, float))
    extended_coupling = np.vstack([coupling, last])
    extended_bias = np.append(bias, kernel @ np.asarray(row_bias, float))
    extended = -np.linalg.pinv(extended_matrix) @ (extended_coupling @ q_ddot_a
                                                   + extended_bias)
    if sigma == 0.0:
        return extended
    classical = -np.linalg.solve(matrix, coupling @ q_ddot_a + bias)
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
    n = len(np.asarray(u))
    return coupled_type2_computed_torque(A=A, B=B, b=b, M_qq=Z, M_qx=np.zeros((n, n)),
                                         M_xx=M_x, c_q=friction, c_x=np.zeros(n), u=u,
                                         epsilon=epsilon, epsilon_s=epsilon_s)


def coupled_type2_computed_torque(*, A, B, b, M_qq, M_qx, M_xx, c_q, c_x, u, epsilon,
                                  epsilon_s) -> dict:
    """The singularity-robust computed torque for a robot modelled as a tree cut at the
    platform, with the Lagrangian in (q_a, x) coupled: ``τ_a = M_qq q̈_a + M_qx ẍ + c_q``
    and ``w_x = M_qxᵀ q̈_a + M_xx ẍ + c_x`` (``c_q`` holds gravity and friction, ``c_x``
    velocity terms and gravity). Eq. (38) with the extended row ``ẋ_sᵀ w_x = 0``
    (``M_ax = M_xx``, its ``q̈_a`` part ``ẋ_sᵀ M_qxᵀ``, ``c_ax = c_x``), eq. (60) as
    ``w_T2 = J_T2ᵀ τ_a − w_x``, the projection (49)-(52). Same returns as
    :func:`type2_computed_torque`."""
    _, e_max, e_min = smallest_singular_direction(A)
    inverse_condition = e_min / e_max
    sigma = proximity_blend(inverse_condition, epsilon)
    sigma_s = proximity_blend(inverse_condition, epsilon_s)
    u = np.asarray(u, float)
    M_qx, M_xx = np.asarray(M_qx, float), np.asarray(M_xx, float)
    x_ddot = blended_extended_solve(A, B, b, M_xx, c_x, u, sigma, row_coupling=M_qx.T)
    tau_a = np.asarray(M_qq, float) @ u + M_qx @ x_ddot + np.asarray(c_q, float)
    w_x = M_qx.T @ u + M_xx @ x_ddot + np.asarray(c_x, float)
    wrench = type2_wrench(A, B, tau_a, w_x)
    return dict(torque=projected_type2_torque(A, B, wrench, sigma_s), sigma=sigma,
                sigma_s=sigma_s, inverse_condition=inverse_condition,
                platform_acceleration=x_ddot, wrench=wrench)


# =========================================================================================
# LPJTS singularities (§2.3.2, §3.1.2, §3.2.2) and the generic dynamic-model form
# =========================================================================================
#
# Everything below is dimension-generic and float-only (numpy.linalg); a mechanism's fast,
# scalar-generic path (e.g. :mod:`models.mechanisms.slotted_five_bar`) is tested against it.
# Layouts: ``x`` (n_dof), ``q_a`` (n_dof), ``q_d`` (n_d). Where the paper inverts ``J_da``
# (eqs. 23, 41) it is square, ``n_d = n_dof``; those functions say so and refuse otherwise.


@dataclass(frozen=True)
class ParallelRobotTerms:
    """The paper's generic dynamic-model form evaluated at one state.

    Kinematics: ``A ẋ + B q̇_a = 0`` (1), ``Jx ẋ − Ja q̇_a − Jd q̇_d = 0`` (2) and their
    derivatives ``A ẍ + B q̈_a + b = 0`` (26), ``Jx ẍ − Ja q̈_a − Jd q̈_d + d = 0`` (27).

    Lagrangian terms, eqs. (9)-(11): ``τ_a = M_a [q̈_a; q̈_d] + c_a``,
    ``τ_d = M_d [q̈_a; q̈_d] + c_d``, ``w_x = M_x ẍ + c_x``. Shapes: ``mass_a``
    n_dof × (n_dof + n_d), ``mass_d`` n_d × (n_dof + n_d) (together the rows of the
    symmetric joint-space mass matrix), ``mass_x`` n_dof × n_dof. Non-conservative joint
    forces (actuator friction) belong in ``bias_a``/``bias_d``.

    A mechanism without passive-joint dynamics (the five-bar as modelled by the paper,
    eq. 56) leaves the passive fields ``None``.
    """

    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    mass_x: np.ndarray
    bias_x: np.ndarray
    mass_a: np.ndarray
    bias_a: np.ndarray
    Jx: np.ndarray | None = None
    Ja: np.ndarray | None = None
    Jd: np.ndarray | None = None
    d: np.ndarray | None = None
    mass_d: np.ndarray | None = None
    bias_d: np.ndarray | None = None

    def __post_init__(self):
        for name, value in list(self.__dict__.items()):
            if value is not None:
                object.__setattr__(self, name, np.asarray(value, dtype=float))
        n, n_d = self.n_dof, self.n_d
        expected = {"A": (n, n), "B": (n, n), "b": (n,), "mass_x": (n, n), "bias_x": (n,),
                    "mass_a": (n, n + n_d), "bias_a": (n,)}
        passive = ("Jx", "Ja", "Jd", "d", "mass_d", "bias_d")
        given = [getattr(self, name) is not None for name in passive]
        if any(given) and not all(given):
            missing = [name for name, g in zip(passive, given, strict=True) if not g]
            raise ValueError(f"passive-joint terms must be given together; missing {missing}")
        if n_d:
            expected |= {"Jx": (n_d, n), "Ja": (n_d, n), "Jd": (n_d, n_d), "d": (n_d,),
                         "mass_d": (n_d, n + n_d), "bias_d": (n_d,)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} must have shape {shape} (n_dof = {n}, n_d = {n_d}), "
                                 f"got {getattr(self, name).shape}")

    @property
    def n_dof(self) -> int:
        return self.A.shape[0]

    @property
    def n_d(self) -> int:
        return 0 if self.Jd is None else self.Jd.shape[0]

    def lagrangian_terms(self, x_ddot, q_ddot_a, q_ddot_d=None):
        """``(τ_a, τ_d, w_x)`` of eqs. (9)-(11) for the given accelerations
        (``τ_d`` is ``None`` without passive joints)."""
        joint = np.concatenate([np.asarray(q_ddot_a, float),
                                np.zeros(0) if q_ddot_d is None else np.asarray(q_ddot_d, float)])
        tau_a = self.mass_a @ joint + self.bias_a
        tau_d = None if self.mass_d is None else self.mass_d @ joint + self.bias_d
        return tau_a, tau_d, self.mass_x @ np.asarray(x_ddot, float) + self.bias_x


@dataclass(frozen=True)
class LPJTSMeasures:
    """Proximity to, and nature of, a rank drop of ``Jd`` (LPJTS singularity).

    ``singular_values`` ``(e_max, e_min)`` of ``Jd``; ``inverse_condition`` ``1/κ(Jd) =
    e_min/e_max`` — **unit dependent**: ``Jd`` mixes the units of the passive coordinates
    (for the slotted five-bar, column θ is in metres per radian, column ρ dimensionless, so
    ``1/κ(Jd) = |ρ|`` in metres); thresholds ``ε_p, ε_s`` are therefore in those units.
    ``kernel_direction`` ``q̇_ds`` (unit, passive-joint space): the right singular vector of
    ``e_min``, the passive motion that actuators and platform cannot see at the singularity
    (Table 1). ``left_kernel_direction`` ``u_n``: the left singular vector of ``e_min``, the
    constraint force that the passive chain cannot balance. ``torque_coupling`` ``J_daᵀ u_n``
    (n_dof) and ``actuation_coupling`` ``|J_daᵀ u_n| / ‖J_da‖₂`` ∈ [0, 1].

    ``kind`` of the (nearest) rank drop: ``"fold"`` when ``actuation_coupling >
    tolerance``: the force ``u_n`` reaches the actuators, so at the singularity the
    admissible active velocities satisfy ``u_nᵀ J_da q̇_a = 0`` (the actuators
    overconstrain the platform) and eq. (12) diverges unless the criterion ``q̇_dsᵀ τ_d = 0``
    holds; ``"bifurcation"`` otherwise: the active motion is unconstrained, a passive branch
    appears and the torque of eq. (12) stays bounded (``J_daᵀ`` annihilates the divergent
    multiplier). With ``n_d = n_dof`` a bifurcation needs ``J_da`` singular (the rare
    singularity the paper excludes, §2.3.2).
    """

    singular_values: tuple
    inverse_condition: float
    kernel_direction: np.ndarray
    left_kernel_direction: np.ndarray
    torque_coupling: np.ndarray | None
    actuation_coupling: float
    kind: str


def passive_active_jacobian(A, B, Jx, Ja) -> np.ndarray:
    """``J_da = Jx A⁻¹ B + Ja`` (eq. 20), so that ``J_da q̇_a + Jd q̇_d = 0`` (22)."""
    return (np.asarray(Jx, float) @ np.linalg.solve(np.asarray(A, float), np.asarray(B, float))
            + np.asarray(Ja, float))


def passive_acceleration_bias(A, b, Jx, d) -> np.ndarray:
    """``n = Jx A⁻¹ b − d`` (eq. 28), so that ``J_da q̈_a + Jd q̈_d + n = 0``."""
    return (np.asarray(Jx, float) @ np.linalg.solve(np.asarray(A, float), np.asarray(b, float))
            - np.asarray(d, float))


def lpjts_measures(Jd, Jda=None, *, tolerance: float = 1e-9) -> LPJTSMeasures:
    """:class:`LPJTSMeasures` from the SVD of ``Jd`` (and ``J_da`` for the classification;
    without it ``kind`` is ``"unknown"``). ``J_da`` may be non-square (n_d × n_dof)."""
    U, singular_values, Vt = np.linalg.svd(np.asarray(Jd, float))
    e_max, e_min = singular_values[0], singular_values[-1]
    left = U[:, -1]
    if Jda is None:
        coupling, ratio, kind = None, float("nan"), "unknown"
    else:
        Jda = np.asarray(Jda, float)
        coupling = Jda.T @ left
        norm = np.linalg.norm(Jda, 2)
        ratio = float(np.linalg.norm(coupling) / norm) if norm > 0.0 else 0.0
        kind = "fold" if ratio > tolerance else "bifurcation"
    return LPJTSMeasures(
        singular_values=(float(e_max), float(e_min)),
        inverse_condition=float(e_min / e_max) if e_max > 0.0 else 0.0,
        kernel_direction=Vt[-1], left_kernel_direction=left, torque_coupling=coupling,
        actuation_coupling=ratio, kind=kind)


def _require_square(Jda, Jd):
    Jda, Jd = np.asarray(Jda, float), np.asarray(Jd, float)
    if Jda.shape[0] != Jda.shape[1]:
        raise ValueError(f"eqs. (23)/(41) invert J_da, which needs n_d = n_dof; got J_da of "
                         f"shape {Jda.shape}")
    return Jda, Jd


def criterion_row_terms(M_d, c_d, Jda, Jd, n) -> tuple[np.ndarray, np.ndarray]:
    """``(M_de, c_de)`` of eq. (41): the passive-joint dynamics ``τ_d = M_d [q̈_a; q̈_d] +
    c_d`` with ``q̈_a`` eliminated through eq. (28) (``q̈_a = −J_da⁻¹ (Jd q̈_d + n)``):
    ``M_de = M_d [−J_da⁻¹ Jd; I]``, ``c_de = c_d + M_d [−J_da⁻¹ n; 0]``.
    Requires ``n_d = n_dof``."""
    Jda, Jd = _require_square(Jda, Jd)
    M_d = np.asarray(M_d, float)
    n_dof = Jda.shape[1]
    M_da = M_d[:, :n_dof]
    M_de = M_d[:, n_dof:] - M_da @ np.linalg.solve(Jda, Jd)
    c_de = np.asarray(c_d, float) - M_da @ np.linalg.solve(Jda, np.asarray(n, float))
    return M_de, c_de


def extended_passive_acceleration(Jd, Jda, n, M_de, c_de, q_ddot_a, sigma_p: float):
    """Passive-joint acceleration valid in and out of an LPJTS singularity, eq. (42):

    ``q̈_d = −(σ_p Jd⁻¹ J_da + (1 − σ_p) J_d,e⁺ J_da,e) q̈_a − σ_p Jd⁻¹ n − (1 − σ_p)
    J_d,e⁺ n_e`` with the extended loop closure (40): ``J_d,e = [Jd; q̇_dsᵀ M_de]``,
    ``J_da,e = [J_da; 0]``, ``n_e = [n; q̇_dsᵀ c_de]``, ``q̇_ds`` the kernel direction of
    ``Jd``; the extra row is the criterion ``q̇_dsᵀ τ_d = 0`` of Table 1.

    Erratum: the text prints ``−(1 − σ_p)`` inside the first parenthesis; the blend of
    eqs. (30) and (40) (as eq. 38 for Type 2) has ``+``. ``Jd⁻¹`` is not formed when
    ``σ_p = 0``. Units: the pseudo-inverse weighs the rows of ``Jd`` (units of ``ẋ``-like
    closure rows) against the criterion row (units of ``τ_d``); like eq. (36) the result
    is exact only when the system is consistent.
    """
    return blended_extended_solve(Jd, Jda, n, M_de, c_de, q_ddot_a, sigma_p)


def lpjts_wrench(A, B, Jd, Jda, tau_a, tau_d, w_x) -> np.ndarray:
    """``w_p = −τ_d + Jdᵀ J_da⁻ᵀ (τ_a − Bᵀ A⁻ᵀ w_x)`` of eq. (23) (``n_d = n_dof``)."""
    Jda, Jd = _require_square(Jda, Jd)
    A, B = np.asarray(A, float), np.asarray(B, float)
    reduced = np.asarray(tau_a, float) - B.T @ np.linalg.solve(A.T, np.asarray(w_x, float))
    return -np.asarray(tau_d, float) + Jd.T @ np.linalg.solve(Jda.T, reduced)


def projected_lpjts_torque(Jd, Jda, w_p, sigma_s: float) -> np.ndarray:
    """Solve ``J_pᵀ τ = w_p`` (eq. 23, ``J_p = J_da⁻¹ Jd``) with the wrench projection of
    eqs. (49)-(52) transposed to ``Jd``.

    With ``Jd = U Σ Vᵀ``: ``J_pᵀ τ = w_p`` reads ``Σ Uᵀ μ = Vᵀ w_p`` for ``μ = J_da⁻ᵀ τ``.
    The last component of ``Vᵀ w_p`` (along ``q̇_ds``; near the singularity it tends to
    ``−q̇_dsᵀ τ_d``, the criterion of Table 1) is multiplied by ``σ_s``; where ``σ_s = 0`` the
    corresponding component of ``Uᵀ μ`` is set to zero instead of dividing by the vanishing
    singular value (continuous limit, as :func:`projected_type2_torque`). Then
    ``τ = J_daᵀ μ``. At the singularity the result differs from the minimum-norm solution
    (24) by an element of ``ker J_pᵀ = span(J_daᵀ u_n)``: an overconstraint torque that the
    passive chain absorbs. Requires ``n_d = n_dof``.
    """
    Jda, Jd = _require_square(Jda, Jd)
    U, singular_values, Vt = np.linalg.svd(Jd)
    w_s = Vt @ np.asarray(w_p, float)
    w_s[-1] *= sigma_s
    coefficients = np.zeros_like(w_s)
    nonzero = w_s != 0.0
    coefficients[nonzero] = w_s[nonzero] / singular_values[nonzero]
    return Jda.T @ (U @ coefficients)


def minimum_norm_lpjts_torque(Jd, Jda, w_p) -> np.ndarray:
    """Eq. (24): ``τ = (J_pᵀ)⁺ w_p``, ``J_p = J_da⁻¹ Jd`` (reference; ``n_d = n_dof``)."""
    Jda, Jd = _require_square(Jda, Jd)
    J_p = np.linalg.solve(Jda, Jd)
    return np.linalg.pinv(J_p.T) @ np.asarray(w_p, float)


def classical_passive_computed_torque(terms: ParallelRobotTerms, u) -> dict:
    """Classical inverse dynamics in joint space for commanded ``q̈_a = u``: ``ẍ`` from
    eq. (29), ``q̈_d`` from eq. (30), Lagrangian terms (9)-(11), torque from eq. (12)
    (``A⁻¹`` and ``Jd⁻¹`` everywhere; singular at Type 2 and LPJTS). Returns ``torque``,
    ``platform_acceleration``, ``passive_acceleration``."""
    A, B, u = terms.A, terms.B, np.asarray(u, float)
    x_ddot = -np.linalg.solve(A, B @ u + terms.b)
    q_ddot_d = None
    if terms.n_d:
        Jda = passive_active_jacobian(A, B, terms.Jx, terms.Ja)
        n = passive_acceleration_bias(A, terms.b, terms.Jx, terms.d)
        q_ddot_d = -np.linalg.solve(terms.Jd, Jda @ u + n)
    tau_a, tau_d, w_x = terms.lagrangian_terms(x_ddot, u, q_ddot_d)
    torque = classical_inverse_dynamics(A, B, tau_a, w_x, Jx=terms.Jx, Ja=terms.Ja,
                                        Jd=terms.Jd, tau_d=tau_d)
    return dict(torque=torque, platform_acceleration=x_ddot, passive_acceleration=q_ddot_d)


def lpjts_computed_torque(terms: ParallelRobotTerms, u, *, epsilon_p: float,
                          epsilon_s: float) -> dict:
    """The LPJTS-robust computed torque for commanded ``q̈_a = u`` (eqs. 29, 42, 9-11, 23,
    projection as eqs. 49-52 with ``σ_s`` on ``1/κ(Jd)``); together they are eqs. (46)-(48)
    evaluated at ``u``. Assumes ``A`` regular (no Type 2 singularity on the motion).

    ``σ_p = σ(1/κ(Jd), ε_p)``, ``σ_s = σ(1/κ(Jd), ε_s)`` (the transition of eqs. 39/52;
    ``1/κ(Jd)`` is unit dependent, see :class:`LPJTSMeasures`). Returns a dict with
    ``torque``, ``sigma_p``, ``sigma_s``, ``inverse_condition``, ``platform_acceleration``,
    ``passive_acceleration``, ``wrench`` (``w_p``), ``measures``. With ``σ_p = σ_s = 1``
    it equals :func:`classical_passive_computed_torque`.
    """
    A, B, u = terms.A, terms.B, np.asarray(u, float)
    Jda = passive_active_jacobian(A, B, terms.Jx, terms.Ja)
    _require_square(Jda, terms.Jd)
    n = passive_acceleration_bias(A, terms.b, terms.Jx, terms.d)
    measures = lpjts_measures(terms.Jd, Jda)
    sigma_p = proximity_blend(measures.inverse_condition, check_threshold("epsilon_p", epsilon_p))
    sigma_s = proximity_blend(measures.inverse_condition, check_threshold("epsilon_s", epsilon_s))
    x_ddot = -np.linalg.solve(A, B @ u + terms.b)
    M_de, c_de = criterion_row_terms(terms.mass_d, terms.bias_d, Jda, terms.Jd, n)
    q_ddot_d = extended_passive_acceleration(terms.Jd, Jda, n, M_de, c_de, u, sigma_p)
    tau_a, tau_d, w_x = terms.lagrangian_terms(x_ddot, u, q_ddot_d)
    w_p = lpjts_wrench(A, B, terms.Jd, Jda, tau_a, tau_d, w_x)
    return dict(torque=projected_lpjts_torque(terms.Jd, Jda, w_p, sigma_s), sigma_p=sigma_p,
                sigma_s=sigma_s, inverse_condition=measures.inverse_condition,
                platform_acceleration=x_ddot, passive_acceleration=q_ddot_d, wrench=w_p,
                measures=measures)


def constrained_forward_dynamics(terms: ParallelRobotTerms, torque) -> dict:
    """Forward dynamics in the multiplier form: eqs. (6)-(8) with the Lagrangian terms
    (9)-(11) and the closures (26)-(27), solved as one linear system in
    ``(ẍ, q̈_a, q̈_d, λ_1, λ_2)``:

    ``M_x ẍ − Aᵀ λ_1 + Jxᵀ λ_2 = −c_x``; ``M_a [q̈_a; q̈_d] − Bᵀ λ_1 − Jaᵀ λ_2 = τ − c_a``;
    ``M_d [q̈_a; q̈_d] − Jdᵀ λ_2 = −c_d``; ``A ẍ + B q̈_a = −b``;
    ``Jx ẍ − Ja q̈_a − Jd q̈_d = −d``.

    Regular wherever the constraint Jacobian ``[[A, B, 0], [Jx, −Ja, −Jd]]`` has full row
    rank and the mass matrices are positive definite — in particular *at* an LPJTS
    singularity of a fold type (``B`` regular). Returns a dict with ``platform_acceleration``,
    ``active_acceleration``, ``passive_acceleration``, ``lambda_1``, ``lambda_2``.
    """
    n, n_d = terms.n_dof, terms.n_d
    size = 3 * n + 2 * n_d
    K = np.zeros((size, size))
    rhs = np.zeros(size)
    ix, ia, idd = slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + n_d)
    il1, il2 = slice(2 * n + n_d, 3 * n + n_d), slice(3 * n + n_d, size)
    joints = slice(n, 2 * n + n_d)
    K[ix, ix], K[ix, il1] = terms.mass_x, -terms.A.T
    rhs[ix] = -terms.bias_x
    K[ia, joints], K[ia, il1] = terms.mass_a, -terms.B.T
    rhs[ia] = np.asarray(torque, float) - terms.bias_a
    K[il1, ix], K[il1, ia] = terms.A, terms.B
    rhs[il1] = -terms.b
    if n_d:
        K[ix, il2], K[ia, il2] = terms.Jx.T, -terms.Ja.T
        K[idd, joints], K[idd, il2] = terms.mass_d, -terms.Jd.T
        rhs[idd] = -terms.bias_d
        K[il2, ix], K[il2, ia], K[il2, idd] = terms.Jx, -terms.Ja, -terms.Jd
        rhs[il2] = -terms.d
    z = np.linalg.solve(K, rhs)
    return dict(platform_acceleration=z[ix], active_acceleration=z[ia],
                passive_acceleration=z[idd], lambda_1=z[il1], lambda_2=z[il2])
