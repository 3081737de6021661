"""The arm's collision detection against the static scene: posts and the table top.

The grippers are MuJoCo mocap bodies and the posts and table are static, so MuJoCo generates no
contacts between them: a mocap finger driven into a post would pass through it. A real arm
stops when a joint-torque (or wrist-force) reading shows an unexpected contact; here the arm
checks, before each physics step of a motion, the signed distance between its gripper geoms
(two fingers, palm, arm link) and every post and the table top, and stops a motion before a step
that would push a geom deeper than a small tolerance into them (:meth:`SimRobot.move
<cableroute.sim.robots.SimRobot.move>`). Contacts with the cable are left to MuJoCo (the gripper
geoms collide with the flex).

The signed distance is :func:`cableroute.core.gripper.clearance`, closed-form numpy over a whole
planned path at once (the policies use it too, to pick where the open jaws fit); this module
decides which pose of a motion the detection refuses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def first_blocked(clear: NDArray[np.floating], start: float, tolerance: float) -> int | None:
    """Index of the first pose of a motion the collision detection refuses, or None.

    A pose is refused when it would bring a gripper geom more than ``tolerance`` (m) into a post
    or the table *and* deeper than the pose before it, so a gripper that touches can still move
    away.

    Args:
        clear: (T,) :func:`clearance` along the motion, m.
        start: clearance at the pose the motion starts from, m.
        tolerance: allowed penetration, m.
    """
    clear = np.asarray(clear, dtype=float)
    before = np.concatenate([[start], clear[:-1]])
    bad = np.nonzero((clear < -tolerance) & (clear < before))[0]
    return int(bad[0]) if bad.size else None


__all__ = ["first_blocked"]
