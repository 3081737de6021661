"""Pinhole camera model with lens distortion, and the camera's pose in the table frame (numpy).

Conventions:
    * Pixels: ``u`` is the column, ``v`` the row, row 0 at the top of the image; the centre of
      pixel ``(v, u)`` has image coordinates ``(u, v)`` (OpenCV convention).
    * Camera frame (OpenCV optical convention): x to the right of the image, y down the image,
      z forward along the optical axis. A depth image holds the z coordinate of each pixel's point
      in this frame (z-depth, as the RealSense SDK and MuJoCo's depth renderer give it), in metres.
    * ``T_table_camera`` maps camera-frame points to the table frame:
      ``p_table = R @ p_camera + t``.
    * Distortion: OpenCV's ``(k1, k2, p1, p2, k3)`` model maps undistorted normalised
      coordinates to the raw image's; images are kept raw (not undistorted) and every pixel
      <-> ray conversion goes through the model (:func:`project_to_image` forwards,
      :func:`cableroute.perception.pointcloud.pixel_rays` backwards).

MuJoCo and OpenGL cameras look along their -z axis with y up; :meth:`CameraPose.from_opengl`
converts such a pose (a flip of the camera's y and z axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import float_array

NO_DISTORTION: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)


def _is_real(value: object) -> bool:
    """A real number (Python or numpy), not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _is_whole(value: object) -> bool:
    """A real number with an integral, finite value (``640``, ``np.int64(640)``, ``640.0``)."""
    if not _is_real(value):
        return False
    if isinstance(value, int | np.integer):
        return True
    return math.isfinite(value) and float(value).is_integer()  # type: ignore[arg-type]


