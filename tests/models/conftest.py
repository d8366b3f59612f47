"""Shared oracles for the models/ tests: finite-difference stencils, independent loop
closure, workspace samplers. Exposed as fixtures (the tests folders have no __init__.py)."""

import numpy as np
import pytest

from models.mechanisms.five_bar import FiveBar

WORKING_MODES = [(1, -1), (1, 1), (-1, 1), (-1, -1)]


def central_derivative(f, t, order: int = 1, step: float = 1e-4):
    """Fourth-order central finite difference of ``f`` (scalar or array valued) at ``t``."""
    fp2, fp1 = np.asarray(f(t + 2 * step)), np.asarray(f(t + step))
    fm1, fm2 = np.asarray(f(t - step)), np.asarray(f(t - 2 * step))
    if order == 1:
        return (-fp2 + 8.0 * fp1 - 8.0 * fm1 + fm2) / (12.0 * step)
    if order == 2:
        f0 = np.asarray(f(t))
        return (-fp2 + 16.0 * fp1 - 30.0 * f0 + 16.0 * fm1 - fm2) / (12.0 * step**2)
    raise ValueError(order)


def fd_jacobian(f, x, step: float = 1e-6):
    """Jacobian of ``f`` at ``x`` by fourth-order central differences, columns per input."""
    x = np.asarray(x, float)
    columns = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = 1.0
        columns.append(central_derivative(lambda s, e=e: f(x + s * e), 0.0, 1, step))
    return np.column_stack(columns)


def loop_closure(robot: FiveBar, x, q):
    """Independent ``h_i = ½(|x − E_i|² − l2_i²)`` from the definitions of DESIGN.md §3."""
    h = []
    for arm in (0, 1):
        base = np.asarray(robot.base_joints[arm])
        elbow = base + robot.proximal_lengths[arm] * np.array([np.cos(q[arm]), np.sin(q[arm])])
        r = np.asarray(x, float) - elbow
        h.append(0.5 * (r @ r - robot.distal_lengths[arm] ** 2))
    return np.array(h)


def sample_workspace(robot: FiveBar, count: int, seed: int, *, min_type1: float = 0.2,
                     min_inverse_condition: float = 0.0, max_inverse_condition: float = 1.0):
    """Random reachable points above the base line, clear of Type 1, with ``1/κ(A)`` in
    the requested range."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(2000 * count):
        x = np.array([rng.uniform(-0.17, 0.17), rng.uniform(0.01, 0.18)])
        if not robot.is_reachable(x):
            continue
        q = robot.inverse_geometry(x)
        if robot.type1_proximity(x, q) < min_type1:
            continue
        inverse_condition = robot.type2_measures(x, q).inverse_condition
        if not min_inverse_condition <= inverse_condition <= max_inverse_condition:
            continue
        points.append(x)
        if len(points) == count:
            return points
    raise AssertionError(f"could only sample {len(points)} of {count} configurations")


@pytest.fixture(params=WORKING_MODES, ids=lambda w: f"w={w[0]:+d},{w[1]:+d}")
def any_mode_robot(request) -> FiveBar:
    return FiveBar(working_mode=request.param)


@pytest.fixture
def robot() -> FiveBar:
    return FiveBar.paper_prototype()


@pytest.fixture
def oracles():
    """The helpers above as one namespace."""

    class Oracles:
        derivative = staticmethod(central_derivative)
        jacobian = staticmethod(fd_jacobian)
        loop_closure = staticmethod(loop_closure)
        sample = staticmethod(sample_workspace)

    return Oracles
