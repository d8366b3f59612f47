"""The README's code is part of the product: its snippet runs and does what it says."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_exactly_the_two_setup_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text


@pytest.mark.slow
def test_readme_composition_snippet_crosses_the_singularity_and_draws_it(capsys, monkeypatch):
    import pydrake.geometry
    from pydrake.geometry import Meshcat, MeshcatParams

    # The snippet's Meshcat() listens on all interfaces; the test's on localhost only.
    monkeypatch.setattr(pydrake.geometry, "Meshcat",
                        lambda: Meshcat(MeshcatParams(host="localhost", port=0)))
    blocks = _python_blocks()
    assert len(blocks) == 1
    namespace = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    modes = namespace["modes"]
    # The robot left mode +1, crossed twice, and came back: the snippet really crossed.
    assert modes[0] == 1 and modes[-1] == 1 and (modes == -1).any()
    assert abs(namespace["torques"]).max() < 3.0
    assert "assembly mode +1 → +1" in capsys.readouterr().out
    # The live view has the robot's links and the Type 2 locus.
    meshcat = namespace["meshcat"]
    for path in ("base", "proximal_1", "distal_2", "end_effector", "type2_locus/0"):
        assert meshcat.HasPath(f"/five_bar/{path}"), path


def test_readme_scenario_example_is_a_valid_scenario():
    from models.config.scenario import load_scenario

    text = README.read_text()
    example = re.findall(r"```yaml\n(.*?)```", text, flags=re.S)[0]
    trajectory = load_scenario(data=example).validate().trajectory
    assert len(trajectory.crossing_times) == 1
