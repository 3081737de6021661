"""Result tables: the paper's Table I and Table II next to ours, the random benchmark, summaries.

Counting: a trial succeeds if the strict judge (:mod:`cableroute.execution.judge`) finds the goal
realised on the final cable and no step over-stretched it; a failed trial counts once, under the
failure mode of its deciding step (the over-stretching step, else the last failed step; A
over-stretching, B slack and failed to cross, C far-off prediction, D wrongly estimated cable
state). A failed trial without a failure mode (the episode stopped on an error:
unstable simulation, impossible plan) is counted as ``other``. Rows whose harness status is
``error`` are not counted (see :mod:`cableroute.evaluation.results`).

All functions take the rows of a results file (:func:`~cableroute.evaluation.results.load_rows`)
and return :class:`Table` objects that render as Markdown or HTML.
"""

from __future__ import annotations

import html
import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from cableroute.evaluation.trials import PAPER_POLICIES, PAPER_SCENARIOS
from cableroute.execution.records import decisive_index
from cableroute.scenario.hard import HARD_FAMILIES, family_of, family_of_seed

FAILURE_KEYS = ("A", "B", "C", "D")
Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""

METHOD_NAMES = {"rule": "Rule-based", "regression": "Regression", "heatmap": "Heatmap"}
CABLE_NAMES = {
    "rope-red": "Rope (red)",
    "rope-pink": "Rope (pink)",
    "rope-lime": "Rope (lime)",
    "rope-orange": "Rope (orange)",
    "rope-blue": "Rope (blue)",
    "thin-rope-red": "Thin Rope (red)",
    "usb-red": "USB Cable (red)",
}

# --------------------------------------------------------------------------- paper values
PaperCell = tuple[int, int, dict[str, int]]
"""(successes, trials, failure-mode counts) of one cell of the paper's tables."""

PAPER_TABLE1: dict[tuple[str, str], PaperCell] = {
    ("paper-1", "rule"): (2, 5, {"A": 2, "B": 1, "C": 0}),
    ("paper-1", "regression"): (4, 5, {"A": 1, "B": 0, "C": 0}),
    ("paper-1", "heatmap"): (5, 5, {"A": 0, "B": 0, "C": 0}),
    ("paper-2", "rule"): (1, 5, {"A": 1, "B": 3, "C": 0}),
    ("paper-2", "regression"): (4, 5, {"A": 1, "B": 0, "C": 0}),
    ("paper-2", "heatmap"): (4, 5, {"A": 0, "B": 0, "C": 1}),
    ("paper-3", "rule"): (1, 5, {"A": 4, "B": 0, "C": 0}),
    ("paper-3", "regression"): (3, 5, {"A": 0, "B": 2, "C": 0}),
    ("paper-3", "heatmap"): (4, 5, {"A": 1, "B": 0, "C": 0}),
    ("paper-4", "rule"): (0, 5, {"A": 3, "B": 2, "C": 0}),
    ("paper-4", "regression"): (0, 5, {"A": 0, "B": 5, "C": 0}),
    ("paper-4", "heatmap"): (2, 5, {"A": 0, "B": 3, "C": 0}),
}
"""The paper's Table I (real robot, red rope): (scenario, method) -> cell."""

PAPER_TABLE1_OVERALL: dict[str, PaperCell] = {
    "rule": (4, 20, {"A": 10, "B": 6, "C": 0}),
    "regression": (11, 20, {"A": 2, "B": 7, "C": 0}),
    "heatmap": (15, 20, {"A": 1, "B": 3, "C": 1}),
}
"""The "Overall" rows of the paper's Table I."""

PAPER_TABLE2: dict[str, PaperCell] = {
    "rope-red": (5, 5, {"A": 0, "B": 0, "C": 0, "D": 0}),
    "rope-pink": (5, 5, {"A": 0, "B": 0, "C": 0, "D": 0}),
    "rope-lime": (3, 5, {"A": 0, "B": 0, "C": 0, "D": 2}),
    "rope-orange": (4, 5, {"A": 0, "B": 0, "C": 1, "D": 0}),
    "rope-blue": (5, 5, {"A": 0, "B": 0, "C": 0, "D": 0}),
    "thin-rope-red": (3, 5, {"A": 0, "B": 1, "C": 1, "D": 0}),
    "usb-red": (3, 5, {"A": 0, "B": 2, "C": 0, "D": 0}),
}
"""The paper's Table II (scenario 1, heatmap primitives, estimated state): cable -> cell."""

