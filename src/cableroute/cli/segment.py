"""Segment the cable in an image, a folder of images or a video; optionally score it.

Writes ``OUT/masks/NAME.png`` (0 / 255) and ``OUT/overlays/NAME.jpg`` for every image (for a
video: a mask per frame and ``OUT/NAME_overlay.mp4``). With ``--gt MASKS`` (a folder of
same-named masks, JPEG or PNG, 0/255 or 0/1) it prints a table of IoU, precision, recall
and F1 per image and pooled over all of them, and writes ``OUT/metrics.csv`` and
``OUT/metrics.json``. A folder that holds ``images/`` and ``masks/`` is scored against its
own masks. Overlays with ground truth show hits green, false detections red and misses
blue; without, the predicted cable magenta. In a folder, an image that cannot be read (or
whose mask does not match it) is skipped and named, the others are done, and the exit status
is 1 (``metrics.json`` lists the skipped ones under ``skipped``).

Examples::

    cableroute segment photo.jpg --out out/seg
    cableroute segment my_frames/ --out out/seg --gt my_masks/
    cableroute segment recording.mp4 --out out/seg --every 5
    cableroute segment my_frames/ --cable-width 14           # cables about 14 px wide
    cableroute segment my_frames/ --weights out/unet/unet_seg.pt
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

from cableroute.cli import argtypes

HELP = "segment cables in an image, folder or video (masks, overlays, metrics with --gt)"

METRICS_FORMAT_VERSION = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="an image, a folder of images (or with images/ + masks/), a video")
    p.add_argument("--out", default="out/segment", help="output folder (default: out/segment)")
    p.add_argument("--gt", default=None, help="folder of ground-truth masks with the same names")
    p.add_argument(
        "--weights",
        default=None,
        help="U-Net weights (.pt with .json, or a checkpoint); default: shipped",
    )
    p.add_argument(
        "--cable-width",
        type=argtypes.real(0.0, 10000.0, low_open=True),
        default=None,
        metavar="PX",
        help="expected cable width in the images, px (default: automatic)",
    )
    p.add_argument(
        "--scales",
        choices=("auto", "single"),
        default="auto",
        help="auto: re-segment at a fitting scale when the cable is far wider than trained",
    )
    p.add_argument(
        "--threshold",
        type=argtypes.real(0.0, 1.0, low_open=True),
        default=None,
        help="probability threshold (default: 0.35 with guided edges, else the weights')",
    )
    p.add_argument(
        "--edges",
        choices=("guided", "none"),
        default=None,
        help="guided: snap the net's mask edges to the image's colour edges "
        "(default: as the weights' json says; guided for the shipped weights)",
    )
    p.add_argument(
        "--every", type=argtypes.positive, default=1, help="video: segment every N-th frame"
    )
    p.add_argument("--no-overlays", action="store_true", help="write masks only")
    p.add_argument("--resume", action="store_true", help="reuse masks already in OUT/masks")
    p.add_argument(
        "--threads", type=argtypes.whole(1, 64), default=1, help="torch threads (default: 1)"
    )


def _overlay(rgb, pred, truth=None):
    import numpy as np

    out = rgb.astype(np.float32)
    if truth is None:
        layers = [(pred, (255, 0, 255))]
    else:
        layers = [
            (pred & truth, (0, 220, 0)),
            (pred & ~truth, (255, 0, 0)),
            (~pred & truth, (0, 80, 255)),
        ]
    for m, colour in layers:
        out[m] = 0.45 * out[m] + 0.55 * np.asarray(colour, np.float32)
    return out.astype(np.uint8)


def _resumed_mask(path: Path, shape: tuple[int, ...]):
    """The mask an earlier run wrote at ``path``, or None when it is missing, unreadable or
    of another size than the image (then it is made again)."""
    from cableroute.core.errors import PerceptionError
    from cableroute.perception.image_io import read_mask

    if not path.is_file():
        return None
    try:
        mask = read_mask(path)
    except PerceptionError:
        return None
    return mask if mask.shape == tuple(shape) else None


def _inputs(args: argparse.Namespace) -> tuple[str, list[Path], Path | None]:
    """(kind, files, ground-truth folder) of the input."""
    from cableroute.core.errors import PerceptionError
    from cableroute.perception.image_io import is_image, is_video, list_images

    src = Path(args.input)
    gt = Path(args.gt) if args.gt else None
    if gt is not None and not gt.is_dir():
        raise PerceptionError(f"--gt {gt}: no such folder of ground-truth masks")
    if src.is_file():
        if is_video(src):
            if gt is not None:
                raise PerceptionError("--gt is for images; score a video by extracting its frames")
            return "video", [src], None
        if is_image(src):
            return "images", [src], gt
        raise PerceptionError(f"{src} is neither an image nor a video (by its suffix)")
    if not src.is_dir():
        raise PerceptionError(f"{src} not found")
    if (src / "images").is_dir() and not any(is_image(p) for p in src.iterdir()):
        if gt is None and (src / "masks").is_dir():
            gt = src / "masks"
        src = src / "images"
    return "images", list_images(src), gt


def _check_overwrites(files: list[Path], gt: Path | None, out: Path) -> None:
    """Refuse inputs the outputs would overwrite: two images whose masks share a name, or an
    image or ground-truth folder that is ``OUT/masks`` or ``OUT/overlays``."""
    from cableroute.core.errors import PerceptionError

    seen: dict[str, Path] = {}
    for f in files:
        other = seen.setdefault(f.stem, f)
        if other is not f:
            raise PerceptionError(
                f"{other.name} and {f.name} would both be written as masks/{f.stem}.png; "
                "rename one (or move it to another folder)"
            )
    written = {(out / "masks").resolve(), (out / "overlays").resolve()}
    folders = [("input", f.parent.resolve()) for f in files[:1]]
    if gt is not None:
        folders.append(("--gt", gt.resolve()))
    for what, folder in folders:
        if folder in written:
            raise PerceptionError(
                f"{what} {folder} is where --out {out} writes its masks and overlays; "
                "choose another --out"
            )


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm.auto import tqdm

    from cableroute.core.errors import PerceptionError
    from cableroute.evaluation.seg_metrics import mask_counts, mean_metrics, pooled
    from cableroute.perception.image_io import (
        find_mask,
        iter_video,
        read_mask,
        read_rgb,
        video_info,
        write_mask,
        write_rgb,
    )
    from cableroute.perception.segmenter import Segmenter

    kind, files, gt = _inputs(args)
    if kind == "video" and args.resume:
        raise PerceptionError("--resume applies to images; a video is segmented in full")
    if kind == "images" and args.every != 1:
        raise PerceptionError("--every applies to a video; for images, give the ones to segment")
    if gt is not None and not gt.is_dir():
        raise PerceptionError(f"ground-truth folder {gt} not found")
    if args.weights is not None and not Path(args.weights).is_file():
        raise PerceptionError(f"--weights {args.weights}: no such file")
    argtypes.output_folder(args.out, "--out")
    _check_overwrites(files, gt, Path(args.out))
    opts: dict[str, Any] = dict(
        cable_width_px=args.cable_width, scales=args.scales, threads=args.threads, edges=args.edges
    )
    seg = (
        Segmenter.default(**opts)
        if args.weights is None
        else Segmenter.from_checkpoint(args.weights, **opts)
    )
    if args.threshold is not None:
        if not 0.0 < args.threshold < 1.0:
            raise PerceptionError(f"--threshold: must be < 1, got {args.threshold:g}")
        seg.threshold = float(args.threshold)
    out = Path(args.out)  # made by the first mask written: a failed read leaves nothing

    if kind == "video":
        (out / "masks").mkdir(parents=True, exist_ok=True)
        import imageio.v2 as imageio

        video = files[0]
        info = video_info(video)
        fps = (info.fps or 25.0) / max(args.every, 1)
        writer = (
            None
            if args.no_overlays
            else imageio.get_writer(out / f"{video.stem}_overlay.mp4", fps=fps, macro_block_size=1)
        )
        n = 0
        try:
            total = info.frames // max(args.every, 1) if info.frames > 0 else None
            for i, rgb in tqdm(
                iter_video(video, every=args.every), total=total, desc="segmenting", unit="frame"
            ):
                pred = seg.predict(rgb)
                write_mask(out / "masks" / f"{video.stem}_{i:06d}.png", pred)
                if writer is not None:
                    writer.append_data(_overlay(rgb, pred))
                n += 1
        finally:
            if writer is not None:
                writer.close()
        print(f"{n} frames of {video.name} -> {out}", file=sys.stderr)
        return 0

    rows: list[dict[str, Any]] = []
    missing: list[str] = []
    skipped: list[dict[str, str]] = []
    times: list[float] = []
    for path in tqdm(files, desc="segmenting", unit="image", disable=len(files) < 2):
        try:
            rgb = read_rgb(path)
            mpath = out / "masks" / f"{path.stem}.png"
            pred = _resumed_mask(mpath, rgb.shape[:2]) if args.resume else None
            if pred is None:
                t0 = time.perf_counter()
                pred = seg.predict(rgb)
                times.append(time.perf_counter() - t0)
                write_mask(mpath, pred)
            truth = None
            if gt is not None:
                gpath = find_mask(gt, path)
                if gpath is None:
                    missing.append(path.name)
                else:
                    truth = read_mask(gpath)
                    if truth.shape != pred.shape:
                        raise PerceptionError(
                            f"{gpath}: mask {truth.shape} and image {pred.shape} differ in size"
                        )
        except PerceptionError as exc:
            if len(files) == 1:
                raise
            # one bad file must not cost the others: skipped, named, and the exit status says so
            skipped.append({"image": path.name, "reason": str(exc)})
            tqdm.write(f"skipped {path.name}: {exc}", file=sys.stderr)
            continue
        if truth is not None:
            rows.append({"image": path.name, **mask_counts(pred, truth).as_dict()})
        if not args.no_overlays:
            write_rgb(
                out / "overlays" / f"{path.stem}.jpg", _overlay(rgb, pred, truth), jpeg_quality=90
            )
    speed = f", {1000 * float(np.median(times)):.0f} ms per image" if times else ""
    done = len(files) - len(skipped)
    print(f"{done} images -> {out}{speed}", file=sys.stderr)
    status = 0
    if skipped:
        status = 1
        print(
            f"{len(skipped)} of {len(files)} images skipped (e.g. {skipped[0]['image']}: "
            f"{skipped[0]['reason']})" + ("; listed in metrics.json" if gt is not None else ""),
            file=sys.stderr,
        )
    if gt is None:
        return status
    if missing:
        print(
            f"no ground truth for {len(missing)} images (e.g. {missing[0]}); not scored",
            file=sys.stderr,
        )
    if not rows:
        why = f" ({len(skipped)} skipped)" if skipped else ""
        raise PerceptionError(f"no image in {args.input} has a same-named mask in {gt}{why}")
    from cableroute.evaluation.seg_metrics import MaskCounts

    counts = [MaskCounts(r["tp"], r["fp"], r["fn"]) for r in rows]
    total, mean = pooled(counts), mean_metrics(counts)
    width = max(12, max(len(r["image"]) for r in rows) + 2)
    print(f"{'image':<{width}}{'IoU':>7}{'P':>7}{'R':>7}{'F1':>7}")
    for r in rows:
        print(
            f"{r['image']:<{width}}{r['iou']:>7.3f}{r['precision']:>7.3f}{r['recall']:>7.3f}{r['f1']:>7.3f}"
        )
    print(
        f"{'pooled':<{width}}{total.iou:>7.3f}{total.precision:>7.3f}{total.recall:>7.3f}{total.f1:>7.3f}"
    )
    print(
        f"{'mean':<{width}}{mean['iou']:>7.3f}{mean['precision']:>7.3f}{mean['recall']:>7.3f}{mean['f1']:>7.3f}"
    )
    keys = ["image", "iou", "precision", "recall", "f1", "tp", "fp", "fn"]
    with open(out / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.4f}" if isinstance(r[k], float) else r[k]) for k in keys})
        w.writerow(
            {
                "image": "pooled",
                **{
                    k: f"{v:.4f}" if isinstance(v, float) else v for k, v in total.as_dict().items()
                },
            }
        )
    report = {
        "format_version": METRICS_FORMAT_VERSION,
        "input": Path(args.input).name,
        "weights": "shipped" if args.weights is None else Path(args.weights).name,
        "weights_sha256": seg.config.get("sha256"),
        "options": {
            "cable_width_px": args.cable_width,
            "scales": args.scales,
            "edges": "none" if seg.edges is None else "guided",
            "threshold": seg.threshold,
        },
        "images": len(rows),
        "skipped": skipped,
        "pooled": total.as_dict(),
        "mean": mean,
        "per_image": rows,
    }
    (out / "metrics.json").write_text(json.dumps(report, indent=2) + "\n")
    return status
