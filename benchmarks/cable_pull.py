"""Straight pull: the tension a simulated cable carries against its strain, per preset.

One arm grasps the loose end of a straight cable (clamped at the other end), lifts it and pulls
it away from the clamp in 2 mm steps, settling 50 ms after each. After each step it records the
arm's true wrist tension (no sensor noise), the mean strain of the free edges and the largest
edge strain. A cable whose edges stay evenly strained carries a tension that grows with the
pull; one that **yields** stops carrying more (the tension levels off while single edges
stretch far beyond the rest): that is a numerical instability of the rod, not a material.

Prints per preset, for the rod's damping (``CableSpec.damping``) and for ``--compare``
dampings beside it, the tension at 5 % and 10 % mean strain (the judge's over-stretching
threshold, failure mode A), and the yield tension: the highest tension before the largest
edge strain runs more than 3 points ahead of the mean (``-``: no yield up to ``--pull``).

Usage::

    MUJOCO_GL=egl python benchmarks/cable_pull.py [--cables thin-rope-red,rope-red]
        [--scenario my_scenario.toml] [--compare 0.002,0.02] [--pull 0.12]

Ends with one line of ``name=value`` pairs.
"""

from __future__ import annotations

import argparse
import math
import os
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from cableroute.core.errors import SimulationError  # noqa: E402
from cableroute.scenario.cables import PRESETS, CableSpec  # noqa: E402
from cableroute.scenario.model import FixtureSpec, Scenario  # noqa: E402
from cableroute.sim import CableWorld, make_robots  # noqa: E402

STEP = 0.002
SETTLE = 0.05
UNEVEN = 0.03  # largest edge strain this far above the mean: the rod has yielded


def scenario(cable: CableSpec) -> Scenario:
    """A straight cable along +x from the clamp, one post well off its line."""
    return Scenario(
        name="pull",
        cable=cable,
        fixed_end=(-0.38, 0.0, 0.0),
        fixtures=(FixtureSpec("A", "single", (0.0, 0.25), (-1,)),),
    )


def pull(cable: CableSpec, distance: float) -> list[tuple[float, float, float]]:
    """(tension N, mean strain, largest strain) after each pull step, until ``distance``, a
    simulation failure or a tension of 40 N."""
    world = CableWorld(scenario(cable))
    _, arm = make_robots(world)
    verts = world.cable_vertices()
    end = verts[-3]
    grasp = arm.pick(float(end[0]), float(end[1]), 0.0)
    if not grasp.success:
        raise RuntimeError(f"{cable.name}: the pull's grasp failed: {grasp.message}")
    target = arm.position.copy()
    rows = []
    for _ in range(int(round(distance / STEP))):
        target = target + np.array([STEP, 0.0, 0.0])
        try:
            arm.move(target[None], guard_tension=False, speed=0.02)
            world.run(SETTLE)
        except SimulationError:
            break
        tension = float(np.linalg.norm(arm.true_wrench()[:3]))
        edges = np.linalg.norm(np.diff(world.cable_vertices(), axis=0), axis=1)
        strain = edges[1:-1] / cable.edge_length - 1.0  # free edges (the first is clamped)
        rows.append((tension, float(strain.mean()), float(strain.max())))
        if tension > 40.0:
            break
    return rows


def at_strain(rows, level: float) -> float:
    """Tension where the mean strain first reaches ``level`` (NaN: never)."""
    for tension, mean, _ in rows:
        if mean >= level:
            return tension
    return math.nan


def yield_tension(rows) -> float:
    """Highest tension before the strain first became uneven (NaN: it never did)."""
    best = 0.0
    for tension, mean, largest in rows:
        if largest - mean > UNEVEN:
            return best
        best = max(best, tension)
    return math.nan


def _fmt(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cables", default=",".join(PRESETS), help="comma-separated presets")
    ap.add_argument(
        "--compare", default="0.002,0.02", help="comma-separated rod dampings to run beside, s"
    )
    ap.add_argument(
        "--scenario", default=None, help="also pull the cable of this scenario (file or name)"
    )
    ap.add_argument("--pull", type=float, default=0.12, help="pull distance, m")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the first preset only, no dampings beside (make bench)",
    )
    args = ap.parse_args()
    if args.quick:
        args.cables, args.compare = next(iter(PRESETS)), ""
    compare = [float(v) for v in args.compare.split(",") if v]
    cables = [PRESETS[c] for c in args.cables.split(",") if c]
    if args.scenario:
        from cableroute.core.errors import CableRouteError
        from cableroute.scenario.io import load_scenario

        try:
            cables.append(load_scenario(args.scenario).cable)
        except CableRouteError as exc:
            ap.error(str(exc))
    summary = {}
    print(f"{'cable':15s} {'damping s':>9s} {'T@5% N':>7s} {'T@10% N':>8s} {'yield N':>8s}")
    for base in cables:
        name = base.name
        for damping in [base.damping, *[d for d in compare if d != base.damping]]:
            rows = pull(replace(base, damping=damping), args.pull)
            t5, t10, ty = at_strain(rows, 0.05), at_strain(rows, 0.10), yield_tension(rows)
            tag = "" if damping == base.damping else " (compare)"
            print(f"{name:15s} {damping:9.3g} {_fmt(t5):>7s} {_fmt(t10):>8s} {_fmt(ty):>8s}{tag}")
            if damping == base.damping:
                summary[f"{name}_tension_at_10pct"] = _fmt(t10)
                summary[f"{name}_yield"] = _fmt(ty)
    print(" ".join(f"{k}={v}" for k, v in summary.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
