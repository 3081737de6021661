"""The taut route of a cable past round posts: tangent segments and arcs (pure numpy).

A cable pulled taut from a start point past a sequence of posts, each on a given side, lies
along the shortest such path: straight segments tangent to the posts' circles joined by arcs
round the posts it presses against (a string pulled round pegs). The circles are the posts
inflated by the cable's radius, so the path is the cable's centre-line. This is what a routed
goal needs at the least, and what the planner and the scenario generator compare with the cable
length (:func:`cableroute.core.planning.goal_route`).

Sides follow :mod:`cableroute.core.spatial`: ``+1`` = the post lies to the left of the cable
traced from its start, so the cable turns counter-clockwise (seen from above) round it.

The path touches a subsequence of the posts (the last one always) and passes the others on
their side, clear of them, along the tangent segment between the touched posts before and
after them. The tangent segment between two touched posts depends only on those two, and the
arc at a touched post only on its two neighbours, so the shortest path is a dynamic programme
over (previous contact, contact) pairs: O(K^3) for K posts. A post passed beside a segment
is accepted when it lies on its side of the segment's line, clear of the segment; where the
finished path (with a short tail) then has it on the wrong side, or its closest point at an end
(a post the cable only seems to pass, such as one it should hairpin round), the programme is run
again with that post passed only beside a segment its foot lies on, and then, if need be, with
it touched. Frames and units: table frame, metres, radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import GeometryError
from cableroute.core.spatial import project_onto_cable

ARC_STEP = math.radians(5.0)
"""Angular step of the sampled arcs in :attr:`TautRoute.points`, rad."""


class RouteGeometryError(ValueError):
    """The taut route does not exist (the start inside a post, posts too close to pass between).

    Attributes:
        first, second: indices of the posts at fault (``second`` is None for one post).
    """

    def __init__(self, message: str, first: int, second: int | None = None):
        super().__init__(message)
        self.first = first
        self.second = second


@dataclass(frozen=True, eq=False)
class TautRoute:
    """The shortest path from a start point past circles on given sides, ending at the last one.

    Attributes:
        points: (M, 2) the path as a polyline: the start, tangent points and sampled arcs, ending
            where the path meets the last circle; table frame, m.
        length: exact length (segments + radius x wrap angle), m.
        contacts: indices of the circles the path touches, in order (the last circle always).
        wraps: (len(contacts),) angle the path turns round each contact, rad (0 for the last).
        end_direction: (2,) unit direction of the path where it ends (along which a tail goes).
    """

    points: NDArray[np.float64]
    length: float
    contacts: tuple[int, ...]
    wraps: tuple[float, ...]
    end_direction: NDArray[np.float64]


def tangent_segment(
    c1: NDArray[np.float64],
    r1: float,
    s1: int,
    c2: NDArray[np.float64],
    r2: float,
    s2: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The straight piece of cable leaving circle 1 and arriving at circle 2.

    Circle 1 lies on side ``s1`` of the segment and circle 2 on side ``s2`` (``+1`` left of the
    direction of travel); a point is a circle of radius 0. Outer tangent when the sides agree,
    inner (crossing) tangent when they differ.

    Args:
        c1, c2: (2,) centres, m.
        r1, r2: radii, m (>= 0).
        s1, s2: sides, +1 or -1.

    Returns:
        (T1, T2), the tangent points on circle 1 and circle 2, or None when no such tangent
        exists (an inner tangent between overlapping circles, one circle inside the other).
    """
    wx, wy = float(c2[0] - c1[0]), float(c2[1] - c1[1])
    d = math.hypot(wx, wy)
    a = s2 * r2 - s1 * r1  # w = L u + a n, n = left normal of the direction u
    if d <= abs(a) + 1e-12:
        return None
    run = math.sqrt(max(d * d - a * a, 0.0))
    # u = w / d turned by -atan2(a, run): cos = run / d, sin = -a / d
    ux, uy = (wx * run + wy * a) / (d * d), (wy * run - wx * a) / (d * d)
    n = np.array([-uy, ux])
    return c1 - s1 * r1 * n, c2 - s2 * r2 * n


def _side_clear(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    c: NDArray[np.float64],
    r: float,
    side: int,
    strict: bool = False,
) -> bool:
    """Whether segment a-b keeps circle (c, r) on ``side`` of its line and out of its way
    (``strict``: and the circle's foot on the line lies on the segment)."""
    ax, ay = float(a[0]), float(a[1])
    bx, by = float(b[0]) - ax, float(b[1]) - ay
    cx, cy = float(c[0]) - ax, float(c[1]) - ay
    l2 = bx * bx + by * by
    if l2 <= 1e-24:
        return False
    if side * (bx * cy - by * cx) <= 0.0:
        return False
    t = (cx * bx + cy * by) / l2
    if strict and not 0.0 <= t <= 1.0:
        return False
    t = min(max(t, 0.0), 1.0)
    return math.hypot(t * bx - cx, t * by - cy) >= r - 1e-12


