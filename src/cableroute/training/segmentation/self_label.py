"""Self-supervised labels for a user's own recording (the paper's recipe, Sec. IV-A1).

The paper records a unicolour cable being moved around, labels the frames once with a colour
filter and trains the U-Net on them. Here the labeller is chosen per recording:

* **Colour filter, thresholds estimated from the frames** (:func:`estimate_cable_color`):
  the saturated pixels of all frames are pooled and their hue histogram split into clusters
  (peaks and the valleys between them). A cluster covering a large share of the image is the
  table or wall, and a cluster whose pixels form wide blobs rather than thin strands is an
  object; the largest remaining cluster (or the ``n_colors`` largest) is the cable. Its
  saturation and value floors come from the pixels of that hue (Otsu's split of saturation,
  a low percentile of value), so a rope of saturation ~100 is found where a hand-tuned
  S >= 120 would miss it. The hue can be given by name (``"red"``, ``"blue"``, ...; the
  floors are still estimated) or the whole threshold set by hand.
* **Background difference** (:func:`background_difference_mask`): pixels that differ from an
  empty-table frame by more than a CIE76 distance (estimated by Otsu's split of the
  differences) are cable; colour-agnostic, for white, grey or black cables too, and needs a
  still camera. The empty table is a photo, or the per-pixel median of the frames
  (:func:`median_background`) when the cable moves around enough.

:func:`prepare_user_frames` reads a folder of images or a video, labels every frame and
writes a segmentation data set (:mod:`cableroute.training.segmentation.data` format) whose
``meta.json`` records the labeller and its parameters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.interfaces import MaskPredictor
from cableroute.perception.color_filter import HSVThresholds, clean_mask, color_filter_mask

NAMED_HUES: dict[str, tuple[tuple[int, int], ...]] = {
    "red": ((0, 8), (170, 179)),
    "orange": ((6, 20),),
    "yellow": ((18, 34),),
    "green": ((33, 85),),
    "cyan": ((80, 100),),
    "blue": ((96, 132),),
    "purple": ((128, 152),),
    "pink": ((148, 172),),
}
"""Hue ranges (OpenCV 0..179) of the colour names ``--cable-color`` accepts."""

SAT_FLOOR = 50
"""Pixels less saturated than this (0..255) have no reliable hue and are never a colour."""

VAL_FLOOR = 35
"""Pixels darker than this (0..255) have no reliable hue."""


@dataclass(frozen=True)
class HueCluster:
    """One cluster of the hue histogram of saturated pixels.

    Attributes:
        hue_range: inclusive (low, high) hue bins, OpenCV 0..179; low > high wraps past 0.
        fraction: share of all pooled pixels in the cluster (saturated and in range).
        width_px: median width of the cluster's connected shapes in the sample frames, px.
        rejected: why it is not a cable colour ("" if it is a candidate).
    """

    hue_range: tuple[int, int]
    fraction: float
    width_px: float
    rejected: str = ""


@dataclass(frozen=True)
class ColorEstimate:
    """Outcome of :func:`estimate_cable_color`.

    Attributes:
        thresholds: the HSV thresholds of the cable colour(s).
        clusters: every hue cluster found, the chosen ones first.
        chosen: indices into ``clusters`` of the cable colours.
    """

    thresholds: tuple[HSVThresholds, ...]
    clusters: tuple[HueCluster, ...] = field(default=())
    chosen: tuple[int, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (thresholds and the clusters with their fate)."""
        return {
            "thresholds": [t.to_dict() for t in self.thresholds],
            "clusters": [
                {
                    "hue_range": list(c.hue_range),
                    "fraction": round(c.fraction, 5),
                    "width_px": None if not np.isfinite(c.width_px) else round(c.width_px, 2),
                    "rejected": c.rejected,
                }
                for c in self.clusters
            ],
            "chosen": list(self.chosen),
        }