PAPER_TABLE2_OVERALL: PaperCell = (28, 35, {"A": 0, "B": 3, "C": 2, "D": 2})
"""Table II over all cables (the paper: "28 out of 35"; estimation failed in 2 of 35)."""


# --------------------------------------------------------------------------- statistics
def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score confidence interval of a binomial proportion.

    Args:
        successes: number of successes k (0 <= k <= n).
        n: number of trials.
        z: normal quantile (default: 95 % two-sided).

    Returns:
        (low, high) in [0, 1]; (0, 1) when ``n == 0``.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes}/{n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Tally:
    """Outcome counts of a group of trials.

    Attributes:
        n: trials.
        success: successful trials.
        modes: failed trials per failure mode (A-D).
        other: failed trials without a failure mode (episode error).
    """

    n: int = 0
    success: int = 0
    modes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FAILURE_KEYS, 0))
    other: int = 0

    @property
    def rate(self) -> float:
        """Success rate (nan for no trials)."""
        return self.success / self.n if self.n else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        """95 % Wilson interval of the success rate."""
        return wilson_interval(self.success, self.n)

    def fraction(self) -> str:
        """``"k/n"``, the paper's notation."""
        return f"{self.success}/{self.n}"

    def modes_text(self, keys: Sequence[str] = ("A", "B", "C")) -> str:
        """``"A(2), B(1), C(0)"``; modes outside ``keys`` and ``other`` are added when non-zero."""
        shown = list(keys) + [k for k in FAILURE_KEYS if k not in keys and self.modes.get(k, 0)]
        parts = [f"{k}({self.modes.get(k, 0)})" for k in shown]
        if self.other:
            parts.append(f"other({self.other})")
        return ", ".join(parts)


def outcome(row: dict[str, Any]) -> str:
    """``"success"``, a failure mode letter, or ``"other"``."""
    rec = row.get("record") or {}
    if rec.get("success"):
        return "success"
    mode = rec.get("failure_mode")
    if rec.get("error") and mode is None:
        return "other"  # stopped on an error (the executor gives A to an over-stretched cable)
    steps = rec.get("steps") or []
    i = decisive_index([s.get("failure_mode") for s in steps])
    if i is not None:  # older records kept the first failed step's mode (docs/decisions.md)
        mode = steps[i].get("failure_mode")
    return mode if mode in FAILURE_KEYS else "other"


def tally(rows: Iterable[dict[str, Any]]) -> Tally:
    """Count the outcomes of ``rows`` (harness-error rows are ignored)."""
    n = success = other = 0
    modes = dict.fromkeys(FAILURE_KEYS, 0)
    for row in rows:
        if row.get("status", "done") != "done" or row.get("record") is None:
            continue
        n += 1
        o = outcome(row)
        if o == "success":
            success += 1
        elif o == "other":
            other += 1
        else:
            modes[o] += 1
    return Tally(n=n, success=success, modes=modes, other=other)


def _paper_tally(cell: PaperCell) -> Tally:
    k, n, modes = cell
    return Tally(n=n, success=k, modes={**dict.fromkeys(FAILURE_KEYS, 0), **modes})


def percent(rate: float) -> str:
    """``"45.0%"``; ``"-"`` for nan."""
    return "-" if math.isnan(rate) else f"{100 * rate:.1f}%"


def ci_text(t: Tally) -> str:
    """``"[34.9%, 55.3%]"``: the 95 % Wilson interval."""
    if not t.n:
        return "-"
    lo, hi = t.interval
    return f"[{100 * lo:.1f}%, {100 * hi:.1f}%]"


