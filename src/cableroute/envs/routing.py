"""``CableRoutingEnv``: the simulated routing task (:class:`~cableroute.sim.task.RoutingTask`)
as a Gymnasium environment, judged exactly as the evaluation tables are.

Observation: ``{"rgb": (H, W, 3) uint8, "depth": (H, W) float32 metres}`` from the scene camera
(NaN depth readings are replaced by 0, as a RealSense driver reports them). Ground truth (nodes,
spatial state, goal, monitors, grippers) is in ``info``, for analysis only.

Action: one primitive of the paper's protocol, a dict
``{"kind": 0 stretch | 1 cross | 2 insert, "pick": (x, y), "place": (x, y),
"use_holder": 0|1, "holder": (x, y)}``, table frame, metres. The gripper yaw at the pick is the
cable direction there, from the cable state the task's perception mode gives (what a policy
sees), and the carrying heights are the executor's (:mod:`cableroute.execution.actions`).

- *stretch*: robot 0 picks at ``pick``, places at ``place`` and keeps holding there.
- *cross* / *insert*: if ``use_holder`` and robot 0 holds nothing, robot 0 first grasps the cable
  at ``holder`` and holds it in place; robot 1 picks at ``pick`` and places at ``place``; then both
  release and the cable settles.

Reward and termination follow the tables' judge (:mod:`cableroute.execution.judge`): a primitive
that over-stretches the cable (failure mode A) ends the episode (``terminated``, reward 0,
``info["failure_mode"] == "A"``); after a cross/insert, reward 1 and ``terminated`` when the
ground-truth spatial state equals the goal. Episodes are truncated after ``max_steps``
primitives. A failed grasp is reported in ``info["grasp"]`` (``info["failure_mode"] == "C"``),
not raised. An unstable simulation ends the episode (truncated) with ``info["error"]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cableroute.core.errors import CableRouteError, PrimitiveError, SimulationError
from cableroute.core.interfaces import PrimitiveAction
from cableroute.core.types import PRIMITIVE_KINDS
from cableroute.execution.config import ExecutionConfig
from cableroute.execution.judge import overstretched
from cableroute.primitives.base import nearest_node, pick_yaw_at, robot_for

KINDS = PRIMITIVE_KINDS


def _check_options(
    perception: str,
    width: int | None,
    height: int | None,
    max_steps: int | None,
    render_mode: str | None,
    metadata: dict[str, Any],
) -> None:
    """Refuse constructor options the task cannot run with, before any simulation.

    Raises:
        CableRouteError: one line naming the option.
    """
    from cableroute.core.types import PERCEPTION_MODES

    if perception not in PERCEPTION_MODES:
        raise CableRouteError(
            f"perception must be one of {', '.join(PERCEPTION_MODES)}, got {perception!r}"
        )
    for name, value, low in (
        ("width", width, 16),
        ("height", height, 16),
        ("max_steps", max_steps, 1),
    ):
        if value is not None and (
            not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low
        ):
            raise CableRouteError(f"{name} must be a whole number >= {low}, got {value!r}")
    for name, value in (("width", width), ("height", height)):
        if value is not None and value > 4096:
            raise CableRouteError(f"{name} must be at most 4096 px, got {value}")
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise CableRouteError(
            f"render_mode must be one of {metadata['render_modes']} or None, got {render_mode!r}"
        )


def _point(action: dict, key: str) -> tuple[float, float]:
    """``action[key]`` as two finite numbers (table frame, m)."""
    try:
        xy = np.asarray(action[key], dtype=float)
    except KeyError:
        raise PrimitiveError(f"action has no {key!r}; expected (x, y)") from None
    except (TypeError, ValueError):
        raise PrimitiveError(
            f"action[{key!r}]: expected (x, y) numbers, got {action[key]!r:.60}"
        ) from None
    if xy.shape != (2,):
        raise PrimitiveError(f"action[{key!r}]: expected (x, y), got shape {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise PrimitiveError(f"action[{key!r}]: expected finite numbers, got {tuple(xy)}")
    return float(xy[0]), float(xy[1])


def _whole(value: Any) -> int:
    """``value`` (a number or a one-element array) as an int, or -1 where it is not a whole
    number (1.5 was read as 1)."""
    try:
        v = np.asarray(value).item()
    except (TypeError, ValueError):
        return -1
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int):
        return v
    if isinstance(v, float) and np.isfinite(v) and v.is_integer():
        return int(v)
    return -1


def _parse_action(
    action: Any,
) -> tuple[str, tuple[float, float], tuple[float, float], tuple[float, float] | None]:
    """(kind, pick, place, holder or None) of an action dict, checked before anything moves.

    Raises:
        PrimitiveError: not a dict, an unknown kind, or a point that is not two numbers.
    """
    if not isinstance(action, Mapping):
        raise PrimitiveError(f"an action is a dict (see action_space), got {type(action).__name__}")
    raw = action.get("kind")
    if isinstance(raw, str) and raw in KINDS:
        kind = raw
    else:
        k = _whole(raw)
        if isinstance(raw, bool) or not 0 <= k < len(KINDS):
            raise PrimitiveError(
                f"action['kind']: expected 0 stretch, 1 cross or 2 insert, got {raw!r:.40}"
            )
        kind = KINDS[k]
    pick, place = _point(action, "pick"), _point(action, "place")
    holder = None
    if kind != "stretch":
        use = _whole(action.get("use_holder", 0))
        if use not in (0, 1):
            raise PrimitiveError(
                f"action['use_holder']: expected 0 or 1, got {action.get('use_holder')!r:.40}"
            )
        holder = _point(action, "holder") if use else None
    return kind, pick, place, holder


class CableRoutingEnv(gym.Env):
    """Route a cable so that every fixture ends on its goal side.

    Args:
        scenario: a scenario name, a path to a scenario file, or a ``Scenario``.
        perception: the cable state the pick yaw is taken from: ``ground_truth`` or
            ``estimated`` (the RGB-D estimator, as the tables' headline runs).
        config: execution options (default: force-limited arms, as the tables' headline runs).
        width, height: camera image size (smaller is faster; default the scenario's).
        depth_noise: D435 depth noise on/off (default the scenario's).
        max_steps: primitives per episode before truncation (default 3 per fixture point + 4).
        perturb: whether each reset jitters the scenario by its ``Jitter`` with the reset seed.
        render_mode: ``"rgb_array"`` or None.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: Any = "default",
        *,
        perception: str = "ground_truth",
        config: ExecutionConfig | None = None,
        width: int | None = None,
        height: int | None = None,
        depth_noise: bool | None = None,
        max_steps: int | None = None,
        perturb: bool = True,
        render_mode: str | None = None,
    ):
        from cableroute.scenario.io import load_scenario
        from cableroute.scenario.model import Scenario

        self.base_scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        _check_options(perception, width, height, max_steps, render_mode, self.metadata)
        cam = self.base_scenario.camera
        self.perception = perception
        self.config = config or ExecutionConfig(force_limit=True)
        self.width = width or cam.width
        self.height = height or cam.height
        self.depth_noise = depth_noise
        self.perturb = perturb
        self.render_mode = render_mode
        k = len(self.base_scenario.fixture_points())
        self.max_steps = max_steps or 3 * k + 4
        tx, ty = self.base_scenario.table_size
        low, high = np.array([-tx / 2, -ty / 2], np.float32), np.array([tx / 2, ty / 2], np.float32)
        point = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Dict(
            {
                "kind": spaces.Discrete(3),
                "pick": point,
                "place": point,
                "use_holder": spaces.Discrete(2),
                "holder": point,
            }
        )
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (self.height, self.width, 3), dtype=np.uint8),
                "depth": spaces.Box(0.0, 20.0, (self.height, self.width), dtype=np.float32),
            }
        )
        self.task = None
        self._steps = 0
        self._ended = ""  # why the episode ended ("" while it runs)

    # ---------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        from cableroute.sim.task import RoutingTask

        trial_seed = int(self.np_random.integers(2**31 - 1))
        self.close()
        self.task = RoutingTask(
            self.base_scenario,
            seed=trial_seed,
            jitter=self.perturb,
            perception=self.perception,
            config=self.config,
            camera_size=(self.width, self.height),
            depth_noise=self.depth_noise,
        )
        self._steps = 0
        self._ended = ""
        return self._observe(), self._info()

    def step(self, action: dict):
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise PrimitiveError(
                f"the episode has ended ({self._ended}); call reset() before step()"
            )
        task = self.task
        kind, pick, place, holder = _parse_action(action)
        self._check_on_table(pick, place, holder)
        extra: dict[str, Any] = {"kind": kind, "failure_mode": None}
        r0 = task.robots[0]
        self._steps += 1
        try:
            task.reset_monitor()
            if kind == "stretch":
                if r0.holding:
                    r0.release()
                extra["grasp"] = self._run(kind, pick, place)
            else:
                if holder is not None and not r0.holding:
                    extra["holder_grasp"] = self._run("stretch", holder, holder)
                extra["grasp"] = self._run(kind, pick, place)
                task.release_all()
        except SimulationError as exc:
            extra["error"] = str(exc)
            self._ended = "truncated: the simulation stopped"
            return self._observe(), 0.0, False, True, self._info(**extra)
        why = overstretched(task.reading().to_dict(), self.config.limits)
        if why:
            extra.update(failure_mode="A", failure_detail=why)
        elif not extra["grasp"]["success"]:
            extra.update(failure_mode="C", failure_detail=extra["grasp"]["message"])
        info = self._info(**extra)
        reached = kind != "stretch" and info["goal_reached"] and not why
        terminated = bool(reached or why)
        truncated = self._steps >= self.max_steps and not terminated
        if terminated or truncated:
            self._ended = "terminated" if terminated else f"truncated after {self._steps} steps"
        return self._observe(), float(reached), terminated, bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array" and self.task is not None:
            return self.task.camera.render_rgb()
        return None

    def close(self):
        if self.task is not None:
            self.task.close()

    # ------------------------------------------------------------ helpers
    def _check_on_table(self, *points: tuple[float, float] | None) -> None:
        """Refuse a point off the table (the action space's bounds, 1 mm of slack): a pick at
        (100, 100) sent an arm 140 m across the scene for a minute of simulation.

        Raises:
            PrimitiveError: naming the point and the table's extent.
        """
        tx, ty = self.base_scenario.table_size
        names = ("pick", "place", "holder")
        for name, xy in zip(names, points, strict=True):
            if xy is not None and (abs(xy[0]) > tx / 2 + 1e-3 or abs(xy[1]) > ty / 2 + 1e-3):
                raise PrimitiveError(
                    f"action[{name!r}]: ({xy[0]:.3f}, {xy[1]:.3f}) lies off the table "
                    f"(x in [{-tx / 2:.3f}, {tx / 2:.3f}], y in [{-ty / 2:.3f}, {ty / 2:.3f}] m)"
                )

    def _run(self, kind: str, pick, place) -> dict:
        """One primitive on the task's arms, its yaw from the cable state a policy sees."""
        nodes = self.task.observe().nodes
        pick_xy = np.asarray(pick, dtype=float).reshape(2)
        j = nearest_node(nodes, pick_xy)
        act = PrimitiveAction(
            kind=kind,  # type: ignore[arg-type]
            robot=robot_for(kind),  # type: ignore[arg-type]
            pick_xy=(float(pick_xy[0]), float(pick_xy[1])),
            pick_yaw=pick_yaw_at(nodes, j),
            place_xy=tuple(float(v) for v in np.asarray(place, dtype=float).reshape(2)),
            pick_node=j,
            hold_after=kind == "stretch",
        )
        grasp = self.task.run_primitive(act, nodes).grasp
        return {"success": grasp.success, "message": grasp.message}

    def _observe(self) -> dict:
        cam = self.task.camera
        rgb = cam.render_rgb()
        depth = np.nan_to_num(cam.render_depth(), nan=0.0).astype(np.float32)
        return {"rgb": rgb, "depth": depth}

    def _info(self, **extra) -> dict:
        task = self.task
        world = task.world
        return {
            "nodes": task.true_nodes(),
            "fixtures": world.fixture_positions(),
            "spatial_state": task.true_state().copy(),
            "goal": task.goal.copy(),
            "goal_reached": task.goal_reached(),
            "monitor": task.reading().to_dict(),
            "grippers": [(r.position.copy(), r.holding) for r in task.robots],
            "sim_time": world.time,
            **extra,
        }
