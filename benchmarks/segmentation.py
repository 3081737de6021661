"""Segmentation benchmark (paper Sec. IV-A1): U-Net vs the colour-filter baseline.

IoU against the simulator's true cable mask (``gt_masks/``) on evaluation renders of every
cable preset (rope-red for reference; the others were never seen in training: other colours,
thinner cables), plus frames per second of each segmenter on a 640x480 frame on this CPU
(one torch thread).

The evaluation set is one data-set folder per preset (``<eval>/<preset>/frames``,
``gt_masks``), rendered by :func:`cableroute.training.segmentation.record.record_eval_set` with seeds
from 10 000 up (training recordings use seeds below 10 000). ``--make-eval`` (re)creates the
missing clips, seeded, so the numbers are reproducible.

Usage::

    MUJOCO_GL=egl .venv/bin/python benchmarks/segmentation.py --make-eval
    .venv/bin/python benchmarks/segmentation.py --weights out/unet/unet_seg.pt

Ends with one line of ``name=value`` pairs: ``unet_iou_min`` (unseen presets),
``unet_iou_min_all`` (all presets), ``unet_iou_mean``,
``cf_iou_min``, ``cf_iou_mean``, ``unet_fps``, ``cf_fps`` and ``unet_iou_<preset>`` /
``cf_iou_<preset>`` for every preset (IoU = summed intersection over summed union of the
preset's frames).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_EVAL = REPO / "out" / "segeval"


def _fps(seg, frame: np.ndarray, n: int) -> float:
    seg.predict(frame)  # warm-up
    t = time.perf_counter()
    for _ in range(n):
        seg.predict(frame)
    return n / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--eval", type=Path, default=DEFAULT_EVAL, help="evaluation set folder")
    p.add_argument("--make-eval", action="store_true", help="render missing evaluation clips")
    p.add_argument("--clips", type=int, default=3, help="clips per preset (with --make-eval)")
    p.add_argument("--frames-per-clip", type=int, default=10)
    p.add_argument(
        "--weights",
        type=Path,
        default=None,
        help="U-Net weights (.pt with .json, or a checkpoint); default: shipped",
    )
    p.add_argument("--fps-frames", type=int, default=20, help="frames timed per segmenter")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    p.add_argument(
        "--quick",
        action="store_true",
        help="a small evaluation set of its own (1 clip x 2 frames per preset), 5 timed frames "
        "(make bench)",
    )
    args = p.parse_args(argv)
    if args.quick:
        args.eval = Path("runs/seg_eval_quick")
        args.make_eval, args.clips, args.frames_per_clip = True, 1, 2
        args.fps_frames = 5

    import torch

    from cableroute.perception.segmenter import ColorFilterSegmenter, Segmenter
    from cableroute.training.segmentation.data import frame_indices, read_rgb, score_segmenter
    from cableroute.training.segmentation.record import EVAL_PRESETS

    torch.set_num_threads(1)
    import cv2

    cv2.setNumThreads(1)  # the edge refinement's and the colour filter's OpenCV calls too
    if args.make_eval:
        os.environ.setdefault("MUJOCO_GL", "egl")
        from cableroute.training.segmentation.record import record_eval_set

        record_eval_set(args.eval, clips=args.clips, frames_per_clip=args.frames_per_clip)
    presets = [n for n in EVAL_PRESETS if (args.eval / n / "gt_masks").is_dir()]
    if not presets:
        p.error(f"no evaluation set under {args.eval}; run with --make-eval")

    def load(**opts):
        if args.weights is None:
            return Segmenter.default(**opts)
        return Segmenter.from_checkpoint(args.weights, **opts)

    unet, raw = load(), load(edges="none")  # raw: the net's own edges, for comparison
    cf = ColorFilterSegmenter()
    src = "shipped" if args.weights is None else str(args.weights)
    print(f"U-Net: {src}, input {unet.input_size}, arch {unet.model.arch_config()}")
    print(f"evaluation set: {args.eval}")
    print(
        f"{'preset':<15}{'frames':>7}{'unet IoU':>10}{'(mean/fr)':>10}{'raw IoU':>9}"
        f"{'cf IoU':>9}{'(mean/fr)':>10}"
    )
    pairs: list[str] = []
    res: dict[str, tuple[float, float, float]] = {}
    for name in presets:
        folder = args.eval / name
        n = len(frame_indices(folder, "gt_masks"))
        su = score_segmenter(unet, folder)
        sc = score_segmenter(cf, folder)
        sr = score_segmenter(raw, folder)
        res[name] = (su.dataset_iou, sc.dataset_iou, sr.dataset_iou)
        print(
            f"{name:<15}{n:>7}{su.dataset_iou:>10.3f}{su.mean_iou:>10.3f}{sr.dataset_iou:>9.3f}"
            f"{sc.dataset_iou:>9.3f}{sc.mean_iou:>10.3f}"
        )
    unseen = [n for n in presets if n != "rope-red"] or presets
    u = np.array([res[n][0] for n in unseen])
    c = np.array([res[n][1] for n in unseen])
    r = np.array([res[n][2] for n in unseen])
    print(
        f"unseen presets ({len(unseen)}): U-Net IoU min {u.min():.3f} mean {u.mean():.3f}; "
        f"colour filter min {c.min():.3f} mean {c.mean():.3f}; "
        f"U-Net without edge refinement min {r.min():.3f} mean {r.mean():.3f}"
    )
    u_all = np.array([res[n][0] for n in presets])
    print(f"all presets ({len(presets)}): U-Net IoU min {u_all.min():.3f} mean {u_all.mean():.3f}")

    first = args.eval / presets[0]
    frame = read_rgb(first / "frames" / f"{frame_indices(first)[0]:06d}.png")
    if frame.shape[:2] != (480, 640):
        import cv2

        frame = cv2.resize(frame, (640, 480), interpolation=cv2.INTER_LINEAR)
    unet_fps = _fps(unet, frame, args.fps_frames)
    raw_fps = _fps(raw, frame, args.fps_frames)
    cf_fps = _fps(cf, frame, args.fps_frames)
    print(
        f"speed on a 640x480 frame, 1 thread: U-Net {1000 / unet_fps:.1f} ms "
        f"({unet_fps:.1f} fps; without edge refinement {1000 / raw_fps:.1f} ms), "
        f"colour filter {1000 / cf_fps:.1f} ms ({cf_fps:.1f} fps)"
    )

    pairs += [
        f"unet_iou_min={u.min():.3f}",
        f"unet_iou_min_all={u_all.min():.3f}",
        f"unet_iou_mean={u.mean():.3f}",
        f"cf_iou_min={c.min():.3f}",
        f"cf_iou_mean={c.mean():.3f}",
        f"unet_raw_iou_min={r.min():.3f}",
        f"unet_raw_fps={raw_fps:.1f}",
        f"unet_fps={unet_fps:.1f}",
        f"cf_fps={cf_fps:.1f}",
    ]
    pairs += [f"unet_iou_{n}={res[n][0]:.3f}" for n in presets]
    pairs += [f"cf_iou_{n}={res[n][1]:.3f}" for n in presets]
    print(" ".join(pairs))
    if args.json is not None:
        import json

        figures = {k: float(v) for k, v in (pair.split("=") for pair in pairs)}
        figures["date"] = time.strftime("%Y-%m-%d")
        figures["frames_per_preset"] = len(frame_indices(first, "gt_masks"))
        args.json.write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