# --------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class Table:
    """A rendered-agnostic table: title, header, string cells and notes."""

    title: str
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...] = ()

    def to_markdown(self) -> str:
        """GitHub-flavoured Markdown: a bold title line, the table, then the notes."""
        widths = [
            max(len(h), *(len(r[i]) for r in self.rows)) if self.rows else len(h)
            for i, h in enumerate(self.headers)
        ]

        def line(cells: Sequence[str]) -> str:
            return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

        out = [
            f"**{self.title}**",
            "",
            line(self.headers),
            "|" + "|".join("-" * (w + 2) for w in widths) + "|",
        ]
        out += [line(r) for r in self.rows]
        for note in self.notes:
            out += ["", note]
        return "\n".join(out) + "\n"

    def to_html(self) -> str:
        """An HTML ``<table>`` with a caption and the notes below it."""
        esc = html.escape
        head = "".join(f"<th>{esc(h)}</th>" for h in self.headers)
        body = "\n".join(
            "<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in self.rows
        )
        notes = "".join(f'<p class="note">{esc(n)}</p>' for n in self.notes)
        return (
            f"<table>\n<caption>{esc(self.title)}</caption>\n<thead><tr>{head}</tr></thead>\n"
            f"<tbody>\n{body}\n</tbody>\n</table>\n{notes}\n"
        )


Row = dict[str, Any]


def _spec(row: Row) -> dict[str, Any]:
    return row.get("spec", {})


def _select(rows: Iterable[Row], pred: Callable[[dict[str, Any]], bool]) -> list[Row]:
    return [
        r
        for r in rows
        if r.get("status", "done") == "done" and r.get("record") is not None and pred(_spec(r))
    ]


def _loop_word(closed: bool) -> str:
    return "closed loop" if closed else "open loop"


def _used(row: Row, key: str, old_key: str) -> bool:
    """Whether a row's trial ran with an execution option (the folder's execution config, or
    the per-trial spec key of older records)."""
    return bool((row.get("execution") or {}).get(key) or _spec(row).get(old_key))


def execution_notes(rows: Iterable[Row]) -> list[str]:
    """Notes on the beyond-paper execution options the trials used (force limit, reach guard,
    stretch standoff, place shift, far-off fallback, retry fallback)."""
    rows = list(rows)
    notes = []
    for key, old_key, what in (
        (
            "force_limit",
            "compliant",
            "force-limited arms (`--force-limit`: a pull stops at 70 % of the fixture-force limit)",
        ),
        ("reach_guard", "reach_guard", "the reach guard (`--reach-guard`)"),
        (
            "stretch_standoff",
            "stretch_standoff",
            "stretches held back from the fixture (`--stretch-standoff`)",
        ),
        ("place_shift", "place_shift", "places moved off the posts (`--place-shift`)"),
        (
            "far_off_fallback",
            "far_off_fallback",
            "a fallback policy for far-off predictions (`--far-off-fallback`)",
        ),
        (
            "retry_fallback",
            "retry_fallback",
            "a second policy on every other retry (`--retry-fallback`)",
        ),
    ):
        used = sum(_used(r, key, old_key) for r in rows)
        if used:
            share = "all" if used == len(rows) else f"{used} of {len(rows)}"
            notes.append(f"Execution: {share} trials with {what}.")
    return notes


def table1(
    rows: Iterable[Row], *, perception: str = "ground_truth", closed_loop: bool = False
) -> Table:
    """The paper's Table I: success and failure modes per scenario and method, with the paper's.

    Uses the trials of scenarios paper-1..4 with their own cable (no cable override) and the
    given perception mode and loop.
    """
    sel = _select(
        rows,
        lambda s: (
            s.get("scenario") in PAPER_SCENARIOS
            and s.get("cable") is None
            and s.get("perception") == perception
            and bool(s.get("closed_loop")) == closed_loop
        ),
    )
    groups: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for r in sel:
        groups[(_spec(r)["scenario"], _spec(r)["policy"])].append(r)
    out_rows: list[tuple[str, ...]] = []

    def cells(t: Tally | None, paper: PaperCell) -> tuple[str, str, str, str]:
        p = _paper_tally(paper)
        if t is None or t.n == 0:
            return "not run", "", p.fraction(), p.modes_text()
        return t.fraction(), t.modes_text(), p.fraction(), p.modes_text()

    for k, scen in enumerate(PAPER_SCENARIOS, start=1):
        for j, pol in enumerate(PAPER_POLICIES):
            t = tally(groups[(scen, pol)]) if groups.get((scen, pol)) else None
            out_rows.append(
                (
                    f"Scenario {k}" if j == 0 else "",
                    METHOD_NAMES[pol],
                    *cells(t, PAPER_TABLE1[(scen, pol)]),
                )
            )
    for j, pol in enumerate(PAPER_POLICIES):
        mine = [r for (s, p), rs in groups.items() if p == pol for r in rs]
        t = tally(mine) if mine else None
        out_rows.append(
            ("Overall" if j == 0 else "", METHOD_NAMES[pol], *cells(t, PAPER_TABLE1_OVERALL[pol]))
        )
    extra = sorted({p for (_, p) in groups} - set(PAPER_POLICIES))
    notes = [
        "Failure modes: A (over-stretching), B (slack and failed to cross), C (far-off prediction); "
        "D (wrongly estimated state) and other (episode error) are shown when they occur.",
        f"Simulation: {perception.replace('_', ' ')} cable state, {_loop_word(closed_loop)}. "
        "Paper: real robot, estimated state, open loop.",
    ]
    notes += execution_notes(sel)
    if extra:
        notes.append(f"Not shown (no paper counterpart): {', '.join(extra)}.")
    return Table(
        title=f"Table I: methods with differently acquired primitives ({perception}, {_loop_word(closed_loop)})",
        headers=(
            "",
            "Method",
            "Success rate",
            "Failure modes",
            "Paper: success",
            "Paper: failure modes",
        ),
        rows=tuple(out_rows),
        notes=tuple(notes),
    )


