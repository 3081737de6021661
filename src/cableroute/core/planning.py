"""Planning over spatial states (paper Sec. IV-B): which fixture to flip, in which order.

The planning graph has one vertex per sign vector ``s in {-1, +1}^K`` and an edge between two
vectors that differ in exactly one entry (one *cross* or *insert* changes the side of one fixture
point; footnote 1 of the paper). A shortest path from ``current`` to ``goal`` therefore flips
each differing entry exactly once, and its length is their Hamming distance; the shortest paths
differ only in the order of the flips. Like the paper, we pick the order "from the cable's fixed
end to the tail": flips are sorted by the fixture's rank in the *routing order*. This needs no
search and no enumeration of the ``2^K`` vertices: :func:`plan_route` costs O(K log K) (one
sort) plus the size of the plan it returns. :func:`search_path` is a plain breadth-first search
over the graph, kept for documentation and for checking the closed form on small K.

Routing order (:func:`routing_order`):

* default: *scenario order*. A scenario file lists its fixtures in the order the goal cable
  passes them, from the fixed end to the loose end (a channel contributes its ``.left`` post then
  its ``.right`` post). This is the order of the goal route, which is what "from the fixed end"
  means once the cable is routed, and it does not change as the cable moves.
* alternative (``nodes`` given): the order in which the *current* cable passes the fixtures: the
  arc length, from the fixed end, of the closest point of the cable polyline to each fixture.
  Fixtures the cable does not reach (closest point at the loose end) come after the reached ones,
  nearest to the loose end first.

Re-planning after a failed or unexpected primitive is calling :func:`plan_route` again with the
newly observed state.

Feasibility (:func:`validate_goal`, given the cable as a :class:`CableReach`): the least cable a
goal needs is its clamped first edge, the taut route past the posts in routing order round
their surfaces (:func:`goal_route`, tangent segments and arcs of
:mod:`cableroute.core.route_geometry`) and a short tail past the last post; a goal that needs
more than the cable's length is refused with a :class:`PlanningError` naming both lengths.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from cableroute.core.errors import PlanningError
from cableroute.core.route_geometry import RouteGeometryError, TautRoute, taut_route
from cableroute.core.spatial import SpatialState, project_onto_cable, sign_word
from cableroute.core.types import FixturePoint

SAME_POSITION_TOL = 1e-4
"""Two fixture points closer than this (m) are the same post."""


@dataclass(frozen=True)
class Step:
    """One edge of the plan: flip the side of one fixture point.

    Attributes:
        index: 0-based position of the step in the plan.
        fixture: name of the fixture point (``FixturePoint.name``).
        fixture_index: position of that point in the state vector.
        primitive: ``"cross"`` (single post) or ``"insert"`` (a post of a channel).
        target_sign: sign of the point after the step (+1 = left of the cable).
        state_before: (K,) spatial state before the step.
        state_after: (K,) spatial state after the step (differs in ``fixture_index`` only).
        stretch_first: whether a *stretch* (robot 0, then holding) precedes the primitive.
    """

    index: int
    fixture: str
    fixture_index: int
    primitive: Literal["cross", "insert"]
    target_sign: int
    state_before: tuple[int, ...]
    state_after: tuple[int, ...]
    stretch_first: bool = True

    def describe(self) -> str:
        """One line, e.g. ``"1. stretch + cross  F2  right -> left"``."""
        action = f"stretch + {self.primitive}" if self.stretch_first else self.primitive
        before = sign_word(self.state_before[self.fixture_index])
        return (
            f"{self.index + 1}. {action}  {self.fixture}  {before} -> {sign_word(self.target_sign)}"
        )


@dataclass(frozen=True)
class Plan:
    """A shortest sequence of single flips from ``start`` to ``goal``.

    Attributes:
        steps: the steps, in execution order.
        start: (K,) spatial state the plan starts from.
        goal: (K,) goal spatial state.
        order: (K,) fixture indices in routing order (fixed end first) used to order the flips.
    """

    steps: tuple[Step, ...]
    start: tuple[int, ...]
    goal: tuple[int, ...]
    order: tuple[int, ...]

    def __len__(self) -> int:
        return len(self.steps)

    @property
    def states(self) -> tuple[tuple[int, ...], ...]:
        """The visited states: ``start``, then the state after each step."""
        return (self.start, *(s.state_after for s in self.steps))

    def describe(self) -> str:
        """Human-readable plan, one line per step."""
        if not self.steps:
            return "0 steps: the cable is already in the goal spatial state"
        return "\n".join(s.describe() for s in self.steps)


def primitive_for(point: FixturePoint) -> Literal["insert", "cross"]:
    """The primitive that flips a fixture point's sign: insert into a channel, cross a post."""
    return "insert" if point.kind == "channel" else "cross"


