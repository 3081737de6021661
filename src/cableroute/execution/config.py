"""How an episode is run: loop mode, retry budget, failure-mode-A limits, robot limits."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from cableroute.core.errors import CableRouteError


@dataclass(frozen=True)
class Limits:
    """Thresholds of failure mode A (over-stretching).

    Attributes:
        max_edge_strain: largest allowed local strain of the cable (edge length / rest - 1).
        max_fixture_force: largest allowed contact force on one post, N.
    """

    max_edge_strain: float = 0.10
    max_fixture_force: float = 10.0


PROTECTIVE_TENSION = 15.0
"""N: the protective tension stop of every arm (a holding motion stops at this wrist tension
whatever the configuration; the simulated rod pulled straight reads about 8 % strain there and
saturates near 19 N, docs/decisions.md)."""

PROTECTIVE_PAIR_LOAD = 15.0
"""N: the protective pair-load stop (the summed force of both arms while both hold the cable:
about the force the held span puts on a post it is pulled round)."""

FORCE_LIMIT_TENSION = 12.0
"""N: the tension stop of force-limited arms while both hold the cable (the pair load watches
the posts then; this one the strain: the rod pulled straight reads about 6 % strain here)."""

FORCE_LIMIT_TENSION_ALONE = 6.0
"""N: the tension stop of a force-limited arm that holds the cable alone (the cable's force on
a post it is pulled round reaches the 10 N limit from about 6.5 N; docs/decisions.md)."""

FORCE_LIMIT_PAIR_LOAD = 6.0
"""N: the pair-load stop of force-limited arms: the magnitude of the sum of both arms' wrist
forces while both hold the cable, which is what the held span puts on the posts it is pulled
round (docs/decisions.md)."""


@dataclass(frozen=True)
class RobotLimits:
    """Protective limits every robot implementation honours while it holds the cable.

    A holding motion stops, yields back along its path until the load eases and puts the cable
    down as soon as, for ``sustain_time``, the tension a holding arm's own wrist force/torque
    sensor reads (the magnitude of ``Robot.wrist_force()``) exceeds ``stop_tension``
    (``stop_tension_alone`` while one arm holds the cable alone), or, while both arms hold it,
    the magnitude of the sum of their two wrist forces exceeds ``stop_pair_load``. Both are read from the arms' sensors (in the table frame, through their
    kinematics); a real cell's controller has them, never the cable's strain or the force on a
    fixture.

    Attributes:
        stop_tension: wrist tension at which a holding motion stops, N.
        stop_tension_alone: the same while one arm holds the cable alone, N (None: as
            ``stop_tension``).
        stop_pair_load: summed force of both holding arms at which a holding motion stops, N
            (None: no such stop).
        sustain_time: how long a load must stay above its stop, s (filters the sensor noise
            and the rod's ringing).
    """

    stop_tension: float = PROTECTIVE_TENSION
    stop_tension_alone: float | None = None
    stop_pair_load: float | None = PROTECTIVE_PAIR_LOAD
    sustain_time: float = 0.02


STRETCH_STANDOFF = 0.09
"""m: a stretch before a cross or insert holds the cable at least this far from the step's
fixture point (``ExecutionConfig.stretch_standoff``; docs/decisions.md, "The stretch stands
off")."""


PLACE_SHIFT = 0.0
"""m: how far a place over a post may move to clear it (``ExecutionConfig.place_shift``; off:
3 cm routed fewer `hard` training seeds, docs/decisions.md, "Places moved off the posts")."""


PLACE_SHIFT_MODES = ("ring", "axis")
"""How ``ExecutionConfig.place_shift`` moves a place (see ``place_shift_mode``)."""


RETRY_BUDGET = 10
"""Default closed-loop retry budget: steps beyond the initial plan. On 179 hard training
scenarios the heatmap routed 79 within 3, 94 within 6 and 104 within 10 (docs/decisions.md,
"The retry budget")."""


CONFIRM_MARGIN = 0.0
"""m: how much further past each post than the judge's :data:`~cableroute.execution.judge.
PAST_POST` a robot's own estimate must run before it believes a route finished
(``ExecutionConfig.confirm_margin``)."""


MIN_CONFIDENCE = 0.3
"""An estimate below this confidence has lost the cable (the tracker reports 0.05 when it
keeps stale nodes, 0 with nothing to see; a tracked cable reads 0.5-0.85): the robot does not
act on it (``ExecutionConfig.min_confidence``)."""


@dataclass(frozen=True)
class ExecutionConfig:
    """How an episode is run; recorded with every evaluation exactly as run.

    Attributes:
        closed_loop: re-plan from the observed state after every step (beyond the paper's
            open-loop protocol).
        retry_budget: closed loop only: planned steps allowed beyond the initial plan's length
            (:data:`RETRY_BUDGET`; each failed step re-planned from the observed state costs
            one).
        confirm_route: closed loop only: before a trial stops because the estimated state
            equals the goal, the robot applies the strict geometry of the judge
            (:func:`~cableroute.execution.judge.judge_route`) to its *estimated* nodes; the
            first fixture point in routing order it does not find realised (the cable ends
            short of it, crosses a channel twice, is wrapped round a post) is routed again
            (its step re-run, one step of the retry budget). Re-planning also varies the
            actions of a step the robot saw fail this way (beyond the paper; docs/decisions.md,
            "Confirming a route").
        confirm_margin: m the estimate must run past each post beyond the judge's own
            distance (:data:`CONFIRM_MARGIN`).
        min_confidence: the robot does not act on an observation less confident than this
            (:data:`MIN_CONFIDENCE`): a step whose stretch leaves the estimate lost stops
            before its cross or insert, and a trial whose estimate is lost before a step ends
            there (failure mode D), rather than grasp where the cable was. 0: act on any
            estimate, as before.
        limits: failure-mode-A thresholds.
        settle_time: time the cable is left to settle after both grippers let go, s.
        force_limit: force-limited arms (beyond the paper): a holding motion stops, yields
            back until the tension eases and puts the cable down once the tension at the arm's wrist reaches
            ``force_limit_tension``, and when a cross or insert stops so while the other arm
            holds, that arm gives along the pull it feels and the carry goes on
            (:func:`~cableroute.execution.actions.give_and_carry_on`); closed loop then
            re-plans from where the cable lies.
            Without it the arms keep their protective stops (:data:`PROTECTIVE_TENSION`,
            :data:`PROTECTIVE_PAIR_LOAD`).
        force_limit_tension: wrist tension at which a force-limited arm stops while both
            arms hold the cable, N.
        force_limit_tension_alone: the same while one arm holds it alone, N.
        force_limit_pair_load: summed force of both force-limited arms, while both hold the
            cable, at which they stop, N.
        lift_heights: carrying height of each primitive, m: a stretch drags the cable low,
            cross and insert lift it over the posts (docs/decisions.md).
        reach_guard: pull every policy's place point back within the cable's reach
            (:mod:`cableroute.primitives.reach`; beyond the paper, opt-in).
        reach_taut: fraction of the available cable length the guard lets a place use.
        stretch_standoff: m; a stretch before a cross or insert whose place lies closer than
            this to the step's fixture is moved back, away from the fixture, to this distance
            (as far as the cable behind the held node allows, :func:`~cableroute.execution.
            actions.give_tether`): holding the cable within a few centimetres of the fixture
            left too little cable to bend round it (beyond the paper; 0: off, as the paper;
            docs/decisions.md, "The stretch stands off").
        place_shift: m; a place whose descent would bring the gripper down on a post (a
            finger on its top: the cable was let go there, short of the place) moves to the
            nearest point at most this far where the closed jaws clear every post, found from
            the fixtures' known positions (:func:`~cableroute.core.gripper.clear_descent`;
            beyond the paper; 0: off).
        place_shift_mode: ``"ring"``: any place over a post moves, in any direction;
            ``"axis"``: only the final place of a cross or insert, and only along its channel's
            axis away from the holder (a cross: away from its post;
            :func:`~cableroute.execution.actions.place_axis`).
        far_off_fallback: the registered policy (:mod:`cableroute.primitives.registry`) whose
            action is executed instead when a policy flags its own prediction as far off
            (failure mode C's "far-off prediction"; the learned action is kept in the new
            action's ``info["fallback"]``); ``""`` (default): execute the far-off action, as
            the paper (with ``"rule"`` the heatmap routed 28 of 65 hard training scenarios
            instead of 27, 4 gained and 3 lost: docs/decisions.md).
        retry_fallback: closed loop: the registered policy that acts on every other retry of a
            step the robot saw fail (the 1st, 3rd, ... retry; the episode's own policy, its
            repeated actions varied, on the others): a retry then varies the policy as well as
            the pick and place (beyond the paper; docs/decisions.md, "Retries alternate
            policies"); ``""`` (default) or the episode's own policy: only the variations.
            Off by default: with ``"rule"`` the heatmap routed 196 instead of 189 of 200
            ``random`` scenarios but not more of the held-out ``hard`` ones.
    """

    closed_loop: bool = False
    retry_budget: int = RETRY_BUDGET
    confirm_route: bool = True
    confirm_margin: float = CONFIRM_MARGIN
    min_confidence: float = MIN_CONFIDENCE
    limits: Limits = field(default_factory=Limits)
    settle_time: float = 0.5
    force_limit: bool = False
    force_limit_tension: float = FORCE_LIMIT_TENSION
    force_limit_tension_alone: float = FORCE_LIMIT_TENSION_ALONE
    force_limit_pair_load: float = FORCE_LIMIT_PAIR_LOAD
    lift_heights: dict[str, float] = field(
        default_factory=lambda: {"stretch": 0.025, "cross": 0.07, "insert": 0.07}
    )
    reach_guard: bool = False
    reach_taut: float = 0.95
    stretch_standoff: float = STRETCH_STANDOFF
    place_shift: float = PLACE_SHIFT
    place_shift_mode: str = "ring"
    far_off_fallback: str = ""
    retry_fallback: str = ""

    def __post_init__(self) -> None:
        if isinstance(self.retry_budget, bool) or not isinstance(
            self.retry_budget, numbers.Integral
        ):
            raise CableRouteError(f"retry_budget must be a whole number, got {self.retry_budget!r}")
        if self.retry_budget < 0:
            raise CableRouteError(f"retry_budget must be >= 0, got {self.retry_budget}")
        if not (math.isfinite(self.stretch_standoff) and self.stretch_standoff >= 0):
            raise CableRouteError(
                f"stretch_standoff must be a finite distance >= 0 m, got {self.stretch_standoff}"
            )
        if not (math.isfinite(self.place_shift) and 0 <= self.place_shift <= 0.1):
            raise CableRouteError(
                f"place_shift must be a finite distance in 0..0.1 m, got {self.place_shift}"
            )
        if self.place_shift_mode not in PLACE_SHIFT_MODES:
            raise CableRouteError(
                f"place_shift_mode must be one of {PLACE_SHIFT_MODES}, "
                f"got {self.place_shift_mode!r:.40}"
            )
        if not (math.isfinite(self.min_confidence) and 0 <= self.min_confidence <= 1):
            raise CableRouteError(f"min_confidence must be in [0, 1], got {self.min_confidence}")
        if not (math.isfinite(self.confirm_margin) and self.confirm_margin >= 0):
            raise CableRouteError(
                f"confirm_margin must be a finite distance >= 0 m, got {self.confirm_margin}"
            )

    @property
    def loop(self) -> str:
        """``"open"`` or ``"closed"``."""
        return "closed" if self.closed_loop else "open"

    def robot_limits(self, max_tension: float | None = None) -> RobotLimits:
        """The protective limits the robots run with under this configuration; force-limited
        arms never pull harder than ``max_tension`` (the cable's rating,
        :attr:`~cableroute.scenario.cables.CableSpec.max_tension`; None: no rating)."""
        if not self.force_limit:
            return RobotLimits()
        cap = float("inf") if max_tension is None else float(max_tension)
        return RobotLimits(
            stop_tension=min(self.force_limit_tension, cap),
            stop_tension_alone=min(self.force_limit_tension_alone, cap),
            stop_pair_load=self.force_limit_pair_load,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form, with the robot limits it implies."""
        d = asdict(self)
        d["robot_limits"] = asdict(self.robot_limits())
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExecutionConfig:
        """Inverse of :meth:`to_dict` (unknown keys ignored; ``compliant`` of older records reads
        as ``force_limit``; their ``force_limit_fraction``/``compliance``, a fraction of the
        fixture-force limit that the arms no longer sense, is dropped; records without
        ``stretch_standoff``, ``confirm_route``, ``min_confidence``, ``retry_fallback`` or
        ``place_shift`` predate them: 0, off, 0, none and 0)."""
        d = dict(d)
        d.setdefault("stretch_standoff", 0.0)  # records from before the option had none
        d.setdefault("confirm_route", False)
        d.setdefault("min_confidence", 0.0)
        d.setdefault("retry_fallback", "")
        d.setdefault("place_shift", 0.0)
        if "compliant" in d:
            d.setdefault("force_limit", d.pop("compliant"))
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in known}
        if isinstance(kw.get("limits"), dict):
            kw["limits"] = Limits(**kw["limits"])
        if isinstance(kw.get("lift_heights"), dict):
            kw["lift_heights"] = {str(k): float(v) for k, v in kw["lift_heights"].items()}
        return cls(**kw)
