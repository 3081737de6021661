"""What one camera frame can see: its image bounds and the objects its depth shows in front.

The tracker and the Reeb-graph initialiser take a :class:`View` so that they can tell a cable
that is not there from one they cannot see: a chain that runs into the image border is completed
beyond it, and a gap in the cable's points that something above the table hides (a robot arm
holding the cable) may be bridged further than an unexplained gap. Both tests use only what the
camera measures, so they work the same on a real sensor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import project_to_image


@runtime_checkable
class View(Protocol):
    """The view tests of one frame (table-frame points, m)."""

    def contains(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which of the (M, 3) points project inside the image."""
        ...

    def hidden(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which of the (M, 3) points lie in the image but behind something the depth
        shows in front of them (or where the depth has no reading)."""
        ...


@dataclass(frozen=True, eq=False)
class CameraView:
    """The :class:`View` of an :class:`~cableroute.core.interfaces.RGBDFrame`.

    Attributes:
        frame: the frame (its intrinsics, pose and depth are used).
        margin_px: a point nearer than this to the image border counts as out of view, px.
        occlusion_tol: a point is hidden where the depth reading is nearer to the camera than
            the point by more than this, m.
    """

    frame: object
    margin_px: float = 3.0
    occlusion_tol: float = 0.015

    def _project(
        self, points: NDArray[np.float64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
        intr = self.frame.intrinsics  # type: ignore[attr-defined]
        u, v, z = project_to_image(np.asarray(points, float), intr, self.frame.pose)  # type: ignore[attr-defined]
        m = self.margin_px
        with np.errstate(invalid="ignore"):
            inside = (u >= m) & (u <= intr.width - 1 - m) & (v >= m) & (v <= intr.height - 1 - m)
        inside &= z > 0
        col = np.where(inside, np.rint(np.nan_to_num(u)), 0).astype(np.intp)
        row = np.where(inside, np.rint(np.nan_to_num(v)), 0).astype(np.intp)
        return inside, row, col, z

    def contains(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which points project inside the image, ``margin_px`` from its border."""
        return self._project(points)[0]

    def hidden(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which points are in the image but behind something nearer to the camera."""
        inside, row, col, z = self._project(points)
        depth = np.asarray(self.frame.depth, dtype=np.float64)[row, col]  # type: ignore[attr-defined]
        with np.errstate(invalid="ignore"):
            in_front = ~np.isfinite(depth) | (depth < z - self.occlusion_tol)
        return inside & in_front


@dataclass(frozen=True, eq=False)
class PostsView:
    """A :class:`View` in which a band round each known post counts as hidden as well.

    Where the cable touches a post the camera cannot tell the two apart (a post of the cable's
    colour, the cable against its foot on the far side), and the estimator drops the mask points
    on a post's body (:func:`~cableroute.perception.pointcloud.post_points_filter`). A gap in the
    cable's points beside a post is then unseen cable, like a gap under an arm: the Reeb graph
    may bridge it even where the cable bends round the post by more than an open gap's bridge
    allows.

    Attributes:
        base: the camera's view (its image bounds and depth).
        posts: (K, 4) known posts as ``x, y, radius, height``, table frame, m.
        band: m beyond a post's surface, below its top, that counts as hidden (the estimator
            uses the width of a cable touching the post plus the post filter's margin).
    """

    base: View
    posts: NDArray[np.float64]
    band: float

    def contains(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which points project inside the image (the base view's test)."""
        return self.base.contains(points)

    def hidden(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) the base view's hidden points, and the points in view within ``band`` of a
        post's surface and below its top."""
        pts = np.asarray(points, dtype=np.float64)
        hidden = np.array(self.base.hidden(pts), dtype=bool)  # a copy: marked in place below
        posts = np.asarray(self.posts, dtype=np.float64).reshape(-1, 4)
        if len(posts) == 0 or len(pts) == 0:
            return hidden
        dist = np.linalg.norm(pts[:, None, :2] - posts[None, :, :2], axis=2)  # (M, K)
        beside = np.any((dist < posts[:, 2] + self.band) & (pts[:, 2:3] < posts[:, 3]), axis=1)
        if beside.any():  # the image test only for the points beside a post
            hidden[beside] |= np.asarray(self.base.contains(pts[beside]), dtype=bool)
        return hidden


def segment_hidden(
    view: View, a: NDArray[np.float64], b: NDArray[np.float64], *, step: float = 0.005
) -> float:
    """Fraction of the segment a-b (its inner part, 1 cm clear of each end) that ``view``
    cannot see."""
    length = float(np.linalg.norm(b - a))
    if length <= 0.02:
        return 0.0
    t = np.linspace(0.01 / length, 1.0 - 0.01 / length, max(int(length / step), 2))
    pts = a[None, :] + t[:, None] * (b - a)[None, :]
    return float(np.mean(view.hidden(pts)))
