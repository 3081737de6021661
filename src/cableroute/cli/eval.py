"""Run an evaluation suite (paper Sec. V-C) and stream its results to DIR/results.jsonl.

Each finished trial is appended at once; run the same command again to resume an interrupted
evaluation (finished trials are kept and not repeated). Policies whose learned weights are
missing are reported and their trials skipped; rerun later to add them. The options shared with
`route` and `demo` have the same defaults (estimated state, closed loop, force-limited arms).

Examples::

    cableroute eval table1                          # paper Table I scenarios x 3 methods x 5 trials
    cableroute eval table1 --perception ground_truth --loop open --no-force-limit --stretch-standoff 0  # the paper's protocol
    cableroute eval table2                          # paper Table II: 7 cables, heatmap
    cableroute eval random --count 200              # 200 generated scenarios (2-6 fixtures)
    cableroute eval hard                            # 200 hard scenarios, seeds held out from training
    cableroute eval hard --count 20 --policy rule --perception ground_truth --out out/eval-hard20
    cableroute eval custom --scenarios paper-1,default --policy rule --cables rope-red,usb-red \\
        --loop both --trials 3 --seed 10 --out out/eval-mine
    cableroute eval table1 --backend ray --ray-address auto
    cableroute eval table1 --list                   # print the trial ids, run nothing
    cableroute eval --throughput                    # episodes/min with 1 and 2 workers (rule policy)
    cableroute report out/eval-table1 --out out/report-table1
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator

from cableroute.cli import argtypes, options
from cableroute.cli.options import add_episode_options
from cableroute.core.errors import CableRouteError
from cableroute.evaluation.trials import DEFAULT_RANDOM_FIXTURES

HELP = "run an evaluation suite (table1, table2, random, hard, custom), resumable"


def _csv(text: str | None) -> list[str] | None:
    if text is None:
        return None
    items = [t.strip() for t in text.split(",") if t.strip()]
    return items or None


def _fixtures(text: str) -> tuple[int, int]:
    from cableroute.evaluation.trials import MAX_GENERATED_FIXTURES

    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
        else:
            lo = hi = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO-HI (e.g. 2-6) or N, got {text!r}") from None
    if not 1 <= lo <= hi <= MAX_GENERATED_FIXTURES:
        raise argparse.ArgumentTypeError(
            f"expected 1 <= LO <= HI <= {MAX_GENERATED_FIXTURES} (the most the generator "
            f"places), got {text!r}"
        )
    return lo, hi


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "suite",
        nargs="?",
        default=None,
        choices=["table1", "table2", "random", "hard", "custom"],
        help="suite to run (custom: the grid of --scenarios x --policy x ...)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="results folder, created or resumed; locked while the evaluation runs "
        "(default: out/eval-SUITE)",
    )
    p.add_argument(
        "--scenarios", default=None, help="comma-separated scenario names or .toml files"
    )
    p.add_argument(
        "--cables",
        default=None,
        help="comma-separated cable presets, 'default' for the scenario's own, 'all' for the 7 presets",
    )
    p.add_argument(
        "--trials",
        type=argtypes.positive,
        default=None,
        help="trials (seeds) per configuration (default: 5; random, hard: 1)",
    )
    p.add_argument(
        "--count",
        type=argtypes.positive,
        default=None,
        help="random and hard suites: number of generated scenarios (default: random 100, hard 200)",
    )
    p.add_argument(
        "--fixtures",
        type=_fixtures,
        default=DEFAULT_RANDOM_FIXTURES,
        help="random suite: fixtures per scenario, LO-HI",
    )
    p.add_argument(
        "--backend",
        default="local",
        choices=["local", "inline", "ray"],
        help="local process pool (default), inline (this process) or ray",
    )
    p.add_argument(
        "--workers",
        type=argtypes.positive,
        default=None,
        help="worker processes (default: number of cores)",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address (ray backend; default: start locally)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--list", action="store_true", help="print the trial ids and exit")
    p.add_argument(
        "--reach-guard",
        action="store_true",
        help="let the executor pull place points the cable cannot reach back (beyond the paper, "
        "docs/primitives.md; default: executed as given)",
    )
    add_episode_options(p, many=True)
    p.add_argument(
        "--throughput",
        action="store_true",
        help="measure episodes/min on a small fixed set (paper-1..4, rule) with 1 and 2 workers",
    )


def _cables(text: str | None) -> list[str | None] | None:
    from cableroute.scenario.cables import PRESETS

    items = _csv(text)
    if items is None:
        return None
    out: list[str | None] = []
    for it in items:
        if it == "all":
            out.extend(PRESETS)
        elif it in ("default", "-"):
            out.append(None)
        elif it in PRESETS:
            out.append(it)
        else:
            raise CableRouteError(
                f"unknown cable preset {it!r}; known presets: {', '.join(PRESETS)}, default, all"
            )
    return out


@contextlib.contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """Let ``kill PID`` stop an evaluation as Ctrl-C does: the pool is stopped, the folder's
    lock released and ``eval_info.json`` completed (``kill -9`` cannot be caught: the workers
    still end with it, and the next run takes the stale lock over)."""
    import signal
    import threading

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _check_applicable(args: argparse.Namespace, suite: str) -> None:
    """Refuse options that would be ignored with this suite and backend (one line saying where
    they apply).

    Raises:
        CableRouteError: an empty ``--out``; ``--count``, ``--fixtures`` or ``--scenarios``
            where the suite does not take them; ``--ray-address`` without ``--backend ray``; ``--workers`` with the
            inline backend or a Ray cluster.
    """
    if args.out is not None:
        argtypes.not_blank(args.out, "--out")  # before --list: "" is never a folder
    if args.count is not None and suite not in ("random", "hard"):
        raise CableRouteError(
            f"--count applies to the random and hard suites; {suite} has a fixed set of "
            "scenarios (use --trials for more seeds)"
        )
    if argtypes.given(args, "fixtures", DEFAULT_RANDOM_FIXTURES) and suite != "random":
        raise CableRouteError(f"--fixtures applies to the random suite only, not to {suite}")
    if args.scenarios and suite in ("random", "hard"):
        raise CableRouteError(
            f"--scenarios does not apply to the {suite} suite: it generates its scenarios "
            "(use --count and --seed, or the custom suite)"
        )
    if args.ray_address is not None and args.backend != "ray":
        raise CableRouteError(
            f"--ray-address needs --backend ray (the {args.backend} backend does not use Ray)"
        )
    if args.workers is not None and args.backend == "inline":
        raise CableRouteError("--workers does not apply to --backend inline (one trial at a time)")
    if args.workers is not None and args.ray_address is not None:
        raise CableRouteError(
            "--workers sets the CPUs of a local Ray instance; a Ray cluster (--ray-address) "
            "has its own"
        )


def _check_throughput(args: argparse.Namespace) -> None:
    """Refuse options ``--throughput`` ignores: it runs its own fixed set on local workers.

    Raises:
        CableRouteError: a suite, a suite option or an execution option given with
            ``--throughput``, or more than one policy.
    """
    ignored = [
        name
        for name, default in (
            ("suite", None),
            ("out", None),
            ("scenarios", None),
            ("cables", None),
            ("count", None),
            ("fixtures", DEFAULT_RANDOM_FIXTURES),
            ("backend", "local"),
            ("workers", None),
            ("ray_address", None),
            ("list", False),
            ("perception", options.DEFAULT_PERCEPTION),
            ("loop", options.DEFAULT_LOOP),
            ("weights", None),
            ("retry_budget", options.DEFAULT_RETRY_BUDGET),
            ("confirm_route", options.DEFAULT_CONFIRM_ROUTE),
            ("min_confidence", options.DEFAULT_MIN_CONFIDENCE),
            ("force_limit", options.DEFAULT_FORCE_LIMIT),
            ("far_off_fallback", options.DEFAULT_FAR_OFF_FALLBACK),
            ("retry_fallback", options.DEFAULT_RETRY_FALLBACK),
            ("stretch_standoff", options.DEFAULT_STRETCH_STANDOFF),
            ("place_shift", options.DEFAULT_PLACE_SHIFT),
            ("place_shift_mode", options.DEFAULT_PLACE_SHIFT_MODE),
        )
        if argtypes.given(args, name, default)
    ]
    if ignored:
        what = "a suite name" if ignored[0] == "suite" else "--" + ignored[0].replace("_", "-")
        if ignored[0] == "confirm_route":
            what = "--no-confirm-route"
        elif ignored[0] == "force_limit":
            what = "--no-force-limit"
        raise CableRouteError(
            f"--throughput runs its own fixed set (paper-1..4, 1 and 2 local workers): "
            f"{what} does not apply (it takes --policy, --trials and --seed)"
        )
    names = options.policies(args)
    if names is not None and len(names) > 1:
        raise CableRouteError(f"--throughput times one policy, got --policy {args.policy}")


def _throughput(args: argparse.Namespace) -> int:
    from cableroute.evaluation.harness import measure_throughput, throughput_config

    names = options.policies(args)
    config = throughput_config(
        policy=names[0] if names else "rule", trials=args.trials or 2, seed=args.seed
    )
    n = len(config.specs())
    counts = (1, 2)
    rates = measure_throughput(counts, config=config, backend="local")
    for w in counts:
        print(f"{w} worker(s): {rates[w]:.2f} episodes/min ({n} episodes)")
    speedup = rates[2] / rates[1] if rates[1] > 0 else 0.0
    print(
        f"episodes={n} episodes_per_min_1w={rates[1]:.2f} episodes_per_min_2w={rates[2]:.2f} "
        f"speedup_2w={speedup:.2f}"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    from cableroute.core.types import LOOP_MODES, PERCEPTION_MODES
    from cableroute.evaluation.config import EvalConfig
    from cableroute.evaluation.harness import check_scenarios, default_out, run_evaluation
    from cableroute.evaluation.lock import FolderLock
    from cableroute.evaluation.results import results_dir

    if args.throughput:
        _check_throughput(args)
        return _throughput(args)
    suite = args.suite or ("custom" if args.scenarios else None)
    if suite is None:
        raise CableRouteError(
            "name a suite (table1, table2, random, hard, custom) or give --scenarios"
        )
    if suite == "custom" and not args.scenarios:
        raise CableRouteError("the custom suite needs --scenarios (comma-separated names or files)")
    _check_applicable(args, suite)
    config = EvalConfig.for_suite(
        suite,
        scenarios=_csv(args.scenarios),
        policies=options.policies(args),
        cables=_cables(args.cables),
        perception=options.modes(args.perception, PERCEPTION_MODES),
        loops=options.modes(args.loop, LOOP_MODES),
        trials=args.trials,
        seed=args.seed,
        n_random=args.count if suite in ("random", "hard") else None,
        fixtures=tuple(args.fixtures) if suite == "random" else None,
        execution=options.execution_config(args, reach_guard=bool(args.reach_guard)),
        weights=options.weights_folder(args),
    )
    options.check_applicable(args, config.policies, loops=config.loops)
    specs = config.specs()
    if args.list:
        for s in specs:
            print(s.id)
        print(f"{len(specs)} trials", file=sys.stderr)
        return 0
    out = default_out(suite) if args.out is None else args.out
    FolderLock(results_dir(argtypes.output_folder(out, "--out"))).check()
    options.check_fallbacks(config.execution, config.weights)
    check_scenarios(specs)
    print(f"evaluation {suite}: {len(specs)} trials -> {out}", file=sys.stderr)
    with _stop_on_sigterm():
        summary = run_evaluation(
            config,
            out,
            specs=specs,
            backend=args.backend,
            workers=args.workers,
            ray_address=args.ray_address,
            progress=not args.no_progress,
        )
    total_done = summary.n_already + summary.n_run - summary.n_errors
    print(
        f"results: {summary.results} ({total_done} of {summary.n_trials} trials finished"
        + (f", {summary.n_skipped} skipped: policy unavailable" if summary.n_skipped else "")
        + ")",
        file=sys.stderr,
    )
    print(
        f"report:  cableroute report {summary.results.parent} --out {summary.results.parent / 'report'}",
        file=sys.stderr,
    )
    return 1 if summary.n_errors else 0
