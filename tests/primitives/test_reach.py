"""The reach guard pulls place points back within the cable's reach, and only then."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cableroute.primitives.reach import limit_to_reach


def _straight(n: int = 50, length: float = 0.49) -> np.ndarray:
    x = np.linspace(0.0, length, n)
    return np.c_[x, np.zeros(n)]


def test_place_within_reach_is_kept():
    nodes = _straight()  # 1 cm spacing
    check = limit_to_reach(nodes, np.zeros((0, 2)), 21, np.array([0.1, 0.1]), anchor_node=1)
    assert not check.clamped
    assert np.allclose(check.place, [0.1, 0.1])
    assert check.available == pytest.approx(0.2)


def test_far_place_is_pulled_back_onto_the_reach_circle():
    nodes = _straight()
    check = limit_to_reach(
        nodes, np.zeros((0, 2)), 21, np.array([0.5, 0.0]), anchor_node=1, taut=0.9
    )
    assert check.clamped and check.required == pytest.approx(0.49)
    assert np.linalg.norm(check.place - nodes[1]) == pytest.approx(0.9 * 0.2)
    assert check.place[1] == pytest.approx(0.0)  # along the requested direction


def test_carrying_height_uses_up_reach():
    nodes = _straight()
    place = np.array([0.18, 0.0])  # 17 cm from node 1, 20 cm of cable
    assert not limit_to_reach(nodes, np.zeros((0, 2)), 21, place, taut=1.0).clamped
    lifted = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, taut=1.0, lift=0.15)
    assert lifted.clamped
    seg = float(np.linalg.norm(lifted.place - nodes[1]))
    assert math.hypot(seg, 0.15) == pytest.approx(0.2)


def test_cable_round_a_fixture_and_the_target_count():
    nodes = _straight()
    fixtures = np.array([[0.10, 0.015]])  # touches the held span: the cable bends round it
    place = np.array([0.0, 0.19])
    bare = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, taut=1.0)
    bent = limit_to_reach(nodes, fixtures, 21, place, taut=1.0)
    assert not bare.clamped and bent.clamped
    # via the target post the cable must go round: 0.1 + 0.09 + 0.09 > 0.2, pulled back toward it
    target = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, taut=1.0, target_xy=[0.1, 0.1])
    assert target.clamped
    assert np.linalg.norm(target.place - [0.1, 0.1]) < np.linalg.norm(place - [0.1, 0.1])
    # a target out of reach itself: the place goes just past the post (the least a cross can do)
    hopeless = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, taut=1.0, target_xy=[0.2, 0.1])
    assert hopeless.clamped and hopeless.required > hopeless.available
    assert np.linalg.norm(hopeless.place - [0.2, 0.1]) == pytest.approx(0.02)
    # the cable rises from the post's top, not from the table
    lifted = dict(taut=1.0, target_xy=[0.1, 0.1], lift=0.09)
    low = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, **lifted)
    high = limit_to_reach(nodes, np.zeros((0, 2)), 21, place, target_height=0.05, **lifted)
    assert np.linalg.norm(high.place - [0.1, 0.1]) > np.linalg.norm(low.place - [0.1, 0.1])
    # without a target, a place whose last way-point is out of reach is left alone
    far_post = np.array([[0.3, 0.0]])
    alone = limit_to_reach(nodes, far_post, 45, np.array([0.3, 0.3]), taut=1.0, lift=0.4)
    assert not alone.clamped


def test_degenerate_inputs_are_left_alone():
    nodes = _straight()
    assert not limit_to_reach(nodes, np.zeros((0, 2)), 1, np.array([9.0, 9.0])).clamped
    assert not limit_to_reach(nodes, np.zeros((0, 2)), 5, np.array([np.nan, 0.0])).clamped


def test_a_pick_next_to_the_anchor_is_fine():
    nodes = _straight()
    fixtures = np.array([[0.1, 0.01]])
    check = limit_to_reach(nodes, fixtures, 6, np.array([0.3, 0.0]), anchor_node=5)
    assert check.available == pytest.approx(0.01) and check.required > check.available
