"""SDFormat model of the five-bar, generated from a :class:`models.mechanisms.five_bar.FiveBar`.

One source of truth for the geometry and the base parameters: :func:`five_bar_sdf` writes
the SDF text from the robot description, and the committed ``models/mechanisms/five_bar.sdf`` is its
output for :meth:`FiveBar.paper_prototype` (a test keeps them equal; regenerate with
``python -m models.mechanisms.five_bar_sdf``). ``models/mechanisms/package.xml`` names the package
``five_bar_models``, so the file is ``package://five_bar_models/mechanisms/five_bar.sdf``.

The model is two serial arms on a base (links ``base``, ``proximal_1``, ``proximal_2``,
``distal_1``, ``distal_2``, ``end_effector``), laid in the model's x-y plane with every
revolute joint about z, so gravity along −z does no work (the paper's robot is horizontal):

- ``base_joint_i`` (actuated, base → ``proximal_i``) at ``A_i1``. Its angle is the paper's
  ``q_i1``, the absolute angle of the proximal link from the x axis: the joint frame is
  parallel to the base frame and ``proximal_i`` points along its own +x.
- ``elbow_joint_i`` (passive, ``proximal_i`` → ``distal_i``) at the elbow ``E_i``, at
  ``(l1_i, 0)`` in ``proximal_i``; its angle is the distal link's angle relative to the
  proximal one; ``distal_i`` points along its own +x and its tip is ``(l2_i, 0, 0)``.
- ``end_effector_weld`` (fixed) puts the body ``end_effector`` at the tip of ``distal_1``
  (the point the plant adapter reports as ``x``), ``end_effector_socket_weld`` the body
  ``end_effector_socket`` at the tip of ``distal_2``. The loop is *not* closed in the SDF
  (SDFormat has no closed chains): the user of the model adds a point coincidence (Drake:
  ``MultibodyPlant.AddBallConstraint``) between the two tips, see
  :func:`distal_tip_in_distal_frame`.

Inertias lump the links as the identified base parameters do (paper §4.1): each proximal
link has its centre of mass on its joint axis and ``I_zz = zz_i1R`` about it (its mass only
loads the grounded joint); the end-effector point mass ``m3R`` is shared by the two
coincident tip bodies (:data:`END_EFFECTOR_MASS_SHARE_ON_ARM_2` on ``distal_2``'s, the
rest on ``distal_1``'s; rotational inertia :data:`NEGLIGIBLE_INERTIA`), which is the same
point mass while the loop is closed; the distal links are nearly massless
(:data:`NEGLIGIBLE_MASS`, :data:`NEGLIGIBLE_INERTIA`), because the base parameters already
count their mass in ``zz_i1R`` and ``m3R``. Why share the mass: SAP's ball constraint is
compliant, with a compliance proportional to the inverse effective mass seen by the
constraint; with all of ``m3R`` on one tip the other tip weighs ~1e-6 kg and the loop
opens by ~0.4 mm at a 1 ms step, with the mass shared by ~0.4 µm. The passive joints are
declared with a zero effort limit, which tells Drake's parser not to give them actuators;
the base joints keep the default (unlimited) effort. Friction (eq. 58) is not in the SDF
(Drake's joints have viscous damping only); the plant adapter adds it as a torque.

A robot with real link inertias (``FiveBar.is_point_mass_model`` false, e.g.
:meth:`FiveBar.vertical_prototype`) gets them instead: a proximal link with a mass ``m1``
carries it at ``(d1, 0, 0)`` with ``I_zz = Z − m1 d1²`` about that point (``Z`` stays its
inertia about the joint), a distal link with a mass ``m2`` carries it at ``(d2, 0, 0)`` with
``I_zz = I2``. Gravity is not in SDFormat's model: the plant builder sets the robot's
``gravity`` in the x-y plane (:mod:`diagrams.multibody_five_bar`). With ``load_radius``
the load is a solid sphere (``I = 2/5 m r²`` on the share of ``m3`` it carries) on a
frictionless passive bearing ``end_effector_bearing`` at the tip of ``distal_1``: it
translates with the tip and its spin decouples, the point mass of the analytic model.
The committed ``five_bar_vertical.sdf`` is the output for the vertical prototype
(:data:`VERTICAL_LOAD_RADIUS`).

Visual geometry only (no collision): cylinders along the links, boxes and spheres at the
joints, stacked in z so the arms can be seen over one another. The distal links share one
layer, so both tips lie at the same height.

For drawing the slotted five-bar, ``five_bar_sdf(robot, slot_pivot=A3)`` adds the guide: a
link ``slot_guide`` on a revolute joint ``slot_joint`` of the base at ``A3`` (angle ``θ``
from the x axis), drawn as a translucent bar along its +x through the pivot (visual only:
the dynamics of the slotted mechanism are those of
:class:`models.mechanisms.slotted_five_bar.SlottedFiveBar`, not of this model).
:func:`multibody_joint_configuration` gives the joint values that put the model at an
end-effector point.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from models.mechanisms.five_bar import FiveBar

PACKAGE_NAME = "five_bar_models"
MODEL_NAME = "five_bar"
MODEL_DIRECTORY = Path(__file__).resolve().parent
PAPER_SDF_PATH = MODEL_DIRECTORY / "five_bar.sdf"
PACKAGE_XML_PATH = MODEL_DIRECTORY / "package.xml"
PAPER_SDF_URL = f"package://{PACKAGE_NAME}/five_bar.sdf"
VERTICAL_SDF_PATH = MODEL_DIRECTORY / "five_bar_vertical.sdf"
VERTICAL_LOAD_RADIUS = 0.06  # [m] the vertical prototype's load, a sphere
END_EFFECTOR_BEARING = "end_effector_bearing"

ACTUATED_JOINTS = ("base_joint_1", "base_joint_2")
PASSIVE_JOINTS = ("elbow_joint_1", "elbow_joint_2")
PROXIMAL_LINKS = ("proximal_1", "proximal_2")
DISTAL_LINKS = ("distal_1", "distal_2")
END_EFFECTOR_LINK = "end_effector"
END_EFFECTOR_SOCKET_LINK = "end_effector_socket"
SLOT_LINK = "slot_guide"  # only with ``slot_pivot``
SLOT_JOINT = "slot_joint"
END_EFFECTOR_MASS_SHARE_ON_ARM_2 = 0.5  # fraction of m3R carried by distal_2's tip

NEGLIGIBLE_MASS = 1e-6  # [kg] distal links (their mass is lumped in zz_i1R and m3R)
NEGLIGIBLE_INERTIA = 1e-9  # [kg·m²] distal links and end-effector point mass
PROXIMAL_MASS = 0.1  # [kg] on the joint axis: no effect on the planar dynamics
BASE_MASS = 1.0  # [kg] welded to the world by the user of the model

PROXIMAL_LAYER = 0.0  # [m] z of the proximal links' frames
DISTAL_LAYER = 0.012  # [m] z of the distal links' frames (both: the tips meet)
LINK_RADIUS = 0.004  # [m]
JOINT_RADIUS = 0.006  # [m]
HOUSING_RADIUS = 0.009  # [m]
END_EFFECTOR_RADIUS = 0.008  # [m]
SLOT_LAYER = 0.006  # [m] z of the slot guide: between the proximal and the distal links
SLOT_WIDTH = 0.01  # [m]
SLOT_LENGTH = 0.1  # [m] default length of the drawn guide, centred on the pivot

_COLORS = {
    "base": "0.35 0.35 0.38 1",
    "proximal": "0.15 0.40 0.75 1",
    "distal": "0.90 0.55 0.10 1",
    "joint": "0.20 0.20 0.20 1",
    "end_effector": "0.80 0.10 0.10 1",
    "slot": "0.10 0.60 0.60 0.55",
}


def distal_tip_in_distal_frame(robot: FiveBar, arm: int) -> tuple[float, float, float]:
    """Tip of ``distal_{arm+1}`` (``arm`` 0 or 1) in that link's frame [m]: the point the
    loop-closure constraint makes coincident with the other arm's tip."""
    return (float(robot.distal_lengths[arm]), 0.0, 0.0)


