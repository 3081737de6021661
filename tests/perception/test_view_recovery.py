"""The estimator's recovery cases: a cable that crosses itself, runs out of the image, or lies
under an arm. The view tests come from a stand-in :class:`~cableroute.perception.view.View`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.geometry import polyline_lengths, resample_polyline
from cableroute.core.interfaces import RGBDFrame
from cableroute.perception.reeb import initialize_chain
from cableroute.perception.tracker import CableTracker
from cableroute.perception.view import CameraView, View, segment_hidden
from cableroute.testing.synthetic import loop_curve, s_curve, sample_tube

RADIUS = 0.006
OFFSET = 2.0 / np.pi * RADIUS


@dataclass
class BoxView:
    """Sees x <= x_max; hides what lies within ``hide_radius`` of ``hide_at`` (xy)."""

    x_max: float = np.inf
    hide_at: tuple[float, float] = (np.inf, np.inf)
    hide_radius: float = 0.0

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points)[:, 0] <= self.x_max

    def hidden(self, points: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(np.asarray(points)[:, :2] - np.asarray(self.hide_at), axis=1)
        return self.contains(points) & (d <= self.hide_radius)


def node_errors(nodes: np.ndarray, line: np.ndarray) -> np.ndarray:
    return np.linalg.norm(nodes - resample_polyline(line, len(nodes)), axis=1)


@pytest.mark.parametrize("lift", [0.0, 0.015], ids=["flat crossing", "strand on top lifted"])
def test_a_cable_crossing_itself_is_followed_through_its_loop(lift: float) -> None:
    line = loop_curve(0.8, 0.05, lift=lift)
    pts = sample_tube(line, 2500, np.random.default_rng(3))
    r = initialize_chain(pts, line[0], expected_length=polyline_lengths(line)[-1])
    assert r.ok, r.message
    assert "crossing itself" in r.message
    err = node_errors(r.nodes, line)
    assert err.mean() < 0.007 and err.max() < 0.015, err.max()


def test_a_cable_leaving_the_image_is_completed_beyond_its_border() -> None:
    line = s_curve(0.8, amplitude=3.0, start=(-0.4, 0.0, RADIUS))
    assert np.all(np.diff(line[:, 0]) > 0)
    edge = float(line[int(0.65 * len(line)), 0])
    pts = sample_tube(line, 2000, np.random.default_rng(4))
    pts = pts[pts[:, 0] <= edge]
    tracker = CableTracker(fixed_end=line[0], cable_length=0.8, axis_offset=OFFSET)
    r = tracker.update(pts, view=BoxView(x_max=edge))
    assert not r.lost, r.message
    assert "out of view" in r.message
    assert r.unseen > 5
    assert r.length == pytest.approx(0.8, abs=0.02)
    assert r.visible_length == pytest.approx(0.8 * 0.65, abs=0.04)
    err = node_errors(r.nodes, line)[BoxView(x_max=edge).contains(r.nodes)]
    assert err.mean() < 0.006, err.mean()
    # the next frame tracks the completed chain by CPD and still counts its unseen nodes
    r2 = tracker.update(pts, view=BoxView(x_max=edge))
    assert not r2.lost and not r2.reinitialised and r2.unseen > 5


def test_a_chain_ending_inside_the_image_is_still_refused() -> None:
    # the same points, but the camera sees past where they end: the cable is not all there
    line = s_curve(0.8, amplitude=3.0, start=(-0.4, 0.0, RADIUS))
    edge = float(line[int(0.65 * len(line)), 0])
    pts = sample_tube(line, 2000, np.random.default_rng(4))
    pts = pts[pts[:, 0] <= edge]
    tracker = CableTracker(fixed_end=line[0], cable_length=0.8, axis_offset=OFFSET)
    r = tracker.update(pts, view=BoxView(x_max=edge + 0.1))
    assert r.lost and tracker.nodes is None


def test_a_gap_hidden_under_an_arm_is_bridged_further() -> None:
    line = s_curve(0.8, amplitude=8.0, start=(-0.4, 0.0, RADIUS))
    centre = line[400, :2]
    pts = sample_tube(line, 2000, np.random.default_rng(5))
    pts = pts[np.linalg.norm(pts[:, :2] - centre, axis=1) > 0.08]  # 16 cm hidden
    assert not initialize_chain(pts, line[0], expected_length=0.8).ok  # unexplained: refused
    view = BoxView(hide_at=tuple(centre), hide_radius=0.09)
    r = initialize_chain(pts, line[0], expected_length=0.8, view=view)
    assert r.ok and r.gaps_bridged >= 1, r.message
    assert node_errors(r.nodes, line).mean() < 0.01


def test_a_short_strand_beyond_a_hidden_gap_is_not_left_out() -> None:
    # 14 cm under an arm, then the last 13 cm of the cable: a gap the view explains costs the
    # path search only its seen part, so the chain goes on to the loose end
    line = s_curve(0.8, amplitude=8.0, start=(-0.4, 0.0, RADIUS))
    s = polyline_lengths(line)
    centre = line[int(np.searchsorted(s, 0.60)), :2]
    pts = sample_tube(line, 2000, np.random.default_rng(7))
    pts = pts[np.linalg.norm(pts[:, :2] - centre, axis=1) > 0.07]
    view = BoxView(hide_at=tuple(centre), hide_radius=0.08)
    r = initialize_chain(pts, line[0], expected_length=0.8, view=view)
    assert r.ok and r.gaps_bridged >= 1, r.message
    assert r.length == pytest.approx(0.8, abs=0.03)
    assert np.linalg.norm(r.nodes[-1, :2] - line[-1, :2]) < 0.02


def test_a_fixed_end_hidden_under_an_arm_starts_the_chain() -> None:
    line = s_curve(0.8, amplitude=8.0, start=(-0.4, 0.0, RADIUS))
    pts = sample_tube(line, 2000, np.random.default_rng(6))
    pts = pts[np.linalg.norm(pts[:, :2] - line[0, :2], axis=1) > 0.12]
    no_view = initialize_chain(pts, line[0], expected_length=0.8)
    assert not no_view.ok and "fixed end" in no_view.message
    view = BoxView(hide_at=tuple(line[0, :2]), hide_radius=0.13)
    r = initialize_chain(pts, line[0], expected_length=0.8, view=view)
    assert r.ok, r.message
    np.testing.assert_allclose(r.nodes[0], line[0], atol=1e-9)
    assert r.length == pytest.approx(0.8, abs=0.03)
    # a fixed end that the camera sees, with no cable near it, still fails
    assert not initialize_chain(pts, line[0], expected_length=0.8, view=BoxView()).ok


def test_camera_view_bounds_and_occlusion() -> None:
    intr = CameraIntrinsics.from_fovy(64, 48, 60.0)
    pose = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    depth = np.full((48, 64), 1.0, dtype=np.float32)  # the table, 1 m below the camera
    depth[20:28, 28:36] = 0.7  # a box 30 cm tall in the middle of the image
    depth[0:4, 0:4] = np.nan  # no reading in a corner
    frame = RGBDFrame(np.zeros((48, 64, 3), np.uint8), depth, intr, pose)
    view = CameraView(frame)
    assert isinstance(view, View)
    table = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    np.testing.assert_array_equal(view.contains(table), [True, True, False, False])
    np.testing.assert_array_equal(view.hidden(table), [True, False, False, False])
    assert segment_hidden(view, np.array([-0.05, 0, 0.0]), np.array([0.05, 0, 0.0])) > 0.9
    assert segment_hidden(view, np.array([0.2, 0, 0.0]), np.array([0.3, 0, 0.0])) == 0.0


def _round_a_post(post_xy: tuple[float, float], wrap: float) -> np.ndarray:
    """A cable on the table that runs along +x, turns round the far side of a post (a
    half circle of radius ``wrap`` about ``post_xy``) and comes back along -x."""
    px, py = post_xy
    out = np.stack([np.linspace(px - 0.30, px, 60), np.full(60, py - wrap)], axis=1)
    a = np.linspace(-np.pi / 2, np.pi / 2, 30)[1:-1]
    arc = np.stack([px + wrap * np.cos(a), py + wrap * np.sin(a)], axis=1)
    back = np.stack([np.linspace(px, px - 0.20, 40), np.full(40, py + wrap)], axis=1)
    xy = np.concatenate([out, arc, back])
    return np.column_stack([xy, np.full(len(xy), RADIUS)])


def test_a_gap_where_the_cable_turns_round_a_post_is_bridged_with_the_post_known() -> None:
    from cableroute.perception.view import PostsView

    post = np.array([[0.0, 0.0, 0.01, 0.05]])  # x, y, radius, height
    band = 2 * RADIUS + 0.006
    line = _round_a_post((0.0, 0.0), 0.01 + RADIUS)
    pts = sample_tube(line, 2500, np.random.default_rng(5))
    # the camera cannot tell the cable from the post where it touches it: no points there
    pts = pts[np.linalg.norm(pts[:, :2], axis=1) >= 0.01 + band]
    length = float(polyline_lengths(line)[-1])
    plain = initialize_chain(pts, line[0], expected_length=length, view=BoxView())
    assert not plain.ok or plain.length < 0.6 * length  # the turn is too sharp for a bridge
    view = PostsView(BoxView(), post, band)
    r = initialize_chain(pts, line[0], expected_length=length, view=view)
    assert r.ok, r.message
    # the bridge is the chord across the hidden turn, shorter than the turn itself
    assert 0.8 * length < r.length < length
    ends = r.nodes[[0, -1], :2]
    assert np.linalg.norm(ends - line[[0, -1], :2], axis=1).max() < 0.02


def test_posts_view_hides_a_band_beside_each_post_below_its_top() -> None:
    from cableroute.perception.view import PostsView

    view = PostsView(BoxView(x_max=0.5), np.array([[0.0, 0.0, 0.01, 0.05]]), 0.01)
    pts = np.array(
        [
            [0.015, 0.0, 0.006],  # beside the post, within the band
            [0.025, 0.0, 0.006],  # beyond the band
            [0.0, 0.015, 0.06],  # above the post's top (a cable resting on it is seen)
            [0.2, 0.0, 0.006],  # far from it
        ]
    )
    assert view.hidden(pts).tolist() == [True, False, False, False]
    assert view.contains(np.array([[0.6, 0.0, 0.0]])).tolist() == [False]
    assert PostsView(BoxView(), np.zeros((0, 4)), 0.01).hidden(pts).tolist() == [False] * 4
