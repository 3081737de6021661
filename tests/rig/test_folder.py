from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import EndOfRecording, RecordingError
from cableroute.core.interfaces import Camera, RGBDFrame
from cableroute.rig.camera_file import CameraFile, save_camera_file
from cableroute.rig.folder import FolderCamera, RecordingWriter, record

INTR = CameraIntrinsics(100.0, 100.0, 31.5, 23.5, 64, 48, (-0.1, 0.01, 0.0, 0.0, 0.0))
POSE = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


class ToyCamera:
    """Seeded random RGB-D frames with holes; counts its captures."""

    def __init__(self, seed=0, intrinsics=INTR, pose=POSE):
        self.rng = np.random.default_rng(seed)
        self.intrinsics, self.pose, self.t = intrinsics, pose, 0.0

    def capture(self) -> RGBDFrame:
        h, w = self.intrinsics.height, self.intrinsics.width
        depth = self.rng.uniform(0.5, 1.5, (h, w)).astype(np.float32)
        depth[self.rng.random((h, w)) < 0.05] = np.nan
        rgb = self.rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        self.t += 0.1
        return RGBDFrame(rgb, depth, self.intrinsics, self.pose, self.t)


def test_npy_replay_is_exact(tmp_path):
    live = ToyCamera(seed=1)
    frames = [live.capture() for _ in range(3)]
    writer = RecordingWriter(tmp_path / "rec", depth_format="npy")
    for f in frames:
        writer.write(f)
    cam = FolderCamera(tmp_path / "rec")
    assert isinstance(cam, Camera) and len(cam) == 3 and cam.calibrated
    for f in frames:
        g = cam.capture()
        np.testing.assert_array_equal(g.rgb, f.rgb)
        np.testing.assert_array_equal(g.depth, f.depth)  # NaN == NaN here
        assert g.intrinsics == INTR and g.timestamp == pytest.approx(f.timestamp)
        np.testing.assert_array_equal(g.pose.T_table_camera, POSE.T_table_camera)
    with pytest.raises(EndOfRecording):
        cam.capture()


