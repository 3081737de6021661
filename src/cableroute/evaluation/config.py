"""One evaluation exactly as run: :class:`EvalConfig` builds the trials, states the protocol and
is written to ``eval_info.json``.

The trial grid (suite, scenarios, policies, cables, perception modes, loop modes, seeds) and the
execution every trial ran with (:class:`~cableroute.execution.config.ExecutionConfig`, its robot
limits included) and the weights folder are one value; the protocol text in ``eval_info.json``
is derived from it, so it cannot contradict what ran.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cableroute.core.errors import CableRouteError
from cableroute.core.types import LOOP_MODES, PERCEPTION_MODES
from cableroute.evaluation.trials import (
    DEFAULT_HARD,
    DEFAULT_RANDOM,
    DEFAULT_RANDOM_FIXTURES,
    DEFAULT_TRIALS,
    PAPER_POLICIES,
    PAPER_SCENARIOS,
    SUITES,
    TrialSpec,
    build_suite,
)
from cableroute.execution.config import ExecutionConfig
from cableroute.scenario.cables import PRESETS
from cableroute.scenario.seeds import HARD_SEED_BASE

EVAL_CONFIG_VERSION = 1


@dataclass(frozen=True)
class EvalConfig:
    """The options of one evaluation, resolved (no "suite default" left open).

    Attributes:
        suite: ``table1``, ``table2``, ``random``, ``hard`` or ``custom``.
        scenarios: scenario names or files (``random``, ``hard``: empty, generated from the
            seeds).
        policies: policy names.
        cables: cable presets replacing the scenario's cable (None: the scenario's own).
        perception: perception modes.
        loops: loop modes (``open``, ``closed``).
        trials: trials (seeds) per configuration (``random``, ``hard``: per generated scenario).
        seed: first trial seed (``hard``: offset into the held-out hard seeds).
        n_random: ``random``, ``hard``: number of generated scenarios.
        fixtures: ``random``: inclusive range of fixtures per generated scenario.
        execution: how every trial is executed (its ``closed_loop`` is set per trial from
            ``loops``; default: force-limited arms, as the CLI).
        weights: folder of the learned policies' weights (None: the shipped ones).
    """

    suite: str
    scenarios: tuple[str, ...] = ()
    policies: tuple[str, ...] = PAPER_POLICIES
    cables: tuple[str | None, ...] = (None,)
    perception: tuple[str, ...] = ("estimated",)
    loops: tuple[str, ...] = ("closed",)
    trials: int = DEFAULT_TRIALS
    seed: int = 0
    n_random: int = DEFAULT_RANDOM
    fixtures: tuple[int, int] = DEFAULT_RANDOM_FIXTURES
    execution: ExecutionConfig = field(
        default_factory=lambda: ExecutionConfig(closed_loop=True, force_limit=True)
    )
    weights: str | None = None

    def __post_init__(self) -> None:
        if self.suite not in SUITES:
            raise CableRouteError(
                f"unknown suite {self.suite!r}; choose one of {', '.join(SUITES)}"
            )
        for mode in self.perception:
            if mode not in PERCEPTION_MODES:
                raise CableRouteError(
                    f"unknown perception mode {mode!r}; choose one of {', '.join(PERCEPTION_MODES)}"
                )
        for loop in self.loops:
            if loop not in LOOP_MODES:
                raise CableRouteError(f"unknown loop mode {loop!r}; choose open or closed")
        for cable in self.cables:
            if cable is not None and cable not in PRESETS:
                raise CableRouteError(
                    f"unknown cable preset {cable!r}; known presets: {', '.join(PRESETS)}"
                )
        if self.seed < 0:
            raise CableRouteError(f"--seed must be >= 0, got {self.seed}")

    @classmethod
    def for_suite(cls, suite: str, **options: Any) -> EvalConfig:
        """A config with the suite's defaults for every option not given (or given as None)."""
        given = {k: v for k, v in options.items() if v is not None}
        defaults: dict[str, Any] = {
            "table1": {"scenarios": PAPER_SCENARIOS, "policies": PAPER_POLICIES},
            "table2": {
                "scenarios": ("paper-1",),
                "policies": ("heatmap",),
                "cables": tuple(PRESETS),
            },
            "random": {"policies": PAPER_POLICIES, "trials": 1},
            "hard": {"policies": PAPER_POLICIES, "trials": 1, "n_random": DEFAULT_HARD},
            "custom": {"policies": ("rule",)},
        }.get(suite, {})
        merged = {**defaults, **given}
        for key in ("scenarios", "policies", "cables", "perception", "loops"):
            if key in merged:
                merged[key] = tuple(merged[key])
        if "fixtures" in merged:
            merged["fixtures"] = tuple(int(v) for v in merged["fixtures"])
        return cls(suite=suite, **merged)

    def specs(self) -> list[TrialSpec]:
        """The trials, in the suite's order (policies innermost: compared on the same trials)."""
        return build_suite(
            self.suite,
            scenarios=list(self.scenarios) or None,
            policies=list(self.policies),
            cables=list(self.cables),
            perception=list(self.perception),
            loops=list(self.loops),
            trials=self.trials,
            seed=self.seed,
            n_random=self.n_random,
            fixtures=self.fixtures,
        )

    def execution_for(self, spec: TrialSpec) -> ExecutionConfig:
        """The execution config of one trial (its loop mode applied)."""
        return replace(self.execution, closed_loop=spec.closed_loop)

    def protocol(self) -> str:
        """The protocol in words, derived from the options."""
        return protocol_text(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (written to ``eval_info.json``)."""
        return {
            "format_version": EVAL_CONFIG_VERSION,
            "suite": self.suite,
            "scenarios": list(self.scenarios),
            "policies": list(self.policies),
            "cables": list(self.cables),
            "perception": list(self.perception),
            "loops": list(self.loops),
            "trials": self.trials,
            "seed": self.seed,
            "n_random": self.n_random if self.suite in ("random", "hard") else None,
            "fixtures": list(self.fixtures) if self.suite == "random" else None,
            "execution": self.execution.to_dict(),
            "weights": self.weights,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvalConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(
            suite=str(d["suite"]),
            scenarios=tuple(d.get("scenarios") or ()),
            policies=tuple(d.get("policies") or PAPER_POLICIES),
            cables=tuple(d.get("cables") or (None,)),
            perception=tuple(d.get("perception") or ("estimated",)),
            loops=tuple(d.get("loops") or ("closed",)),
            trials=int(d.get("trials") or DEFAULT_TRIALS),
            seed=int(d.get("seed") or 0),
            n_random=int(d.get("n_random") or DEFAULT_RANDOM),
            fixtures=tuple(d.get("fixtures") or DEFAULT_RANDOM_FIXTURES),  # type: ignore[arg-type]
            execution=ExecutionConfig.from_dict(d.get("execution") or {}),
            weights=d.get("weights"),
        )

    def weights_path(self) -> Path | None:
        """The weights folder as a path (None: the shipped weights)."""
        return None if self.weights is None else Path(self.weights)


_SUITE_WORDS = {
    "table1": "Paper Table I: scenarios {scenarios}",
    "table2": "Paper Table II: scenario {scenarios} with the cables {cables}",
    "random": (
        "Random benchmark: {n_random} generated scenarios (seeds {first}..{last}, {lo}..{hi} "
        "fixtures, single and channel mixed, goal reachable by construction)"
    ),
    "hard": (
        "Hard benchmark: {n_random} generated hard scenarios (seeds {first}..{last}, held out "
        "from training; families channels, zigzag, long_route, short_tail in turn: channels "
        "turned up to 60 deg from the route, zigzags of 5-7 posts, goals needing 85-100 % of "
        "the cable, 3-7 cm tails; straight, bent, curved and S-shaped initial cables; post radii "
        "0.8-2 cm, heights 3-8 cm; all seven cables; every goal feasible by the taut route round "
        "the post surfaces)"
    ),
    "custom": "Custom grid: scenarios {scenarios}",
}

_PERCEPTION_WORDS = {
    "ground_truth": "the ground-truth cable state",
    "estimated": "the estimated cable state (RGB-D -> segmentation -> Reeb graph -> CPD)",
}


def protocol_text(cfg: EvalConfig) -> str:
    """The protocol of ``cfg`` in words (for ``eval_info.json`` and reports)."""
    ex = cfg.execution
    lim = ex.limits
    robot = ex.robot_limits()
    cables = ", ".join(c or "own" for c in cfg.cables)
    first = cfg.seed + (HARD_SEED_BASE if cfg.suite == "hard" else 0)
    head = _SUITE_WORDS[cfg.suite].format(
        scenarios=", ".join(cfg.scenarios) or "generated",
        cables=cables,
        n_random=cfg.n_random,
        first=first,
        last=first + cfg.n_random - 1,
        lo=cfg.fixtures[0],
        hi=cfg.fixtures[1],
    )
    if cfg.suite in ("table1", "custom") and cfg.cables != (None,):
        head += f", cables {cables}"
    loops = " and ".join(
        "open loop (the initial plan executed, stopping at the first failed step)"
        if lp == "open"
        else (
            f"closed loop (re-planned after every step, {ex.retry_budget} extra steps allowed"
            + (
                "; before stopping as routed, a fixture the estimated cable does not realise "
                "by the judge's geometry is routed again)"
                if ex.confirm_route
                else ")"
            )
        )
        for lp in cfg.loops
    )
    alone = (
        f" ({robot.stop_tension_alone:g} N while one arm holds it alone)"
        if robot.stop_tension_alone is not None
        else ""
    )
    pair = (
        f" or {robot.stop_pair_load:g} N summed over both arms while both hold it"
        if robot.stop_pair_load is not None
        else ""
    )
    stop = f"{robot.stop_tension:g} N of cable tension at a wrist force/torque sensor{alone}{pair}"
    arms = (
        f"force-limited arms (a holding motion stops at {stop}, or at the cable's rated "
        "tension where it is lower)"
        if ex.force_limit
        else f"arms with a protective stop at {stop}"
    )
    trials = "one seeded trial" if cfg.trials == 1 else f"{cfg.trials} seeded trials"
    parts = [
        head,
        f"policies {', '.join(cfg.policies)}",
        " and ".join(_PERCEPTION_WORDS[m] for m in cfg.perception),
        loops,
        arms
        + ("; the reach guard on" if ex.reach_guard else "")
        + (
            f"; stretches held at least {100 * ex.stretch_standoff:g} cm from the fixture"
            if ex.stretch_standoff
            else ""
        )
        + (
            f"; places over a post moved up to {100 * ex.place_shift:g} cm to clear it"
            + (
                " (final cross/insert places, along the axis)"
                if ex.place_shift_mode == "axis"
                else ""
            )
            if ex.place_shift
            else ""
        )
        + (
            f"; a prediction its policy flags as far off replaced by the {ex.far_off_fallback} "
            "policy's action"
            if ex.far_off_fallback
            else ""
        )
        + (
            f"; every other retry of a failing step by the {ex.retry_fallback} policy"
            if ex.retry_fallback
            else ""
        )
        + (
            f"; no action on a state estimate less confident than {ex.min_confidence:g}"
            if ex.min_confidence
            else ""
        ),
        f"{trials} per configuration, the same seeds for every policy",
    ]
    judge = (
        "A trial succeeds if the strict physical judge finds the goal realised on the final "
        "simulated cable (every post passed on its goal side below its top and not at the "
        "cable's loose end, every channel crossed once between its posts below their tops, no "
        "post wrapped, the cable not through itself) and no step over-stretched the cable "
        f"(strain above {lim.max_edge_strain:.0%} or a post force above "
        f"{lim.max_fixture_force:g} N, sustained while a robot holds it). A failed trial counts "
        "under its over-stretching step, else its last failed step."
    )
    return "; ".join(parts) + ". " + judge
