"""Record an RGB-D stream (rgb/, depth/, camera.json) from a live RealSense or the simulator.

Examples::

    # on the rig: 10 frames of the ChArUco board for calibrate, then a routing run
    cableroute record out/rec/board --realsense --frames 10
    cableroute record out/rec/run1 --realsense --camera-json out/camera.json --frames 300

    # in simulation: the board on the table seen from a moved camera, then a routing episode
    cableroute record out/rec/sim-board --sim default --board --board-xy 0 0.17 \\
        --camera-position 0.08 -0.05 0.95 --frames 3
    cableroute record out/rec/sim-run --sim default --route rule --fps 2 --seed 1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cableroute.cli import argtypes
from cableroute.cli._rig_args import (
    add_board_arguments,
    add_realsense_arguments,
    board_from_args,
    open_realsense,
)
from cableroute.core.errors import RigError

HELP = "record an RGB-D stream from a RealSense or the simulator"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="recording folder to create")
    p.add_argument(
        "--frames",
        type=argtypes.positive,
        default=10,
        help="frames to record (default 10; --route: the whole episode)",
    )
    p.add_argument("--depth-format", default="png", choices=["png", "npy"])
    p.add_argument("--rgb-format", default="png", choices=["png", "jpg"])
    p.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    p.add_argument(
        "--camera-json", default=None, help="calibrated camera.json whose pose the frames carry"
    )
    add_realsense_arguments(p)
    g = p.add_argument_group("simulator")
    g.add_argument("--sim", default=None, metavar="SCENARIO", help="record the simulated camera")
    g.add_argument(
        "--seed", type=argtypes.seed, default=None, help="trial seed (jitter, depth noise)"
    )
    g.add_argument("--route", default=None, metavar="POLICY", help="record a routing episode")
    g.add_argument(
        "--fps",
        type=argtypes.real(0.1, 1000.0),
        default=2.0,
        help="frames per simulated second (0.1 .. 1000)",
    )
    g.add_argument("--board", action="store_true", help="put the ChArUco board on the table")
    g.add_argument(
        "--camera-position", type=argtypes.real(), nargs=3, default=None, metavar=("X", "Y", "Z")
    )
    g.add_argument(
        "--camera-target", type=argtypes.real(), nargs=3, default=None, metavar=("X", "Y", "Z")
    )
    add_board_arguments(p)


def _sim_scenario(args: argparse.Namespace):
    from dataclasses import replace

    from cableroute.core.errors import ScenarioError
    from cableroute.scenario import load_scenario, validate_scenario
    from cableroute.scenario.generate import trial_scenario

    sc = trial_scenario(load_scenario(args.sim), args.seed)
    if args.camera_position is None and args.camera_target is None:
        return sc
    cam = sc.camera
    if args.camera_position is not None:
        cam = replace(cam, position=tuple(args.camera_position))
    if args.camera_target is not None:
        cam = replace(cam, target=tuple(args.camera_target))
    sc = replace(sc, camera=cam)
    try:  # before any folder is made or frame rendered
        validate_scenario(sc)
    except ScenarioError as exc:
        raise RigError(f"--camera-position/--camera-target: {exc}") from None
    return sc


def _record_sim(args: argparse.Namespace):
    from cableroute.rig.folder import RecordingWriter, record
    from cableroute.scenario import save_scenario
    from cableroute.sim import CableWorld, SimCamera

    sc = _sim_scenario(args)
    source = f"SimCamera {sc.name} seed {args.seed}"
    if args.route is None:
        board = None
        if args.board:
            from cableroute.sim.board import TableBoard

            spec, placement = board_from_args(args, default_thickness=0.0002)
            board = TableBoard(spec, placement)
        world = CableWorld(sc, board=board)
        cam = SimCamera(world, seed=args.seed or 0)
        try:
            writer = record(
                cam,
                args.out,
                args.frames,
                between=lambda: world.run(1.0 / args.fps),
                depth_format=args.depth_format,
                rgb_format=args.rgb_format,
                source=source,
                overwrite=args.overwrite,
            )
        finally:
            cam.close()
        save_scenario(sc, Path(args.out) / "scenario.toml")
        return writer
    if args.board:
        raise RigError("--board is for calibration recordings, not with --route")
    from cableroute.evaluation.episode import run_episode
    from cableroute.primitives.registry import make_policy

    make_policy(args.route)  # an unknown or unusable policy fails before the folder is made

    writer = RecordingWriter(
        args.out,
        depth_format=args.depth_format,
        rgb_format=args.rgb_format,
        source=source + f" route {args.route}",
        overwrite=args.overwrite,
    )
    cameras = []

    def attach(world) -> None:
        cam = SimCamera(world, seed=args.seed or 0)
        cameras.append(cam)
        writer.write(cam.capture())
        every = max(1, int(round(1.0 / (args.fps * world.timestep))))
        world.add_step_callback(lambda w: writer.write(cam.capture()), every=every)
        save_scenario(world.scenario, Path(args.out) / "scenario.toml")

    try:
        # the episode builds the trial scenario from --seed itself (same jitter as _sim_scenario)
        out = run_episode(_sim_scenario(args), args.route, seed=None, on_world=attach)
    finally:
        for cam in cameras:
            cam.close()
    verdict = (
        "success"
        if out.record.success
        else f"failure {out.record.failure_mode or out.record.error}"
    )
    print(f"episode: {verdict}, {len(out.record.steps)} steps", file=sys.stderr)
    return writer


def run(args: argparse.Namespace) -> int:
    from cableroute.rig.camera_file import load_camera_file
    from cableroute.rig.folder import record

    if bool(args.realsense) == bool(args.sim):
        raise RigError("give exactly one source: --realsense or --sim SCENARIO")
    argtypes.output_folder(args.out, "out")
    if args.realsense:
        pose = load_camera_file(args.camera_json).pose if args.camera_json else None
        with open_realsense(args, pose) as cam:
            writer = record(
                cam,
                args.out,
                args.frames,
                depth_format=args.depth_format,
                rgb_format=args.rgb_format,
                source=cam.source,
                overwrite=args.overwrite,
            )
    else:
        if args.camera_json:
            raise RigError("--camera-json is for --realsense; the simulator knows its pose")
        writer = _record_sim(args)
    state = "calibrated" if writer.camera_file and writer.camera_file.calibrated else "no pose"
    print(f"wrote {writer.count} frames to {args.out} ({state})")
    return 0
