"""The primitive interface every policy implements (rule-based, regression, heatmap).

Paper protocol (Sec. IV-C1): for each planned :class:`~cableroute.core.planning.Step`,

1. robot 0 (:data:`STRETCH_ROBOT`) performs ``stretch`` and keeps holding the cable at its
   place point (``hold_after=True``); *stretch* does not change the spatial state;
2. robot 1 (:data:`ROUTE_ROBOT`) performs ``cross`` (single post) or ``insert`` (channel post),
   which flips the side of the step's fixture point;
3. both robots release.

Each primitive is one vertical pick, move, vertical place. A policy maps a
:class:`PrimitiveInput` and a primitive kind to a :class:`PrimitiveAction`; only the horizontal
pick and place points are chosen, heights are the executor's business. The pick yaw comes from
the estimated cable direction at the pick point (paper Sec. IV-C2), see :func:`pick_yaw_at`.

All coordinates are in the table frame (x right, y away, z up), metres and radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import PrimitiveError
from cableroute.core.geometry import polyline_lengths, tangents
from cableroute.core.gripper import (
    FINGERTIP_DEPTH,
    JAW_OPEN_HALF,
    StaticScene,
    clearance,
)
from cableroute.core.interfaces import PrimitiveAction, PrimitiveInput
from cableroute.core.planning import Step
from cableroute.core.types import PRIMITIVE_KINDS, PrimitiveKind

STRETCH_ROBOT = 0
"""The robot that stretches and then holds the cable."""
ROUTE_ROBOT = 1
"""The robot that crosses / inserts while the other one holds."""


def step_primitives(step: Step) -> tuple[PrimitiveKind, ...]:
    """The primitives executed for one planned step, in order: ``("stretch", "cross")`` etc."""
    return ("stretch", step.primitive) if step.stretch_first else (step.primitive,)


def robot_for(kind: PrimitiveKind) -> int:
    """Which robot performs a primitive of this kind in the paper's protocol."""
    if kind not in PRIMITIVE_KINDS:
        raise PrimitiveError(f"unknown primitive kind {kind!r}; use one of {PRIMITIVE_KINDS}")
    return STRETCH_ROBOT if kind == "stretch" else ROUTE_ROBOT


