"""Segmentation data sets on disk: format, writers, colour-filter labelling, synthetic frames.

Format (``format_version`` 1), one folder per data set::

    meta.json               see below
    frames/NNNNNN.png       RGB frames, 8-bit, any size (all frames of a set share one size)
    masks/NNNNNN.png        training masks made by the colour filter, 8-bit, 0 or 255
    depth/NNNNNN.png        optional depth, 16-bit, millimetres, 0 = no reading
    gt_masks/NNNNNN.png     optional ground truth (drawn or simulator segmentation), 0 or 255;
                            used only to MEASURE a segmenter, never to train

``NNNNNN`` is the zero-padded frame index. ``meta.json`` holds ``format_version``, ``source``
(``"synthetic"``, ``"simulator"``, ``"user-frames"``, ...), ``color_filter`` (the HSV
thresholds and cleanup parameters that made ``masks/``), ``counts`` (files per subfolder),
``seeds`` and free-form extra keys.

The paper's real-robot procedure (Sec. IV-A1): record frames of a unicolour (red) cable being
moved around, save them with :func:`write_frame` (or copy PNGs into ``frames/``), then run
:func:`masks_from_frames` once with thresholds tuned for that cable.

This module imports neither torch nor albumentations at import time, so a frame recorder can
use :func:`write_frame` cheaply; :class:`SegmentationDataset` imports them when used.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.interfaces import MaskPredictor
from cableroute.perception.color_filter import (
    RED_ROPE,
    HSVThresholds,
    color_filter_mask,
    hsv_in_range,
)

FORMAT_VERSION = 1
"""Version of the on-disk segmentation data set format."""

META_NAME = "meta.json"
SUBFOLDERS = ("frames", "masks", "depth", "gt_masks")

RED_ROPE_RGB = (217, 20, 20)
"""The red rope's base colour, RGB 0..255 (cableroute's ``rope-red`` preset)."""


def _name(index: int) -> str:
    if index < 0 or index > 999_999:
        raise PerceptionError(f"frame index {index} outside 0..999999")
    return f"{int(index):06d}.png"


def _write_png(path: Path, img: NDArray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img):
        raise PerceptionError(f"could not write {path}")


def _read_png(path: Path, flags: int) -> NDArray:
    img = cv2.imread(str(path), flags)
    if img is None:
        raise PerceptionError(f"could not read image {path}")
    return img


def read_rgb(path: str | Path) -> NDArray[np.uint8]:
    """Read an image file as (H, W, 3) uint8 RGB (:func:`~.image_io.read_rgb`)."""
    from cableroute.perception.image_io import read_rgb as _read

    return _read(path)


def read_mask(path: str | Path) -> NDArray[np.bool_]:
    """Read a mask file as (H, W) bool (:func:`~.image_io.read_mask`: 0/255 or 0/1)."""
    from cableroute.perception.image_io import read_mask as _read

    return _read(path)


def write_mask(path: str | Path, mask: NDArray[np.bool_]) -> None:
    """Write an (H, W) bool mask as an 8-bit PNG with values 0 / 255."""
    from cableroute.perception.image_io import mask_image

    _write_png(Path(path), mask_image(mask))


def write_frame(
    folder: str | Path,
    index: int,
    rgb: NDArray[np.uint8],
    depth: NDArray[np.floating] | None = None,
    *,
    gt_mask: NDArray[np.bool_] | None = None,
) -> Path:
    """Write one frame (and optionally its depth and ground-truth mask) into a data set.

    Args:
        folder: data set folder (created if needed).
        index: frame index, 0..999999.
        rgb: (H, W, 3) uint8 RGB image.
        depth: optional (H, W) depth, metres (float) or millimetres (uint16); non-finite or
            non-positive values are stored as 0 (no reading).
        gt_mask: optional (H, W) bool ground truth, for measurement only (``gt_masks/``).

    Returns:
        Path of the written frame PNG.
    """
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise PerceptionError(
            f"write_frame needs an (H, W, 3) uint8 RGB image, got {a.dtype} {a.shape}"
        )
    root = Path(folder)
    path = root / "frames" / _name(index)
    _write_png(path, cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2BGR))
    if depth is not None:
        d = np.asarray(depth)
        if d.shape != a.shape[:2]:
            raise PerceptionError(f"depth shape {d.shape} does not match image {a.shape[:2]}")
        if d.dtype != np.uint16:
            mm = np.where(np.isfinite(d) & (d > 0), np.round(d * 1000.0), 0.0)
            d = np.clip(mm, 0, 65535).astype(np.uint16)
        _write_png(root / "depth" / _name(index), d)
    if gt_mask is not None:
        if np.shape(gt_mask) != a.shape[:2]:
            raise PerceptionError(
                f"gt_mask shape {np.shape(gt_mask)} does not match image {a.shape[:2]}"
            )
        write_mask(root / "gt_masks" / _name(index), gt_mask)
    return path


def frame_indices(folder: str | Path, subfolder: str = "frames") -> list[int]:
    """Sorted indices of the ``NNNNNN.png`` files in ``folder/subfolder``."""
    d = Path(folder) / subfolder
    if not d.is_dir():
        return []
    return sorted(int(p.stem) for p in d.glob("*.png") if p.stem.isdigit())


def read_depth(folder: str | Path, index: int) -> NDArray[np.float32]:
    """Depth of frame ``index``, (H, W) float32 metres, NaN where there is no reading."""
    mm = _read_png(Path(folder) / "depth" / _name(index), cv2.IMREAD_UNCHANGED)
    d = mm.astype(np.float32) / 1000.0
    d[mm == 0] = np.nan
    return d


def read_meta(folder: str | Path) -> dict[str, Any]:
    """Read and check ``meta.json``; raises PerceptionError if missing or of another version."""
    path = Path(folder) / META_NAME
    if not path.is_file():
        raise PerceptionError(f"{path} not found: not a segmentation data set")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PerceptionError(f"{path}: invalid JSON ({exc})") from exc
    if meta.get("format_version") != FORMAT_VERSION:
        raise PerceptionError(
            f"{path}: format_version {meta.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    return meta


def write_meta(
    folder: str | Path,
    *,
    source: str | None = None,
    seeds: dict[str, int] | None = None,
    color_filter: dict[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """Create or update ``meta.json``; ``counts`` is recomputed from the files on disk.

    Keys not given keep their previous value (if ``meta.json`` exists).

    Args:
        folder: data set folder.
        source: where the frames come from (``"synthetic"``, ``"simulator"``, ``"user-frames"``).
        seeds: seeds that produced the frames, by name.
        color_filter: the colour filter that made ``masks/`` (see :func:`masks_from_frames`).
        **extra: further JSON-serialisable keys (e.g. ``scenario``, ``cable``).

    Returns:
        The written metadata.
    """
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    path = root / META_NAME
    meta: dict[str, Any] = read_meta(root) if path.is_file() else {}
    meta["format_version"] = FORMAT_VERSION
    meta.setdefault("source", "unknown")
    if source is not None:
        meta["source"] = source
    if seeds is not None:
        meta["seeds"] = {**meta.get("seeds", {}), **seeds}
    if color_filter is not None:
        meta["color_filter"] = color_filter
    meta.update(extra)
    meta["counts"] = {s: len(frame_indices(root, s)) for s in SUBFOLDERS}
    idx = frame_indices(root)
    if idx:
        h, w = _read_png(root / "frames" / _name(idx[0]), cv2.IMREAD_COLOR).shape[:2]
        meta["frame_size"] = [h, w]
    path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return meta


def masks_from_frames(
    folder: str | Path,
    thresholds: HSVThresholds | Sequence[HSVThresholds] = RED_ROPE,
    *,
    open_px: int = 3,
    min_area: int = 40,
    min_pixels: int = 1,
) -> int:
    """Fill ``masks/`` of a data set with colour-filter masks of its ``frames/``.

    This is the paper's self-supervised labelling: the filter is tuned once for the cable of
    the recording (several thresholds: the union of their masks, for several cable colours).
    Frames whose mask has fewer than ``min_pixels`` cable pixels get no mask (and are
    therefore left out of training). ``meta.json`` is created or updated.

    Args:
        folder: data set folder with ``frames/NNNNNN.png``.
        thresholds: HSV thresholds of the recorded cable's colour(s).
        open_px, min_area: cleanup parameters of :func:`color_filter_mask`.
        min_pixels: minimum cable pixels for a mask to be written.

    Returns:
        Number of masks written.

    Raises:
        PerceptionError: the folder has no frames.
    """
    root = Path(folder)
    idx = frame_indices(root)
    if not idx:
        raise PerceptionError(f"no frames/NNNNNN.png in {root}")
    ts = (thresholds,) if isinstance(thresholds, HSVThresholds) else tuple(thresholds)
    written = 0
    for i in idx:
        rgb = read_rgb(root / "frames" / _name(i))
        mask = np.zeros(rgb.shape[:2], bool)
        for t in ts:
            mask |= color_filter_mask(rgb, t, open_px=open_px, min_area=min_area)
        out = root / "masks" / _name(i)
        if int(mask.sum()) >= min_pixels:
            write_mask(out, mask)
            written += 1
        elif out.exists():
            out.unlink()
    fields: dict[str, Any] = {}
    if not (root / META_NAME).is_file():
        fields["source"] = "user-frames"
    write_meta(
        root,
        color_filter={
            # one set of thresholds keeps the original layout of this key
            "thresholds": ts[0].to_dict() if len(ts) == 1 else [t.to_dict() for t in ts],
            "open_px": open_px,
            "min_area": min_area,
            "min_pixels": min_pixels,
        },
        **fields,
    )
    return written


@dataclass(frozen=True)
class MaskScore:
    """IoU of predicted masks against reference masks of a data set.

    Attributes:
        mean_iou: mean of the per-frame IoUs.
        dataset_iou: summed intersections over summed unions.
        per_frame: (index, IoU) of every scored frame.
    """

    mean_iou: float
    dataset_iou: float
    per_frame: tuple[tuple[int, float], ...]


def score_segmenter(
    segmenter: MaskPredictor,
    folder: str | Path,
    *,
    reference: str = "gt_masks",
    indices: Sequence[int] | None = None,
) -> MaskScore:
    """Measure a segmenter on a data set against ``reference`` masks (default ground truth).

    Args:
        segmenter: object with ``predict``.
        folder: data set folder.
        reference: subfolder of the reference masks (``"gt_masks"`` or ``"masks"``).
        indices: frames to score; default all frames with a reference mask.

    Returns:
        A :class:`MaskScore`.
    """
    root = Path(folder)
    idx = list(indices) if indices is not None else frame_indices(root, reference)
    if not idx:
        raise PerceptionError(f"{root}: no {reference}/NNNNNN.png to score against")
    per, inter, union = [], 0, 0
    for i in idx:
        pred = np.asarray(segmenter.predict(read_rgb(root / "frames" / _name(i))), dtype=bool)
        ref = read_mask(root / reference / _name(i))
        n_i, n_u = int((pred & ref).sum()), int((pred | ref).sum())
        inter, union = inter + n_i, union + n_u
        per.append((int(i), n_i / n_u if n_u else 1.0))
    return MaskScore(
        mean_iou=float(np.mean([v for _, v in per])),
        dataset_iou=inter / union if union else 1.0,
        per_frame=tuple(per),
    )


# --------------------------------------------------------------------------- synthetic frames


def random_curve(
    rng: np.random.Generator,
    shape: tuple[int, int],
    *,
    length_px: float | None = None,
    step_px: float = 3.0,
    margin_px: float = 20.0,
) -> NDArray[np.float64]:
    """A smooth random planar curve inside the image, like a cable lying on a table.

    The heading follows a smoothed random walk and is steered back inside when the curve
    comes within ``margin_px`` of the border.

    Args:
        rng: random generator.
        shape: (H, W) of the image, px.
        length_px: arc length, px; random in [0.8, 2] * max(H, W) if None.
        step_px: spacing of the returned points, px.
        margin_px: distance from the border at which the curve turns back, px.

    Returns:
        (M, 2) points (x, y) in pixel coordinates.
    """
    h, w = shape
    length = float(length_px if length_px is not None else rng.uniform(0.8, 2.0) * max(h, w))
    n = max(int(length / step_px), 2)
    p = np.array([rng.uniform(0.25, 0.75) * w, rng.uniform(0.25, 0.75) * h])
    heading = rng.uniform(0, 2 * np.pi)
    turn = 0.0
    kappa = rng.uniform(0.02, 0.12)
    pts = [p.copy()]
    for _ in range(n - 1):
        turn = 0.85 * turn + rng.normal(0.0, kappa)
        heading += turn
        d = np.array([np.cos(heading), np.sin(heading)])
        ahead = p + d * margin_px
        if not (margin_px <= ahead[0] <= w - margin_px and margin_px <= ahead[1] <= h - margin_px):
            to_centre = np.array([w / 2, h / 2]) - p
            target = np.arctan2(to_centre[1], to_centre[0])
            heading += 0.35 * np.angle(np.exp(1j * (target - heading)))
            turn *= 0.5
            d = np.array([np.cos(heading), np.sin(heading)])
        p = p + d * step_px
        pts.append(p.copy())
    return np.asarray(pts)


def render_cable(
    shape: tuple[int, int],
    curve: NDArray[np.floating],
    radius_px: float,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Coverage and cylinder shading of a round cable of radius ``radius_px`` along ``curve``.

    Args:
        shape: (H, W), px.
        curve: (M, 2) centreline (x, y), px.
        radius_px: cable radius, px.

    Returns:
        ``(alpha, shade)``: (H, W) float32 coverage in 0..1 (anti-aliased) and the Lambertian
        shading in 0..1 of a cylinder lit from above-left (1 on the lit crest).
    """
    h, w = shape
    centre = np.full((h, w), 255, np.uint8)
    pts = np.round(np.asarray(curve) * 4).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(centre, [pts], False, 0, thickness=1, lineType=cv2.LINE_8, shift=2)
    dist = cv2.distanceTransform(centre, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    alpha = np.clip(radius_px + 0.5 - dist, 0.0, 1.0).astype(np.float32)
    nz = np.sqrt(np.clip(1.0 - (dist / max(radius_px, 0.5)) ** 2, 0.0, 1.0))
    shade = (0.45 + 0.55 * nz).astype(np.float32)
    return alpha, shade


def synthetic_frame(
    rng: np.random.Generator,
    shape: tuple[int, int] = (480, 640),
    *,
    color: Sequence[int] = RED_ROPE_RGB,
    radius_px: float | None = None,
    background: str | None = None,
    clutter: bool = True,
    filter_thresholds: HSVThresholds | None = RED_ROPE,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """A synthetic top-down frame of one round cable on a random background.

    The background is a procedural texture (see :func:`~cableroute.training.segmentation.augment.
    random_background`) kept at a colour-contrast margin from ``color``; grey "fixture"
    blobs, a soft cast shadow, an illumination gradient and sensor noise are added.

    Args:
        rng: random generator.
        shape: (H, W), px.
        color: cable base colour, RGB 0..255.
        radius_px: cable radius, px; random in [2, 5] if None.
        background: background kind; random if None.
        clutter: add grey blobs (fixture posts, screws) to the background.
        filter_thresholds: backgrounds in which these thresholds select more than 0.1 % of
            the pixels are redrawn (up to 20 times); None disables the check.

    Returns:
        ``(rgb, mask)``: (H, W, 3) uint8 RGB frame and its exact (H, W) bool cable mask
        (coverage >= 0.5), the ground truth.
    """
    from cableroute.training.segmentation.augment import random_background

    h, w = shape
    col = np.asarray(color, dtype=np.float32)
    for _ in range(20):
        bg = random_background((h, w), rng, avoid_rgb=col, kind=background)
        # The recording set-up is chosen so the hand-tuned filter sees no cable in the
        # background (Sec. IV-A1); reject backgrounds the filter would pick up.
        if filter_thresholds is None or hsv_in_range(bg, filter_thresholds).mean() < 1e-3:
            break
    bg = bg.astype(np.float32)
    if clutter:
        for _ in range(int(rng.integers(0, 6))):
            g = rng.uniform(40, 230)
            c = tuple(float(v) for v in np.clip(g + rng.normal(0, 6, 3), 0, 255))
            cx, cy = int(rng.integers(w)), int(rng.integers(h))
            r = int(rng.integers(4, max(5, min(h, w) // 16)))
            if rng.random() < 0.5:
                cv2.circle(bg, (cx, cy), r, c, -1, cv2.LINE_AA)
            else:
                cv2.rectangle(bg, (cx - r, cy - r // 2), (cx + r, cy + r // 2), c, -1, cv2.LINE_AA)
    r = float(radius_px if radius_px is not None else rng.uniform(2.0, 5.0))
    curve = random_curve(rng, (h, w))
    alpha, shade = render_cable((h, w), curve, r)
    if rng.random() < 0.7:  # soft cast shadow offset towards bottom-right
        off = np.float32([[1, 0, rng.uniform(1, 2) * r], [0, 1, rng.uniform(1, 2) * r]])
        sh = cv2.warpAffine(alpha, off, (w, h))
        sh = cv2.GaussianBlur(sh, (0, 0), max(r, 1.0))
        bg *= (1.0 - rng.uniform(0.2, 0.45) * sh)[..., None]
    spec = (shade > 0.97).astype(np.float32) * rng.uniform(0.0, 0.25)
    cable = col[None, None, :] * shade[..., None] + (255.0 - col) * spec[..., None]
    img = bg * (1.0 - alpha[..., None]) + cable * alpha[..., None]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    gx, gy = rng.uniform(-0.15, 0.15, size=2)
    light = rng.uniform(0.85, 1.1) * (1.0 + gx * (xx / w - 0.5) + gy * (yy / h - 0.5))
    img = img * light[..., None] + rng.normal(0.0, rng.uniform(1.0, 4.0), size=img.shape)
    rgb = np.clip(np.round(img), 0, 255).astype(np.uint8)
    return rgb, alpha >= 0.5


def generate_synthetic(
    folder: str | Path,
    n: int,
    *,
    seed: int = 0,
    shape: tuple[int, int] = (480, 640),
    thresholds: HSVThresholds = RED_ROPE,
) -> dict[str, Any]:
    """Write ``n`` synthetic red-rope frames and label them with the colour filter.

    The drawn masks go to ``gt_masks/`` (measurement only); ``masks/`` is made by
    :func:`masks_from_frames`, exactly as for recorded frames. Frame ``i`` depends only on
    ``(seed, i)``.

    Args:
        folder: output data set folder.
        n: number of frames.
        seed: base seed.
        shape: (H, W) of the frames, px.
        thresholds: colour filter used for ``masks/``.

    Returns:
        The written ``meta.json`` content.
    """
    root = Path(folder)
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        rgb, gt = synthetic_frame(rng, shape, filter_thresholds=thresholds)
        write_frame(root, i, rgb, gt_mask=gt)
    write_meta(root, source="synthetic", seeds={"synthetic": seed})
    masks_from_frames(root, thresholds)
    return read_meta(root)


# --------------------------------------------------------------------------- torch data set


def random_crop(
    rgb: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    rng: np.random.Generator,
    size: tuple[int, int],
    *,
    scale_range: tuple[float, float] = (1.0, 1.0),
    cable_bias: float = 0.8,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """A random, randomly rescaled crop of a (frame, mask) pair.

    The scale factor ``f`` is log-uniform in ``scale_range``; a window of ``size / f`` px is
    cut (centred near a random cable pixel with probability ``cable_bias``, else anywhere;
    kept inside the frame when it fits, zero-padded otherwise) and resized to ``size``
    (area averaging when shrinking; the mask is area-averaged and thresholded at 0.5, which
    keeps the cable's width unbiased: a lower threshold fattens thin cables by a pixel).

    Args:
        rgb: (H, W, 3) uint8 RGB frame.
        mask: (H, W) bool cable mask.
        rng: random generator.
        size: (height, width) of the crop, px.
        scale_range: (min, max) rescaling factor.
        cable_bias: probability of centring the crop on the cable.

    Returns:
        ``(rgb, mask)``: (h, w, 3) uint8 and (h, w) bool, (h, w) = ``size``.
    """
    ch, cw = int(size[0]), int(size[1])
    h, w = mask.shape
    lo, hi = scale_range
    f = float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) if hi > lo else float(lo)
    wh, ww = max(1, int(round(ch / f))), max(1, int(round(cw / f)))
    ys, xs = np.nonzero(mask)
    if len(ys) and rng.random() < cable_bias:
        k = int(rng.integers(len(ys)))
        cy = ys[k] + rng.uniform(-0.3, 0.3) * wh
        cx = xs[k] + rng.uniform(-0.3, 0.3) * ww
    else:
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
    y0 = int(round(cy - wh / 2))
    x0 = int(round(cx - ww / 2))
    y0 = min(max(y0, 0), h - wh) if wh <= h else (h - wh) // 2
    x0 = min(max(x0, 0), w - ww) if ww <= w else (w - ww) // 2
    img = np.zeros((wh, ww, 3), np.uint8)
    m = np.zeros((wh, ww), np.float32)
    sy0, sx0 = max(y0, 0), max(x0, 0)
    sy1, sx1 = min(y0 + wh, h), min(x0 + ww, w)
    img[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = rgb[sy0:sy1, sx0:sx1]
    m[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = mask[sy0:sy1, sx0:sx1]
    if (wh, ww) != (ch, cw):
        interp = cv2.INTER_AREA if wh > ch else cv2.INTER_LINEAR
        img = cv2.resize(img, (cw, ch), interpolation=interp)
        m = cv2.resize(m, (cw, ch), interpolation=interp)
    return img, m >= 0.5


class SegmentationDataset:
    """Map-style data set of (frame, colour-filter mask) pairs for ``torch.utils.data``.

    Sample ``i`` of epoch ``e`` is augmented with ``np.random.default_rng([seed, e, i])``,
    so every epoch differs and each is reproducible; call :meth:`set_epoch` before each epoch.
    Only frames that have a mask in ``masks/`` are used.

    Args:
        folder: data set folder.
        indices: frame indices to use (e.g. a train split); default all with a mask.
        image_size: (height, width) of the network input, px.
        augment: apply :func:`~cableroute.training.segmentation.augment.augment_sample`; if False,
            only resize (validation).
        seed: base seed of the augmentation.
        backgrounds: optional background images for background replacement.
        cache: keep the frames, resized to ``image_size``, in memory after the first read.
        crop: (height, width) of random training crops, px; None: whole frames. A crop is
            cut from the frame (resized to ``image_size``) after a random rescaling by a
            factor drawn log-uniformly from ``scale_range`` (factors < 1 make the cable
            thinner, as a thin cable or a farther camera would); with probability
            ``cable_bias`` it is centred near a random cable pixel. The network is fully
            convolutional, so crops make training cheap while inference stays full-frame.
        scale_range: (min, max) rescaling factor of the crops.
        cable_bias: probability that a crop is centred on the cable.
        repeats: each frame appears this many times per epoch (differently augmented).
        p_recolor, p_background: probabilities of recolouring the cable and of replacing
            the background (:func:`~cableroute.training.segmentation.augment.augment_sample`).
        p_hue: probability of rotating the cable's hue when it is not recoloured.

    Items are ``(x, y)``: x (3, h, w) float32 RGB in [0, 1], y (1, h, w) float32 in {0, 1}
    (``(h, w)`` = ``crop`` if given, else ``image_size``).
    """

    def __init__(
        self,
        folder: str | Path,
        indices: Sequence[int] | None = None,
        *,
        image_size: tuple[int, int] = (240, 320),
        augment: bool = True,
        seed: int = 0,
        backgrounds: Sequence[NDArray[np.uint8]] | None = None,
        cache: bool = True,
        crop: tuple[int, int] | None = None,
        scale_range: tuple[float, float] = (1.0, 1.0),
        cable_bias: float = 0.8,
        repeats: int = 1,
        p_recolor: float = 0.8,
        p_background: float = 0.6,
        p_hue: float = 0.0,
    ) -> None:
        self.folder = Path(folder)
        self.meta = read_meta(self.folder)
        available = set(frame_indices(self.folder, "masks")) & set(frame_indices(self.folder))
        if indices is None:
            indices = sorted(available)
        missing = sorted(set(indices) - available)
        if missing:
            raise PerceptionError(f"{self.folder}: no frame/mask pair for indices {missing[:5]}")
        if not indices:
            raise PerceptionError(f"{self.folder}: no frame/mask pairs (run masks_from_frames)")
        self.indices = [int(i) for i in indices]
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.augment = augment
        self.seed = int(seed)
        self.epoch = 0
        self.backgrounds = backgrounds
        self._cache: dict[int, tuple[NDArray[np.uint8], NDArray[np.bool_]]] | None = (
            {} if cache else None
        )
        self._pipeline = None
        self.crop = None if crop is None else (int(crop[0]), int(crop[1]))
        lo, hi = float(scale_range[0]), float(scale_range[1])
        if not 0 < lo <= hi:
            raise PerceptionError(f"scale_range must be 0 < min <= max, got {scale_range}")
        self.scale_range = (lo, hi)
        self.cable_bias = float(cable_bias)
        if repeats < 1:
            raise PerceptionError(f"repeats must be >= 1, got {repeats}")
        self.repeats = int(repeats)
        self.p_recolor = float(p_recolor)
        self.p_background = float(p_background)
        self.p_hue = float(p_hue)

    def set_epoch(self, epoch: int) -> None:
        """Select the augmentation stream of ``epoch``."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.indices) * self.repeats

    def load(self, i: int) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """Item ``i`` before augmentation, resized: (h, w, 3) uint8 RGB, (h, w) bool."""
        i = int(i) % len(self.indices)
        if self._cache is not None and i in self._cache:
            return self._cache[i]
        idx = self.indices[i]
        rgb = read_rgb(self.folder / "frames" / _name(idx))
        mask = read_mask(self.folder / "masks" / _name(idx))
        hh, ww = self.image_size
        if rgb.shape[:2] != (hh, ww):
            rgb = cv2.resize(rgb, (ww, hh), interpolation=cv2.INTER_AREA)
            mask = (
                cv2.resize(mask.astype(np.float32), (ww, hh), interpolation=cv2.INTER_AREA) >= 0.4
            )
        if self._cache is not None:
            self._cache[i] = (rgb, mask)
        return rgb, mask

    def sample(self, i: int) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """Item ``i`` of the current epoch as numpy arrays (augmented if enabled)."""
        from cableroute.training.segmentation.augment import augment_sample, build_augmentation

        rgb, mask = self.load(i)
        n = len(self.indices)
        key = [self.seed, self.epoch, self.indices[i % n]] + ([i // n] if self.repeats > 1 else [])
        rng = np.random.default_rng(key)
        if self.crop is not None:
            rgb, mask = random_crop(
                rgb, mask, rng, self.crop, scale_range=self.scale_range, cable_bias=self.cable_bias
            )
        if not self.augment:
            return rgb, mask
        out_size = self.crop or self.image_size
        if self._pipeline is None:
            self._pipeline = build_augmentation(out_size)
        return augment_sample(
            rgb,
            mask,
            rng,
            image_size=out_size,
            pipeline=self._pipeline,
            p_recolor=self.p_recolor,
            p_background=self.p_background,
            backgrounds=self.backgrounds,
            p_hue=self.p_hue,
        )

    def __getitem__(self, i: int):  # -> tuple[torch.Tensor, torch.Tensor]
        import torch

        rgb, mask = self.sample(i)
        x = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float().div_(255.0)
        y = torch.from_numpy(mask[None].astype(np.float32))
        return x, y
