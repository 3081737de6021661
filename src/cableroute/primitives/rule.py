"""The paper's rule-based baseline policy (Sec. V-B1), with one pair ``(c, d)`` for all scenarios.

Notation: ``p`` the step's fixture point, ``s`` its target sign, ``j`` the node closest to ``p``,
``t`` the unit cable direction at ``j`` (toward the loose end), ``n`` its left normal (``t``
turned +90 degrees). A fixture is left of the cable (``s = +1``) when the cable runs on the
fixture's ``-n`` side, so the cable must be brought to the side ``u = -s * n`` of the fixture.

* ``cross``: pick node ``j + c`` (toward the loose end, clamped to the chain, and beyond the
  node the other robot holds); place ``p + d * u`` (the paper's "d distance away from the
  relevant fixture along the desired direction").
* ``insert``: the same pick; place at the channel's centre (midpoint of the two posts) when the
  other post lies on the desired side, which is ``p + d' * u`` with ``d'`` half the post
  spacing (``d = 5 cm`` would overshoot a 4 cm channel and put the cable outside the other post);
  otherwise ``p + d * u``.
* ``stretch`` (the paper does not spell the rule out; ours): pick node ``k = j - c`` toward the
  fixed end (clamped to ``k >= 1``: node 0 is clamped; further back by what ``j + c`` overshoots
  the loose end, so the two grasps stay ``2c`` nodes apart). Place it *before* the fixture along the
  cable, ``q = p - a * t + e * u`` with ``a`` the arc length from node ``k`` to node ``j`` and a
  small offset ``e = min(d, w) / 2`` toward the target side (``w``: current fixture-to-cable
  distance). The held point is then on the fixture's line or slightly on the target side, so the
  subsequent cross/insert wraps the cable round the fixture; since ``e < w`` the straight cable
  from ``q`` to where it runs now still passes the fixture on its current side (the stretch does
  not cross it). To pull taut without over-stretching, ``q`` is drawn toward node 1 (the end of
  the clamped first edge) until its straight-line distance from node 1 is at most ``taut`` times
  the cable length between node 1 and node ``k``; with ``wrap_aware`` (default) the bound is the
  taut path from node 1 round the posts that the held span touches
  (:func:`~cableroute.primitives.reach.limit_to_reach`): cable wrapped round earlier fixtures
  needs more length than the straight line, and pulling it straight presses it on the post
  routed one step before.
* Steps *into a channel* (``along_axis=True``, the default; ours as well): both points lie on
  the channel's axis (:func:`~cableroute.primitives.base.channel_axis`, oriented along the
  route). The stretch holds node ``k`` on the axis a distance ``a`` before the channel centre
  (pulled in along the axis so the span to node 1 stays within ``taut``), the insert puts
  node ``j + c`` down ``b`` beyond the centre: the cable is laid straight through the gap. A
  side offset would hold the cable next to a post of a channel at an angle to the cable and
  press it on that post.
* Every pick moves to the nearest node where the open gripper comes down clear of the posts,
  their real radii and heights taken (:func:`~cableroute.primitives.base.clear_pick_node`), and
  never onto the clamped length (:func:`~cableroute.primitives.base.first_free_node`); every
  place point is kept :data:`~cableroute.primitives.base.GRIPPER_CLEARANCE` from the posts
  (pushed out radially; an insert's own channel excepted): jaws that come down on a post miss
  the cable, and a cable put down next to a post is pinched against it.

The measurements behind each of these rules are in docs/decisions.md ("The rule policy's
geometry").
"""

from __future__ import annotations

import numpy as np

from cableroute.core.errors import PrimitiveError
from cableroute.core.geometry import polyline_lengths
from cableroute.core.interfaces import PrimitiveAction, PrimitiveInput
from cableroute.core.spatial import project_onto_cable
from cableroute.core.types import PRIMITIVE_KINDS, PrimitiveKind
from cableroute.primitives.base import (
    cable_direction_at,
    channel_axis,
    channel_posts,
    clear_pick_node,
    keep_clear,
    left_normal,
    nearest_node,
    pick_span,
    pick_yaw_at,
    robot_for,
    setback_within,
)
from cableroute.primitives.reach import bound_stretch

MIN_SETBACK = 0.02
"""m: a stretch into a channel holds the cable at least this far before the channel centre."""


