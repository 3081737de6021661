"""Build the MuJoCo 4 scene (MJCF text) of one trial from a :class:`~cableroute.scenario.model.Scenario`.

The scene: a table whose top is the plane z = 0 of the table frame (= MuJoCo world frame), the
cable as an elastic rod (``flexcomp dim="1"``, first edge clamped with ``<pin id="0 1"/>``), one
cylinder post per fixture point, two mocap grippers (palm, two fingers and a vertical arm link,
visible to the camera so they occlude the cable), one RGB-D camera, lights and a background.

The gripper geoms collide with the cable (a descending finger pushes it, the cable slides between
the open jaws); against the posts and the table, which are static like the mocap grippers and so
generate no MuJoCo contacts with them, the arm's own collision detection stops a motion
(:mod:`cableroute.sim.collision`). Grasping uses ``connect`` equality constraints between a
gripper and cable vertex bodies, declared inactive here and switched on by
:mod:`cableroute.sim.robots`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cableroute.core.gripper import (
    ARM_LENGTH,
    ARM_RADIUS,
    FINGER_HALF,
    FINGERTIP_DEPTH,
    JAW_OPEN_HALF,
    PALM_HALF,
    arm_z,
    finger_x,
    palm_z,
)
from cableroute.scenario.model import Scenario

CABLE = "cable"
CABLE_SELFCOLLIDE = "auto"
"""The cable's flex ``selfcollide`` mode ("none": strands pass through each other; see
docs/decisions.md for the cost of "auto")."""
GRIPPER_NAMES = ("robot0", "robot1")
GRIPPER_HOME = ((-0.42, 0.36, 0.30), (0.42, 0.36, 0.30))
"""Home position (x, y, z) of each gripper, table frame, m: above the far table corners."""

GRIPPER_CONTACT = 'contype="2" conaffinity="1" friction="0.5 0.005 0.0001" solref="0.004 1"'
"""Contact attributes of the gripper geoms: they collide with the cable (contype/conaffinity 1),
not with each other."""


@dataclass(frozen=True)
class SceneNames:
    """Names of the MuJoCo elements the accessors look up."""

    cable: str = CABLE
    camera: str = "rgbd"
    grippers: tuple[str, ...] = GRIPPER_NAMES


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _xyaxes_look_at(position, target, up=(0.0, 1.0, 0.0)) -> str:
    """MuJoCo camera ``xyaxes`` for a camera at ``position`` looking at ``target``.

    MuJoCo cameras look along their -z axis with +y up in the image.
    """
    pos, tgt = np.asarray(position, float), np.asarray(target, float)
    forward = tgt - pos
    forward /= np.linalg.norm(forward)
    up_v = np.asarray(up, float)
    if abs(np.dot(up_v / np.linalg.norm(up_v), forward)) > 0.999:
        up_v = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x_axis = np.cross(forward, up_v)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(x_axis, forward)
    return _fmt(np.concatenate([x_axis, y_axis]))


def _texture_xml(sc: Scenario) -> tuple[str, str]:
    app = sc.appearance
    rgb1, rgb2 = _fmt(app.table_rgb), _fmt(app.texture_rgb2)
    kind = app.table_texture
    if kind == "checker":
        tex = f'<texture name="table_tex" type="2d" builtin="checker" rgb1="{rgb1}" rgb2="{rgb2}" width="256" height="256"/>'
        repeat = "6 5"
    elif kind == "noise":
        tex = (
            f'<texture name="table_tex" type="2d" builtin="flat" rgb1="{rgb1}" rgb2="{rgb2}" '
            f'mark="random" random="0.35" markrgb="{rgb2}" width="512" height="512"/>'
        )
        repeat = "1 1"
    elif kind == "wood":
        tex = (
            f'<texture name="table_tex" type="2d" builtin="gradient" rgb1="{rgb1}" rgb2="{rgb2}" '
            f'mark="random" random="0.08" markrgb="{rgb2}" width="512" height="512"/>'
        )
        repeat = "3 1"
    else:
        tex = f'<texture name="table_tex" type="2d" builtin="flat" rgb1="{rgb1}" rgb2="{rgb1}" width="16" height="16"/>'
        repeat = "1 1"
    mat = f'<material name="table_mat" texture="table_tex" texrepeat="{repeat}" specular="0.05" shininess="0.1"/>'
    return tex, mat


def _cable_xml(sc: Scenario) -> str:
    cab = sc.cable
    x0, y0, heading = sc.fixed_end
    spacing = cab.edge_length
    # A grid rod is centred on its parent body: put the body at the middle of the straight rod so
    # that vertex 0 (clamped) sits at the fixed end.
    cx = x0 + 0.5 * cab.length * math.cos(heading)
    cy = y0 + 0.5 * cab.length * math.sin(heading)
    quat = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
    return f"""
    <body name="{CABLE}_base" pos="{_fmt((cx, cy, cab.radius + 0.0005))}" quat="{_fmt(quat)}">
      <flexcomp name="{CABLE}" type="grid" dim="1" count="{cab.vertices} 1 1"
                spacing="{spacing:.6g} 0.05 0.05" radius="{cab.radius:.6g}" mass="{cab.mass:.6g}"
                rgba="{_fmt(cab.color)} 1">
        <edge equality="true" solref="0.004 1" solimp="0.95 0.99 0.001"/>
        <elasticity young="{cab.young:.6g}" poisson="{cab.poisson:.6g}" damping="{cab.damping:.6g}"/>
        <contact friction="{cab.friction:.6g} 0.005 0.0001" condim="3" solref="0.004 1"
                 selfcollide="{CABLE_SELFCOLLIDE}" contype="1" conaffinity="1"/>
        <pin id="0 1"/>
      </flexcomp>
    </body>"""


def _clamp_xml(sc: Scenario) -> str:
    x0, y0, heading = sc.fixed_end
    r = sc.cable.radius
    back = 0.012
    cx, cy = x0 - back * math.cos(heading), y0 - back * math.sin(heading)
    quat = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
    return (
        f'<geom name="clamp" type="box" size="0.014 0.02 {r + 0.006:.4g}" '
        f'pos="{_fmt((cx, cy, r + 0.006))}" quat="{_fmt(quat)}" rgba="0.15 0.15 0.17 1" '
        f'contype="0" conaffinity="0"/>'
    )


def _fixtures_xml(sc: Scenario) -> str:
    parts = []
    for spec in sc.fixtures:
        for point in spec.points():
            h = spec.post_height
            parts.append(
                f'<geom name="post:{point.name}" type="cylinder" size="{spec.post_radius:.4g} {h / 2:.4g}" '
                f'pos="{_fmt((*point.position, h / 2))}" rgba="0.12 0.30 0.75 1" friction="0.3 0.005 0.0001" '
                f'solref="0.004 1" contype="1" conaffinity="1"/>'
            )
    return "\n    ".join(parts)


def _gripper_xml(name: str, home: tuple[float, float, float]) -> str:
    fx, fy, fz = FINGER_HALF
    px, py, pz = PALM_HALF
    fingers_z = -FINGERTIP_DEPTH + fz
    x = finger_x(JAW_OPEN_HALF)
    # Gripper frame origin = the grasp point: between the finger pads, FINGERTIP_DEPTH above the
    # fingertips. The fingers' x positions are moved by the robot as the jaws open and close.
    return f"""
    <body name="{name}" mocap="true" pos="{_fmt(home)}">
      <geom name="{name}:finger_a" type="box" size="{fx} {fy} {fz}" pos="{x:.6g} 0 {fingers_z:.6g}"
            rgba="0.55 0.56 0.58 1" {GRIPPER_CONTACT}/>
      <geom name="{name}:finger_b" type="box" size="{fx} {fy} {fz}" pos="{-x:.6g} 0 {fingers_z:.6g}"
            rgba="0.55 0.56 0.58 1" {GRIPPER_CONTACT}/>
      <geom name="{name}:palm" type="box" size="{px} {py} {pz}" pos="0 0 {palm_z():.6g}"
            rgba="0.25 0.26 0.28 1" {GRIPPER_CONTACT}/>
      <geom name="{name}:arm" type="cylinder" size="{ARM_RADIUS} {ARM_LENGTH / 2}"
            pos="0 0 {arm_z():.6g}" rgba="0.85 0.86 0.88 1" {GRIPPER_CONTACT}/>
      <site name="{name}:tcp" pos="0 0 0" size="0.003"/>
    </body>"""


def _grasp_equalities(sc: Scenario) -> str:
    lines = []
    for g in GRIPPER_NAMES:
        for i in range(2, sc.cable.vertices):
            lines.append(
                f'<connect name="{g}:v{i}" body1="{g}" body2="{CABLE}_{i}" anchor="0 0 0" '
                f'active="false" solref="0.005 1"/>'
            )
    return "\n    ".join(lines)


@dataclass(frozen=True)
class Distractor:
    """A static object on the table that is not a fixture (clutter for perception data).

    Attributes:
        shape: MuJoCo geom type: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        position: (x, y, z) centre, table frame, m.
        size: MuJoCo geom size, m.
        rgba: colour.
        yaw: rotation about z, rad.
    """

    shape: str
    position: tuple[float, float, float]
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    yaw: float = 0.0


def _distractors_xml(distractors) -> str:
    parts = []
    for i, o in enumerate(distractors):
        quat = (math.cos(o.yaw / 2), 0.0, 0.0, math.sin(o.yaw / 2))
        parts.append(
            f'<geom name="distractor{i}" type="{o.shape}" size="{_fmt(o.size)}" pos="{_fmt(o.position)}" '
            f'quat="{_fmt(quat)}" rgba="{_fmt(o.rgba)}" contype="0" conaffinity="0"/>'
        )
    return "\n    ".join(parts)


def build_scene_xml(sc: Scenario, *, timestep: float = 0.002, distractors=(), board=None) -> str:
    """Return the MJCF text of the scene of scenario ``sc`` (already perturbed for a trial).

    ``distractors``: optional :class:`Distractor` objects (visual only, no collisions).
    ``board``: optional :class:`cableroute.sim.board.TableBoard` (a ChArUco board on the table;
    compile with the assets of :func:`cableroute.sim.board.board_assets`).
    """
    board_asset = board_geom = ""
    if board is not None:
        from cableroute.sim.board import board_xml

        board_asset, board_geom = board_xml(board)
    tx, ty = sc.table_size
    app = sc.appearance
    cam = sc.camera
    tex, mat = _texture_xml(sc)
    light_dir = np.asarray(app.light_direction, float)
    light_dir /= np.linalg.norm(light_dir)
    li = float(app.light_intensity)
    grippers = "".join(_gripper_xml(n, h) for n, h in zip(GRIPPER_NAMES, GRIPPER_HOME, strict=True))
    return f"""<mujoco model="cableroute-{sc.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="discrete" gravity="0 0 -9.81" cone="elliptic"
          impratio="2"/>
  <size memory="64M"/>
  <visual>
    <global offwidth="{max(cam.width, 640)}" offheight="{max(cam.height, 480)}" fovy="{cam.fovy}"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="0.05" zfar="20"/>
  </visual>
  <asset>
    {tex}
    {mat}
    <texture name="sky" type="skybox" builtin="flat" rgb1="{_fmt(app.background_rgb)}" rgb2="{_fmt(app.background_rgb)}" width="16" height="16"/>
    <material name="floor_mat" rgba="{_fmt(app.background_rgb)} 1"/>
    {board_asset}
  </asset>
  <worldbody>
    <light name="overhead" directional="true" pos="0 0 2" dir="{_fmt(light_dir)}"
           diffuse="{0.6 * li:.3g} {0.6 * li:.3g} {0.6 * li:.3g}" specular="0.05 0.05 0.05" castshadow="false"/>
    <light name="fill" directional="true" pos="0 0 2" dir="-0.3 -0.2 -1" diffuse="{0.15 * li:.3g} {0.15 * li:.3g} {0.15 * li:.3g}" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor_mat" contype="0" conaffinity="0"/>
    <geom name="table" type="box" size="{tx / 2:.4g} {ty / 2:.4g} 0.02" pos="0 0 -0.02"
          material="table_mat" friction="0.6 0.005 0.0001" solref="0.004 1"/>
    <camera name="rgbd" pos="{_fmt(cam.position)}" xyaxes="{_xyaxes_look_at(cam.position, cam.target)}" fovy="{cam.fovy}"/>
    {_clamp_xml(sc)}
    {_fixtures_xml(sc)}
    {_distractors_xml(distractors)}
    {board_geom}
    {_cable_xml(sc)}
    {grippers}
  </worldbody>
  <equality>
    {_grasp_equalities(sc)}
  </equality>
</mujoco>
"""
