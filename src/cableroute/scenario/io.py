"""Scenario files: read (TOML, ``format_version = 1``), write, find the shipped ones."""

from __future__ import annotations

import contextlib
import difflib
import os
import tomllib
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from cableroute.core.errors import ScenarioError
from cableroute.core.types import SIGN_WORDS
from cableroute.scenario._reader import _is_number, _Reader, _show
from cableroute.scenario.cables import PRESETS, CableSpec
from cableroute.scenario.model import (
    CHANNEL_GOAL_WORDS,
    FORMAT_VERSION,
    TEXTURES,
    Appearance,
    CameraSpec,
    FixtureSpec,
    Jitter,
    Layout,
    Scenario,
)
from cableroute.scenario.validate import check_types, validate_scenario

_TOP_KEYS = (
    "format_version",
    "name",
    "description",
    "cable",
    "fixed_end",
    "layout",
    "fixtures",
    "goal",
    "camera",
    "appearance",
    "jitter",
    "table",
)
_TOP_REQUIRED = ("format_version", "name", "cable", "fixed_end", "fixtures")
_CABLE_FIELDS = (
    "length",
    "radius",
    "mass",
    "young",
    "poisson",
    "damping",
    "friction",
    "color",
    "vertices",
    "max_tension",
)
_CABLE_CUSTOM_REQUIRED = ("length", "radius", "mass", "young")
_FIXTURE_KEYS = (
    "name",
    "kind",
    "position",
    "goal",
    "yaw",
    "yaw_deg",
    "gap",
    "post_radius",
    "post_height",
)
_CHANNEL_ONLY = ("yaw", "yaw_deg", "gap")


def _read_cable(rd: _Reader, value: Any) -> CableSpec:
    tab = rd.table(value, "cable", ("preset", "name", *_CABLE_FIELDS))
    if "preset" in tab:
        preset = rd.string(tab["preset"], "cable.preset")
        if preset not in PRESETS:
            close = difflib.get_close_matches(preset, list(PRESETS), n=1, cutoff=0.6)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            raise rd.error(
                "cable.preset",
                f"unknown preset {_show(preset)}{hint}; known presets: " + ", ".join(PRESETS),
            )
        base = PRESETS[preset]
    else:
        for k in _CABLE_CUSTOM_REQUIRED:
            if k not in tab:
                raise rd.error(
                    f"cable.{k}", 'missing required key (give it, or use preset = "...")'
                )
        base = CableSpec("custom")
    changes: dict[str, Any] = {}
    if "name" in tab:
        changes["name"] = rd.string(tab["name"], "cable.name")
    for k in _CABLE_FIELDS:
        if k not in tab:
            continue
        if k == "color":
            changes[k] = rd.vector(tab[k], "cable.color", 3, "[r, g, b]")
        elif k == "vertices":
            changes[k] = rd.integer(tab[k], "cable.vertices")
        else:
            changes[k] = rd.number(tab[k], f"cable.{k}")
    return replace(base, **changes)


def _read_side(rd: _Reader, value: Any, key: str) -> int:
    if isinstance(value, str) and value.strip().lower() in SIGN_WORDS:
        return SIGN_WORDS[value.strip().lower()]
    if _is_number(value) and value in (1, -1):
        return int(value)
    raise rd.error(key, f'unknown goal {_show(value)}; expected "left" or "right" (or +1 / -1)')


