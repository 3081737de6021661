"""The hard scenario generator: angled channels, zigzags, long routes, short tails.

:func:`generate_hard_scenario` widens the random generator
(:func:`~cableroute.scenario.generate.generate_scenario`, the training distribution) in every
direction the hand-designed scenarios showed to be hard. A scenario belongs to one of four
*families* (:data:`HARD_FAMILIES`, a function of the seed unless given):

- ``channels``: 2-4 fixtures, at least one a channel turned up to +-60 deg away from the route
  (the cable must bend inside it), often a channel right after a single post (3.5-6 cm on).
- ``zigzag``: 5-7 single posts 6-10 cm apart whose goal sides alternate; the posts sit on the
  far side of the route (the cable swings round their outer sides) or beside it (a slalom).
- ``long_route``: 4-6 fixtures along a winding route whose taut goal needs 85-100 % of the cable.
- ``short_tail``: 2-4 fixtures, the last so far along that only 3-7 cm of cable is left past it,
  and starting on the wrong side (it must be routed with the end of the cable).

Every scenario mixes in: an initial cable that is straight, gently bent, curved (one arc) or
S-shaped (two opposite arcs), mostly bending away from the fixtures; post radii 0.8-2 cm and
heights 3-8 cm drawn per fixture; one of the seven cable presets. Recipe: a smooth *baseline* from the clamp carries the fixtures (single
posts beside it, channels across it); the goal is then measured on the taut goal route round
the post surfaces (:func:`cableroute.core.planning.goal_route`), which the planner checks too.
A draw is kept when: the scenario validates; posts of different fixtures leave the cable room
to pass between them; every post is clear of the initial cable by 1 cm; the taut goal route
(with the planner's minimal tail) realises the goal signs, confidently, on the table; the goal
needs no more cable than there is and the family's share of it; the initial state differs from
the goal and is well defined; the planner finds a plan. Otherwise it is drawn again.

Frames and units: table frame (origin at the table-top centre, x right, y away, z up), metres,
radians. Deterministic per seed (``np.random.default_rng(seed)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PlanningError, ScenarioError
from cableroute.core.geometry import polyline_lengths, resample_polyline, tangents
from cableroute.core.planning import MIN_TAIL, GoalRoute, goal_route, plan_route
from cableroute.core.spatial import project_onto_cable, spatial_state
from cableroute.scenario.cables import PRESETS, CableSpec
from cableroute.scenario.generate import (
    CABLE_CLEARANCE,
    CONTACT_SLACK,
    TABLE_MARGIN,
    _cut,
    _initial_line,
    _inside,
    _lateral_curve,
    _layout_from_dense,
    _sample_fixed_end,
)
from cableroute.scenario.model import FixtureSpec, Jitter, Layout, Scenario, point_polyline_distance
from cableroute.scenario.validate import validate_scenario

HARD_FAMILIES = ("channels", "zigzag", "long_route", "short_tail")
"""The families of hard scenarios; seed ``s`` belongs to ``HARD_FAMILIES[s % 4]``."""

HARD_LAYOUTS = ("straight", "bent", "curved", "s_shape")
"""Initial cable shapes of hard scenarios."""

LAYOUT_WEIGHTS = (0.15, 0.25, 0.3, 0.3)
"""Probability of each of :data:`HARD_LAYOUTS`."""

POST_RADIUS_RANGE = (0.008, 0.02)
"""Post radius, m, drawn per fixture."""

POST_HEIGHT_RANGE = (0.03, 0.08)
"""Post height above the table, m, drawn per fixture."""

CHANNEL_ANGLE_MAX = math.radians(60.0)
"""Largest angle between a channel's ``yaw`` and the route through it, rad: of the baseline
the channel is placed on, and of the taut goal route where it passes between the posts
(:func:`channel_angles`)."""

ANGLED_CHANNEL = math.radians(20.0)
"""``channels``: the taut goal route crosses at least one channel at this angle or more, rad."""

LONG_ROUTE_FRACTION = (0.85, 1.0)
"""``long_route``: share of the cable the goal needs (clamped edge + taut route + tail)."""

SHORT_TAIL = (MIN_TAIL, 0.07)
"""``short_tail``: cable left past the point where the taut goal route meets its last post, m."""

MAX_FRACTION = {"channels": 0.85, "zigzag": 0.92}
"""Most of the cable a ``channels`` or ``zigzag`` goal may need (more is a long route)."""

BEND_AWAY_PROB = 0.75
"""Probability that a curved or S-shaped initial cable first bends away from the fixtures."""

LAYOUT_DRAWS = 25
"""Initial cables drawn for one draw of the fixtures before the fixtures are drawn again."""

PASS_GAP = 0.004
"""Free space, beyond the cable's diameter, between posts of different fixtures, m."""

