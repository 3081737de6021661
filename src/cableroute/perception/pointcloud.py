"""Cable point clouds: back-projection of a masked depth image, voxel downsampling, table and
post filters.

Back-projection is distortion-aware: the masked pixels of the raw image are undistorted (not the
whole image), so depth values are never resampled across the cable's edges.

All outputs are in the table frame (see :mod:`cableroute.core.camera_model` for the camera
conventions), metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import float_array


def depth_to_points(
    depth: NDArray[np.floating],
    mask: NDArray[np.bool_],
    intrinsics: CameraIntrinsics,
    pose: CameraPose,
    *,
    min_depth: float = 0.1,
    max_depth: float = 3.0,
) -> NDArray[np.float64]:
    """Back-project the masked pixels of a depth image to table-frame points.

    Pixels whose depth is NaN, infinite, zero (no return) or outside ``[min_depth, max_depth]``
    are dropped.

    Args:
        depth: (H, W) float z-depth, m (convert raw uint16 millimetre images first).
        mask: (H, W) bool, True on the cable.
        intrinsics: camera intrinsics; ``(height, width)`` must equal the image shape.
        pose: camera pose in the table frame.
        min_depth, max_depth: valid depth range, m.

    Returns:
        (M, 3) float64 points, table frame, m, in row-major pixel order.

    Raises:
        PerceptionError: on wrong shapes or dtypes.
    """
    depth = _as_array(depth, "depth")
    mask = _as_array(mask, "mask")
    _check_camera(intrinsics, pose)
    min_depth = _real(min_depth, "min_depth")
    max_depth = _real(max_depth, "max_depth")
    if depth.ndim != 2:
        raise PerceptionError(f"depth must be an (H, W) array, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise PerceptionError(
            f"depth must be float metres, got dtype {depth.dtype} (scale raw depth to metres first)"
        )
    if mask.shape != depth.shape:
        raise PerceptionError(f"mask shape {mask.shape} differs from depth shape {depth.shape}")
    if mask.dtype != np.bool_:
        raise PerceptionError(f"mask must be a bool array, got dtype {mask.dtype}")
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise PerceptionError(
            f"depth shape {depth.shape} differs from the intrinsics' (height, width) = "
            f"({intrinsics.height}, {intrinsics.width})"
        )
    if not 0.0 <= min_depth < max_depth:
        raise PerceptionError(f"need 0 <= min_depth < max_depth, got {min_depth}, {max_depth}")
    with np.errstate(invalid="ignore"):
        valid = (
            mask & np.isfinite(depth) & (depth >= min_depth) & (depth <= max_depth) & (depth > 0)
        )
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    x, y = pixel_rays(u, v, intrinsics)
    pc = np.empty((z.size, 3))
    pc[:, 0] = x * z
    pc[:, 1] = y * z
    pc[:, 2] = z
    return pose.camera_to_table(pc)


def pixel_rays(
    u: NDArray[np.floating], v: NDArray[np.floating], intrinsics: CameraIntrinsics
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Undistorted normalised coordinates ``(X / Z, Y / Z)`` of raw-image pixels.

    Args:
        u, v: (M,) column and row image coordinates, px, in the raw (possibly distorted) image.
        intrinsics: camera intrinsics; with non-zero distortion the model is inverted with
            ``cv2.undistortPoints`` (iterative), else this is the plain pinhole inverse.

    Returns:
        (M,) normalised coordinates in the camera frame (multiply by the z-depth for metres).
    """
    u = float_array(u, "u", PerceptionError).reshape(-1)
    v = float_array(v, "v", PerceptionError).reshape(-1)
    _check_intrinsics(intrinsics)
    if not intrinsics.has_distortion or u.size == 0:
        return (u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy
    import cv2

    pix = np.stack([u, v], axis=1).reshape(-1, 1, 2)
    # more iterations than OpenCV's default 5: strong wide-angle distortion needs them
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
    K, dist = intrinsics.matrix(), intrinsics.dist_coeffs()
    if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x
        norm = cv2.undistortPointsIter(pix, K, dist, None, None, criteria)
    else:  # OpenCV 5 folded the criteria into undistortPoints
        norm = cv2.undistortPoints(pix, K, dist, criteria=criteria)
    norm = norm.reshape(-1, 2)
    return norm[:, 0].astype(np.float64), norm[:, 1].astype(np.float64)


def _as_array(value: object, name: str) -> NDArray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError):  # a ragged list
        raise PerceptionError(f"{name} must be an array, got {type(value).__name__}") from None


