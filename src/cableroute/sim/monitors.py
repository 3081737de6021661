"""Safety monitors read after every physics step.

They measure what later tells the failure modes apart: over-stretching (mode A: edge strain,
total length ratio, force on a fixture) from slack (mode B), plus gripper-fixture collisions and
a cable leaving the table.

Over-stretching is judged on *sustained* load: the value a quantity stayed above for
``SUSTAIN_TIME`` seconds while a robot held the cable. A simulated rod rings briefly when a
grasp opens or a cable slips off a post, with single edges far above the limit while the cable
as a whole is slack; no cable or fixture breaks from that, and no human supervisor (the paper's
judge of mode A) would see it (measurements: docs/decisions.md). The instantaneous maxima are
kept in the reading as well.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from cableroute.sim.world import CableWorld

COLLISION_CHECK_EVERY = 10
"""Gripper-fixture distance queries are cheap but not free: run them every this many steps."""

COLLISION_TOLERANCE = 0.0015
"""m: a gripper-post penetration deeper than this counts as a collision (the arms' collision
detection allows 1 mm; the check runs every ``COLLISION_CHECK_EVERY`` steps)."""

SUSTAIN_TIME = 0.05
"""s: how long a load must last to count as sustained (see the module docstring)."""


class SustainedMax:
    """Largest value a signal stayed at or above for ``window`` consecutive samples.

    Samples pushed with ``active=False`` (nobody holds the cable) break the run.
    """

    def __init__(self, window: int):
        if window < 1:
            raise ValueError(f"window must be >= 1 sample, got {window}")
        self._recent: deque[float] = deque(maxlen=int(window))
        self.value = 0.0

    def reset(self) -> None:
        """Forget everything."""
        self._recent.clear()
        self.value = 0.0

    def push(self, sample: float, active: bool = True) -> None:
        """Add one sample."""
        if not active:
            self._recent.clear()
            return
        self._recent.append(float(sample))
        if len(self._recent) == self._recent.maxlen:
            self.value = max(self.value, min(self._recent))


@dataclass(frozen=True)
class MonitorReading:
    """Maxima of the monitored quantities since the last reset.

    Attributes:
        max_edge_strain: largest (edge length / rest length - 1) of any cable edge.
        max_held_strain: the same while a robot held the cable (what a robot's pulling did;
            excludes the elastic snap-back after a release).
        max_held_fixture_force: largest post contact force while a robot held the cable, N.
        sustained_held_strain: largest strain that lasted ``SUSTAIN_TIME`` while a robot held
            the cable (what mode A is judged on).
        sustained_held_fixture_force: the same for the post contact force, N.
        max_length_ratio: largest (cable length / rest length).
        length_ratio: the current cable length / rest length.
        max_fixture_force: largest total contact normal force on any one post, N.
        fixture_forces: per post, the largest total contact normal force, N.
        gripper_fixture_collision: whether a gripper finger or palm ever penetrated a post by
            more than the arms' collision tolerance (their collision detection should prevent it).
        collisions: names of the (gripper, post) pairs that collided.
        cable_off_table: whether any cable vertex left the table top.
        safety_stops: motions a robot stopped because its wrist tension was too high.
        collision_stops: motions a robot's collision detection stopped (a gripper at a post or
            the table).
        max_wrist_tension: largest wrist tension a holding robot's sensor read, N (what the
            robots sensed, for comparison with the physics quantities above).
        steps: physics steps since the last reset.
    """

    max_edge_strain: float
    max_held_strain: float
    max_held_fixture_force: float
    sustained_held_strain: float
    sustained_held_fixture_force: float
    max_length_ratio: float
    length_ratio: float
    max_fixture_force: float
    fixture_forces: tuple[float, ...]
    gripper_fixture_collision: bool
    collisions: tuple[str, ...]
    cable_off_table: bool
    safety_stops: int
    collision_stops: int
    max_wrist_tension: float
    steps: int

    def to_dict(self) -> dict:
        """JSON-serialisable dict."""
        return asdict(self)


class SafetyMonitor:
    """Accumulates :class:`MonitorReading` maxima for one :class:`CableWorld`."""

    def __init__(self, world: CableWorld, sustain_time: float = SUSTAIN_TIME):
        self.world = world
        self._window = max(1, int(round(sustain_time / world.timestep)))
        m = world.model
        self._rest = world.scenario.cable.edge_length
        self._length = world.scenario.cable.length
        self._finger_geoms = [
            (g, m.geom(f"{g}:{part}").id)
            for g in ("robot0", "robot1")
            for part in ("finger_a", "finger_b", "palm")
        ]
        self._post_names = [p.name for p in world.fixture_points]
        self._post_index = {int(gid): i for i, gid in enumerate(world.post_geoms)}
        self._post_ids = np.asarray(world.post_geoms, dtype=int)
        self._post_lookup = np.full(world.model.ngeom + 1, -1, dtype=int)  # [-1] for flex contacts
        self._post_lookup[self._post_ids] = np.arange(len(self._post_ids))
        self._fromto = np.zeros(6)
        tx, ty = world.scenario.table_size
        self._half_table = (tx / 2, ty / 2)
        self.reset()

    def reset(self) -> None:
        """Forget the maxima (called at the start of every primitive)."""
        k = len(self._post_names)
        self._max_strain = 0.0
        self._max_held_strain = 0.0
        self._held_now = False
        self._max_held_force = 0.0
        self._sustained_strain = SustainedMax(self._window)
        self._sustained_force = SustainedMax(self._window)
        self._max_ratio = 0.0
        self._ratio = 1.0
        self._forces = np.zeros(k)
        self._collisions: set[str] = set()
        self._off_table = False
        self._steps = 0
        self._stops = 0
        self._collision_stops = 0
        self._max_tension = 0.0
        # the physics quantities of this step: the judge's, never read by a robot
        self._strain = 0.0
        self._fixture_force = 0.0

    def note_safety_stop(self) -> None:
        """Count a robot's protective stop (its wrist tension stopped a motion)."""
        self._stops += 1

    def note_collision_stop(self) -> None:
        """Count a motion that a robot's collision detection stopped."""
        self._collision_stops += 1

    def note_wrist_tension(self, tension: float) -> None:
        """Record a holding robot's wrist tension reading, N."""
        self._max_tension = max(self._max_tension, float(tension))

    def update(self) -> None:
        """Read the monitors once (called by ``CableWorld.step`` after each physics step).

        Runs after every physics step, so it reads the cable through a view of MuJoCo's array
        and keeps to a few array operations (``benchmarks/sim_speed.py`` prints its share)."""
        verts = self.world.vertex_view()
        diff = verts[1:] - verts[:-1]
        edges = np.sqrt((diff * diff).sum(axis=1))  # np.linalg.norm's own arithmetic
        strain = float(edges.max()) / self._rest - 1.0
        self._strain = strain
        if strain > self._max_strain:
            self._max_strain = strain
        held = any(r.holding for r in self.world.robots)
        self._held_now = held
        if held and strain > self._max_held_strain:
            self._max_held_strain = strain
        self._ratio = float(edges.sum()) / self._length
        if self._ratio > self._max_ratio:
            self._max_ratio = self._ratio
        if not self._off_table:
            reach = np.abs(verts[:, :2]).max(axis=0)
            self._off_table = bool(
                reach[0] > self._half_table[0]
                or reach[1] > self._half_table[1]
                or verts[:, 2].min() < -0.01
            )
        self._read_contact_forces()
        self._steps += 1
        if self._steps % COLLISION_CHECK_EVERY == 1:
            self._read_collisions()
        self._sustained_strain.push(strain, held)
        self._sustained_force.push(self._fixture_force, held)

    def _read_contact_forces(self) -> None:
        d = self.world.data
        ncon = d.ncon
        self._fixture_force = 0.0
        if ncon == 0 or not self._post_index:
            return
        contact = d.contact
        geoms = contact.geom[:ncon]
        hit = self._post_lookup[geoms] >= 0
        either = hit[:, 0] | hit[:, 1]
        if not either.any():
            return
        rows = np.flatnonzero(either)
        # elliptic cones: the first row of a contact's constraint block is its normal force
        normal = np.abs(d.efc_force[contact.efc_address[rows]])
        posts = np.where(hit[rows, 0], geoms[rows, 0], geoms[rows, 1])
        step_force = np.bincount(
            self._post_lookup[posts], weights=normal, minlength=self._forces.size
        )
        self._fixture_force = float(step_force.max())
        np.maximum(self._forces, step_force, out=self._forces)
        if self._held_now and self._fixture_force > self._max_held_force:
            self._max_held_force = self._fixture_force

    def _read_collisions(self) -> None:
        m, d = self.world.model, self.world.data
        for gname, gid in self._finger_geoms:
            # only fingers near the table can touch a post
            if d.geom_xpos[gid][2] > 0.12:
                continue
            for post_name, pid in zip(self._post_names, self.world.post_geoms, strict=True):
                dist = mujoco.mj_geomDistance(m, d, gid, int(pid), 0.01, self._fromto)
                if dist < -COLLISION_TOLERANCE:
                    self._collisions.add(f"{gname}/{post_name}")

    def reading(self) -> MonitorReading:
        """The maxima since the last reset."""
        return MonitorReading(
            max_edge_strain=self._max_strain,
            max_held_strain=self._max_held_strain,
            max_held_fixture_force=self._max_held_force,
            sustained_held_strain=self._sustained_strain.value,
            sustained_held_fixture_force=self._sustained_force.value,
            max_length_ratio=self._max_ratio,
            length_ratio=self._ratio,
            max_fixture_force=float(self._forces.max()) if self._forces.size else 0.0,
            fixture_forces=tuple(float(f) for f in self._forces),
            gripper_fixture_collision=bool(self._collisions),
            collisions=tuple(sorted(self._collisions)),
            cable_off_table=self._off_table,
            safety_stops=self._stops,
            collision_stops=self._collision_stops,
            max_wrist_tension=self._max_tension,
            steps=self._steps,
        )
