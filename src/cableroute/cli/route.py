"""Run one routing episode in simulation and write its record as JSON.

The defaults are the configuration of the README's results: the best shipped policy, the
estimated cable state, closed loop, force-limited arms.

Examples::

    cableroute route default --json out/ep.json
    cableroute route paper-3 --policy rule --video out/ep.mp4 --picture out/ep.png
    cableroute route paper-1 --perception ground_truth --loop open --no-force-limit --stretch-standoff 0  # the paper's protocol
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cableroute.cli import argtypes, options
from cableroute.cli.options import add_episode_options

HELP = "run one episode and write its JSON record"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="shipped scenario name, gen:<seed>, hard:<seed> or path to a .toml file"
    )
    add_episode_options(p)
    p.add_argument("--video", default=None, help="write an MP4 or GIF of the episode")
    p.add_argument("--picture", default=None, help="write a PNG (or JPEG) of the final state")
    p.add_argument("--json", default=None, help="write the episode record here (default: stdout)")


VIDEO_SUFFIXES = (".mp4", ".gif")
PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg")


def check_outputs(args: argparse.Namespace) -> None:
    """Check ``--json``, ``--video`` and ``--picture`` before the episode runs."""
    argtypes.output_file(args.json, "--json", (".json",))
    argtypes.output_file(args.video, "--video", VIDEO_SUFFIXES)
    argtypes.output_file(args.picture, "--picture", PICTURE_SUFFIXES)


def print_step(rec) -> None:
    """One progress line per executed step."""
    s = rec.step
    outcome = "ok" if rec.failure_mode is None else f"failure {rec.failure_mode}: {rec.detail}"
    strain = rec.monitor.get("max_edge_strain", 0.0)
    other = next(
        (a["info"]["retry_fallback"] for a in rec.actions if "retry_fallback" in a.get("info", {})),
        "",
    )
    by = f" ({other} policy)" if other else ""
    print(
        f"  step {rec.number}: {s['primitive']:<6} {s['fixture']:<10}{by} -> {outcome} "
        f"(max strain {strain:.1%}, {rec.wall_time:.1f} s)",
        file=sys.stderr,
        flush=True,
    )


def print_outcome(record) -> None:
    """The outcome summary line(s)."""
    verdict = "SUCCESS" if record.success else f"FAILED (mode {record.failure_mode or '-'})"
    print(
        f"{record.scenario} / {record.policy}: {verdict} in {len(record.steps)} steps, "
        f"{record.wall_time:.1f} s wall, {record.sim_time:.1f} s simulated",
        file=sys.stderr,
    )
    if record.failure_detail or record.error:
        print(f"  {record.error or record.failure_detail}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from cableroute.evaluation.episode import run_episode
    from cableroute.scenario.io import load_scenario

    check_outputs(args)
    scenario = load_scenario(args.scenario)
    policy = options.single_policy(args)
    config = options.execution_config(args)  # a bad option fails here, before the episode
    options.check_fallbacks(config, options.weights_folder(args))
    options.check_applicable(args, (policy,) if args.policy else (), loops=(args.loop,))
    print(
        f"routing {args.scenario} (seed {args.seed}): {options.describe(policy, args)} ...",
        file=sys.stderr,
    )
    out = run_episode(
        scenario,
        policy,
        seed=args.seed,
        perception=args.perception,
        config=config,
        weights=options.weights_folder(args),
        video=args.video,
        picture=args.picture,
        on_step=print_step,
    )
    print_outcome(out.record)
    text = json.dumps(out.record.to_dict(), indent=1)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text)
        print(f"record: {args.json}", file=sys.stderr)
    else:
        print(text)
    for label, path in (("video", out.video), ("picture", out.picture)):
        if path:
            print(f"{label}: {path}", file=sys.stderr)
    return 0 if out.record.success else 1
