"""Meshcat visualization of the five-bar and the slotted five-bar, live or recorded.

:func:`add_five_bar_visualizer` adds to a ``DiagramBuilder`` Drake's own pipeline, drawn
from the same SDF the MultibodyPlant plant simulates
(:func:`models.mechanisms.five_bar_sdf.five_bar_sdf`):

- with an analytic plant (``end_effector_state_port``): a visual-only ``MultibodyPlant`` of
  the SDF registered with a ``SceneGraph`` (never simulated: it only holds the geometry and
  the kinematics), :class:`blocks.visual_positions.FiveBarVisualPositions` (end-effector
  state → the SDF's joint angles), ``MultibodyPositionToGeometryPose``, the ``SceneGraph``
  and a ``MeshcatVisualizer``; for the slotted five-bar the SDF also has the guide (the
  slot through the pivot ``A3``, turned by ``θ`` of ``passive_joint_state_port``);
- with the MultibodyPlant plant, which registers its own geometry
  (``build_multibody_five_bar(..., scene_graph=True)``): the ``MeshcatVisualizer`` on its
  ``query_object`` output, so the simulated plant's own poses are drawn.

Either way :func:`draw_five_bar_scene` adds the static part: the Type 2 locus (magenta), the
workspace boundary (Type 1, grey), the given paths (e.g. the planned path, green), and an
orthographic top view framed on the robot (the scene's x-y plane shown with x to the
right and y up, the view fitted to the given points with a 2 cm margin, so the 9 cm robot
fills it). The offline ``replay.html`` (:mod:`diagrams.replay`) is the same scene recorded.

Everything is under the Meshcat path :data:`ROOT` (``/five_bar``): the bodies at
``/five_bar/<body>`` (``base``, ``proximal_1``, …, ``end_effector``, ``slot_guide``), the
curves at ``/five_bar/<curve>``. The ``MeshcatVisualizer`` uses the empty prefix and does
not delete on initialization (the curves live next to the bodies);
:func:`draw_five_bar_scene` clears ``/five_bar`` when the scene is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from blocks.visual_positions import FiveBarVisualPositions
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.five_bar_sdf import (
    ACTUATED_JOINTS,
    MODEL_NAME,
    PASSIVE_JOINTS,
    SLOT_JOINT,
    SLOT_LENGTH,
    five_bar_sdf,
)

#: Meshcat path of the scene: the SDF's model instance name under the visualizer's empty
#: prefix.
ROOT = f"/{MODEL_NAME}"
PATH_COLOR = Rgba(0.05, 0.05, 0.05, 1.0)
DESIRED_COLOR = Rgba(0.10, 0.65, 0.20, 1.0)
LOCUS_COLOR = Rgba(0.85, 0.10, 0.75, 1.0)
BOUNDARY_COLOR = Rgba(0.55, 0.55, 0.55, 1.0)
#: Height [m] of the curves: under the proximal links, over the base.
CURVE_LAYER = -0.0035
#: The view's margin around the framed points [m].
VIEW_MARGIN = 0.02
#: Locus curves farther than this from the framed robot points [m] do not widen the view.
LOCUS_FRAME_DISTANCE = 0.05
VISUAL_PLANT_NAME = "visual_plant"


@dataclass
class FiveBarVisualizer:
    """What :func:`add_five_bar_visualizer` added: the ``MeshcatVisualizer``, its
    ``Meshcat``, the view's framing (:func:`scene_view`), and (analytic plants only) the
    visual-only plant, the positions block and the ``SceneGraph``."""

    meshcat: Meshcat
    visualizer: MeshcatVisualizer
    view: tuple = ()
    positions: FiveBarVisualPositions | None = None
    plant: MultibodyPlant | None = None
    scene_graph: SceneGraph | None = None


def five_bar_of(robot) -> FiveBar:
    """The five-bar of a :class:`FiveBar` or a :class:`SlottedFiveBar`."""
    return getattr(robot, "five_bar", robot)


def slot_pivot_of(robot):
    """``A3`` of a slotted five-bar, ``None`` for a plain five-bar."""
    return getattr(robot, "pivot", None)


def add_visual_five_bar_plant(scene_graph: SceneGraph, robot, *,
                              slot_length: float = SLOT_LENGTH) -> MultibodyPlant:
    """A finalized, continuous MultibodyPlant of the SDF (with the slot guide for a
    slotted five-bar) registered as a geometry source of ``scene_graph``. It is not added
    to any diagram: only its geometry and kinematics are used."""
    plant = MultibodyPlant(0.0)
    plant.set_name(VISUAL_PLANT_NAME)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    (model,) = Parser(plant).AddModelsFromString(
        five_bar_sdf(five_bar_of(robot), slot_pivot=slot_pivot_of(robot),
                     slot_length=slot_length), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.Finalize()
    return plant


def _plane_line(points: np.ndarray, layer: float) -> np.ndarray:
    """3×N vertices of a polyline of the plane, at height ``layer``."""
    points = np.asarray(points, dtype=float)
    return np.vstack([points[:, 0], points[:, 1], np.full(len(points), layer)])


def view_bounds(points, aspect: float, margin: float = VIEW_MARGIN):
    """Centre and half-extents (x, y) [m] of a view containing ``points`` (N×2) with
    ``margin``, widened to the ``aspect`` ratio (width/height)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    low, high = points.min(axis=0) - margin, points.max(axis=0) + margin
    center = 0.5 * (low + high)
    half_x, half_y = 0.5 * (high - low)
    half_x = max(half_x, half_y * aspect)
    return center, half_x, half_x / aspect


