"""Bad input to the public perception API (camera model, point clouds, CPD, Reeb graph, tracker,
estimator): a one-line ``PerceptionError`` naming the argument, or a correct result, never a
numpy traceback or silently wrong numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose, project_to_image
from cableroute.core.errors import PerceptionError
from cableroute.perception import (
    CableTracker,
    cpd_register,
    depth_to_points,
    distances_to_chain,
    equalize_spacing,
    initialize_chain,
    table_points_filter,
    voxel_downsample,
)
from cableroute.perception.pointcloud import post_points_filter

NAN, INF = math.nan, math.inf
T = np.linspace(0.0, 1.0, 200)
LINE = np.stack([0.6 * T - 0.3, 0.02 * np.sin(6 * T), np.full_like(T, 0.005)], axis=1)
PRIOR = np.stack([np.linspace(-0.3, 0.3, 50), np.zeros(50), np.full(50, 0.005)], axis=1)
FIXED_END = (-0.3, 0.0, 0.005)
INTR = CameraIntrinsics.from_fovy(8, 6, 40.0)
POSE = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
DEPTH = np.ones((6, 8))
MASK = np.ones((6, 8), bool)
POSTS = [[0.0, 0.0, 0.01, 0.1]]


def refused(call, phrase: str) -> None:
    with pytest.raises(PerceptionError, match=phrase) as e:
        call()
    assert "\n" not in str(e.value)


INTRINSICS = [
    ("fx-inf", lambda: CameraIntrinsics(INF, 1, 1, 1, 10, 10), "fx must be a finite"),
    ("cx-nan", lambda: CameraIntrinsics(1, 1, NAN, 1, 10, 10), "cx must be a finite"),
    ("fy-text", lambda: CameraIntrinsics(1, "1", 1, 1, 10, 10), "fy must be a finite"),
    ("width-fraction", lambda: CameraIntrinsics(1, 1, 1, 1, 10.5, 10), "width must be a whole"),
    ("height-nan", lambda: CameraIntrinsics(1, 1, 1, 1, 10, NAN), "height must be a whole"),
    ("width-text", lambda: CameraIntrinsics(1, 1, 1, 1, "10", 10), "width must be a whole"),
    ("fovy-width-fraction", lambda: CameraIntrinsics.from_fovy(10.7, 10, 40), "width must be"),
    ("fovy-text", lambda: CameraIntrinsics.from_fovy(10, 10, "40"), "fovy must be"),
    ("look-at-2d", lambda: CameraPose.look_at((0, 0), (0, 0, 0)), "position must be 3"),
    ("look-at-text", lambda: CameraPose.look_at("abc", (0, 0, 0)), "position must be 3"),
    ("pose-text", lambda: CameraPose("x"), "T_table_camera must be"),
    ("project-2d", lambda: project_to_image(np.zeros((3, 2)), INTR, POSE), r"\(M, 3\)"),
]


@pytest.mark.parametrize("case", INTRINSICS, ids=[c[0] for c in INTRINSICS])
def test_degenerate_camera_models_refused(case):
    refused(case[1], case[2])


def test_whole_float_image_size_is_stored_as_int():
    intr = CameraIntrinsics(500.0, 500.0, 319.5, 239.5, 640.0, np.int64(480))
    assert (intr.width, intr.height) == (640, 480)
    assert type(intr.width) is int and type(intr.height) is int


POINTS = [
    ("voxel-text", lambda: voxel_downsample(np.zeros((3, 3)), "a"), "voxel must be"),
    ("points-text", lambda: voxel_downsample([["a", "b", "c"]], 0.1), "array of numbers"),
    ("points-ragged", lambda: voxel_downsample([[1, 2, 3], [1, 2]], 0.1), "array of numbers"),
    ("chain-nan", lambda: distances_to_chain(LINE, np.full((3, 3), NAN)), "NaN or inf"),
    ("chain-text", lambda: distances_to_chain("abc", PRIOR), "array of numbers"),
]


@pytest.mark.parametrize("case", POINTS, ids=[c[0] for c in POINTS])
def test_bad_point_clouds_refused(case):
    refused(case[1], case[2])


def test_voxel_grid_beyond_int64_keeps_distinct_points_apart():
    """A far outlier or a tiny voxel overflowed the int64 cell keys: a numpy ValueError, or all
    points merged into one wrong centroid."""
    far = np.array([[0.0, 0.0, 0.0], [1e300, 1e300, 1e300]])
    np.testing.assert_array_equal(voxel_downsample(far, 0.1), far)
    pts = np.random.default_rng(0).random((10, 3))
    assert len(voxel_downsample(pts, 1e-300)) == 10
    assert initialize_chain(np.vstack([LINE, [[1e200, 0.0, 0.0]]]), FIXED_END).ok


CPD = [
    ("sigma2-nan", {"sigma2": NAN}, "sigma2"),
    ("lam-inf", {"lam": INF}, "lam must be a finite"),
    ("mu-nan", {"mu": NAN}, "mu must be a finite"),
    ("anchor-weight-nan", {"anchors": {0: FIXED_END}, "anchor_weight": NAN}, "anchor_weight"),
    ("anchor-nan", {"anchors": {0: (NAN, 0.0, 0.0)}}, "finite"),
    ("anchor-key-text", {"anchors": {"a": FIXED_END}}, "anchors must map node indices"),
    ("max-iter-fraction", {"max_iter": 1.5}, "max_iter must be a whole"),
    ("dtype-int", {"dtype": np.int32}, "dtype must be float32 or float64"),
]


@pytest.mark.parametrize("case", CPD, ids=[c[0] for c in CPD])
def test_cpd_refuses_parameters_that_give_nan_nodes(case):
    refused(lambda: cpd_register(LINE, PRIOR, **case[1]), case[2])


def test_cpd_refuses_coordinates_that_are_not_metres():
    """At 1e200 m the squared distances overflowed and every node came back NaN."""
    refused(lambda: cpd_register(np.vstack([LINE, [[1e200, 0.0, 0.0]]]), PRIOR), r"beyond 1e\+06 m")
    refused(lambda: cpd_register(LINE, PRIOR * 1e7), r"beyond 1e\+06 m")
    refused(lambda: cpd_register([["a", "b", "c"]], PRIOR), "array of numbers")


def test_tracker_drops_a_far_outlier_like_a_nan_row():
    tracker = CableTracker(FIXED_END, 0.6)
    first = tracker.update(LINE)
    junk = np.vstack([LINE, [[1e200, 0.0, 0.0], [NAN, 0.0, 0.0], [INF, 0.0, 0.0]]])
    again = tracker.update(junk)
    assert not first.lost and not again.lost and "tracked by CPD" in again.message
    assert np.all(np.isfinite(again.nodes)) and again.confidence > 0.5


CHAINS = [
    ("equalize-n-1", lambda: equalize_spacing(PRIOR, 1), "n must be a whole number >= 2"),
    ("equalize-n-fraction", lambda: equalize_spacing(PRIOR, 2.5), "n must be a whole"),
    ("equalize-one-node", lambda: equalize_spacing(PRIOR[:1]), r"\(N >= 2, D\)"),
    ("equalize-nan", lambda: equalize_spacing(np.full((5, 3), NAN)), "NaN or inf"),
    ("reeb-n-fraction", lambda: initialize_chain(LINE, FIXED_END, n_nodes=2.5), "n_nodes"),
    ("tracker-n-fraction", lambda: CableTracker(FIXED_END, 0.6, n_nodes=3.5), "n_nodes"),
    ("reeb-n-huge", lambda: initialize_chain(LINE, FIXED_END, n_nodes=10**9), r"2\.\.10000"),
    ("tracker-n-huge", lambda: CableTracker(FIXED_END, 0.6, n_nodes=10**9), r"3\.\.10000"),
    ("tracker-length-text", lambda: CableTracker(FIXED_END, "0.6"), "cable_length"),
    (
        "tracker-anchor-nan",
        lambda: CableTracker(FIXED_END, 0.6).update(LINE, anchors={0: (NAN, 0.0, 0.0)}),
        "finite",
    ),
]


@pytest.mark.parametrize("case", CHAINS, ids=[c[0] for c in CHAINS])
def test_bad_chain_arguments_refused(case):
    refused(case[1], case[2])


def test_tracker_refuses_a_nan_anchor_without_changing_its_state():
    tracker = CableTracker(FIXED_END, 0.6)
    assert tracker.update(LINE).confidence > 0.9
    before = tracker.nodes
    refused(lambda: tracker.update(LINE, anchors={3: (0.0, NAN, 0.0)}), "finite")
    np.testing.assert_array_equal(tracker.nodes, before)


def _estimator(**kw):
    from cableroute.perception.estimator import CableStateEstimator
    from cableroute.perception.segmenter import ColorFilterSegmenter

    return CableStateEstimator((-0.38, 0.0), 0.8, segmenter=ColorFilterSegmenter(), **kw)


@pytest.mark.parametrize(
    "fixtures",
    [np.zeros((2, 3)), np.zeros(3), [[0.0, NAN]], [["a", "b"]]],
    ids=["3d-points", "three-numbers", "nan", "text"],
)
def test_estimator_refuses_fixtures_it_would_reshape_wrongly(fixtures):
    """(2, 3) fixtures were re-read as three (x, y) points without a word."""
    refused(lambda: _estimator(fixtures=fixtures), "fixtures")


def test_estimator_keeps_good_fixtures():
    assert _estimator(fixtures=[0.1, 0.2]).fixtures.shape == (1, 2)
    assert _estimator(fixtures=np.zeros((0, 2))).fixtures.shape == (0, 2)
    np.testing.assert_array_equal(_estimator(fixtures=[[0.1, 0.2]]).fixtures, [[0.1, 0.2]])


def test_estimator_refuses_raw_integer_depth():
    """uint16 millimetres were cast to float and read as metres (all points out of range)."""
    from cableroute.core.interfaces import RGBDFrame

    intr = CameraIntrinsics.from_fovy(64, 48, 42.5)
    frame = RGBDFrame(
        rgb=np.zeros((48, 64, 3), np.uint8),
        depth=np.full((48, 64), 1000, np.uint16),
        intrinsics=intr,
        pose=POSE,
    )
    refused(lambda: _estimator().update(frame), "depth must be float metres")


# ---------------------------------------------------------------- segmenters and image readers

FRAME = np.full((48, 64, 3), 90, np.uint8)
FRAME[20:26, :] = (200, 20, 20)


@pytest.fixture(scope="module")
def unet():
    from cableroute.perception.segmenter import Segmenter

    return Segmenter.default()


BAD_FRAMES = [
    ("float01", FRAME / 255.0, "as_rgb"),
    ("float255", FRAME.astype(np.float32), "as_rgb"),
    ("uint16", FRAME.astype(np.uint16) * 257, "as_rgb"),
    ("int64", FRAME.astype(np.int64), "int64 array"),
    ("bool", FRAME > 100, "bool array"),
    ("one-channel", FRAME[..., :1], "as_rgb"),
    ("rgba", np.dstack([FRAME, FRAME[..., :1]]), "as_rgb"),
    ("channel-first", np.moveaxis(FRAME, -1, 0), "channel-first"),
    ("list", FRAME.tolist(), "a list"),
    ("ragged", [[1, 2], [3]], "ragged"),
    ("none", None, "NoneType"),
    ("empty", FRAME[:0], "shape"),
]


@pytest.mark.parametrize("method", ["predict", "predict_proba", "predict_logits"])
@pytest.mark.parametrize("case", BAD_FRAMES, ids=[c[0] for c in BAD_FRAMES])
def test_segmenter_names_the_frame_it_refuses(unet, method, case):
    refused(lambda: getattr(unet, method)(case[1]), "rgb must be an .H, W, 3. uint8")
    refused(lambda: getattr(unet, method)(case[1]), case[2])


@pytest.mark.parametrize("case", BAD_FRAMES, ids=[c[0] for c in BAD_FRAMES])
def test_color_filter_names_the_frame_it_refuses(case):
    from cableroute.perception.segmenter import ColorFilterSegmenter

    refused(lambda: ColorFilterSegmenter().predict(case[1]), "rgb must be an .H, W, 3. uint8")


def test_frames_beyond_the_pixel_limit_are_refused_without_being_read(unet):
    from cableroute.perception import image_io

    big = np.lib.stride_tricks.as_strided(FRAME, (20000, 20000, 3), (0, 0, 1))  # no memory
    assert big.shape[0] * big.shape[1] > image_io.MAX_FRAME_PIXELS
    refused(lambda: unet.predict(big), r"MP\) is larger than")


@pytest.mark.parametrize("shape", [(1, 1), (4, 1), (3, 5), (1, 4000)])
def test_tiny_and_thin_frames_keep_their_shape(unet, shape):
    """A 1x1 frame's probabilities came back (4, 1) float64 (OpenCV read it as a scalar)."""
    rgb = np.ascontiguousarray(np.broadcast_to(FRAME[22, 30], (*shape, 3)))
    proba, mask = unet.predict_proba(rgb), unet.predict(rgb)
    assert proba.shape == mask.shape == shape and proba.dtype == np.float32
    np.testing.assert_array_equal(mask, proba > unet.threshold)


