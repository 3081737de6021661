from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from cableroute.core.errors import CableRouteError
from cableroute.core.planning import plan_route
from cableroute.core.spatial import spatial_state
from cableroute.evaluation.episode import run_episode
from cableroute.execution.actions import give_tether
from cableroute.execution.config import STRETCH_STANDOFF, ExecutionConfig
from cableroute.execution.executor import Executor
from cableroute.execution.records import EpisodeRecord
from cableroute.primitives.rule import RulePolicy
from cableroute.scenario.model import FixtureSpec
from cableroute.sim import CableWorld, make_robots
from cableroute.sim.sources import GroundTruthSource
from tests.conftest import straight_scenario


def make_executor(world, **config):
    robots = make_robots(world)
    return Executor(
        robots,
        GroundTruthSource(world),
        world.fixture_points,
        RulePolicy(),
        ExecutionConfig(**config),
        truth=GroundTruthSource(world),
        settle=world.run,
        monitor=world.reading,
        monitor_reset=world.monitor.reset,
        cable_radius=world.scenario.cable.radius,
    )


def test_one_rule_cross_flips_exactly_the_targeted_fixture():
    # (A at x = -0.05 is a marginal case since grasps stopped snapping the cable along its
    # axis: the rule's taut stretch leaves the cross too little slack to clear the post top)
    sc = straight_scenario(
        FixtureSpec("A", "single", (0.0, 0.04), (-1,)),
        FixtureSpec("B", "single", (0.25, -0.05), (-1,)),
    )
    world = CableWorld(sc)
    ex = make_executor(world)
    start = spatial_state(world.cable_nodes(), world.fixture_positions()).signs
    assert tuple(start) == (1, -1)
    plan = plan_route(start, sc.goal_signs(), world.fixture_points)
    assert len(plan) == 1 and plan.steps[0].fixture == "A"
    from cableroute.execution.records import EpisodeRecord

    rec = ex.run_step(
        plan.steps[0], EpisodeRecord("t", "rule", "ground_truth", False, [-1, -1], ["A", "B"])
    )
    after = spatial_state(world.cable_nodes(), world.fixture_positions()).signs
    assert tuple(after) == (-1, -1)  # A flipped, B untouched
    assert rec.reached and rec.failure_mode is None
    assert rec.state_after == [-1, -1] and rec.observed_after == [-1, -1]
    assert [a["kind"] for a in rec.actions] == ["stretch", "cross"]
    assert [a["robot"] for a in rec.actions] == [0, 1]
    assert all(g["success"] for g in rec.grasps)
    assert not any(r.holding for r in ex.robots)  # both released


@pytest.mark.slow
def test_end_to_end_episode_record_matches_ground_truth(tmp_path):
    out = run_episode("paper-1", "rule", seed=None, picture=tmp_path / "final.png")
    rec = out.record
    world_state = rec.final_state
    # the record's final state is the ground-truth spatial state of its final nodes
    nodes = np.array(rec.final_nodes)
    from cableroute.scenario.io import load_scenario

    sc = load_scenario("paper-1")
    truth = spatial_state(nodes, sc.fixture_positions(), cable_radius=sc.cable.radius).signs
    assert world_state == [int(v) for v in truth]
    assert rec.success == (world_state == rec.goal)
    assert len(rec.plan) == 3 and len(rec.steps) >= 1
    for step in rec.steps:
        assert step["step"]["fixture"] if isinstance(step, dict) else step.step["fixture"]
    assert rec.steps[0].state_before == rec.initial_state
    for a, b in zip(rec.steps, rec.steps[1:], strict=False):
        assert b.state_before == a.state_after  # consecutive steps chain
    assert rec.sim_time > 5.0 and rec.wall_time > 0.0
    json.dumps(rec.to_dict())  # serialisable
    assert out.picture is not None and out.picture.stat().st_size > 10_000