def _read_goal(rd: _Reader, value: Any, key: str, kind: str) -> tuple[int, ...]:
    if kind == "single":
        if isinstance(value, str) and value.strip().lower() in CHANNEL_GOAL_WORDS:
            raise rd.error(
                key,
                f'{_show(value)} is a channel goal; a single takes "left" or "right" (or +1 / -1)',
            )
        return (_read_side(rd, value, key),)
    if isinstance(value, str) and value.strip().lower() in CHANNEL_GOAL_WORDS:
        return CHANNEL_GOAL_WORDS[value.strip().lower()]
    if isinstance(value, str) and value.strip().lower() in SIGN_WORDS:
        raise rd.error(
            key,
            f'{_show(value)} is a single\'s goal; a channel takes "through", "reverse" or '
            "[left_post, right_post]",
        )
    if isinstance(value, list):
        if len(value) != 2:
            raise rd.error(key, f"expected [left_post, right_post], got {_show(value)}")
        return tuple(_read_side(rd, v, f"{key}[{i}]") for i, v in enumerate(value))
    raise rd.error(
        key,
        f'unknown goal {_show(value)}; a channel takes "through", "reverse" or [left_post, right_post] '
        'with "left"/"right" each',
    )


def _read_fixture(rd: _Reader, value: Any, key: str, goal_override: Any) -> FixtureSpec:
    tab = rd.table(value, key, _FIXTURE_KEYS, ("name", "kind", "position"))
    name = rd.string(tab["name"], f"{key}.name")
    kind = rd.string(tab["kind"], f"{key}.kind", ("single", "channel"))
    position = rd.vector(tab["position"], f"{key}.position", 2, "[x, y]")
    if kind == "single":
        for k in _CHANNEL_ONLY:
            if k in tab:
                raise rd.error(f"{key}.{k}", f'only channel fixtures have "{k}"')
    if goal_override is not None:
        goal = _read_goal(rd, goal_override, f"goal.{name}", kind)
    elif "goal" in tab:
        goal = _read_goal(rd, tab["goal"], f"{key}.goal", kind)
    elif kind == "channel":
        goal = CHANNEL_GOAL_WORDS["through"]
    else:
        raise rd.error(f"{key}.goal", "missing required key (give it here or in the [goal] table)")
    extra: dict[str, Any] = {}
    if kind == "channel":
        extra["yaw"] = rd.angle(tab, key, "yaw", 0.0)
        if "gap" in tab:
            extra["gap"] = rd.number(tab["gap"], f"{key}.gap")
    for k in ("post_radius", "post_height"):
        if k in tab:
            extra[k] = rd.number(tab[k], f"{key}.{k}")
    return FixtureSpec(name=name, kind=kind, position=position, goal=goal, **extra)  # type: ignore[arg-type]


