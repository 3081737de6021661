"""Bad scenario files through the commands that read them: exit 2, one line naming the key.

Each case edits the parsed default scenario (or writes raw bytes), saves it in the sandbox and
runs a command on it; the command must refuse before any physics or rendering, and leave every
file as it was.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from conftest import assert_refused, changed, run_cli, snapshot

DEFAULT = tomllib.loads(
    resources.files("cableroute").joinpath("scenario", "data", "default.toml").read_text()
)

Edit = Callable[[dict[str, Any]], None]


def put(path: str, value: Any) -> Edit:
    """Set ``a.b[0].c`` (dotted, with list indices) to ``value``."""

    def edit(doc: dict[str, Any]) -> None:
        keys: list[Any] = []
        for part in path.split("."):
            name, _, index = part.partition("[")
            keys.append(name)
            if index:
                keys.append(int(index.rstrip("]")))
        node: Any = doc
        for k in keys[:-1]:
            if isinstance(k, str) and k not in node:
                node[k] = {}
            node = node[k]
        node[keys[-1]] = value

    return edit


def many_fixtures(n: int) -> Edit:
    def edit(doc: dict[str, Any]) -> None:
        doc["fixtures"] = [
            {
                "name": f"F{i}",
                "kind": "single",
                "position": [-0.45 + 0.022 * i, -0.3],
                "goal": "left",
            }
            for i in range(n)
        ]

    return edit


def polyline(n: int) -> Edit:
    def edit(doc: dict[str, Any]) -> None:
        doc["layout"] = {
            "kind": "polyline",
            "points": [[-0.3 + 0.5 * i / n, 0.0] for i in range(n)],
        }

    return edit


def drop(key: str) -> Edit:
    return lambda doc: doc.pop(key)


# (id, edit or raw bytes, command, phrase in the one-line error)
CASES: list[tuple[str, Edit | bytes, str, str]] = [
    ("length-1e300", put("cable.length", 1e300), "plan", "cable.length: must be in [0.05, 5] m"),
    ("length-1e7", put("cable.length", 1e7), "route", "cable.length: must be in"),
    ("length-tiny", put("cable.length", 0.01), "plan", "cable.length: must be in"),
    ("radius-tiny", put("cable.radius", 1e-9), "plan", "cable.radius: must be in"),
    ("mass-1e-12", put("cable.mass", 1e-12), "plan", "cable.mass: must be in [0.001, 10] kg"),
    ("mass-huge", put("cable.mass", 1e6), "plan", "cable.mass: must be in"),
    ("young-1e30", put("cable.young", 1e30), "route", "cable.young: must be in"),
    ("young-tiny", put("cable.young", 1.0), "plan", "cable.young: must be in"),
    ("poisson-negative", put("cable.poisson", -0.1), "plan", "cable.poisson: must be in"),
    ("damping-1e6", put("cable.damping", 1e6), "plan", "cable.damping: must be in"),
    ("friction-1e9", put("cable.friction", 1e9), "plan", "cable.friction: must be in"),
    ("vertices-1e5", put("cable.vertices", 100_000), "plan", "cable.vertices: must be in"),
    ("vertices-bool", put("cable.vertices", True), "plan", "cable.vertices: expected an integer"),
    ("color-2", put("cable.color", [2.0, 0.0, 0.0]), "plan", "cable.color: must be in [0, 1]"),
    ("table-1e6", put("table.size", [1e6, 1e6]), "plan", "table.size: must be in"),
    ("heading-1e300", put("fixed_end.heading", 1e300), "plan", "fixed_end.heading: must be in"),
    ("post-height-1e6", put("fixtures[0].post_height", 1e6), "scene", "post_height: must be in"),
    ("post-radius-neg", put("fixtures[2].post_radius", -0.01), "plan", "post_radius: must be in"),
    ("gap-50", put("fixtures[1].gap", 50.0), "plan", "fixtures[1].gap: must be in"),
    ("yaw-1e9", put("fixtures[1].yaw_deg", 1e9), "plan", "fixtures[1].yaw: must be in"),
    ("fixtures-41", many_fixtures(41), "plan", "fixtures: 41 fixtures; at most 40"),
    ("polyline-2000", polyline(2000), "plan", "layout.points: 2000 points; at most 1000"),
    ("camera-30000", put("camera", {"width": 30000, "height": 30000}), "scene", "camera.width"),
    ("camera-width-float", put("camera", {"width": 640.5}), "scene", "expected an integer"),
    ("camera-fovy-179", put("camera", {"fovy": 179.9}), "scene", "camera.fovy: must be in"),
    ("camera-below-table", put("camera", {"position": [0, 0, -1.0]}), "scene", "position[2]"),
    (
        "camera-below-posts",
        lambda d: (
            put("fixtures[0].post_height", 0.5)(d),
            put("camera", {"position": [0, 0, 0.55]})(d),
        ),
        "scene",
        "above the highest post top",
    ),
    ("camera-inf", put("camera", {"target": [0, 0, math.inf]}), "scene", "finite numbers"),
    ("light-up", put("appearance", {"light_direction": [0, 0, 1]}), "plan", "must point down"),
    ("light-zero", put("appearance", {"light_direction": [0, 0, 0]}), "plan", "must point down"),
    ("light-nan", put("appearance", {"light_intensity": math.nan}), "plan", "finite number"),
    ("table-rgb-neg", put("appearance", {"table_rgb": [-1, 0, 0]}), "plan", "table_rgb: must be"),
    ("jitter-10", put("jitter", {"cable_shape": 10.0}), "plan", "jitter.cable_shape: must be in"),
    ("position-string", put("fixtures[0].position", "here"), "plan", "expected [x, y] numbers"),
    ("format-version-2", put("format_version", 2), "plan", "unsupported version 2"),
    ("no-format-version", drop("format_version"), "plan", "format_version: missing"),
    ("not-toml", b"this is = not [toml\n", "plan", "not valid TOML"),
    ("not-utf8", b"\xff\xfe\x00binary", "plan", "not UTF-8 text"),
    ("empty-file", b"", "plan", "format_version: missing"),
    ("name-xml", put("name", 'x"><geom name="evil"/>'), "plan", "name: must not hold"),
    ("fixture-name-nul", put("fixtures[0].name", "A\x00"), "plan", "must not hold '\\x00'"),
    ("name-long", put("name", "n" * 100), "plan", "name: at most 64 characters"),
    ("name-empty", put("name", ""), "plan", "name: must not be empty"),
    ("fixture-name-blank", put("fixtures[0].name", "  "), "plan", "must not be empty"),
    ("position-huge", put("fixtures[0].position", [1e300, 0.0]), "plan", "post A at (1e+300, 0)"),
    ("deep-toml", b"x = " + b"[" * 50_000 + b"]" * 50_000 + b"\n", "plan", "nested too deeply"),
    ("eval-scenario", put("cable.length", 1e7), "eval", "cable.length: must be in"),
    ("record-scenario", put("cable.young", 1e30), "record", "cable.young: must be in"),
]


def _command(cmd: str, path: Path, root: Path) -> list[str]:
    return {
        "plan": ["plan", path],
        "scene": ["scene", path, "--out", root / "out" / "scene.png"],
        "route": ["route", path, "--policy", "rule", "--json", root / "out" / "ep.json"],
        "eval": [
            "eval",
            "custom",
            "--scenarios",
            path,
            "--policy",
            "rule",
            "--trials",
            "1",
            "--backend",
            "inline",
            "--no-progress",
            "--out",
            root / "out" / "eval",
        ],
        "record": ["record", root / "out" / "rec", "--sim", path, "--frames", "1"],
    }[cmd]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_is_refused(case, sandbox, capsys):
    name, edit, cmd, phrase = case
    path = sandbox / f"{name}.toml"
    if isinstance(edit, bytes):
        path.write_bytes(edit)
    else:
        doc = copy.deepcopy(DEFAULT)
        edit(doc)
        path.write_text(tomli_w.dumps(doc))
    before = snapshot(sandbox)
    result = run_cli(_command(cmd, path, sandbox), capsys)
    assert_refused(result, phrase)
    assert f"{name}.toml" in result.err_lines[0]
    assert changed(before, snapshot(sandbox), allowed=()) == []


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["plan", "nope.toml"], "cannot read"),
        (["plan", "no-such-scenario"], "unknown scenario"),
        (["plan", "."], "unknown scenario"),
        (["plan", "./"], "Is a directory"),
        (["plan", "gen: 3"], "expected gen:<integer seed>"),
        (["plan", "gen:1_0"], "expected gen:<integer seed>"),
        (["plan", "hard:+5"], "expected hard:<integer seed>"),
        (["plan", "gen:\u0663"], "expected gen:<integer seed>"),
    ],
    ids=[
        "missing-file",
        "unknown-name",
        "dot",
        "a-folder",
        "gen-space",
        "gen-underscore",
        "hard-plus",
        "gen-arabic-digit",
    ],
)
def test_missing_scenarios_are_refused(argv, phrase, sandbox, capsys):
    assert_refused(run_cli(argv, capsys), phrase)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX named pipes")
def test_a_named_pipe_is_refused_not_read(sandbox, capsys):
    """Reading a FIFO blocks until a writer comes: it is refused before it is opened."""
    os.mkfifo(sandbox / "pipe.toml")
    assert_refused(run_cli(["plan", "pipe.toml"], capsys), "is not a regular file")


def test_every_range_is_documented_and_shipped_scenarios_fit():
    """docs/formats.md lists every range as validate.RANGES states it; the shipped and the
    generated scenarios lie inside them."""
    from cableroute.scenario.generate import generate_scenario
    from cableroute.scenario.io import list_scenarios, load_scenario
    from cableroute.scenario.validate import RANGES, check_ranges

    docs = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    for r in RANGES:
        row = f"| `{r.key}` | {r.low:g} | {r.high:g} |"
        assert row in docs, row
    for name in list_scenarios():
        check_ranges(load_scenario(name))
    for seed in range(3):
        check_ranges(generate_scenario(seed))
