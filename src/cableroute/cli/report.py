"""Write a Markdown + HTML report of an evaluation: tables next to the paper's, plots, videos.

Videos (one per policy and outcome seen: a success and each failure mode) are made by
re-running those trials from their seeds; ``--no-videos`` skips them.

With ``--summary``, one table of several evaluations instead (one row per folder, one column
per policy, every record counted by the strict judge), printed or written into a README.

Examples::

    cableroute report out/eval-table1 --out out/report-table1
    cableroute report out/eval-random/results.jsonl --out out/report-random --no-videos
    cableroute report --summary docs/results/table1 docs/results/random --readme README.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cableroute.cli import argtypes

HELP = "write report.md / report.html (tables, plots, example videos) from a results file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "results", nargs="+", help="results.jsonl, or the evaluation directory holding it"
    )
    p.add_argument(
        "--summary", action="store_true", help="one summary table of all the given evaluations"
    )
    p.add_argument(
        "--readme", default=None, help="with --summary: write the table into this README's block"
    )
    p.add_argument("--out", default=None, help="report directory (default: <results dir>/report)")
    p.add_argument("--no-videos", action="store_true", help="skip the example videos (no re-runs)")
    p.add_argument("--title", default="cableroute evaluation report", help="report title")


def run(args: argparse.Namespace) -> int:
    from cableroute.core.errors import CableRouteError
    from cableroute.evaluation.report import make_report
    from cableroute.evaluation.results import check_results_file, read_results, results_path

    if args.summary:
        from cableroute.evaluation.summary import results_summary, write_readme_block

        text = results_summary(args.results).to_markdown()
        if args.readme:
            print(f"results table: {write_readme_block(args.readme, text)}", file=sys.stderr)
        else:
            print(text)
        return 0
    if args.readme:
        raise CableRouteError("--readme writes the --summary table: give --summary too")
    if len(args.results) > 1:
        raise CableRouteError("give one results folder (or use --summary for several)")
    src = results_path(args.results[0])
    out = Path(args.out) if args.out else src.parent / "report"
    argtypes.output_folder(out, "--out")
    if src.is_file():
        check_results_file(src)
        found = read_results(src)
        if found.bad_lines or found.truncated:
            lines = found.bad_lines + ([-1] if found.truncated else [])
            print(
                f"note: {src}: ignoring {len(lines)} unreadable line(s) "
                f"({', '.join('last' if n < 0 else str(n) for n in lines[:5])})",
                file=sys.stderr,
            )
    files = make_report(src, out, videos=not args.no_videos, title=args.title)
    print(f"report: {files.markdown}", file=sys.stderr)
    print(f"        {files.html}", file=sys.stderr)
    for p in files.plots:
        print(f"plot:   {p}", file=sys.stderr)
    for v in files.videos:
        print(
            f"video:  {v.path or '-'} ({v.policy}, {v.outcome}){' - ' + v.note if v.note else ''}",
            file=sys.stderr,
        )
    return 0