def test_views_segment_like_their_contiguous_copies(unet):
    frame = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    frame[20:26] = (200, 20, 20)
    for view in (frame[:, ::-1], frame[::-1], frame[::2, ::2], np.asfortranarray(frame)):
        copy = np.ascontiguousarray(view)
        np.testing.assert_array_equal(unet.predict(view), unet.predict(copy))
        np.testing.assert_array_equal(unet.predict_proba(view), unet.predict_proba(copy))


@pytest.mark.parametrize("width", [0, -1, NAN, INF, "a", True], ids=str)
def test_bad_cable_width_refused_in_constructor_and_per_call(unet, width):
    """Per call, 0 meant "unknown, but no second pass", -1 a clipped negative scale, NaN a
    ValueError from int(), text a TypeError."""
    from cableroute.perception.segmenter import Segmenter

    refused(lambda: Segmenter.default(cable_width_px=width), "cable_width_px must be a positive")
    refused(lambda: unet.predict(FRAME, cable_width_px=width), "cable_width_px must be a positive")


@pytest.mark.parametrize(
    "options, phrase",
    [
        ({"threads": 0}, "threads must be a whole number >= 1"),
        ({"threads": -1}, "threads must be a whole number >= 1"),
        ({"threads": "two"}, "threads must be a whole number >= 1"),
        ({"threshold": "a"}, "threshold must lie in"),
        ({"scales": ["auto"]}, "scales must be one of"),
        ({"edges": ["none"]}, "edges must be one of"),
        ({"cable_width": 5}, "unknown segmenter option 'cable_width'"),
    ],
    ids=[
        "threads-0",
        "threads-negative",
        "threads-text",
        "threshold-text",
        "scales-list",
        "edges-list",
        "unknown-option",
    ],
)
def test_bad_segmenter_options_refused(options, phrase):
    from cableroute.perception.segmenter import Segmenter

    refused(lambda: Segmenter.default(**options), phrase)


