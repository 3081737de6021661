"""Train the networks: the segmentation U-Net or the learned primitives.

Examples::

    # the paper's self-supervised procedure in simulation: record the red rope, colour-filter
    # masks, then train the U-Net (resumes from the latest checkpoint)
    cableroute train record-segmentation --out out/segdata --clips 36
    cableroute train segmentation --data out/segdata --out out/unet --epochs 12
    # the shipped weights: domain-randomised frames plus simulator renders (the full
    # command with every option is in docs/perception.md and in the weights' json)
    cableroute train synth-segmentation --out out/dr --frames 9000 --size 256 256
    cableroute train record-segmentation --out out/segdata640 --clips 36 --width 640 --height 480
    cableroute train segmentation --data out/dr out/segdata640 --repeats 1 12 --out out/unet \
        --image-size 480 640 --crop 256 256 --unshuffle 4 --base 16 --depth 3 --decoder-convs 1
    # the paper's recipe on your own recording (any folder of JPEG/PNG frames, or a video):
    # colour-filter labels with thresholds estimated from the frames, fine-tuning the
    # shipped weights; --gt only measures the held-out frames
    cableroute train segmentation --frames my_frames/ --out out/mine
    cableroute train segmentation --frames rec.mp4 --every 10 --cable-color red --out out/mine
    cableroute train segmentation --frames my_frames/ --background empty_table.jpg --out out/mine
    # learned primitives on annotated demonstrations (see `cableroute annotate`)
    cableroute train primitives out/demos --model heatmap --out out/heatmap
    cableroute train pipeline --out out/pipeline --seeds-per-round 300 --rounds 2
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from cableroute.cli import argtypes

if TYPE_CHECKING:
    from cableroute.training.pipeline import PipelineConfig

HELP = "train the segmentation U-Net or the learned primitives"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", required=True)
    rec = sub.add_parser(
        "record-segmentation", help="record simulated red-rope frames for the U-Net"
    )
    rec.add_argument("--out", required=True, help="data set folder (resumable)")
    pixels = argtypes.whole(16, 4096)
    fraction = argtypes.real(0.0, 1.0)
    rec.add_argument("--clips", type=argtypes.positive, default=36)
    rec.add_argument("--frames-per-clip", type=argtypes.positive, default=10)
    rec.add_argument("--seed", type=argtypes.seed, default=0)
    rec.add_argument("--width", type=pixels, default=320, help="frame width, px")
    rec.add_argument("--height", type=pixels, default=240, help="frame height, px")
    syn = sub.add_parser(
        "synth-segmentation", help="write domain-randomised training frames (resumable)"
    )
    syn.add_argument("--out", required=True, help="data set folder")
    syn.add_argument("--frames", type=argtypes.positive, default=12000, help="number of frames")
    syn.add_argument("--seed", type=argtypes.seed, default=0)
    syn.add_argument(
        "--size", type=argtypes.whole(32, 4096), nargs=2, default=(256, 256), metavar=("H", "W")
    )
    syn.add_argument(
        "--width-px",
        type=argtypes.real(0.0, 1000.0, low_open=True),
        nargs=2,
        default=(2.0, 25.0),
        metavar=("MIN", "MAX"),
        help="cable widths, px",
    )
    seg = sub.add_parser("segmentation", help="train the U-Net on data folders or your own frames")
    what = seg.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--data", nargs="+", help="data set folder(s) with frames/, masks/ and meta.json"
    )
    what.add_argument(
        "--frames",
        help="your own recording: a folder of images (JPEG, PNG, ...) or a video, self-labelled",
    )
    seg.add_argument("--out", required=True, help="output folder (checkpoints/, unet_seg.pt/.json)")
    seg.add_argument(
        "--init",
        default=None,
        help="starting weights: shipped, scratch or a path (default: shipped with --frames, "
        "scratch with --data)",
    )
    lab = seg.add_argument_group("labelling (--frames, or --data with --make-masks)")
    lab.add_argument(
        "--cable-color",
        default="auto",
        help="auto (estimated from the frames) or a colour name: red, orange, yellow, green, "
        "cyan, blue, purple, pink",
    )
    lab.add_argument(
        "--colors",
        type=argtypes.whole(1, 8),
        default=1,
        help="number of cable colours to estimate",
    )
    lab.add_argument(
        "--hsv",
        type=argtypes.whole(0, 255),
        nargs=4,
        default=None,
        metavar=("H_LO", "H_HI", "S_MIN", "V_MIN"),
        help="explicit thresholds, OpenCV hue 0..179 (H_LO > H_HI wraps past 0), S, V 0..255",
    )
    lab.add_argument(
        "--background",
        default=None,
        help="label by difference to an empty-table image (a path, or 'median' of the frames)",
    )
    lab.add_argument("--every", type=argtypes.positive, default=1, help="use every N-th frame")
    lab.add_argument(
        "--net-labels",
        action="store_true",
        help="--frames: add the starting weights' predictions to every label (keeps what they "
        "already find, e.g. cables of the table's own hue)",
    )
    lab.add_argument(
        "--gt", default=None, help="ground-truth masks of the frames: measure the held-out split"
    )
    seg.add_argument(
        "--make-masks",
        action="store_true",
        help="with --data: first make masks/ from frames/ with the colour filter (labelling options)",
    )
    seg.add_argument(
        "--epochs",
        type=argtypes.whole(0),
        default=None,
        help="default: 12 (--data), 8 (--frames); 0 with --frames: label and measure only",
    )
    seg.add_argument(
        "--batch-size",
        type=argtypes.positive,
        default=None,
        help="default: 4 (--data), 8 (--frames)",
    )
    seg.add_argument(
        "--lr",
        type=argtypes.real(0.0, 10.0, low_open=True),
        default=None,
        help="default: 5e-3, 1e-3 when fine-tuning",
    )
    seg.add_argument("--seed", type=argtypes.seed, default=0)
    seg.add_argument(
        "--image-size",
        type=pixels,
        nargs=2,
        default=(240, 320),
        metavar=("H", "W"),
        help="full-frame network input (validation, inference), px",
    )
    seg.add_argument(
        "--crop",
        type=pixels,
        nargs=2,
        default=None,
        metavar=("H", "W"),
        help="train on random crops of this size (biased to the cable)",
    )
    seg.add_argument(
        "--scale-range",
        type=argtypes.real(0.0, 10.0, low_open=True),
        nargs=2,
        default=(1.0, 1.0),
        metavar=("MIN", "MAX"),
        help="random rescaling of the crops (< 1: thinner)",
    )
    seg.add_argument(
        "--unshuffle",
        type=argtypes.whole(1, 8),
        default=1,
        help="space-to-depth factor of the U-Net stem (2: full-res in/out, 1/2 cost)",
    )
    seg.add_argument(
        "--base", type=argtypes.whole(1, 256), default=8, help="U-Net channels of the first level"
    )
    seg.add_argument("--depth", type=argtypes.whole(1, 8), default=4, help="U-Net pooling steps")
    seg.add_argument(
        "--decoder-convs",
        type=argtypes.whole(1, 4),
        default=2,
        help="conv layers per decoder level",
    )
    seg.add_argument(
        "--repeats",
        type=argtypes.positive,
        nargs="+",
        default=[1],
        help="passes over each --data folder per epoch",
    )
    seg.add_argument(
        "--cable-bias",
        type=fraction,
        default=0.8,
        help="probability that a crop is centred on the cable",
    )
    seg.add_argument("--p-recolor", type=fraction, default=0.8, help="probability of recolouring")
    seg.add_argument("--p-hue", type=fraction, default=0.0, help="probability of rotating the hue")
    seg.add_argument(
        "--p-background", type=fraction, default=0.6, help="probability of replacing the background"
    )
    seg.add_argument(
        "--val-fraction",
        type=argtypes.real(0.0, 0.9),
        default=None,
        help="default 0.1 (0.2 with --frames)",
    )
    seg.add_argument(
        "--workers", type=argtypes.whole(0, 64), default=0, help="DataLoader worker processes"
    )
    seg.add_argument("--threads", type=argtypes.whole(1, 64), default=2, help="torch threads")
    seg.add_argument("--no-resume", action="store_true", help="start from scratch")
    seg.set_defaults(
        _seg_defaults={d: seg.get_default(d) for d in (*_DATA_ONLY, *_FRAMES_ONLY, *_LABELLING)}
    )
    pipe = sub.add_parser(
        "pipeline",
        help="annotation -> training -> DAgger rounds -> evaluation, resumable, with a manifest",
    )
    add_pipeline_arguments(pipe)
    prim = sub.add_parser("primitives", help="train a learned primitive policy")
    try:
        from cableroute.cli.primitives_cli import add_train_arguments

        add_train_arguments(prim)
    except ImportError:  # pragma: no cover - learned primitives not installed
        pass


_DATA_ONLY = (
    "make_masks",
    "no_resume",
    "image_size",
    "crop",
    "scale_range",
    "unshuffle",
    "base",
    "depth",
    "decoder_convs",
    "repeats",
    "cable_bias",
    "p_recolor",
    "p_hue",
    "p_background",
    "workers",
)
"""``train segmentation`` options that ``--frames`` ignores (its recipe fixes them: the
architecture of the starting weights, its own augmentation, one loader process, no resume)."""

_FRAMES_ONLY = ("every", "net_labels", "gt", "background")
"""Labelling options for ``--frames`` only (``--data --make-masks`` labels every frame)."""

_LABELLING = ("cable_color", "colors", "hsv")
"""Colour-filter options: ``--frames``, or ``--data`` with ``--make-masks``."""


def _check_segmentation_options(args: argparse.Namespace) -> None:
    """Refuse ``train segmentation`` options that the chosen source (``--data`` or
    ``--frames``) ignores, with a line saying where they apply.

    Raises:
        CableRouteError: such an option set to other than its default.
    """
    from cableroute.core.errors import CableRouteError

    defaults = args._seg_defaults

    def first(names: tuple[str, ...]) -> str | None:
        hit = next((n for n in names if argtypes.given(args, n, defaults[n])), None)
        return None if hit is None else "--" + hit.replace("_", "-")

    if args.frames is not None:
        flag = first(_DATA_ONLY)
        if flag:
            raise CableRouteError(
                f"{flag} applies to --data only; --frames trains by its own recipe (the "
                "starting weights' architecture, fixed augmentation, no resume)"
            )
        return
    flag = first(_FRAMES_ONLY)
    if flag:
        raise CableRouteError(f"{flag} applies to --frames only, not to --data")
    flag = first(_LABELLING)
    if flag and not args.make_masks:
        raise CableRouteError(
            f"{flag} labels frames: it applies to --frames, or to --data with --make-masks"
        )


def add_pipeline_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``cableroute train pipeline`` (defaults: :class:`PipelineConfig`)."""
    from cableroute.training.pipeline import PipelineConfig

    d = PipelineConfig()
    p.add_argument("--out", required=True, help="pipeline folder (resumable)")
    p.add_argument("--seeds-per-round", type=int, default=d.seeds_per_round)
    p.add_argument("--rounds", type=int, default=d.rounds, help="DAgger rounds after round 0")
    p.add_argument("--first-seed", type=int, default=d.first_seed, help="first annotator seed")
    p.add_argument("--models", default=",".join(d.models), help="heatmap,regression")
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--canvas-size", type=int, default=d.canvas_size)
    p.add_argument(
        "--init",
        default=d.init,
        choices=("scratch", "shipped"),
        help="starting weights of every round: scratch (default) or shipped (fine-tune the "
        "package's weights, each on its own canvas size)",
    )
    p.add_argument(
        "--distribution",
        default=d.distribution,
        choices=("random", "hard", "mixed"),
        help="the annotator's scenarios (default: mixed)",
    )
    p.add_argument("--suites", default=",".join(d.suites), help="evaluation suites at the end")
    p.add_argument("--eval-count", type=int, default=d.eval_count, help="random/hard scenarios")
    p.add_argument("--eval-trials", type=int, default=d.eval_trials, help="table1/table2 trials")
    p.add_argument("--workers", type=int, default=d.workers)
    p.add_argument("--ray-address", default=None, help="run on a Ray cluster")
    p.add_argument(
        "--install",
        action="store_true",
        help="once the pipeline has finished (what is left of it, evaluation included, runs "
        "first), copy its final weights and manifest into cableroute/weights/",
    )
    p.add_argument("--no-progress", action="store_true")


