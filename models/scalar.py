"""Scalar-generic elementary functions and closed-form 2×2 algebra.

Every function here accepts Python/NumPy floats and ``pydrake.autodiffutils.AutoDiffXd``
(and returns the same kind), so the plant and the controller can be converted by
Drake's ``Linearize``. Floats take the ``math`` route (about 50 ns a call, twenty
times faster than ``np.sqrt`` on a scalar); AutoDiffXd takes its own methods.
``np.linalg`` is never used: its routines refuse object arrays of AutoDiffXd.

Not symbolic: :func:`value_of` (and every branch on a value) needs a number, which a
``pydrake.symbolic.Expression`` does not have; the blocks are therefore defined for float
and AutoDiffXd only (:mod:`blocks.scalar_types`) and Drake refuses their ``ToSymbolic()``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from models.compiled import float_kernel

_FLOAT_TYPES = (float, int)
_isfinite = math.isfinite
_ndarray = np.ndarray

# Every function tests ``type(v) is float`` first: Python floats are what the per-tick
# callers pass (see :func:`unpack2`), and that test is twice as fast as ``isinstance``.


def is_float(value) -> bool:
    """True for plain numbers (the fast path), False for AutoDiffXd and friends."""
    return type(value) is float or isinstance(value, _FLOAT_TYPES)


def value_of(value) -> float:
    """The float value of a scalar (AutoDiffXd → its value), for branching and messages."""
    if type(value) is float:
        return value
    return float(value) if isinstance(value, _FLOAT_TYPES) else value.value()


def unpack2(vector):
    """``(v[0], v[1])`` of a 2-vector, NumPy float arrays turned into Python floats.

    Arithmetic on ``numpy.float64`` scalars costs two to three times that on Python floats;
    the per-tick functions unpack their vector arguments once with this. Object arrays
    (AutoDiffXd) and sequences keep their element types.
    """
    if type(vector) is _ndarray and vector.ndim == 1:
        values = vector.tolist()
        return values[0], values[1]
    return vector[0], vector[1]


def checked2(vector, name: str):
    """:func:`unpack2` for a public entry point: ``vector`` must have exactly two entries,
    each finite (AutoDiffXd entries by their value); raises ``ValueError`` naming ``name``
    and the values otherwise, so that no NaN reaches the result."""
    if type(vector) is list and len(vector) == 2:  # the per-step path: two Python floats
        first, second = vector
        if type(first) is float and type(second) is float and _isfinite(first) \
                and _isfinite(second):
            return first, second
    try:
        count = len(vector)
    except TypeError:
        raise ValueError(f"{name} must have 2 entries, got {vector!r}") from None
    if count != 2:
        raise ValueError(f"{name} must have 2 entries, got {count}: {list(vector)}")
    first, second = unpack2(vector)
    if not (_isfinite(value_of(first)) and _isfinite(value_of(second))):
        raise ValueError(f"{name} = [{value_of(first)}, {value_of(second)}] must be finite")
    return first, second


def sqrt(value):
    if type(value) is float:
        return math.sqrt(value)
    return math.sqrt(value) if isinstance(value, _FLOAT_TYPES) else value.sqrt()


def sin(value):
    if type(value) is float:
        return math.sin(value)
    return math.sin(value) if isinstance(value, _FLOAT_TYPES) else value.sin()


def cos(value):
    if type(value) is float:
        return math.cos(value)
    return math.cos(value) if isinstance(value, _FLOAT_TYPES) else value.cos()


def tanh(value):
    if type(value) is float:
        return math.tanh(value)
    return math.tanh(value) if isinstance(value, _FLOAT_TYPES) else value.tanh()


def acos(value):
    if type(value) is float:
        return math.acos(value)
    return math.acos(value) if isinstance(value, _FLOAT_TYPES) else value.acos()


def atan2(y, x):
    if (type(y) is float or isinstance(y, _FLOAT_TYPES)) and (
            type(x) is float or isinstance(x, _FLOAT_TYPES)):
        return math.atan2(y, x)
    if is_float(y):  # AutoDiffXd only defines atan2 as a method of the first argument.
        y = x * 0.0 + y
    return y.atan2(x)


def sign(value) -> float:
    """Sign as a float constant (derivative zero), 0 at 0."""
    v = value_of(value)
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def clamp(value, low: float, high: float):
    v = value_of(value)
    if v < low:
        return low + 0.0 * value
    if v > high:
        return high + 0.0 * value
    return value


def symmetric_2x2_eigen(p, r, t):
    """Eigen-decomposition of the symmetric matrix [[p, r], [r, t]].

    Returns ``(lambda_max, lambda_min, (c, s))`` with ``(c, s)`` the unit eigenvector of
    ``lambda_max``; the eigenvector of ``lambda_min`` is ``(-s, c)``. The angle form
    ``½ atan2(2r, p − t)`` is continuous wherever the eigenvalues are distinct.
    """
    mean = 0.5 * (p + t)
    if type(p) is float and type(r) is float and type(t) is float:  # fast path
        half_gap = math.sqrt(0.25 * (p - t) * (p - t) + r * r)
        angle = 0.5 * math.atan2(2.0 * r, p - t)
        return mean + half_gap, mean - half_gap, (math.cos(angle), math.sin(angle))
    half_gap = sqrt(0.25 * (p - t) * (p - t) + r * r)
    angle = 0.5 * atan2(2.0 * r, p - t)
    return mean + half_gap, mean - half_gap, (cos(angle), sin(angle))


def singular_values_2x2(a11, a12, a21, a22):
    """Singular values ``(s_max, s_min)`` of a 2×2 matrix from its determinant and
    Frobenius norm: ``s_max ± s_min = sqrt(‖A‖_F² ± 2|det A|)``."""
    frob2 = a11 * a11 + a12 * a12 + a21 * a21 + a22 * a22
    det = a11 * a22 - a12 * a21
    two_abs_det = 2.0 * det if value_of(det) >= 0.0 else -2.0 * det
    plus = sqrt(frob2 + two_abs_det)
    minus_sq = frob2 - two_abs_det
    minus = sqrt(minus_sq) if value_of(minus_sq) > 0.0 else 0.0 * minus_sq
    return 0.5 * (plus + minus), 0.5 * (plus - minus)


class Svd2x2(NamedTuple):
    """Closed-form SVD ``A = U Σ Vᵀ`` of a 2×2 matrix (:func:`svd_2x2`).

    ``e1_sq = e1²``; ``e1 ≥ e2 ≥ 0`` the singular values; ``(c, s)`` the right singular
    vector ``v1`` of ``e1`` (``v2 = (−s, c)``, the kernel direction on a rank drop);
    ``det`` = ``det A``.
    """

    e1_sq: object
    e1: object
    e2: object
    c: object
    s: object
    det: object


def svd_2x2_kernel(a11, a12, a21, a22):
    """Kernel (:mod:`models.compiled`) of :func:`svd_2x2`: ``(e1², e1, e2, c, s, det A)``."""
    det = a11 * a22 - a12 * a21
    # Eigen-decomposition of AᵀA = [[p, r], [r, t]] (symmetric_2x2_eigen's operations).
    p, r, t = a11 * a11 + a21 * a21, a11 * a12 + a21 * a22, a12 * a12 + a22 * a22
    half_gap = sqrt(0.25 * (p - t) * (p - t) + r * r)
    angle = 0.5 * atan2(2.0 * r, p - t)
    e1_sq = 0.5 * (p + t) + half_gap
    e1 = sqrt(e1_sq)
    return e1_sq, e1, (det if det >= 0.0 else -det) / e1, cos(angle), sin(angle), det


_svd_2x2_on_floats = float_kernel(svd_2x2_kernel)


def svd_2x2(a11, a12, a21, a22) -> Svd2x2:
    """SVD of ``[[a11, a12], [a21, a22]]`` from the eigen-decomposition of ``AᵀA``.

    ``e1 = sqrt(λ_max(AᵀA))`` and ``e2 = |det A|/e1`` (accurate near a rank drop, where
    ``sqrt(λ_min)`` would lose half the digits); ``v1`` is the eigenvector of
    ``λ_max`` (:func:`symmetric_2x2_eigen`, continuous where the singular values differ).
    Scalar-generic (float, AutoDiffXd); one kernel, :func:`svd_2x2_kernel`.
    """
    if type(a11) is float and type(a12) is float and type(a21) is float and type(a22) is float:
        return _new_tuple(Svd2x2, _svd_2x2_on_floats(a11, a12, a21, a22))
    return _new_tuple(Svd2x2, svd_2x2_kernel(a11, a12, a21, a22))


_new_tuple = tuple.__new__
