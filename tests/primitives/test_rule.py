"""Tests of the primitive interface and the rule-based policy (paper Sec. IV-C1, V-B1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cableroute.core.errors import PrimitiveError
from cableroute.core.geometry import polyline_lengths, resample_polyline, tangents
from cableroute.core.gripper import JAW_OPEN_HALF, StaticScene, clearance
from cableroute.core.planning import Step, plan_route
from cableroute.core.spatial import spatial_state
from cableroute.core.types import FixturePoint
from cableroute.primitives import (
    Policy,
    PrimitiveAction,
    PrimitiveInput,
    RulePolicy,
    nearest_node,
    pick_yaw_at,
    step_primitives,
)
from cableroute.primitives.base import (
    CLAMP_GRIP_MARGIN,
    GRIPPER_CLEARANCE,
    PICK_MARGIN,
    clear_pick_node,
    first_free_node,
    keep_clear,
    pick_clearance,
    pick_span,
)
from cableroute.scenario.model import FixtureSpec

N = 50
LENGTH = 0.8


def straight(y: float = 0.0) -> np.ndarray:
    x = np.linspace(0.0, LENGTH, N)
    return np.stack([x, np.full(N, y), np.full(N, 0.006)], axis=1)


def make_input(nodes, points, goal, holder_xy=None) -> PrimitiveInput:
    fixtures = np.array([p.position for p in points])
    current = spatial_state(nodes, fixtures)
    plan = plan_route(current, goal, points)
    assert len(plan) >= 1
    return PrimitiveInput(nodes, fixtures, tuple(points), plan.steps[0], holder_xy=holder_xy)


def through(prefix: np.ndarray, *points: np.ndarray, direction=(1.0, 0.0), tail: float = 0.3):
    """A hypothetical cable: ``prefix`` nodes, then straight through ``points``, then a tail."""
    last = np.asarray(points[-1], float)
    end = last + tail * np.asarray(direction, float) / np.linalg.norm(direction)
    return resample_polyline(np.vstack([prefix[:, :2], *points, end]), 200)


def post(x: float, y: float, name: str = "F") -> FixturePoint:
    return FixturePoint(name, (x, y), 1, name, "single")


@pytest.mark.parametrize("y, current, target", [(0.03, 1, -1), (-0.03, -1, 1)])
def test_cross_on_straight_cable(y: float, current: int, target: int) -> None:
    nodes = straight()
    j = 20
    points = [post(float(nodes[j, 0]), y)]
    inp = make_input(nodes, points, [target])
    assert spatial_state(nodes, inp.fixtures).as_tuple() == (current,)
    act = RulePolicy().act(inp, "cross")
    assert act.kind == "cross" and act.robot == 1 and not act.hold_after
    assert act.pick_node == j + 5
    np.testing.assert_allclose(act.pick_xy, nodes[j + 5, :2])
    assert act.pick_yaw == pytest.approx(0.0)
    p = np.asarray(points[0].position)
    # d = 5 cm from the fixture, on the side where the cable must run: +y for target -1.
    np.testing.assert_allclose(act.place_xy, p + np.array([0.0, -target * 0.05]), atol=1e-12)
    assert np.linalg.norm(np.asarray(act.place_xy) - p) == pytest.approx(0.05)
    # A cable through the place point has the target sign and is well clear of the post.
    hyp = through(nodes[: j - 5], np.asarray(act.place_xy))
    st = spatial_state(hyp, inp.fixtures, cable_radius=0.006)
    assert st.as_tuple() == (target,) and st.all_confident
    json.dumps(act.to_dict())


def test_stretch_then_cross_on_straight_cable() -> None:
    nodes = straight()
    j = 24
    points = [post(float(nodes[j, 0]), 0.03)]
    inp = make_input(nodes, points, [-1])
    policy = RulePolicy()
    stretch = policy.act(inp, "stretch")
    assert stretch.kind == "stretch" and stretch.robot == 0 and stretch.hold_after
    assert stretch.pick_node == j - 5
    q = np.asarray(stretch.place_xy)
    s = polyline_lengths(nodes[:, :2])
    # Taut but not over-stretched: within the cable length from the clamped edge to the pick node.
    assert np.linalg.norm(q - nodes[1, :2]) <= policy.taut * (s[j - 5] - s[1]) + 1e-12
    # Behind the fixture (toward the fixed end) and a little beyond its line on the target side
    # (+y): e = min(d, w) / 2 = 1.5 cm, then drawn slightly toward the clamp by the taut bound.
    assert q[0] < points[0].position[0] and 0.03 < q[1] < 0.03 + 0.015 + 1e-12
    assert stretch.info["taut_clamped"]
    # The stretch does not flip the fixture ...
    after_stretch = through(nodes[:1], q, nodes[j + 5, :2])
    assert spatial_state(after_stretch, inp.fixtures).as_tuple() == (1,)
    # ... and cross from there does.
    holder = tuple(q)
    inp2 = PrimitiveInput(nodes, inp.fixtures, inp.fixture_points, inp.step, holder_xy=holder)
    cross = policy.act(inp2, "cross")
    after_cross = through(nodes[:1], q, np.asarray(cross.place_xy))
    assert spatial_state(after_cross, inp.fixtures).as_tuple() == (-1,)


def _curvy(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, 0.04, 400))
    steps = LENGTH / 399 * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    dense = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)[:-1]])
    return resample_polyline(dense, N)


@pytest.mark.parametrize("seed", range(6))
def test_hypothetical_cables_agree_with_target_on_curvy_cables(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    nodes = _curvy(seed)
    t = tangents(nodes)
    j = int(rng.integers(12, 38))
    side = int(rng.choice([-1, 1]))
    left = np.array([-t[j, 1], t[j, 0]])
    p = nodes[j] + side * rng.uniform(0.02, 0.04) * left
    points = [post(float(p[0]), float(p[1]))]
    inp = make_input(nodes, points, [-side])
    policy = RulePolicy()
    stretch = policy.act(inp, "stretch")
    cross = policy.act(inp, "cross")
    assert cross.pick_node == j + 5 and stretch.pick_node == j - 5
    q, place = np.asarray(stretch.place_xy), np.asarray(cross.place_xy)
    direction = t[min(j + 5, N - 1)]
    hyp_cross = through(nodes[: j - 5], place, direction=direction)
    assert spatial_state(hyp_cross, inp.fixtures).as_tuple() == (-side,)
    hyp_stretch = through(nodes[:1], q, nodes[j + 5])
    assert spatial_state(hyp_stretch, inp.fixtures).as_tuple() == (side,)
    hyp_both = through(nodes[:1], q, place, direction=direction)
    assert spatial_state(hyp_both, inp.fixtures).as_tuple() == (-side,)


def _channel_input(nodes: np.ndarray, centre: tuple[float, float], yaw: float = 0.0):
    """Input for inserting the straight cable ``nodes`` into a channel at ``centre``."""
    chan = FixtureSpec("C", "channel", centre, (1, -1), yaw=yaw, gap=0.02, post_radius=0.01)
    points = chan.points()
    current = spatial_state(nodes, np.array([p.position for p in points])).as_tuple()
    goal = [1, -1] if current != (1, -1) else [-1, 1]
    return make_input(nodes, points, goal)


def test_side_offset_insert_places_at_channel_centre() -> None:
    nodes = straight(y=-0.06)  # both posts left of the cable: (+1, +1)
    x = float(nodes[20, 0])
    inp = _channel_input(nodes, (x, 0.0))
    assert inp.step.primitive == "insert" and inp.step.fixture == "C.right"
    act = RulePolicy(along_axis=False).act(inp, "insert")
    assert act.pick_node == 25 and act.robot == 1
    np.testing.assert_allclose(act.place_xy, [x, 0.0], atol=1e-12)
    hyp = through(nodes[:15], np.asarray(act.place_xy))
    assert spatial_state(hyp, inp.fixtures).as_tuple() == (1, -1)


@pytest.mark.parametrize("yaw", [0.0, np.pi / 3, -np.pi / 6])
def test_axis_stretch_and_insert_lay_the_cable_through_the_channel(yaw: float) -> None:
    nodes = straight(y=-0.06)
    x = float(nodes[22, 0])
    inp = _channel_input(nodes, (x, 0.0), yaw)
    centre = inp.fixtures.mean(axis=0)
    rule = RulePolicy()
    stretch, insert = rule.act(inp, "stretch"), rule.act(inp, "insert")
    axis = np.asarray(stretch.info["axis"])
    held, put = np.asarray(stretch.place_xy), np.asarray(insert.place_xy)
    # both points on the axis: the held point before the centre, the insert's beyond it
    off = held - centre
    assert abs(float(axis[0] * off[1] - axis[1] * off[0])) < 1e-9
    assert float(np.dot(held - centre, axis)) <= -0.02 + 1e-9
    np.testing.assert_allclose(put, centre + rule.beyond * axis, atol=1e-12)
    # the held span to node 1 stays within the taut bound
    s = polyline_lengths(nodes[:, :2])
    reach = rule.taut * (s[stretch.pick_node] - s[1])
    assert np.linalg.norm(held - nodes[1, :2]) <= reach + 1e-9
    hyp = through(nodes[: stretch.pick_node], held, put, direction=axis)
    signs = spatial_state(hyp, inp.fixtures).as_tuple()
    assert signs[inp.step.fixture_index] == inp.step.target_sign and signs[0] == -signs[1]


@pytest.mark.parametrize("closest, on_axis", [(9, True), (4, False)])
def test_axis_stretch_near_the_clamp_stays_taut(closest: int, on_axis: bool) -> None:
    """Near the clamp the held point may not reach the axis 8 cm before the channel: a nearer
    pick is tried, then the side-offset stretch; the span to node 1 is never stretched."""
    nodes = straight(y=-0.06)
    inp = _channel_input(nodes, (float(nodes[closest, 0]), 0.0), np.pi / 6)
    act = RulePolicy().act(inp, "stretch")
    s = polyline_lengths(nodes[:, :2])
    held = np.asarray(act.place_xy)
    assert np.linalg.norm(held - nodes[1, :2]) <= 0.9 * (s[act.pick_node] - s[1]) + 1e-9
    assert bool(act.info.get("along_axis")) == on_axis
    assert ("side" in act.info) == (not on_axis)


def test_pick_nodes_are_clamped_to_the_chain() -> None:
    nodes = straight()
    near_loose = [post(float(nodes[47, 0]), 0.03)]
    inp = make_input(nodes, near_loose, [-1])
    assert RulePolicy().act(inp, "cross").pick_node == N - 1
    near_fixed = [post(float(nodes[3, 0]), 0.03)]
    inp = make_input(nodes, near_fixed, [-1])
    assert RulePolicy().act(inp, "stretch").pick_node == 1


def test_cross_picks_beyond_the_holder() -> None:
    nodes = straight()
    points = [post(float(nodes[20, 0]), 0.03)]
    inp = make_input(nodes, points, [-1], holder_xy=tuple(nodes[27, :2]))
    act = RulePolicy().act(inp, "cross")
    assert act.pick_node == 28 and act.info["moved_past_holder"] == 27


def test_parameters_are_overridable() -> None:
    nodes = straight()
    points = [post(float(nodes[20, 0]), 0.03)]
    inp = make_input(nodes, points, [-1])
    act = RulePolicy(c=3, d=0.08).act(inp, "cross")
    assert act.pick_node == 23
    np.testing.assert_allclose(act.place_xy, [nodes[20, 0], 0.11])
    with pytest.raises(ValueError):
        RulePolicy(c=0)
    with pytest.raises(ValueError):
        RulePolicy(d=-0.1)
    with pytest.raises(PrimitiveError, match="unknown primitive"):
        RulePolicy().act(inp, "twist")  # type: ignore[arg-type]


def test_rule_policy_is_a_policy() -> None:
    assert isinstance(RulePolicy(), Policy)
    assert RulePolicy().name == "rule"


def test_step_primitives_follow_the_paper_protocol() -> None:
    step = Step(0, "F", 0, "cross", -1, (1,), (-1,))
    assert step_primitives(step) == ("stretch", "cross")
    step = Step(0, "C.left", 0, "insert", 1, (-1,), (1,), stretch_first=False)
    assert step_primitives(step) == ("insert",)


def test_pick_yaw_is_cable_direction_modulo_half_turn() -> None:
    angle = np.pi / 6
    s = np.linspace(0, 0.5, 20)
    nodes = np.stack([np.cos(angle) * s, np.sin(angle) * s], axis=1)
    assert pick_yaw_at(nodes, 5) == pytest.approx(angle)
    assert pick_yaw_at(nodes[::-1], 5) == pytest.approx(angle)  # opposite direction, same grasp
    vertical = np.stack([np.zeros(20), s], axis=1)
    assert pick_yaw_at(vertical, 0) == pytest.approx(-np.pi / 2)
    assert nearest_node(nodes, nodes[7] + 0.001) == 7


def test_input_and_action_validation() -> None:
    nodes = straight()
    points = [post(0.3, 0.03)]
    inp = make_input(nodes, points, [-1])
    assert inp.node_spacing == pytest.approx(LENGTH / (N - 1))
    assert PrimitiveInput(nodes[:, :2], inp.fixtures, points, inp.step).nodes.shape == (N, 3)
    with pytest.raises(PrimitiveError, match="fixture positions"):
        PrimitiveInput(nodes, np.zeros((2, 2)), points, inp.step)
    with pytest.raises(PrimitiveError, match="NaN"):
        PrimitiveInput(np.full((N, 3), np.nan), inp.fixtures, points, inp.step)
    ok = dict(kind="cross", robot=1, pick_xy=(0, 0), pick_yaw=0.0, place_xy=(1, 1), pick_node=3)
    assert PrimitiveAction(**ok, hold_after=False).pick_xy == (0.0, 0.0)
    with pytest.raises(PrimitiveError, match="robot"):
        PrimitiveAction(**{**ok, "robot": 2}, hold_after=False)
    with pytest.raises(PrimitiveError, match="JSON"):
        PrimitiveAction(**ok, hold_after=False, info={"x": object()})
    with pytest.raises(PrimitiveError, match="non-finite"):
        PrimitiveAction(**{**ok, "place_xy": (np.nan, 0.0)}, hold_after=False)


def test_keep_clear_pushes_places_out_of_post_discs() -> None:
    posts = np.array([[0.0, 0.0], [0.05, 0.0]])
    pt, moved = keep_clear([0.01, 0.0], posts)
    assert moved and np.all(np.linalg.norm(posts - pt, axis=1) >= GRIPPER_CLEARANCE - 1e-9)
    pt, moved = keep_clear([0.2, 0.2], posts)
    assert not moved and np.allclose(pt, [0.2, 0.2])
    pt, moved = keep_clear([0.025, 0.0], posts, ignore=(0, 1))  # a channel's centre
    assert not moved


def test_rule_stretch_does_not_hold_the_cable_against_an_earlier_post() -> None:
    nodes = straight()
    target = post(float(nodes[20, 0]), 0.03, "F")
    alone = make_input(nodes, [target], [-1])
    held = np.asarray(RulePolicy().act(alone, "stretch").place_xy)
    # an earlier post 1 cm from where the stretch would hold the cable
    points = [post(float(held[0]), float(held[1]) - 0.01, "E"), target]
    fixtures = np.array([p.position for p in points])
    now = spatial_state(nodes, fixtures).signs
    step = plan_route(now, [int(now[0]), -1], points).steps[0]  # E stays, F flips
    inp = PrimitiveInput(nodes, fixtures, tuple(points), step)
    act = RulePolicy().act(inp, "stretch")
    assert act.info.get("kept_clear")
    assert np.linalg.norm(np.asarray(act.place_xy) - fixtures[0]) >= GRIPPER_CLEARANCE - 1e-9


def _single_step(nodes: np.ndarray, points: list, **kw) -> PrimitiveInput:
    fixtures = np.array([p.position for p in points])
    now = spatial_state(nodes, fixtures).signs
    goal = [-int(now[0]), *(int(v) for v in now[1:])]
    return PrimitiveInput(
        nodes, fixtures, tuple(points), plan_route(now, goal, points).steps[0], **kw
    )


def test_clear_pick_node_moves_the_open_jaws_off_a_post() -> None:
    nodes = straight()
    target = post(float(nodes[40, 0]), 0.04, "F")
    side = post(float(nodes[20, 0]), 0.015, "G")  # the open jaws at node 20 come down on it
    inp = _single_step(nodes, [target, side])
    assert pick_clearance(inp, 20) < 0.0
    k = clear_pick_node(inp, 20)
    assert k != 20 and abs(k - 20) <= 3
    assert pick_clearance(inp, k) >= PICK_MARGIN
    # the same check as the simulated arm's collision detection: the gripper clears the post
    scene = StaticScene(np.array([side.position]), np.array([0.01]), np.array([0.05]))
    tcp = np.array([[nodes[k, 0], nodes[k, 1], 0.007]])
    rot = pick_yaw_at(nodes, k) - np.pi / 2
    assert clearance(tcp, rot, JAW_OPEN_HALF, scene, posts_only=True)[0] >= PICK_MARGIN
    assert clear_pick_node(inp, 30) == 30  # already clear
    # nothing clear in range: the node with the most clearance
    assert clear_pick_node(inp, 20, lo=19, hi=21) in (19, 21)


def test_clear_pick_node_takes_the_post_radius() -> None:
    nodes = straight()
    target = post(float(nodes[40, 0]), 0.04, "F")
    thin = _single_step(nodes, [target, post(float(nodes[20, 0]), 0.045, "G")])
    wide = FixturePoint("G", (float(nodes[20, 0]), 0.045), 1, "G", "single", radius=0.02)
    fat = _single_step(nodes, [target, wide])
    assert clear_pick_node(thin, 20) == 20
    assert clear_pick_node(fat, 20) != 20


def test_picks_never_land_on_the_clamped_length() -> None:
    nodes = straight()
    target = post(float(nodes[6, 0]), 0.02, "F")
    inp = _single_step(nodes, [target], clamp_length=0.02)
    lo = first_free_node(inp)
    s = polyline_lengths(nodes[:, :2])
    assert s[lo] >= 0.02 + CLAMP_GRIP_MARGIN > s[lo - 1]
    assert pick_span(inp, "stretch")[0] == lo
    assert RulePolicy().act(inp, "stretch").pick_node >= lo
    assert first_free_node(_single_step(nodes, [target])) == 1  # clamp unknown: node 1


def test_rule_cross_does_not_pick_where_the_cable_touches_a_post() -> None:
    nodes = straight()
    target = post(float(nodes[20, 0]), 0.03, "F")
    # an unrelated post touching the cable at node 25, the rule's pick (j + c)
    points = [target, post(float(nodes[25, 0]), -0.015, "G")]
    fixtures = np.array([p.position for p in points])
    now = spatial_state(nodes, fixtures).signs
    inp = PrimitiveInput(
        nodes, fixtures, tuple(points), plan_route(now, [-1, int(now[1])], points).steps[0]
    )
    act = RulePolicy().act(inp, "cross")
    assert act.info["pick_moved_off_post"] == 25
    assert pick_clearance(inp, act.pick_node) >= PICK_MARGIN


def test_wrap_aware_stretch_respects_the_path_round_an_earlier_post() -> None:
    # the cable runs up round post E at the apex, then down to target F
    corners = np.array([[0.0, 0.0], [0.15, 0.09], [0.3, 0.0], [0.8, 0.0]])
    nodes = resample_polyline(corners, N)
    nodes = np.column_stack([nodes, np.full(N, 0.006)])
    e_post = np.array([0.15, 0.105])
    j = int(np.argmin(np.abs(nodes[:, 0] - 0.33)))
    points = [post(*e_post, "E"), post(float(nodes[j, 0]), -0.04, "F")]
    fixtures = np.array([p.position for p in points])
    now = spatial_state(nodes, fixtures).signs
    inp = PrimitiveInput(
        nodes, fixtures, tuple(points), plan_route(now, [int(now[0]), 1], points).steps[0]
    )
    s = polyline_lengths(nodes[:, :2])

    def path(act: PrimitiveAction) -> float:
        held = np.asarray(act.place_xy)
        return float(np.linalg.norm(e_post - nodes[1, :2]) + np.linalg.norm(held - e_post))

    wrapped = RulePolicy().act(inp, "stretch")
    straight_only = RulePolicy(wrap_aware=False).act(inp, "stretch")
    budget = 0.9 * (s[wrapped.pick_node] - s[1])
    assert wrapped.info.get("wrap_clamped") and path(wrapped) <= budget + 1e-6
    assert path(straight_only) > budget
