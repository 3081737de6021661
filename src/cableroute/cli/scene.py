"""Render the RGB and depth of a scenario's initial scene.

Examples::

    cableroute scene default --out out/scene.png
    cableroute scene my_scenario.toml --out scene.png --seed 4 --no-noise
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cableroute.cli import argtypes

HELP = "render the RGB-D image of a scenario"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="shipped scenario name, gen:<seed>, hard:<seed> or path to a .toml file"
    )
    p.add_argument(
        "--out", default="out/scene.png", help="output PNG or JPEG (RGB | depth side by side)"
    )
    p.add_argument(
        "--seed", type=argtypes.seed, default=None, help="trial seed (jitter); default: unjittered"
    )
    p.add_argument("--no-noise", action="store_true", help="switch the depth noise model off")


def run(args: argparse.Namespace) -> int:
    import imageio.v2 as imageio
    import numpy as np

    from cableroute.core.spatial import spatial_state
    from cableroute.perception.viz import depth_to_rgb, draw_state
    from cableroute.scenario.generate import trial_scenario
    from cableroute.scenario.io import load_scenario
    from cableroute.sim import CableWorld, SimCamera

    argtypes.output_file(args.out, "--out", (".png", ".jpg", ".jpeg"))
    sc = trial_scenario(load_scenario(args.scenario), args.seed)
    world = CableWorld(sc)
    cam = SimCamera(world, seed=args.seed or 0, depth_noise=False if args.no_noise else None)
    frame = cam.capture()
    cam.close()
    state = spatial_state(
        world.cable_nodes(), world.fixture_positions(), cable_radius=sc.cable.radius
    )
    names = [p.name for p in world.fixture_points]
    annotated = draw_state(
        frame.rgb,
        frame.intrinsics,
        frame.pose,
        fixtures=world.fixture_positions(),
        signs=state.signs,
        goal=sc.goal_signs(),
        names=names,
        lines=[f"{sc.name}: current/goal side of each fixture (L/R)"],
    )
    depth = depth_to_rgb(frame.depth)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(out, np.concatenate([annotated, depth], axis=1))
    finite = np.isfinite(frame.depth)
    print(
        f"{sc.name}: wrote {out} ({frame.rgb.shape[1]}x{frame.rgb.shape[0]} RGB + depth, "
        f"depth {np.nanmin(frame.depth):.3f}-{np.nanmax(frame.depth):.3f} m, {100 * (1 - finite.mean()):.1f}% no reading)"
    )
    return 0
