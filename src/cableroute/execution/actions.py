"""Run one primitive action on the robots: the single implementation of pick-move-place.

The executor, the simulated task (:class:`cableroute.sim.task.RoutingTask`) and through it the
Gym environment and the annotator all run primitives with these functions, so that every one of
them executes the same motions with the same heights.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cableroute.core.geometry import polyline_lengths
from cableroute.core.interfaces import GraspResult, PrimitiveAction, Robot
from cableroute.core.types import FixturePoint
from cableroute.primitives.base import nearest_node, setback_within

LIFTED_HEIGHT = 0.02
"""A cable point observed this high (centre line, m) rests on a post rather than on the table."""


def lifted_pick_height(
    nodes: NDArray[np.float64], pick_xy: Sequence[float], threshold: float = LIFTED_HEIGHT
) -> float | None:
    """The observed height of the cable at a pick point when it is lifted off the table.

    A cable can come to rest on a post top or lean on a post; a gripper that closes at table
    level then misses it. Returns the height of the node nearest ``pick_xy`` when it is above
    ``threshold`` (m), else None (the cable lies on the table: pick at table level).
    """
    pts = np.asarray(nodes, dtype=float)
    if pts.ndim != 2 or pts.shape[1] < 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        return None
    z = float(pts[nearest_node(pts, pick_xy), 2])
    return z if z > threshold else None


CARRY_CLEARANCE = 0.02
"""m: a cross or insert carries the cable at least this far above the top of every post its
pick-to-place path passes (the configured height is for the paper's 5 cm posts)."""

PASS_MARGIN = 0.03
"""m: a post within its radius plus this of the straight pick-to-place path is passed over."""


def carry_height(
    action: PrimitiveAction, lift_heights: Mapping[str, float], posts: Sequence[FixturePoint] = ()
) -> float | None:
    """The carrying height of an action: the configured one of its kind, raised for a cross or
    insert to :data:`CARRY_CLEARANCE` above the tallest post it passes (None: the robot's
    default)."""
    lift = lift_heights.get(action.kind)
    if action.kind == "stretch" or not posts:
        return lift
    a, b = np.asarray(action.pick_xy, float), np.asarray(action.place_xy, float)
    ab = b - a
    l2 = float(ab @ ab)
    tall = 0.0
    for post in posts:
        c = np.asarray(post.position, float)
        t = 0.0 if l2 < 1e-12 else float(np.clip((c - a) @ ab / l2, 0.0, 1.0))
        if float(np.linalg.norm(a + t * ab - c)) <= post.radius + PASS_MARGIN:
            tall = max(tall, post.height)
    need = tall + CARRY_CLEARANCE if tall else 0.0
    return max(lift, need) if lift is not None else (need or None)


GIVE_STEP = 0.03
"""m: when a carry stops on the wrist forces while the other arm holds the cable, the holding
arm moves this far along the pull it feels (compliant holding), and the carry goes on."""

GIVE_TRIES = 2
"""How many times the holding arm gives before the carry is left where it stopped."""

GIVE_TAUT = 0.97
"""A give keeps the holder within this fraction of the cable's length between the clamp and
the held node, straight-line, from the clamp's exit (the span behind the holder stays unstretched:
held 2-4 nodes from the clamp, a 3 cm give over-stretched that span)."""

GIVE_MIN_STEP = 0.005
"""m: a give the tether would cut shorter than this is not made."""

GIVE_MIN_PULL = 1.0
"""N: the holding arm gives only along a pull at least this strong (below, the reading's
direction is the sensor's noise)."""


@dataclass(frozen=True)
class ActionOutcome:
    """What executing one action did.

    Attributes:
        grasp: the pick's result.
        lifted_height: the observed cable height the jaws closed at (None: table level).
        gave: how far the holding arm moved in after the carry stopped on the wrist forces, m.
        shifted: how far the place moved off a post (``place_shifted`` of an arm that has it,
            :attr:`~cableroute.execution.config.ExecutionConfig.place_shift`), m.
    """

    grasp: GraspResult
    lifted_height: float | None = None
    gave: float = 0.0
    shifted: float = 0.0


def give_tether(
    nodes: NDArray[np.float64], holder_xy: Sequence[float], clamp_length: float = 0.0
) -> tuple[NDArray[np.float64], float]:
    """Where a give may take the holder: the clamp's exit (the point ``clamp_length`` along the
    cable from its fixed end) and :data:`GIVE_TAUT` times the cable's length from there to the
    node nearest ``holder_xy``, m (``nodes``: the cable as observed while the holder holds)."""
    xy = np.asarray(nodes, dtype=float)[:, :2]
    s = polyline_lengths(xy)
    j = nearest_node(xy, np.asarray(holder_xy, float)[:2])
    c = float(np.clip(clamp_length, 0.0, s[-1]))
    anchor = np.array([np.interp(c, s, xy[:, 0]), np.interp(c, s, xy[:, 1])])
    return anchor, GIVE_TAUT * max(float(s[j]) - c, 0.0)


def place_axis(
    action: PrimitiveAction,
    posts: Sequence[FixturePoint],
    target: str,
    holder_xy: Sequence[float] | None,
) -> NDArray[np.float64] | None:
    """The direction a cross's or insert's final place may move to clear the posts.

    An insert's: its channel's axis (normal to the line through the channel's posts),
    pointing away from the holding arm (past the channel, never back out of it); a cross's:
    from its post to the place. None for a stretch, a place that is held after, an unknown
    ``target`` (a fixture point's name) or a degenerate geometry.
    """
    if action.kind == "stretch" or action.hold_after:
        return None
    point = next((p for p in posts if p.name == target), None)
    if point is None:
        return None
    place = np.asarray(action.place_xy, dtype=float)[:2]
    if action.kind == "insert":
        pair = [np.asarray(p.position, float) for p in posts if p.fixture == point.fixture]
        if len(pair) != 2:
            return None
        gap = pair[1] - pair[0]
        centre = (pair[0] + pair[1]) / 2
        axis = np.array([-gap[1], gap[0]])
        ref = centre - np.asarray(holder_xy, float)[:2] if holder_xy is not None else place - centre
        if float(axis @ ref) < 0:
            axis = -axis
    else:
        axis = place - np.asarray(point.position, dtype=float)
    size = float(np.linalg.norm(axis))
    return axis / size if np.isfinite(size) and size > 1e-6 else None


def give_and_carry_on(
    robots: Sequence[Robot],
    mover: int,
    place_xy: Sequence[float],
    lift: float | None,
    tether: tuple[NDArray[np.float64], float] | None = None,
    along: NDArray[np.float64] | None = None,
) -> float:
    """After robot ``mover``'s carry stopped on its wrist forces while another arm holds the
    cable: that arm yields :data:`GIVE_STEP` along the force its own wrist feels (the pull of
    the span between the two grasps), then the carry goes on to ``place_xy``; at most
    :data:`GIVE_TRIES` times. Returns the distance given, m (0: nothing to do).

    The paper's holding arm keeps still, and a tension stop leaves the cable short of its
    place (failure mode B); pulling on instead over-stretches it (mode A). Moving the holder
    in gives the carrying arm the length it lacks, at the cost of the held span's grip on the
    fixture before it (docs/decisions.md, "The holding arm gives").

    ``tether``: (anchor, radius) from :func:`give_tether`; a give never takes the holder
    further than ``radius`` from ``anchor`` (or than it already is), and one shorter than
    :data:`GIVE_MIN_STEP` is not made. None: no such bound. ``along``: as for
    :func:`execute_action`'s place.
    """
    robot = robots[mover]
    gave = 0.0
    for _ in range(GIVE_TRIES):
        holders = _holders(robots, mover)
        if not (robot.holding and robot.safety_stopped and robot.stop_reason == "force"):
            break
        if not holders:
            break
        holder = holders[0]
        pull = np.asarray(holder.wrist_force(), dtype=float)[:2]
        size = float(np.linalg.norm(pull))
        if not (np.isfinite(size) and size >= GIVE_MIN_PULL):
            break
        here = np.asarray(holder.position, dtype=float)
        step = GIVE_STEP
        if tether is not None:
            anchor, radius = tether
            reach = max(float(radius), float(np.linalg.norm(here[:2] - anchor)))
            step = setback_within(here[:2], pull / size, GIVE_STEP, anchor, reach) or 0.0
            if step < GIVE_MIN_STEP:
                break
        to = here[:2] + step * pull / size
        holder.move(np.array([[to[0], to[1], here[2]]]))
        gave += step
        _place(robot, place_xy, lift, along)
    return gave


def _holders(robots: Sequence[Robot], mover: int) -> list[Robot]:
    """The arms other than ``mover`` that hold the cable now."""
    return [r for i, r in enumerate(robots) if i != mover and r.holding]


def _place(
    robot: Robot, xy: Sequence[float], lift: float | None, along: NDArray[np.float64] | None
) -> None:
    """``robot.place``; the ``along`` direction only for an arm given one (axis place shift)."""
    if along is None:
        robot.place(float(xy[0]), float(xy[1]), lift)
    else:
        robot.place(float(xy[0]), float(xy[1]), lift, along=along)  # type: ignore[call-arg]


def execute_action(
    robots: Sequence[Robot],
    action: PrimitiveAction,
    nodes: NDArray[np.float64],
    lift_heights: Mapping[str, float],
    posts: Sequence[FixturePoint] = (),
    give: bool = False,
    clamp_length: float = 0.0,
    shift_target: str | None = None,
) -> ActionOutcome:
    """Pick, carry and place one action with robot ``action.robot``.

    Args:
        robots: the two robots.
        action: the primitive action (table frame, m).
        nodes: (N, 3) the cable nodes the action was chosen on (for the lifted-cable pick).
        lift_heights: carrying height of each primitive kind, m.
        posts: the fixture points (a cross/insert is carried over the tallest it passes,
            :func:`carry_height`).
        give: a cross/insert whose carry stops on the wrist forces while the other arm holds
            makes that arm give (:func:`give_and_carry_on`; force-limited arms), tethered to
            the clamp (:func:`give_tether`).
        clamp_length: the clamped length at the cable's fixed end, m (for the tether).
        shift_target: the step's fixture point, for an arm whose places move only along an
            axis (``place_shift_mode="axis"``): the final place of a cross or insert is given
            :func:`place_axis`'s direction. None: no direction is given.

    Returns:
        The grasp result and the pick height used; on a failed grasp nothing else moved.
    """
    robot = robots[action.robot]
    lift = carry_height(action, lift_heights, posts)
    x, y = action.pick_xy
    height = lifted_pick_height(nodes, action.pick_xy)
    if height is None:  # on the table: the plain call every Robot implementation takes
        grasp = robot.pick(x, y, action.pick_yaw, lift)
    else:
        grasp = robot.pick(x, y, action.pick_yaw, lift, height=height)
    if not grasp.success:
        return ActionOutcome(grasp, height)
    along = None
    if shift_target is not None:
        holding = _holders(robots, action.robot)
        holder_xy = np.asarray(holding[0].position)[:2] if holding else None
        along = place_axis(action, posts, shift_target, holder_xy)
    _place(robot, action.place_xy, lift, along)
    shifted = float(getattr(robot, "place_shifted", 0.0))
    gave = 0.0
    holders = _holders(robots, action.robot)  # after the carry: a grasp may have slipped
    if give and holders and not action.hold_after:
        tether = give_tether(nodes, np.asarray(holders[0].position)[:2], clamp_length)
        gave = give_and_carry_on(robots, action.robot, action.place_xy, lift, tether, along)
    if action.hold_after:
        robot.hold()
    return ActionOutcome(grasp, height, gave, shifted)


def release_all(
    robots: Sequence[Robot],
    settle: Callable[[float], None] | None = None,
    settle_time: float = 0.0,
) -> None:
    """Both robots let go (the route robot first), then the cable settles ``settle_time`` s
    (``settle`` advances the simulation; None on a real rig, where time passes by itself)."""
    for robot in reversed(tuple(robots)):
        if robot.holding:
            robot.release()
    if settle is not None:
        settle(settle_time)
