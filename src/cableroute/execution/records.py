"""What an episode leaves behind: step and episode records (JSON), and the deciding failure."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from cableroute.core.types import FAILURE_MODES

RECORD_FORMAT_VERSION = 2
"""2: the strict physical judge (``verdict`` of every step and of the episode; ``success`` and
``reached`` from it). 1: success meant the final spatial-state signs equal the goal."""


@dataclass
class StepRecord:
    """What happened in one planned step (stretch + cross/insert); ``number`` counts from 1
    over the episode (closed loop re-plans, so ``step["index"]`` restarts at 0). ``lost``:
    the robot stopped the step because its estimate had lost the cable (no actions: it was
    lost before the step; see ``ExecutionConfig.min_confidence``)."""

    step: dict[str, Any]
    number: int = 0
    actions: list[dict[str, Any]] = field(default_factory=list)
    grasps: list[dict[str, Any]] = field(default_factory=list)
    monitor: dict[str, Any] = field(default_factory=dict)
    state_before: list[int] = field(default_factory=list)
    state_after: list[int] = field(default_factory=list)
    observed_after: list[int] = field(default_factory=list)
    confidence_after: float = 1.0
    reached: bool = False
    disturbed: list[str] = field(default_factory=list)
    verdict: dict[str, Any] = field(default_factory=dict)
    failure_mode: str | None = None
    detail: str = ""
    lost: bool = False
    wall_time: float = 0.0


@dataclass
class EpisodeRecord:
    """Everything about one routing episode; ``to_dict()`` is its JSON form."""

    scenario: str
    policy: str
    perception: str
    closed_loop: bool
    goal: list[int]
    fixture_names: list[str]
    seed: int | None = None
    initial_state: list[int] = field(default_factory=list)
    final_state: list[int] = field(default_factory=list)
    final_observed: list[int] = field(default_factory=list)
    plan: list[str] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    replans: int = 0
    success: bool = False
    failure_mode: str | None = None
    failure_detail: str = ""
    error: str = ""
    wall_time: float = 0.0
    sim_time: float = 0.0
    final_nodes: list[list[float]] = field(default_factory=list)
    verdict: dict[str, Any] = field(default_factory=dict)
    format_version: int = RECORD_FORMAT_VERSION
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dictionary."""
        return asdict(self)

    @property
    def failure_counts(self) -> dict[str, int]:
        """How many steps failed with each mode."""
        out = dict.fromkeys(FAILURE_MODES, 0)
        for s in self.steps:
            if s.failure_mode in out:
                out[s.failure_mode] += 1
        return out


def decisive_index(modes: Sequence[str | None]) -> int | None:
    """Index of the failed step that decides a failed trial's mode, from the steps' failure
    modes: the over-stretching step (it ends the trial), otherwise the last failed step (open
    loop: the only one; closed loop: the one that left the retry budget spent, earlier
    failures having been re-planned round). None if no step failed."""
    failed = [i for i, m in enumerate(modes) if m]
    over = [i for i in failed if modes[i] == "A"]
    if over:
        return over[0]
    return failed[-1] if failed else None


def decisive_failure(steps: Sequence[StepRecord]) -> StepRecord | None:
    """The step of :func:`decisive_index` among ``steps``, or None."""
    i = decisive_index([s.failure_mode for s in steps])
    return None if i is None else steps[i]
