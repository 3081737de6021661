"""Depth conventions at the boundary: raw uint16 sensor units <-> float32 metres.

Inside cableroute a depth image is float32 metres along the optical axis with NaN where the
sensor has no reading (:class:`cableroute.core.interfaces.RGBDFrame`). Sensors and PNG files hold
uint16 counts with 0 for no reading (a RealSense: ``depth_scale`` metres per count, usually
0.001; a recorded ``depth/NNNNNN.png``: millimetres). Every conversion goes through here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import RigError

MM = 0.001
"""Metres per count of a recorded depth PNG (millimetres)."""

MAX_COUNT = np.iinfo(np.uint16).max


def _array(value: object, name: str) -> NDArray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError):  # a ragged list
        raise RigError(f"{name} must be an (H, W) array, got {type(value).__name__}") from None


def _check_scale(scale: object) -> None:
    if (
        isinstance(scale, bool | np.bool_)
        or not isinstance(scale, int | float | np.integer | np.floating)
        or not (np.isfinite(scale) and scale > 0)
    ):
        raise RigError(
            f"depth scale must be a positive number of metres per count, got {scale!r:.40}"
        )


def raw_to_metres(raw: NDArray[np.integer], scale: float = MM) -> NDArray[np.float32]:
    """Raw depth counts to metres.

    Args:
        raw: (H, W) unsigned integer depth, ``scale`` metres per count; 0 = no reading.
        scale: metres per count (> 0).

    Returns:
        (H, W) float32 metres, NaN where ``raw == 0``.

    Raises:
        RigError: on a non-2-D or non-unsigned-integer array, or a bad scale.
    """
    raw = _array(raw, "raw depth")
    if raw.ndim != 2 or raw.dtype.kind != "u":
        raise RigError(
            f"raw depth must be an (H, W) unsigned integer image, got {raw.dtype} {raw.shape}"
        )
    _check_scale(scale)
    out = raw.astype(np.float32) * np.float32(scale)
    out[raw == 0] = np.nan
    return out


def metres_to_raw(depth: NDArray[np.floating], scale: float = MM) -> NDArray[np.uint16]:
    """Metres to uint16 counts (the inverse of :func:`raw_to_metres`, up to rounding).

    Args:
        depth: (H, W) float metres; NaN, infinite, zero or negative = no reading.
        scale: metres per count (> 0).

    Returns:
        (H, W) uint16, 0 where there is no reading or the depth does not fit in 16 bits
        (beyond 65.535 m at 1 mm per count).
    """
    d = _array(depth, "depth")
    if d.dtype.kind not in "biuf":
        raise RigError(f"depth must be an (H, W) array of metres, got dtype {d.dtype}")
    d = d.astype(np.float64, copy=False)
    if d.ndim != 2:
        raise RigError(f"depth must be an (H, W) array, got shape {d.shape}")
    _check_scale(scale)
    with np.errstate(invalid="ignore"):
        counts = np.round(d / scale)
        ok = np.isfinite(counts) & (counts >= 1) & (counts <= MAX_COUNT)
    out = np.zeros(d.shape, dtype=np.uint16)
    out[ok] = counts[ok].astype(np.uint16)
    return out
