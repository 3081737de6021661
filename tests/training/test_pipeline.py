"""The training pipeline: configuration checks, manifest, and a tiny resumable run."""

from __future__ import annotations

import json

import pytest

from cableroute.core.errors import CableRouteError
from cableroute.training.pipeline import (
    MANIFEST_NAME,
    Manifest,
    PipelineConfig,
    install_weights,
    portable,
    run_pipeline,
)


def test_config_checks_and_seed_ranges():
    cfg = PipelineConfig(seeds_per_round=10, rounds=2, first_seed=100)
    assert list(cfg.round_seeds(1)) == list(range(110, 120))
    with pytest.raises(CableRouteError, match="must be >= 1"):
        PipelineConfig(seeds_per_round=0)
    with pytest.raises(CableRouteError, match="visited by the heatmap"):
        PipelineConfig(models=("regression",), rounds=1)
    with pytest.raises(CableRouteError, match="scratch or shipped"):
        PipelineConfig(init="my-weights")


@pytest.mark.parametrize(
    "options, message",
    [
        ({"models": ("heatmap", "foo")}, "unknown 'foo'"),
        ({"models": ()}, "none given"),
        ({"suites": ("table1", "bogus")}, "unknown 'bogus'"),
        ({"eval_count": 0}, "--eval-count"),
        ({"eval_trials": 0}, "--eval-trials"),
        ({"canvas_size": 3}, "--canvas-size"),
        ({"canvas_size": 1024}, "--canvas-size"),
        ({"first_seed": -1}, "--first-seed"),
        ({"first_seed": 999_990}, "held out for the 'hard' evaluation"),
        ({"first_seed": 1_500_000}, "held out for the 'hard' evaluation"),
    ],
)
def test_bad_options_are_refused_before_any_work(options, message):
    """Each would otherwise fail hours later, after annotation or training."""
    with pytest.raises(CableRouteError, match=message):
        PipelineConfig(**options)


def test_the_pipelines_suites_are_evaluation_suites():
    from cableroute.evaluation.trials import SUITES
    from cableroute.training.pipeline import EVAL_SUITES

    assert set(EVAL_SUITES) <= set(SUITES)
    # a run that ends just below the held-out range is fine
    PipelineConfig(first_seed=1_000_000 - 900, seeds_per_round=300, rounds=2)


def test_fine_tuning_rounds_keep_each_shipped_models_canvas():
    from cableroute.primitives.learned.policy import load_description
    from cableroute.training.primitives.train import init_canvas_size

    for name in ("heatmap", "regression"):
        shipped = load_description(name)["canvas"]["size"]
        assert shipped != 32 and init_canvas_size(name, "shipped", 32) == shipped
    assert init_canvas_size("heatmap", "scratch", 32) == 32


def test_portable_paths_are_relative_to_the_pipeline_folder(tmp_path):
    run = tmp_path / "run"
    value = {
        "a": str(run / "weights" / "round-0"),
        "b": [str(run.resolve() / "x.pt"), "elsewhere/y", 3],
        "c": str(run),
        "d": str(tmp_path / "runner" / "z"),  # a sibling whose name starts the same
    }
    assert portable(value, run) == {
        "a": "weights/round-0",
        "b": ["x.pt", "elsewhere/y", 3],
        "c": ".",
        "d": str(tmp_path / "runner" / "z"),
    }


def test_a_folder_keeps_one_configuration(tmp_path):
    Manifest(config={"a": 1}).save(tmp_path)
    assert Manifest.load_or_new(tmp_path, {"a": 1}).config == {"a": 1}
    with pytest.raises(CableRouteError, match="another configuration"):
        Manifest.load_or_new(tmp_path, {"a": 2})
    with pytest.raises(CableRouteError, match="has not finished"):
        install_weights(tmp_path, tmp_path / "w")


