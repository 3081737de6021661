"""Tables from hand-made results: known counts give known table text and Wilson intervals."""

from __future__ import annotations

import dataclasses

import pytest
from eval_fakes import row, rows_with

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.tables import (
    PAPER_TABLE1,
    PAPER_TABLE1_OVERALL,
    PAPER_TABLE2,
    PAPER_TABLE2_OVERALL,
    all_tables,
    random_benchmark,
    random_by_posts,
    success_by_retry_budget,
    table1,
    table2,
    tally,
    wilson_interval,
)
from cableroute.evaluation.trials import TrialSpec, build_suite, resolve_scenario
from cableroute.scenario.cables import PRESETS


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [  # reference values (R: binom::binom.wilson)
        (7, 10, 0.3967781, 0.8922087),
        (0, 10, 0.0, 0.2775328),
        (10, 10, 0.7224672, 1.0),
        (45, 100, 0.3561454, 0.5475540),
        (1, 5, 0.0362241, 0.6244654),
    ],
)
def test_wilson_interval(k, n, lo, hi):
    assert wilson_interval(k, n) == pytest.approx((lo, hi), abs=1e-6)


def test_wilson_interval_edge_cases():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_paper_constants_add_up():
    for pol, (k, n, modes) in PAPER_TABLE1_OVERALL.items():
        cells = [v for (s, p), v in PAPER_TABLE1.items() if p == pol]
        assert sum(c[0] for c in cells) == k and sum(c[1] for c in cells) == n
        for m in "ABC":
            assert sum(c[2][m] for c in cells) == modes[m]
    for k, n, modes in PAPER_TABLE1.values():
        assert k + sum(modes.values()) == n  # a failed trial has exactly one mode
    assert PAPER_TABLE1_OVERALL["heatmap"][:2] == (15, 20)
    assert PAPER_TABLE1_OVERALL["regression"][:2] == (11, 20)
    assert PAPER_TABLE1_OVERALL["rule"][:2] == (4, 20)
    assert set(PAPER_TABLE2) == set(PRESETS)
    k, n, modes = PAPER_TABLE2_OVERALL
    assert (
        (k, n)
        == (sum(c[0] for c in PAPER_TABLE2.values()), sum(c[1] for c in PAPER_TABLE2.values()))
        == (28, 35)
    )
    assert modes == {m: sum(c[2][m] for c in PAPER_TABLE2.values()) for m in "ABCD"}


def test_tally_counts_one_mode_per_trial_and_ignores_harness_errors():
    rows = rows_with({"success": 2, "A": 3, "B": 1, "other": 1}, "paper-1", "rule")
    broken = row("paper-1", "rule", "A", 50)
    broken = {**broken, "status": "error", "record": None}
    t = tally([*rows, broken])
    assert (t.n, t.success, t.other) == (7, 2, 1)
    assert t.modes == {"A": 3, "B": 1, "C": 0, "D": 0}
    assert t.fraction() == "2/7"
    assert t.modes_text() == "A(3), B(1), C(0), other(1)"


def test_table1_known_counts():
    rows = (
        rows_with({"success": 2, "A": 2, "B": 1}, "paper-1", "rule")
        + rows_with({"success": 4, "C": 1}, "paper-1", "heatmap")
        + rows_with({"success": 1, "B": 4}, "paper-2", "rule")
        # not Table I: a cable override, estimated perception, a closed loop
        + rows_with({"A": 5}, "paper-1", "rule", cable="usb-red")
        + rows_with({"A": 5}, "paper-1", "rule", perception="estimated")
        + rows_with({"A": 5}, "paper-1", "rule", closed_loop=True)
    )
    t = table1(rows)
    assert t.headers == (
        "",
        "Method",
        "Success rate",
        "Failure modes",
        "Paper: success",
        "Paper: failure modes",
    )
    assert t.rows[0] == (
        "Scenario 1",
        "Rule-based",
        "2/5",
        "A(2), B(1), C(0)",
        "2/5",
        "A(2), B(1), C(0)",
    )
    assert t.rows[1] == ("", "Regression", "not run", "", "4/5", "A(1), B(0), C(0)")
    assert t.rows[2] == ("", "Heatmap", "4/5", "A(0), B(0), C(1)", "5/5", "A(0), B(0), C(0)")
    assert t.rows[3] == (
        "Scenario 2",
        "Rule-based",
        "1/5",
        "A(0), B(4), C(0)",
        "1/5",
        "A(1), B(3), C(0)",
    )
    assert t.rows[12] == (
        "Overall",
        "Rule-based",
        "3/10",
        "A(2), B(5), C(0)",
        "4/20",
        "A(10), B(6), C(0)",
    )
    assert t.rows[14] == ("", "Heatmap", "4/5", "A(0), B(0), C(1)", "15/20", "A(1), B(3), C(1)")
    assert len(t.rows) == 15
    md = t.to_markdown()
    assert (
        "| Scenario 1 | Rule-based | 2/5          | A(2), B(1), C(0) | 2/5            | A(2), B(1), C(0)     |"
        in md
    )
    assert (
        md.splitlines()[0]
        == "**Table I: methods with differently acquired primitives (ground_truth, open loop)**"
    )
    # the estimated-perception variant sees only its own rows
    est = table1(rows, perception="estimated")
    assert est.rows[0][2:4] == ("0/5", "A(5), B(0), C(0)")
    html = t.to_html()
    assert "<td>Scenario 1</td><td>Rule-based</td><td>2/5</td>" in html