def _pooled_hsv(frames: Sequence[NDArray[np.uint8]], max_pixels: int) -> NDArray[np.uint8]:
    per = max(1, max_pixels // max(len(frames), 1))
    out = []
    for f in frames:
        step = max(1, int(np.sqrt(f.shape[0] * f.shape[1] / per)))
        out.append(
            cv2.cvtColor(np.ascontiguousarray(f[::step, ::step]), cv2.COLOR_RGB2HSV).reshape(-1, 3)
        )
    return np.concatenate(out)


def _ranges(lo: int, hi: int) -> tuple[tuple[int, int], ...]:
    return ((lo, hi),) if lo <= hi else ((lo, 179), (0, hi))


def _in_hue(h: NDArray, lo: int, hi: int) -> NDArray[np.bool_]:
    return (h >= lo) & (h <= hi) if lo <= hi else (h >= lo) | (h <= hi)


def _hue_clusters(hue: NDArray[np.uint8], min_share: float) -> list[tuple[int, int, int]]:
    """(low, high, count) of the peaks of the circular hue histogram, largest first."""
    hist = np.bincount(hue.astype(np.int64), minlength=180).astype(np.float64)[:180]
    k = np.exp(-0.5 * (np.arange(-6, 7) / 2.0) ** 2)
    smooth = np.convolve(np.r_[hist[-6:], hist, hist[:6]], k / k.sum(), mode="valid")
    total = smooth.sum()
    if total <= 0:
        return []
    peaks = [
        i
        for i in range(180)
        if smooth[i] >= smooth[i - 1]
        and smooth[i] > smooth[(i + 1) % 180]
        and smooth[i] > min_share * total / 10
    ]
    clusters = []
    for p in peaks:
        bounds = []
        for step in (-1, 1):  # walk down to a valley or to 5 % of the peak
            j = p
            for _ in range(89):
                n = (j + step) % 180
                if smooth[n] > smooth[j] or smooth[n] < 0.05 * smooth[p]:
                    break
                j = n
            bounds.append(j)
        lo, hi = bounds
        idx = np.arange(lo, lo + ((hi - lo) % 180) + 1) % 180
        clusters.append((int(lo), int(hi), int(hist[idx].sum())))
    # one colour whose histogram has a shallow dip is one cluster: merge neighbours whose
    # shared valley is above half of the smaller peak
    clusters.sort(key=lambda c: c[0])
    merged = True
    while merged and len(clusters) > 1:
        merged = False
        for a in range(len(clusters)):
            b = (a + 1) % len(clusters)
            lo_a, hi_a, n_a = clusters[a]
            lo_b, hi_b, n_b = clusters[b]
            if a == b or (lo_b - hi_a) % 180 > 1:
                continue
            pa = max(smooth[(lo_a + k) % 180] for k in range((hi_a - lo_a) % 180 + 1))
            pb = max(smooth[(lo_b + k) % 180] for k in range((hi_b - lo_b) % 180 + 1))
            if smooth[hi_a] >= 0.5 * min(pa, pb):
                clusters[a] = (lo_a, hi_b, n_a + n_b)
                del clusters[b]
                merged = True
                break
    return sorted(clusters, key=lambda c: -c[2])


def _floors(hsv: NDArray[np.uint8], ranges: tuple[tuple[int, int], ...]) -> tuple[int, int]:
    """Saturation and value floors of the pixels of a hue.

    Saturation: half the median saturation of the hue's saturated pixels (a cable's own
    shading and highlights spread its saturation downwards; a surface of the same hue
    would have been taken for the background), within ``SAT_FLOOR`` .. 150. Value: the 2nd
    percentile of the selected pixels' value, at least ``VAL_FLOOR``.
    """
    inh = np.zeros(len(hsv), bool)
    for lo, hi in ranges:
        inh |= _in_hue(hsv[:, 0], lo, hi)
    sel = hsv[inh & (hsv[:, 1] >= SAT_FLOOR) & (hsv[:, 2] >= VAL_FLOOR)]
    if len(sel) < 50:
        return SAT_FLOOR, VAL_FLOOR
    sat_min = int(np.clip(0.5 * np.median(sel[:, 1]), SAT_FLOOR, 150))
    strong = sel[sel[:, 1] >= sat_min, 2]
    val_min = int(np.clip(np.percentile(strong, 2) if len(strong) else VAL_FLOOR, VAL_FLOOR, 200))
    return sat_min, val_min


def _median_width(frames: Sequence[NDArray[np.uint8]], t: HSVThresholds) -> float:
    from cableroute.perception.segmenter import measure_cable_width

    widths = [measure_cable_width(color_filter_mask(f, t)) for f in frames]
    widths = [w for w in widths if np.isfinite(w)]
    return float(np.median(widths)) if widths else float("nan")


def estimate_cable_color(
    frames: Sequence[NDArray[np.uint8]],
    *,
    hue: str | None = None,
    n_colors: int = 1,
    max_fraction: float = 0.3,
    max_width_frac: float = 0.08,
    min_fraction: float = 0.0005,
    max_pixels: int = 400_000,
) -> ColorEstimate:
    """Colour-filter thresholds of the cable(s) in a recording (see the module docstring).

    Args:
        frames: (H, W, 3) uint8 RGB frames of the recording.
        hue: a colour name of :data:`NAMED_HUES` to fix the hue (the floors are still
            estimated); None finds it.
        n_colors: how many cable colours to take (largest clusters first).
        max_fraction: a cluster covering more than this share of the pixels is background.
        max_width_frac: a cluster whose shapes are wider than this fraction of the frame's
            short side (median) is an object, not a cable.
        min_fraction: clusters smaller than this share of the pixels are noise.
        max_pixels: pixels pooled over all frames (sub-sampled evenly).

    Returns:
        A :class:`ColorEstimate`.

    Raises:
        PerceptionError: no frames, an unknown colour name, or no cable colour found.
    """
    if not frames:
        raise PerceptionError("estimate_cable_color needs at least one frame")
    hsv = _pooled_hsv(frames, max_pixels)
    sample = list(frames[:: max(1, len(frames) // 8)])[:8]
    short = min(frames[0].shape[:2])
    if hue is not None:
        if hue not in NAMED_HUES:
            raise PerceptionError(
                f"unknown cable colour {hue!r}; known: {', '.join(NAMED_HUES)} (for white, "
                "grey or black cables use --background)"
            )
        ranges = NAMED_HUES[hue]
        s, v = _floors(hsv, ranges)
        return ColorEstimate((HSVThresholds(ranges, s, v),))
    sat = hsv[(hsv[:, 1] >= SAT_FLOOR) & (hsv[:, 2] >= VAL_FLOOR)]
    clusters: list[HueCluster] = []
    candidates: list[tuple[int, HSVThresholds]] = []
    for lo, hi, _ in _hue_clusters(sat[:, 0], min_fraction):
        ranges = _ranges(lo, hi)
        s, v = _floors(hsv, ranges)
        t = HSVThresholds(ranges, s, v)
        inside = np.zeros(len(hsv), bool)
        for a, b in ranges:
            inside |= _in_hue(hsv[:, 0], a, b)
        frac = float(np.mean(inside & (hsv[:, 1] >= s) & (hsv[:, 2] >= v)))
        width = float("nan")
        why = ""
        if frac < min_fraction:
            why = f"too few pixels ({frac:.4f})"
        elif frac > max_fraction:
            why = f"covers {frac:.0%} of the image: background"
        else:
            width = _median_width(sample, t)
            if not np.isfinite(width):
                why = "no shape after cleanup"
            elif width > max_width_frac * short:
                why = f"wide shapes ({width:.0f} px): an object"
        clusters.append(HueCluster((lo, hi), frac, width, why))
        if not why:
            candidates.append((len(clusters) - 1, t))
    if not candidates:
        found = "; ".join(f"hue {c.hue_range}: {c.rejected}" for c in clusters) or "none"
        raise PerceptionError(
            f"no cable colour found in the frames (clusters: {found}); give --cable-color or "
            "--hsv, or label by --background"
        )
    candidates.sort(key=lambda c: -clusters[c[0]].fraction)
    chosen = candidates[: max(1, int(n_colors))]
    order = [i for i, _ in chosen] + [i for i in range(len(clusters)) if i not in dict(chosen)]
    return ColorEstimate(
        tuple(t for _, t in chosen),
        tuple(clusters[i] for i in order),
        tuple(range(len(chosen))),
    )


def color_label(
    rgb: NDArray[np.uint8],
    thresholds: Sequence[HSVThresholds],
    *,
    open_px: int = 3,
    min_area: int = 40,
) -> NDArray[np.bool_]:
    """Union of the colour-filter masks of several cable colours, (H, W) bool."""
    out = np.zeros(rgb.shape[:2], bool)
    for t in thresholds:
        out |= color_filter_mask(rgb, t, open_px=open_px, min_area=min_area)
    return out


def median_background(
    frames: Sequence[NDArray[np.uint8]], max_frames: int = 25
) -> NDArray[np.uint8]:
    """Per-pixel median of (up to ``max_frames`` evenly spaced) frames: the empty table of a
    still camera when the cable covers each pixel in fewer than half of the frames.

    Raises:
        PerceptionError: no frames, or frames of different sizes.
    """
    if not frames:
        raise PerceptionError("median_background needs frames")
    pick = list(frames[:: max(1, len(frames) // max_frames)])[:max_frames]
    if len({f.shape for f in pick}) != 1:
        raise PerceptionError("median_background needs frames of one size (a still camera)")
    return np.median(np.stack(pick), axis=0).astype(np.uint8)


def background_difference_mask(
    rgb: NDArray[np.uint8],
    background: NDArray[np.uint8],
    *,
    threshold: float | None = None,
    blur_px: float = 1.0,
    open_px: int = 3,
    min_area: int = 40,
) -> tuple[NDArray[np.bool_], float]:
    """Cable mask as the pixels that differ from the empty table, and the threshold used.

    Args:
        rgb: (H, W, 3) uint8 RGB frame.
        background: (H, W, 3) uint8 RGB empty-table frame of the same camera pose.
        threshold: CIE76 distance above which a pixel is cable; None: Otsu's split of this
            frame's distances (at least 12).
        blur_px: Gaussian blur of both images before differencing (sensor noise), px.
        open_px, min_area: cleanup (:func:`~cableroute.perception.color_filter.clean_mask`).

    Raises:
        PerceptionError: the two images differ in size.
    """
    if rgb.shape != background.shape:
        raise PerceptionError(
            f"background {background.shape[:2]} and frame {rgb.shape[:2]} differ in size"
        )

    def lab(a: NDArray[np.uint8]) -> NDArray[np.float32]:
        f = a.astype(np.float32) / 255.0
        if blur_px > 0:
            f = cv2.GaussianBlur(f, (0, 0), blur_px)
        return cv2.cvtColor(f, cv2.COLOR_RGB2LAB)

    d = np.linalg.norm(lab(rgb) - lab(background), axis=2)
    if threshold is None:
        d8 = np.clip(d * 2.0, 0, 255).astype(np.uint8)  # 0.5 CIE76 units per level
        t, _ = cv2.threshold(d8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        threshold = max(float(t) / 2.0, 12.0)
    return clean_mask(d > threshold, open_px=open_px, min_area=min_area), float(threshold)


@dataclass(frozen=True)
class LabelReport:
    """What :func:`prepare_user_frames` did.

    Attributes:
        folder: the written data set.
        frames: frames written.
        labelled: frames with a mask of at least ``min_pixels`` cable pixels.
        method: ``"color"`` or ``"background"``.
        details: the labeller's parameters (as recorded in ``meta.json``).
    """

    folder: Path
    frames: int
    labelled: int
    method: str
    details: dict[str, Any]


def load_frames(
    source: str | Path, *, every: int = 1, max_frames: int | None = None
) -> tuple[list[NDArray[np.uint8]], list[str]]:
    """Frames of a recording: a folder of images (sorted by name) or a video file.

    Returns:
        ``(frames, names)``: RGB uint8 frames and where each came from (file name or
        ``video.mp4#index``).

    Raises:
        PerceptionError: nothing readable, or frames of different sizes.
    """
    from cableroute.perception.image_io import is_video, iter_video, list_images, read_rgb

    src = Path(source)
    frames: list[NDArray[np.uint8]] = []
    names: list[str] = []
    if src.is_file() and is_video(src):
        for i, rgb in iter_video(src, every=every):
            frames.append(rgb)
            names.append(f"{src.name}#{i}")
            if max_frames and len(frames) >= max_frames:
                break
    else:
        files = list_images(src)[::every]
        for p in files[:max_frames] if max_frames else files:
            frames.append(read_rgb(p))
            names.append(p.name)
    if len({f.shape for f in frames}) > 1:
        raise PerceptionError(
            f"the frames in {src} have different sizes; one recording has one camera"
        )
    return frames, names


def prepare_user_frames(
    source: str | Path,
    out_dir: str | Path,
    *,
    method: str = "color",
    cable_color: str | None = None,
    hsv: HSVThresholds | None = None,
    n_colors: int = 1,
    background: str | Path | NDArray[np.uint8] | None = None,
    every: int = 1,
    min_pixels: int = 50,
    net: MaskPredictor | None = None,
) -> LabelReport:
    """Label a recording and write it as a segmentation data set.

    Args:
        source: a folder of images (JPEG, PNG, ...) or a video file.
        out_dir: the data set folder to write (``frames/``, ``masks/``, ``meta.json``).
        method: ``"color"`` (colour filter) or ``"background"`` (difference to the empty
            table).
        cable_color: colour name of the cable (``method="color"``); None estimates it.
        hsv: explicit thresholds (``method="color"``); overrides ``cable_color``.
        n_colors: cable colours to take when estimating.
        background: the empty-table image (path or array) or ``"median"`` (of the frames);
            required for ``method="background"``.
        every: use every ``every``-th frame (of a folder or video).
        min_pixels: frames with fewer cable pixels get no mask (left out of training).
        net: a segmenter (e.g. :class:`~cableroute.perception.segmenter.Segmenter`) whose predictions are
            added to every label (what the starting weights already find, kept while the
            labeller adds its cable's pixels), or None.

    Returns:
        A :class:`LabelReport`.

    Raises:
        PerceptionError: unreadable input, an unknown method or no labels at all.
    """
    from cableroute.perception.image_io import read_rgb
    from cableroute.training.segmentation.data import write_frame, write_mask, write_meta

    frames, names = load_frames(source, every=every)
    out = Path(out_dir)
    details: dict[str, Any] = {"method": method, "every": every, "min_pixels": min_pixels}
    bg: NDArray[np.uint8] | None = None
    if method == "color":
        if hsv is not None:
            est = ColorEstimate((hsv,))
            details["thresholds_from"] = "given"
        else:
            est = estimate_cable_color(frames, hue=cable_color, n_colors=n_colors)
            details["thresholds_from"] = f"estimated ({cable_color or 'hue found'})"
        details.update(est.to_dict())

        def label(rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
            return color_label(rgb, est.thresholds)

    elif method == "background":
        if background is None:
            raise PerceptionError("method 'background' needs an empty-table image or 'median'")
        if isinstance(background, str) and background == "median":
            bg = median_background(frames)
            details["background"] = "median of the frames"
        elif isinstance(background, np.ndarray):
            bg = background
            details["background"] = "array"
        else:
            bg = read_rgb(background)
            details["background"] = Path(background).name
        thresholds: list[float] = []

        def label(rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
            m, t = background_difference_mask(rgb, bg)
            thresholds.append(t)
            return m

    else:
        raise PerceptionError(f"unknown labelling method {method!r}; use 'color' or 'background'")

    if net is not None:
        details["net_labels"] = "the starting weights' predictions added to every label"
    labelled = 0
    for i, rgb in enumerate(frames):
        write_frame(out, i, rgb)
        m = label(rgb)
        if net is not None:
            m = m | net.predict(rgb)
        path = out / "masks" / f"{i:06d}.png"
        if int(m.sum()) >= min_pixels:
            write_mask(path, m)
            labelled += 1
        elif path.exists():
            path.unlink()
    if method == "background":
        details["threshold_cie76_median"] = float(np.median(thresholds)) if thresholds else None
        from cableroute.perception.image_io import write_rgb

        write_rgb(out / "background.png", bg)
    if labelled < 2:
        raise PerceptionError(
            f"only {labelled} of {len(frames)} frames got a label: check the labeller "
            f"({method}); see {out}"
        )
    write_meta(out, source="user-frames", labeller=details, names=names)
    return LabelReport(out, len(frames), labelled, method, details)
