"""Edge refinement: the guided filter snaps a coarse cable mask to the frame's colour edges."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.perception.edge_refine import (
    GuidedEdges,
    guided_filter,
    refine_edges,
    refined_mask,
)


def _scene(width: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """A lime cable on a noisy grey table and its true mask."""
    rng = np.random.default_rng(0)
    rgb = np.clip(rng.normal(120, 6, (120, 160, 3)), 0, 255).astype(np.uint8)
    truth = np.zeros((120, 160), np.uint8)
    cv2.polylines(truth, [np.array([[10, 20], [80, 95], [150, 30]], np.int32)], False, 1, width)
    rgb[truth > 0] = (150, 210, 60)
    return rgb, truth.astype(bool)


def _logits(mask: np.ndarray) -> np.ndarray:
    """Confident logits of a mask, blurred at the edge as the net's are."""
    z = np.where(mask, 6.0, -6.0).astype(np.float32)
    return cv2.GaussianBlur(z, (5, 5), 1.5)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


@pytest.mark.parametrize(("change", "px"), [("narrow", 2), ("wide", 1)])
def test_a_coarse_mask_is_snapped_to_the_cable_edge(change: str, px: int) -> None:
    rgb, truth = _scene()
    k = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    op = cv2.erode if change == "narrow" else cv2.dilate
    coarse = op(truth.astype(np.uint8), k).astype(bool)  # px too narrow / wide on each side
    z = _logits(coarse)
    before = _iou(z > 0, truth)
    after = _iou(refined_mask(rgb, z), truth)
    assert before < 0.8
    assert after > 0.9
    assert np.array_equal(refined_mask(rgb, z), refine_edges(rgb, z) > GuidedEdges().threshold)


def test_nothing_to_refine_returns_the_net_probabilities() -> None:
    rgb, truth = _scene()
    empty = np.full(truth.shape, -10.0, np.float32)
    np.testing.assert_allclose(refine_edges(rgb, empty), 1 / (1 + np.exp(10.0)), rtol=1e-5)
    assert not refined_mask(rgb, empty).any()
    flat = np.full_like(rgb, 128)  # a "cable" with its surroundings' colour: no axis to use
    z = _logits(truth)
    np.testing.assert_allclose(refine_edges(flat, z), 1 / (1 + np.exp(-z)), atol=1e-6)
    assert np.array_equal(refined_mask(flat, z), z > np.log(0.35 / 0.65))


def test_guided_filter_keeps_an_edge_of_its_own_guide() -> None:
    step = np.zeros((40, 40), np.float32)
    step[:, 20:] = 1.0
    for s in (1, 2):
        out = guided_filter(step, step, 4, 1e-4, s)
        assert np.abs(out - step).max() < 0.1
    # a flat guide gives no edge to follow: the output is a (double) box blur
    blurred = guided_filter(np.ones_like(step), step, 2, 1e-3)
    assert 0.1 < blurred[20, 19] < 0.5 < blurred[20, 20] < 0.9


def test_bad_parameters_and_shapes_are_refused() -> None:
    rgb, truth = _scene()
    with pytest.raises(PerceptionError, match="differ"):
        refine_edges(rgb, np.zeros((10, 10), np.float32))
    for bad in (dict(radius=0), dict(eps=0.0), dict(threshold=1.0), dict(subsample=0)):
        with pytest.raises(PerceptionError):
            GuidedEdges(**bad)


def test_lengths_follow_the_net_input_scale() -> None:
    p = GuidedEdges(radius=4, ring_px=4, subsample=2)
    assert p.at_scale(1.0) == p
    big = p.at_scale(0.5)  # a 1280 px frame halved for the net: its cells span 8 frame px
    assert (big.radius, big.ring_px, big.subsample) == (8, 8, 4)
    small = p.at_scale(4.0)  # a 160 px frame enlarged 4 times
    assert (small.radius, small.ring_px, small.subsample) == (1, 1, 1)
    with pytest.raises(PerceptionError):
        p.at_scale(0.0)