def _check_pipeline_options(args: argparse.Namespace, cfg: PipelineConfig) -> None:
    """Refuse ``train pipeline`` options that its other options make ineffective.

    Raises:
        CableRouteError: ``--eval-count`` without a generated suite (``random``, ``hard``),
            ``--eval-trials`` without a named one (``table1``, ``table2``), or ``--workers``
            with a Ray cluster.
    """
    from cableroute.core.errors import CableRouteError

    d = type(cfg)()  # the defaults
    suites = ", ".join(cfg.suites) or "none"
    if cfg.eval_count != d.eval_count and not {"random", "hard"} & set(cfg.suites):
        raise CableRouteError(
            f"--eval-count applies to the random and hard suites; --suites is {suites}"
        )
    if cfg.eval_trials != d.eval_trials and not {"table1", "table2"} & set(cfg.suites):
        raise CableRouteError(
            f"--eval-trials applies to the table1 and table2 suites; --suites is {suites}"
        )
    if cfg.workers != d.workers and cfg.ray_address not in (None, "local"):
        raise CableRouteError(
            f"--workers does not apply to the Ray cluster at --ray-address {cfg.ray_address} "
            "(it has its own CPUs)"
        )


def run_pipeline_command(args: argparse.Namespace) -> int:
    """Run ``cableroute train pipeline``."""
    from importlib import resources

    from cableroute.training.pipeline import PipelineConfig, install_weights, run_pipeline

    cfg = PipelineConfig(
        seeds_per_round=args.seeds_per_round,
        rounds=args.rounds,
        first_seed=args.first_seed,
        models=tuple(m.strip() for m in args.models.split(",") if m.strip()),
        epochs=args.epochs,
        canvas_size=args.canvas_size,
        init=args.init,
        distribution=args.distribution,
        suites=tuple(s.strip() for s in args.suites.split(",") if s.strip()),
        eval_count=args.eval_count,
        eval_trials=args.eval_trials,
        workers=args.workers,
        ray_address=args.ray_address,
    )
    _check_pipeline_options(args, cfg)
    manifest = run_pipeline(args.out, cfg, progress=not args.no_progress)
    final = manifest.stages["final"]
    print(f"final weights: {args.out}/{final['weights']} ({final.get('wall_time_s')} s)")
    if args.install:
        dest = Path(str(resources.files("cableroute") / "weights"))
        for path in install_weights(args.out, dest):
            print(f"installed {path}")
    return 0


