"""``cableroute segment``: masks, overlays and a metrics table for any folder of images."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
import torch

from cableroute.cli.main import main
from cableroute.perception.image_io import read_mask, write_mask, write_rgb
from cableroute.training.segmentation.data import synthetic_frame


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture
def tiny_folder(tmp_path):
    """Three photos with masks in the usual encodings: PNG 0/255, PNG 0/1, a JPEG mask."""
    img, gt = tmp_path / "photos", tmp_path / "gt"
    for i in range(3):
        rgb, mask = synthetic_frame(np.random.default_rng([7, i]), (120, 160), radius_px=3.0)
        write_rgb(img / f"p{i}.jpg", rgb)
        if i == 0:
            write_mask(gt / "p0.png", mask)
        elif i == 1:
            gt.mkdir(exist_ok=True)
            cv2.imwrite(str(gt / "p1.png"), mask.astype(np.uint8))  # 0 / 1
        else:
            cv2.imwrite(str(gt / "p2.jpg"), (mask * 255).astype(np.uint8))
    return img, gt


def test_folder_with_ground_truth_writes_masks_overlays_and_metrics(tiny_folder, tmp_path, capsys):
    img, gt = tiny_folder
    out = tmp_path / "out"
    assert main(["segment", str(img), "--gt", str(gt), "--out", str(out)]) == 0
    for i in range(3):
        m = read_mask(out / "masks" / f"p{i}.png")
        assert m.shape == (120, 160)
        assert (out / "overlays" / f"p{i}.jpg").is_file()
    table = capsys.readouterr().out
    assert "pooled" in table and "p1.jpg" in table
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["image"] for r in rows] == ["p0.jpg", "p1.jpg", "p2.jpg", "pooled"]
    report = json.loads((out / "metrics.json").read_text())
    assert report["format_version"] == 1 and report["images"] == 3
    tp = sum(r["tp"] for r in report["per_image"])
    assert report["pooled"]["tp"] == tp
    assert 0.0 <= report["pooled"]["iou"] <= report["pooled"]["f1"] <= 1.0
    # the red cable on a plain synthetic table is easy: the shipped net must find it
    assert report["pooled"]["iou"] > 0.5
    assert report["options"]["edges"] == "guided" and report["options"]["threshold"] == 0.35
    raw = tmp_path / "raw"
    args = ["segment", str(img), "--gt", str(gt), "--out", str(raw), "--edges", "none"]
    assert main([*args, "--no-overlays"]) == 0
    report_raw = json.loads((raw / "metrics.json").read_text())
    assert report_raw["options"]["edges"] == "none" and report_raw["options"]["threshold"] == 0.5
    assert report_raw["pooled"]["iou"] > 0.5


def test_single_image_and_images_masks_layout(tiny_folder, tmp_path, capsys):
    img, gt = tiny_folder
    assert (
        main(["segment", str(img / "p0.jpg"), "--out", str(tmp_path / "one"), "--no-overlays"]) == 0
    )
    assert (tmp_path / "one" / "masks" / "p0.png").is_file()
    assert not (tmp_path / "one" / "overlays").exists()
    both = tmp_path / "set"
    (both / "images").mkdir(parents=True)
    (both / "masks").mkdir()
    write_rgb(both / "images" / "a.png", cv2.imread(str(img / "p0.jpg"))[..., ::-1])
    write_mask(both / "masks" / "a.png", read_mask(gt / "p0.png"))
    assert main(["segment", str(both), "--out", str(tmp_path / "set_out")]) == 0
    assert (tmp_path / "set_out" / "metrics.json").is_file()


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["segment", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not found" in err[0]
    (tmp_path / "empty").mkdir()
    assert main(["segment", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2


def test_video_gives_a_mask_per_frame_and_an_overlay_video(tmp_path):
    import imageio.v2 as imageio

    video = tmp_path / "rec.mp4"
    with imageio.get_writer(video, fps=10, macro_block_size=1) as w:
        for i in range(4):
            w.append_data(synthetic_frame(np.random.default_rng([8, i]), (96, 128))[0])
    out = tmp_path / "vout"
    assert main(["segment", str(video), "--out", str(out), "--every", "2"]) == 0
    assert sorted(p.name for p in (out / "masks").iterdir()) == ["rec_000000.png", "rec_000002.png"]
    assert (out / "rec_overlay.mp4").stat().st_size > 0
    assert main(["segment", str(video), "--gt", str(tmp_path), "--out", str(out)]) == 2


def test_a_bad_image_in_a_folder_is_skipped_and_named_not_fatal(tmp_path):
    img, gt = tmp_path / "img", tmp_path / "gt"
    img.mkdir()
    gt.mkdir()
    for i in range(2):
        rgb, mask = synthetic_frame(np.random.default_rng(i), (96, 128))
        write_rgb(img / f"p{i}.png", rgb)
        write_mask(gt / f"p{i}.png", mask)
    (img / "broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 not a jpeg")
    write_mask(gt / "p1.png", np.zeros((40, 50), bool))  # p1's mask does not match its image
    out = tmp_path / "out"
    assert main(["segment", str(img), "--gt", str(gt), "--out", str(out)]) == 1
    report = json.loads((out / "metrics.json").read_text())
    assert report["images"] == 1 and [r["image"] for r in report["per_image"]] == ["p0.png"]
    assert sorted(s["image"] for s in report["skipped"]) == ["broken.jpg", "p1.png"]
    assert (
        "differ in size" in next(s for s in report["skipped"] if s["image"] == "p1.png")["reason"]
    )
    assert (out / "masks" / "p0.png").is_file()
    # one file alone still fails with its reason
    assert main(["segment", str(img / "broken.jpg"), "--out", str(tmp_path / "o")]) == 2
