"""Camera-to-table calibration with a ChArUco board lying on the table, and the table plane.

1. :func:`write_board` makes the board to print (PNG at a given DPI and a PDF at true size).
2. :func:`detect_board` finds its corners in colour images (OpenCV's ``cv2.aruco``).
3. :func:`board_pose` solves one PnP over the corners of every frame (a fixed camera):
   the board's pose in the camera frame; :class:`BoardPlacement` says where the board lies in
   the table frame, which gives ``T_table_camera``.
4. :func:`ransac_plane` fits the table plane to the depth (back-projected with that pose) and
   :func:`level_to_plane` tilts and lifts the pose so that the plane the *depth sensor* sees is
   z = 0: the estimator keeps points between -1 and +20 cm above that plane, so a depth sensor
   whose scale is off by 1 % at 1 m (1 cm) would otherwise cut the cable off.

Frames: the board frame has its origin at the board's centre, x along the printed rows (left to
right as printed), y up the printed page, z out of the paper (up, when it lies on the table).
OpenCV's board object points (origin at the printed top-left corner, y down) are converted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import CalibrationError
from cableroute.core.interfaces import RGBDFrame

PRINT_MARGIN = 0.006
"""White margin around the printed chessboard, m."""
MIN_CORNERS = 8
"""Fewer ChArUco corners than this over all frames: no pose."""


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board.

    Attributes:
        squares_x, squares_y: chessboard squares along the printed rows and columns.
        square: side of a chessboard square, m (measure the print).
        marker: side of an ArUco marker inside a white square, m.
        dictionary: OpenCV predefined dictionary name, e.g. ``"DICT_4X4_50"``.
        legacy: OpenCV's pre-4.6 layout (boards from calib.io and older generators).
    """

    squares_x: int = 9
    squares_y: int = 6
    square: float = 0.045
    marker: float = 0.034
    dictionary: str = "DICT_4X4_50"
    legacy: bool = False

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise CalibrationError(
                f"a ChArUco board needs at least 3x3 squares, got {self.squares_x}x{self.squares_y}"
            )
        if not (0 < self.marker < self.square):
            raise CalibrationError(
                f"need 0 < marker < square, got marker {self.marker} m, square {self.square} m"
            )

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the chessboard area, m."""
        return self.squares_x * self.square, self.squares_y * self.square

    def cv_board(self):
        """The OpenCV ``cv2.aruco.CharucoBoard``."""
        import cv2

        code = getattr(cv2.aruco, self.dictionary, None)
        if not self.dictionary.startswith("DICT_") or code is None:
            raise CalibrationError(
                f"unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50, DICT_5X5_100)"
            )
        dictionary = cv2.aruco.getPredefinedDictionary(code)
        n_markers = (self.squares_x * self.squares_y) // 2
        if n_markers > dictionary.bytesList.shape[0]:
            raise CalibrationError(
                f"{self.dictionary} has {dictionary.bytesList.shape[0]} markers, the board needs "
                f"{n_markers}"
            )
        board = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square, self.marker, dictionary
        )
        board.setLegacyPattern(self.legacy)
        return board

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for ``camera.json``)."""
        return asdict(self)


@dataclass(frozen=True)
class BoardPlacement:
    """Where the board lies in the table frame.

    Attributes:
        x, y: board centre, table frame, m.
        yaw: angle of the board's x axis (its printed rows) from the table's x axis, rad.
        thickness: height of the printed surface above the table top, m (paper: ~0.0001).
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    thickness: float = 0.0

    def T_table_board(self) -> NDArray[np.float64]:
        """(4, 4) board frame -> table frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[:3, 3] = (self.x, self.y, self.thickness)
        return T


def T_board_opencv(spec: BoardSpec) -> NDArray[np.float64]:
    """(4, 4) OpenCV board object frame (top-left origin, y down, z into the paper) -> board
    frame (centre origin, y up, z out of the paper)."""
    w, h = spec.size
    return np.array([[1, 0, 0, -w / 2], [0, -1, 0, h / 2], [0, 0, -1, 0], [0, 0, 0, 1.0]])