def _real(value: object, name: str) -> float:
    """``value`` as a float; NaN is left for the range checks to refuse.

    Raises:
        PerceptionError: text, None or another non-number, naming ``name``.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise PerceptionError(f"{name} must be a number, got {value!r:.40}")
    return float(value)


def _check_camera(intrinsics: object, pose: object) -> None:
    """Refuse ``intrinsics`` that are not :class:`CameraIntrinsics` or a ``pose`` that is not a
    :class:`CameraPose` (their attributes were an AttributeError deep inside)."""
    _check_intrinsics(intrinsics)
    if not isinstance(pose, CameraPose):
        raise PerceptionError(f"pose must be a CameraPose, got {type(pose).__name__}")


def _check_intrinsics(intrinsics: object) -> None:
    if not isinstance(intrinsics, CameraIntrinsics):
        raise PerceptionError(
            f"intrinsics must be CameraIntrinsics, got {type(intrinsics).__name__}"
        )


def _check_points(points: NDArray[np.floating], name: str = "points") -> NDArray[np.float64]:
    pts = float_array(points, name, PerceptionError)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise PerceptionError(f"{name} must be an (M, 2|3) array, got shape {pts.shape}")
    return pts


def voxel_labels(
    points: NDArray[np.floating], voxel: float
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.int64]]:
    """Group points by the axis-aligned voxel (edge ``voxel``, m) they fall in.

    Args:
        points: (M, D) finite points.
        voxel: voxel edge length, m, > 0.

    Returns:
        ``(labels, centroids, counts)``: (M,) voxel index of each point, (V, D) centroid of the
        points in each voxel, (V,) number of points per voxel. Voxels are ordered by their
        integer grid key, so the result is deterministic.
    """
    pts = _check_points(points)
    try:
        positive = bool(voxel > 0)
    except TypeError:
        positive = False
    if not positive:
        raise PerceptionError(f"voxel must be a positive number of metres, got {voxel!r:.40}")
    if pts.shape[0] == 0:
        return (
            np.zeros(0, dtype=np.intp),
            np.zeros((0, pts.shape[1])),
            np.zeros(0, dtype=np.int64),
        )
    with np.errstate(over="ignore"):
        cells = np.floor(pts / voxel)
    if not np.all(np.abs(cells) < 2.0**62):
        # cell indices beyond int64 (points spread over ~1e16 voxels, a tiny voxel): group by
        # the float indices themselves, which still tell distinct cells apart
        _, labels, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
        return _centroids(pts, labels.reshape(-1), counts)
    keys = cells.astype(np.int64)
    keys -= keys.min(axis=0)
    dims = keys.max(axis=0) + 1
    if float(np.prod(dims.astype(np.float64))) < 2**62:
        lin = np.ravel_multi_index(tuple(keys.T), tuple(int(d) for d in dims))
        _, labels, counts = np.unique(lin, return_inverse=True, return_counts=True)
    else:  # absurdly spread points: fall back to row-unique on the integer keys
        _, labels, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    return _centroids(pts, labels.reshape(-1), counts)


def _centroids(
    pts: NDArray[np.float64], labels: NDArray[np.intp], counts: NDArray[np.integer]
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.int64]]:
    sums = np.zeros((counts.size, pts.shape[1]))
    for d in range(pts.shape[1]):
        sums[:, d] = np.bincount(labels, weights=pts[:, d], minlength=counts.size)
    return labels, sums / counts[:, None], counts.astype(np.int64)


def voxel_downsample(points: NDArray[np.floating], voxel: float) -> NDArray[np.float64]:
    """Replace the points in each voxel by their centroid.

    Args:
        points: (M, D) points, m (non-finite rows are dropped).
        voxel: voxel edge length, m.

    Returns:
        (M', D) centroids, M' <= M.
    """
    pts = _check_points(points)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    return voxel_labels(pts, voxel)[1]


def table_points_filter(
    points: NDArray[np.floating], z_min: float, z_max: float
) -> NDArray[np.float64]:
    """Keep the points whose height above the table lies in ``[z_min, z_max]``.

    Args:
        points: (M, 3) table frame, m.
        z_min, z_max: height band, m (e.g. ``-0.01`` and ``0.05`` keeps a cable lying on the table
            and drops the table surface's depth noise below it and the arms above it).

    Returns:
        (M', 3) points.
    """
    pts = _check_points(points)
    if pts.shape[1] != 3:
        raise PerceptionError(f"table_points_filter needs (M, 3) points, got {pts.shape}")
    for name, v in (("z_min", z_min), ("z_max", z_max)):
        if np.isnan(_real(v, name)):
            raise PerceptionError(f"{name} must be a number of metres, got nan")
    if z_min > z_max:
        raise PerceptionError(f"need z_min <= z_max, got {z_min} > {z_max}")
    z = pts[:, 2]
    return pts[(z >= z_min) & (z <= z_max)]


def check_posts(posts: NDArray[np.floating]) -> NDArray[np.float64]:
    """``posts`` as a finite (K, 4) array of ``x, y, radius, height`` (K may be 0).

    Raises:
        PerceptionError: another shape, or a non-finite value.
    """
    arr = float_array(posts, "posts", PerceptionError)
    if arr.size == 0:
        return arr.reshape(0, 4)
    if arr.ndim != 2 or arr.shape[1] != 4 or not np.all(np.isfinite(arr)):
        raise PerceptionError(
            f"posts must be a finite (K, 4) array of x, y, radius, height, got shape {arr.shape}"
        )
    return arr


POST_MARGIN = 0.006
"""m beyond a post's surface that still counts as the post in the cable's points (the depth's
mixed pixels at its silhouette, calibration error)."""


def post_points_filter(
    points: NDArray[np.floating],
    posts: NDArray[np.floating],
    cable_radius: float,
    *,
    margin: float = POST_MARGIN,
) -> NDArray[np.float64]:
    """Drop the points that lie on a known post's body rather than on the cable.

    Where the cable runs behind a post (seen from an oblique camera) the mask covers the post's
    top and side as well, so the masked depth there measures the post. A point within
    ``margin`` of a post's surface (horizontally), higher than a cable lying on the table
    (``2 * cable_radius + 5 mm``) and lower than a cable resting on the post's top
    (``height + cable_radius``) cannot be on the cable; points above a post's top (a cable
    resting on it) and at table level (a cable touching its foot) are kept.

    Args:
        points: (M, 3) table frame, m.
        posts: (K, 4) posts as ``x, y, radius, height``, table frame, m (K may be 0).
        cable_radius: m.
        margin: m beyond the post's surface that still counts as the post (the depth's
            mixed pixels at its silhouette, calibration error).

    Returns:
        (M', 3) points.
    """
    pts = _check_points(points)
    if pts.shape[1] != 3:
        raise PerceptionError(f"post_points_filter needs (M, 3) points, got {pts.shape}")
    cyl = check_posts(posts)
    for name, v in (("cable_radius", cable_radius), ("margin", margin)):
        if not np.isfinite(_real(v, name)):
            raise PerceptionError(f"{name} must be a finite number of metres, got {v!r:.40}")
    if len(cyl) == 0 or len(pts) == 0:
        return pts
    dist = np.linalg.norm(pts[:, None, :2] - cyl[None, :, :2], axis=2)  # (M, K)
    z = pts[:, 2:3]
    on_post = (dist < cyl[:, 2] + margin) & (z > 2.0 * cable_radius + 0.005)
    on_post &= z < cyl[:, 3] + cable_radius
    return pts[~np.any(on_post, axis=1)]


def distances_to_chain(
    points: NDArray[np.floating], nodes: NDArray[np.floating]
) -> NDArray[np.float64]:
    """Distance from each point to an ordered chain of nodes (a polyline), vectorised.

    Args:
        points: (M, D) points, m.
        nodes: (N, D) ordered chain, N >= 1.

    Returns:
        (M,) Euclidean distance of each point to the nearest segment of the chain, m.
    """
    p = float_array(points, "points", PerceptionError)
    x = float_array(nodes, "nodes", PerceptionError)
    if p.ndim != 2 or x.ndim != 2 or p.shape[1] != x.shape[1]:
        raise PerceptionError(f"need (M, D) points and (N, D) nodes, got {p.shape} and {x.shape}")
    if x.shape[0] == 0:
        raise PerceptionError("distances_to_chain needs at least one node")
    if not np.all(np.isfinite(x)):
        raise PerceptionError("distances_to_chain: the nodes contain NaN or inf")
    return chain_distances(p, x)


def chain_distances(p: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`distances_to_chain` without its checks, for callers whose (M, D) float64 points
    and (N >= 1, D) float64 nodes are already checked (a NaN node gives NaN distances)."""
    if p.shape[0] == 0:
        return np.zeros(0)
    if x.shape[0] == 1:
        return np.linalg.norm(p - x[0], axis=1)
    # centred float32 (M, K) arrays: ~1e-7 m resolution over a table, half the memory traffic
    centre = x.mean(axis=0)
    p32 = (p - centre).astype(np.float32)
    a = (x[:-1] - centre).astype(np.float32)
    d = np.diff(x, axis=0).astype(np.float32)
    dd = np.maximum(np.einsum("kd,kd->k", d, d), np.float32(1e-18))
    # |p - a - t d|^2 = |p - a|^2 - 2 t (p - a).d + t^2 |d|^2 with t = clip((p - a).d / |d|^2)
    pad = p32 @ d.T
    pad -= np.einsum("kd,kd->k", a, d)[None, :]
    t = pad / dd
    np.clip(t, 0.0, 1.0, out=t)
    d2 = p32 @ a.T
    d2 *= -2.0
    d2 += np.einsum("md,md->m", p32, p32)[:, None]
    d2 += np.einsum("kd,kd->k", a, a)[None, :]
    pad *= 2.0
    pad -= t * dd
    pad *= t  # t (2 (p - a).d - t |d|^2)
    d2 -= pad
    # the expanded float32 form picks the nearest segment; the distance to it is recomputed
    # exactly in float64 (the expansion loses ~1e-4 m to cancellation near zero distance)
    k = np.argmin(d2, axis=1)
    a64, d64 = x[:-1][k], np.diff(x, axis=0)[k]
    rel = p - a64
    t64 = np.einsum("md,md->m", rel, d64) / np.maximum(np.einsum("md,md->m", d64, d64), 1e-18)
    np.clip(t64, 0.0, 1.0, out=t64)
    return np.linalg.norm(rel - t64[:, None] * d64, axis=1)
