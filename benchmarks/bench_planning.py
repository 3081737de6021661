"""Time the spatial state, the planner and its length check (pure numpy, CPU).

    .venv/bin/python benchmarks/bench_planning.py

Prints one line per case, then one line of ``name=value`` headline figures (microseconds).
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import best_of

from cableroute.core.planning import CableReach, plan_route
from cableroute.core.spatial import spatial_state
from cableroute.core.types import FixturePoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="accepted for make bench (already fast)")
    ap.parse_args()
    rng = np.random.default_rng(0)
    figures = {}
    x = np.linspace(0.0, 0.8, 50)
    nodes = np.stack([x, 0.05 * np.sin(8 * x), np.zeros(50)], axis=1)
    for k in (6, 50):
        fixtures = np.stack([rng.uniform(0, 0.8, k), rng.uniform(-0.1, 0.1, k)], axis=1)
        t = best_of(lambda f=fixtures: spatial_state(nodes, f, cable_radius=0.006), number=20)
        print(f"spatial_state N=50 K={k}: {t * 1e6:.1f} us")
        figures[f"spatial_N50_K{k}_us"] = t * 1e6
    for k in (20, 200, 2000):
        pts = [FixturePoint(f"F{i}", (i * 1e-3, 0.0), 1, f"F{i}", "single") for i in range(k)]
        cur, goal = rng.choice([-1, 1], k), rng.choice([-1, 1], k)
        t = best_of(lambda p=pts, c=cur, g=goal: plan_route(c, g, p), number=3)
        print(f"plan_route K={k} ({int(np.sum(cur != goal))} steps): {t * 1e6:.1f} us")
        figures[f"plan_K{k}_us"] = t * 1e6
    # The length check: the taut goal route round the post surfaces, O(K^3) in the posts.
    reach = CableReach((0.0, 0.0, 0.0), 10.0, radius=0.006, clamp_length=0.02)
    for k in (6, 12, 24, 48):
        xs = 0.05 + 0.08 * np.arange(k)
        pts = [
            FixturePoint(f"F{i}", (xs[i], 0.03 * (-1) ** i), int(-((-1) ** i)), f"F{i}", "single")
            for i in range(k)
        ]
        cur, goal = -np.array([p.goal for p in pts]), [p.goal for p in pts]
        bare = best_of(lambda p=pts, c=cur, g=goal: plan_route(c, g, p), number=3)
        full = best_of(lambda p=pts, c=cur, g=goal: plan_route(c, g, p, reach=reach), number=3)
        print(
            f"plan_route K={k} zigzag: {bare * 1e6:.1f} us, with the length check "
            f"{full * 1e6:.1f} us ({full / bare:.0f}x)"
        )
        figures[f"plan_checked_K{k}_us"] = full * 1e6
        figures[f"plan_checked_K{k}_ratio"] = full / bare
    print(" ".join(f"{name}={value:.1f}" for name, value in figures.items()))


if __name__ == "__main__":
    main()
