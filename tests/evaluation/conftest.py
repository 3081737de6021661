"""Make ``eval_fakes`` importable by the tests and by spawned pool workers (sys.path is inherited)."""

from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
