"""Evaluation reports: Markdown + HTML with the tables, bar plots and example videos.

:func:`make_report` reads a results file and writes into ``out``::

    report.md, report.html
    plots/success.png          success rate per scenario and policy (95 % Wilson intervals)
    plots/failure_modes.png    outcome counts (success, A-D, other) per scenario and policy
    videos/<policy>-<outcome>.gif   one example trial per policy and outcome seen

Videos are made by re-running the chosen trial from its spec (trials are deterministic by seed
on one machine); if the re-run's outcome differs from the recorded one (another machine or
version), the report says so next to the video.

Plots use matplotlib's Agg canvas directly (no pyplot, no global backend change).
"""

from __future__ import annotations

import html
import json
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.rejudge import rejudge_rows
from cableroute.evaluation.results import load_rows, read_info, read_results, results_path
from cableroute.evaluation.tables import (
    FAILURE_KEYS,
    METHOD_NAMES,
    Table,
    all_tables,
    hard_family,
    outcome,
    tally,
    wilson_interval,
)
from cableroute.evaluation.trials import PAPER_POLICIES, TrialSpec

OUTCOMES = ("success", *FAILURE_KEYS, "other")
OUTCOME_COLORS = {
    "success": "#2e7d32",
    "A": "#c62828",
    "B": "#ef6c00",
    "C": "#6a1b9a",
    "D": "#1565c0",
    "other": "#757575",
}
OUTCOME_NAMES = {
    "success": "success",
    "A": "A over-stretching",
    "B": "B slack / failed to cross",
    "C": "C far-off prediction",
    "D": "D wrong state estimate",
    "other": "other (episode error)",
}

VideoFn = Callable[[TrialSpec, Path], dict[str, Any]]
"""Re-runs a trial writing its video to the path; returns the episode record dict."""


@dataclass(frozen=True)
class VideoExample:
    """One example video of a report.

    Attributes:
        policy: policy name.
        outcome: ``success``, a failure mode letter, or ``other``.
        trial_id: the trial re-run.
        path: the video, or None if it could not be made.
        reproduced: the re-run had the recorded outcome.
        note: what went wrong, if anything.
    """

    policy: str
    outcome: str
    trial_id: str
    path: Path | None
    reproduced: bool
    note: str = ""


@dataclass(frozen=True)
class ReportFiles:
    """The files a report wrote."""

    markdown: Path
    html: Path
    plots: tuple[Path, ...]
    videos: tuple[VideoExample, ...]


def _group_label(row: dict[str, Any]) -> str:
    """A trial's group in the plots: its scenario, with generated suites pooled (``random`` as
    one group, ``hard`` by family), then its cable, perception and loop."""
    spec = row["spec"]
    scen = str(spec.get("scenario", "?"))
    if scen.startswith("gen:"):
        label = "generated"
    elif scen.startswith("hard:"):
        label = f"hard, {hard_family(row).replace('_', ' ')}"
    elif scen.endswith(".toml"):
        label = Path(scen).stem
    else:
        label = scen
    extras = []
    if spec.get("cable"):
        extras.append(str(spec["cable"]))
    if spec.get("perception", "ground_truth") != "ground_truth":
        extras.append("est.")
    if spec.get("closed_loop"):
        extras.append("closed")
    return label + (f" ({', '.join(extras)})" if extras else "")


def _policy_order(policies: Sequence[str]) -> list[str]:
    rank = {p: i for i, p in enumerate(PAPER_POLICIES)}
    return sorted(set(policies), key=lambda p: (rank.get(p, 99), p))


def _grouped(
    rows: Sequence[dict[str, Any]],
) -> tuple[list[str], list[str], dict[tuple[str, str], list]]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(_group_label(r), r["spec"]["policy"])].append(r)
    labels = sorted({g for g, _ in groups})
    policies = _policy_order([p for _, p in groups])
    return labels, policies, groups