def test_table2_known_counts():
    rows = (
        rows_with({"success": 5}, "paper-1", "heatmap", cable="rope-red", perception="estimated")
        + rows_with(
            {"success": 3, "D": 2}, "paper-1", "heatmap", cable="rope-lime", perception="estimated"
        )
        + rows_with(
            {"success": 2, "B": 2, "C": 1},
            "paper-1",
            "heatmap",
            cable="usb-red",
            perception="estimated",
        )
        + rows_with(
            {"A": 5}, "paper-1", "rule", cable="usb-red", perception="estimated"
        )  # other policy
    )
    t = table2(rows)
    by_cable = {r[0]: r for r in t.rows}
    assert by_cable["Rope (red)"] == (
        "Rope (red)",
        "5/5",
        "A(0), B(0), C(0), D(0)",
        "5/5",
        "A(0), B(0), C(0), D(0)",
    )
    assert by_cable["Rope (lime)"] == (
        "Rope (lime)",
        "3/5",
        "A(0), B(0), C(0), D(2)",
        "3/5",
        "A(0), B(0), C(0), D(2)",
    )
    assert by_cable["USB Cable (red)"][1:3] == ("2/5", "A(0), B(2), C(1), D(0)")
    assert by_cable["Rope (pink)"][1] == "not run"
    assert t.rows[-1] == (
        "Overall",
        "10/15",
        "A(0), B(2), C(1), D(2)",
        "28/35",
        "A(0), B(3), C(2), D(2)",
    )
    assert [r[0] for r in t.rows[:7]] == [
        "Rope (red)",
        "Rope (pink)",
        "Rope (lime)",
        "Rope (orange)",
        "Rope (blue)",
        "Thin Rope (red)",
        "USB Cable (red)",
    ]


def test_random_benchmark_wilson_ci():
    rows = []
    for i in range(100):  # 45 successes out of 100 generated scenarios
        outcome = "success" if i < 45 else ("A" if i < 80 else "B")
        rows.append(row(f"gen:{i}", "rule", outcome, i, n_points=2 + i % 3))
    rows += [row(f"gen:{i}", "heatmap", "success" if i < 7 else "C", i) for i in range(10)]
    t = random_benchmark(rows)
    assert t.title == "Random benchmark: 100 generated scenarios"
    assert t.rows[0] == (
        "Rule-based",
        "ground_truth",
        "open",
        "100",
        "45/100",
        "45.0%",
        "[35.6%, 54.8%]",
        "A(35), B(20), C(0), D(0)",
    )
    assert t.rows[1] == (
        "Heatmap",
        "ground_truth",
        "open",
        "10",
        "7/10",
        "70.0%",
        "[39.7%, 89.2%]",
        "A(0), B(0), C(3), D(0)",
    )
    by_k = {(r[0], r[1]): r for r in random_by_posts(rows).rows}
    assert by_k[("Rule-based", "2")][2] == "15/34"  # i % 3 == 0 for 34 of 0..99, 15 of them < 45
    tables = all_tables(rows)
    assert [x.title.split(":")[0] for x in tables] == [
        "Random benchmark",
        "Random benchmark by number of fixture points K (a channel counts as two)",
        "All configurations",
    ]


def test_suites_sizes_ids_and_seeds():
    t1 = build_suite("table1")
    assert len(t1) == 4 * 3 * 5 and len({s.id for s in t1}) == 60
    assert {s.seed for s in t1} == set(range(5)) and {s.perception for s in t1} == {"ground_truth"}
    assert t1[0].id == "paper-1|rule|-|ground_truth|open|s0"
    assert [s.policy for s in t1[:3]] == ["rule", "regression", "heatmap"]  # paired trials
    t1e = build_suite("table1", perception=["estimated"])
    assert {s.perception for s in t1e} == {"estimated"}
    t2 = build_suite("table2")
    assert (
        len(t2) == 7 * 5
        and {s.cable for s in t2} == set(PRESETS)
        and {s.policy for s in t2} == {"heatmap"}
    )
    assert {s.perception for s in t2} == {"estimated"}
    rnd = build_suite("random", policies=["rule"])
    assert len(rnd) == 100 and rnd[7].scenario == "gen:7" and rnd[7].seed == 7
    both = build_suite(
        "custom",
        scenarios=["default"],
        policies=["rule"],
        loops=["open", "closed"],
        trials=2,
        seed=3,
    )
    assert [s.id for s in both] == [
        "default|rule|-|ground_truth|open|s3",
        "default|rule|-|ground_truth|open|s4",
        "default|rule|-|ground_truth|closed|s3",
        "default|rule|-|ground_truth|closed|s4",
    ]
    with pytest.raises(CableRouteError):
        build_suite("custom")
    with pytest.raises(CableRouteError):
        build_suite("nope")
    with pytest.raises(CableRouteError):
        TrialSpec("paper-1", "rule", cable="garden-hose")
    spec = TrialSpec("gen:3", "rule", fixtures=(2, 3), seed=1)
    assert (
        TrialSpec.from_dict(spec.to_dict()) == spec
        and spec.id == "gen:3[2-3]|rule|-|ground_truth|open|s1"
    )


