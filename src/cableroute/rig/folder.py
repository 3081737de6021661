"""Recorded RGB-D streams: ``FolderCamera`` replays one, ``RecordingWriter`` writes one.

A recording is a folder::

    camera.json          intrinsics, distortion, pose (see :mod:`cableroute.rig.camera_file`)
    frames.jsonl         optional: one {"index": i, "timestamp": t} per frame, in order
    rgb/NNNNNN.png       (or .jpg) colour, 8-bit
    depth/NNNNNN.png     uint16 millimetres, 0 = no reading (or .npy: float32 metres, NaN)

``NNNNNN`` is the six-digit frame number; depth is aligned to the colour image. A recording is
written by :func:`record` from any :class:`~cableroute.core.interfaces.Camera` (the simulator's or a
RealSense), so it can be recorded once on the rig and replayed through the estimator.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cableroute.core.camera_model import CameraIntrinsics, CameraPose
from cableroute.core.errors import EndOfRecording, RecordingError
from cableroute.core.interfaces import Camera, RGBDFrame
from cableroute.rig.camera_file import (
    CAMERA_FILE,
    CameraFile,
    load_camera_file,
    save_camera_file,
)
from cableroute.rig.depth import MM, metres_to_raw, raw_to_metres

RGB_DIR = "rgb"
DEPTH_DIR = "depth"
FRAMES_FILE = "frames.jsonl"
RGB_SUFFIXES = (".png", ".jpg", ".jpeg")
DEPTH_SUFFIXES = (".png", ".npy")
_NAME = re.compile(r"^(\d{6})(\.[A-Za-z]+)$")


@dataclass(frozen=True)
class FrameFiles:
    """The files of one recorded frame.

    Attributes:
        index: frame number (``NNNNNN``).
        rgb: colour image path.
        depth: depth image path (``.png`` uint16 mm or ``.npy`` float32 m).
        timestamp: seconds (from ``frames.jsonl``; the frame number when it is absent).
    """

    index: int
    rgb: Path
    depth: Path
    timestamp: float


def _scan_dir(folder: Path, suffixes: tuple[str, ...]) -> dict[int, Path]:
    if not folder.is_dir():
        raise RecordingError(f"{folder}: missing folder (a recording has rgb/ and depth/)")
    found: dict[int, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            continue
        m = _NAME.match(p.name)
        if m is None or m.group(2).lower() not in suffixes:
            raise RecordingError(
                f"{p}: unexpected file; frames are named NNNNNN with one of {', '.join(suffixes)}"
            )
        i = int(m.group(1))
        if i in found:
            raise RecordingError(f"{p}: frame {i} appears twice (also {found[i].name})")
        found[i] = p
    return found


def _read_frames_index(path: Path) -> list[tuple[int, float]]:
    out: list[tuple[int, float]] = []
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise RecordingError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            index, stamp = int(row["index"]), float(row["timestamp"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError, RecursionError) as exc:
            raise RecordingError(
                f"{path}:{n}: expected {{'index': int, 'timestamp': float}}, got {line[:80]!r}"
            ) from exc
        if not math.isfinite(stamp):
            raise RecordingError(f"{path}:{n}: timestamp must be a finite number, got {stamp}")
        if out and index <= out[-1][0]:
            raise RecordingError(
                f"{path}:{n}: frame numbers are not increasing ({index} after {out[-1][0]})"
            )
        if out and stamp < out[-1][1]:
            raise RecordingError(
                f"{path}:{n}: timestamps go backwards ({stamp} after {out[-1][1]})"
            )
        out.append((index, stamp))
    return out


def scan_recording(path: str | Path) -> tuple[CameraFile, list[FrameFiles]]:
    """Read a recording's ``camera.json`` and list its frames, checking the folder's layout.

    Raises:
        RecordingError: missing ``camera.json``, ``rgb/`` or ``depth/``; a file with another
            name; a frame with colour but no depth (or the reverse); frame numbers that do not
            increase or timestamps that go backwards in ``frames.jsonl``; an empty recording.
    """
    root = Path(path)
    if not root.is_dir():
        raise RecordingError(f"{root}: not a recording folder (no such directory)")
    if not (root / CAMERA_FILE).is_file():
        raise RecordingError(f"{root}: missing {CAMERA_FILE} (intrinsics and pose of the camera)")
    camera_file = load_camera_file(root / CAMERA_FILE)
    rgb = _scan_dir(root / RGB_DIR, RGB_SUFFIXES)
    depth = _scan_dir(root / DEPTH_DIR, DEPTH_SUFFIXES)
    for a, b, name in ((rgb, depth, DEPTH_DIR), (depth, rgb, RGB_DIR)):
        missing = sorted(set(a) - set(b))
        if missing:
            raise RecordingError(
                f"{root}: frame {missing[0]:06d} has no {name}/ image ({len(missing)} such frames)"
            )
    if (root / FRAMES_FILE).is_file():
        index = _read_frames_index(root / FRAMES_FILE)
        unknown = [i for i, _ in index if i not in rgb]
        if unknown:
            raise RecordingError(
                f"{root / FRAMES_FILE}: frame {unknown[0]:06d} is listed but has no images"
            )
    else:
        index = [(i, float(i)) for i in sorted(rgb)]
    if not index:
        raise RecordingError(f"{root}: the recording has no frames")
    frames = [FrameFiles(i, rgb[i], depth[i], t) for i, t in index]
    return camera_file, frames


def read_rgb(path: Path, intrinsics: CameraIntrinsics) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB of a recorded colour image, checked against the intrinsics' size."""
    import cv2

    from cableroute.perception.image_io import jpeg_file_problem

    problem = jpeg_file_problem(path) if path.suffix.lower() in (".jpg", ".jpeg") else None
    if problem:
        raise RecordingError(f"{path}: cannot read ({problem})")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise RecordingError(f"{path}: not a readable image")
    _check_size(path, img.shape[:2], intrinsics)
    return np.ascontiguousarray(img[..., ::-1])


