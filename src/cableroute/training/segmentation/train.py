"""Training of the cable-segmentation U-Net: losses, metrics, split, loop, checkpoints.

The model (:class:`~cableroute.perception.unet.UNet`) stays a pure module; this module owns
the loss (BCE + Dice), the train/validation split, the loop with Adam, per-epoch checkpoints
(config + weights + optimiser + epoch) with resuming, and the final export: a small state
dict ``unet_seg.pt`` plus ``unet_seg.json`` (see :func:`export_weights`).

Several data folders can be mixed (``data_dir`` a list, ``repeats`` per folder): recorded
frames (simulator, a user's camera) are cropped, rescaled, recoloured and re-backgrounded;
domain-randomised folders (``meta.json`` source ``"domain-random"``,
:mod:`cableroute.training.segmentation.domain_random`) are used at their own size with the
geometric and pixel augmentations only. Training starts from scratch or from given weights
(``init``: the shipped ones, or a path), so a user's frames can fine-tune the shipped net.

Example::

    from cableroute.training.segmentation.data import generate_synthetic
    from cableroute.training.segmentation.train import train_segmentation
    generate_synthetic("runs/seg_data", 400, seed=0)
    report = train_segmentation("runs/seg_data", "runs/seg", epochs=10)
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import ConcatDataset, DataLoader

import cableroute
from cableroute.core.checksums import sha256_file  # noqa: F401  (re-exported)
from cableroute.core.errors import PerceptionError
from cableroute.perception.unet import UNet, build_unet
from cableroute.training.segmentation.data import SegmentationDataset, frame_indices, read_meta

CHECKPOINT_FORMAT_VERSION = 1
"""Version of the per-epoch training checkpoint format."""

WEIGHTS_FORMAT_VERSION = 1
"""Version of the exported ``unet_seg.pt`` + ``unet_seg.json`` format."""

WEIGHTS_NAME = "unet_seg"

DOMAIN_RANDOM_SOURCE = "domain-random"
"""``meta.json`` source of generated folders: used at their own size, not recoloured."""

INIT_CHOICES = ("scratch", "shipped")
"""Named starting points of a run (besides a path to weights or a checkpoint)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run (stored in every checkpoint).

    Attributes:
        epochs: total number of epochs.
        batch_size: images per step.
        lr: Adam learning rate.
        image_size: (height, width) of the network input, px.
        seed: seed of the model initialisation, split, shuffling and augmentation.
        base, depth: U-Net width and depth.
        val_fraction: fraction of the frames held out for validation.
        dice_weight: weight of the Dice term added to BCE.
        crop: (height, width) of random training crops (None: whole frames at image_size).
        scale_range: (min, max) random rescaling of the crops.
        unshuffle: space-to-depth factor of the U-Net stem (see :class:`UNet`).
        repeats: passes over the training frames per epoch (differently augmented).
        cable_bias: probability that a training crop is centred on the cable.
        p_recolor, p_background: augmentation probabilities (recolour cable, new background).
        p_hue: probability of rotating the cable's hue (a recolouring that keeps its
            saturation and shading; see :func:`~cableroute.training.segmentation.augment.rotate_hue`).
        decoder_convs: conv layers per U-Net decoder level (see :class:`UNet`).
        data_repeats: passes per epoch over each data folder (the mixing weights).
        init: ``"scratch"``, ``"shipped"`` or the file name of the starting weights.
    """

    epochs: int = 10
    batch_size: int = 4
    lr: float = 5e-3
    image_size: tuple[int, int] = (240, 320)
    seed: int = 0
    base: int = 8
    depth: int = 4
    val_fraction: float = 0.1
    dice_weight: float = 1.0
    crop: tuple[int, int] | None = None
    scale_range: tuple[float, float] = (1.0, 1.0)
    unshuffle: int = 1
    repeats: int = 1
    cable_bias: float = 0.8
    p_recolor: float = 0.8
    p_background: float = 0.6
    p_hue: float = 0.0
    decoder_convs: int = 2
    data_repeats: tuple[int, ...] = (1,)
    init: str = "scratch"

    def arch(self) -> dict[str, Any]:
        """U-Net constructor arguments."""
        cfg: dict[str, Any] = {
            "name": "UNet",
            "in_channels": 3,
            "out_channels": 1,
            "base": self.base,
            "depth": self.depth,
        }
        if self.unshuffle != 1:
            cfg["unshuffle"] = self.unshuffle
        if self.decoder_convs != 2:
            cfg["decoder_convs"] = self.decoder_convs
        return cfg


@dataclass(frozen=True)
class TrainReport:
    """Outcome of :func:`train_segmentation`.

    Attributes:
        weights_path: exported state dict (``unet_seg.pt``).
        config_path: exported config (``unet_seg.json``).
        checkpoint_path: latest per-epoch checkpoint.
        start_epoch: epochs already done when this call started (0 unless resumed).
        epochs: total epochs done.
        train_loss: mean training loss of every epoch done, including resumed ones.
        val_iou: validation IoU after every epoch done.
        seconds: wall time of this call, s.
        seconds_per_epoch: mean wall time of the epochs run in this call, s (NaN if none).
        n_train, n_val: frames in the two splits.
    """

    weights_path: Path
    config_path: Path
    checkpoint_path: Path
    start_epoch: int
    epochs: int
    train_loss: tuple[float, ...]
    val_iou: tuple[float, ...]
    seconds: float
    seconds_per_epoch: float
    n_train: int
    n_val: int
    history: dict[str, list[float]] = field(default_factory=dict, repr=False)

    @property
    def final_val_iou(self) -> float:
        """Validation IoU after the last epoch (NaN if no epoch was run)."""
        return self.val_iou[-1] if self.val_iou else float("nan")


# --------------------------------------------------------------------------- losses, metrics


def dice_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1.0) -> torch.Tensor:
    """Soft Dice loss, 1 - 2|P*T| / (|P| + |T|), per image then averaged.

    Args:
        logits: (B, 1, H, W) logits.
        target: (B, 1, H, W) targets in [0, 1].
        eps: smoothing, so empty masks give a finite loss.
    """
    p = torch.sigmoid(logits).flatten(1)
    t = target.flatten(1)
    inter = (p * t).sum(1)
    return (1.0 - (2.0 * inter + eps) / (p.sum(1) + t.sum(1) + eps)).mean()


def bce_dice_loss(
    logits: torch.Tensor, target: torch.Tensor, *, dice_weight: float = 1.0
) -> torch.Tensor:
    """Binary cross-entropy plus ``dice_weight`` times :func:`dice_loss` (scalar tensor).

    BCE alone favours predicting background on thin cables (a few % of the pixels); the Dice
    term balances the classes.
    """
    bce = F.binary_cross_entropy_with_logits(logits, target)
    return bce + dice_weight * dice_loss(logits, target)


def iou_counts(
    logits: torch.Tensor, target: torch.Tensor, threshold: float = 0.5
) -> tuple[int, int]:
    """(intersection, union) pixel counts of ``sigmoid(logits) > threshold`` vs ``target > 0.5``."""
    pred = torch.sigmoid(logits) > threshold
    t = target > 0.5
    return int((pred & t).sum()), int((pred | t).sum())


def split_indices(
    indices: list[int], val_fraction: float, seed: int
) -> tuple[list[int], list[int]]:
    """Random train/validation split of frame indices (at least one of each if possible)."""
    idx = np.array(sorted(indices))
    rng = np.random.default_rng([seed, 7919])
    perm = rng.permutation(len(idx))
    n_val = int(round(val_fraction * len(idx)))
    if val_fraction > 0 and len(idx) >= 2:
        n_val = min(max(n_val, 1), len(idx) - 1)
    val = sorted(idx[perm[:n_val]].tolist())
    train = sorted(idx[perm[n_val:]].tolist())
    return train, val


def evaluate_iou(model: torch.nn.Module, loader: DataLoader) -> float:
    """Dataset-level IoU (sum of intersections / sum of unions) of ``model`` on ``loader``."""
    model.eval()
    inter = union = 0
    with torch.inference_mode():
        for x, y in loader:
            i, u = iou_counts(model(x), y)
            inter += i
            union += u
    return inter / union if union else 1.0


# --------------------------------------------------------------------------- checkpoints


def _checkpoint_dir(out_dir: Path) -> Path:
    return out_dir / "checkpoints"


def _checkpoints(out_dir: Path) -> list[Path]:
    """The ``epoch_<N>.pt`` files of ``out_dir/checkpoints`` by epoch (other names ignored)."""
    d = _checkpoint_dir(out_dir)
    found = [
        (int(p.stem[6:]), p)
        for p in (d.glob("epoch_*.pt") if d.is_dir() else [])
        if p.stem[6:].isascii() and p.stem[6:].isdigit()
    ]
    return [p for _, p in sorted(found)]


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """Path of the checkpoint with the highest epoch in ``out_dir/checkpoints``, or None."""
    cks = _checkpoints(Path(out_dir))
    return cks[-1] if cks else None


def _config_dict(cfg: TrainConfig) -> dict[str, Any]:
    d = asdict(cfg)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def save_checkpoint(
    path: Path,
    *,
    cfg: TrainConfig,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    epoch: int,
    history: dict[str, list[float]],
    data: dict[str, Any],
    weights_extra: dict[str, Any] | None = None,
) -> None:
    """Write one training checkpoint (atomic rename).

    ``weights_extra`` (e.g. ``train_cable_width_px``) is what the exported json will add;
    :meth:`~cableroute.perception.segmenter.Segmenter.from_checkpoint` reads it too.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save(
        {
            "format_version": CHECKPOINT_FORMAT_VERSION,
            "config": _config_dict(cfg),
            "arch": cfg.arch(),
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "epoch": epoch,
            "history": history,
            "data": data,
            "weights_extra": dict(weights_extra or {}),
        },
        tmp,
    )
    os.replace(tmp, path)


