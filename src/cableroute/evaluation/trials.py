"""Trial specifications and the evaluation suites of the paper (Sec. V-C).

A trial is fully defined by its :class:`TrialSpec`: the scenario (a shipped name, a scenario
file, ``gen:<seed>`` for a generated one, or ``hard:<seed>`` for a generated hard one), the policy, an optional cable preset that replaces
the scenario's cable, the perception mode, open or closed loop, and the trial seed (jitter of
the cable shape and fixtures, sensor noise). Running the same spec twice on one machine gives
the same episode record except for its wall-time fields (MuJoCo is deterministic).

Suites (:func:`build_suite`):

- ``table1``: paper-1..4 x {rule, regression, heatmap} x 5 trials, ground-truth perception
  (``perception="estimated"`` for the full pipeline), open loop: the paper's Table I.
- ``table2``: paper-1 x the 7 cable presets x heatmap x 5 trials, estimated perception: Table II.
- ``random``: ``n_random`` generated scenarios (2..6 fixtures, single and channel mixed) x
  {rule, regression, heatmap}, one trial each: the random benchmark.
- ``hard``: ``n_random`` (default 200) hard scenarios (angled channels, zigzags, long routes,
  short tails; :mod:`cableroute.scenario.hard`) with seeds held out from training
  (:mod:`cableroute.scenario.seeds`) x {rule, regression, heatmap}, one trial each.
- ``custom``: the grid of the given scenarios x policies x cables x perception x loop x trials.

Every suite's trial seeds are ``seed, seed + 1, ...`` and the same seeds are used for every
method, so methods are compared on the same perturbed scenarios (paired trials).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from cableroute.core.errors import CableRouteError
from cableroute.core.types import LOOP_MODES, PERCEPTION_MODES
from cableroute.scenario.cables import PRESETS
from cableroute.scenario.io import GENERATED_PREFIX, HARD_PREFIX, generated_seed, load_scenario
from cableroute.scenario.model import Scenario

SUITES = ("table1", "table2", "random", "hard", "custom")
PAPER_SCENARIOS = ("paper-1", "paper-2", "paper-3", "paper-4")
PAPER_POLICIES = ("rule", "regression", "heatmap")
DEFAULT_TRIALS = 5
DEFAULT_RANDOM = 100
DEFAULT_HARD = 200
DEFAULT_RANDOM_FIXTURES = (2, 6)
MAX_GENERATED_FIXTURES = 7
"""The most fixtures :func:`~cableroute.scenario.generate.generate_scenario` places on the
default table (it finds no valid scenario with 8: docs/decisions.md, "Bad input")."""

MAX_TRIALS = 1_000_000
"""Most trials one evaluation may hold (about two years of episodes on one core): a larger
``--count`` or ``--trials`` is refused before the trial list is built."""


def _check_size(n: int) -> None:
    """Refuse a grid of more than :data:`MAX_TRIALS` trials."""
    if n > MAX_TRIALS:
        raise CableRouteError(
            f"this evaluation would hold {n:,} trials; at most {MAX_TRIALS:,} (lower --count, "
            "--trials or the lists of scenarios, policies and cables)"
        )


@dataclass(frozen=True)
class TrialSpec:
    """One evaluation trial.

    Attributes:
        scenario: shipped scenario name, path to a scenario file, ``gen:<seed>`` or
            ``hard:<seed>``.
        policy: ``rule``, ``regression`` or ``heatmap``.
        cable: cable preset replacing the scenario's cable (its vertex count is kept), or None.
        perception: ``ground_truth`` or ``estimated``.
        closed_loop: re-plan after every step (False: the paper's open-loop protocol).
        seed: trial seed (scenario jitter and sensor noise).
        fixtures: generated scenarios only: inclusive range of the number of fixtures.

    How the trial is executed (force-limited arms, reach guard, limits) is the same for every
    trial of an evaluation and recorded once, in its
    :class:`~cableroute.evaluation.config.EvalConfig`.
    """

    scenario: str
    policy: str
    cable: str | None = None
    perception: str = "ground_truth"
    closed_loop: bool = False
    seed: int = 0
    fixtures: tuple[int, int] = DEFAULT_RANDOM_FIXTURES

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTION_MODES:
            raise CableRouteError(
                f"unknown perception mode {self.perception!r}; choose one of {', '.join(PERCEPTION_MODES)}"
            )
        if self.cable is not None and self.cable not in PRESETS:
            raise CableRouteError(
                f"unknown cable preset {self.cable!r}; known presets: {', '.join(PRESETS)}"
            )

    @property
    def id(self) -> str:
        """Stable, human-readable identifier: the same spec always has the same id."""
        loop = "closed" if self.closed_loop else "open"
        scen = self.scenario
        if scen.startswith(GENERATED_PREFIX) and tuple(self.fixtures) != DEFAULT_RANDOM_FIXTURES:
            scen = f"{scen}[{self.fixtures[0]}-{self.fixtures[1]}]"
        return f"{scen}|{self.policy}|{self.cable or '-'}|{self.perception}|{loop}|s{self.seed}"

    @property
    def generated(self) -> bool:
        """Whether the scenario is generated from a seed (``gen:`` or ``hard:``)."""
        return self.scenario.startswith((GENERATED_PREFIX, HARD_PREFIX))

    @property
    def loop(self) -> str:
        """``open`` or ``closed``."""
        return "closed" if self.closed_loop else "open"

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d = dataclasses.asdict(self)
        d["fixtures"] = list(self.fixtures)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialSpec:
        """Inverse of :meth:`to_dict` (older records' per-trial execution keys are ignored)."""
        return cls(
            scenario=str(d["scenario"]),
            policy=str(d["policy"]),
            cable=d.get("cable"),
            perception=str(d.get("perception", "ground_truth")),
            closed_loop=bool(d.get("closed_loop", False)),
            seed=int(d.get("seed", 0)),
            fixtures=tuple(int(v) for v in d.get("fixtures", DEFAULT_RANDOM_FIXTURES)),  # type: ignore[arg-type]
        )


def generated_name(seed: int) -> str:
    """Scenario string of the generated scenario with ``seed``."""
    return f"{GENERATED_PREFIX}{int(seed)}"


def hard_name(seed: int) -> str:
    """Scenario string of the generated hard scenario with ``seed``."""
    return f"{HARD_PREFIX}{int(seed)}"


def resolve_scenario(spec: TrialSpec) -> Scenario:
    """The base scenario of a trial (before the trial's jitter), with its cable override applied.

    Raises:
        ScenarioError: unknown scenario, malformed file, or bad generated-scenario string.
    """
    if spec.scenario.startswith(GENERATED_PREFIX):
        from cableroute.scenario.generate import generate_scenario

        seed = generated_seed(spec.scenario, GENERATED_PREFIX)
        scenario = generate_scenario(seed, n_fixtures=tuple(spec.fixtures))
    else:
        scenario = load_scenario(spec.scenario)
    if spec.cable is not None:
        cable = dataclasses.replace(PRESETS[spec.cable], vertices=scenario.cable.vertices)
        scenario = dataclasses.replace(scenario, cable=cable)
    return scenario


def grid(
    scenarios: Sequence[str],
    policies: Sequence[str],
    *,
    cables: Sequence[str | None] = (None,),
    perception: Sequence[str] = ("ground_truth",),
    loops: Sequence[str] = ("open",),
    trials: int = DEFAULT_TRIALS,
    seed: int = 0,
    fixtures: tuple[int, int] = DEFAULT_RANDOM_FIXTURES,
) -> list[TrialSpec]:
    """Every combination of the arguments, ``trials`` seeds ``seed .. seed + trials - 1`` each.

    The order is scenario, cable, perception, loop, seed, then policy (innermost), so that an
    interrupted run has compared the policies on the same trials.
    """
    if trials < 1:
        raise CableRouteError(f"--trials must be >= 1, got {trials}")
    for loop in loops:
        if loop not in LOOP_MODES:
            raise CableRouteError(f"unknown loop mode {loop!r}; choose open, closed or both")
    if not scenarios or not policies:
        raise CableRouteError("an evaluation needs at least one scenario and one policy")
    _check_size(
        len(scenarios) * len(cables) * len(perception) * len(loops) * trials * len(policies)
    )
    out = [
        TrialSpec(
            scenario=s,
            policy=p,
            cable=c,
            perception=m,
            closed_loop=(lp == "closed"),
            seed=seed + t,
            fixtures=fixtures,
        )
        for s, c, m, lp, t, p in itertools.product(
            scenarios, cables, perception, loops, range(trials), policies
        )
    ]
    return dedupe(out)


def dedupe(specs: Sequence[TrialSpec]) -> list[TrialSpec]:
    """``specs`` without repeated ids, first occurrence kept."""
    seen: set[str] = set()
    out = []
    for s in specs:
        if s.id not in seen:
            seen.add(s.id)
            out.append(s)
    return out


def _grid_size(
    n_random: int,
    reps: int,
    policies: Sequence[str],
    cables: Sequence[str | None] | None,
    perception: Sequence[str] | None,
    loops: Sequence[str],
) -> None:
    """:func:`_check_size` of a generated suite, before its scenarios are listed."""
    _check_size(
        n_random
        * reps
        * len(policies)
        * len(cables or (None,))
        * len(perception or ("ground_truth",))
        * len(loops)
    )


def build_suite(
    suite: str,
    *,
    scenarios: Sequence[str] | None = None,
    policies: Sequence[str] | None = None,
    cables: Sequence[str | None] | None = None,
    perception: Sequence[str] | None = None,
    loops: Sequence[str] = ("open",),
    trials: int | None = None,
    seed: int = 0,
    n_random: int = DEFAULT_RANDOM,
    fixtures: tuple[int, int] = DEFAULT_RANDOM_FIXTURES,
) -> list[TrialSpec]:
    """The trials of a named suite; any argument given overrides that suite's default.

    Args:
        suite: ``table1``, ``table2``, ``random``, ``hard`` or ``custom``.
        scenarios: scenario names (``random``, ``hard``: ignored, generated from ``seed``).
        policies: policy names.
        cables: cable presets (None in the list: the scenario's own cable).
        perception: perception modes.
        loops: ``open`` and/or ``closed``.
        trials: trials (seeds) per configuration (``random``, ``hard``: one per generated
            scenario).
        seed: first trial seed (``random``: first generator seed too; ``hard``: scenario ``i``
            is ``hard:<HARD_SEED_BASE + seed + i>``, and with one trial each its trial seed is
            that generator seed).
        n_random: ``random``, ``hard``: number of generated scenarios.
        fixtures: ``random``: inclusive range of the number of fixtures.

    Raises:
        CableRouteError: unknown suite, empty grid, or a bad option.
    """
    if suite == "table1":
        return grid(
            scenarios or PAPER_SCENARIOS,
            policies or PAPER_POLICIES,
            cables=cables or (None,),
            perception=perception or ("ground_truth",),
            loops=loops,
            trials=DEFAULT_TRIALS if trials is None else trials,
            seed=seed,
        )
    if suite == "table2":
        return grid(
            scenarios or ("paper-1",),
            policies or ("heatmap",),
            cables=cables or tuple(PRESETS),
            perception=perception or ("estimated",),
            loops=loops,
            trials=DEFAULT_TRIALS if trials is None else trials,
            seed=seed,
        )
    if suite == "random":
        if n_random < 1:
            raise CableRouteError(f"--count must be >= 1, got {n_random}")
        lo, hi = fixtures
        if not 1 <= lo <= hi <= MAX_GENERATED_FIXTURES:
            raise CableRouteError(
                f"--fixtures must be LO-HI with 1 <= LO <= HI <= {MAX_GENERATED_FIXTURES}, "
                f"got {lo}-{hi}"
            )
        out: list[TrialSpec] = []
        reps = 1 if trials is None else trials
        _grid_size(n_random, reps, policies or PAPER_POLICIES, cables, perception, loops)
        for i in range(n_random):
            for spec in grid(
                [generated_name(seed + i)],
                policies or PAPER_POLICIES,
                cables=cables or (None,),
                perception=perception or ("ground_truth",),
                loops=loops,
                trials=reps,
                seed=seed + i * reps,
                fixtures=(lo, hi),
            ):
                out.append(spec)
        return dedupe(out)
    if suite == "hard":
        from cableroute.scenario.seeds import HARD_SEED_BASE, HARD_SEED_SPAN

        if n_random < 1:
            raise CableRouteError(f"--count must be >= 1, got {n_random}")
        if seed < 0 or seed + n_random > HARD_SEED_SPAN:
            raise CableRouteError(
                f"the hard suite's scenarios are hard:{HARD_SEED_BASE}.."
                f"{HARD_SEED_BASE + HARD_SEED_SPAN - 1}: --seed + --count must be <= "
                f"{HARD_SEED_SPAN}, got {seed} + {n_random}"
            )
        reps = 1 if trials is None else trials
        _grid_size(n_random, reps, policies or PAPER_POLICIES, cables, perception, loops)
        out = []
        for i in range(n_random):
            gen_seed = HARD_SEED_BASE + seed + i
            out += grid(
                [hard_name(gen_seed)],
                policies or PAPER_POLICIES,
                cables=cables or (None,),
                perception=perception or ("ground_truth",),
                loops=loops,
                trials=reps,
                seed=gen_seed if reps == 1 else seed + i * reps,
            )
        return dedupe(out)
    if suite == "custom":
        if not scenarios:
            raise CableRouteError(
                "the custom suite needs --scenarios (comma-separated names or files)"
            )
        return grid(
            scenarios,
            policies or ("rule",),
            cables=cables or (None,),
            perception=perception or ("ground_truth",),
            loops=loops,
            trials=DEFAULT_TRIALS if trials is None else trials,
            seed=seed,
        )
    raise CableRouteError(f"unknown suite {suite!r}; choose one of {', '.join(SUITES)}")


__all__ = [
    "DEFAULT_HARD",
    "DEFAULT_RANDOM",
    "DEFAULT_TRIALS",
    "LOOP_MODES",
    "PAPER_POLICIES",
    "PAPER_SCENARIOS",
    "PERCEPTION_MODES",
    "SUITES",
    "TrialSpec",
    "build_suite",
    "dedupe",
    "generated_name",
    "hard_name",
    "grid",
    "resolve_scenario",
]
