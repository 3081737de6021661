"""Run the cable state estimator over a camera's frames; write per-frame JSON and a video.

The source is any :class:`~cableroute.core.interfaces.Camera` (a recorded ``FolderCamera``, a live
``RealSenseCamera``, the simulator's camera); the scenario gives the fixtures, the cable's
length and its clamped end. Output JSON (``format_version = 1``)::

    {"format_version": 1, "source": "...", "scenario": "default", "segmenter": "unet",
     "fixtures": [{"name": "A", "xy": [x, y]}, ...], "goal": [+1, -1, ...],
     "frames": [{"index": 0, "timestamp": 0.0, "nodes": [[x, y, z] * 50], "confidence": 0.93,
                 "signs": [+1, ...] | null, "lost": false, "reinitialised": true,
                 "mask_pixels": 5210, "n_points": 480, "message": "..."}, ...]}

Nodes are in the table frame, metres, from the fixed end.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import EndOfRecording, RigError
from cableroute.core.interfaces import Camera, RGBDFrame
from cableroute.perception.estimator import CableStateEstimator, Estimate, MaskPredictor
from cableroute.scenario import Scenario

FORMAT_VERSION = 1


def estimator_for(
    scenario: Scenario, segmenter: MaskPredictor | None = None
) -> CableStateEstimator:
    """The estimator of a scenario: its fixed end, cable length and radius, fixture points and
    post cylinders."""
    return CableStateEstimator(
        scenario.fixed_end[:2],
        scenario.cable.length,
        cable_radius=scenario.cable.radius,
        fixtures=scenario.fixture_positions(),
        posts=scenario.post_cylinders(),
        segmenter=segmenter,
    )


def estimate_stream(
    camera: Camera, estimator: CableStateEstimator, n_frames: int | None = None
) -> Iterator[tuple[RGBDFrame, Estimate]]:
    """Yield ``(frame, estimate)`` for each frame of ``camera`` until it ends (a recording) or
    ``n_frames`` frames were read (None: no limit)."""
    k = 0
    while n_frames is None or k < n_frames:
        try:
            frame = camera.capture()
        except EndOfRecording:
            return
        yield frame, estimator.update(frame)
        k += 1


def estimate_to_dict(index: int, frame: RGBDFrame, est: Estimate) -> dict[str, Any]:
    """The JSON record of one frame's estimate (nodes rounded to 10 um)."""
    return {
        "index": index,
        "timestamp": float(frame.timestamp),
        "nodes": np.round(est.nodes, 5).tolist() if np.all(np.isfinite(est.nodes)) else None,
        "confidence": round(float(est.confidence), 4),
        "signs": None if est.signs is None else [int(s) for s in est.signs],
        "lost": bool(est.lost),
        "reinitialised": bool(est.reinitialised),
        "mask_pixels": int(est.mask_pixels),
        "n_points": int(est.n_points),
        "message": est.message,
    }


def annotate(frame: RGBDFrame, est: Estimate, scenario: Scenario, index: int) -> NDArray[np.uint8]:
    """The frame's colour image with the estimated nodes, the fixtures and their signs drawn."""
    from cableroute.perception.viz import draw_state

    points = scenario.fixture_points()
    flags = ", ".join(f for f, on in (("lost", est.lost), ("re-init", est.reinitialised)) if on)
    return draw_state(
        frame.rgb,
        frame.intrinsics,
        frame.pose,
        nodes=None if not np.all(np.isfinite(est.nodes)) else est.nodes,
        fixtures=scenario.fixture_positions(),
        signs=est.signs,
        goal=scenario.goal_signs(),
        names=[p.name for p in points],
        lines=[
            f"frame {index}  confidence {est.confidence:.2f}" + (f"  ({flags})" if flags else "")
        ],
    )


@dataclass
class PerceptionLog:
    """Collects per-frame records and writes the JSON document."""

    source: str
    scenario: Scenario
    segmenter: str
    frames: list[dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (see the module docstring)."""
        points = self.scenario.fixture_points()
        return {
            "format_version": FORMAT_VERSION,
            "source": self.source,
            "scenario": self.scenario.name,
            "segmenter": self.segmenter,
            "fixtures": [{"name": p.name, "xy": [float(v) for v in p.position]} for p in points],
            "goal": [int(g) for g in self.scenario.goal_signs()],
            "frames": self.frames,
        }

    def save(self, path: str | Path) -> Path:
        """Write the JSON document."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return p


class VideoSink:
    """Streams frames into an MP4 (libx264) or GIF, so long runs are not held in memory."""

    def __init__(self, path: str | Path, fps: float):
        import imageio.v2 as imageio

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise RigError(f"{self.path}: the video must be .mp4 or .gif")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".gif":
            self._w = imageio.get_writer(self.path, mode="I", duration=1000.0 / fps, loop=0)
        else:
            self._w = imageio.get_writer(
                self.path, fps=fps, codec="libx264", quality=7, macro_block_size=8
            )

    def add(self, img: NDArray[np.uint8]) -> None:
        """Append one (H, W, 3) uint8 frame."""
        self._w.append_data(img)

    def close(self) -> None:
        """Finish the file."""
        self._w.close()
