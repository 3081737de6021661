"""``cableroute annotate``: seeds kept apart from the benchmarks, failures reported."""

from __future__ import annotations

from cableroute.cli.main import main
from cableroute.scenario.seeds import RANDOM_BENCHMARK_SEEDS, random_benchmark_overlap


def test_the_random_benchmarks_seeds_are_named():
    assert random_benchmark_overlap(range(195, 205)) == [195, 196, 197, 198, 199]
    assert random_benchmark_overlap(range(10000, 10100)) == []
    assert len(RANDOM_BENCHMARK_SEEDS) == 200


def test_annotate_warns_about_benchmark_seeds(tmp_path, capsys):
    # stopped by the missing visitor weights before any seed runs; the warning came first
    args = [
        "annotate",
        "--out",
        str(tmp_path / "a"),
        "--seeds",
        "0:3",
        "--visit-weights",
        "nowhere",
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "3 of these seeds (0..2) are scenarios of the random benchmark" in err


def test_annotate_exits_1_and_says_why_when_a_seed_fails(tmp_path, capsys, monkeypatch):
    from cableroute.core.errors import CableRouteError
    from cableroute.training.primitives import annotator

    def failing(seed, config):
        raise CableRouteError(f"seed {seed}: no scenario (a test's failure)")

    monkeypatch.setattr(annotator, "annotate_seed", failing)
    out = tmp_path / "failing"
    args = ["annotate", "--out", str(out), "--seeds", "10005:10006", "--workers", "1"]
    assert main([*args, "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "seed 10005: CableRouteError: seed 10005: no scenario" in err
    assert (out / "seed-010005.json").is_file()


def test_annotate_refuses_held_out_seeds_before_writing(tmp_path, capsys):
    out = tmp_path / "held"
    args = ["annotate", "--out", str(out), "--seeds", "1000005:1000006", "--workers", "1"]
    assert main([*args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "seeds 1000005..1000005 are held out for the 'hard' evaluation" in err
    assert not out.exists()
