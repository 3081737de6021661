"""The taut route past round posts: known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cableroute.core.geometry import polyline_lengths
from cableroute.core.route_geometry import (
    ARC_STEP,
    RouteGeometryError,
    tangent_segment,
    taut_route,
)
from cableroute.core.spatial import spatial_state


def test_a_straight_line_tangent_to_posts_on_alternate_sides() -> None:
    # Posts of radius 1 cm whose circles touch the x axis from above (left) and below (right).
    route = taut_route([0, 0], [[0.2, 0.01], [0.4, -0.01], [0.6, 0.01]], [0.01] * 3, [1, -1, 1])
    assert route.length == pytest.approx(0.6)
    assert route.contacts[-1] == 2 and route.wraps == pytest.approx((0.0,) * len(route.contacts))
    np.testing.assert_allclose(route.points[-1], [0.6, 0.0], atol=1e-12)
    np.testing.assert_allclose(route.end_direction, [1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("degrees", [30, 90, 150, 200])
def test_wrapping_a_post_by_a_known_angle(degrees: float) -> None:
    # The path arrives along a tangent of length a, turns theta round the circle (radius R) and
    # leaves along a tangent of length b to an end point: length = a + R theta + b.
    theta, r, a, b = math.radians(degrees), 0.03, 0.2, 0.15
    c = np.array([0.1, 0.05])
    phi = -math.pi / 2
    t1 = c + r * np.array([math.cos(phi), math.sin(phi)])
    t2 = c + r * np.array([math.cos(phi + theta), math.sin(phi + theta)])
    u1 = np.array([-math.sin(phi), math.cos(phi)])
    u2 = np.array([-math.sin(phi + theta), math.cos(phi + theta)])
    start, end = t1 - a * u1, t2 + b * u2
    route = taut_route(start, [c, end], [r, 0.0], [1, 1])
    assert route.contacts == (0, 1)
    assert route.wraps[0] == pytest.approx(theta)
    assert route.length == pytest.approx(a + r * theta + b)
    # the sampled polyline is the same path (arcs sampled: a little shorter)
    assert polyline_lengths(route.points)[-1] == pytest.approx(route.length, rel=2e-3)
    # and it never enters the circle
    d = np.linalg.norm(route.points - c, axis=1)
    assert d.min() >= r - 1e-9


def test_mirrored_route_wraps_clockwise_with_the_same_length() -> None:
    left = taut_route([0, 0], [[0.5, 0.1], [0.6, 1.0]], [0.1, 0.0], [1, 1])
    right = taut_route([0, 0], [[0.5, -0.1], [0.6, -1.0]], [0.1, 0.0], [-1, -1])
    assert left.length == pytest.approx(0.5 + 0.1 * math.pi / 2 + 0.9)
    assert right.length == pytest.approx(left.length)
    assert right.wraps == pytest.approx(left.wraps)


def test_a_post_the_path_need_not_touch_is_left_out() -> None:
    # The straight path to the last post already keeps the first one, 20 cm to its left, there.
    route = taut_route([0, 0], [[0.3, 0.2], [0.6, 0.0]], [0.01, 0.01], [1, 1])
    assert route.contacts == (1,)
    assert route.length == pytest.approx(math.sqrt(0.6**2 - 0.01**2))
    s = spatial_state(np.vstack([route.points, [0.7, 0.0]]), [[0.3, 0.2]])
    assert s.signs[0] == 1


def test_the_route_keeps_every_post_on_its_side() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = 0.1 + 0.1 * np.arange(5) + rng.uniform(0.0, 0.03, 5)
        centres = np.c_[x, rng.uniform(-0.06, 0.06, 5)]
        sides = rng.choice([-1, 1], 5)
        route = taut_route([0, 0], centres, [0.012] * 5, sides)
        tail = route.points[-1] + 0.05 * route.end_direction
        nodes = np.vstack([route.points, tail])
        s = spatial_state(nodes, centres)
        np.testing.assert_array_equal(s.signs, sides)
        # the sampled arcs are chords, inside the circle by at most R (1 - cos(ARC_STEP / 2))
        assert np.all(np.abs(s.signed_distance) >= 0.012 * math.cos(ARC_STEP / 2) - 1e-9)


def test_outer_and_inner_tangents() -> None:
    c1, c2 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    t1, t2 = tangent_segment(c1, 0.1, 1, c2, 0.1, 1)  # both circles left: below them
    np.testing.assert_allclose([t1, t2], [[0.0, -0.1], [1.0, -0.1]], atol=1e-12)
    t1, t2 = tangent_segment(c1, 0.1, 1, c2, 0.1, -1)  # crossing tangent
    assert np.linalg.norm(t2 - t1) == pytest.approx(math.sqrt(1.0 - 0.2**2))
    assert tangent_segment(c1, 0.6, 1, c2, 0.6, -1) is None  # overlapping: no crossing tangent


def test_impossible_routes_raise() -> None:
    with pytest.raises(RouteGeometryError, match="starts inside post 0"):
        taut_route([0.0, 0.0], [[0.005, 0.0]], [0.01], [1])
    with pytest.raises(RouteGeometryError, match="cannot pass between posts 0 and 1") as info:
        taut_route([0.0, 0.0], [[0.3, 0.01], [0.31, -0.01]], [0.012, 0.012], [1, -1])
    assert (info.value.first, info.value.second) == (0, 1)
    with pytest.raises(ValueError, match="sides must be"):
        taut_route([0.0, 0.0], [[0.3, 0.0]], [0.01], [0])


def test_clear_descent_moves_a_place_off_a_post_only_when_it_must() -> None:
    from cableroute.core.gripper import StaticScene, clear_descent, clearance

    scene = StaticScene(np.array([[0.0, 0.0]]), np.array([0.01]), np.array([0.05]))
    args = (0.07, 0.006, 0.0, 0.0045, scene)
    far = np.array([0.2, 0.1])
    np.testing.assert_array_equal(clear_descent(far, *args, max_shift=0.03, tolerance=0.001), far)
    moved = clear_descent(np.zeros(2), *args, max_shift=0.04, tolerance=0.001)
    assert moved is not None and 0.01 < np.hypot(*moved) <= 0.04
    path = np.column_stack([np.tile(moved, (65, 1)), np.linspace(0.07, 0.006, 65)])
    assert clearance(path, 0.0, 0.0045, scene, posts_only=True).min() >= -0.001
    assert clear_descent(np.zeros(2), *args, max_shift=0.005, tolerance=0.001) is None


def test_clear_descent_along_an_axis_moves_the_place_only_along_it() -> None:
    from cableroute.core.gripper import StaticScene, clear_descent

    scene = StaticScene(np.array([[0.0, 0.0]]), np.array([0.01]), np.array([0.05]))
    args = (0.07, 0.006, 0.0, 0.0045, scene)
    ring = clear_descent(np.zeros(2), *args, max_shift=0.06, tolerance=0.001)
    for along in ([1.0, 0.0], [0.0, -2.0]):
        moved = clear_descent(np.zeros(2), *args, max_shift=0.06, tolerance=0.001, along=along)
        assert moved is not None
        unit = np.asarray(along) / np.linalg.norm(along)
        np.testing.assert_allclose(moved, unit * np.linalg.norm(moved), atol=1e-12)
        assert np.linalg.norm(moved) >= np.linalg.norm(ring) - 1e-9  # a ray, not the ring
    with pytest.raises(ValueError, match="along"):
        clear_descent(np.zeros(2), *args, max_shift=0.06, tolerance=0.001, along=[0.0, 0.0])