def _number(value: float) -> str:
    """Shortest text that reads back as the same float (``repr``), ``-0`` as ``0``."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"SDF numbers must be finite, got {value}")
    return repr(value + 0.0) if value != 0.0 else "0"


def _numbers(*values: float) -> str:
    return " ".join(_number(v) for v in values)


def _inertial(mass: float, inertia: float, center=(0.0, 0.0, 0.0),
              indent: str = "      ") -> str:
    """Mass [kg] at ``center`` with ``I_xx = I_yy = I_zz = inertia`` [kg·m²] about it."""
    return (f"{indent}<inertial>\n"
            f"{indent}  <pose>{_numbers(*center, 0, 0, 0)}</pose>\n"
            f"{indent}  <mass>{_number(mass)}</mass>\n"
            f"{indent}  <inertia>\n"
            f"{indent}    <ixx>{_number(inertia)}</ixx><iyy>{_number(inertia)}</iyy>"
            f"<izz>{_number(inertia)}</izz>\n"
            f"{indent}    <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>\n"
            f"{indent}  </inertia>\n"
            f"{indent}</inertial>\n")


def _visual(name: str, pose, geometry: str, color: str, indent: str = "      ") -> str:
    return (f"{indent}<visual name=\"{name}\">\n"
            f"{indent}  <pose>{_numbers(*pose)}</pose>\n"
            f"{indent}  <geometry>{geometry}</geometry>\n"
            f"{indent}  <material><diffuse>{color}</diffuse></material>\n"
            f"{indent}</visual>\n")


def _cylinder(radius: float, length: float) -> str:
    return (f"<cylinder><radius>{_number(radius)}</radius>"
            f"<length>{_number(length)}</length></cylinder>")


def _sphere(radius: float) -> str:
    return f"<sphere><radius>{_number(radius)}</radius></sphere>"


def _box(x: float, y: float, z: float) -> str:
    return f"<box><size>{_numbers(x, y, z)}</size></box>"


def _link_bar(name: str, length: float, color: str) -> str:
    """A cylinder from the link's origin along its +x, and a joint disc at the origin."""
    return (_visual(f"{name}_bar", (0.5 * length, 0, 0, 0, 0.5 * math.pi, 0),
                    _cylinder(LINK_RADIUS, length), color)
            + _visual(f"{name}_joint", (0, 0, 0, 0, 0, 0),
                      _cylinder(JOINT_RADIUS, 2.0 * LINK_RADIUS), _COLORS["joint"]))


