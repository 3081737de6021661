"""Degenerate perception frames: a one-line ``PerceptionError`` for malformed input, a ``lost``
estimate (never a confident wrong one) for frames without a visible cable."""

from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import PerceptionError
from cableroute.core.interfaces import RGBDFrame
from cableroute.perception.estimator import CableStateEstimator
from cableroute.perception.segmenter import ColorFilterSegmenter

H, W = 48, 64
INTR = CameraIntrinsics.from_fovy(W, H, 42.5)
POSE = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def frame(rgb, depth) -> RGBDFrame:
    return RGBDFrame(rgb=rgb, depth=depth, intrinsics=INTR, pose=POSE)


def estimator() -> CableStateEstimator:
    return CableStateEstimator(
        (-0.38, 0.0), 0.8, fixtures=np.array([[0.0, 0.05]]), segmenter=ColorFilterSegmenter()
    )


RGB = np.zeros((H, W, 3), np.uint8)
DEPTH = np.ones((H, W), np.float32)

MALFORMED = [
    ("rgb-float", frame(RGB.astype(np.float32), DEPTH), "uint8"),
    ("rgb-gray", frame(RGB[..., 0], DEPTH), "(H, W, 3)"),
    ("rgb-rgba", frame(np.zeros((H, W, 4), np.uint8), DEPTH), "(H, W, 3)"),
    ("depth-shape", frame(RGB, DEPTH[:-1]), "does not match rgb"),
    ("depth-3d", frame(RGB, DEPTH[..., None]), "does not match rgb"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed_frame_raises_one_line(case):
    _, f, phrase = case
    with pytest.raises(PerceptionError, match=phrase.replace("(", r"\(").replace(")", r"\)")) as e:
        estimator().update(f)
    assert "\n" not in str(e.value)


def _segmenter(kind: str):
    if kind == "color":
        return ColorFilterSegmenter()
    from cableroute.perception.segmenter import Segmenter

    try:
        return Segmenter.default()
    except PerceptionError:
        pytest.skip("no shipped segmentation weights")


@pytest.mark.parametrize("kind", ["color", "unet"])
@pytest.mark.parametrize(
    "rgb",
    [np.zeros((0, W, 3), np.uint8), np.zeros((H, W), np.uint8), np.zeros((H, W, 3), np.int64)],
    ids=["empty", "2d", "int64"],
)
def test_segmenters_reject_non_images(kind, rgb):
    with pytest.raises(PerceptionError) as e:
        _segmenter(kind).predict(rgb)
    assert "\n" not in str(e.value)


BLANK = [
    ("black", np.zeros((H, W, 3), np.uint8), DEPTH),
    ("white", np.full((H, W, 3), 255, np.uint8), DEPTH),
    ("nan-depth", np.zeros((H, W, 3), np.uint8), np.full((H, W), np.nan, np.float32)),
    ("zero-depth", np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32)),
]


@pytest.mark.parametrize("case", BLANK, ids=[c[0] for c in BLANK])
def test_frame_without_a_cable_is_lost_not_confident(case):
    _, rgb, depth = case
    est = estimator().update(frame(rgb, depth))
    assert est.lost and est.confidence < 0.5


def test_red_frame_with_no_depth_is_lost():
    """A frame the colour filter calls all cable, but whose depth gives no point."""
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = 220
    est = estimator().update(frame(rgb, np.full((H, W), np.nan, np.float32)))
    assert est.lost and est.n_points == 0


# ------------------------------------------------------------------ image files and `segment`


def _png(path, arr) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), arr)


