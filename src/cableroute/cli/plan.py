"""Print the plan from a scenario's initial spatial state to its goal.

Examples::

    cableroute plan default
    cableroute plan paper-4 --seed 2
"""

from __future__ import annotations

import argparse

from cableroute.cli import argtypes

HELP = "print the plan of a scenario"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="shipped scenario name, gen:<seed>, hard:<seed> or path to a .toml file"
    )
    p.add_argument(
        "--seed", type=argtypes.seed, default=None, help="trial seed (jitter); default: unjittered"
    )


def run(args: argparse.Namespace) -> int:
    from cableroute.core.planning import plan_route
    from cableroute.core.spatial import sign_word, spatial_state
    from cableroute.scenario.generate import trial_scenario
    from cableroute.scenario.io import load_scenario
    from cableroute.sim import CableWorld

    sc = trial_scenario(load_scenario(args.scenario), args.seed)
    world = CableWorld(sc)
    points = world.fixture_points
    state = spatial_state(
        world.cable_nodes(), world.fixture_positions(), cable_radius=sc.cable.radius
    )
    plan = plan_route(state, sc.goal_signs(), points, reach=sc.cable_reach())
    print(f"scenario {sc.name}: {len(points)} fixture points")
    for i, p in enumerate(points):
        flag = "" if state.confident[i] else f"  (uncertain: {state.reasons[i]})"
        print(
            f"  {p.name:<12} now {sign_word(int(state.signs[i])):<5} goal {sign_word(p.goal)}{flag}"
        )
    print(f"plan ({len(plan)} steps):")
    for line in plan.describe().splitlines():
        print("  " + line)
    return 0
