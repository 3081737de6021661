from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.errors import SimulationError
from cableroute.core.geometry import polyline_lengths
from cableroute.scenario.model import Layout
from cableroute.sim import CableWorld, make_robots
from tests.conftest import straight_scenario


def test_cable_rests_on_table_straight_from_fixed_end(one_post_scenario):
    w = CableWorld(one_post_scenario)
    v = w.cable_vertices()
    assert v.shape == (one_post_scenario.cable.vertices, 3)
    np.testing.assert_allclose(v[0, :2], [-0.38, 0.0], atol=1e-6)
    np.testing.assert_allclose(v[:, 1], 0.0, atol=2e-3)
    r = one_post_scenario.cable.radius
    assert np.all(np.abs(v[:, 2] - r) < 2e-3), "cable should lie on the table"
    assert polyline_lengths(v)[-1] == pytest.approx(0.8, rel=0.01)


def test_nodes_are_equally_spaced(one_post_scenario):
    nodes = CableWorld(one_post_scenario).cable_nodes(50)
    seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    assert nodes.shape == (50, 3)
    assert seg.std() / seg.mean() < 1e-3


def test_polyline_layout_is_followed_with_rest_length_edges():
    sc = straight_scenario()
    from dataclasses import replace

    sc = replace(sc, layout=Layout("polyline", ((-0.2, 0.0), (0.0, 0.15), (0.2, 0.15))))
    w = CableWorld(sc, settle_time=0.0)
    v = w.cable_vertices()
    edges = np.linalg.norm(np.diff(v, axis=0), axis=1)
    np.testing.assert_allclose(edges, sc.cable.edge_length, rtol=0.02)
    assert v[:, 1].max() > 0.12  # it really bends up to y = 0.15


def test_clamped_end_stays_put_when_loose_end_is_dragged(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    before = w.cable_vertices()[:2].copy()
    assert r0.pick(0.30, 0.0, 0.0).success
    r0.place(0.10, -0.25)
    r0.release()
    after = w.cable_vertices()
    np.testing.assert_allclose(after[:2], before, atol=1e-6)
    assert after[-1, 1] < -0.1  # the loose end really moved


def test_same_actions_give_same_state(one_post_scenario):
    def run():
        w = CableWorld(one_post_scenario)
        r0, _ = make_robots(w)
        r0.pick(0.2, 0.0, 0.0)
        r0.place(0.15, 0.1)
        r0.release()
        return w.cable_vertices()

    np.testing.assert_array_equal(run(), run())


def test_exploding_simulation_is_reported(one_post_scenario):
    w = CableWorld(one_post_scenario)
    w.data.qvel[:] = 1e6
    with pytest.raises(SimulationError, match="unstable"):
        w.step(5)


def test_save_and_restore_state_replays_identically(one_post_scenario):
    w = CableWorld(one_post_scenario)
    state = w.save_state()
    w.data.qvel[10] = 0.5
    w.run(0.2)
    moved = w.cable_vertices()
    w.restore_state(state)
    w.data.qvel[10] = 0.5
    w.run(0.2)
    np.testing.assert_allclose(w.cable_vertices(), moved, atol=1e-12)


def test_the_vertex_view_follows_the_physics_and_cannot_be_written(one_post_scenario):
    w = CableWorld(one_post_scenario)
    view = w.vertex_view()
    np.testing.assert_array_equal(view, w.cable_vertices())
    w.data.qvel[10] = 0.5
    w.run(0.1)
    np.testing.assert_array_equal(view, w.cable_vertices())  # the same view, moved
    w.restore_state(w.save_state())
    np.testing.assert_array_equal(w.vertex_view(), w.cable_vertices())
    with pytest.raises(ValueError):
        view[0, 0] = 1.0


def test_a_pickled_world_views_its_own_cable(one_post_scenario):
    import pickle

    copy = pickle.loads(pickle.dumps(CableWorld(one_post_scenario)))
    copy.data.qvel[10] = 0.5
    copy.run(0.1)
    np.testing.assert_array_equal(
        copy.vertex_view(), copy.data.flexvert_xpos[: len(copy.vertex_view())]
    )
    np.testing.assert_array_equal(copy.vertex_view(), copy.cable_vertices())


def test_a_speeding_vertex_is_reported_with_its_speed(one_post_scenario):
    w = CableWorld(one_post_scenario)
    w.data.qvel[w._vertex_dofs[5]] = [30.0, 0.0, 0.0]
    with pytest.raises(SimulationError, match=r"vertex speed \d+\.\d m/s"):
        w.step(1)


def _closest_strands(v: np.ndarray) -> float:
    """Smallest distance between the centre lines of two cable edges that share no vertex, m."""
    t = np.linspace(0.0, 1.0, 11)
    pts = v[:-1, None, :] + t[None, :, None] * np.diff(v, axis=0)[:, None, :]  # (E, 11, 3)
    best = np.inf
    for i in range(len(pts) - 2):
        gap = np.linalg.norm(pts[i][None, :, None, :] - pts[i + 2 :][:, None, :, :], axis=-1)
        best = min(best, float(gap.min()))
    return best


def test_a_strand_laid_across_the_cable_rests_on_it_not_through_it():
    from dataclasses import replace

    # a hairpin: the loose end runs back parallel to the cable, 8 cm away
    hairpin = Layout("polyline", ((0.1, 0.0), (0.12, 0.04), (0.1, 0.08), (-0.2, 0.08)))
    sc = replace(straight_scenario(), layout=hairpin)
    w = CableWorld(sc)
    robot = make_robots(w)[0]
    v = w.cable_vertices()
    along = v[-3] - v[-5]
    assert robot.pick(v[-4][0], v[-4][1], float(np.arctan2(along[1], along[0])), lift=0.03).success
    robot.place(v[-4][0], -0.06)  # drags the loose end across the other strand
    robot.release()
    v = w.cable_vertices()
    # it lies on top of the other strand (self-collision), not through it
    assert _closest_strands(v) > 2 * sc.cable.radius - 0.002
    assert v[:, 2].max() > 2.5 * sc.cable.radius
