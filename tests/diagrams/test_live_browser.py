"""The live Meshcat page, checked as a person would: headless Chromium (the ``browser``
fixture of ``conftest.py``) connected to the Meshcat server of a closed loop built with
``visualization.meshcat``, while the simulation advances.

For each plant and mechanism: the page's scene has the SDF's links (and the slotted
five-bar's guide), the Type 2 locus and the planned path; each time the simulator has
advanced, the end-effector drawn in the page is where the plant says it is, and in a
screenshot the end-effector's red is at the pixel where the framed top view
(:func:`diagrams.visualization.scene_view`) puts the plant's end-effector, with the links'
colours in the picture. No console error."""

import time

import matplotlib.image
import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from diagrams.closed_loop import configure_simulator
from diagrams.five_bar_diagram import build_five_bar_diagram
from diagrams.mechanisms import load_scenario_file
from diagrams.slotted_five_bar_diagram import build_slotted_five_bar_diagram
from diagrams.visualization import closed_loop_paths, scene_view
from models.config.scenario import SCENARIO_DIRECTORY

WIDTH, HEIGHT = 1024, 768  # the conftest browser's viewport
BUILDERS = {"five_bar": build_five_bar_diagram,
            "slotted_five_bar": build_slotted_five_bar_diagram}
# case: (shipped scenario, meshes under /five_bar, link bodies expected)
CASES = {
    "five_bar_analytic": ("paper.yaml", 12, False),
    "five_bar_multibody": ("paper_multibody.yaml", 12, False),
    "slotted_five_bar": ("lpjts_arch.yaml", 14, True),  # + the guide's bar and pivot disc
}
SCENE = """(() => {
  if (typeof viewer === 'undefined') return null;
  const root = viewer.scene_tree.find(['five_bar']);
  let meshes = 0, lines = 0;
  root.object.traverse(o => { if (o.isMesh) meshes++; if (o.isLine) lines++; });
  return {meshes: meshes, lines: lines, names: Object.keys(root.children)};
})()"""
END_EFFECTOR = """new Promise(resolve => requestAnimationFrame(() => requestAnimationFrame(() => {
  const p = viewer.scene_tree.find(['five_bar', 'end_effector']).object.position;
  resolve([p.x, p.y]);
})))"""


def _red(r, g, b):
    return (r > 0.5) & (g < 0.25) & (b < 0.25)


def _blue(r, g, b):
    return (b > 0.45) & (b - r > 0.3) & (b - g > 0.15)


def _orange(r, g, b):
    return (r > 0.6) & (g > 0.3) & (g < 0.75) & (b < 0.3)


def _poll(browser, expression, done, *, timeout=30.0, await_promise=False):
    deadline, value = time.monotonic() + timeout, None
    while time.monotonic() < deadline:
        value = browser.evaluate(expression, await_promise=await_promise)
        if value is not None and done(value):
            return value
        time.sleep(0.1)
    raise AssertionError(f"the live page did not get there in {timeout} s: {value}")


def _pixel(point, center, half_x, half_y):
    """Screen pixel (column, row) of a plane point in the framed orthographic top view."""
    column = (point[0] - center[0] + half_x) / (2.0 * half_x) * WIDTH
    row = (center[1] + half_y - point[1]) / (2.0 * half_y) * HEIGHT
    return int(round(column)), int(round(row))


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_live_page_draws_the_robot_where_the_plant_is(case, browser, tmp_path):
    file_name, meshes, slotted = CASES[case]
    scenario = load_scenario_file(SCENARIO_DIRECTORY / file_name)
    scenario.visualization.meshcat = True
    setup = scenario.validate()
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    closed_loop = BUILDERS[setup.mechanism](setup, meshcat=meshcat)
    assert closed_loop.meshcat is meshcat
    plant = closed_loop.plant
    visualizer = closed_loop.subsystem("meshcat_visualizer")
    simulator = configure_simulator(closed_loop)
    simulator.Initialize()

    browser.navigate(meshcat.web_url())
    scene = _poll(browser, SCENE, lambda s: s["meshes"] >= meshes and s["lines"] >= 3)
    assert scene["meshes"] == meshes, scene
    for name in ("base", "proximal_1", "proximal_2", "distal_1", "distal_2", "end_effector",
                 "type2_locus", "workspace_boundary", "planned_path"):
        assert name in scene["names"], scene
    assert ("slot_guide" in scene["names"]) is slotted, scene

    center, half_x, half_y = scene_view(setup.robot, paths=closed_loop_paths(setup))
    previous = None
    for t in (0.2, 0.45):
        simulator.AdvanceTo(t)  # the simulation stands here while the page is checked
        root_context = simulator.get_context()
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(root_context))
        x = plant.GetOutputPort("end_effector_state").Eval(
            plant.GetMyContextFromRoot(root_context))[:2].copy()
        shown = _poll(browser, END_EFFECTOR, lambda p, x=x: np.allclose(p, x, atol=1e-6),
                      await_promise=True)
        np.testing.assert_allclose(shown, x, atol=1e-6, err_msg=f"{case} at t = {t} s")
        if previous is not None:
            assert np.linalg.norm(x - previous) > 5e-3, "the robot did not move"
        previous = x

        browser.collect_events(0.3)
        image = browser.screenshot()[..., :3]
        matplotlib.image.imsave(tmp_path / f"{case}_{t}.png", image)
        assert image.shape[:2] == (HEIGHT, WIDTH)
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        column, row = _pixel(x, center, half_x, half_y)
        window = (slice(max(row - 5, 0), row + 6), slice(max(column - 5, 0), column + 6))
        red_here = int(np.count_nonzero(_red(r[window], g[window], b[window])))
        assert red_here > 60, (f"{case}, t = {t} s: the end-effector is not drawn at pixel "
                               f"{(column, row)} ({red_here} red pixels of 121)")
        for name, is_color in (("proximal", _blue), ("distal", _orange)):
            pixels = int(np.count_nonzero(is_color(r, g, b)))
            assert pixels > 500, f"{case}: the {name} links cover only {pixels} pixels"
    assert browser.errors() == []