def board_image(
    spec: BoardSpec, px_per_square: int = 100, margin: float = 0.5
) -> NDArray[np.uint8]:
    """(H, W) uint8 image of the board with a white margin of ``margin`` squares on each side."""
    m = int(round(margin * px_per_square))
    size = (spec.squares_x * px_per_square + 2 * m, spec.squares_y * px_per_square + 2 * m)
    return spec.cv_board().generateImage(size, marginSize=m, borderBits=1)


MAX_BOARD_PIXELS = 400_000_000
"""Most pixels of a board image :func:`write_board` draws (the default board at 1200 dpi has
about 245 million)."""


def write_board(spec: BoardSpec, path: str | Path, *, dpi: int = 300) -> list[Path]:
    """Write the board to print: ``<stem>.png`` and ``<stem>.pdf``, both at ``dpi`` and true size.

    Print the PDF at 100 % ("actual size"), then measure a square: that is ``--square``. The
    default board (40.5 x 27 cm with a 6 mm margin and a caption line) fits an A3 page.

    Returns:
        The written paths.
    """
    import cv2
    from PIL import Image

    p = Path(path)
    px_per_square = max(20, int(round(spec.square / 0.0254 * dpi)))
    m = int(round(PRINT_MARGIN / spec.square * px_per_square))
    w, h = spec.squares_x * px_per_square + 2 * m, spec.squares_y * px_per_square + 2 * m
    if w * h > MAX_BOARD_PIXELS:
        raise CalibrationError(
            f"the board would be {w} x {h} px at {dpi} dpi; at most {MAX_BOARD_PIXELS:,} px "
            "(lower --dpi, --square or --squares)"
        )
    try:
        board = board_image(spec, px_per_square, margin=PRINT_MARGIN / spec.square)
    except cv2.error:
        marker_px = spec.marker / spec.square * px_per_square
        raise CalibrationError(
            f"the markers are too small to draw: {marker_px:.1f} px each at {dpi} dpi "
            "(raise --marker or --dpi)"
        ) from None
    p.parent.mkdir(parents=True, exist_ok=True)
    strip = np.full((max(12, int(round(0.25 * dpi))), board.shape[1]), 255, np.uint8)
    caption = (
        f"ChArUco {spec.squares_x}x{spec.squares_y}, square {spec.square * 1000:g} mm, marker "
        f"{spec.marker * 1000:g} mm, {spec.dictionary}{' (legacy)' if spec.legacy else ''}. "
        "Print at 100 %. Board x: along the rows; y: up the page."
    )
    scale = strip.shape[0] / 60.0
    cv2.putText(
        strip,
        caption,
        (int(0.1 * dpi), int(0.7 * strip.shape[0])),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        0,
        max(1, int(2 * scale)),
        cv2.LINE_AA,
    )
    # bilevel: the PDF then holds the pixels losslessly (no JPEG ringing at the square edges)
    page = Image.fromarray(np.vstack([board, strip])).point(lambda g: 255 if g >= 128 else 0)
    page = page.convert("1")
    png, pdf = p.with_suffix(".png"), p.with_suffix(".pdf")
    # the resolution that makes a square exactly spec.square wide (px_per_square is rounded)
    exact = px_per_square * 0.0254 / spec.square
    page.save(png, dpi=(exact, exact))
    page.save(pdf, "PDF", resolution=exact)
    return [png, pdf]


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """ChArUco corners found in one image.

    Attributes:
        corners: (M, 2) float64 raw-image coordinates (u, v), px.
        ids: (M,) int corner ids.
        markers: number of ArUco markers found.
    """

    corners: NDArray[np.float64]
    ids: NDArray[np.int64]
    markers: int


def detect_board(
    rgb: NDArray[np.uint8], spec: BoardSpec, intrinsics: CameraIntrinsics
) -> BoardDetection:
    """Find the board's ChArUco corners in an (H, W, 3) uint8 RGB image.

    The camera model (with distortion) guides the corner interpolation. Finding nothing is not
    an error here (``corners`` is then empty); :func:`board_pose` decides.
    """
    import cv2

    board = spec.cv_board()
    params = cv2.aruco.CharucoParameters()
    params.cameraMatrix = intrinsics.matrix()
    params.distCoeffs = intrinsics.dist_coeffs()
    detector = cv2.aruco.CharucoDetector(board, params)
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _, marker_ids = detector.detectBoard(gray)
    markers = 0 if marker_ids is None else len(marker_ids)
    if ids is None or len(ids) == 0:
        return BoardDetection(np.zeros((0, 2)), np.zeros(0, dtype=np.int64), markers)
    return BoardDetection(
        np.asarray(corners, np.float64).reshape(-1, 2),
        np.asarray(ids, np.int64).reshape(-1),
        markers,
    )


