"""Labels, losses, decoding and the training loop of the learned primitives.

``train_primitives(data_dir, out_dir, model="heatmap"|"regression")`` trains one network for the
three primitives on a demonstration folder (:mod:`~cableroute.training.primitives.dataset`):

* split: 15 % of the annotator *seeds* go to validation (a seed's stretch and cross/insert
  demonstrations stay together), drawn with ``np.random.default_rng(seed)``;
* every epoch re-augments every training demonstration (:func:`augment.random_augment`) and
  renders its canvas; validation demonstrations are not augmented;
* heatmap labels: a Gaussian (sigma :data:`LABEL_SIGMA_PX` px) normalised to sum 1 on the pick
  and on the place pixel; loss: cross-entropy between it and the softmax over the pixels;
* regression labels: pick and place divided by half the canvas extent; loss: smooth L1;
* checkpoint ``out_dir/checkpoint.pt`` after every epoch (config, data fingerprint, weights,
  optimiser, epoch, history); ``resume=True`` continues from it when its config and its data
  (:func:`data_fingerprint`) match, and says so on stderr when it starts afresh instead; the
  JSON records ``resumed_from_epoch``;
* ``init``: a run starts from random weights, the shipped ones or a weights folder's
  (fine-tuning on new demonstrations: the original demonstrations need not be at hand);
* final ``out_dir/<model>.pt`` (state dict, float32) and ``out_dir/<model>.json`` (format
  version, architecture, canvas, data description, command, validation errors in cm, SHA-256
  of the ``.pt``).
"""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from cableroute.core.checksums import sha256_file  # noqa: F401  (re-exported)
from cableroute.core.errors import PrimitiveError
from cableroute.primitives.learned.canvas import (
    CHANNELS,
    DEFAULT_EXTENT,
    DEFAULT_SIZE,
    FRAMES,
    CanvasFrame,
    make_frame,
    render_canvas_arrays,
    size_problem,
    table_to_pixel,
)
from cableroute.primitives.learned.decode import (
    FAR_OFF_DISTANCE,
    FAR_OFF_MIN_PEAK,
    decode_heatmaps,
    decode_regression,
)
from cableroute.primitives.learned.models import build_model
from cableroute.training.primitives.augment import (
    AugmentConfig,
    StateSample,
    map_points,
    random_augment,
)
from cableroute.training.primitives.dataset import (
    LABEL_CHOICES,
    Demo,
    choose_label,
    load_dataset,
    read_meta,
)

WEIGHTS_FORMAT_VERSION = 1
LABEL_SIGMA_PX = 1.0
DEFAULT_LR = {"heatmap": 2e-3, "regression": 5e-4}
"""Per-model default learning rates (the regression net collapses to the mean at 2e-3)."""
MODEL_KWARGS: dict[str, dict[str, int]] = {
    "heatmap": {"width": 16},
    "regression": {"width": 16, "hidden": 64},
}


# ------------------------------------------------------------------ samples
def demo_to_sample(demo: Demo) -> StateSample:
    """The state and label of a demonstration."""
    return StateSample(
        nodes=demo.nodes,
        fixtures=demo.fixtures,
        target_index=demo.target_index,
        target_sign=demo.target_sign,
        kind=demo.kind,
        holder_xy=demo.holder_xy,
        pick=demo.pick,
        place=demo.place,
    )


def sample_frame(sample: StateSample, frame: str) -> CanvasFrame:
    """The canvas frame of a sample: ``"table"`` or ``"target"``
    (:func:`~cableroute.primitives.learned.canvas.target_frame`)."""
    target = np.asarray(sample.fixtures, dtype=np.float64)[int(sample.target_index)]
    return make_frame(frame, sample.nodes, target, int(sample.target_sign))


def localize(sample: StateSample, frame: CanvasFrame) -> StateSample:
    """The sample (state and labels) expressed in ``frame``."""
    return map_points(sample, frame.to_local, -1 if frame.mirrored else 1)


def sample_canvas(
    sample: StateSample, size: int = DEFAULT_SIZE, extent: float = DEFAULT_EXTENT
) -> NDArray[np.float32]:
    """(C, size, size) canvas of a sample (the same renderer the policies use)."""
    return render_canvas_arrays(
        sample.nodes,
        sample.fixtures,
        sample.target_index,
        sample.target_sign,
        sample.kind,
        sample.holder_xy,
        size=size,
        extent=extent,
    )