def scenario_from_dict(data: dict[str, Any], source: str | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML (see ``docs/formats.md``).

    Args:
        data: the parsed file, as :func:`tomllib.load` returns it.
        source: file it came from; its base name prefixes every error message.

    Returns:
        The validated scenario (``source`` recorded).

    Raises:
        ScenarioError: one line naming the file and the key at fault.
    """
    rd = _Reader(Path(str(source)).name if source else "<scenario>")
    if not isinstance(data, dict):
        raise rd.error("", f"expected a table at the top level, got {_show(data)}")
    if "format_version" not in data:
        raise rd.error(
            "format_version",
            f"missing required key (this cableroute reads version {FORMAT_VERSION})",
        )
    version = rd.integer(data["format_version"], "format_version")
    if version != FORMAT_VERSION:
        raise rd.error(
            "format_version",
            f"unsupported version {version}; this cableroute reads version {FORMAT_VERSION}",
        )
    rd.table(data, "", _TOP_KEYS, _TOP_REQUIRED)

    name = rd.string(data["name"], "name")
    description = rd.string(data.get("description", ""), "description")
    cable = _read_cable(rd, data["cable"])

    fe = rd.table(
        data["fixed_end"], "fixed_end", ("position", "heading", "heading_deg"), ("position",)
    )
    fx, fy = rd.vector(fe["position"], "fixed_end.position", 2, "[x, y]")
    heading = rd.angle(fe, "fixed_end", "heading", 0.0)

    layout = Layout()
    if "layout" in data:
        lt = rd.table(data["layout"], "layout", ("kind", "points"))
        kind = rd.string(lt.get("kind", "straight"), "layout.kind", ("straight", "polyline"))
        if kind == "straight":
            if "points" in lt:
                raise rd.error("layout.points", 'only a "polyline" layout has points')
        else:
            if "points" not in lt:
                raise rd.error(
                    "layout.points", 'missing required key (a "polyline" layout needs points)'
                )
            raw = lt["points"]
            if not isinstance(raw, list) or not raw:
                raise rd.error(
                    "layout.points", f"expected a list of at least one [x, y], got {_show(raw)}"
                )
            pts = tuple(rd.vector(p, f"layout.points[{i}]", 2, "[x, y]") for i, p in enumerate(raw))
            layout = Layout("polyline", pts)  # type: ignore[arg-type]

    goals: dict[str, Any] = {}
    if "goal" in data:
        goals = rd.table(
            data["goal"], "goal", tuple(data["goal"]) if isinstance(data["goal"], dict) else ()
        )
    raw_fixtures = data["fixtures"]
    if isinstance(raw_fixtures, dict):
        raise rd.error(
            "fixtures",
            "expected an array of tables ([[fixtures]]), got a single table ([fixtures])",
        )
    if not isinstance(raw_fixtures, list) or not raw_fixtures:
        raise rd.error(
            "fixtures", f"expected at least one [[fixtures]] table, got {_show(raw_fixtures)}"
        )
    names = [f.get("name") for f in raw_fixtures if isinstance(f, dict)]
    for gname in goals:
        if gname not in names:
            close = difflib.get_close_matches(
                gname, [n for n in names if isinstance(n, str)], n=1, cutoff=0.6
            )
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            known = ", ".join(str(n) for n in names)
            raise rd.error(
                f"goal.{gname}", f"no fixture named {_show(gname)}{hint}; fixtures are {known}"
            )
    fixtures = tuple(
        _read_fixture(
            rd, f, f"fixtures[{i}]", goals.get(f.get("name")) if isinstance(f, dict) else None
        )
        for i, f in enumerate(raw_fixtures)
    )

    camera = CameraSpec()
    if "camera" in data:
        ct = rd.table(data["camera"], "camera", tuple(f.name for f in fields(CameraSpec)))
        cam: dict[str, Any] = {}
        for k in ("position", "target"):
            if k in ct:
                cam[k] = rd.vector(ct[k], f"camera.{k}", 3, "[x, y, z]")
        for k in ("width", "height"):
            if k in ct:
                cam[k] = rd.integer(ct[k], f"camera.{k}")
        if "fovy" in ct:
            cam["fovy"] = rd.number(ct["fovy"], "camera.fovy")
        if "depth_noise" in ct:
            cam["depth_noise"] = rd.boolean(ct["depth_noise"], "camera.depth_noise")
        camera = CameraSpec(**cam)

    appearance = Appearance()
    if "appearance" in data:
        at = rd.table(data["appearance"], "appearance", tuple(f.name for f in fields(Appearance)))
        app: dict[str, Any] = {}
        for k in ("table_rgb", "texture_rgb2", "background_rgb"):
            if k in at:
                app[k] = rd.vector(at[k], f"appearance.{k}", 3, "[r, g, b]")
        if "light_direction" in at:
            app["light_direction"] = rd.vector(
                at["light_direction"], "appearance.light_direction", 3, "[x, y, z]"
            )
        if "table_texture" in at:
            app["table_texture"] = rd.string(
                at["table_texture"], "appearance.table_texture", TEXTURES
            )
        if "light_intensity" in at:
            app["light_intensity"] = rd.number(at["light_intensity"], "appearance.light_intensity")
        appearance = Appearance(**app)

    jitter = Jitter()
    if "jitter" in data:
        jt = rd.table(data["jitter"], "jitter", tuple(f.name for f in fields(Jitter)))
        jitter = Jitter(**{k: rd.number(v, f"jitter.{k}") for k, v in jt.items()})

    table_size = (1.0, 0.8)
    if "table" in data:
        tt = rd.table(data["table"], "table", ("size",))
        if "size" in tt:
            table_size = rd.vector(tt["size"], "table.size", 2, "[x, y]")  # type: ignore[assignment]

    scenario = Scenario(
        name=name,
        cable=cable,
        fixed_end=(fx, fy, heading),
        fixtures=fixtures,
        layout=layout,
        camera=camera,
        appearance=appearance,
        jitter=jitter,
        table_size=table_size,
        description=description,
        source=source if source is None or isinstance(source, str | os.PathLike) else str(source),
    )
    validate_scenario(scenario)
    return scenario


def _shipped() -> Any:
    return resources.files("cableroute").joinpath("scenario", "data")


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with cableroute (sorted)."""
    return sorted(p.name[: -len(".toml")] for p in _shipped().iterdir() if p.name.endswith(".toml"))


def _parse(text: bytes, label: str, source: str) -> Scenario:
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{label}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: not valid TOML: nested too deeply") from None
    return scenario_from_dict(data, source=source)


GENERATED_PREFIX = "gen:"
"""Scenario name prefix of a generated scenario: ``gen:<seed>``."""

HARD_PREFIX = "hard:"
"""Scenario name prefix of a generated hard scenario: ``hard:<seed>``."""


def generated_seed(name: str, prefix: str) -> int:
    """The generator seed of a generated scenario's name (``gen:12`` -> 12).

    Raises:
        ScenarioError: the part after ``prefix`` is not an integer >= 0.
    """
    text = name[len(prefix) :]
    if text.startswith("-") and text[1:].isascii() and text[1:].isdigit():
        raise ScenarioError(f"bad generated scenario {name!r}: the seed must be >= 0")
    if not (text.isascii() and text.isdigit()):  # int() would take " 3", "1_0", "+3"
        raise ScenarioError(f"bad generated scenario {name!r}: expected {prefix}<integer seed>")
    return int(text)


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario from a ``.toml`` file, by the name of a shipped scenario, or generated.

    Args:
        path_or_name: a path (``Path``, or a string ending in ``.toml`` or containing a path
            separator), a shipped name such as ``"default"`` or ``"paper-1"``
            (:func:`list_scenarios`), ``"gen:<seed>"`` (a generated scenario, the ``random``
            suite's 2-6 fixtures) or ``"hard:<seed>"`` (a generated hard scenario).

    Returns:
        The validated scenario; ``source`` is the file it was read from (generated: None).

    Raises:
        ScenarioError: unknown name, unreadable file, or invalid content (one line naming the
            file and key).
    """
    text = str(path_or_name)
    if not isinstance(path_or_name, Path) and text.startswith((HARD_PREFIX, GENERATED_PREFIX)):
        from cableroute.scenario.generate import generate_scenario
        from cableroute.scenario.hard import generate_hard_scenario

        if text.startswith(HARD_PREFIX):
            return generate_hard_scenario(generated_seed(text, HARD_PREFIX))
        return generate_scenario(generated_seed(text, GENERATED_PREFIX))
    if isinstance(path_or_name, Path) or text.endswith(".toml") or "/" in text or "\\" in text:
        path = Path(path_or_name)
        if "\0" in str(path):
            raise ScenarioError(f"{str(path)!r}: a path cannot hold a NUL character")
        if path.exists() and not path.is_file() and not path.is_dir():
            raise ScenarioError(f"{path.name}: {str(path)!r} is not a regular file")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ScenarioError(f"{path.name}: cannot read {str(path)!r}: {exc.strerror}") from None
        return _parse(raw, path.name, str(path))
    known = list_scenarios()
    if text not in known:
        close = difflib.get_close_matches(text, known, n=1, cutoff=0.6)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        raise ScenarioError(
            f"unknown scenario {text!r}{hint}; shipped scenarios: {', '.join(known)} "
            f"(or {GENERATED_PREFIX}<seed>, {HARD_PREFIX}<seed>, or a path to a .toml file)"
        )
    res = _shipped().joinpath(f"{text}.toml")
    return _parse(res.read_bytes(), f"{text}.toml", str(res))


# ------------------------------------------------------------------------------- writing


def _goal_value(f: FixtureSpec) -> str | list[str]:
    words = {1: "left", -1: "right"}
    if f.kind == "single":
        return words[f.goal[0]]
    for word, goal in CHANNEL_GOAL_WORDS.items():
        if tuple(f.goal) == goal:
            return word
    return [words[g] for g in f.goal]


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The TOML document (as a dict) that :func:`scenario_from_dict` reads back to ``s``.

    Every section is written in full so that a saved file keeps its meaning if defaults change.
    A cable equal to a preset is written as ``preset = "<name>"``; one derived from a preset
    as the preset plus the fields that differ; any other as a full custom cable.

    Raises:
        ScenarioError: ``s`` is not a :class:`Scenario`, or a field has the wrong type.
    """
    check_types(s)
    cab = s.cable
    cable: dict[str, Any] = {}
    if cab.name in PRESETS:
        cable["preset"] = cab.name
        base = PRESETS[cab.name]
    else:
        cable["name"] = cab.name
        base = None
    for k in _CABLE_FIELDS:
        v = getattr(cab, k)
        if v is not None and (base is None or getattr(base, k) != v):
            cable[k] = list(v) if isinstance(v, tuple) else v

    fixtures = []
    for f in s.fixtures:
        d: dict[str, Any] = {
            "name": f.name,
            "kind": f.kind,
            "position": list(f.position),
            "goal": _goal_value(f),
        }
        if f.kind == "channel":
            d["yaw"] = f.yaw
            d["gap"] = f.gap
        d["post_radius"] = f.post_radius
        d["post_height"] = f.post_height
        fixtures.append(d)

    layout: dict[str, Any] = {"kind": s.layout.kind}
    if s.layout.kind == "polyline":
        layout["points"] = [list(p) for p in s.layout.points]

    def plain(obj: Any) -> dict[str, Any]:
        return {
            f.name: list(v) if isinstance(v := getattr(obj, f.name), tuple) else v
            for f in fields(obj)
        }

    return {
        "format_version": FORMAT_VERSION,
        "name": s.name,
        "description": s.description,
        "cable": cable,
        "fixed_end": {"position": [s.fixed_end[0], s.fixed_end[1]], "heading": s.fixed_end[2]},
        "layout": layout,
        "table": {"size": list(s.table_size)},
        "camera": plain(s.camera),
        "appearance": plain(s.appearance),
        "jitter": plain(s.jitter),
        "fixtures": fixtures,
    }


def save_scenario(s: Scenario, path: str | Path) -> Path:
    """Write ``s`` as a TOML scenario file that :func:`load_scenario` reads back equal.

    Args:
        s: the scenario (validated before writing).
        path: destination file; parent folders are created.

    Returns:
        The path written.

    Raises:
        ScenarioError: the scenario is invalid, or the file cannot be written (a folder, a
            path under a file, no permission); an existing file is then left as it was.
    """
    import tomli_w

    validate_scenario(s)
    path = Path(path)
    header = (
        f"# cableroute scenario {s.name!r} (written by cableroute.scenario.model.save_scenario)\n"
    )
    text = header + tomli_w.dumps(scenario_to_dict(s))
    if "\0" in str(path):
        raise ScenarioError(f"{str(path)!r}: a path cannot hold a NUL character")
    if path.is_dir():
        raise ScenarioError(f"{path.name}: cannot write {str(path)!r}: it is a folder")
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise ScenarioError(
            f"{path.name}: cannot write {str(path)!r}: {exc.strerror or exc}"
        ) from None
    return path