def test_segmenter_loaders_refuse_non_paths_and_non_bytes():
    from cableroute.perception.segmenter import Segmenter

    refused(lambda: Segmenter.from_checkpoint(None), "weights path must be a path")
    refused(lambda: Segmenter.from_bytes("abc", {"format_version": 1}), "must be bytes")
    refused(lambda: Segmenter.from_checkpoint("x.pt", foo=1), "unknown segmenter option")


MASKS = [
    ("rgb", FRAME, "mask must be an .H, W. bool array"),
    ("text", "abc", "mask must be an .H, W. bool array"),
    ("none", None, "mask must be an .H, W. bool array"),
    ("nan", np.full((4, 4), NAN), "NaN"),
]


@pytest.mark.parametrize("case", MASKS, ids=[c[0] for c in MASKS])
def test_measure_cable_width_refuses_what_is_not_a_mask(case):
    """An RGB frame or a float mask reached OpenCV's distanceTransform assertion."""
    from cableroute.perception.segmenter import measure_cable_width

    refused(lambda: measure_cable_width(case[1]), case[2])


def test_measure_cable_width_reads_numbers_as_a_mask():
    from cableroute.perception.segmenter import measure_cable_width

    m = np.zeros((40, 60), bool)
    m[10:17, 5:55] = True
    w = measure_cable_width(m)
    assert measure_cable_width(m.astype(np.uint8) * 255) == w
    assert measure_cable_width(m.astype(np.float32)[..., None]) == w
    assert measure_cable_width(np.ones((5, 5), bool)) == INF


