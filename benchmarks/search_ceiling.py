"""How much of a suite the primitives can route at all: the annotator's search as a policy.

At every step the annotator's joint search (``--n-stretch`` stretch candidates, each followed by
``--n-route`` cross/insert candidates, all from the same saved state: the rule's action, channel-
axis actions and random variations of the rule, see docs/primitives.md) runs from the *true*
cable state, and the best pair is executed; then the plan is made again from the true state.
This is not a robot policy (it resets the simulator and sees the ground truth): it bounds what
picking among these candidates can reach, so a scenario it cannot route needs other motions,
not a better learner. Success is the strict judge on the final cable; a pair the search scored
as over-stretching ends the trial (mode A), as in the evaluation.

Usage::

    MUJOCO_GL=egl python benchmarks/search_ceiling.py hard:1000009 hard:1000013 --budget 6

Prints one line per scenario (routed or not, steps, seconds) and ends with a ``name=value`` line.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from cableroute.evaluation.trials import TrialSpec, resolve_scenario  # noqa: E402
from cableroute.sim.task import RoutingTask  # noqa: E402
from cableroute.training.primitives.annotator import (  # noqa: E402
    AnnotatorConfig,
    _joint_search,
    _plan,
    _signs,
    execute_candidate,
)


def search_episode(name: str, seed: int, cfg: AnnotatorConfig, budget: int) -> dict:
    """Route scenario ``name`` (trial ``seed``'s jitter, as the evaluation) with the search."""
    spec = TrialSpec(
        scenario=name, policy="rule", perception="ground_truth", closed_loop=True, seed=seed
    )
    task = RoutingTask(resolve_scenario(spec), seed=seed, config=cfg.execution())
    rng = np.random.default_rng([seed, 11])
    goal = [int(v) for v in task.scenario.goal_signs()]
    signs, _ = _signs(task.world, cfg.n_nodes)
    limit = len(_plan(task, signs)) + budget
    steps, why = 0, ""
    while steps < limit:
        signs, _ = _signs(task.world, cfg.n_nodes)
        plan = _plan(task, signs)
        if not plan:
            break
        step = plan[0]
        start = task.save()
        demos = _joint_search(task, step, cfg, rng, {})
        task.restore(start)
        steps += 1
        for demo in demos:  # the best stretch, then the best cross/insert after it
            before, _ = _signs(task.world, cfg.n_nodes)
            out = execute_candidate(
                task,
                str(demo["kind"]),
                step,
                demo["pick"],
                demo["pick_yaw"],
                demo["place"],
                cfg,
                before,
            )
            if out.detail == "over-stretched":
                return {"routed": False, "steps": steps, "why": "A: over-stretched"}
            if not out.grasped:
                break
        if task.robots[0].holding or task.robots[1].holding:
            task.release_all()
    verdict = task.judge(goal)
    if not verdict.success:
        why = verdict.reason or "; ".join(f.reason for f in verdict.fixtures if not f.ok)
    return {"routed": bool(verdict.success), "steps": steps, "why": why}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+", help="scenario names (hard:<seed>, gen:<seed>, ...)")
    ap.add_argument("--seed", type=int, default=0, help="trial seed (the evaluation's: 0)")
    ap.add_argument("--budget", type=int, default=10, help="steps beyond the initial plan")
    ap.add_argument("--n-stretch", type=int, default=4)
    ap.add_argument("--n-route", type=int, default=4)
    args = ap.parse_args()
    cfg = AnnotatorConfig(n_stretch=args.n_stretch, n_route=args.n_route)
    routed = 0
    t_all = time.perf_counter()
    for name in args.scenarios:
        t0 = time.perf_counter()
        res = search_episode(name, args.seed, cfg, args.budget)
        routed += res["routed"]
        print(
            f"{name:<16} {'routed' if res['routed'] else 'FAILED':<7} {res['steps']:>3} steps "
            f"{time.perf_counter() - t0:7.1f} s  {res['why'][:90]}",
            flush=True,
        )
    n = len(args.scenarios)
    print(
        f"search_routed={routed} scenarios={n} n_stretch={args.n_stretch} n_route={args.n_route} "
        f"budget={args.budget} wall_s={time.perf_counter() - t_all:.0f}"
    )


if __name__ == "__main__":
    main()
