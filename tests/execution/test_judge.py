"""The strict judge on hand-built cables: correct routes pass, flattering ones do not."""

from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.types import FixturePoint
from cableroute.execution.judge import judge_route, passes_through_itself

R = 0.006  # cable radius


def line(*xy, z=R, n=80):
    """A cable through the given (x, y) way-points, resampled, lying on the table."""
    from cableroute.core.geometry import resample_polyline

    pts = resample_polyline(np.array(xy, dtype=float), n)
    return np.column_stack([pts, np.full(len(pts), z)])


def post(name, x, y, *, kind="single", fixture=None, radius=0.01, height=0.05):
    return FixturePoint(name, (x, y), 1, fixture or name, kind, radius, height)


A = post("A", 0.0, 0.03)  # 3 cm left of a cable along +x


def test_a_cable_passing_beside_a_post_realises_its_side():
    cable = line((-0.3, 0.0), (0.3, 0.0))
    assert judge_route(cable, [A], [1], R).success
    wrong = judge_route(cable, [A], [-1], R)
    assert not wrong.success and "wrong side" in wrong.reason


def test_a_cable_resting_on_the_post_top_is_not_beside_it():
    cable = line((-0.3, 0.0), (0.3, 0.0))
    cable[np.abs(cable[:, 0]) < 0.03, 2] = A.height + R  # lifted over the post top
    cable[:, 1] = np.where(np.abs(cable[:, 0]) < 0.03, 0.025, cable[:, 1])
    v = judge_route(cable, [A], [1], R)
    assert not v.success and "rests on top of A" in v.reason


def test_a_post_the_cable_ends_short_of_is_not_passed():
    cable = line((-0.3, 0.0), (-0.06, 0.0))  # ends 6 cm before the post's x
    v = judge_route(cable, [A], [1], R)
    assert not v.success and "ends short of A" in v.reason


def test_a_margin_past_the_post_asks_the_cable_to_run_further_on():
    # A is 3 cm off the cable: it must run on 1 cm + its 1.4 cm gap to the post's surface
    cable = line((-0.3, 0.0), (0.03, 0.0))  # 3 cm past the post's closest point
    assert judge_route(cable, [A], [1], R).success
    short = judge_route(cable, [A], [1], R, past_margin=0.01)
    assert not short.success and "ends short of A" in short.reason
    # the signs alone would call it passed: the post is left of the cable's last direction
    from cableroute.core.spatial import spatial_state

    assert spatial_state(cable, [A.position], cable_radius=R).signs[0] == 1


def test_a_cable_wrapped_round_a_post_fails():
    t = np.linspace(-np.pi / 2, 2 * np.pi, 120)
    loop = np.column_stack([0.02 * np.cos(t), 0.03 + 0.02 * np.sin(t), np.full(t.size, R)])
    lead_in = line((-0.3, 0.01), (0.0, 0.01), n=30)
    cable = np.vstack([lead_in, loop, line((0.02, 0.03), (0.3, 0.03), n=30)])
    cable[len(lead_in) + 80 :, 2] = 3 * R  # the last part lies over the first: physical
    v = judge_route(cable, [A], [1], R)
    assert not v.self_crossing
    assert not v.success and "wrapped" in v.reason and "turns round A" in v.reason


def crossing_cable():
    """Along +x, round, and back across its own first stretch at x = 0."""
    return line((-0.2, 0.0), (0.2, 0.0), (0.2, 0.1), (0.0, 0.1), (0.0, -0.1), n=120)


def test_a_cable_passing_through_itself_is_detected_and_one_lying_across_is_not():
    flat = crossing_cable()
    assert passes_through_itself(flat, R)
    assert "passes through itself" in judge_route(flat, [A], [1], R).reason
    over = flat.copy()
    second = np.arange(len(over)) > 80
    over[second & (np.abs(over[:, 1]) < 0.02), 2] = 3 * R  # the second strand lies on top
    assert not passes_through_itself(over, R)


def channel(yaw=0.0, gap=0.02, radius=0.01, height=0.05):
    c, s = np.cos(yaw), np.sin(yaw)
    off = (gap / 2 + radius) * np.array([-s, c])
    left = post("C.left", *off, kind="channel", fixture="C", radius=radius, height=height)
    right = post("C.right", *(-off), kind="channel", fixture="C", radius=radius, height=height)
    return [left, right]


def test_a_cable_through_a_channel_once_below_the_tops_passes():
    cable = line((-0.3, 0.0), (0.3, 0.0))
    assert judge_route(cable, channel(), [1, -1], R).success


def test_a_cable_on_top_of_a_channel_is_not_through_it():
    cable = line((-0.3, 0.0), (0.3, 0.0))
    cable[np.abs(cable[:, 0]) < 0.02, 2] = 0.05 + R
    v = judge_route(cable, channel(), [1, -1], R)
    assert not v.success and "on top of C" in v.reason


def test_a_cable_weaving_through_a_channel_twice_fails():
    wide = channel(gap=0.04)
    y = 0.008
    cable = line((-0.05, -y), (0.1, -y), (0.1, -0.1), (-0.1, -0.1), (-0.1, y), (0.3, y), n=160)
    v = judge_route(cable, wide, [1, -1], R)
    assert not v.self_crossing
    assert not v.success and "crosses the gap of C 2 times, not once" in v.reason


def test_channel_posts_passed_on_one_side_are_judged_like_singles():
    cable = line((-0.3, -0.06), (0.3, -0.06))  # both posts left of the cable
    assert judge_route(cable, channel(), [1, 1], R).success
    assert not judge_route(cable, channel(), [1, -1], R).success


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="finite"):
        judge_route(np.full((5, 3), np.nan), [A], [1], R)
    with pytest.raises(ValueError, match="wanted signs"):
        judge_route(line((-0.3, 0.0), (0.3, 0.0)), [A], [1, -1], R)
