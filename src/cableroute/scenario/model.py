"""The scenario data model: cable, fixed end, initial layout, fixtures, goal, camera, appearance.

Frames and units: the *table frame* has its origin at the centre of the table top, x to the
right of the top-down camera image, y away from the viewer (up in the image), z up; metres and
radians throughout. The sign convention of the spatial state is the one of
:mod:`cableroute.core.spatial`: ``+1`` (written ``"left"`` in scenario files) means the fixture lies
to the left of the cable traced from its fixed end to its loose end, seen from above.

A channel fixture is two posts facing each other across a gap; in the spatial state it counts as
two fixture points named ``<name>.left`` and ``<name>.right``: the post to the left / right of a
cable that runs through the channel along the channel's ``yaw`` direction.

Fixtures are kept in file order, which is the order in which the goal cable passes them from the
fixed end; the planner relies on it. The file format (TOML, ``format_version = 1``) is documented
key by key in ``docs/formats.md``; :func:`cableroute.scenario.io.load_scenario` reads it,
:func:`cableroute.scenario.io.save_scenario` writes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from cableroute.core.geometry import polyline_lengths, resample_polyline
from cableroute.core.planning import CableReach
from cableroute.core.types import FixturePoint
from cableroute.scenario.cables import CableSpec

FORMAT_VERSION = 1

CHANNEL_GOAL_WORDS = {"through": (1, -1), "reverse": (-1, 1)}
"""Channel goal words: ``through`` = along ``yaw`` between the posts, ``reverse`` = against it."""


@dataclass(frozen=True)
class FixtureSpec:
    """One fixture as written in a scenario file.

    Attributes:
        name: unique name.
        kind: ``"single"`` (one post) or ``"channel"`` (two posts across a gap).
        position: (x, y) of the post centre (single) or of the channel centre, table frame, m.
        yaw: direction a cable runs through the channel, rad (channels only).
        gap: free gap between the two posts' surfaces, m (channels only).
        post_radius: radius of each post, m.
        post_height: height of each post above the table, m.
        goal: goal sign per fixture point: one entry for a single, two (left post, right post)
            for a channel; ``+1`` = fixture left of the cable.
    """

    name: str
    kind: Literal["single", "channel"]
    position: tuple[float, float]
    goal: tuple[int, ...]
    yaw: float = 0.0
    gap: float = 0.02
    post_radius: float = 0.01
    post_height: float = 0.05

    def points(self) -> list[FixturePoint]:
        """The fixture points (posts) this fixture contributes to the spatial state."""
        post = {"radius": self.post_radius, "height": self.post_height}
        if self.kind == "single":
            return [
                FixturePoint(self.name, self.position, self.goal[0], self.name, "single", **post)
            ]
        normal = np.array([-np.sin(self.yaw), np.cos(self.yaw)])
        offset = (self.gap / 2.0 + self.post_radius) * normal
        centre = np.asarray(self.position, dtype=float)
        left = tuple(float(v) for v in centre + offset)
        right = tuple(float(v) for v in centre - offset)
        return [
            FixturePoint(f"{self.name}.left", left, self.goal[0], self.name, "channel", **post),
            FixturePoint(f"{self.name}.right", right, self.goal[1], self.name, "channel", **post),
        ]


@dataclass(frozen=True)
class Layout:
    """Initial cable shape: ``straight`` along the fixed-end heading, or a ``polyline``.

    Attributes:
        kind: ``"straight"`` or ``"polyline"``.
        points: for a polyline, (x, y) way-points after the fixed end, table frame, m; the cable is
            laid along fixed end -> points, then continues straight along the last segment.
    """

    kind: Literal["straight", "polyline"] = "straight"
    points: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class CameraSpec:
    """RGB-D camera (Intel RealSense D435-like) looking at the table.

    Attributes:
        position: camera centre in the table frame, m.
        target: point the optical axis passes through, table frame, m.
        width, height: image size, px.
        fovy: vertical field of view, degrees.
        depth_noise: whether the D435-like depth noise model is applied.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    width: int = 640
    height: int = 480
    fovy: float = 42.5
    depth_noise: bool = True


