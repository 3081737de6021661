"""Reeb-graph initialisation on synthetic cables with known centre lines."""

from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import polyline_lengths, resample_polyline
from cableroute.perception.reeb import initialize_chain
from cableroute.testing.synthetic import add_outliers, s_curve, sample_tube, u_curve

SHAPES = {
    "S": lambda: s_curve(0.8, amplitude=12.0, heading=0.3),
    "U": lambda: u_curve(0.8, turn_radius=0.06, heading=-0.5),
    "tight U (legs 5 cm apart)": lambda: u_curve(0.8, turn_radius=0.025, heading=2.0),
}


def check_chain(nodes: np.ndarray, line: np.ndarray, tol: float) -> None:
    gt = resample_polyline(line, len(nodes))
    err = np.linalg.norm(nodes - gt, axis=1)
    assert err.mean() < tol, f"mean node error {err.mean() * 1e3:.1f} mm"
    # ordered from the fixed end: the nearest centre-line sample of each node moves forward
    dense = resample_polyline(line, 800)
    idx = np.argmin(np.linalg.norm(nodes[:, None, :] - dense[None], axis=2), axis=1)
    assert np.all(np.diff(idx) >= 0)
    np.testing.assert_allclose(nodes[0], line[0], atol=1e-9)
    assert np.linalg.norm(nodes[-1] - line[-1]) < 0.015


@pytest.mark.parametrize("shape", list(SHAPES))
def test_recovers_shape_and_order(shape: str) -> None:
    rng = np.random.default_rng(11)
    line = SHAPES[shape]()
    pts = sample_tube(line, 2000, rng, radius=0.006, noise=0.001, top_only=True)
    r = initialize_chain(pts, line[0], n_nodes=50)
    assert r.ok, r.message
    assert r.nodes.shape == (50, 3)
    check_chain(r.nodes, line, tol=0.007)  # includes the ~3.8 mm height of the visible top half
    assert r.length == pytest.approx(0.8, abs=0.02)
    assert r.coverage > 0.98


@pytest.mark.parametrize("shape", list(SHAPES))
def test_survives_gap_and_outliers(shape: str) -> None:
    rng = np.random.default_rng(5)
    line = SHAPES[shape]()
    pts = sample_tube(line, 2000, rng, top_only=False)
    gap_centre = line[int(0.6 * len(line))]
    pts = pts[np.linalg.norm(pts - gap_centre, axis=1) > 0.015]  # a 3 cm gap
    pts = add_outliers(pts, 0.05, rng)
    for k in (150, 420, 700):  # small dense blobs a few cm off the cable
        side = np.array([0.0, 0.0, 0.0])
        side[:2] = rng.normal(0.0, 1.0, 2)
        side *= 0.05 / np.linalg.norm(side)
        pts = np.vstack([pts, line[k] + side + rng.normal(0, 0.003, (25, 3))])
    r = initialize_chain(pts, line[0])
    assert r.ok, r.message
    assert r.gaps_bridged >= 1
    check_chain(r.nodes, line, tol=0.01)
    assert polyline_lengths(r.nodes)[-1] == pytest.approx(0.8, abs=0.03)


def test_bridges_a_gripper_sized_gap() -> None:
    rng = np.random.default_rng(2)
    line = s_curve(0.8, amplitude=8.0)
    pts = sample_tube(line, 2000, rng)
    pts = pts[np.linalg.norm(pts[:, :2] - line[400, :2], axis=1) > 0.04]  # 8 cm hidden
    r = initialize_chain(pts, line[0])
    assert r.ok and r.gaps_bridged == 1
    check_chain(r.nodes, line, tol=0.01)


