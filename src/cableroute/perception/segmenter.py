"""Cable segmenters with one interface: the trained U-Net and the colour-filter baseline.

Both take an (H, W, 3) uint8 RGB frame and return an (H, W) bool cable mask (``predict``) or
per-pixel probabilities (``predict_proba``).

The U-Net is fully convolutional. A frame is scaled, keeping its aspect ratio, by one factor
(:meth:`Segmenter.input_scale`): by default so that its long side is the long side of the
net's ``input_size`` (640 px for the shipped weights), or, when the expected cable width in
the frame is given (``cable_width_px``), so that the cable appears at the width the net was
trained around. The scaled frame is padded (reflected) to a multiple of the net's stride,
and the logits are cropped and resized back to the frame. With ``scales="auto"`` (default)
the cable width is measured on the first pass's mask and, if it is far outside the widths
the net was trained on, the frame is segmented again at the scale that fits. With
``edges="guided"`` (the shipped weights' choice, from their json's ``edges``) the probabilities
are then refined by a guided filter on the cable's colour axis
(:mod:`cableroute.perception.edge_refine`), and thresholded at its own threshold.

Inference runs on a copy of the net with its batch norms folded into the convolutions,
its first convolution taking pixel-major cells (cheaper to build), in channels-last memory
layout (faster on CPUs).

torch is imported by this module only (not by ``cableroute`` or ``cableroute.perception``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.perception.color_filter import RED_ROPE, HSVThresholds, color_filter_mask
from cableroute.perception.edge_refine import GuidedEdges, refine_edges, refined_mask
from cableroute.perception.unet import (
    UNet,
    build_unet,
    cell_logits_to_image,
    fold_batchnorm,
    image_to_cells,
    pixel_major_stem,
)

WEIGHTS_PACKAGE = "cableroute"
WEIGHTS_SUBDIR = "weights"
WEIGHTS_STEM = "unet_seg"
MAX_THREADS = 2

LEGACY_TRAIN_WIDTH_PX = (3.0, 8.0)
"""Cable widths (px at the net input) of weights whose json records none: the simulated
640x480 renders the first shipped net was trained on."""

SCALE_MODES = ("auto", "single")
"""``auto``: rescale and rerun when the measured cable width is off; ``single``: one pass."""

EDGE_MODES = ("guided", "none")
"""``guided``: refine the net's edges (:func:`~cableroute.perception.edge_refine.refine_edges`);
``none``: the net's probabilities as they are."""


def measure_cable_width(mask: NDArray[np.bool_]) -> float:
    """Median width of the cable(s) in a mask, px (NaN for an empty mask).

    From the distance transform on the mask's ridge (pixels that are a local maximum of the
    distance to the nearest background pixel): a ridge value ``d`` means a local diameter of
    ``2 d - 1`` pixels (the distance runs to the centre of the first background pixel).
    """
    m = np.asarray(mask, dtype=np.uint8)
    if not m.any():
        return float("nan")
    d = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    ridge = (d >= cv2.dilate(d, np.ones((3, 3), np.uint8))) & (d > 0)
    return float(2.0 * np.median(d[ridge]) - 1.0)


