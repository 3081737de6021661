"""Estimate the cable's spatial state on a recorded stream or a live RealSense.

Segmentation -> Reeb-graph initialisation -> CPD tracking -> spatial state w.r.t. the
scenario's fixtures, per frame. Writes an annotated video and a per-frame JSON (nodes,
confidence, signs, flags). The scenario gives the fixture positions and the cable's length
and clamped end (a recording made by ``cableroute record --sim`` carries its own).

Examples::

    cableroute perceive out/rec/sim-run                       # uses out/rec/sim-run/scenario.toml
    cableroute perceive out/rec/run1 --scenario my_rig.toml --camera-json out/camera.json
    cableroute perceive --realsense --camera-json out/camera.json --scenario my_rig.toml \\
        --frames 300 --out out/live
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cableroute.cli import argtypes
from cableroute.cli._rig_args import add_realsense_arguments, open_realsense
from cableroute.core.errors import CableRouteError, RigError

HELP = "estimate the cable's spatial state on a recording or a live camera"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", default=None, help="recording folder")
    p.add_argument("--scenario", default=None, help="scenario name or .toml (fixtures, cable)")
    p.add_argument("--camera-json", default=None, help="calibrated camera.json to use")
    p.add_argument(
        "--frames", type=argtypes.positive, default=None, help="stop after this many frames"
    )
    p.add_argument(
        "--segmenter",
        default="auto",
        choices=["auto", "unet", "color"],
        help="auto: the shipped U-Net if installed, else the colour filter",
    )
    p.add_argument("--out", default="out/perceive", help="output folder")
    p.add_argument("--video", default=None, help="video path (default OUT/perceive.mp4; .gif ok)")
    p.add_argument("--no-video", action="store_true", help="write the JSON only")
    p.add_argument(
        "--video-fps",
        type=argtypes.real(0.0, 240.0, low_open=True),
        default=None,
        help="default: the stream's rate",
    )
    add_realsense_arguments(p)


def _segmenter(name: str):
    if name == "auto":
        return None
    from cableroute.perception.segmenter import ColorFilterSegmenter, Segmenter

    return Segmenter.default() if name == "unet" else ColorFilterSegmenter()


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from cableroute.rig.camera_file import load_camera_file
    from cableroute.rig.perceive import (
        PerceptionLog,
        VideoSink,
        annotate,
        estimate_stream,
        estimate_to_dict,
        estimator_for,
    )
    from cableroute.scenario import load_scenario

    if bool(args.realsense) == bool(args.source):
        raise RigError("give exactly one source: a recording folder or --realsense")
    if args.source and not Path(args.source).is_dir():
        raise RigError(f"{args.source}: no such recording folder")
    argtypes.output_folder(args.out, "--out")
    if not args.no_video:
        argtypes.output_file(args.video, "--video", (".mp4", ".gif"))
    scenario_path = args.scenario
    if scenario_path is None and args.source and (Path(args.source) / "scenario.toml").is_file():
        scenario_path = Path(args.source) / "scenario.toml"
    if scenario_path is None:
        raise RigError("--scenario is needed (the fixtures and the cable of this rig)")
    sc = load_scenario(scenario_path)
    if args.realsense:
        if not args.camera_json:
            raise RigError("--realsense needs --camera-json (run cableroute calibrate first)")
        camera = open_realsense(args, load_camera_file(args.camera_json).pose)
        source, total, fps = camera.source, args.frames, float(args.rate)
    else:
        from cableroute.rig.folder import FolderCamera

        camera = FolderCamera(args.source, camera_file=args.camera_json)
        if not camera.calibrated:
            raise RigError(
                f"{args.source}: camera.json has no pose; pass --camera-json from calibrate"
            )
        source = str(args.source)
        total = len(camera) if args.frames is None else min(args.frames, len(camera))
        stamps = [f.timestamp for f in camera.frames[: max(total, 2)]]
        dt = (stamps[-1] - stamps[0]) / max(len(stamps) - 1, 1)
        fps = 1.0 / dt if dt > 0 else 10.0
    estimator = estimator_for(sc, _segmenter(args.segmenter))
    out = Path(args.out)
    video = None
    if not args.no_video:
        video = VideoSink(args.video or out / "perceive.mp4", args.video_fps or min(fps, 30.0))
    log = PerceptionLog(source, sc, estimator.segmenter_name, [])
    try:
        stream = estimate_stream(camera, estimator, total)
        for k, (frame, est) in enumerate(tqdm(stream, total=total, desc="perceive", unit="frame")):
            log.frames.append(estimate_to_dict(k, frame, est))
            if video is not None:
                video.add(annotate(frame, est, sc, k))
    except KeyboardInterrupt:
        print("interrupted: writing what was estimated so far", file=sys.stderr)
    except CableRouteError as exc:  # a bad frame: keep the estimates of the frames before it
        if not log.frames:
            raise
        path = log.save(out / "perception.json")
        raise RigError(f"{exc} (the {len(log.frames)} frames before it are in {path})") from None
    finally:
        if video is not None:
            video.close()
        if hasattr(camera, "close"):
            camera.close()
    path = log.save(out / "perception.json")
    lost = sum(f["lost"] for f in log.frames)
    last = log.frames[-1] if log.frames else None
    print(f"{len(log.frames)} frames ({lost} lost), segmenter {estimator.segmenter_name}")
    if last is not None and last["signs"] is not None:
        words = " ".join(
            f"{p.name}:{'L' if s > 0 else 'R'}"
            for p, s in zip(sc.fixture_points(), last["signs"], strict=True)
        )
        print(f"last frame: {words} (confidence {last['confidence']:.2f})")
    print(f"json: {path}" + (f"\nvideo: {video.path}" if video is not None else ""))
    return 0
