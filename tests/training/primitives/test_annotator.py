"""The annotator: dataset format, scores, and replay of a chosen action from its saved start."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cableroute.core.errors import PrimitiveError
from cableroute.core.interfaces import PrimitiveInput
from cableroute.core.planning import plan_route
from cableroute.primitives.base import channel_axis
from cableroute.scenario.model import FixtureSpec
from cableroute.training.primitives.annotator import (
    AnnotatorConfig,
    _candidates,
    _slack,
    annotate_seed,
    generate_dataset,
    replay_demo,
)
from cableroute.training.primitives.dataset import (
    FORMAT_VERSION,
    done_seeds,
    load_dataset,
    load_demo,
    read_meta,
    save_demo,
    write_meta,
)
from tests.conftest import straight_scenario

TINY = AnnotatorConfig(n_stretch=1, n_route=1, n_fixtures=(1, 2), advance_prob=0.0)


def _fake_demo(seed: int, kind: str = "cross") -> dict:
    return {
        "kind": kind,
        "seed": seed,
        "nodes": np.zeros((50, 3)),
        "fixtures": np.zeros((2, 2)),
        "fixture_kind": np.array(["single", "single"]),
        "fixture_group": np.array([0, 1]),
        "target_index": 1,
        "target_sign": -1,
        "holder_xy": np.array([np.nan, np.nan]),
        "pick": np.array([0.1, 0.2]),
        "place": np.array([0.3, 0.4]),
        "pick_yaw": 0.0,
        "pick_node": 3,
        "score": 0.02,
        "valid": True,
        "reached": True,
        "candidates": np.zeros((1, 5)),
        "candidate_scores": np.zeros(1),
        "strain": 0.0,
        "force": 0.0,
        "start_state": np.zeros(10),
        "held_vertices": np.zeros(0, dtype=int),
        "held_eq": np.zeros((0, 3)),
        "held_yaw": 0.0,
        "scenario": "{}",
        "step_json": "{}",
    }


def test_dataset_roundtrip_and_resume_keys(tmp_path):
    write_meta(tmp_path, {"annotator": TINY.to_dict()})
    assert read_meta(tmp_path)["format_version"] == FORMAT_VERSION
    p = save_demo(tmp_path, _fake_demo(7))
    d = load_demo(p)
    assert d.kind == "cross" and d.seed == 7 and not d.has_holder
    assert np.allclose(d.pick, [0.1, 0.2]) and d.target_sign == -1
    bad = _fake_demo(8)
    bad["valid"] = False
    save_demo(tmp_path, bad)
    assert [x.seed for x in load_dataset(tmp_path)] == [7]
    assert len(load_dataset(tmp_path, valid_only=False)) == 2
    (tmp_path / "seed-000007.json").write_text(json.dumps({"seed": 7}))
    assert done_seeds(tmp_path) == {7}
    with pytest.raises(PrimitiveError):
        write_meta(tmp_path, {"annotator": AnnotatorConfig().to_dict()})  # other options
    with pytest.raises(PrimitiveError):
        read_meta(tmp_path / "nowhere")


def test_a_dataset_visited_by_the_same_weights_resumes_from_another_path(tmp_path):
    visited = {**TINY.to_dict(), "visit_policy": "heatmap", "visit_weights_sha256": "ab" * 32}
    write_meta(tmp_path, {"annotator": {**visited, "visit_weights": "/old/place/heatmap"}})
    write_meta(tmp_path, {"annotator": {**visited, "visit_weights": "/new/place/heatmap"}})
    with pytest.raises(PrimitiveError, match="another annotator configuration"):
        other = {**visited, "visit_weights_sha256": "cd" * 32}
        write_meta(tmp_path, {"annotator": other})


def test_slack_of_straight_and_wavy_cables():
    x = np.linspace(0.0, 0.5, 50)
    straight = np.c_[x, np.zeros(50)]
    assert _slack(straight, np.array([[0.9, 0.9]]), straight[-1]) == pytest.approx(0.0, abs=1e-9)
    wavy = np.c_[x, 0.03 * np.sin(40 * x)]
    assert _slack(wavy, np.array([[0.9, 0.9]]), wavy[-1]) > 0.2
    # a fixture the cable wraps round is part of the taut path: a V round it has no slack
    v = np.r_[
        np.c_[np.linspace(0, 0.2, 25), np.linspace(0, 0.2, 25)],
        np.c_[np.linspace(0.2, 0.4, 25), np.linspace(0.2, 0, 25)],
    ]
    assert _slack(v, np.array([[0.2, 0.21]]), v[-1]) == pytest.approx(0.0, abs=0.03)
    assert _slack(v, np.array([[0.9, 0.9]]), v[-1]) > 0.35  # without the fixture: slack
    # held at the second node: no span (it once raised "cable needs at least 3 nodes")
    assert _slack(straight, np.array([[0.9, 0.9]]), straight[1]) == 0.0


@pytest.mark.slow
def test_chosen_action_reaches_its_target_when_replayed():
    for seed in range(8):
        demos = annotate_seed(seed, TINY)
        route = [d for d in demos if d["kind"] != "stretch" and d["valid"]]
        if route:
            break
    else:  # pragma: no cover - the seeds above are known to give one
        pytest.fail("no valid cross/insert demonstration in seeds 0..7")
    d = route[0]
    assert d["holder_xy"].shape == (2,) and np.all(np.isfinite(d["holder_xy"]))  # after a stretch
    out = replay_demo(d, d["pick"], d["pick_yaw"], d["place"], TINY)
    assert out.valid and out.reached
    assert out.score == pytest.approx(d["score"], abs=0.005)


@pytest.mark.slow
def test_the_local_pool_and_ray_give_the_same_dataset(tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'cableroute[ray]')")
    cfg = AnnotatorConfig(n_stretch=1, n_route=1, n_fixtures=(1, 1), advance_prob=0.0)
    a = generate_dataset(tmp_path / "local", [0, 2], config=cfg, workers=1, progress=False)
    # the local pool (spawned workers; forked ones hung once torch had run in this process)
    pooled = generate_dataset(tmp_path / "pool", [0, 2], config=cfg, workers=2, progress=False)
    key = sorted((r["seed"], json.dumps(r.get("scores", {}), sort_keys=True)) for r in a)
    assert key == sorted(
        (r["seed"], json.dumps(r.get("scores", {}), sort_keys=True)) for r in pooled
    )
    try:
        b = generate_dataset(
            tmp_path / "ray", [0, 2], config=cfg, workers=1, ray_address="local", progress=False
        )
    finally:
        ray.shutdown()
    assert key == sorted((r["seed"], json.dumps(r.get("scores", {}), sort_keys=True)) for r in b)
    for name in sorted(p.name for p in (tmp_path / "local").glob("demo-*.npz")):
        x, y = load_demo(tmp_path / "local" / name), load_demo(tmp_path / "ray" / name)
        assert np.allclose(x.pick, y.pick) and np.allclose(x.place, y.place)


def _channel_input(yaw: float) -> PrimitiveInput:
    sc = straight_scenario(FixtureSpec("C", "channel", (0.0, 0.06), (1, -1), yaw=yaw))
    points = sc.fixture_points()
    fixtures = np.array([p.position for p in points])
    x = np.linspace(-0.38, 0.4, 50)
    nodes = np.c_[x, np.zeros(50), np.zeros(50)]
    signs = [-1, -1]  # the straight cable runs below (right of) both posts
    step = plan_route(signs, sc.goal_signs(), points).steps[0]
    return PrimitiveInput(nodes, fixtures, points, step)


@pytest.mark.parametrize("yaw", [0.0, 0.6, -0.9])
def test_channel_axis_runs_through_the_gap_along_the_route(yaw):
    inp = _channel_input(yaw)
    centre, axis = channel_axis(inp)
    assert np.allclose(centre, [0.0, 0.06], atol=1e-9)
    assert np.allclose(axis, [np.cos(yaw), np.sin(yaw)], atol=1e-9)  # away from the fixed end
    # stretch candidates for a channel include ones held on the axis before the channel
    rng = np.random.default_rng(0)
    cands = _candidates(inp, "stretch", 4, rng)
    held = [c[2] for c in cands[1::2]]
    for place in held:
        rel = place - centre
        along = float(rel @ axis)
        assert along < 0.0  # before the channel
        assert abs(float(rel @ np.array([-axis[1], axis[0]]))) < 0.02  # on the axis


def test_training_reads_several_folders_and_refuses_shared_seeds(tmp_path):
    from cableroute.training.primitives.train import load_training_demos

    for name, seeds in (("a", [1, 2]), ("b", [3]), ("c", [2])):
        write_meta(tmp_path / name, {"annotator": TINY.to_dict()})
        for s in seeds:
            save_demo(tmp_path / name, _fake_demo(s))
    demos, metas = load_training_demos([tmp_path / "a", tmp_path / "b"])
    assert sorted(d.seed for d in demos) == [1, 2, 3] and len(metas) == 2
    assert len(load_training_demos(tmp_path / "a")[0]) == 2
    with pytest.raises(PrimitiveError, match="seed 2 is in both"):
        load_training_demos([tmp_path / "a", tmp_path / "c"])


def test_rule_first_label_takes_the_rules_action_when_it_succeeded(tmp_path):
    from cableroute.training.primitives.dataset import choose_label

    raw = _fake_demo(5)
    raw["nodes"] = np.column_stack([np.linspace(0, 0.49, 50), np.zeros(50), np.zeros(50)])
    raw["candidates"] = np.array([[0.2, 0.0, 0.3, 0.1, 0.0], [0.1, 0.2, 0.3, 0.4, 0.0]])
    raw["candidate_scores"] = np.array([0.01, 0.02])  # the stored label is the best, candidate 1
    demo = load_demo(save_demo(tmp_path, raw))
    first = choose_label(demo, "rule-first")
    assert np.allclose(first.pick, [0.2, 0.0]) and np.allclose(first.place, [0.3, 0.1])
    assert first.pick_node == 20 and first.score == pytest.approx(0.01)
    assert choose_label(demo, "best") is demo
    raw["candidate_scores"] = np.array([-1.5, 0.02])  # the rule failed: the best stays
    failed = load_demo(save_demo(tmp_path, raw))
    assert np.allclose(choose_label(failed, "rule-first").pick, [0.1, 0.2])
    with pytest.raises(PrimitiveError, match="label choice"):
        choose_label(demo, "newest")


def test_dagger_candidates_try_the_learned_action_second():
    from cableroute.primitives.rule import RulePolicy
    from cableroute.training.primitives.annotator import _visitor

    cfg = AnnotatorConfig(visit_policy="heatmap")
    learned = _visitor(cfg)
    assert _visitor(AnnotatorConfig()) is None
    assert len(cfg.to_dict()["visit_weights_sha256"]) == 64  # the visiting weights are recorded
    inp = _channel_input(0.3)
    cands = _candidates(inp, "stretch", 4, np.random.default_rng(0), learned)
    assert len(cands) == 4
    rule, mine = RulePolicy().act(inp, "stretch"), learned.act(inp, "stretch")
    assert np.allclose(cands[0][0], rule.pick_xy) and np.allclose(cands[0][2], rule.place_xy)
    assert np.allclose(cands[1][0], mine.pick_xy) and np.allclose(cands[1][2], mine.place_xy)
