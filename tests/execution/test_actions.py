"""The one pick-move-place implementation: the holding arm gives when a carry stops."""

from __future__ import annotations

import numpy as np

from cableroute.core.interfaces import GraspResult, PrimitiveAction
from cableroute.execution.actions import (
    GIVE_STEP,
    GIVE_TAUT,
    GIVE_TRIES,
    execute_action,
    give_tether,
    place_axis,
)


class FakeArm:
    """A robot whose carries stop on the wrist force ``stops`` times, then finish."""

    def __init__(self, name: str, position, pull=(0.0, 0.0, 0.0), stops: int = 0):
        self.name = name
        self._pos = np.array(position, dtype=float)
        self._pull = np.array(pull, dtype=float)
        self.stops = stops
        self.holding = False
        self.safety_stopped = False
        self.stop_reason = ""
        self.places: list[tuple[float, float]] = []
        self.moves: list[np.ndarray] = []

    def pick(self, x, y, yaw, lift=None, height=None) -> GraspResult:
        self.holding = True
        self._pos = np.array([x, y, 0.07])
        return GraspResult(True, "", (x, y), 5)

    def place(self, x, y, lift=None) -> None:
        self.places.append((x, y))
        stopped = self.stops > 0
        self.stops -= stopped
        self.safety_stopped, self.stop_reason = stopped, "force" if stopped else "touch"

    def move(self, path) -> None:
        self.moves.append(np.asarray(path, dtype=float))
        self._pos = np.asarray(path, dtype=float)[-1]

    def hold(self) -> None: ...

    def release(self) -> None:
        self.holding = False

    @property
    def position(self) -> np.ndarray:
        return self._pos.copy()

    def wrist_force(self) -> np.ndarray:
        return self._pull.copy()


def _cross() -> PrimitiveAction:
    return PrimitiveAction("cross", 1, (0.1, 0.0), 0.0, (0.1, 0.05), 20, hold_after=False)


def _nodes() -> np.ndarray:
    """A cable from a clamp 5 cm beside the holder at (0, 0), round a 30 cm loop to the holder,
    then on: the span behind the holder has plenty of slack."""
    from cableroute.core.geometry import resample_polyline

    corners = [(-0.05, 0.0), (-0.05, -0.3), (0.0, -0.3), (0.0, 0.0), (0.5, 0.0)]
    xy = resample_polyline(np.array(corners), 50)
    return np.column_stack([xy, np.full(50, 0.006)])


def _straight_nodes() -> np.ndarray:
    x = np.linspace(-0.3, 0.5, 50)
    return np.column_stack([x, np.zeros(50), np.full(50, 0.006)])


def test_a_stopped_carry_makes_the_holder_give_along_its_pull_and_carries_on() -> None:
    holder = FakeArm("robot0", (0.0, 0.0, 0.006), pull=(3.0, 4.0, 0.0))
    holder.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=1)
    done = execute_action([holder, mover], _cross(), _nodes(), {"cross": 0.07}, give=True)
    assert done.grasp.success and done.gave == GIVE_STEP
    assert len(mover.places) == 2 and mover.places[-1] == (0.1, 0.05)  # carried on to its place
    step = holder.moves[0][-1] - np.array([0.0, 0.0, 0.006])
    np.testing.assert_allclose(step, GIVE_STEP * np.array([0.6, 0.8, 0.0]), atol=1e-12)


def test_the_holder_gives_at_most_a_few_times_and_never_without_a_pull() -> None:
    holder = FakeArm("robot0", (0.0, 0.0, 0.006), pull=(5.0, 0.0, 0.0))
    holder.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=10)
    done = execute_action([holder, mover], _cross(), _nodes(), {"cross": 0.07}, give=True)
    assert done.gave == GIVE_TRIES * GIVE_STEP and len(mover.places) == 1 + GIVE_TRIES
    # a pull within the sensor's noise gives no direction: nothing moves
    weak = FakeArm("robot0", (0.0, 0.0, 0.006), pull=(0.3, 0.0, 0.0))
    weak.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=1)
    assert execute_action([weak, mover], _cross(), _nodes(), {"cross": 0.07}, give=True).gave == 0.0
    assert weak.moves == [] and len(mover.places) == 1
    # nobody holds: a stopped carry stays where it stopped
    alone = FakeArm("robot0", (0.0, 0.0, 0.3))
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=1)
    assert (
        execute_action([alone, mover], _cross(), _nodes(), {"cross": 0.07}, give=True).gave == 0.0
    )


