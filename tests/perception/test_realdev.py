"""The shipped weights on real photos: a 10-image subset of the development set, with a floor.

The development set lives outside the project (``../shared/realdev`` from the repository
root, see its README); where it is absent these tests skip. The floor sits well below what
the shipped weights measure on these images (docs/decisions.md, "Segmentation on real
photos"), so it catches a broken loader, scale or weights file, not noise.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cableroute.evaluation.seg_metrics import mask_counts, pooled
from cableroute.perception.image_io import find_mask, read_mask, read_rgb
from cableroute.perception.segmenter import Segmenter

REALDEV = Path(__file__).resolve().parents[2].parent / "shared" / "realdev"

CI_SUBSET = (
    "bwh_b2_0.jpg",
    "bwh_b2_14.jpg",
    "bwh_b3_5.jpg",
    "bwh_b4_9.jpg",
    "labd_LABD_10.jpg",
    "labd_LABD_20.jpg",
    "labd_LABD_6.jpg",
    "sbhc_S1_img0.jpg",
    "sbhc_S2_img49.jpg",
    "sbhc_S3_img28.jpg",
)
"""Ten images: four wire harnesses, three cabinet scenes, three rope scenes."""

POOLED_IOU_FLOOR = 0.6
"""The shipped weights measure 0.739 pooled on these ten images with their refined edges
(2026-12-24; all 140: 0.798; their own edges: 0.724 and 0.780); the first shipped net, with
today's inference, about 0.5."""
PER_SOURCE_IOU_FLOOR = 0.35
"""Measured 2026-12-24: bwh 0.770, labd 0.500, sbhc 0.880."""


def realdev_or_skip(root: Path = REALDEV) -> Path:
    """The development set's folder, or a clean skip where it is absent."""
    if not ((root / "images").is_dir() and (root / "masks").is_dir()):
        pytest.skip(f"development set not found at {root}")
    return root


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def test_shipped_weights_on_the_ci_subset() -> None:
    root = realdev_or_skip()
    seg = Segmenter.default()
    per_source: dict[str, list] = {}
    for name in CI_SUBSET:
        img = root / "images" / name
        m = find_mask(root / "masks", img)
        assert m is not None, f"{name} has no mask"
        c = mask_counts(seg.predict(read_rgb(img)), read_mask(m))
        per_source.setdefault(name.split("_")[0], []).append(c)
    total = pooled(c for cs in per_source.values() for c in cs)
    assert total.iou >= POOLED_IOU_FLOOR, f"pooled IoU {total.iou:.3f}"
    for src, cs in per_source.items():
        assert pooled(cs).iou >= PER_SOURCE_IOU_FLOOR, f"{src}: IoU {pooled(cs).iou:.3f}"


def test_absent_development_set_skips_cleanly(tmp_path) -> None:
    with pytest.raises(pytest.skip.Exception, match="not found"):
        realdev_or_skip(tmp_path / "realdev")
    (tmp_path / "realdev" / "images").mkdir(parents=True)  # half a copy is absent too
    with pytest.raises(pytest.skip.Exception):
        realdev_or_skip(tmp_path / "realdev")
