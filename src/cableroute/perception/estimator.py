"""The cable state estimator: RGB-D frames -> mask -> point cloud -> nodes -> spatial state.

``CableStateEstimator`` is fed :class:`~cableroute.core.interfaces.RGBDFrame` objects from any camera
(the simulator's or a real RealSense) and returns an :class:`Estimate`: N=50 nodes in the table
frame, the spatial state with respect to the known fixtures, and a confidence. The segmenter is
the shipped U-Net (or any object with ``predict(rgb) -> mask``; the colour filter is the
baseline); tracking is Reeb-graph initialisation followed by CPD (:mod:`.tracker`).

``CameraStateSource`` wraps it as the executor's :class:`~cableroute.execution.executor.StateSource`, so
``--perception estimated`` runs the whole pipeline on rendered images.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import float_array
from cableroute.core.interfaces import MaskPredictor
from cableroute.perception.pointcloud import (
    POST_MARGIN,
    check_posts,
    depth_to_points,
    post_points_filter,
    table_points_filter,
    voxel_downsample,
)
from cableroute.perception.tracker import CableTracker
from cableroute.perception.view import CameraView, PostsView, View

MIN_MASK_PIXELS = 30
"""Fewer cable pixels than this: nothing to estimate from (low-confidence result)."""


def default_segmenter() -> tuple[MaskPredictor, str]:
    """The shipped U-Net if its weights are installed, else the red colour filter (and why)."""
    from cableroute.perception.segmenter import ColorFilterSegmenter, Segmenter

    try:
        return Segmenter.default(), "unet"
    except PerceptionError as exc:
        return ColorFilterSegmenter(), f"color-filter (no U-Net: {exc})"


@dataclass(frozen=True, eq=False)
class Estimate:
    """One estimate of the cable state.

    Attributes:
        nodes: (N, 3) nodes from the fixed end, table frame, m (previous estimate if lost).
        confidence: in [0, 1].
        signs: (K,) spatial state of the nodes w.r.t. the fixtures (None without fixtures).
        lost: the cable was not found in this frame (no/too few cable points, or the tracker
            rejected every chain); ``nodes`` are then the previous estimate.
        reinitialised: the nodes come from a fresh Reeb-graph initialisation.
        mask_pixels: cable pixels the segmenter found.
        n_points: points in the cable point cloud after down-sampling.
        message: one line on what happened.
        length_coverage: length of this frame's chain that lies in the camera's view over the
            known cable length (NaN when no chain was made); the tracker refuses chains outside
            its length band unless they run out of the image.
        unseen_nodes: nodes outside the camera's view: the cable runs out of the image and
            these positions are a straight guess beyond its border.
        in_view: (N,) which nodes lie in the camera's view (None when no chain was made).
    """

    nodes: NDArray[np.float64]
    confidence: float
    signs: NDArray[np.int8] | None
    lost: bool
    reinitialised: bool
    mask_pixels: int
    n_points: int
    message: str
    length_coverage: float = float("nan")
    unseen_nodes: int = 0
    in_view: NDArray[np.bool_] | None = None

    @property
    def out_of_view(self) -> bool:
        """Part of the cable lies outside the camera's view."""
        return self.unseen_nodes > 0


