"""Streaming results: JSONL round trip, truncated lines, resume after an interruption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from eval_fakes import CONFIG, CountingEpisode, failing_episode, fake_episode, row

from cableroute.evaluation.harness import run_evaluation
from cableroute.evaluation.results import (
    ResultsWriter,
    comparable,
    read_info,
    read_results,
    repair_tail,
    results_path,
)
from cableroute.evaluation.trials import TrialSpec, grid

SPECS = grid(["paper-1", "paper-2"], ["rule", "heatmap"], trials=3, seed=5)  # 12 trials


def _ids_in_file(path: Path) -> list[str]:
    return [json.loads(line)["id"] for line in path.read_text().splitlines() if line.strip()]


def test_results_path_and_roundtrip(tmp_path):
    assert results_path(tmp_path) == tmp_path / "results.jsonl"
    assert results_path(tmp_path / "new-dir") == tmp_path / "new-dir" / "results.jsonl"
    assert results_path(tmp_path / "x.jsonl") == tmp_path / "x.jsonl"
    rows = [row("paper-1", "rule", "A", 0), row("paper-1", "rule", "success", 1)]
    with ResultsWriter(tmp_path) as w:
        for r in rows:
            w.write(r)
    found = read_results(tmp_path)
    assert not found.truncated and found.bad_lines == []
    assert found.rows == rows
    assert found.done_ids == {
        "paper-1|rule|-|ground_truth|open|s0",
        "paper-1|rule|-|ground_truth|open|s1",
    }


def test_truncated_last_line_is_ignored_then_cut(tmp_path):
    path = tmp_path / "results.jsonl"
    good = [row("paper-1", "rule", "B", s) for s in range(3)]
    text = "".join(json.dumps(r) + "\n" for r in good)
    path.write_text(text + json.dumps(row("paper-1", "rule", "A", 9))[:57])  # killed mid-write
    found = read_results(path)
    assert found.truncated
    assert [r["id"] for r in found.rows] == [r["id"] for r in good]
    assert repair_tail(path) is True
    assert path.read_text() == text
    assert repair_tail(path) is False


def test_bad_middle_line_and_last_row_of_an_id_wins(tmp_path):
    path = tmp_path / "results.jsonl"
    a0 = row("paper-1", "rule", "A", 0)
    b0 = row("paper-1", "rule", "success", 0)  # same id, later
    c1 = row("paper-1", "rule", "C", 1)
    path.write_text(
        json.dumps(a0) + "\n{not json\n" + json.dumps(c1) + "\n" + json.dumps(b0) + "\n"
    )
    found = read_results(path)
    assert found.bad_lines == [2]
    assert [r["id"] for r in found.rows] == [c1["id"], b0["id"]]
    assert found.rows[1]["record"]["success"] is True


def test_comparable_drops_only_timing(tmp_path):
    spec = TrialSpec("paper-3", "rule", seed=4)
    a = run_evaluation(
        CONFIG,
        tmp_path / "a",
        specs=[spec],
        backend="inline",
        episode_fn=fake_episode,
        check_policies=False,
        progress=False,
    )
    time.sleep(0.01)
    b = run_evaluation(
        CONFIG,
        tmp_path / "b",
        specs=[spec],
        backend="inline",
        episode_fn=fake_episode,
        check_policies=False,
        progress=False,
    )
    ra, rb = read_results(a.results).rows[0], read_results(b.results).rows[0]
    assert ra["record"]["wall_time"] != rb["record"]["wall_time"]
    assert comparable(ra) == comparable(rb)
    assert "timing" not in comparable(ra) and "wall_time" not in comparable(ra)["record"]
    assert comparable(ra)["record"]["sim_time"] == 12.5


def test_resume_after_interruption_loses_and_repeats_nothing(tmp_path):
    out = tmp_path / "ev"
    first = CountingEpisode(stop_at=5)  # Ctrl-C while the 5th trial runs
    with pytest.raises(KeyboardInterrupt):
        run_evaluation(
            CONFIG,
            out,
            specs=SPECS,
            backend="inline",
            episode_fn=first,
            check_policies=False,
            progress=False,
        )
    path = out / "results.jsonl"
    assert _ids_in_file(path) == first.calls == [s.id for s in SPECS[:4]]
    info = read_info(out)
    assert info["runs"][-1]["interrupted"] is True and info["runs"][-1]["n_run"] == 4
    # and a kill while the next line was being written
    with open(path, "a") as fh:
        fh.write('{"format_version": 1, "id": "paper-2|rule|-|ground_tr')

    second = CountingEpisode()
    summary = run_evaluation(
        CONFIG,
        out,
        specs=SPECS,
        backend="inline",
        episode_fn=second,
        check_policies=False,
        progress=False,
    )
    assert summary.n_already == 4 and summary.n_run == 8 and not summary.interrupted
    assert second.calls == [s.id for s in SPECS[4:]]
    ids = _ids_in_file(path)  # the truncated line is gone, every trial exactly once
    assert sorted(ids) == sorted(s.id for s in SPECS) and len(ids) == len(set(ids))
    # nothing to do a third time
    third = CountingEpisode()
    again = run_evaluation(
        CONFIG,
        out,
        specs=SPECS,
        backend="inline",
        episode_fn=third,
        check_policies=False,
        progress=False,
    )
    assert third.calls == [] and again.n_already == len(SPECS) and again.n_run == 0
    assert len(read_info(out)["runs"]) == 3


KILL_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {fakes_dir!r})
    from eval_fakes import CONFIG, slow_fake_episode
    from cableroute.evaluation.harness import run_evaluation
    from cableroute.evaluation.trials import grid
    specs = grid(["paper-1", "paper-2"], ["rule", "heatmap"], trials=3, seed=5)
    run_evaluation(
        CONFIG, {out!r}, specs=specs, backend="inline", episode_fn=slow_fake_episode,
                   check_policies=False, progress=False)
""")


