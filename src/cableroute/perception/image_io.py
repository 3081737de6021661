"""One image loader for perception: files, folders and videos in, RGB uint8 arrays out.

Every function here returns images in **RGB** channel order, (H, W, 3) uint8 (OpenCV reads
and writes BGR; the conversion happens here and nowhere else), and masks as (H, W) bool.
Readable: JPEG, PNG, BMP, TIFF and WebP (8 or 16 bit, grey, colour or with alpha); videos
through OpenCV's FFmpeg backend (MP4, AVI, MOV, MKV, ...). EXIF orientation is applied to
JPEGs as OpenCV does by default.

A mask is cable where it is "on": masks saved as 0 / 255, 0 / 1, 0 / any other value, and
lossy (JPEG) masks are all read correctly (see :func:`read_mask`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import is_whole_number

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
"""File suffixes read as images (case-insensitive)."""

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")
"""File suffixes read as videos (case-insensitive)."""

CHANNEL_ORDER = "RGB"
"""The channel order of every image this module returns or expects."""


def as_path(value: object, what: str) -> Path:
    """``value`` (a str or path-like) as a :class:`Path`.

    Raises:
        PerceptionError: ``value`` is not a path (None, a number), naming ``what``.
    """
    if isinstance(value, Path):
        return value
    if isinstance(value, str) or hasattr(value, "__fspath__"):
        try:
            return Path(value)  # type: ignore[arg-type]
        except TypeError:
            pass
    raise PerceptionError(f"{what} must be a path, got {type(value).__name__}")


def is_image(path: str | Path) -> bool:
    """Whether ``path`` has an image suffix (:data:`IMAGE_SUFFIXES`)."""
    return Path(path).suffix.lower() in IMAGE_SUFFIXES


def is_video(path: str | Path) -> bool:
    """Whether ``path`` has a video suffix (:data:`VIDEO_SUFFIXES`)."""
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


MAX_FRAME_PIXELS = 2**27
"""Most pixels (H x W, about 134 MP) of a frame the segmenters accept: a frame costs them
about 30 bytes a pixel, so a larger one would take several GB and tens of seconds."""


def describe_array(value: object) -> str:
    """A few words on what ``value`` is, for an error message: its dtype and shape if an
    array, its type (and shape as an array) otherwise."""
    if isinstance(value, np.ndarray):
        dtype = str(value.dtype)
        return f"{'an' if dtype[0] in 'aeiou' else 'a'} {dtype} array of shape {value.shape}"
    kind = type(value).__name__
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        return f"a {kind} that is not a rectangular array (ragged?)"
    if a.dtype == object or a.ndim == 0:
        return f"a {kind}" if a.dtype == object or isinstance(value, str) else f"a {kind} scalar"
    return f"a {kind} (as an array: {a.dtype}, shape {a.shape})"


def check_rgb(rgb: object, name: str = "rgb") -> NDArray[np.uint8]:
    """``rgb`` as an (H, W, 3) uint8 array (not copied when it is one), of at most
    :data:`MAX_FRAME_PIXELS` pixels.

    Raises:
        PerceptionError: one line naming ``name``, what it is and what is expected, with a hint
            when :func:`as_rgb` or a transpose would convert it.
    """
    a = rgb if isinstance(rgb, np.ndarray) else None
    if a is None:
        try:
            a = np.asarray(rgb)
        except (TypeError, ValueError):
            a = None
    if a is not None and a.dtype == np.uint8 and a.ndim == 3 and a.shape[2] == 3 and a.size:
        pixels = a.shape[0] * a.shape[1]
        if pixels > MAX_FRAME_PIXELS:
            raise PerceptionError(
                f"{name}: a {a.shape[0]}x{a.shape[1]} frame ({pixels / 1e6:.0f} MP) is larger "
                f"than the {MAX_FRAME_PIXELS / 1e6:.0f} MP accepted; downscale it first"
            )
        return a
    hint = ""
    if a is not None and a.ndim == 3 and a.shape[0] in (3, 4) and a.shape[2] not in (1, 3, 4):
        hint = " (channel-first? use np.moveaxis(rgb, 0, -1))"
    elif a is not None and a.size and a.ndim in (2, 3) and (a.ndim == 2 or a.shape[2] in (1, 3, 4)):
        if a.dtype in (np.uint8, np.uint16) or np.issubdtype(a.dtype, np.floating):
            hint = " (convert it with cableroute.perception.image_io.as_rgb)"
    raise PerceptionError(
        f"{name} must be an (H, W, 3) uint8 RGB image, got {describe_array(rgb)}{hint}"
    )


FLOAT_SLACK = 0.5 / 255.0
"""How far outside [0, 1] a float image may stray and still be read (half a grey level: it
rounds to 0 or 255)."""


def _to_uint8(img: NDArray) -> NDArray[np.uint8]:
    if img.dtype == np.uint8:
        return img
    if img.dtype == np.uint16:
        return (img >> 8).astype(np.uint8)
    if np.issubdtype(img.dtype, np.floating):
        if not np.all(np.isfinite(img)):
            raise PerceptionError("a floating-point image holds NaN or inf values")
        lo, hi = float(img.min()), float(img.max())
        if lo < -FLOAT_SLACK or hi > 1.0 + FLOAT_SLACK:
            hint = "; a 0..255 image? divide it by 255" if hi > 1.0 + FLOAT_SLACK else ""
            raise PerceptionError(
                f"a floating-point image must lie in [0, 1], got values in [{lo:.4g}, {hi:.4g}]"
                f"{hint}"
            )
        return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
    raise PerceptionError(
        f"unsupported image dtype {img.dtype} (expected uint8, uint16 or float in [0, 1]"
        + ("; .astype(np.uint8) for 0..255 values)" if img.dtype.kind in "iu" else ")")
    )


def as_rgb(img: NDArray, *, order: str = "RGB") -> NDArray[np.uint8]:
    """Bring an in-memory image to (H, W, 3) uint8 RGB.

    Args:
        img: (H, W) grey, (H, W, 3) colour or (H, W, 4) with alpha (alpha dropped); uint8,
            uint16 (top 8 bits kept) or float in [0, 1].
        order: channel order of ``img``: ``"RGB"`` or ``"BGR"`` (OpenCV's).

    Raises:
        PerceptionError: an unsupported shape, dtype or order.
    """
    try:
        a = np.asarray(img)
    except (TypeError, ValueError):
        raise PerceptionError(f"expected an image array, got {describe_array(img)}") from None
    if order not in ("RGB", "BGR"):
        raise PerceptionError(f"channel order must be 'RGB' or 'BGR', got {order!r}")
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or 0 in a.shape:
        hint = ""
        if a.ndim == 3 and a.shape[0] in (1, 3, 4) and a.shape[2] not in (1, 3, 4):
            hint = " (channel-first? use np.moveaxis(img, 0, -1))"
        raise PerceptionError(
            "expected an (H, W), (H, W, 3) or (H, W, 4) image, got "
            f"{a.shape if isinstance(img, np.ndarray) else describe_array(img)}{hint}"
        )
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    a = _to_uint8(a[..., :3])
    if order == "BGR":
        a = a[..., ::-1]
    return np.ascontiguousarray(a)


def jpeg_is_complete(data: bytes) -> bool:
    """Whether JPEG bytes hold an end-of-image marker after the start of their first scan.

    The marker segments before the scan are walked by their lengths (so an EXIF thumbnail's
    own end marker does not count); data after the end marker (e.g. a motion photo's video)
    is allowed. Bytes that do not start like a JPEG are left to the decoder (True).
    """
    if not data.startswith(b"\xff\xd8"):
        return True
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return True  # not a marker where one must be: the decoder judges
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:  # markers without a length
            i += 2
            continue
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if marker == 0xDA:  # start of scan: the entropy-coded data must end in an EOI
            return data.find(b"\xff\xd9", i + 2 + length) >= 0
        i += 2 + length
    return False  # cut before the first scan


def jpeg_file_problem(path: Path) -> str | None:
    """Why the JPEG file ``path`` cannot be decoded whole (unreadable, or cut short), or None."""
    try:
        complete = jpeg_is_complete(path.read_bytes())
    except OSError as exc:
        return str(exc.strerror)
    return None if complete else "a JPEG cut short: truncated?"


def read_rgb(path: str | Path) -> NDArray[np.uint8]:
    """Read an image file as (H, W, 3) uint8 **RGB**.

    Raises:
        PerceptionError: the file is missing or is not a readable image (a JPEG cut short
            is refused, not decoded grey-filled).
    """
    p = as_path(path, "image path")
    if p.is_dir():
        raise PerceptionError(f"image {p} is a folder, not an image file")
    if not p.is_file():
        raise PerceptionError(f"image {p} not found")
    if p.suffix.lower() in (".jpg", ".jpeg"):  # 8-bit; IMREAD_COLOR applies EXIF orientation
        problem = jpeg_file_problem(p)
        if problem:
            raise PerceptionError(f"could not read image {p} ({problem})")
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    else:  # keep 16-bit depth and alpha to convert them here
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
    if img is None:
        raise PerceptionError(f"could not read image {p} (not an image, or corrupt)")
    try:
        if img.ndim == 3:
            return as_rgb(img[..., :3], order="BGR")
        return as_rgb(img)
    except PerceptionError as exc:
        raise PerceptionError(f"image {p}: {exc}") from None


def read_mask(path: str | Path) -> NDArray[np.bool_]:
    """Read a mask file as (H, W) bool, True = cable.

    The mask is reduced to one channel (the maximum over colour channels) and a pixel is
    cable when it is above half of the "on" level: 0.5 for masks whose largest value is 1
    (0 / 1 masks), 127.5 for masks whose largest value is at least 128 (0 / 255 masks,
    lossy JPEG masks; 16-bit masks are scaled first), and above 0 in between (label maps:
    0 / 6 masks, or instance masks numbering the cables 1, 2, ...: every cable is cable). An
    all-zero mask is all background.

    Raises:
        PerceptionError: the file is missing or unreadable.
    """
    p = as_path(path, "mask path")
    if p.is_dir():
        raise PerceptionError(f"mask {p} is a folder, not an image file")
    if not p.is_file():
        raise PerceptionError(f"mask {p} not found")
    m = cv2.imread(str(p), cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
    if m is None:
        raise PerceptionError(f"could not read mask {p}")
    if m.dtype.kind == "f" and np.isnan(m).any():
        raise PerceptionError(f"mask {p} holds NaN values")
    if m.ndim == 3:
        m = m[..., :3].max(axis=2)
    if m.dtype == np.uint16 and m.max() > 255:
        m = (m >> 8).astype(np.uint8)
    top = float(m.max()) if m.size else 0.0
    return m > (0.5 if top <= 1 else 127.5 if top >= 128 else 0.0)


def write_rgb(path: str | Path, rgb: NDArray[np.uint8], *, jpeg_quality: int = 95) -> Path:
    """Write an (H, W, 3) uint8 RGB image; the format follows the suffix (PNG, JPEG, ...)."""
    if not is_whole_number(jpeg_quality) or not 0 <= jpeg_quality <= 100:
        raise PerceptionError(
            f"jpeg_quality must be a whole number in 0..100, got {jpeg_quality!r:.40}"
        )
    p = Path(path)
    a = as_rgb(rgb)
    p.parent.mkdir(parents=True, exist_ok=True)
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        if p.suffix.lower() in (".jpg", ".jpeg")
        else []
    )
    if not cv2.imwrite(str(p), np.ascontiguousarray(a[..., ::-1]), params):
        raise PerceptionError(f"could not write {p}")
    return p


def mask_image(mask: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """An (H, W) mask (bool, or numbers that are all 0 or 1) as a 0 / 255 uint8 image.

    Raises:
        PerceptionError: not 2-D, or a value other than 0 and 1 (NaN, 255, 0.5).
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise PerceptionError(f"expected an (H, W) mask, got shape {m.shape}")
    if m.dtype != np.bool_ and not (np.issubdtype(m.dtype, np.number) and np.isin(m, (0, 1)).all()):
        raise PerceptionError(f"a mask must be bool or hold only 0 and 1, got {describe_array(m)}")
    return m.astype(bool).view(np.uint8) * np.uint8(255)


def write_mask(path: str | Path, mask: NDArray[np.bool_]) -> Path:
    """Write an (H, W) bool mask as an 8-bit image of 0 / 255 (use PNG: lossless)."""
    img = mask_image(mask)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(p), img):
        raise PerceptionError(f"could not write {p}")
    return p


def list_images(folder: str | Path) -> list[Path]:
    """Image files directly in ``folder``, sorted by name.

    Raises:
        PerceptionError: ``folder`` is not a folder or holds no image.
    """
    d = as_path(folder, "image folder")
    if not d.is_dir():
        raise PerceptionError(f"{d} is not a folder")
    files = sorted(p for p in d.iterdir() if p.is_file() and is_image(p))
    if not files:
        raise PerceptionError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {d}")
    return files


def find_mask(masks: str | Path, image: str | Path) -> Path | None:
    """The mask of ``image`` in folder ``masks``: the same stem with any image suffix.

    A PNG is preferred when several files share the stem.
    """
    d, stem = Path(masks), Path(image).stem
    for suffix in (".png", *IMAGE_SUFFIXES):
        for cand in (d / f"{stem}{suffix}", d / f"{stem}{suffix.upper()}"):
            if cand.is_file():
                return cand
    return None


def paired_images(images: str | Path, masks: str | Path) -> list[tuple[Path, Path]]:
    """(image, mask) pairs of same-named files in two folders, sorted by image name.

    Raises:
        PerceptionError: a folder is missing or no image has a mask.
    """
    if not as_path(masks, "mask folder").is_dir():
        raise PerceptionError(f"mask folder {masks} is not a folder")
    pairs = [(p, m) for p in list_images(images) if (m := find_mask(masks, p)) is not None]
    if not pairs:
        raise PerceptionError(f"no image in {images} has a same-named mask in {masks}")
    return pairs


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`video_info` knows of a video file.

    Attributes:
        frames: number of frames the container reports (may be approximate).
        fps: frames per second the container reports (0 if unknown).
        size: (height, width) px.
    """

    frames: int
    fps: float
    size: tuple[int, int]


def _open_video(path: str | Path) -> cv2.VideoCapture:
    p = as_path(path, "video path")
    if not p.is_file():
        raise PerceptionError(f"video {p} not found")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise PerceptionError(f"could not open video {p} (no decoder for it?)")
    return cap


def video_info(path: str | Path) -> VideoInfo:
    """Frame count, frame rate and size of a video file."""
    cap = _open_video(path)
    try:
        return VideoInfo(
            frames=int(cap.get(cv2.CAP_PROP_FRAME_COUNT)),
            fps=float(cap.get(cv2.CAP_PROP_FPS) or 0.0),
            size=(int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))),
        )
    finally:
        cap.release()


def iter_video(path: str | Path, *, every: int = 1) -> Iterator[tuple[int, NDArray[np.uint8]]]:
    """Yield ``(index, rgb)`` for every ``every``-th frame of a video, RGB uint8.

    Raises:
        PerceptionError: the file cannot be opened, or yields no frame at all.
    """
    if not is_whole_number(every) or every < 1:
        raise PerceptionError(f"every must be a whole number >= 1, got {every!r:.40}")
    cap = _open_video(path)
    try:
        i = 0
        got = False
        while True:
            ok = cap.grab()
            if not ok:
                break
            if i % every == 0:
                ok, bgr = cap.retrieve()
                if not ok:
                    break
                got = True
                yield i, as_rgb(bgr, order="BGR")
            i += 1
        if not got:
            raise PerceptionError(f"video {path} has no readable frame")
    finally:
        cap.release()
