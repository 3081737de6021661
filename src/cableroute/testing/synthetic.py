"""Synthetic cable point clouds with known answers, for tests and benchmarks (pure numpy).

Cable centre lines are planar curves integrated from a curvature profile, so they keep their
length exactly while they deform; points are sampled on the tube around the centre line (the top
half, as a camera above the table sees it, or the whole surface) with seeded noise.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.geometry import resample_polyline, tangents


def curve_from_curvature(
    curvature: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    *,
    length: float = 0.8,
    start: ArrayLike = (-0.4, 0.0, 0.006),
    heading: float = 0.0,
    n: int = 801,
) -> NDArray[np.float64]:
    """Planar centre line (constant height) with curvature ``curvature(s)``, 1/m.

    Args:
        curvature: maps (n,) arc lengths in [0, length], m, to (n,) signed curvature, 1/m
            (positive turns left, seen from above).
        length: arc length, m.
        start: (3,) first point, table frame, m.
        heading: initial direction in the table xy plane, rad from +x.
        n: number of samples.

    Returns:
        (n, 3) points equally spaced in arc length, table frame, m.
    """
    s = np.linspace(0.0, length, n)
    k = np.asarray(curvature(s), dtype=np.float64) * np.ones_like(s)
    ds = s[1] - s[0]
    theta = heading + np.concatenate([[0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * ds)])
    mid = 0.5 * (theta[1:] + theta[:-1])
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(np.stack([np.cos(mid), np.sin(mid)], 1) * ds, 0)])
    p0 = np.asarray(start, dtype=np.float64).reshape(3)
    return np.column_stack([xy + p0[:2], np.full(n, p0[2])])


def s_curve(length: float = 0.8, amplitude: float = 12.0, **kw: Any) -> NDArray[np.float64]:
    """An S shape: curvature ``amplitude * sin(2 pi s / length)`` (``kw``: start, heading, n)."""
    return curve_from_curvature(
        lambda s: amplitude * np.sin(2 * np.pi * s / length), length=length, **kw
    )


def u_curve(length: float = 0.8, turn_radius: float = 0.08, **kw: Any) -> NDArray[np.float64]:
    """A U shape: straight legs joined by a half circle of ``turn_radius`` in the middle."""
    arc = np.pi * turn_radius
    lo, hi = 0.5 * (length - arc), 0.5 * (length + arc)
    return curve_from_curvature(
        lambda s: np.where((s >= lo) & (s <= hi), 1.0 / turn_radius, 0.0), length=length, **kw
    )


def loop_curve(
    length: float = 0.8,
    loop_radius: float = 0.05,
    *,
    start: ArrayLike = (-0.4, 0.0, 0.006),
    lift: float = 0.0,
    n: int = 801,
) -> NDArray[np.float64]:
    """A cable that crosses itself once, an alpha-shaped loop: a straight lead down to the
    right, the crossing, a loop of ``loop_radius`` whose centre lies two radii below the
    crossing (so the two passes cross at 60 degrees), and a straight lead up to the right.

    ``lift`` raises the second pass over the crossing by that much (the strand on top, lifted
    clear of the one below), m. Returns (n, 3) points equally spaced in arc length, m.
    """
    r = float(loop_radius)
    phi = np.arcsin(0.5)  # centre 2 r below the crossing
    tangent = np.sqrt(3.0) * r  # crossing to the tangent points
    u1, u2 = np.array([np.sin(phi), -np.cos(phi)]), np.array([np.sin(phi), np.cos(phi)])
    centre = np.array([0.0, -2.0 * r])
    t1 = tangent * u1
    a1 = np.arctan2(*(t1 - centre)[::-1])
    arc = np.pi + 2.0 * phi  # the long way round, clockwise from one tangent point to the other
    lead = 0.5 * (length - 2.0 * tangent - arc * r)
    if lead <= 0:
        raise ValueError(f"a loop of radius {loop_radius} m does not fit in {length} m")
    ang = a1 - np.linspace(0.0, arc, 400)
    xy = np.vstack(
        [
            -lead * u1,
            t1,
            centre + r * np.column_stack([np.cos(ang), np.sin(ang)]),
            lead * u2,
        ]
    )
    p0 = np.asarray(start, dtype=np.float64).reshape(3)
    line = np.column_stack([xy - xy[0] + p0[:2], np.full(len(xy), p0[2])])
    line = resample_polyline(line, n)
    if lift:  # the second pass, within 2 radii of the crossing, goes over the first
        dist = np.linalg.norm(line[:, :2] - (p0[:2] + lead * u1), axis=1) / (2.0 * r)
        second = (dist < 1.0) & (np.arange(n) > n // 2)
        line[second, 2] += lift * np.cos(0.5 * np.pi * dist[second]) ** 2
    return line


def sample_tube(
    centre_line: NDArray[np.floating],
    n_points: int,
    rng: np.random.Generator,
    *,
    radius: float = 0.006,
    noise: float = 0.001,
    top_only: bool = True,
) -> NDArray[np.float64]:
    """Points on the surface of the tube of ``radius`` around a centre line.

    Args:
        centre_line: (K, 3) densely sampled centre line, m.
        n_points: number of points.
        rng: random generator.
        radius: tube radius, m.
        noise: standard deviation of isotropic Gaussian noise added to each point, m.
        top_only: only the upper half of the tube (what a camera above the table sees).

    Returns:
        (n_points, 3) points, table frame, m.
    """
    line = resample_polyline(np.asarray(centre_line, dtype=np.float64), 400)
    tan = tangents(line)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, tan)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    normal = np.cross(tan, side)
    u = rng.uniform(0.0, len(line) - 1, n_points)
    i = np.minimum(u.astype(int), len(line) - 2)
    f = (u - i)[:, None]
    centre = line[i] * (1 - f) + line[i + 1] * f
    phi = rng.uniform(0.0, np.pi, n_points) if top_only else rng.uniform(0, 2 * np.pi, n_points)
    offset = radius * (np.cos(phi)[:, None] * side[i] + np.sin(phi)[:, None] * normal[i])
    return centre + offset + rng.normal(0.0, noise, (n_points, 3))


def occlude_disc(
    points: NDArray[np.floating], centre: ArrayLike, radius: float
) -> NDArray[np.float64]:
    """Drop the points whose xy lies within ``radius`` of ``centre`` (a gripper seen from above)."""
    pts = np.asarray(points, dtype=np.float64)
    c = np.asarray(centre, dtype=np.float64).reshape(-1)[:2]
    return pts[np.linalg.norm(pts[:, :2] - c, axis=1) > radius]


def add_outliers(
    points: NDArray[np.floating],
    fraction: float,
    rng: np.random.Generator,
    *,
    low: ArrayLike = (-0.5, -0.4, 0.0),
    high: ArrayLike = (0.5, 0.4, 0.03),
) -> NDArray[np.float64]:
    """Append ``fraction * len(points)`` points uniform in the box ``[low, high]``."""
    pts = np.asarray(points, dtype=np.float64)
    k = int(round(fraction * len(pts)))
    return np.concatenate([pts, rng.uniform(low, high, (k, 3))], axis=0)


def deforming_sequence(
    n_frames: int,
    rng: np.random.Generator,
    *,
    n_points: int = 2000,
    n_nodes: int = 50,
    length: float = 0.8,
    start: ArrayLike = (-0.4, 0.0, 0.006),
    occluder_radius: float | None = 0.04,
    radius: float = 0.006,
    noise: float = 0.001,
    speed: float = 1.0,
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]:
    """A cable clamped at ``start`` that bends smoothly over time, with a gripper-sized occluder.

    The curvature is a sum of three low-order modes and a local bend (5 cm wide, up to 15 1/m)
    at a cable point that drifts along the cable; their amplitudes and the clamp heading follow
    smooth random trajectories. The occluder sits over that point, as a gripper bending the cable
    there would.

    Args:
        n_frames: number of frames T.
        rng: random generator.
        n_points: points sampled per frame before occlusion.
        n_nodes: ground-truth nodes per frame.
        length: cable length, m.
        start: (3,) fixed end (centre line height), m.
        occluder_radius: radius of the occluding disc, m (None: no occlusion).
        radius: cable radius, m.
        noise: point noise, m.
        speed: scales how fast the shape changes per frame.

    Returns:
        ``(points, nodes_gt, occluder)``: T arrays (M_t, 3) of points; (T, n_nodes, 3) centre-line
        nodes equally spaced from the fixed end; (T, 2) occluder centres (NaN when none).
    """
    t = np.arange(n_frames) * speed / 30.0
    freq = rng.uniform(0.03, 0.08, (5,))
    phase = rng.uniform(0, 2 * np.pi, (5,))
    amp = np.array([4.0, 6.0, 5.0, 0.35, 15.0])
    coeff = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    grip_s = length * (0.55 + 0.25 * np.sin(2 * np.pi * 0.04 * t + rng.uniform(0, 6.3)))
    points, nodes, occ = [], [], []
    for k in range(n_frames):
        a1, a2, a3, h, ag = coeff[k]
        sg = grip_s[k]

        def kappa(
            s: NDArray[np.float64],
            a1: float = a1,
            a2: float = a2,
            a3: float = a3,
            ag: float = ag,
            sg: float = sg,
        ) -> NDArray[np.float64]:
            u = s / length
            # three global modes plus a local bend where the "gripper" holds the cable
            return (
                a1 * np.sin(np.pi * u)
                + a2 * np.sin(2 * np.pi * u)
                + a3 * np.cos(3 * np.pi * u)
                + ag * np.exp(-0.5 * ((s - sg) / 0.05) ** 2)
            )

        line = curve_from_curvature(kappa, length=length, start=start, heading=float(h))
        nodes.append(resample_polyline(line, n_nodes))
        pts = sample_tube(line, n_points, rng, radius=radius, noise=noise)
        if occluder_radius is not None:
            j = int(round(grip_s[k] / length * (len(line) - 1)))
            c = line[j, :2]
            pts = occlude_disc(pts, c, occluder_radius)
            occ.append(c)
        else:
            occ.append(np.full(2, np.nan))
        points.append(pts)
    return points, np.asarray(nodes), np.asarray(occ)
