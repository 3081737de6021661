"""The own-frames recipe end to end: label a small recording, fine-tune, report held-out IoU."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from cableroute.cli.main import main
from cableroute.core.errors import PerceptionError
from cableroute.perception.image_io import write_mask, write_rgb
from cableroute.perception.segmenter import Segmenter
from cableroute.training.segmentation.data import synthetic_frame
from cableroute.training.segmentation.own_frames import train_on_own_frames


@pytest.fixture
def recording(tmp_path):
    """Ten JPEG frames of a red rope (a user's recording) and their true masks."""
    frames, gt = tmp_path / "rec", tmp_path / "gt"
    for i in range(10):
        rgb, mask = synthetic_frame(np.random.default_rng([21, i]), (192, 256), radius_px=3.0)
        write_rgb(frames / f"frame_{i:02d}.jpg", rgb)
        write_mask(gt / f"frame_{i:02d}.png", mask)
    return frames, gt


@pytest.mark.slow
def test_recipe_labels_fine_tunes_and_reports(recording, tmp_path):
    frames, gt = recording
    old = torch.get_num_threads()
    try:
        rep = train_on_own_frames(
            frames,
            tmp_path / "out",
            epochs=1,
            samples_per_epoch=16,
            gt=gt,
            progress=False,
            num_workers=0,
        )
    finally:
        torch.set_num_threads(old)
    assert rep.labels.labelled == 10 and rep.n_train == 8 and rep.n_val == 2
    assert 0.0 <= rep.val_iou_labels <= 1.0 and rep.val_gt["frames"] == 2
    cfg = json.loads(rep.weights_path.with_suffix(".json").read_text())
    assert cfg["train_config"]["init"] == "shipped" and cfg["train_config"]["p_hue"] > 0
    assert cfg["architecture"] == Segmenter.default().model.arch_config()
    seg = Segmenter.from_checkpoint(rep.weights_path)
    assert seg.predict(np.zeros((64, 64, 3), np.uint8)).shape == (64, 64)


def test_cli_reports_a_clear_error_for_frames_without_a_cable(tmp_path, capsys):
    grey = np.full((120, 160, 3), 128, np.uint8)
    for i in range(3):
        write_rgb(tmp_path / "rec" / f"{i}.png", grey)
    assert (
        main(
            [
                "train",
                "segmentation",
                "--frames",
                str(tmp_path / "rec"),
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no cable colour" in err[0]


def test_net_labels_need_starting_weights(tmp_path) -> None:
    with pytest.raises(PerceptionError, match="net labels need starting weights"):
        train_on_own_frames(tmp_path / "rec", tmp_path / "out", init="scratch", net_labels=True)