def _polyline(
    start: NDArray[np.float64],
    centres: NDArray[np.float64],
    radii: NDArray[np.float64],
    sides: NDArray[np.int8],
    contacts: list[int],
    segs: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    wraps: list[float],
) -> NDArray[np.float64]:
    """The path as a polyline: start, tangent points, arcs sampled every :data:`ARC_STEP`."""
    pts: list[NDArray[np.float64]] = [start]
    for m, i in enumerate(contacts):
        if m > 0:
            pts.append(segs[m][0])
        pts.append(segs[m][1])
        if m + 1 < len(contacts) and wraps[m] > 0:
            pa = math.atan2(segs[m][1][1] - centres[i][1], segs[m][1][0] - centres[i][0])
            n = max(1, int(math.ceil(wraps[m] / ARC_STEP)))
            for t in np.linspace(0.0, wraps[m], n + 1)[1:-1]:
                ang = pa + sides[i] * t
                pts.append(centres[i] + radii[i] * np.array([math.cos(ang), math.sin(ang)]))
    out = np.array(pts, dtype=float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-12])
    return out[keep]


def _shortest(
    p0: NDArray[np.float64],
    cen: NDArray[np.float64],
    rad: NDArray[np.float64],
    sd: NDArray[np.int8],
    level: dict[int, int],
) -> tuple[list[int], list[tuple[NDArray[np.float64], NDArray[np.float64]]], list[float], float]:
    """The dynamic programme of the module docstring: contacts, their tangent segments, wraps
    and the length. A post of ``level`` 1 is passed beside a segment only where its foot lies on
    it; one of level 2 is touched."""
    k = cen.shape[0]

    # Circle -1 is the start (radius 0). seg[(a, b)]: the tangent a -> b, where it exists
    # and keeps the posts between a and b on their sides.
    def circle(i: int) -> tuple[NDArray[np.float64], float, int]:
        return (p0, 0.0, 1) if i < 0 else (cen[i], float(rad[i]), int(sd[i]))

    seg: dict[tuple[int, int], tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    for i in range(-1, k - 1):
        for j in range(i + 1, k):
            t = tangent_segment(*circle(i), *circle(j))
            if t is not None and all(
                level.get(m, 0) < 2
                and _side_clear(t[0], t[1], cen[m], float(rad[m]), int(sd[m]), m in level)
                for m in range(i + 1, j)
            ):
                seg[(i, j)] = t
    angle = {
        key: (
            math.atan2(t[0][1] - cen[key[0]][1], t[0][0] - cen[key[0]][0]) if key[0] >= 0 else 0.0,
            math.atan2(t[1][1] - cen[key[1]][1], t[1][0] - cen[key[1]][0]),
        )
        for key, t in seg.items()
    }
    # best[(a, b)]: shortest path start -> ... -> a -> b (arc at b excluded), and its parent.
    best: dict[tuple[int, int], tuple[float, int | None]] = {}
    for (i, j), t in seg.items():
        if i == -1:
            best[(i, j)] = (math.hypot(*(t[1] - t[0])), None)
    for b in range(k - 1):
        ins = [(a, best[(a, b)][0]) for a in range(-1, b) if (a, b) in best]
        if not ins:
            continue
        for c in range(b + 1, k):
            if (b, c) not in seg:
                continue
            out_angle = angle[(b, c)][0]
            step = math.hypot(*(seg[(b, c)][1] - seg[(b, c)][0]))
            for a, cost in ins:
                wrap = (sd[b] * (out_angle - angle[(a, b)][1])) % (2.0 * math.pi)
                total = cost + float(rad[b]) * wrap + step
                if (b, c) not in best or total < best[(b, c)][0] - 1e-15:
                    best[(b, c)] = (total, a)
    ends = [(best[(a, k - 1)][0], a) for a in range(-1, k - 1) if (a, k - 1) in best]
    if not ends:
        _raise_first_obstacle(p0, cen, rad, sd)
    length, a = min(ends)
    contacts = [k - 1]
    b = k - 1
    while a is not None and a >= 0:
        contacts.append(a)
        a, b = best[(a, b)][1], a
    contacts.reverse()
    segs = [seg[(-1 if m == 0 else contacts[m - 1], c)] for m, c in enumerate(contacts)]
    wraps = []
    for m, c in enumerate(contacts):
        if m + 1 == len(contacts):
            wraps.append(0.0)
            continue
        prev = -1 if m == 0 else contacts[m - 1]
        wraps.append(
            (sd[c] * (angle[(c, contacts[m + 1])][0] - angle[(prev, c)][1])) % (2.0 * math.pi)
        )
    return contacts, segs, wraps, float(length)


def _kept(
    poly: NDArray[np.float64],
    cen: NDArray[np.float64],
    rad: NDArray[np.float64],
    sd: NDArray[np.int8],
) -> NDArray[np.bool_]:
    """(K,) whether a polyline passes each circle on its side without entering it: the closest
    point lies inside the polyline (not at an end), on that side, at least the radius away."""
    proj = project_onto_cable(poly, cen)
    inside = (proj.arc_length > 1e-9) & (proj.arc_length < proj.length - 1e-9)
    return inside & (proj.distance >= rad - 1e-9) & (proj.side == sd)


def _raise_first_obstacle(
    p0: NDArray[np.float64],
    cen: NDArray[np.float64],
    rad: NDArray[np.float64],
    sd: NDArray[np.int8],
) -> None:
    """Raise the error that explains why no route exists (the first blocked tangent)."""
    for i in range(cen.shape[0]):
        if np.linalg.norm(cen[i] - p0) <= rad[i]:
            raise RouteGeometryError(
                f"the route starts inside post {i} (within its radius plus the cable's)", i
            )
    for i in range(cen.shape[0] - 1):
        j = i + 1
        if (
            tangent_segment(cen[i], float(rad[i]), int(sd[i]), cen[j], float(rad[j]), int(sd[j]))
            is None
        ):
            raise RouteGeometryError(
                f"the cable cannot pass between posts {i} and {j} (their surfaces are closer "
                "than the cable's diameter)",
                i,
                j,
            )
    raise RouteGeometryError("no route keeps every post on its side", 0)


def taut_route(
    start: ArrayLike,
    centres: ArrayLike,
    radii: ArrayLike,
    sides: Sequence[int] | ArrayLike,
    *,
    tail: float = 0.03,
) -> TautRoute:
    """Shortest path from ``start`` past each circle on its side, in the given order.

    The path ends where it first meets the last circle (a cable that reaches it there and goes
    on passes that post; the caller adds the tail). A circle the path need not touch is not
    touched (module docstring); every other is wrapped by the angle the path turns there.

    Args:
        start: (2,) start point, table frame, m (outside every circle).
        centres: (K, 2) circle centres, m, in route order; K >= 1.
        radii: (K,) radii, m (post radius + cable radius).
        sides: (K,) +1 (circle left of the path) or -1.
        tail: straight cable assumed past the end when checking that the posts the path does
            not touch lie on their sides, m.

    Returns:
        The :class:`TautRoute`.

    Raises:
        RouteGeometryError: the start lies inside a circle, or two consecutive contacts on
            opposite sides overlap (no cable fits between them).
        ValueError: malformed inputs.
    """
    p0 = np.asarray(start, dtype=float).reshape(2)
    cen = np.asarray(centres, dtype=float).reshape(-1, 2)
    rad = np.asarray(radii, dtype=float).reshape(-1)
    sd = np.asarray(sides).reshape(-1)
    k = cen.shape[0]
    if k == 0 or rad.shape != (k,) or sd.shape != (k,):
        raise GeometryError(
            f"taut_route needs K >= 1 centres with K radii and K sides, got {cen.shape}, "
            f"{rad.shape}, {sd.shape}"
        )
    if np.any(rad < 0) or not np.all(np.isfinite(cen)) or not np.all(np.isfinite(p0)):
        raise GeometryError("taut_route: radii must be >= 0 and points finite")
    if not np.all(np.isin(sd, (1, -1))):
        raise GeometryError(f"taut_route: sides must be +1 or -1, got {sd.tolist()}")
    sd = sd.astype(np.int8)

    level: dict[int, int] = {}
    for _ in range(2 * k + 1):
        contacts, segs, wraps, length = _shortest(p0, cen, rad, sd, level)
        poly = _polyline(p0, cen, rad, sd, contacts, segs, wraps)
        end = segs[-1][1] - segs[-1][0]
        ext = np.vstack([poly, poly[-1] + tail * end / max(float(np.linalg.norm(end)), 1e-12)])
        kept = _kept(ext, cen, rad, sd)
        wrong = [i for i in range(k) if i not in contacts and not kept[i]]
        if not wrong:
            break
        for i in wrong:
            level[i] = level.get(i, 0) + 1
    a, b = segs[-1]
    direction = b - a
    norm = float(np.linalg.norm(direction))
    if norm < 1e-12:  # the path ends where it starts (the start on the last circle)
        v = b - cen[contacts[-1]]
        direction = sd[contacts[-1]] * np.array([-v[1], v[0]])
        norm = float(np.linalg.norm(direction))
    return TautRoute(
        points=poly,
        length=float(length),
        contacts=tuple(int(i) for i in contacts),
        wraps=tuple(float(w) for w in wraps),
        end_direction=direction / max(norm, 1e-12),
    )


__all__ = ["ARC_STEP", "RouteGeometryError", "TautRoute", "tangent_segment", "taut_route"]
