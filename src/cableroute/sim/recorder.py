"""Episode video recording: a step callback that renders the scene camera at a fixed rate."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cableroute.sim.camera import SimCamera
from cableroute.sim.world import CableWorld

Overlay = Callable[[NDArray[np.uint8]], NDArray[np.uint8]]


class VideoRecorder:
    """Records frames of ``world`` every ``1/fps`` simulated seconds.

    Args:
        world: the simulated world.
        fps: frames per simulated second.
        width, height: frame size (the scene camera's pose and field of view).
        overlay: optional function drawing on each frame (e.g. the current plan step).
    """

    def __init__(
        self,
        world: CableWorld,
        *,
        fps: float = 10.0,
        width: int = 480,
        height: int = 360,
        overlay: Overlay | None = None,
    ):
        self.world = world
        self.camera = SimCamera(world, width=width, height=height, depth_noise=False)
        self.frames: list[NDArray[np.uint8]] = []
        self.overlay = overlay
        every = max(1, int(round(1.0 / (fps * world.timestep))))
        self.fps = 1.0 / (every * world.timestep)
        world.add_step_callback(self._grab, every=every)

    def _grab(self, world: CableWorld) -> None:
        frame = self.camera.render_rgb()
        self.frames.append(self.overlay(frame) if self.overlay else frame)

    def grab(self) -> None:
        """Add one frame now."""
        self._grab(self.world)

    def save(self, path: str | Path, *, speedup: float = 2.0) -> Path:
        """Write the frames as MP4 (``.mp4``) or GIF (``.gif``), played ``speedup`` times faster."""
        import imageio.v2 as imageio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not self.frames:
            self.grab()
        fps = self.fps * speedup
        if path.suffix.lower() == ".gif":
            frames = self.frames[:: max(1, int(round(fps / 10)))]
            imageio.mimsave(path, frames, duration=1000.0 / min(fps, 10.0), loop=0)
        else:
            with imageio.get_writer(
                path, fps=fps, codec="libx264", quality=7, macro_block_size=8
            ) as w:
                for f in self.frames:
                    w.append_data(f)
        return path

    def close(self) -> None:
        """Stop recording and free the renderer."""
        self.world.clear_step_callbacks()
        self.camera.close()
