"""Reports from small results files; the eval and report CLI commands."""

from __future__ import annotations

import argparse
import json

import imageio.v2 as imageio
import numpy as np
import pytest
from eval_fakes import fake_record, row, rows_with

from cableroute.cli import eval as eval_cli
from cableroute.cli import report as report_cli
from cableroute.core.errors import CableRouteError
from cableroute.evaluation.report import choose_examples, make_report
from cableroute.evaluation.results import ResultsWriter, read_results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _write(path, rows):
    with ResultsWriter(path) as w:
        for r in rows:
            w.write(r)
    return path


@pytest.fixture
def results_file(tmp_path):
    rows = (
        rows_with({"success": 2, "A": 2, "B": 1}, "paper-1", "rule")
        + rows_with({"success": 4, "C": 1}, "paper-1", "heatmap")
        + rows_with({"success": 1, "other": 1}, "paper-2", "rule")
        + [row(f"gen:{i}", "rule", "success" if i % 2 else "B", i) for i in range(6)]
    )
    return _write(tmp_path / "ev" / "results.jsonl", rows)


def _parse(module, argv):
    p = argparse.ArgumentParser()
    module.add_arguments(p)
    return p.parse_args(argv)


def test_report_without_videos(results_file, tmp_path):
    out = tmp_path / "rep"
    files = make_report(results_file, out, videos=False)
    md = files.markdown.read_text()
    page = files.html.read_text()
    assert (
        "**Table I: methods with differently acquired primitives (ground_truth, open loop)**" in md
    )
    assert "| Scenario 1 | Rule-based | 2/5" in md
    assert "| Overall    | Rule-based | 3/7          | A(2), B(1), C(0), other(1) |" in md
    assert "Random benchmark: 6 generated scenarios" in md and "[18.8%, 81.2%]" in md  # 3/6
    assert "(videos skipped: `--no-videos`)" in md
    assert (
        "<caption>Table I: methods" in page
        and "<td>Scenario 1</td><td>Rule-based</td><td>2/5</td>" in page
    )
    assert "![success](plots/success.png)" in md and 'src="plots/failure_modes.png"' in page
    for p in files.plots:
        data = p.read_bytes()
        assert data[:8] == PNG_MAGIC
        img = imageio.imread(p)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0
    assert files.videos == ()
    tables = json.loads((out / "tables.json").read_text())
    assert tables[-1]["title"] == "All configurations"


def test_report_videos_one_per_policy_and_outcome(results_file, tmp_path):
    calls = []

    recorded = {r["id"]: r for r in read_results(results_file).rows}

    def tiny_video(spec, path):
        calls.append(spec.id)
        frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 128, 255)]
        path.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimsave(path, frames, duration=100, loop=0)
        if spec.policy == "heatmap" and not recorded[spec.id]["record"]["success"]:
            return fake_record(
                spec, "success"
            )  # the re-run ends differently: the report must say so
        return recorded[spec.id]["record"]

    wanted = [(p, o) for p, o, _ in choose_examples(list(recorded.values()))]
    assert wanted == [
        ("rule", "success"),
        ("rule", "A"),
        ("rule", "B"),
        ("rule", "other"),
        ("heatmap", "success"),
        ("heatmap", "C"),
    ]
    files = make_report(results_file, tmp_path / "rep", videos=True, video_fn=tiny_video)
    assert len(calls) == 6 == len(files.videos)
    for v in files.videos:
        assert (
            v.path is not None and v.path.name == f"{v.policy}-{v.outcome}.gif" and v.path.exists()
        )
    flagged = [v for v in files.videos if not v.reproduced]
    assert [(v.policy, v.outcome) for v in flagged] == [("heatmap", "C")]
    md = files.markdown.read_text()
    assert "![heatmap C](videos/heatmap-C.gif)" in md
    assert "the re-run ended with 'success', not the recorded 'C'" in md
    assert 'src="videos/rule-A.gif"' in files.html.read_text()


def test_report_cli_and_errors(results_file, tmp_path, capsys):
    args = _parse(
        report_cli, [str(results_file.parent), "--out", str(tmp_path / "r"), "--no-videos"]
    )
    assert report_cli.run(args) == 0
    assert (tmp_path / "r" / "report.html").exists()
    assert "report.md" in capsys.readouterr().err
    with pytest.raises(CableRouteError, match="no results file"):
        make_report(tmp_path / "nothing-here", tmp_path / "r2", videos=False)


