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
import math
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import is_whole_number
from cableroute.core.state_dicts import state_dict_misfit
from cableroute.perception.color_filter import (
    RED_ROPE,
    HSVThresholds,
    check_cleanup,
    color_filter_mask,
)
from cableroute.perception.edge_refine import GuidedEdges, refine_edges, refined_mask
from cableroute.perception.image_io import as_path, check_rgb, describe_array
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
    """Median width of the cable(s) in a mask, px (NaN for an empty mask, inf for a mask
    without background).

    From the distance transform on the mask's ridge (pixels that are a local maximum of the
    distance to the nearest background pixel): a ridge value ``d`` means a local diameter of
    ``2 d - 1`` pixels (the distance runs to the centre of the first background pixel).

    Args:
        mask: (H, W) bool (or any numbers: cable where non-zero; (H, W, 1) is accepted).

    Raises:
        PerceptionError: ``mask`` is not an (H, W) array of numbers, or holds NaN.
    """
    m = _check_mask(mask)
    if not m.any():
        return float("nan")
    if m.all():
        return float("inf")  # no background pixel to measure to
    d = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    ridge = (d >= cv2.dilate(d, np.ones((3, 3), np.uint8))) & (d > 0)
    return float(2.0 * np.median(d[ridge]) - 1.0)


def _check_mask(mask: Any) -> NDArray[np.uint8]:
    """``mask`` as an (H, W) uint8 array of 0 / 1 (see :func:`measure_cable_width`)."""
    if isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.ndim == 2:
        return np.asarray(mask, dtype=np.uint8)
    try:
        m = np.asarray(mask)
    except (TypeError, ValueError):
        m = None
    if m is not None and m.ndim == 3 and m.shape[2] == 1:
        m = m[..., 0]
    if m is None or m.ndim != 2 or m.dtype.kind not in "biuf":
        raise PerceptionError(f"mask must be an (H, W) bool array, got {describe_array(mask)}")
    if m.dtype.kind == "f" and np.isnan(m).any():
        raise PerceptionError("mask must be an (H, W) bool array; it holds NaN")
    return (m != 0).view(np.uint8)


def _check_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return check_rgb(rgb, "rgb")


def _check_width(value: Any, name: str = "cable_width_px") -> float | None:
    """``value`` as a positive finite width in px, or None."""
    if value is None:
        return None
    if not _is_real(value) or not (math.isfinite(value) and value > 0):
        raise PerceptionError(
            f"{name} must be a positive number of pixels (or None: unknown), got {value!r:.40}"
        )
    return float(value)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


CONSTRUCTOR_OPTIONS = ("threshold", "cable_width_px", "scales", "edges")
"""The options :meth:`Segmenter.from_bytes`, :meth:`~Segmenter.from_checkpoint` and
:meth:`~Segmenter.default` pass on to the constructor."""


def _check_option_names(options: dict[str, Any]) -> None:
    unknown = sorted(set(options) - set(CONSTRUCTOR_OPTIONS))
    if unknown:
        raise PerceptionError(
            f"unknown segmenter option{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(map(repr, unknown))}; expected {', '.join(CONSTRUCTOR_OPTIONS)}"
            " or threads"
        )


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


ARCH_RANGES: dict[str, tuple[int, int]] = {
    "in_channels": (3, 3),
    "out_channels": (1, 1),
    "base": (1, 256),
    "depth": (1, 8),
    "unshuffle": (1, 8),
    "decoder_convs": (1, 2),
}
"""Accepted values of a segmentation net's ``architecture`` fields (RGB in, one logit out)."""

MAX_CHANNELS = 4096
"""Most channels of the deepest U-Net level (``base * 2 ** depth``) a weights file may ask for."""


def _short(exc: BaseException) -> str:
    """The first line of ``exc``'s message, at most 160 characters."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = lines[0] if lines else type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _is_whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _pixel_size(value: Any, key: str, source: str) -> tuple[int, int]:
    """A (height, width) of whole pixels in [16, 4096] from a weights config."""
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(_is_whole(v) and 16 <= v <= 4096 for v in value)
    ):
        raise PerceptionError(
            f"{source}: {key}: expected [height, width], whole pixels in 16..4096, got {value!r}"
        )
    return int(value[0]), int(value[1])


def _check_options(config: dict[str, Any], source: str) -> None:
    """The weights config's ``threshold`` and ``train_cable_width_px``, when present."""
    t = config.get("threshold", 0.5)
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not 0.0 < t < 1.0:
        raise PerceptionError(f"{source}: threshold: expected a number in (0, 1), got {t!r}")
    w = config.get("train_cable_width_px", LEGACY_TRAIN_WIDTH_PX)
    if (
        not isinstance(w, (list, tuple))
        or len(w) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in w)
        or not all(math.isfinite(v) for v in w)
        or not 0.0 < w[0] <= w[1]
    ):
        raise PerceptionError(
            f"{source}: train_cable_width_px: expected [min, max] px with 0 < min <= max, got {w!r}"
        )