@dataclass(frozen=True, eq=False)
class BoardPose:
    """The board's pose from a PnP over one or more views of a fixed camera.

    Attributes:
        T_camera_board: (4, 4) board frame -> camera frame, m.
        n_corners: corners used (over all frames).
        n_frames: frames in which the board was found.
        rms_px: RMS reprojection error, px.
    """

    T_camera_board: NDArray[np.float64]
    n_corners: int
    n_frames: int
    rms_px: float


def board_pose(
    detections: Sequence[BoardDetection], spec: BoardSpec, intrinsics: CameraIntrinsics
) -> BoardPose:
    """Solve the board pose from the corners of every detection (one fixed camera).

    IPPE (planar PnP) gives the start, Levenberg-Marquardt refines it on all corners.

    Raises:
        CalibrationError: fewer than :data:`MIN_CORNERS` corners, or all of them on a line.
    """
    import cv2

    board = spec.cv_board()
    chess = np.asarray(board.getChessboardCorners(), np.float64).reshape(-1, 3)
    used = [d for d in detections if len(d.ids)]
    n = sum(len(d.ids) for d in used)
    if n < MIN_CORNERS:
        markers = max((d.markers for d in detections), default=0)
        raise CalibrationError(
            f"ChArUco board not found: {n} corners in {len(detections)} frames "
            f"(need {MIN_CORNERS}; at most {markers} markers seen). Is the whole board in view, "
            f"flat, well lit, and does --board match the print ({spec.squares_x}x{spec.squares_y} "
            f"squares, {spec.dictionary})?"
        )
    ids = np.concatenate([d.ids for d in used])
    if board.checkCharucoCornersCollinear(np.unique(ids).astype(np.int32).reshape(-1, 1)):
        raise CalibrationError("the ChArUco corners found lie on one line: show more of the board")
    obj = chess[ids]
    img = np.concatenate([d.corners for d in used])
    K, dist = intrinsics.matrix(), intrinsics.dist_coeffs()
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise CalibrationError("the board pose could not be solved (PnP failed)")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    T_cam_cv = np.eye(4)
    T_cam_cv[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_cam_cv[:3, 3] = tvec.reshape(3)
    T = T_cam_cv @ np.linalg.inv(T_board_opencv(spec))
    return BoardPose(T, n, len(used), rms)


@dataclass(frozen=True, eq=False)
class PlaneFit:
    """A plane ``normal . p + offset = 0`` fitted by RANSAC.

    Attributes:
        normal: (3,) unit normal (z >= 0 component), same frame as the points.
        offset: m.
        inliers: number of inlier points.
        total: number of points tried.
        rms: RMS distance of the inliers to the plane, m.
    """

    normal: NDArray[np.float64]
    offset: float
    inliers: int
    total: int
    rms: float


def ransac_plane(
    points: NDArray[np.floating],
    *,
    threshold: float = 0.01,
    iterations: int = 200,
    max_points: int = 20_000,
    seed: int = 0,
) -> PlaneFit:
    """Fit the dominant plane of a point cloud (RANSAC on 3-point samples, then least squares).

    Args:
        points: (M, 3) points, m (non-finite rows are dropped).
        threshold: inlier distance, m (~3 sigma of the depth noise).
        iterations: RANSAC samples.
        max_points: a seeded random subset of at most this many points is used.
        seed: random seed (samples and subset).

    Raises:
        CalibrationError: fewer than 100 points, or no plane with 30 % inliers.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 100:
        raise CalibrationError(f"too few depth points to fit the table plane ({len(pts)})")
    rng = np.random.default_rng(seed)
    if len(pts) > max_points:
        pts = pts[rng.choice(len(pts), max_points, replace=False)]
    samples = pts[rng.integers(0, len(pts), size=(iterations, 3))]  # (I, 3, 3)
    normals = np.cross(samples[:, 1] - samples[:, 0], samples[:, 2] - samples[:, 0])
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-9
    normals, samples = normals[good] / norm[good, None], samples[good]
    offsets = -np.einsum("id,id->i", normals, samples[:, 0])
    dist = np.abs(pts @ normals.T + offsets[None, :])  # (M, I)
    counts = (dist < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inl = pts[dist[:, best] < threshold]
    if len(inl) < 0.3 * len(pts):
        raise CalibrationError(
            f"no table plane in the depth: the best plane holds {100 * len(inl) / len(pts):.0f} % "
            "of the points (need 30 %)"
        )
    # least squares on the inliers; a second pass with the refined plane drops the stragglers
    for _ in range(2):
        centre = inl.mean(axis=0)
        normal = np.linalg.svd(inl - centre, full_matrices=False)[2][2]
        if normal[2] < 0:
            normal = -normal
        offset = -float(normal @ centre)
        inl = pts[np.abs(pts @ normal + offset) < threshold]
    d = inl @ normal + offset
    return PlaneFit(normal, offset, int(len(inl)), int(len(pts)), float(np.sqrt(np.mean(d * d))))


def level_to_plane(pose: CameraPose, plane: PlaneFit, anchor_xy: Sequence[float]) -> CameraPose:
    """Correct ``pose`` so that ``plane`` (fitted in its table frame) becomes z = 0.

    The correction is the smallest rotation taking the plane's normal to +z, about the point of
    the plane above/below ``anchor_xy`` (the board centre: its table x, y stay put), then a
    vertical shift onto z = 0. Yaw and x, y come from the board; tilt and height from the depth.
    """
    n = np.asarray(plane.normal, float)
    ax, ay = float(anchor_xy[0]), float(anchor_xy[1])
    p0 = np.array([ax, ay, -(plane.offset + n[0] * ax + n[1] * ay) / n[2]])
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(n, z)
    s, c = float(np.linalg.norm(axis)), float(n @ z)
    if s < 1e-12:
        R = np.eye(3)
    else:
        k = axis / s
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * Kx + (1 - c) * Kx @ Kx
    C = np.eye(4)
    C[:3, :3] = R
    C[:3, 3] = p0 - R @ p0 - np.array([0.0, 0.0, p0[2]])
    return CameraPose(C @ pose.T_table_camera)


def table_points(frame_depth: NDArray[np.floating], intrinsics: CameraIntrinsics, pose: CameraPose):
    """(M, 3) table-frame points of every valid depth pixel (for the plane fit)."""
    from cableroute.perception.pointcloud import depth_to_points

    depth = np.asarray(frame_depth, dtype=np.float32)
    return depth_to_points(depth, np.ones(depth.shape, bool), intrinsics, pose)


@dataclass(frozen=True, eq=False)
class Calibration:
    """The result of :func:`calibrate`.

    Attributes:
        pose: the camera pose in the table frame (levelled to the depth's table plane when
            the plane was refined).
        board_pose: the pose from the board alone.
        board: what the PnP found (corners, frames, reprojection error).
        plane: the table plane fitted in ``board_pose``'s table frame (None: not refined).
        tilt_correction_deg: angle between ``board_pose``'s and ``pose``'s table normals, deg.
        height_correction_m: how far the table plane moved along z at the board centre, m.
    """

    pose: CameraPose
    board_pose: CameraPose
    board: BoardPose
    plane: PlaneFit | None
    tilt_correction_deg: float
    height_correction_m: float

    def to_dict(self, spec: BoardSpec, placement: BoardPlacement) -> dict[str, Any]:
        """The ``calibration`` record of ``camera.json``."""
        return {
            "method": "charuco-pnp" + ("+ransac-table-plane" if self.plane else ""),
            "board": spec.to_dict(),
            "placement": asdict(placement),
            "frames": self.board.n_frames,
            "corners": self.board.n_corners,
            "reprojection_rms_px": round(self.board.rms_px, 4),
            "T_table_camera_board_only": self.board_pose.T_table_camera.tolist(),
            "plane": None
            if self.plane is None
            else {
                "inliers": self.plane.inliers,
                "points": self.plane.total,
                "rms_m": round(self.plane.rms, 5),
                "tilt_correction_deg": round(self.tilt_correction_deg, 4),
                "height_correction_m": round(self.height_correction_m, 5),
            },
        }


def calibrate(
    frames: Sequence[RGBDFrame],
    spec: BoardSpec,
    placement: BoardPlacement = BoardPlacement(),
    *,
    refine_plane: bool = True,
    plane_band: float = 0.03,
    plane_threshold: float = 0.01,
    seed: int = 0,
) -> Calibration:
    """Find ``T_table_camera`` from frames of a fixed camera looking at the board on the table.

    Args:
        frames: RGB-D frames (one or more; their poses are ignored, their intrinsics used).
        spec: the printed board.
        placement: where the board lies in the table frame.
        refine_plane: level the pose to the table plane fitted to the depth.
        plane_band: only depth points within this height of the board's table plane are
            tried for the plane, m (drops the floor, the arms, the cable on posts).
        plane_threshold: RANSAC inlier distance, m.
        seed: RANSAC seed.

    Raises:
        CalibrationError: no frames, mixed intrinsics, the board not found, no table plane.
    """
    if not frames:
        raise CalibrationError("no frames to calibrate from")
    intr = frames[0].intrinsics
    if any(f.intrinsics != intr for f in frames):
        raise CalibrationError("the frames come from cameras with different intrinsics")
    detections = [detect_board(f.rgb, spec, intr) for f in frames]
    bp = board_pose(detections, spec, intr)
    T_board_camera = np.linalg.inv(bp.T_camera_board)
    pnp = CameraPose(placement.T_table_board() @ T_board_camera)
    if not refine_plane:
        return Calibration(pnp, pnp, bp, None, 0.0, 0.0)
    depth = np.stack([np.asarray(f.depth, np.float32) for f in frames])
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels stay NaN
            median = np.nanmedian(depth, axis=0) if len(frames) > 1 else depth[0]
    pts = table_points(median, intr, pnp)
    pts = pts[np.abs(pts[:, 2]) < plane_band]
    plane = ransac_plane(pts, threshold=plane_threshold, seed=seed)
    pose = level_to_plane(pnp, plane, (placement.x, placement.y))
    tilt = math.degrees(math.acos(min(1.0, float(plane.normal[2]))))
    n = plane.normal
    height = -(plane.offset + n[0] * placement.x + n[1] * placement.y) / n[2]
    return Calibration(pose, pnp, bp, plane, tilt, float(height))


def pose_error(estimate: CameraPose, truth: CameraPose) -> tuple[float, float]:
    """(translation error m, rotation error deg) between two camera poses."""
    dt = float(np.linalg.norm(estimate.position - truth.position))
    dR = estimate.rotation.T @ truth.rotation
    angle = math.degrees(math.acos(float(np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0))))
    return dt, angle


def draw_calibration(
    frame: RGBDFrame, cal: Calibration, spec: BoardSpec, placement: BoardPlacement
) -> NDArray[np.uint8]:
    """The frame with the detected corners (green), the board outline reprojected with the
    calibrated pose (blue) and the table axes at the origin (x red, y green, z blue, 10 cm)."""
    import cv2

    from cableroute.core.camera_model import project_to_image

    img = np.ascontiguousarray(frame.rgb.copy())
    det = detect_board(frame.rgb, spec, frame.intrinsics)
    for u, v in det.corners:
        cv2.circle(img, (int(round(u)), int(round(v))), 3, (0, 200, 0), -1, cv2.LINE_AA)
    w, h = spec.size
    outline = np.array(
        [[-w / 2, -h / 2, 0], [w / 2, -h / 2, 0], [w / 2, h / 2, 0], [-w / 2, h / 2, 0]]
    )
    T = placement.T_table_board()
    outline = outline @ T[:3, :3].T + T[:3, 3]
    u, v, _ = project_to_image(outline, frame.intrinsics, cal.pose)
    pts = np.stack([u, v], axis=1).round().astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], True, (40, 90, 255), 2, cv2.LINE_AA)
    axes = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    u, v, _ = project_to_image(axes, frame.intrinsics, cal.pose)
    o = (int(round(u[0])), int(round(v[0])))
    for k, colour in ((1, (230, 30, 30)), (2, (30, 200, 30)), (3, (30, 30, 230))):
        cv2.arrowedLine(img, o, (int(round(u[k])), int(round(v[k]))), colour, 2, cv2.LINE_AA)
    return img
