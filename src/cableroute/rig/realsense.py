"""Intel RealSense RGB-D camera through ``pyrealsense2`` (``pip install 'cableroute[realsense]'``).

``RealSenseCamera`` streams colour (rgb8) and depth (z16), aligns depth to the colour image
(``rs.align``), applies the device's depth scale and turns holes (raw 0) into NaN, so its frames
follow :class:`cableroute.core.interfaces.RGBDFrame`. Intrinsics and distortion come from the colour
stream; the pose in the table frame comes from ``cableroute calibrate`` (without one the frames
carry the identity pose and ``calibrated`` is False). After a warm-up (auto-exposure settles)
the exposure and white balance are locked, so the colour segmenter sees a steady image.

The SDK is imported when the camera is opened, never at module import; tests pass a fake
module as ``rs``.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import NO_DISTORTION, CameraIntrinsics, CameraPose
from cableroute.core.errors import DeviceError
from cableroute.core.interfaces import RGBDFrame
from cableroute.rig.depth import raw_to_metres

INSTALL_HINT = "pip install 'cableroute[realsense]'"
MAX_FIT_RESIDUAL_PX = 0.25
"""Largest allowed error of the OpenCV model fitted to a RealSense distortion model, px."""


def import_pyrealsense2() -> ModuleType:
    """Import the RealSense SDK, or raise a one-line ``DeviceError`` saying how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise DeviceError(
            f"pyrealsense2 is not available ({exc}); install it with {INSTALL_HINT} "
            "(Linux x86_64 wheels; it needs libusb-1.0)"
        ) from exc
    return rs


def _rs_forward(x: NDArray, y: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """The SDK's forward model for (modified / inverse) Brown-Conrady (``rsutil.h``): radial
    scale first, then the tangential terms on the scaled coordinates with the unscaled r^2."""
    r2 = x * x + y * y
    f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2
    x, y = x * f, y * f
    return (
        x + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x),
        y + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y),
    )


