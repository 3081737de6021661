from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import RigError
from cableroute.rig.depth import metres_to_raw, raw_to_metres


def test_round_trip_is_exact_to_the_millimetre_and_keeps_holes():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 3.0, size=(6, 7)).astype(np.float32)
    depth[1, 2] = np.nan
    depth[3, 3] = 0.0
    back = raw_to_metres(metres_to_raw(depth))
    assert back.dtype == np.float32
    assert np.isnan(back[1, 2]) and np.isnan(back[3, 3])
    ok = np.isfinite(depth) & (depth > 0)
    assert np.max(np.abs(back[ok] - depth[ok])) <= 0.0005 + 1e-6


def test_raw_zero_is_no_reading_and_scale_is_applied():
    raw = np.array([[0, 1000], [250, 65535]], dtype=np.uint16)
    m = raw_to_metres(raw, scale=0.00025)  # an L515-like depth unit
    assert np.isnan(m[0, 0])
    np.testing.assert_allclose(m[0, 1], 0.25)
    np.testing.assert_allclose(m[1, 1], 65535 * 0.00025, rtol=1e-6)


def test_out_of_range_depth_is_no_reading():
    raw = metres_to_raw(np.array([[70.0, -1.0, np.inf, 0.0004]]))
    assert raw.tolist() == [[0, 0, 0, 0]]


@pytest.mark.parametrize(
    "bad", [np.zeros((2, 2), np.float32), np.zeros((2, 2, 2), np.uint16), np.zeros(3, np.uint16)]
)
def test_raw_must_be_2d_unsigned(bad):
    with pytest.raises(RigError, match="unsigned integer"):
        raw_to_metres(bad)


def test_bad_scale():
    with pytest.raises(RigError, match="depth scale"):
        raw_to_metres(np.zeros((2, 2), np.uint16), scale=0.0)


@pytest.mark.parametrize("scale", ["a", None, True, float("nan"), -1.0], ids=str)
def test_bad_depth_scale_is_a_rig_error(scale):
    """A text or None scale was numpy's "ufunc 'isfinite' not supported" TypeError."""
    for call in (
        lambda: raw_to_metres(np.zeros((2, 2), np.uint16), scale),
        lambda: metres_to_raw(np.zeros((2, 2)), scale),
    ):
        with pytest.raises(RigError, match="depth scale must be a positive number"):
            call()


@pytest.mark.parametrize("depth", ["abc", [[1.0], [1.0, 2.0]]], ids=["text", "ragged"])
def test_metres_to_raw_refuses_what_is_not_metres(depth):
    with pytest.raises(RigError, match="depth must be an"):
        metres_to_raw(depth)