def run(args: argparse.Namespace) -> int:
    command = "cableroute " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    argtypes.output_folder(args.out, "--out")
    if args.what == "pipeline":
        return run_pipeline_command(args)
    if args.what == "record-segmentation":
        from cableroute.training.segmentation.record import record_segmentation_data

        out = record_segmentation_data(
            args.out,
            clips=args.clips,
            frames_per_clip=args.frames_per_clip,
            seed=args.seed,
            width=args.width,
            height=args.height,
        )
        print(f"segmentation data: {out}", file=sys.stderr)
        return 0
    if args.what == "synth-segmentation":
        from cableroute.training.segmentation.domain_random import (
            DomainRandomConfig,
            write_domain_random,
        )

        cfg = DomainRandomConfig(size=tuple(args.size), width_px=tuple(args.width_px))
        write_domain_random(args.out, args.frames, seed=args.seed, config=cfg)
        print(f"domain-random frames: {args.out}", file=sys.stderr)
        return 0
    if args.what == "segmentation":
        return _run_segmentation(args, command)
    from cableroute.cli.primitives_cli import run_train

    return int(run_train(args) or 0)


def _thresholds(args: argparse.Namespace):
    from cableroute.perception.color_filter import HSVThresholds

    if args.hsv is None:
        return None
    lo, hi, s_min, v_min = args.hsv
    ranges = ((lo, hi),) if lo <= hi else ((lo, 179), (0, hi))
    return HSVThresholds(ranges, sat_min=s_min, val_min=v_min)