_CHECKPOINT_KEYS = ("config", "model", "optimizer", "epoch", "history")
"""Keys a training checkpoint must hold to be resumed."""


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a training checkpoint; raises PerceptionError if unreadable, of another version,
    or without one of :data:`_CHECKPOINT_KEYS`."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is a bad file
        text = str(exc).strip()
        why = text.splitlines()[0][:200] if text else "empty or cut short"
        raise PerceptionError(
            f"cannot read checkpoint {path}: {type(exc).__name__}: {why}"
        ) from exc
    if not isinstance(ck, dict) or ck.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise PerceptionError(
            f"{path}: not a cableroute segmentation checkpoint (format_version 1)"
        )
    missing = [k for k in _CHECKPOINT_KEYS if k not in ck]
    if missing or not isinstance(ck["config"], dict) or not isinstance(ck["history"], dict):
        raise PerceptionError(
            f"{path}: an incomplete segmentation checkpoint (missing or malformed: "
            f"{', '.join(missing) or 'config, history'})"
        )
    return ck


def _resumable_checkpoint(out_dir: Path) -> tuple[Path, dict[str, Any]] | None:
    """The newest checkpoint in ``out_dir/checkpoints`` that can be read, naming on stderr each
    newer one skipped as damaged (it stays; the epoch it holds is trained again and saved over
    it); None when there is none."""
    import sys

    for path in reversed(_checkpoints(out_dir)):
        try:
            return path, load_checkpoint(path)
        except PerceptionError as exc:
            print(f"skipping damaged checkpoint: {exc}", file=sys.stderr)
    return None


