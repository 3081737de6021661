"""Scenario file format: shipped files, round trip, geometry helpers, and every malformed case."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from cableroute.core.errors import ScenarioError
from cableroute.core.geometry import polyline_lengths
from cableroute.scenario.cables import PRESETS, CableSpec
from cableroute.scenario.io import (
    list_scenarios,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from cableroute.scenario.model import FixtureSpec, Layout, Scenario
from cableroute.scenario.validate import (
    design_warnings,
    initial_signs,
    route_signs,
    validate_scenario,
)

PAPER = ["paper-1", "paper-2", "paper-3", "paper-4"]


def base_doc() -> dict[str, Any]:
    """A small valid scenario document (2 singles + a channel off the straight cable)."""
    return {
        "format_version": 1,
        "name": "t",
        "cable": {"preset": "rope-red"},
        "fixed_end": {"position": [-0.38, 0.0], "heading": 0.0},
        "fixtures": [
            {"name": "A", "kind": "single", "position": [-0.2, 0.05], "goal": "right"},
            {"name": "B", "kind": "channel", "position": [0.0, 0.07], "goal": "through"},
            {"name": "C", "kind": "single", "position": [0.2, 0.05], "goal": "right"},
        ],
    }


def write(tmp_path: Path, doc: dict[str, Any], name: str = "paper-1.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


def load_error(tmp_path: Path, doc: dict[str, Any], name: str = "paper-1.toml") -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, doc, name))
    msg = str(info.value)
    assert "\n" not in msg, "messages are one line"
    assert msg.startswith(f"{name}: "), msg
    return msg


# ------------------------------------------------------------------------ shipped scenarios


def test_list_scenarios_has_the_shipped_files():
    assert set(list_scenarios()) >= {"default", *PAPER}


@pytest.mark.parametrize("name", ["default", *PAPER])
def test_shipped_scenario_loads_validates_and_meets_design_rules(name):
    s = load_scenario(name)
    assert s.name == name
    assert Path(s.source).name == f"{name}.toml"
    assert s.description
    assert s.cable == PRESETS["rope-red"]
    assert s.table_size == (1.0, 0.8)
    assert len(s.fixtures) == 3
    validate_scenario(s)
    assert design_warnings(s) == []
    # reachable: nominal goal route < 85 % of the cable
    assert s.goal_route_length() < 0.85 * s.cable.length
    # every fixture point needs a move from the straight initial cable? at least one does
    assert np.any(initial_signs(s) != s.goal_signs())
    # the goal route passes every post on its goal side (fixtures are in route order)
    np.testing.assert_array_equal(route_signs(s), s.goal_signs())


def test_default_is_two_singles_and_a_channel_on_a_straight_cable():
    s = load_scenario("default")
    assert sorted(f.kind for f in s.fixtures) == ["channel", "single", "single"]
    assert s.layout == Layout()


def _total_turning(route: np.ndarray) -> float:
    d = np.diff(route, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    return float(np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi).sum())


def test_paper_scenarios_get_harder_and_4_has_a_sharp_channel():
    turning = [_total_turning(load_scenario(n).goal_route()) for n in PAPER]
    assert turning == sorted(turning), turning
    s4 = load_scenario("paper-4")
    channel = next(f for f in s4.fixtures if f.kind == "channel")
    assert abs(channel.yaw) >= math.radians(45)


def test_unknown_shipped_name_lists_the_known_ones():
    with pytest.raises(
        ScenarioError,
        match=r"unknown scenario 'paper-9'.*shipped scenarios: default, hard-angled-channel, .*paper-1",
    ):
        load_scenario("paper-9")


def test_generated_names_load_the_generators_scenarios():
    from cableroute.scenario.generate import generate_scenario
    from cableroute.scenario.hard import generate_hard_scenario

    assert load_scenario("gen:7") == generate_scenario(7)
    assert load_scenario("hard:2200003") == generate_hard_scenario(2200003)


@pytest.mark.parametrize("name", ["hard:", "hard:x", "gen:-1", "gen:1.5"])
def test_bad_generated_name_is_a_one_line_scenario_error(name):
    with pytest.raises(ScenarioError, match=r"bad generated scenario .*<integer seed>|>= 0"):
        load_scenario(name)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match=r"nope.toml: cannot read"):
        load_scenario(tmp_path / "nope.toml")


# ------------------------------------------------------------------------------ round trip


@pytest.mark.parametrize("name", ["default", *PAPER])
def test_shipped_round_trip(tmp_path, name):
    s = load_scenario(name)
    path = save_scenario(s, tmp_path / "out" / f"{name}.toml")
    back = load_scenario(path)
    assert back == s
    assert back.source == str(path)
    assert scenario_from_dict(scenario_to_dict(s)) == s


def test_round_trip_of_custom_cable_goal_lists_polyline_and_sections(tmp_path):
    doc = base_doc()
    doc["cable"] = {
        "name": "my-cable",
        "length": 0.7,
        "radius": 0.004,
        "mass": 0.03,
        "young": 1e7,
        "color": [0.1, 0.2, 0.3],
        "vertices": 31,
    }
    doc["layout"] = {"kind": "polyline", "points": [[-0.1, -0.01], [0.1, 0.0]]}
    doc["fixtures"][1]["goal"] = ["right", "right"]
    doc["fixtures"][1]["yaw_deg"] = 10.0
    doc["camera"] = {"width": 320, "height": 240, "depth_noise": False}
    doc["appearance"] = {"table_texture": "wood", "light_intensity": 0.5}
    doc["jitter"] = {"cable_shape": 0.0, "fixture_position": 0.002, "cable_heading": 0.01}
    doc["table"] = {"size": [1.2, 0.9]}
    s = load_scenario(write(tmp_path, doc, "custom.toml"))
    assert s.cable == CableSpec(
        "my-cable", 0.7, 0.004, 0.03, 1e7, color=(0.1, 0.2, 0.3), vertices=31
    )
    assert s.fixtures[1].goal == (-1, -1)
    assert s.fixtures[1].yaw == pytest.approx(math.radians(10))
    assert s.camera.width == 320 and s.camera.depth_noise is False
    assert s.appearance.table_texture == "wood"
    assert s.table_size == (1.2, 0.9)
    back = load_scenario(save_scenario(s, tmp_path / "again.toml"))
    assert back == s


def test_a_cable_rating_round_trips_and_caps_the_force_limited_arms(tmp_path):
    from cableroute.execution.config import ExecutionConfig
    from cableroute.sim.task import motion_limits

    doc = base_doc()
    doc["cable"] = {"preset": "rope-blue", "max_tension": 3.5}
    s = load_scenario(write(tmp_path, doc, "rated.toml"))
    assert s.cable.max_tension == 3.5
    assert scenario_to_dict(s)["cable"] == {"preset": "rope-blue", "max_tension": 3.5}
    assert load_scenario(save_scenario(s, tmp_path / "again.toml")) == s
    limited = ExecutionConfig(force_limit=True).robot_limits(s.cable.max_tension)
    assert limited.stop_tension == limited.stop_tension_alone == 3.5
    assert motion_limits(ExecutionConfig(force_limit=True), 3.5).stop_tension == 3.5
    unrated = ExecutionConfig(force_limit=True).robot_limits(None)
    assert (unrated.stop_tension, unrated.stop_tension_alone) == (12.0, 6.0)
    # a rating above the configured stops changes nothing; the protective stops stay
    assert ExecutionConfig(force_limit=True).robot_limits(50.0) == unrated
    assert ExecutionConfig().robot_limits(3.5) == ExecutionConfig().robot_limits()


def test_preset_with_overrides_round_trips_as_overrides(tmp_path):
    doc = base_doc()
    doc["cable"] = {"preset": "rope-blue", "length": 0.85, "vertices": 51}
    s = load_scenario(write(tmp_path, doc, "o.toml"))
    assert s.cable.name == "rope-blue" and s.cable.length == 0.85 and s.cable.vertices == 51
    assert s.cable.color == PRESETS["rope-blue"].color
    d = scenario_to_dict(s)
    assert d["cable"] == {"preset": "rope-blue", "length": 0.85, "vertices": 51}
    assert load_scenario(save_scenario(s, tmp_path / "o2.toml")) == s


def test_reverse_channel_goal_and_int_signs_and_degree_heading(tmp_path):
    doc = base_doc()
    doc["fixtures"][1]["goal"] = "reverse"
    doc["fixtures"][0]["goal"] = -1
    doc["fixed_end"] = {"position": [-0.38, 0.0], "heading_deg": -3.0}
    s = load_scenario(write(tmp_path, doc, "r.toml"))
    assert s.fixtures[1].goal == (-1, 1)
    assert s.fixtures[0].goal == (-1,)
    assert s.fixed_end[2] == pytest.approx(math.radians(-3.0))
    assert scenario_to_dict(s)["fixtures"][1]["goal"] == "reverse"


def test_goal_table_overrides_the_fixture_goal(tmp_path):
    doc = base_doc()
    doc["goal"] = {"A": "left", "B": ["left", "left"]}
    s = load_scenario(write(tmp_path, doc, "g.toml"))
    assert s.fixtures[0].goal == (1,)
    assert s.fixtures[1].goal == (1, 1)
    np.testing.assert_array_equal(s.goal_signs(), [1, 1, 1, -1])


def test_a_single_goal_may_come_from_the_goal_table_only(tmp_path):
    doc = base_doc()
    del doc["fixtures"][2]["goal"]
    doc["goal"] = {"C": "left"}
    assert load_scenario(write(tmp_path, doc, "g.toml")).fixtures[2].goal == (1,)


# ------------------------------------------------------------------------ geometry helpers


def test_channel_points_and_goal_route_of_a_known_case():
    s = load_scenario("default")
    pts = s.fixture_points()
    assert [p.name for p in pts] == ["A", "B.left", "B.right", "C"]
    np.testing.assert_allclose(pts[1].position, (0.0, 0.09))  # gap/2 + r = 0.02 up
    np.testing.assert_allclose(pts[2].position, (0.0, 0.05))
    route = s.goal_route()
    np.testing.assert_allclose(route[0], (-0.38, 0.0))
    # channel B (goal through, yaw 0): enters at x = -r and leaves at +r on its centre line
    np.testing.assert_allclose(route[2], (-0.01, 0.07))
    np.testing.assert_allclose(route[3], (0.01, 0.07))
    # single A (goal right) is touched from its left side: distance = r_post + r_cable
    assert np.linalg.norm(route[1] - np.array([-0.22, 0.05])) == pytest.approx(0.016)
    assert route[1][1] > 0.05


def test_initial_polyline_has_the_cable_length():
    s = load_scenario("default")
    line = s.initial_polyline()
    np.testing.assert_allclose(line[-1], (0.42, 0.0))
    short = Scenario(
        "p", s.cable, (-0.38, 0.0, 0.0), s.fixtures, layout=Layout("polyline", ((-0.3, -0.02),))
    )
    long = Scenario(
        "p",
        s.cable,
        (-0.38, 0.0, 0.0),
        s.fixtures,
        layout=Layout("polyline", ((0.0, -0.02), (0.4, -0.3), (-0.4, -0.3))),
    )
    for sc in (short, long):
        assert polyline_lengths(sc.initial_polyline())[-1] == pytest.approx(0.8)
    assert polyline_lengths(short.initial_polyline(50))[-1] == pytest.approx(0.8, abs=1e-3)
    # the first edge is clamped along the heading (as the simulator lays it)
    np.testing.assert_allclose(short.initial_polyline()[1], (-0.38 + s.cable.edge_length, 0.0))


def test_validate_scenario_on_objects_built_in_code():
    s = load_scenario("default")
    bad = Scenario("code", s.cable, s.fixed_end, (FixtureSpec("A", "single", (0.0, 0.05), (2,)),))
    with pytest.raises(ScenarioError, match=r"^code: fixtures\[0\].goal: expected 1 sign"):
        validate_scenario(bad)


def test_design_warnings_catch_a_long_route_and_a_close_fixture(tmp_path):
    doc = base_doc()
    doc["fixtures"][2]["position"] = [0.3, 0.3]
    doc["fixtures"][0]["position"] = [-0.2, 0.02]
    s = load_scenario(write(tmp_path, doc, "w.toml"))
    msgs = " | ".join(design_warnings(s))
    assert "goal route is" in msgs and "85%" in msgs
    assert "post A is 0.020 m from the initial cable" in msgs


def test_design_warning_for_fixtures_out_of_route_order(tmp_path):
    doc = base_doc()
    doc["fixtures"] = [doc["fixtures"][2], doc["fixtures"][1], doc["fixtures"][0]]
    s = load_scenario(write(tmp_path, doc, "w.toml"))
    assert any("wrong side" in m for m in design_warnings(s))


# ------------------------------------------------------------------------- malformed files


def test_not_toml_names_the_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(
        'format_version = 1\nname = "x"\n[cable\npreset = "rope-red"\n', encoding="utf-8"
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith("broken.toml: not valid TOML:") and "line 3" in msg


def test_not_utf8(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ScenarioError, match=r"^bin.toml: not UTF-8"):
        load_scenario(path)


def test_wrong_type_message_is_exact(tmp_path):
    doc = base_doc()
    doc["fixtures"][2]["position"] = "abc"
    msg = load_error(tmp_path, doc)
    assert msg == 'paper-1.toml: fixtures[2].position: expected [x, y] numbers, got "abc"'


def _set(doc: dict[str, Any], path: tuple, value: Any) -> None:
    *head, last = path
    for k in head:
        doc = doc[k]
    if value is _DELETE:
        del doc[last]
    else:
        doc[last] = value


_DELETE = object()

MALFORMED = [
    # (id, path, value, key in the message, phrase)
    ("missing-required-top", ("fixed_end",), _DELETE, "fixed_end", "missing required key"),
    (
        "missing-required-fixture",
        ("fixtures", 1, "position"),
        _DELETE,
        "fixtures[1].position",
        "missing required key",
    ),
    (
        "missing-single-goal",
        ("fixtures", 0, "goal"),
        _DELETE,
        "fixtures[0].goal",
        "missing required key",
    ),
    (
        "missing-custom-cable-field",
        ("cable",),
        {"length": 0.8, "radius": 0.006, "mass": 0.06},
        "cable.young",
        "missing required key",
    ),
    (
        "missing-format-version",
        ("format_version",),
        _DELETE,
        "format_version",
        "missing required key",
    ),
    (
        "wrong-type-number",
        ("fixed_end", "heading"),
        "north",
        "fixed_end.heading",
        'expected a number, got "north"',
    ),
    ("wrong-type-int", ("cable", "vertices"), 40.5, "cable.vertices", "expected an integer"),
    ("wrong-type-string", ("name",), 3, "name", "expected a string, got 3"),
    ("wrong-type-table", ("cable",), "rope-red", "cable", "expected a table"),
    (
        "wrong-length-vector",
        ("fixed_end", "position"),
        [0.1, 0.2, 0.3],
        "fixed_end.position",
        "expected [x, y] numbers",
    ),
    (
        "non-finite-position",
        ("fixtures", 0, "position"),
        [float("nan"), 0.0],
        "fixtures[0].position",
        "finite",
    ),
    (
        "unknown-key-typo",
        ("fixtures", 0, "postion"),
        [0.1, 0.1],
        "fixtures[0].postion",
        'unknown key; did you mean "position"?',
    ),
    ("unknown-top-key", ("descripton",), "x", "descripton", 'did you mean "description"?'),
    ("unknown-key-no-match", ("cable", "zzz"), 1, "cable.zzz", "expected one of: preset"),
    (
        "unknown-preset",
        ("cable", "preset"),
        "rope-green",
        "cable.preset",
        'unknown preset "rope-green"',
    ),
    ("bad-format-version", ("format_version",), 2, "format_version", "unsupported version 2"),
    ("format-version-string", ("format_version",), "1", "format_version", "expected an integer"),
    (
        "fixture-off-table",
        ("fixtures", 2, "position"),
        [0.495, 0.05],
        "fixtures[2].position",
        "is not fully on the 1 x 0.8 m table",
    ),
    (
        "channel-off-table",
        ("fixtures", 1, "position"),
        [0.0, 0.385],
        "fixtures[1].position",
        "post B.left",
    ),
    (
        "fixtures-overlap",
        ("fixtures", 2, "position"),
        [0.0, 0.11],
        "fixtures[2].position",
        "overlap",
    ),
    (
        "duplicate-names",
        ("fixtures", 2, "name"),
        "A",
        "fixtures[2].name",
        'duplicate fixture name "A"',
    ),
    (
        "bad-goal-word-single",
        ("fixtures", 0, "goal"),
        "up",
        "fixtures[0].goal",
        'unknown goal "up"',
    ),
    (
        "channel-word-on-single",
        ("fixtures", 0, "goal"),
        "through",
        "fixtures[0].goal",
        "is a channel goal",
    ),
    (
        "bad-goal-word-channel",
        ("fixtures", 1, "goal"),
        "sideways",
        "fixtures[1].goal",
        '"through", "reverse" or [left_post, right_post]',
    ),
    (
        "bad-goal-list-entry",
        ("fixtures", 1, "goal"),
        ["left", "up"],
        "fixtures[1].goal[1]",
        'unknown goal "up"',
    ),
    (
        "goal-list-length",
        ("fixtures", 1, "goal"),
        ["left"],
        "fixtures[1].goal",
        "expected [left_post, right_post]",
    ),
    ("goal-table-unknown", ("goal",), {"Z": "left"}, "goal.Z", 'no fixture named "Z"'),
    ("goal-table-bad-word", ("goal",), {"A": "maybe"}, "goal.A", 'unknown goal "maybe"'),
    ("side-word-on-channel", ("goal",), {"B": "left"}, "goal.B", '"left" is a single\'s goal'),
    ("bad-kind", ("fixtures", 1, "kind"), "chanel", "fixtures[1].kind", 'did you mean "channel"'),
    ("gap-on-single", ("fixtures", 0, "gap"), 0.02, "fixtures[0].gap", "only channel fixtures"),
    (
        "fixed-end-off-table",
        ("fixed_end", "position"),
        [-0.6, 0.0],
        "fixed_end.position",
        "off the",
    ),
    ("heading-twice", ("fixed_end", "heading_deg"), 3.0, "fixed_end.heading_deg", "not both"),
    (
        "polyline-no-points",
        ("layout",),
        {"kind": "polyline", "points": []},
        "layout.points",
        "at least one",
    ),
    (
        "polyline-missing-points",
        ("layout",),
        {"kind": "polyline"},
        "layout.points",
        "missing required key",
    ),
    (
        "polyline-non-finite",
        ("layout",),
        {"kind": "polyline", "points": [[0.0, float("inf")]]},
        "layout.points[0]",
        "finite numbers",
    ),
    (
        "straight-with-points",
        ("layout",),
        {"kind": "straight", "points": [[0.0, 0.0]]},
        "layout.points",
        'only a "polyline"',
    ),
    ("cable-length", ("cable", "length"), 0.0, "cable.length", "must be in [0.05, 5] m"),
    ("cable-radius", ("cable", "radius"), -0.006, "cable.radius", "must be in [0.0005, 0.05] m"),
    ("cable-mass", ("cable", "mass"), 0.0, "cable.mass", "must be in [0.001, 10] kg"),
    ("cable-young", ("cable", "young"), -3e6, "cable.young", "must be in [1000, 1e+10] Pa"),
    ("cable-vertices", ("cable", "vertices"), 4, "cable.vertices", "must be in [5, 401]"),
    ("cable-poisson", ("cable", "poisson"), 0.5, "cable.poisson", "[0, 0.49]"),
    ("cable-max-tension", ("cable", "max_tension"), 0.0, "cable.max_tension", "[0.2, 1000] N"),
    (
        "channel-gap",
        ("fixtures", 1, "gap"),
        0.01,
        "fixtures[1].gap",
        "narrower than the cable diameter",
    ),
    (
        "fixture-on-cable",
        ("fixtures", 0, "position"),
        [-0.2, 0.005],
        "fixtures[0].position",
        "lies on the initial cable",
    ),
    (
        "cable-off-table",
        ("fixed_end", "heading_deg"),
        90.0,
        "layout",
        "the initial cable leaves the table",
    ),
    ("fixtures-is-a-table", ("fixtures",), {"name": "A"}, "fixtures", "array of tables"),
    ("no-fixtures", ("fixtures",), [], "fixtures", "at least one"),
    (
        "bad-texture",
        ("appearance",),
        {"table_texture": "marble"},
        "appearance.table_texture",
        'unknown value "marble"',
    ),
    (
        "light-intensity",
        ("appearance",),
        {"light_intensity": 1.5},
        "appearance.light_intensity",
        "[0, 1]",
    ),
    ("camera-fovy", ("camera",), {"fovy": 0}, "camera.fovy", "[10, 150] deg"),
    ("jitter-negative", ("jitter",), {"cable_shape": -0.01}, "jitter.cable_shape", "[0, 0.05] m"),
    ("table-size", ("table",), {"size": [1.0, -0.8]}, "table.size", "must be in [0.2, 5] m"),
    ("dot-in-name", ("fixtures", 0, "name"), "A.1", "fixtures[0].name", 'without "."'),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed_file_gives_its_message(tmp_path, case):
    _, path, value, key, phrase = case
    doc = copy.deepcopy(base_doc())
    if path[0] == "fixed_end" and path[-1] == "heading_deg" and phrase != "not both":
        del doc["fixed_end"]["heading"]
    _set(doc, path, value)
    msg = load_error(tmp_path, doc, "case.toml")
    assert msg.startswith(f"case.toml: {key}: "), msg
    assert phrase in msg, msg


def test_unknown_preset_lists_the_known_presets(tmp_path):
    doc = base_doc()
    doc["cable"]["preset"] = "rope-gren"
    msg = load_error(tmp_path, doc)
    assert "known presets: " + ", ".join(PRESETS) in msg


def test_scenario_from_dict_without_source_uses_a_placeholder_label():
    doc = base_doc()
    doc["name"] = 1
    with pytest.raises(ScenarioError, match=r"^<scenario>: name: expected a string"):
        scenario_from_dict(doc)


def test_the_full_example_in_docs_formats_md_loads(tmp_path):
    doc = Path(__file__).resolve().parents[2] / "docs" / "formats.md"
    if not doc.exists():
        pytest.skip("docs/formats.md not present")
    text = doc.read_text(encoding="utf-8")
    example = text.split("### Full example", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "example.toml"
    path.write_text(example, encoding="utf-8")
    s = load_scenario(path)
    assert s.name == "example" and s.cable.vertices == 51
    assert s.fixtures[2].goal == (-1,)  # [goal] overrides the fixture's own goal
    assert design_warnings(s) == []
