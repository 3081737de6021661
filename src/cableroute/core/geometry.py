"""Small geometry helpers shared by the simulator, perception and primitives (pure numpy)."""

from __future__ import annotations

import operator

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import GeometryError


def polyline_lengths(points: NDArray[np.floating]) -> NDArray[np.float64]:
    """Cumulative arc length of a polyline.

    Args:
        points: (M, D) ordered points.

    Returns:
        (M,) arc length from the first point to each point, in the points' units.
    """
    pts = _polyline(points, "polyline_lengths", 0)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def is_whole_number(value: object) -> bool:
    """An integer (Python, numpy, anything with ``__index__``) that is not a bool."""
    if isinstance(value, bool | np.bool_):
        return False
    try:
        operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        return False
    return True


def resample_polyline(points: NDArray[np.floating], n: int) -> NDArray[np.float64]:
    """Resample an ordered polyline to ``n`` points equally spaced in arc length.

    The first and last points are kept; interpolation is linear between input points.

    Args:
        points: (M, D) ordered points, M >= 2.
        n: number of output points, n >= 2.

    Returns:
        (n, D) points.
    """
    pts = _polyline(points, "resample_polyline", 2)
    if not is_whole_number(n) or n < 2:
        raise GeometryError(f"resample_polyline needs a whole number n >= 2, got {n!r:.20}")
    s = polyline_lengths(pts)
    if s[-1] <= 0.0:
        return np.repeat(pts[:1], n, axis=0)
    targets = np.linspace(0.0, s[-1], n)
    out = np.empty((n, pts.shape[1]))
    for d in range(pts.shape[1]):
        out[:, d] = np.interp(targets, s, pts[:, d])
    return out


def float_array(
    value: object, name: str, error: type[Exception] = ValueError
) -> NDArray[np.float64]:
    """``value`` as a float64 array (no copy where it is one already).

    Raises:
        ``error``: one line naming ``name``, for text, ragged lists, None and other values
            numpy cannot read as numbers.
    """
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{name} must be an array of numbers, got {value!r:.60}") from None


def _polyline(points: object, who: str, min_points: int) -> NDArray[np.float64]:
    """``points`` as an (M >= min_points, D) float64 array.

    Raises:
        GeometryError: one line naming ``who`` and what it got.
    """
    pts = float_array(points, f"{who}: points", GeometryError)
    if pts.ndim != 2 or pts.shape[0] < min_points:
        m = f"M>={min_points}" if min_points else "M"
        raise GeometryError(f"{who} needs an ({m}, D) array for points, got shape {pts.shape}")
    return pts


def _angle(value: object, name: str) -> None:
    """Refuse an angle that is not a number (text, None)."""
    if isinstance(value, str | bytes) or value is None:
        raise GeometryError(f"{name} must be a number of radians, got {value!r:.40}")
    try:
        float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GeometryError(f"{name} must be a number of radians, got {value!r:.40}") from None


def tangents(points: NDArray[np.floating]) -> NDArray[np.float64]:
    """Unit tangents of an ordered polyline by central differences (one-sided at the ends).

    Args:
        points: (M, D) ordered points, M >= 2.

    Returns:
        (M, D) unit vectors (zero where the local segment has zero length).

    Raises:
        ValueError: ``points`` is not an (M >= 2, D) array of numbers.
    """
    pts = _polyline(points, "tangents", 2)
    t = np.gradient(pts, axis=0)
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 1e-12)


def rotation_z(yaw: float) -> NDArray[np.float64]:
    """3x3 rotation matrix about +z by ``yaw`` radians."""
    _angle(yaw, "yaw")
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to [-pi, pi).

    Raises:
        ValueError: ``angle`` is not a number.
    """
    _angle(angle, "angle")
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)