def _truncated_jpeg(path) -> None:
    _png(path, np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


IMG = np.random.default_rng(1).integers(0, 255, (H, W, 3), dtype=np.uint8)

# (id, set-up of the sandbox, argv after "segment", phrase of the refusal)
SEGMENT = [
    (
        "truncated-jpeg",
        lambda root: _truncated_jpeg(root / "in" / "a.jpg"),
        ["in/a.jpg", "--out", "res"],
        "a JPEG cut short",
    ),
    (
        "nan-float-tiff",
        lambda root: _png(root / "in" / "a.tif", np.full((H, W, 3), np.nan, np.float32)),
        ["in/a.tif", "--out", "res"],
        "holds NaN or inf values",
    ),
    (
        "int32-tiff-named",
        lambda root: _png(root / "in" / "a.tif", np.zeros((H, W), np.int32)),
        ["in/a.tif", "--out", "res"],
        "in/a.tif: unsupported image dtype int32",
    ),
    (
        "two-images-one-mask-name",
        lambda root: (_png(root / "in" / "a.png", IMG), _png(root / "in" / "a.jpg", IMG)),
        ["in", "--out", "res"],
        "a.jpg and a.png would both be written as masks/a.png",
    ),
    (
        "gt-is-out-masks",
        lambda root: (
            _png(root / "in" / "a.png", IMG),
            _png(root / "out" / "masks" / "a.png", np.zeros((H, W), np.uint8)),
        ),
        ["in", "--gt", "out/masks", "--out", "out"],
        "is where --out out writes its masks",
    ),
    (
        "input-is-out-masks",
        lambda root: _png(root / "out" / "masks" / "a.png", IMG),
        ["out/masks", "--out", "out"],
        "is where --out out writes its masks",
    ),
    (
        "own-masks-folder-as-out",
        lambda root: (
            _png(root / "ds" / "images" / "a.png", IMG),
            _png(root / "ds" / "masks" / "a.png", np.zeros((H, W), np.uint8)),
        ),
        ["ds", "--out", "ds"],
        "is where --out ds writes its masks",
    ),
    (
        "unreadable-single-image",
        lambda root: (root / "in").mkdir() or (root / "in" / "a.png").write_bytes(b"not a png"),
        ["in/a.png", "--out", "res"],
        "could not read image",
    ),
    (
        "every-on-images",
        lambda root: _png(root / "in" / "a.png", IMG),
        ["in/a.png", "--out", "res", "--every", "2"],
        "--every applies to a video",
    ),
    (
        "resume-on-video",
        lambda root: (root / "in").mkdir() or (root / "in" / "a.mp4").write_bytes(b"x"),
        ["in/a.mp4", "--out", "res", "--resume"],
        "--resume applies to images",
    ),
    (
        "out-empty",
        lambda root: _png(root / "in" / "a.png", IMG),
        ["in/a.png", "--out", ""],
        "--out: expected a path, got ''",
    ),
]


@pytest.mark.parametrize("case", SEGMENT, ids=[c[0] for c in SEGMENT])
def test_segment_refuses_bad_images_and_overwrites(case, sandbox, capsys):
    """One line, exit 2, and no file changed (neither the inputs nor ground truth), nothing
    made: a single unreadable image leaves no empty output folder behind."""
    from conftest import assert_refused, changed, run_cli, snapshot

    _, setup, argv, phrase = case
    setup(sandbox)
    before = snapshot(sandbox)
    assert_refused(run_cli(["segment", *argv, "--edges", "none"], capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []


def test_segment_resume_remakes_a_stale_mask(sandbox, capsys):
    """``--resume`` with a mask of another size (or unreadable) makes it again, no traceback."""
    from conftest import run_cli

    from cableroute.perception.image_io import read_mask

    _png(sandbox / "in" / "a.png", IMG)
    _png(sandbox / "in" / "b.png", IMG)
    _png(sandbox / "out" / "masks" / "a.png", np.zeros((10, 10), np.uint8))
    (sandbox / "out" / "masks" / "b.png").write_bytes(b"not a png")
    result = run_cli(["segment", "in", "--out", "out", "--resume", "--edges", "none"], capsys)
    assert result.code == 0 and "Traceback" not in result.err, result.err
    assert read_mask(sandbox / "out" / "masks" / "a.png").shape == (H, W)
    assert read_mask(sandbox / "out" / "masks" / "b.png").shape == (H, W)


@pytest.mark.parametrize("on", [1, 6, 100, 128, 255])
def test_masks_with_any_on_value_are_read(on, tmp_path):
    from cableroute.perception.image_io import read_mask

    m = np.zeros((H, W), np.uint8)
    m[10:20, 5:40] = on
    _png(tmp_path / "m.png", m)
    assert np.array_equal(read_mask(tmp_path / "m.png"), m > 0)


def test_jpeg_completeness():
    import cv2

    from cableroute.perception.image_io import jpeg_is_complete

    data = cv2.imencode(".jpg", IMG)[1].tobytes()
    prog = cv2.imencode(".jpg", IMG, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])[1].tobytes()
    assert jpeg_is_complete(data) and jpeg_is_complete(prog)
    assert jpeg_is_complete(data + b"trailing bytes, e.g. a motion photo's video")
    assert not jpeg_is_complete(data[:-40]) and not jpeg_is_complete(prog[:-40])
    assert not jpeg_is_complete(data[:100])  # cut in the header
    assert jpeg_is_complete(b"not a jpeg")  # left to the decoder


# ------------------------------------------------------------------ recordings and `perceive`


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A 3-frame simulated recording (JPEG colour frames), made once."""
    from cableroute.cli.main import main

    root = tmp_path_factory.mktemp("rec") / "rec"
    assert (
        main(["record", str(root), "--sim", "default", "--frames", "3", "--rgb-format", "jpg"]) == 0
    )
    return root


def _frames_jsonl(text: bytes):
    return lambda rec: (rec / "frames.jsonl").write_bytes(text)


def _cut_jpeg(name: str):
    def spoil(rec):
        p = rec / "rgb" / name
        p.write_bytes(p.read_bytes()[:2000])

    return spoil


# (id, spoil of a copy of the recording, phrase, frames kept in perception.json or None)
RECORDINGS = [
    ("frames-jsonl-binary", _frames_jsonl(b"\xff\xfe\x00\n"), "not UTF-8 text", None),
    (
        "frames-jsonl-nan",
        _frames_jsonl(b'{"index": 0, "timestamp": NaN}\n'),
        "timestamp must be a finite number",
        None,
    ),
    ("first-jpeg-cut", _cut_jpeg("000000.jpg"), "a JPEG cut short", None),
    ("last-jpeg-cut", _cut_jpeg("000002.jpg"), "the 2 frames before it are in", 2),
]


@pytest.mark.parametrize("case", RECORDINGS, ids=[c[0] for c in RECORDINGS])
def test_perceive_refuses_bad_recordings_keeping_what_it_did(case, recording, sandbox, capsys):
    import json
    import shutil

    from conftest import run_cli

    _, spoil, phrase, kept = case
    rec = sandbox / "rec"
    shutil.copytree(recording, rec)
    spoil(rec)
    argv = ["perceive", "rec", "--out", "out", "--no-video", "--segmenter", "color"]
    result = run_cli(argv, capsys)
    assert result.code == 2 and "Traceback" not in result.err, result.err
    last = result.err_lines[-1]  # after the progress bar
    assert last.startswith("cableroute perceive: error: ") and phrase in last, last
    log = sandbox / "out" / "perception.json"
    if kept is None:
        assert not log.exists()
    else:
        assert len(json.loads(log.read_text())["frames"]) == kept