def _run_segmentation(args: argparse.Namespace, command: str) -> int:
    from cableroute.core.errors import PerceptionError

    _check_segmentation_options(args)

    colour = None if args.cable_color == "auto" else args.cable_color
    method = "background" if args.background else "color"
    if args.frames is not None:
        from cableroute.training.segmentation.own_frames import train_on_own_frames

        rep = train_on_own_frames(
            args.frames,
            args.out,
            method=method,
            cable_color=colour,
            hsv=_thresholds(args),
            n_colors=args.colors,
            background=args.background,
            init=args.init or "shipped",
            epochs=8 if args.epochs is None else args.epochs,
            batch_size=8 if args.batch_size is None else args.batch_size,
            lr=args.lr,
            val_fraction=0.2 if args.val_fraction is None else args.val_fraction,
            every=args.every,
            net_labels=args.net_labels,
            gt=args.gt,
            seed=args.seed,
            threads=args.threads,
            num_workers=min(args.workers, 1) if args.workers else 1,
            command=command,
        )
        lab = rep.labels
        print(
            f"labels: {lab.labelled} of {lab.frames} frames ({lab.method}); trained on "
            f"{rep.n_train}, held out {rep.n_val}",
            file=sys.stderr,
        )
        print(f"held-out IoU against the recipe's own labels: {rep.val_iou_labels:.3f}")
        if rep.val_gt:
            g = rep.val_gt
            print(
                f"held-out against the ground truth ({g['frames']} frames): IoU {g['iou']:.3f}  "
                f"P {g['precision']:.3f}  R {g['recall']:.3f}  F1 {g['f1']:.3f}"
            )
        print(f"weights: {rep.weights_path}  ({rep.seconds:.0f} s)", file=sys.stderr)
        return 0

    from cableroute.training.segmentation.train import train_segmentation

    if args.make_masks:
        from cableroute.training.segmentation.data import frame_indices, masks_from_frames, read_rgb
        from cableroute.training.segmentation.self_label import estimate_cable_color

        if len(args.data) != 1:
            raise PerceptionError("--make-masks labels one --data folder at a time")
        if method == "background":
            raise PerceptionError("--background labels --frames; for --data use the colour filter")
        thresholds = _thresholds(args)
        if thresholds is None:
            folder = args.data[0]
            frames = [read_rgb(f"{folder}/frames/{i:06d}.png") for i in frame_indices(folder)[:60]]
            thresholds = estimate_cable_color(frames, hue=colour, n_colors=args.colors).thresholds
        masks_from_frames(args.data[0], thresholds)
    repeats = args.repeats * len(args.data) if len(args.repeats) == 1 else args.repeats
    report = train_segmentation(
        args.data,
        args.out,
        epochs=12 if args.epochs is None else args.epochs,
        batch_size=4 if args.batch_size is None else args.batch_size,
        lr=args.lr
        if args.lr is not None
        else (5e-3 if (args.init or "scratch") == "scratch" else 1e-3),
        seed=args.seed,
        resume=not args.no_resume,
        command=command,
        image_size=tuple(args.image_size),
        crop=None if args.crop is None else tuple(args.crop),
        scale_range=tuple(args.scale_range),
        unshuffle=args.unshuffle,
        base=args.base,
        depth=args.depth,
        decoder_convs=args.decoder_convs,
        repeats=repeats,
        cable_bias=args.cable_bias,
        p_recolor=args.p_recolor,
        p_hue=args.p_hue,
        p_background=args.p_background,
        val_fraction=0.1 if args.val_fraction is None else args.val_fraction,
        init=args.init or "scratch",
        num_workers=args.workers,
        threads=args.threads,
    )
    print(report, file=sys.stderr)
    return 0
