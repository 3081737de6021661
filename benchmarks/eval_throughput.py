"""Evaluation throughput: episodes per minute with 1 and 2 local pool workers (rule policy).

Runs the fixed set paper-1..4 x 2 seeds (8 episodes) once per worker count into a temporary
directory; pool start-up is included. Same as ``cableroute eval --throughput``.

    .venv/bin/python benchmarks/eval_throughput.py [--trials 2] [--policy rule]

Ends with one line ``episodes=... episodes_per_min_1w=... episodes_per_min_2w=... speedup_2w=...``.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> int:
    from cableroute.evaluation.harness import measure_throughput, throughput_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=2, help="seeds per scenario (default 2)")
    p.add_argument("--policy", default="rule")
    p.add_argument("--quick", action="store_true", help="one seed per scenario (make bench)")
    args = p.parse_args()
    if args.quick:
        args.trials = 1
    config = throughput_config(policy=args.policy, trials=args.trials)
    specs = config.specs()
    rates = measure_throughput((1, 2), config=config)
    print(f"cores: {os.cpu_count()}, episodes per run: {len(specs)} ({args.policy} policy)")
    for w, r in rates.items():
        print(f"{w} worker(s): {r:.2f} episodes/min")
    speedup = rates[2] / rates[1] if rates[1] > 0 else 0.0
    print(
        f"episodes={len(specs)} episodes_per_min_1w={rates[1]:.2f} episodes_per_min_2w={rates[2]:.2f} "
        f"speedup_2w={speedup:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