def table2(
    rows: Iterable[Row],
    *,
    policy: str = "heatmap",
    perception: str = "estimated",
    closed_loop: bool = False,
    scenario: str = "paper-1",
) -> Table:
    """The paper's Table II: success and failure modes A-D per cable preset, with the paper's.

    Uses the trials of ``scenario`` with an explicit cable preset, the given policy, perception
    mode and loop.
    """
    sel = _select(
        rows,
        lambda s: (
            s.get("scenario") == scenario
            and s.get("cable") is not None
            and s.get("policy") == policy
            and s.get("perception") == perception
            and bool(s.get("closed_loop")) == closed_loop
        ),
    )
    groups: dict[str, list[Row]] = defaultdict(list)
    for r in sel:
        groups[_spec(r)["cable"]].append(r)
    keys = ("A", "B", "C", "D")
    out_rows = []
    for cable, paper in PAPER_TABLE2.items():
        p = _paper_tally(paper)
        if groups.get(cable):
            t = tally(groups[cable])
            out_rows.append(
                (
                    CABLE_NAMES[cable],
                    t.fraction(),
                    t.modes_text(keys),
                    p.fraction(),
                    p.modes_text(keys),
                )
            )
        else:
            out_rows.append((CABLE_NAMES[cable], "not run", "", p.fraction(), p.modes_text(keys)))
    for cable in sorted(set(groups) - set(PAPER_TABLE2)):
        t = tally(groups[cable])
        out_rows.append((cable, t.fraction(), t.modes_text(keys), "-", "-"))
    p = _paper_tally(PAPER_TABLE2_OVERALL)
    t = tally(sel)
    out_rows.append(
        (
            "Overall",
            t.fraction() if t.n else "not run",
            t.modes_text(keys) if t.n else "",
            p.fraction(),
            p.modes_text(keys),
        )
    )
    return Table(
        title=f"Table II: routing with different cables ({scenario}, {METHOD_NAMES.get(policy, policy)}, "
        f"{perception}, {_loop_word(closed_loop)})",
        headers=(
            "Cable",
            "Success rate",
            "Failure modes",
            "Paper: success",
            "Paper: failure modes",
        ),
        rows=tuple(out_rows),
        notes=(
            "Failure modes: A (over-stretching), B (slack and failed to cross), C (far-off prediction), "
            "D (wrongly estimated cable state).",
            *execution_notes(sel),
        ),
    )


def random_benchmark(rows: Iterable[Row]) -> Table:
    """Success rate with a 95 % Wilson interval per method on the generated scenarios."""
    sel = _select(rows, lambda s: str(s.get("scenario", "")).startswith("gen:"))
    groups: dict[tuple[str, str, bool], list[Row]] = defaultdict(list)
    for r in sel:
        s = _spec(r)
        groups[
            (s["policy"], s.get("perception", "ground_truth"), bool(s.get("closed_loop")))
        ].append(r)
    order = {p: i for i, p in enumerate(PAPER_POLICIES)}
    out_rows = []
    for key in sorted(groups, key=lambda k: (order.get(k[0], 99), k[0], k[1], k[2])):
        pol, perc, closed = key
        t = tally(groups[key])
        out_rows.append(
            (
                METHOD_NAMES.get(pol, pol),
                perc,
                "closed" if closed else "open",
                str(t.n),
                t.fraction(),
                percent(t.rate),
                ci_text(t),
                t.modes_text(FAILURE_KEYS),
            )
        )
    n_scen = len({_spec(r)["scenario"] for r in sel})
    return Table(
        title=f"Random benchmark: {n_scen} generated scenarios",
        headers=(
            "Method",
            "Perception",
            "Loop",
            "Trials",
            "Success",
            "Rate",
            "95% CI (Wilson)",
            "Failure modes",
        ),
        rows=tuple(out_rows),
        notes=(
            "Generated scenarios: 2-6 fixtures (single and channel mixed), goal reachable by construction.",
            *execution_notes(sel),
        ),
    )


