"""Tests of the spatial state (paper Sec. IV-B)."""

from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import resample_polyline, tangents
from cableroute.core.spatial import (
    REASON_CHAIN_END,
    REASON_CIRCLES,
    REASON_ON_CABLE,
    project_onto_cable,
    sign_word,
    signs_from_words,
    spatial_state,
    winding_turns,
)
from cableroute.core.types import SIGN_WORDS
from cableroute.scenario.model import FixtureSpec


def straight(n: int = 50, length: float = 0.8) -> np.ndarray:
    x = np.linspace(0.0, length, n)
    return np.stack([x, np.zeros(n), np.full(n, 0.006)], axis=1)


def test_straight_cable_left_is_plus_right_is_minus() -> None:
    nodes = straight()
    fixtures = np.array([[0.2, 0.03], [0.4, -0.03], [0.55, 0.1], [0.7, -0.001 - 0.05]])
    st = spatial_state(nodes, fixtures, cable_radius=0.006)
    assert st.as_tuple() == (1, -1, 1, -1)
    assert st.all_confident
    assert st.reasons == ("", "", "", "")
    np.testing.assert_allclose(st.signed_distance, [0.03, -0.03, 0.1, -0.051], atol=1e-12)
    # closest node = order along the cable (x = 0.2 -> node round(0.2 / 0.8 * 49)).
    assert st.closest_node.tolist() == [12, 24, 34, 43]
    assert len(st) == 4


def test_reversed_cable_flips_every_sign() -> None:
    nodes = straight()
    fixtures = np.array([[0.2, 0.03], [0.4, -0.03]])
    assert spatial_state(nodes[::-1], fixtures).as_tuple() == (-1, 1)


def test_z_is_ignored_and_2d_nodes_accepted() -> None:
    rng = np.random.default_rng(0)
    nodes = straight()
    lifted = nodes.copy()
    lifted[:, 2] = rng.uniform(0.0, 0.1, len(nodes))
    fixtures = np.array([[0.3, 0.02], [0.5, -0.04]])
    a = spatial_state(nodes, fixtures)
    assert a == spatial_state(lifted, fixtures)
    assert a == spatial_state(nodes[:, :2], fixtures)


def _wave_image_coords(n: int = 60) -> np.ndarray:
    """A wavy cable in image coordinates (u right, v down), m, traced left to right."""
    u = np.linspace(0.05, 0.75, 400)
    v = 0.30 + 0.06 * np.sin(2.0 * np.pi * (u - 0.05) / 0.5)
    return resample_polyline(np.stack([u, v], axis=1), n)


def _fig4_fixtures_image(nodes: np.ndarray) -> np.ndarray:
    """Six fixtures like the paper's Fig. 4, in image coordinates.

    Posts 1..6 at increasing arc length; ``+1`` offsets go along (-dv, du), which in image
    coordinates (y down) is the visual *right* of the cable; posts 4 and 5 are a channel.
    """
    t = tangents(nodes)
    right_visual = np.stack([-t[:, 1], t[:, 0]], axis=1)
    spec = [(8, +0.03), (18, -0.035), (27, -0.03), (37, -0.02), (37, +0.02), (48, +0.04)]
    return np.array([nodes[i] + off * right_visual[i] for i, off in spec])


def test_fig4_configuration_image_and_table_frames() -> None:
    img_nodes = _wave_image_coords()
    img_fix = _fig4_fixtures_image(img_nodes)
    # The paper evaluates the formula in image coordinates: (+, -, -, -, +, +).
    st_img = spatial_state(img_nodes, img_fix)
    assert st_img.as_tuple() == (1, -1, -1, -1, 1, 1)
    assert st_img.all_confident

    # Table frame: x = u, y = -v (the image's y axis points down). Same picture, mirrored signs,
    # the same words as the paper's caption.
    flip = np.array([1.0, -1.0])
    st = spatial_state(img_nodes * flip, img_fix * flip)
    assert st.as_tuple() == (-1, 1, 1, 1, -1, -1)
    assert [sign_word(s) for s in st.signs] == ["right", "left", "left", "left", "right", "right"]
    assert st.closest_node.tolist() == sorted(st.closest_node.tolist())


