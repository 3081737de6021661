"""Simulation speed per cable preset and resolution, with and without rendering.

For each preset (at its default resolution) and for the red rope at several resolutions, runs
the same scripted manipulation (stretch-hold, cross over a post, release) and prints:

- ``realtime``: simulated seconds per wall-clock second without rendering;
- ``render_fps``: 640x480 RGB + depth frames per wall-clock second (EGL / Mesa llvmpipe here);
- for the resolutions: ``shape_err_mm``, the RMS distance of the 50 resampled nodes from the
  finest resolution's (61 vertices: MuJoCo needs edges longer than the 12 mm diameter) result after the same manipulation (accuracy traded for speed);
- ``selfcollide_cost``: CPU time of the manipulation with the cable's self-collision on
  (``selfcollide="auto"``, the default) over the same with it off, red rope, best of 3 each;
- ``bookkeeping``: wall time of the manipulation over the time spent inside ``mj_step`` (the
  safety monitors, the stability checks and the arms' control loop read after every physics
  step make up the rest), red rope, best of 3.

Usage::

    MUJOCO_GL=egl python benchmarks/sim_speed.py [--quick]

Ends with one line of ``name=value`` pairs (headline: red rope at its default resolution).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from cableroute.scenario.cables import PRESETS  # noqa: E402
from cableroute.scenario.model import FixtureSpec, Scenario  # noqa: E402
from cableroute.sim import CableWorld, SimCamera, make_robots  # noqa: E402


def scenario(cable) -> Scenario:
    return Scenario(
        name="bench",
        cable=cable,
        fixed_end=(-0.38, 0.0, 0.0),
        fixtures=(FixtureSpec("A", "single", (0.0, 0.03), (-1,)),),
    )


def manipulate(world: CableWorld) -> None:
    r0, r1 = make_robots(world)
    r0.pick(-0.1, 0.0, 0.0, 0.025)
    r0.place(-0.1, 0.0)
    r1.pick(0.1, 0.0, 0.0)
    r1.place(0.08, 0.08)
    r1.release()
    r0.release()


def measure(cable) -> tuple[float, np.ndarray, float]:
    world = CableWorld(scenario(cable))
    t0, s0 = time.perf_counter(), world.time
    manipulate(world)
    realtime = (world.time - s0) / (time.perf_counter() - t0)
    return realtime, world.cable_nodes(50), world.time - s0


def selfcollide_cost(cable, repeats: int = 3) -> float:
    """CPU-time ratio of the manipulation with the cable's self-collision on and off."""
    import cableroute.sim.mjcf as mjcf

    saved = mjcf.CABLE_SELFCOLLIDE
    best = {}
    try:
        for mode in ("none", "auto"):
            mjcf.CABLE_SELFCOLLIDE = mode
            times = []
            for _ in range(repeats):
                world = CableWorld(scenario(cable))
                t0 = time.process_time()
                manipulate(world)
                times.append(time.process_time() - t0)
            best[mode] = min(times)
    finally:
        mjcf.CABLE_SELFCOLLIDE = saved
    return best["auto"] / best["none"]


def bookkeeping_ratio(cable, repeats: int = 3) -> float:
    """Wall time of the manipulation over its time inside ``mujoco.mj_step`` (best of
    ``repeats``): 1.0 would mean no per-step Python work at all."""
    import cableroute.sim.world as world_module

    real_step = mujoco.mj_step
    inside = [0.0]

    def timed_step(m, d) -> None:
        t = time.perf_counter()
        real_step(m, d)
        inside[0] += time.perf_counter() - t

    ratios = []
    world_module.mujoco.mj_step = timed_step
    try:
        for _ in range(repeats):
            world = CableWorld(scenario(cable))
            inside[0] = 0.0
            t0 = time.perf_counter()
            manipulate(world)
            ratios.append((time.perf_counter() - t0) / inside[0])
    finally:
        world_module.mujoco.mj_step = real_step
    return min(ratios)


def hanging_shape(cable) -> np.ndarray:
    world = CableWorld(scenario(cable))
    r0, _ = make_robots(world)
    r0.pick(0.22, 0.0, 0.0, 0.10)
    r0.move([[0.15, 0.15, 0.10]])
    world.run(1.0)
    return world.cable_nodes(50)


def render_fps(cable, frames: int) -> float:
    world = CableWorld(scenario(cable))
    cam = SimCamera(world, seed=0)
    cam.capture()  # creates the GL context
    t0 = time.perf_counter()
    for _ in range(frames):
        cam.capture()
    fps = frames / (time.perf_counter() - t0)
    cam.close()
    return fps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer presets/resolutions")
    args = ap.parse_args()
    presets = ["rope-red", "usb-red"] if args.quick else list(PRESETS)
    resolutions = (
        [21, 41, 61] if args.quick else [21, 31, 41, 51, 61]
    )  # 6 mm rope: edges must exceed 12 mm
    frames = 5 if args.quick else 20

    print(f"{'preset':<15}{'vertices':>9}{'realtime':>10}{'render_fps':>12}")
    headline = {}
    for name in presets:
        cable = PRESETS[name]
        rt, _, _ = measure(cable)
        fps = render_fps(cable, frames)
        print(f"{name:<15}{cable.vertices:>9}{rt:>10.2f}{fps:>12.1f}")
        if name == "rope-red":
            headline = {"realtime_factor": rt, "render_fps": fps}

    print(f"\nresolution (rope-red): accuracy vs speed, reference = {resolutions[-1]} vertices")
    print(f"{'vertices':>9}{'realtime':>10}{'ratio_vs_41':>12}{'shape_err_mm':>14}")
    results = {n: measure(PRESETS["rope-red"].with_resolution(n)) for n in resolutions}
    shapes = {n: hanging_shape(PRESETS["rope-red"].with_resolution(n)) for n in resolutions}
    ref_nodes = shapes[resolutions[-1]]
    base_rt = results[41][0] if 41 in results else results[resolutions[0]][0]
    for n in resolutions:
        rt = results[n][0]
        nodes = shapes[n]
        err = 1000 * float(np.sqrt(np.mean(np.sum((nodes - ref_nodes) ** 2, axis=1))))
        print(f"{n:>9}{rt:>10.2f}{rt / base_rt:>12.2f}{err:>14.1f}")
    err41 = (
        1000 * float(np.sqrt(np.mean(np.sum((shapes[41] - ref_nodes) ** 2, axis=1))))
        if 41 in shapes
        else float("nan")
    )
    cost = selfcollide_cost(PRESETS["rope-red"], repeats=2 if args.quick else 3)
    print(f"\nself-collision on/off, CPU time of the manipulation (rope-red): {cost:.3f}")
    bookkeeping = bookkeeping_ratio(PRESETS["rope-red"], repeats=2 if args.quick else 3)
    print(f"wall time over time inside mj_step (rope-red): {bookkeeping:.3f}")
    print(
        f"realtime_factor={headline['realtime_factor']:.2f} render_fps={headline['render_fps']:.1f} "
        f"realtime_21={results[21][0]:.2f} realtime_61={results[61][0]:.2f} shape_err_41_mm={err41:.1f} "
        f"selfcollide_cost={cost:.3f} bookkeeping={bookkeeping:.3f}"
    )


if __name__ == "__main__":
    main()
