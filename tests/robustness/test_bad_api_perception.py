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
    distances_to_chain,
    equalize_spacing,
    initialize_chain,
    voxel_downsample,
)

NAN, INF = math.nan, math.inf
T = np.linspace(0.0, 1.0, 200)
LINE = np.stack([0.6 * T - 0.3, 0.02 * np.sin(6 * T), np.full_like(T, 0.005)], axis=1)
PRIOR = np.stack([np.linspace(-0.3, 0.3, 50), np.zeros(50), np.full(50, 0.005)], axis=1)
FIXED_END = (-0.3, 0.0, 0.005)
INTR = CameraIntrinsics.from_fovy(8, 6, 40.0)
POSE = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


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


CHAINS = [
    ("equalize-n-1", lambda: equalize_spacing(PRIOR, 1), "n must be a whole number >= 2"),
    ("equalize-n-fraction", lambda: equalize_spacing(PRIOR, 2.5), "n must be a whole"),
    ("equalize-one-node", lambda: equalize_spacing(PRIOR[:1]), r"\(N >= 2, D\)"),
    ("equalize-nan", lambda: equalize_spacing(np.full((5, 3), NAN)), "NaN or inf"),
    ("reeb-n-fraction", lambda: initialize_chain(LINE, FIXED_END, n_nodes=2.5), "n_nodes"),
    ("tracker-n-fraction", lambda: CableTracker(FIXED_END, 0.6, n_nodes=3.5), "n_nodes"),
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