def _check_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape:
        raise PerceptionError(f"expected an (H, W, 3) uint8 RGB image, got {a.dtype} {a.shape}")
    return a


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Segmenter:
    """The U-Net cable segmenter.

    Args:
        model: a :class:`~cableroute.perception.unet.UNet` (put in eval mode here).
        input_size: (height, width) of the net's training frames, px; a frame is scaled so
            that its long side is ``max(input_size)`` unless ``cable_width_px`` is given.
        threshold: probability above which a pixel is cable (None: the refinement's
            threshold with ``edges="guided"``, else the weights' own, ``config["threshold"]``).
        config: the json config the weights came with (its ``threshold`` is the net's own,
            used on unrefined probabilities).
        threads: torch intra-op threads, capped at 2; only ever lowers the process-wide
            setting. Default 1: perception shares the CPU with the simulator and planner,
            and on a busy 2-core machine 2 threads ran several times slower than 1.
        cable_width_px: expected cable width in the frames, px (None: unknown). The frame is
            then scaled so that the cable appears ``train_width_px`` wide to the net.
        scales: ``"auto"`` or ``"single"`` (see :data:`SCALE_MODES` and the module docstring).
        edges: ``"guided"`` or ``"none"`` (see :data:`EDGE_MODES`); None: the weights' json
            says (``config["edges"]``), else ``"none"``. The refinement's parameters were
            chosen for the shipped net; a net fine-tuned on its own labels can already have the
            right width (docs/perception.md, "Own-frames recipe").
    """

    def __init__(
        self,
        model: UNet,
        input_size: tuple[int, int],
        *,
        threshold: float | None = None,
        config: dict[str, Any] | None = None,
        threads: int = 1,
        cable_width_px: float | None = None,
        scales: str = "auto",
        edges: str | None = None,
    ) -> None:
        self.model = model.eval()
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.config = dict(config or {})
        if edges is None:
            edges = str(self.config.get("edges", "none"))
        if edges not in EDGE_MODES:
            raise PerceptionError(f"edges must be one of {EDGE_MODES}, got {edges!r}")
        self.edges: GuidedEdges | None = GuidedEdges() if edges == "guided" else None
        self.net_threshold = float(self.config.get("threshold", 0.5))
        if threshold is None:
            threshold = self.edges.threshold if self.edges else self.net_threshold
        if not 0.0 < float(threshold) < 1.0:
            raise PerceptionError(f"threshold must lie in (0, 1), got {threshold}")
        self.threshold = float(threshold)
        n = max(1, min(int(threads), MAX_THREADS))
        if torch.get_num_threads() > n:
            torch.set_num_threads(n)
        lo, hi = self.config.get("train_cable_width_px", LEGACY_TRAIN_WIDTH_PX)
        self.train_width_range = (float(lo), float(hi))
        self.cable_width_px = None if cable_width_px is None else float(cable_width_px)
        if self.cable_width_px is not None and not self.cable_width_px > 0:
            raise PerceptionError(f"cable_width_px must be positive, got {cable_width_px}")
        if scales not in SCALE_MODES:
            raise PerceptionError(f"scales must be one of {SCALE_MODES}, got {scales!r}")
        self.scales = scales
        self.stride = int(model.unshuffle) * 2 ** int(model.depth)
        net = pixel_major_stem(fold_batchnorm(self.model))
        self._net = net.to(memory_format=torch.channels_last)

    @property
    def train_width_px(self) -> float:
        """The cable width the net sees best, px at its input (geometric mean of its range)."""
        lo, hi = self.train_width_range
        return float(np.sqrt(lo * hi))

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_bytes(
        cls,
        weights: bytes,
        config: dict[str, Any],
        *,
        source: str = "<bytes>",
        threads: int = 1,
        **options: Any,
    ) -> Segmenter:
        """Build from the bytes of a ``.pt`` state dict and its parsed json config.

        The SHA-256 recorded in the config (``sha256``), if any, must match ``weights``.
        ``options`` go to the constructor (``cable_width_px``, ``scales``, ``edges``,
        ``threshold``).
        """
        import io

        if config.get("format_version") != 1:
            raise PerceptionError(
                f"{source}: unsupported weights format_version {config.get('format_version')!r}"
            )
        want = config.get("sha256")
        if want is not None and _sha256(weights) != want:
            raise PerceptionError(
                f"{source}: SHA-256 of the weights does not match the one in its json"
            )
        try:
            model = build_unet(config["architecture"])
            state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
            model.load_state_dict(state)
            size = config["input_size"]
        except (KeyError, ValueError, RuntimeError) as exc:
            raise PerceptionError(f"{source}: cannot load segmentation weights: {exc}") from exc
        return cls(
            model,
            (int(size[0]), int(size[1])),
            config=config,
            threads=threads,
            **options,
        )

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, threads: int = 1, **options: Any) -> Segmenter:
        """Load exported weights (``x.pt`` + ``x.json``, either path) or a training checkpoint.

        A training checkpoint (``checkpoints/epoch_NNN.pt`` of
        :func:`~cableroute.training.segmentation.train.train_segmentation`) carries its own config.

        Raises:
            PerceptionError: missing or unreadable files, or a SHA-256 mismatch.
        """
        p = Path(path)
        if p.suffix == ".json":
            p = p.with_suffix(".pt")
        if not p.is_file():
            raise PerceptionError(f"segmentation weights {p} not found")
        cpath = p.with_suffix(".json")
        if cpath.is_file():
            try:
                config = json.loads(cpath.read_text())
            except json.JSONDecodeError as exc:
                raise PerceptionError(f"{cpath}: invalid JSON ({exc})") from exc
            return cls.from_bytes(p.read_bytes(), config, source=str(p), threads=threads, **options)
        try:
            ck = torch.load(p, map_location="cpu", weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any unpickling failure is a bad file
            raise PerceptionError(f"cannot read {p}: {exc}") from exc
        if not (isinstance(ck, dict) and "model" in ck and "arch" in ck and "config" in ck):
            raise PerceptionError(
                f"{p}: neither exported weights with a .json nor a training checkpoint"
            )
        model = build_unet(ck["arch"])
        model.load_state_dict(ck["model"])
        size = ck["config"]["image_size"]
        extra = ck.get("weights_extra", {})
        return cls(
            model,
            (int(size[0]), int(size[1])),
            config={**extra, "checkpoint": str(p), **ck["config"]},
            threads=threads,
            **options,
        )

    @classmethod
    def default(cls, *, threads: int = 1, **options: Any) -> Segmenter:
        """The shipped weights ``cableroute/weights/unet_seg.pt`` (+ ``.json``), hash-checked.

        Raises:
            PerceptionError: the weights are not shipped with this installation, or their
                hash does not match.
        """
        return load_packaged(
            WEIGHTS_PACKAGE, f"{WEIGHTS_SUBDIR}/{WEIGHTS_STEM}", threads=threads, **options
        )

    # ------------------------------------------------------------------ inference

    def input_scale(self, shape: tuple[int, ...], cable_width_px: float | None = None) -> float:
        """Factor from frame pixels to net-input pixels for a frame of ``shape`` (H, W, ...).

        ``train_width_px / cable_width_px`` when the cable width is known (argument, else the
        constructor's), otherwise ``max(input_size) / max(H, W)``; the scaled frame's long
        side is kept within 64 px .. 4 x ``max(input_size)``.
        """
        h, w = int(shape[0]), int(shape[1])
        width = cable_width_px if cable_width_px is not None else self.cable_width_px
        long_side = max(self.input_size)
        s = self.train_width_px / width if width else long_side / max(h, w)
        return float(np.clip(s, 64.0 / max(h, w), 4.0 * long_side / max(h, w)))

    def _logits_at(self, a: NDArray[np.uint8], scale: float) -> NDArray[np.float32]:
        """(H, W) logits of frame ``a`` segmented at ``scale`` (aspect ratio kept)."""
        h, w = a.shape[:2]
        sh, sw = max(1, int(round(h * scale))), max(1, int(round(w * scale)))
        if (sh, sw) == (h, w):
            small = a
        else:
            interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
            small = cv2.resize(a, (sw, sh), interpolation=interp)
        k = self.stride
        ph, pw = -sh % k, -sw % k
        if ph or pw:
            small = cv2.copyMakeBorder(small, 0, ph, 0, pw, cv2.BORDER_REFLECT_101)
        x = image_to_cells(np.ascontiguousarray(small), self.model.unshuffle, "ijc")
        with torch.inference_mode():
            z = cell_logits_to_image(self._net, self._net.features(x))[:sh, :sw]
        if (sh, sw) != (h, w):
            z = cv2.resize(z, (w, h), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(z, dtype=np.float32)

    def predict_logits(
        self, rgb: NDArray[np.uint8], *, cable_width_px: float | None = None
    ) -> NDArray[np.float32]:
        """(H, W) float32 logits at the frame's resolution.

        Args:
            rgb: (H, W, 3) uint8 RGB frame.
            cable_width_px: expected cable width in this frame, px (overrides the
                constructor's; None: as constructed).
        """
        return self._logits(rgb, cable_width_px)[0]

    def _logits(
        self, rgb: NDArray[np.uint8], cable_width_px: float | None
    ) -> tuple[NDArray[np.float32], float]:
        """Logits (:meth:`predict_logits`) and the scale of the pass they come from."""
        a = _check_rgb(rgb)
        h, w = a.shape[:2]
        width = cable_width_px if cable_width_px is not None else self.cable_width_px
        s = self.input_scale(a.shape, width)
        z = self._logits_at(a, s)
        if self.scales == "auto" and width is None:
            t = float(np.log(self.net_threshold / (1.0 - self.net_threshold)))
            lo, hi = self.train_width_range
            # only "wider than trained?" matters: measure on a mask reduced to ~hi/6 px per px
            f = max(1, int(hi / s / 6.0))
            m = z > t
            if f > 1:
                m = (
                    cv2.resize(
                        m.astype(np.uint8) * 255,
                        (w // f or 1, h // f or 1),
                        interpolation=cv2.INTER_AREA,
                    )
                    > 127
                )
            measured = measure_cable_width(m) * f * s  # at the net input
            if np.isfinite(measured) and measured > hi:
                # a cable wider than the net was trained on: its middle is missed, so the
                # measured width is a lower bound; segment again with it at the net's width
                s2 = self.input_scale(a.shape, measured / s)
                if s2 < 0.9 * s:
                    z = np.maximum(z, self._logits_at(a, s2))
                    s = s2  # the wide cable's edges are the second pass's
        return z, s

    def predict_proba(
        self, rgb: NDArray[np.uint8], *, cable_width_px: float | None = None
    ) -> NDArray[np.float32]:
        """Cable probability per pixel (edges refined with ``edges="guided"``).

        Args:
            rgb: (H, W, 3) uint8 RGB frame.
            cable_width_px: expected cable width, px (see :meth:`predict_logits`).

        Returns:
            (H, W) float32 in [0, 1].
        """
        z, s = self._logits(rgb, cable_width_px)
        if self.edges is not None:
            return refine_edges(rgb, z, self.edges.at_scale(s))
        return (1.0 / (1.0 + np.exp(-np.clip(z, -60, 60)))).astype(np.float32)

    def predict(
        self, rgb: NDArray[np.uint8], *, cable_width_px: float | None = None
    ) -> NDArray[np.bool_]:
        """Cable mask of an (H, W, 3) uint8 RGB frame: (H, W) bool.

        ``predict_proba(rgb) > threshold``, computed more cheaply.
        """
        z, s = self._logits(rgb, cable_width_px)
        if self.edges is not None:
            edges = replace(self.edges.at_scale(s), threshold=self.threshold)
            return refined_mask(rgb, z, edges)
        t = float(np.log(self.threshold / (1.0 - self.threshold)))
        return z > t


def load_packaged(package: str, stem: str, *, threads: int = 1, **options: Any) -> Segmenter:
    """Load ``<stem>.pt`` + ``<stem>.json`` shipped inside ``package`` (importlib.resources).

    Raises:
        PerceptionError: either file is missing, or the hash does not match.
    """
    root = resources.files(package)
    wres, cres = root.joinpath(f"{stem}.pt"), root.joinpath(f"{stem}.json")
    if not (wres.is_file() and cres.is_file()):
        raise PerceptionError(
            f"no shipped segmentation weights ({package}/{stem}.pt and .json); train them with "
            "cableroute.training.segmentation.train.train_segmentation and copy unet_seg.pt/.json there, "
            "or use Segmenter.from_checkpoint(path) or ColorFilterSegmenter"
        )
    try:
        config = json.loads(cres.read_text())
    except json.JSONDecodeError as exc:
        raise PerceptionError(f"{package}/{stem}.json: invalid JSON ({exc})") from exc
    if "sha256" not in config:
        raise PerceptionError(f"{package}/{stem}.json records no sha256 of the weights")
    return Segmenter.from_bytes(
        wres.read_bytes(), config, source=f"{package}/{stem}.pt", threads=threads, **options
    )


class ColorFilterSegmenter:
    """The colour-filter baseline with the :class:`Segmenter` interface.

    Args:
        thresholds: HSV bounds of the cable colour (default: the red rope).
        open_px, min_area: cleanup parameters of
            :func:`~cableroute.perception.color_filter.color_filter_mask`.
    """

    def __init__(
        self, thresholds: HSVThresholds = RED_ROPE, *, open_px: int = 3, min_area: int = 40
    ) -> None:
        self.thresholds = thresholds
        self.open_px = open_px
        self.min_area = min_area

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Cable mask of an (H, W, 3) uint8 RGB frame: (H, W) bool."""
        return color_filter_mask(rgb, self.thresholds, open_px=self.open_px, min_area=self.min_area)

    def predict_proba(self, rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
        """The mask as float32 0 / 1 (a filter has no graded confidence)."""
        return self.predict(rgb).astype(np.float32)