def _revolute(name: str, parent: str, child: str, actuated: bool) -> str:
    limit = "" if actuated else "\n      <limit><effort>0</effort></limit>"
    return (f"    <joint name=\"{name}\" type=\"revolute\">\n"
            f"      <parent>{parent}</parent>\n"
            f"      <child>{child}</child>\n"
            f"      <pose relative_to=\"{child}\">0 0 0 0 0 0</pose>\n"
            f"      <axis>\n"
            f"        <xyz>0 0 1</xyz>{limit}\n"
            f"      </axis>\n"
            f"    </joint>\n")


def _link_inertial(robot: FiveBar, arm: int, distal: bool) -> str:
    """The inertial element of a proximal or distal link (module docstring)."""
    if not distal:
        m1, d1 = robot.proximal_masses[arm], robot.proximal_com_distances[arm]
        if robot.is_point_mass_model or m1 == 0.0:
            return _inertial(PROXIMAL_MASS, robot.proximal_inertias[arm])
        return _inertial(m1, robot.proximal_com_inertias[arm], center=(d1, 0.0, 0.0))
    m2 = robot.distal_masses[arm]
    if robot.is_point_mass_model or m2 == 0.0:
        return _inertial(NEGLIGIBLE_MASS, NEGLIGIBLE_INERTIA,
                         center=(0.5 * robot.distal_lengths[arm], 0.0, 0.0))
    return _inertial(m2, max(robot.distal_inertias[arm], NEGLIGIBLE_INERTIA),
                     center=(robot.distal_com_distances[arm], 0.0, 0.0))


