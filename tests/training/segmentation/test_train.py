"""Tiny training runs: checkpoints, resuming, loss decrease, export and the Segmenter."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from cableroute.core.errors import PerceptionError
from cableroute.perception.segmenter import ColorFilterSegmenter, Segmenter, load_packaged
from cableroute.training.segmentation.data import generate_synthetic, read_rgb
from cableroute.training.segmentation.train import (
    bce_dice_loss,
    dice_loss,
    iou_counts,
    latest_checkpoint,
    load_checkpoint,
    split_indices,
    train_segmentation,
)

TINY = dict(batch_size=4, lr=1e-2, image_size=(48, 64), base=4, depth=2, progress=False, threads=1)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("segdata")
    generate_synthetic(d, 24, seed=0, shape=(72, 96))
    return d


@pytest.fixture(scope="module")
def run4(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("run4")
    return out, train_segmentation(data_dir, out, epochs=4, seed=1, **TINY)


def test_losses_known_values() -> None:
    t = torch.zeros(1, 1, 4, 4)
    t[..., :2] = 1.0
    good = (t * 2 - 1) * 20.0
    assert float(bce_dice_loss(good, t)) < 1e-3
    assert float(dice_loss(-good, t)) == pytest.approx(1 - 1 / 17, abs=1e-6)  # eps = 1
    assert iou_counts(good, t) == (8, 8)
    assert iou_counts(torch.zeros_like(t) + 20.0, t) == (8, 16)


def test_split_is_disjoint_and_seeded() -> None:
    tr, va = split_indices(list(range(20)), 0.2, seed=3)
    assert len(va) == 4 and not set(tr) & set(va) and sorted(tr + va) == list(range(20))
    assert (tr, va) == split_indices(list(range(20)), 0.2, seed=3)
    assert split_indices([0, 1], 0.01, seed=0)[1] != []


def test_training_writes_checkpoints_and_loss_decreases(run4) -> None:
    out, rep = run4
    assert rep.start_epoch == 0 and rep.epochs == 4 and len(rep.train_loss) == 4
    assert rep.train_loss[-1] < rep.train_loss[0]
    assert rep.n_train + rep.n_val == 24 and rep.n_val >= 1
    assert latest_checkpoint(out).name == "epoch_004.pt"
    ck = load_checkpoint(out / "checkpoints" / "epoch_002.pt")
    assert ck["epoch"] == 2 and ck["config"]["base"] == 4
    assert {"model", "optimizer", "history", "arch"} <= set(ck)
    cfg = json.loads(rep.config_path.read_text())
    assert cfg["format_version"] == 1 and cfg["input_size"] == [48, 64]
    assert cfg["architecture"]["base"] == 4 and "train_segmentation(" in cfg["train_command"]
    assert cfg["data"]["source"] == "synthetic" and cfg["val_iou"] == pytest.approx(rep.val_iou[-1])


def test_resume_continues_epoch_counter_and_reproduces(run4, data_dir, tmp_path) -> None:
    out, full = run4
    # Keep only the first two epochs' checkpoints, as if the run had been interrupted.
    part = tmp_path / "run"
    (part / "checkpoints").mkdir(parents=True)
    for e in (1, 2):
        shutil.copy(out / "checkpoints" / f"epoch_{e:03d}.pt", part / "checkpoints")
    rep = train_segmentation(data_dir, part, epochs=4, seed=1, **TINY)
    assert rep.start_epoch == 2 and rep.epochs == 4
    assert latest_checkpoint(part).name == "epoch_004.pt"
    assert load_checkpoint(latest_checkpoint(part))["epoch"] == 4
    np.testing.assert_allclose(rep.train_loss, full.train_loss, rtol=1e-5)
    a = torch.load(full.weights_path, weights_only=True)
    b = torch.load(rep.weights_path, weights_only=True)
    assert all(torch.allclose(a[k].float(), b[k].float(), atol=1e-5) for k in a)
    # Nothing left to do: a second call resumes at epoch 4 and trains no further.
    again = train_segmentation(data_dir, part, epochs=4, seed=1, **TINY)
    assert again.start_epoch == 4 and again.epochs == 4
    with pytest.raises(PerceptionError, match="another config"):
        train_segmentation(data_dir, part, epochs=5, seed=1, **{**TINY, "base": 8})


def test_segmenter_from_exported_weights(run4, data_dir) -> None:
    _, rep = run4
    seg = Segmenter.from_checkpoint(rep.weights_path)
    assert seg.input_size == (48, 64)
    rgb = read_rgb(data_dir / "frames" / "000000.png")
    mask, proba = seg.predict(rgb), seg.predict_proba(rgb)
    assert mask.shape == rgb.shape[:2] and mask.dtype == bool
    assert proba.dtype == np.float32 and 0.0 <= proba.min() and proba.max() <= 1.0
    assert np.array_equal(mask, proba > seg.threshold)
    ck = Segmenter.from_checkpoint(rep.checkpoint_path)
    # the export stores float16 weights: the checkpoint's float32 net agrees to rounding
    assert json.loads(rep.config_path.read_text())["weights_dtype"] == "float16"
    assert np.allclose(ck.predict_proba(rgb), proba, atol=5e-3)
    with pytest.raises(PerceptionError):
        seg.predict(rgb[..., 0])


def test_packaged_weights_are_hash_checked(run4, tmp_path, monkeypatch) -> None:
    _, rep = run4
    pkg = tmp_path / "fake_weights_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    shutil.copy(rep.weights_path, pkg / "unet_seg.pt")
    shutil.copy(rep.config_path, pkg / "unet_seg.json")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_packaged("fake_weights_pkg", "unet_seg").input_size == (48, 64)
    cfg = json.loads(rep.config_path.read_text())
    cfg["sha256"] = "0" * 64
    (pkg / "unet_seg.json").write_text(json.dumps(cfg))
    with pytest.raises(PerceptionError, match="SHA-256"):
        load_packaged("fake_weights_pkg", "unet_seg")
    with pytest.raises(PerceptionError, match="no shipped"):
        load_packaged("fake_weights_pkg", "missing")


def test_color_filter_segmenter_interface(data_dir) -> None:
    rgb = read_rgb(data_dir / "frames" / "000001.png")
    seg = ColorFilterSegmenter()
    m = seg.predict(rgb)
    assert m.shape == rgb.shape[:2] and m.dtype == bool and m.any()
    assert np.array_equal(seg.predict_proba(rgb) > 0.5, m)


def test_crop_training_with_unshuffle_stem_runs_full_frame(data_dir, tmp_path) -> None:
    opts = {**TINY, "image_size": (48, 64)}
    rep = train_segmentation(
        data_dir,
        tmp_path,
        epochs=2,
        seed=1,
        crop=(32, 32),
        scale_range=(0.5, 1.0),
        unshuffle=2,
        repeats=2,
        cable_bias=0.5,
        p_background=0.3,
        **opts,
    )
    cfg = json.loads(rep.config_path.read_text())
    assert cfg["architecture"]["unshuffle"] == 2
    assert cfg["train_config"]["crop"] == [32, 32] and cfg["train_config"]["repeats"] == 2
    assert cfg["train_config"]["p_background"] == 0.3
    assert "'crop': [32, 32]" in cfg["train_command"]
    seg = Segmenter.from_checkpoint(rep.weights_path)
    rgb = read_rgb(data_dir / "frames" / "000000.png")  # 72x96: resized to 48x64 and back
    assert seg.predict(rgb).shape == (72, 96)
    # resuming checks the new config fields too
    with pytest.raises(PerceptionError):
        train_segmentation(
            data_dir, tmp_path, epochs=3, seed=1, crop=(16, 16), unshuffle=2, repeats=2, **opts
        )