def opencv_distortion(
    model: str, coeffs, intrinsics: CameraIntrinsics
) -> tuple[tuple[float, ...], float]:
    """OpenCV ``(k1, k2, p1, p2, k3)`` for a RealSense stream's distortion model.

    ``brown_conrady`` is OpenCV's model (coefficients copied); ``none`` or all-zero coefficients
    give no distortion; ``modified_brown_conrady`` and ``inverse_brown_conrady`` (which the SDK
    projects with the same forward model) differ slightly in the tangential terms, so OpenCV's
    coefficients are fitted to the SDK's projection over the image by linear least squares.

    Args:
        model: the SDK's model name (``rs.distortion`` member name).
        coeffs: the SDK's five coefficients.
        intrinsics: the stream's pinhole part (for the image extent of the fit).

    Returns:
        ``(coefficients, max_residual_px)`` of the fit (0 when copied).

    Raises:
        DeviceError: a fisheye model (``ftheta``, ``kannala_brandt4``) or a fit worse than
            :data:`MAX_FIT_RESIDUAL_PX`.
    """
    try:
        c = np.asarray(coeffs, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise DeviceError(
            f"expected 5 distortion coefficients from the device, got {coeffs!r:.60}"
        ) from None
    if c.size != 5:
        raise DeviceError(f"expected 5 distortion coefficients from the device, got {c.size}")
    if not np.all(np.isfinite(c)):
        raise DeviceError(f"the device reports non-finite distortion coefficients {c.tolist()}")
    if model == "none" or not np.any(c):
        return NO_DISTORTION, 0.0
    if model == "brown_conrady":
        return tuple(float(v) for v in c), 0.0
    if model not in ("modified_brown_conrady", "inverse_brown_conrady"):
        raise DeviceError(
            f"the colour stream's distortion model {model!r} is not supported (pinhole + "
            "Brown-Conrady only; fisheye lenses are not)"
        )
    i = intrinsics
    u, v = np.meshgrid(np.linspace(0, i.width - 1, 33), np.linspace(0, i.height - 1, 25))
    x = ((u - i.cx) / i.fx).ravel()
    y = ((v - i.cy) / i.fy).ravel()
    xd, yd = _rs_forward(x, y, c)
    r2 = x * x + y * y
    # xd - x = x (k1 r2 + k2 r4 + k3 r6) + 2 p1 x y + p2 (r2 + 2 x^2), likewise y: linear in k, p
    a_x = np.stack([x * r2, x * r2**2, 2 * x * y, r2 + 2 * x * x, x * r2**3], axis=1)
    a_y = np.stack([y * r2, y * r2**2, r2 + 2 * y * y, 2 * x * y, y * r2**3], axis=1)
    sol, *_ = np.linalg.lstsq(np.vstack([a_x, a_y]), np.concatenate([xd - x, yd - y]), rcond=None)
    k1, k2, p1, p2, k3 = (float(s) for s in sol)
    fit = CameraIntrinsics(i.fx, i.fy, i.cx, i.cy, i.width, i.height, (k1, k2, p1, p2, k3))
    from cableroute.core.camera_model import distort_normalized

    fx_, fy_ = distort_normalized(x, y, fit.distortion)
    residual = float(np.max(np.hypot((fx_ - xd) * i.fx, (fy_ - yd) * i.fy)))
    if residual > MAX_FIT_RESIDUAL_PX:
        raise DeviceError(
            f"OpenCV's distortion model fits the device's {model} model only to {residual:.2f} px"
        )
    return fit.distortion, residual


class RealSenseCamera:
    """A live Intel RealSense (D400 series and similar); implements ``Camera``.

    Args:
        serial: device serial number (None: the first device found).
        width, height, fps: stream mode of both colour and depth.
        pose: camera pose in the table frame (from ``camera.json``); None: identity pose and
            ``calibrated = False``.
        warmup_frames: frames dropped at start while auto-exposure settles.
        lock_exposure: after the warm-up, switch auto-exposure and auto white balance off at
            their settled values.
        timeout_ms: how long :meth:`capture` waits for a frame set.
        rs: the ``pyrealsense2`` module (tests pass a fake; None: import the SDK).

    Raises:
        DeviceError: the SDK is not installed, no device (or not the one asked for) is
            connected, or it does not stream the asked mode.
    """

    def __init__(
        self,
        *,
        serial: str | None = None,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        pose: CameraPose | None = None,
        warmup_frames: int = 30,
        lock_exposure: bool = True,
        timeout_ms: int = 5000,
        rs: Any = None,
    ):
        self.rs = rs if rs is not None else import_pyrealsense2()
        self.pose = pose if pose is not None else CameraPose(np.eye(4))
        self.calibrated = pose is not None
        self.timeout_ms = int(timeout_ms)
        self.serial = self._find_device(serial)
        rs_ = self.rs
        config = rs_.config()
        config.enable_device(self.serial)
        config.enable_stream(rs_.stream.depth, width, height, rs_.format.z16, fps)
        config.enable_stream(rs_.stream.color, width, height, rs_.format.rgb8, fps)
        self.pipeline = rs_.pipeline()
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:  # the SDK raises RuntimeError for unsupported modes
            raise DeviceError(
                f"RealSense {self.serial} cannot stream {width}x{height} at {fps} fps: {exc}"
            ) from exc
        self._running = True
        try:
            device = profile.get_device()
            self.name = str(device.get_info(rs_.camera_info.name))
            self.depth_scale = float(device.first_depth_sensor().get_depth_scale())
            self.align = rs_.align(rs_.stream.color)
            ci = profile.get_stream(rs_.stream.color).as_video_stream_profile().get_intrinsics()
            pinhole = CameraIntrinsics(
                float(ci.fx),
                float(ci.fy),
                float(ci.ppx),
                float(ci.ppy),
                int(ci.width),
                int(ci.height),
            )
            model = getattr(ci.model, "name", str(ci.model).rsplit(".", 1)[-1])
            dist, self.distortion_fit_px = opencv_distortion(model, ci.coeffs, pinhole)
            self.intrinsics = CameraIntrinsics(
                pinhole.fx, pinhole.fy, pinhole.cx, pinhole.cy, pinhole.width, pinhole.height, dist
            )
            for _ in range(max(0, int(warmup_frames))):
                self.pipeline.wait_for_frames(self.timeout_ms)
            self.exposure: float | None = None
            if lock_exposure:
                self.exposure = self._lock_exposure(device)
        except RuntimeError as exc:  # e.g. no frames within the timeout during the warm-up
            self.close()
            raise DeviceError(f"RealSense {self.serial} failed while starting: {exc}") from exc
        except BaseException:
            self.close()  # do not leave the device streaming
            raise

    def _find_device(self, serial: str | None) -> str:
        rs_ = self.rs
        devices = list(rs_.context().query_devices())
        serials = [str(d.get_info(rs_.camera_info.serial_number)) for d in devices]
        if not serials:
            raise DeviceError(
                "no RealSense device connected (check the USB 3 cable and udev rules)"
            )
        if serial is None:
            return serials[0]
        if str(serial) not in serials:
            raise DeviceError(
                f"no RealSense with serial {serial} connected; found {', '.join(serials)}"
            )
        return str(serial)

    def _lock_exposure(self, device) -> float | None:
        """Freeze the settled auto-exposure and white balance; returns the exposure (us)."""
        rs_ = self.rs
        sensor = device.first_color_sensor()
        exposure = None
        for auto, value in (
            (rs_.option.enable_auto_exposure, rs_.option.exposure),
            (rs_.option.enable_auto_white_balance, rs_.option.white_balance),
        ):
            if not (sensor.supports(auto) and sensor.supports(value)):
                continue
            settled = float(sensor.get_option(value))
            sensor.set_option(auto, 0)
            sensor.set_option(value, settled)
            if value == rs_.option.exposure:
                exposure = settled
        return exposure

    def capture(self) -> RGBDFrame:
        """The next aligned frame set as an ``RGBDFrame`` (depth in metres, NaN = no reading).

        Raises:
            DeviceError: no frame set within ``timeout_ms`` or an incomplete one.
        """
        try:
            frames = self.pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError as exc:
            raise DeviceError(f"RealSense {self.serial} stopped streaming: {exc}") from exc
        aligned = self.align.process(frames)
        color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
        if not color or not depth:
            raise DeviceError(f"RealSense {self.serial} gave an incomplete frame set")
        rgb = np.array(np.asanyarray(color.get_data()), dtype=np.uint8, copy=True)
        raw = np.asanyarray(depth.get_data())
        shape = (self.intrinsics.height, self.intrinsics.width)
        if rgb.shape != (*shape, 3) or raw.shape != shape:
            raise DeviceError(
                f"RealSense {self.serial} gave {rgb.shape} colour / {raw.shape} depth, "
                f"expected {shape}"
            )
        return RGBDFrame(
            rgb=rgb,
            depth=raw_to_metres(raw, self.depth_scale),
            intrinsics=self.intrinsics,
            pose=self.pose,
            timestamp=float(color.get_timestamp()) / 1000.0,
        )

    @property
    def source(self) -> str:
        """One line naming the device (for ``camera.json``)."""
        return f"{self.name} serial {self.serial} (depth scale {self.depth_scale:g} m)"

    def close(self) -> None:
        """Stop streaming."""
        if getattr(self, "_running", False):
            self.pipeline.stop()
            self._running = False

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
