"""The physics wrapper: builds a trial's scene, steps it, and gives named, table-frame accessors.

``CableWorld`` owns the ``MjModel``/``MjData`` pair. Robots (:mod:`cableroute.sim.robots`) and the
camera (:mod:`cableroute.sim.camera`) act through it; every physics step goes through
:meth:`CableWorld.step`, which runs the safety monitors and detects unstable simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import SimulationError
from cableroute.core.geometry import resample_polyline, rotation_z
from cableroute.core.types import FixturePoint
from cableroute.scenario.model import Scenario
from cableroute.sim.mjcf import CABLE, GRIPPER_NAMES, build_scene_xml
from cableroute.sim.monitors import MonitorReading, SafetyMonitor

StepCallback = Callable[["CableWorld"], None]

MAX_VERTEX_SPEED = 8.0
"""m/s; a cable vertex faster than this means the simulation exploded."""

MAX_SOLVER_WARNINGS_PER_STEP = 10
"""MuJoCo warning messages in one physics step above which the simulation counts as broken
(a healthy episode gives none; a cable too stiff for the time step gives one per solver
iteration, every step: docs/decisions.md, "Bad input")."""


class WarningCounter:
    """Counts MuJoCo's warning messages (``mju_user_warning``) instead of printing them.

    Installed once per process by :func:`count_mujoco_warnings`; :meth:`CableWorld.step` reads
    :attr:`count` to tell a solver that floods warnings from a healthy one.
    """

    def __init__(self) -> None:
        self.count = 0
        self.last = ""

    def __call__(self, message: str) -> None:
        self.count += 1
        self.last = str(message).strip()


MUJOCO_WARNINGS = WarningCounter()


def count_mujoco_warnings() -> bool:
    """Route MuJoCo's warning messages to :data:`MUJOCO_WARNINGS` (counted, not printed).

    Leaves a handler the user installed in place. Returns whether the counter is installed.
    """
    setter = getattr(mujoco, "set_mju_user_warning", None)
    getter = getattr(mujoco, "get_mju_user_warning", None)
    if setter is None or getter is None:
        return False
    current = getter()
    if current is None:
        setter(MUJOCO_WARNINGS)
        return True
    return current is MUJOCO_WARNINGS


@dataclass(frozen=True)
class GroundTruth:
    """Simulator ground truth in the table frame.

    Attributes:
        vertices: (V, 3) simulated cable vertices, ordered from the fixed end, m.
        nodes: (N, 3) the same cable resampled to N equally spaced nodes, m.
        fixtures: (K, 2) post positions in spatial-state order, m.
        grippers: per gripper, (position (3,), holding: bool).
        time: simulation time, s.
    """

    vertices: NDArray[np.float64]
    nodes: NDArray[np.float64]
    fixtures: NDArray[np.float64]
    grippers: tuple[tuple[tuple[float, float, float], bool], ...]
    time: float


class CableWorld:
    """One simulated trial of a scenario.

    Args:
        scenario: the (already perturbed) scenario of this trial.
        timestep: physics time step, s.
        settle_time: simulated seconds to let the initial cable settle.
        distractors: visual clutter objects (:class:`cableroute.sim.mjcf.Distractor`).
        board: a ChArUco board on the table (:class:`cableroute.sim.board.TableBoard`), for
            calibration; None (the default) for routing scenes.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        timestep: float = 0.002,
        settle_time: float = 0.6,
        distractors=(),
        board=None,
    ):
        self.scenario = scenario
        self.xml = build_scene_xml(
            scenario, timestep=timestep, distractors=distractors, board=board
        )
        assets = {}
        if board is not None:
            from cableroute.sim.board import board_assets

            assets = board_assets(board)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml, assets)
        except ValueError as exc:  # MuJoCo reports XML/compile problems as ValueError
            why = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            raise SimulationError(
                f"scenario {scenario.name!r} does not compile in MuJoCo: {why}"
            ) from exc
        self.data = mujoco.MjData(self.model)
        self.fixture_points: list[FixturePoint] = scenario.fixture_points()
        m = self.model
        self._flex_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, CABLE)
        self._n_vert = int(m.flex_vertnum[self._flex_id])
        self._vertex_view = self._view_vertices()
        self._vertex_body = [
            m.body(f"{CABLE}_{i}").id if i >= 2 else -1 for i in range(self._n_vert)
        ]
        dofs = [int(m.body_dofadr[b]) for b in self._vertex_body[2:]]
        self._vertex_dofs = np.array(dofs)[:, None] + np.arange(3)[None, :]
        self._post_geoms = np.array(
            [m.geom(f"post:{p.name}").id for p in self.fixture_points], dtype=int
        )
        self._table_geom = m.geom("table").id
        self._mocap = {g: int(m.body_mocapid[m.body(g).id]) for g in GRIPPER_NAMES}
        self._callbacks: list[tuple[int, StepCallback]] = []
        self.robots: list = []  # SimRobots acting in this world (they register themselves)
        self._step_count = 0
        self.solver_warnings = 0  # MuJoCo warning messages during this world's steps
        count_mujoco_warnings()
        self.monitor = SafetyMonitor(self)
        self._set_initial_layout()
        mujoco.mj_forward(m, self.data)
        self.monitor.reset()
        self.run(settle_time)
        self.monitor.reset()

    # ----------------------------------------------------------------- set-up
    def _set_initial_layout(self) -> None:
        """Place the cable vertices along the scenario's initial polyline (arc-length exact)."""
        sc = self.scenario
        cab = sc.cable
        x0, y0, heading = sc.fixed_end
        start = np.array([x0, y0])
        direction = np.array([math.cos(heading), math.sin(heading)])
        if sc.layout.kind == "polyline" and sc.layout.points:
            pts = [
                start,
                start + cab.edge_length * direction,
            ]  # first edge is clamped along heading
            pts += [np.asarray(p, float) for p in sc.layout.points]
            pts = np.array(pts)
            # continue straight along the last segment so the polyline is long enough
            last_dir = pts[-1] - pts[-2]
            last_dir /= max(np.linalg.norm(last_dir), 1e-9)
            pts = np.vstack([pts, pts[-1] + cab.length * last_dir])
            target = _walk_polyline(pts, cab.edge_length, cab.vertices)
        else:
            s = np.arange(cab.vertices) * cab.edge_length
            target = start + s[:, None] * direction
        z = cab.radius + 0.0005
        base = self.model.body(f"{CABLE}_base")
        base_pos = np.asarray(base.pos, float)
        rot_t = rotation_z(heading).T
        qpos = self.data.qpos
        for i in range(2, cab.vertices):
            bid = self._vertex_body[i]
            body0 = base_pos + rotation_z(heading) @ np.asarray(self.model.body_pos[bid], float)
            want = np.array([target[i, 0], target[i, 1], z])
            delta_local = rot_t @ (want - body0)
            jadr = int(self.model.body_jntadr[bid])
            for k in range(3):
                qpos[int(self.model.jnt_qposadr[jadr + k])] = delta_local[k]
        self._check_tabletop(target)

    def _check_tabletop(self, target: NDArray[np.float64]) -> None:
        tx, ty = self.scenario.table_size
        off = (np.abs(target[:, 0]) > tx / 2) | (np.abs(target[:, 1]) > ty / 2)
        if off.any():
            raise SimulationError(
                f"scenario {self.scenario.name!r}: the initial cable leaves the table at vertex {int(np.argmax(off))}"
            )

    # ------------------------------------------------------------- stepping
    def add_step_callback(self, fn: StepCallback, every: int = 1) -> None:
        """Call ``fn(world)`` every ``every`` physics steps (video recording, logging)."""
        self._callbacks.append((max(1, int(every)), fn))

    def clear_step_callbacks(self) -> None:
        """Remove every step callback."""
        self._callbacks.clear()

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps, reading the monitors after each one.

        Raises:
            SimulationError: NaN/Inf state, an exploding cable, a step that did not advance
                the time (MuJoCo reset the state after a bad acceleration) or one that flooded
                solver warnings (:data:`MAX_SOLVER_WARNINGS_PER_STEP`).
        """
        m, d = self.model, self.data
        counter = MUJOCO_WARNINGS
        for _ in range(n):
            t_before, warned = d.time, counter.count
            mujoco.mj_step(m, d)
            self._step_count += 1
            if d.time <= t_before:
                self._stalled(t_before)
            if counter.count != warned:
                self._warned(counter.count - warned)
            self.monitor.update()
            for every, fn in self._callbacks:
                if self._step_count % every == 0:
                    fn(self)
        self._check_stable()

    def run(self, seconds: float) -> None:
        """Advance the physics by ``seconds`` of simulated time."""
        self.step(max(1, int(round(seconds / self.model.opt.timestep))))

    def _stalled(self, t_before: float) -> None:
        bad = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        why = f" (bad acceleration at DOF {int(bad.lastinfo)})" if bad.number else ""
        raise SimulationError(
            f"simulation stalled at t={t_before:.3f}s: MuJoCo reset the state{why}; the "
            "cable's parameters are beyond what the solver handles at this time step"
        )

    def _warned(self, new: int) -> None:
        self.solver_warnings += new
        if new > MAX_SOLVER_WARNINGS_PER_STEP:
            raise SimulationError(
                f"simulation unstable at t={self.data.time:.3f}s: {new} solver warnings in one "
                f"step ({MUJOCO_WARNINGS.last or 'MuJoCo warning'})"
            )

    def _check_stable(self) -> None:
        d = self.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise SimulationError(f"simulation unstable at t={d.time:.3f}s: NaN/Inf in the state")
        if np.abs(self.vertex_view()).max() > 5.0:
            raise SimulationError(f"simulation unstable at t={d.time:.3f}s: cable exploded")
        vel = d.qvel[self._vertex_dofs]
        speed = math.sqrt(float((vel * vel).sum(axis=1).max()))  # the fastest vertex's speed
        if speed > MAX_VERTEX_SPEED:
            raise SimulationError(
                f"simulation unstable at t={d.time:.3f}s: cable vertex speed {speed:.1f} m/s"
            )

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics time step, s."""
        return float(self.model.opt.timestep)

    # ------------------------------------------------------------ accessors
    def cable_vertices(self) -> NDArray[np.float64]:
        """(V, 3) simulated cable vertex positions from the fixed end, table frame, m."""
        return np.array(self._vertex_view, dtype=np.float64)

    def _view_vertices(self) -> NDArray[np.float64]:
        # MjData's buffers stay where they are for the data's lifetime (restore_state copies into
        # them), so one view serves every step
        adr = int(self.model.flex_vertadr[self._flex_id])
        view = self.data.flexvert_xpos[adr : adr + self._n_vert]
        view.flags.writeable = False
        return view

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["_vertex_view"]  # a view of this MjData; a copy would not follow the physics
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._vertex_view = self._view_vertices()

    def vertex_view(self) -> NDArray[np.float64]:
        """(V, 3) the cable vertex positions as a read-only view of MuJoCo's array: it follows
        the physics, changing with every step (:meth:`cable_vertices` returns a copy to keep)."""
        return self._vertex_view

    def cable_vertex_speeds(self) -> NDArray[np.float64]:
        """(V,) speed of each unpinned vertex, m/s (0 for the clamped ones)."""
        out = np.zeros(self._n_vert)
        vel = self.data.qvel[self._vertex_dofs]  # (V-2, 3)
        out[2:] = np.sqrt((vel * vel).sum(axis=1))
        return out

    def cable_nodes(self, n: int = 50) -> NDArray[np.float64]:
        """(n, 3) cable resampled to ``n`` equally spaced nodes from the fixed end, table frame, m."""
        return resample_polyline(self.cable_vertices(), n)

    def fixture_positions(self) -> NDArray[np.float64]:
        """(K, 2) post positions in spatial-state order, table frame, m."""
        return np.array([p.position for p in self.fixture_points], dtype=float).reshape(-1, 2)

    def vertex_body(self, i: int) -> int:
        """MuJoCo body id of cable vertex ``i`` (-1 for the two clamped vertices)."""
        return self._vertex_body[i]

    def mocap_index(self, gripper: str) -> int:
        """Index into ``data.mocap_pos`` of a gripper."""
        return self._mocap[gripper]

    @property
    def post_geoms(self) -> NDArray[np.int_]:
        """Geom ids of the posts, in spatial-state order."""
        return self._post_geoms

    @property
    def flex_id(self) -> int:
        """Id of the cable's flex."""
        return self._flex_id

    def ground_truth(self, n_nodes: int = 50, robots=()) -> GroundTruth:
        """Snapshot of the ground truth (see :class:`GroundTruth`)."""
        grippers = tuple((tuple(float(v) for v in r.position), bool(r.holding)) for r in robots)
        return GroundTruth(
            vertices=self.cable_vertices(),
            nodes=self.cable_nodes(n_nodes),
            fixtures=self.fixture_positions(),
            grippers=grippers,
            time=self.time,
        )

    def reading(self) -> MonitorReading:
        """Current safety-monitor reading (maxima since the last reset)."""
        return self.monitor.reading()

    # -------------------------------------------------------------- state
    def save_state(self) -> NDArray[np.float64]:
        """Full physics state (for the annotator: try several actions from one state)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        size = mujoco.mj_stateSize(self.model, spec)
        state = np.empty(size)
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def restore_state(self, state: NDArray[np.float64]) -> None:
        """Restore a state from :meth:`save_state` and reset the monitors."""
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        self.monitor.reset()


def _walk_polyline(points: NDArray[np.float64], spacing: float, count: int) -> NDArray[np.float64]:
    """``count`` points along ``points`` whose consecutive *straight-line* distances equal ``spacing``.

    Chord-exact sampling keeps every edge at its rest length even where the polyline bends.
    """
    dense = resample_polyline(points, max(2000, 40 * count))
    out = [dense[0]]
    k = 0
    for _ in range(count - 1):
        while k < len(dense) - 1 and np.linalg.norm(dense[k] - out[-1]) < spacing:
            k += 1
        a = out[-1]
        p, q = dense[max(k - 1, 0)], dense[k]
        # solve |p + t (q - p) - a| = spacing for t in [0, 1]
        dvec, f = q - p, p - a
        qa, qb, qc = dvec @ dvec, 2 * f @ dvec, f @ f - spacing**2
        disc = max(qb * qb - 4 * qa * qc, 0.0)
        t = (-qb + math.sqrt(disc)) / (2 * qa) if qa > 0 else 0.0
        out.append(p + np.clip(t, 0.0, 1.0) * dvec)
    return np.array(out)


__all__ = [
    "MAX_SOLVER_WARNINGS_PER_STEP",
    "MAX_VERTEX_SPEED",
    "MUJOCO_WARNINGS",
    "CableWorld",
    "GroundTruth",
    "WarningCounter",
    "count_mujoco_warnings",
]
