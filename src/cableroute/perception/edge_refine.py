"""Edge refinement of a cable probability map: a guided filter on the cable's colour axis.

The U-Net predicts 4x4-pixel cells from a quarter-resolution map, so its mask edge is coarse:
too narrow on a rope whose rim is shaded, too wide on a thin cable. The guided filter
(He, Sun and Tang, "Guided Image Filtering", TPAMI 2013) makes the probability map follow the
edges of a guide image, here the frame projected on the axis from the colour around the cable
to the cable's own colour (both measured on the net's mask, so it adapts to any cable and
table). It is linear in the probabilities and costs a handful of box filters, run only on the
box around the cable.

OpenCV's own guided filter lives in ``opencv-contrib`` (``cv2.ximgproc``), which the project does
not depend on; the filter is ten lines on :func:`cv2.boxFilter`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.perception.image_io import check_rgb


@dataclass(frozen=True)
class GuidedEdges:
    """Parameters of :func:`refine_edges`.

    The defaults were chosen on held-out frames only (docs/decisions.md, "Sharper edges"):
    domain-randomised 640x480 frames of a validation seed and the simulator's red-rope frames
    against its true masks, never on the evaluation renders or on real photos.

    Lengths are in pixels of the net's input (a 640 px long side for the shipped weights);
    :meth:`at_scale` converts them to a frame's pixels.

    Attributes:
        radius: box radius of the guided filter, px.
        eps: its regularisation (guide in [0, 1] units squared); larger smooths more.
        subsample: the filter's coefficients are computed at 1 / subsample resolution.
        ring_px: width of the ring around the mask whose colour is "not cable", px.
        threshold: cable where the refined probability exceeds this.
    """

    radius: int = 4
    eps: float = 1e-3
    ring_px: int = 4
    threshold: float = 0.35
    subsample: int = 2

    def at_scale(self, scale: float) -> GuidedEdges:
        """These parameters, given in net-input pixels, for a frame the net saw ``scale`` times
        enlarged (its 4x4-pixel cells cover 4 / scale frame pixels)."""
        s = float(scale)
        if not s > 0:
            raise PerceptionError(f"scale must be positive, got {scale}")
        px = lambda v: max(1, int(round(v / s)))  # noqa: E731
        return replace(
            self, radius=px(self.radius), ring_px=px(self.ring_px), subsample=px(self.subsample)
        )

    def __post_init__(self) -> None:
        if min(self.radius, self.ring_px, self.subsample) < 1:
            raise PerceptionError(f"radius, ring_px and subsample must be >= 1, got {self}")
        if not (self.eps > 0 and 0.0 < self.threshold < 1.0):
            raise PerceptionError(f"eps must be > 0 and threshold in (0, 1), got {self}")


def _box(x: NDArray[np.float32], r: int) -> NDArray[np.float32]:
    return cv2.boxFilter(x, -1, (2 * r + 1, 2 * r + 1), borderType=cv2.BORDER_REFLECT)


def guided_filter(
    guide: NDArray[np.float32],
    src: NDArray[np.float32],
    radius: int,
    eps: float,
    subsample: int = 1,
) -> NDArray[np.float32]:
    """Grey-guide guided filter of ``src`` (both (H, W) float32), box radius ``radius`` px.

    With ``subsample`` s > 1 the filter's linear coefficients are computed on the images
    reduced s times and enlarged again (He and Sun's "fast guided filter", 2015): about s^2
    times cheaper, and the output still follows the full-resolution guide.
    """
    h, w = src.shape
    g, p, r = guide, src, int(radius)
    if subsample > 1:
        size = (max(1, w // subsample), max(1, h // subsample))
        g = cv2.resize(guide, size, interpolation=cv2.INTER_AREA)
        p = cv2.resize(src, size, interpolation=cv2.INTER_AREA)
        r = max(1, int(round(radius / subsample)))
    mi, mp = _box(g, r), _box(p, r)
    a = (_box(g * p, r) - mi * mp) / (_box(g * g, r) - mi * mi + eps)
    b = mp - a * mi
    a, b = _box(a, r), _box(b, r)
    if subsample > 1:
        a = cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR)
        b = cv2.resize(b, (w, h), interpolation=cv2.INTER_LINEAR)
    a *= guide  # in place: a and b are this function's own (full-size frames cost memory)
    a += b
    return a


def refine_edges(
    rgb: NDArray[np.uint8], logits: NDArray[np.float32], params: GuidedEdges = GuidedEdges()
) -> NDArray[np.float32]:
    """Cable probability per pixel, its edges snapped to the frame's colour edges.

    Args:
        rgb: (H, W, 3) uint8 RGB frame.
        logits: (H, W) logits of the net for that frame.
        params: filter parameters.

    Returns:
        (H, W) float32 probabilities. Outside the box around the pixels with probability
        above 0.018 they are the net's own; a frame with no cable, or whose cable has the
        colour of its surroundings, is returned unrefined.
    """
    window = _refined_window(rgb, logits, params)  # checks both arguments first
    out = _sigmoid(np.asarray(logits, dtype=np.float32))
    if window is not None:
        out[window[0]] = window[1]
    return out


def refined_mask(
    rgb: NDArray[np.uint8], logits: NDArray[np.float32], params: GuidedEdges = GuidedEdges()
) -> NDArray[np.bool_]:
    """``refine_edges(rgb, logits, params) > params.threshold``, computed on the window only."""
    window = _refined_window(rgb, logits, params)
    if window is None:
        t = float(np.log(params.threshold / (1.0 - params.threshold)))
        return np.asarray(logits) > t
    mask = np.zeros(np.shape(logits), bool)
    mask[window[0]] = window[1] > params.threshold
    return mask


_SUPPORT_LOGIT = -4.0
"""Pixels whose logit is above this (probability > 0.018) bound the refined window."""


def _refined_window(
    rgb: NDArray[np.uint8], logits: NDArray[np.float32], params: GuidedEdges
) -> tuple[tuple[slice, slice], NDArray[np.float32]] | None:
    """The box around the cable and its refined probabilities (None: nothing to refine)."""
    rgb = check_rgb(rgb)
    try:
        z = np.asarray(logits, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise PerceptionError(f"logits must be an (H, W) array of numbers: {exc}") from None
    if z.shape != rgb.shape[:2]:
        raise PerceptionError(f"logits {z.shape} and frame {rgb.shape[:2]} differ in size")
    support = (z > _SUPPORT_LOGIT).view(np.uint8)
    x, y, w, h = cv2.boundingRect(support)
    if w == 0 or h == 0:
        return None
    g = 2 * params.radius + params.ring_px + 2
    box = (
        slice(max(0, y - g), min(z.shape[0], y + h + g)),
        slice(max(0, x - g), min(z.shape[1], x + w + g)),
    )
    zc = z[box]
    inside = (zc > 0.0).view(np.uint8)
    k = np.ones((2 * params.ring_px + 1,) * 2, np.uint8)
    ring = cv2.dilate(inside, k) - inside
    if not (inside.any() and ring.any()):
        return None
    f = np.ascontiguousarray(rgb[box])
    cable, around = _mean_colours(f, (inside, ring))
    axis = cable - around
    norm = float(np.linalg.norm(axis))
    if norm < 0.255:  # 1e-3 in [0, 1] units: the cable has its surroundings' colour
        return None
    guide = cv2.transform(f.astype(np.float32), (axis / (norm * 255.0)).astype(np.float32)[None])
    q = guided_filter(guide, _sigmoid(zc), params.radius, params.eps, params.subsample)
    return box, np.clip(q, 0.0, 1.0, out=q)


def _mean_colours(
    rgb: NDArray[np.uint8], masks: tuple[NDArray[np.uint8], ...]
) -> list[NDArray[np.float64]]:
    """Mean RGB under each mask, from every fourth pixel and row (cv2.mean over a whole frame
    with a mask costs 0.8 ms at 640x480, on the sample 0.07 ms); from all pixels where the
    sample misses a mask."""
    h, w = rgb.shape[:2]
    size = (max(1, w // 4), max(1, h // 4))
    small = cv2.resize(rgb, size, interpolation=cv2.INTER_NEAREST)
    out = []
    for m in masks:
        ms = cv2.resize(m, size, interpolation=cv2.INTER_NEAREST)
        src, mask = (small, ms) if ms.any() else (np.ascontiguousarray(rgb), m)
        out.append(np.array(cv2.mean(src, mask=mask)[:3]))
    return out


def _sigmoid(z: NDArray[np.float32]) -> NDArray[np.float32]:
    """1 / (1 + exp(-z)) as float32 (OpenCV: 2.5 times faster than numpy here)."""
    z = np.asarray(z, dtype=np.float32)
    if z.shape in ((1, 1), (4, 1)):
        # OpenCV's arithmetic reads these as a scalar: a 1x1 frame came back (4, 1) float64
        return (1.0 / (1.0 + np.exp(-z))).astype(np.float32)
    e = cv2.exp(cv2.multiply(z, -1.0))
    e += np.float32(1.0)
    return cv2.divide(1.0, e)