def test_bridges_a_gap_behind_a_post_whose_side_the_mask_covers() -> None:
    # A post hides 3 cm of the cable from an oblique camera, and the mask spills onto the
    # post's side there: the strand beyond the gap begins with a column of points climbing the
    # post. Strand directions are taken in the table plane, so the climb does not turn that
    # strand's end upward and the gap is still bridged.
    rng = np.random.default_rng(4)
    line = s_curve(0.8, amplitude=8.0)
    pts = sample_tube(line, 2000, rng)
    gap = line[250]
    pts = pts[np.linalg.norm(pts[:, :2] - gap[:2], axis=1) > 0.015]
    beyond = line[265]
    column = beyond + np.c_[rng.normal(0, 0.002, (60, 2)), rng.uniform(0.01, 0.05, 60)]
    r = initialize_chain(np.vstack([pts, column]), line[0], expected_length=0.8)
    assert r.ok, r.message
    assert r.gaps_bridged >= 1
    assert r.length == pytest.approx(0.8, abs=0.1)


def test_planar_points() -> None:
    rng = np.random.default_rng(3)
    line = s_curve(0.8)[:, :2]
    pts = line[rng.integers(0, len(line), 1500)] + rng.normal(0, 0.003, (1500, 2))
    r = initialize_chain(pts, line[0], n_nodes=30)
    assert r.ok and r.nodes.shape == (30, 2)
    check_chain(r.nodes, line, tol=0.005)


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((0, 3)), "too few points"),
        (np.zeros((5, 3)), "too few points"),
        (np.full((100, 3), np.nan), "too few points"),
    ],
)
def test_fails_cleanly_on_empty_or_tiny_input(points: np.ndarray, message: str) -> None:
    r = initialize_chain(points, (0.0, 0.0, 0.0))
    assert not r.ok and message in r.message
    assert r.nodes.shape == (50, 3) and np.all(np.isnan(r.nodes))


def test_fails_cleanly_when_nothing_is_near_the_fixed_end() -> None:
    rng = np.random.default_rng(4)
    line = s_curve(0.8)
    pts = sample_tube(line, 2000, rng)
    r = initialize_chain(pts, line[0] + np.array([0.0, 0.3, 0.0]))
    assert not r.ok and "fixed end" in r.message


def test_scattered_noise_only_fails_cleanly() -> None:
    rng = np.random.default_rng(6)
    pts = rng.uniform([-0.5, -0.4, 0.0], [0.5, 0.4, 0.02], (300, 3))
    r = initialize_chain(pts, (-0.4, 0.0, 0.006))
    assert not r.ok


def test_bad_shapes_raise() -> None:
    with pytest.raises(PerceptionError):
        initialize_chain(np.zeros((100, 4)), (0, 0, 0, 0))
    with pytest.raises(PerceptionError):
        initialize_chain(np.zeros((100, 3)), (0, 0))
    with pytest.raises(PerceptionError):
        initialize_chain(np.zeros((100, 3)), (0, 0, 0), n_nodes=1)


def test_refuses_a_chain_far_shorter_than_the_cable() -> None:
    # a mask that shows only the first 7 cm of a 1.1 m cable: the chain explains those
    # points perfectly, but it is not the cable
    rng = np.random.default_rng(4)
    line = s_curve(1.1, amplitude=8.0)
    seen = line[polyline_lengths(line) <= 0.07]
    pts = sample_tube(seen, 400, rng, noise=0.001)
    plain = initialize_chain(pts, line[0])
    assert plain.ok and plain.length == pytest.approx(0.07, abs=0.015)
    r = initialize_chain(pts, line[0], expected_length=1.1)
    assert not r.ok and r.too_short and r.confidence == 0.0
    assert r.length_coverage == pytest.approx(r.length / 1.1) and r.length_coverage < 0.1
    assert "refused" in r.message and np.all(np.isfinite(r.nodes))
    # the whole cable passes, with a confidence from its point and length coverage
    full = initialize_chain(sample_tube(line, 2000, rng, noise=0.001), line[0], expected_length=1.1)
    assert full.ok and not full.too_short and full.length_coverage == pytest.approx(1.0, abs=0.05)
    assert 0.9 < full.confidence <= 1.0
    with pytest.raises(PerceptionError):
        initialize_chain(pts, line[0], expected_length=0.0)
