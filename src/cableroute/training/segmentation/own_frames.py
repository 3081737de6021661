"""The paper's self-supervised recipe on a user's own recording, end to end.

:func:`train_on_own_frames` labels the frames (:mod:`.self_label`: a colour filter with
thresholds estimated from the frames, or the difference to an empty-table frame), writes
them as a data set under ``out_dir/data``, and fine-tunes the shipped U-Net on them with the
paper's augmentation: the cable's hue rotated (how the paper went from one red rope to other
colours), the cable recoloured, and the background swapped for procedural tables or for the
user's own empty table. It reports the IoU on a held-out split of the frames against their
labels and, when ground-truth masks are given, against the truth (those masks are only read
to measure, never to train).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cableroute.core.errors import PerceptionError
from cableroute.perception.color_filter import HSVThresholds
from cableroute.training.segmentation.self_label import LabelReport, prepare_user_frames


def _starting_segmenter(init: str | Path) -> Any:
    """The segmenter of the starting weights (the shipped one for ``"scratch"`` too: its
    architecture and input size are the ones trained afresh)."""
    from cableroute.perception.segmenter import Segmenter

    if str(init) in ("shipped", "scratch"):
        return Segmenter.default()
    return Segmenter.from_checkpoint(init)


@dataclass(frozen=True)
class OwnFramesReport:
    """Outcome of :func:`train_on_own_frames`.

    Attributes:
        weights_path: exported ``unet_seg.pt`` (its ``.json`` beside it).
        labels: what the labeller did.
        n_train, n_val: frames in the training and held-out splits.
        val_iou_labels: held-out IoU against the recipe's own labels.
        val_gt: held-out pooled IoU / precision / recall / F1 against the ground truth
            (empty without ``gt``).
        seconds: wall time, s.
    """

    weights_path: Path
    labels: LabelReport
    n_train: int
    n_val: int
    val_iou_labels: float
    val_gt: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0


def _held_out_against_truth(
    weights: Path, data: Path, names: list[str], val_idx: list[int], gt: Path
) -> dict[str, float]:
    from cableroute.evaluation.seg_metrics import mask_counts, pooled
    from cableroute.perception.image_io import find_mask, read_mask
    from cableroute.perception.segmenter import Segmenter
    from cableroute.training.segmentation.data import read_rgb

    seg = Segmenter.from_checkpoint(weights)
    counts = []
    for i in val_idx:
        m = find_mask(gt, names[i].split("#")[0])
        if m is None:
            continue
        rgb = read_rgb(data / "frames" / f"{i:06d}.png")
        counts.append(mask_counts(seg.predict(rgb), read_mask(m)))
    if not counts:
        raise PerceptionError(f"no held-out frame has a ground-truth mask in {gt}")
    t = pooled(counts)
    return {
        "iou": t.iou,
        "precision": t.precision,
        "recall": t.recall,
        "f1": t.f1,
        "frames": len(counts),
    }


def train_on_own_frames(
    frames: str | Path,
    out_dir: str | Path,
    *,
    method: str = "color",
    cable_color: str | None = None,
    hsv: HSVThresholds | None = None,
    n_colors: int = 1,
    background: str | Path | None = None,
    init: str | Path = "shipped",
    epochs: int = 8,
    samples_per_epoch: int = 320,
    batch_size: int = 8,
    lr: float | None = None,
    crop: tuple[int, int] = (256, 256),
    val_fraction: float = 0.2,
    every: int = 1,
    net_labels: bool = False,
    gt: str | Path | None = None,
    seed: int = 0,
    threads: int = 1,
    num_workers: int = 1,
    progress: bool = True,
    command: str | None = None,
) -> OwnFramesReport:
    """Label a recording and fine-tune the segmenter on it (see the module docstring).

    Args:
        frames: a folder of images (JPEG, PNG, ...) or a video of the user's cable.
        out_dir: output folder: ``data/`` (labelled frames), ``checkpoints/``, ``unet_seg.*``.
        method: ``"color"`` or ``"background"`` (see :func:`.self_label.prepare_user_frames`).
        cable_color, hsv, n_colors, background, every: labeller options.
        net_labels: add the starting weights' own predictions to every label (keeps what
            they already segment, e.g. wires of the table's hue; needs ``init`` weights).
        init: ``"shipped"`` (default), ``"scratch"`` or a path to weights.
        epochs: training epochs.
        samples_per_epoch: augmented crops per epoch (the frames are repeated to reach it).
        batch_size: crops per step.
        lr: learning rate; default 1e-3 when fine-tuning, 5e-3 from scratch.
        crop: (height, width) of the training crops, px.
        val_fraction: share of the frames held out (never trained on) for the reported IoU.
        gt: optional folder of ground-truth masks named like the frames, for measuring.
        seed: seed of the split, the augmentation and (from scratch) the initialisation.
        threads, num_workers: torch threads and DataLoader workers.
        progress: show progress bars.
        command: the command line recorded in the weights' json.

    Returns:
        An :class:`OwnFramesReport`.
    """
    from cableroute.perception.image_io import read_rgb
    from cableroute.training.segmentation.data import read_meta
    from cableroute.training.segmentation.train import split_indices, train_segmentation

    t0 = time.perf_counter()
    out = Path(out_dir)
    data = out / "data"
    if net_labels and str(init) == "scratch":
        raise PerceptionError("net labels need starting weights (init 'shipped' or a path)")
    start = _starting_segmenter(init)
    net = start if net_labels else None
    labels = prepare_user_frames(
        frames,
        data,
        method=method,
        cable_color=cable_color,
        hsv=hsv,
        n_colors=n_colors,
        background=background,
        every=every,
        net=net,
    )
    meta = read_meta(data)
    h, w = meta["frame_size"]
    # the frames at the scale the starting weights segment them (their input's long side)
    s = max(start.input_size) / max(h, w)
    size = (int(round(h * s)), int(round(w * s)))
    if min(size) < min(crop):
        raise PerceptionError(f"frames of {h}x{w} px are too small for {crop} crops")
    backgrounds = None
    if (data / "background.png").is_file():
        import cv2

        bg = read_rgb(data / "background.png")
        backgrounds = [cv2.resize(bg, (size[1], size[0]), interpolation=cv2.INTER_AREA)]
    # from scratch: the shipped architecture, freshly initialised; otherwise
    # train_segmentation takes the starting weights' own
    arch = start.model.arch_config()
    n_lab = labels.labelled
    repeats = max(1, int(np.ceil(samples_per_epoch / max(1, round(n_lab * (1 - val_fraction))))))
    rep = train_segmentation(
        data,
        out,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr if lr is not None else (5e-3 if str(init) == "scratch" else 1e-3),
        image_size=size,
        seed=seed,
        val_fraction=val_fraction,
        crop=crop,
        scale_range=(0.6, 1.6),
        repeats=repeats,
        cable_bias=0.7,
        p_recolor=0.3,
        p_hue=0.6,
        p_background=0.4,
        init=init,
        backgrounds=backgrounds,
        base=int(arch["base"]),
        depth=int(arch["depth"]),
        unshuffle=int(arch.get("unshuffle", 1)),
        decoder_convs=int(arch.get("decoder_convs", 2)),
        progress=progress,
        num_workers=num_workers,
        threads=threads,
        resume=False,
        command=command,
        weights_extra={"labeller": labels.details["method"]},
    )
    val_gt: dict[str, Any] = {}
    if gt is not None:
        from cableroute.training.segmentation.data import frame_indices

        pairs = sorted(set(frame_indices(data)) & set(frame_indices(data, "masks")))
        _, val_idx = split_indices(pairs, val_fraction, seed)
        val_gt = _held_out_against_truth(rep.weights_path, data, meta["names"], val_idx, Path(gt))
    return OwnFramesReport(
        weights_path=rep.weights_path,
        labels=labels,
        n_train=rep.n_train,
        n_val=rep.n_val,
        val_iou_labels=rep.final_val_iou,
        val_gt=val_gt,
        seconds=time.perf_counter() - t0,
    )