def _as_signs(values: SpatialState | ArrayLike, k: int, what: str) -> NDArray[np.int8]:
    if isinstance(values, SpatialState):
        arr = np.asarray(values.signs)
    else:
        seq = list(np.asarray(values, dtype=object).ravel()) if np.ndim(values) else None
        if seq is None:
            raise PlanningError(f"{what} must be a sequence of +1/-1, got {values!r}")
        bad = [v for v in seq if isinstance(v, (bool, np.bool_, str)) or v not in (1, -1)]
        if bad:
            raise PlanningError(f"{what} values must be +1 or -1, got {bad[0]!r}")
        arr = np.array([int(v) for v in seq])
    if arr.shape != (k,):
        raise PlanningError(f"{what} has {arr.size} entries but there are {k} fixture points")
    return arr.astype(np.int8)


def _check_order(order: Sequence[int], k: int) -> NDArray[np.intp]:
    arr = np.asarray(order)
    try:
        ok = arr.shape == (k,) and np.array_equal(np.sort(arr), np.arange(k))
    except TypeError:  # None among the indices
        ok = False
    if not ok:
        raise PlanningError(f"order must be a permutation of 0..{k - 1}, got {list(order)}")
    return arr.astype(np.intp)


FIXTURE_KINDS = ("single", "channel")


def _point_list(fixture_points: object) -> list[FixturePoint]:
    """``fixture_points`` as a list (each point is checked by :func:`_positions`).

    Raises:
        PlanningError: ``fixture_points`` is not a sequence (None, a number, one point, text).
    """
    if isinstance(fixture_points, str | bytes | dict) or not hasattr(fixture_points, "__iter__"):
        raise PlanningError(
            "fixture_points must be a sequence of FixturePoint (scenario.fixture_points()), "
            f"got {type(fixture_points).__name__}"
        )
    return list(fixture_points)  # type: ignore[call-overload]


def _positions(points: Sequence[FixturePoint]) -> NDArray[np.float64]:
    """(K, 2) positions of fixture points, each checked: a finite (x, y), a finite radius
    >= 0 and a known kind (a NaN position reached scipy's KD-tree, a NaN radius the route
    geometry, with their own messages).

    Raises:
        PlanningError: naming the first bad fixture point.
    """
    rows = []
    for i, p in enumerate(points):
        name = getattr(p, "name", None)
        label = f"fixture point {name}" if isinstance(name, str) else f"fixture point #{i}"
        if not all(hasattr(p, a) for a in ("name", "position", "radius", "kind")):
            raise PlanningError(f"{label}: expected a FixturePoint, got {p!r:.60}")
        try:
            xy = np.asarray(p.position, dtype=float)
        except (TypeError, ValueError):
            xy = np.full(0, np.nan)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise PlanningError(f"{label}: position must be finite (x, y), got {p.position!r:.60}")
        radius = p.radius
        if (
            isinstance(radius, bool)
            or not isinstance(radius, int | float | np.integer | np.floating)
            or not (np.isfinite(radius) and radius >= 0)
        ):
            raise PlanningError(f"{label}: radius must be a finite number >= 0, got {radius!r:.40}")
        if p.kind not in FIXTURE_KINDS:
            raise PlanningError(f"{label}: kind must be 'single' or 'channel', got {p.kind!r:.40}")
        rows.append(xy)
    return np.array(rows, dtype=float).reshape(len(rows), 2)


def _check_reach(reach: CableReach) -> None:
    """Refuse a cable whose length check would compare against NaN or a negative length.

    Raises:
        PlanningError: naming the field.
    """
    if not isinstance(reach, CableReach):
        raise PlanningError(f"reach must be a CableReach, got {type(reach).__name__}")
    for name, low in (("length", None), ("radius", 0.0), ("clamp_length", 0.0), ("min_tail", 0.0)):
        v = getattr(reach, name)
        try:
            ok = not isinstance(v, bool) and (
                float(v) > 0.0 if low is None else (np.isfinite(float(v)) and float(v) >= low)
            )
        except (TypeError, ValueError):
            ok = False
        if not ok:
            need = "a positive number of metres" if low is None else "finite metres >= 0"
            raise PlanningError(f"cable {name} must be {need}, got {v!r:.40}")