def test_channel_posts_from_fixture_spec_have_left_plus_right_minus() -> None:
    nodes = straight()
    centre, direction = nodes[25, :2], np.array([1.0, 0.0])
    yaw = float(np.arctan2(direction[1], direction[0]))
    chan = FixtureSpec("C", "channel", (float(centre[0]), float(centre[1])), (1, -1), yaw=yaw)
    pts = chan.points()
    st = spatial_state(nodes, np.array([p.position for p in pts]))
    assert [p.name for p in pts] == ["C.left", "C.right"]
    assert st.as_tuple() == tuple(p.goal for p in pts) == (1, -1)


def test_fixture_on_cable_is_flagged() -> None:
    nodes = straight()
    st = spatial_state(nodes, np.array([[0.3, 0.004], [0.3, 0.03]]), cable_radius=0.006)
    assert not st.confident[0] and REASON_ON_CABLE in st.reasons[0]
    assert st.confident[1]
    assert st.signs[0] == 1  # still reported


def test_fixture_exactly_on_a_node_gets_a_sign_and_a_flag() -> None:
    nodes = straight()
    st = spatial_state(nodes, nodes[10:11, :2])
    assert st.signs[0] in (-1, 1)
    assert not st.confident[0]
    assert st.signed_distance[0] == pytest.approx(0.0)


def test_fixture_beyond_either_end_is_flagged_but_signed() -> None:
    nodes = straight()
    st = spatial_state(nodes, np.array([[0.9, 0.02], [-0.1, -0.02], [0.4, 0.05]]))
    assert st.as_tuple() == (1, -1, 1)
    assert st.closest_node.tolist()[:2] == [49, 0]
    assert REASON_CHAIN_END in st.reasons[0] and REASON_CHAIN_END in st.reasons[1]
    assert st.confident.tolist() == [False, False, True]
    # Distance to the polyline is to the end point, not to the extended line.
    assert st.signed_distance[0] == pytest.approx(np.hypot(0.1, 0.02))


def test_cable_circling_a_fixture_is_flagged_u_turn_is_not() -> None:
    lead = np.stack([np.linspace(0.0, 0.3, 20), np.zeros(20)], axis=1)
    theta = np.linspace(0.0, 2.3 * np.pi, 60)[1:]
    centre = np.array([0.3, 0.06])
    loop = centre + 0.06 * np.stack([np.sin(theta), -np.cos(theta)], axis=1)
    nodes = np.concatenate([lead, loop])
    st = spatial_state(nodes, centre[None, :])
    assert not st.confident[0] and REASON_CIRCLES in st.reasons[0]
    assert abs(winding_turns(nodes, centre[None, :])[0]) > 1.0

    # A U-turn round a post: half a turn plus the straight legs, below one turn, not flagged.
    theta = np.linspace(0.0, np.pi, 30)[1:]
    u_turn = centre + 0.06 * np.stack([np.sin(theta), -np.cos(theta)], axis=1)
    back = np.stack([np.linspace(0.3, 0.1, 15)[1:], np.full(14, 0.12)], axis=1)
    nodes = np.concatenate([lead, u_turn, back])
    st = spatial_state(nodes, centre[None, :])
    assert st.as_tuple() == (1,)  # inside a counter-clockwise U: left of the cable
    assert st.confident[0]
    assert 0.5 < winding_turns(nodes, centre[None, :])[0] < 0.95


