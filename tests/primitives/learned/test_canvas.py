"""The synthesized canvas: pixel mapping, channels on the right pixels, mirror consistency."""

from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import PrimitiveError
from cableroute.primitives.learned.canvas import (
    CHANNELS,
    SIDE_OFFSET,
    pixel_size,
    pixel_to_table,
    render_canvas_arrays,
    table_to_pixel,
)

SIZE, EXTENT = 64, 1.0
PX = pixel_size(SIZE, EXTENT)


def _row_y(row: int) -> float:
    return float(pixel_to_table([row, 0], SIZE, EXTENT)[1])


def test_pixel_mapping_corners_and_roundtrip():
    assert np.allclose(table_to_pixel([-0.5 + PX / 2, 0.5 - PX / 2]), [0.0, 0.0])
    assert np.allclose(table_to_pixel([0.5 - PX / 2, -0.5 + PX / 2]), [63.0, 63.0])
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, size=(20, 2))
    assert np.allclose(pixel_to_table(table_to_pixel(pts)), pts)
    # mirror x -> -x is col -> size - 1 - col
    rc = table_to_pixel([0.123, 0.2])
    assert np.isclose(table_to_pixel([-0.123, 0.2])[1], SIZE - 1 - rc[1])


def _straight_case(sign: int = -1):
    y = _row_y(20)
    nodes = np.c_[np.linspace(-0.3, 0.3, 50), np.full(50, y), np.zeros(50)]
    fixtures = np.array([[PX / 2, y + 0.05], [0.2, y - 0.06]])
    return nodes, fixtures, sign


def test_cable_and_direction_channels():
    nodes, fx, sign = _straight_case()
    c = render_canvas_arrays(nodes, fx, 0, sign, "cross")
    assert c.shape == (len(CHANNELS), SIZE, SIZE) and c.dtype == np.float32
    rows, cols = np.nonzero(c[0])
    assert set(rows.tolist()) == {20}
    lo, hi = np.rint(table_to_pixel([[-0.3, 0], [0.3, 0]])[:, 1]).astype(int)
    assert cols.min() == lo and cols.max() == hi
    arc = c[1, 20, lo : hi + 1]
    assert arc[0] == pytest.approx(1.0) and np.all(np.diff(arc) < 0)  # fixed end on the left


def test_fixture_target_side_holder_kind():
    nodes, fx, sign = _straight_case(sign=-1)
    c = render_canvas_arrays(nodes, fx, 0, sign, "insert", holder_xy=(-0.1, _row_y(20)))

    def peak(ch):
        return np.unravel_index(int(np.argmax(c[ch])), c[ch].shape)

    assert peak(3) == tuple(np.rint(table_to_pixel(fx[0])).astype(int))
    assert c[2][tuple(np.rint(table_to_pixel(fx[1])).astype(int))] > 0.9
    # fixture above a cable running +x is on its left (s=+1); target -1: the cable must run on
    # the fixture's +y side, so the side blob is above the target
    want = fx[0] + SIDE_OFFSET * np.array([0.0, 1.0])
    assert np.allclose(peak(4), table_to_pixel(want), atol=0.51)
    assert np.allclose(peak(5), table_to_pixel([-0.1, _row_y(20)]), atol=0.51)
    assert c[8].min() == 1.0 and c[6].max() == 0.0 and c[7].max() == 0.0
    c2 = render_canvas_arrays(nodes, fx, 0, +1, "stretch")
    assert c2[5].max() == 0.0 and c2[6].min() == 1.0
    assert peak(4)[0] < np.unravel_index(int(np.argmax(c2[4])), c2[4].shape)[0]  # other side


def test_mirror_gives_mirrored_canvas():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 50)
    nodes = np.c_[-0.35 + 0.6 * t, 0.1 * np.sin(4 * t) + rng.normal(0, 0.003, 50), np.zeros(50)]
    fx = np.array([[0.05, 0.12], [0.15, -0.05]])
    a = render_canvas_arrays(nodes, fx, 1, 1, "cross", holder_xy=(0.0, 0.05))
    m = np.diag([-1.0, 1.0])
    nodes_m = nodes.copy()
    nodes_m[:, :2] = nodes[:, :2] @ m
    b = render_canvas_arrays(nodes_m, fx @ m, 1, -1, "cross", holder_xy=(-0.0, 0.05))
    flipped = a[:, :, ::-1]
    assert np.allclose(b[2:9], flipped[2:9], atol=1e-5)  # blobs incl. the side blob, kind planes
    assert np.mean(b[0] != flipped[0]) < 0.005  # rasterised cable (rounding at pixel borders)


def test_bad_inputs():
    nodes, fx, sign = _straight_case()
    with pytest.raises(PrimitiveError):
        render_canvas_arrays(nodes, fx, 5, sign, "cross")
    with pytest.raises(PrimitiveError):
        render_canvas_arrays(nodes, fx, 0, sign, "push")


def test_one_rule_for_the_canvas_sizes_the_nets_take():
    from cableroute.primitives.learned.canvas import MAX_SIZE, MIN_SIZE, size_problem

    assert size_problem(64) == size_problem(MIN_SIZE) == size_problem(MAX_SIZE) == ""
    for bad in (30, 12, MAX_SIZE + 4, 0):
        assert "multiple of 4" in size_problem(bad)
    assert "integer" in size_problem(True) and "integer" in size_problem(64.0)