@pytest.mark.parametrize(
    "kwargs, phrase",
    [
        ({"open_px": "a"}, "open_px must be a whole number"),
        ({"open_px": 10**9}, "open_px must be a whole number"),
        ({"min_area": -5}, "min_area must be a whole number"),
        ({"thresholds": {"hue_ranges": [[0, 8]], "sat_min": 1, "val_min": 1}}, "from_dict"),
    ],
    ids=["open-text", "open-huge", "min-area-negative", "thresholds-dict"],
)
def test_color_filter_options_refused(kwargs, phrase):
    """A huge open_px made OpenCV build a 1e9-pixel structuring element."""
    from cableroute.perception.segmenter import ColorFilterSegmenter

    refused(lambda: ColorFilterSegmenter(**kwargs), phrase)


def test_hsv_thresholds_refuse_text_bounds():
    from cableroute.perception.color_filter import HSVThresholds

    refused(lambda: HSVThresholds(((0, 8),), "a", 1), "sat_min must be a whole number")
    refused(lambda: HSVThresholds((("a", 8),), 1, 1), "hue_ranges must be")


def test_hsv_thresholds_from_a_file_refuse_fractions():
    """3.5 was truncated to 3 without a word; 3.0 (TOML writes floats) is still read."""
    from cableroute.perception.color_filter import HSVThresholds

    d = {"hue_ranges": [[0, 8]], "sat_min": 120, "val_min": 50}
    refused(lambda: HSVThresholds.from_dict({**d, "sat_min": 3.5}), "not a whole number")
    refused(lambda: HSVThresholds.from_dict({**d, "val_min": True}), "not a number")
    refused(lambda: HSVThresholds.from_dict({**d, "hue_ranges": [[0, NAN]]}), "whole number")
    assert HSVThresholds.from_dict({**d, "sat_min": 120.0}).sat_min == 120


