"""Segmentation on real photos: pooled IoU / precision / recall per folder, and speed.

Each DIR is a folder with ``images/`` and same-named ``masks/`` (or images and masks side by
side given as ``DIR:MASKS``). With ``--by-prefix`` the images of a folder are also grouped by
the part of their name before the first ``_`` (the source of the project's development set
``../shared/realdev``: ``bwh_``, ``labd_``, ``sbhc_``). The shipped U-Net (default API:
aspect ratio kept, automatic scale) is compared with the colour-filter baseline (red-rope
thresholds); ``--compare WEIGHTS`` adds other weights (e.g. an older release) in the same
process. Speed: median ms per 640x480 frame on one torch thread, every segmenter on the
same frame (the first image, resized).

Usage::

    .venv/bin/python benchmarks/segmentation_real.py ../shared/realdev --by-prefix
    .venv/bin/python benchmarks/segmentation_real.py photos:photo_masks --weights out/unet/unet_seg.pt
    .venv/bin/python benchmarks/segmentation_real.py --quick   # 10 realdev images (make bench)

Ends with one line of ``name=value`` pairs: ``<folder>_iou``, ``_p``, ``_r`` for every folder
and group, ``unet_ms`` / ``unet_cpu_ms`` and ``cf_ms`` / ``cf_cpu_ms`` (wall clock / CPU time
of the timing thread; they agree on an idle machine).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REALDEV = REPO.parent / "shared" / "realdev"


def _pairs(spec: str) -> tuple[str, list[tuple[Path, Path]]]:
    from cableroute.perception.image_io import paired_images

    if ":" in spec and not Path(spec).exists():
        images, masks = spec.split(":", 1)
    else:
        images, masks = str(Path(spec) / "images"), str(Path(spec) / "masks")
    return Path(spec.split(":")[0]).name, paired_images(images, masks)


def _ms(segs: dict, frame: np.ndarray, n: int) -> dict[str, tuple[float, float]]:
    """Median wall-clock and CPU ms of ``seg.predict(frame)`` for every segmenter.

    The segmenters take turns, one frame each per round, so that a change in the machine's
    load falls on all of them alike. CPU time is that of this process: on a shared machine
    it is close to what the wall clock shows when the machine is idle.
    """
    wall: dict[str, list[float]] = {k: [] for k in segs}
    cpu: dict[str, list[float]] = {k: [] for k in segs}
    for seg in segs.values():
        seg.predict(frame)  # warm-up
    for _ in range(n):
        for k, seg in segs.items():
            t, c = time.perf_counter(), time.process_time()
            seg.predict(frame)
            wall[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    return {
        k: (1000.0 * float(np.median(wall[k])), 1000.0 * float(np.median(cpu[k]))) for k in segs
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dirs", nargs="*", help="folders with images/ and masks/, or IMAGES:MASKS")
    p.add_argument("--weights", type=Path, default=None, help="U-Net weights; default: shipped")
    p.add_argument(
        "--compare", type=Path, action="append", default=[], help="more weights to score"
    )
    p.add_argument("--by-prefix", action="store_true", help="also group images by name prefix")
    p.add_argument(
        "--limit", type=int, default=0, help="at most this many images per folder (evenly spaced)"
    )
    p.add_argument("--cable-width", type=float, default=None, help="expected cable width, px")
    p.add_argument("--scales", choices=("auto", "single"), default="auto")
    p.add_argument("--timed", type=int, default=20, help="frames timed per segmenter")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    p.add_argument(
        "--quick", action="store_true", help="10 images of ../shared/realdev, 5 timed frames"
    )
    args = p.parse_args(argv)
    if args.quick:
        if not REALDEV.is_dir():
            print(f"no development set at {REALDEV}: nothing to measure")
            return 0
        args.dirs, args.limit, args.timed, args.by_prefix = [str(REALDEV)], 10, 5, True
    if not args.dirs:
        p.error("give at least one folder (or --quick)")

    import cv2
    import torch

    from cableroute.evaluation.seg_metrics import mask_counts, pooled
    from cableroute.perception.image_io import read_mask, read_rgb
    from cableroute.perception.segmenter import ColorFilterSegmenter, Segmenter

    torch.set_num_threads(1)
    cv2.setNumThreads(1)  # the refinement's and the colour filter's OpenCV calls too
    opts = dict(cable_width_px=args.cable_width, scales=args.scales)
    unet = (
        Segmenter.default(**opts)
        if args.weights is None
        else Segmenter.from_checkpoint(args.weights, **opts)
    )
    raw = (
        Segmenter.default(**opts, edges="none")
        if args.weights is None
        else Segmenter.from_checkpoint(args.weights, **opts, edges="none")
    )
    segs = {"unet": unet, "unet_raw": raw, "cf": ColorFilterSegmenter()}
    for k, w in enumerate(args.compare):
        segs[f"cmp{k + 1}"] = Segmenter.from_checkpoint(w, **opts)
    print(
        f"U-Net: {'shipped' if args.weights is None else args.weights}, arch {unet.model.arch_config()}"
    )
    for k, w in enumerate(args.compare):
        print(f"cmp{k + 1}: {w}")

    figures: dict[str, float] = {}
    first_frame = None
    header = f"{'set':<16}{'images':>7}" + "".join(f"{n + ' IoU/P/R':>21}" for n in segs)
    print(header)
    for spec in args.dirs:
        name, pairs = _pairs(spec)
        if args.limit and len(pairs) > args.limit:
            pick = np.linspace(0, len(pairs) - 1, args.limit).round().astype(int)
            pairs = [pairs[i] for i in pick]
        groups: dict[str, list] = {name: []}
        counts: dict[tuple[str, str], list] = {}
        for img, msk in pairs:
            rgb, truth = read_rgb(img), read_mask(msk)
            if first_frame is None:
                first_frame = rgb
            keys = [name] + (
                [f"{name}/{img.name.split('_')[0]}"] if args.by_prefix and "_" in img.name else []
            )
            for sname, seg in segs.items():
                c = mask_counts(seg.predict(rgb), truth)
                for k in keys:
                    counts.setdefault((k, sname), []).append(c)
            for k in keys:
                groups.setdefault(k, []).append(img)
        for g, imgs in groups.items():
            row = f"{g:<16}{len(imgs):>7}"
            for sname in segs:
                t = pooled(counts[(g, sname)])
                row += f"{t.iou:>9.3f}{t.precision:>6.3f}{t.recall:>6.3f}"
                key = g.replace("/", "_")
                if sname == "unet":
                    figures.update(
                        {f"{key}_iou": t.iou, f"{key}_p": t.precision, f"{key}_r": t.recall}
                    )
                else:
                    figures[f"{key}_{sname}_iou"] = t.iou
            print(row)

    assert first_frame is not None
    frame = cv2.resize(first_frame, (640, 480), interpolation=cv2.INTER_AREA)
    speed = _ms(segs, frame, args.timed)
    print(
        "speed on a 640x480 frame, 1 torch thread (wall / CPU): "
        + ", ".join(f"{n} {w:.1f} / {c:.1f} ms" for n, (w, c) in speed.items())
    )
    if "cmp1" in speed:
        print(f"unet / cmp1 wall-time ratio: {speed['unet'][0] / speed['cmp1'][0]:.2f}")
    for n, (w, c) in speed.items():
        figures.update({f"{n}_ms": w, f"{n}_cpu_ms": c})
    print(" ".join(f"{k}={v:.3f}" for k, v in figures.items()))
    if args.json is not None:
        args.json.write_text(
            json.dumps({**figures, "date": time.strftime("%Y-%m-%d")}, indent=2, sort_keys=True)
            + "\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