def _random_cable(rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Smooth random cable: heading a random walk, 0.8 m long."""
    heading = np.cumsum(rng.normal(0.0, 0.03, n))
    steps = 0.8 / (n - 1) * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)[:-1]])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_invariant_to_node_resampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dense = _random_cable(rng)
    t = tangents(dense)
    left = np.stack([-t[:, 1], t[:, 0]], axis=1)
    idx = rng.choice(np.arange(40, 360), size=6, replace=False)
    side = rng.choice([-1, 1], size=6)
    fixtures = dense[idx] + (side * rng.uniform(0.02, 0.04, 6))[:, None] * left[idx]
    for n in (25, 50, 97, 200):
        st = spatial_state(resample_polyline(dense, n), fixtures, cable_radius=0.006)
        assert st.as_tuple() == tuple(side), n
        assert st.all_confident, st.reasons
        np.testing.assert_array_equal(np.sign(st.signed_distance), side)


def test_projection_uses_segments_not_nodes() -> None:
    nodes = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    proj = project_onto_cable(nodes, np.array([[0.05, 0.01], [0.1, -0.02], [0.25, 0.0]]))
    np.testing.assert_allclose(proj.distance, [0.01, 0.02, 0.05])
    np.testing.assert_allclose(proj.arc_length, [0.05, 0.1, 0.2])
    assert proj.side.tolist() == [1, -1, 0]
    assert proj.length == pytest.approx(0.2)


def test_vertex_side_uses_pseudo_normal() -> None:
    # A right-angle bend: a point outside the corner, on the diagonal, is right of the cable.
    nodes = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1]])
    proj = project_onto_cable(nodes, np.array([[0.12, -0.02], [0.08, 0.02]]))
    assert proj.side.tolist() == [-1, 1]


def test_empty_fixture_set() -> None:
    st = spatial_state(straight(), np.zeros((0, 2)))
    assert len(st) == 0 and st.as_tuple() == () and st.all_confident
    assert len(spatial_state(straight(), [])) == 0


def test_state_is_read_only_and_hashable() -> None:
    st = spatial_state(straight(), np.array([[0.3, 0.02]]))
    with pytest.raises(ValueError):
        st.signs[0] = -1
    assert {st: 1}[spatial_state(straight(), np.array([[0.5, 0.01]]))] == 1


def test_differs_from() -> None:
    st = spatial_state(straight(), np.array([[0.2, 0.02], [0.4, -0.02], [0.6, 0.02]]))
    assert st.differs_from([1, 1, -1]).tolist() == [1, 2]
    assert st.differs_from(st).tolist() == []
    with pytest.raises(ValueError):
        st.differs_from([1, 1])


@pytest.mark.parametrize(
    "nodes, match",
    [
        (np.zeros((10, 4)), "shape"),
        (np.zeros((2, 2)), "at least 3"),
        (np.array([[0.0, 0.0], [np.nan, 0.1], [0.2, 0.0]]), "NaN"),
        (np.zeros((5, 2)), "zero length"),
        ("abc", "numeric"),
    ],
)
def test_bad_nodes_raise_perception_error(nodes: object, match: str) -> None:
    with pytest.raises(PerceptionError, match=match):
        spatial_state(nodes, np.array([[0.1, 0.1]]))


def test_bad_fixtures_and_radius_raise_value_error() -> None:
    """A GeometryError: the CLI prints it as one line, and it is still a ValueError."""
    from cableroute.core.errors import CableRouteError

    with pytest.raises(CableRouteError, match="shape") as e:
        spatial_state(straight(), np.zeros((3, 3)))
    assert isinstance(e.value, ValueError)
    with pytest.raises(ValueError, match="shape"):
        spatial_state(straight(), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="\\[\\[x, y\\]\\]"):
        spatial_state(straight(), np.array([0.1, 0.1]))
    with pytest.raises(ValueError, match="NaN"):
        spatial_state(straight(), np.array([[0.1, np.inf]]))
    with pytest.raises(ValueError, match="cable_radius"):
        spatial_state(straight(), np.array([[0.1, 0.1]]), cable_radius=-0.01)


def test_sign_words_match_scenario_vocabulary() -> None:
    assert signs_from_words(["left", "Right", "+", "-", 1, -1]).tolist() == [1, -1, 1, -1, 1, -1]
    for word, sign in SIGN_WORDS.items():
        assert signs_from_words([word])[0] == sign
    assert sign_word(1) == "left" and sign_word(-1) == "right"
    assert signs_from_words([sign_word(1), sign_word(-1)]).tolist() == [1, -1]
    with pytest.raises(ValueError):
        sign_word(0)
    with pytest.raises(ValueError, match="unknown side word"):
        signs_from_words(["up"])
    with pytest.raises(ValueError):
        signs_from_words([True])
