"""Self-labelling of a user's recording: estimated colour thresholds, background difference."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.perception.image_io import read_mask, write_rgb
from cableroute.training.segmentation.data import (
    frame_indices,
    random_curve,
    read_meta,
    render_cable,
)
from cableroute.training.segmentation.self_label import (
    background_difference_mask,
    color_label,
    estimate_cable_color,
    median_background,
    prepare_user_frames,
)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _table(shape=(120, 160), colour=(70, 130, 60)) -> np.ndarray:
    """A green work mat (saturated: a 'dominant hue' that must be taken for the table)."""
    rng = np.random.default_rng(0)
    t = np.full((*shape, 3), colour, np.float32) + rng.normal(0, 4, (*shape, 3))
    return np.clip(t, 0, 255).astype(np.uint8)


def _recording(n: int, cable_rgb, *, table=None, radius=3.0, seed=0):
    """Frames of one cable moved around on a fixed table, with their true masks."""
    bg = _table() if table is None else table
    frames, truths = [], []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        curve = random_curve(rng, bg.shape[:2], length_px=260)
        alpha, shade = render_cable(bg.shape[:2], curve, radius)
        cable = np.asarray(cable_rgb, np.float32)[None, None] * (0.75 + 0.25 * shade[..., None])
        img = bg * (1 - alpha[..., None]) + cable * alpha[..., None]
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
        truths.append(alpha >= 0.5)
    return frames, truths, bg


def test_estimates_a_low_saturation_rope_on_a_saturated_mat() -> None:
    # the authors' rope: saturation ~106, where the red-rope default (S >= 120) sees nothing
    frames, truths, _ = _recording(12, (205, 125, 118))
    hsv = cv2.cvtColor(frames[0], cv2.COLOR_RGB2HSV)
    assert np.median(hsv[..., 1][truths[0]]) < 120
    est = estimate_cable_color(frames)
    assert len(est.thresholds) == 1 and est.thresholds[0].sat_min < 100
    assert any("background" in c.rejected for c in est.clusters)  # the green mat
    ious = [_iou(color_label(f, est.thresholds), t) for f, t in zip(frames, truths, strict=True)]
    assert np.mean(ious) > 0.7


def test_named_colour_and_several_colours() -> None:
    red, t_red, bg = _recording(6, (210, 30, 30))
    blue, t_blue, _ = _recording(6, (30, 60, 210), table=bg, seed=1)
    both = [np.where(tb[..., None], b, r) for r, b, tb in zip(red, blue, t_blue, strict=True)]
    truth = [a | b for a, b in zip(t_red, t_blue, strict=True)]
    one = estimate_cable_color(both)
    two = estimate_cable_color(both, n_colors=2)
    assert len(two.thresholds) == 2
    iou_one = np.mean(
        [_iou(color_label(f, one.thresholds), t) for f, t in zip(both, truth, strict=True)]
    )
    iou_two = np.mean(
        [_iou(color_label(f, two.thresholds), t) for f, t in zip(both, truth, strict=True)]
    )
    assert iou_two > 0.7 and iou_two > iou_one + 0.2
    named = estimate_cable_color(both, hue="blue")
    assert named.thresholds[0].hue_ranges == ((96, 132),)
    with pytest.raises(PerceptionError, match="unknown cable colour"):
        estimate_cable_color(both, hue="white")


def test_no_cable_colour_is_a_clear_error() -> None:
    with pytest.raises(PerceptionError, match="no cable colour"):
        estimate_cable_color([_table()] * 3)


def test_background_difference_is_colour_agnostic() -> None:
    grey = (np.ones((120, 160, 3)) * (150, 150, 145)).astype(np.uint8)
    frames, truths, bg = _recording(8, (30, 30, 32), table=grey)  # a black cable
    for f, t in zip(frames, truths, strict=True):
        m, thr = background_difference_mask(f, bg)
        assert _iou(m, t) > 0.7 and thr >= 12
    med = median_background(frames)
    assert np.abs(med.astype(int) - bg.astype(int)).mean() < 3  # the cable moves: median = table
    with pytest.raises(PerceptionError):
        background_difference_mask(frames[0], bg[:10])


def test_prepare_user_frames_writes_a_labelled_data_set(tmp_path) -> None:
    frames, truths, bg = _recording(5, (220, 40, 40))
    src = tmp_path / "rec"
    for i, f in enumerate(frames):
        write_rgb(src / f"shot_{i}.jpg", f)  # a user's JPEGs, any names
    rep = prepare_user_frames(src, tmp_path / "data")
    assert rep.frames == 5 and rep.labelled == 5 and rep.method == "color"
    meta = read_meta(tmp_path / "data")
    assert meta["source"] == "user-frames" and meta["labeller"]["method"] == "color"
    assert meta["names"][0] == "shot_0.jpg" and frame_indices(tmp_path / "data", "masks") == [
        0,
        1,
        2,
        3,
        4,
    ]
    assert _iou(read_mask(tmp_path / "data" / "masks" / "000000.png"), truths[0]) > 0.6
    write_rgb(tmp_path / "empty.png", bg)
    rep = prepare_user_frames(
        src, tmp_path / "bgdata", method="background", background=tmp_path / "empty.png"
    )
    assert rep.labelled == 5 and (tmp_path / "bgdata" / "background.png").is_file()
    with pytest.raises(PerceptionError, match="labelling method"):
        prepare_user_frames(src, tmp_path / "x", method="magic")


def test_net_labels_add_what_the_starting_weights_find(tmp_path) -> None:
    # a red wire (the colour filter finds it) and a green wire of the mat's own hue (it cannot)
    red, t_red, bg = _recording(4, (220, 40, 40))
    green, t_green, _ = _recording(4, (60, 150, 50), table=bg, seed=3)
    frames = [np.where(tg[..., None], g, r) for r, g, tg in zip(red, green, t_green, strict=True)]
    src = tmp_path / "rec"
    for i, f in enumerate(frames):
        write_rgb(src / f"shot_{i}.png", f)

    class GreenWireNet:  # stands in for a Segmenter that already finds the green wire
        def __init__(self) -> None:
            self.calls = 0

        def predict(self, rgb: np.ndarray) -> np.ndarray:
            self.calls += 1
            return t_green[self.calls - 1]

    plain = prepare_user_frames(src, tmp_path / "plain", cable_color="red")
    net = GreenWireNet()
    rep = prepare_user_frames(src, tmp_path / "net", cable_color="red", net=net)
    assert net.calls == 4 and "net_labels" in rep.details
    assert "net_labels" not in plain.details
    for i in range(4):
        without = read_mask(tmp_path / "plain" / "masks" / f"{i:06d}.png")
        with_net = read_mask(tmp_path / "net" / "masks" / f"{i:06d}.png")
        assert _iou(without, t_green[i]) < 0.1  # the filter misses the green wire
        assert (with_net & t_green[i]).sum() == t_green[i].sum()  # the net's pixels are kept
        assert (with_net & without).sum() == without.sum()  # and so are the filter's