@dataclass(frozen=True)
class Appearance:
    """Table, background and lighting; perception is tested against changes of these.

    Attributes:
        table_rgb: table colour in [0, 1].
        table_texture: ``"plain"``, ``"checker"``, ``"wood"`` or ``"noise"``.
        texture_rgb2: second colour of the texture.
        background_rgb: colour of the floor and sky behind the table.
        light_intensity: diffuse intensity of the overhead light in [0, 1].
        light_direction: direction of the overhead light (pointing down), table frame.
    """

    table_rgb: tuple[float, float, float] = (0.82, 0.80, 0.76)
    table_texture: Literal["plain", "checker", "wood", "noise"] = "plain"
    texture_rgb2: tuple[float, float, float] = (0.70, 0.68, 0.64)
    background_rgb: tuple[float, float, float] = (0.25, 0.27, 0.30)
    light_intensity: float = 0.7
    light_direction: tuple[float, float, float] = (0.2, 0.3, -1.0)


TEXTURES = ("plain", "checker", "wood", "noise")


@dataclass(frozen=True)
class Jitter:
    """Per-trial randomisation; trials of one scenario differ only by seed.

    Attributes:
        cable_shape: std of the random lateral bend of the initial cable, m.
        fixture_position: std of fixture position jitter, m.
        cable_heading: std of the fixed-end heading jitter, rad.
    """

    cable_shape: float = 0.01
    fixture_position: float = 0.005
    cable_heading: float = 0.03


@dataclass(frozen=True)
class Scenario:
    """Everything needed to build one routing trial.

    Attributes:
        name: scenario name.
        cable: cable parameters.
        fixed_end: (x, y, heading) of the clamped end, table frame, m / rad; the cable leaves
            the clamp along ``heading``.
        layout: initial cable shape.
        fixtures: the fixtures, in file order (= the order the goal cable passes them).
        camera: camera parameters.
        appearance: table, background, lights.
        jitter: per-trial randomisation.
        table_size: (x, y) extent of the table top, m.
        description: free text.
        source: file the scenario was read from, if any (not compared by ``==``).
    """

    name: str
    cable: CableSpec
    fixed_end: tuple[float, float, float]
    fixtures: tuple[FixtureSpec, ...]
    layout: Layout = field(default_factory=Layout)
    camera: CameraSpec = field(default_factory=CameraSpec)
    appearance: Appearance = field(default_factory=Appearance)
    jitter: Jitter = field(default_factory=Jitter)
    table_size: tuple[float, float] = (1.0, 0.8)
    description: str = ""
    source: str | None = field(default=None, compare=False)

    def fixture_points(self) -> list[FixturePoint]:
        """All posts in spatial-state order (file order, channel = left post then right post)."""
        return [p for f in self.fixtures for p in f.points()]

    def fixture_positions(self) -> NDArray[np.float64]:
        """(K, 2) post positions in spatial-state order, table frame, m."""
        return np.array([p.position for p in self.fixture_points()], dtype=float).reshape(-1, 2)

    def post_cylinders(self) -> NDArray[np.float64]:
        """(K, 4) posts in spatial-state order as ``x, y, radius, height``, table frame, m."""
        rows = [(*p.position, p.radius, p.height) for p in self.fixture_points()]
        return np.array(rows, dtype=float).reshape(-1, 4)

    def goal_signs(self) -> NDArray[np.int8]:
        """(K,) goal signs in spatial-state order."""
        return np.array([p.goal for p in self.fixture_points()], dtype=np.int8)

    def post_radii(self) -> NDArray[np.float64]:
        """(K,) post radii in spatial-state order, m."""
        return np.array([f.post_radius for f in self.fixtures for _ in f.points()], dtype=float)

    def cable_reach(self) -> CableReach:
        """The cable and its clamp as the planner's length check takes them: the fixed end with
        its heading, the cable's length and radius, the clamped first edge (one edge long)."""
        return CableReach(
            tuple(float(v) for v in self.fixed_end),
            float(self.cable.length),
            radius=float(self.cable.radius),
            clamp_length=float(self.cable.edge_length),
        )

    def initial_polyline(self, n: int | None = None) -> NDArray[np.float64]:
        """Nominal initial cable centre-line (before any jitter), from the fixed end.

        Same construction as the simulator: a straight cable along the heading; or fixed end,
        one clamped edge along the heading, the way-points, then straight on along the last
        segment; cut at the cable length.

        Args:
            n: if given, resample to ``n`` points equally spaced in arc length.

        Returns:
            (M, 2) points, table frame, m; total length = ``cable.length``.
        """
        x0, y0, heading = self.fixed_end
        start = np.array([x0, y0], dtype=float)
        direction = np.array([math.cos(heading), math.sin(heading)])
        length = self.cable.length
        if self.layout.kind == "polyline" and self.layout.points:
            pts = np.vstack(
                [
                    start,
                    start + self.cable.edge_length * direction,
                    np.asarray(self.layout.points, float),
                ]
            )
            pts = _extend_to_length(pts, length)
        else:
            pts = np.vstack([start, start + length * direction])
        return resample_polyline(pts, n) if n is not None else pts

    def goal_route(self) -> NDArray[np.float64]:
        """Nominal goal cable centre-line: fixed end, then past each fixture in file order.

        A single post is passed on its goal side, touching it (way-point at post radius +
        cable radius from its centre, perpendicular to the direction from the previous way-point
        to the next fixture); a channel with goal ``through`` (``reverse``) is passed between its
        posts along (against) ``yaw``; a channel with both posts on one side is passed like two
        singles. The route ends at the last fixture; the rest of the cable is free.

        Returns:
            (M, 2) way-points, table frame, m.
        """
        heading = self.fixed_end[2]
        pts: list[NDArray[np.float64]] = [np.array(self.fixed_end[:2], dtype=float)]
        r_cable = self.cable.radius
        for i, fx in enumerate(self.fixtures):
            centre = np.asarray(fx.position, dtype=float)
            nxt = (
                np.asarray(self.fixtures[i + 1].position, float)
                if i + 1 < len(self.fixtures)
                else centre
            )
            travel = nxt - pts[-1]
            if np.linalg.norm(travel) < 1e-9:
                travel = centre - pts[-1]
            if np.linalg.norm(travel) < 1e-9:
                travel = np.array([math.cos(heading), math.sin(heading)])
            travel = travel / np.linalg.norm(travel)
            left = np.array([-travel[1], travel[0]])
            goal = tuple(fx.goal)
            if fx.kind == "channel" and goal in CHANNEL_GOAL_WORDS.values():
                along = np.array([math.cos(fx.yaw), math.sin(fx.yaw)]) * goal[0]
                pts += [centre - fx.post_radius * along, centre + fx.post_radius * along]
                continue
            posts = fx.points()
            ahead = [float(np.dot(np.asarray(p.position) - pts[-1], travel)) for p in posts]
            for p in [posts[k] for k in np.argsort(ahead, kind="stable")]:
                pts.append(
                    np.asarray(p.position, float) - p.goal * left * (fx.post_radius + r_cable)
                )
        return np.array(pts, dtype=float)

    def goal_route_length(self) -> float:
        """Length of :meth:`goal_route`, m."""
        return float(polyline_lengths(self.goal_route())[-1])


