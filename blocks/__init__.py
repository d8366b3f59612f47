"""Drake systems (blocks) of the five-bar toolkit, one per file, thin over ``models``.

``models``, ``blocks`` and ``diagrams`` are generic top-level names: a folder with a
package of the same name that comes earlier on ``sys.path`` (a script's own folder always
does) hides ours. Importing this package checks that its siblings are this toolkit's and
raises ``ImportError`` naming the impostor otherwise, instead of mixing modules of both
(README, "Package names").
"""

import importlib.util as _importlib_util
from pathlib import Path as _Path


def _require_sibling(name: str) -> None:
    expected = _Path(__file__).resolve().parent.parent / name
    spec = _importlib_util.find_spec(name)
    found = [_Path(p).resolve() for p in (spec.submodule_search_locations or [])] if spec else []
    if expected not in found:
        where = ", ".join(str(p) for p in found) or (spec.origin if spec else "nowhere")
        raise ImportError(
            f"the top-level package {name!r} is {where}, not this toolkit's {expected}: a "
            f"folder with its own {name!r} package comes first on sys.path (a script's own "
            f"folder always does). Rename that package, or run from another folder "
            f"(README, 'Package names').")


for _name in ("models",):
    _require_sibling(_name)
