"""Replay a logged five-bar motion as a self-contained Meshcat page (works offline).

:func:`write_replay_html` draws the robot from a log of end-effector positions, so it
serves both plants (the analytic one and the MultibodyPlant adapter log the same
``end_effector_state``): at every frame the joint angles come from
:meth:`FiveBar.inverse_geometry` (or from logged joint angles when given), the elbows from
:meth:`FiveBar.elbows`, and the distal links join the elbows to the logged point. The
scene, in the robot's x-y plane seen from above (z up, orthographic):

- the base and the two arms (proximal links blue, distal links orange, end-effector red),
  animated with a Meshcat recording (``StartRecording`` / ``SetTransform`` at each frame
  time / ``PublishRecording``): the page plays it and its "Animations" menu replays it;
- the Type 2 locus of the robot's working mode (:meth:`FiveBar.type2_locus`, magenta),
  the workspace boundary (Type 1, :meth:`FiveBar.workspace_boundary`, grey), the
  end-effector path (black) and, optionally, the desired path (green).

The page is ``meshcat.StaticHtml()`` (three.js and the scene inlined, about 2 MB): no
server and no network are needed to view it. The Meshcat server used to build it listens
on localhost only, on an ephemeral port, and is released when the function returns.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from models.mechanisms.five_bar import FiveBar

ROOT = "/five_bar"
LINK_RADIUS = 0.004  # [m]
JOINT_RADIUS = 0.006  # [m]
END_EFFECTOR_RADIUS = 0.007  # [m]
PROXIMAL_COLOR = Rgba(0.15, 0.40, 0.75, 1.0)
DISTAL_COLOR = Rgba(0.90, 0.55, 0.10, 1.0)
BASE_COLOR = Rgba(0.35, 0.35, 0.38, 1.0)
JOINT_COLOR = Rgba(0.15, 0.15, 0.15, 1.0)
END_EFFECTOR_COLOR = Rgba(0.80, 0.10, 0.10, 1.0)
PATH_COLOR = Rgba(0.05, 0.05, 0.05, 1.0)
DESIRED_COLOR = Rgba(0.10, 0.65, 0.20, 1.0)
LOCUS_COLOR = Rgba(0.85, 0.10, 0.75, 1.0)
BOUNDARY_COLOR = Rgba(0.55, 0.55, 0.55, 1.0)
# Layers in z [m]: curves under the links, distal links over the proximal ones.
CURVE_LAYER, PROXIMAL_LAYER, DISTAL_LAYER = -0.004, 0.0, 0.006


def _as_points(values, name: str, count: int | None = None, width: int = 2) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name} must be an N×{width} array, got shape {array.shape}")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"{name} has {array.shape[0]} rows, times has {count}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _plane_line(points: np.ndarray, layer: float) -> np.ndarray:
    """3×N vertices of a polyline of the plane, at height ``layer``."""
    return np.vstack([points[:, 0], points[:, 1], np.full(len(points), layer)])


def _link_pose(start, angle: float, layer: float) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(angle), [start[0], start[1], layer])


def _add_link(meshcat: Meshcat, path: str, length: float, color: Rgba):
    """A bar along the +x axis of ``path``'s frame, from its origin, with a joint disc."""
    bar = f"{path}/bar"
    meshcat.SetObject(bar, Cylinder(LINK_RADIUS, length), color)
    meshcat.SetTransform(bar, RigidTransform(RotationMatrix.MakeYRotation(0.5 * math.pi),
                                             [0.5 * length, 0.0, 0.0]))
    meshcat.SetObject(f"{path}/joint", Cylinder(JOINT_RADIUS, 2.2 * LINK_RADIUS), JOINT_COLOR)
    meshcat.SetTransform(f"{path}/joint", RigidTransform())


def _frame_poses(robot: FiveBar, x: np.ndarray, q: np.ndarray) -> dict:
    """Poses of the animated paths for one frame."""
    elbows = robot.elbows(q)
    poses = {}
    for arm in (0, 1):
        base = robot.base_joints[arm]
        r = x - elbows[arm]
        poses[f"{ROOT}/proximal_{arm + 1}"] = _link_pose(base, float(q[arm]), PROXIMAL_LAYER)
        poses[f"{ROOT}/distal_{arm + 1}"] = _link_pose(elbows[arm], math.atan2(r[1], r[0]),
                                                       DISTAL_LAYER)
    poses[f"{ROOT}/end_effector"] = RigidTransform([x[0], x[1], DISTAL_LAYER])
    return poses