def test_resume_after_sigkill(tmp_path):
    out = tmp_path / "ev"
    path = out / "results.jsonl"
    script = KILL_SCRIPT.format(fakes_dir=str(Path(__file__).parent), out=str(out))
    env = {**os.environ, "FAKE_EPISODE_SLEEP": "0.3"}
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if path.exists() and len(path.read_text().splitlines()) >= 3:
                break
            if proc.poll() is not None:
                pytest.fail("the evaluation ended before it could be killed")
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed_ids = _ids_in_file(path)
    assert 3 <= len(killed_ids) < len(SPECS)

    resumed = CountingEpisode()
    summary = run_evaluation(
        CONFIG,
        out,
        specs=SPECS,
        backend="inline",
        episode_fn=resumed,
        check_policies=False,
        progress=False,
    )
    assert summary.n_already == len(killed_ids)
    assert set(resumed.calls).isdisjoint(killed_ids)
    ids = _ids_in_file(path)
    assert sorted(ids) == sorted(s.id for s in SPECS) and len(ids) == len(set(ids))
    # the rows of the killed run are the ones an uninterrupted run gives
    full = run_evaluation(
        CONFIG,
        tmp_path / "full",
        specs=SPECS,
        backend="inline",
        episode_fn=fake_episode,
        check_policies=False,
        progress=False,
    )
    want = {r["id"]: comparable(r) for r in read_results(full.results).rows}
    got = {r["id"]: comparable(r) for r in read_results(path).rows}
    assert got == want


def test_harness_errors_are_recorded_and_retried(tmp_path):
    specs = grid(["paper-1"], ["rule"], trials=3)
    s1 = run_evaluation(
        CONFIG,
        tmp_path,
        specs=specs,
        backend="inline",
        episode_fn=failing_episode,
        check_policies=False,
        progress=False,
    )
    assert s1.n_run == 3 and s1.n_errors == 1
    rows = {r["id"]: r for r in read_results(tmp_path).rows}
    bad = rows["paper-1|rule|-|ground_truth|open|s1"]
    assert bad["status"] == "error" and bad["record"] is None
    assert bad["error"].startswith("RuntimeError: simulated crash of a worker")
    rerun = CountingEpisode()
    s2 = run_evaluation(
        CONFIG,
        tmp_path,
        specs=specs,
        backend="inline",
        episode_fn=rerun,
        check_policies=False,
        progress=False,
    )
    assert rerun.calls == ["paper-1|rule|-|ground_truth|open|s1"] and s2.n_errors == 0
    rows = {r["id"]: r for r in read_results(tmp_path).rows}
    assert all(r["status"] == "done" for r in rows.values()) and len(rows) == 3