@pytest.mark.slow
def test_tiny_pipeline_runs_resumes_and_installs(tmp_path):
    cfg = PipelineConfig(
        seeds_per_round=2,
        rounds=1,
        models=("heatmap",),
        epochs=1,
        canvas_size=32,
        distribution="random",
        n_stretch=1,
        n_route=1,
        suites=(),
        workers=1,
    )
    manifest = run_pipeline(tmp_path / "run", cfg, progress=False)
    stages = manifest.stages
    assert stages["annotate/round-1"]["annotator"]["visit_policy"] == "heatmap"
    assert stages["annotate/round-0"]["seeds"] == [cfg.first_seed, cfg.first_seed + 2]
    assert stages["train/round-1/heatmap"]["data"] == ["data/round-0", "data/round-1"]
    sha = stages["final"]["sha256"]["heatmap"]
    assert sha == stages["train/round-1/heatmap"]["sha256"]
    # a second run finds every stage done
    again = run_pipeline(tmp_path / "run", cfg, progress=False)
    assert again.stages["train/round-1/heatmap"] == stages["train/round-1/heatmap"]
    copied = install_weights(tmp_path / "run", tmp_path / "installed")
    desc = json.loads((tmp_path / "installed" / "heatmap.json").read_text())
    assert desc["manifest"] == "training-manifest.json" and desc["sha256"] == sha
    assert (tmp_path / "installed" / "training-manifest.json").exists() and len(copied) == 2
    assert json.loads((tmp_path / "run" / MANIFEST_NAME).read_text())["config"]["epochs"] == 1
    # no machine-local path in the manifest or the installed weights' JSON
    saved = json.loads((tmp_path / "run" / MANIFEST_NAME).read_text())
    visit = saved["stages"]["annotate/round-1"]["annotator"]["visit_weights"]
    assert visit == "weights/round-0/heatmap"
    for f in ("run/" + MANIFEST_NAME, "installed/heatmap.json", "installed/training-manifest.json"):
        text = (tmp_path / f).read_text()
        assert str(tmp_path) not in text and str(tmp_path.resolve()) not in text, f


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", "cannot read the pipeline manifest"),
        ("[" * 100_000 + "]" * 100_000, "cannot read the pipeline manifest"),
        ("[1, 2]", "JSON list, not an object"),
        ('{"stages": {}}', "no 'config' object"),
        ('{"config": {}, "stages": []}', "'stages' is not an object"),
        ('{"config": {}, "stages": {"final": 3}}', "stage 'final' is not an object"),
    ],
)
def test_a_damaged_manifest_is_named_not_a_traceback(tmp_path, text, match):
    (tmp_path / "manifest.json").write_text(text)
    with pytest.raises(CableRouteError, match=match):
        Manifest.load_or_new(tmp_path, {})
    with pytest.raises(CableRouteError, match=match):
        install_weights(tmp_path, tmp_path / "w")
    assert not (tmp_path / "w").exists()


def test_a_binary_manifest_is_named(tmp_path):
    (tmp_path / "manifest.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CableRouteError, match="cannot read the pipeline manifest"):
        Manifest.load_or_new(tmp_path, {})


def test_install_copies_nothing_when_a_description_is_damaged(tmp_path):
    final = tmp_path / "weights" / "round-0" / "all"
    final.mkdir(parents=True)
    for name in ("heatmap", "regression"):
        (final / f"{name}.pt").write_bytes(b"weights")
    (final / "heatmap.json").write_text("{}")
    (final / "regression.json").write_text("{broken")
    Manifest(config={}, stages={"final": {"weights": "weights/round-0/all"}}).save(tmp_path)
    with pytest.raises(CableRouteError, match="regression.json"):
        install_weights(tmp_path, tmp_path / "w")
    assert not (tmp_path / "w").exists()
    (final / "regression.json").unlink()
    (final / "regression.pt").unlink()
    (final / "heatmap.pt").unlink()
    with pytest.raises(CableRouteError, match="holds no .pt file"):
        install_weights(tmp_path, tmp_path / "w")
