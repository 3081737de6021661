"""Camera model and point-cloud back-projection against analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cableroute.core.camera_model import CameraIntrinsics, CameraPose, project_to_image
from cableroute.core.errors import PerceptionError
from cableroute.perception.pointcloud import (
    depth_to_points,
    distances_to_chain,
    post_points_filter,
    table_points_filter,
    voxel_downsample,
    voxel_labels,
)


def render_plane_depth(
    intr: CameraIntrinsics, pose: CameraPose, normal: np.ndarray, offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic z-depth of the plane {p : normal . p = offset} and the table-frame hit points."""
    v, u = np.mgrid[0 : intr.height, 0 : intr.width].astype(float)
    rays_cam = np.stack(
        [(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1
    )  # z = 1: the ray parameter is the z-depth
    rays = rays_cam @ pose.rotation.T
    lam = (offset - normal @ pose.position) / (rays @ normal)
    hits = pose.position + lam[..., None] * rays
    return lam, hits


@pytest.fixture
def oblique() -> tuple[CameraIntrinsics, CameraPose]:
    intr = CameraIntrinsics.from_fovy(64, 48, 42.5)
    pose = CameraPose.look_at((0.45, -0.55, 0.65), (0.05, 0.02, 0.0))
    return intr, pose


def test_from_fovy_matches_pinhole_formula() -> None:
    intr = CameraIntrinsics.from_fovy(640, 480, 42.5)
    f = 240.0 / math.tan(math.radians(42.5) / 2.0)
    assert intr.fx == pytest.approx(f) and intr.fy == pytest.approx(f)
    assert (intr.cx, intr.cy) == (319.5, 239.5)
    np.testing.assert_allclose(intr.matrix(), [[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]])


def test_overhead_look_at_gives_the_table_frame_image_axes() -> None:
    intr = CameraIntrinsics.from_fovy(640, 480, 42.5)
    pose = CameraPose.look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    u, v, z = project_to_image(np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]), intr, pose)
    assert z == pytest.approx([1.0, 1.0, 1.0])
    assert (u[0], v[0]) == pytest.approx((intr.cx, intr.cy))
    assert u[1] > intr.cx and v[1] == pytest.approx(intr.cy)  # table +x: image right
    assert v[2] < intr.cy and u[2] == pytest.approx(intr.cx)  # table +y: image up
    with pytest.raises(PerceptionError):
        CameraPose.look_at((0, 0, 1), (0, 0, 0), up=(0, 0, 1))


def test_from_opengl_flips_y_and_z() -> None:
    T_gl = np.eye(4)
    T_gl[:3, 3] = (0.0, 0.0, 1.0)  # an OpenGL camera at 1 m looking down -z, y up = table +y
    pose = CameraPose.from_opengl(T_gl)
    np.testing.assert_allclose(pose.rotation[:, 2], [0, 0, -1])  # optical axis points down
    np.testing.assert_allclose(pose.rotation[:, 1], [0, -1, 0])  # image down = table -y
    ref = CameraPose.look_at((0, 0, 1), (0, 0, 0))
    np.testing.assert_allclose(pose.T_table_camera, ref.T_table_camera, atol=1e-12)


def test_pose_rejects_non_rotation() -> None:
    with pytest.raises(PerceptionError):
        CameraPose(np.diag([1.0, 2.0, 1.0, 1.0]))


def test_oblique_table_plane_back_projects_to_the_table(oblique) -> None:
    intr, pose = oblique
    depth, hits = render_plane_depth(intr, pose, np.array([0.0, 0.0, 1.0]), 0.0)
    mask = np.ones(depth.shape, dtype=bool)
    pts = depth_to_points(depth, mask, intr, pose)
    assert pts.shape == (intr.width * intr.height, 3)
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(pts, hits.reshape(-1, 3), atol=1e-9)
    # and the points project back to their pixels
    u, v, _ = project_to_image(pts, intr, pose)
    vv, uu = np.nonzero(mask)
    np.testing.assert_allclose(u, uu, atol=1e-6)
    np.testing.assert_allclose(v, vv, atol=1e-6)


def test_tilted_plane_and_mask(oblique) -> None:
    intr, pose = oblique
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    depth, hits = render_plane_depth(intr, pose, n, 0.03)
    mask = np.zeros(depth.shape, dtype=bool)
    mask[10:30, 5:50] = True
    pts = depth_to_points(depth.astype(np.float32), mask, intr, pose)
    assert len(pts) == mask.sum()
    np.testing.assert_allclose(pts @ n, 0.03, atol=2e-6)  # float32 depth: ~1e-7 relative
    np.testing.assert_allclose(pts, hits[mask], atol=2e-6)


