"""The installed package as a user's script sees it: generic top-level names, and imports
free of side effects on matplotlib.

Each case runs a script in a fresh interpreter from a user's folder. ``install`` says how
our packages are found: ``editable`` is this checkout's install (setuptools' editable
finder, consulted after ``sys.path``); ``regular`` simulates a non-editable install by
removing that finder and putting the checkout on ``sys.path`` after the script's folder,
where ``site-packages`` would be."""

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SIMULATE_REGULAR_INSTALL = f"""
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path.insert(1, {str(ROOT)!r})
"""
IMPOSTOR = "does not belong to the toolkit"

# (user folder: {path: text}, install, script's import, expected: "ok" or an error regex)
CASES = {
    "no_clash_editable": ({}, "editable", "import diagrams.run", "ok"),
    "no_clash_regular": ({}, "regular", "import diagrams.run", "ok"),
    "own_models_package_editable": ({"models/__init__.py": f"X = '{IMPOSTOR}'"}, "editable",
                                    "import blocks.five_bar_plant",
                                    r"ImportError: the top-level package 'models' is .*user"
                                    r"/models, not this toolkit's"),
    "own_models_package_regular": ({"models/__init__.py": f"X = '{IMPOSTOR}'"}, "regular",
                                   "import diagrams.run",
                                   r"ImportError: the top-level package 'models' is .*user"
                                   r"/models, not this toolkit's"),
    # A folder without __init__.py is a namespace portion: a regular package later on
    # sys.path wins over it, the editable finder (after sys.path) does not.
    "own_models_folder_regular": ({"models/helper.py": "Y = 2"}, "regular",
                                  "import diagrams.run", "ok"),
    "own_models_folder_editable": ({"models/helper.py": "Y = 2"}, "editable",
                                   "import blocks.five_bar_plant",
                                   r"ImportError: the top-level package 'models' is "),
    "own_blocks_package": ({"blocks/__init__.py": ""}, "regular", "import diagrams.run",
                           r"ImportError: the top-level package 'blocks' is .*user/blocks"),
    # Python itself reports a hidden ``diagrams`` (no code of ours runs).
    "own_diagrams_package": ({"diagrams/__init__.py": ""}, "regular", "import diagrams.run",
                             r"ModuleNotFoundError: No module named 'diagrams.run'"),
}


def _run_script(tmp_path, files, install, body) -> subprocess.CompletedProcess:
    user = tmp_path / "user"
    user.mkdir()
    for name, text in files.items():
        (user / name).parent.mkdir(parents=True, exist_ok=True)
        (user / name).write_text(text)
    prelude = SIMULATE_REGULAR_INSTALL if install == "regular" else ""
    (user / "script.py").write_text(prelude + textwrap.dedent(body))
    return subprocess.run([sys.executable, "script.py"], cwd=user, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_users_folder_with_a_package_of_the_same_name(case, tmp_path):
    files, install, statement, expected = CASES[case]
    result = _run_script(tmp_path, files, install, f"""
        {statement}
        import models
        assert "{IMPOSTOR}" not in str(getattr(models, "X", ""))
        print("imported", models.__path__[0])
        """)
    if expected == "ok":
        assert result.returncode == 0, result.stderr
        assert f"imported {ROOT / 'models'}" in result.stdout
    else:
        assert result.returncode != 0
        assert re.search(expected, result.stderr), result.stderr


@pytest.mark.slow
def test_importing_every_module_leaves_the_matplotlib_backend_alone(tmp_path):
    """No module calls ``matplotlib.use`` (or otherwise switches the backend): a notebook's
    inline backend survives ``import diagrams.figures``."""
    result = _run_script(tmp_path, {}, "editable", """
        import importlib, os, pkgutil
        import matplotlib
        before = matplotlib.get_backend()
        for package in ("models", "blocks", "diagrams"):
            module = importlib.import_module(package)
            for info in pkgutil.walk_packages(module.__path__, package + "."):
                importlib.import_module(info.name)
        import matplotlib.pyplot
        print("backend", before, matplotlib.get_backend())
        """)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["backend", "svg", "svg"]


@pytest.fixture(autouse=True)
def _svg_backend(monkeypatch):
    # A backend nobody would choose by default: switching away from it is visible.
    monkeypatch.setenv("MPLBACKEND", "svg")