def export_weights(
    out_dir: str | Path,
    model: UNet,
    *,
    image_size: tuple[int, int],
    val_iou: float,
    train_command: str,
    data: dict[str, Any],
    extra: dict[str, Any] | None = None,
    name: str = WEIGHTS_NAME,
    half: bool = True,
) -> tuple[Path, Path]:
    """Write ``<name>.pt`` (state dict) and ``<name>.json`` (config with SHA-256).

    With ``half`` (default) the floating-point tensors are stored as float16, which halves
    the file; they are cast back to float32 when loaded (``load_state_dict`` copies into
    the float32 model), and the outputs differ from float32 weights by rounding only.

    The json holds ``format_version``, ``architecture`` (U-Net arguments), ``input_size``
    (height, width), ``input`` (what the net expects), ``threshold``, ``train_command``,
    ``data`` (description of the training set), ``val_iou``, ``sha256`` of the ``.pt`` file
    and the torch / cableroute versions.

    Returns:
        ``(weights_path, config_path)``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wpath, cpath = out / f"{name}.pt", out / f"{name}.json"
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    torch.save(state, wpath)
    cfg = {
        "format_version": WEIGHTS_FORMAT_VERSION,
        "architecture": model.arch_config(),
        "input_size": [int(image_size[0]), int(image_size[1])],
        "input": "RGB float in [0, 1], (B, 3, H, W), resized to input_size with INTER_AREA",
        "output": "logits (B, 1, H, W); sigmoid > threshold = cable",
        "threshold": 0.5,
        "train_command": train_command,
        "data": data,
        "val_iou": None if not np.isfinite(val_iou) else float(val_iou),
        "weights_file": wpath.name,
        "weights_dtype": "float16" if half else "float32",
        "sha256": sha256_file(wpath),
        "torch_version": torch.__version__,
        "cableroute_version": cableroute.__version__,
        **(extra or {}),
    }
    cpath.write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    return wpath, cpath


# --------------------------------------------------------------------------- training loop


def _data_description(data_dir: Path, n_train: int, n_val: int, repeats: int) -> dict[str, Any]:
    meta = read_meta(data_dir)
    desc = {
        "path": data_dir.name,  # the folder's name only: no machine-local path in a json
        "source": meta.get("source"),
        "format_version": meta.get("format_version"),
        "counts": meta.get("counts"),
        "seeds": meta.get("seeds"),
        "color_filter": meta.get("color_filter"),
        "n_train": n_train,
        "n_val": n_val,
        "repeats": repeats,
    }
    for key in ("generator", "labels", "labeller"):
        if key in meta:
            desc[key] = meta[key]
    return desc


def resolve_init(
    init: str | Path,
) -> tuple[dict[str, Any], dict[str, torch.Tensor], str, tuple[float, float]]:
    """Architecture, state dict, short name and trained cable widths of starting weights.

    Args:
        init: ``"shipped"`` (the packaged weights), or a path to exported weights (``.pt``
            with its ``.json``) or to a training checkpoint.

    Raises:
        PerceptionError: the weights cannot be found or read.
    """
    from cableroute.perception.segmenter import Segmenter

    seg = Segmenter.default() if str(init) == "shipped" else Segmenter.from_checkpoint(init)
    state = {k: v.detach().clone() for k, v in seg.model.state_dict().items()}
    name = "shipped" if str(init) == "shipped" else Path(init).name
    return seg.model.arch_config(), state, name, seg.train_width_range


def train_segmentation(
    data_dir: str | Path | Sequence[str | Path],
    out_dir: str | Path,
    *,
    epochs: int = 10,
    batch_size: int = 4,
    lr: float = 5e-3,
    image_size: tuple[int, int] = (240, 320),
    seed: int = 0,
    base: int = 8,
    depth: int = 4,
    val_fraction: float = 0.1,
    dice_weight: float = 1.0,
    crop: tuple[int, int] | None = None,
    scale_range: tuple[float, float] = (1.0, 1.0),
    unshuffle: int = 1,
    repeats: int | Sequence[int] = 1,
    cable_bias: float = 0.8,
    p_recolor: float = 0.8,
    p_background: float = 0.6,
    p_hue: float = 0.0,
    decoder_convs: int = 2,
    init: str | Path = "scratch",
    backgrounds: Sequence[Any] | None = None,
    weights_extra: dict[str, Any] | None = None,
    resume: bool = True,
    progress: bool = True,
    num_workers: int = 0,
    threads: int = 2,
    command: str | None = None,
) -> TrainReport:
    """Train the U-Net on one or several data set folders (see
    :mod:`~cableroute.training.segmentation.data`).

    Every epoch writes ``out_dir/checkpoints/epoch_NNN.pt``; with ``resume`` the latest one
    is loaded and training continues from its epoch up to ``epochs`` (its config must match,
    except ``epochs``). At the end ``out_dir/unet_seg.pt`` and ``unet_seg.json`` are written
    (:func:`export_weights`). Model initialisation, split, shuffling and augmentation are
    seeded by ``seed``; the global torch RNG is left as it was.

    Args:
        data_dir: data set folder(s) with ``frames/``, ``masks/`` and ``meta.json``.
        out_dir: output folder.
        epochs: total epochs (including resumed ones).
        batch_size: images per step.
        lr: Adam learning rate (cosine-decayed to 5 % over ``epochs``).
        image_size: (height, width) of the network input for recorded frames, px
            (domain-randomised folders keep their own frame size).
        seed: seed of the run.
        base, depth: U-Net width and depth (ignored with ``init`` weights: theirs are used).
        val_fraction: held-out fraction of each folder's frames for validation IoU.
        dice_weight: weight of the Dice term.
        crop: (height, width) of random training crops of recorded frames, biased towards the
            cable; None trains on whole frames. Validation always runs on whole frames.
        scale_range: (min, max) random rescaling of the crops (< 1: thinner cables).
        unshuffle: space-to-depth factor of the U-Net stem (full-resolution input and output
            at the cost of a net at 1/unshuffle resolution).
        repeats: passes over the training frames per epoch, one number or one per folder.
        cable_bias: probability that a training crop is centred on the cable (the rest are
            anywhere, so table edges and clutter are seen as background too).
        p_recolor, p_background, p_hue: probabilities of recolouring the cable, replacing
            the background and rotating the cable's hue (recorded frames only).
        decoder_convs: conv layers per decoder level (1 or 2).
        init: ``"scratch"``, ``"shipped"`` or a path to weights / a checkpoint to start from.
        backgrounds: optional (h, w, 3) uint8 RGB images for background replacement (e.g.
            the empty table of a user's recording).
        weights_extra: extra keys for the exported json (e.g. ``train_cable_width_px``).
        resume: continue from the latest checkpoint in ``out_dir`` if there is one.
        progress: show tqdm progress bars.
        num_workers: DataLoader worker processes (augmentation runs there).
        threads: torch intra-op threads (at most this many cores are used for the maths).
        command: the command line to record in ``unet_seg.json``; default: this call.

    Returns:
        A :class:`TrainReport`.

    Raises:
        PerceptionError: bad data folder, or a checkpoint whose config differs.
    """
    t_start = time.perf_counter()
    dirs = [Path(data_dir)] if isinstance(data_dir, (str, Path)) else [Path(d) for d in data_dir]
    if not dirs:
        raise PerceptionError("train_segmentation needs at least one data folder")
    reps = [int(repeats)] * len(dirs) if isinstance(repeats, int) else [int(r) for r in repeats]
    if len(reps) != len(dirs) or min(reps) < 1:
        raise PerceptionError(f"repeats must be >= 1, one per data folder, got {repeats}")
    init_state = None
    init_name = "scratch"
    extra = dict(weights_extra or {})
    if str(init) != "scratch":
        arch, init_state, init_name, widths = resolve_init(init)
        extra.setdefault("train_cable_width_px", list(widths))
        base, depth = int(arch["base"]), int(arch["depth"])
        unshuffle = int(arch.get("unshuffle", 1))
        decoder_convs = int(arch.get("decoder_convs", 2))
    cfg = TrainConfig(
        epochs=int(epochs),
        batch_size=int(batch_size),
        lr=float(lr),
        image_size=(int(image_size[0]), int(image_size[1])),
        seed=int(seed),
        base=int(base),
        depth=int(depth),
        val_fraction=float(val_fraction),
        dice_weight=float(dice_weight),
        crop=None if crop is None else (int(crop[0]), int(crop[1])),
        scale_range=(float(scale_range[0]), float(scale_range[1])),
        unshuffle=int(unshuffle),
        repeats=reps[0],
        cable_bias=float(cable_bias),
        p_recolor=float(p_recolor),
        p_background=float(p_background),
        p_hue=float(p_hue),
        decoder_convs=int(decoder_convs),
        data_repeats=tuple(reps),
        init=init_name,
    )
    if cfg.epochs < 0 or cfg.batch_size < 1:
        raise PerceptionError(
            f"epochs must be >= 0 and batch_size >= 1, got {epochs}, {batch_size}"
        )
    old_threads = torch.get_num_threads()
    torch.set_num_threads(max(1, min(int(threads), os.cpu_count() or 1)))
    try:
        return _train(
            cfg,
            dirs,
            Path(out_dir),
            resume=resume,
            progress=progress,
            num_workers=num_workers,
            command=command,
            t_start=t_start,
            init_state=init_state,
            backgrounds=backgrounds,
            weights_extra=extra,
        )
    finally:
        torch.set_num_threads(old_threads)


def _folder_datasets(
    cfg: TrainConfig,
    folder: Path,
    repeats: int,
    seed: int,
    backgrounds: Sequence[Any] | None,
) -> tuple[SegmentationDataset, SegmentationDataset | None, dict[str, Any]]:
    """Training and validation data sets of one folder, and its description."""
    meta = read_meta(folder)
    pairs = sorted(set(frame_indices(folder)) & set(frame_indices(folder, "masks")))
    if len(pairs) < 2:
        raise PerceptionError(f"{folder}: need at least 2 frame/mask pairs, found {len(pairs)}")
    train_idx, val_idx = split_indices(pairs, cfg.val_fraction, cfg.seed)
    if meta.get("source") == DOMAIN_RANDOM_SOURCE:
        # generated at the training size already, with exact labels and any colour: no
        # crop, recolouring or new background, only the geometric and pixel augmentations
        size = tuple(int(v) for v in meta.get("frame_size", cfg.crop or cfg.image_size))
        if size != tuple(cfg.crop or cfg.image_size):
            raise PerceptionError(
                f"{folder}: domain-random frames are {size[0]}x{size[1]}, but the training "
                f"samples are {tuple(cfg.crop or cfg.image_size)}; generate them at the crop size"
            )
        kw: dict[str, Any] = dict(image_size=size, p_recolor=0.0, p_background=0.0)
        val_size = size
    else:
        kw = dict(
            image_size=cfg.image_size,
            crop=cfg.crop,
            scale_range=cfg.scale_range,
            cable_bias=cfg.cable_bias,
            p_recolor=cfg.p_recolor,
            p_background=cfg.p_background,
            p_hue=cfg.p_hue,
            backgrounds=backgrounds,
        )
        val_size = cfg.image_size
    train_ds = SegmentationDataset(folder, train_idx, seed=seed, repeats=repeats, **kw)
    val_ds = (
        SegmentationDataset(folder, val_idx, image_size=val_size, augment=False)
        if val_idx
        else None
    )
    return train_ds, val_ds, _data_description(folder, len(train_idx), len(val_idx), repeats)


class _Mixture(ConcatDataset):
    """Several :class:`SegmentationDataset` s as one, with a shared epoch."""

    def set_epoch(self, epoch: int) -> None:
        for d in self.datasets:
            d.set_epoch(epoch)


def _train(
    cfg: TrainConfig,
    dirs: list[Path],
    out_dir: Path,
    *,
    resume: bool,
    progress: bool,
    num_workers: int,
    command: str | None,
    t_start: float,
    init_state: dict[str, torch.Tensor] | None,
    backgrounds: Sequence[Any] | None,
    weights_extra: dict[str, Any] | None,
) -> TrainReport:
    from tqdm.auto import tqdm

    parts = [
        _folder_datasets(cfg, d, r, cfg.seed + 1_000 * k, backgrounds)
        for k, (d, r) in enumerate(zip(dirs, cfg.data_repeats, strict=True))
    ]
    # sources of the same kind may crop to different sizes: batches must share one size
    train_ds = _Mixture([p[0] for p in parts])
    val_sets = [(p[2]["path"], p[1]) for p in parts if p[1] is not None]
    descs = [p[2] for p in parts]
    n_train = sum(d["n_train"] for d in descs)
    n_val = sum(d["n_val"] for d in descs)
    data: dict[str, Any] = descs[0] if len(descs) == 1 else {"sources": descs}
    data = {**data, "n_train": n_train, "n_val": n_val}
    weights_extra = dict(weights_extra or {})
    gen_widths = [d["generator"]["width_px"] for d in descs if "generator" in d]
    if gen_widths and "train_cable_width_px" not in weights_extra:
        weights_extra["train_cable_width_px"] = [
            min(w[0] for w in gen_widths),
            max(w[1] for w in gen_widths),
        ]

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        model = build_unet(cfg.arch())
    if init_state is not None:
        model.load_state_dict(init_state)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    history: dict[str, list[float]] = {"train_loss": [], "val_iou": [], "seconds": []}
    start_epoch = 0
    found = _resumable_checkpoint(Path(out_dir)) if resume else None
    ck_path: Path | None = None
    if found is not None:
        ck_path, ck = found
        old = {k: v for k, v in ck["config"].items() if k != "epochs"}
        new = {k: v for k, v in _config_dict(cfg).items() if k != "epochs"}
        defaults = _config_dict(TrainConfig())  # keys added since the checkpoint was made
        old = {**{k: defaults[k] for k in new if k not in old and k in defaults}, **old}
        if old != new:
            diff = {k: (old.get(k), new.get(k)) for k in new if old.get(k) != new.get(k)}
            raise PerceptionError(
                f"checkpoint {ck_path} was made with another config {diff}; "
                "use another out_dir or resume=False (--no-resume)"
            )
        model.load_state_dict(ck["model"])
        optimizer.load_state_dict(ck["optimizer"])
        start_epoch = int(ck["epoch"])
        history = {k: list(v) for k, v in ck["history"].items()}

    def lr_at(epoch: int) -> float:
        if cfg.epochs <= 1:
            return cfg.lr
        return float(cfg.lr * (0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * epoch / (cfg.epochs - 1)))))

    val_loaders = [
        (name, DataLoader(ds, batch_size=1 if len(val_sets) > 1 else cfg.batch_size))
        for name, ds in val_sets
    ]

    def validate() -> tuple[float, dict[str, float]]:
        model.eval()
        inter = union = 0
        per: dict[str, float] = {}
        with torch.inference_mode():
            for name, loader in val_loaders:
                i_s = u_s = 0
                for x, y in loader:
                    i, u = iou_counts(model(x), y)
                    i_s, u_s = i_s + i, u_s + u
                per[name] = i_s / u_s if u_s else 1.0
                inter, union = inter + i_s, union + u_s
        return (inter / union if union else float("nan")) if val_loaders else float("nan"), per

    epoch_times: list[float] = []
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        for g in optimizer.param_groups:
            g["lr"] = lr_at(epoch)
        train_ds.set_epoch(epoch)
        loader = DataLoader(
            train_ds,
            batch_size=cfg.batch_size,
            shuffle=True,
            num_workers=num_workers,
            generator=torch.Generator().manual_seed(cfg.seed * 100_003 + epoch),
            drop_last=len(train_ds) > cfg.batch_size,
            persistent_workers=False,
        )
        model.train()
        total, count = 0.0, 0
        bar = tqdm(
            loader, desc=f"epoch {epoch + 1}/{cfg.epochs}", disable=not progress, leave=False
        )
        for x, y in bar:
            optimizer.zero_grad(set_to_none=True)
            loss = bce_dice_loss(model(x), y, dice_weight=cfg.dice_weight)
            loss.backward()
            optimizer.step()
            total += loss.item() * x.shape[0]
            count += x.shape[0]
            bar.set_postfix(loss=f"{total / count:.4f}")
        train_loss = total / max(count, 1)
        val_iou, per = validate()
        dt = time.perf_counter() - t0
        epoch_times.append(dt)
        history["train_loss"].append(train_loss)
        history["val_iou"].append(val_iou)
        history["seconds"].append(dt)
        for name, v in per.items():
            history.setdefault(f"val_iou:{name}", []).append(v)
        if progress:
            parts_txt = "  ".join(f"{k} {v:.3f}" for k, v in per.items()) if len(per) > 1 else ""
            tqdm.write(
                f"epoch {epoch + 1}/{cfg.epochs}: loss {train_loss:.4f}  val IoU {val_iou:.3f}"
                f"  {parts_txt}  {dt:.1f} s"
            )
        ck_path = _checkpoint_dir(out_dir) / f"epoch_{epoch + 1:03d}.pt"
        save_checkpoint(
            ck_path,
            cfg=cfg,
            model=model,
            optimizer=optimizer,
            epoch=epoch + 1,
            history=history,
            data=data,
            weights_extra=weights_extra,
        )
    if ck_path is None:  # epochs == 0 and nothing to resume: still leave a checkpoint
        ck_path = _checkpoint_dir(out_dir) / "epoch_000.pt"
        save_checkpoint(
            ck_path,
            cfg=cfg,
            model=model,
            optimizer=optimizer,
            epoch=0,
            history=history,
            data=data,
            weights_extra=weights_extra,
        )

    if command is None:
        command = f"train_segmentation({[d.name for d in dirs]!r}, ..., {_config_dict(cfg)!r})"
    final_iou = history["val_iou"][-1] if history["val_iou"] else float("nan")
    wpath, cpath = export_weights(
        out_dir,
        model,
        image_size=cfg.image_size,
        val_iou=final_iou,
        train_command=command,
        data=data,
        extra={
            "train_config": _config_dict(cfg),
            "epochs_done": len(history["train_loss"]),
            "val_iou_per_source": {
                k.split(":", 1)[1]: v[-1] for k, v in history.items() if k.startswith("val_iou:")
            },
            **weights_extra,
        },
    )
    return TrainReport(
        weights_path=wpath,
        config_path=cpath,
        checkpoint_path=ck_path,
        start_epoch=start_epoch,
        epochs=len(history["train_loss"]),
        train_loss=tuple(history["train_loss"]),
        val_iou=tuple(history["val_iou"]),
        seconds=time.perf_counter() - t_start,
        seconds_per_epoch=float(np.mean(epoch_times)) if epoch_times else float("nan"),
        n_train=n_train,
        n_val=n_val,
        history=history,
    )