def test_impossible_goal_is_flagged_not_raised():
    far = FixtureSpec("F", "single", (0.45, 0.35), (1,))
    sc = straight_scenario(far)
    world = CableWorld(sc)
    ex = make_executor(world)
    ex.cable_length = 0.3  # pretend a short cable: the goal route is longer than the cable
    ex.fixed_end_xy = (-0.38, 0.0)
    from cableroute.execution.records import EpisodeRecord

    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", False, [1], ["F"]))
    assert not rec.success and "PlanningError" in rec.error


def test_force_limit_lowers_the_robots_tension_stop():
    from cableroute.execution.config import FORCE_LIMIT_TENSION, PROTECTIVE_TENSION

    plain = ExecutionConfig().robot_limits()
    soft = ExecutionConfig(force_limit=True).robot_limits()
    assert plain.stop_tension == PROTECTIVE_TENSION
    assert soft.stop_tension == FORCE_LIMIT_TENSION < PROTECTIVE_TENSION
    assert (
        ExecutionConfig(force_limit=True, force_limit_tension=3.0).robot_limits().stop_tension
        == 3.0
    )
    # the simulated arms run with exactly these limits
    from cableroute.sim.task import motion_limits

    limits = motion_limits(ExecutionConfig(force_limit=True))
    assert limits.stop_tension == soft.stop_tension
    assert limits.tension_window == soft.sustain_time


def test_step_that_also_flips_another_fixture_is_a_failure():
    from cableroute.execution.judge import classify_step
    from cableroute.execution.records import StepRecord

    rec = StepRecord(step={}, reached=True, disturbed=["B"], state_after=[1], observed_after=[1])
    mode, why = classify_step(rec, far_off=False, limits=ExecutionConfig().limits)
    assert mode == "B" and "also flipped B" in why


def test_a_trial_fails_with_its_over_stretching_step_else_its_last_failed_step():
    from cableroute.execution.records import StepRecord, decisive_failure

    def step(mode):
        return StepRecord(step={}, failure_mode=mode, detail=str(mode))

    # closed loop: a disturbance re-planned round, then an over-stretch ends the trial
    assert decisive_failure([step("B"), step("A")]).failure_mode == "A"
    # retries spent: the last failure decides
    assert decisive_failure([step("C"), step(None), step("B")]).failure_mode == "B"
    assert decisive_failure([step("D")]).failure_mode == "D"
    assert decisive_failure([step(None)]) is None
    assert decisive_failure([]) is None


def _straight_cable_input():
    """A straight 50-node cable along x under one post at (0, 0.05): its points, nodes and the
    stretch + cross step's primitive input."""
    from cableroute.core.interfaces import PrimitiveInput

    sc = straight_scenario(FixtureSpec("A", "single", (0.0, 0.05), (1,)))
    points = sc.fixture_points()
    x = np.linspace(-0.38, 0.4, 50)
    nodes = np.c_[x, np.zeros(50), np.zeros(50)]
    step = plan_route([-1], sc.goal_signs(), points).steps[0]
    inp = PrimitiveInput(nodes, np.array([p.position for p in points]), points, step)
    return points, nodes, inp


def test_stretch_standoff_moves_a_hold_near_the_fixture_back_within_the_tether():
    from cableroute.core.interfaces import PrimitiveAction

    points, nodes, inp = _straight_cable_input()
    config = ExecutionConfig(stretch_standoff=0.09)
    ex = Executor([object(), object()], None, points, RulePolicy(), config)  # type: ignore[list-item]
    # 3 cm from the post: moved straight away from it to 9 cm, and recorded
    close = PrimitiveAction("stretch", 0, tuple(nodes[20, :2]), 0.0, (-0.03, 0.05), 20, True)
    moved = ex.stand_off(close, inp)
    assert np.array(moved.place_xy) == pytest.approx([-0.09, 0.05])
    assert moved.info["standoff"] == {"requested_place": [-0.03, 0.05], "moved": 0.06}
    # far enough already: unchanged
    far = PrimitiveAction("stretch", 0, tuple(nodes[20, :2]), 0.0, (-0.12, 0.0), 20, True)
    assert ex.stand_off(far, inp) == far
    # past the post, away from the clamp: the tether (the cable behind the held node) stops it
    past = PrimitiveAction("stretch", 0, tuple(nodes[30, :2]), 0.0, (0.03, 0.05), 30, True)
    anchor, radius = give_tether(nodes, nodes[30, :2])
    held = ex.stand_off(past, inp)
    assert np.linalg.norm(np.array(held.place_xy) - anchor) == pytest.approx(radius)
    assert 0.04 < held.info["standoff"]["moved"] < 0.06
    # off (0, the paper's protocol): unchanged
    off = ExecutionConfig(stretch_standoff=0.0)
    plain = Executor([object(), object()], None, points, RulePolicy(), off)  # type: ignore[list-item]
    assert plain.config.stretch_standoff == 0.0
    # a record from before the option ran without it
    assert ExecutionConfig.from_dict({"closed_loop": True}).stretch_standoff == 0.0
    assert ExecutionConfig().stretch_standoff == STRETCH_STANDOFF


