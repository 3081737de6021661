"""RealSenseCamera against a fake ``pyrealsense2`` (no hardware, no SDK needed)."""

from __future__ import annotations

import builtins
import sys
from enum import Enum
from types import SimpleNamespace

import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose, distort_normalized
from cableroute.core.errors import DeviceError
from cableroute.core.interfaces import Camera
from cableroute.rig.realsense import RealSenseCamera, import_pyrealsense2, opencv_distortion

W, H = 64, 48


class Distortion(Enum):
    none = 0
    modified_brown_conrady = 1
    inverse_brown_conrady = 2
    ftheta = 3
    brown_conrady = 4
    kannala_brandt4 = 5


class Option(Enum):
    enable_auto_exposure = 0
    exposure = 1
    enable_auto_white_balance = 2
    white_balance = 3


class FakeFrame:
    def __init__(self, data, stamp_ms=0.0):
        self.data, self.stamp_ms = data, stamp_ms

    def get_data(self):
        return self.data

    def get_timestamp(self):
        return self.stamp_ms

    def __bool__(self):
        return self.data is not None


class FakeFrameset:
    def __init__(self, color, depth):
        self.color, self.depth = color, depth

    def get_color_frame(self):
        return self.color

    def get_depth_frame(self):
        return self.depth


class FakeColorSensor:
    def __init__(self):
        self.options = {
            Option.enable_auto_exposure: 1,
            Option.exposure: 156.0,
            Option.enable_auto_white_balance: 1,
            Option.white_balance: 4600.0,
        }
        self.set_calls = []

    def supports(self, option):
        return option in self.options

    def get_option(self, option):
        return self.options[option]

    def set_option(self, option, value):
        self.set_calls.append((option, value))
        self.options[option] = value


class FakeDevice:
    def __init__(self, serial, fake):
        self.serial, self.fake = serial, fake
        self.color_sensor = FakeColorSensor()

    def get_info(self, what):
        return {"serial_number": self.serial, "name": "Intel RealSense D435"}[what]

    def first_depth_sensor(self):
        return SimpleNamespace(get_depth_scale=lambda: self.fake.depth_scale)

    def first_color_sensor(self):
        return self.color_sensor


class FakeRS:
    """Just enough of pyrealsense2's surface for RealSenseCamera."""

    def __init__(
        self,
        serials=("123",),
        model="brown_conrady",
        coeffs=(0.0,) * 5,
        depth_scale=0.001,
        fail_start=False,
    ):
        self.serials, self.depth_scale, self.fail_start = serials, depth_scale, fail_start
        self.stream = SimpleNamespace(color="color", depth="depth")
        self.format = SimpleNamespace(z16="z16", rgb8="rgb8")
        self.camera_info = SimpleNamespace(serial_number="serial_number", name="name")
        self.option = Option
        self.devices = [FakeDevice(s, self) for s in serials]
        self.intr = SimpleNamespace(
            fx=60.0,
            fy=61.0,
            ppx=31.0,
            ppy=24.0,
            width=W,
            height=H,
            model=Distortion[model],
            coeffs=list(coeffs),
        )
        self.waits = 0
        self.enabled = []
        self.stopped = False
        self.raw = np.full((H, W), 1000, np.uint16)
        self.raw[5, 7] = 0
        self.rgb = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
        rs = self

        class Config:
            def enable_device(self, serial):
                rs.enabled.append(("device", serial))

            def enable_stream(self, stream, w, h, fmt, fps):
                rs.enabled.append((stream, w, h, fmt, fps))

        class Pipeline:
            def start(self, config):
                if rs.fail_start:
                    raise RuntimeError("Couldn't resolve requests")
                dev = next(d for d in rs.devices if ("device", d.serial) in rs.enabled)
                rs.started = dev
                profile = SimpleNamespace(
                    as_video_stream_profile=lambda: SimpleNamespace(get_intrinsics=lambda: rs.intr)
                )
                return SimpleNamespace(get_device=lambda: dev, get_stream=lambda s: profile)

            def wait_for_frames(self, timeout_ms=5000):
                rs.waits += 1
                return FakeFrameset(FakeFrame(rs.rgb, 1000.0 * rs.waits), FakeFrame(rs.raw))

            def stop(self):
                rs.stopped = True

        class Align:
            def __init__(self, to):
                assert to == "color"  # depth is aligned to the colour stream

            def process(self, frames):
                return frames

        self.config, self.pipeline, self.align = Config, Pipeline, Align
        self.context = lambda: SimpleNamespace(query_devices=lambda: list(self.devices))


