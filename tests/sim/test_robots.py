from __future__ import annotations

import numpy as np
import pytest

from cableroute.core.spatial import spatial_state
from cableroute.scenario.model import FixtureSpec
from cableroute.sim import CableWorld, make_robots
from cableroute.sim.robots import detour_waypoints
from tests.conftest import straight_scenario


def test_grasp_holds_cable_during_transport_and_releases(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    grasp = r0.pick(0.2, 0.0, 0.0)
    assert grasp.success and r0.holding
    k = grasp.vertex
    # lifted: the held vertex is at the gripper, well above the table
    v = w.cable_vertices()[k]
    assert v[2] > 0.07
    assert np.linalg.norm(v[:2] - r0.position[:2]) < 0.015
    # transported sideways at lift height: it follows the gripper
    r0.move([[0.15, 0.15, r0.limits.lift_height]])
    v = w.cable_vertices()[k]
    assert np.linalg.norm(v - r0.position) < 0.015
    r0.place(0.15, 0.15)
    r0.release()
    assert not r0.holding
    w.run(0.5)
    v = w.cable_vertices()[k]
    assert abs(v[2] - one_post_scenario.cable.radius) < 3e-3  # back on the table
    assert np.linalg.norm(v[:2] - [0.15, 0.15]) < 0.03  # where it was placed
    assert np.linalg.norm(r0.position - r0.home) < 1e-6  # gripper went home


def test_grasp_does_not_teleport_or_tear_the_cable(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    w.monitor.reset()
    # 1 cm off the cable: still between the open jaws, the cable is pulled in smoothly
    assert r0.pick(0.1, 0.01, 0.0).success
    reading = w.reading()
    assert reading.max_edge_strain < 0.06
    assert w.cable_vertex_speeds().max() < 1.0


def test_a_finger_landing_on_the_cable_stops_the_descent_and_the_pick_fails(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    before = w.cable_vertices().copy()
    # 1.5 cm off: one finger (inner face 1.7 cm from the jaw centre) comes down on the rope
    result = r0.pick(0.1, 0.015, 0.0)
    assert not result.success and "descent stopped: touch" in result.message
    assert not r0.holding
    assert r0.position[2] > 0.05  # went back up
    # the guarded descent barely pushed the cable
    assert np.abs(w.cable_vertices() - before).max() < 2e-3


def test_failed_grasp_is_reported_and_robot_stays_free(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    before = w.cable_vertices().copy()
    result = r0.pick(0.0, 0.2, 0.0)
    assert not result.success
    assert "no cable between the open jaws" in result.message
    assert not r0.holding
    np.testing.assert_allclose(w.cable_vertices(), before, atol=2e-3)
    # the clamped first edge cannot be picked
    assert not r0.pick(-0.375, 0.0, 0.0).success


def test_cable_pushed_against_post_bends_around_it():
    post = FixtureSpec("P", "single", (0.05, 0.05), (1,), post_radius=0.01)
    sc = straight_scenario(post)
    w = CableWorld(sc)
    r0, r1 = make_robots(w)
    # hold on both sides of the post and push the middle of the cable into it (+y)
    assert r0.pick(-0.10, 0.0, 0.0).success
    r0.place(-0.10, 0.0)
    assert r1.pick(0.20, 0.0, 0.0).success
    r1.place(0.20, 0.12)
    nodes = w.cable_nodes(200)
    state = spatial_state(nodes, w.fixture_positions())
    assert state.signs[0] == 1  # the post is still left of the cable: no pass-through
    # the cable wraps the post: it touches it (distance ~ radii) without penetrating
    gap = abs(state.signed_distance[0])
    assert gap > 0.01 + sc.cable.radius - 0.003
    assert gap < 0.01 + sc.cable.radius + 0.01
    assert w.reading().max_fixture_force > 0.05  # there is contact force on the post


def test_cross_over_post_with_holder_flips_side(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, r1 = make_robots(w)
    fixtures = w.fixture_positions()
    assert spatial_state(w.cable_nodes(), fixtures).signs[0] == 1
    # the holder far enough back that the lifted cable clears the 5 cm post
    assert r0.pick(-0.15, 0.0, 0.0).success
    r0.place(-0.15, 0.0)
    r0.hold()
    assert r1.pick(0.1, 0.0, 0.0).success
    r1.place(0.08, 0.08)
    r1.release()
    r0.release()
    assert spatial_state(w.cable_nodes(), fixtures).signs[0] == -1


def test_grasp_snapshot_and_restore_replay_identically(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    assert r0.pick(0.2, 0.0, 0.0, 0.025).success
    state, snap = w.save_state(), r0.grasp_snapshot()
    r0.place(0.15, 0.1)
    first = w.cable_vertices().copy()
    r0.release_in_place()
    assert not r0.holding
    w.restore_state(state)
    r0.restore_grasp(snap)
    assert r0.holding and r0.held_vertices == tuple(snap["held"])
    r0.place(0.15, 0.1)
    np.testing.assert_allclose(w.cable_vertices(), first, atol=1e-9)


def test_detour_waypoints_go_round_posts_on_the_move():
    posts = np.array([[0.1, 0.005], [0.3, 0.5], [0.0, 0.0]])
    way = detour_waypoints(np.array([0.0, 0.0]), np.array([0.2, 0.0]), posts, 0.035)
    # the post at the start is left alone, the far one is not on the way, the middle one is
    assert len(way) == 1
    np.testing.assert_allclose(way[0], [0.1, 0.005 - 0.04])
    # both legs of the detour clear the post
    for a, b in ((np.array([0.0, 0.0]), way[0]), (way[0], np.array([0.2, 0.0]))):
        t = np.clip((posts[0] - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        assert np.linalg.norm(a + t * (b - a) - posts[0]) > 0.03
    assert detour_waypoints(np.zeros(2), np.array([0.2, 0.0]), posts[1:2], 0.035) == []


def test_low_carry_detours_but_high_carry_goes_over(one_post_scenario):
    world = CableWorld(one_post_scenario)
    robot = make_robots(world)[0]
    start, goal = np.array([-0.05, 0.03]), np.array([0.05, 0.03])  # through the post at (0, 0.03)
    assert len(robot._detour(start, goal, 0.025)) == 1
    assert robot._detour(start, goal, 0.07) == []


def test_pick_at_observed_height_grasps_a_lifted_cable(one_post_scenario):
    # robot 1 holds the cable up at 4 cm: next to its jaws the cable is far above the table
    w = CableWorld(one_post_scenario)
    r0, r1 = make_robots(w)
    assert r1.pick(0.2, 0.0, 0.0, 0.04).success
    r1.hold()
    snap = w.save_state(), r0.grasp_snapshot(), r1.grasp_snapshot()
    verts = w.cable_vertices()
    k = int(np.argmin(np.linalg.norm(verts[:, :2] - [0.17, 0.0], axis=1)))
    height = float(verts[k, 2])
    assert height > 0.03
    grasp = r0.pick(0.17, 0.0, 0.0, lift=0.04, height=height)
    assert grasp.success
    held = w.cable_vertices()[list(r0.held_vertices)]
    assert np.abs(held[:, 2] - r0.position[2]).max() < 0.005  # held at the grasp point
    # closing at table level instead: the cable is 3 cm up, between the 4.4 cm fingers, so the
    # jaws still take it, where it is: high up in the jaws, not snatched down to the table
    w.restore_state(snap[0])
    r0.restore_grasp(snap[1])
    r1.restore_grasp(snap[2])
    assert r0.pick(0.17, 0.0, 0.0, lift=0.04).success
    in_jaws = w.cable_vertices()[list(r0.held_vertices)][:, 2] - r0.position[2]
    assert np.all(np.abs(in_jaws - (height - r0.grasp_height)) < 0.006)


def test_pick_at_a_wrong_height_does_not_snatch_the_cable(one_post_scenario):
    w = CableWorld(one_post_scenario)
    r0, _ = make_robots(w)
    assert not r0.pick(0.2, 0.0, 0.0, height=0.06).success  # the cable lies on the table


def _pull_taut(w, robot):
    """Grasp near the loose end and pull it straight away from the clamp, far past its length."""
    assert robot.pick(0.3, 0.0, 0.0, lift=0.02).success
    robot.safety_stopped = False
    robot.move([[0.9, 0.0, 0.02]])
    return robot


def test_protective_stop_fires_on_the_wrist_signal_alone(one_post_scenario, monkeypatch):
    from cableroute.sim.monitors import SafetyMonitor

    # the judge's physics monitors read nothing: strain and post forces stay 0 all along
    monkeypatch.setattr(SafetyMonitor, "update", lambda self: None)
    w = CableWorld(one_post_scenario)
    robot = _pull_taut(w, make_robots(w)[0])
    assert robot.stop_reason == "force" and robot.safety_stopped
    assert robot.position[0] < 0.5  # it stopped long before the end of the pull
    assert robot.tension() > robot.limits.stop_tension * 0.8
    assert w.reading().max_edge_strain == 0.0 and w.reading().safety_stops == 1


def test_no_stop_from_the_monitors_when_the_wrist_reads_nothing(one_post_scenario, monkeypatch):
    from cableroute.sim.robots import SimRobot

    w = CableWorld(one_post_scenario)
    robot = make_robots(w)[0]
    assert robot.pick(0.3, 0.0, 0.0, lift=0.02).success
    monkeypatch.setattr(SimRobot, "wrist_wrench", lambda self: np.zeros(6))
    w.monitor.reset()
    robot.move([[0.5, 0.0, 0.02]])
    assert robot.stop_reason == ""
    np.testing.assert_allclose(robot.position, [0.5, 0.0, 0.02])
    assert w.reading().max_held_strain > 0.15  # the cable is over-stretched, and nothing stopped


def test_wrist_force_is_the_pull_of_the_cable_in_the_table_frame(one_post_scenario):
    from cableroute.sim.robots import MotionLimits
    from cableroute.sim.wrist import WristNoise

    w = CableWorld(one_post_scenario)
    robot = make_robots(w, MotionLimits(noise=WristNoise.none()))[0]
    assert robot.wrist_force().tolist() == [0.0, 0.0, 0.0]  # nothing held, nothing touched
    assert robot.pick(0.3, 0.0, 0.0, lift=0.06).success
    w.run(0.5)
    f = robot.wrist_force()
    # lifted and at rest: the hanging cable pulls the gripper down, and back towards the clamp
    assert f[2] < -0.05 and f[0] < 0.0
    assert f[2] > -9.81 * one_post_scenario.cable.mass  # less than the whole cable's weight
    robot.move([[0.42, 0.0, 0.02]])  # taut towards +x: the cable pulls back along -x
    f = robot.wrist_force()
    assert f[0] < -2.0 and abs(f[1]) < 0.2 * abs(f[0])


def test_wrist_noise_is_seeded_per_trial_and_robot(one_post_scenario):
    def readings(seed):
        w = CableWorld(one_post_scenario, settle_time=0.0)
        robots = make_robots(w, seed=seed)
        out = []
        for _ in range(3):
            w.step(5)
            out.append(np.concatenate([r.wrist_force() for r in robots]))
        return np.array(out)

    a, b, c = readings(3), readings(3), readings(4)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert not np.allclose(a[:, :3], a[:, 3:])  # the two arms' sensors are independent
    assert 0.0 < np.abs(a).max() < 1.5  # noise and bias of a few tenths of a newton


def test_fingers_cannot_pass_through_a_post(one_post_scenario):
    import mujoco

    from cableroute.sim.mjcf import FINGERTIP_DEPTH

    w = CableWorld(one_post_scenario)
    robot = make_robots(w)[0]
    m, d = w.model, w.data
    post = int(w.post_geoms[0])  # at (0, 0.03), 5 cm tall
    geoms = [m.geom(f"robot0:{g}").id for g in ("finger_a", "finger_b", "palm", "arm")]
    deepest = [0.0]
    fromto = np.zeros(6)

    def watch(world):
        for g in geoms:
            deepest[0] = min(deepest[0], mujoco.mj_geomDistance(m, d, g, post, 0.05, fromto))

    w.add_step_callback(watch)
    # the jaws (3.4 cm open) would straddle the 2 cm post: aim a finger (2.1 cm off the jaw
    # centre, across the jaw = along x at the home yaw) at it instead
    robot.move([[-0.1, 0.03, 0.03]])
    assert robot.stop_reason == ""
    x_across = robot._to_world(np.array([1.0, 0.0, 0.0])) - robot.position
    assert abs(x_across[0]) > 0.99  # at the home yaw the jaw opens along the table's x
    robot.move([[0.1, 0.03, 0.03]])  # straight through the post at finger height
    assert robot.stop_reason == "collision" and robot.safety_stopped
    assert robot.position[0] < 0.0  # it stayed on the near side
    x = robot.position[0]
    robot.move([[x, 0.03, 0.12], [-0.021, 0.03, 0.12]])  # up, then a finger over the post: free
    assert robot.stop_reason == ""
    robot.move([[-0.021, 0.03, 0.01]])  # down onto the post top
    assert robot.stop_reason == "collision"
    assert robot.position[2] - FINGERTIP_DEPTH > 0.05 - 0.0011  # the fingertip on the top
    assert deepest[0] > -0.0012  # never more than the 1 mm collision tolerance (+ rounding)
    assert w.reading().collision_stops == 2 and not w.reading().gripper_fixture_collision


def test_fingertips_never_go_below_the_table_top(one_post_scenario):
    from cableroute.sim.mjcf import FINGERTIP_DEPTH

    w = CableWorld(one_post_scenario)
    robot = make_robots(w)[0]
    robot.move([[0.2, 0.2, 0.0]])  # aims the grasp point at the table surface
    assert robot.stop_reason == "collision"
    assert robot.position[2] - FINGERTIP_DEPTH > -robot.limits.contact_tolerance - 1e-9
    assert robot.grasp_height - FINGERTIP_DEPTH > 0.0  # a pick closes with the tips clear


def test_pick_needs_the_cable_between_the_jaws_not_near_them(one_post_scenario):
    w = CableWorld(one_post_scenario)
    robot = make_robots(w)[0]
    # the jaws across the cable (yaw along it): the cable runs between the fingers
    assert robot.pick(0.1, 0.0, 0.0).success
    robot.release()
    # jaws along the cable (yaw 90 deg): the fingers' width, not the opening, spans it: a finger
    # comes down on it or the cable is not between them
    assert not robot.pick(0.2, 0.0, np.pi / 2).success


def test_a_force_limited_place_yields_until_the_tension_eases(one_post_scenario):
    from cableroute.sim.robots import MotionLimits

    w = CableWorld(one_post_scenario)
    robot = make_robots(w, MotionLimits(stop_tension=5.0))[0]
    assert robot.pick(0.3, 0.0, 0.0, lift=0.02).success
    w.monitor.reset()
    robot.place(0.6, 0.0, lift=0.02)  # 30 cm further than the cable reaches
    assert robot.stop_reason == "force" and robot.safety_stopped and robot.holding
    assert robot.position[2] < 0.01  # it put the cable down where it stopped
    assert robot.tension() < 5.0
    reading = w.reading()
    assert reading.safety_stops == 1
    assert reading.sustained_held_strain < 0.05  # far from over-stretching (10 %)


def _wrap_and_straight(limits):
    """Two arms hold the cable 30 cm apart; robot 1 pulls it round a post, then, in a second
    world, two arms pull a cable straight. Returns both worlds' arms."""
    from cableroute.scenario.model import FixtureSpec

    w = CableWorld(straight_scenario(FixtureSpec("P", "single", (0.05, 0.04), (1,))))
    r0, r1 = make_robots(w, limits)
    assert r0.pick(-0.10, 0.0, 0.0, lift=0.02).success
    r0.place(-0.10, 0.0, lift=0.02)
    assert r1.pick(0.20, 0.0, 0.0, lift=0.02).success
    r1.move([[0.2, 0.12, 0.02]])  # the span now presses on the post
    w.run(0.2)
    s = CableWorld(straight_scenario())
    a, b = make_robots(s, limits)
    assert a.pick(-0.10, 0.0, 0.0, lift=0.02).success
    a.place(-0.10, 0.0, lift=0.02)
    assert b.pick(0.10, 0.0, 0.0, lift=0.02).success
    b.move([[0.12, 0.0, 0.02]])  # 1 cm beyond the span's length: taut, no post
    s.run(0.2)
    return (w, r0, r1), (s, a, b)


def test_the_pair_load_of_both_wrists_is_what_the_span_puts_on_a_post():
    from cableroute.sim.robots import MotionLimits
    from cableroute.sim.wrist import WristNoise

    (w, r0, r1), (s, a, b) = _wrap_and_straight(
        MotionLimits(noise=WristNoise.none(), stop_tension=1e9, stop_pair_load=None)
    )
    pair = np.linalg.norm(r0.wrist_force() + r1.wrist_force())
    post = w.reading().fixture_forces[0]
    assert post > 3.0 and abs(pair - post) < 0.2 * post + 0.5
    # pulled straight, both arms read a high tension but their forces cancel
    tension = min(a.tension(), b.tension())
    assert tension > 5.0 and np.linalg.norm(a.wrist_force() + b.wrist_force()) < 0.15 * tension


def test_the_pair_load_stop_fires_round_a_post_not_on_a_straight_pull():
    from cableroute.sim.robots import MotionLimits

    (w, r0, r1), (s, a, b) = _wrap_and_straight(MotionLimits(stop_tension=1e9, stop_pair_load=3.0))
    assert r1.stop_reason == "force" and r1.position[1] < 0.12 - 1e-3
    assert b.stop_reason == "" and b.position[0] == pytest.approx(0.12)


def test_a_loaded_arm_may_move_to_relieve_the_load_but_not_to_add_to_it(one_post_scenario):
    from cableroute.sim.robots import MotionLimits

    w = CableWorld(one_post_scenario)
    robot = make_robots(w, MotionLimits(stop_tension=5.0))[0]
    assert robot.pick(0.3, 0.0, 0.0, lift=0.02).success
    assert not robot.move([[0.6, 0.0, 0.02]]) and robot.stop_reason == "force"
    stopped_at = robot.position[0]
    assert robot.tension() > 5.0  # still loaded: nothing yielded yet
    assert not robot.move([[0.6, 0.0, 0.02]])  # further out: refused at once
    assert robot.position[0] < stopped_at + 0.005
    assert robot.move([[0.25, 0.0, 0.02]])  # back towards the clamp: relieves, goes through
    assert robot.tension() < 5.0


@pytest.mark.parametrize("shift", [0.0, 0.04])
def test_a_place_over_a_post_moves_off_it_with_place_shift(one_post_scenario, shift):
    """Off, the descent stops on the post top and the cable is let go there; with
    ``place_shift`` the arm puts it down beside the post instead."""
    from cableroute.sim.robots import MotionLimits

    w = CableWorld(one_post_scenario)
    robot = make_robots(w, MotionLimits(place_shift=shift))[0]
    assert robot.pick(0.1, 0.0, 0.0).success
    robot.place(0.0, 0.03)  # straight over the 5 cm post
    if shift == 0.0:
        assert robot.stop_reason == "collision" and robot.place_shifted == 0.0
        assert robot.position[2] > 0.05
    else:
        assert robot.stop_reason != "collision" and not w.reading().collision_stops
        assert 0.015 < robot.place_shifted <= shift
        assert robot.position[2] < 0.02  # down beside the post
        assert np.hypot(robot.position[0], robot.position[1] - 0.03) > 0.015


def test_an_axis_place_shift_moves_only_a_place_given_a_direction(one_post_scenario):
    from cableroute.sim.robots import MotionLimits

    w = CableWorld(one_post_scenario)
    robot = make_robots(w, MotionLimits(place_shift=0.04, place_shift_mode="axis"))[0]
    assert robot.pick(0.1, 0.0, 0.0).success
    robot.place(0.0, 0.03, along=np.array([0.0, 1.0]))  # over the post, free to move in +y
    assert robot.stop_reason != "collision" and 0.015 < robot.place_shifted <= 0.04 + 1e-9
    assert abs(robot.position[0]) < 0.003 and robot.position[1] > 0.03
