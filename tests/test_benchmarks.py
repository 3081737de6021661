"""Every benchmark script starts and takes ``--quick`` (``make bench`` runs them all with it).

``--help`` imports what a script imports at its top and builds its options, so a name the
package no longer has fails here rather than in ``make bench``; the quick runs themselves take
minutes and are not part of the test suite.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
HELPERS = {"timing.py"}
"""Modules the scripts import, not scripts themselves (``make bench`` skips them)."""

SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if p.name not in HELPERS)


def test_there_are_benchmark_scripts():
    assert len(SCRIPTS) >= 10


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_benchmark_offers_quick(script):
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "--quick" in out.stdout
