"""The simulated routing task: one place that builds a trial and runs primitives in it.

:class:`RoutingTask` owns what a trial is made of (the jittered scenario, the MuJoCo world, the
two arms, the camera, the state sources), how a primitive runs on the arms
(:func:`cableroute.execution.actions.execute_action`, the executor's own), and how the outcome is
judged (:mod:`cableroute.execution.judge`). The evaluation's episodes, the Gymnasium environment
and the annotator are all built on it, so they run and judge the same task.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import CableRouteError
from cableroute.core.interfaces import Observation, Policy, PrimitiveAction, StateSource
from cableroute.core.spatial import spatial_state
from cableroute.core.types import N_NODES, PERCEPTION_MODES
from cableroute.execution.actions import ActionOutcome, execute_action, release_all
from cableroute.execution.config import ExecutionConfig
from cableroute.execution.executor import Executor
from cableroute.execution.judge import Verdict, judge_route
from cableroute.scenario.generate import trial_scenario
from cableroute.scenario.model import Scenario
from cableroute.sim.camera import SimCamera
from cableroute.sim.monitors import MonitorReading
from cableroute.sim.robots import MotionLimits, SimRobot, make_robots
from cableroute.sim.sources import GroundTruthSource
from cableroute.sim.world import CableWorld


def motion_limits(config: ExecutionConfig, max_tension: float | None = None) -> MotionLimits:
    """The simulated arms' motion limits under an execution config (its robot limits, capped
    at the cable's rated ``max_tension``, N)."""
    return MotionLimits.from_robot_limits(
        config.robot_limits(max_tension),
        place_shift=config.place_shift,
        place_shift_mode=config.place_shift_mode,
    )


@dataclass(frozen=True)
class TaskSnapshot:
    """A saved task state (physics plus both grippers' grasps), see :meth:`RoutingTask.save`."""

    physics: NDArray[np.float64]
    grasps: tuple[dict[str, Any], ...]