def test_reach_guard_pulls_an_unreachable_place_back_and_records_it():
    from cableroute.core.interfaces import PrimitiveAction

    points, nodes, inp = _straight_cable_input()
    ex = Executor([object(), object()], None, points, RulePolicy())  # type: ignore[list-item]
    far = PrimitiveAction("stretch", 0, tuple(nodes[6, :2]), 0.0, (0.35, 0.3), 6, True)
    guarded = ex.guard_reach(far, inp)
    assert guarded.info["reach"]["clamped"]
    assert guarded.info["reach"]["requested_place"] == [0.35, 0.3]
    reach = ex.config.reach_taut * (5 * 0.78 / 49)
    gap = np.linalg.norm(np.array(guarded.place_xy) - nodes[1, :2])
    assert np.hypot(gap, ex.config.lift_heights["stretch"]) == pytest.approx(reach, rel=1e-6)
    near = PrimitiveAction("stretch", 0, tuple(nodes[30, :2]), 0.0, (-0.2, 0.02), 30, True)
    assert not ex.guard_reach(near, inp).info["reach"]["clamped"]
    assert ex.guard_reach(near, inp).place_xy == near.place_xy


def test_video_overlay_shows_the_step_being_run_not_the_initial_plan():
    from cableroute.evaluation.episode import StepOverlay

    sc = straight_scenario(FixtureSpec("A", "single", (0.0, 0.05), (1,)))
    step = plan_route([-1], sc.goal_signs(), sc.fixture_points()).steps[0]
    overlay = StepOverlay("rule")
    assert overlay.line == "initial state"
    overlay.start(step, 4)  # a retry: the re-planned step is index 0, the episode's 4th step
    assert overlay.line == "step 4, stretch + cross  A  right -> left"
    frame = np.zeros((40, 300, 3), np.uint8)
    assert overlay(frame).max() == 255  # the text's white outline was drawn


def test_a_pick_on_a_cable_lifted_off_the_table_uses_its_observed_height():
    from cableroute.execution.actions import lifted_pick_height

    nodes = np.zeros((5, 3))
    nodes[:, 0] = np.linspace(0.0, 0.2, 5)
    nodes[:, 2] = 0.006  # lying on the table
    assert lifted_pick_height(nodes, (0.1, 0.0)) is None
    nodes[2, 2] = 0.052  # resting on a post top
    assert lifted_pick_height(nodes, (0.101, 0.004)) == pytest.approx(0.052)
    assert lifted_pick_height(nodes, (0.2, 0.0)) is None  # the nearest node is on the table
    nodes[2, 2] = np.nan
    assert lifted_pick_height(nodes, (0.1, 0.0)) is None
    assert lifted_pick_height(np.zeros((0, 3)), (0.1, 0.0)) is None


def test_execution_config_round_trips_and_reads_older_spellings():
    cfg = ExecutionConfig(closed_loop=True, force_limit=True, settle_time=0.4)
    d = cfg.to_dict()
    assert d["robot_limits"]["stop_tension"] == pytest.approx(cfg.force_limit_tension)
    assert ExecutionConfig.from_dict(d) == cfg
    # older records: ``compliant`` is the force limit; their fraction of the post-force limit
    # (a quantity no arm senses) is dropped
    old = {"compliant": True, "compliance": 0.5, "force_limit_fraction": 0.7, "retry_budget": 2}
    assert ExecutionConfig.from_dict(old) == ExecutionConfig(
        force_limit=True,
        retry_budget=2,
        stretch_standoff=0.0,
        confirm_route=False,
        min_confidence=0.0,
        retry_fallback="",
    )


