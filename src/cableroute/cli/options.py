"""The options every episode-running command shares, spelled once: ``route``, ``demo``, ``eval``.

``--policy``, ``--seed``, ``--perception``, ``--loop``, ``--retry-budget``, ``--confirm-route``,
``--min-confidence``, ``--force-limit``, ``--far-off-fallback``, ``--retry-fallback``,
``--stretch-standoff``, ``--place-shift`` and ``--weights`` mean the same in every command and
have the same defaults: the configuration of the README's results (estimated state, closed loop,
force-limited arms, the best shipped policy). ``eval`` also takes lists
(``--policy heatmap,rule``) and ``both`` for the modes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cableroute.cli import argtypes
from cableroute.core.errors import CableRouteError
from cableroute.core.types import LOOP_MODES, PERCEPTION_MODES
from cableroute.execution.config import PLACE_SHIFT_MODES, ExecutionConfig

DEFAULT_PERCEPTION = "estimated"
DEFAULT_LOOP = "closed"
DEFAULT_FORCE_LIMIT = True
DEFAULT_FAR_OFF_FALLBACK = "none"
DEFAULT_RETRY_FALLBACK = "none"
DEFAULT_STRETCH_STANDOFF = ExecutionConfig.stretch_standoff
DEFAULT_PLACE_SHIFT = ExecutionConfig.place_shift
DEFAULT_PLACE_SHIFT_MODE = ExecutionConfig.place_shift_mode
DEFAULT_RETRY_BUDGET = ExecutionConfig.retry_budget
DEFAULT_CONFIRM_ROUTE = ExecutionConfig.confirm_route
DEFAULT_MIN_CONFIDENCE = ExecutionConfig.min_confidence


def add_episode_options(p: argparse.ArgumentParser, *, many: bool = False) -> None:
    """Add the shared options; ``many``: lists of policies and ``both`` modes (``eval``)."""
    from cableroute.primitives.registry import policy_names

    names = ", ".join(policy_names())
    p.add_argument(
        "--policy",
        default=None,
        metavar="NAME" + ("[,NAME...]" if many else ""),
        help=f"{'comma-separated policies' if many else 'policy'} ({names}; default: "
        + ("the suite's" if many else "the best available")
        + ")",
    )
    p.add_argument(
        "--seed",
        type=argtypes.seed,
        default=0,
        help="trial seed: jitter of cable and fixtures, sensor noise"
        + (" (first seed of the suite)" if many else "")
        + " (default 0)",
    )
    modes = [*PERCEPTION_MODES, *(["both"] if many else [])]
    p.add_argument(
        "--perception",
        default=DEFAULT_PERCEPTION,
        choices=modes,
        help=f"cable state the policy sees (default: {DEFAULT_PERCEPTION})",
    )
    p.add_argument(
        "--loop",
        default=DEFAULT_LOOP,
        choices=[*LOOP_MODES, *(["both"] if many else [])],
        help=f"open: the paper's protocol; closed: re-plan after every step (default: {DEFAULT_LOOP})",
    )
    p.add_argument(
        "--retry-budget",
        type=argtypes.whole(0, 50),
        default=DEFAULT_RETRY_BUDGET,
        metavar="N",
        help="closed loop: planned steps allowed beyond the initial plan's length "
        f"(default: {DEFAULT_RETRY_BUDGET})",
    )
    p.add_argument(
        "--confirm-route",
        action=argparse.BooleanOptionalAction,
        default=DEFAULT_CONFIRM_ROUTE,
        help="closed loop: before stopping as routed, check the estimated cable with the "
        "judge's geometry and route again a post it ends short of (beyond the paper; "
        "default: on)",
    )
    p.add_argument(
        "--min-confidence",
        type=argtypes.real(0.0, 1.0),
        default=DEFAULT_MIN_CONFIDENCE,
        metavar="C",
        help="the robot does not act on a state estimate less confident than this: the "
        f"trial ends flagged (mode D) instead; 0 acts on any (default: {DEFAULT_MIN_CONFIDENCE:g})",
    )
    p.add_argument(
        "--force-limit",
        action=argparse.BooleanOptionalAction,
        default=DEFAULT_FORCE_LIMIT,
        help="force-limited arms: a holding arm stops at 6 N of wrist tension (12 N while both "
        "hold, 6 N pair load; beyond the paper; default: on)",
    )
    p.add_argument(
        "--far-off-fallback",
        default=DEFAULT_FAR_OFF_FALLBACK,
        metavar="NAME",
        help="policy whose action runs instead of a prediction its policy flags as far off, "
        "e.g. rule (beyond the paper; default: none, the far-off one runs)",
    )
    p.add_argument(
        "--retry-fallback",
        default=DEFAULT_RETRY_FALLBACK,
        metavar="NAME",
        help="closed loop: policy that acts on every other retry of a step seen failing, "
        "e.g. rule (beyond the paper; default: none, the episode's policy varies its own "
        "actions)",
    )
    p.add_argument(
        "--stretch-standoff",
        type=argtypes.real(0.0, 0.5),
        default=DEFAULT_STRETCH_STANDOFF,
        metavar="M",
        help="a stretch before a cross or insert holds the cable at least this far from the "
        f"fixture, m (beyond the paper; 0: off; default: {DEFAULT_STRETCH_STANDOFF:g})",
    )
    p.add_argument(
        "--place-shift",
        type=argtypes.real(0.0, 0.1),
        default=DEFAULT_PLACE_SHIFT,
        metavar="M",
        help="a place whose descent would land the gripper on a post moves to the nearest "
        f"point at most this far that clears it, m (beyond the paper; 0: off; default: "
        f"{DEFAULT_PLACE_SHIFT:g})",
    )
    p.add_argument(
        "--place-shift-mode",
        choices=PLACE_SHIFT_MODES,
        default=DEFAULT_PLACE_SHIFT_MODE,
        help="with --place-shift: ring moves any place over a post, in any direction; axis "
        "only the final place of a cross or insert, along its channel's axis away from the "
        f"holder (default: {DEFAULT_PLACE_SHIFT_MODE})",
    )
    p.add_argument(
        "--weights",
        default=None,
        metavar="DIR",
        help="folder of the learned policies' weights (heatmap.pt/.json, regression.pt/.json, as "
        "`cableroute train primitives` writes them; default: the shipped ones)",
    )


def modes(value: str, known: tuple[str, ...]) -> tuple[str, ...]:
    """``both`` -> every mode, else the one mode."""
    return tuple(known) if value == "both" else (value,)


def policies(args: argparse.Namespace) -> tuple[str, ...] | None:
    """The ``--policy`` list (None: not given), each name checked against the registry.

    Raises:
        CableRouteError: an unknown policy name.
    """
    from cableroute.primitives.registry import policy_entry

    if args.policy is None:
        return None
    names = tuple(dict.fromkeys(n.strip() for n in args.policy.split(",") if n.strip()))
    if not names:
        raise CableRouteError("--policy needs at least one name")
    for n in names:
        policy_entry(n)
    return names


def single_policy(args: argparse.Namespace) -> str:
    """The one policy of ``route``/``demo``, built (its weights loaded and checked) so that
    unusable weights fail here, before the episode (default: the best available; with
    ``--weights``, a better learned policy of that folder that cannot be used is named on
    stderr).

    Raises:
        CableRouteError: an unknown name, more than one, or the weights are unusable.
    """
    import sys

    from cableroute.primitives.registry import BEST_FIRST, best_policy, make_policy, policy_problem

    names = policies(args)
    folder = weights_folder(args)
    if names is None:
        best = best_policy(folder)
        if folder is not None:
            for better in BEST_FIRST[: BEST_FIRST.index(best)] if best in BEST_FIRST else ():
                why = policy_problem(better, folder)
                print(f"note: not using {better}: {why}", file=sys.stderr)
        return best
    if len(names) > 1:
        raise CableRouteError(f"--policy takes one name here, got {args.policy!r}")
    make_policy(names[0], folder)  # cached: the episode reuses it
    return names[0]


def weights_folder(args: argparse.Namespace) -> str | None:
    """The ``--weights`` folder, checked (None: the shipped weights).

    Raises:
        CableRouteError: no such folder.
    """
    if args.weights is None:
        return None
    path = Path(args.weights)
    if not path.is_dir():
        raise CableRouteError(f"--weights {args.weights}: no such folder")
    return str(path.resolve())


def execution_config(args: argparse.Namespace, **extra: object) -> ExecutionConfig:
    """The execution config of the shared options (``--loop both`` leaves it open loop: the
    evaluation sets the loop per trial).

    Raises:
        CableRouteError: ``--far-off-fallback`` or ``--retry-fallback`` names no registered
            policy.
    """
    fallback, retry = (
        _policy_option(getattr(args, name, "none"))
        for name in ("far_off_fallback", "retry_fallback")
    )
    return ExecutionConfig(
        closed_loop=args.loop == "closed",
        force_limit=bool(args.force_limit),
        far_off_fallback=fallback,
        retry_fallback=retry,
        stretch_standoff=float(getattr(args, "stretch_standoff", DEFAULT_STRETCH_STANDOFF)),
        place_shift=float(getattr(args, "place_shift", DEFAULT_PLACE_SHIFT)),
        place_shift_mode=str(getattr(args, "place_shift_mode", DEFAULT_PLACE_SHIFT_MODE)),
        retry_budget=int(getattr(args, "retry_budget", DEFAULT_RETRY_BUDGET)),
        confirm_route=bool(getattr(args, "confirm_route", DEFAULT_CONFIRM_ROUTE)),
        min_confidence=float(getattr(args, "min_confidence", DEFAULT_MIN_CONFIDENCE)),
        **extra,
    )


def check_fallbacks(config: ExecutionConfig, weights: str | None) -> None:
    """Build the policies ``--far-off-fallback`` and ``--retry-fallback`` name (learned ones
    from ``weights``), so that unusable weights fail here, not in the middle of an episode.

    Raises:
        CableRouteError: a fallback policy cannot be built (one line saying why).
    """
    from cableroute.primitives.registry import policy_problem

    for option, name in (
        ("--far-off-fallback", config.far_off_fallback),
        ("--retry-fallback", config.retry_fallback),
    ):
        why = policy_problem(name, weights) if name else ""
        if why:
            raise CableRouteError(f"{option} {name}: {why}")


def check_applicable(
    args: argparse.Namespace, policies: tuple[str, ...], *, loops: tuple[str, ...]
) -> None:
    """Refuse shared options that would change nothing given the others (``route``, ``demo``,
    ``eval``): an option set to its default is always accepted.

    Args:
        args: the parsed options.
        policies: the policies the episodes run (the suite's, for ``eval``; empty: chosen
            from ``--weights``, which then always applies).
        loops: the loop modes the episodes run.

    Raises:
        CableRouteError: a closed-loop option with only open-loop episodes,
            ``--min-confidence`` with only ground-truth perception, or ``--weights`` when no
            policy and no fallback is learned.
    """
    from cableroute.primitives.registry import policy_entry

    if "closed" not in loops:
        for name, default in (
            ("retry_budget", DEFAULT_RETRY_BUDGET),
            ("confirm_route", DEFAULT_CONFIRM_ROUTE),
        ):
            if argtypes.given(args, name, default):
                flag = "--" + name.replace("_", "-")
                if name == "confirm_route":
                    flag = "--no-confirm-route"
                raise CableRouteError(f"{flag} applies to the closed loop only, not --loop open")
        if _policy_option(getattr(args, "retry_fallback", "none")):
            raise CableRouteError(
                "--retry-fallback applies to the closed loop only, not --loop open"
            )
    if args.perception == "ground_truth" and argtypes.given(
        args, "min_confidence", DEFAULT_MIN_CONFIDENCE
    ):
        raise CableRouteError(
            "--min-confidence has no effect with --perception ground_truth (the true state is "
            "always confident)"
        )
    if args.weights is not None and policies:
        used = [*policies, getattr(args, "far_off_fallback", "none")]
        if "closed" in loops:
            used.append(getattr(args, "retry_fallback", "none"))
        if not any(policy_entry(n).learned for n in used if _policy_option(n)):
            raise CableRouteError(
                f"--weights {args.weights}: no learned policy here uses it "
                f"({', '.join(policies)}, no learned fallback)"
            )


def _policy_option(value: str) -> str:
    """A policy-naming option's value: ``""`` for none, else a registered name (checked)."""
    from cableroute.primitives.registry import policy_entry

    name = "" if value in ("", "none") else value
    if name:
        policy_entry(name)
    return name


def describe(policy: str, args: argparse.Namespace) -> str:
    """One line saying how an episode runs."""
    arms = "force-limited arms" if args.force_limit else "no force limit"
    return f"policy {policy}, perception {args.perception}, {args.loop} loop, {arms}"