@pytest.mark.parametrize(
    "mask",
    [
        np.full((4, 4), NAN),
        np.full((4, 4), 255, np.uint8),
        np.full((4, 4), 0.5),
        np.zeros((4, 4, 1)),
    ],
    ids=["nan", "0-255", "half", "3-d"],
)
def test_write_mask_refuses_what_is_not_0_or_1(mask, tmp_path):
    """NaN (and 0.5) were written as cable, 255 happened to work."""
    from cableroute.perception.image_io import write_mask
    from cableroute.training.segmentation.data import write_mask as write_dataset_mask

    for write in (write_mask, write_dataset_mask):
        with pytest.raises(PerceptionError):
            write(tmp_path / "m.png", mask)
    assert list(tmp_path.iterdir()) == []


def test_write_mask_reads_0_1_numbers_and_bools(tmp_path):
    from cableroute.perception.image_io import read_mask, write_mask

    m = np.eye(5, dtype=bool)
    for value in (m, m.astype(np.uint8), m.astype(np.float32)):
        np.testing.assert_array_equal(read_mask(write_mask(tmp_path / "m.png", value)), m)


def test_refine_edges_names_a_bad_frame():
    """A float frame reached OpenCV's guided filter; text logits were a numpy ValueError."""
    from cableroute.perception.edge_refine import refine_edges, refined_mask

    z = np.zeros(FRAME.shape[:2], np.float32)
    refused(lambda: refine_edges(FRAME / 255.0, z), "rgb must be an .H, W, 3. uint8")
    refused(lambda: refined_mask(None, z), "rgb must be an .H, W, 3. uint8")
    refused(lambda: refine_edges(FRAME, [["a"]]), "logits must be")


