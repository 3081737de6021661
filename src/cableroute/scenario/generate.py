"""Random scenarios and per-trial perturbations, seeded (``np.random.default_rng``).

:func:`generate_scenario` builds a scenario whose goal is reachable by construction: it samples a
smooth goal route from the fixed end first and then puts the fixtures along it (single posts
beside it, channels across it), so the goal cable exists and passes the fixtures in file order.
:func:`perturb` turns a scenario into one concrete trial (fixture, heading and cable-shape
jitter applied, explicit polyline layout, zero jitter left).

Frames and units: table frame (origin at the table-top centre, x right, y away, z up), metres,
radians; the sign of a fixture is +1 when it lies left of the cable traced from its fixed end.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PlanningError, ScenarioError
from cableroute.core.geometry import is_whole_number, polyline_lengths, resample_polyline, tangents
from cableroute.core.planning import validate_goal
from cableroute.core.spatial import spatial_state
from cableroute.scenario.cables import PRESETS, CableSpec
from cableroute.scenario.model import FixtureSpec, Jitter, Layout, Scenario, point_polyline_distance
from cableroute.scenario.validate import (
    POST_CLEARANCE,
    check_types,
    design_warnings,
    initial_signs,
    validate_scenario,
)

ROUTE_FRACTION = (0.45, 0.75)
"""Goal route arc length, as a fraction of the cable length (min, max)."""

MAX_CURVATURE = 14.0
"""Largest curvature of a sampled goal route, 1/m (bend radius >= ~7 cm)."""

TABLE_MARGIN = 0.05
"""Free border between the goal route / initial cable and the table edge, m."""

FIXTURE_SPACING = 0.075
"""Least arc length between consecutive fixtures along the goal route, m."""

CABLE_CLEARANCE = 0.01
"""Free space between a post and the initial cable, m (the design rule of the shipped files)."""

CONTACT_SLACK = 0.002
"""A single post sits this much further than touching from the goal route, m."""

_DS = 0.004  # route sampling step, m


def check_seed(seed: object, where: str) -> int:
    """``seed`` as a whole number >= 0 (what ``np.random.default_rng`` reproduces).

    Raises:
        ScenarioError: another type (None would draw a different scenario on every call), or a
            negative seed, named with ``where``.
    """
    if not is_whole_number(seed) or int(seed) < 0:  # type: ignore[call-overload]
        raise ScenarioError(f"{where}: seed must be a whole number >= 0, got {seed!r:.40}")
    return int(seed)  # type: ignore[call-overload]


def check_table_size(table_size: object, where: str) -> NDArray[np.float64]:
    """``table_size`` as two positive finite numbers (x, y), m.

    Raises:
        ScenarioError: anything else, named with ``where`` (a zero or NaN table made the
            generator try all its attempts and advise fewer fixtures).
    """
    try:
        table = np.asarray(table_size, dtype=float)
    except (TypeError, ValueError):
        table = np.full(0, np.nan)
    if table.shape != (2,) or not np.all(np.isfinite(table)) or not np.all(table > 0):
        raise ScenarioError(
            f"{where}: table_size must be two positive numbers (x, y) in m, got {table_size!r:.40}"
        )
    return table


def _lateral_curve(
    rng: np.random.Generator,
    start: NDArray[np.float64],
    heading: float,
    axis_length: float,
    amplitude: float,
    modes: int = 3,
) -> NDArray[np.float64]:
    """A smooth curve leaving ``start`` along ``heading`` with a random lateral bend.

    The lateral offset is ``sum_k a_k (1 - cos(pi k t / T)) / 2`` with ``a_k ~ N(0, amplitude/k)``:
    zero offset and zero slope at the start (the clamp), low-frequency bends after it.

    Returns:
        (M, 2) points, table frame, m.
    """
    n = max(3, int(axis_length / _DS) + 1)
    t = np.linspace(0.0, axis_length, n)
    w = np.zeros(n)
    for k in range(1, modes + 1):
        w += rng.normal(0.0, amplitude / k) * (1.0 - np.cos(np.pi * k * t / axis_length)) / 2.0
    u = np.array([math.cos(heading), math.sin(heading)])
    nrm = np.array([-u[1], u[0]])
    return start + t[:, None] * u + w[:, None] * nrm


def _curvature(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unsigned discrete curvature at the interior points of a polyline, 1/m."""
    d = np.diff(pts, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    dang = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)
    seg = np.linalg.norm(d, axis=1)
    return dang / np.maximum(0.5 * (seg[:-1] + seg[1:]), 1e-12)