def _view_bounds(robot: FiveBar, curves, aspect: float, margin: float = 0.02):
    """Centre and half-extents (x, y) [m] of a view containing the base joints and the
    points of ``curves`` (with ``margin``), widened to the ``aspect`` ratio."""
    points = np.vstack([np.asarray(robot.base_joints)] + [c for c in curves if len(c)])
    low, high = points.min(axis=0) - margin, points.max(axis=0) + margin
    center = 0.5 * (low + high)
    half_x, half_y = 0.5 * (high - low)
    half_x = max(half_x, half_y * aspect)
    return center, half_x, half_x / aspect


def write_replay_html(*, robot: FiveBar, times, end_effector_positions, path,
                      desired_positions=None, joint_positions=None,
                      frames_per_second: float = 60.0, aspect_ratio: float = 4.0 / 3.0,
                      meshcat: Meshcat | None = None) -> Path:
    """Write a self-contained HTML replay of a five-bar log; returns the file's path.

    ``times`` [s] (N, increasing), ``end_effector_positions`` [m] (N×2, the logged
    ``x``, e.g. the first two columns of ``end_effector_state``), ``desired_positions``
    [m] (N×2, optional, drawn as a path), ``joint_positions`` [rad] (N×2, optional: the
    logged ``q``; without it ``q`` = inverse geometry of ``x`` in the robot's working
    mode). The animation is sampled at ``frames_per_second`` (positions interpolated
    linearly between log samples); ``aspect_ratio`` (width/height) of the orthographic
    top view. ``meshcat`` reuses an existing instance (its scene is replaced under
    ``/five_bar``); by default a private one on localhost is created and released.
    Raises ``ValueError`` naming the array for inconsistent or non-finite inputs and for
    a logged point out of the robot's reach.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    if len(times) < 1 or not np.all(np.isfinite(times)):
        raise ValueError("times must be a non-empty finite vector")
    if np.any(np.diff(times) <= 0.0):
        raise ValueError("times must be strictly increasing")
    positions = _as_points(end_effector_positions, "end_effector_positions", len(times))
    desired = (None if desired_positions is None
               else _as_points(desired_positions, "desired_positions", len(times)))
    joints = (None if joint_positions is None
              else _as_points(joint_positions, "joint_positions", len(times)))
    if not frames_per_second > 0.0:
        raise ValueError(f"frames_per_second must be positive, got {frames_per_second}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    owned = meshcat is None
    if owned:
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    try:
        meshcat.Delete(ROOT)
        meshcat.DeleteRecording()
        locus = robot.type2_locus()
        boundary = robot.workspace_boundary()
        for index, curve in enumerate(boundary):
            meshcat.SetLine(f"{ROOT}/workspace_boundary/{index}",
                            _plane_line(curve, CURVE_LAYER), 2.0, BOUNDARY_COLOR)
        for index, curve in enumerate(locus):
            meshcat.SetLine(f"{ROOT}/type2_locus/{index}", _plane_line(curve, CURVE_LAYER),
                            2.0, LOCUS_COLOR)
        if desired is not None and len(desired) >= 2:
            meshcat.SetLine(f"{ROOT}/desired_path", _plane_line(desired, CURVE_LAYER), 2.0,
                            DESIRED_COLOR)
        if len(positions) >= 2:
            meshcat.SetLine(f"{ROOT}/end_effector_path", _plane_line(positions, CURVE_LAYER),
                            2.0, PATH_COLOR)
        _add_base(meshcat, robot)
        for arm in (0, 1):
            _add_link(meshcat, f"{ROOT}/proximal_{arm + 1}", robot.proximal_lengths[arm],
                      PROXIMAL_COLOR)
            _add_link(meshcat, f"{ROOT}/distal_{arm + 1}", robot.distal_lengths[arm],
                      DISTAL_COLOR)
        meshcat.SetObject(f"{ROOT}/end_effector", Sphere(END_EFFECTOR_RADIUS),
                          END_EFFECTOR_COLOR)

        frame_times = _frame_times(times, frames_per_second)
        frame_x = np.column_stack([np.interp(frame_times, times, positions[:, k])
                                   for k in (0, 1)])
        frame_q = None
        if joints is not None:
            unwrapped = np.unwrap(joints, axis=0)
            frame_q = np.column_stack([np.interp(frame_times, times, unwrapped[:, k])
                                       for k in (0, 1)])
        frames = [_frame_configuration(robot, frame_x, frame_q, k, frame_times)
                  for k in range(len(frame_times))]
        for name, pose in _frame_poses(robot, *frames[0]).items():
            meshcat.SetTransform(name, pose)
        meshcat.StartRecording(frames_per_second=frames_per_second,
                               set_visualizations_while_recording=False)
        for k, (x, q) in enumerate(frames):
            for name, pose in _frame_poses(robot, x, q).items():
                meshcat.SetTransform(name, pose, time_in_recording=k / frames_per_second)
        meshcat.StopRecording()
        meshcat.PublishRecording()

        # The view frames the motion (every frame's elbows and end-effector), the paths and
        # the Type 2 locus; the workspace boundary may run out of it.
        elbows = np.vstack([robot.elbows(q) for _, q in frames])
        curves = locus + [positions, elbows] + ([] if desired is None else [desired])
        center, half_x, half_y = _view_bounds(robot, curves, aspect_ratio)
        # Meshcat's orbit controls turn the camera towards the world origin and keep its up
        # vector along world z, so the camera cannot be moved above the plane: the scene is
        # moved instead. The robot's plane x-y is mapped onto the world's x-z plane (the
        # robot's z, the layer height, towards the camera) with the view's centre at the
        # origin, and Set2dRenderMode's default camera, on −y looking along +y with z up,
        # shows it with x to the right and y up.
        meshcat.SetTransform(ROOT, RigidTransform(RotationMatrix.MakeXRotation(0.5 * math.pi),
                                                  [-center[0], 0.0, -center[1]]))
        meshcat.Set2dRenderMode(xmin=-half_x, xmax=half_x, ymin=-half_y, ymax=half_y)
        path.write_text(meshcat.StaticHtml(), encoding="utf-8")
    finally:
        if owned:
            del meshcat
    return path


def _add_base(meshcat: Meshcat, robot: FiveBar):
    (a1x, a1y), (a2x, a2y) = robot.base_joints
    span = math.hypot(a2x - a1x, a2y - a1y)
    heading = math.atan2(a2y - a1y, a2x - a1x)
    meshcat.SetObject(f"{ROOT}/base/bar", Box(span + 4.0 * JOINT_RADIUS, 2.0 * JOINT_RADIUS,
                                              0.004), BASE_COLOR)
    meshcat.SetTransform(f"{ROOT}/base/bar", RigidTransform(
        RotationMatrix.MakeZRotation(heading),
        [0.5 * (a1x + a2x), 0.5 * (a1y + a2y), PROXIMAL_LAYER - 0.006]))
    for arm, (ax, ay) in enumerate(robot.base_joints, start=1):
        name = f"{ROOT}/base/joint_{arm}"
        meshcat.SetObject(name, Cylinder(1.5 * JOINT_RADIUS, 0.006), BASE_COLOR)
        meshcat.SetTransform(name, RigidTransform([ax, ay, PROXIMAL_LAYER - 0.006]))


def _frame_times(times: np.ndarray, frames_per_second: float) -> np.ndarray:
    """Frame ``k`` shows the log at ``min(t0 + k/fps, t_end)``; the last frame is the first
    one at or after the end of the log, so the animation ends on the last sample."""
    count = int(math.ceil((times[-1] - times[0]) * frames_per_second - 1e-9)) + 1
    return np.minimum(times[0] + np.arange(count) / frames_per_second, times[-1])


def _frame_configuration(robot: FiveBar, frame_x, frame_q, k: int, frame_times):
    x = frame_x[k]
    if frame_q is not None:
        return x, frame_q[k]
    try:
        return x, robot.inverse_geometry(x)
    except ValueError as error:
        raise ValueError(f"end_effector_positions at t = {frame_times[k]:.4g} s: {error}") \
            from None


def write_run_replay(result, path: Path) -> Path:
    """The Meshcat recording of a five-bar run (``replay.html``), from its log."""
    log = result.log
    return write_replay_html(robot=result.setup.robot, times=log["t"],
                             end_effector_positions=log["end_effector_state"][:, :2],
                             desired_positions=log["desired_end_effector_state"][:, :2],
                             path=path)
