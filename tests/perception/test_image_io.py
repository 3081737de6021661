"""The one image loader: JPEG/PNG/16-bit/alpha in RGB order, masks in every usual encoding."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.perception.image_io import (
    as_rgb,
    find_mask,
    iter_video,
    list_images,
    paired_images,
    read_mask,
    read_rgb,
    video_info,
    write_mask,
    write_rgb,
)


def _red_blue(h: int = 20, w: int = 30) -> np.ndarray:
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:, : w // 2] = (220, 10, 10)  # red in RGB order
    rgb[:, w // 2 :] = (10, 10, 220)
    return rgb


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".bmp", ".tif", ".webp"])
def test_read_returns_rgb_not_bgr(tmp_path, suffix) -> None:
    rgb = _red_blue()
    # written by OpenCV itself, which takes BGR: a red left half must come back red
    path = tmp_path / f"img{suffix}"
    cv2.imwrite(str(path), rgb[..., ::-1].copy())
    back = read_rgb(path)
    assert back.shape == (20, 30, 3) and back.dtype == np.uint8
    assert back[10, 2, 0] > 180 and back[10, 2, 2] < 60  # red stays red
    assert back[10, 27, 2] > 180 and back[10, 27, 0] < 60


def test_write_rgb_round_trip_and_grey_alpha_16bit(tmp_path) -> None:
    rgb = _red_blue()
    assert np.array_equal(read_rgb(write_rgb(tmp_path / "a.png", rgb)), rgb)
    grey = np.tile(np.arange(30, dtype=np.uint8) * 8, (20, 1))
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    g = read_rgb(tmp_path / "g.png")
    assert (
        g.shape == (20, 30, 3)
        and np.array_equal(g[..., 0], grey)
        and np.array_equal(g[..., 2], grey)
    )
    bgra = np.dstack([rgb[..., ::-1], np.full((20, 30), 7, np.uint8)])
    cv2.imwrite(str(tmp_path / "rgba.png"), bgra)
    assert np.array_equal(read_rgb(tmp_path / "rgba.png"), rgb)
    deep = rgb[..., ::-1].astype(np.uint16) * 257
    cv2.imwrite(str(tmp_path / "deep.png"), deep)
    assert np.array_equal(read_rgb(tmp_path / "deep.png"), rgb)


def test_as_rgb_converts_orders_and_rejects_nonsense() -> None:
    rgb = _red_blue()
    assert np.array_equal(as_rgb(rgb[..., ::-1], order="BGR"), rgb)
    assert np.array_equal(as_rgb(rgb.astype(np.float32) / 255.0), rgb)
    with pytest.raises(PerceptionError):
        as_rgb(rgb, order="HSV")
    with pytest.raises(PerceptionError):
        as_rgb(np.zeros((4, 4, 2), np.uint8))


def test_masks_0_255_0_1_jpeg_and_colour(tmp_path) -> None:
    m = np.zeros((20, 30), bool)
    m[5:15, 8:12] = True
    write_mask(tmp_path / "m255.png", m)
    cv2.imwrite(str(tmp_path / "m01.png"), m.astype(np.uint8))  # 0 / 1
    cv2.imwrite(
        str(tmp_path / "mjpg.jpg"), (m * 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 60]
    )
    cv2.imwrite(str(tmp_path / "mrgb.png"), np.dstack([m * 0, m * 200, m * 0]).astype(np.uint8))
    for name in ("m255.png", "m01.png", "mrgb.png"):
        assert np.array_equal(read_mask(tmp_path / name), m), name
    assert np.mean(read_mask(tmp_path / "mjpg.jpg") != m) < 0.02  # lossy edges only
    cv2.imwrite(str(tmp_path / "empty.png"), np.zeros((20, 30), np.uint8))
    assert not read_mask(tmp_path / "empty.png").any()
    # an instance mask numbering two cables 1 and 2: both are cable
    ids = m.astype(np.uint8)
    ids[10:15] *= 2
    cv2.imwrite(str(tmp_path / "ids.png"), ids)
    assert np.array_equal(read_mask(tmp_path / "ids.png"), m)


def test_folders_pair_same_named_masks_of_any_suffix(tmp_path) -> None:
    (tmp_path / "img").mkdir()
    (tmp_path / "gt").mkdir()
    for name in ("b.jpg", "a.png", "c.JPG"):
        write_rgb(tmp_path / "img" / name, _red_blue())
    (tmp_path / "img" / "notes.txt").write_text("not an image")
    write_mask(tmp_path / "gt" / "a.png", np.ones((20, 30), bool))
    cv2.imwrite(str(tmp_path / "gt" / "b.jpg"), np.zeros((20, 30), np.uint8))
    assert [p.name for p in list_images(tmp_path / "img")] == ["a.png", "b.jpg", "c.JPG"]
    pairs = paired_images(tmp_path / "img", tmp_path / "gt")
    assert [(i.name, m.name) for i, m in pairs] == [("a.png", "a.png"), ("b.jpg", "b.jpg")]
    assert find_mask(tmp_path / "gt", "c.JPG") is None
    (tmp_path / "none").mkdir()
    with pytest.raises(PerceptionError, match="no images"):
        list_images(tmp_path / "none")
    with pytest.raises(PerceptionError, match="not a folder"):
        list_images(tmp_path / "missing")


def test_missing_and_corrupt_files_raise_one_line_errors(tmp_path) -> None:
    with pytest.raises(PerceptionError, match="not found"):
        read_rgb(tmp_path / "nope.jpg")
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(PerceptionError, match="could not read"):
        read_rgb(tmp_path / "bad.png")
    with pytest.raises(PerceptionError):
        read_mask(tmp_path / "bad.png")


def test_video_frames_come_back_rgb(tmp_path) -> None:
    import imageio.v2 as imageio

    path = tmp_path / "v.mp4"
    with imageio.get_writer(path, fps=10, macro_block_size=1) as w:
        for _ in range(6):
            w.append_data(_red_blue(32, 48))
    info = video_info(path)
    assert info.size == (32, 48) and info.frames >= 5
    frames = list(iter_video(path, every=2))
    assert [i for i, _ in frames] == [0, 2, 4]
    rgb = frames[0][1]
    assert rgb.shape == (32, 48, 3) and rgb[16, 4, 0] > 150 and rgb[16, 4, 2] < 90