def test_invalid_depth_pixels_are_dropped(oblique) -> None:
    intr, pose = oblique
    depth, hits = render_plane_depth(intr, pose, np.array([0.0, 0.0, 1.0]), 0.0)
    depth = depth.copy()
    depth[0, :5] = np.nan
    depth[1, :7] = 0.0
    depth[2, :3] = np.inf
    depth[3, :4] = 5.0  # beyond max_depth
    depth[4, :2] = 0.05  # closer than min_depth
    mask = np.ones(depth.shape, dtype=bool)
    pts = depth_to_points(depth, mask, intr, pose, min_depth=0.1, max_depth=3.0)
    assert len(pts) == mask.size - (5 + 7 + 3 + 4 + 2)
    assert np.all(np.isfinite(pts))
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-9)


@pytest.mark.parametrize(
    "depth, mask, message",
    [
        (np.ones((48, 64, 1)), np.ones((48, 64), bool), "depth must be an"),
        (np.ones((48, 64)), np.ones((48, 63), bool), "mask shape"),
        (np.ones((48, 64), dtype=np.uint16), np.ones((48, 64), bool), "float metres"),
        (np.ones((48, 64)), np.ones((48, 64), np.uint8), "bool"),
        (np.ones((40, 64)), np.ones((40, 64), bool), "intrinsics"),
    ],
)
def test_bad_inputs_raise(oblique, depth, mask, message) -> None:
    intr, pose = oblique
    with pytest.raises(PerceptionError, match=message):
        depth_to_points(depth, mask, intr, pose)


def test_voxel_downsample_gives_centroids() -> None:
    pts = np.array([[0.01, 0.01, 0.0], [0.03, 0.03, 0.0], [0.11, 0.01, 0.0], [0.13, 0.03, 0.0]])
    labels, cen, counts = voxel_labels(pts, 0.05)
    assert sorted(counts.tolist()) == [2, 2]
    np.testing.assert_allclose(sorted(map(tuple, cen)), [(0.02, 0.02, 0.0), (0.12, 0.02, 0.0)])
    assert labels[0] == labels[1] != labels[2] == labels[3]
    with_nan = np.vstack([pts, [np.nan, 0, 0]])
    assert voxel_downsample(with_nan, 0.05).shape == (2, 3)
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-0.5, 0.5, (5000, 3))
    down = voxel_downsample(cloud, 0.1)
    assert len(down) <= 1000 and len(down) > 900  # at most one point per voxel of the cube
    with pytest.raises(PerceptionError):
        voxel_downsample(cloud, 0.0)


def test_table_points_filter() -> None:
    pts = np.array([[0, 0, -0.02], [0, 0, 0.0], [0, 0, 0.01], [0, 0, 0.3]])
    out = table_points_filter(pts, -0.005, 0.05)
    np.testing.assert_allclose(out[:, 2], [0.0, 0.01])


def test_post_points_filter_drops_the_post_body_only() -> None:
    post = np.array([[0.1, 0.2, 0.01, 0.05]])  # x, y, radius, height
    rc = 0.004
    pts = np.array(
        [
            [0.1, 0.2, 0.05],  # the post's top
            [0.113, 0.2, 0.03],  # its side (3 mm beyond the surface)
            [0.1, 0.2, 0.062],  # a cable resting on the top
            [0.112, 0.2, 0.008],  # a cable lying against its foot
            [0.2, 0.2, 0.03],  # a lifted cable away from the post
        ]
    )
    out = post_points_filter(pts, post, rc)
    np.testing.assert_allclose(out, pts[2:])
    np.testing.assert_allclose(post_points_filter(pts, np.zeros((0, 4)), rc), pts)
    with pytest.raises(PerceptionError):
        post_points_filter(pts[:, :2], post, rc)


def test_distances_to_chain_brute_force() -> None:
    rng = np.random.default_rng(1)
    chain = np.cumsum(rng.normal(0, 0.02, (30, 3)), axis=0)
    pts = rng.uniform(-0.2, 0.2, (300, 3))
    fine = np.concatenate(
        [
            a + np.linspace(0, 1, 401)[:, None] * (b - a)
            for a, b in zip(chain[:-1], chain[1:], strict=True)
        ]
    )
    brute = np.min(np.linalg.norm(pts[:, None, :] - fine[None], axis=2), axis=1)
    np.testing.assert_allclose(distances_to_chain(pts, chain), brute, atol=5e-5)
