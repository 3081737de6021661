"""Segmenter inference: aspect ratio kept, scale from the expected cable width, two-scale auto."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from cableroute.core.errors import PerceptionError
from cableroute.perception.segmenter import Segmenter, measure_cable_width
from cableroute.perception.unet import UNet


@pytest.mark.parametrize("thickness", [3, 9, 21])
def test_measure_cable_width_of_drawn_lines(thickness: int) -> None:
    m = np.zeros((200, 300), np.uint8)
    cv2.polylines(m, [np.array([[20, 30], [150, 170], [280, 40]], np.int32)], False, 1, thickness)
    assert measure_cable_width(m.astype(bool)) == pytest.approx(thickness, rel=0.25, abs=1.0)
    assert np.isnan(measure_cable_width(np.zeros((5, 5), bool)))


class _Recorder(torch.nn.Module):
    """Stands in for the net: records input sizes; 'cable' is where the red channel is high."""

    r = 2

    unshuffle = r

    def __init__(self) -> None:
        super().__init__()
        self.shapes: list[tuple[int, int]] = []
        self.head = torch.nn.Conv2d(self.r**2, self.r**2, 1)  # passes the features through
        torch.nn.init.eye_(self.head.weight[:, :, 0, 0])
        torch.nn.init.zeros_(self.head.bias)

    def features(self, cells: torch.Tensor) -> torch.Tensor:
        r = self.r
        self.shapes.append((int(cells.shape[-2]) * r, int(cells.shape[-1]) * r))
        return cells[:, 0::3] * 20.0  # "ijc" cells: the red sub-pixels, > 0 where red


def _segmenter(size=(48, 64), **kw) -> tuple[Segmenter, _Recorder]:
    model = UNet(base=4, depth=2, unshuffle=2)
    seg = Segmenter(model, size, config={"train_cable_width_px": [2.0, 8.0]}, **kw)
    rec = _Recorder()
    seg._net = rec
    return seg, rec


def _frame(h: int, w: int, width: int) -> np.ndarray:
    rgb = np.zeros((h, w, 3), np.uint8)
    cv2.line(rgb, (5, h // 3), (w - 5, 2 * h // 3), (255, 0, 0), width)
    return rgb


def test_aspect_ratio_is_kept_and_input_padded_to_the_stride() -> None:
    seg, rec = _segmenter(scales="single")
    assert seg.stride == 8
    rgb = _frame(201, 97, 4)  # portrait, odd sizes
    mask = seg.predict(rgb)
    assert mask.shape == (201, 97) and mask.dtype == bool
    (h, w), s = rec.shapes[0], seg.input_scale(rgb.shape)
    assert s == pytest.approx(64 / 201)  # the long side becomes the net's long side
    assert h % 8 == 0 and w % 8 == 0
    assert abs(round(201 * s) - 64) <= 1 and abs(round(97 * s) - 31) <= 1
    assert h - round(201 * s) < 8 and w - round(97 * s) < 8  # padding only, no stretching
    assert mask[67, 5:90].any()  # the line is found where it is


def test_scale_follows_the_expected_cable_width() -> None:
    seg, rec = _segmenter(scales="single")
    rgb = _frame(240, 320, 20)
    # the net sees best sqrt(2 * 8) = 4 px: a 20 px cable is shrunk 5 times
    assert seg.train_width_px == pytest.approx(4.0)
    assert seg.input_scale(rgb.shape, 20.0) == pytest.approx(0.2)
    seg.predict(rgb, cable_width_px=20.0)
    assert rec.shapes[-1] == (48, 64)
    fixed, _ = _segmenter(scales="single", cable_width_px=10.0)
    assert fixed.input_scale(rgb.shape) == pytest.approx(0.4)
    # clipped so the scaled frame keeps a 64 px long side at least
    assert seg.input_scale(rgb.shape, 500.0) == pytest.approx(64 / 320)
    with pytest.raises(PerceptionError):
        _segmenter(cable_width_px=-1.0)
    with pytest.raises(PerceptionError):
        _segmenter(scales="many")


def test_auto_rescales_when_the_cable_is_wider_than_trained() -> None:
    seg, rec = _segmenter(size=(96, 128), scales="auto")
    seg.predict(_frame(240, 320, 4))  # 4 px * 0.4 = 1.6 px at the net: one pass
    assert rec.shapes == [(96, 128)]
    rec.shapes.clear()
    seg.predict(_frame(240, 320, 100))  # 40 px at the net, trained up to 8: a second pass
    assert len(rec.shapes) == 2 and rec.shapes[1][1] < rec.shapes[0][1]
    rec.shapes.clear()
    seg.predict(_frame(240, 320, 100), cable_width_px=100.0)  # told the width: one pass
    assert len(rec.shapes) == 1


def test_folded_inference_net_matches_the_model() -> None:
    torch.manual_seed(0)
    model = UNet(base=4, depth=2, unshuffle=2)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    seg = Segmenter(model, (48, 64), scales="single")
    rgb = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    x = torch.from_numpy(rgb.transpose(2, 0, 1).copy()).float()[None] / 255.0
    with torch.inference_mode():
        want = model.eval()(x)[0, 0].numpy()
    np.testing.assert_allclose(seg.predict_logits(rgb), want, atol=1e-4)


def test_edges_mode_sets_the_threshold_and_is_validated() -> None:
    guided, _ = _segmenter(scales="single", edges="guided")
    raw, _ = _segmenter(scales="single")  # weights whose json names no edges: the net's own
    assert guided.edges is not None and raw.edges is None
    assert guided.threshold == pytest.approx(0.35) and raw.threshold == pytest.approx(0.5)
    model = UNet(base=4, depth=2, unshuffle=2)
    assert Segmenter(model, (48, 64), config={"edges": "guided"}).edges is not None
    assert Segmenter(model, (48, 64), config={"edges": "guided"}, edges="none").edges is None
    assert Segmenter.default().edges is not None  # the shipped weights ask for them
    assert _segmenter(threshold=0.6)[0].threshold == pytest.approx(0.6)
    rgb = _frame(96, 128, 5)
    for seg in (guided, raw):
        np.testing.assert_array_equal(seg.predict(rgb), seg.predict_proba(rgb) > seg.threshold)
    with pytest.raises(PerceptionError, match="edges"):
        _segmenter(edges="sharp")
    with pytest.raises(PerceptionError, match="threshold"):
        _segmenter(threshold=1.5)
