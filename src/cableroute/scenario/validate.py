"""Scenario validation: hard errors (values, geometry) and soft design rules."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import ScenarioError
from cableroute.core.geometry import polyline_lengths, resample_polyline
from cableroute.scenario._reader import _Reader, _show
from cableroute.scenario.model import TEXTURES, Scenario, _extend_to_length, point_polyline_distance


@dataclass(frozen=True)
class FieldRange:
    """The physical range of one numeric scenario field (both bounds included).

    Attributes:
        key: the field as written in a scenario file (``fixtures[].post_height`` for each
            fixture's; ``camera.position[2]`` for one component of a vector).
        low, high: the bounds, in ``unit``.
        unit: unit of the bounds (``""``: none).
        why: what the bounds keep out (for ``docs/formats.md``).
    """

    key: str
    low: float
    high: float
    unit: str = ""
    why: str = ""

    def describe(self) -> str:
        """``[low, high] unit`` as an error message shows it."""
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.low:g}, {self.high:g}]{unit}"


_TURN = 2.0 * math.pi

RANGES: tuple[FieldRange, ...] = (
    FieldRange("cable.length", 0.05, 5.0, "m", "a cable that fits a bench; memory grows with it"),
    FieldRange("cable.radius", 0.0005, 0.05, "m", "0.5 mm wire to a 10 cm hose"),
    FieldRange("cable.mass", 1e-3, 10.0, "kg", "MuJoCo needs a vertex mass well above 1e-15 kg"),
    FieldRange(
        "cable.young", 1e3, 1e10, "Pa", "soft rubber to stiff plastic; stiffer stalls the solver"
    ),
    FieldRange("cable.poisson", 0.0, 0.49, "", "isotropic materials (0.5 is incompressible)"),
    FieldRange("cable.damping", 0.0, 1.0, "s", "Rayleigh damping of the rod"),
    FieldRange("cable.friction", 0.0, 5.0, "", "sliding friction coefficient"),
    FieldRange("cable.vertices", 5, 401, "", "simulated resolution; time grows with it"),
    FieldRange("cable.max_tension", 0.2, 1000.0, "N", "the robots' pulling force on the cable"),
    FieldRange("cable.color", 0.0, 1.0, "", "each RGB channel"),
    FieldRange("table.size", 0.2, 5.0, "m", "each side of the table top"),
    FieldRange("fixed_end.heading", -_TURN, _TURN, "rad", "one turn either way (+-360 deg)"),
    FieldRange("layout.points", 1, 1000, "points", "way-points of a polyline layout"),
    FieldRange("fixtures", 0, 40, "fixtures", "the planner's search grows with the fixture points"),
    FieldRange("fixtures[].yaw", -_TURN, _TURN, "rad", "one turn either way (+-360 deg)"),
    FieldRange("fixtures[].gap", 0.0, 0.3, "m", "and at least the cable's diameter"),
    FieldRange("fixtures[].post_radius", 0.002, 0.05, "m", "a pin to a 10 cm post"),
    FieldRange("fixtures[].post_height", 0.005, 0.5, "m", "and below the camera"),
    FieldRange("camera.width", 16, 4096, "px", "the offscreen framebuffer"),
    FieldRange("camera.height", 16, 4096, "px", "the offscreen framebuffer"),
    FieldRange("camera.fovy", 10.0, 150.0, "deg", "vertical field of view"),
    FieldRange("camera.position[0]", -5.0, 5.0, "m", ""),
    FieldRange("camera.position[1]", -5.0, 5.0, "m", ""),
    FieldRange("camera.position[2]", 0.1, 5.0, "m", "above the table top, inside the depth range"),
    FieldRange("camera.target[0]", -5.0, 5.0, "m", ""),
    FieldRange("camera.target[1]", -5.0, 5.0, "m", ""),
    FieldRange("camera.target[2]", -1.0, 5.0, "m", ""),
    FieldRange("appearance.table_rgb", 0.0, 1.0, "", "each RGB channel"),
    FieldRange("appearance.texture_rgb2", 0.0, 1.0, "", "each RGB channel"),
    FieldRange("appearance.background_rgb", 0.0, 1.0, "", "each RGB channel"),
    FieldRange("appearance.light_intensity", 0.0, 1.0, "", ""),
    FieldRange(
        "appearance.light_direction[2]",
        -1.0,
        -0.05,
        "",
        "z of the unit direction: the light points down",
    ),
    FieldRange("jitter.cable_shape", 0.0, 0.05, "m", "std of the initial cable's bend"),
    FieldRange("jitter.fixture_position", 0.0, 0.05, "m", "std of the fixtures' shift"),
    FieldRange("jitter.cable_heading", 0.0, 0.5, "rad", "std of the clamp's heading"),
)
"""Every numeric scenario field's physical range, checked first by :func:`validate_scenario`
(listed in ``docs/formats.md``)."""

_RANGE = {r.key: r for r in RANGES}


def _range_values(s: Scenario) -> list[tuple[str, str, float]]:
    """(range key, key to report, value) of every ranged field of ``s``."""
    c, cam, ap, jt = s.cable, s.camera, s.appearance, s.jitter
    out: list[tuple[str, str, float]] = [
        (f"cable.{k}", f"cable.{k}", getattr(c, k))
        for k in ("length", "radius", "mass", "young", "poisson", "damping", "friction")
    ]
    out.append(("cable.vertices", "cable.vertices", c.vertices))
    if c.max_tension is not None:
        out.append(("cable.max_tension", "cable.max_tension", c.max_tension))
    out += [("cable.color", "cable.color", v) for v in c.color]
    out += [("table.size", "table.size", v) for v in s.table_size]
    out.append(("fixed_end.heading", "fixed_end.heading", s.fixed_end[2]))
    if s.layout.kind == "polyline":
        out.append(("layout.points", "layout.points", len(s.layout.points)))
    out.append(("fixtures", "fixtures", len(s.fixtures)))
    for i, f in enumerate(s.fixtures):
        keys = ("post_radius", "post_height") + (("yaw", "gap") if f.kind == "channel" else ())
        out += [(f"fixtures[].{k}", f"fixtures[{i}].{k}", getattr(f, k)) for k in keys]
    out += [
        ("camera.width", "camera.width", cam.width),
        ("camera.height", "camera.height", cam.height),
    ]
    out.append(("camera.fovy", "camera.fovy", cam.fovy))
    for k in ("position", "target"):
        out += [(f"camera.{k}[{j}]", f"camera.{k}[{j}]", v) for j, v in enumerate(getattr(cam, k))]
    for k in ("table_rgb", "texture_rgb2", "background_rgb"):
        out += [(f"appearance.{k}", f"appearance.{k}", v) for v in getattr(ap, k)]
    out.append(("appearance.light_intensity", "appearance.light_intensity", ap.light_intensity))
    d = np.asarray(ap.light_direction, dtype=float)
    norm = float(np.linalg.norm(d)) if np.all(np.isfinite(d)) else 0.0
    z = float(d[2] / norm) if norm > 1e-9 else math.nan
    out.append(("appearance.light_direction[2]", "appearance.light_direction", z))
    out += [
        (f"jitter.{k}", f"jitter.{k}", getattr(jt, k))
        for k in ("cable_shape", "fixture_position", "cable_heading")
    ]
    return out


def check_ranges(s: Scenario) -> None:
    """Check every numeric field against :data:`RANGES` (before any geometry is computed, so
    that an absurd value cannot allocate or loop).

    Raises:
        ScenarioError: one line naming the file (or scenario), the key, the range and the value.
    """
    rd = _Reader(_label(s))
    for name, key, value in _range_values(s):
        r = _RANGE[name]
        ok = (
            isinstance(value, numbers.Real)
            and not isinstance(value, bool)
            and r.low <= value <= r.high
        )
        if ok:
            continue
        if name == "appearance.light_direction[2]":
            raise rd.error(
                key,
                "must point down (its unit vector's z in [-1, -0.05]), got "
                + _show(list(s.appearance.light_direction)),
            )
        if name in ("layout.points", "fixtures"):
            bound = f"at most {r.high:g}" if value > r.high else f"at least {r.low:g}"
            raise rd.error(key, f"{value} {r.unit}; {bound}")
        raise rd.error(key, f"must be in {r.describe()}, got {_show(value)}")
    top = max((f.post_height for f in s.fixtures), default=0.0)
    if s.camera.position[2] < top + 0.1:
        raise rd.error(
            "camera.position",
            f"the camera (z = {s.camera.position[2]:g} m) must be at least 0.1 m above the "
            f"highest post top ({top:g} m)",
        )


POST_CLEARANCE = 0.005
"""Minimum free space between the surfaces of two posts of different fixtures, m."""

DESIGN_CABLE_CLEARANCE = 0.01
"""Design rule: free space between a post and the initial cable, m (see :func:`design_warnings`)."""

DESIGN_ROUTE_FRACTION = 0.85
"""Design rule: the nominal goal route must be shorter than this fraction of the cable length."""


def _label(s: Scenario) -> str:
    return Path(s.source).name if s.source else s.name or "<scenario>"


NAME_FORBIDDEN = set("\"<>&'\\")
"""Characters a scenario or fixture name may not hold (names go into the MuJoCo scene's XML)."""

MAX_NAME_LENGTH = 64


def _check_name(rd: _Reader, key: str, name: str) -> None:
    if not name.strip():
        raise rd.error(key, f"must not be empty: {_show(name)}")
    bad = sorted({c for c in name if c in NAME_FORBIDDEN or not c.isprintable()})
    if bad or len(name) > MAX_NAME_LENGTH:
        why = (
            f"must not hold {' '.join(repr(c) for c in bad)}"
            if bad
            else f"at most {MAX_NAME_LENGTH} characters, got {len(name)}"
        )
        raise rd.error(key, f"{why}: {_show(name)}")


def check_types(s: object) -> None:
    """Refuse a ``Scenario`` built in Python with a wrong type in a field (which every later
    check would meet as an AttributeError), or an object that is not a ``Scenario``.

    Raises:
        ScenarioError: naming the field and the type found.
    """
    from cableroute.scenario.cables import CableSpec
    from cableroute.scenario.model import Appearance, CameraSpec, FixtureSpec, Jitter, Layout

    if not isinstance(s, Scenario):
        raise ScenarioError(f"<scenario>: expected a Scenario, got {type(s).__name__}")
    try:
        rd = _Reader(_label(s) if isinstance(s.name, str) else "<scenario>")
    except TypeError:  # a source that is not a path
        rd = _Reader("<scenario>")
    for key, kind in (
        ("name", str),
        ("description", str),
        ("cable", CableSpec),
        ("layout", Layout),
        ("camera", CameraSpec),
        ("appearance", Appearance),
        ("jitter", Jitter),
    ):
        value = getattr(s, key)
        if not isinstance(value, kind):
            raise rd.error(key, f"expected a {kind.__name__}, got {type(value).__name__}")
    if not isinstance(s.fixtures, tuple | list):
        raise rd.error(
            "fixtures", f"expected a tuple of FixtureSpec, got {type(s.fixtures).__name__}"
        )
    for i, f in enumerate(s.fixtures):
        if not isinstance(f, FixtureSpec):
            raise rd.error(f"fixtures[{i}]", f"expected a FixtureSpec, got {type(f).__name__}")


def validate_scenario(s: Scenario) -> None:
    """Check the values and the geometry of a scenario (hard errors only).

    Checks: every numeric field within its physical range (:data:`RANGES`, first); the cable's
    edges longer than its diameter; fixed end and initial cable on the table; fixture names
    unique (and free of ``.``); goals in {+1, -1} with one entry per post; channel gap at least
    the cable diameter; every post fully on the table; posts of different fixtures not closer
    than their radii plus :data:`POST_CLEARANCE`; no post under the initial cable; the camera
    above the posts and not at its target. Softer design rules are in :func:`design_warnings`.

    Raises:
        ScenarioError: one line naming the file (or scenario) and the key at fault.
    """
    check_types(s)
    check_ranges(s)
    rd = _Reader(_label(s))
    c = s.cable
    if c.edge_length <= 2.0 * c.radius:
        most = int(c.length / (2.0 * c.radius))  # edges; MuJoCo needs spacing > diameter
        raise rd.error(
            "cable.vertices",
            f"{c.vertices} vertices make edges ({c.edge_length * 1000:.1f} mm) no longer than the "
            f"cable's diameter ({2000 * c.radius:.1f} mm); use at most {most} vertices",
        )
    if c.radius * 2 >= c.length:
        raise rd.error(
            "cable.radius",
            f"diameter {2 * c.radius:g} m must be far below the length {c.length:g} m",
        )

    tx, ty = s.table_size
    hx, hy = tx / 2.0, ty / 2.0
    x0, y0, heading = s.fixed_end
    if not all(math.isfinite(v) for v in s.fixed_end):
        raise rd.error("fixed_end", f"expected finite numbers, got {_show(list(s.fixed_end))}")
    if abs(x0) > hx or abs(y0) > hy:
        raise rd.error(
            "fixed_end.position",
            f"({x0:g}, {y0:g}) is off the {tx:g} x {ty:g} m table (|x| <= {hx:g}, |y| <= {hy:g})",
        )
    if s.layout.kind not in ("straight", "polyline"):
        raise rd.error(
            "layout.kind", f'expected "straight" or "polyline", got {_show(s.layout.kind)}'
        )
    if s.layout.kind == "polyline":
        if len(s.layout.points) < 1:
            raise rd.error("layout.points", "a polyline needs at least one point")
        for i, p in enumerate(s.layout.points):
            if len(p) != 2 or not all(math.isfinite(v) for v in p):
                raise rd.error(
                    f"layout.points[{i}]", f"expected [x, y] finite numbers, got {_show(list(p))}"
                )
    cable_line = s.initial_polyline()
    dense = resample_polyline(cable_line, max(2, int(c.length / 0.005)))
    off = (np.abs(dense[:, 0]) > hx) | (np.abs(dense[:, 1]) > hy)
    if off.any():
        px, py = dense[int(np.argmax(off))]
        raise rd.error(
            "layout",
            f"the initial cable leaves the table at ({px:.3f}, {py:.3f}); check "
            "fixed_end and the layout",
        )

    _check_name(rd, "name", s.name)
    seen: dict[str, int] = {}
    for i, f in enumerate(s.fixtures):
        key = f"fixtures[{i}]"
        _check_name(rd, f"{key}.name", f.name)
        if not f.name or "." in f.name:
            raise rd.error(f"{key}.name", f'must be non-empty and without ".", got {_show(f.name)}')
        if f.name in seen:
            raise rd.error(
                f"{key}.name",
                f"duplicate fixture name {_show(f.name)} (also fixtures[{seen[f.name]}])",
            )
        seen[f.name] = i
        if f.kind not in ("single", "channel"):
            raise rd.error(f"{key}.kind", f'expected "single" or "channel", got {_show(f.kind)}')
        want = 1 if f.kind == "single" else 2
        if len(f.goal) != want or any(g not in (1, -1) for g in f.goal):
            raise rd.error(
                f"{key}.goal", f"expected {want} sign(s) in {{+1, -1}}, got {_show(list(f.goal))}"
            )
        if not all(math.isfinite(v) for v in (*f.position, f.yaw)):
            raise rd.error(
                f"{key}.position", f"expected finite numbers, got {_show(list(f.position))}"
            )
        if f.kind == "channel" and not f.gap >= 2 * c.radius:
            raise rd.error(
                f"{key}.gap", f"{f.gap:g} m is narrower than the cable diameter {2 * c.radius:g} m"
            )
        for p in f.points():
            px, py = p.position
            r = f.post_radius
            if abs(px) + r > hx or abs(py) + r > hy:
                raise rd.error(
                    f"{key}.position",
                    f"post {p.name} at ({px:.4g}, {py:.4g}) with radius {r:g} m is not fully on the "
                    f"{tx:g} x {ty:g} m table",
                )

    posts = [(i, f, p) for i, f in enumerate(s.fixtures) for p in f.points()]
    for a in range(len(posts)):
        for b in range(a):
            ia, fa, pa = posts[a]
            ib, fb, pb = posts[b]
            if ia == ib:
                continue
            d = math.dist(pa.position, pb.position)
            need = fa.post_radius + fb.post_radius + POST_CLEARANCE
            if d < need:
                raise rd.error(
                    f"fixtures[{ia}].position",
                    f"posts {pa.name} and {pb.name} overlap: {d:.3f} m apart, need >= {need:.3f} m "
                    f"(radii + {POST_CLEARANCE:g} m clearance)",
                )
    if posts:
        dist = point_polyline_distance(np.array([p.position for _, _, p in posts]), cable_line)
        for (i, f, p), d in zip(posts, dist, strict=True):
            if d < f.post_radius + c.radius:
                raise rd.error(
                    f"fixtures[{i}].position",
                    f"post {p.name} lies on the initial cable ({d:.3f} m from it, need >= "
                    f"{f.post_radius + c.radius:.3f} m)",
                )

    cam = s.camera
    if math.dist(cam.position, cam.target) < 1e-6:
        raise rd.error("camera.target", "must differ from camera.position")
    ap = s.appearance
    if ap.table_texture not in TEXTURES:
        raise rd.error(
            "appearance.table_texture",
            f"expected one of {', '.join(TEXTURES)}, got {_show(ap.table_texture)}",
        )


def initial_signs(s: Scenario) -> NDArray[np.int8]:
    """(K,) spatial state of the nominal initial cable (:meth:`Scenario.initial_polyline`)."""
    from cableroute.core.spatial import spatial_state  # lazy: spatial imports this module

    nodes = s.initial_polyline(max(50, s.cable.vertices))
    return spatial_state(nodes, s.fixture_positions(), cable_radius=s.cable.radius).signs.copy()


def route_signs(s: Scenario, tail: float = 0.05) -> NDArray[np.int8]:
    """(K,) spatial state of the nominal goal route (:meth:`Scenario.goal_route`).

    Args:
        s: the scenario.
        tail: straight extension past the last way-point, m (so the last fixture is not met at
            the chain end).
    """
    from cableroute.core.spatial import spatial_state

    route = s.goal_route()
    route = _extend_to_length(route, polyline_lengths(route)[-1] + tail)
    nodes = resample_polyline(route, max(100, int(polyline_lengths(route)[-1] / 0.002)))
    return spatial_state(nodes, s.fixture_positions(), cable_radius=s.cable.radius).signs.copy()


def design_warnings(s: Scenario) -> list[str]:
    """Soft design rules a good scenario satisfies; each broken rule gives one message.

    Rules: the nominal goal route (:meth:`Scenario.goal_route`) is shorter than
    :data:`DESIGN_ROUTE_FRACTION` of the cable; every post is at least post radius + cable radius
    + :data:`DESIGN_CABLE_CLEARANCE` from the initial cable; the goal route passes every post on
    its goal side (fixtures in route order); the initial cable does not already meet the goal.

    Returns:
        Messages, empty when all rules hold.
    """
    check_types(s)
    out: list[str] = []
    c = s.cable
    route = s.goal_route_length()
    if route > DESIGN_ROUTE_FRACTION * c.length:
        out.append(
            f"goal route is {route:.3f} m, more than {DESIGN_ROUTE_FRACTION:.0%} of the {c.length:g} m cable"
        )
    pts = s.fixture_points()
    if not pts:
        return out
    dist = point_polyline_distance(s.fixture_positions(), s.initial_polyline())
    radii = s.post_radii()
    for p, d, r in zip(pts, dist, radii, strict=True):
        need = r + c.radius + DESIGN_CABLE_CLEARANCE
        if d < need:
            out.append(f"post {p.name} is {d:.3f} m from the initial cable (want >= {need:.3f} m)")
    goal = s.goal_signs()
    wrong = [p.name for p, a, b in zip(pts, route_signs(s), goal, strict=True) if a != b]
    if wrong:
        out.append(
            "the nominal goal route passes " + ", ".join(wrong) + " on the wrong side "
            "(are the fixtures listed in route order?)"
        )
    if np.array_equal(initial_signs(s), goal):
        out.append("the initial cable already has the goal spatial state")
    return out
