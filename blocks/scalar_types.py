"""The scalar types the blocks are defined for: float and AutoDiffXd, not Expression.

Every TemplateSystem block declares ``T_list=SCALAR_TYPES``, so Drake itself refuses
``ToSymbolic()`` (``RuntimeError: ... does not support scalar conversion to type
<class 'pydrake.symbolic.Expression'>``) instead of converting and then failing on the
first evaluation: the models' closed forms branch on values (:func:`models.scalar.value_of`,
the σ blend, the assembly-mode choice, caches keyed by parameter values), which a
symbolic ``Expression`` does not have. AutoDiffXd keeps its values, so ``Linearize`` works.
"""

from pydrake.autodiffutils import AutoDiffXd

SCALAR_TYPES = (float, AutoDiffXd)