class _MissingRobot:
    """A robot whose grasps always miss (a real rig's empty-jaw reading)."""

    def __init__(self, name):
        self.name = name
        self.holding = False
        self.position = np.zeros(3)

    def pick(self, x, y, yaw, lift=None, height=None):
        from cableroute.core.interfaces import GraspResult

        return GraspResult(False, f"{self.name}: missed")

    def move(self, path):
        pass

    def place(self, x, y, lift=None):
        pass

    def hold(self):
        pass

    def release(self):
        pass


class _GraspingRobot(_MissingRobot):
    """A robot whose grasps always hold."""

    def pick(self, x, y, yaw, lift=None, height=None):
        from cableroute.core.interfaces import GraspResult

        self.holding = True
        self.position = np.array([x, y, 0.006])
        return GraspResult(True, "")

    def release(self):
        self.holding = False


class _StaticSource:
    """The same nodes every time, at ``confidences`` in turn (the last one repeats)."""

    name = "static"

    def __init__(self, nodes, confidences=(1.0,)):
        self.nodes = nodes
        self.confidences = list(confidences)

    def observe(self):
        from cableroute.core.interfaces import Observation

        c = self.confidences.pop(0) if len(self.confidences) > 1 else self.confidences[0]
        info = {"message": f"conf {c}"}
        if getattr(self, "in_view", None) is not None:
            info["in_view"] = list(self.in_view)
        return Observation(self.nodes, confidence=c, info=info)


def _missing_executor(policy, config):
    """An executor whose grasps always miss, on a straight static cable past one post."""
    sc = straight_scenario(FixtureSpec("A", "single", (0.0, 0.04), (-1,)))
    nodes = np.column_stack([np.linspace(-0.38, 0.4, 50), np.zeros(50), np.full(50, 0.006)])
    ex = Executor(
        (_MissingRobot("r0"), _MissingRobot("r1")),
        _StaticSource(nodes),
        sc.fixture_points(),
        policy,
        config,
        cable_radius=0.006,
    )
    return ex, nodes, sc


def test_a_replanned_step_never_repeats_the_action_that_failed():
    from cableroute.execution.records import EpisodeRecord

    ex, _, _ = _missing_executor(RulePolicy(), ExecutionConfig(closed_loop=True, retry_budget=2))
    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", True, [-1], ["A"]))
    picks = [tuple(s.actions[0]["pick_xy"]) for s in rec.steps]
    assert len(rec.steps) == 3 and len(set(picks)) == 3  # every retry grasps somewhere else
    assert [s.actions[0]["info"].get("retry", {}).get("attempt") for s in rec.steps] == [None, 1, 2]
    assert rec.failure_mode == "C" and not rec.success


class _ShiftedRulePolicy:
    """The rule's actions picked 5 cm along the cable (a policy other than the rule)."""

    def act(self, inp, kind):
        from dataclasses import replace

        action = RulePolicy().act(inp, kind)
        return replace(action, pick_xy=(action.pick_xy[0] + 0.05, action.pick_xy[1]), info={})


@pytest.mark.parametrize("fallback", ["rule", ""])
def test_retries_of_a_failing_step_alternate_with_the_retry_fallback_policy(fallback):
    from cableroute.execution.records import EpisodeRecord

    config = ExecutionConfig(closed_loop=True, retry_budget=3, retry_fallback=fallback)
    ex, nodes, _ = _missing_executor(_ShiftedRulePolicy(), config)
    rec = ex.run(EpisodeRecord("t", "shifted", "ground_truth", True, [-1], ["A"]))
    used = [s.actions[0]["info"].get("retry_fallback") for s in rec.steps]
    assert len(rec.steps) == 4
    assert used == ([None, "rule", None, "rule"] if fallback else [None] * 4)
    rule = RulePolicy().act(_first_input(ex, nodes), rec.steps[0].actions[0]["kind"])
    if fallback:  # the rule's own action on its first turn, varied on its second
        assert rec.steps[1].actions[0]["pick_xy"] == list(rule.pick_xy)
        assert "retry" in rec.steps[3].actions[0]["info"]