def _vector3(value: ArrayLike, what: str) -> NDArray[np.float64]:
    """``value`` as a (3,) float64 vector, or a PerceptionError naming ``what``."""
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise PerceptionError(f"{what} must be 3 numbers (x, y, z), got {value!r:.60}") from None
    if v.size != 3:
        raise PerceptionError(f"{what} must be 3 numbers (x, y, z), got shape {v.shape}")
    return v.reshape(3)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics with optional lens distortion.

    Attributes:
        fx, fy: focal lengths, px.
        cx, cy: principal point, px (image coordinates of the optical axis).
        width, height: image size, px.
        distortion: OpenCV's ``(k1, k2, p1, p2, k3)`` radial-tangential coefficients (the
            Brown-Conrady model, as ``cv2.calibrateCamera`` and the RealSense SDK give them);
            all zeros (the default, and the simulator's camera) for a rectified image.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, float, float, float, float] = NO_DISTORTION

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value):
                raise PerceptionError(
                    f"{name} must be a finite number of pixels, got {value!r:.40}"
                )
        if not (self.fx > 0 and self.fy > 0):
            raise PerceptionError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not _is_whole(value):
                raise PerceptionError(
                    f"image {name} must be a whole number of pixels, got {value!r:.40}"
                )
            object.__setattr__(self, name, int(value))
        if self.width <= 0 or self.height <= 0:
            raise PerceptionError(f"image size must be positive, got {self.width}x{self.height}")
        try:
            dist = tuple(float(c) for c in np.asarray(self.distortion, np.float64).reshape(-1))
        except (TypeError, ValueError):
            dist = ()
        if len(dist) != 5 or not all(math.isfinite(c) for c in dist):
            raise PerceptionError(
                f"distortion must be 5 finite numbers (k1, k2, p1, p2, k3), got {self.distortion}"
            )
        object.__setattr__(self, "distortion", dist)

    @property
    def has_distortion(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return any(c != 0.0 for c in self.distortion)

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """Square-pixel pinhole with vertical field of view ``fovy_deg`` spanning the image height.

        The principal point is the image centre, ``((width - 1) / 2, (height - 1) / 2)`` in
        pixel-centre coordinates (this is how MuJoCo renders a camera with ``fovy``).
        """
        if not _is_real(fovy_deg) or not 0.0 < fovy_deg < 180.0:
            raise PerceptionError(f"fovy must be in (0, 180) degrees, got {fovy_deg!r:.40}")
        for name, value in (("width", width), ("height", height)):
            if not _is_whole(value):
                raise PerceptionError(
                    f"image {name} must be a whole number of pixels, got {value!r:.40}"
                )
        f = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    def matrix(self) -> NDArray[np.float64]:
        """(3, 3) camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def dist_coeffs(self) -> NDArray[np.float64]:
        """(5,) distortion coefficients ``(k1, k2, p1, p2, k3)`` as OpenCV takes them."""
        return np.array(self.distortion, dtype=np.float64)


def distort_normalized(
    x: NDArray[np.floating], y: NDArray[np.floating], distortion: tuple[float, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Apply OpenCV's radial-tangential model to normalised image coordinates.

    Args:
        x, y: (M,) undistorted normalised coordinates (``X / Z``, ``Y / Z`` in the camera frame).
        distortion: ``(k1, k2, p1, p2, k3)``.

    Returns:
        (M,) distorted normalised coordinates ``(x_d, y_d)`` (multiply by f, add c for pixels).
    """
    k1, k2, p1, p2, k3 = distortion
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def _normalize(v: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise PerceptionError(f"{what} has zero length")
    return v / n


@dataclass(frozen=True, eq=False)
class CameraPose:
    """Pose of the camera (OpenCV optical frame) in the table frame.

    Attributes:
        T_table_camera: (4, 4) homogeneous transform, camera frame -> table frame, m. Stored as a
            read-only float64 copy.
    """

    T_table_camera: NDArray[np.float64] = field(repr=True)

    def __post_init__(self) -> None:
        try:
            T = np.array(self.T_table_camera, dtype=np.float64)
        except (TypeError, ValueError):
            raise PerceptionError(
                f"T_table_camera must be a finite (4, 4) array, got {self.T_table_camera!r:.60}"
            ) from None
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PerceptionError(f"T_table_camera must be a finite (4, 4) array, got {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise PerceptionError("T_table_camera's rotation block is not a proper rotation")
        if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
            raise PerceptionError("T_table_camera's last row must be [0, 0, 0, 1]")
        T.setflags(write=False)
        object.__setattr__(self, "T_table_camera", T)

    @property
    def rotation(self) -> NDArray[np.float64]:
        """(3, 3) rotation camera -> table."""
        return self.T_table_camera[:3, :3]

    @property
    def position(self) -> NDArray[np.float64]:
        """(3,) camera centre in the table frame, m."""
        return self.T_table_camera[:3, 3]

    @classmethod
    def look_at(
        cls,
        position: ArrayLike,
        target: ArrayLike,
        up: ArrayLike = (0.0, 1.0, 0.0),
    ) -> CameraPose:
        """Camera at ``position`` whose optical axis passes through ``target``.

        Args:
            position: (3,) camera centre, table frame, m.
            target: (3,) point on the optical axis, table frame, m.
            up: (3,) table-frame direction that appears "up" in the image (the default, +y, gives
                the table frame's top-down view: table x to the right, table y up the image).

        Raises:
            PerceptionError: if position == target or the view direction is parallel to ``up``.
        """
        p = _vector3(position, "position")
        z = _normalize(_vector3(target, "target") - p, "target - position")
        u = _normalize(_vector3(up, "up"), "up")
        x = np.cross(z, u)
        if np.linalg.norm(x) < 1e-9:
            raise PerceptionError("look_at: view direction is parallel to 'up'; pass another 'up'")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, p
        return cls(T)

    @classmethod
    def from_opengl(cls, T_table_glcamera: ArrayLike) -> CameraPose:
        """Pose from an OpenGL/MuJoCo camera frame (looks along -z, y up the image)."""
        T = float_array(T_table_glcamera, "T_table_glcamera", PerceptionError).copy()
        if T.shape != (4, 4):
            raise PerceptionError(f"T_table_glcamera must be (4, 4), got {T.shape}")
        return cls(T @ np.diag([1.0, -1.0, -1.0, 1.0]))

    def camera_to_table(self, points: NDArray[np.floating]) -> NDArray[np.float64]:
        """Transform (M, 3) camera-frame points to the table frame."""
        pts = _points3(points).reshape(-1, 3)
        return pts @ self.rotation.T + self.position

    def table_to_camera(self, points: NDArray[np.floating]) -> NDArray[np.float64]:
        """Transform (M, 3) table-frame points to the camera frame."""
        pts = _points3(points).reshape(-1, 3)
        return (pts - self.position) @ self.rotation


def _points3(points: ArrayLike) -> NDArray[np.float64]:
    """``points`` as float64 whose last axis holds x, y, z (a PerceptionError otherwise: an
    (M, 2) array must not be silently re-read as M * 2 / 3 points)."""
    pts = float_array(points, "points", PerceptionError)
    if pts.size == 0:
        return pts.reshape(0, 3)
    if pts.ndim == 0 or pts.shape[-1] != 3:
        raise PerceptionError(f"points must be an (M, 3) array, got shape {pts.shape}")
    return pts


def project_to_image(
    points: NDArray[np.floating], intrinsics: CameraIntrinsics, pose: CameraPose
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Project table-frame points into the image.

    Args:
        points: (M, 3) table frame, m.
        intrinsics: camera intrinsics.
        pose: camera pose.

    Returns:
        ``(u, v, z)``: (M,) column and row image coordinates, px, and z-depth, m (points behind
        the camera have ``z <= 0`` and meaningless ``u, v``). With distortion coefficients the
        coordinates are those of the raw (distorted) image, as ``cv2.projectPoints`` gives them.
    """
    pc = pose.table_to_camera(points)
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = pc[:, 0] / z, pc[:, 1] / z
        if intrinsics.has_distortion:
            x, y = distort_normalized(x, y, intrinsics.distortion)
        u = intrinsics.fx * x + intrinsics.cx
        v = intrinsics.fy * y + intrinsics.cy
    return u, v, z
