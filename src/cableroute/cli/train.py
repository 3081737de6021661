"""Train the networks: the segmentation U-Net or the learned primitives.

Examples::

    # the paper's self-supervised procedure in simulation: record the red rope, colour-filter
    # masks, then train the U-Net (resumes from the latest checkpoint)
    cableroute train record-segmentation --out out/segdata --clips 36
    cableroute train segmentation --data out/segdata --out out/unet --epochs 12
    # your own frames of a unicolour cable: put PNGs in FOLDER/frames/, then
    cableroute train segmentation --data FOLDER --out out/unet --make-masks
    # learned primitives on annotated demonstrations (see `cableroute annotate`)
    cableroute train primitives --data out/demos --model heatmap --out out/heatmap
"""

from __future__ import annotations

import argparse
import shlex
import sys

HELP = "train the segmentation U-Net or the learned primitives"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", required=True)
    rec = sub.add_parser("record-segmentation", help="record simulated red-rope frames for the U-Net")
    rec.add_argument("--out", required=True, help="data set folder (resumable)")
    rec.add_argument("--clips", type=int, default=36)
    rec.add_argument("--frames-per-clip", type=int, default=10)
    rec.add_argument("--seed", type=int, default=0)
    seg = sub.add_parser("segmentation", help="train the U-Net on a data set folder")
    seg.add_argument("--data", required=True, help="folder with frames/ (and masks/, meta.json)")
    seg.add_argument("--out", required=True, help="output folder (checkpoints/, unet_seg.pt/.json)")
    seg.add_argument("--epochs", type=int, default=12)
    seg.add_argument("--batch-size", type=int, default=4)
    seg.add_argument("--lr", type=float, default=5e-3)
    seg.add_argument("--seed", type=int, default=0)
    seg.add_argument("--make-masks", action="store_true",
                     help="first make masks/ from frames/ with the red-rope colour filter")
    seg.add_argument("--no-resume", action="store_true", help="start from scratch")
    prim = sub.add_parser("primitives", help="train a learned primitive policy")
    try:
        from cableroute.cli.primitives_cli import add_train_arguments

        add_train_arguments(prim)
    except ImportError:  # pragma: no cover - learned primitives not installed
        pass


def run(args: argparse.Namespace) -> int:
    command = "cableroute " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    if args.what == "record-segmentation":
        from cableroute.sim.seg_recording import record_segmentation_data

        out = record_segmentation_data(args.out, clips=args.clips, frames_per_clip=args.frames_per_clip,
                                       seed=args.seed)
        print(f"segmentation data: {out}", file=sys.stderr)
        return 0
    if args.what == "segmentation":
        from cableroute.perception.seg_data import masks_from_frames
        from cableroute.perception.seg_train import train_segmentation

        if args.make_masks:
            masks_from_frames(args.data)
        report = train_segmentation(args.data, args.out, epochs=args.epochs, batch_size=args.batch_size,
                                    lr=args.lr, seed=args.seed, resume=not args.no_resume, command=command)
        print(report, file=sys.stderr)
        return 0
    from cableroute.cli.primitives_cli import run_train

    return int(run_train(args) or 0)