def test_cable_override_keeps_the_scenarios_vertices():
    base = resolve_scenario(TrialSpec("paper-1", "heatmap"))
    usb = resolve_scenario(TrialSpec("paper-1", "heatmap", cable="usb-red"))
    assert usb.cable == dataclasses.replace(PRESETS["usb-red"], vertices=base.cable.vertices)
    assert usb.fixtures == base.fixtures and usb.name == base.name
    gen = resolve_scenario(TrialSpec("gen:11", "rule"))
    assert 2 <= len(gen.fixtures) <= 6 and gen.name == "gen-11"


def test_zero_trials_is_refused_not_replaced_by_the_default():
    from cableroute.core.errors import CableRouteError

    for suite in ("table1", "table2", "random"):
        with pytest.raises(CableRouteError, match="--trials must be >= 1"):
            build_suite(suite, trials=0)


def test_a_failed_trial_counts_under_its_deciding_step():
    from cableroute.evaluation.tables import outcome

    def rec(first, modes):
        return {
            "record": {
                "success": False,
                "failure_mode": first,
                "steps": [{"failure_mode": m} for m in modes],
            }
        }

    # an old record: mode of the first failed step stored, a later step over-stretched
    assert outcome(rec("B", ["B", "A"])) == "A"
    assert outcome(rec("C", ["C", None, "B"])) == "B"
    assert outcome(rec("D", [])) == "D"  # no steps kept: the stored mode
    # an episode that stopped on an error after a failed step: other, as its record says
    errored = rec(None, ["C", None])
    errored["record"]["error"] = "SimulationError: simulation unstable"
    assert outcome(errored) == "other"


def test_tables_say_when_trials_ran_with_force_limited_arms():
    plain = [row(f"gen:{i}", "heatmap", "success", i) for i in range(3)]
    soft = [row(f"gen:{i}", "heatmap", "success", i, force_limit=True) for i in range(3, 5)]
    assert not any("force-limited" in n for n in random_benchmark(plain).notes)
    assert "Execution: all trials with force-limited arms" in " ".join(random_benchmark(soft).notes)
    assert "Execution: 2 of 5 trials with force-limited arms" in " ".join(
        random_benchmark(plain + soft).notes
    )
    t1 = table1(rows_with({"success": 5}, "paper-1", "heatmap", force_limit=True))
    assert any("force-limited" in n for n in t1.notes)


def test_execution_notes_name_the_beyond_paper_options_the_trials_used():
    from cableroute.evaluation.tables import execution_notes

    plain = row("paper-1", "heatmap", "success", 0)
    both = {**plain, "execution": {"force_limit": True, "far_off_fallback": "rule"}}
    notes = execution_notes([both, plain])
    assert any("1 of 2 trials" in n and "--far-off-fallback" in n for n in notes)
    assert not any("fallback" in n for n in execution_notes([plain]))
    retry = {**plain, "execution": {"retry_fallback": "rule"}}
    assert any("all trials" in n and "--retry-fallback" in n for n in execution_notes([retry]))


def _closed(outcome: str, seed: int, extra: int, budget: int = 3) -> dict:
    r = row("hard:5", "heatmap", outcome, seed, closed_loop=True)
    r["record"]["plan"] = ["1. cross A", "2. cross B"]
    r["record"]["steps"] = [{"failure_mode": None}] * (2 + extra)
    r["execution"]["retry_budget"] = budget
    return r


def test_success_by_retry_budget_counts_trials_routed_within_each_budget():
    rows = [
        _closed("success", 0, 0),
        _closed("success", 1, 0),
        _closed("success", 2, 2),
        _closed("success", 3, 3),
        _closed("B", 4, 3),
        row("paper-1", "heatmap", "success", 9),  # open loop: not counted
    ]
    t = success_by_retry_budget(rows)
    assert t.headers == ("Method", "+0", "+1", "+2", "+3")
    assert t.rows == (("Heatmap", "2/5", "2/5", "3/5", "4/5"),)
    assert any(x.title.startswith("Closed-loop success by extra steps") for x in all_tables(rows))
    assert success_by_retry_budget([row("paper-1", "rule", "success", 0)]) is None
