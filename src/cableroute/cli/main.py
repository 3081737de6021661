"""``cableroute``: route cables in simulation (or on your rig), evaluate, train; one module per
subcommand.

Examples::

    cableroute demo                       # route the default scenario, write out/demo.mp4 + .png
    cableroute scene paper-1 --out scene.png
    cableroute plan paper-2
    cableroute route paper-1 --policy rule --seed 3 --video out/ep.mp4 --json out/ep.json
    cableroute scenarios                  # list the shipped scenarios
    cableroute eval table1 --out out/eval-table1   # the paper's Table I (resumable)
    cableroute report out/eval-table1/results.jsonl --out out/report
    cableroute record out/rec/run1 --sim default --route rule --fps 2   # or --realsense
    cableroute calibrate out/rec/board --out out/camera.json            # ChArUco on the table
    cableroute perceive out/rec/run1 --out out/perceive                 # video + per-frame JSON
    cableroute segment photos/ --gt masks/ --out out/seg   # cable masks, overlays, IoU table
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import NoReturn

from cableroute import __version__
from cableroute.core.errors import CableRouteError

COMMANDS = {
    "demo": "cableroute.cli.demo",
    "scene": "cableroute.cli.scene",
    "plan": "cableroute.cli.plan",
    "route": "cableroute.cli.route",
    "scenarios": "cableroute.cli.scenarios",
    "eval": "cableroute.cli.eval",
    "report": "cableroute.cli.report",
    "train": "cableroute.cli.train",
    "annotate": "cableroute.cli.annotate",
    "record": "cableroute.cli.record",
    "calibrate": "cableroute.cli.calibrate",
    "perceive": "cableroute.cli.perceive",
    "segment": "cableroute.cli.segment",
}


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, like the commands' own: ``cableroute
    route: error: argument --seed: must be >= 0, got -1 (cableroute route --help)``, exit 2.
    Subcommand parsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} ({self.prog} --help)\n")


def one_line(text: str) -> str:
    """``text`` on one line (its lines joined with ``; ``)."""
    lines = [line.strip() for line in str(text).splitlines() if line.strip()]
    return "; ".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = OneLineParser(
        prog="cableroute",
        description="Robotic cable routing with spatial representation (Jin et al., RA-L 2022): "
        "perception, planning and learned primitives, in MuJoCo simulation or on your own rig.",
        epilog="examples:\n" + __doc__.split("Examples::", 1)[1].rstrip(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"cableroute {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        mod = importlib.import_module(module)
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; user errors print one line and exit with status 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except CableRouteError as exc:
        print(f"cableroute {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cableroute {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``cableroute scenarios | head``): stop quietly, and
        # keep the interpreter's final flush of stdout from raising again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