def read_depth(path: Path, intrinsics: CameraIntrinsics) -> NDArray[np.float32]:
    """(H, W) float32 metres (NaN = no reading) of a recorded depth image (PNG mm or NPY m)."""
    if path.suffix.lower() == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise RecordingError(f"{path}: not a readable .npy array: {exc}") from exc
        if depth.ndim != 2 or depth.dtype.kind != "f":
            raise RecordingError(
                f"{path}: a .npy depth must be (H, W) float metres, got {depth.dtype} {depth.shape}"
            )
        depth = depth.astype(np.float32)
    else:
        import cv2

        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise RecordingError(f"{path}: not a readable image")
        if raw.ndim != 2 or raw.dtype != np.uint16:
            raise RecordingError(
                f"{path}: a depth PNG must be single-channel uint16 millimetres, "
                f"got {raw.dtype} with shape {raw.shape}"
            )
        depth = raw_to_metres(raw, MM)
    _check_size(path, depth.shape, intrinsics)
    return depth


def _check_size(path: Path, shape: tuple[int, ...], intrinsics: CameraIntrinsics) -> None:
    if tuple(shape[:2]) != (intrinsics.height, intrinsics.width):
        raise RecordingError(
            f"{path}: image is {shape[1]}x{shape[0]} px but camera.json says "
            f"{intrinsics.width}x{intrinsics.height}"
        )


