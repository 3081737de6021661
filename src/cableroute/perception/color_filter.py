"""HSV colour filter: the hand-tuned-once baseline that labels the red-rope training frames.

The paper (Sec. IV-A1) tunes a colour filter once for a red rope and uses it to make the
segmentation masks of recorded frames; the U-Net trained on those frames (with recolouring
augmentation) then replaces the filter. Hue uses OpenCV's 0..179 scale (degrees / 2); saturation
and value use 0..255.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import is_whole_number


@dataclass(frozen=True)
class HSVThresholds:
    """A pixel is "cable" when its hue lies in any of ``hue_ranges`` and S, V are in range.

    Attributes:
        hue_ranges: inclusive (low, high) hue intervals on OpenCV's 0..179 scale; red wraps
            around 0, so it needs two intervals.
        sat_min, sat_max: inclusive saturation bounds, 0..255.
        val_min, val_max: inclusive value (brightness) bounds, 0..255.
    """

    hue_ranges: tuple[tuple[int, int], ...]
    sat_min: int
    val_min: int
    sat_max: int = 255
    val_max: int = 255

    def __post_init__(self) -> None:
        if not self.hue_ranges:
            raise PerceptionError("HSVThresholds needs at least one hue range")
        for name in ("sat_min", "val_min", "sat_max", "val_max"):
            v = getattr(self, name)
            if not is_whole_number(v):
                raise PerceptionError(f"HSVThresholds.{name} must be a whole number, got {v!r:.40}")
        for r in self.hue_ranges:
            if (
                not isinstance(r, (tuple, list))
                or len(r) != 2
                or not all(is_whole_number(v) for v in r)
            ):
                raise PerceptionError(
                    f"HSVThresholds.hue_ranges must be (low, high) pairs of whole numbers, "
                    f"got {r!r:.40}"
                )
        for lo, hi in self.hue_ranges:
            if not (0 <= lo <= hi <= 179):
                raise PerceptionError(
                    f"hue range ({lo}, {hi}) must satisfy 0 <= low <= high <= 179"
                )
        if not (0 <= self.sat_min <= self.sat_max <= 255):
            raise PerceptionError(
                f"saturation bounds ({self.sat_min}, {self.sat_max}) not in 0..255"
            )
        if not (0 <= self.val_min <= self.val_max <= 255):
            raise PerceptionError(f"value bounds ({self.val_min}, {self.val_max}) not in 0..255")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (hue ranges as lists)."""
        d = asdict(self)
        d["hue_ranges"] = [list(r) for r in self.hue_ranges]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HSVThresholds:
        """Inverse of :meth:`to_dict`; raises PerceptionError on a malformed dict."""
        try:
            return cls(
                hue_ranges=tuple((_level(lo), _level(hi)) for lo, hi in d["hue_ranges"]),
                sat_min=_level(d["sat_min"]),
                val_min=_level(d["val_min"]),
                sat_max=_level(d.get("sat_max", 255)),
                val_max=_level(d.get("val_max", 255)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise PerceptionError(f"malformed colour-filter thresholds {d!r}: {exc}") from exc


def _level(value: Any) -> int:
    """An HSV level read from JSON/TOML: a whole number (3.0 is accepted, 3.5 and True are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{value!r:.20} is not a number")
    if not float(value).is_integer():
        raise ValueError(f"{value!r:.20} is not a whole number")
    return int(value)


RED_ROPE = HSVThresholds(hue_ranges=((0, 8), (170, 179)), sat_min=120, val_min=50)
"""Thresholds for the red rope (cableroute's ``rope-red``, RGB ~ (0.85, 0.08, 0.08)).

Hue within 16 degrees of pure red on both sides of 0 (OpenCV 0..8 and 170..179); saturation
>= 130 rejects the pink rope (S ~ 135 at hue ~ 165, excluded by hue too), skin, wood and the
grey table; value >= 40 rejects near-black pixels whose hue is noise. Orange (hue ~ 14) is
outside the hue ranges.
"""


def _check_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    from cableroute.perception.image_io import check_rgb

    return check_rgb(rgb, "rgb")


MAX_OPEN_PX = 255
"""Largest structuring element of the cleanup, px (a larger one only erases the cable)."""


def check_cleanup(open_px: object, min_area: object) -> None:
    """The cleanup parameters of :func:`clean_mask`.

    Raises:
        PerceptionError: ``open_px`` is not a whole number in 0..:data:`MAX_OPEN_PX`, or
            ``min_area`` not a whole number >= 0.
    """
    if not is_whole_number(open_px) or not 0 <= open_px <= MAX_OPEN_PX:
        raise PerceptionError(
            f"open_px must be a whole number of pixels in 0..{MAX_OPEN_PX}, got {open_px!r:.40}"
        )
    if not is_whole_number(min_area) or min_area < 0:
        raise PerceptionError(f"min_area must be a whole number >= 0 px, got {min_area!r:.40}")


def hsv_in_range(rgb: NDArray[np.uint8], thresholds: HSVThresholds = RED_ROPE) -> NDArray[np.bool_]:
    """Raw per-pixel threshold test, without morphological cleanup.

    Args:
        rgb: (H, W, 3) uint8 RGB image.
        thresholds: HSV bounds.

    Returns:
        (H, W) bool, True where the pixel's colour is within the bounds.
    """
    a = _check_rgb(rgb)
    if not isinstance(thresholds, HSVThresholds):
        raise PerceptionError(
            f"thresholds must be HSVThresholds (HSVThresholds.from_dict for a dict), "
            f"got {type(thresholds).__name__}"
        )
    hsv = cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2HSV)
    out = np.zeros(a.shape[:2], dtype=np.uint8)
    t = thresholds
    for lo, hi in t.hue_ranges:
        part = cv2.inRange(hsv, (lo, t.sat_min, t.val_min), (hi, t.sat_max, t.val_max))
        out = cv2.bitwise_or(out, part)
    return out.astype(bool)


def clean_mask(
    mask: NDArray[np.bool_], *, open_px: int = 3, min_area: int = 40
) -> NDArray[np.bool_]:
    """Morphological cleanup: open (remove specks), close (fill pinholes), drop small blobs.

    Args:
        mask: (H, W) bool.
        open_px: diameter of the elliptical structuring element, px; 0 or 1 disables
            opening and closing.
        min_area: connected components (8-connected) smaller than this, px, are removed;
            0 disables.

    Returns:
        (H, W) bool.
    """
    check_cleanup(open_px, min_area)
    m = np.asarray(mask).astype(np.uint8)
    if open_px > 1:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px))
        # Opening with a disc wider than a thin cable would erase it, so keep it small and
        # close afterwards to reconnect pixels split by specular highlights.
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    if min_area > 0:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        keep = np.zeros(n, dtype=bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
        m = keep[labels].astype(np.uint8)
    return m.astype(bool)


def color_filter_mask(
    rgb: NDArray[np.uint8],
    thresholds: HSVThresholds = RED_ROPE,
    *,
    open_px: int = 3,
    min_area: int = 40,
) -> NDArray[np.bool_]:
    """Segment a unicolour cable by HSV thresholds plus morphological cleanup.

    Args:
        rgb: (H, W, 3) uint8 RGB image (not BGR).
        thresholds: HSV bounds of the cable colour; default: the red rope.
        open_px: structuring-element diameter of the open/close cleanup, px (0 disables).
        min_area: minimum area of a kept connected component, px (0 disables).

    Returns:
        (H, W) bool cable mask.

    Raises:
        PerceptionError: ``rgb`` is not an (H, W, 3) uint8 array.
    """
    raw = hsv_in_range(rgb, thresholds)
    return clean_mask(raw, open_px=open_px, min_area=min_area)