def test_the_retry_fallback_does_nothing_for_its_own_policy():
    from cableroute.execution.records import EpisodeRecord

    config = ExecutionConfig(closed_loop=True, retry_budget=2, retry_fallback="rule")
    ex, _, _ = _missing_executor(RulePolicy(), config)
    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", True, [-1], ["A"]))
    assert all("retry_fallback" not in s.actions[0]["info"] for s in rec.steps)


def test_a_learned_fallback_comes_from_the_episodes_weights_folder(tmp_path):
    import shutil
    from importlib import resources

    from cableroute.execution.records import EpisodeRecord
    from cableroute.primitives import registry

    pytest.importorskip("torch")
    shipped = resources.files("cableroute").joinpath("weights")
    for name in ("regression.pt", "regression.json"):
        shutil.copyfile(str(shipped.joinpath(name)), tmp_path / name)
    config = ExecutionConfig(closed_loop=True, retry_budget=1, retry_fallback="regression")
    ex, _, _ = _missing_executor(RulePolicy(), config)
    ex.policy_weights = tmp_path
    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", True, [-1], ["A"]))
    assert [s.actions[0]["info"].get("retry_fallback") for s in rec.steps] == [None, "regression"]
    folders = [k[1] for k in registry._CACHE if k[0] == "regression"]
    assert any(f.startswith(str(tmp_path.resolve())) for f in folders)


def test_a_cross_is_carried_over_the_tallest_post_it_passes():
    from cableroute.core.interfaces import PrimitiveAction
    from cableroute.core.types import FixturePoint
    from cableroute.execution.actions import carry_height

    lifts = ExecutionConfig().lift_heights
    cross = PrimitiveAction("cross", 1, (0.1, -0.05), 0.0, (0.1, 0.06), 30, False)
    post = FixturePoint("A", (0.1, 0.0), 1, "A", "single", 0.01, 0.05)
    tall = FixturePoint("B", (0.1, 0.0), 1, "B", "single", 0.01, 0.08)
    far = FixturePoint("C", (0.4, 0.0), 1, "C", "single", 0.01, 0.08)
    assert carry_height(cross, lifts, [post]) == pytest.approx(0.07)  # the paper's posts
    assert carry_height(cross, lifts, [post, tall]) == pytest.approx(0.10)
    assert carry_height(cross, lifts, [far]) == pytest.approx(0.07)
    stretch = PrimitiveAction("stretch", 0, (0.1, -0.05), 0.0, (0.1, 0.06), 30, True)
    assert carry_height(stretch, lifts, [tall]) == pytest.approx(0.025)  # a stretch goes round


@pytest.mark.parametrize(("held_strain", "mode"), [(0.15, "A"), (0.02, None)])
def test_a_simulation_breaking_under_an_overstretched_cable_is_mode_a(
    monkeypatch, held_strain, mode
):
    from cableroute.core.errors import SimulationError
    from cableroute.execution.records import EpisodeRecord

    world = CableWorld(straight_scenario(FixtureSpec("A", "single", (0.0, 0.04), (-1,))))
    ex = make_executor(world)
    ex._monitor = lambda: {"sustained_held_strain": held_strain, "sustained_held_fixture_force": 1}

    def breaks(*args, **kwargs):
        raise SimulationError("simulation unstable at t=1.000s: cable vertex speed 9.0 m/s")

    for robot in ex.robots:
        monkeypatch.setattr(robot, "pick", breaks)
    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", False, [-1], ["A"]))
    assert rec.error.startswith("SimulationError") and not rec.success
    assert rec.failure_mode == mode
    if mode == "A":
        assert "strain 15.0%" in rec.failure_detail and "vertex speed" in rec.failure_detail


