"""The spatial state: on which side of the cable each fixture lies (paper Sec. IV-B).

Pure numpy; no simulator. The input is what any perception pipeline gives: a chain of cable
nodes ordered from the clamped (fixed) end to the loose end, and the known fixture positions.

Sign convention (table frame: x right, y away, z up; right-handed, seen from above)::

        y
        ^        * p   (fixture LEFT of the cable: s = +1)
        |
        |  o----o----o----o----o---->   cable, fixed end -> loose end
        |
        |        * q   (fixture RIGHT of the cable: s = -1)
        +----------------------------> x

For fixture ``p_i`` with closest node ``x_j`` (j = argmin_j |x_j - p_i|), the paper defines
``v1 = x_j - p_i`` and ``v2 = x_{j+1} - x_{j-1}`` and ``s_i = sign(e_z . (v1 x v2))``; this is
``+1`` when the fixture is to the left of the cable traced from its fixed end. The paper's Fig. 4
evaluates the same formula in image coordinates (y pointing *down*), a mirrored frame, so its
``+`` reads "right": a configuration the paper writes ``(+, -, -, -, +, +)`` has the signs
``(-1, +1, +1, +1, -1, -1)`` in our table frame, with the same words (right, left, left, ...).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import GeometryError, PerceptionError
from cableroute.core.types import SIGN_WORDS

ON_CABLE_MARGIN = 1e-3
"""Extra distance (m) added to the cable radius below which a fixture counts as *on* the cable."""

WINDING_TURNS_LIMIT = 0.95
"""Winding (turns of the cable seen from a fixture) from which the cable counts as circling it."""

REASON_ON_CABLE = "fixture within cable radius"
REASON_CHAIN_END = "closest node at chain end"
REASON_CIRCLES = "cable circles fixture"
REASON_SIDES_DISAGREE = "closest node and closest segment disagree on the side"
REASON_DEGENERATE = "sign undefined (fixture on the cable's tangent line)"


@dataclass(frozen=True, eq=False)
class SpatialState:
    """Spatial state of a cable with respect to K fixture points.

    Arrays are read-only. Compare states with :meth:`as_tuple` (or ``==``, which compares signs).

    Attributes:
        signs: (K,) int8 in {-1, +1}; +1 = fixture left of the cable (table frame, from above).
        closest_node: (K,) index j of each fixture's closest node, i.e. where along the cable
            (counted from the fixed end) the fixture is met.
        signed_distance: (K,) distance from each fixture to the cable polyline, m, positive when
            the fixture is left of the closest segment.
        confident: (K,) False where the sign is ill-defined (see ``reasons``).
        reasons: K strings, ``""`` where confident, else why not (``"; "``-joined).
    """

    signs: NDArray[np.int8]
    closest_node: NDArray[np.intp]
    signed_distance: NDArray[np.float64]
    confident: NDArray[np.bool_]
    reasons: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.signs.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SpatialState):
            return NotImplemented
        return self.as_tuple() == other.as_tuple()

    def __hash__(self) -> int:
        return hash(self.as_tuple())

    def as_tuple(self) -> tuple[int, ...]:
        """The signs as a tuple of Python ints (hashable: a vertex of the planning graph)."""
        return tuple(int(s) for s in self.signs)

    @property
    def all_confident(self) -> bool:
        """True when every sign is well defined."""
        return bool(np.all(self.confident))

    def differs_from(
        self, goal: SpatialState | Sequence[int] | NDArray[np.integer]
    ) -> NDArray[np.intp]:
        """Indices of the fixture points whose sign differs from ``goal`` (ascending).

        Args:
            goal: (K,) goal signs or another state of the same length.

        Returns:
            (M,) indices into the state vector.
        """
        g = goal.signs if isinstance(goal, SpatialState) else np.asarray(goal)
        if g.shape != self.signs.shape:
            raise GeometryError(f"goal has shape {g.shape}, state has {self.signs.shape}")
        return np.flatnonzero(self.signs != g)


@dataclass(frozen=True, eq=False)
class CableProjection:
    """Closest points on a cable polyline for a set of query points.

    Attributes:
        distance: (K,) distance from each point to the polyline, m.
        arc_length: (K,) arc length from the fixed end to the closest point, m.
        side: (K,) +1 if the point is left of the polyline at its closest point, -1 right, 0 on it.
        point: (K, 2) closest point on the polyline, m.
        segment: (K,) index m of the closest segment (nodes m -> m+1).
        length: total length of the polyline, m.
    """

    distance: NDArray[np.float64]
    arc_length: NDArray[np.float64]
    side: NDArray[np.int8]
    point: NDArray[np.float64]
    segment: NDArray[np.intp]
    length: float


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """z-component of the 2D cross product a x b, broadcast over leading axes."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _check_nodes(nodes: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(nodes, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PerceptionError(f"cable nodes are not numeric: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise PerceptionError(f"cable nodes must have shape (N, 2) or (N, 3), got {arr.shape}")
    if arr.shape[0] < 3:
        raise PerceptionError(f"cable needs at least 3 nodes, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise PerceptionError("cable nodes contain NaN or inf")
    xy = arr[:, :2]
    if not np.any(np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-12):
        raise PerceptionError("cable has zero length in the horizontal plane")
    return xy


def _check_points(points: ArrayLike, what: str = "fixtures") -> NDArray[np.float64]:
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim == 1 and arr.shape[0] == 2:
        raise GeometryError(f"{what} must have shape (K, 2); for one point pass [[x, y]]")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GeometryError(f"{what} must have shape (K, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contain NaN or inf")
    return arr


def project_onto_cable(nodes: ArrayLike, points: ArrayLike) -> CableProjection:
    """Closest point on the cable polyline (segments, not only nodes) for each query point.

    The side at a shared vertex uses the sum of the two adjacent unit directions (the
    pseudo-normal of the vertex), so it is correct on either side of a bend.

    Args:
        nodes: (N, 2) or (N, 3) nodes ordered from the fixed end, table frame, m (x, y used).
        points: (K, 2) query points, table frame, m.

    Returns:
        A :class:`CableProjection`.
    """
    xy = _check_nodes(nodes)
    pts = _check_points(points, "points")
    a, ab = xy[:-1], np.diff(xy, axis=0)  # (S, 2)
    seg_len = np.linalg.norm(ab, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = pts.shape[0]
    if k == 0:
        z = np.zeros(0)
        return CableProjection(
            z,
            z.copy(),
            np.zeros(0, np.int8),
            np.zeros((0, 2)),
            np.zeros(0, np.intp),
            float(cum[-1]),
        )
    ap = pts[:, None, :] - a[None, :, :]  # (K, S, 2)
    l2 = seg_len**2
    t = np.divide(np.einsum("ksd,sd->ks", ap, ab), l2, out=np.zeros(ap.shape[:2]), where=l2 > 0)
    t = np.clip(t, 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    d2 = np.sum((pts[:, None, :] - proj) ** 2, axis=2)
    m = np.argmin(d2, axis=1)
    rows = np.arange(k)
    tm = t[rows, m]
    point = proj[rows, m]
    dist = np.sqrt(d2[rows, m])
    arc = cum[m] + tm * seg_len[m]

    unit = np.divide(ab, seg_len[:, None], out=np.zeros_like(ab), where=seg_len[:, None] > 0)
    direction = unit[m].copy()
    last = ab.shape[0] - 1
    # At an interior vertex use the pseudo-normal (sum of the adjacent unit directions).
    at_end_vertex = (tm >= 1.0) & (m < last)
    at_start_vertex = (tm <= 0.0) & (m > 0)
    direction[at_end_vertex] = unit[m[at_end_vertex]] + unit[m[at_end_vertex] + 1]
    direction[at_start_vertex] = unit[m[at_start_vertex] - 1] + unit[m[at_start_vertex]]
    side = np.sign(_cross(direction, pts - point)).astype(np.int8)
    return CableProjection(dist, arc, side, point, m.astype(np.intp), float(cum[-1]))


def winding_turns(nodes: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Signed number of turns the cable makes around each point (open-curve winding number).

    A cable passing a point on one side gives less than half a turn; a cable that circles it
    gives one turn or more. Positive is counter-clockwise seen from above.

    Args:
        nodes: (N, 2) or (N, 3) nodes ordered from the fixed end, table frame, m.
        points: (K, 2) points, table frame, m.

    Returns:
        (K,) turns.
    """
    xy = _check_nodes(nodes)
    pts = _check_points(points, "points")
    rel = xy[None, :, :] - pts[:, None, :]  # (K, N, 2)
    ang = np.arctan2(rel[..., 1], rel[..., 0])
    dang = (np.diff(ang, axis=1) + np.pi) % (2.0 * np.pi) - np.pi
    return np.sum(dang, axis=1) / (2.0 * np.pi)


def spatial_state(
    nodes: ArrayLike,
    fixtures: ArrayLike,
    *,
    cable_radius: float = 0.0,
    margin: float = ON_CABLE_MARGIN,
    winding_limit: float = WINDING_TURNS_LIMIT,
) -> SpatialState:
    """Spatial state of a cable with respect to fixture points (paper Sec. IV-B, Eq. for s_i).

    ``j = argmin_j |x_j - p_i|``, ``v1 = x_j - p_i``, ``v2 = x_{j+1} - x_{j-1}`` (one-sided at
    the chain ends), ``s_i = sign(e_z . (v1 x v2))``. The sign is always reported; it is flagged
    as not confident when the fixture is within ``cable_radius + margin`` of the polyline, when
    ``j`` is the first or last node (the fixture lies beyond an end of the cable), when the cable
    circles the fixture (``|winding| >= winding_limit`` turns), or when the closest node and the
    closest segment put the fixture on different sides. Where the cross product vanishes, the
    side of the closest segment is used (``+1`` if that is zero too), and the sign is flagged.

    Args:
        nodes: (N, 2) or (N, 3) cable nodes ordered from the fixed end, table frame, m; N >= 3.
            Only x, y are used.
        fixtures: (K, 2) fixture-point positions, table frame, m; K may be 0.
        cable_radius: cable cross-section radius, m.
        margin: extra distance added to ``cable_radius`` for the on-cable test, m.
        winding_limit: turns from which the cable counts as circling a fixture.

    Returns:
        The :class:`SpatialState`.

    Raises:
        PerceptionError: the nodes are malformed (shape, N < 3, NaN, zero length).
        ValueError: the fixtures or parameters are malformed.
    """
    xy = _check_nodes(nodes)
    pts = _check_points(fixtures)
    if not np.isfinite(cable_radius) or cable_radius < 0.0:
        raise GeometryError(f"cable_radius must be a finite value >= 0, got {cable_radius}")
    n, k = xy.shape[0], pts.shape[0]

    d_nodes = np.linalg.norm(xy[None, :, :] - pts[:, None, :], axis=2)  # (K, N)
    j = np.argmin(d_nodes, axis=1) if k else np.zeros(0, np.intp)
    lo = np.clip(j - 1, 0, n - 1)
    hi = np.clip(j + 1, 0, n - 1)
    v1 = xy[j] - pts
    v2 = xy[hi] - xy[lo]
    cross = _cross(v1, v2)
    scale = np.linalg.norm(v1, axis=1) * np.linalg.norm(v2, axis=1)
    degenerate = np.abs(cross) <= 1e-12 * np.maximum(scale, 1e-300)

    proj = project_onto_cable(xy, pts)
    seg_side = proj.side
    signs = np.where(degenerate, np.where(seg_side == 0, 1, seg_side), np.sign(cross))
    signs = signs.astype(np.int8)
    signed_distance = proj.distance * np.where(seg_side == 0, signs, seg_side)

    on_cable = proj.distance <= cable_radius + margin
    chain_end = (j == 0) | (j == n - 1)
    circles = np.abs(winding_turns(xy, pts)) >= winding_limit if k else np.zeros(0, bool)
    disagree = (~degenerate) & (seg_side != 0) & (seg_side != signs)

    reasons: list[str] = []
    for i in range(k):
        why = [
            text
            for flag, text in (
                (on_cable[i], REASON_ON_CABLE),
                (chain_end[i], REASON_CHAIN_END),
                (circles[i], REASON_CIRCLES),
                (disagree[i] and not on_cable[i], REASON_SIDES_DISAGREE),
                (degenerate[i] and not on_cable[i], REASON_DEGENERATE),
            )
            if flag
        ]
        reasons.append("; ".join(why))
    confident = np.array([r == "" for r in reasons], dtype=bool)

    arrays = (signs, j.astype(np.intp), signed_distance.astype(np.float64), confident)
    for arr in arrays:
        arr.setflags(write=False)
    return SpatialState(*arrays, reasons=tuple(reasons))


def sign_word(sign: int) -> str:
    """``+1 -> "left"``, ``-1 -> "right"`` (the words of scenario files, ``SIGN_WORDS``)."""
    if sign == 1:
        return "left"
    if sign == -1:
        return "right"
    raise GeometryError(f"a sign must be +1 or -1, got {sign!r}")


def signs_from_words(words: Iterable[str | int]) -> NDArray[np.int8]:
    """Signs from side words: ``"left"``/``"+"`` -> +1, ``"right"``/``"-"`` -> -1 (or ints ±1).

    Args:
        words: side words (case-insensitive) or ints.

    Returns:
        (K,) int8 signs.
    """
    out = []
    for w in words:
        if isinstance(w, str):
            key = w.strip().lower()
            if key not in SIGN_WORDS:
                raise GeometryError(f"unknown side word {w!r}; use one of {sorted(SIGN_WORDS)}")
            out.append(SIGN_WORDS[key])
        elif w in (1, -1) and not isinstance(w, bool):
            out.append(int(w))
        else:
            raise GeometryError(f"a side must be 'left'/'right'/'+'/'-' or +1/-1, got {w!r}")
    return np.array(out, dtype=np.int8)