def robot_points(robot, end_effector_points) -> np.ndarray:
    """Points a view of the robot reaching ``end_effector_points`` must contain: the base
    joints, those points, the elbows there (working mode) and the pivot of a slotted
    five-bar."""
    five_bar = five_bar_of(robot)
    points = [np.asarray(five_bar.base_joints, dtype=float)]
    for x in np.asarray(end_effector_points, dtype=float).reshape(-1, 2):
        points += [x[None, :], five_bar.elbows(five_bar.inverse_geometry(x))]
    pivot = slot_pivot_of(robot)
    if pivot is not None:
        points.append(np.asarray(pivot, dtype=float)[None, :])
    return np.vstack(points)


def scene_view(robot, *, paths: dict | None = None, view_points=None,
               aspect_ratio: float = 4.0 / 3.0):
    """The framing of the top view: centre and half-extents (x, y) [m] of a view that
    contains the base joints, the Type 2 locus and ``view_points`` (N×2 [m]; default the
    paths' points and the elbows there, :func:`robot_points`), with :data:`VIEW_MARGIN`."""
    five_bar = five_bar_of(robot)
    if view_points is None:
        drawn = [np.asarray(points, dtype=float) for points, _ in (paths or {}).values()]
        drawn = [p[:: max(1, len(p) // 50)] for p in drawn if len(p)]
        view_points = robot_points(robot, np.vstack(drawn)) if drawn else None
    framed = [np.asarray(five_bar.base_joints, dtype=float)]
    locus = [np.asarray(c, dtype=float) for c in five_bar.type2_locus() if len(c)]
    if view_points is not None:
        view_points = np.asarray(view_points, dtype=float).reshape(-1, 2)
        # Locus branches far from the robot's motion (e.g. the folded branch below the
        # base of equal distal links) are drawn but do not widen the view.
        locus = [c for c in locus if _distance_between(c, view_points) <= LOCUS_FRAME_DISTANCE]
        framed.append(view_points)
    framed += locus
    return view_bounds(np.vstack(framed), aspect_ratio)


def _distance_between(curve: np.ndarray, points: np.ndarray) -> float:
    """Smallest distance [m] between a sampled curve and a point set."""
    step = max(1, len(curve) // 200)
    return float(np.sqrt(((curve[::step, None, :] - points[None, :, :]) ** 2).sum(-1)).min())


def draw_five_bar_scene(meshcat: Meshcat, *, robot, paths: dict | None = None,
                        view_points=None, aspect_ratio: float = 4.0 / 3.0):
    """The static part of the scene under :data:`ROOT` (cleared first): workspace boundary,
    Type 2 locus, ``paths`` (``{name: (N×2 points [m], Rgba)}``), and the orthographic top
    view framed by :func:`scene_view`, which is returned."""
    five_bar = five_bar_of(robot)
    meshcat.Delete(ROOT)
    locus = five_bar.type2_locus()
    for index, curve in enumerate(five_bar.workspace_boundary()):
        meshcat.SetLine(f"{ROOT}/workspace_boundary/{index}", _plane_line(curve, CURVE_LAYER),
                        2.0, BOUNDARY_COLOR)
    for index, curve in enumerate(locus):
        meshcat.SetLine(f"{ROOT}/type2_locus/{index}", _plane_line(curve, CURVE_LAYER), 2.0,
                        LOCUS_COLOR)
    for name, (points, color) in (paths or {}).items():
        if len(points) >= 2:
            meshcat.SetLine(f"{ROOT}/{name}", _plane_line(points, CURVE_LAYER), 2.0, color)
    center, half_x, half_y = scene_view(robot, paths=paths, view_points=view_points,
                                        aspect_ratio=aspect_ratio)
    # Meshcat's orbit controls turn the camera towards the world origin and keep its up
    # vector along world z, so the camera cannot be moved above the plane: the scene is
    # moved instead. The robot's plane x-y is mapped onto the world's x-z plane (the
    # robot's z, the layer height, towards the camera) with the view's centre at the
    # origin, and Set2dRenderMode's default camera, on −y looking along +y with z up,
    # shows it with x to the right and y up.
    meshcat.SetTransform(ROOT, RigidTransform(RotationMatrix.MakeXRotation(0.5 * math.pi),
                                              [-center[0], 0.0, -center[1]]))
    meshcat.Set2dRenderMode(xmin=-half_x, xmax=half_x, ymin=-half_y, ymax=half_y)
    return center, half_x, half_y


def add_five_bar_visualizer(builder: DiagramBuilder, *, robot, meshcat: Meshcat,
                            end_effector_state_port: OutputPort | None = None,
                            joint_state_port: OutputPort | None = None,
                            passive_joint_state_port: OutputPort | None = None,
                            query_object_port: OutputPort | None = None,
                            paths: dict | None = None, view_points=None,
                            publish_period: float | None = None,
                            aspect_ratio: float = 4.0 / 3.0,
                            slot_length: float = SLOT_LENGTH) -> FiveBarVisualizer:
    """Draw ``robot`` (a :class:`FiveBar` or a :class:`SlottedFiveBar`) in ``meshcat``.

    Give exactly one of ``end_effector_state_port`` (an analytic plant's
    ``end_effector_state`` ``[x, y, ẋ, ẏ]``; optionally ``joint_state_port`` for the
    proximal angles, and for a slotted five-bar ``passive_joint_state_port`` (required)
    for the guide's angle) and ``query_object_port`` (a ``SceneGraph`` query output whose
    geometry is the SDF's, e.g. ``build_multibody_five_bar(..., scene_graph=True)``'s
    ``query_object``). ``paths``: ``{name: (N×2 points [m], Rgba)}`` drawn as lines (e.g.
    the planned path); ``view_points``: N×2 points [m] the view must contain (default: the
    paths' points, their elbows, the base and the locus); ``publish_period`` [s] of the
    visualizer (default Drake's, 1/64 s). Returns a :class:`FiveBarVisualizer`.
    """
    if (end_effector_state_port is None) == (query_object_port is None):
        raise ValueError("give exactly one of end_effector_state_port (analytic plant) and "
                         "query_object_port (a plant that registers its own geometry)")
    slotted = slot_pivot_of(robot) is not None
    if slotted and end_effector_state_port is not None and passive_joint_state_port is None:
        raise ValueError("a slotted five-bar needs passive_joint_state_port (θ turns the "
                         "guide)")
    view = draw_five_bar_scene(meshcat, robot=robot, paths=paths, view_points=view_points,
                               aspect_ratio=aspect_ratio)
    result = FiveBarVisualizer(meshcat=meshcat, visualizer=None, view=view)
    if end_effector_state_port is not None:
        scene_graph = builder.AddNamedSystem(f"{VISUAL_PLANT_NAME}_scene_graph", SceneGraph())
        plant = add_visual_five_bar_plant(scene_graph, robot, slot_length=slot_length)
        indices = {name: plant.GetJointByName(name).position_start()
                   for name in (*ACTUATED_JOINTS, *PASSIVE_JOINTS)}
        positions = builder.AddNamedSystem("visual_positions", FiveBarVisualPositions(
            robot=five_bar_of(robot), num_positions=plant.num_positions(),
            position_indices=indices,
            slot_position_index=(plant.GetJointByName(SLOT_JOINT).position_start()
                                 if slotted else None)))
        to_pose = builder.AddNamedSystem("visual_poses", MultibodyPositionToGeometryPose(plant))
        builder.Connect(end_effector_state_port, positions.GetInputPort("end_effector_state"))
        if joint_state_port is not None:
            builder.Connect(joint_state_port, positions.GetInputPort("joint_state"))
        if passive_joint_state_port is not None:
            builder.Connect(passive_joint_state_port,
                            positions.GetInputPort("passive_joint_state"))
        builder.Connect(positions.GetOutputPort("multibody_positions"),
                        to_pose.get_input_port())
        builder.Connect(to_pose.get_output_port(),
                        scene_graph.get_source_pose_port(plant.get_source_id()))
        query_object_port = scene_graph.get_query_output_port()
        result.positions, result.plant, result.scene_graph = positions, plant, scene_graph
    params = MeshcatVisualizerParams(prefix="", delete_on_initialization_event=False)
    if publish_period is not None:
        params.publish_period = float(publish_period)
    result.visualizer = MeshcatVisualizer.AddToBuilder(builder, query_object_port, meshcat,
                                                       params)
    result.visualizer.set_name("meshcat_visualizer")
    return result


def add_closed_loop_visualizer(builder: DiagramBuilder, *, setup, plant,
                               meshcat: Meshcat | None = None) -> FiveBarVisualizer:
    """The live visualizer of a mechanism's closed loop: ``plant`` (a subsystem of
    ``builder``) drawn in ``meshcat`` (a new one when ``None``: Drake prints its URL) with
    the planned path; the multibody plant draws itself (it must have been built with
    ``scene_graph=True``)."""
    meshcat = meshcat if meshcat is not None else Meshcat()
    paths = closed_loop_paths(setup)
    if _has_output(plant, "query_object"):
        return add_five_bar_visualizer(builder, robot=setup.robot, meshcat=meshcat,
                                       query_object_port=plant.GetOutputPort("query_object"),
                                       paths=paths)
    passive = (plant.GetOutputPort("passive_joint_state")
               if _has_output(plant, "passive_joint_state") else None)
    return add_five_bar_visualizer(builder, robot=setup.robot, meshcat=meshcat,
                                   end_effector_state_port=plant.GetOutputPort(
                                       "end_effector_state"),
                                   passive_joint_state_port=passive, paths=paths)


def closed_loop_paths(setup) -> dict:
    """The paths the live view of a closed loop draws: ``planned_path`` (green), the
    trajectory's end-effector points over its duration."""
    trajectory = setup.trajectory
    duration = trajectory.duration if math.isfinite(trajectory.duration) \
        else setup.simulation.duration
    times = np.linspace(0.0, max(duration, 0.0), 400)
    planned = np.array([_planned_point(trajectory, t) for t in times])
    return {"planned_path": (planned, DESIRED_COLOR)}


def _planned_point(trajectory, t: float) -> np.ndarray:
    if hasattr(trajectory, "position"):
        return np.asarray(trajectory.position(t), dtype=float)
    return np.asarray(trajectory.reference(t).x, dtype=float)


def _has_output(system, name: str) -> bool:
    return any(system.get_output_port(i).get_name() == name
               for i in range(system.num_output_ports()))

