"""The README's results table is the summary of the shipped records, nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from cableroute.evaluation.summary import BEGIN, END, results_summary

ROOT = Path(__file__).resolve().parents[2]
SUITES = ("table1", "table2", "random", "hard")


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