def routing_order(
    fixture_points: Sequence[FixturePoint],
    *,
    nodes: ArrayLike | None = None,
    fixed_end: Sequence[float] | None = None,
) -> list[int]:
    """Fixture-point indices in routing order, fixed end first (see module docstring).

    Args:
        fixture_points: the K fixture points, in spatial-state (scenario) order.
        nodes: optional (N, 2|3) current cable nodes, table frame, m. If given, order by the
            arc length of each fixture's closest point on this cable; unreached fixtures last,
            nearest to the loose end first.
        fixed_end: optional (x, y[, heading]) of the clamp. With ``nodes``: the chain is reversed
            if its last node is nearer the clamp than its first. Without ``nodes``: order by
            straight-line distance from the clamp (a rough order for a cable not yet seen).

    Returns:
        K indices; ties keep scenario order.
    """
    fixture_points = _point_list(fixture_points)
    k = len(fixture_points)
    if nodes is None and fixed_end is None:
        return list(range(k))
    if k == 0:
        return []
    pos = _positions(fixture_points)
    fe = None
    if fixed_end is not None:
        try:
            fe = np.asarray(fixed_end, dtype=float).ravel()[:2]
        except (TypeError, ValueError):
            fe = np.full(0, np.nan)
        if fe.shape != (2,) or not np.all(np.isfinite(fe)):
            raise PlanningError(f"fixed_end must be (x, y[, heading]), got {fixed_end!r:.60}")
    if nodes is None:
        assert fe is not None
        return [int(i) for i in np.argsort(np.linalg.norm(pos - fe, axis=1), kind="stable")]
    xy = np.asarray(nodes, dtype=float)
    if xy.ndim != 2 or xy.shape[1] not in (2, 3):
        raise PlanningError(f"nodes must be an (N, 2) or (N, 3) array, got shape {xy.shape}")
    xy = xy[:, :2]
    if fe is not None and np.linalg.norm(xy[-1] - fe) < np.linalg.norm(xy[0] - fe):
        xy = xy[::-1]
    proj = project_onto_cable(xy, pos)
    tol = 1e-9 * max(proj.length, 1.0)
    reached = proj.arc_length < proj.length - tol
    from_loose = np.linalg.norm(pos - xy[-1], axis=1)
    # Sort key: reached first by arc length, then unreached by distance from the loose end.
    key = np.where(reached, proj.arc_length, proj.length + from_loose)
    return [int(i) for i in np.argsort(key, kind="stable")]


MIN_TAIL = 0.03
"""Cable needed past the point where the taut goal route meets its last post, m: a cable that
ends at the post has not passed it (its closest node would be the chain end)."""


@dataclass(frozen=True)
class CableReach:
    """The cable and its clamp, as the length check of a goal needs them.

    Attributes:
        fixed_end: (x, y) or (x, y, heading) of the clamp, table frame, m / rad.
        length: cable length, m.
        radius: cable radius, m: the taut route keeps the cable's centre-line this far from
            every post surface.
        clamp_length: the clamped first edge, laid along the heading, m (used only with a
            heading).
        min_tail: cable needed past the last post, m (:data:`MIN_TAIL`).
    """

    fixed_end: tuple[float, ...]
    length: float
    radius: float = 0.0
    clamp_length: float = 0.0
    min_tail: float = MIN_TAIL


@dataclass(frozen=True, eq=False)
class GoalRoute:
    """The least cable a goal needs: clamped edge, taut route round the post surfaces, tail.

    Attributes:
        route: the taut route from the end of the clamped edge to the last post it meets.
        order: fixture-point indices in the order the route passes them.
        names: fixtures in route order, a channel once (for messages).
        clamp: length of the clamped edge, m.
        tail: cable needed past the last post, m.
        needed: ``clamp + route.length + tail``, m.
        available: cable length, m.
    """

    route: TautRoute
    order: tuple[int, ...]
    names: tuple[str, ...]
    clamp: float
    tail: float
    needed: float
    available: float

    @property
    def fraction(self) -> float:
        """Share of the cable the goal needs, ``needed / available``."""
        return self.needed / self.available

    @property
    def feasible(self) -> bool:
        """Whether the cable is long enough."""
        return self.needed <= self.available + 1e-9