def five_bar_sdf(robot: FiveBar, *, load_radius: float | None = None, slot_pivot=None,
                 slot_length: float = SLOT_LENGTH) -> str:
    """SDFormat 1.9 text of ``robot`` (geometry and dynamic parameters), the loop left open.

    In the model's zero configuration every link points along +x; joint angles
    ``(q11, q21)`` of the base joints are the paper's active joint angles. ``load_radius``
    [m]: the load as a sphere on a bearing (module docstring); ``None``: a point mass
    welded to the tip. With ``slot_pivot`` ``A3`` [m], the slotted five-bar's guide is
    added (link :data:`SLOT_LINK`, joint :data:`SLOT_JOINT`, a bar of ``slot_length`` [m]
    centred on the pivot; mass and inertia negligible).
    """
    (a1x, a1y), (a2x, a2y) = robot.base_joints
    parts = [
        "<?xml version=\"1.0\"?>\n",
        "<!-- Generated by models/mechanisms/five_bar_sdf.py from the FiveBar robot description: "
        "edit that file, not this one. -->\n",
        "<sdf version=\"1.9\">\n",
        f"  <model name=\"{MODEL_NAME}\">\n",
        "    <link name=\"base\">\n",
        _inertial(BASE_MASS, 1e-3),
    ]
    span = math.hypot(a2x - a1x, a2y - a1y)
    heading = math.atan2(a2y - a1y, a2x - a1x)
    parts.append(_visual("base_bar", (0.5 * (a1x + a2x), 0.5 * (a1y + a2y), -0.01, 0, 0,
                                      heading),
                         _box(span + 4.0 * JOINT_RADIUS, 2.0 * JOINT_RADIUS, 0.008),
                         _COLORS["base"]))
    for arm, (ax, ay) in enumerate(robot.base_joints, start=1):
        parts.append(_visual(f"base_joint_{arm}_housing", (ax, ay, -0.01, 0, 0, 0),
                             _cylinder(HOUSING_RADIUS, 0.012), _COLORS["base"]))
    parts.append("    </link>\n")
    for arm in (0, 1):
        proximal, distal = PROXIMAL_LINKS[arm], DISTAL_LINKS[arm]
        ax, ay = robot.base_joints[arm]
        l1, l2 = robot.proximal_lengths[arm], robot.distal_lengths[arm]
        parts += [
            f"    <link name=\"{proximal}\">\n",
            f"      <pose relative_to=\"base\">{_numbers(ax, ay, PROXIMAL_LAYER, 0, 0, 0)}"
            "</pose>\n",
            _link_inertial(robot, arm, distal=False),
            _link_bar(proximal, l1, _COLORS["proximal"]),
            "    </link>\n",
            f"    <link name=\"{distal}\">\n",
            f"      <pose relative_to=\"{proximal}\">"
            f"{_numbers(l1, 0, DISTAL_LAYER - PROXIMAL_LAYER, 0, 0, 0)}</pose>\n",
            _link_inertial(robot, arm, distal=True),
            _link_bar(distal, l2, _COLORS["distal"]),
            "    </link>\n",
        ]
    tip_1, tip_2 = (distal_tip_in_distal_frame(robot, arm) for arm in (0, 1))
    share_2 = END_EFFECTOR_MASS_SHARE_ON_ARM_2
    parts += [
        f"    <link name=\"{END_EFFECTOR_LINK}\">\n",
        f"      <pose relative_to=\"{DISTAL_LINKS[0]}\">{_numbers(*tip_1, 0, 0, 0)}</pose>\n",
        _inertial((1.0 - share_2) * robot.end_effector_mass,
                  NEGLIGIBLE_INERTIA if load_radius is None else
                  0.4 * (1.0 - share_2) * robot.end_effector_mass * load_radius ** 2),
        _visual("end_effector_ball", (0, 0, 0, 0, 0, 0),
                _sphere(END_EFFECTOR_RADIUS if load_radius is None else load_radius),
                _COLORS["end_effector"]),
        "    </link>\n",
        f"    <link name=\"{END_EFFECTOR_SOCKET_LINK}\">\n",
        f"      <pose relative_to=\"{DISTAL_LINKS[1]}\">{_numbers(*tip_2, 0, 0, 0)}</pose>\n",
        _inertial(share_2 * robot.end_effector_mass, NEGLIGIBLE_INERTIA),
        "    </link>\n",
    ]
    if slot_pivot is not None:
        px, py = (float(v) for v in slot_pivot)
        parts += [
            f"    <link name=\"{SLOT_LINK}\">\n",
            f"      <pose relative_to=\"base\">{_numbers(px, py, SLOT_LAYER, 0, 0, 0)}</pose>\n",
            _inertial(NEGLIGIBLE_MASS, NEGLIGIBLE_INERTIA),
            _visual(f"{SLOT_LINK}_bar", (0, 0, 0, 0, 0, 0),
                    _box(float(slot_length), SLOT_WIDTH, 0.002), _COLORS["slot"]),
            _visual(f"{SLOT_LINK}_pivot", (0, 0, 0, 0, 0, 0),
                    _cylinder(JOINT_RADIUS, 0.004), _COLORS["joint"]),
            "    </link>\n",
            _revolute(SLOT_JOINT, "base", SLOT_LINK, False),
        ]
    for arm in (0, 1):
        parts.append(_revolute(ACTUATED_JOINTS[arm], "base", PROXIMAL_LINKS[arm], True))
        parts.append(_revolute(PASSIVE_JOINTS[arm], PROXIMAL_LINKS[arm], DISTAL_LINKS[arm],
                               False))
    welds = [("end_effector_socket_weld", DISTAL_LINKS[1], END_EFFECTOR_SOCKET_LINK)]
    if load_radius is None:
        welds.insert(0, ("end_effector_weld", DISTAL_LINKS[0], END_EFFECTOR_LINK))
    else:
        parts.append(_revolute(END_EFFECTOR_BEARING, DISTAL_LINKS[0], END_EFFECTOR_LINK,
                               False))
    for joint, parent, child in welds:
        parts += [
            f"    <joint name=\"{joint}\" type=\"fixed\">\n",
            f"      <parent>{parent}</parent>\n",
            f"      <child>{child}</child>\n",
            "    </joint>\n",
        ]
    parts += [
        "  </model>\n",
        "</sdf>\n",
    ]
    return "".join(parts)