def test_unavailable_policy_is_one_line_and_skipped(tmp_path, capsys):
    specs = grid(["paper-1"], ["rule", "nosuch"], trials=2)
    summary = run_evaluation(
        CONFIG, tmp_path, specs=specs, backend="inline", episode_fn=fake_episode, progress=False
    )
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "nosuch" in line]
    assert len(lines) == 1 and "not available" in lines[0] and "skipping its 2 trials" in lines[0]
    assert "Traceback" not in err
    assert summary.skipped.keys() == {"nosuch"} and summary.n_skipped == 2 and summary.n_run == 2
    assert {r["spec"]["policy"] for r in read_results(tmp_path).rows} == {"rule"}
    info = read_info(tmp_path)
    assert "nosuch" in info["runs"][0]["skipped_policies"]
    assert info["seeds"] == [0, 1] and info["package"]["name"] == "cableroute"
    assert info["machine"]["cpu_count"] == os.cpu_count()


def test_trial_ids_leave_the_execution_to_the_evaluation_and_old_specs_still_load():
    plain = TrialSpec("paper-1", "rule", seed=3)
    assert plain.id == "paper-1|rule|-|ground_truth|open|s3"
    assert TrialSpec.from_dict(plain.to_dict()) == plain
    old = {
        **plain.to_dict(),
        "reach_guard": True,
        "compliant": True,
    }  # per-trial keys of old records
    assert TrialSpec.from_dict(old) == plain


def test_a_results_folder_keeps_one_execution(tmp_path):
    from dataclasses import replace

    from cableroute.core.errors import CableRouteError
    from cableroute.execution.config import ExecutionConfig

    specs = grid(["paper-1"], ["rule"], trials=1)
    run_evaluation(
        CONFIG, tmp_path, specs=specs, backend="inline", episode_fn=fake_episode, progress=False
    )
    other = replace(CONFIG, execution=ExecutionConfig(force_limit=not CONFIG.execution.force_limit))
    with pytest.raises(CableRouteError, match="another execution setting"):
        run_evaluation(
            other, tmp_path, specs=specs, backend="inline", episode_fn=fake_episode, progress=False
        )
    info = read_info(tmp_path)
    assert info["config"]["execution"] == CONFIG.execution.to_dict()
    assert info["protocol"] == CONFIG.protocol()
    # a folder recorded before an option existed resumes: it ran with the option's default
    path = tmp_path / "eval_info.json"
    older = json.loads(path.read_text())
    del older["config"]["execution"]["retry_fallback"]
    path.write_text(json.dumps(older))
    more = grid(["paper-1"], ["rule"], trials=2)
    run_evaluation(
        CONFIG, tmp_path, specs=more, backend="inline", episode_fn=fake_episode, progress=False
    )


def test_a_raised_count_becomes_the_folders_protocol(tmp_path):
    from cableroute.evaluation.config import EvalConfig

    out = tmp_path / "ev"

    def run(count: int) -> dict:
        cfg = EvalConfig.for_suite("random", n_random=count, policies=("rule",))
        run_evaluation(
            cfg,
            out,
            backend="inline",
            episode_fn=fake_episode,
            check_policies=False,
            progress=False,
        )
        return read_info(out)

    assert "2 generated scenarios" in run(2)["protocol"]
    info = run(4)  # raised: the records are now a run of 4 scenarios
    assert "4 generated scenarios" in info["protocol"] and info["config"]["n_random"] == 4
    assert info["runs"][-1]["note"] == "this run's trial grid differs from the folder's"
    info = run(3)  # a smaller run resumes inside the folder and describes nothing new
    assert "4 generated scenarios" in info["protocol"] and len(info["seeds"]) == 4