def _inside(pts: NDArray[np.float64], half: NDArray[np.float64], margin: float) -> bool:
    return bool(np.all(np.abs(pts) <= half - margin))


def _cut(pts: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """The first ``length`` metres of a dense polyline."""
    s = polyline_lengths(pts)
    keep = int(np.searchsorted(s, length, side="right"))
    return pts[: max(keep, 2)]


def _sign_along(
    nodes: NDArray[np.float64], points: NDArray[np.float64], cable_radius: float
) -> NDArray[np.int8]:
    return spatial_state(nodes, points, cable_radius=cable_radius).signs


def _sample_fixed_end(
    rng: np.random.Generator, half: NDArray[np.float64]
) -> tuple[float, float, float]:
    """A clamp near one short side of the table, pointing into it: (x, y, heading)."""
    side = rng.choice([-1.0, 1.0])
    x0 = side * (half[0] - rng.uniform(0.09, 0.16))
    y0 = rng.uniform(-0.3, 0.3) * half[1]
    heading = (0.0 if side < 0 else math.pi) + rng.uniform(-0.25, 0.25)
    return float(x0), float(y0), float(heading)


def _layout_from_dense(dense: NDArray[np.float64], cable: CableSpec, m: int = 12) -> Layout:
    """A polyline layout of ``m`` way-points taken from a dense initial cable (those within two
    edges of the clamp left out: the clamped edge runs along the heading)."""
    idx = np.linspace(0, len(dense) - 1, m + 1).round().astype(int)[1:]
    keep = polyline_lengths(dense)[idx] > 2.0 * cable.edge_length
    return Layout("polyline", tuple((float(p[0]), float(p[1])) for p in dense[idx][keep]))


def _initial_line(
    cable: CableSpec,
    fixed_end: tuple[float, float, float],
    layout: Layout,
    table: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """The nominal initial cable, or None where it comes within 1 cm (plus its radius) of the
    table's edge."""
    probe = Scenario("probe", cable, fixed_end, (), layout=layout, table_size=tuple(table))  # type: ignore[arg-type]
    line = probe.initial_polyline()
    if not _inside(resample_polyline(line, 200), table / 2.0, cable.radius + 0.01):
        return None
    return line


def _try_generate(
    rng: np.random.Generator,
    k: int,
    cable: CableSpec,
    table: NDArray[np.float64],
    channel_prob: float,
    layout_kind: str,
    post_radius: float,
    route_fraction: tuple[float, float] = ROUTE_FRACTION,
) -> tuple[tuple[float, float, float], Layout, list[FixtureSpec]] | None:
    """One attempt; ``None`` when a constraint fails (the caller re-samples)."""
    half = table / 2.0
    length = cable.length
    r_c = cable.radius
    x0, y0, heading = _sample_fixed_end(rng, half)
    start = np.array([x0, y0])

    # Initial cable: straight along the heading or a gentle random bend.
    if layout_kind == "polyline":
        dense_init = _cut(_lateral_curve(rng, start, heading, length, 0.03), length)
        if polyline_lengths(dense_init)[-1] < 0.97 * length:
            return None
        layout = _layout_from_dense(dense_init, cable)
    else:
        layout = Layout()
    init_line = _initial_line(cable, (x0, y0, heading), layout, table)
    if init_line is None:
        return None

    # Goal route: a smooth bend from the clamp, bounded curvature, inside the table.
    target = rng.uniform(*route_fraction) * length
    route = _cut(_lateral_curve(rng, start, heading, target, rng.uniform(0.05, 0.16)), target)
    route_len = polyline_lengths(route)[-1]
    if route_len < 0.9 * route_fraction[0] * length:
        return None
    if _curvature(route).max() > MAX_CURVATURE or not _inside(route, half, TABLE_MARGIN):
        return None
    s_route = polyline_lengths(route)
    tan = tangents(route)

    # Arc positions of the fixtures: a random split of the free length, least spacing kept.
    s_first, s_last = 0.10, route_len - 0.02
    free = s_last - s_first - (k - 1) * FIXTURE_SPACING
    if free < 0:
        return None
    cuts = np.sort(rng.uniform(0.0, free, size=k))
    s_fix = s_first + cuts + FIXTURE_SPACING * np.arange(k)

    # Dense goal route with a tail, for the consistency check of the signs.
    tail_dir = tan[-1]
    nodes = np.vstack([route, route[-1] + tail_dir * np.linspace(_DS, 0.06, 15)[:, None]])
    fixtures: list[FixtureSpec] = []
    posts: list[NDArray[np.float64]] = []
    for i, s in enumerate(s_fix):
        j = int(np.clip(np.searchsorted(s_route, s), 0, len(route) - 1))
        p, t = route[j], tan[j]
        left = np.array([-t[1], t[0]])
        name = chr(ord("A") + i) if k <= 26 else f"F{i + 1}"
        options: list[FixtureSpec] = []
        if rng.random() < channel_prob:
            gap = rng.uniform(2 * r_c + 0.006, 2 * r_c + 0.014)
            yaw = math.atan2(t[1], t[0])
            options.append(
                FixtureSpec(
                    name,
                    "channel",
                    (float(p[0]), float(p[1])),
                    (1, -1),
                    yaw=yaw,
                    gap=gap,
                    post_radius=post_radius,
                )
            )
        sides = [1, -1] if rng.random() < 0.5 else [-1, 1]
        for g in sides:  # g = +1: post left of the route
            q = p + g * left * (post_radius + r_c + CONTACT_SLACK)
            options.append(
                FixtureSpec(
                    name, "single", (float(q[0]), float(q[1])), (g,), post_radius=post_radius
                )
            )
        chosen = None
        for fx in options:
            pp = np.array([pt.position for pt in fx.points()])
            if not _inside(pp, half, post_radius + 0.01):
                continue
            if point_polyline_distance(pp, init_line).min() < post_radius + r_c + CABLE_CLEARANCE:
                continue
            if point_polyline_distance(pp, nodes).min() < post_radius + r_c - 1e-9:
                continue
            if posts and np.linalg.norm(pp[:, None] - np.array(posts)[None], axis=2).min() < (
                2 * post_radius + max(POST_CLEARANCE, 2 * r_c + 0.004)
            ):
                continue
            if not np.array_equal(_sign_along(nodes, pp, r_c), np.array(fx.goal)):
                continue
            chosen = fx
            break
        if chosen is None:
            return None
        fixtures.append(chosen)
        posts.extend(np.asarray(pt.position) for pt in chosen.points())
    return (x0, y0, heading), layout, fixtures


def generate_scenario(
    seed: int,
    n_fixtures: int | tuple[int, int] = (2, 6),
    *,
    channel_prob: float = 0.4,
    preset: str = "rope-red",
    cable: CableSpec | None = None,
    table_size: tuple[float, float] = (1.0, 0.8),
    layout: str = "random",
    post_radius: float = 0.01,
    jitter: Jitter | None = None,
    name: str | None = None,
    max_attempts: int = 2000,
    route_fraction: tuple[float, float] = ROUTE_FRACTION,
) -> Scenario:
    """A random scenario whose goal is reachable by construction.

    Recipe: fixed end near a short side of the table pointing into it; initial cable straight or
    gently bent; a smooth goal route from the clamp (length 45-75 % of the cable, curvature <=
    :data:`MAX_CURVATURE`, inside the table with :data:`TABLE_MARGIN`); fixtures at random arc
    positions along it, at least :data:`FIXTURE_SPACING` apart, in route (= file) order: a
    channel centred on the route with ``yaw`` along its tangent (goal ``through``), or a single
    post beside it on a random side (goal = that side). Every post is kept clear of the initial
    cable (post radius + cable radius + :data:`CABLE_CLEARANCE`), of the goal route and of the
    other posts; at least one fixture point must start on the other side of its goal; the
    result must pass :func:`~cableroute.scenario.model.validate_scenario` and have no
    :func:`~cableroute.scenario.model.design_warnings`. Failed attempts are re-sampled.

    Args:
        seed: seed of ``np.random.default_rng``; same seed and arguments, same scenario.
        n_fixtures: number of fixtures K, or an inclusive range (lo, hi) to draw it from.
        channel_prob: probability that a fixture is a channel.
        preset: cable preset (ignored when ``cable`` is given).
        cable: explicit cable parameters.
        table_size: (x, y) table extent, m.
        layout: initial cable: ``"straight"``, ``"polyline"`` (gently bent) or ``"random"``
            (either, 50/50).
        post_radius: radius of every post, m.
        jitter: per-trial randomisation recorded in the scenario (default :class:`Jitter`).
        name: scenario name (default ``gen-<seed>``).
        max_attempts: attempts before giving up.
        route_fraction: goal route arc length as a fraction of the cable length, (min, max);
            the larger the maximum, the nearer the loose end the last fixture can be (the paper's
            scenarios leave about 10 cm).

    Returns:
        The validated scenario.

    Raises:
        ScenarioError: bad arguments, or no valid scenario in ``max_attempts`` attempts.
    """
    check_seed(seed, "generate_scenario")
    for arg, value, kind in (
        ("cable", cable, CableSpec),
        ("jitter", jitter, Jitter),
        ("name", name, str),
    ):
        if value is not None and not isinstance(value, kind):
            raise ScenarioError(
                f"generate_scenario: {arg} must be a {kind.__name__} or None, got "
                f"{type(value).__name__}"
            )
    if is_whole_number(n_fixtures):
        lo = hi = int(n_fixtures)  # type: ignore[call-overload]
    elif (
        isinstance(n_fixtures, tuple | list)
        and len(n_fixtures) == 2
        and all(is_whole_number(v) for v in n_fixtures)
    ):
        lo, hi = (int(v) for v in n_fixtures)
    else:
        lo = hi = 0
    if not 1 <= lo <= hi:
        raise ScenarioError(
            f"generate_scenario: n_fixtures must be >= 1 (lo <= hi), got {n_fixtures!r}"
        )
    if not 0.0 <= channel_prob <= 1.0:
        raise ScenarioError(
            f"generate_scenario: channel_prob must be in [0, 1], got {channel_prob}"
        )
    if not 0.0 < route_fraction[0] <= route_fraction[1] < 1.0:
        raise ScenarioError(
            f"generate_scenario: route_fraction must satisfy 0 < min <= max < 1, got {route_fraction!r}"
        )
    if layout not in ("straight", "polyline", "random"):
        raise ScenarioError(
            f'generate_scenario: layout must be "straight", "polyline" or "random", got {layout!r}'
        )
    if cable is None:
        if preset not in PRESETS:
            raise ScenarioError(
                f"generate_scenario: unknown preset {preset!r}; known presets: {', '.join(PRESETS)}"
            )
        cable = PRESETS[preset]
    table = check_table_size(table_size, "generate_scenario")
    if not (
        isinstance(post_radius, int | float | np.number)
        and not isinstance(post_radius, bool)
        and 0.002 <= post_radius <= 0.05
    ):
        raise ScenarioError(
            "generate_scenario: post_radius must be in [0.002, 0.05] m (a scenario's range), "
            f"got {post_radius!r:.40}"
        )
    rng = np.random.default_rng(seed)
    k = int(rng.integers(lo, hi + 1))
    kind = layout if layout != "random" else ("straight" if rng.random() < 0.5 else "polyline")
    label = name or f"gen-{seed}"
    for _ in range(max_attempts):
        out = _try_generate(
            rng, k, cable, table, channel_prob, kind, post_radius, tuple(route_fraction)
        )
        if out is None:
            continue
        fixed_end, lay, fixtures = out
        n_ch = sum(f.kind == "channel" for f in fixtures)
        scn = Scenario(
            name=label,
            cable=cable,
            fixed_end=tuple(float(v) for v in fixed_end),  # type: ignore[arg-type]
            fixtures=tuple(fixtures),
            layout=lay,
            jitter=jitter or Jitter(),
            table_size=(float(table[0]), float(table[1])),
            description=(
                f"generated: seed={seed}, {k} fixtures ({k - n_ch} single, {n_ch} channel), "
                f"{kind} initial cable, cable {cable.name}"
            ),
        )
        try:
            validate_scenario(scn)
        except ScenarioError:
            continue
        if np.array_equal(initial_signs(scn), scn.goal_signs()) or design_warnings(scn):
            continue
        return scn
    raise ScenarioError(
        f"generate_scenario: no valid scenario with {k} fixtures on a {table[0]:g} x {table[1]:g} m table "
        f"and a {cable.length:g} m cable in {max_attempts} attempts (seed {seed}); try fewer fixtures"
    )


def perturb(scenario: Scenario, seed: int, *, max_attempts: int = 50) -> Scenario:
    """One trial of a scenario: its :class:`~cableroute.scenario.model.Jitter` applied, seeded.

    Fixture centres move by ``N(0, fixture_position)`` per axis; the fixed-end heading turns by
    ``N(0, cable_heading)`` (the nominal initial cable turns with it about the fixed end); the
    initial cable gets a lateral bend ``sum_k a_k (1 - cos(pi k s / L)) / 2``, ``a_k ~ N(0,
    cable_shape / k)``, k = 1..3, zero at the clamp. The result has an explicit ``polyline``
    layout and zero jitter (it *is* the trial: the simulator applies nothing more). Draws that
    break :func:`~cableroute.scenario.model.validate_scenario`, or that make a feasible goal
    need more cable than there is (:func:`goal_is_feasible`), are re-drawn.

    Args:
        scenario: the scenario.
        seed: seed of ``np.random.default_rng``; same seed, same trial.
        max_attempts: draws before giving up.

    Returns:
        The perturbed, validated scenario (same name, source and goals).

    Raises:
        ScenarioError: no valid draw in ``max_attempts``.
    """
    check_seed(seed, "perturb")
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"perturb: expected a Scenario, got {type(scenario).__name__}")
    rng = np.random.default_rng(seed)
    jit = scenario.jitter
    cab = scenario.cable
    x0, y0, heading = scenario.fixed_end
    start = np.array([x0, y0])
    base = resample_polyline(scenario.initial_polyline(), 4 * (cab.vertices - 1) + 1)
    s = polyline_lengths(base)
    normal = tangents(base) @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # rotate +90 deg
    n_out = 2 * (cab.vertices - 1)
    keep_feasible = goal_is_feasible(scenario)
    last_err: ScenarioError | None = None
    for _ in range(max_attempts):
        dh = float(rng.normal(0.0, jit.cable_heading)) if jit.cable_heading > 0 else 0.0
        amps = rng.normal(0.0, 1.0, size=3) * jit.cable_shape / np.arange(1, 4)
        moves = rng.normal(0.0, 1.0, size=(len(scenario.fixtures), 2)) * jit.fixture_position
        w = sum(a * (1.0 - np.cos(np.pi * (k + 1) * s / s[-1])) / 2.0 for k, a in enumerate(amps))
        bent = base + w[:, None] * normal
        c, sn = math.cos(dh), math.sin(dh)
        rot = np.array([[c, -sn], [sn, c]])
        line = start + (bent - start) @ rot.T
        line = resample_polyline(_cut_exact(line, cab.length), n_out + 1)
        keep = polyline_lengths(line) > 1.5 * cab.edge_length
        layout = Layout("polyline", tuple((float(p[0]), float(p[1])) for p in line[keep]))
        fixtures = tuple(
            replace(f, position=(float(f.position[0] + m[0]), float(f.position[1] + m[1])))
            for f, m in zip(scenario.fixtures, moves, strict=True)
        )
        trial = replace(
            scenario,
            fixed_end=(float(x0), float(y0), float(heading + dh)),
            fixtures=fixtures,
            layout=layout,
            jitter=Jitter(0.0, 0.0, 0.0),
        )
        try:
            validate_scenario(trial)
        except ScenarioError as exc:
            last_err = exc
            continue
        if keep_feasible and not goal_is_feasible(trial):
            last_err = ScenarioError(f"{scenario.name}: the jittered goal needs more cable")
            continue
        return trial
    raise ScenarioError(
        f"perturb: no valid trial of {scenario.name!r} in {max_attempts} draws (seed {seed}); last: {last_err}"
    )


def goal_is_feasible(scenario: Scenario) -> bool:
    """Whether the scenario's goal passes the planner's checks (the cable is long enough for the
    taut goal route round the post surfaces; :func:`cableroute.core.planning.validate_goal`).

    Raises:
        ScenarioError: ``scenario`` is not a :class:`Scenario`, or a field has the wrong type.
    """
    check_types(scenario)
    if not scenario.fixtures:
        return True
    try:
        validate_goal(
            scenario.goal_signs(), scenario.fixture_points(), reach=scenario.cable_reach()
        )
    except PlanningError:
        return False
    return True


def _cut_exact(pts: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """Cut a polyline at arc length ``length`` (interpolating the end point)."""
    s = polyline_lengths(pts)
    if s[-1] <= length:
        return pts
    k = max(int(np.searchsorted(s, length)), 1)
    t = (length - s[k - 1]) / max(s[k] - s[k - 1], 1e-12)
    return np.vstack([pts[:k], pts[k - 1] + t * (pts[k] - pts[k - 1])])


__all__ = [
    "FIXTURE_SPACING",
    "MAX_CURVATURE",
    "ROUTE_FRACTION",
    "generate_scenario",
    "goal_is_feasible",
    "perturb",
]


def trial_scenario(scenario: Scenario, seed: int | None) -> Scenario:
    """The scenario of one trial: the base scenario jittered by ``seed`` (None: unjittered)."""
    if seed is None:
        return scenario
    return perturb(scenario, seed)