INNER_PROB = 0.8
"""``long_route``: probability that a single post stands on the inside of the route's bend (so
that the taut goal follows the winding route instead of cutting across it)."""


_DS = 0.004  # sampling step of the baseline and the layouts, m


@dataclass(frozen=True)
class _FamilyRecipe:
    """How one family draws its baseline and fixtures (ranges inclusive)."""

    n_fixtures: tuple[int, int]
    axis: tuple[float, float]  # baseline length along its axis, m
    amplitude: tuple[float, float]  # lateral bend of the baseline, m
    spacing: tuple[float, float]  # arc length between consecutive fixtures, m
    channel_prob: float
    channel_angle: float  # largest |yaw - route direction|, rad


_RECIPES = {
    "channels": _FamilyRecipe(
        (2, 4), (0.35, 0.6), (0.03, 0.12), (0.075, 0.14), 0.6, CHANNEL_ANGLE_MAX
    ),
    "zigzag": _FamilyRecipe((5, 7), (0.5, 0.7), (0.0, 0.04), (0.06, 0.10), 0.0, 0.0),
    "long_route": _FamilyRecipe(
        (4, 6), (0.8, 1.0), (0.08, 0.2), (0.075, 0.2), 0.25, math.radians(20.0)
    ),
    "short_tail": _FamilyRecipe(
        (2, 4), (0.75, 0.95), (0.02, 0.1), (0.075, 0.25), 0.3, math.radians(30.0)
    ),
}


@dataclass(frozen=True)
class _Slot:
    """One fixture before it is placed on the baseline.

    ``lateral``: signed offset of a single post's centre from the baseline (+ = left of it);
    ``inner``: a single whose side is that of the inside of the baseline's bend where it stands
    (``goal`` and the sign of ``lateral`` are set when it is placed).
    """

    kind: str
    goal: tuple[int, ...]
    radius: float
    height: float
    lateral: float = 0.0
    angle: float = 0.0
    gap: float = 0.02
    inner: bool = False


def family_of_seed(seed: int) -> str:
    """The family a seed generates by default: ``HARD_FAMILIES[seed % 4]``."""
    return HARD_FAMILIES[int(seed) % len(HARD_FAMILIES)]


def _curvature_layout(
    rng: np.random.Generator,
    kind: str,
    fixed_end: tuple[float, float, float],
    cable: CableSpec,
    away: int,
) -> NDArray[np.float64]:
    """Dense initial cable from the fixed end: the clamped edge, then one arc (``curved``) or
    two opposite arcs (``s_shape``), the first bending to side ``away`` (+1 left) with
    probability :data:`BEND_AWAY_PROB`."""
    x0, y0, heading = fixed_end
    edge = cable.edge_length
    n = int((cable.length - edge) / _DS) + 1
    s = np.linspace(0.0, cable.length - edge, n)
    side = away if rng.random() < BEND_AWAY_PROB else -away
    if kind == "curved":
        kappa = np.full(n, side * rng.uniform(1.0, 3.0))
    else:
        k1 = side * rng.uniform(2.0, 5.0)
        turn = rng.uniform(0.35, 0.6) * s[-1]
        kappa = np.where(s < turn, k1, -k1 * rng.uniform(0.7, 1.3))
    theta = heading + np.concatenate([[0.0], np.cumsum(kappa[:-1] * np.diff(s))])
    clamp_end = np.array([x0, y0]) + edge * np.array([math.cos(heading), math.sin(heading)])
    steps = np.c_[np.cos(theta[:-1]), np.sin(theta[:-1])] * np.diff(s)[:, None]
    arc = clamp_end + np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    return np.vstack([[x0, y0], arc])


