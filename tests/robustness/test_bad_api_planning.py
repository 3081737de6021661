"""Bad input to the public planning API (``plan_route``, ``validate_goal``, ``goal_route``,
``routing_order``): a one-line ``PlanningError`` naming the fixture point or the field, never
scipy's or the route geometry's message, nor a misleading "cable needs at least 3 nodes"."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cableroute.core.errors import PlanningError
from cableroute.core.planning import (
    CableReach,
    goal_route,
    plan_route,
    routing_order,
    validate_goal,
)
from cableroute.core.types import FixturePoint

NAN = math.nan


def point(name="A", position=(0.0, 0.05), goal=1, kind="single", radius=0.01) -> FixturePoint:
    return FixturePoint(name, position, goal, name, kind, radius=radius)  # type: ignore[arg-type]


GOOD = point("B", (0.1, -0.05), -1)
REACH = CableReach((-0.3, 0.0), 1.0)

FIXTURES = [
    ("position-nan", point(position=(NAN, 0.05)), "fixture point A: position must be finite"),
    ("position-3d", point(position=(0.0, 0.05, 0.0)), "fixture point A: position must be"),
    ("position-text", point(position="here"), "fixture point A: position must be"),
    ("radius-nan", point(radius=NAN), "fixture point A: radius must be a finite number"),
    ("radius-negative", point(radius=-0.5), "fixture point A: radius must be"),
    ("kind-unknown", point(kind="clip"), "fixture point A: kind must be 'single' or 'channel'"),
    ("not-a-point", (0.0, 0.05), "fixture point #0: expected a FixturePoint"),
]


@pytest.mark.parametrize("case", FIXTURES, ids=[c[0] for c in FIXTURES])
@pytest.mark.parametrize("reach", [None, REACH], ids=["signs-only", "with-reach"])
def test_malformed_fixture_points_refused(case, reach):
    _, bad, phrase = case
    with pytest.raises(PlanningError, match=phrase) as e:
        plan_route([-1, 1], [1, -1], [bad, GOOD], reach=reach)
    assert "\n" not in str(e.value)


REACHES = [
    ("length-nan", CableReach((-0.3, 0.0), NAN), "cable length must be a positive number"),
    ("length-negative", CableReach((-0.3, 0.0), -1.0), "cable length must be a positive"),
    ("radius-nan", CableReach((-0.3, 0.0), 1.0, radius=NAN), "cable radius must be finite"),
    ("radius-negative", CableReach((-0.3, 0.0), 1.0, radius=-1), "cable radius must be"),
    ("clamp-nan", CableReach((-0.3, 0.0, 0.0), 1.0, clamp_length=NAN), "cable clamp_length"),
    ("tail-nan", CableReach((-0.3, 0.0), 1.0, min_tail=NAN), "cable min_tail"),
    ("fixed-end-text", CableReach("ab", 1.0), "fixed end must be"),
]


@pytest.mark.parametrize("case", REACHES, ids=[c[0] for c in REACHES])
def test_malformed_cable_reach_refused(case):
    _, reach, phrase = case
    for call in (
        lambda: validate_goal([1, -1], [point(), GOOD], reach=reach),
        lambda: goal_route([1, -1], [point(), GOOD], reach),
    ):
        with pytest.raises(PlanningError, match=phrase) as e:
            call()
        assert "\n" not in str(e.value)


def test_goal_route_refuses_a_missing_reach():
    with pytest.raises(PlanningError, match="reach must be a CableReach"):
        goal_route([1, -1], [point(), GOOD], None)  # type: ignore[arg-type]


def test_fixed_end_xy_that_is_not_numbers_refused():
    with pytest.raises(PlanningError, match="fixed_end_xy must be"):
        validate_goal([1, -1], [point(), GOOD], fixed_end_xy="ab", cable_length=1.0)


@pytest.mark.parametrize(
    "kwargs, phrase",
    [
        ({"fixed_end": (NAN, 0.0)}, "fixed_end must be"),
        ({"fixed_end": (0.0,)}, "fixed_end must be"),
        ({"nodes": np.zeros(2)}, r"nodes must be an \(N, 2\)"),
    ],
    ids=["fixed-end-nan", "fixed-end-one-number", "nodes-1d"],
)
def test_routing_order_refuses_bad_cable_input(kwargs, phrase):
    """A NaN fixed end silently gave the scenario order; 1-D nodes an IndexError."""
    with pytest.raises(PlanningError, match=phrase):
        routing_order([point(), GOOD], **kwargs)


def test_order_with_none_refused():
    with pytest.raises(PlanningError, match="permutation"):
        plan_route([-1, 1], [1, -1], [point(), GOOD], order=[None, 1])  # type: ignore[list-item]


def test_good_input_plans_as_before():
    plan = plan_route([-1, 1], [1, -1], [point(), GOOD], reach=REACH)
    assert [s.fixture for s in plan.steps] == ["A", "B"]
    assert routing_order([point(), GOOD], fixed_end=(-0.3, 0.0, 0.0)) == [0, 1]


@pytest.mark.parametrize("points", [None, 3, "AB", GOOD], ids=["none", "number", "text", "one"])
def test_fixture_points_that_are_not_a_sequence_refused(points):
    """``plan_route(..., None)`` was a TypeError ('NoneType' object is not iterable)."""
    for call in (
        lambda: plan_route([1], [1], points),
        lambda: validate_goal([1], points),
        lambda: goal_route([1], points, REACH),
        lambda: routing_order(points, fixed_end=(0.0, 0.0)),
    ):
        with pytest.raises(PlanningError, match="fixture_points must be a sequence") as e:
            call()
        assert "\n" not in str(e.value)


# ---------------------------------------------------------------- core geometry helpers

GEOMETRY = [
    ("tangents-one-point", lambda g: g.tangents([[0.0, 0.0, 0.0]]), r"tangents needs an \(M>=2"),
    ("tangents-none", lambda g: g.tangents(None), r"tangents needs an \(M>=2"),
    ("tangents-text", lambda g: g.tangents("abc"), "tangents: points must be an array of numbers"),
    ("lengths-1d", lambda g: g.polyline_lengths([1.0, 2.0]), r"polyline_lengths needs an \(M, D"),
    ("resample-text", lambda g: g.resample_polyline("ab", 3), "resample_polyline: points must be"),
    ("wrap-text", lambda g: g.wrap_angle("a"), "angle must be a number of radians"),
    ("wrap-none", lambda g: g.wrap_angle(None), "angle must be a number of radians"),
    ("rotation-text", lambda g: g.rotation_z("a"), "yaw must be a number of radians"),
]


@pytest.mark.parametrize("case", GEOMETRY, ids=[c[0] for c in GEOMETRY])
def test_geometry_helpers_name_the_argument(case):
    """np.gradient's 'Shape of array too small', an AxisError, or str + float's TypeError."""
    from cableroute.core import geometry

    with pytest.raises(ValueError, match=case[2]) as e:
        case[1](geometry)
    assert "\n" not in str(e.value)


def test_geometry_helpers_keep_numbers():
    from cableroute.core.geometry import rotation_z, tangents, wrap_angle

    assert wrap_angle(np.float32(4.0)) == pytest.approx(4.0 - 2 * math.pi)
    assert wrap_angle(np.array(1.0)) == 1.0
    np.testing.assert_allclose(rotation_z(np.int64(0)), np.eye(3))
    np.testing.assert_allclose(tangents([[0.0, 0.0], [2.0, 0.0]]), [[1.0, 0.0], [1.0, 0.0]])
