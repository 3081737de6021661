"""Generate demonstrations for the learned primitives with the automatic annotator.

Tries candidate pick/place pairs in the simulator from the same saved state and keeps the best
(see docs/primitives.md). Resumable and parallel.

Examples::

    cableroute annotate --out out/demos --seeds 200 --workers 2   # seeds 0..199, resumable
"""

from __future__ import annotations

import argparse

from cableroute.cli.primitives_cli import add_annotate_arguments, run_annotate

HELP = "generate annotated demonstrations for the learned primitives"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_annotate_arguments(p)


def run(args: argparse.Namespace) -> int:
    return int(run_annotate(args) or 0)