def test_as_rgb_refuses_a_float_image_outside_0_1():
    """A 0..255 float image was clipped to nearly all white without a word."""
    from cableroute.perception.image_io import as_rgb

    refused(lambda: as_rgb(FRAME.astype(np.float32)), "divide it by 255")
    refused(lambda: as_rgb(FRAME / 255.0 - 0.5), r"must lie in \[0, 1\]")
    np.testing.assert_array_equal(as_rgb(FRAME / 255.0), FRAME)
    np.testing.assert_array_equal(as_rgb(np.float32(1.0 + 1e-4) * np.ones((2, 2, 3))), 255)


def test_image_io_refuses_non_paths_and_bad_options(tmp_path):
    from cableroute.perception import image_io

    refused(lambda: image_io.read_rgb(None), "image path must be a path")
    refused(lambda: image_io.read_rgb(tmp_path), "is a folder")
    refused(lambda: image_io.read_mask(3), "mask path must be a path")
    refused(lambda: image_io.list_images(None), "image folder must be a path")
    refused(lambda: image_io.write_rgb(tmp_path / "a.jpg", FRAME, jpeg_quality="a"), "jpeg_q")
    refused(lambda: list(image_io.iter_video(tmp_path / "v.mp4", every=1.5)), "every must be")
    assert list(tmp_path.iterdir()) == []


def test_read_mask_refuses_nan(tmp_path):
    """A float TIFF mask of NaN was read as all background."""
    import cv2

    from cableroute.perception.image_io import read_mask

    cv2.imwrite(str(tmp_path / "m.tif"), np.full((4, 4), NAN, np.float32))
    refused(lambda: read_mask(tmp_path / "m.tif"), "holds NaN")


POINT_OPTIONS = [
    (
        "min-depth-text",
        lambda: depth_to_points(DEPTH, MASK, INTR, POSE, min_depth="a"),
        "min_depth",
    ),
    (
        "max-depth-none",
        lambda: depth_to_points(DEPTH, MASK, INTR, POSE, max_depth=None),
        "max_depth",
    ),
    ("intrinsics-none", lambda: depth_to_points(DEPTH, MASK, None, POSE), "intrinsics must be"),
    ("pose-none", lambda: depth_to_points(DEPTH, MASK, INTR, None), "pose must be"),
    ("depth-ragged", lambda: depth_to_points([[1.0], [1.0, 2.0]], MASK, INTR, POSE), "depth"),
    ("z-min-text", lambda: table_points_filter(LINE, "a", 1.0), "z_min must be a number"),
    ("z-max-nan", lambda: table_points_filter(LINE, 0.0, NAN), "z_max must be"),
    ("radius-text", lambda: post_points_filter(LINE, POSTS, "a"), "cable_radius must be"),
    ("radius-nan", lambda: post_points_filter(LINE, POSTS, NAN), "cable_radius must be"),
    ("margin-text", lambda: post_points_filter(LINE, POSTS, 0.005, margin="a"), "margin must"),
    ("posts-text", lambda: post_points_filter(LINE, "abc", 0.005), "posts must be"),
]


@pytest.mark.parametrize("case", POINT_OPTIONS, ids=[c[0] for c in POINT_OPTIONS])
def test_point_cloud_options_refused_by_name(case):
    """Text options were a TypeError from a comparison, a NaN radius kept every point."""
    refused(case[1], case[2])