def _channel_pairs(pts: Sequence[FixturePoint], order: list[int]) -> list[int]:
    """Positions m in ``order`` where two posts of one channel follow each other (m, m + 1)."""
    out = []
    m = 0
    while m + 1 < len(order):
        p, q = pts[order[m]], pts[order[m + 1]]
        if p.kind == "channel" and q.fixture == p.fixture:
            out.append(m)
            m += 2
        else:
            m += 1
    return out


def _fixture_names(pts: Sequence[FixturePoint], order: Sequence[int]) -> tuple[str, ...]:
    """Names along ``order``: a single by its name, a channel once (its two posts in a row)."""
    names: list[str] = []
    last_channel = None
    for i in order:
        p = pts[i]
        if p.kind == "channel":
            if p.fixture != last_channel:
                names.append(p.fixture)
            last_channel = p.fixture
        else:
            names.append(p.name)
            last_channel = None
    return tuple(names)


def goal_route(
    goal: SpatialState | ArrayLike,
    fixture_points: Sequence[FixturePoint],
    reach: CableReach,
    *,
    order: Sequence[int] | None = None,
) -> GoalRoute:
    """The taut goal route round the post surfaces and the cable it needs.

    The cable leaves the clamp along its heading for ``reach.clamp_length``, then runs taut past
    the fixture points in routing order, each on its goal side, wrapping each post's circle
    (post radius + cable radius) it presses against
    (:func:`~cableroute.core.route_geometry.taut_route`), and goes on ``reach.min_tail`` past
    the last post. The two posts of a channel are passed together: of the two orders, the
    shorter route is taken (channel by channel, where the route touches both).

    Args:
        goal: (K,) goal signs, K >= 1.
        fixture_points: the K fixture points (positions and radii).
        reach: the cable and its clamp.
        order: routing order; default :func:`routing_order` (scenario order).

    Returns:
        The :class:`GoalRoute`.

    Raises:
        PlanningError: no route exists (the clamp inside a post, two posts the cable must pass
            between closer than its diameter) or the inputs disagree.
    """
    pts = _point_list(fixture_points)
    k = len(pts)
    if k == 0:
        raise PlanningError("goal_route needs at least one fixture point")
    g = _as_signs(goal, k, "goal")
    centres = _positions(pts)
    _check_reach(reach)
    try:
        fe = np.asarray(reach.fixed_end, dtype=float).ravel()
    except (TypeError, ValueError):
        fe = np.full(0, np.nan)
    if fe.shape[0] not in (2, 3) or not np.all(np.isfinite(fe)):
        raise PlanningError(f"fixed end must be (x, y) or (x, y, heading), got {reach.fixed_end!r}")
    start = fe[:2].copy()
    clamp = 0.0
    if fe.shape[0] == 3 and reach.clamp_length > 0:
        clamp = float(reach.clamp_length)
        start = start + clamp * np.array([np.cos(fe[2]), np.sin(fe[2])])
    ordr = routing_order(pts) if order is None else [int(i) for i in _check_order(order, k)]
    radii = np.array([p.radius for p in pts], dtype=float) + float(reach.radius)

    def route(seq: list[int]) -> TautRoute:
        try:
            return taut_route(start, centres[seq], radii[seq], g[seq])
        except RouteGeometryError as exc:
            a = pts[seq[exc.first]].name
            if exc.second is None:
                raise PlanningError(
                    f"the cable leaves its clamp inside post {a} (within its radius plus the "
                    "cable's)"
                ) from None
            b = pts[seq[exc.second]].name
            raise PlanningError(
                f"the goal passes between posts {a} and {b}, but their surfaces are closer than "
                f"the cable's diameter ({2 * reach.radius:.4f} m)"
            ) from None

    best = route(ordr)
    for m in _channel_pairs(pts, ordr):  # one pass of coordinate descent over channel orders
        if not {m, m + 1} <= set(best.contacts):
            continue  # the route touches at most one of the two posts: their order is moot
        swapped = ordr[:m] + [ordr[m + 1], ordr[m]] + ordr[m + 2 :]
        alt = route(swapped)
        if alt.length < best.length - 1e-12:
            best, ordr = alt, swapped
    tail = float(reach.min_tail)
    return GoalRoute(
        route=best,
        order=tuple(ordr),
        names=_fixture_names(pts, ordr),
        clamp=clamp,
        tail=tail,
        needed=clamp + best.length + tail,
        available=float(reach.length),
    )


