"""Live visualization without a browser: the scenario key, what the loop gains with it,
that drawing changes nothing of the dynamics, the framing, and the CLI flag
(the page itself: test_live_browser.py)."""

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

import diagrams.visualization as visualization
from diagrams.closed_loop import run_closed_loop
from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.mechanisms import load_scenario_file
from diagrams.run import main
from diagrams.slotted_five_bar_diagram import build_slotted_five_bar_diagram
from diagrams.visualization import ROOT, closed_loop_paths, robot_points, scene_view
from models.config.scenario import SCENARIO_DIRECTORY

BUILDERS = {"five_bar": build_five_bar_diagram,
            "slotted_five_bar": build_slotted_five_bar_diagram}
# scenario → (visual-only plant added?, bodies drawn under /five_bar)
CASES = {
    "paper.yaml": (True, ["base", "proximal_1", "proximal_2", "distal_1", "distal_2",
                          "end_effector"]),
    "paper_multibody.yaml": (False, ["base", "proximal_1", "proximal_2", "distal_1",
                                     "distal_2", "end_effector"]),
    "lpjts_arch.yaml": (True, ["base", "proximal_1", "distal_2", "end_effector",
                               "slot_guide"]),
}


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat(MeshcatParams(host="localhost", port=0))


def _setup(file_name, **simulation):
    scenario = load_scenario_file(SCENARIO_DIRECTORY / file_name)
    for key, value in simulation.items():
        setattr(scenario.simulation, key, value)
    return scenario


@pytest.mark.parametrize("text, expected", [
    ("", False), ("visualization: {meshcat: true}", True),
    ("mechanism: slotted_five_bar\nvisualization: {meshcat: true}", True),
    ("mechanism: slotted_five_bar", False),
])
def test_the_scenario_key(text, expected):
    from diagrams.mechanisms import load_scenario_file as load

    assert load(text=text or "name: x").visualization.meshcat is expected


@pytest.mark.parametrize("text, message", [
    ("visualization: {meshcat: 1}", "visualization.meshcat = 1 must be true or false"),
    ("visualization: {url: x}", "unknown key visualization.url"),
])
def test_the_scenario_key_is_checked(text, message):
    from diagrams.mechanisms import load_scenario_file as load
    from models.config.sections import ScenarioError

    with pytest.raises(ScenarioError, match=message):
        load(text=text)


@pytest.mark.parametrize("file_name", sorted(CASES))
def test_without_the_key_nothing_is_drawn(file_name):
    setup = _setup(file_name).validate()
    closed_loop = BUILDERS[setup.mechanism](setup)
    assert closed_loop.meshcat is None
    assert not closed_loop.diagram.HasSubsystemNamed("meshcat_visualizer")


@pytest.mark.slow
@pytest.mark.parametrize("file_name", sorted(CASES))
def test_with_the_key_the_run_is_drawn_in_meshcat(file_name, meshcat):
    visual_plant, bodies = CASES[file_name]
    scenario = _setup(file_name)
    scenario.visualization.meshcat = True
    setup = scenario.validate()
    closed_loop = BUILDERS[setup.mechanism](setup, meshcat=meshcat)
    assert closed_loop.meshcat is meshcat
    diagram = closed_loop.diagram
    assert diagram.HasSubsystemNamed("meshcat_visualizer")
    # The analytic plants drive the SDF through the block; the multibody plant draws itself.
    assert diagram.HasSubsystemNamed("visual_positions") is visual_plant
    run = run_closed_loop(closed_loop, duration=0.05)
    assert run.failure is None
    for body in bodies:
        assert meshcat.HasPath(f"{ROOT}/{body}"), body
    for curve in ("type2_locus/0", "workspace_boundary/0", "planned_path"):
        assert meshcat.HasPath(f"{ROOT}/{curve}"), curve
    assert meshcat.HasPath(f"{ROOT}/slot_guide") is (setup.mechanism == "slotted_five_bar")


@pytest.mark.slow
def test_drawing_the_multibody_plant_does_not_change_its_motion(meshcat):
    logs = []
    for draw in (False, True):
        scenario = _setup("paper_multibody.yaml")
        scenario.visualization.meshcat = draw
        setup = scenario.validate()
        closed_loop = build_five_bar_diagram(setup, meshcat=meshcat if draw else None)
        logs.append(run_closed_loop(closed_loop, duration=0.1).log)
    for signal in ("end_effector_state", "joint_state", "actuation"):
        np.testing.assert_array_equal(logs[0][signal], logs[1][signal], err_msg=signal)


@pytest.mark.parametrize("file_name", ["paper.yaml", "lpjts_arch.yaml"])
def test_the_view_is_framed_on_the_robot(file_name):
    """The robot (base, elbows and end-effector along the plan) spans most of the view:
    the 9 cm robot fills the picture instead of sitting in a corner of it."""
    setup = _setup(file_name).validate()
    paths = closed_loop_paths(setup)
    center, half_x, half_y = scene_view(setup.robot, paths=paths)
    points = robot_points(setup.robot, paths["planned_path"][0][::20])
    low, high = points.min(axis=0), points.max(axis=0)
    assert np.all(low >= center - [half_x, half_y]) and np.all(high <= center + [half_x, half_y])
    assert max((high - low)[0] / (2 * half_x), (high - low)[1] / (2 * half_y)) > 0.7
    assert half_x / half_y == pytest.approx(4.0 / 3.0)


@pytest.mark.slow
def test_cli_meshcat_flag_sets_the_key_and_prints_the_url(tmp_path, capsys, monkeypatch):
    made = []

    def local_meshcat():
        made.append(Meshcat(MeshcatParams(host="localhost", port=0)))
        return made[-1]

    monkeypatch.setattr(visualization, "Meshcat", local_meshcat)
    path = tmp_path / "short.yaml"
    path.write_text("name: short\nsimulation: {duration: 0.02}\n")
    main(["--scenario", str(path), "--out", str(tmp_path / "out"), "--no-figures",
          "--no-replay", "--meshcat"])
    printed = capsys.readouterr().out
    assert len(made) == 1 and f"Meshcat: {made[0].web_url()}" in printed
    assert made[0].HasPath(f"{ROOT}/end_effector")
    main(["--scenario", str(path), "--out", str(tmp_path / "out"), "--no-figures",
          "--no-replay"])
    assert len(made) == 1 and "Meshcat:" not in capsys.readouterr().out