def _save(fig: Any, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def plot_success(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Bar plot of the success rate per scenario group and policy, with 95 % Wilson intervals."""
    import numpy as np
    from matplotlib.figure import Figure

    labels, policies, groups = _grouped(rows)
    fig = Figure(
        figsize=(max(6.0, 1.2 * len(labels) * max(1, len(policies)) * 0.6 + 2), 4.2),
        layout="constrained",
    )
    ax = fig.add_subplot()
    x = np.arange(len(labels))
    width = 0.8 / max(1, len(policies))
    for j, pol in enumerate(policies):
        rates, lo_err, hi_err = [], [], []
        for lab in labels:
            t = tally(groups.get((lab, pol), []))
            rate = t.rate if t.n else 0.0
            lo, hi = wilson_interval(t.success, t.n) if t.n else (0.0, 0.0)
            rates.append(rate)
            lo_err.append(max(0.0, rate - lo))
            hi_err.append(max(0.0, hi - rate))
        ax.bar(
            x + (j - (len(policies) - 1) / 2) * width,
            rates,
            width,
            yerr=[lo_err, hi_err],
            capsize=3,
            label=METHOD_NAMES.get(pol, pol),
        )
    ax.set_xticks(
        x,
        labels,
        rotation=20 if len(labels) > 4 else 0,
        ha="right" if len(labels) > 4 else "center",
    )
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("Success rate (95% Wilson interval)")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def plot_failure_modes(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Stacked bars of the outcome counts (success, A-D, other) per scenario group and policy."""
    from matplotlib.figure import Figure

    labels, policies, groups = _grouped(rows)
    bars = [(lab, pol) for lab in labels for pol in policies if groups.get((lab, pol))]
    fig = Figure(figsize=(max(6.0, 0.55 * len(bars) + 2.5), 4.5), layout="constrained")
    ax = fig.add_subplot()
    bottoms = [0] * len(bars)
    for o in OUTCOMES:
        counts = [sum(outcome(r) == o for r in groups[b]) for b in bars]
        if not any(counts):
            continue
        ax.bar(
            range(len(bars)),
            counts,
            0.7,
            bottom=bottoms,
            color=OUTCOME_COLORS[o],
            label=OUTCOME_NAMES[o],
        )
        bottoms = [a + c for a, c in zip(bottoms, counts, strict=True)]
    ax.set_xticks(
        range(len(bars)),
        [f"{lab}\n{METHOD_NAMES.get(p, p)}" for lab, p in bars],
        rotation=45 if len(bars) > 6 else 0,
        ha="right" if len(bars) > 6 else "center",
        fontsize="small",
    )
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("trials")
    ax.set_title("Outcomes per scenario and policy")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def default_video_fn(spec: TrialSpec, path: Path) -> dict[str, Any]:
    """Re-run ``spec`` in simulation writing a video to ``path``; the episode record dict."""
    from cableroute.evaluation.backends import run_trial_episode

    return run_trial_episode(spec, video=path).record.to_dict()


def choose_examples(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str, dict[str, Any]]]:
    """For each policy, the first trial (by id) of each outcome seen: (policy, outcome, row)."""
    out = []
    by_policy: dict[str, dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in sorted(rows, key=lambda r: r["id"]):
        by_policy[r["spec"]["policy"]].setdefault(outcome(r), r)
    for pol in _policy_order(list(by_policy)):
        for o in OUTCOMES:
            if o in by_policy[pol]:
                out.append((pol, o, by_policy[pol][o]))
    return out


def make_videos(
    rows: Sequence[dict[str, Any]],
    out_dir: Path,
    *,
    video_fn: VideoFn | None = None,
    suffix: str = ".gif",
    stream: IO[str] | None = None,
) -> list[VideoExample]:
    """Re-run one example trial per policy and outcome seen, writing ``out_dir/<policy>-<outcome>.gif``."""
    stream = stream or sys.stderr
    fn = video_fn or default_video_fn
    examples = choose_examples(rows)
    out = []
    for i, (pol, o, row) in enumerate(examples, start=1):
        spec = TrialSpec.from_dict(row["spec"])
        path = out_dir / f"{pol}-{o}{suffix}"
        print(f"video {i}/{len(examples)}: {pol} {o} ({row['id']}) ...", file=stream, flush=True)
        t0 = time.perf_counter()
        try:
            rec = fn(spec, path)
        except CableRouteError as exc:
            out.append(VideoExample(pol, o, row["id"], None, False, f"could not re-run: {exc}"))
            continue
        again = outcome({"record": rec})
        ok = again == o
        note = (
            ""
            if ok
            else f"the re-run ended with {again!r}, not the recorded {o!r} (another machine or version?)"
        )
        out.append(
            VideoExample(
                pol,
                o,
                row["id"],
                path if path.exists() else None,
                ok,
                note if path.exists() else (note or "no video was written"),
            )
        )
        print(
            f"  {path} ({time.perf_counter() - t0:.1f} s){'' if ok else ' - ' + note}", file=stream
        )
    return out


def _info_lines(
    info: dict[str, Any] | None, rows: Sequence[dict[str, Any]], n_errors: int
) -> list[str]:
    lines = [
        f"- trials: {len(rows)} finished"
        + (f", {n_errors} could not run (status error)" if n_errors else "")
    ]
    if not info:
        return lines
    lines.insert(0, f"- suite: `{info.get('suite', '?')}`")
    if info.get("protocol"):
        lines.append(f"- protocol: {info['protocol']}")
    seeds = info.get("seeds") or []
    if seeds:
        lines.append(f"- trial seeds: {min(seeds)}..{max(seeds)} ({len(seeds)} distinct)")
    pkg = info.get("package", {})
    mach = info.get("machine", {})
    lines.append(
        f"- cableroute {pkg.get('version', '?')}; {mach.get('platform', '?')}, "
        f"{mach.get('cpu_count', '?')} cores, Python {mach.get('python', '?')}, "
        f"MuJoCo {mach.get('packages', {}).get('mujoco', '?')}"
    )
    for run in info.get("runs", []):
        if run.get("n_run"):
            lines.append(
                f"- run: {run['n_run']} trials on {run.get('workers', '?')} {run.get('backend', '?')} "
                f"worker(s) in {run.get('elapsed', 0):.0f} s = {run.get('episodes_per_minute', 0):.2f} "
                f"episodes/min" + (" (interrupted)" if run.get("interrupted") else "")
            )
    return lines


def _markdown(
    title: str,
    source: Path,
    info_lines: list[str],
    tables: list[Table],
    plots: list[Path],
    videos: list[VideoExample],
    out: Path,
    videos_skipped: bool,
) -> str:
    md = [f"# {title}", "", f"Results: `{source}`", "", *info_lines, ""]
    md += ["## Tables", ""]
    for t in tables:
        md += [t.to_markdown(), ""]
    md += ["## Plots", ""]
    for p in plots:
        md += [f"![{p.stem}]({p.relative_to(out).as_posix()})", ""]
    md += ["## Example videos", ""]
    if videos_skipped:
        md += ["(videos skipped: `--no-videos`)", ""]
    for v in videos:
        head = (
            f"### {METHOD_NAMES.get(v.policy, v.policy)}: {OUTCOME_NAMES.get(v.outcome, v.outcome)}"
        )
        md += [head, "", f"trial `{v.trial_id}`" + (f" - {v.note}" if v.note else ""), ""]
        if v.path is not None:
            md += [f"![{v.policy} {v.outcome}]({v.path.relative_to(out).as_posix()})", ""]
    return "\n".join(md)


_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
caption { font-weight: bold; text-align: left; padding: 0.3em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f2f2f2; }
p.note { font-size: 0.85em; color: #555; margin: 0.2em 0; }
.videos { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0; } figcaption { font-size: 0.85em; max-width: 480px; }
img { max-width: 100%; }
"""


def _html(
    title: str,
    source: Path,
    info_lines: list[str],
    tables: list[Table],
    plots: list[Path],
    videos: list[VideoExample],
    out: Path,
    videos_skipped: bool,
) -> str:
    esc = html.escape
    parts = [
        f'<!doctype html>\n<html><head><meta charset="utf-8"><title>{esc(title)}</title>',
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{esc(title)}</h1>",
        f"<p>Results: <code>{esc(str(source))}</code></p><ul>",
    ]
    parts += [f"<li>{esc(line[2:])}</li>" for line in info_lines]
    parts += ["</ul>", "<h2>Tables</h2>"]
    parts += [t.to_html() for t in tables]
    parts.append("<h2>Plots</h2>")
    parts += [
        f'<p><img src="{esc(p.relative_to(out).as_posix())}" alt="{esc(p.stem)}"></p>'
        for p in plots
    ]
    parts.append("<h2>Example videos</h2>")
    if videos_skipped:
        parts.append("<p>(videos skipped: <code>--no-videos</code>)</p>")
    parts.append('<div class="videos">')
    for v in videos:
        cap = f"{METHOD_NAMES.get(v.policy, v.policy)}: {OUTCOME_NAMES.get(v.outcome, v.outcome)} - {v.trial_id}"
        if v.note:
            cap += f" ({v.note})"
        img = (
            f'<img src="{esc(v.path.relative_to(out).as_posix())}" alt="{esc(v.policy)} {esc(v.outcome)}">'
            if v.path is not None
            else ""
        )
        parts.append(f"<figure>{img}<figcaption>{esc(cap)}</figcaption></figure>")
    parts += ["</div>", "</body></html>\n"]
    return "\n".join(parts)


def make_report(
    results: str | Path,
    out: str | Path,
    *,
    videos: bool = True,
    video_fn: VideoFn | None = None,
    title: str = "cableroute evaluation report",
    stream: IO[str] | None = None,
) -> ReportFiles:
    """Write ``report.md``, ``report.html``, plots and (optionally) example videos.

    Args:
        results: results file or evaluation directory.
        out: report directory (created).
        videos: re-run one example trial per policy and outcome seen and record a GIF.
        video_fn: replaces the simulated re-run (tests).
        title: report title.
        stream: progress messages (default stderr).

    Raises:
        CableRouteError: no results file, or no finished trial in it.
    """
    src = results_path(results)
    rows = load_rows(src)
    if not rows:
        raise CableRouteError(f"{src} holds no finished trial")
    n_errors = sum(r.get("status") == "error" for r in read_results(src).rows)
    info = read_info(src)
    n_old, n_changed = rejudge_rows(rows)
    if n_old:
        print(
            f"{src}: {n_old} records predate the strict judge; re-judged from their final "
            f"nodes: {n_changed} successes became failures",
            file=stream or sys.stderr,
        )
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables = all_tables(rows)
    plots = [
        plot_success(rows, out_dir / "plots" / "success.png"),
        plot_failure_modes(rows, out_dir / "plots" / "failure_modes.png"),
    ]
    vids = make_videos(rows, out_dir / "videos", video_fn=video_fn, stream=stream) if videos else []
    info_lines = _info_lines(info, rows, n_errors)
    if n_old:
        info_lines.append(
            f"- strict judge: {n_old} records of an older format were re-judged from their "
            f"final nodes ({n_changed} successes became failures)"
        )
    md_path = out_dir / "report.md"
    html_path = out_dir / "report.html"
    md_path.write_text(_markdown(title, src, info_lines, tables, plots, vids, out_dir, not videos))
    html_path.write_text(_html(title, src, info_lines, tables, plots, vids, out_dir, not videos))
    (out_dir / "tables.json").write_text(
        json.dumps(
            [
                {"title": t.title, "headers": t.headers, "rows": t.rows, "notes": t.notes}
                for t in tables
            ],
            indent=1,
        )
    )
    return ReportFiles(md_path, html_path, tuple(plots), tuple(vids))


__all__ = [
    "OUTCOMES",
    "ReportFiles",
    "VideoExample",
    "VideoFn",
    "choose_examples",
    "default_video_fn",
    "make_report",
    "make_videos",
    "plot_failure_modes",
    "plot_success",
]
