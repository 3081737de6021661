from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.core.interfaces import RGBDFrame
from cableroute.core.spatial import spatial_state
from cableroute.perception.estimator import CableStateEstimator
from cableroute.perception.segmenter import ColorFilterSegmenter
from cableroute.sim import CableWorld, SimCamera, make_robots


@pytest.fixture
def rendered(one_post_scenario):
    world = CableWorld(one_post_scenario)
    cam = SimCamera(world, seed=0)
    yield world, cam
    cam.close()


def make_estimator(world):
    sc = world.scenario
    return CableStateEstimator(
        sc.fixed_end[:2],
        sc.cable.length,
        cable_radius=sc.cable.radius,
        fixtures=world.fixture_positions(),
        segmenter=ColorFilterSegmenter(),
    )


def test_estimate_matches_ground_truth(rendered):
    world, cam = rendered
    est = make_estimator(world).update(cam.capture())
    truth = world.cable_nodes(50)
    err = np.linalg.norm(est.nodes[:, :2] - truth[:, :2], axis=1)
    assert not est.lost and est.confidence > 0.5
    assert est.length_coverage == pytest.approx(1.0, abs=0.1)
    assert np.sqrt(np.mean(err**2)) < 0.01
    assert tuple(est.signs) == tuple(spatial_state(truth, world.fixture_positions()).signs)


def test_tracking_through_gripper_occlusion(rendered):
    world, cam = rendered
    estimator = make_estimator(world)
    estimator.update(cam.capture())
    r0, _ = make_robots(world)
    assert r0.pick(0.1, 0.0, 0.0, 0.03).success
    r0.place(0.1, 0.06)  # holds: the gripper now hides part of the cable
    est = estimator.update(cam.capture())
    truth = world.cable_nodes(50)
    err = np.linalg.norm(est.nodes - truth, axis=1)
    assert not est.lost
    assert np.sqrt(np.mean(err**2)) < 0.015


def test_empty_mask_gives_low_confidence_and_keeps_state(rendered):
    world, cam = rendered
    estimator = make_estimator(world)
    good = estimator.update(cam.capture())
    frame = cam.capture()
    blank = RGBDFrame(np.full_like(frame.rgb, 128), frame.depth, frame.intrinsics, frame.pose)
    est = estimator.update(blank)
    assert est.lost and est.confidence < 0.3 and est.mask_pixels == 0
    assert "no cable in view" in est.message
    np.testing.assert_array_equal(estimator.tracker.nodes, good.nodes)  # state not corrupted


def test_nan_depth_is_not_fatal(rendered):
    world, cam = rendered
    estimator = make_estimator(world)
    frame = cam.capture()
    nan_depth = RGBDFrame(
        frame.rgb, np.full_like(frame.depth, np.nan), frame.intrinsics, frame.pose
    )
    est = estimator.update(nan_depth)
    assert est.lost and est.n_points == 0


def test_malformed_frames_raise_perception_error(rendered):
    world, cam = rendered
    estimator = make_estimator(world)
    frame = cam.capture()
    with pytest.raises(PerceptionError, match="uint8"):
        estimator.update(
            RGBDFrame(frame.rgb.astype(np.float32), frame.depth, frame.intrinsics, frame.pose)
        )
    with pytest.raises(PerceptionError, match="depth shape"):
        estimator.update(RGBDFrame(frame.rgb, frame.depth[:10], frame.intrinsics, frame.pose))


class _NearFixedEnd:
    """A segmenter that finds only the cable's first ``keep`` metres (a partial mask)."""

    def __init__(self, world, frame, keep: float) -> None:
        from cableroute.core.camera_model import project_to_image
        from cableroute.core.geometry import polyline_lengths

        nodes = world.cable_nodes(200)
        near = nodes[polyline_lengths(nodes) <= keep]
        u, v, _ = project_to_image(near, frame.intrinsics, frame.pose)
        h, w = frame.rgb.shape[:2]
        rows, cols = np.mgrid[0:h, 0:w]
        d2 = np.min((cols[..., None] - u) ** 2 + (rows[..., None] - v) ** 2, axis=-1)
        self.region = d2 <= 15.0**2
        self.inner = ColorFilterSegmenter()

    def predict(self, rgb):
        return self.inner.predict(rgb) & self.region


def test_a_mask_of_a_small_part_of_the_cable_is_refused(rendered):
    world, cam = rendered
    frame = cam.capture()
    estimator = make_estimator(world)
    estimator.segmenter = _NearFixedEnd(world, frame, keep=0.08)
    est = estimator.update(frame)
    assert est.mask_pixels > 50 and est.n_points >= estimator.tracker.min_points
    assert est.lost and est.confidence == 0.0 and est.signs is None
    assert np.isnan(est.length_coverage)  # no chain was accepted
    # the full mask on the same frame passes
    full = make_estimator(world).update(frame)
    assert not full.lost and full.length_coverage == pytest.approx(1.0, abs=0.1)


class _SpillsOntoThePost:
    """The colour filter's cable mask plus every pixel of the post (a mask that spills over)."""

    def __init__(self, world, frame) -> None:
        from cableroute.core.camera_model import project_to_image

        p = world.scenario.fixture_points()[0]
        ring = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
        heights = np.linspace(0.0, p.height, 12)
        surface = np.array(
            [
                [p.position[0] + r * np.cos(a), p.position[1] + r * np.sin(a), z]
                for a in ring
                for z in heights
                for r in (0.0, 0.5 * p.radius, p.radius)
            ]
        )
        u, v, _ = project_to_image(surface, frame.intrinsics, frame.pose)
        self.region = np.zeros(frame.rgb.shape[:2], dtype=bool)
        for du in (-1, 0, 1):
            for dv in (-1, 0, 1):
                cols = np.clip(np.rint(u).astype(int) + du, 0, frame.rgb.shape[1] - 1)
                rows = np.clip(np.rint(v).astype(int) + dv, 0, frame.rgb.shape[0] - 1)
                self.region[rows, cols] = True
        self.inner = ColorFilterSegmenter()

    def predict(self, rgb):
        return self.inner.predict(rgb) | self.region


def test_mask_points_on_a_known_post_are_dropped(rendered):
    world, cam = rendered
    frame = cam.capture()
    sc = world.scenario
    p = sc.fixture_points()[0]

    def on_post(points):
        r = np.linalg.norm(points[:, :2] - np.asarray(p.position), axis=1)
        return int(np.count_nonzero((r < p.radius + 0.006) & (points[:, 2] > 0.02)))

    plain = make_estimator(world)
    plain.segmenter = _SpillsOntoThePost(world, frame)
    with_posts = make_estimator(world)
    with_posts.posts = sc.post_cylinders()
    with_posts.segmenter = plain.segmenter
    spilled = on_post(plain.points_from_frame(frame)[0])
    # what is left is the depth noise's tail above the post's top (sigma ~5 mm at 1 m), where
    # a cable resting on the post would be
    assert spilled > 50 and on_post(with_posts.points_from_frame(frame)[0]) < 0.15 * spilled
    est = with_posts.update(frame)
    assert not est.lost and est.length_coverage == pytest.approx(1.0, abs=0.1)


def test_malformed_posts_raise_perception_error(rendered):
    world, _ = rendered
    sc = world.scenario
    for bad in (np.zeros((2, 3)), np.full((1, 4), np.nan)):
        with pytest.raises(PerceptionError, match="posts must be"):
            CableStateEstimator(sc.fixed_end[:2], sc.cable.length, posts=bad)