def random_by_posts(rows: Iterable[Row]) -> Table:
    """Success per method and number of fixture points K on the generated scenarios."""
    sel = _select(rows, lambda s: str(s.get("scenario", "")).startswith("gen:"))
    groups: dict[tuple[str, int], list[Row]] = defaultdict(list)
    for r in sel:
        k = len((r.get("record") or {}).get("fixture_names") or [])
        groups[(_spec(r)["policy"], k)].append(r)
    order = {p: i for i, p in enumerate(PAPER_POLICIES)}
    out_rows = []
    for key in sorted(groups, key=lambda k: (order.get(k[0], 99), k[0], k[1])):
        t = tally(groups[key])
        out_rows.append(
            (
                METHOD_NAMES.get(key[0], key[0]),
                str(key[1]),
                t.fraction(),
                percent(t.rate),
                ci_text(t),
            )
        )
    return Table(
        title="Random benchmark by number of fixture points K (a channel counts as two)",
        headers=("Method", "K", "Success", "Rate", "95% CI (Wilson)"),
        rows=tuple(out_rows),
    )


def hard_family(row: Row) -> str:
    """A hard trial's family: from its record's scenario name, else from its seed."""
    name = str((row.get("record") or {}).get("scenario") or "")
    return family_of(name) or family_of_seed(int(str(_spec(row)["scenario"]).split(":", 1)[1]))


def hard_by_family(rows: Iterable[Row]) -> Table:
    """Success per family and method on the hard scenarios (``hard:<seed>``), then overall."""
    sel = _select(rows, lambda s: str(s.get("scenario", "")).startswith("hard:"))
    groups: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for r in sel:
        groups[(hard_family(r), _spec(r)["policy"])].append(r)
        groups[("all", _spec(r)["policy"])].append(r)
    order = {p: i for i, p in enumerate(PAPER_POLICIES)}
    families = {f: i for i, f in enumerate((*HARD_FAMILIES, "all"))}
    out_rows = []
    for fam, pol in sorted(groups, key=lambda k: (families[k[0]], order.get(k[1], 99), k[1])):
        t = tally(groups[(fam, pol)])
        out_rows.append(
            (
                fam,
                METHOD_NAMES.get(pol, pol),
                t.fraction(),
                percent(t.rate),
                ci_text(t),
                t.modes_text(FAILURE_KEYS),
            )
        )
    n_scen = len({_spec(r)["scenario"] for r in sel})
    return Table(
        title=f"Hard benchmark by family: {n_scen} scenarios",
        headers=("Family", "Method", "Success", "Rate", "95% CI (Wilson)", "Failure modes"),
        rows=tuple(out_rows),
    )


def extra_steps(row: Row) -> int:
    """Steps a trial took beyond its initial plan's length (negative: fewer)."""
    rec = row.get("record") or {}
    return len(rec.get("steps") or []) - len(rec.get("plan") or [])


def success_by_retry_budget(rows: Iterable[Row]) -> Table | None:
    """Closed-loop successes per method had the trials been allowed fewer extra steps.

    The retry budget only cuts the re-planning loop short, and a seeded trial replays the same
    steps (docs/decisions.md, "The retry budget"), so a trial that ended routed after ``e``
    extra steps is routed under any budget of at least ``e``; a budget below ``e`` would have
    stopped it unrouted. None without closed-loop trials.
    """
    sel = _select(rows, lambda s: bool(s.get("closed_loop")))
    if not sel:
        return None
    budget = max(int((r.get("execution") or {}).get("retry_budget", 0)) for r in sel)
    groups: dict[str, list[Row]] = defaultdict(list)
    for r in sel:
        groups[_spec(r)["policy"]].append(r)
    order = {p: i for i, p in enumerate(PAPER_POLICIES)}
    out_rows = []
    for pol in sorted(groups, key=lambda p: (order.get(p, 99), p)):
        group = groups[pol]  # _select kept finished trials only
        routed = [extra_steps(r) for r in group if outcome(r) == "success"]
        out_rows.append(
            (
                METHOD_NAMES.get(pol, pol),
                *(f"{sum(e <= k for e in routed)}/{len(group)}" for k in range(budget + 1)),
            )
        )
    return Table(
        title=f"Closed-loop success by extra steps allowed (the trials ran with {budget})",
        headers=("Method", *(f"+{k}" for k in range(budget + 1))),
        rows=tuple(out_rows),
    )