class RoutingTask:
    """One simulated routing trial.

    Args:
        scenario: the base scenario.
        seed: trial seed: the scenario's jitter and the camera's depth noise (None: no jitter,
            noise seed 0).
        jitter: jitter the scenario with ``seed`` (False: the base scenario as it is).
        perception: what :meth:`observe` reads: ``ground_truth`` or ``estimated`` (RGB-D ->
            segmentation -> Reeb graph / CPD).
        config: execution options (loop mode, limits, lift heights, force-limited arms).
        camera_size: (width, height) of the camera images (default: the scenario's).
        depth_noise: depth noise on/off (default: the scenario's).

    Attributes:
        scenario: the trial's (jittered) scenario.
        world: the MuJoCo world.
        robots: robot 0 (stretches and holds) and robot 1 (crosses and inserts).
        truth: the ground-truth state source.
        source: the state source of ``perception`` (what a policy sees).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int | None = 0,
        jitter: bool = True,
        perception: str = "ground_truth",
        config: ExecutionConfig | None = None,
        camera_size: tuple[int, int] | None = None,
        depth_noise: bool | None = None,
    ):
        if perception not in PERCEPTION_MODES:
            raise CableRouteError(
                f"unknown perception mode {perception!r}; choose one of {', '.join(PERCEPTION_MODES)}"
            )
        self.base_scenario = scenario
        self.seed = seed
        self.perception = perception
        self.config = config or ExecutionConfig()
        self.scenario = trial_scenario(scenario, seed) if jitter else scenario
        self.world = CableWorld(self.scenario)
        self.robots: tuple[SimRobot, SimRobot] = make_robots(
            self.world, motion_limits(self.config, self.scenario.cable.max_tension), seed=seed
        )
        self._camera_size = camera_size
        self._depth_noise = depth_noise
        self._camera: SimCamera | None = None
        self.truth = GroundTruthSource(self.world)
        self.source: StateSource = self._make_source()

    # ----------------------------------------------------------------- parts
    @property
    def camera(self) -> SimCamera:
        """The scene's RGB-D camera (created on first use: rendering needs a GL context)."""
        if self._camera is None:
            width, height = self._camera_size or (None, None)
            self._camera = SimCamera(
                self.world,
                seed=self.seed or 0,
                depth_noise=self._depth_noise,
                width=width,
                height=height,
            )
        return self._camera

    def _make_source(self) -> StateSource:
        if self.perception == "ground_truth":
            return self.truth
        from cableroute.perception.estimator import CameraStateSource

        sc = self.scenario
        return CameraStateSource(
            self.camera,
            fixed_end=sc.fixed_end[:2],
            cable_length=sc.cable.length,
            cable_radius=sc.cable.radius,
            robots=self.robots,
            posts=sc.post_cylinders(),
        )

    @property
    def fixture_points(self):
        """The K fixture points (posts) in spatial-state order."""
        return self.world.fixture_points

    @property
    def goal(self) -> NDArray[np.int8]:
        """(K,) goal signs."""
        return self.scenario.goal_signs()

    # ---------------------------------------------------------------- sensing
    def observe(self) -> Observation:
        """The cable state a policy sees (``perception``)."""
        return self.source.observe()

    def true_nodes(self, n: int = N_NODES) -> NDArray[np.float64]:
        """(n, 3) ground-truth nodes from the fixed end, table frame, m (for judging only)."""
        return self.world.cable_nodes(n)

    def true_state(self) -> NDArray[np.int8]:
        """(K,) ground-truth spatial state."""
        return spatial_state(
            self.true_nodes(),
            self.world.fixture_positions(),
            cable_radius=self.scenario.cable.radius,
        ).signs

    def judge(self, wanted: Sequence[int] | None = None) -> Verdict:
        """The strict physical verdict (:func:`~cableroute.execution.judge.judge_route`) on the
        simulated cable's vertices for ``wanted`` signs (default: the goal)."""
        signs = self.goal if wanted is None else wanted
        return judge_route(
            self.world.cable_vertices(), self.fixture_points, signs, self.scenario.cable.radius
        )

    def goal_reached(self) -> bool:
        """Whether the strict judge finds the goal realised."""
        return self.judge().success

    def reading(self) -> MonitorReading:
        """Safety-monitor maxima since :meth:`reset_monitor`."""
        return self.world.reading()

    def reset_monitor(self) -> None:
        """Start a new monitoring window (the executor does so at every step)."""
        self.world.monitor.reset()

    # ----------------------------------------------------------------- acting
    def run_primitive(
        self, action: PrimitiveAction, nodes: NDArray[np.float64] | None = None
    ) -> ActionOutcome:
        """Execute one primitive action on the arms, as the executor does.

        Args:
            action: the action (table frame, m).
            nodes: the cable nodes the action was chosen on (lifted-cable pick); default the
                current observation's.
        """
        seen = self.observe().nodes if nodes is None else nodes
        return execute_action(
            self.robots,
            action,
            seen,
            self.config.lift_heights,
            self.fixture_points,
            give=self.config.force_limit,
            clamp_length=float(self.scenario.cable.edge_length),
        )

    def release_all(self) -> None:
        """Both arms let go and the cable settles (``config.settle_time``)."""
        release_all(self.robots, self.world.run, self.config.settle_time)

    def executor(self, policy: Policy, weights: str | Path | None = None) -> Executor:
        """An executor that runs ``policy`` on this task's arms and sources; learned fallback
        policies come from ``weights`` (default: the shipped ones)."""
        sc = self.scenario
        return Executor(
            self.robots,
            self.source,
            self.fixture_points,
            policy,
            self.config,
            truth=self.truth,
            settle=self.world.run,
            monitor=self.world.reading,
            monitor_reset=self.world.monitor.reset,
            cable_radius=sc.cable.radius,
            fixed_end_xy=sc.fixed_end[:2],
            cable_length=sc.cable.length,
            judge=self.judge,
            reach=sc.cable_reach(),
            policy_weights=weights,
        )

    # ----------------------------------------------------------- save/restore
    def save(self) -> TaskSnapshot:
        """The physics state and both grippers' grasps (try several actions from one state)."""
        return TaskSnapshot(self.world.save_state(), tuple(r.grasp_snapshot() for r in self.robots))

    def restore(self, snap: TaskSnapshot) -> None:
        """Return to a :meth:`save` (monitors reset)."""
        self.world.restore_state(snap.physics)
        for robot, grasp in zip(self.robots, snap.grasps, strict=True):
            robot.restore_grasp(grasp)

    def add_step_callback(self, fn: Callable[[CableWorld], None], every: int = 1) -> None:
        """Call ``fn(world)`` every ``every`` physics steps (video recording)."""
        self.world.add_step_callback(fn, every=every)

    def close(self) -> None:
        """Free the camera's renderer."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None