def validate_goal(
    goal: SpatialState | ArrayLike,
    fixture_points: Sequence[FixturePoint],
    *,
    fixed_end_xy: Sequence[float] | None = None,
    cable_length: float | None = None,
    order: Sequence[int] | None = None,
    reach: CableReach | None = None,
) -> tuple[int, ...]:
    """Check that a goal spatial state is possible with these fixtures and this cable.

    Without a cable (``reach`` None and no ``fixed_end_xy`` / ``cable_length``) only the signs
    are checked. With one, every post must lie within the cable's length of the clamp, and the
    taut goal route round the post surfaces (:func:`goal_route`: clamped edge, taut route,
    :data:`MIN_TAIL`) must not need more cable than there is.

    Args:
        goal: (K,) goal signs.
        fixture_points: the K fixture points.
        fixed_end_xy: (x, y) of the clamp, table frame, m; with ``cable_length`` the same as
            ``reach=CableReach(fixed_end_xy, cable_length)`` (no cable radius, no clamped edge).
        cable_length: cable length, m.
        order: routing order; default :func:`routing_order` (scenario order).
        reach: the cable and its clamp (overrides ``fixed_end_xy`` and ``cable_length``).

    Returns:
        The goal as a tuple of ints.

    Raises:
        PlanningError: with a one-line message naming the first problem found.
    """
    pts = _point_list(fixture_points)
    k = len(pts)
    g = _as_signs(goal, k, "goal")
    pos = _positions(pts)
    # KD-tree pairs: O(K log K), not all K^2 pairs.
    for a, b in sorted(cKDTree(pos).query_pairs(SAME_POSITION_TOL)) if k > 1 else ():
        if g[a] != g[b]:
            raise PlanningError(
                f"fixture points {pts[a].name} and {pts[b].name} are at the same position "
                f"({pos[a, 0]:.3f}, {pos[a, 1]:.3f}) but have different goals "
                f"({sign_word(int(g[a]))} vs {sign_word(int(g[b]))})"
            )
    if reach is None and fixed_end_xy is not None and cable_length is not None:
        try:
            reach = CableReach(tuple(float(v) for v in fixed_end_xy)[:2], float(cable_length))
        except (TypeError, ValueError):
            raise PlanningError(
                f"fixed_end_xy must be (x, y) and cable_length a number, got {fixed_end_xy!r:.40} "
                f"and {cable_length!r:.40}"
            ) from None
    if reach is not None and k:
        _check_reach(reach)
        try:
            fe = np.asarray(reach.fixed_end, dtype=float).ravel()[:2]
        except (TypeError, ValueError):
            fe = np.full(0, np.nan)
        if fe.shape != (2,) or not np.all(np.isfinite(fe)):
            raise PlanningError(
                f"fixed end must be (x, y) or (x, y, heading), got {reach.fixed_end!r:.60}"
            )
        dist = np.linalg.norm(pos - fe, axis=1)
        for i in np.flatnonzero(dist > reach.length):
            raise PlanningError(
                f"fixture point {pts[i].name} is {dist[i]:.3f} m from the fixed end but the "
                f"cable is only {reach.length:.3f} m long"
            )
        gr = goal_route(g, pts, reach, order=order)
        if not gr.feasible:
            names = " -> ".join(["fixed end", *gr.names])
            clamp = f"{gr.clamp:.3f} m clamped edge + " if gr.clamp else ""
            raise PlanningError(
                f"the goal route {names} needs {gr.needed:.3f} m of cable taut round the posts "
                f"({clamp}{gr.route.length:.3f} m route + {gr.tail:.3f} m tail) but the cable "
                f"is only {gr.available:.3f} m long"
            )
    return tuple(int(v) for v in g)