class _FarOffPolicy:
    """A policy that always flags its own prediction as far off (a learned policy lost)."""

    name = "far"

    def act(self, inp, kind):
        from dataclasses import replace

        action = RulePolicy().act(inp, kind)
        return replace(
            action,
            pick_xy=(action.pick_xy[0] + 0.1, action.pick_xy[1]),
            far_off=True,
            info={"far_off_reason": "pick far from cable"},
        )


@pytest.mark.parametrize("fallback", ["rule", ""])
def test_a_far_off_prediction_runs_the_fallback_policy_instead(fallback):
    from cableroute.execution.records import EpisodeRecord

    ex, nodes, sc = _missing_executor(_FarOffPolicy(), ExecutionConfig(far_off_fallback=fallback))
    rec = ex.run(EpisodeRecord("t", "far", "ground_truth", False, [-1], ["A"]))
    action = rec.steps[0].actions[0]
    rule = RulePolicy().act(_first_input(ex, nodes), action["kind"])
    if fallback:
        assert not action["far_off"] and action["pick_xy"] == list(rule.pick_xy)
        assert action["info"]["fallback"]["policy"] == "rule"
        assert action["info"]["fallback"]["reason"] == "pick far from cable"
        assert action["info"]["fallback"]["pick_xy"][0] == pytest.approx(rule.pick_xy[0] + 0.1)
    else:
        assert action["far_off"] and "fallback" not in action["info"]


def _first_input(ex, nodes):
    from cableroute.core.interfaces import PrimitiveInput

    return PrimitiveInput(
        nodes=nodes,
        fixtures=ex.fixtures,
        fixture_points=ex.fixture_points,
        step=ex.plan(ex._state(nodes)).steps[0],
        cable_radius=0.006,
    )


@pytest.mark.parametrize(
    "bad",
    [
        {"retry_budget": -1},
        {"retry_budget": 2.5},
        {"stretch_standoff": float("nan")},
        {"confirm_margin": -0.01},
        {"min_confidence": 1.5},
        {"place_shift": 0.5},
        {"place_shift": float("inf")},
        {"place_shift_mode": "spiral"},
    ],
)
def test_execution_config_refuses_a_bad_budget_or_distance(bad):
    with pytest.raises(CableRouteError, match=next(iter(bad))):
        ExecutionConfig(**bad)


def _short_executor(config):
    """An executor on a static estimate that passes post A on its goal side but ends 1 cm past
    it (the judge's geometry: not routed), with grasps that always miss."""
    sc = straight_scenario(FixtureSpec("A", "single", (0.0, 0.04), (1,)))
    nodes = np.column_stack([np.linspace(-0.38, 0.01, 50), np.zeros(50), np.full(50, 0.006)])
    ex = Executor(
        (_MissingRobot("r0"), _MissingRobot("r1")),
        _StaticSource(nodes),
        sc.fixture_points(),
        RulePolicy(),
        config,
        cable_radius=0.006,
    )
    return ex, nodes


@pytest.mark.parametrize("confirm", [True, False])
def test_a_route_the_estimate_does_not_realise_is_routed_again_before_stopping(confirm):
    from cableroute.execution.records import EpisodeRecord

    config = ExecutionConfig(closed_loop=True, retry_budget=2, confirm_route=confirm)
    ex, nodes = _short_executor(config)
    assert list(ex._state(nodes)) == [1] and not ex.plan([1]).steps  # the signs say routed
    rec = ex.run(EpisodeRecord("t", "rule", "ground_truth", True, [1], ["A"]))
    if not confirm:
        assert rec.steps == []  # stops at once, as the signs say
        return
    assert len(rec.steps) == 2  # the budget: the plan had no step, +2
    assert all(s.step["confirming"] == "the cable ends short of A" for s in rec.steps)
    assert all(s.step["fixture"] == "A" and s.step["target_sign"] == 1 for s in rec.steps)
    picks = {tuple(s.actions[0]["pick_xy"]) for s in rec.steps}
    assert len(picks) == 2  # the second confirming step varies the first's failed action


