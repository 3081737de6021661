"""One simulated routing episode: scenario -> world, robots, camera -> plan -> execute -> record."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import CableRouteError
from cableroute.core.interfaces import Policy
from cableroute.core.planning import Step
from cableroute.execution.config import ExecutionConfig
from cableroute.execution.records import EpisodeRecord, StepRecord
from cableroute.primitives.registry import make_policy
from cableroute.scenario.io import load_scenario
from cableroute.scenario.model import Scenario


@dataclass(frozen=True)
class EpisodeOutput:
    """An episode's record plus the files it wrote."""

    record: EpisodeRecord
    video: Path | None = None
    picture: Path | None = None


def _as_scenario(scenario: str | Path | Scenario) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def run_episode(
    scenario: str | Path | Scenario,
    policy: str | Policy = "rule",
    *,
    seed: int | None = 0,
    perception: str = "ground_truth",
    config: ExecutionConfig | None = None,
    weights: str | Path | None = None,
    video: str | Path | None = None,
    picture: str | Path | None = None,
    on_step: Callable[[StepRecord], None] | None = None,
    on_world: Callable[[Any], None] | None = None,
) -> EpisodeOutput:
    """Run one episode in simulation and return its record.

    Args:
        scenario: scenario name, file, or object.
        policy: policy name (``rule``, ``regression``, ``heatmap``) or object.
        seed: trial seed (jitter of cable shape, fixtures, sensor noise); None: no jitter.
        perception: ``ground_truth`` or ``estimated`` (RGB-D -> U-Net -> Reeb/CPD).
        config: execution options (open loop by default).
        weights: folder of the learned policies' weights (default: the shipped ones).
        video: write an MP4/GIF of the episode here.
        picture: write a PNG of the final state (nodes, fixtures, signs, plan) here.
        on_step: called after every executed step (progress display).
        on_world: called with the trial's ``CableWorld`` once it is built (e.g. to add a step
            callback that records camera frames).
    """
    from cableroute.sim.task import RoutingTask

    t0 = time.perf_counter()
    base = _as_scenario(scenario)
    pol = make_policy(policy, weights) if isinstance(policy, str) else policy
    cfg = config or ExecutionConfig()
    record = EpisodeRecord(
        scenario=base.name,
        policy=getattr(pol, "name", str(policy)),
        perception=perception,
        closed_loop=cfg.closed_loop,
        goal=[int(v) for v in base.goal_signs()],
        fixture_names=[p.name for p in base.fixture_points()],
        seed=seed,
    )
    recorder = None
    task = None
    try:
        task = RoutingTask(base, seed=seed, perception=perception, config=cfg)
        if on_world is not None:
            on_world(task.world)
        if video is not None:
            from cableroute.sim.recorder import VideoRecorder

            overlay = StepOverlay(record.policy)
            recorder = VideoRecorder(task.world, overlay=overlay)
            recorder.grab()
        executor = task.executor(pol, weights)
        if on_step is not None:
            executor.on_step = on_step
        if recorder is not None:
            executor.on_step_start = overlay.start
        executor.run(record)
        record.sim_time = task.world.time
    except CableRouteError as exc:
        record.error = f"{type(exc).__name__}: {exc}"
        record.success = False
    video_path = picture_path = None
    if recorder is not None:
        recorder.grab()
        video_path = recorder.save(video)
        recorder.close()
    if picture is not None and record.final_nodes and task is not None:
        picture_path = save_state_picture(task.world, record, picture)
    if task is not None:
        task.close()
    record.wall_time = time.perf_counter() - t0
    return EpisodeOutput(record, video_path, picture_path)


class StepOverlay:
    """Frame overlay: the policy and the step being executed (closed loop: as re-planned),
    e.g. ``heatmap: step 3, stretch + cross  B  right -> left``."""

    def __init__(self, policy: str):
        self.policy = policy
        self.line = "initial state"

    def start(self, step: Step, number: int) -> None:
        """Executor callback: ``step`` starts as the episode's ``number``-th."""
        text = step.describe().split(". ", 1)[-1]
        self.line = f"step {number}, {text}"

    def __call__(self, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        from cableroute.perception.viz import outlined_text

        img = np.ascontiguousarray(frame)
        outlined_text(img, f"{self.policy}: {self.line}", (8, 22), 0.55)
        return img


def save_state_picture(world, record: EpisodeRecord, path: str | Path) -> Path:
    """PNG of the current scene with nodes, fixtures, their signs and the plan drawn on it."""
    import imageio.v2 as imageio

    from cableroute.core.spatial import spatial_state
    from cableroute.perception.viz import draw_state
    from cableroute.sim.camera import SimCamera

    cam = SimCamera(world, depth_noise=False)
    try:
        rgb = cam.render_rgb()
    finally:
        cam.close()
    nodes = world.cable_nodes()
    state = spatial_state(
        nodes, world.fixture_positions(), cable_radius=world.scenario.cable.radius
    )
    outcome = (
        "SUCCESS" if record.success else f"FAILED ({record.failure_mode or record.error or '?'})"
    )
    lines = [f"{record.scenario} | {record.policy} | {outcome}", "plan:", *record.plan]
    img = draw_state(
        rgb,
        cam.intrinsics,
        cam.pose,
        nodes=nodes,
        fixtures=world.fixture_positions(),
        signs=state.signs,
        goal=record.goal,
        names=record.fixture_names,
        lines=lines,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(path, img)
    return path


def record_summary(record: EpisodeRecord) -> dict[str, Any]:
    """Short dict for progress lines and tables."""
    return {
        "scenario": record.scenario,
        "policy": record.policy,
        "seed": record.seed,
        "success": record.success,
        "failure_mode": record.failure_mode,
        "steps": len(record.steps),
        "wall_time": round(record.wall_time, 2),
    }
