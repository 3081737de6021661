"""Project exceptions: errors a user can cause carry a one-line message the CLI prints."""

from __future__ import annotations


class CableRouteError(Exception):
    """Base class of every error the project raises on purpose."""


class GeometryError(CableRouteError, ValueError):
    """A geometry or spatial-state helper was given unusable numbers (a ``ValueError`` too, so
    code written against the helpers' older behaviour still catches it)."""


class ScenarioError(CableRouteError):
    """A scenario file or scenario object is malformed; the message names the file and key."""


class PlanningError(CableRouteError):
    """A goal is impossible or inconsistent with the fixtures."""


class SimulationError(CableRouteError):
    """The physics went unstable (NaN, exploding cable) or was driven outside its limits."""


class PerceptionError(CableRouteError):
    """Perception input is unusable (wrong shape/dtype, no cable visible)."""


class PrimitiveError(CableRouteError):
    """A manipulation primitive could not produce or execute an action."""


class RigError(CableRouteError):
    """Real-rig input is unusable: a camera, a recorded stream or a calibration."""


class DeviceError(RigError):
    """A hardware device is missing, its driver is not installed, or it stopped streaming."""


class RecordingError(RigError):
    """A recorded RGB-D stream on disk is malformed (the message names the file)."""


class EndOfRecording(RecordingError):
    """A replayed recording has no more frames."""


class CalibrationError(RigError):
    """The camera could not be calibrated (board not found, too few corners, no table plane)."""