def test_frames_follow_the_rgbdframe_conventions():
    rs = FakeRS(depth_scale=0.00025)
    pose = CameraPose.look_at((0, 0, 1), (0, 0, 0))
    cam = RealSenseCamera(rs=rs, width=W, height=H, fps=15, pose=pose, warmup_frames=5)
    assert isinstance(cam, Camera) and cam.calibrated
    assert ("depth", W, H, "z16", 15) in rs.enabled and ("color", W, H, "rgb8", 15) in rs.enabled
    assert rs.waits == 5  # the warm-up frames were dropped
    f = cam.capture()
    assert f.rgb.dtype == np.uint8 and f.rgb.shape == (H, W, 3)
    np.testing.assert_array_equal(f.rgb, rs.rgb)
    assert f.depth.dtype == np.float32 and np.isnan(f.depth[5, 7])
    np.testing.assert_allclose(f.depth[0, 0], 0.25)  # 1000 counts * 0.25 mm
    assert f.intrinsics == CameraIntrinsics(60.0, 61.0, 31.0, 24.0, W, H)
    assert f.timestamp == pytest.approx(6.0) and f.pose is pose
    cam.close()
    assert rs.stopped


def test_exposure_and_white_balance_locked_at_settled_values():
    rs = FakeRS()
    cam = RealSenseCamera(rs=rs, width=W, height=H, warmup_frames=1)
    sensor = rs.devices[0].color_sensor
    assert sensor.options[Option.enable_auto_exposure] == 0
    assert sensor.options[Option.enable_auto_white_balance] == 0
    assert (Option.exposure, 156.0) in sensor.set_calls and cam.exposure == 156.0
    assert not cam.calibrated  # no pose given: identity pose
    np.testing.assert_array_equal(cam.capture().pose.T_table_camera, np.eye(4))


def test_no_device_connected():
    with pytest.raises(DeviceError, match="no RealSense device connected"):
        RealSenseCamera(rs=FakeRS(serials=()))


def test_serial_selects_the_device_and_unknown_serial_lists_the_found_ones():
    rs = FakeRS(serials=("111", "222"))
    RealSenseCamera(rs=rs, serial="222", width=W, height=H, warmup_frames=0)
    assert rs.started.serial == "222"
    with pytest.raises(DeviceError, match="no RealSense with serial 9 connected; found 111, 222"):
        RealSenseCamera(rs=FakeRS(serials=("111", "222")), serial="9")


def test_unsupported_mode():
    with pytest.raises(DeviceError, match="cannot stream 64x48 at 30 fps"):
        RealSenseCamera(rs=FakeRS(fail_start=True), width=W, height=H)


def test_fisheye_model_is_refused_and_the_stream_stopped():
    rs = FakeRS(model="kannala_brandt4", coeffs=(0.1, 0, 0, 0, 0))
    with pytest.raises(DeviceError, match="'kannala_brandt4' is not supported"):
        RealSenseCamera(rs=rs)
    assert rs.stopped


def test_brown_conrady_coefficients_are_opencv_ones():
    c = (-0.05, 0.06, 0.001, -0.0005, -0.02)
    cam = RealSenseCamera(rs=FakeRS(model="brown_conrady", coeffs=c), width=W, height=H)
    assert cam.intrinsics.distortion == pytest.approx(c) and cam.distortion_fit_px == 0.0


def test_inverse_brown_conrady_is_fitted_to_the_sdk_projection():
    c = np.array([-0.055, 0.065, 0.0008, -0.0006, -0.021])  # a wide colour lens
    pin = CameraIntrinsics(615.0, 615.0, 320.0, 240.0, 640, 480)
    dist, residual = opencv_distortion("inverse_brown_conrady", c, pin)
    assert residual < 0.05
    # the SDK's forward model, written out independently of the fit
    u, v = np.meshgrid(np.linspace(0, 639, 9), np.linspace(0, 479, 7))
    x, y = ((u - 320.0) / 615.0).ravel(), ((v - 240.0) / 615.0).ravel()
    r2 = x * x + y * y
    f = 1 + c[0] * r2 + c[1] * r2**2 + c[4] * r2**3
    xs, ys = x * f, y * f
    xd = xs + 2 * c[2] * xs * ys + c[3] * (r2 + 2 * xs * xs)
    yd = ys + 2 * c[3] * xs * ys + c[2] * (r2 + 2 * ys * ys)
    xo, yo = distort_normalized(x, y, dist)
    assert np.max(np.hypot(xo - xd, yo - yd)) * 615.0 < 0.05
    assert np.max(np.abs(xd - x)) * 615.0 > 3.0  # the lens does distort by pixels


def test_pyrealsense2_not_installed(monkeypatch):
    real_import = builtins.__import__

    def no_rs(name, *args, **kwargs):
        if name == "pyrealsense2":
            raise ImportError("No module named 'pyrealsense2'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "pyrealsense2", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_rs)
    with pytest.raises(DeviceError, match=r"pip install 'cableroute\[realsense\]'") as e:
        import_pyrealsense2()
    assert "\n" not in str(e.value)
    with pytest.raises(DeviceError, match="pyrealsense2 is not available"):
        RealSenseCamera()


@pytest.mark.parametrize("coeffs", ["abcde", [float("nan")] * 5], ids=["text", "nan"])
def test_unusable_distortion_coefficients_are_a_device_error(coeffs):
    """Text coefficients were numpy's ValueError; NaN ones became the camera's distortion."""
    intr = CameraIntrinsics.from_fovy(64, 48, 40.0)
    with pytest.raises(DeviceError, match="distortion coefficients"):
        opencv_distortion("brown_conrady", coeffs, intr)
