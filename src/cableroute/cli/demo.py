"""Route the default scenario end to end with the best available policy.

Writes a video and a final picture (nodes, fixtures, their signs and the plan), prints the plan
and the outcome.

The defaults are the configuration of the README's results: the best shipped policy, the
estimated cable state, closed loop, force-limited arms.

Examples::

    cableroute demo
    cableroute demo --scenario paper-2 --policy rule --out out/demo --gif
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cableroute.cli import argtypes, options
from cableroute.cli.options import add_episode_options
from cableroute.core.errors import CableRouteError

HELP = "route the default scenario and write a video + picture"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="default", help="scenario (default: the built-in default)")
    add_episode_options(p)
    p.add_argument(
        "--out", default="out/demo", help="output prefix: writes PREFIX.mp4/.gif, .png, .json"
    )
    p.add_argument("--gif", action="store_true", help="write a GIF instead of an MP4")


def run(args: argparse.Namespace) -> int:
    from cableroute.cli.route import print_outcome, print_step
    from cableroute.evaluation.episode import run_episode
    from cableroute.scenario.io import load_scenario

    prefix = Path(args.out)
    if prefix.name in ("", ".", ".."):
        raise CableRouteError(f"--out {args.out}: expected a file prefix such as out/demo")
    video = prefix.with_suffix(".gif" if args.gif else ".mp4")
    for path in (video, prefix.with_suffix(".png"), prefix.with_suffix(".json")):
        argtypes.output_file(str(path), "--out", (path.suffix,))
    scenario = load_scenario(args.scenario)
    policy = options.single_policy(args)
    config = options.execution_config(args)  # a bad option fails here, before the episode
    options.check_fallbacks(config, options.weights_folder(args))
    options.check_applicable(args, (policy,) if args.policy else (), loops=(args.loop,))
    print(
        f"cableroute demo: scenario {args.scenario}, {options.describe(policy, args)}",
        file=sys.stderr,
    )
    out = run_episode(
        scenario,
        policy,
        seed=args.seed,
        perception=args.perception,
        config=config,
        weights=options.weights_folder(args),
        video=video,
        picture=prefix.with_suffix(".png"),
        on_step=print_step,
    )
    rec = out.record
    print("plan:", file=sys.stderr)
    for line in rec.plan:
        print("  " + line, file=sys.stderr)
    print_outcome(rec)
    prefix.with_suffix(".json").write_text(json.dumps(rec.to_dict(), indent=1))
    print(
        f"video: {out.video}\npicture: {out.picture}\nrecord: {prefix.with_suffix('.json')}",
        file=sys.stderr,
    )
    return 0 if rec.success else 1