def _initial_layout(
    rng: np.random.Generator,
    kind: str,
    fixed_end: tuple[float, float, float],
    cable: CableSpec,
    away: int,
) -> Layout:
    """An initial cable of ``kind``; curved ones bend mostly to side ``away`` of the clamp."""
    if kind == "straight":
        return Layout()
    if kind == "bent":
        start = np.asarray(fixed_end[:2], dtype=float)
        dense = _cut(_lateral_curve(rng, start, fixed_end[2], cable.length, 0.03), cable.length)
        return _layout_from_dense(dense, cable)
    return _layout_from_dense(_curvature_layout(rng, kind, fixed_end, cable, away), cable, m=16)


def _away_side(fixed_end: tuple[float, float, float], fixtures: Sequence[FixtureSpec]) -> int:
    """The side of the clamp's heading (+1 left) with fewer of the fixtures' posts."""
    x0, y0, heading = fixed_end
    u = np.array([math.cos(heading), math.sin(heading)])
    rel = np.array([p.position for f in fixtures for p in f.points()]) - np.array([x0, y0])
    left = float(np.sum(np.sign(u[0] * rel[:, 1] - u[1] * rel[:, 0])))
    return -1 if left > 0 else 1


def _draw_slots(
    rng: np.random.Generator, family: str, recipe: _FamilyRecipe, cable: CableSpec
) -> tuple[list[_Slot], list[float]]:
    """The fixtures of one draw and the arc-length gaps before each (the first from the clamp)."""
    k = int(rng.integers(recipe.n_fixtures[0], recipe.n_fixtures[1] + 1))
    r_c = cable.radius
    slots: list[_Slot] = []
    gaps: list[float] = []
    after_post = family == "channels" and k >= 2 and rng.random() < 0.5
    pair_at = int(rng.integers(0, k - 1)) if after_post else -1
    outer = rng.random() < 0.5  # zigzag: posts on the far side of the route
    first_goal = int(rng.choice([-1, 1]))
    for i in range(k):
        radius = float(rng.uniform(*POST_RADIUS_RANGE))
        height = float(rng.uniform(*POST_HEIGHT_RANGE))
        gap = float(rng.uniform(0.006, 0.014) + 2 * r_c)
        angle = float(rng.uniform(-recipe.channel_angle, recipe.channel_angle))
        if family == "zigzag":
            g = first_goal * (-1) ** i
            if outer:
                lateral = -g * float(rng.uniform(0.0, 0.045))
            else:
                lateral = g * (radius + r_c + float(rng.uniform(CONTACT_SLACK, 0.02)))
            slots.append(_Slot("single", (g,), radius, height, lateral=lateral))
        else:
            channel = rng.random() < recipe.channel_prob or i == pair_at + 1
            if i == pair_at:
                channel = False
            if channel:
                slots.append(_Slot("channel", (1, -1), radius, height, angle=angle, gap=gap))
            else:
                g = int(rng.choice([-1, 1]))
                lateral = g * (radius + r_c + CONTACT_SLACK)
                inner = family == "long_route" and rng.random() < INNER_PROB
                slots.append(_Slot("single", (g,), radius, height, lateral=lateral, inner=inner))
        if i == 0:
            gaps.append(float(rng.uniform(0.06, 0.14)))
        elif i == pair_at + 1:
            gaps.append(float(rng.uniform(0.035, 0.06)))
        else:
            gaps.append(float(rng.uniform(*recipe.spacing)))
    if family == "channels":
        chans = [s for s in slots if s.kind == "channel"]
        if not chans:
            return [], []
        if max(abs(s.angle) for s in chans) < ANGLED_CHANNEL:  # at least one angled
            j = slots.index(chans[int(rng.integers(len(chans)))])
            sign = 1.0 if slots[j].angle >= 0 else -1.0
            turned = sign * float(rng.uniform(ANGLED_CHANNEL, CHANNEL_ANGLE_MAX))
            slots[j] = replace(slots[j], angle=turned)
    return slots, gaps


def _place(
    slot: _Slot, name: str, p: NDArray[np.float64], t: NDArray[np.float64], bend: int
) -> FixtureSpec:
    """The fixture of ``slot`` at baseline point ``p`` with unit tangent ``t``; ``bend`` is the
    side (+1 left) the baseline turns to there."""
    left = np.array([-t[1], t[0]])
    common = {"post_radius": slot.radius, "post_height": slot.height}
    if slot.kind == "single":
        goal, lateral = slot.goal, slot.lateral
        if slot.inner:
            goal, lateral = (bend,), bend * abs(slot.lateral)
        q = p + lateral * left
        return FixtureSpec(name, "single", (float(q[0]), float(q[1])), goal, **common)
    yaw = math.atan2(t[1], t[0]) + slot.angle
    return FixtureSpec(
        name, "channel", (float(p[0]), float(p[1])), slot.goal, yaw=yaw, gap=slot.gap, **common
    )


