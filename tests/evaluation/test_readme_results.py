"""The README's results table is the summary of the shipped records, nothing else."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest

from cableroute.evaluation.summary import BEGIN, END, results_summary
from cableroute.primitives.learned.policy import load_description

ROOT = Path(__file__).resolve().parents[2]
SUITES = ("table1", "table2", "random", "hard")
WEIGHTS = Path(str(resources.files("cableroute") / "weights"))


def test_readme_results_block_is_the_summary_of_docs_results():
    results = ROOT / "docs" / "results"
    folders = [results / s for s in SUITES]
    if not all(f.is_dir() for f in folders):
        pytest.skip("no shipped records (not a source checkout)")
    # a partial re-measurement (make results removes it) follows the four suites
    folders += sorted(f for f in results.iterdir() if f.is_dir() and f.name not in SUITES)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert block == results_summary(folders).to_markdown().strip()


def test_shipped_records_ran_with_the_shipped_weights():
    """Every learned policy's trials in docs/results ran with the weights the package ships,
    and those weights name the training manifest that made them."""
    results = ROOT / "docs" / "results"
    if not results.is_dir():
        pytest.skip("no shipped records (not a source checkout)")
    descriptions = {name: load_description(name) for name in ("heatmap", "regression")}
    shipped = {name: desc["sha256"] for name, desc in descriptions.items()}
    manifest = json.loads((WEIGHTS / "training-manifest.json").read_text(encoding="utf-8"))
    assert manifest["stages"]["final"]["sha256"] == shipped
    assert all(desc["manifest"] == "training-manifest.json" for desc in descriptions.values())
    for info in sorted(results.glob("*/eval_info.json")):
        used = json.loads(info.read_text(encoding="utf-8"))["config"]["weights_sha256"]
        for name, sha in used.items():
            assert sha == shipped[name], f"{info.parent.name}: {name} ran with other weights"
