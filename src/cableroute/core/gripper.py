"""The parallel-jaw gripper every arm is modelled with, and its clearance from the posts.

Pure numpy: the simulated arm's collision detection (:mod:`cableroute.sim.collision`) and the
policies' choice of a pick point (:func:`cableroute.primitives.base.clear_pick_node`) use the
same closed-form geometry, so a policy never chooses a pick whose open jaws the arm would drive
into a post. A real rig with another gripper states its own sizes here.

The gripper frame: origin at the grasp point (between the finger pads, :data:`FINGERTIP_DEPTH`
above the fingertips), x across the jaw, y along the cable, z up. The gripper only yaws, its
boxes stay upright and the posts are upright cylinders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import GeometryError
from cableroute.core.geometry import float_array

FINGER_HALF = (0.004, 0.009, 0.022)
"""Half-sizes of one finger box, m (x: thickness across the jaw, y: width along the cable, z: length)."""
JAW_OPEN_HALF = 0.017
"""Distance of each finger's inner face from the gripper axis with open jaws, m (a 3.4 cm opening:
a small parallel gripper's stroke against a cable of at most 1.2 cm)."""
FINGERTIP_DEPTH = 0.006
"""How far the fingertips reach below the grasp point (the gripper frame's origin), m: the jaws
hold a cable lying on the table at its centre line with the fingertips above the table top."""
PALM_HALF = (0.03, 0.013, 0.008)
"""Half-sizes of the palm box above the fingers, m."""
ARM_RADIUS = 0.025
"""Radius of the vertical arm link above the palm, m."""
ARM_LENGTH = 0.25
"""Length of the arm link, m."""


def finger_x(inner_half: float) -> float:
    """Finger centre's distance from the gripper axis when its inner face is ``inner_half`` from
    it, m."""
    return inner_half + FINGER_HALF[0]


def palm_z() -> float:
    """Height of the palm centre above the grasp point, m."""
    return -FINGERTIP_DEPTH + 2 * FINGER_HALF[2] + PALM_HALF[2]


def arm_z() -> float:
    """Height of the arm link's centre above the grasp point, m."""
    return palm_z() + PALM_HALF[2] + ARM_LENGTH / 2


@dataclass(frozen=True)
class StaticScene:
    """The static obstacles a gripper can hit.

    Attributes:
        posts: (K, 2) post axes, table frame, m.
        radii: (K,) post radii, m.
        heights: (K,) post heights above the table, m.
        table_z: height of the table top, m.
    """

    posts: NDArray[np.float64]
    radii: NDArray[np.float64]
    heights: NDArray[np.float64]
    table_z: float = 0.0