def heatmap_target(
    xy: NDArray[np.float64], size: int, extent: float, sigma: float = LABEL_SIGMA_PX
) -> NDArray[np.float32]:
    """(size, size) Gaussian around the pixel of ``xy`` (continuous position), summing to 1."""
    r, c = table_to_pixel(np.asarray(xy, dtype=np.float64), size, extent)
    g = np.arange(size, dtype=np.float64)
    h = np.exp(-((g[:, None] - r) ** 2 + (g[None, :] - c) ** 2) / (2 * sigma**2))
    total = h.sum()
    if total < 1e-12:  # label off the canvas: nearest border pixel
        h = np.zeros((size, size))
        h[int(np.clip(round(r), 0, size - 1)), int(np.clip(round(c), 0, size - 1))] = 1.0
        total = 1.0
    return (h / total).astype(np.float32)


def heatmap_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the pixel softmax against target distributions.

    Args:
        logits: (B, 2, H, W).
        target: (B, 2, H, W), each (b, k) map summing to 1.
    """
    logp = torch.log_softmax(logits.flatten(2), dim=-1)
    return -(target.flatten(2) * logp).sum(-1).mean()


# ------------------------------------------------------------------- config
@dataclass(frozen=True)
class TrainConfig:
    """Options of one training run (stored in checkpoints and the weights' JSON)."""

    model: str = "heatmap"
    epochs: int = 40
    batch_size: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    val_fraction: float = 0.15
    size: int = DEFAULT_SIZE
    extent: float = DEFAULT_EXTENT
    threads: int = 1
    labels: str = "rule-first"
    frame: str = "target"
    init: str = "scratch"
    """The starting weights: ``scratch`` (random), ``shipped`` or a weights folder's name."""


def split_seeds(seeds: list[int], fraction: float, seed: int) -> set[int]:
    """Validation seeds: ``round(fraction * n)`` of the unique seeds, at least 1 when n >= 2."""
    uniq = sorted(set(seeds))
    n_val = max(int(round(fraction * len(uniq))), 1 if len(uniq) >= 2 else 0)
    rng = np.random.default_rng(seed)
    return {int(s) for s in rng.choice(uniq, size=n_val, replace=False)} if n_val else set()


def _batch(samples: list[StateSample], cfg: TrainConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Canvases and labels of samples, both in the configured canvas frame."""
    samples = [localize(s, sample_frame(s, cfg.frame)) for s in samples]
    x = np.stack([sample_canvas(s, cfg.size, cfg.extent) for s in samples])
    if cfg.model == "heatmap":
        y = np.stack(
            [
                np.stack(
                    [
                        heatmap_target(s.pick, cfg.size, cfg.extent),
                        heatmap_target(s.place, cfg.size, cfg.extent),
                    ]
                )
                for s in samples
            ]
        )
    else:
        y = np.stack(
            [np.concatenate([s.pick, s.place]) / (cfg.extent / 2.0) for s in samples]
        ).astype(np.float32)
    return torch.from_numpy(x), torch.from_numpy(y)


def _loss(model: nn.Module, x: torch.Tensor, y: torch.Tensor, cfg: TrainConfig) -> torch.Tensor:
    out = model(x)
    if cfg.model == "heatmap":
        return heatmap_loss(out, y)
    return nn.functional.smooth_l1_loss(out, y, beta=0.05)


def predict(
    model: nn.Module, samples: list[StateSample], cfg: TrainConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M, 2) pick and (M, 2) place predictions of a model, table frame, m."""
    model.eval()
    picks, places = [], []
    with torch.no_grad():
        for i in range(0, len(samples), 64):
            chunk = samples[i : i + 64]
            x, _ = _batch(chunk, cfg)
            out = model(x)
            for o, s in zip(out, chunk, strict=True):
                if cfg.model == "heatmap":
                    d = decode_heatmaps(o, cfg.size, cfg.extent)
                    pk, pl = d.pick, d.place
                else:
                    pk, pl = decode_regression(o, cfg.extent)
                frame = sample_frame(s, cfg.frame)
                picks.append(frame.to_table(pk))
                places.append(frame.to_table(pl))
    return np.array(picks).reshape(-1, 2), np.array(places).reshape(-1, 2)


def errors_cm(model: nn.Module, samples: list[StateSample], cfg: TrainConfig) -> dict[str, Any]:
    """Mean / 90th-percentile pick and place errors (cm), overall and per primitive."""
    if not samples:
        return {}
    pk, pl = predict(model, samples, cfg)
    e_pick = 100 * np.linalg.norm(pk - np.array([s.pick for s in samples]), axis=1)
    e_place = 100 * np.linalg.norm(pl - np.array([s.place for s in samples]), axis=1)
    kinds = np.array([s.kind for s in samples])
    out: dict[str, Any] = {"n": len(samples)}
    for name, mask in [("all", np.ones(len(samples), bool))] + [
        (k, kinds == k) for k in ("stretch", "cross", "insert")
    ]:
        if mask.any():
            out[name] = {
                "n": int(mask.sum()),
                "pick_mean": round(float(e_pick[mask].mean()), 2),
                "pick_p90": round(float(np.percentile(e_pick[mask], 90)), 2),
                "place_mean": round(float(e_place[mask].mean()), 2),
                "place_p90": round(float(np.percentile(e_place[mask], 90)), 2),
            }
    return out


# --------------------------------------------------------------------- loop
def load_training_demos(
    data_dirs: str | Path | Sequence[str | Path],
) -> tuple[list[Demo], list[dict[str, Any]]]:
    """The valid demonstrations and the ``meta.json`` of one or several dataset folders.

    Raises:
        PrimitiveError: a folder is not a dataset, or two folders hold the same seed (the same
            scenario twice would leak between the training and validation splits).
    """
    dirs = [data_dirs] if isinstance(data_dirs, (str, Path)) else list(data_dirs)
    demos: list[Demo] = []
    metas: list[dict[str, Any]] = []
    owner: dict[int, str] = {}
    for folder in dirs:
        metas.append(read_meta(folder))
        found = load_dataset(folder, valid_only=True)
        for seed in sorted({d.seed for d in found}):
            if seed in owner:
                raise PrimitiveError(
                    f"seed {seed} is in both {owner[seed]} and {folder}: annotate disjoint "
                    "seed ranges (cableroute annotate --seeds START:END)"
                )
            owner[seed] = str(folder)
        demos += found
    return demos, metas


def train_primitives(
    data_dir: str | Path | Sequence[str | Path],
    out_dir: str | Path,
    *,
    model: str = "heatmap",
    epochs: int = 40,
    batch_size: int = 32,
    lr: float | None = None,
    seed: int = 0,
    resume: bool = True,
    progress: bool = True,
    threads: int = 1,
    labels: str = "rule-first",
    size: int = DEFAULT_SIZE,
    frame: str = "target",
    init: str | Path | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Train one primitive network on a demonstration folder (module doc).

    Args:
        data_dir: dataset folder written by the annotator, or several with disjoint seeds.
        out_dir: where the checkpoint and the final weights go.
        model: ``"heatmap"`` or ``"regression"``.
        epochs, batch_size, lr: optimisation (AdamW, cosine learning-rate decay); ``lr=None``:
            :data:`DEFAULT_LR` of the model.
        seed: split, initialisation and augmentation seed.
        resume: continue from ``out_dir/checkpoint.pt`` when its config matches.
        progress: tqdm progress bar.
        threads: torch CPU threads.
        labels: which candidate is the label (:func:`~cableroute.training.primitives.dataset.choose_label`).
        size: canvas side, px (a multiple of 4; the canvas always covers ``DEFAULT_EXTENT``).
        frame: canvas frame, ``"target"`` (default) or ``"table"`` (:func:`sample_frame`).
        init: the weights to start from: None or ``"scratch"`` (random initialisation),
            ``"shipped"`` (the package's) or a folder holding ``<model>.pt`` and its JSON
            (fine-tuning on new demonstrations; their canvas must be ``size`` and ``frame``).
        command: the command line to record (default ``sys.argv``).

    Returns:
        The weights' JSON description (also written to ``out_dir/<model>.json``).

    Raises:
        PrimitiveError: unknown model, or no usable demonstrations.
    """
    from tqdm import tqdm

    if model not in MODEL_KWARGS:
        raise PrimitiveError(f"unknown model {model!r}; use heatmap or regression")
    lr = DEFAULT_LR[model] if lr is None else float(lr)
    if labels not in LABEL_CHOICES:
        raise PrimitiveError(f"unknown label choice {labels!r}; use one of {LABEL_CHOICES}")
    start, init_desc = _initial_weights(model, init)
    cfg = TrainConfig(
        model=model,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        seed=seed,
        threads=threads,
        labels=labels,
        size=int(size),
        frame=frame,
        init="scratch" if start is None else _init_name(init),
    )
    if frame not in FRAMES:
        raise PrimitiveError(f"unknown canvas frame {frame!r}; use one of {FRAMES}")
    problem = size_problem(cfg.size)
    if problem:
        raise PrimitiveError(f"canvas size {problem}")
    if init_desc:
        _check_init_canvas(init_desc, cfg)
    torch.set_num_threads(max(1, threads))
    demos, metas = load_training_demos(data_dir)
    demos = [choose_label(d, labels) for d in demos]
    if len(demos) < 2:
        where = (
            ", ".join(str(d) for d in data_dir) if isinstance(data_dir, list | tuple) else data_dir
        )
        raise PrimitiveError(f"{where}: {len(demos)} valid demonstrations; need at least 2")
    val_seeds = split_seeds([d.seed for d in demos], cfg.val_fraction, seed)
    train = [demo_to_sample(d) for d in demos if d.seed not in val_seeds]
    val = [demo_to_sample(d) for d in demos if d.seed in val_seeds]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)  # torch's generator: initialisation and shuffling of this run only
    net = build_model(model, len(CHANNELS), **MODEL_KWARGS[model])
    if start is not None:
        net.load_state_dict(start)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    ckpt_path = out / "checkpoint.pt"
    fingerprint = data_fingerprint(demos)
    start_epoch, history = 0, []
    if resume and ckpt_path.is_file():
        ck, why = _read_checkpoint(ckpt_path)
        if ck is not None and ck.get("config") == asdict(cfg):
            why = (
                ""
                if ck.get("data_fingerprint") == fingerprint
                else "made with other demonstrations"
            )
        elif ck is not None:
            why = "made with other options"
        if not why:
            fresh = [copy.deepcopy(x.state_dict()) for x in (net, opt, sched)]
            try:
                net.load_state_dict(ck["model"])
                opt.load_state_dict(ck["optimizer"])
                sched.load_state_dict(ck["scheduler"])
                start_epoch, history = int(ck["epoch"]), list(ck["history"])
            except (KeyError, TypeError, ValueError, RuntimeError) as exc:
                for x, state in zip((net, opt, sched), fresh, strict=True):
                    x.load_state_dict(state)  # a partly loaded state is not this run's start
                start_epoch, history = 0, []
                why = f"unusable ({type(exc).__name__}: {_first_line(exc)})"
        if why:
            print(f"{ckpt_path}: {why}; training {model} afresh", file=sys.stderr)
    aug = AugmentConfig()
    t0 = time.perf_counter()
    bar = tqdm(
        range(start_epoch, epochs), desc=f"train {model}", disable=not progress, unit="epoch"
    )
    for epoch in bar:
        rng = np.random.default_rng([seed, epoch])
        net.train()
        order = rng.permutation(len(train))
        total, count = 0.0, 0
        for i in range(0, len(order), batch_size):
            batch = [random_augment(train[j], rng, aug) for j in order[i : i + batch_size]]
            x, y = _batch(batch, cfg)
            loss = _loss(net, x, y, cfg)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(batch)
            count += len(batch)
        sched.step()
        entry: dict[str, Any] = {"epoch": epoch + 1, "train_loss": total / max(count, 1)}
        if val and (epoch + 1 == epochs or (epoch + 1) % 5 == 0):
            err = errors_cm(net, val, cfg)["all"]
            entry.update(val_pick_cm=err["pick_mean"], val_place_cm=err["place_mean"])
        history.append(entry)
        bar.set_postfix({k: round(v, 3) for k, v in entry.items() if k != "epoch"})
        tmp = ckpt_path.with_name(ckpt_path.name + ".tmp")
        torch.save(
            {
                "config": asdict(cfg),
                "data_fingerprint": fingerprint,
                "model": net.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "epoch": epoch + 1,
                "history": history,
            },
            tmp,
        )
        os.replace(tmp, ckpt_path)  # a run killed while saving keeps the last checkpoint
    bar.close()
    weights = out / f"{model}.pt"
    torch.save({k: v.float() for k, v in net.state_dict().items()}, weights)
    kinds = [d.kind for d in demos]
    desc = {
        "format_version": WEIGHTS_FORMAT_VERSION,
        "architecture": model,
        "model_kwargs": MODEL_KWARGS[model],
        "in_channels": len(CHANNELS),
        "canvas": {
            "size": cfg.size,
            "extent": cfg.extent,
            "channels": list(CHANNELS),
            "frame": cfg.frame,
        },
        "train_config": asdict(cfg),
        "data": {
            # folder names only: the JSON ships with the weights, a machine's paths do not
            "folders": [
                Path(p).name
                for p in ([data_dir] if isinstance(data_dir, (str, Path)) else data_dir)
            ],
            "annotator": [m.get("annotator") for m in metas],
            "demonstrations": {k: kinds.count(k) for k in ("stretch", "cross", "insert")},
            "train": len(train),
            "val": len(val),
            "val_seeds": sorted(val_seeds),
            "fingerprint": fingerprint,
        },
        "resumed_from_epoch": start_epoch,
        "init": {"from": cfg.init, "sha256": init_desc.get("sha256")} if init_desc else None,
        "command": command if command is not None else portable_command(sys.argv),
        "val_errors_cm": errors_cm(net, val, cfg) if val else {},
        "train_errors_cm": errors_cm(net, train, cfg),
        "history": history,
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "far_off": {"min_peak": FAR_OFF_MIN_PEAK, "max_pick_distance": FAR_OFF_DISTANCE},
        "weights_file": weights.name,
        "sha256": sha256_file(weights),
    }
    (out / f"{model}.json").write_text(json.dumps(desc, indent=2))
    return desc


def _first_line(exc: BaseException) -> str:
    """An exception's message, first line only (torch's run over several)."""
    text = str(exc).strip()
    return text.splitlines()[0][:200] if text else "no message"


def _read_checkpoint(path: Path) -> tuple[dict[str, Any] | None, str]:
    """``(checkpoint, "")``, or ``(None, why)`` when ``path`` cannot be read as one (cut short,
    empty, not a dict). Only tensors and plain containers are unpickled: a checkpoint that
    holds any other object (which could run code) is refused as unreadable."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is a damaged file
        return None, f"unreadable ({type(exc).__name__}: {_first_line(exc)})"
    if not isinstance(ck, dict):
        return None, f"not a training checkpoint (a {type(ck).__name__})"
    return ck, ""


def _init_name(init: str | Path | None) -> str:
    if init in (None, "scratch", "shipped"):
        return init or "scratch"
    return Path(init).name


def _init_folder(init: str | Path) -> Path | None:
    """The weights folder of ``--init`` (None: the package's, for ``shipped``)."""
    if init == "shipped":
        return None
    if not Path(init).is_dir():
        raise PrimitiveError(f"--init {init}: no such weights folder (or use shipped, scratch)")
    return Path(init)


def init_canvas_size(model: str, init: str | Path | None, default: int) -> int:
    """The canvas size of ``model``'s ``init`` weights (``default`` for scratch)."""
    if init in (None, "scratch"):
        return default
    from cableroute.primitives.learned.policy import load_description

    desc = load_description(model, _init_folder(init))
    return int(desc.get("canvas", {}).get("size", default))


def _initial_weights(
    model: str, init: str | Path | None
) -> tuple[dict[str, torch.Tensor] | None, dict[str, Any]]:
    """The state dict and description of the weights a run starts from (None, {}: scratch);
    loaded and checked as a policy loads them (SHA-256, shapes, a finite forward pass)."""
    if init in (None, "scratch"):
        return None, {}
    from cableroute.primitives.learned.policy import load_learned_policy

    policy = load_learned_policy(model, _init_folder(init))
    if policy.description.get("model_kwargs", {}) != MODEL_KWARGS[model]:
        raise PrimitiveError(
            f"--init {init}: its {model} network ({policy.description.get('model_kwargs')}) is "
            f"not the one this version trains ({MODEL_KWARGS[model]})"
        )
    return {k: v.detach().clone() for k, v in policy.net.state_dict().items()}, policy.description


def _check_init_canvas(desc: dict[str, Any], cfg: TrainConfig) -> None:
    canvas = desc.get("canvas", {})
    size, frame = int(canvas.get("size", 64)), str(canvas.get("frame", "table"))
    if (size, frame) != (cfg.size, cfg.frame):
        raise PrimitiveError(
            f"--init {cfg.init}: its weights read a {size} px {frame}-frame canvas, this run "
            f"a {cfg.size} px {cfg.frame}-frame one (use --canvas-size {size} --frame {frame})"
        )


def data_fingerprint(demos: Sequence[Demo]) -> str:
    """SHA-256 over the demonstrations' files (folder and file name, size, in training
    order): a checkpoint resumes only on the data it was made from."""
    import hashlib

    h = hashlib.sha256()
    for d in demos:
        p = Path(d.path)
        size = p.stat().st_size if p.is_file() else -1
        h.update(f"{p.parent.name}/{p.name}:{size}\n".encode())
    return h.hexdigest()


__all__ = [
    "TrainConfig",
    "train_primitives",
    "init_canvas_size",
    "heatmap_target",
    "heatmap_loss",
    "demo_to_sample",
    "sample_canvas",
    "errors_cm",
    "data_fingerprint",
    "sha256_file",
]


def portable_command(argv: Sequence[str]) -> str:
    """The command line with every absolute path reduced to its last component (weights JSON
    files are shipped; the machine they were trained on is not)."""
    return " ".join(Path(a).name if a.startswith("/") else a for a in argv)
