"""The judge: whether a step or an episode met its goal, and how a failed step failed.

The executor, the simulated task, the Gym environment and the annotator all decide success and
failure modes with these functions (the paper's modes: A over-stretching, B slack and failed to
cross, C far-off prediction, D wrongly estimated cable state).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.types import FixturePoint
from cableroute.execution.config import Limits
from cableroute.execution.records import StepRecord


def overload(monitor: dict[str, Any]) -> tuple[float, float]:
    """(strain, fixture force) that failure mode A is judged on, from a monitor reading.

    Over-stretching is what the robots' pulling does: the load *sustained* while they held the
    cable (see :mod:`cableroute.sim.monitors`), falling back to the held maxima and then to the
    plain maxima for monitors (e.g. a real rig's) that do not tell them apart.
    """
    keys = (
        ("sustained_held_strain", "max_held_strain", "max_edge_strain"),
        ("sustained_held_fixture_force", "max_held_fixture_force", "max_fixture_force"),
    )
    values = []
    for names in keys:
        found = next((monitor[k] for k in names if k in monitor), 0.0)
        values.append(float(found))
    return values[0], values[1]


def overstretched(monitor: Mapping[str, Any], limits: Limits) -> str:
    """Why a monitor reading counts as over-stretching (failure mode A), or ``""`` if it does
    not: the load judged by :func:`overload` exceeds ``limits``."""
    strain, force = overload(dict(monitor))
    if strain > limits.max_edge_strain or force > limits.max_fixture_force:
        return f"over-stretching: strain {strain:.1%}, fixture force {force:.1f} N"
    return ""


def classify_step(
    rec: StepRecord, far_off: bool, limits: Limits, why_not: str = "", lost: str = ""
) -> tuple[str | None, str]:
    """Failure mode of one executed step (None: it reached its target) and why.

    Order: over-stretching (A) first, then a lost or wrong state estimate (D), a step that also
    flipped another fixture (B), success, a far-off prediction or failed grasp (C), slack (B).
    ``why_not``: the judge's reason the target was not reached (reported with mode B);
    ``lost``: why the robot stopped acting on a lost estimate during the step ("": it did not).
    """
    why = overstretched(rec.monitor, limits)
    if why:
        return "A", why
    if lost:
        return "D", lost
    if rec.observed_after != rec.state_after:
        return "D", "estimated spatial state differs from the ground truth"
    if rec.reached and rec.disturbed:
        return "B", f"the step also flipped {', '.join(rec.disturbed)}"
    if rec.reached:
        return None, ""
    if far_off:
        return "C", "far-off prediction"
    return "B", f"slack: {why_not}" if why_not else "slack: the cable did not cross the fixture"


def episode_success(verdict: Verdict, steps: Sequence[StepRecord]) -> bool:
    """An episode succeeds when the strict verdict on the final cable for the goal is a
    success and no step over-stretched the cable."""
    return verdict.success and not any(s.failure_mode == "A" for s in steps)


# --------------------------------------------------------------------------- strict geometry
PAST_POST = 0.01
"""m: the cable must run on at least this far, plus its distance from the post's surface (up to
:data:`PAST_POST_GAP`), past its closest point to a post; else it ends at the post or short of
it, and a post the cable never reaches is not passed."""

PAST_POST_GAP = 0.05
"""m: the most a post's distance from the cable adds to :data:`PAST_POST` (a cable that stops
at its closest approach to a post 10 cm away has not passed it)."""

WRAP_TURNS = 0.9
"""Turns round a post from which a cable counts as wrapped round it (never intended)."""


@dataclass(frozen=True)
class FixtureVerdict:
    """Whether the cable realises the wanted side of one fixture point, and why not.

    Attributes:
        name: the fixture point.
        wanted: the wanted sign (+1: the post left of the cable).
        side: the side the cable passes it on (segment-based, +1/-1).
        ok: the wanted side is realised physically (see :func:`judge_route`).
        reason: why not (empty when ``ok``).
    """

    name: str
    wanted: int
    side: int
    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class Verdict:
    """The strict, physical verdict on a cable and a set of wanted sides.

    Attributes:
        fixtures: one verdict per fixture point, in spatial-state order.
        self_crossing: the cable passes through itself somewhere.
        reason: the first problem found, one line (empty when ``success``).
    """

    fixtures: tuple[FixtureVerdict, ...]
    self_crossing: bool = False
    reason: str = ""

    @property
    def success(self) -> bool:
        """Every fixture point realised and the cable whole."""
        return not self.self_crossing and all(f.ok for f in self.fixtures)

    def ok(self, index: int) -> bool:
        """Whether fixture point ``index`` is realised (and the cable does not pass through
        itself)."""
        return not self.self_crossing and self.fixtures[index].ok

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "success": self.success,
            "self_crossing": self.self_crossing,
            "reason": self.reason,
            "fixtures": [asdict(f) for f in self.fixtures],
        }


def _channel_pairs(points: Sequence[FixturePoint], wanted: Sequence[int]) -> dict[int, int]:
    """Index -> partner index for channel posts whose wanted signs put the cable *between*
    them (one post on each side)."""
    pairs: dict[int, int] = {}
    for i, p in enumerate(points):
        if p.kind != "channel" or i in pairs:
            continue
        for j in range(i + 1, len(points)):
            q = points[j]
            if q.kind == "channel" and q.fixture == p.fixture and wanted[i] != wanted[j]:
                pairs[i], pairs[j] = j, i
                break
    return pairs


def _gap_crossings(
    xyz: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> list[float]:
    """Heights (m) at which the cable polyline crosses the segment a-b (table plane)."""
    p, d = xyz[:-1, :2], np.diff(xyz[:, :2], axis=0)
    e = b - a
    denom = d[:, 0] * e[1] - d[:, 1] * e[0]
    ok = np.abs(denom) > 1e-12
    ap = a - p
    t = np.where(ok, (ap[:, 0] * e[1] - ap[:, 1] * e[0]) / np.where(ok, denom, 1.0), -1.0)
    u = np.where(ok, (ap[:, 0] * d[:, 1] - ap[:, 1] * d[:, 0]) / np.where(ok, denom, 1.0), -1.0)
    hit = ok & (t >= 0.0) & (t < 1.0) & (u >= 0.0) & (u <= 1.0)
    z = xyz[:-1, 2] + t * np.diff(xyz[:, 2])
    return [float(v) for v in z[hit]]


def _segment_distances(xyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """(S, S) smallest 3-D distance between every two segments of a polyline."""
    p, d = xyz[:-1], np.diff(xyz, axis=0)
    n = len(p)
    best = np.full((n, n), np.inf)
    # sample each segment at 5 points and take the point-to-segment distance to the others:
    # exact enough at the ~2 cm segment length of a simulated or estimated cable
    ts = np.linspace(0.0, 1.0, 5)
    samples = p[:, None, :] + ts[None, :, None] * d[:, None, :]  # (S, 5, 3)
    l2 = np.maximum(np.sum(d**2, axis=1), 1e-18)
    for k in range(len(ts)):
        q = samples[:, k, :]  # (S, 3) one sample per segment
        w = q[:, None, :] - p[None, :, :]  # (S, S, 3)
        t = np.clip(np.einsum("ijk,jk->ij", w, d) / l2[None, :], 0.0, 1.0)
        closest = p[None, :, :] + t[..., None] * d[None, :, :]
        dist = np.linalg.norm(q[:, None, :] - closest, axis=2)
        best = np.minimum(best, dist)
    return np.minimum(best, best.T)


def passes_through_itself(xyz: NDArray[np.floating], cable_radius: float) -> bool:
    """Whether two parts of the cable (not neighbours along it) come closer than one cable
    radius: the strands interpenetrate (a cable lying across itself keeps a diameter apart)."""
    pts = np.asarray(xyz, dtype=float)
    if pts.shape[0] < 5 or cable_radius <= 0.0:
        return False
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    spacing = float(np.median(seg)) if seg.size else 0.0
    near = max(2, int(np.ceil(4.0 * cable_radius / max(spacing, 1e-9))) + 1)
    dist = _segment_distances(pts)
    idx = np.arange(len(dist))
    far = np.abs(idx[:, None] - idx[None, :]) > near
    return bool(np.any(dist[far] < cable_radius))


def judge_route(
    cable: NDArray[np.floating],
    points: Sequence[FixturePoint],
    wanted: Sequence[int],
    cable_radius: float,
    past_margin: float = 0.0,
) -> Verdict:
    """The strict verdict on a cable (its centre line) for wanted fixture sides.

    Per fixture point, from the geometry (the cable's 3-D centre line and the post cylinders):

    - a single post (or a channel post the cable passes outside): the cable passes it on the
      wanted side, its closest point to the post lies inside the cable (the cable runs on
      :data:`PAST_POST` plus its distance from the post's surface, up to
      :data:`PAST_POST_GAP`, beyond it: a post the cable ends short of is not passed),
      and the cable runs below the post's top there (a cable resting on the post is not beside
      it);
    - a channel whose wanted sides put the cable between its posts: the cable crosses the gap
      between the two post surfaces exactly once, below both tops, with each post on its
      wanted side;
    - no post may have the cable wrapped round it (:data:`WRAP_TURNS` or more).

    The cable must not pass through itself (:func:`passes_through_itself`).

    Args:
        cable: (M, 3) centre line from the fixed end, table frame, m (simulator vertices or
            estimated nodes).
        points: the K fixture points (positions, radii, heights).
        wanted: (K,) wanted signs.
        cable_radius: m.
        past_margin: m the cable must run on past each post beyond :data:`PAST_POST` (0: the
            judge; a robot checking its own estimate asks for more, for the estimate's error).

    Returns:
        The :class:`Verdict`.
    """
    from cableroute.core.spatial import project_onto_cable, winding_turns

    xyz = np.asarray(cable, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or xyz.shape[0] < 3 or not np.all(np.isfinite(xyz)):
        raise ValueError(f"cable must be a finite (M>=3, 3) array, got shape {np.shape(cable)}")
    want = [int(w) for w in wanted]
    if len(want) != len(points):
        raise ValueError(f"{len(want)} wanted signs for {len(points)} fixture points")
    if not points:
        return Verdict((), passes_through_itself(xyz, cable_radius))
    centres = np.array([p.position for p in points], dtype=float).reshape(-1, 2)
    proj = project_onto_cable(xyz, centres)
    turns = np.abs(winding_turns(xyz, centres))
    seg = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
    z_at = np.interp(proj.arc_length, np.concatenate([[0.0], np.cumsum(seg)]), xyz[:, 2])
    pairs = _channel_pairs(points, want)
    out: list[FixtureVerdict] = []
    for i, p in enumerate(points):
        side = int(proj.side[i]) or 1
        why = ""
        if turns[i] >= WRAP_TURNS:
            why = f"the cable is wrapped {turns[i]:.1f} turns round {p.name}"
        elif side != want[i]:
            why = f"{p.name} is on the wrong side of the cable"
        elif i in pairs:
            q = points[pairs[i]]
            a, b = np.asarray(p.position, float), np.asarray(q.position, float)
            axis = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
            crossings = _gap_crossings(xyz, a + p.radius * axis, b - q.radius * axis)
            top = min(p.height, q.height)
            if len(crossings) != 1:
                why = f"the cable crosses the gap of {p.fixture} {len(crossings)} times, not once"
            elif crossings[0] >= top:
                why = f"the cable lies on top of {p.fixture}, not through it"
        elif proj.length - proj.arc_length[i] < PAST_POST + past_margin + min(
            max(float(proj.distance[i]) - p.radius - cable_radius, 0.0), PAST_POST_GAP
        ):
            why = f"the cable ends short of {p.name}"
        elif z_at[i] >= p.height:
            why = f"the cable rests on top of {p.name}"
        out.append(FixtureVerdict(p.name, want[i], side, not why, why))
    crossing = passes_through_itself(xyz, cable_radius)
    first = next((f.reason for f in out if not f.ok), "")
    reason = "the cable passes through itself" if crossing else first
    return Verdict(tuple(out), crossing, reason)
