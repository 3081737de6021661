"""Calibration benchmark: ChArUco + table-plane calibration against the simulator's true pose.

For each of ``--poses`` random camera poses (0.8-1.1 m above the table, up to ~15 deg off
vertical, looking near the board), the default ChArUco board (9x6 squares of 45 mm, DICT_4X4_50)
lies on the simulated table at a random yaw; the simulated D435-like camera (640x480, depth
noise on) takes ``--frames`` frames and :func:`cableroute.rig.calibration.calibrate` finds
``T_table_camera``. Printed per method (board PnP only; board + RANSAC table plane): mean, median
and max translation error (mm) and rotation error (deg) against the true pose, and the height of
the table as the depth sensor sees it through the found pose (|median z| of the table's depth
points, mm: what the estimator's -1..+20 cm band depends on).

``--depth-scale 1.01`` makes the simulated depth read 1 % long (a badly calibrated stereo
depth): the board-only pose is then still right but the depth's table sits ~1 cm off z = 0,
and the plane refinement trades a few mm of pose for a depth table at z = 0.

Examples:
    .venv/bin/python benchmarks/calibration.py
    .venv/bin/python benchmarks/calibration.py --poses 20 --frames 3 --seed 1
    .venv/bin/python benchmarks/calibration.py --depth-scale 1.01
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

from cableroute.core.interfaces import RGBDFrame  # noqa: E402
from cableroute.rig.calibration import (  # noqa: E402
    BoardPlacement,
    calibrate,
    pose_error,
    table_points,
)
from cableroute.scenario import load_scenario  # noqa: E402
from cableroute.sim import CableWorld, SimCamera  # noqa: E402
from cableroute.sim.board import TableBoard  # noqa: E402


def table_height_mm(frames, pose) -> float:
    """|median z| of the depth points near the table (|z| < 3 cm), mm: the depth table's offset
    from z = 0 at the image's typical point."""
    z = np.concatenate([table_points(f.depth, f.intrinsics, pose)[:, 2] for f in frames])
    z = z[np.abs(z) < 0.03]
    return 1000.0 * abs(float(np.median(z)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--frames", type=int, default=2, help="frames per calibration")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--depth-scale", type=float, default=1.0)
    ap.add_argument("--quick", action="store_true", help="3 poses, 1 frame each (make bench)")
    args = ap.parse_args()
    if args.quick:
        args.poses, args.frames = 3, 1

    rng = np.random.default_rng(args.seed)
    base = load_scenario("default")
    rows = {"board only": [], "board + table plane": []}
    seconds = []
    for k in range(args.poses):
        position = (rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.1), rng.uniform(0.8, 1.1))
        target = (rng.uniform(-0.05, 0.1), rng.uniform(0.05, 0.25), 0.0)
        sc = replace(base, camera=replace(base.camera, position=position, target=target))
        placement = BoardPlacement(
            rng.uniform(0.0, 0.08), rng.uniform(0.14, 0.2), rng.uniform(-0.4, 0.4), 0.0002
        )
        board = TableBoard(placement=placement)
        world = CableWorld(sc, board=board, settle_time=0.05)
        cam = SimCamera(world, seed=k)
        try:
            frames = [cam.capture() for _ in range(args.frames)]
        finally:
            cam.close()
        if args.depth_scale != 1.0:
            frames = [
                RGBDFrame(f.rgb, f.depth * np.float32(args.depth_scale), f.intrinsics, f.pose)
                for f in frames
            ]
        t0 = time.perf_counter()
        cal = calibrate(frames, board.spec, placement)
        seconds.append(time.perf_counter() - t0)
        for name, pose in (("board only", cal.board_pose), ("board + table plane", cal.pose)):
            dt, dr = pose_error(pose, cam.pose)
            rows[name].append((1000 * dt, dr, table_height_mm(frames, pose)))
        print(
            f"pose {k:2d}: camera at ({position[0]:+.2f}, {position[1]:+.2f}, {position[2]:.2f}) m, "
            f"{cal.board.n_corners} corners, {cal.board.rms_px:.3f} px RMS; "
            f"{rows['board + table plane'][-1][0]:.2f} mm, {rows['board + table plane'][-1][1]:.3f} deg",
            flush=True,
        )
    print(
        f"\n{args.poses} poses, {args.frames} frames each, depth scale {args.depth_scale:g}, "
        f"seed {args.seed}; calibrate() {1000 * np.mean(seconds):.0f} ms per pose"
    )
    print(
        f"{'method':<22} {'t mean':>7} {'t med':>7} {'t max':>7} (mm)  {'R mean':>7} {'R med':>7} "
        f"{'R max':>7} (deg)  {'depth table |med z|':>20} (mm)"
    )
    for name, r in rows.items():
        a = np.array(r)
        print(
            f"{name:<22} {a[:, 0].mean():7.2f} {np.median(a[:, 0]):7.2f} {a[:, 0].max():7.2f}       "
            f"{a[:, 1].mean():7.3f} {np.median(a[:, 1]):7.3f} {a[:, 1].max():7.3f}        "
            f"{np.median(a[:, 2]):20.2f}"
        )
    a = np.array(rows["board + table plane"])
    b = np.array(rows["board only"])
    print(
        f"headline: max {a[:, 0].max():.2f} mm / {a[:, 1].max():.3f} deg with the plane "
        f"(board only: {b[:, 0].max():.2f} mm / {b[:, 1].max():.3f} deg); "
        f"rotation error ratio {b[:, 1].mean() / max(a[:, 1].mean(), 1e-12):.1f}x"
    )


if __name__ == "__main__":
    main()