def _post_room(fixtures: list[FixtureSpec], cable: CableSpec) -> bool:
    """Whether posts of different fixtures leave room for the cable between them."""
    posts = [
        (i, np.asarray(p.position), f.post_radius)
        for i, f in enumerate(fixtures)
        for p in f.points()
    ]
    room = max(2 * cable.radius + PASS_GAP, 0.005)
    for a in range(len(posts)):
        for b in range(a):
            if posts[a][0] != posts[b][0]:
                d = float(np.linalg.norm(posts[a][1] - posts[b][1]))
                if d < posts[a][2] + posts[b][2] + room:
                    return False
    return True


@dataclass(frozen=True)
class _Draw:
    """A draw that passed every check, with its taut goal route."""

    scenario: Scenario
    route: GoalRoute


def channel_angles(scn: Scenario, route: GoalRoute) -> list[float]:
    """Angle between each channel's ``yaw`` and the taut goal route where it passes between the
    channel's posts (at the route's closest point to the channel centre), rad, in file order."""
    r = route.route
    nodes = np.vstack([r.points, r.points[-1] + route.tail * r.end_direction])
    out = []
    for f in scn.fixtures:
        if f.kind != "channel":
            continue
        proj = project_onto_cable(nodes, np.asarray(f.position, dtype=float).reshape(1, 2))
        m = int(proj.segment[0])
        d = nodes[m + 1] - nodes[m]
        diff = math.atan2(d[1], d[0]) - f.yaw
        out.append(abs((diff + math.pi) % (2.0 * math.pi) - math.pi))
    return out


def _goal_checks(scn: Scenario, family: str) -> GoalRoute | None:
    """The taut goal route when the fixtures of ``scn`` pass the checks that do not involve the
    initial cable (module docstring), else None."""
    cable = scn.cable
    half = np.asarray(scn.table_size) / 2.0
    pos = scn.fixture_positions()
    if not _inside(pos, half, TABLE_MARGIN) or not _post_room(list(scn.fixtures), cable):
        return None
    try:
        gr = goal_route(scn.goal_signs(), scn.fixture_points(), scn.cable_reach())
    except PlanningError:
        return None
    if not gr.feasible:
        return None
    if family in MAX_FRACTION and gr.fraction > MAX_FRACTION[family]:
        return None
    if family == "long_route" and not (
        LONG_ROUTE_FRACTION[0] <= gr.fraction <= LONG_ROUTE_FRACTION[1]
    ):
        return None
    left = cable.length - gr.clamp - gr.route.length
    if family == "short_tail" and not SHORT_TAIL[0] - 1e-3 <= left <= SHORT_TAIL[1] + 1e-3:
        return None
    route = gr.route
    nodes = np.vstack([route.points, route.points[-1] + gr.tail * route.end_direction])
    if not _inside(nodes, half, cable.radius + 0.01):
        return None
    state = spatial_state(resample_polyline(nodes, 200), pos, cable_radius=cable.radius)
    if not (np.array_equal(state.signs, scn.goal_signs()) and state.all_confident):
        return None
    angles = channel_angles(scn, gr)
    if angles and max(angles) > CHANNEL_ANGLE_MAX:
        return None
    if family == "channels" and (not angles or max(angles) < ANGLED_CHANNEL):
        return None
    return gr


def _start_checks(scn: Scenario, init_line: NDArray[np.float64], family: str) -> bool:
    """Whether the initial cable of ``scn`` passes the checks of the module docstring."""
    cable = scn.cable
    pos = scn.fixture_positions()
    need = scn.post_radii() + cable.radius + CABLE_CLEARANCE
    if np.any(point_polyline_distance(pos, init_line) < need):
        return False
    try:
        validate_scenario(scn)
    except ScenarioError:
        return False
    goal = scn.goal_signs()
    start = spatial_state(scn.initial_polyline(200), pos, cable_radius=cable.radius)
    if np.array_equal(start.signs, goal) or not start.all_confident:
        return False
    last = len(scn.fixtures[-1].points())
    if family == "short_tail" and np.array_equal(start.signs[-last:], goal[-last:]):
        return False  # the fixture next to the loose end must be routed, not already in place
    try:
        plan_route(start.signs, goal, scn.fixture_points(), reach=scn.cable_reach())
    except PlanningError:
        return False
    return True