def test_arms_without_the_force_limit_never_give() -> None:
    holder = FakeArm("robot0", (0.0, 0.0, 0.006), pull=(5.0, 0.0, 0.0))
    holder.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=1)
    assert execute_action([holder, mover], _cross(), _nodes(), {"cross": 0.07}).gave == 0.0
    assert holder.moves == [] and len(mover.places) == 1


def test_the_give_never_stretches_the_span_behind_the_holder() -> None:
    from cableroute.core.geometry import polyline_lengths, resample_polyline

    # the cable runs straight from the clamp to the holder: no give away from the clamp
    holder = FakeArm("robot0", (0.0, 0.0, 0.006), pull=(5.0, 0.0, 0.0))
    holder.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=1)
    done = execute_action([holder, mover], _cross(), _straight_nodes(), {"cross": 0.07}, give=True)
    assert done.gave == 0.0 and holder.moves == [] and len(mover.places) == 1
    # held 6 cm from the clamp with a little slack behind: the give stops at the tether
    xy = resample_polyline(np.array([(0.0, 0.0), (0.03, 0.01), (0.06, 0.0), (0.8, 0.0)]), 50)
    nodes = np.column_stack([xy, np.full(50, 0.006)])
    j = int(np.argmin(np.linalg.norm(xy - (0.06, 0.0), axis=1)))
    anchor, radius = give_tether(nodes, xy[j], clamp_length=0.01)
    np.testing.assert_allclose(anchor, xy[0] + 0.01 * np.array([0.9487, 0.3162]), atol=1e-4)
    assert radius == GIVE_TAUT * (polyline_lengths(xy)[j] - 0.01)
    holder = FakeArm("robot0", (*xy[j], 0.006), pull=(0.0, 5.0, 0.0))
    holder.holding = True
    mover = FakeArm("robot1", (0.4, 0.3, 0.3), stops=10)
    done = execute_action([holder, mover], _cross(), nodes, {"cross": 0.07}, give=True)
    anchor, radius = give_tether(nodes, xy[j])
    assert 0.0 < done.gave < GIVE_STEP and len(mover.places) == 2  # one short give, carried on
    assert np.linalg.norm(holder.position[:2] - anchor) <= radius + 1e-9


def _channel_points():
    from cableroute.core.types import FixturePoint

    return [
        FixturePoint("A.left", (0.2, 0.01), 1, "A", "channel"),
        FixturePoint("A.right", (0.2, -0.01), -1, "A", "channel"),
        FixturePoint("B", (0.4, 0.1), 1, "B", "single"),
    ]


def test_the_place_axis_points_past_the_channel_away_from_the_holder() -> None:
    posts = _channel_points()
    insert = PrimitiveAction("insert", 1, (0.1, 0.0), 0.0, (0.22, 0.0), 20, hold_after=False)
    np.testing.assert_allclose(place_axis(insert, posts, "A.left", (0.0, 0.0)), [1.0, 0.0])
    np.testing.assert_allclose(place_axis(insert, posts, "A.right", (0.5, 0.0)), [-1.0, 0.0])
    cross = PrimitiveAction("cross", 1, (0.3, 0.0), 0.0, (0.4, 0.13), 20, hold_after=False)
    np.testing.assert_allclose(place_axis(cross, posts, "B", (0.0, 0.0)), [0.0, 1.0])
    held = PrimitiveAction("stretch", 0, (0.1, 0.0), 0.0, (0.15, 0.0), 10, hold_after=True)
    assert place_axis(held, posts, "A.left", None) is None
    assert place_axis(insert, posts, "Z", (0.0, 0.0)) is None


def test_an_axis_shift_gives_the_final_place_a_direction_only() -> None:
    class AxisArm(FakeArm):
        def place(self, x, y, lift=None, along=None) -> None:
            self.alongs.append(along)
            super().place(x, y, lift)

    arms = [AxisArm("robot0", (0.0, 0.0, 0.006)), AxisArm("robot1", (0.1, 0.0, 0.006))]
    for arm in arms:
        arm.alongs = []
    arms[0].holding = True
    insert = PrimitiveAction("insert", 1, (0.1, 0.0), 0.0, (0.22, 0.0), 20, hold_after=False)
    execute_action(arms, insert, _straight_nodes(), {"insert": 0.07}, _channel_points())
    assert arms[1].alongs == [None]  # no target: no direction, as before
    execute_action(
        arms, insert, _straight_nodes(), {"insert": 0.07}, _channel_points(), shift_target="A.left"
    )
    np.testing.assert_allclose(arms[1].alongs[-1], [1.0, 0.0])