def summary(rows: Iterable[Row]) -> Table:
    """One line per configuration (scenario, policy, cable, perception, loop) of any results file."""
    sel = _select(rows, lambda s: True)
    groups: dict[tuple[str, str, str, str, str], list[Row]] = defaultdict(list)
    for r in sel:
        s = _spec(r)
        scen = "generated (gen:*)" if str(s["scenario"]).startswith("gen:") else s["scenario"]
        groups[
            (
                scen,
                s["policy"],
                s.get("cable") or "-",
                s.get("perception", "ground_truth"),
                "closed" if s.get("closed_loop") else "open",
            )
        ].append(r)
    out_rows = []
    for key in sorted(groups):
        t = tally(groups[key])
        out_rows.append(
            (
                *key,
                t.fraction(),
                percent(t.rate),
                ci_text(t),
                *(str(t.modes[k]) for k in FAILURE_KEYS),
                str(t.other),
            )
        )
    return Table(
        title="All configurations",
        headers=(
            "Scenario",
            "Policy",
            "Cable",
            "Perception",
            "Loop",
            "Success",
            "Rate",
            "95% CI",
            "A",
            "B",
            "C",
            "D",
            "other",
        ),
        rows=tuple(out_rows),
    )


def configurations(rows: Iterable[Row]) -> dict[str, list[tuple[Any, ...]]]:
    """Which tables a results file supports: ``table1`` -> [(perception, closed)],
    ``table2`` -> [(policy, perception, closed)], ``random`` -> [()] if any generated trial."""
    t1: set[tuple[str, bool]] = set()
    t2: set[tuple[str, str, bool]] = set()
    rnd = False
    for r in _select(rows, lambda s: True):
        s = _spec(r)
        closed = bool(s.get("closed_loop"))
        perc = s.get("perception", "ground_truth")
        if s.get("scenario") in PAPER_SCENARIOS and s.get("cable") is None:
            t1.add((perc, closed))
        if s.get("scenario") == "paper-1" and s.get("cable") is not None:
            t2.add((s["policy"], perc, closed))
        if str(s.get("scenario", "")).startswith("gen:"):
            rnd = True
    return {"table1": sorted(t1), "table2": sorted(t2), "random": [()] if rnd else []}


def all_tables(rows: Sequence[Row]) -> list[Table]:
    """Every table a results file supports, then the per-configuration summary."""
    conf = configurations(rows)
    out = [table1(rows, perception=p, closed_loop=c) for p, c in conf["table1"]]
    out += [table2(rows, policy=pol, perception=p, closed_loop=c) for pol, p, c in conf["table2"]]
    if conf["random"]:
        out += [random_benchmark(rows), random_by_posts(rows)]
    if any(str(_spec(r).get("scenario", "")).startswith("hard:") for r in rows):
        out.append(hard_by_family(rows))
    by_budget = success_by_retry_budget(rows)
    if by_budget is not None and len(by_budget.headers) > 2:
        out.append(by_budget)
    out.append(summary(rows))
    return out


__all__ = [
    "CABLE_NAMES",
    "FAILURE_KEYS",
    "METHOD_NAMES",
    "PAPER_TABLE1",
    "PAPER_TABLE1_OVERALL",
    "PAPER_TABLE2",
    "PAPER_TABLE2_OVERALL",
    "Table",
    "Tally",
    "all_tables",
    "ci_text",
    "configurations",
    "outcome",
    "percent",
    "random_benchmark",
    "random_by_posts",
    "success_by_retry_budget",
    "summary",
    "table1",
    "table2",
    "tally",
    "wilson_interval",
]