class FolderCamera:
    """Replays a recorded stream; implements :class:`cableroute.core.interfaces.Camera`.

    Each :meth:`capture` returns the next frame and raises :class:`EndOfRecording` after the
    last (or starts over with ``loop=True``).

    Args:
        path: the recording folder.
        camera_file: a ``camera.json`` (path or object) to use instead of the recording's own,
            e.g. the one ``cableroute calibrate`` wrote for this camera.
        loop: start over after the last frame.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        camera_file: CameraFile | str | Path | None = None,
        loop: bool = False,
    ):
        self.path = Path(path)
        own, self.frames = scan_recording(self.path)
        if camera_file is None:
            self.camera_file = own
        else:
            cf = (
                camera_file
                if isinstance(camera_file, CameraFile)
                else load_camera_file(camera_file)
            )
            if (cf.intrinsics.width, cf.intrinsics.height) != (
                own.intrinsics.width,
                own.intrinsics.height,
            ):
                raise RecordingError(
                    f"{self.path}: the camera file is for {cf.intrinsics.width}x"
                    f"{cf.intrinsics.height} px images, the recording has "
                    f"{own.intrinsics.width}x{own.intrinsics.height}"
                )
            self.camera_file = cf
        self.loop = loop
        self._next = 0

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The recording's intrinsics and distortion."""
        return self.camera_file.intrinsics

    @property
    def calibrated(self) -> bool:
        """Whether the camera file carries a pose (else frames get the identity pose)."""
        return self.camera_file.calibrated

    @property
    def pose(self) -> CameraPose:
        """Camera pose in the table frame (identity when not calibrated)."""
        return self.camera_file.pose or CameraPose(np.eye(4))

    def __len__(self) -> int:
        return len(self.frames)

    def frame(self, k: int) -> RGBDFrame:
        """The ``k``-th frame of the recording (0-based position, not the frame number; negative
        counts from the end).

        Raises:
            RecordingError: ``k`` is not a whole number or lies outside the recording.
        """
        n = len(self.frames)
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not -n <= k < n:
            raise RecordingError(
                f"{self.path}: no frame {k!r:.20}; the recording has {n} (0..{n - 1})"
            )
        f = self.frames[k]
        return RGBDFrame(
            rgb=read_rgb(f.rgb, self.intrinsics),
            depth=read_depth(f.depth, self.intrinsics),
            intrinsics=self.intrinsics,
            pose=self.pose,
            timestamp=f.timestamp,
        )

    def capture(self) -> RGBDFrame:
        """The next frame.

        Raises:
            EndOfRecording: after the last frame (unless ``loop``).
        """
        if self._next >= len(self.frames):
            if not self.loop:
                raise EndOfRecording(f"{self.path}: end of the recording ({len(self)} frames)")
            self._next = 0
        frame = self.frame(self._next)
        self._next += 1
        return frame

    def rewind(self) -> None:
        """Start again from the first frame."""
        self._next = 0

    def __iter__(self) -> Iterator[RGBDFrame]:
        for k in range(len(self.frames)):
            yield self.frame(k)


