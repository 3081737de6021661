"""The results summary table and the README block it is written into."""

from __future__ import annotations

import pytest
from eval_fakes import CONFIG, row

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.results import ResultsWriter, new_info, write_info
from cableroute.evaluation.summary import BEGIN, END, results_summary, write_readme_block


def _folder(path, rows):
    with ResultsWriter(path) as w:
        for r in rows:
            w.write(r)
    write_info(path / "eval_info.json", new_info(protocol="p", seeds=[0], config=CONFIG.to_dict()))
    return path


def test_summary_has_a_row_per_folder_and_a_column_per_policy(tmp_path):
    a = _folder(
        tmp_path / "a",
        [row("paper-1", "rule", "success", 0), row("paper-1", "rule", "A", 1)]
        + [row("paper-1", "heatmap", "success", s) for s in range(2)],
    )
    table = results_summary([a])
    assert table.headers == ("Evaluation", "Heatmap", "Rule-based", "Episodes/min")
    budget = CONFIG.execution.retry_budget
    assert table.rows[0][0].startswith(
        f"custom: estimated, closed (+{budget} steps), force-limited"
    )
    assert table.rows[0][1].startswith("2/2 [")
    assert table.rows[0][2].startswith("1/2 [") and table.rows[0][2].endswith("A1")
    assert table.rows[0][3] == ""  # its eval_info records no run


def test_summary_gives_the_episodes_per_minute_of_each_suite(tmp_path):
    from cableroute.evaluation.results import read_info

    a = _folder(tmp_path / "a", [row("paper-1", "rule", "success", 0)])
    info = read_info(a / "eval_info.json")
    info["runs"] = [
        {"n_run": 30, "elapsed": 200.0, "workers": 2},
        {"n_run": 10, "elapsed": 100.0, "workers": 2},
    ]
    write_info(a / "eval_info.json", info)
    assert results_summary([a]).rows[0][-1] == "8.0 (2 workers)"


def test_readme_block_is_replaced_and_missing_markers_are_an_error(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    write_readme_block(readme, "| new |")
    assert readme.read_text() == f"# x\n\n{BEGIN}\n| new |\n{END}\n\nafter\n"
    readme.write_text("no markers")
    with pytest.raises(CableRouteError, match="results:begin"):
        write_readme_block(readme, "x")


def test_archived_gzipped_results_are_read_but_never_appended_to(tmp_path):
    import gzip

    from cableroute.evaluation.results import load_rows

    a = _folder(tmp_path / "a", [row("paper-1", "rule", "success", 0)])
    raw = (a / "results.jsonl").read_bytes()
    (a / "results.jsonl.gz").write_bytes(gzip.compress(raw))
    (a / "results.jsonl").unlink()
    assert [r["id"] for r in load_rows(a)] == ["paper-1|rule|-|ground_truth|open|s0"]
    assert results_summary([a]).rows[0][1].startswith("1/1")
    with pytest.raises(CableRouteError, match="archived"):
        ResultsWriter(a)


def test_a_hard_folder_adds_a_row_per_family(tmp_path):
    from cableroute.scenario.hard import family_of_seed
    from cableroute.scenario.seeds import HARD_SEED_BASE

    seeds = [HARD_SEED_BASE + i for i in range(8)]
    rows = [row(f"hard:{s}", "rule", "success" if i % 2 else "B", s) for i, s in enumerate(seeds)]
    table = results_summary([_folder(tmp_path / "hard", rows)])
    families = sorted({family_of_seed(s) for s in seeds})
    family_rows = [r for r in table.rows if r[0].startswith("- hard, ")]
    assert len(family_rows) == len(families)
    assert sum(int(r[1].split("/")[1].split()[0]) for r in family_rows) == len(seeds)
    assert table.rows[0][1].startswith("4/8 [")


def test_records_of_different_versions_each_name_theirs(tmp_path):
    from cableroute.evaluation.results import read_info

    folders = []
    for name, version in (("old", "0.1.0"), ("new", "0.2.0")):
        f = _folder(tmp_path / name, [row("paper-1", "rule", "success", 0)])
        info = read_info(f / "eval_info.json")
        info["package"] = {**(info.get("package") or {}), "version": version}
        write_info(f / "eval_info.json", info)
        folders.append(f)
    table = results_summary(folders)
    assert [r[0].rsplit(" (", 1)[1] for r in table.rows] == [
        "cableroute 0.1.0)",
        "cableroute 0.2.0)",
    ]
    assert "cableroute 0.1.0, 0.2.0" in table.notes[0]
    assert "(cableroute" not in results_summary(folders[:1]).rows[0][0]
