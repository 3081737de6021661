from __future__ import annotations

import json

import pytest

import cableroute
from cableroute.cli.main import main
from cableroute.execution.records import RECORD_FORMAT_VERSION


def test_plan_prints_steps(capsys):
    assert main(["plan", "default"]) == 0
    out = capsys.readouterr().out
    assert "plan (" in out and "cross" in out


def test_scenarios_lists_shipped(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("default", "paper-1", "paper-4"):
        assert name in out


def test_bad_scenario_file_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("format_version = 1\nname = 'x'\n[cable]\npreset = 'nope'\n")
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "Traceback" not in err[0]


def test_scene_writes_png(tmp_path, capsys):
    out = tmp_path / "scene.png"
    assert main(["scene", "paper-2", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


@pytest.mark.slow
def test_route_writes_json_record(tmp_path):
    path = tmp_path / "ep.json"
    code = main(
        [
            "route",
            "default",
            "--policy",
            "rule",
            "--seed",
            "1",
            "--json",
            str(path),
            "--video",
            str(tmp_path / "ep.gif"),
        ]
    )
    rec = json.loads(path.read_text())
    assert code == (0 if rec["success"] else 1)
    assert (
        rec["policy"] == "rule"
        and rec["seed"] == 1
        and rec["format_version"] == RECORD_FORMAT_VERSION
    )
    assert (tmp_path / "ep.gif").stat().st_size > 10_000


@pytest.mark.slow
def test_demo_routes_the_default_scenario_with_the_best_policy(tmp_path, capsys):
    from cableroute.primitives.registry import best_policy

    prefix = tmp_path / "demo"
    code = main(["demo", "--out", str(prefix), "--gif"])
    rec = json.loads(prefix.with_suffix(".json").read_text())
    assert rec["policy"] == best_policy() and rec["closed_loop"]
    assert code == 0 and rec["success"], rec["failure_detail"] or rec["error"]
    assert "force-limited arms" in capsys.readouterr().err
    assert prefix.with_suffix(".gif").stat().st_size > 10_000
    assert prefix.with_suffix(".png").stat().st_size > 10_000


@pytest.mark.parametrize("command", ["route", "demo"])
def test_an_unknown_fallback_policy_exits_2_before_the_episode(command, tmp_path, capsys):
    out = ["--out", str(tmp_path / "d")] if command == "demo" else ["default"]
    assert main([command, *out, "--retry-fallback", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "unknown policy 'nosuch'" in err and "routing" not in err and "scenario" not in err


def test_version_and_help_name_the_project(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"cableroute {cableroute.__version__}"
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "cable routing" in out and "cableroute demo" in out


def test_a_closed_stdout_pipe_stops_quietly():
    """``cableroute scenarios | head -1``: the reader goes away, no traceback follows."""
    import subprocess
    import sys

    code = "import sys; from cableroute.cli.main import main; sys.exit(main(['scenarios']))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # before the child prints anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and err.strip() == ""