def _extend_to_length(pts: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """Cut a polyline at arc length ``length`` or extend it straight along its last segment."""
    s = polyline_lengths(pts)
    if s[-1] >= length:
        k = int(np.searchsorted(s, length))
        k = max(k, 1)
        seg = s[k] - s[k - 1]
        t = (length - s[k - 1]) / seg if seg > 0 else 0.0
        end = pts[k - 1] + t * (pts[k] - pts[k - 1])
        return np.vstack([pts[:k], end])
    steps = np.diff(pts, axis=0)
    norms = np.linalg.norm(steps, axis=1)
    last = steps[np.flatnonzero(norms > 1e-12)[-1]]
    last = last / np.linalg.norm(last)
    return np.vstack([pts, pts[-1] + (length - s[-1]) * last])


def point_polyline_distance(
    points: NDArray[np.floating], poly: NDArray[np.floating]
) -> NDArray[np.float64]:
    """Distance from each point to a polyline (its segments, not only its vertices).

    Args:
        points: (K, 2) points, m.
        poly: (M, 2) polyline, M >= 1, m.

    Returns:
        (K,) distances, m.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    q = np.asarray(poly, dtype=float).reshape(-1, 2)
    if q.shape[0] == 1:
        return np.linalg.norm(p - q[0], axis=1)
    a, ab = q[:-1], np.diff(q, axis=0)
    l2 = np.sum(ab**2, axis=1)
    ap = p[:, None, :] - a[None]
    t = np.divide(np.einsum("ksd,sd->ks", ap, ab), l2, out=np.zeros(ap.shape[:2]), where=l2 > 0)
    t = np.clip(t, 0.0, 1.0)
    d = np.linalg.norm(ap - t[..., None] * ab[None], axis=2)
    return d.min(axis=1)