def _attempt(
    rng: np.random.Generator,
    family: str,
    cable: CableSpec,
    table: NDArray[np.float64],
    layout_kind: str,
    jitter: Jitter,
) -> _Draw | None:
    """One draw of the fixtures, then up to :data:`LAYOUT_DRAWS` initial cables for them; None
    when a check fails (the caller draws again)."""
    recipe = _RECIPES[family]
    half = table / 2.0
    fixed_end = _sample_fixed_end(rng, half)
    x0, y0, heading = fixed_end
    clamp_end = np.array([x0, y0]) + cable.edge_length * np.array(
        [math.cos(heading), math.sin(heading)]
    )
    base_heading = heading + rng.uniform(-0.35, 0.35)
    axis = rng.uniform(*recipe.axis)
    base = _lateral_curve(rng, clamp_end, base_heading, axis, rng.uniform(*recipe.amplitude))
    off = np.flatnonzero(np.any(np.abs(base) > half - TABLE_MARGIN, axis=1))
    if off.size:
        base = base[: off[0]]
    if base.shape[0] < 10:
        return None
    s_base = polyline_lengths(base)
    tan = tangents(base)
    slots, gaps = _draw_slots(rng, family, recipe, cable)
    if not slots:
        return None
    arcs = np.cumsum(gaps)
    names = [chr(ord("A") + i) for i in range(len(slots))]

    def build(last_arc: float, layout: Layout | None = None) -> Scenario:
        fixtures = []
        for slot, name, s in zip(slots, names, [*arcs[:-1], last_arc], strict=True):
            p = np.array([np.interp(s, s_base, base[:, 0]), np.interp(s, s_base, base[:, 1])])
            j0, j, j1 = (
                min(int(np.searchsorted(s_base, v)), len(base) - 1) for v in (s - 0.03, s, s + 0.03)
            )
            turn = tan[j0][0] * tan[j1][1] - tan[j0][1] * tan[j1][0]
            fixtures.append(_place(slot, name, p, tan[j], 1 if turn >= 0 else -1))
        return Scenario(
            name="probe",
            cable=cable,
            fixed_end=fixed_end,
            fixtures=tuple(fixtures),
            layout=layout or Layout(),
            jitter=jitter,
            table_size=(float(table[0]), float(table[1])),
        )

    length = cable.length
    if family in ("long_route", "short_tail"):
        if family == "long_route":
            target = rng.uniform(*LONG_ROUTE_FRACTION) * length
        else:
            target = length - rng.uniform(*SHORT_TAIL) + MIN_TAIL
        lo = arcs[-2] + gaps[-1]
        hi = s_base[-1] - 0.02
        last = _bisect_last(build, lo, hi, target) if hi > lo else None
        if last is None:
            return None
    else:
        last = float(arcs[-1])
        if last > s_base[-1] - 0.02:
            return None
    gr = _goal_checks(build(last), family)
    if gr is None:
        return None
    away = _away_side(fixed_end, build(last).fixtures)
    for _ in range(1 if layout_kind == "straight" else LAYOUT_DRAWS):  # straight: one layout
        layout = _initial_layout(rng, layout_kind, fixed_end, cable, away)
        init_line = _initial_line(cable, fixed_end, layout, table)
        if init_line is None:
            continue
        scn = build(last, layout)
        if _start_checks(scn, init_line, family):
            return _Draw(scn, gr)
    return None


def _needed(build, s: float) -> float | None:
    try:
        scn = build(s)
        return goal_route(scn.goal_signs(), scn.fixture_points(), scn.cable_reach()).needed
    except (PlanningError, ScenarioError):
        return None


def _bisect_last(build, lo: float, hi: float, target: float, tol: float = 5e-4) -> float | None:
    """Arc position of the last fixture at which the goal needs ``target`` m of cable."""
    n_lo = _needed(build, lo)
    if n_lo is None or n_lo > target:
        return None
    n_hi = _needed(build, hi)
    if n_hi is None or n_hi < target:
        return None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        n_mid = _needed(build, mid)
        if n_mid is None:
            return None
        if abs(n_mid - target) <= tol:
            return mid
        if n_mid < target:
            lo = mid
        else:
            hi = mid
    return None