def test_a_step_counts_as_failed_by_what_the_robot_senses_not_by_the_truth():
    from cableroute.execution.records import StepRecord

    ex, nodes = _short_executor(ExecutionConfig(closed_loop=True))
    step = ex.confirm_step(np.array([1]), nodes, [0])[0]
    seen = StepRecord(step={}, grasps=[{"success": True}] * 2, observed_after=[1])
    seen.failure_mode = None  # the truth (which the robot cannot see) says reached
    assert ex._seen_failing(seen, step, nodes)  # its estimate ends short of A
    long = np.column_stack([np.linspace(-0.38, 0.3, 50), np.zeros(50), np.full(50, 0.006)])
    seen.failure_mode = "B"  # the truth says failed; the estimate realises A
    assert not ex._seen_failing(seen, step, long)
    seen.observed_after = [-1]
    assert ex._seen_failing(seen, step, long)
    seen.observed_after, seen.grasps = [1], [{"success": False}]
    assert ex._seen_failing(seen, step, long)


def _lost_executor(robot, confidences, config):
    sc = straight_scenario(FixtureSpec("A", "single", (0.0, 0.04), (-1,)))
    nodes = np.column_stack([np.linspace(-0.38, 0.4, 50), np.zeros(50), np.full(50, 0.006)])
    ex = Executor(
        (robot("r0"), robot("r1")),
        _StaticSource(nodes, confidences),
        sc.fixture_points(),
        RulePolicy(),
        config,
        cable_radius=0.006,
    )
    return ex, EpisodeRecord("t", "rule", "estimated", True, [-1], ["A"])


def test_the_robot_does_not_act_on_an_estimate_that_lost_the_cable():
    config = ExecutionConfig(closed_loop=True, retry_budget=3)
    ex, rec = _lost_executor(_MissingRobot, [0.05], config)
    rec = ex.run(rec)
    assert len(rec.steps) == 1 and rec.steps[0].actions == []  # nothing grasped blind
    assert rec.steps[0].lost and rec.failure_mode == "D" and not rec.success
    assert "lost the cable before the step (confidence 0.05: conf 0.05)" in rec.failure_detail
    # min_confidence=0 acts on it, as before the option
    ex, rec = _lost_executor(_MissingRobot, [0.05], replace(config, min_confidence=0.0))
    rec = ex.run(rec)
    assert len(rec.steps) == 4 and all(s.actions for s in rec.steps)
    assert not any(s.lost for s in rec.steps)


def test_a_step_stops_after_a_stretch_that_leaves_the_estimate_lost():
    # initial observation, before the step, after the stretch (lost), after the step, ...
    config = ExecutionConfig(closed_loop=True, retry_budget=0)
    ex, rec = _lost_executor(_GraspingRobot, [1.0, 1.0, 0.05, 1.0], config)
    rec = ex.run(rec)
    step = rec.steps[0]
    assert [a["kind"] for a in step.actions] == ["stretch"]  # no cross on a lost estimate
    assert step.lost and step.failure_mode == "D"
    assert "after the stretch" in step.detail


def test_a_pick_on_a_node_guessed_beyond_the_image_border_moves_into_view():
    ex, nodes, _ = _missing_executor(RulePolicy(), ExecutionConfig())
    inp = _first_input(ex, nodes)
    action = RulePolicy().act(inp, "cross")
    in_view = [True] * 50
    for j in range(action.pick_node - 3, 50):
        in_view[j] = False  # the camera sees the cable only up to 3 nodes before the pick
    ex.source.in_view = in_view
    moved = ex.pick_in_view(action, inp, ex.source.observe())
    assert moved.pick_node < action.pick_node - 3 + 1 and in_view[moved.pick_node]
    assert moved.info["in_view"] == {"requested_node": action.pick_node}
    assert moved.pick_xy == (nodes[moved.pick_node, 0], nodes[moved.pick_node, 1])
    ex.source.in_view = [True] * 50
    assert ex.pick_in_view(action, inp, ex.source.observe()) is action  # seen: unchanged
