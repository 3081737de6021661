"""The executor: runs a plan on two robots with the paper's stretch-then-cross/insert protocol.

It talks to the world only through :class:`cableroute.core.interfaces.Robot` and a
:class:`StateSource` (ground truth in simulation, or the RGB-D estimator), so a real rig plugs in
without touching planning or primitives. After every step it re-reads the cable state, records
it, and classifies what went wrong with the paper's failure modes:

- **A** over-stretching: the cable strain or a fixture's contact force exceeded its limit;
- **B** slack and failed to cross: the step ended without the target side and nothing was
  over-stretched (or it also flipped another fixture: the planned intermediate state was missed);
- **C** far-off prediction: the policy flagged its own prediction (and no fallback policy
  acted, ``ExecutionConfig.far_off_fallback``), or a pick found no cable;
- **D** wrongly estimated cable state: the estimated spatial state differs from the truth, or
  the estimate lost the cable and the robot stopped rather than act on it
  (``ExecutionConfig.min_confidence``).

Open loop (the paper's protocol, default) executes the initial plan and stops at the first
failed step; closed loop re-plans from the observed state after every step, within a retry budget.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import CableRouteError, PlanningError, SimulationError
from cableroute.core.interfaces import (
    Observation,
    Policy,
    PrimitiveAction,
    PrimitiveInput,
    Robot,
    StateSource,
)
from cableroute.core.planning import CableReach, Plan, Step, plan_route, primitive_for
from cableroute.core.spatial import spatial_state
from cableroute.core.types import FixturePoint, PrimitiveKind
from cableroute.execution.actions import execute_action, give_tether, release_all
from cableroute.execution.config import ExecutionConfig
from cableroute.execution.judge import (
    Verdict,
    classify_step,
    episode_success,
    judge_route,
    overstretched,
)
from cableroute.execution.records import EpisodeRecord, StepRecord, decisive_failure
from cableroute.primitives.base import (
    channel_posts,
    clear_pick_node,
    nearest_node,
    pick_span,
    repeats,
    setback_within,
    step_primitives,
    vary_action,
    with_pick_at,
)
from cableroute.primitives.reach import limit_to_reach


class Executor:
    """Runs plans with two robots and a policy.

    Args:
        robots: (robot 0, robot 1); robot 0 stretches and holds, robot 1 crosses/inserts.
        source: where cable states are read from after each step (what the policy sees).
        fixture_points: the K posts in spatial-state order.
        policy: the primitive policy.
        config: execution options.
        truth: ground-truth source for the success check and failure mode D (the simulator);
            None on a real rig, where ``source`` is trusted.
        settle: callable advancing the world by some seconds (simulation), or None (real time).
        monitor: callable returning the safety-monitor maxima since the last call of
            ``monitor_reset`` (simulation), or None.
        monitor_reset: resets the monitors (simulation), or None.
        cable_radius: m, for the spatial state's ill-defined flags and the judge.
        fixed_end_xy, cable_length: for goal validation (see ``reach``).
        reach: the cable and its clamp for the planner's length check round the post surfaces
            (:class:`~cableroute.core.planning.CableReach`; overrides the two above).
        judge: ``judge(wanted_signs) -> Verdict`` on the true cable geometry (the simulator's
            vertices: :meth:`cableroute.sim.task.RoutingTask.judge`); None: the strict judge
            (:func:`~cableroute.execution.judge.judge_route`) on ``truth``'s nodes, or on the
            observed nodes on a real rig.
        policy_weights: weights folder of the learned policies the options name as
            fallbacks (``config.far_off_fallback``, ``config.retry_fallback``); None: the
            shipped ones. Pass the episode policy's own folder.

    Attributes:
        on_step: called with each finished step's record (progress display), or None.
        on_step_start: called with each step and its number (from 1 over the episode) before
            it runs (the video overlay), or None.
    """

    def __init__(
        self,
        robots: Sequence[Robot],
        source: StateSource,
        fixture_points: Sequence[FixturePoint],
        policy: Policy,
        config: ExecutionConfig | None = None,
        *,
        truth: StateSource | None = None,
        settle: Callable[[float], None] | None = None,
        monitor: Callable[[], Any] | None = None,
        monitor_reset: Callable[[], None] | None = None,
        cable_radius: float = 0.0,
        fixed_end_xy: Sequence[float] | None = None,
        cable_length: float | None = None,
        judge: Callable[[Sequence[int]], Verdict] | None = None,
        reach: CableReach | None = None,
        policy_weights: str | Path | None = None,
    ):
        if len(robots) != 2:
            raise ValueError(f"the protocol needs two robots, got {len(robots)}")
        self.robots = tuple(robots)
        self.source = source
        self.truth = truth
        self.fixture_points = tuple(fixture_points)
        self.fixtures = np.array([p.position for p in self.fixture_points], dtype=float).reshape(
            -1, 2
        )
        self.goal = np.array([p.goal for p in self.fixture_points], dtype=np.int8)
        self.policy = policy
        self.config = config or ExecutionConfig()
        self._settle = settle
        self._monitor = monitor
        self._monitor_reset = monitor_reset
        self.cable_radius = cable_radius
        self.fixed_end_xy = fixed_end_xy
        self.cable_length = cable_length
        self._judge = judge
        self.reach = reach
        self.policy_weights = policy_weights
        self._failed: dict[tuple[int, int, str], list[PrimitiveAction]] = {}
        self._last_nodes: NDArray[np.float64] | None = None
        self.on_step: Callable[[StepRecord], None] | None = None
        self.on_step_start: Callable[[Step, int], None] | None = None

    # ---------------------------------------------------------------- helpers
    @property
    def clamp_length(self) -> float:
        """The clamped length at the cable's fixed end, m (0 without ``reach``)."""
        return self.reach.clamp_length if self.reach is not None else 0.0

    def _state(self, nodes: NDArray[np.float64]) -> NDArray[np.int8]:
        return spatial_state(nodes, self.fixtures, cable_radius=self.cable_radius).signs

    def _truth_obs(self, observed: Observation) -> Observation:
        return self.truth.observe() if self.truth is not None else observed

    def judge(self, wanted: Sequence[int], truth: Observation | None = None) -> Verdict:
        """The strict verdict on the cable as it lies now for ``wanted`` fixture signs."""
        if self._judge is not None:
            return self._judge(wanted)
        nodes = truth.nodes if truth is not None else self._truth_obs(self.source.observe()).nodes
        return judge_route(nodes, self.fixture_points, wanted, self.cable_radius)

    def plan(self, state: Sequence[int]) -> Plan:
        """Plan from ``state`` to the goal (raises PlanningError for impossible goals)."""
        return plan_route(
            state,
            self.goal,
            self.fixture_points,
            fixed_end_xy=self.fixed_end_xy,
            cable_length=self.cable_length,
            reach=self.reach,
        )

    def guard_reach(self, action: PrimitiveAction, inp: PrimitiveInput) -> PrimitiveAction:
        """The action with its place point pulled back within the cable's reach (module
        :mod:`cableroute.primitives.reach`); ``info["reach"]`` says what was done."""
        anchor = 1
        if action.kind != "stretch" and inp.holder_xy is not None:
            anchor = nearest_node(inp.nodes, inp.holder_xy)
        check = limit_to_reach(
            inp.nodes,
            inp.fixtures,
            action.pick_node,
            np.asarray(action.place_xy),
            anchor_node=anchor,
            target_xy=inp.target_xy if action.kind == "cross" else None,
            ignore=channel_posts(inp) if action.kind == "insert" else (),
            lift=float(self.config.lift_heights.get(action.kind, 0.0)),
            taut=self.config.reach_taut,
        )
        info = {
            **action.info,
            "reach": {
                "clamped": check.clamped,
                "available": round(check.available, 4),
                "required": round(check.required, 4),
                "requested_place": [float(v) for v in action.place_xy],
            },
        }
        return replace(action, place_xy=(float(check.place[0]), float(check.place[1])), info=info)

    def stand_off(self, action: PrimitiveAction, inp: PrimitiveInput) -> PrimitiveAction:
        """A stretch whose place lies closer than ``config.stretch_standoff`` to the step's
        fixture, moved straight away from it to that distance, no further from the clamp's
        exit than the cable behind the held node allows (:func:`give_tether`); the action
        unchanged when it is far enough, alone in its step, or cannot move. ``info["standoff"]``
        keeps the policy's place and how far it moved."""
        if len(step_primitives(inp.step)) < 2:
            return action
        want = float(self.config.stretch_standoff)
        target = np.asarray(inp.target_xy, dtype=float)[:2]
        place = np.asarray(action.place_xy, dtype=float)
        dist = float(np.linalg.norm(place - target))
        if dist >= want:
            return action
        # straight away from the fixture; from a place on the fixture, back towards the pick
        away = place - target if dist >= 1e-3 else np.asarray(action.pick_xy, float) - target
        size = float(np.linalg.norm(away))
        if size < 1e-3:
            return action
        anchor, radius = give_tether(inp.nodes, action.pick_xy, inp.clamp_length)
        moved = setback_within(place, away / size, want - dist, anchor, radius)
        if moved is None or moved <= 0.0:
            return action
        new = place + moved * away / size
        info = {
            **action.info,
            "standoff": {"requested_place": [float(v) for v in place], "moved": round(moved, 4)},
        }
        return replace(action, place_xy=(float(new[0]), float(new[1])), info=info)

    def pick_in_view(
        self, action: PrimitiveAction, inp: PrimitiveInput, obs: Observation
    ) -> PrimitiveAction:
        """The action with its pick moved to the nearest node the camera sees, when it would
        grasp a node the estimate only guessed beyond the image border (the observation's
        ``info["in_view"]``); unchanged when the node is seen or none in the primitive's span
        is. ``info["in_view"]`` keeps the node the policy chose."""
        seen = obs.info.get("in_view") if obs.info else None
        if seen is None or len(seen) != len(inp.nodes) or seen[action.pick_node]:
            return action
        lo, hi = pick_span(inp, action.kind)
        span = np.arange(lo, max(lo, hi) + 1)
        visible = span[np.asarray(seen, dtype=bool)[span]]
        if visible.size == 0:
            return action
        j = int(visible[np.argmin(np.abs(visible - action.pick_node))])
        j = clear_pick_node(inp, j, int(visible.min()), int(visible.max()))
        info = {**action.info, "in_view": {"requested_node": int(action.pick_node)}}
        return with_pick_at(action, inp, j, info=info)

    def fall_back(
        self, action: PrimitiveAction, inp: PrimitiveInput, kind: PrimitiveKind
    ) -> PrimitiveAction:
        """The fallback policy's action (``config.far_off_fallback``) in place of a far-off
        one; ``info["fallback"]`` keeps the policy's name and what the far-off action was."""
        new = self._policy_named(self.config.far_off_fallback).act(inp, kind)
        replaced = {
            "pick_xy": list(action.pick_xy),
            "place_xy": list(action.place_xy),
            "pick_node": action.pick_node,
            "reason": str(action.info.get("far_off_reason", "")).strip(),
        }
        info = {**new.info, "fallback": {"policy": self.config.far_off_fallback, **replaced}}
        return replace(new, info=info)

    def _policy_named(self, name: str) -> Policy:
        """The registered policy ``name``, learned ones from the episode's weights folder
        (``policy_weights``; the registry builds each once per process)."""
        from cableroute.primitives.registry import make_policy

        return make_policy(name, self.policy_weights)

    def retry_policy(self, step: Step) -> Policy | None:
        """``config.retry_fallback``'s policy when it acts on this run of ``step``: on its 1st,
        3rd, ... retry after the robot saw it fail; None when the episode's policy acts (or
        the fallback is that policy)."""
        name = self.config.retry_fallback
        if not name or not self.config.closed_loop:
            return None
        failed = max(
            len(self._failed.get((step.fixture_index, step.target_sign, k), ()))
            for k in step_primitives(step)
        )
        if failed % 2 == 0:
            return None
        other = self._policy_named(name)
        return None if type(other) is type(self.policy) else other

    def _release_all(self) -> None:
        release_all(self.robots, self._settle, self.config.settle_time)

    # ------------------------------------------------------------------ steps
    def run_step(self, step: Step, record: EpisodeRecord) -> StepRecord:
        """Execute one planned step and classify its outcome."""
        if self.on_step_start is not None:
            self.on_step_start(step, len(record.steps) + 1)
        t0 = time.perf_counter()
        rec = StepRecord(step=asdict(step))
        if self._monitor_reset is not None:
            self._monitor_reset()
        obs = self.source.observe()
        rec.state_before = [int(v) for v in self._state(self._truth_obs(obs).nodes)]
        holder_xy = None
        far_off = False
        lost = self._lost_why(obs, "before the step")
        other = self.retry_policy(step)
        for kind in [] if lost else step_primitives(step):
            inp = PrimitiveInput(
                nodes=obs.nodes,
                fixtures=self.fixtures,
                fixture_points=self.fixture_points,
                step=step,
                holder_xy=holder_xy,
                cable_radius=self.cable_radius,
                clamp_length=self.clamp_length,
            )
            if other is None:
                action = self.policy.act(inp, kind)
            else:
                action = other.act(inp, kind)
                action = replace(
                    action, info={**action.info, "retry_fallback": self.config.retry_fallback}
                )
            if action.far_off and self.config.far_off_fallback:
                action = self.fall_back(action, inp, kind)
            if self.config.reach_guard:
                action = self.guard_reach(action, inp)
            if kind == "stretch" and self.config.stretch_standoff > 0:
                action = self.stand_off(action, inp)
            failed = self._failed.setdefault((step.fixture_index, step.target_sign, kind), [])
            if failed and repeats(action, failed):
                action = vary_action(action, inp, len(failed))
            action = self.pick_in_view(action, inp, obs)
            rec.actions.append(action.to_dict())
            far_off = far_off or action.far_off
            done = execute_action(
                self.robots,
                action,
                obs.nodes,
                self.config.lift_heights,
                self.fixture_points,
                give=self.config.force_limit,
                clamp_length=self.clamp_length,
                shift_target=step.fixture if self.config.place_shift_mode == "axis" else None,
            )
            grasp = done.grasp
            rec.grasps.append(
                {
                    **asdict(grasp),
                    "lifted_height": done.lifted_height,
                    "gave": done.gave,
                    "shifted": done.shifted,
                }
            )
            if not grasp.success:
                far_off = True
                rec.detail = grasp.message
                break
            if action.hold_after:
                holder_xy = action.place_xy
            if kind == "stretch":
                obs = self.source.observe()  # the cable moved: the next primitive sees it
                lost = self._lost_why(obs, "after the stretch")
                if lost:
                    break
        self._release_all()
        after_obs = self.source.observe()
        truth = self._truth_obs(after_obs)
        true_after = self._state(truth.nodes)
        observed_after = self._state(after_obs.nodes)
        rec.state_after = [int(v) for v in true_after]
        rec.observed_after = [int(v) for v in observed_after]
        rec.confidence_after = float(after_obs.confidence)
        wanted = list(rec.state_before)
        wanted[step.fixture_index] = int(step.target_sign)
        verdict = self.judge(wanted, truth)
        rec.verdict = verdict.to_dict()
        rec.reached = verdict.ok(step.fixture_index)
        rec.disturbed = [
            self.fixture_points[i].name
            for i in range(len(true_after))
            if i != step.fixture_index and int(true_after[i]) != rec.state_before[i]
        ]
        reading = self._monitor_values()
        if reading is not None:
            rec.monitor = reading
        rec.failure_mode, why = classify_step(
            rec, far_off, self.config.limits, verdict.fixtures[step.fixture_index].reason, lost
        )
        rec.lost = bool(lost)
        self._last_nodes = after_obs.nodes
        if self._seen_failing(rec, step, after_obs.nodes):
            for a in rec.actions:  # a re-planned step varies what failed (vary_action)
                key = (step.fixture_index, step.target_sign, a["kind"])
                self._failed.setdefault(key, []).append(PrimitiveAction.from_dict(a))
        rec.detail = rec.detail or why
        rec.wall_time = time.perf_counter() - t0
        return rec

    # ------------------------------------------------------- the robot's own view
    def _lost_why(self, obs: Observation, when: str) -> str:
        """Why the robot will not act on ``obs`` (its confidence is below
        ``config.min_confidence``), or ``""``."""
        if obs.confidence >= self.config.min_confidence:
            return ""
        message = str(obs.info.get("message", "")) if obs.info else ""
        return (
            f"the estimate lost the cable {when} (confidence {obs.confidence:.2f}"
            + (f": {message}" if message else "")
            + "); the robot does not act on it"
        )

    def own_verdict(self, nodes: NDArray[np.float64], wanted: Sequence[int]) -> Verdict:
        """The judge's geometry applied to the *estimated* ``nodes`` (what the robot can
        check itself), ``config.confirm_margin`` stricter past each post."""
        return judge_route(
            nodes,
            self.fixture_points,
            wanted,
            self.cable_radius,
            past_margin=self.config.confirm_margin,
        )

    def _seen_failing(self, rec: StepRecord, step: Step, nodes: NDArray[np.float64]) -> bool:
        """Whether the robot, from what it senses, sees the step fail: a grasp that failed, a
        fixture point not on its target side in the estimate, or (``confirm_route``) one the
        estimate does not realise (:meth:`own_verdict`). Never the simulator's truth."""
        i = step.fixture_index
        if any(not g.get("success", True) for g in rec.grasps):
            return True
        if not rec.observed_after or rec.observed_after[i] != int(step.target_sign):
            return True
        if not self.config.confirm_route:
            return False
        wanted = list(rec.observed_after)
        return not self.own_verdict(nodes, wanted).fixtures[i].ok

    def confirm_step(
        self, state: NDArray[np.int8], nodes: NDArray[np.float64], order: Sequence[int]
    ) -> tuple[Step, str] | None:
        """With ``config.confirm_route``: a step that routes again the first fixture point in
        ``order`` that the estimated ``nodes`` do not realise for the goal
        (:meth:`own_verdict`), and why; None when the estimate realises every point (or the
        option is off)."""
        if not self.config.confirm_route:
            return None
        own = self.own_verdict(nodes, [int(v) for v in self.goal])
        for i in order:
            found = own.fixtures[i]
            if found.ok:
                continue
            point = self.fixture_points[i]
            signs = tuple(int(v) for v in state)
            step = Step(
                index=0,
                fixture=point.name,
                fixture_index=int(i),
                primitive=primitive_for(point),
                target_sign=int(self.goal[i]),
                state_before=signs,
                state_after=signs,
            )
            return step, found.reason
        return None

    # ---------------------------------------------------------------- episode
    def run(self, record: EpisodeRecord) -> EpisodeRecord:
        """Run a whole episode, filling ``record``; never raises for physics/planning trouble.

        Errors a trial can run into (unstable simulation, impossible goal, a primitive that
        cannot act) end the episode with ``record.error`` set and ``success=False``; after a
        ``SimulationError`` no failure mode is given (the physics, not the routing, failed),
        unless the held cable had already been over-stretched in that step (sustained, as
        the judge rules): then it is mode A, its detail naming the load and the error.
        """
        t0 = time.perf_counter()
        try:
            self._run(record)
        except (SimulationError, PlanningError, CableRouteError) as exc:
            record.error = f"{type(exc).__name__}: {exc}"
            record.success = False
        try:
            obs = self.source.observe()
            truth = self._truth_obs(obs)
            record.final_state = [int(v) for v in self._state(truth.nodes)]
            record.final_observed = [int(v) for v in self._state(obs.nodes)]
            record.final_nodes = np.round(truth.nodes, 5).tolist()
            verdict = self.judge([int(v) for v in self.goal], truth)
            record.verdict = verdict.to_dict()
        except CableRouteError as exc:
            record.error = record.error or f"{type(exc).__name__}: {exc}"
            verdict = None
        if not record.error and verdict is not None:
            record.success = episode_success(verdict, record.steps)
        broken = record.error.startswith(SimulationError.__name__)
        if not record.success and record.failure_mode is None:
            # a broken simulation says nothing about the routing (an error, no failure mode),
            # unless the robots had already over-stretched the cable before it broke
            failed = None if broken else decisive_failure(record.steps)
            overstretched_first = self._overstretched_before_break() if broken else ""
            if overstretched_first:
                record.failure_mode = "A"
                record.failure_detail = f"{overstretched_first}; then {record.error}"
            elif failed is not None:
                record.failure_mode = failed.failure_mode
                record.failure_detail = failed.detail
            elif record.error:
                record.failure_detail = record.error
            elif record.steps:
                record.failure_mode = "B"
                record.failure_detail = (
                    f"after the cable settled: {verdict.reason}"
                    if verdict is not None and verdict.reason
                    else "the final state differs from the goal after the cable settled"
                )
        record.wall_time = time.perf_counter() - t0
        return record

    def _monitor_values(self) -> dict[str, Any] | None:
        """The safety monitor's maxima since its last reset as a dict (None: no monitor)."""
        reading = self._monitor() if self._monitor is not None else None
        if reading is None:
            return None
        return reading.to_dict() if hasattr(reading, "to_dict") else dict(reading)

    def _overstretched_before_break(self) -> str:
        """Why the step during which the simulation broke had already over-stretched the
        cable (its sustained held load, :func:`~cableroute.execution.judge.overstretched`),
        or ``""``."""
        try:
            values = self._monitor_values()
        except CableRouteError:
            return ""
        return overstretched(values, self.config.limits) if values is not None else ""

    def _append(self, record: EpisodeRecord, rec: StepRecord) -> None:
        rec.number = len(record.steps) + 1
        record.steps.append(rec)
        if self.on_step is not None:
            self.on_step(rec)

    def _run(self, record: EpisodeRecord) -> None:
        self._failed = {}
        obs = self.source.observe()
        state = self._state(obs.nodes)
        record.initial_state = [int(v) for v in self._state(self._truth_obs(obs).nodes)]
        plan = self.plan(state)
        record.plan = plan.describe().splitlines()
        if not self.config.closed_loop:
            for step in plan.steps:
                rec = self.run_step(step, record)
                self._append(record, rec)
                if rec.failure_mode is not None:
                    return
            return
        budget = len(plan.steps) + self.config.retry_budget
        nodes = obs.nodes
        while len(record.steps) < budget:
            reason = ""
            if plan.steps:
                step = plan.steps[0]
            else:  # the estimate says routed: check its geometry before stopping
                found = self.confirm_step(state, nodes, plan.order)
                if found is None:
                    return
                step, reason = found
            rec = self.run_step(step, record)
            if reason:
                rec.step["confirming"] = reason
            nodes = self._last_nodes
            self._append(record, rec)
            if rec.failure_mode == "A":
                return  # over-stretching interrupts the trial: the cable or a fixture could break
            if rec.lost and not rec.actions:
                return  # lost before the step, with the arms clear: nothing to act on
            state = np.array(rec.observed_after, dtype=np.int8)
            plan = self.plan(state)
            record.replans += 1