def test_png_depth_is_millimetres_with_zero_holes(tmp_path):
    f = ToyCamera(seed=2).capture()
    record(_Once(f), tmp_path / "rec", 1, progress=False)
    raw = cv2.imread(str(tmp_path / "rec" / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16
    assert np.all((raw == 0) == np.isnan(f.depth))
    back = FolderCamera(tmp_path / "rec").capture().depth
    ok = np.isfinite(f.depth)
    assert np.all(np.isnan(back[~ok]))
    assert np.max(np.abs(back[ok] - f.depth[ok])) <= 0.0005 + 1e-6


class _Once:
    def __init__(self, frame):
        self.frame = frame

    def capture(self):
        return self.frame


def test_record_from_any_camera_with_between_hook_and_jpg(tmp_path):
    calls = []
    w = record(
        ToyCamera(),
        tmp_path / "rec",
        4,
        between=lambda: calls.append(1),
        rgb_format="jpg",
        progress=False,
    )
    assert w.count == 4 and len(calls) == 3
    assert sorted(p.name for p in (tmp_path / "rec" / "rgb").iterdir())[-1] == "000003.jpg"
    lines = (tmp_path / "rec" / "frames.jsonl").read_text().splitlines()
    assert [json.loads(s)["index"] for s in lines] == [0, 1, 2, 3]
    assert len(list(FolderCamera(tmp_path / "rec"))) == 4


def test_uncalibrated_camera_records_a_null_pose(tmp_path):
    cam = ToyCamera()
    cam.calibrated = False
    record(cam, tmp_path / "rec", 1, progress=False)
    replay = FolderCamera(tmp_path / "rec")
    assert not replay.calibrated
    np.testing.assert_array_equal(replay.capture().pose.T_table_camera, np.eye(4))
    # a calibrated camera.json passed in gives the frames their pose
    save_camera_file(CameraFile(INTR, POSE), tmp_path / "cal.json")
    replay = FolderCamera(tmp_path / "rec", camera_file=tmp_path / "cal.json")
    assert replay.calibrated
    np.testing.assert_array_equal(replay.capture().pose.T_table_camera, POSE.T_table_camera)


def test_loop_and_rewind(tmp_path):
    record(ToyCamera(), tmp_path / "rec", 2, progress=False)
    cam = FolderCamera(tmp_path / "rec", loop=True)
    stamps = [cam.capture().timestamp for _ in range(5)]
    assert stamps[0] == stamps[2] == stamps[4] and stamps[1] == stamps[3]
    cam.rewind()
    assert cam.capture().timestamp == stamps[0]


def _recording(tmp_path, n=3):
    record(ToyCamera(), tmp_path / "rec", n, progress=False)
    return tmp_path / "rec"


def _one_line(exc_info):
    msg = str(exc_info.value)
    assert "\n" not in msg
    return msg


def test_missing_camera_json(tmp_path):
    rec = _recording(tmp_path)
    (rec / "camera.json").unlink()
    with pytest.raises(RecordingError, match="missing camera.json") as e:
        FolderCamera(rec)
    _one_line(e)


def test_not_a_folder(tmp_path):
    with pytest.raises(RecordingError, match="not a recording folder"):
        FolderCamera(tmp_path / "nothing")


def test_wrong_image_size(tmp_path):
    rec = _recording(tmp_path)
    cv2.imwrite(str(rec / "rgb" / "000001.png"), np.zeros((40, 64, 3), np.uint8))
    cam = FolderCamera(rec)
    cam.capture()
    with pytest.raises(
        RecordingError, match=r"000001.png: image is 64x40 px but camera.json says 64x48"
    ) as e:
        cam.capture()
    _one_line(e)


def test_eight_bit_depth_png_is_refused(tmp_path):
    rec = _recording(tmp_path)
    cv2.imwrite(str(rec / "depth" / "000000.png"), np.zeros((48, 64), np.uint8))
    with pytest.raises(RecordingError, match="uint16 millimetres"):
        FolderCamera(rec).capture()


def test_non_monotone_frame_numbers(tmp_path):
    rec = _recording(tmp_path)
    rows = [json.loads(s) for s in (rec / "frames.jsonl").read_text().splitlines()]
    rows[1], rows[2] = rows[2], rows[1]
    (rec / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(
        RecordingError, match=r"frame numbers are not increasing \(1 after 2\)"
    ) as e:
        FolderCamera(rec)
    _one_line(e)


def test_backwards_timestamps(tmp_path):
    rec = _recording(tmp_path)
    rows = [json.loads(s) for s in (rec / "frames.jsonl").read_text().splitlines()]
    rows[2]["timestamp"] = 0.0
    (rec / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(RecordingError, match="timestamps go backwards"):
        FolderCamera(rec)


def test_colour_without_depth_and_duplicates_and_stray_files(tmp_path):
    rec = _recording(tmp_path)
    (rec / "depth" / "000002.png").unlink()
    with pytest.raises(RecordingError, match="frame 000002 has no depth/ image"):
        FolderCamera(rec)
    rec = _recording(tmp_path / "b")
    (rec / "rgb" / "000001.jpg").write_bytes((rec / "rgb" / "000001.png").read_bytes())
    with pytest.raises(RecordingError, match="frame 1 appears twice"):
        FolderCamera(rec)
    rec = _recording(tmp_path / "c")
    (rec / "rgb" / "frame1.png").write_bytes(b"")
    with pytest.raises(RecordingError, match="unexpected file"):
        FolderCamera(rec)


def test_recording_without_frames_index_uses_file_numbers(tmp_path):
    rec = _recording(tmp_path)
    (rec / "frames.jsonl").unlink()
    (rec / "rgb" / "000001.png").rename(rec / "rgb" / "000007.png")
    (rec / "depth" / "000001.png").rename(rec / "depth" / "000007.png")
    cam = FolderCamera(rec)
    assert [f.index for f in cam.frames] == [0, 2, 7]


def test_writer_refuses_to_overwrite_and_checks_frames(tmp_path):
    rec = _recording(tmp_path)
    with pytest.raises(RecordingError, match="already exists"):
        RecordingWriter(rec)
    w = RecordingWriter(rec, overwrite=True)
    assert not (rec / "rgb" / "000000.png").exists()
    f = ToyCamera().capture()
    w.write(f)
    other = CameraIntrinsics(90.0, 90.0, 31.5, 23.5, 64, 48)
    with pytest.raises(RecordingError, match="intrinsics or pose changed"):
        w.write(RGBDFrame(f.rgb, f.depth, other, f.pose, 1.0))
    with pytest.raises(RecordingError, match="timestamp"):
        w.write(RGBDFrame(f.rgb, f.depth, f.intrinsics, f.pose, -1.0))
    with pytest.raises(RecordingError, match="rgb must be"):
        w.write(RGBDFrame(f.rgb[:10], f.depth, f.intrinsics, f.pose, 1.0))
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    with pytest.raises(RecordingError, match="not part of a recording"):
        RecordingWriter(tmp_path / "mine", overwrite=True)


def test_camera_file_of_another_size_is_refused(tmp_path):
    rec = _recording(tmp_path)
    save_camera_file(
        CameraFile(CameraIntrinsics(1.0, 1.0, 0, 0, 640, 480), POSE), tmp_path / "c.json"
    )
    with pytest.raises(RecordingError, match="640x480 px images"):
        FolderCamera(rec, camera_file=tmp_path / "c.json")


@pytest.mark.parametrize("k", [3, -4, 1.0, "0"], ids=["past-end", "before-start", "float", "text"])
def test_frame_outside_the_recording_is_named(tmp_path, k):
    """An IndexError (or a TypeError from list indexing) before."""
    cam = FolderCamera(_recording(tmp_path))
    with pytest.raises(RecordingError, match="no frame") as e:
        cam.frame(k)
    _one_line(e)
    assert cam.frame(-1).timestamp == cam.frame(2).timestamp