def _check_fixtures(fixtures: object) -> NDArray[np.float64]:
    """(K, 2) fixture points (a flat (2,) pair is one point); never re-read (K, 3) as (3K/2, 2)."""
    arr = float_array(fixtures, "fixtures", PerceptionError)
    if arr.size == 0:
        return arr.reshape(0, 2)
    if arr.shape == (2,):
        return arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise PerceptionError(f"fixtures must be a (K, 2) array of x, y, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PerceptionError("fixtures contain NaN or inf")
    return arr


class CableStateEstimator:
    """Estimates the cable's nodes and spatial state from RGB-D frames.

    Args:
        fixed_end: (x, y) or (x, y, z) of the clamped end, table frame, m.
        cable_length: known cable length, m.
        cable_radius: cable radius, m (sets the centre-line height and confidence flags).
        fixtures: (K, 2) fixture points, table frame, m (for the spatial state), or None.
        posts: (K, 4) post cylinders ``x, y, radius, height``, table frame, m, or None: mask
            points on a post's top or side are dropped (:func:`post_points_filter`).
        segmenter: mask predictor (default: the shipped U-Net, else the colour filter).
        n_nodes: N.
        voxel: down-sampling voxel of the point cloud, m.
        max_height: points higher than this above the table are dropped (lifted cable is kept
            up to this), m.
    """

    def __init__(
        self,
        fixed_end: Sequence[float],
        cable_length: float,
        *,
        cable_radius: float = 0.006,
        fixtures: NDArray[np.floating] | None = None,
        posts: NDArray[np.floating] | None = None,
        segmenter: MaskPredictor | None = None,
        n_nodes: int = 50,
        voxel: float = 0.004,
        max_height: float = 0.2,
    ):
        fe = np.asarray(fixed_end, dtype=float).reshape(-1)
        if fe.shape == (2,):
            fe = np.array([fe[0], fe[1], cable_radius])
        self.segmenter, self.segmenter_name = (
            (segmenter, type(segmenter).__name__) if segmenter else default_segmenter()
        )
        self.fixtures = None if fixtures is None else _check_fixtures(fixtures)
        self.posts = None if posts is None else check_posts(posts)
        self.cable_radius = cable_radius
        self.cable_length = float(cable_length)
        self.voxel = voxel
        self.max_height = max_height
        # the camera sees the cable's top surface: the centre line lies ~2/pi r below its centroid
        self.tracker = CableTracker(
            fixed_end=fe,
            cable_length=cable_length,
            n_nodes=n_nodes,
            axis_offset=2.0 / np.pi * cable_radius,
        )

    def reset(self) -> None:
        """Forget the tracked cable (next frame re-initialises)."""
        self.tracker.reset()

    def points_from_frame(self, frame) -> tuple[NDArray[np.float64], int]:
        """Cable point cloud (M, 3) of a frame (table frame) and the mask's pixel count."""
        rgb = np.asarray(frame.rgb)
        depth = np.asarray(frame.depth)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise PerceptionError(
                f"rgb must be an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}"
            )
        if depth.shape != rgb.shape[:2]:
            raise PerceptionError(f"depth shape {depth.shape} does not match rgb {rgb.shape[:2]}")
        if depth.dtype.kind != "f":
            raise PerceptionError(
                f"depth must be float metres, got dtype {depth.dtype} (convert raw depth first: "
                "cableroute.rig.depth.raw_to_metres)"
            )
        mask = np.asarray(self.segmenter.predict(rgb), dtype=bool)
        pixels = int(mask.sum())
        if pixels < MIN_MASK_PIXELS:
            return np.zeros((0, 3)), pixels
        pts = depth_to_points(depth.astype(np.float32), mask, frame.intrinsics, frame.pose)
        pts = table_points_filter(pts, -0.01, self.max_height)
        if self.posts is not None:
            pts = post_points_filter(pts, self.posts, self.cable_radius)
        if len(pts) == 0:
            return pts, pixels
        return voxel_downsample(pts, self.voxel), pixels

    def update(self, frame, *, anchors: dict[int, Sequence[float]] | None = None) -> Estimate:
        """Estimate from one frame; ``anchors`` = {node index: (3,) known position} (grippers).

        Empty masks, NaN depth and a cable out of view give a low-confidence (``lost``) estimate
        that keeps the tracker's previous state; malformed inputs raise ``PerceptionError``.
        """
        pts, pixels = self.points_from_frame(frame)
        view: View = CameraView(frame)
        if self.posts is not None and len(self.posts):
            # the band a cable touching a post covers, plus the post filter's margin
            view = PostsView(view, self.posts, 2.0 * self.cable_radius + POST_MARGIN)
        result = self.tracker.update(pts, anchors=anchors, view=view)
        nodes = result.nodes
        signs = None
        in_view = None
        if np.all(np.isfinite(nodes)):
            in_view = view.contains(nodes)
        if self.fixtures is not None and in_view is not None:
            from cableroute.core.spatial import spatial_state

            signs = spatial_state(nodes, self.fixtures, cable_radius=self.cable_radius).signs
        message = result.message
        if pixels < MIN_MASK_PIXELS:
            message = f"no cable in view ({pixels} mask pixels); {message}"
        return Estimate(
            nodes=nodes,
            confidence=float(result.confidence),
            signs=signs,
            lost=bool(result.lost) or len(pts) < self.tracker.min_points,
            reinitialised=bool(result.reinitialised),
            mask_pixels=pixels,
            n_points=int(len(pts)),
            message=message,
            length_coverage=float(result.visible_length) / self.cable_length,
            unseen_nodes=0 if in_view is None else int(np.count_nonzero(~in_view)),
            in_view=in_view,
        )


class CameraStateSource:
    """Executor state source that estimates the cable from a camera.

    Args:
        camera: anything with ``capture() -> RGBDFrame``.
        fixed_end, cable_length, cable_radius: the known cable facts.
        robots: optional robots; a holding robot anchors the nearest node at its grasp point.
        posts: (K, 4) post cylinders (see :class:`CableStateEstimator`), or None.
        estimator: a prepared estimator (default: built from the arguments).
    """

    name = "estimated"

    def __init__(
        self,
        camera,
        *,
        fixed_end: Sequence[float],
        cable_length: float,
        cable_radius: float = 0.006,
        robots: Sequence[Any] = (),
        posts: NDArray[np.floating] | None = None,
        estimator: CableStateEstimator | None = None,
    ):
        self.camera = camera
        self.robots = tuple(robots)
        self.estimator = estimator or CableStateEstimator(
            fixed_end, cable_length, cable_radius=cable_radius, posts=posts
        )
        self.cable_radius = cable_radius
        self.last: Estimate | None = None

    def _anchors(self) -> dict[int, NDArray[np.float64]] | None:
        prev = self.estimator.tracker.nodes
        if prev is None:
            return None
        anchors = {}
        for robot in self.robots:
            if getattr(robot, "holding", False):
                pos = np.asarray(robot.position, dtype=float).copy()
                k = int(np.argmin(np.linalg.norm(prev[:, :2] - pos[:2], axis=1)))
                pos[2] = max(pos[2], self.cable_radius)
                anchors[k] = pos
        return anchors or None

    def observe(self):
        """Capture a frame and estimate (an ``Observation`` for the executor)."""
        from cableroute.core.interfaces import Observation

        est = self.estimator.update(self.camera.capture(), anchors=self._anchors())
        self.last = est
        if not np.all(np.isfinite(est.nodes)):
            raise PerceptionError(f"the cable state could not be estimated: {est.message}")
        info = {
            "lost": est.lost,
            "reinitialised": est.reinitialised,
            "mask_pixels": est.mask_pixels,
            "n_points": est.n_points,
            "message": est.message,
            "length_coverage": est.length_coverage,
            "unseen_nodes": est.unseen_nodes,
            "in_view": None if est.in_view is None else [bool(v) for v in est.in_view],
            "segmenter": self.estimator.segmenter_name,
        }
        return Observation(nodes=est.nodes, confidence=est.confidence, info=info)
