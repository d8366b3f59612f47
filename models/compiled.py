"""Per-tick kernels written once, run generic on AutoDiffXd and compiled on floats.

A *kernel* is a module-level function of plain scalar arithmetic (``+ − × ÷``,
comparisons, ``abs``, ``min``, ``max``, tuples) and of the elementary functions of
:mod:`models.scalar` (``sqrt``, ``sin``, ``cos``, ``tanh``, ``acos``, ``atan2``), called by
those names. Run as written it accepts floats and ``AutoDiffXd`` alike (the scalar-generic
route: Drake's ``Linearize``, the tests' derivatives). :func:`float_kernel` makes the float
route of the *same code*: the same function body with :mod:`math`'s functions bound to
those names, compiled to machine code by Numba when it is installed (the optional extra
``fast``), else run by Python. Numba follows IEEE arithmetic in the order the code is
written (no fast-math, no fused multiply-add) and calls the C library's elementary
functions, so the compiled route gives the Python route's floats; the tests check the two
to 1e-12 on random states all the same.

One compiled call costs about 0.5 µs where the Python route of the five-bar's forward
dynamics costs about 6 µs; compiled machine code is cached on disk next to the module
(``__pycache__``), so a process other than the first loads it in milliseconds. Numba's own
``NUMBA_DISABLE_JIT=1`` runs every float kernel in Python (to step through it, or to
profile it).

Kernels return tuples of floats and signal a condition they cannot raise about (Numba
raises only constant messages) by a status value their caller turns into the project's
error message.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import types

import numpy as np

try:  # the optional extra "fast"
    import numba
except ImportError:  # pragma: no cover - exercised where the extra is not installed
    numba = None

#: The float functions bound to the generic names inside a float kernel.
FLOAT_FUNCTIONS = {"sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tanh": math.tanh,
                   "acos": math.acos, "atan2": math.atan2}

#: Whether float kernels are compiled (Numba importable, its JIT not disabled).
COMPILED = numba is not None and not numba.config.DISABLE_JIT


_FLOAT_ONLY = frozenset((float,))


def all_floats(values) -> bool:
    """Whether every entry of ``values`` is a Python float: the inputs the float route of a
    kernel takes (AutoDiffXd, and NumPy scalars, take the generic route)."""
    return _FLOAT_ONLY.issuperset(map(type, values))


def float_constants(values):
    """A kernel's constants as its float route takes them fastest: a read-only float64
    array when :data:`COMPILED` (Numba passes an array in about 0.4 µs less than a tuple
    of floats), else the tuple of floats itself. The generic route takes the tuple."""
    values = tuple(float(v) for v in values)
    if not COMPILED:
        return values
    array = np.array(values)
    array.flags.writeable = False
    return array


#: The float route of every kernel made so far, by the kernel's name: a kernel calls
#: another by name, and its float route calls the other's.
FLOAT_ROUTES: dict = {}
#: ``{name: (module, digest)}``: the digest of a kernel's source and of those it calls.
_DIGESTS: dict = {}


def float_kernel(kernel):
    """The float route of ``kernel`` (module docstring): its code with :data:`FLOAT_FUNCTIONS`
    for the generic elementary functions and the float routes of the kernels made before
    it (:data:`FLOAT_ROUTES`) for their generic names, compiled by Numba (``njit``, cached
    on disk) when :data:`COMPILED`. A kernel may call only kernels made before it.

    Numba keys a cached function by its own source file only, so a kernel calling one
    from another module would keep its compiled code after that one changed. The float
    route's name therefore carries a digest of its source and of the sources of the
    kernels it calls: a change to any of them compiles it afresh."""
    name, module = kernel.__name__, kernel.__module__
    if name in _DIGESTS and _DIGESTS[name][0] != module:
        raise ValueError(f"two kernels named {name!r} ({_DIGESTS[name][0]} and {module}): "
                         "a kernel's name must be unique")
    callees = sorted(n for n in set(kernel.__code__.co_names) if n in FLOAT_ROUTES)
    digest = hashlib.sha1("\n".join([inspect.getsource(kernel)] +
                                     [_DIGESTS[n][1] for n in callees]).encode()).hexdigest()
    _DIGESTS[name] = (module, digest)
    namespace = dict(kernel.__globals__)
    namespace.update(FLOAT_FUNCTIONS)
    namespace.update({n: FLOAT_ROUTES[n] for n in callees})
    on_floats = types.FunctionType(kernel.__code__, namespace, name, kernel.__defaults__,
                                   kernel.__closure__)
    on_floats.__qualname__ = f"{kernel.__qualname__}[float-{digest[:12]}]"
    on_floats.__doc__ = kernel.__doc__
    if numba is not None:
        on_floats = numba.njit(cache=True, error_model="numpy")(on_floats)
    FLOAT_ROUTES[name] = on_floats
    return on_floats