def _load_state(blob: bytes, source: str, what: str = "PyTorch state dict") -> Any:
    """``torch.load`` of ``blob`` (tensors and plain containers only).

    Raises:
        PerceptionError: not a PyTorch file, truncated, or of another format.
    """
    import io
    import pickle

    try:
        return torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        first = _short(exc).split(". ")[0][:100]
        raise PerceptionError(
            f"{source}: not a {what}, truncated or of another format "
            f"({type(exc).__name__}: {first})"
        ) from None


def _checked_unet(arch: Any, state: Any, source: str) -> UNet:
    """The U-Net that ``arch`` describes with ``state`` loaded, after checking both: the
    fields in :data:`ARCH_RANGES`, a dict of finite tensors of the network's names and shapes.

    Raises:
        PerceptionError: one line naming ``source`` and what is wrong.
    """
    if not isinstance(arch, dict):
        raise PerceptionError(f"{source}: architecture: expected an object, got {arch!r:.60}")
    if arch.get("name", "UNet") != "UNet":
        raise PerceptionError(f"{source}: architecture: unknown name {arch.get('name')!r:.60}")
    for key, (lo, hi) in ARCH_RANGES.items():
        if key not in arch and key not in ("base", "depth"):
            continue
        v = arch.get(key)
        if not _is_whole(v) or not lo <= v <= hi:
            raise PerceptionError(
                f"{source}: architecture.{key}: expected a whole number in {lo}..{hi}, got {v!r:.60}"
            )
    if arch["base"] * 2 ** arch["depth"] > MAX_CHANNELS:
        raise PerceptionError(
            f"{source}: architecture: base * 2**depth = {arch['base'] * 2 ** arch['depth']} "
            f"channels; at most {MAX_CHANNELS}"
        )
    model = build_unet(arch)
    misfit = state_dict_misfit(model.state_dict(), state, "the U-Net its architecture describes")
    if misfit:
        raise PerceptionError(f"{source}: {misfit}")
    model.load_state_dict(state)
    return model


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
        if not isinstance(edges, str) or edges not in EDGE_MODES:
            raise PerceptionError(f"edges must be one of {EDGE_MODES}, got {edges!r}")
        self.edges: GuidedEdges | None = GuidedEdges() if edges == "guided" else None
        self.net_threshold = float(self.config.get("threshold", 0.5))
        if threshold is None:
            threshold = self.edges.threshold if self.edges else self.net_threshold
        if not _is_real(threshold) or not 0.0 < float(threshold) < 1.0:
            raise PerceptionError(f"threshold must lie in (0, 1), got {threshold!r:.40}")
        self.threshold = float(threshold)
        if not is_whole_number(threads) or threads < 1:
            raise PerceptionError(
                f"threads must be a whole number >= 1 (at most {MAX_THREADS} are used), "
                f"got {threads!r:.40}"
            )
        n = max(1, min(int(threads), MAX_THREADS))
        if torch.get_num_threads() > n:
            torch.set_num_threads(n)
        lo, hi = self.config.get("train_cable_width_px", LEGACY_TRAIN_WIDTH_PX)
        self.train_width_range = (float(lo), float(hi))
        self.cable_width_px = _check_width(cable_width_px)
        if not isinstance(scales, str) or scales not in SCALE_MODES:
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
        _check_option_names(options)
        if not isinstance(config, dict):
            raise PerceptionError(
                f"{source}: the weights' json must be an object, got {type(config).__name__}"
            )
        if config.get("format_version") != 1:
            raise PerceptionError(
                f"{source}: unsupported weights format_version {config.get('format_version')!r}"
            )
        if not isinstance(weights, bytes | bytearray | memoryview):
            raise PerceptionError(
                f"{source}: the weights must be bytes (the .pt file's), "
                f"got {type(weights).__name__}"
            )
        want = config.get("sha256")
        if want is not None and _sha256(weights) != want:
            raise PerceptionError(
                f"{source}: SHA-256 of the weights does not match the one in its json"
            )
        model = _checked_unet(config.get("architecture"), _load_state(weights, source), source)
        size = _pixel_size(config.get("input_size"), "input_size", source)
        _check_options(config, source)
        return cls(model, size, config=config, threads=threads, **options)

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, threads: int = 1, **options: Any) -> Segmenter:
        """Load exported weights (``x.pt`` + ``x.json``, either path) or a training checkpoint.

        A training checkpoint (``checkpoints/epoch_NNN.pt`` of
        :func:`~cableroute.training.segmentation.train.train_segmentation`) carries its own config.

        Raises:
            PerceptionError: missing or unreadable files, or a SHA-256 mismatch.
        """
        _check_option_names(options)
        p = as_path(path, "segmentation weights path")
        if p.suffix == ".json":
            p = p.with_suffix(".pt")
        if not p.is_file():
            raise PerceptionError(f"segmentation weights {p} not found")
        cpath = p.with_suffix(".json")
        try:
            blob = p.read_bytes()
            text = cpath.read_text(encoding="utf-8") if cpath.is_file() else None
        except (OSError, UnicodeDecodeError) as exc:
            raise PerceptionError(f"cannot read {cpath}: {_short(exc)}") from None
        if text is not None:
            try:
                config = json.loads(text)
            except (json.JSONDecodeError, RecursionError) as exc:
                raise PerceptionError(f"{cpath}: invalid JSON ({_short(exc)})") from None
            return cls.from_bytes(blob, config, source=str(p), threads=threads, **options)
        ck = _load_state(blob, str(p), what="weights or training checkpoint")
        if not (isinstance(ck, dict) and "model" in ck and "arch" in ck and "config" in ck):
            raise PerceptionError(
                f"{p}: neither exported weights with a .json nor a training checkpoint"
            )
        config, extra = ck["config"], ck.get("weights_extra", {})
        if not isinstance(config, dict) or not isinstance(extra, dict):
            raise PerceptionError(f"{p}: the checkpoint's config is not an object")
        model = _checked_unet(ck["arch"], ck["model"], str(p))
        size = _pixel_size(config.get("image_size"), "config.image_size", str(p))
        merged = {**extra, "checkpoint": str(p), **config}
        _check_options(merged, str(p))
        return cls(model, size, config=merged, threads=threads, **options)

    @classmethod
    def default(cls, *, threads: int = 1, **options: Any) -> Segmenter:
        """The shipped weights ``cableroute/weights/unet_seg.pt`` (+ ``.json``), hash-checked.

        Raises:
            PerceptionError: the weights are not shipped with this installation, or their
                hash does not match.
        """
        _check_option_names(options)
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
        if not (
            isinstance(shape, tuple | list)
            and len(shape) >= 2
            and all(is_whole_number(v) and v > 0 for v in shape[:2])
        ):
            raise PerceptionError(f"shape must be a frame's (H, W, ...), got {shape!r:.40}")
        h, w = int(shape[0]), int(shape[1])
        cable_width_px = _check_width(cable_width_px)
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
        cable_width_px = _check_width(cable_width_px)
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
        a = _check_rgb(rgb)
        z, s = self._logits(a, cable_width_px)
        if self.edges is not None:
            return refine_edges(a, z, self.edges.at_scale(s))
        return (1.0 / (1.0 + np.exp(-np.clip(z, -60, 60)))).astype(np.float32)

    def predict(
        self, rgb: NDArray[np.uint8], *, cable_width_px: float | None = None
    ) -> NDArray[np.bool_]:
        """Cable mask of an (H, W, 3) uint8 RGB frame: (H, W) bool.

        ``predict_proba(rgb) > threshold``, computed more cheaply.
        """
        a = _check_rgb(rgb)
        z, s = self._logits(a, cable_width_px)
        if self.edges is not None:
            edges = replace(self.edges.at_scale(s), threshold=self.threshold)
            return refined_mask(a, z, edges)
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
        if not isinstance(thresholds, HSVThresholds):
            raise PerceptionError(
                f"thresholds must be HSVThresholds (HSVThresholds.from_dict for a dict), "
                f"got {type(thresholds).__name__}"
            )
        check_cleanup(open_px, min_area)
        self.thresholds = thresholds
        self.open_px = open_px
        self.min_area = min_area

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Cable mask of an (H, W, 3) uint8 RGB frame: (H, W) bool."""
        return color_filter_mask(rgb, self.thresholds, open_px=self.open_px, min_area=self.min_area)

    def predict_proba(self, rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
        """The mask as float32 0 / 1 (a filter has no graded confidence)."""
        return self.predict(rgb).astype(np.float32)