def test_eval_cli_list_and_bad_options(capsys):
    assert eval_cli.run(_parse(eval_cli, ["table2", "--list"])) == 0
    ids = capsys.readouterr().out.split()
    assert len(ids) == 35 and ids[0] == "paper-1|heatmap|rope-red|estimated|closed|s0"
    argv = ["random", "--count", "3", "--policy", "rule", "--perception", "ground_truth"]
    assert eval_cli.run(_parse(eval_cli, [*argv, "--loop", "open", "--list"])) == 0
    assert capsys.readouterr().out.split() == [
        "gen:0|rule|-|ground_truth|open|s0",
        "gen:1|rule|-|ground_truth|open|s1",
        "gen:2|rule|-|ground_truth|open|s2",
    ]
    with pytest.raises(CableRouteError, match="unknown policy 'bogus'"):
        eval_cli.run(_parse(eval_cli, ["table1", "--policy", "rule,bogus", "--list"]))
    with pytest.raises(CableRouteError, match="name a suite"):
        eval_cli.run(_parse(eval_cli, []))
    with pytest.raises(CableRouteError, match="unknown cable preset"):
        eval_cli.run(_parse(eval_cli, ["table1", "--cables", "hose", "--list"]))
    with pytest.raises(CableRouteError, match="unknown scenario|not found|no scenario"):
        eval_cli.run(
            _parse(
                eval_cli,
                [
                    "custom",
                    "--scenarios",
                    "paper-99",
                    "--backend",
                    "inline",
                    "--no-progress",
                    "--out",
                    "/tmp/cableroute-never-written",
                ],
            )
        )


def test_eval_cli_one_real_trial_then_resume(tmp_path, capsys):
    """One real simulated trial through the CLI; the second call finds it and runs nothing."""
    out = tmp_path / "ev"
    argv = [
        "custom",
        "--scenarios",
        "paper-1",
        "--policy",
        "rule",
        "--perception",
        "ground_truth",
        "--loop",
        "open",
        "--trials",
        "1",
        "--backend",
        "inline",
        "--no-progress",
        "--out",
        str(out),
    ]
    eval_cli.run(_parse(eval_cli, argv))
    err = capsys.readouterr().err
    assert "ran 1 trials" in err and "episodes/min" in err
    rows = read_results(out).rows
    assert len(rows) == 1 and rows[0]["status"] == "done"
    rec = rows[0]["record"]
    assert (
        rec["scenario"] == "paper-1"
        and rec["policy"] == "rule"
        and rec["seed"] == 0
        and rec["steps"]
    )
    assert rec["success"] or rec["failure_mode"] in ("A", "B", "C", "D") or rec["error"]
    info = json.loads((out / "eval_info.json").read_text())
    assert (
        info["suite"] == "custom"
        and info["config"]["scenarios"] == ["paper-1"]
        and info["seeds"] == [0]
    )

    eval_cli.run(_parse(eval_cli, argv))
    err = capsys.readouterr().err
    assert "1 of 1 trials already finished, 0 to run" in err and "ran " not in err
    assert (
        len(read_results(out).rows) == 1
        and len((out / "results.jsonl").read_text().splitlines()) == 1
    )


def test_eval_cli_throughput_line(monkeypatch, capsys):
    import cableroute.evaluation.harness as harness

    seen = {}

    def fake_measure(counts, *, config, backend):
        seen["n"], seen["counts"] = len(config.specs()), tuple(counts)
        return {1: 10.0, 2: 18.0}

    monkeypatch.setattr(harness, "measure_throughput", fake_measure)
    assert eval_cli.run(_parse(eval_cli, ["--throughput"])) == 0
    out = capsys.readouterr().out.splitlines()
    assert seen == {"n": 8, "counts": (1, 2)}
    assert (
        out[-1] == "episodes=8 episodes_per_min_1w=10.00 episodes_per_min_2w=18.00 speedup_2w=1.80"
    )


def test_eval_cli_weights_folder(tmp_path, capsys):
    import shutil
    from importlib import resources

    from cableroute.evaluation.harness import weights_in_use

    with pytest.raises(CableRouteError, match="no such folder"):
        eval_cli.run(_parse(eval_cli, ["table1", "--weights", str(tmp_path / "none"), "--list"]))
    shipped = resources.files("cableroute") / "weights"
    for suffix in (".pt", ".json"):
        shutil.copy(str(shipped / f"heatmap{suffix}"), tmp_path / f"heatmap{suffix}")
    assert eval_cli.run(_parse(eval_cli, ["table1", "--weights", str(tmp_path), "--list"])) == 0
    used = weights_in_use({"heatmap", "rule"}, str(tmp_path))
    assert list(used) == ["heatmap"] and len(used["heatmap"]) == 64


def test_plots_pool_generated_suites_into_readable_groups() -> None:
    from cableroute.evaluation.report import _grouped

    rows = [row(f"hard:{1000000 + i}", "rule", "success" if i % 3 else "A", i) for i in range(40)]
    rows += [row(f"gen:{i}", "rule", "B", i) for i in range(30)]
    labels, policies, groups = _grouped(rows)
    assert policies == ["rule"]
    assert labels == sorted(
        ["generated", "hard, channels", "hard, zigzag", "hard, long route", "hard, short tail"]
    )
    assert sum(len(v) for v in groups.values()) == 70
