"""Simulated parallel-jaw grippers (MuJoCo mocap bodies) implementing :class:`cableroute.core.interfaces.Robot`.

What a simulated arm senses is what a real one does: its own pose (the mocap pose = forward
kinematics of the joints), the jaw opening, and a wrist force/torque sensor
(:mod:`cableroute.sim.wrist`). Its protective stops and the force limit read only the wrist
sensors (its own and, for the load the two arms put on a post together, the other arm's); the
cable's strain and the forces on the posts are the judge's, never the arm's.

A pick descends with open jaws (the last centimetres slowly, stopping when the wrist feels a
touch), and grasps only if the cable's centre line runs through the box between the open jaws
(between the fingers' inner faces, within the fingers' width and length); otherwise it fails
and the arm goes back up. A grasp switches on ``connect`` constraints between the gripper and
the two vertices of the edge that crosses the jaws; their anchors start at the vertices' current
offsets (nothing teleports) and move, while the fingers close, to where the closed jaws hold the
cable: on the jaw's centre plane, along the fingers. Holding two adjacent vertices fixes the
local cable direction: the grasp is firm (paper assumption 2).

Every motion is checked against the posts and the table before it runs
(:mod:`cableroute.sim.collision`): it stops before a step that would push a finger, the palm or
the arm link more than ``contact_tolerance`` into them, as a real arm's collision detection does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PrimitiveError
from cableroute.core.gripper import (
    FINGER_HALF,
    FINGERTIP_DEPTH,
    JAW_OPEN_HALF,
    StaticScene,
    clear_descent,
    clearance,
    finger_x,
)
from cableroute.core.interfaces import GraspResult
from cableroute.execution.config import PLACE_SHIFT, RobotLimits
from cableroute.sim.collision import first_blocked
from cableroute.sim.mjcf import GRIPPER_HOME, GRIPPER_NAMES
from cableroute.sim.world import CableWorld
from cableroute.sim.wrist import WristNoise, WristSensor, true_wrench

TABLE_CLEARANCE = 0.001
"""m: the jaws close with the fingertips this far above the table top."""

CONTACT_TOLERANCE = 0.001
"""m: a motion stops before a step that would push a gripper geom deeper than this into a post
or the table (a real arm's collision detection reacts to a small deflection, not to none)."""

CLOSED_GAP = 0.0005
"""m: gap between a closed finger's inner face and the held cable's surface (the constraints
hold the cable; the fingers hug it without squeezing)."""

_DEFAULT = RobotLimits()


@dataclass(frozen=True)
class MotionLimits:
    """Motion and sensing parameters of a simulated arm.

    Attributes:
        max_speed: largest Cartesian speed of the gripper while it holds the cable, m/s.
        transit_speed: largest speed with open jaws (approach, retreat), m/s.
        approach_speed: largest speed of the last ``approach_distance`` of a pick's descent,
            m/s (a guarded move).
        approach_distance: length of the slow end of a pick's descent, m.
        lift_height: height of the gripper (grasp point) while carrying the cable, m.
        close_time: time for the jaws to close, s.
        settle_time: time waited after placing or releasing, s.
        stop_tension: protective stop: a holding motion stops when the wrist tension (the
            magnitude of :meth:`SimRobot.wrist_force`, of this arm or of the other arm while it
            holds the cable) stays above this, N.
        stop_tension_alone: the tension stop while one arm holds the cable alone, N (all its
            tension then goes into the clamp and whatever posts the cable is pulled round;
            None: ``stop_tension``).
        stop_pair_load: a holding motion also stops when, with both arms holding, the
            magnitude of the sum of their two wrist forces (the load the held span puts on the
            posts it is pulled round) stays above this, N (None: no such stop).
        tension_window: how long a load must stay above its stop, s.
        relief_margin: a holding motion that starts with a load above its stop stops only once
            the load has grown by this much, N (it may relieve the load).
        touch_force: a pick's descent stops when the wrist force exceeds this, N (the fingers
            landed on something: the cable, or a post).
        place_touch_force: a place's descent stops when the wrist's upward force has grown by
            this, N (the held cable or a finger landed on a post or on the cable).
        backoff: after a protective stop the arm yields back along its path until both loads
            have fallen below ``release_fraction`` of their stops, at most this far, m.
        yield_speed: speed of that yielding, m/s.
        release_fraction: the load, as a fraction of its stop, the yielding aims at.
        collision_backoff: after a collision stop the arm moves this far back along its path, m.
        contact_tolerance: largest penetration of a gripper geom into a post or the table that
            the collision detection lets a motion reach, m.
        post_margin: a carry passes over a post only with the fingertips this far above its
            top, m; lower carries (a stretch's) go round it (:func:`detour_waypoints`).
        finger_radius: horizontal reach of the closed jaws round the grasp point, m (a detour
            keeps post radius + this from the post's axis).
        place_shift: a place whose descent would bring the gripper down on a post moves to
            the nearest point at most this far where it does not
            (:func:`~cableroute.core.gripper.clear_descent`), m (0: off; the descent then
            stops on the post top and the cable is let go there).
        place_shift_mode: ``"ring"``: every place over a post may move, in any direction;
            ``"axis"``: only a place given a direction (:meth:`SimRobot.place`'s ``along``)
            moves, along it.
        noise: the wrist sensor's noise model.
    """

    max_speed: float = 0.25
    transit_speed: float = 0.8
    approach_speed: float = 0.15
    approach_distance: float = 0.02
    lift_height: float = 0.09
    close_time: float = 0.2
    settle_time: float = 0.3
    stop_tension: float = _DEFAULT.stop_tension
    stop_tension_alone: float | None = _DEFAULT.stop_tension_alone
    stop_pair_load: float | None = _DEFAULT.stop_pair_load
    tension_window: float = _DEFAULT.sustain_time
    relief_margin: float = 1.0
    touch_force: float = 1.5
    place_touch_force: float = 3.0
    backoff: float = 0.03
    yield_speed: float = 0.1
    release_fraction: float = 0.8
    collision_backoff: float = 0.005
    contact_tolerance: float = CONTACT_TOLERANCE
    post_margin: float = 0.01
    finger_radius: float = 0.025
    place_shift: float = PLACE_SHIFT
    place_shift_mode: str = "ring"
    noise: WristNoise = field(default_factory=WristNoise)

    @classmethod
    def from_robot_limits(cls, limits: RobotLimits, **kw) -> MotionLimits:
        """The motion limits of an arm that honours ``limits``."""
        return cls(
            stop_tension=limits.stop_tension,
            stop_tension_alone=limits.stop_tension_alone,
            stop_pair_load=limits.stop_pair_load,
            tension_window=limits.sustain_time,
            **kw,
        )


def _quat_yaw(yaw: float) -> NDArray[np.float64]:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


@dataclass(frozen=True)
class _Crossing:
    """Where the cable's centre line runs between the open jaws (gripper frame)."""

    edge: int  # the crossing edge joins vertices edge and edge + 1
    t: float  # fraction along the edge of the crossing point
    point: NDArray[np.float64]  # (3,) crossing point, gripper frame, m
    along: float  # +1 if the edge runs along the gripper's +y axis, else -1


class SimRobot:
    """One simulated arm: a mocap gripper in a :class:`CableWorld`.

    Args:
        world: the simulated world.
        index: 0 or 1.
        limits: motion and sensing parameters.
        seed: seed of the arm's wrist-sensor noise (the trial's seed; None: 0).

    Attributes:
        safety_stopped: the last holding motion ended in a protective stop (wrist forces) or
            a collision stop.
        stop_reason: ``"force"`` (a protective stop on the wrist forces), ``"collision"``,
            ``"touch"`` (a guarded descent felt a touch) or ``""``, for the last motion.
        place_shifted: how far the last place moved off a post, m (``limits.place_shift``).
    """

    def __init__(
        self,
        world: CableWorld,
        index: int,
        limits: MotionLimits | None = None,
        seed: int | None = None,
    ):
        if index not in (0, 1):
            raise ValueError(f"robot index must be 0 or 1, got {index}")
        self.world = world
        self.index = index
        self.name = GRIPPER_NAMES[index]
        self.limits = limits or MotionLimits()
        self.home = np.array(GRIPPER_HOME[index], dtype=float)
        m = world.model
        self._mocap = world.mocap_index(self.name)
        self._body = m.body(self.name).id
        self._eq = {
            i: m.equality(f"{self.name}:v{i}").id for i in range(2, world.scenario.cable.vertices)
        }
        self._fingers = (m.geom(f"{self.name}:finger_a").id, m.geom(f"{self.name}:finger_b").id)
        self._felt = np.zeros(m.ngeom + 1, dtype=bool)  # the wrist feels fingers and palm
        self._felt[[*self._fingers, m.geom(f"{self.name}:palm").id]] = True
        sc = world.scenario
        tops = np.array([f.post_height for f in sc.fixtures for _ in f.points()], dtype=float)
        self._scene = StaticScene(world.fixture_positions(), sc.post_radii(), tops)
        self._held: list[int] = []
        self._yaw = math.pi / 2  # the scene's gripper frame is the table's: yaw 90 deg
        self._jaw = JAW_OPEN_HALF
        self.safety_stopped = False
        self.stop_reason = ""
        self.place_shifted = 0.0
        self._travelled = np.zeros((1, 3))
        rng = np.random.default_rng([0 if seed is None else int(seed), index])
        self.sensor = WristSensor(self.limits.noise, rng)
        self._sample_period = 1.0 / self.limits.noise.rate
        self._sample_every = max(1, int(round(self._sample_period / world.timestep)))
        self._wrench = np.zeros(6)
        self._sampled_at = -math.inf
        world.robots.append(self)
        self.grasp_height = max(sc.cable.radius, FINGERTIP_DEPTH + TABLE_CLEARANCE)

    # ------------------------------------------------------------ state
    @property
    def position(self) -> NDArray[np.float64]:
        """(3,) grasp-point position, table frame, m."""
        return np.array(self.world.data.mocap_pos[self._mocap], dtype=float)

    @property
    def holding(self) -> bool:
        """Whether the jaws hold the cable."""
        return bool(self._held)

    @property
    def held_vertices(self) -> tuple[int, ...]:
        """Indices of the cable vertices held."""
        return tuple(self._held)

    @property
    def jaw_opening(self) -> float:
        """Distance between the fingers' inner faces, m."""
        return 2.0 * self._jaw

    def _set_pose(self, pos: NDArray[np.float64], yaw: float | None = None) -> None:
        self.world.data.mocap_pos[self._mocap] = pos
        if yaw is not None:
            self._yaw = yaw
            # the jaw closes across the cable: the gripper's y axis (finger width) runs along it
            self.world.data.mocap_quat[self._mocap] = _quat_yaw(self._rot)

    @property
    def _rot(self) -> float:
        """Yaw of the gripper frame, rad (its x axis runs across the jaw)."""
        return self._yaw - math.pi / 2

    def _set_jaw(self, inner_half: float) -> None:
        x = finger_x(inner_half)
        m = self.world.model
        m.geom_pos[self._fingers[0], 0] = x
        m.geom_pos[self._fingers[1], 0] = -x
        self._jaw = float(inner_half)

    # ----------------------------------------------------------- sensing
    def wrist_wrench(self) -> NDArray[np.float64]:
        """(6,) the wrist sensor's latest sample: force (N) and torque about the grasp point
        (N m) that the cable and whatever the fingers and palm touch exert on the gripper, table
        frame, tool weight compensated; sampled at ``limits.noise.rate``."""
        now = self.world.time
        if now - self._sampled_at >= self._sample_period - 1e-9:
            self._wrench = self.sensor.measure(self.true_wrench(), now)
            self._sampled_at = now
        return self._wrench.copy()

    def true_wrench(self) -> NDArray[np.float64]:
        """(6,) the noise-free wrench of :meth:`wrist_wrench` now (the simulator's truth, for
        measurements; the arm itself reads only the sensor)."""
        eqs = np.array([self._eq[i] for i in self._held], dtype=int)
        anchors = self.world.model.eq_data[eqs, 0:3] if eqs.size else np.zeros((0, 3))
        return true_wrench(self.world, self._body, eqs, self._felt, anchors)

    def wrist_force(self) -> NDArray[np.float64]:
        """(3,) the force the held cable (and whatever the fingers touch) exerts on the gripper,
        table frame, N, tool weight compensated (see :meth:`wrist_wrench`)."""
        return self.wrist_wrench()[:3]

    def tension(self) -> float:
        """Magnitude of :meth:`wrist_force`, N."""
        return float(np.linalg.norm(self.wrist_force()))

    def _loads(self) -> tuple[float, float, int]:
        """(largest wrist tension of the arms that hold the cable, magnitude of the sum of the
        two arms' wrist forces when both hold it (else 0), number of arms holding), N: what the
        stops act on."""
        forces = [r.wrist_force() for r in self.world.robots if r.holding]
        if not forces:
            return 0.0, 0.0, 0
        tension = max(float(np.linalg.norm(f)) for f in forces)
        pair = float(np.linalg.norm(forces[0] + forces[1])) if len(forces) == 2 else 0.0
        return tension, pair, len(forces)

    def _overloaded(self, fraction: float = 1.0, floor: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Whether a load exceeds ``fraction`` of its stop, or ``floor`` (tension, pair load)
        where that is higher (and records the tension read)."""
        tension, pair, holders = self._loads()
        self.world.monitor.note_wrist_tension(tension)
        lim = self.limits
        stop = lim.stop_tension
        if holders == 1 and lim.stop_tension_alone is not None:
            stop = lim.stop_tension_alone
        pair_stop = math.inf if lim.stop_pair_load is None else lim.stop_pair_load
        return tension > max(fraction * stop, floor[0]) or pair > max(
            fraction * pair_stop, floor[1]
        )

    # ----------------------------------------------------------- motion
    def _trajectory(self, path: NDArray[np.floating], speed: float) -> NDArray[np.float64]:
        """(n, 3) the poses of a minimum-jerk traversal of ``path`` from here, one per step."""
        pts = np.asarray(path, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(pts)):
            raise PrimitiveError(f"{self.name}: motion path contains NaN/Inf")
        pts = np.vstack([self.position, pts])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        length = float(seg.sum())
        if length < 1e-6:
            return np.zeros((0, 3))
        # min-jerk peak speed = 1.875 * length / T
        duration = max(1.875 * length / speed, 0.1)
        n = max(1, int(math.ceil(duration / self.world.timestep)))
        s = np.arange(1, n + 1) / n
        arc = length * (10 * s**3 - 15 * s**4 + 6 * s**5)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        return np.stack([np.interp(arc, cum, pts[:, d]) for d in range(3)], axis=1)

    def move(
        self,
        path: NDArray[np.floating],
        *,
        speed: float | None = None,
        guard_touch: bool = False,
        guard_tension: bool = True,
        touch_from: NDArray[np.floating] | None = None,
    ) -> bool:
        """Follow way-points (P, 3), table frame, m, at bounded speed with a smooth profile.

        The whole polyline is traversed with a minimum-jerk time law, so velocity is continuous
        and zero at both ends; the peak speed stays below ``speed`` (default
        ``limits.max_speed`` holding, ``limits.transit_speed`` with open jaws). The motion stops
        early (and ``stop_reason`` says why) before a step that would push the gripper into a
        post or the table, when it holds the cable and a holding arm's wrist tension stays above
        ``limits.stop_tension`` or, both holding, their summed force above
        ``limits.stop_pair_load`` (``guard_tension``), or, with ``guard_touch``, when the wrist
        force exceeds ``limits.touch_force`` (open jaws, sensor tared) or its upward component
        has grown by ``limits.place_touch_force`` since ``touch_from`` (a wrist force reading
        taken before a holding descent).

        Returns:
            True if the motion reached its end.
        """
        self.stop_reason = ""
        if speed is None:
            speed = self.limits.max_speed if self.holding else self.limits.transit_speed
        poses = self._trajectory(path, speed)
        if not len(poses):
            return True
        lim = self.limits
        start = float(clearance(self.position[None], self._rot, self._jaw, self._scene)[0])
        blocked = first_blocked(
            clearance(poses, self._rot, self._jaw, self._scene), start, lim.contact_tolerance
        )
        n = len(poses) if blocked is None else blocked
        need = max(1, int(round(lim.tension_window / self._sample_period)))
        over = 0
        floor = (0.0, 0.0)
        if guard_tension and self.holding:
            # a motion that starts loaded (after a stop) may go on while it does not add to it:
            # the way to relieve a load is to move
            tension, pair, _ = self._loads()
            floor = (tension + lim.relief_margin, pair + lim.relief_margin)
        self._travelled = np.vstack([self.position[None], poses[:n]])
        for k in range(n):
            self._set_pose(poses[k])
            self.world.step(1)
            if (k + 1) % self._sample_every:
                continue
            if guard_touch:
                if touch_from is None:
                    touched = self.tension() > lim.touch_force
                else:
                    touched = self.wrist_force()[2] - touch_from[2] > lim.place_touch_force
                if touched:
                    self.stop_reason = "touch"
                    return False
            if self.holding:
                over = over + 1 if self._overloaded(floor=floor) and guard_tension else 0
                if over >= need:
                    self._travelled = self._travelled[: k + 2]
                    self.world.monitor.note_safety_stop()
                    self.safety_stopped = True
                    self.stop_reason = "force"
                    return False
        if blocked is not None:
            self.world.monitor.note_collision_stop()
            self.safety_stopped = True
            self.stop_reason = "collision"
            return False
        return True

    def _wait(self, seconds: float) -> None:
        self.world.run(seconds)

    def pick(
        self,
        x: float,
        y: float,
        yaw: float,
        lift: float | None = None,
        height: float | None = None,
    ) -> GraspResult:
        """Approach (x, y) from above, close the jaws across a cable running along ``yaw``, lift.

        ``yaw`` is the cable direction at the pick point (rad, table frame); the jaws close
        perpendicular to it (paper IV-C2). ``lift``: height to lift to after the grasp, m
        (default ``limits.lift_height``). ``height``: the cable's centre-line height at the
        pick point (a cable resting on a post top); the jaws close there, never lower than
        the fingertips' clearance above the table (None: that lowest height).

        The descent is a guarded move: it stops where the fingers touch something (the wrist
        force exceeds ``limits.touch_force``) or would hit a post. The jaws then close only if
        the cable's centre line runs between them; otherwise the pick fails and the arm goes
        back up with open jaws.
        """
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return GraspResult(False, f"{self.name}: non-finite pick target ({x}, {y}, {yaw})")
        if self.holding:
            return GraspResult(False, f"{self.name}: already holding the cable")
        jaw_z = self.grasp_height
        if height is not None and math.isfinite(height):
            jaw_z = max(jaw_z, float(height))
        lim = self.limits
        slow = jaw_z + lim.approach_distance
        approach = max(lim.lift_height, slow)
        lift = lim.lift_height if lift is None else float(lift)
        self._set_jaw(JAW_OPEN_HALF)
        self._set_pose(self.position, yaw)
        self.move([[x, y, approach]], guard_tension=False)
        self.sensor.zero(self.world.time)  # tare with open jaws, clear of the cable
        if approach > slow + 1e-6:
            self.move([[x, y, slow]], guard_touch=True, guard_tension=False)
        if self.stop_reason == "":
            self.move(
                [[x, y, jaw_z]], speed=lim.approach_speed, guard_touch=True, guard_tension=False
            )
        stopped = self.stop_reason
        crossing = self._jaw_crossing()
        if crossing is None:
            why = f"no cable between the open jaws at ({x:.3f}, {y:.3f}, {self.position[2]:.3f})"
            if stopped:
                why += f" (the descent stopped: {stopped})"
            self.move([[x, y, approach]], guard_tension=False)
            return GraspResult(False, f"{self.name}: grasp failed: {why}")
        if crossing.edge + 1 < 2:
            self.move([[x, y, approach]], guard_tension=False)
            return GraspResult(
                False, f"{self.name}: grasp failed: the cable between the jaws is clamped"
            )
        self._close_on(crossing)
        self.move([[x, y, lift]])
        grip = self._to_world(crossing.point)
        nearest = crossing.edge if crossing.t < 0.5 and crossing.edge >= 2 else crossing.edge + 1
        return GraspResult(True, "", (float(grip[0]), float(grip[1])), int(nearest))

    def _to_gripper(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        rot = _yaw_matrix(self._rot)
        return (np.asarray(pts, dtype=float) - self.position) @ rot

    def _to_world(self, pt: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.position + _yaw_matrix(self._rot) @ np.asarray(pt, dtype=float)

    def _jaw_crossing(self) -> _Crossing | None:
        """The edge of the cable's centre line that runs through the box between the open jaws
        (between the fingers' inner faces, within their width and length), nearest the jaw
        centre; None if none does."""
        verts = self._to_gripper(self.world.cable_vertices())
        a, b = verts[:-1], verts[1:]
        lo = np.array([-self._jaw, -FINGER_HALF[1], -FINGERTIP_DEPTH])
        hi = np.array([self._jaw, FINGER_HALF[1], 2 * FINGER_HALF[2] - FINGERTIP_DEPTH])
        d = b - a
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (lo - a) / d
            t1 = (hi - a) / d
        tmin = np.where(
            d != 0, np.minimum(t0, t1), np.where((a >= lo) & (a <= hi), -np.inf, np.inf)
        )
        tmax = np.where(
            d != 0, np.maximum(t0, t1), np.where((a >= lo) & (a <= hi), np.inf, -np.inf)
        )
        enter = np.maximum(tmin.max(axis=1), 0.0)
        leave = np.minimum(tmax.min(axis=1), 1.0)
        hits = np.nonzero(enter <= leave)[0]
        if hits.size == 0:
            return None
        # on each crossing piece, the point nearest the grasp point (the gripper origin)
        dh, ah = d[hits], a[hits]
        t = np.clip(
            -(ah * dh).sum(axis=1) / np.maximum((dh * dh).sum(axis=1), 1e-12),
            enter[hits],
            leave[hits],
        )
        points = ah + t[:, None] * dh
        best = int(np.argmin(np.linalg.norm(points, axis=1)))
        i = int(hits[best])
        return _Crossing(i, float(t[best]), points[best], 1.0 if d[i, 1] >= 0 else -1.0)

    def _close_on(self, crossing: _Crossing) -> None:
        """Activate the grasp constraints of the crossing edge's free vertices and move their
        anchors to where the closed jaws hold them while the fingers close."""
        w = self.world
        m, d = w.model, w.data
        edge = w.scenario.cable.edge_length
        c = crossing.point
        z = max(float(c[2]), 0.0)  # the fingers' pads hold it no lower than the grasp point
        targets = {
            crossing.edge: np.array([0.0, c[1] - crossing.along * crossing.t * edge, z]),
            crossing.edge + 1: np.array([0.0, c[1] + crossing.along * (1 - crossing.t) * edge, z]),
        }
        vertices = [i for i in targets if i >= 2]
        offsets = {}
        for i in vertices:
            offsets[i] = self._to_gripper(np.array(d.xpos[w.vertex_body(i)]))
            eq = self._eq[i]
            m.eq_data[eq, 0:3] = offsets[i]
            m.eq_data[eq, 3:6] = 0.0
            d.eq_active[eq] = 1
        self._held = vertices
        open_half = self._jaw
        closed = w.scenario.cable.radius + CLOSED_GAP
        n = max(1, int(self.limits.close_time / w.timestep))
        for k in range(1, n + 1):
            s = k / n
            for i in vertices:
                m.eq_data[self._eq[i], 0:3] = (1 - s) * offsets[i] + s * targets[i]
            self._set_jaw((1 - s) * open_half + s * closed)
            w.step(1)

    def place(
        self,
        x: float,
        y: float,
        lift: float | None = None,
        along: NDArray[np.floating] | None = None,
    ) -> None:
        """Carry the cable at lift height to above (x, y), then lower it onto the table.

        ``lift``: carrying height, m (default: the height the pick lifted to). With
        ``limits.place_shift`` a place over a post moves first (``place_shifted``: how far, m,
        for the last place): in any direction, or, with ``limits.place_shift_mode`` ``"axis"``,
        only along ``along`` (a (2,) direction; None: the place stays). The descent is
        a guarded move: it stops where the held cable or the gripper lands on something (the
        wrist's upward force grows by ``limits.place_touch_force``). After a protective or a
        collision stop the arm yields back along its path (:meth:`_yield`); a stop during the
        carry then lowers the cable where the gripper is.
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            raise PrimitiveError(f"{self.name}: non-finite place target ({x}, {y})")
        here = self.position
        lift = max(float(here[2]), self.grasp_height) if lift is None else float(lift)
        self.place_shifted = 0.0
        axis = self.limits.place_shift_mode == "axis"
        if self.limits.place_shift > 0 and (along is not None or not axis):
            clear = clear_descent(
                np.array([x, y]),
                lift,
                self.grasp_height,
                self._rot,
                self._jaw,
                self._scene,
                max_shift=self.limits.place_shift,
                tolerance=self.limits.contact_tolerance,
                along=along if axis else None,
            )
            if clear is not None:
                self.place_shifted = float(np.hypot(clear[0] - x, clear[1] - y))
                x, y = float(clear[0]), float(clear[1])
        path = []
        if abs(here[2] - lift) > 1e-3:
            path.append([here[0], here[1], lift])
        path += [[wx, wy, lift] for wx, wy in self._detour(here[:2], np.array([x, y]), lift)]
        path.append([x, y, lift])
        self.safety_stopped = False
        if not self.move(np.array(path)):
            reason = self.stop_reason
            if reason in ("force", "collision"):
                self._yield()
                here = self.position
                # put the cable down where the gripper is, still guarded
                self.move(
                    [[here[0], here[1], self.grasp_height]],
                    guard_touch=True,
                    touch_from=self.wrist_force(),
                )
                self.safety_stopped = True
                self.stop_reason = reason
            self._wait(self.limits.settle_time)
            return
        self.move([[x, y, self.grasp_height]], guard_touch=True, touch_from=self.wrist_force())
        if self.stop_reason in ("force", "collision"):
            self._yield()
        self._wait(self.limits.settle_time)

    def _yield(self) -> None:
        """React to a protective or collision stop: move back along the path just travelled,
        at ``limits.yield_speed``, until the holding arms' loads have fallen below
        ``limits.release_fraction`` of their stops (at most ``limits.backoff``), or, after a
        collision stop, by ``limits.collision_backoff``. The arm keeps holding the cable (the
        judge sees the load)."""
        lim = self.limits
        reason = self.stop_reason
        back = self._travelled[::-1]
        seg = np.linalg.norm(np.diff(back, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        limit = lim.backoff if reason == "force" else lim.collision_backoff
        limit = min(limit, float(cum[-1]))
        if limit < 1e-6:
            return
        n = max(1, int(math.ceil(limit / (lim.yield_speed * self.world.timestep))))
        arc = np.linspace(0.0, limit, n + 1)[1:]
        poses = np.stack([np.interp(arc, cum, back[:, d]) for d in range(3)], axis=1)
        for k, pose in enumerate(poses):
            self._set_pose(pose)
            self.world.step(1)
            if reason == "force" and (k + 1) % self._sample_every == 0:
                if not self._overloaded(lim.release_fraction):
                    break
        self.safety_stopped = True
        self.stop_reason = reason

    def _detour(
        self, start: NDArray[np.float64], goal: NDArray[np.float64], height: float
    ) -> list[NDArray[np.float64]]:
        """Way-points that take a carry at ``height`` round the posts it would hit (those whose
        top is less than ``limits.post_margin`` below the fingertips)."""
        sc = self.world.scenario
        tops = self._scene.heights
        low = tops + self.limits.post_margin > height - FINGERTIP_DEPTH
        if not np.any(low):
            return []
        posts = self.world.fixture_positions()[low]
        clearance_r = sc.post_radii()[low] + self.limits.finger_radius
        return detour_waypoints(start, goal, posts, clearance_r)

    def hold(self) -> None:
        """Keep the grasp; the gripper stays where it is while the world is stepped by others."""
        if not self.holding:
            raise PrimitiveError(f"{self.name}: hold() without a grasp")

    def _open_jaws(self) -> NDArray[np.float64]:
        """Let go of the cable and open the fingers; returns the point above the release."""
        w = self.world
        for i in self._held:
            w.data.eq_active[self._eq[i]] = 0
        self._held = []
        here = self.position
        closed = self._jaw
        n = max(1, int(round(0.05 / w.timestep)))
        for k in range(1, n + 1):
            self._set_jaw(closed + (k / n) * (JAW_OPEN_HALF - closed))
            w.step(1)
        return np.array([here[0], here[1], max(self.limits.lift_height, here[2])])

    def release(self) -> None:
        """Open the jaws, lift clear of the cable, and go back home."""
        self.move([self._open_jaws(), self.home])
        self._wait(self.limits.settle_time)

    def grasp_snapshot(self) -> dict:
        """The grasp bookkeeping that :meth:`CableWorld.save_state` does not hold.

        The physics state holds ``eq_active`` and the mocap pose; the grasp anchors and the
        finger positions are model data (``eq_data``, ``geom_pos``) and the held vertices, yaw
        and wrist sensor live here. Pair it with the world state to try several actions from
        one start (the annotator does).
        """
        held = list(self._held)
        eq = np.array([self.world.model.eq_data[self._eq[i], 0:3] for i in held]).reshape(-1, 3)
        return {
            "held": held,
            "eq": eq,
            "yaw": float(self._yaw),
            "jaw": self._jaw,
            "sensor": self.sensor.state(),
            "wrench": (self._wrench.copy(), self._sampled_at),
        }

    def restore_grasp(self, snap: dict) -> None:
        """Undo to a :meth:`grasp_snapshot` (after the world state was restored)."""
        for i, off in zip(snap["held"], np.asarray(snap["eq"]).reshape(-1, 3), strict=True):
            self.world.model.eq_data[self._eq[i], 0:3] = off
            self.world.model.eq_data[self._eq[i], 3:6] = 0.0  # as _close_on sets it
        self._held = [int(i) for i in snap["held"]]
        self._yaw = float(snap["yaw"])
        self._set_jaw(float(snap.get("jaw", JAW_OPEN_HALF)))
        if "sensor" in snap:
            self.sensor.restore(snap["sensor"])
            wrench, at = snap["wrench"]
            self._wrench, self._sampled_at = np.array(wrench, dtype=float), float(at)
        self.safety_stopped = False
        self.stop_reason = ""

    def release_in_place(self) -> None:
        """Open the jaws and lift straight up, without going home (fast, for trial runs)."""
        self.move([self._open_jaws()])

    def go_home(self) -> None:
        """Move (without releasing) to the home pose."""
        self.move([self.home])


def detour_waypoints(
    start: NDArray[np.floating],
    goal: NDArray[np.floating],
    posts: NDArray[np.floating],
    clearance: NDArray[np.floating] | float,
    margin: float = 0.005,
) -> list[NDArray[np.float64]]:
    """Way-points (x, y) that keep the straight move ``start -> goal`` ``clearance`` away from
    each post it passes closer than that: one point beside each such post, on the side the
    segment already passes, in order along the move. Posts around ``start`` or ``goal``
    themselves are left alone (a detour cannot help there)."""
    a = np.asarray(start, dtype=float).reshape(2)
    b = np.asarray(goal, dtype=float).reshape(2)
    pts = np.asarray(posts, dtype=float).reshape(-1, 2)
    rad = np.broadcast_to(np.asarray(clearance, dtype=float), (pts.shape[0],))
    seg = b - a
    length2 = float(seg @ seg)
    if length2 < 1e-12 or pts.size == 0:
        return []
    left = np.array([-seg[1], seg[0]]) / math.sqrt(length2)
    out = []
    for c, r in zip(pts, rad, strict=True):
        if np.linalg.norm(a - c) < r or np.linalg.norm(b - c) < r:
            continue
        t = float(np.clip((c - a) @ seg / length2, 0.0, 1.0))
        near = a + t * seg
        off = near - c
        dist = float(np.linalg.norm(off))
        if dist >= r or t <= 0.0 or t >= 1.0:
            continue
        side = off / dist if dist > 1e-9 else left
        out.append((t, c + (r + margin) * side))
    return [w for _, w in sorted(out, key=lambda tw: tw[0])]


def _yaw_matrix(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_robots(
    world: CableWorld, limits: MotionLimits | None = None, seed: int | None = None
) -> tuple[SimRobot, SimRobot]:
    """Both simulated arms of a world (``seed``: the trial's, for the wrist sensors' noise)."""
    return SimRobot(world, 0, limits, seed), SimRobot(world, 1, limits, seed)
