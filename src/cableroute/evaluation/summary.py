"""The results summary of several evaluations in one table (the README's results section).

One row per evaluation folder (its suite and configuration from ``eval_info.json``; a folder of
``hard`` trials adds one row per scenario family), one column per policy: successes, the 95 % Wilson interval and the failure modes, every record counted by
the strict judge (older records re-judged from their final nodes,
:mod:`cableroute.evaluation.rejudge`); a last column gives the suite's episodes per minute
and workers (from its runs). ``cableroute report --summary DIR... --readme README.md``
writes it between the README's ``<!-- results:begin -->`` / ``<!-- results:end -->`` markers.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.rejudge import rejudge_rows
from cableroute.evaluation.results import load_rows, read_info, results_path
from cableroute.evaluation.tables import FAILURE_KEYS, METHOD_NAMES, Table, hard_family, tally
from cableroute.scenario.hard import HARD_FAMILIES

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"
POLICY_ORDER = ("heatmap", "regression", "rule")

_SUITE_LABELS = {
    "table1": "Table I (paper-1..4)",
    "table2": "Table II (7 cables, paper-1)",
    "random": "random",
    "hard": "hard",
    "custom": "custom",
}


def _label(info: dict[str, Any], folder: Path) -> str:
    config = info.get("config") or {}
    suite = str(config.get("suite") or info.get("suite") or folder.name)
    label = _SUITE_LABELS.get(suite, suite)
    ex = config.get("execution") or {}
    loops = "/".join(config.get("loops") or []) or ("closed" if ex.get("closed_loop") else "open")
    if "closed" in loops and "retry_budget" in ex:
        loops = loops.replace("closed", f"closed (+{ex['retry_budget']} steps)")
    bits = [
        "/".join(config.get("perception") or []) or ("estimated" if suite == "table2" else "?"),
        loops,
    ]
    if ex.get("force_limit") or config.get("compliant"):  # older eval_info: per-trial key
        bits.append("force-limited")
    return f"{label}: {', '.join(b.replace('_', ' ') for b in bits)}"


def _cell(rows: list[dict[str, Any]]) -> str:
    t = tally(rows)
    if not t.n:
        return "-"
    lo, hi = t.interval
    modes = " ".join(f"{k}{t.modes[k]}" for k in FAILURE_KEYS if t.modes[k])
    other = f" other{t.other}" if t.other else ""
    return f"{t.success}/{t.n} [{100 * lo:.0f}-{100 * hi:.0f}%] {modes}{other}".rstrip()


def _version(info: dict[str, Any]) -> str:
    return f"cableroute {(info.get('package') or {}).get('version', '?')}"


def _provenance(infos: Sequence[dict[str, Any]]) -> str:
    """Which code and simulator the records were measured with, and when (from their
    ``eval_info.json``): a table measured with an older version says so."""
    versions = sorted({str((i.get("package") or {}).get("version", "?")) for i in infos})
    mujoco = sorted(
        {str(((i.get("machine") or {}).get("packages") or {}).get("mujoco", "?")) for i in infos}
    )
    stamps = [
        float(run["started"])
        for i in infos
        for run in i.get("runs", [])
        if isinstance(run, dict) and isinstance(run.get("started"), (int, float))
    ]
    when = ""
    if stamps:
        days = sorted({time.strftime("%Y-%m-%d", time.gmtime(t)) for t in stamps})
        when = f", {days[0]}" + (f" to {days[-1]}" if len(days) > 1 else "")
    return f"Measured with cableroute {', '.join(versions)} and MuJoCo {', '.join(mujoco)}{when}."


def _throughput(info: dict[str, Any]) -> str:
    """Episodes per minute over a folder's runs (trials run / elapsed time) and the workers
    they ran on, from its ``eval_info.json``; ``""`` where the runs do not say."""
    runs = [r for r in info.get("runs", []) if isinstance(r, dict)]
    done = sum(int(r.get("n_run") or 0) for r in runs)
    elapsed = sum(float(r.get("elapsed") or 0.0) for r in runs)
    if done <= 0 or elapsed <= 0.0:
        return ""
    workers = sorted({str(r["workers"]) for r in runs if r.get("workers")})
    on = f" ({'/'.join(workers)} workers)" if workers else ""
    return f"{60.0 * done / elapsed:.1f}{on}"


def results_summary(folders: Sequence[str | Path]) -> Table:
    """One row per evaluation folder, one column per policy (module doc).

    Raises:
        CableRouteError: a folder without results.
    """
    lines: list[tuple[str, ...]] = []
    policies: list[str] = []
    per_folder = []
    infos: list[dict[str, Any]] = []
    notes: list[str] = []
    for folder in folders:
        src = results_path(folder)
        rows = load_rows(src)
        if not rows:
            raise CableRouteError(f"{src} holds no finished trial")
        n_old, n_changed = rejudge_rows(rows)
        if n_old:
            notes.append(
                f"{Path(folder).name}: {n_old} older records re-judged by the strict judge from "
                f"their final nodes ({n_changed} successes became failures)."
            )
        by_policy: dict[str, list[dict[str, Any]]] = defaultdict(list)
        by_family: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(
            lambda: defaultdict(list)
        )
        for r in rows:
            by_policy[r["spec"]["policy"]].append(r)
            if str(r["spec"].get("scenario", "")).startswith("hard:"):
                by_family[hard_family(r)][r["spec"]["policy"]].append(r)
        policies += [p for p in by_policy if p not in policies]
        info = read_info(src) or {}
        infos.append(info)
        per_folder.append((_label(info, Path(folder)), by_policy, _throughput(info)))
        for family in (f for f in HARD_FAMILIES if f in by_family):
            per_folder.append((f"- hard, {family.replace('_', ' ')}", by_family[family], ""))
    versions = [_version(i) for i in infos]
    if len(set(versions)) > 1:  # records of several versions: each row says its own
        at = iter(versions)
        per_folder = [
            (label if label.startswith("- ") else f"{label} ({next(at)})", by, rate)
            for label, by, rate in per_folder
        ]
    order = [p for p in POLICY_ORDER if p in policies] + [
        p for p in policies if p not in POLICY_ORDER
    ]
    for label, by_policy, rate in per_folder:
        lines.append((label, *(_cell(by_policy.get(p, [])) for p in order), rate))
    notes.insert(
        0,
        "Successes / trials [95 % Wilson interval], then the failed trials' modes: A "
        "over-stretching, B slack or not routed, C far-off prediction or missed grasp, D wrongly "
        "estimated state or a lost cable; other: the episode stopped on an error. Closed (+N steps): "
        "re-planned after every step, with N steps allowed beyond the initial plan. Episodes/min: all "
        "policies' trials of the suite over its wall time. " + _provenance(infos),
    )
    return Table(
        title="Results (simulation, strict judge)",
        headers=("Evaluation", *(METHOD_NAMES.get(p, p) for p in order), "Episodes/min"),
        rows=tuple(lines),
        notes=tuple(notes),
    )


def write_readme_block(readme: str | Path, text: str) -> Path:
    """Replace the text between the README's results markers with ``text``.

    Raises:
        CableRouteError: the README lacks the markers.
    """
    path = Path(readme)
    try:
        content = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise CableRouteError(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise CableRouteError(
            f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); not changed"
        ) from None
    if BEGIN not in content or END not in content or content.index(BEGIN) > content.index(END):
        raise CableRouteError(f"{path} has no {BEGIN} ... {END} block")
    head, rest = content.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    nl = "\r\n" if "\r\n" in content else "\n"  # the README's own line endings, kept
    block = nl.join(text.rstrip().split("\n"))
    path.write_bytes(f"{head}{BEGIN}{nl}{block}{nl}{END}{tail}".encode())
    return path