class RulePolicy:
    """Rule-based pick/place heuristic of the paper (``c = 5`` nodes, ``d = 0.05`` m).

    Args:
        c: node offset between the fixture's closest node and the pick node.
        d: distance from the fixture to the cross place point, m.
        taut: fraction of the available cable length a stretch may span (see module doc).
        along_axis: lay the cable along the channel axis for steps into a channel.
        beyond: with ``along_axis``, how far past the channel centre the insert puts the cable, m.
        wrap_aware: bound a stretch by the taut path round the posts the held span touches
            (:func:`~cableroute.primitives.reach.bound_stretch`), not only the straight line
            from node 1.
    """

    name = "rule"

    def __init__(
        self,
        c: int = 5,
        d: float = 0.05,
        taut: float = 0.9,
        along_axis: bool = True,
        beyond: float = 0.02,
        wrap_aware: bool = True,
    ) -> None:
        if int(c) != c or c < 1:
            raise ValueError(f"c must be a positive integer, got {c!r}")
        if not np.isfinite(d) or d <= 0.0:
            raise ValueError(f"d must be > 0 m, got {d!r}")
        if not 0.0 < taut <= 1.0:
            raise ValueError(f"taut must be in (0, 1], got {taut!r}")
        self.c = int(c)
        self.d = float(d)
        self.taut = float(taut)
        self.along_axis = bool(along_axis)
        self.beyond = float(beyond)
        self.wrap_aware = bool(wrap_aware)

    def __repr__(self) -> str:
        return (
            f"RulePolicy(c={self.c}, d={self.d}, taut={self.taut}, "
            f"along_axis={self.along_axis}, beyond={self.beyond}, wrap_aware={self.wrap_aware})"
        )

    def desired_side(self, inp: PrimitiveInput) -> np.ndarray:
        """(2,) unit vector from the fixture to where the cable must run: ``-s * n_left``."""
        j = nearest_node(inp.nodes, inp.target_xy)
        n = left_normal(cable_direction_at(inp.nodes, j))
        return -float(inp.step.target_sign) * n

    def act(self, inp: PrimitiveInput, kind: PrimitiveKind) -> PrimitiveAction:
        """Pick and place for ``kind`` serving ``inp.step`` (see module docstring)."""
        if kind not in PRIMITIVE_KINDS:
            raise PrimitiveError(f"unknown primitive kind {kind!r}; use one of {PRIMITIVE_KINDS}")
        info: dict = {"c": self.c, "d": self.d}
        axis = channel_axis(inp) if self.along_axis and inp.step.primitive == "insert" else None
        if axis is not None:
            return self._along_axis(inp, kind, *axis, info)
        return self._side_offset(inp, kind, info)

    def _side_offset(self, inp: PrimitiveInput, kind: PrimitiveKind, info: dict) -> PrimitiveAction:
        """The paper's rule: cross/insert place ``d`` to the desired side of the fixture."""
        nodes = inp.nodes
        last = nodes.shape[0] - 1
        p = inp.target_xy
        j = nearest_node(nodes, p)
        t = cable_direction_at(nodes, j)
        u = -float(inp.step.target_sign) * left_normal(t)
        info.update(closest_node=j, side=[float(u[0]), float(u[1])])
        if kind == "stretch":
            pick = int(np.clip(j - self._back(j, last), 1, last))
            s = polyline_lengths(nodes[:, :2])
            a = max(float(s[j] - s[pick]), inp.node_spacing)
            w = float(project_onto_cable(nodes, p[None, :]).distance[0])
            e = 0.5 * min(self.d, w)
            place = p - a * t + e * u
            # node 1 ends the clamped first edge: the cable can only leave the clamp from there
            anchor = nodes[1, :2]
            reach = self.taut * float(s[pick] - s[1])
            span = float(np.linalg.norm(place - anchor))
            if span > reach:
                place = anchor + (place - anchor) * (reach / span)
            info.update(setback=a, lateral=e, taut_clamped=bool(span > reach))
        else:
            pick = self._route_pick(inp, j, info)
            place = p + self.d * u
            if kind == "insert":
                sibling = self._sibling(inp)
                if sibling is not None and float(np.dot(inp.fixtures[sibling] - p, u)) > 0.0:
                    place = 0.5 * (p + inp.fixtures[sibling])
                    info["channel_centre"] = True
        return self._action(inp, kind, pick, place, info)

    def _along_axis(
        self,
        inp: PrimitiveInput,
        kind: PrimitiveKind,
        centre: np.ndarray,
        axis: np.ndarray,
        info: dict,
    ) -> PrimitiveAction:
        """Stretch or insert for a step into a channel: both points on the channel axis."""
        nodes = inp.nodes
        last = nodes.shape[0] - 1
        j = nearest_node(nodes, centre)
        on_axis = {"closest_node": j, "along_axis": True, "axis": [float(axis[0]), float(axis[1])]}
        if kind == "stretch":
            s = polyline_lengths(nodes[:, :2])
            place = None
            # node j - c first; nearer the channel when the clamp is too close for that node to
            # reach the axis with its span to node 1 taut
            for pick in range(max(j - self._back(j, last), 1), max(j - 1, 2)):
                a = max(float(s[j] - s[pick]), inp.node_spacing)
                reach = self.taut * float(s[pick] - s[1])
                back = setback_within(centre, -axis, a, nodes[1, :2], reach)
                if back is not None and back >= MIN_SETBACK:
                    place = centre - back * axis
                    info.update(on_axis, setback=back, taut_clamped=bool(back < a - 1e-9))
                    break
            if place is None:  # no node reaches the axis: the side-offset stretch instead
                return self._side_offset(inp, kind, info)
        else:
            pick = self._route_pick(inp, j, info)
            place = centre + self.beyond * axis
            info.update(on_axis)
        return self._action(inp, kind, pick, place, info)

    def _route_pick(self, inp: PrimitiveInput, j: int, info: dict) -> int:
        """Cross/insert pick: node ``j + c``, moved past the node robot 0 holds."""
        last = inp.nodes.shape[0] - 1
        pick = min(j + self.c, last)
        if inp.holder_xy is not None:
            held = nearest_node(inp.nodes, inp.holder_xy)
            if pick <= held:
                pick = min(held + 1, last)
                info["moved_past_holder"] = held
        return pick

    def _back(self, j: int, last: int) -> int:
        """Nodes from the fixture's nearest node back to the stretch pick: ``c``, plus what the
        cross/insert pick ``j + c`` loses at the loose end, so the two grasps stay ``2c`` nodes
        apart (a cross near the loose end otherwise over-stretches the short span between them:
        paper-1 seed 3, 14 %)."""
        return self.c + max(j + self.c - last, 0)

    @staticmethod
    def _sibling(inp: PrimitiveInput) -> int | None:
        """Index of the other post of the target's channel, if any."""
        others = [i for i in channel_posts(inp) if i != inp.step.fixture_index]
        return others[0] if others else None

    def _action(
        self, inp: PrimitiveInput, kind: PrimitiveKind, pick: int, place: np.ndarray, info: dict
    ) -> PrimitiveAction:
        """The action picking node ``pick`` (or the nearest node clear of the posts,
        :func:`~cableroute.primitives.base.clear_pick_node`), its place kept clear of the posts
        (the channel an insert lays the cable into excepted;
        :func:`~cableroute.primitives.base.keep_clear`)."""
        nodes = inp.nodes
        chosen = clear_pick_node(inp, pick, *pick_span(inp, kind))
        if chosen != pick:
            info["pick_moved_off_post"] = pick
            pick = chosen
        if kind == "stretch" and self.wrap_aware:
            # the held span runs round the posts it touches, not straight from node 1
            check = bound_stretch(inp, pick, place, self.taut)
            if check.clamped:
                place = check.place
                info["wrap_clamped"] = True
        ignore = channel_posts(inp) if kind == "insert" else ()
        place, moved = keep_clear(place, inp.fixtures, ignore=ignore)
        if moved:
            info["kept_clear"] = True
        return PrimitiveAction(
            kind=kind,
            robot=robot_for(kind),
            pick_xy=(float(nodes[pick, 0]), float(nodes[pick, 1])),
            pick_yaw=pick_yaw_at(nodes, pick),
            place_xy=(float(place[0]), float(place[1])),
            pick_node=pick,
            hold_after=kind == "stretch",
            info=info,
        )