def gripper_boxes(jaw_half: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The gripper's boxes (finger a, finger b, palm) in the gripper frame.

    Args:
        jaw_half: distance of the fingers' inner faces from the gripper axis, m.

    Returns:
        centres (3, 3) and half-sizes (3, 3), m (x across the jaw, y along it, z up).
    """
    fx, fy, fz = FINGER_HALF
    x = finger_x(jaw_half)
    centres = np.array(
        [[x, 0.0, -FINGERTIP_DEPTH + fz], [-x, 0.0, -FINGERTIP_DEPTH + fz], [0.0, 0.0, palm_z()]]
    )
    halves = np.array([FINGER_HALF, FINGER_HALF, PALM_HALF], dtype=float)
    return centres, halves


def _combine(horizontal: NDArray[np.float64], vertical: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed distance of two upright solids from their horizontal and vertical gaps."""
    both = (horizontal > 0) & (vertical > 0)
    return np.where(both, np.hypot(horizontal, vertical), np.maximum(horizontal, vertical))


def clearance(
    tcp: NDArray[np.floating],
    rot: float,
    jaw_half: float,
    scene: StaticScene,
    posts_only: bool = False,
) -> NDArray[np.float64]:
    """Smallest signed distance between the gripper and the static scene at each pose.

    Args:
        tcp: (T, 3) grasp-point positions, table frame, m.
        rot: yaw of the gripper frame, rad (constant along a motion).
        jaw_half: inner-face distance of the fingers from the gripper axis, m.
        scene: the posts and the table.
        posts_only: leave the table out (a pick closes its fingertips just above it).

    Returns:
        (T,) signed distance, m: negative where a gripper geom penetrates a post or the table.
    """
    p = np.asarray(tcp, dtype=float).reshape(-1, 3)
    c, s = np.cos(rot), np.sin(rot)
    centres, halves = gripper_boxes(jaw_half)
    # box centres in the table frame: (T, B, 3)
    off = np.stack(
        [
            c * centres[:, 0] - s * centres[:, 1],
            s * centres[:, 0] + c * centres[:, 1],
            centres[:, 2],
        ],
        axis=1,
    )
    box = p[:, None, :] + off[None, :, :]
    bottoms = box[..., 2] - halves[None, :, 2]  # (T, B)
    arm_bottom = p[:, 2] + arm_z() - ARM_LENGTH / 2
    best = np.minimum(bottoms.min(axis=1), arm_bottom) - scene.table_z
    if posts_only:
        best = np.full_like(best, np.inf)
    if scene.posts.size == 0:
        return best
    posts = np.asarray(scene.posts, dtype=float).reshape(-1, 2)
    tops = scene.table_z + np.asarray(scene.heights, dtype=float)
    radii = np.asarray(scene.radii, dtype=float)
    # boxes: post axis in each box's frame (T, B, K, 2)
    d = posts[None, None, :, :] - box[:, :, None, :2]
    local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
    q = np.abs(local) - halves[None, :, None, :2]
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    horizontal = outside + inside - radii[None, None, :]
    vertical = bottoms[:, :, None] - tops[None, None, :]
    best = np.minimum(best, _combine(horizontal, vertical).min(axis=(1, 2)))
    # arm link: an upright cylinder on the gripper axis
    axis_gap = np.linalg.norm(posts[None, :, :] - p[:, None, :2], axis=-1) - ARM_RADIUS - radii
    arm_vertical = arm_bottom[:, None] - tops[None, :]
    return np.minimum(best, _combine(axis_gap, arm_vertical).min(axis=1))


def clear_descent(
    xy: NDArray[np.floating],
    z_from: float,
    z_to: float,
    rot: float,
    jaw_half: float,
    scene: StaticScene,
    *,
    max_shift: float,
    tolerance: float,
    step: float = 0.002,
    directions: int = 16,
    along: NDArray[np.floating] | None = None,
) -> NDArray[np.float64] | None:
    """Where to put down what the jaws hold: the point nearest ``xy`` whose straight descent
    from ``z_from`` to ``z_to`` keeps the gripper clear of every post.

    ``xy`` itself when its descent is clear; otherwise the clearest of ``directions`` points on
    the smallest ring (radii ``step``, ``2 step``, ... up to ``max_shift``) that has a clear
    one; None when no point within ``max_shift`` does. A real arm's planner does the same with
    the fixtures' known positions before it lowers a cable, instead of feeling a finger land
    on a post top and letting go there.

    Args:
        xy: (2,) intended place, table frame, m.
        z_from, z_to: grasp-point heights at the start and end of the descent, m.
        rot, jaw_half, scene: as :func:`clearance`.
        max_shift: largest distance the place may move, m.
        tolerance: penetration the arm's collision detection allows, m.
        step: ring spacing, m.
        directions: points per ring.
        along: (2,) direction the place may move in (normalised here); None: any direction.
    """
    centre = np.asarray(xy, dtype=float).reshape(2)
    n_z = max(2, int(np.ceil(abs(z_from - z_to) / 0.001)) + 1)
    zs = np.linspace(z_from, z_to, n_z)
    if along is None:
        angles = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    else:
        a = float_array(along, "along", GeometryError)
        size = float(np.linalg.norm(a)) if a.shape == (2,) else 0.0
        if not (np.isfinite(size) and size > 0):
            raise GeometryError(f"along must be a finite non-zero (2,) direction, got {a!r:.60}")
        ring = (a / size)[None]
    rings = [np.zeros((1, 2))] + [r * ring for r in np.arange(step, max_shift + 1e-9, step)]
    for offsets in rings:
        cands = centre[None] + offsets
        poses = np.concatenate(
            [np.repeat(cands, n_z, axis=0), np.tile(zs, len(cands))[:, None]], axis=1
        )
        worst = clearance(poses, rot, jaw_half, scene, posts_only=True).reshape(-1, n_z).min(1)
        if worst.max() >= -tolerance:
            return cands[int(np.argmax(worst))]
    return None


__all__ = [
    "ARM_LENGTH",
    "ARM_RADIUS",
    "FINGERTIP_DEPTH",
    "FINGER_HALF",
    "JAW_OPEN_HALF",
    "PALM_HALF",
    "StaticScene",
    "arm_z",
    "clear_descent",
    "clearance",
    "finger_x",
    "gripper_boxes",
    "palm_z",
]
