"""Automatic annotator: demonstrations for the learned primitives, found by trial in simulation.

The paper's humans click pick and place points on a synthesized image for 100 demonstrations per
primitive (Sec. V-B2). Here the annotator tries candidate actions in the simulator from one saved
start state and keeps the best one.

One annotator seed gives two demonstrations, as in the paper's stretch-then-cross/insert protocol:

1. trial scenario ``perturb(generate_scenario(seed, ...), seed)`` (even seeds: single posts only,
   so the first step is a *cross*; odd seeds: mostly channels, so it is an *insert*); with
   probability ``advance_prob`` the visiting policy (the rule, or for DAgger-style data a
   learned policy: ``visit_policy``) first executes 1 to ``max_advance`` planned steps
   (re-planning after each), so that starts with cable already routed round one or more
   fixtures are represented too;
2. **joint search**: ``n_stretch`` stretch candidates are tried from the state before the next
   planned step; after each one (robot 0 holding) ``n_route`` cross/insert candidates are tried
   from the state it left. A stretch is worth the best cross/insert it enables (a stretch exists
   to make the next primitive work; its own score below only breaks ties, and an invalid stretch
   ranks below every valid one);
3. the labels are the best pair: the *stretch* demonstration from the start state, the
   *cross* / *insert* one from the state after that stretch (``after_valid_stretch`` records
   whether the stretch met its own conditions).

Candidates: the rule policy's action (``c = 5``, ``d = 5 cm``) first. For a step into a channel
every other candidate lays the cable along the channel's axis (:func:`channel_axis`): the stretch
holds it on the axis before the channel, as far back as the cable allows with the span to the
clamp taut, and the insert puts it down on the axis at or just beyond the channel centre (a
channel at an angle to the cable is otherwise entered across its posts, which presses the cable
onto their tops). The rest are random variations of the rule (``c`` in 1..8 for a stretch, 2..10
otherwise, ``d`` in 2-9 cm, ``taut`` in 0.8-1.0, the place direction turned by N(0, 25 deg)
about the fixture, place noise N(0, 1 cm)).

Scores (higher is better; a demonstration is ``valid`` when its best candidate has score >= 0):

* every candidate: the grasp must succeed and the load *sustained* while a robot holds stays
  within the :class:`~cableroute.execution.config.Limits` (strain <= 10 %, fixture force <= 10 N;
  the executor's mode-A test, :func:`cableroute.execution.judge.overload`), else the score is
  ``-1 - excess``;
* stretch: no other fixture point may change sign while robot 0 holds (the target may already
  reach its target sign), then
  ``score = 0.001 + max(0.1 - w - 0.05 * min(slack, 1), 0)`` with ``w`` the distance from the target fixture to the
  cable (m: the cable should pass close to it) and ``slack = arc / taut - 1``: the cable length
  from the fixed end to the held vertex over the length of the taut path from the fixed end
  through the fixture points that touch that part of the cable (within 2.5 cm, in arc order)
  to the holder;
* cross / insert: after both grippers let go and the cable settled 0.5 s, the target sign must
  be reached (the executor's success test); then ``score = margin - 0.02 * changed``, the signed
  distance of the fixture from the cable on the correct side (m) less 2 cm per other fixture
  point whose sign changed.

A stretch demonstration's ``candidate_scores`` are the joint values of step 2, its ``score`` the
stretch's own score.

Every candidate runs on a :class:`~cableroute.sim.task.RoutingTask` with the executor's own
primitive execution (:func:`~cableroute.execution.actions.execute_action`: carrying heights,
lifted-cable pick, release and settling) and arms limited as in the evaluation, so a label is
what the evaluated system would do. Runtime: docs/primitives.md.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import CableRouteError
from cableroute.core.geometry import polyline_lengths
from cableroute.core.interfaces import PrimitiveAction, PrimitiveInput
from cableroute.core.planning import Step, plan_route
from cableroute.core.spatial import project_onto_cable, spatial_state
from cableroute.execution.config import ExecutionConfig, Limits
from cableroute.execution.judge import overload
from cableroute.primitives.base import (
    channel_axis,
    nearest_node,
    pick_yaw_at,
    robot_for,
    setback_within,
)
from cableroute.primitives.rule import RulePolicy
from cableroute.sim.task import RoutingTask, TaskSnapshot
from cableroute.training.primitives.dataset import (
    demo_filename,
    done_seeds,
    save_demo,
    summary_filename,
    write_json_atomic,
    write_meta,
)

ANNOTATOR_VERSION = 7
"""7: candidates run on the simulated task with the executor's primitive execution (release
and settling as the executor, lifted-cable pick) and force-limited arms. 6: DAgger (``visit_policy``: a learned policy executes the steps before the annotated one
and its action is tried second), ``route_fraction`` of the generated scenarios. 5: carrying height 7 cm, the rule lays inserts along the channel axis, advances of up to
3 steps, 2-6 fixtures per scenario. 4: joint stretch/route search, channel-axis candidates."""


DISTRIBUTIONS = ("random", "hard", "mixed")


@dataclass(frozen=True)
class AnnotatorConfig:
    """Options of the annotator (recorded in the dataset's ``meta.json``).

    Attributes:
        n_stretch: stretch candidates per seed (the rule action included).
        n_route: cross/insert candidates tried after each stretch candidate.
        n_fixtures: range of the number of fixtures of the generated scenarios.
        route_fraction: the generated goal routes' length as a fraction of the cable length
            (:func:`~cableroute.scenario.generate.generate_scenario`; up to 0.9 puts the last fixture
            near the loose end, as in the paper's scenarios, which the default 0.75 never does).
        preset: cable preset.
        advance_prob: probability that the rule policy first executes some planned steps.
        max_advance: most steps it executes then (uniform in 1..max_advance, fewer than the
            plan has).
        visit_policy: the policy that executes those steps: ``"rule"``, or ``"heatmap"`` /
            ``"regression"`` for DAgger-style data (the learned policy visits the states, the
            search labels them, and its own action is tried as the second candidate).
        visit_weights: folder of the learned policy's weights ("" : :func:`weights_folder`).
        n_nodes: cable nodes a policy sees.
        settle_time: settling after both grippers let go, s.
        limits: over-stretching thresholds.
        force_limit: force-limited arms (their wrist-tension stop), as in the evaluation.
        distribution: where the scenarios come from: ``random`` (the random benchmark's
            generator, single posts on even seeds, mostly channels on odd ones), ``hard`` (the
            hard generator's families) or ``mixed`` (both, alternating by seed).
    """

    n_stretch: int = 4
    n_route: int = 3
    n_fixtures: tuple[int, int] = (2, 6)
    route_fraction: tuple[float, float] = (0.45, 0.75)
    preset: str = "rope-red"
    advance_prob: float = 0.5
    max_advance: int = 3
    visit_policy: str = "rule"
    visit_weights: str = ""
    n_nodes: int = 50
    settle_time: float = 0.5
    limits: Limits = field(default_factory=Limits)
    force_limit: bool = True
    distribution: str = "random"

    def __post_init__(self) -> None:
        if self.distribution not in DISTRIBUTIONS:
            raise CableRouteError(
                f"unknown scenario distribution {self.distribution!r}; "
                f"choose one of {', '.join(DISTRIBUTIONS)}"
            )

    def execution(self) -> ExecutionConfig:
        """The execution config candidates run with."""
        return ExecutionConfig(
            limits=self.limits, settle_time=self.settle_time, force_limit=self.force_limit
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        d = asdict(self)
        d["n_fixtures"] = list(self.n_fixtures)
        d["route_fraction"] = list(self.route_fraction)
        d["version"] = ANNOTATOR_VERSION
        if self.visit_policy != "rule":
            # from the JSON alone: loading torch here, before the worker processes fork, can
            # deadlock them
            from cableroute.primitives.learned.policy import load_description

            desc = load_description(self.visit_policy, self.visit_weights or None)
            d["visit_weights_sha256"] = desc.get("sha256")
        return d


def _visitor(cfg: AnnotatorConfig):
    """The learned policy of ``cfg.visit_policy`` (loaded once per process), or None."""
    if cfg.visit_policy == "rule":
        return None
    return _load_visitor(cfg.visit_policy, cfg.visit_weights)


def _load_visitor(name: str, folder: str):
    from cableroute.primitives.registry import make_policy

    return make_policy(name, folder or None)


# --------------------------------------------------------------- simulation
def _signs(world, n_nodes: int) -> tuple[NDArray[np.int8], Any]:
    st = spatial_state(
        world.cable_nodes(n_nodes),
        world.fixture_positions(),
        cable_radius=world.scenario.cable.radius,
    )
    return st.signs, st


def _slack(
    nodes: NDArray[np.float64], fixtures: NDArray[np.float64], held_xy: NDArray[np.float64]
) -> float:
    """Cable length from the fixed end to the held node over the taut path's length, minus 1."""
    h = nearest_node(nodes, held_xy)
    if h < 2:  # held next to the fixed end: no span to be slack (and none to project onto)
        return 0.0
    part = nodes[: h + 1, :2]
    arc = float(polyline_lengths(part)[-1])
    proj = project_onto_cable(part, fixtures)
    touch = sorted(
        (float(a), tuple(fixtures[i]))
        for i, (a, dist) in enumerate(zip(proj.arc_length, proj.distance, strict=True))
        if dist < 0.025
    )
    path = np.array([part[0]] + [p for _, p in touch] + [part[-1]])
    taut = float(polyline_lengths(path)[-1])
    return arc / max(taut, 1e-6) - 1.0


@dataclass
class Outcome:
    """Result of trying one action from a start state."""

    score: float
    valid: bool
    reached: bool
    strain: float
    force: float
    grasped: bool
    detail: str = ""


def execute_candidate(
    task: RoutingTask,
    kind: str,
    step: Step,
    pick_xy: NDArray[np.float64],
    pick_yaw: float,
    place_xy: NDArray[np.float64],
    config: AnnotatorConfig,
    signs_before: NDArray[np.int8],
) -> Outcome:
    """Execute one action in ``task`` (already at its start state) and score it (module doc)."""
    lim = config.limits
    world, robots = task.world, task.robots
    task.reset_monitor()
    nodes = task.true_nodes(config.n_nodes)
    action = PrimitiveAction(
        kind=kind,  # type: ignore[arg-type]
        robot=robot_for(kind),  # type: ignore[arg-type]
        pick_xy=(float(pick_xy[0]), float(pick_xy[1])),
        pick_yaw=float(pick_yaw),
        place_xy=(float(place_xy[0]), float(place_xy[1])),
        pick_node=nearest_node(nodes, pick_xy),
        hold_after=kind == "stretch",
    )
    robot = robots[action.robot]
    try:
        grasp = task.run_primitive(action, nodes).grasp
        if not grasp.success:
            return Outcome(-2.0, False, False, 0.0, 0.0, False, grasp.message)
        if kind != "stretch":
            task.release_all()
    except CableRouteError as exc:
        return Outcome(-3.0, False, False, 0.0, 0.0, False, f"{type(exc).__name__}: {exc}")
    reading = world.reading()
    # the executor's mode-A test: strain and post force sustained while a robot holds the cable
    strain, force = overload(reading.to_dict())
    excess = max(strain - lim.max_edge_strain, 0.0) + max(force - lim.max_fixture_force, 0.0) / 10.0
    signs, st = _signs(world, config.n_nodes)
    k = step.fixture_index
    changed = np.delete(signs != signs_before, k)
    if kind == "stretch":
        # The stretch must not flip any other fixture point; flipping the target early is allowed.
        reached = bool(not np.any(changed) and signs[k] in (signs_before[k], step.target_sign))
        nodes = world.cable_nodes(config.n_nodes)
        w = abs(float(st.signed_distance[k]))
        slack = _slack(nodes, world.fixture_positions(), robot.position[:2])
        quality = max(0.1 - w - 0.05 * min(max(slack, 0.0), 1.0), 0.0) + 1e-3
    else:
        # As the executor: the step succeeds when the strict judge finds the target realised;
        # flipping other (not yet routed) points costs 2 cm of margin each.
        wanted = [int(v) for v in signs_before]
        wanted[k] = int(step.target_sign)
        reached = task.judge(wanted).ok(k)
        quality = float(st.signed_distance[k]) * float(step.target_sign) - 0.02 * float(
            np.sum(changed)
        )
    if excess > 0:
        return Outcome(-1.0 - excess, False, reached, strain, force, True, "over-stretched")
    if not reached:
        return Outcome(
            -0.5 if kind == "stretch" else -1.0 + 0.5 * math.tanh(quality),
            False,
            False,
            strain,
            force,
            True,
            "target not met",
        )
    return Outcome(max(quality, 0.0), True, True, strain, force, True)


Candidate = tuple[NDArray[np.float64], float, NDArray[np.float64]]
"""One tried action: pick (2,), pick yaw, place (2,)."""


def _axis_candidate(inp: PrimitiveInput, kind: str, rng: np.random.Generator) -> Candidate | None:
    """An action that lays the cable along the channel's axis (insert steps only).

    Stretch: pick ``c`` nodes before the node nearest the channel and hold it on the axis before
    the channel, as far back as the arc length to the channel (clamped toward node 1 like the
    rule so the held span stays taut, not stretched). Insert: pick ``c`` nodes beyond it and put
    it down on the axis at or just beyond the channel centre.
    """
    found = channel_axis(inp)
    if found is None:
        return None
    centre, axis = found
    nodes = inp.nodes
    last = nodes.shape[0] - 1
    j = nearest_node(nodes, centre)
    s = polyline_lengths(nodes[:, :2])
    normal = np.array([-axis[1], axis[0]])
    if kind == "stretch":
        pick = int(np.clip(j - int(rng.integers(3, 9)), 1, last))
        a = max(float(s[j] - s[pick]), inp.node_spacing) * float(rng.uniform(0.8, 1.1))
        start = centre + rng.normal(0.0, 0.004) * normal
        reach = float(rng.uniform(0.85, 1.0)) * float(s[pick] - s[1])
        back = setback_within(start, -axis, a, nodes[1, :2], reach)
        place = start - (0.0 if back is None else back) * axis
    else:
        pick = min(j + int(rng.integers(2, 9)), last)
        if inp.holder_xy is not None:
            pick = max(pick, min(nearest_node(nodes, inp.holder_xy) + 1, last))
        place = centre + float(rng.uniform(-0.01, 0.05)) * axis + rng.normal(0.0, 0.003) * normal
    return nodes[pick, :2].copy(), pick_yaw_at(nodes, pick), np.asarray(place, dtype=float)


def _candidates(
    inp: PrimitiveInput, kind: str, n: int, rng: np.random.Generator, learned=None
) -> list[Candidate]:
    """Rule action first, then ``n - 1`` others (module doc): for a step into a channel every
    other one lays the cable along the channel axis, the rest are random variations of the rule.
    With a ``learned`` policy (DAgger), its action is the second candidate.
    """
    out = []
    nodes = inp.nodes
    into_channel = inp.target_point.kind == "channel"
    start = 0
    if learned is not None and n >= 2:
        out.append(_rule_candidate(inp, kind))
        a = learned.act(inp, kind)
        out.append((np.array(a.pick_xy, float), float(a.pick_yaw), np.array(a.place_xy, float)))
        start = 2
    for i in range(start, n):
        if i % 2 == 1 and into_channel:
            axis_cand = _axis_candidate(inp, kind, rng)
            if axis_cand is not None:
                out.append(axis_cand)
                continue
        if i == 0:
            pol = RulePolicy()
        else:
            # stretch: c from 1 (a pick near the fixture lifts the cable far from the clamp, so
            # the lift strains it less), route: from 2
            lo, hi = (1, 9) if kind == "stretch" else (2, 11)
            pol = RulePolicy(
                c=int(rng.integers(lo, hi)),
                d=float(rng.uniform(0.02, 0.09)),
                taut=float(rng.uniform(0.8, 1.0)),
            )
        a = pol.act(inp, kind)  # type: ignore[arg-type]
        place = np.array(a.place_xy)
        if i > 0:
            p = inp.target_xy
            ang = rng.normal(0.0, math.radians(25.0))
            c, s = math.cos(ang), math.sin(ang)
            place = p + np.array([[c, -s], [s, c]]) @ (place - p) + rng.normal(0.0, 0.01, size=2)
        j = a.pick_node
        out.append((nodes[j, :2].copy(), pick_yaw_at(nodes, j), place))
    return out


def _rule_candidate(inp: PrimitiveInput, kind: str) -> Candidate:
    a = RulePolicy().act(inp, kind)  # type: ignore[arg-type]
    return (
        inp.nodes[a.pick_node, :2].copy(),
        pick_yaw_at(inp.nodes, a.pick_node),
        np.array(a.place_xy),
    )


def _scenario_for_seed(seed: int, config: AnnotatorConfig):
    from cableroute.scenario.generate import generate_scenario, perturb
    from cableroute.scenario.seeds import is_evaluation_seed

    if is_evaluation_seed(seed):
        raise CableRouteError(
            f"seed {seed} is held out for evaluation (cableroute.scenario.seeds); annotate others"
        )
    if config.distribution == "hard" or (config.distribution == "mixed" and seed % 2 == 1):
        from cableroute.scenario.hard import HARD_FAMILIES, generate_hard_scenario

        # a mixed set's odd seeds are hard ones, every family in turn
        family = None if config.distribution == "hard" else HARD_FAMILIES[(seed // 2) % 4]
        return perturb(generate_hard_scenario(seed, family), seed)
    channel_prob = 0.0 if seed % 2 == 0 else 0.85
    base = generate_scenario(
        seed,
        config.n_fixtures,
        channel_prob=channel_prob,
        preset=config.preset,
        route_fraction=tuple(config.route_fraction),
    )
    return perturb(base, seed)


def _plan(task: RoutingTask, signs) -> list[Step]:
    sc = task.scenario
    plan = plan_route(
        signs,
        sc.goal_signs(),
        task.fixture_points,
        reach=sc.cable_reach(),
    )
    return list(plan.steps)


def annotate_seed(seed: int, config: AnnotatorConfig | None = None) -> list[dict[str, Any]]:
    """Find the stretch and the cross/insert demonstrations of one seed (module doc).

    Returns:
        Zero to two dictionaries of arrays in the on-disk layout of
        :mod:`cableroute.training.primitives.dataset`.
    """
    from cableroute.scenario.io import scenario_to_dict

    cfg = config or AnnotatorConfig()
    rng = np.random.default_rng([seed, 7])
    sc = _scenario_for_seed(seed, cfg)
    task = RoutingTask(sc, seed=seed, jitter=False, config=cfg.execution())
    world = task.world
    fixtures = world.fixture_positions()
    signs, _ = _signs(world, cfg.n_nodes)
    steps = _plan(task, signs)
    if not steps:
        return []
    if len(steps) >= 2 and rng.random() < cfg.advance_prob:
        fresh, fresh_signs, fresh_steps = task.save(), signs, steps
        n_adv = int(rng.integers(1, min(len(steps) - 1, cfg.max_advance) + 1))
        for _ in range(n_adv):
            _advance_step(task, steps[0], cfg)
            signs, _ = _signs(world, cfg.n_nodes)
            try:
                steps = _plan(task, signs)
            except CableRouteError:
                steps = []
            if not steps:
                break
        if not steps:  # routed already (or unplannable): annotate the first step instead
            task.restore(fresh)
            signs, steps = fresh_signs, fresh_steps
    step = steps[0]
    scenario_json = json.dumps(scenario_to_dict(sc))
    fixture_kind = np.array([p.kind for p in task.fixture_points])
    names = [p.fixture for p in task.fixture_points]
    fixture_group = np.array([names.index(n) for n in names], dtype=np.int64)
    base = {
        "seed": int(seed),
        "fixtures": fixtures,
        "fixture_kind": fixture_kind,
        "fixture_group": fixture_group,
        "target_index": int(step.fixture_index),
        "target_sign": int(step.target_sign),
        "scenario": scenario_json,
        "step_json": json.dumps(asdict(step)),
    }
    return _joint_search(task, step, cfg, rng, base)


def _advance_step(task: RoutingTask, step: Step, cfg: AnnotatorConfig) -> None:
    """Execute one planned step with the visiting policy, as the executor runs a step (to reach
    a later start state)."""
    from cableroute.execution.records import EpisodeRecord

    policy = _visitor(cfg) or RulePolicy()
    record = EpisodeRecord("annotator", policy.name, "ground_truth", False, [], [])
    task.executor(policy).run_step(step, record)


def _inp(task: RoutingTask, step: Step, cfg: AnnotatorConfig, holder) -> PrimitiveInput:
    return PrimitiveInput(
        task.true_nodes(cfg.n_nodes),
        task.world.fixture_positions(),
        task.fixture_points,
        step,
        holder_xy=holder,
        cable_radius=task.scenario.cable.radius,
        clamp_length=task.scenario.cable.edge_length,
    )


def _try_all(task: RoutingTask, saved: TaskSnapshot, kind, step, cands, cfg) -> list[Outcome]:
    """Run every candidate from the same saved start."""
    task.restore(saved)
    signs_before, _ = _signs(task.world, cfg.n_nodes)
    out = []
    for pick, yaw, place in cands:
        task.restore(saved)
        out.append(execute_candidate(task, kind, step, pick, yaw, place, cfg, signs_before))
    return out


def _demo_arrays(base, kind, nodes, holder, cands, scores, best, outcome, saved, after_valid):
    pick, yaw, place = cands[best]
    snap = saved.grasps[0]
    return {
        **base,
        "kind": kind,
        "nodes": nodes,
        "holder_xy": np.array(holder if holder is not None else (np.nan, np.nan), dtype=float),
        "pick": pick,
        "place": place,
        "pick_yaw": float(yaw),
        "pick_node": nearest_node(nodes, pick),
        "score": float(scores[best]),
        "valid": bool(outcome.valid),
        "reached": bool(outcome.reached),
        "candidates": np.array([[*c[0], *c[2], c[1]] for c in cands]),
        "candidate_scores": np.asarray(scores, dtype=float),
        "strain": outcome.strain,
        "force": outcome.force,
        "start_state": saved.physics,
        "held_vertices": np.array(snap["held"], dtype=np.int64),
        "held_eq": np.asarray(snap["eq"], dtype=float).reshape(-1, 3),
        "held_yaw": float(snap["yaw"]),
        "after_valid_stretch": bool(after_valid),
    }


def _joint_search(task: RoutingTask, step: Step, cfg: AnnotatorConfig, rng, base) -> list[dict]:
    """Stretch and cross/insert chosen together (module doc): every stretch candidate is followed
    by ``n_route`` cross/insert candidates from the state it leaves; a stretch is as good as the
    best cross/insert it enables (its own score breaks ties), and that pair is the label."""
    start = task.save()
    nodes = task.true_nodes(cfg.n_nodes)
    learned = _visitor(cfg)
    stretch_cands = _candidates(_inp(task, step, cfg, None), "stretch", cfg.n_stretch, rng, learned)
    signs_before, _ = _signs(task.world, cfg.n_nodes)
    stretch_out: list[Outcome] = []
    joint = np.full(len(stretch_cands), -10.0)
    routes: dict[int, tuple] = {}
    holder_robot = task.robots[0]
    for i, cand in enumerate(stretch_cands):
        task.restore(start)
        res = execute_candidate(task, "stretch", step, *cand, cfg, signs_before)
        stretch_out.append(res)
        if not res.grasped or not holder_robot.holding:
            joint[i] = res.score - 5.0
            continue
        mid = task.save()
        holder = tuple(float(v) for v in holder_robot.position[:2])
        mid_nodes = task.true_nodes(cfg.n_nodes)
        route_cands = _candidates(
            _inp(task, step, cfg, holder), step.primitive, cfg.n_route, rng, learned
        )
        route_out = _try_all(task, mid, step.primitive, step, route_cands, cfg)
        rs = np.array([r.score for r in route_out])
        best_r = int(np.argmax(rs))
        # invalid stretches rank below valid ones whatever their route did
        joint[i] = float(rs[best_r]) + 1e-3 * res.score - (0.0 if res.valid else 4.0)
        routes[i] = (mid, holder, mid_nodes, route_cands, rs, best_r, route_out[best_r])
    best = int(np.argmax(joint))
    demos = [
        _demo_arrays(
            base, "stretch", nodes, None, stretch_cands, joint, best, stretch_out[best], start, True
        )
    ]
    demos[0]["score"] = float(stretch_out[best].score)
    if best in routes:
        mid, holder, mid_nodes, route_cands, rs, best_r, outcome = routes[best]
        demos.append(
            _demo_arrays(
                base,
                step.primitive,
                mid_nodes,
                holder,
                route_cands,
                rs,
                best_r,
                outcome,
                mid,
                stretch_out[best].valid,
            )
        )
    return demos


def replay_demo(
    demo_data: dict[str, Any],
    pick_xy,
    pick_yaw: float,
    place_xy,
    config: AnnotatorConfig | None = None,
) -> Outcome:
    """Run an action from a saved demonstration's start state in a fresh world and score it.

    Args:
        demo_data: the arrays of a demonstration (``Demo.data`` or the annotator's dict).
        pick_xy, place_xy: (2,) table frame, m.
        pick_yaw: rad.
    """
    from cableroute.scenario.io import scenario_from_dict

    cfg = config or AnnotatorConfig()
    sc = scenario_from_dict(json.loads(str(demo_data["scenario"])))
    task = RoutingTask(sc, seed=None, config=cfg.execution())
    held = [int(v) for v in np.asarray(demo_data["held_vertices"]).reshape(-1)]
    grasp = {
        "held": held,
        "eq": np.asarray(demo_data["held_eq"]).reshape(-1, 3),
        "yaw": float(demo_data["held_yaw"]),
    }
    empty = task.robots[1].grasp_snapshot()
    task.restore(TaskSnapshot(np.asarray(demo_data["start_state"], dtype=float), (grasp, empty)))
    step_d = json.loads(str(demo_data["step_json"]))
    step = Step(
        **{
            **step_d,
            "state_before": tuple(step_d["state_before"]),
            "state_after": tuple(step_d["state_after"]),
        }
    )
    signs_before, _ = _signs(task.world, cfg.n_nodes)
    return execute_candidate(
        task,
        str(demo_data["kind"]),
        step,
        np.asarray(pick_xy, float),
        float(pick_yaw),
        np.asarray(place_xy, float),
        cfg,
        signs_before,
    )


def annotate_and_save(seed: int, out_dir: str, config: AnnotatorConfig) -> dict[str, Any]:
    """Annotate one seed and write its demonstrations and summary (the summary last)."""
    t0 = time.perf_counter()
    summary: dict[str, Any] = {"seed": int(seed), "files": [], "error": ""}
    try:
        for d in annotate_seed(seed, config):
            save_demo(out_dir, d)
            summary["files"].append(demo_filename(seed, d["kind"]))
            summary.setdefault("scores", {})[d["kind"]] = float(d["score"])
            summary.setdefault("valid", {})[d["kind"]] = bool(d["valid"])
    except CableRouteError as exc:
        summary["error"] = f"{type(exc).__name__}: {exc}"
    summary["wall_time"] = round(time.perf_counter() - t0, 3)
    write_json_atomic(Path(out_dir) / summary_filename(seed), summary)  # marks the seed done
    return summary


def generate_dataset(
    out_dir: str | Path,
    seeds: range | list[int],
    *,
    config: AnnotatorConfig | None = None,
    workers: int = 2,
    ray_address: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Annotate many seeds into a dataset folder; resumable (seeds already done are skipped).

    Args:
        out_dir: dataset folder (created).
        seeds: annotator seeds.
        config: annotator options (must match an existing folder's ``meta.json``).
        workers: local worker processes (``ProcessPoolExecutor``, spawned, one torch thread
            each); 1 runs in this process.
        ray_address: run on this Ray cluster instead (``"auto"``, ``"local"`` for an in-process
            cluster, or ``host:port``); needs ``pip install ray``.
        progress: show a tqdm progress bar.

    Returns:
        The per-seed summaries of the seeds run now.
    """
    from tqdm import tqdm

    from cableroute.primitives.learned.canvas import DEFAULT_EXTENT, DEFAULT_SIZE

    cfg = config or AnnotatorConfig()
    out = Path(out_dir)
    write_meta(
        out,
        {
            "annotator": cfg.to_dict(),
            "canvas": {"size": DEFAULT_SIZE, "extent": DEFAULT_EXTENT},
            "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
        },
    )
    done = done_seeds(out)
    todo = [int(s) for s in seeds if int(s) not in done]
    bar = tqdm(total=len(todo), desc="annotate", disable=not progress, unit="seed")
    results: list[dict[str, Any]] = []
    if ray_address is not None:
        try:
            import ray
        except ImportError:
            raise CableRouteError(
                "--ray-address needs Ray: pip install 'cableroute[ray]'"
            ) from None
        if not ray.is_initialized():
            if ray_address == "local":
                ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=ray_address, log_to_driver=False)
        remote = ray.remote(annotate_and_save)
        pending = [remote.remote(s, str(out), cfg) for s in todo]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            results.append(ray.get(ready[0]))
            bar.update(1)
    elif workers <= 1:
        for s in todo:
            results.append(annotate_and_save(s, str(out), cfg))
            bar.update(1)
    else:
        import multiprocessing
        import os
        from concurrent.futures import ProcessPoolExecutor, as_completed

        from cableroute.evaluation.backends import init_worker

        # spawned, as the evaluation's workers: a forked child of a process that has run torch
        # (the visiting policy is loaded here to check it) hangs in its thread pool; the
        # workers end with this process, kill -9 included (no idle orphans)
        with ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=init_worker,
            initargs=(os.getpid(),),
        ) as pool:
            futs = [pool.submit(annotate_and_save, s, str(out), cfg) for s in todo]
            for f in as_completed(futs):
                results.append(f.result())
                bar.update(1)
    bar.close()
    return results