class RecordingWriter:
    """Writes RGB-D frames as a recording folder (see the module docstring).

    ``camera.json`` is written with the first frame (from its intrinsics and pose) and
    ``frames.jsonl`` grows by one line per frame, so an interrupted recording stays readable.

    Args:
        path: the folder to create.
        depth_format: ``"png"`` (uint16 mm, the default: what other tools read) or ``"npy"``
            (float32 metres, lossless).
        rgb_format: ``"png"`` (lossless) or ``"jpg"``.
        calibrated: whether the frames' pose is the camera's pose in the table frame (False: the
            camera is not calibrated yet; ``camera.json`` then has ``"T_table_camera": null``).
        source: free text for ``camera.json`` (which camera).
        overwrite: replace an existing recording at ``path``.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        depth_format: str = "png",
        rgb_format: str = "png",
        calibrated: bool = True,
        source: str = "",
        overwrite: bool = False,
    ):
        if depth_format not in ("png", "npy"):
            raise RecordingError(f"depth format must be 'png' or 'npy', got {depth_format!r}")
        if rgb_format not in ("png", "jpg"):
            raise RecordingError(f"rgb format must be 'png' or 'jpg', got {rgb_format!r}")
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            if not overwrite:
                raise RecordingError(
                    f"{self.path}: already exists and is not empty (pass overwrite to replace it)"
                )
            _remove_recording(self.path)
        (self.path / RGB_DIR).mkdir(parents=True, exist_ok=True)
        (self.path / DEPTH_DIR).mkdir(parents=True, exist_ok=True)
        self.depth_format = depth_format
        self.rgb_format = rgb_format
        self.calibrated = calibrated
        self.source = source
        self.count = 0
        self.camera_file: CameraFile | None = None
        self._last_stamp = -np.inf

    def write(self, frame: RGBDFrame) -> int:
        """Append one frame; returns its frame number.

        Raises:
            RecordingError: the frame's intrinsics or pose differ from the first frame's, or
                its images have the wrong shape or dtype.
        """
        import cv2

        rgb, depth = np.asarray(frame.rgb), np.asarray(frame.depth)
        intr = frame.intrinsics
        if rgb.shape != (intr.height, intr.width, 3) or rgb.dtype != np.uint8:
            raise RecordingError(
                f"rgb must be ({intr.height}, {intr.width}, 3) uint8, got {rgb.dtype} {rgb.shape}"
            )
        if depth.shape != (intr.height, intr.width) or depth.dtype.kind != "f":
            raise RecordingError(
                f"depth must be ({intr.height}, {intr.width}) float metres, "
                f"got {depth.dtype} {depth.shape}"
            )
        if self.camera_file is None:
            self.camera_file = CameraFile(
                intr, frame.pose if self.calibrated else None, self.source
            )
            save_camera_file(self.camera_file, self.path / CAMERA_FILE)
        elif intr != self.camera_file.intrinsics or (
            self.calibrated
            and not np.array_equal(frame.pose.T_table_camera, self.camera_file.pose.T_table_camera)
        ):
            raise RecordingError(
                f"frame {self.count}: the camera's intrinsics or pose changed during the "
                "recording (one recording holds one fixed camera)"
            )
        stamp = float(frame.timestamp)
        if stamp < self._last_stamp:
            raise RecordingError(
                f"frame {self.count}: timestamp {stamp} is before the previous {self._last_stamp}"
            )
        name = f"{self.count:06d}"
        if not cv2.imwrite(str(self.path / RGB_DIR / f"{name}.{self.rgb_format}"), rgb[..., ::-1]):
            raise RecordingError(f"{self.path / RGB_DIR}: could not write {name}.{self.rgb_format}")
        if self.depth_format == "npy":
            np.save(self.path / DEPTH_DIR / f"{name}.npy", depth.astype(np.float32))
        elif not cv2.imwrite(str(self.path / DEPTH_DIR / f"{name}.png"), metres_to_raw(depth, MM)):
            raise RecordingError(f"{self.path / DEPTH_DIR}: could not write {name}.png")
        with (self.path / FRAMES_FILE).open("a") as fh:
            fh.write(json.dumps({"index": self.count, "timestamp": stamp}) + "\n")
        self._last_stamp = stamp
        self.count += 1
        return self.count - 1


def _remove_recording(path: Path) -> None:
    """Delete a previous recording's files (only those a recording has; refuse anything else)."""
    known = {CAMERA_FILE, FRAMES_FILE, RGB_DIR, DEPTH_DIR, "scenario.toml"}
    others = [p.name for p in path.iterdir() if p.name not in known]
    if others:
        raise RecordingError(
            f"{path}: holds files that are not part of a recording ({others[0]}); not overwriting"
        )
    for sub in (RGB_DIR, DEPTH_DIR):
        if (path / sub).is_dir():
            for p in (path / sub).iterdir():
                p.unlink()
            (path / sub).rmdir()
    for name in (CAMERA_FILE, FRAMES_FILE, "scenario.toml"):
        (path / name).unlink(missing_ok=True)


def record(
    camera: Camera,
    path: str | Path,
    n_frames: int,
    *,
    between=None,
    depth_format: str = "png",
    rgb_format: str = "png",
    source: str = "",
    overwrite: bool = False,
    progress: bool = True,
) -> RecordingWriter:
    """Record ``n_frames`` frames of any camera into a recording folder.

    Args:
        camera: anything with ``capture() -> RGBDFrame``; a ``calibrated`` attribute that is
            False (an uncalibrated RealSense) writes ``"T_table_camera": null``.
        path: the folder to create.
        n_frames: number of frames (>= 1).
        between: called with no arguments before every frame after the first (e.g. to advance
            a simulation); None for a live camera.
        depth_format, rgb_format, source, overwrite: see :class:`RecordingWriter`.
        progress: show a tqdm bar.

    Returns:
        The writer (``count`` frames written, ``camera_file`` as written).
    """
    from tqdm import tqdm

    if n_frames < 1:
        raise RecordingError(f"need at least one frame, got {n_frames}")
    writer = RecordingWriter(
        path,
        depth_format=depth_format,
        rgb_format=rgb_format,
        calibrated=bool(getattr(camera, "calibrated", True)),
        source=source or type(camera).__name__,
        overwrite=overwrite,
    )
    for k in tqdm(range(n_frames), desc=f"recording {path}", disable=not progress, unit="frame"):
        if k and between is not None:
            between()
        writer.write(camera.capture())
    return writer