def multibody_joint_configuration(*, robot: FiveBar, end_effector_position,
                                  end_effector_velocity=(0.0, 0.0),
                                  joint_positions=None) -> dict:
    """Angles and rates of the four SDF joints that put the end-effector at ``x`` with
    velocity ``ẋ``, in the robot's working mode.

    Returns ``{joint name: (angle [rad], rate [rad/s])}`` (and, for a model whose load
    sits on a bearing, ``end_effector_bearing`` at the angle that keeps the load's frame
    parallel to the world's, turning so that the load does not spin). Base joints: ``q``
    from :meth:`FiveBar.inverse_geometry` (or ``joint_positions`` [rad], e.g. logged
    encoder angles, when given), ``q̇ = −B⁻¹A ẋ``. Elbow joints: the distal link's angle relative to
    the proximal one, ``θ_i = atan2(x − E_i) − q_i`` (wrapped to ``(−π, π]``) and
    ``θ̇_i = ((x − E_i) × (ẋ − Ė_i))/l2_i² − q̇_i`` with
    ``Ė_i = l1_i q̇_i (−sin q_i, cos q_i)``. Raises ``ValueError`` (naming the point) when
    an arm cannot reach ``x`` and at a Type 1 singularity.
    """
    x = np.asarray(end_effector_position, dtype=float).reshape(2)
    x_dot = np.asarray(end_effector_velocity, dtype=float).reshape(2)
    q = (robot.inverse_geometry(x) if joint_positions is None
         else np.asarray(joint_positions, dtype=float).reshape(2))
    q_dot = robot.joint_velocity(x, q, x_dot)
    elbows = robot.elbows(q)
    configuration = {}
    for arm in (0, 1):
        l1 = robot.proximal_lengths[arm]
        r = x - elbows[arm]
        elbow_velocity = l1 * q_dot[arm] * np.array([-math.sin(q[arm]), math.cos(q[arm])])
        r_dot = x_dot - elbow_velocity
        absolute_angle = math.atan2(r[1], r[0])
        relative_angle = math.remainder(absolute_angle - q[arm], 2.0 * math.pi)
        absolute_rate = (r[0] * r_dot[1] - r[1] * r_dot[0]) / float(r @ r)
        configuration[ACTUATED_JOINTS[arm]] = (float(q[arm]), float(q_dot[arm]))
        configuration[PASSIVE_JOINTS[arm]] = (relative_angle, absolute_rate - q_dot[arm])
        if arm == 0:
            configuration[END_EFFECTOR_BEARING] = (-absolute_angle, -absolute_rate)
    return configuration


def write_paper_sdf(path: Path = PAPER_SDF_PATH) -> Path:
    """Regenerate the committed SDF of the paper's prototype."""
    path = Path(path)
    path.write_text(five_bar_sdf(FiveBar.paper_prototype()), encoding="utf-8")
    return path


def write_vertical_sdf(path: Path = VERTICAL_SDF_PATH) -> Path:
    """Regenerate the committed SDF of the vertical prototype (sphere load on a bearing)."""
    path = Path(path)
    path.write_text(five_bar_sdf(FiveBar.vertical_prototype(), load_radius=VERTICAL_LOAD_RADIUS),
                    encoding="utf-8")
    return path


if __name__ == "__main__":
    print(write_paper_sdf())
    print(write_vertical_sdf())
