"""Replay a logged five-bar motion as a self-contained Meshcat page (works offline).

:func:`write_replay_html` draws the robot from a log of end-effector positions, so it
serves both plants (the analytic one and the MultibodyPlant adapter log the same
``end_effector_state``) and both mechanisms. The scene is the live one of
:func:`diagrams.visualization.add_five_bar_visualizer`, recorded: the robot drawn from its
SDF by Drake's ``MeshcatVisualizer`` (proximal links blue, distal links orange,
end-effector red; the slotted five-bar's guide through ``A3``, translucent), at every frame
the joint angles of :class:`blocks.visual_positions.FiveBarVisualPositions` (inverse
geometry of the logged ``x`` in the robot's working mode, or the logged joint angles when
given), the Type 2 locus (magenta), the workspace boundary (Type 1, grey), the
end-effector path (black) and, optionally, the desired path (green), in the orthographic
top view framed on the motion. The visualizer records one frame per
``1/frames_per_second`` (``StartRecording`` / ``ForcedPublish`` at each frame /
``PublishRecording``): the page plays it and its "Animations" menu replays it.

The page is ``meshcat.StaticHtml()`` (three.js and the scene inlined, about 2 MB): no
server and no network are needed to view it. The Meshcat server used to build it listens
on localhost only, on an ephemeral port, and is released when the function returns.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.visualization import (
    DESIRED_COLOR,
    PATH_COLOR,
    ROOT,
    add_five_bar_visualizer,
    five_bar_of,
    slot_pivot_of,
)
from models.mechanisms.five_bar import FiveBar

__all__ = ["ROOT", "write_replay_html", "write_run_replay", "write_slotted_run_replay"]

#: Frame ``k`` is recorded at ``(k + FRAME_TIME_OFFSET) / fps``: Meshcat's animation frame
#: is ``floor(t · fps)``, and ``k / fps · fps`` rounds below ``k`` for some ``k``.
FRAME_TIME_OFFSET = 1e-6


def _as_points(values, name: str, count: int | None = None, width: int = 2) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name} must be an N×{width} array, got shape {array.shape}")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"{name} has {array.shape[0]} rows, times has {count}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def write_replay_html(*, robot, times, end_effector_positions, path,
                      desired_positions=None, joint_positions=None, slot_angles=None,
                      frames_per_second: float = 60.0, aspect_ratio: float = 4.0 / 3.0,
                      meshcat: Meshcat | None = None) -> Path:
    """Write a self-contained HTML replay of a five-bar log; returns the file's path.

    ``robot``: a :class:`FiveBar` or a :class:`SlottedFiveBar`. ``times`` [s] (N,
    increasing), ``end_effector_positions`` [m] (N×2, the logged ``x``, e.g. the first two
    columns of ``end_effector_state``), ``desired_positions`` [m] (N×2, optional, drawn as
    a path), ``joint_positions`` [rad] (N×2, optional: the logged ``q``; without it ``q`` =
    inverse geometry of ``x`` in the robot's working mode), ``slot_angles`` [rad] (N, the
    slotted five-bar's ``θ``; required for it). The animation is sampled at
    ``frames_per_second`` (values interpolated linearly between log samples);
    ``aspect_ratio`` (width/height) of the orthographic top view. ``meshcat`` reuses an
    existing instance (its scene is replaced under ``/five_bar``); by default a private one
    on localhost is created and released. Raises ``ValueError`` naming the array for
    inconsistent or non-finite inputs and for a logged point out of the robot's reach.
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
    slotted = slot_pivot_of(robot) is not None
    if slotted and slot_angles is None:
        raise ValueError("slot_angles (the logged θ) are required for a slotted five-bar")
    angles = (None if slot_angles is None
              else _as_points(np.reshape(slot_angles, (-1, 1)), "slot_angles", len(times),
                              width=1)[:, 0])
    if not frames_per_second > 0.0:
        raise ValueError(f"frames_per_second must be positive, got {frames_per_second}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    five_bar = five_bar_of(robot)

    frame_times = _frame_times(times, frames_per_second)
    frame_x = np.column_stack([np.interp(frame_times, times, positions[:, k]) for k in (0, 1)])
    frame_q = None
    if joints is not None:
        unwrapped = np.unwrap(joints, axis=0)
        frame_q = np.column_stack([np.interp(frame_times, times, unwrapped[:, k])
                                   for k in (0, 1)])
    frames = [_frame_configuration(five_bar, frame_x, frame_q, k, frame_times)
              for k in range(len(frame_times))]
    frame_theta = (np.zeros(len(frame_times)) if angles is None
                   else np.interp(frame_times, times, np.unwrap(angles)))
    # The view frames the motion (every frame's elbows and end-effector), the paths and
    # the Type 2 locus; the workspace boundary may run out of it.
    view_points = [np.asarray(five_bar.base_joints, dtype=float), positions]
    view_points += [five_bar.elbows(q) for _, q in frames]
    if desired is not None:
        view_points.append(desired)
    if slotted:
        view_points.append(np.asarray(robot.pivot, dtype=float)[None, :])
    paths = {}
    if desired is not None:
        paths["desired_path"] = (desired, DESIRED_COLOR)
    paths["end_effector_path"] = (positions, PATH_COLOR)

    owned = meshcat is None
    if owned:
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    try:
        meshcat.DeleteRecording()
        builder = DiagramBuilder()
        x_source = builder.AddNamedSystem("end_effector_state", ConstantVectorSource(np.zeros(4)))
        q_source = (builder.AddNamedSystem("joint_state", ConstantVectorSource(np.zeros(4)))
                    if frame_q is not None else None)
        slot_source = (builder.AddNamedSystem("passive_joint_state",
                                              ConstantVectorSource(np.zeros(4)))
                       if slotted else None)
        scene = add_five_bar_visualizer(
            builder, robot=robot, meshcat=meshcat,
            end_effector_state_port=x_source.get_output_port(),
            joint_state_port=None if q_source is None else q_source.get_output_port(),
            passive_joint_state_port=(None if slot_source is None
                                      else slot_source.get_output_port()),
            paths=paths, view_points=np.vstack(view_points),
            publish_period=1.0 / frames_per_second, aspect_ratio=aspect_ratio)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        visualizer = scene.visualizer
        visualizer_context = visualizer.GetMyContextFromRoot(context)

        def show(k: int):
            x, q = frames[k]
            x_source.get_mutable_source_value(x_source.GetMyMutableContextFromRoot(
                context)).set_value([x[0], x[1], 0.0, 0.0])
            if q_source is not None:
                q_source.get_mutable_source_value(q_source.GetMyMutableContextFromRoot(
                    context)).set_value([q[0], q[1], 0.0, 0.0])
            if slot_source is not None:
                slot_source.get_mutable_source_value(slot_source.GetMyMutableContextFromRoot(
                    context)).set_value([frame_theta[k], 0.0, 0.0, 0.0])
            context.SetTime((k + FRAME_TIME_OFFSET) / frames_per_second)
            visualizer.ForcedPublish(visualizer_context)

        show(0)  # the scene as it stands before the animation plays: the first frame
        visualizer.StartRecording(set_transforms_while_recording=False)
        for k in range(len(frames)):
            show(k)
        visualizer.StopRecording()
        visualizer.PublishRecording()
        path.write_text(meshcat.StaticHtml(), encoding="utf-8")
    finally:
        if owned:
            del meshcat
    return path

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


def write_slotted_run_replay(result, path: Path) -> Path:
    """The Meshcat recording of a slotted five-bar run (``replay.html``), from its log:
    the guide turns with the logged ``θ``."""
    log = result.log
    return write_replay_html(robot=result.setup.robot, times=log["t"],
                             end_effector_positions=log["end_effector_state"][:, :2],
                             desired_positions=log["desired_end_effector_state"][:, :2],
                             slot_angles=log["passive_joint_state"][:, 0], path=path)