def plan_route(
    current: SpatialState | ArrayLike,
    goal: SpatialState | ArrayLike,
    fixture_points: Sequence[FixturePoint],
    *,
    order: Sequence[int] | None = None,
    fixed_end_xy: Sequence[float] | None = None,
    cable_length: float | None = None,
    reach: CableReach | None = None,
) -> Plan:
    """Shortest plan from ``current`` to ``goal``, flipping fixtures from the fixed end on.

    Every step is preceded by a *stretch* (``stretch_first=True``), as in the paper's
    stretch-cross / stretch-insert protocol. O(K log K); no state enumeration.

    Args:
        current: (K,) current signs or a :class:`SpatialState`.
        goal: (K,) goal signs or a :class:`SpatialState`.
        fixture_points: the K fixture points (names and kinds).
        order: routing order (a permutation of 0..K-1); default :func:`routing_order`.
        fixed_end_xy: (x, y) of the clamp, m; with ``cable_length`` enables the length checks.
        cable_length: cable length, m.
        reach: the cable and its clamp for the length checks (overrides the two above; see
            :func:`validate_goal`).

    Returns:
        The :class:`Plan` (empty when ``current == goal``).

    Raises:
        PlanningError: the goal is invalid (see :func:`validate_goal`) or the inputs disagree.
    """
    pts = _point_list(fixture_points)
    k = len(pts)
    cur = _as_signs(current, k, "current state")
    ordr = routing_order(pts) if order is None else list(_check_order(order, k))
    g = np.array(
        validate_goal(
            goal,
            pts,
            fixed_end_xy=fixed_end_xy,
            cable_length=cable_length,
            order=ordr,
            reach=reach,
        ),
        dtype=np.int8,
    ).reshape(k)
    rank = np.empty(k, dtype=np.intp)
    rank[np.asarray(ordr, dtype=np.intp)] = np.arange(k)
    diff = np.flatnonzero(cur != g)
    flips = diff[np.argsort(rank[diff], kind="stable")]

    state = [int(v) for v in cur]
    steps: list[Step] = []
    for n, i in enumerate(flips):
        i = int(i)
        before = tuple(state)
        state[i] = int(g[i])
        steps.append(
            Step(
                index=n,
                fixture=pts[i].name,
                fixture_index=i,
                primitive=primitive_for(pts[i]),
                target_sign=int(g[i]),
                state_before=before,
                state_after=tuple(state),
            )
        )
    return Plan(
        steps=tuple(steps),
        start=tuple(int(v) for v in cur),
        goal=tuple(int(v) for v in g),
        order=tuple(int(i) for i in ordr),
    )


def search_path(
    current: Sequence[int],
    goal: Sequence[int],
    order: Sequence[int] | None = None,
    *,
    allowed: Callable[[tuple[int, ...]], bool] | None = None,
    max_k: int = 16,
) -> list[tuple[int, ...]]:
    """Breadth-first search over the spatial-state graph (small K only).

    Neighbours are expanded flipping fixtures in routing order, so that among shortest paths the
    one that flips from the fixed end first is found; with ``allowed=None`` it equals the path
    of :func:`plan_route`. ``allowed`` can forbid states (e.g. unreachable configurations), which
    the closed form cannot.

    Args:
        current: (K,) start signs.
        goal: (K,) goal signs.
        order: routing order; default 0..K-1.
        allowed: predicate on states; forbidden states are not visited (start and goal always are).
        max_k: refuse K above this (the graph has 2^K vertices).

    Returns:
        The visited states, ``current`` first and ``goal`` last.

    Raises:
        PlanningError: K > max_k, inputs disagree, or no path exists.
    """
    k = len(current)
    if k > max_k:
        raise PlanningError(
            f"search_path enumerates 2^K states; K={k} > max_k={max_k}, use plan_route"
        )
    start = tuple(int(v) for v in _as_signs(current, k, "current state"))
    target = tuple(int(v) for v in _as_signs(goal, k, "goal"))
    ordr = list(range(k)) if order is None else [int(i) for i in _check_order(order, k)]
    parent: dict[tuple[int, ...], tuple[int, ...] | None] = {start: None}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        if s == target:
            path = [s]
            while (p := parent[path[-1]]) is not None:
                path.append(p)
            return path[::-1]
        for i in ordr:
            nxt = s[:i] + (-s[i],) + s[i + 1 :]
            if nxt in parent or (allowed is not None and nxt != target and not allowed(nxt)):
                continue
            parent[nxt] = s
            queue.append(nxt)
    raise PlanningError("no path from the current to the goal spatial state through allowed states")
