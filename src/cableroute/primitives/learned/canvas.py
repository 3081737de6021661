"""The synthesized input image of the learned primitives (paper Fig. 7), in the TABLE frame.

The paper's humans annotate pick and place points on an image drawn from the estimated cable
state; the networks see the same kind of image. Here it is a stack of ``C`` float32 channels on a
``size x size`` grid that covers a fixed square of ``extent`` metres centred on the table
origin (default 1.0 m: every shipped table, 1.0 x 0.8 m, fits, and rotations about the table
centre keep cables that lie within 0.5 m of it on the canvas).

Pixel <-> metre mapping (fixed, independent of the scene), with ``px = extent / size``::

    col = (x + extent / 2) / px - 0.5        x = (col + 0.5) * px - extent / 2
    row = (extent / 2 - y) / px - 0.5        y = extent / 2 - (row + 0.5) * px

so row 0 is the far edge of the table (+y up in the image, as in a top-down photo) and a mirror
``x -> -x`` is ``col -> size - 1 - col``. Pixel centres sit at half-integers of the metric grid.

Channels (:data:`CHANNELS`):

0. ``cable``: 1 on the pixels the cable polyline crosses;
1. ``arc``: the same pixels carry ``1 - s / L`` (1 at the fixed end, -> 0 at the loose end),
   so the network sees the direction of the cable;
2. ``fixtures``: a Gaussian blob (sigma :data:`BLOB_SIGMA_PX` px) on every fixture point;
3. ``target``: a blob on the step's fixture point;
4. ``side``: a blob :data:`SIDE_OFFSET` m from the target toward the side of the fixture where
   the cable must run after the step, ``u = -s * n_left(t_j)`` (``s`` target sign, ``t_j`` the
   cable direction at the node nearest the target; the rule policy's vector). Because it is
   drawn from the geometry and the sign, a mirror flip stays consistent when the sign flips;
5. ``holder``: a blob where the other robot holds the cable (all zeros when nobody holds);
6-8. ``stretch``, ``cross``, ``insert``: constant one-hot planes of the primitive kind;
9-10. ``coord_x``, ``coord_y``: the pixel centres' table coordinates divided by ``extent / 2``
   (CoordConv; lets the convolutional encoder of the regression network read positions).

Frames (:data:`FRAMES`): the canvas is drawn either in the table frame (the paper's image) or
in the step's :func:`target_frame` (the target fixture at the centre, the cable along ``+x``,
the side to bring it to at ``+y``); the same functions draw both, fed with the points mapped
by a :class:`CanvasFrame`.

:func:`render_canvas` (from policy inputs) and :func:`render_canvas_arrays` (from the arrays a
dataset stores) are the same code path: the first only unpacks its arguments into the second.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import PrimitiveError
from cableroute.core.geometry import polyline_lengths, resample_polyline

CHANNELS: tuple[str, ...] = (
    "cable",
    "arc",
    "fixtures",
    "target",
    "side",
    "holder",
    "stretch",
    "cross",
    "insert",
    "coord_x",
    "coord_y",
)
KINDS: tuple[str, ...] = ("stretch", "cross", "insert")
DEFAULT_SIZE = 64
MIN_SIZE, MAX_SIZE = 16, 512
"""Canvas sides (px) the nets take: a multiple of 4 in this range (see :func:`size_problem`)."""
DEFAULT_EXTENT = 1.0
BLOB_SIGMA_PX = 1.0
SIDE_OFFSET = 0.04
"""Distance from the target fixture to the ``side`` blob, m."""


def size_problem(size: object) -> str:
    """Why ``size`` is not a canvas side the nets take (``""`` when it is)."""
    if isinstance(size, bool) or not isinstance(size, int):
        return f"expected an integer, got {size!r}"
    if size % 4 or not MIN_SIZE <= size <= MAX_SIZE:
        return f"must be a multiple of 4 in {MIN_SIZE}..{MAX_SIZE}, got {size}"
    return ""


def pixel_size(size: int = DEFAULT_SIZE, extent: float = DEFAULT_EXTENT) -> float:
    """Side of one pixel, m."""
    return float(extent) / int(size)


def table_to_pixel(
    xy: ArrayLike, size: int = DEFAULT_SIZE, extent: float = DEFAULT_EXTENT
) -> NDArray[np.float64]:
    """Table coordinates -> continuous pixel coordinates.

    Args:
        xy: (..., 2) points, table frame, m.
        size: canvas side, px.
        extent: canvas side, m.

    Returns:
        (..., 2) ``(row, col)``; integer values are pixel centres.
    """
    p = np.asarray(xy, dtype=np.float64)
    px = pixel_size(size, extent)
    col = (p[..., 0] + extent / 2.0) / px - 0.5
    row = (extent / 2.0 - p[..., 1]) / px - 0.5
    return np.stack([row, col], axis=-1)


def pixel_to_table(
    rc: ArrayLike, size: int = DEFAULT_SIZE, extent: float = DEFAULT_EXTENT
) -> NDArray[np.float64]:
    """Continuous pixel coordinates ``(row, col)`` -> table coordinates (x, y), m (inverse of
    :func:`table_to_pixel`)."""
    q = np.asarray(rc, dtype=np.float64)
    px = pixel_size(size, extent)
    x = (q[..., 1] + 0.5) * px - extent / 2.0
    y = extent / 2.0 - (q[..., 0] + 0.5) * px
    return np.stack([x, y], axis=-1)


def desired_side(nodes: ArrayLike, target_xy: ArrayLike, target_sign: int) -> NDArray[np.float64]:
    """(2,) unit vector from the target fixture toward where the cable must run: ``-s * n_left``.

    Same definition as :meth:`cableroute.primitives.rule.RulePolicy.desired_side`.
    """
    pts = np.asarray(nodes, dtype=np.float64)[:, :2]
    p = np.asarray(target_xy, dtype=np.float64).reshape(2)
    j = int(np.argmin(np.linalg.norm(pts - p, axis=1)))
    a, b = pts[max(j - 1, 0)], pts[min(j + 1, len(pts) - 1)]
    t = b - a
    norm = np.linalg.norm(t)
    if norm < 1e-12:
        t = pts[-1] - pts[0]
        norm = max(np.linalg.norm(t), 1e-12)
    t = t / norm
    return -float(target_sign) * np.array([-t[1], t[0]])


FRAMES: tuple[str, ...] = ("table", "target")
"""Canvas frames: ``table`` (the paper's top-down image) or ``target`` (:func:`target_frame`)."""


@dataclass(frozen=True, eq=False)
class CanvasFrame:
    """A rigid map (rotation, possibly with a mirror) from the table frame to the canvas's.

    ``local = matrix @ (xy - origin)``; ``matrix`` is orthogonal, so the inverse is its
    transpose. A mirror (``det(matrix) < 0``) swaps left and right, so signs are negated.
    """

    origin: NDArray[np.float64]
    matrix: NDArray[np.float64]

    @property
    def mirrored(self) -> bool:
        """Whether the map contains a mirror."""
        return bool(np.linalg.det(self.matrix) < 0.0)

    def to_local(self, xy: ArrayLike) -> NDArray[np.float64]:
        """(..., 2) table points -> canvas-frame points (NaN stays NaN)."""
        p = np.asarray(xy, dtype=np.float64)[..., :2]
        return (p - self.origin) @ self.matrix.T

    def to_table(self, xy: ArrayLike) -> NDArray[np.float64]:
        """(..., 2) canvas-frame points -> table points."""
        return np.asarray(xy, dtype=np.float64)[..., :2] @ self.matrix + self.origin

    def sign(self, sign: int) -> int:
        """A spatial sign seen in the canvas frame."""
        return -int(sign) if self.mirrored else int(sign)


def table_frame() -> CanvasFrame:
    """The identity: the canvas is the table seen from above (the paper's image)."""
    return CanvasFrame(np.zeros(2), np.eye(2))


def target_frame(nodes: ArrayLike, target_xy: ArrayLike, target_sign: int) -> CanvasFrame:
    """The frame of the step's fixture: origin on it, ``+x`` along the cable there (toward the
    loose end), ``+y`` toward the side the cable must be brought to (:func:`desired_side`).

    Every primitive acts round its target fixture, so in this frame the demonstrations of
    different scenes line up: a cross always moves the cable toward ``+y``, a stretch holds it
    at ``-x``. The network no longer has to learn the same action at every position, heading and
    handedness on the table (rotations and mirrors), and its errors stop depending on them.
    The target's sign in this frame is always -1.
    """
    pts = np.asarray(nodes, dtype=np.float64)[:, :2]
    p = np.asarray(target_xy, dtype=np.float64).reshape(2)
    u = desired_side(pts, p, int(target_sign))
    t = np.array([u[1], -u[0]]) * float(-target_sign)  # the cable direction at the target
    rot = np.array([[t[0], t[1]], [-t[1], t[0]]])  # t -> +x
    local_u = rot @ u
    mirror = np.diag([1.0, 1.0 if local_u[1] > 0 else -1.0])
    return CanvasFrame(p.copy(), mirror @ rot)


def make_frame(frame: str, nodes: ArrayLike, target_xy: ArrayLike, target_sign: int) -> CanvasFrame:
    """The canvas frame called ``frame`` (:data:`FRAMES`) of one primitive's input."""
    if frame == "table":
        return table_frame()
    if frame == "target":
        return target_frame(nodes, target_xy, target_sign)
    raise PrimitiveError(f"unknown canvas frame {frame!r}; use one of {FRAMES}")


def _blobs(points: NDArray[np.float64], size: int, extent: float) -> NDArray[np.float32]:
    out = np.zeros((size, size), dtype=np.float32)
    if points.size == 0:
        return out
    rc = table_to_pixel(points, size, extent)
    grid = np.arange(size, dtype=np.float64)
    for r, c in rc:
        g = np.exp(-((grid[:, None] - r) ** 2 + (grid[None, :] - c) ** 2) / (2 * BLOB_SIGMA_PX**2))
        np.maximum(out, g.astype(np.float32), out=out)
    return out


def render_canvas_arrays(
    nodes: ArrayLike,
    fixtures: ArrayLike,
    target_index: int,
    target_sign: int,
    kind: str,
    holder_xy: Sequence[float] | NDArray[np.floating] | None = None,
    *,
    size: int = DEFAULT_SIZE,
    extent: float = DEFAULT_EXTENT,
) -> NDArray[np.float32]:
    """The synthesized image from plain arrays (see the module docstring for the channels).

    Args:
        nodes: (N, 2|3) cable nodes from the fixed end, table frame, m.
        fixtures: (K, 2) fixture points, table frame, m.
        target_index: index of the step's fixture point in ``fixtures``.
        target_sign: the step's target sign (+1: fixture left of the cable after the step).
        kind: ``"stretch"``, ``"cross"`` or ``"insert"``.
        holder_xy: (2,) where the other robot holds the cable, m; None or NaN: nobody.
        size: canvas side, px.
        extent: canvas side, m.

    Returns:
        (C, size, size) float32, C = ``len(CHANNELS)``.
    """
    if kind not in KINDS:
        raise PrimitiveError(f"unknown primitive kind {kind!r}; use one of {KINDS}")
    pts = np.asarray(nodes, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] < 2:
        raise PrimitiveError(f"canvas: nodes must have shape (N>=2, 2|3), got {pts.shape}")
    pts = pts[:, :2]
    fx = np.asarray(fixtures, dtype=np.float64).reshape(-1, 2)
    if not 0 <= int(target_index) < len(fx):
        raise PrimitiveError(f"canvas: target index {target_index} outside 0..{len(fx) - 1}")
    out = np.zeros((len(CHANNELS), size, size), dtype=np.float32)

    # Cable: dense samples (<= 0.4 px apart) rounded to pixels; ``arc`` keeps the max value.
    length = float(polyline_lengths(pts)[-1])
    n_dense = max(int(np.ceil(length / (0.4 * pixel_size(size, extent)))) + 1, 2)
    dense = resample_polyline(pts, n_dense)
    frac = np.linspace(1.0, 0.0, n_dense, endpoint=False) if n_dense > 1 else np.ones(1)
    rc = np.rint(table_to_pixel(dense, size, extent)).astype(int)
    ok = np.all((rc >= 0) & (rc < size), axis=1)
    rr, cc, ff = rc[ok, 0], rc[ok, 1], frac[ok].astype(np.float32)
    out[0, rr, cc] = 1.0
    np.maximum.at(out[1], (rr, cc), ff)

    target = fx[int(target_index)]
    out[2] = _blobs(fx, size, extent)
    out[3] = _blobs(target[None], size, extent)
    u = desired_side(pts, target, int(target_sign))
    out[4] = _blobs((target + SIDE_OFFSET * u)[None], size, extent)
    if holder_xy is not None:
        h = np.asarray(holder_xy, dtype=np.float64).reshape(2)
        if np.all(np.isfinite(h)):
            out[5] = _blobs(h[None], size, extent)
    out[6 + KINDS.index(kind)] = 1.0
    centres = pixel_to_table(
        np.stack(np.meshgrid(np.arange(size), np.arange(size), indexing="ij"), axis=-1),
        size,
        extent,
    )
    out[9] = (centres[..., 0] / (extent / 2.0)).astype(np.float32)
    out[10] = (centres[..., 1] / (extent / 2.0)).astype(np.float32)
    return out


def render_canvas(
    nodes: ArrayLike,
    fixtures: ArrayLike,
    fixture_points: Sequence[object],
    step: object,
    kind: str,
    holder_xy: Sequence[float] | None = None,
    *,
    size: int = DEFAULT_SIZE,
    extent: float = DEFAULT_EXTENT,
) -> NDArray[np.float32]:
    """The synthesized image of one primitive's input (paper Fig. 7), table frame.

    Args:
        nodes: (N, 2|3) cable nodes from the fixed end, table frame, m.
        fixtures: (K, 2) fixture points, table frame, m.
        fixture_points: the K fixture points (only their number is checked here).
        step: the planned :class:`~cableroute.core.planning.Step` (``fixture_index``, ``target_sign``).
        kind: ``"stretch"``, ``"cross"`` or ``"insert"``.
        holder_xy: (2,) where the other robot holds the cable, m, or None.
        size: canvas side, px.
        extent: canvas side, m.

    Returns:
        (C, size, size) float32 (see :data:`CHANNELS`).
    """
    fx = np.asarray(fixtures, dtype=np.float64).reshape(-1, 2)
    if len(fixture_points) != len(fx):
        raise PrimitiveError(f"canvas: {len(fx)} fixtures but {len(fixture_points)} fixture points")
    return render_canvas_arrays(
        nodes,
        fx,
        int(step.fixture_index),  # type: ignore[attr-defined]
        int(step.target_sign),  # type: ignore[attr-defined]
        kind,
        holder_xy,
        size=size,
        extent=extent,
    )