def _xy_nodes(nodes: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(nodes, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] not in (2, 3) or arr.shape[0] < 2:
        raise PrimitiveError(f"cable nodes must have shape (N>=2, 2|3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PrimitiveError("cable nodes contain NaN or inf")
    return arr[:, :2]


def nearest_node(nodes: ArrayLike, xy: Sequence[float] | NDArray[np.floating]) -> int:
    """Index of the node nearest to a point in the horizontal plane.

    Args:
        nodes: (N, 2|3) cable nodes, table frame, m.
        xy: (2,) point, table frame, m.

    Returns:
        Node index in 0..N-1 (the first one on ties).
    """
    pts = _xy_nodes(nodes)
    p = np.asarray(xy, dtype=np.float64).reshape(-1)[:2]
    return int(np.argmin(np.linalg.norm(pts - p, axis=1)))


def cable_direction_at(nodes: ArrayLike, index: int) -> NDArray[np.float64]:
    """(2,) unit direction of the cable at a node, toward the loose end (central differences)."""
    pts = _xy_nodes(nodes)
    if not 0 <= index < pts.shape[0]:
        raise PrimitiveError(f"node index {index} outside 0..{pts.shape[0] - 1}")
    t = tangents(pts)[index]
    if np.linalg.norm(t) < 1e-12:
        # Coincident neighbours: fall back to the overall chord direction.
        chord = pts[-1] - pts[0]
        t = chord / max(np.linalg.norm(chord), 1e-12)
    return t


def left_normal(direction: NDArray[np.floating]) -> NDArray[np.float64]:
    """(2,) the direction turned +90 degrees about +z (points to the left of the cable)."""
    return np.array([-direction[1], direction[0]], dtype=np.float64)


def pick_yaw_at(nodes: ArrayLike, index: int) -> float:
    """Gripper yaw for picking the cable at node ``index``.

    The yaw is the angle of the cable direction at the node, about +z from +x (paper Sec.
    IV-C2: "the yaw angle is the same as the estimated cable direction"): the gripper's x axis
    is along the cable, so its parallel jaws close along the gripper's y axis, perpendicular to
    the cable. A parallel-jaw gripper is symmetric under a half turn, so the yaw is wrapped to
    [-pi/2, pi/2) to avoid needless wrist rotation.

    Args:
        nodes: (N, 2|3) cable nodes ordered from the fixed end, table frame, m.
        index: node index.

    Returns:
        Yaw in radians, in [-pi/2, pi/2).
    """
    t = cable_direction_at(nodes, index)
    yaw = float(np.arctan2(t[1], t[0]))
    return float((yaw + np.pi / 2.0) % np.pi - np.pi / 2.0)


def channel_posts(inp: PrimitiveInput) -> tuple[int, ...]:
    """Indices of the posts of the step's channel, in spatial-state order (empty for a single)."""
    me = inp.target_point
    if me.kind != "channel":
        return ()
    return tuple(
        i
        for i, q in enumerate(inp.fixture_points)
        if q.kind == "channel" and q.fixture == me.fixture
    )


def channel_axis(inp: PrimitiveInput) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(centre, unit axis) of the target's channel, the axis pointing along the route.

    The route comes from the previous fixture point in spatial-state order (the fixed end's side
    for the first one), so ``centre - a * axis`` lies before the channel and ``centre + b * axis``
    beyond it. None when the target is a single post.
    """
    k = inp.step.fixture_index
    others = [i for i in channel_posts(inp) if i != k]
    if not others:
        return None
    p, q = inp.fixtures[k], inp.fixtures[others[0]]
    centre = 0.5 * (p + q)
    across = (q - p) / max(float(np.linalg.norm(q - p)), 1e-9)
    axis = np.array([-across[1], across[0]])
    first = min(k, others[0])
    before = inp.fixtures[first - 1] if first > 0 else inp.nodes[0, :2]
    if float(np.dot(axis, centre - before)) < 0.0:
        axis = -axis
    return centre, axis


GRIPPER_CLEARANCE = 0.03
"""m: a place point keeps this far from every post centre it does not go between (post radius
1 cm + cable radius + a closed finger + margin): a cable held or put down next to a post is
pinched against it (measurements: docs/decisions.md, "The rule policy's geometry")."""


def keep_clear(
    place: ArrayLike,
    fixtures: ArrayLike,
    clearance: float = GRIPPER_CLEARANCE,
    ignore: Sequence[int] = (),
) -> tuple[NDArray[np.float64], bool]:
    """The point nearest ``place`` outside every post's ``clearance`` disc (posts in ``ignore``
    excepted: a channel the cable is laid into); returns (point, whether it moved).

    Candidates are the radial projections onto each disc's rim and the rims' pairwise
    intersections (a point squeezed between two posts leaves sideways).
    """
    pt = np.asarray(place, dtype=float).reshape(2)
    fx = np.asarray(fixtures, dtype=float).reshape(-1, 2)
    skip = set(ignore)
    posts = fx[[i for i in range(fx.shape[0]) if i not in skip]]
    r = clearance - 1e-9

    def clear(q: NDArray[np.float64]) -> bool:
        return posts.size == 0 or bool(np.all(np.linalg.norm(posts - q, axis=1) >= r))

    if clear(pt):
        return pt.copy(), False
    cands = []
    for c in posts:
        off = pt - c
        dist = float(np.linalg.norm(off))
        cands.append(c + clearance * (off / dist if dist > 1e-9 else np.array([1.0, 0.0])))
    for i in range(len(posts)):
        for k in range(i + 1, len(posts)):
            d = float(np.linalg.norm(posts[k] - posts[i]))
            if 1e-9 < d < 2.0 * clearance:
                mid = 0.5 * (posts[i] + posts[k])
                ex = (posts[k] - posts[i]) / d
                h = math.sqrt(clearance * clearance - 0.25 * d * d) + 1e-6
                cands += [mid + h * np.array([-ex[1], ex[0]]), mid - h * np.array([-ex[1], ex[0]])]
    ok = [q for q in cands if clear(q)]
    if not ok:  # boxed in by posts: leave it to the physics rather than jump far
        return pt.copy(), False
    best = min(ok, key=lambda q: float(np.linalg.norm(q - pt)))
    return best, True


PICK_MARGIN = 0.004
"""m: the open gripper at the bottom of a pick keeps this far from every post (the estimated
nodes' error); nearer, its descent may stop on the post (failure mode C)."""


def _post_scene(inp: PrimitiveInput) -> StaticScene:
    """The posts of ``inp`` as obstacles for the gripper (their real radii and heights)."""
    return StaticScene(
        np.asarray(inp.fixtures, dtype=float).reshape(-1, 2),
        np.array([p.radius for p in inp.fixture_points], dtype=float),
        np.array([p.height for p in inp.fixture_points], dtype=float),
    )


def pick_clearance(inp: PrimitiveInput, node: int, scene: StaticScene | None = None) -> float:
    """Smallest distance, m, between the open gripper (fingers, palm, arm link;
    :mod:`cableroute.core.gripper`) at the bottom of a pick at ``node`` and the posts (their
    real radii and heights; ``scene``: them, built once by the caller): negative where the
    descent would run into a post."""
    pts = inp.nodes
    z = max(float(pts[node, 2]), float(inp.cable_radius), FINGERTIP_DEPTH + 0.001)
    tcp = np.array([[pts[node, 0], pts[node, 1], z]])
    rot = pick_yaw_at(pts, node) - math.pi / 2  # the jaw closes across the cable
    scene = _post_scene(inp) if scene is None else scene
    return float(clearance(tcp, rot, JAW_OPEN_HALF, scene, posts_only=True)[0])


def clear_pick_node(inp: PrimitiveInput, node: int, lo: int = 1, hi: int | None = None) -> int:
    """The node in ``lo..hi`` nearest ``node`` (in index) where the open jaws descend
    :data:`PICK_MARGIN` clear of every post (:func:`pick_clearance`): jaws that come down on a
    post stop there and miss the cable. With no node clear, the one with the most clearance
    (nearest ``node`` on ties)."""
    last = inp.nodes.shape[0] - 1
    hi = last if hi is None else min(hi, last)
    lo = max(lo, 0)
    if len(inp.fixture_points) == 0 or lo > hi:
        return node
    scene = _post_scene(inp)
    gaps: dict[int, float] = {}
    for step in range(inp.nodes.shape[0]):
        for k in (node - step, node + step) if step else (node,):
            if lo <= k <= hi:
                gaps[k] = pick_clearance(inp, k, scene)
                if gaps[k] >= PICK_MARGIN:
                    return int(k)
    if not gaps:
        return node
    return int(max(gaps, key=lambda k: (gaps[k], -abs(k - node))))


CLAMP_GRIP_MARGIN = 0.006
"""m: a pick stays this far along the cable beyond the clamped length (the estimate's error):
jaws that close over the clamped edge hold nothing they can move. The jaws take the cable
where it crosses their centre, so their width needs no room."""


def first_free_node(inp: PrimitiveInput) -> int:
    """The first node a gripper may grasp: :data:`CLAMP_GRIP_MARGIN` beyond
    ``inp.clamp_length`` along the cable from the fixed end (at least node 1)."""
    s = polyline_lengths(np.asarray(inp.nodes, dtype=float)[:, :2])
    need = float(inp.clamp_length) + CLAMP_GRIP_MARGIN if inp.clamp_length > 0 else 0.0
    free = np.nonzero(s >= need)[0]
    k = int(free[0]) if free.size else s.shape[0] - 1
    return int(min(max(k, 1), s.shape[0] - 1))


ROUTE_ROOM = 0.16
"""m of cable a stretch leaves between its grasp and the loose end (``pick_span(...,
leave_room=True)``): the cross/insert that follows grasps beyond the target and lifts the cable
to its carrying height, which needs cable between the two grasps (the rule keeps its ``2c``
nodes apart anyway). Measurements: docs/decisions.md, "Grasp span of the learned policies"."""


ROUTE_GAP = 0.13
"""m: with ``leave_room``, a cross/insert grasps at least this far beyond the holder along the
cable (or at the loose end): lifting the cable to the carrying height needs cable between the
two grasps. Measurements: docs/decisions.md, "Grasp span of the learned policies"."""


def pick_span(
    inp: PrimitiveInput, kind: PrimitiveKind, leave_room: bool = False
) -> tuple[int, int]:
    """Nodes ``lo..hi`` a pick of ``kind`` may take, never on the clamped length
    (:func:`first_free_node`): a stretch holds the cable between the clamp and the target (up to
    the node before the target's nearest; with ``leave_room``, also
    :data:`ROUTE_ROOM` before the loose end), a cross/insert picks it beyond the holder (with
    ``leave_room``, :data:`ROUTE_GAP` beyond it, or at the loose end)."""
    last = inp.nodes.shape[0] - 1
    lo = first_free_node(inp)
    if kind == "stretch":
        hi = max(nearest_node(inp.nodes, inp.target_xy) - 1, lo)
        if leave_room:
            room = int(math.ceil(ROUTE_ROOM / max(float(inp.node_spacing), 1e-6) - 1e-9))
            hi = max(min(hi, last - room), lo)
        return lo, hi
    if inp.holder_xy is not None:
        gap = 1
        if leave_room:
            gap = max(int(math.ceil(ROUTE_GAP / max(float(inp.node_spacing), 1e-6) - 1e-9)), 1)
        return max(min(nearest_node(inp.nodes, inp.holder_xy) + gap, last), lo), last
    return lo, last


def setback_within(
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    wanted: float,
    anchor: NDArray[np.float64],
    reach: float,
) -> float | None:
    """The ``t >= 0`` nearest ``wanted`` with ``|start + t * direction - anchor| <= reach``, or
    None when no such ``t`` exists: how far back along a channel axis a held point may go with
    the span to the clamp taut, not stretched."""
    rel = start - anchor
    b = float(rel @ direction)
    c = float(rel @ rel) - reach * reach
    disc = b * b - c
    if disc < 0.0:
        return None
    lo, hi = max(-b - math.sqrt(disc), 0.0), -b + math.sqrt(disc)
    if hi < lo:
        return None
    return float(np.clip(wanted, lo, hi))


RETRY_NODE_SHIFTS = (3, -3, 6, -6)
"""Nodes a repeated pick moves along the cable on the 1st, 2nd, ... retry of a failed step."""

RETRY_PLACE_SCALES = (0.7, 1.3, 0.5, 1.5)
"""Factor on a repeated place's offset from its fixture on the 1st, 2nd, ... retry."""

RETRY_SAME = 0.015
"""m: an action whose pick and place both lie this close to a failed one repeats it."""


def repeats(action: PrimitiveAction, failed: Sequence[PrimitiveAction]) -> bool:
    """Whether ``action`` would repeat one of ``failed`` (same kind, pick and place within
    :data:`RETRY_SAME`)."""
    pick, place = np.asarray(action.pick_xy), np.asarray(action.place_xy)
    return any(
        f.kind == action.kind
        and float(np.linalg.norm(pick - np.asarray(f.pick_xy))) < RETRY_SAME
        and float(np.linalg.norm(place - np.asarray(f.place_xy))) < RETRY_SAME
        for f in failed
    )


def with_pick_at(
    action: PrimitiveAction, inp: PrimitiveInput, node: int, **changes: Any
) -> PrimitiveAction:
    """``action`` with its pick moved onto estimated node ``node`` (position and gripper yaw
    there); ``changes`` are further fields to replace (``place_xy``, ``info``)."""
    j = int(node)
    return replace(
        action,
        pick_xy=(float(inp.nodes[j, 0]), float(inp.nodes[j, 1])),
        pick_yaw=pick_yaw_at(inp.nodes, j),
        pick_node=j,
        **changes,
    )


def vary_action(action: PrimitiveAction, inp: PrimitiveInput, attempt: int) -> PrimitiveAction:
    """A variation of an action that already failed on the same step (``attempt`` >= 1).

    The pick moves :data:`RETRY_NODE_SHIFTS` nodes along the cable (within the primitive's
    :func:`pick_span`, then to the nearest node whose open jaws clear the posts,
    :func:`clear_pick_node`) and the place's offset from the step's fixture is scaled by
    :data:`RETRY_PLACE_SCALES` (a shorter place pulls less, a longer one crosses further), kept
    clear of the other posts; ``info["retry"]`` says what changed. A re-planned step then never
    repeats the motion that failed.
    """
    k = (max(int(attempt), 1) - 1) % len(RETRY_NODE_SHIFTS)
    lo, hi = pick_span(inp, action.kind)
    j = int(np.clip(action.pick_node + RETRY_NODE_SHIFTS[k], lo, max(lo, hi)))
    j = clear_pick_node(inp, j, lo, max(lo, hi))
    target = inp.target_xy
    place = target + RETRY_PLACE_SCALES[k] * (np.asarray(action.place_xy) - target)
    ignore = channel_posts(inp) if action.kind == "insert" else ()
    place, _ = keep_clear(place, inp.fixtures, ignore=ignore)
    info = {
        **action.info,
        "retry": {
            "attempt": int(attempt),
            "node_shift": j - action.pick_node,
            "place_scale": RETRY_PLACE_SCALES[k],
        },
    }
    return with_pick_at(action, inp, j, place_xy=(float(place[0]), float(place[1])), info=info)
