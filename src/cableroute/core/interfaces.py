"""Every seam of the system in one place: the protocols a real rig or the simulator implements.

- :class:`Robot` (one arm with a parallel-jaw gripper) and :class:`Camera` (RGB-D): the
  hardware; the simulator (:mod:`cableroute.sim`) implements both, a real rig does the same.
- :class:`StateSource` -> :class:`Observation`: anything that reports the cable's nodes
  (simulator ground truth, or the RGB-D estimator of :mod:`cableroute.perception`).
- :class:`MaskPredictor`: RGB -> cable mask (U-Net, colour filter, or the user's own).
- :class:`Policy`: :class:`PrimitiveInput` -> :class:`PrimitiveAction` (rule-based or learned).

All coordinates are in the table frame (origin at the table-top centre, x right, y away, z up),
metres and radians.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import PrimitiveError
from cableroute.core.planning import Step
from cableroute.core.types import PRIMITIVE_KINDS, FixturePoint, PrimitiveKind


@dataclass(frozen=True)
class GraspResult:
    """Outcome of a pick.

    Attributes:
        success: whether the cable is now held.
        message: why it failed (empty on success).
        grasp_xy: where the cable was grasped, table frame, m (None on failure).
        vertex: index of the grasped simulated vertex or cable point (implementation detail,
            -1 when unknown or on failure).
    """

    success: bool
    message: str = ""
    grasp_xy: tuple[float, float] | None = None
    vertex: int = -1


@runtime_checkable
class Robot(Protocol):
    """One arm with a parallel-jaw gripper that approaches vertically (paper assumption 2).

    Motions are blocking: they return when the motion is finished (or stopped).

    A robot senses what a real arm does: its joint positions (hence :attr:`position`, by forward
    kinematics), its jaws, and a wrist force/torque sensor (:meth:`wrist_force`). Its protective
    stop reads only these: a holding motion stops, yields and puts the cable down when the
    tension at the wrist exceeds the robot's limit
    (:class:`cableroute.execution.config.RobotLimits`), and a motion stops at an unexpected
    contact with a fixture or the table (a real arm's collision detection). The cable's strain
    and the forces on the fixtures are what the judge measures in simulation; no robot reads
    them.
    """

    name: str
    safety_stopped: bool
    """Whether the last holding motion ended early in a protective (wrist force) or collision
    stop; a real controller reports its protective stops."""
    stop_reason: str
    """Why the last motion stopped early: ``"force"`` (the wrist forces), ``"collision"``,
    ``"touch"`` (a guarded descent touched down) or ``""``."""

    def pick(
        self,
        x: float,
        y: float,
        yaw: float,
        lift: float | None = None,
        height: float | None = None,
    ) -> GraspResult:
        """Descend at (x, y), close the jaws across a cable running along ``yaw`` (rad), lift to
        ``lift`` m (None: the robot's default), and report whether the cable is held.

        ``height``: the cable's centre-line height above the table at (x, y), m, as the camera
        sees it (a cable that rests on a post top or leans on a post); None: it lies on the
        table. The jaws close at that height instead of at table level."""
        ...

    def move(self, path: NDArray[np.floating]) -> None:
        """Follow way-points (P, 3) in the table frame with smooth, speed-bounded motion."""
        ...

    def place(self, x: float, y: float, lift: float | None = None) -> None:
        """Carry the held cable at height ``lift`` (None: as lifted) to above (x, y), lower it."""
        ...

    def hold(self) -> None:
        """Keep the gripper closed where it is (it holds the cable while the other robot acts)."""
        ...

    def release(self) -> None:
        """Open the jaws, lift, and go back to the home pose."""
        ...

    @property
    def holding(self) -> bool:
        """Whether the jaws hold the cable."""
        ...

    @property
    def position(self) -> NDArray[np.float64]:
        """(3,) the grasp point (between the jaws), table frame, m: forward kinematics of the
        arm's joint positions on a real rig. The estimator anchors the held cable node here."""
        ...

    def wrist_force(self) -> NDArray[np.float64]:
        """(3,) the force the held cable (and anything else the fingers touch) exerts on the
        gripper, table frame, N, with the tool's own weight compensated.

        A real rig reads its wrist force/torque sensor, subtracts the gripper's weight (the
        sensor's tool-load compensation) and rotates the reading into the table frame with the
        arm's kinematics. Its magnitude is the tension the stop and the force limit act on; a
        cable pulled away from the clamp reads a force pointing back along it.
        """
        ...


@dataclass(frozen=True)
class RGBDFrame:
    """One RGB-D observation.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth: (H, W) float32, metres along the optical axis; NaN where the sensor has no reading.
        intrinsics: pinhole intrinsics.
        pose: camera pose in the table frame (OpenCV optical convention).
        timestamp: seconds (simulation time for the simulator).
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    intrinsics: CameraIntrinsics
    pose: CameraPose
    timestamp: float = 0.0


@runtime_checkable
class Camera(Protocol):
    """An RGB-D camera that looks at the table."""

    def capture(self) -> RGBDFrame:
        """Return the current RGB-D frame."""
        ...


@dataclass(frozen=True)
class Observation:
    """A cable-state reading.

    Attributes:
        nodes: (N, 3) nodes ordered from the fixed end, table frame, m.
        confidence: in [0, 1]; ground truth is 1.
        info: diagnostics of the source (JSON-serialisable).
    """

    nodes: NDArray[np.float64]
    confidence: float = 1.0
    info: dict[str, Any] = field(default_factory=dict)


class StateSource(Protocol):
    """Anything that reports the cable's nodes: simulator ground truth or the estimator."""

    name: str

    def observe(self) -> Observation:
        """Read the current cable state."""
        ...


@dataclass(frozen=True, eq=False)
class PrimitiveInput:
    """What a policy sees for one primitive.

    Attributes:
        nodes: (N, 3) estimated cable nodes ordered from the fixed end, table frame, m
            ((N, 2) is accepted and padded with z = 0). Read-only.
        fixtures: (K, 2) fixture-point positions in spatial-state order, table frame, m.
        fixture_points: the K :class:`~cableroute.core.types.FixturePoint` (names, kinds, goals).
        step: the planned step this primitive serves (target fixture and sign).
        holder_xy: (x, y) where the other robot holds the cable, m, or None.
        cable_radius: cable radius, m.
        node_spacing: mean distance between consecutive nodes, m; ``0`` means compute it.
        clamp_length: length of cable the fixed-end clamp holds, m (no gripper can grasp it;
            the simulator clamps the first edge; ``0``: unknown, only node 0 is held).
    """

    nodes: NDArray[np.float64]
    fixtures: NDArray[np.float64]
    fixture_points: tuple[FixturePoint, ...]
    step: Step
    holder_xy: tuple[float, float] | None = None
    cable_radius: float = 0.0
    node_spacing: float = 0.0
    clamp_length: float = 0.0

    def __post_init__(self) -> None:
        nodes = np.array(self.nodes, dtype=np.float64)
        if nodes.ndim == 2 and nodes.shape[1] == 2:
            nodes = np.concatenate([nodes, np.zeros((nodes.shape[0], 1))], axis=1)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or nodes.shape[0] < 3:
            raise PrimitiveError(f"nodes must have shape (N>=3, 3), got {np.shape(self.nodes)}")
        if not np.all(np.isfinite(nodes)):
            raise PrimitiveError("nodes contain NaN or inf")
        fixtures = np.array(self.fixtures, dtype=np.float64).reshape(-1, 2)
        points = tuple(self.fixture_points)
        if fixtures.shape[0] != len(points):
            raise PrimitiveError(
                f"{fixtures.shape[0]} fixture positions but {len(points)} fixture points"
            )
        if not 0 <= self.step.fixture_index < len(points):
            raise PrimitiveError(
                f"step targets fixture index {self.step.fixture_index}, have {len(points)}"
            )
        spacing = float(self.node_spacing)
        if spacing <= 0.0:
            spacing = float(np.mean(np.linalg.norm(np.diff(nodes[:, :2], axis=0), axis=1)))
        nodes.setflags(write=False)
        fixtures.setflags(write=False)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "fixtures", fixtures)
        object.__setattr__(self, "fixture_points", points)
        object.__setattr__(self, "node_spacing", spacing)
        if self.holder_xy is not None:
            object.__setattr__(
                self, "holder_xy", (float(self.holder_xy[0]), float(self.holder_xy[1]))
            )

    @property
    def target_xy(self) -> NDArray[np.float64]:
        """(2,) position of the step's fixture point, m."""
        return self.fixtures[self.step.fixture_index]

    @property
    def target_point(self) -> FixturePoint:
        """The step's fixture point."""
        return self.fixture_points[self.step.fixture_index]


@dataclass(frozen=True)
class PrimitiveAction:
    """One pick-move-place command for one robot.

    Attributes:
        kind: ``"stretch"``, ``"cross"`` or ``"insert"``.
        robot: 0 or 1 (see :func:`robot_for`).
        pick_xy: (x, y) pick point, table frame, m.
        pick_yaw: gripper yaw at the pick, rad (see :func:`pick_yaw_at`).
        place_xy: (x, y) place point, table frame, m.
        pick_node: index of the node nearest the pick point.
        hold_after: keep holding at the place point while the other robot acts (stretch).
        far_off: the policy's own prediction looks unreliable (failure mode C of the paper).
        info: free JSON-serialisable diagnostics.
    """

    kind: PrimitiveKind
    robot: int
    pick_xy: tuple[float, float]
    pick_yaw: float
    place_xy: tuple[float, float]
    pick_node: int
    hold_after: bool
    far_off: bool = False
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in PRIMITIVE_KINDS:
            raise PrimitiveError(f"unknown primitive kind {self.kind!r}")
        if self.robot not in (0, 1):
            raise PrimitiveError(f"robot must be 0 or 1, got {self.robot!r}")
        pick = tuple(float(v) for v in np.asarray(self.pick_xy, dtype=float).reshape(2))
        place = tuple(float(v) for v in np.asarray(self.place_xy, dtype=float).reshape(2))
        if not (
            np.all(np.isfinite(pick)) and np.all(np.isfinite(place)) and np.isfinite(self.pick_yaw)
        ):
            raise PrimitiveError(f"{self.kind} action has non-finite coordinates: {pick}, {place}")
        try:
            json.dumps(self.info)
        except (TypeError, ValueError) as exc:
            raise PrimitiveError(f"action info must be JSON-serialisable: {exc}") from None
        object.__setattr__(self, "pick_xy", pick)
        object.__setattr__(self, "place_xy", place)
        object.__setattr__(self, "pick_yaw", float(self.pick_yaw))
        object.__setattr__(self, "pick_node", int(self.pick_node))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PrimitiveAction:
        """Inverse of :meth:`to_dict`."""
        return cls(
            kind=d["kind"],
            robot=int(d["robot"]),
            pick_xy=tuple(d["pick_xy"]),
            pick_yaw=float(d["pick_yaw"]),
            place_xy=tuple(d["place_xy"]),
            pick_node=int(d["pick_node"]),
            hold_after=bool(d["hold_after"]),
            far_off=bool(d.get("far_off", False)),
            info=dict(d.get("info", {})),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (for logs and ``eval_info.json``)."""
        return {
            "kind": self.kind,
            "robot": self.robot,
            "pick_xy": list(self.pick_xy),
            "pick_yaw": self.pick_yaw,
            "place_xy": list(self.place_xy),
            "pick_node": self.pick_node,
            "hold_after": self.hold_after,
            "far_off": self.far_off,
            "info": self.info,
        }


@runtime_checkable
class Policy(Protocol):
    """A primitive policy: chooses pick and place points for one primitive."""

    name: str

    def act(self, inp: PrimitiveInput, kind: PrimitiveKind) -> PrimitiveAction:
        """Pick and place for primitive ``kind`` serving ``inp.step``."""
        ...


class MaskPredictor(Protocol):
    """Anything that segments the cable: the U-Net ``Segmenter`` or ``ColorFilterSegmenter``."""

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]: ...