def generate_hard_scenario(
    seed: int,
    family: str | None = None,
    *,
    table_size: tuple[float, float] = (1.0, 0.8),
    jitter: Jitter | None = None,
    max_attempts: int = 2000,
) -> Scenario:
    """A hard scenario of one family (module docstring), feasible and plannable by construction.

    Args:
        seed: seed of ``np.random.default_rng``; same seed and arguments, same scenario. The
            ``hard`` suite uses the seeds of :mod:`cableroute.scenario.seeds`.
        family: one of :data:`HARD_FAMILIES`; default :func:`family_of_seed`.
        table_size: (x, y) table extent, m.
        jitter: per-trial randomisation recorded in the scenario (default :class:`Jitter`).
        max_attempts: draws before giving up.

    Returns:
        The scenario, named ``hard-<seed>-<family>``; its description starts with
        ``family=<family>`` and states the draw (fixtures, layout, cable, cable the goal needs).

    Raises:
        ScenarioError: unknown family, or no valid draw in ``max_attempts``.
    """
    from cableroute.scenario.generate import check_seed, check_table_size

    check_seed(seed, "generate_hard_scenario")
    fam = family_of_seed(seed) if family is None else family
    if fam not in HARD_FAMILIES:
        raise ScenarioError(
            f"generate_hard_scenario: unknown family {fam!r}; choose one of {', '.join(HARD_FAMILIES)}"
        )
    rng = np.random.default_rng(seed)
    cable = PRESETS[str(rng.choice(list(PRESETS)))]
    layout_kind = str(rng.choice(HARD_LAYOUTS, p=LAYOUT_WEIGHTS))
    table = check_table_size(table_size, "generate_hard_scenario")
    for _ in range(max_attempts):
        draw = _attempt(rng, fam, cable, table, layout_kind, jitter or Jitter())
        if draw is None:
            continue
        return _describe(draw, int(seed), fam, layout_kind)
    raise ScenarioError(
        f"generate_hard_scenario: no valid {fam} scenario with the {cable.name} cable in "
        f"{max_attempts} attempts (seed {seed})"
    )


def _describe(draw: _Draw, seed: int, family: str, layout_kind: str) -> Scenario:
    scn, gr = draw.scenario, draw.route
    fx = scn.fixtures
    n_ch = sum(f.kind == "channel" for f in fx)
    radii = [f.post_radius for f in fx]
    heights = [f.post_height for f in fx]
    tail = scn.cable.length - gr.clamp - gr.route.length
    text = (
        f"family={family}; generated hard scenario: seed={seed}, {len(fx)} fixtures "
        f"({len(fx) - n_ch} single, {n_ch} channel), {layout_kind} initial cable, cable "
        f"{scn.cable.name}, post radii {min(radii) * 100:.1f}-{max(radii) * 100:.1f} cm, heights "
        f"{min(heights) * 100:.1f}-{max(heights) * 100:.1f} cm; the taut goal needs "
        f"{gr.needed:.3f} m of the {scn.cable.length:g} m cable ({gr.fraction:.0%}), "
        f"{tail:.3f} m left past the last post"
    )
    return Scenario(
        name=f"hard-{seed}-{family}",
        cable=scn.cable,
        fixed_end=tuple(float(v) for v in scn.fixed_end),  # type: ignore[arg-type]
        fixtures=scn.fixtures,
        layout=scn.layout,
        jitter=scn.jitter,
        table_size=scn.table_size,
        description=text,
    )


def family_of(scenario_name: str) -> str | None:
    """The family in a hard scenario's name (``hard-<seed>-<family>``), or None."""
    for fam in HARD_FAMILIES:
        if scenario_name.startswith("hard-") and scenario_name.endswith(f"-{fam}"):
            return fam
    return None


__all__ = [
    "CHANNEL_ANGLE_MAX",
    "ANGLED_CHANNEL",
    "HARD_FAMILIES",
    "HARD_LAYOUTS",
    "LONG_ROUTE_FRACTION",
    "POST_HEIGHT_RANGE",
    "POST_RADIUS_RANGE",
    "SHORT_TAIL",
    "channel_angles",
    "family_of",
    "family_of_seed",
    "generate_hard_scenario",
]
