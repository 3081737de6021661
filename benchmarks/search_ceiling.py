"""How much of a suite the primitives can route at all: the annotator's search as a policy.

At every step the annotator's joint search (``--n-stretch`` stretch candidates, each followed by
``--n-route`` cross/insert candidates, all from the same saved state: the rule's action, channel-
axis actions and random variations of the rule, see docs/primitives.md) runs from the *true*
cable state, and the best pair is executed; then the plan is made again from the true state
(and, when the signs say routed, a post the cable ends short of is routed again, as the
executor's ``confirm_route`` does from its estimate).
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
from cableroute.primitives.rule import RulePolicy  # noqa: E402
from cableroute.scenario.io import GENERATED_PREFIX, HARD_PREFIX, generated_seed  # noqa: E402
from cableroute.sim.task import RoutingTask  # noqa: E402
from cableroute.training.primitives.annotator import (  # noqa: E402
    AnnotatorConfig,
    _joint_search,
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
    executor = task.executor(RulePolicy())  # plans and confirms as the evaluation, on the truth
    limit = len(executor.plan(_signs(task.world, cfg.n_nodes)[0]).steps) + budget
    steps, why = 0, ""
    while steps < limit:
        signs, _ = _signs(task.world, cfg.n_nodes)
        now = executor.plan(signs)
        if now.steps:
            step = now.steps[0]
        else:  # the signs say routed: route again a post the cable ends short of
            found = executor.confirm_step(signs, task.true_nodes(cfg.n_nodes), now.order)
            if found is None:
                break
            step = found[0]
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
    verdict = task.judge([int(v) for v in executor.goal])
    if not verdict.success:
        why = verdict.reason or "; ".join(f.reason for f in verdict.fixtures if not f.ok)
    return {"routed": bool(verdict.success), "steps": steps, "why": why}


def trial_seed(name: str, seed: int | None) -> int:
    """The evaluation's trial seed of ``name``: a generated scenario's own seed, else 0."""
    if seed is not None:
        return seed
    for prefix in (GENERATED_PREFIX, HARD_PREFIX):
        if name.startswith(prefix):
            return generated_seed(name, prefix)
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "scenarios",
        nargs="*",
        help="scenario names (hard:<seed>, gen:<seed>, ...; default paper-1)",
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help="trial seed (default: the evaluation's, the generator seed of gen:/hard:, else 0)",
    )
    ap.add_argument("--budget", type=int, default=10, help="steps beyond the initial plan")
    ap.add_argument("--n-stretch", type=int, default=4)
    ap.add_argument("--n-route", type=int, default=4)
    ap.add_argument(
        "--quick", action="store_true", help="2 x 2 candidates, no extra steps (make bench)"
    )
    args = ap.parse_args()
    args.scenarios = args.scenarios or ["paper-1"]
    if args.quick:
        args.n_stretch, args.n_route, args.budget = 2, 2, 0
    cfg = AnnotatorConfig(n_stretch=args.n_stretch, n_route=args.n_route)
    routed = 0
    t_all = time.perf_counter()
    for name in args.scenarios:
        t0 = time.perf_counter()
        res = search_episode(name, trial_seed(name, args.seed), cfg, args.budget)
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
