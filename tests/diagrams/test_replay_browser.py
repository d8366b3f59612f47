"""The Meshcat replay page, checked as a person would: opened in headless Chromium (the
``browser`` fixture of ``conftest.py``)."""

import re
import time

import matplotlib.image
import numpy as np
import pytest

from diagrams.replay import write_replay_html
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory

PAPER = FiveBar.paper_prototype()
FRAMES_PER_SECOND = 60.0
WIDTH, HEIGHT = 1024, 768
# Colours of diagrams/replay.py as they come out of the renderer's shading (loose bounds).
ROBOT_COLORS = {
    "proximal (blue)": lambda r, g, b: (b > 0.45) & (b - r > 0.3) & (b - g > 0.15),
    "distal (orange)": lambda r, g, b: (r > 0.6) & (g > 0.3) & (g < 0.75) & (b < 0.3),
    "end-effector (red)": lambda r, g, b: (r > 0.5) & (g < 0.25) & (b < 0.25),
}
SCENE_COUNTS = """(() => {
  if (typeof viewer === 'undefined') return null;
  let meshes = 0, lines = 0;
  viewer.scene_tree.find(['five_bar']).object.traverse(o => {
    if (o.isMesh) meshes++;
    if (o.isLine) lines++;
  });
  return {meshes: meshes, lines: lines, duration: viewer.animator.duration || 0};
})()"""
SEEK_AND_READ = """new Promise(resolve => {
  viewer.animator.pause();
  viewer.animator.seek(%r);
  requestAnimationFrame(() => requestAnimationFrame(() => {
    const p = viewer.scene_tree.find(['five_bar', 'end_effector']).object.position;
    resolve([p.x, p.y]);
  }));
})"""


def _paper_log():
    """A synthetic log: the planned paper trajectory (Table 2, crossing S twice) sampled at
    1 kHz, with the planned joint angles."""
    trajectory = paper_trajectory(PAPER)
    times = np.arange(0.0, trajectory.duration + 1e-9, 1e-3)
    sample = trajectory.sample(times)
    return trajectory, times, sample


@pytest.fixture(scope="module")
def paper_replay(tmp_path_factory):
    trajectory, times, sample = _paper_log()
    path = write_replay_html(robot=PAPER, times=times, end_effector_positions=sample["x"],
                             desired_positions=sample["x"], joint_positions=sample["q"],
                             path=tmp_path_factory.mktemp("replay") / "replay.html",
                             frames_per_second=FRAMES_PER_SECOND)
    return trajectory, times, sample, path


# ----------------------------------------------------------------- without a browser
def test_replay_page_is_self_contained(paper_replay):
    *_, path = paper_replay
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500]
    references = re.findall(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)\s*=\s*"
                            r"[\"']([^\"']*)", html, flags=re.IGNORECASE)
    assert all(url.startswith("data:") for url in references), references
    assert 0.2e6 < len(html) < 20e6


@pytest.mark.parametrize("keyword, value, message", [
    ("times", [0.0, 0.1, 0.1], "strictly increasing"),
    ("end_effector_positions", np.zeros((3, 3)), "N×2"),
    ("end_effector_positions", [[0.0, 0.15], [0.0, 0.15]], "rows"),
    ("end_effector_positions", [[0.0, 0.15], [0.0, 0.5], [0.0, 0.15]], "out of reach"),
    ("desired_positions", [[0.0, np.nan]] * 3, "finite"),
])
def test_replay_refuses_bad_logs_with_a_clear_message(tmp_path, keyword, value, message):
    arguments = {"times": [0.0, 0.1, 0.2],
                 "end_effector_positions": [[0.0, 0.15], [0.01, 0.14], [0.02, 0.13]]}
    arguments[keyword] = value
    with pytest.raises(ValueError, match=message):
        write_replay_html(robot=PAPER, path=tmp_path / "replay.html", **arguments)


# ----------------------------------------------------------------- in the browser
@pytest.mark.slow
def test_error_detection_sees_console_errors_and_uncaught_exceptions(browser, tmp_path):
    """Positive control for the check below: a page that fails is reported."""
    page = tmp_path / "failing.html"
    page.write_text("<html><body><script>console.error('control error');"
                    "throw new Error('control exception');</script></body></html>")
    browser.navigate(page.as_uri())
    browser.collect_events(1.0)
    errors = browser.errors()
    assert any("control error" in e for e in errors), errors
    assert any("control exception" in e for e in errors), errors


def _wait_for_scene(browser, timeout: float = 30.0) -> dict:
    deadline, previous, counts = time.monotonic() + timeout, None, None
    while time.monotonic() < deadline:
        counts = browser.evaluate(SCENE_COUNTS)
        if counts and counts["meshes"] >= 12 and counts["lines"] >= 3 \
                and counts["duration"] > 0 and counts == previous:
            return counts
        previous = counts
        time.sleep(0.2)
    raise AssertionError(f"the Meshcat scene did not load in {timeout} s: {counts}")


@pytest.mark.slow
def test_replay_page_shows_the_robot_and_logs_no_error(browser, paper_replay, tmp_path):
    trajectory, times, sample, path = paper_replay
    browser.navigate(path.as_uri())
    counts = _wait_for_scene(browser)
    # 12 meshes: base bar, 2 base joints, 4 links and their 4 joint discs, end-effector.
    assert counts["meshes"] == 12, counts
    # Lines: workspace boundary arcs, Type 2 locus, desired and logged paths.
    expected_lines = len(PAPER.workspace_boundary()) + len(PAPER.type2_locus()) + 2
    assert counts["lines"] == expected_lines, counts
    assert counts["duration"] == pytest.approx(trajectory.duration, abs=1.5 / FRAMES_PER_SECOND)

    # The animation replays the log: seek frames and read the end-effector's position.
    for frame in (0, 30, 60, 84):
        t = frame / FRAMES_PER_SECOND
        shown = browser.evaluate(SEEK_AND_READ % t, await_promise=True)
        logged = [np.interp(t, times, sample["x"][:, k]) for k in (0, 1)]
        np.testing.assert_allclose(shown, logged, atol=1e-6, err_msg=f"frame {frame}")

    # The screenshot at the first crossing: distal links aligned through S.
    browser.evaluate(SEEK_AND_READ % float(trajectory.crossing_times[0]), await_promise=True)
    browser.collect_events(0.5)
    image = browser.screenshot()[..., :3]
    matplotlib.image.imsave(tmp_path / "replay_screenshot.png", image)
    assert image.shape[:2] == (HEIGHT, WIDTH)
    background = np.all(image > 0.97, axis=-1)
    assert image.std() > 0.05, "the screenshot is (nearly) uniform"
    assert 0.01 < 1.0 - background.mean() < 0.6, "too few or too many non-background pixels"
    red, green, blue = image[..., 0], image[..., 1], image[..., 2]
    for name, is_color in ROBOT_COLORS.items():
        pixels = int(np.count_nonzero(is_color(red, green, blue)))
        assert pixels > 200, f"the {name} parts cover only {pixels} pixels"
    assert browser.errors() == []
    # Offline: nothing but the file itself and inline data was fetched.
    fetched = browser.requested_urls()
    assert fetched and all(url.split(":", 1)[0] in ("file", "data", "blob", "about")
                           for url in fetched), sorted(set(u[:60] for u in fetched))
