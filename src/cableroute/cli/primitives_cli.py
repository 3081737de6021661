"""Demonstrations and training of the learned primitives (``cableroute annotate``,
``cableroute train primitives``).

Examples::

    cableroute annotate --out data/prim --seeds 10000:10300 --workers 2
    cableroute annotate --out data/prim --seeds 10000:10300 --ray-address auto  # on a Ray cluster
    cableroute annotate --out data/prim-h --seeds 2100000:2100400 --distribution mixed
    # DAgger: the trained heatmap visits the states, the search labels them
    cableroute annotate --out data/prim-dagger --seeds 2000:2300 --visit-policy heatmap \
        --visit-weights runs/prim/heatmap --advance-prob 0.8
    cableroute train primitives data/prim --model heatmap --epochs 40 --out runs/heatmap
    cableroute train primitives data/prim --model both --epochs 40 --out runs/prim --install

``annotate`` is resumable: seeds whose ``seed-<n>.json`` is in the folder are skipped. It
refuses the ``hard`` suite's seeds, warns about the ``random`` benchmark's (0-199,
:mod:`cableroute.scenario.seeds`), and exits with status 1 when a seed failed (the first
reasons are printed; every one is in its ``seed-<n>.json``).
``train primitives`` resumes from ``<out>/<model>/checkpoint.pt``; ``--install`` copies the
final ``<model>.pt`` / ``<model>.json`` into the package's ``cableroute/weights/``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from cableroute.cli import argtypes
from cableroute.core.errors import CableRouteError

ANNOTATE_HELP = "generate demonstrations for the learned primitives by trial in simulation"
TRAIN_HELP = "train the heatmap / regression primitive networks"


DEFAULT_WORKERS = 2
"""``annotate --workers`` when not given."""

MAX_SEEDS = 1_000_000
"""Most annotator seeds one ``annotate`` run may take (weeks of simulation on one core)."""


def _seed_range(text: str) -> range:
    """The ``--seeds`` range, checked: non-empty, at most :data:`MAX_SEEDS`, and clear of the
    seeds held out for evaluation (:mod:`cableroute.scenario.seeds`)."""
    from cableroute.scenario.seeds import evaluation_overlap

    try:
        if ":" in text:
            a, b = text.split(":", 1)
            seeds = range(int(a), int(b))
        else:
            seeds = range(int(text))
    except ValueError:
        raise CableRouteError(f"--seeds must be N or START:END, got {text!r}") from None
    if seeds.start < 0 or len(seeds) == 0:
        raise CableRouteError(
            f"--seeds must be N >= 1 or START:END with 0 <= START < END, got {text!r}"
        )
    if len(seeds) > MAX_SEEDS:
        raise CableRouteError(f"--seeds {text}: {len(seeds):,} seeds; at most {MAX_SEEDS:,} a run")
    held = evaluation_overlap(seeds)
    if held is not None:
        suite, shared = held
        raise CableRouteError(
            f"--seeds {text}: seeds {shared.start}..{shared.stop - 1} are held out for the "
            f"{suite!r} evaluation (cableroute.scenario.seeds); annotate others"
        )
    return seeds


def add_annotate_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``cableroute annotate``."""
    p.add_argument("--out", required=True, help="dataset folder (created; resumed if it exists)")
    p.add_argument(
        "--seeds",
        default="10000:10100",
        help="annotator seeds: N (0..N-1) or START:END (default 10000:10100; 0-199 are the "
        "random benchmark's scenarios, 1000000-1999999 the held-out hard suite's)",
    )
    p.add_argument(
        "--workers",
        type=argtypes.positive,
        default=None,
        help=f"local worker processes (default {DEFAULT_WORKERS}; the CPUs of --ray-address local)",
    )
    p.add_argument(
        "--ray-address", default=None, help="run on a Ray cluster (auto, host:port, or local)"
    )
    p.add_argument(
        "--n-stretch",
        type=argtypes.positive,
        default=4,
        help="stretch candidates per demonstration",
    )
    p.add_argument(
        "--n-route",
        type=argtypes.positive,
        default=4,
        help="cross/insert candidates per demonstration",
    )
    p.add_argument(
        "--visit-policy",
        choices=("rule", "heatmap", "regression"),
        default="rule",
        help="policy that executes the steps before the annotated one (DAgger: a learned policy "
        "visits the states and its own action is tried among the candidates)",
    )
    p.add_argument("--visit-weights", default="", help="weights folder of a learned --visit-policy")
    p.add_argument(
        "--advance-prob",
        type=argtypes.real(0.0, 1.0),
        default=0.5,
        help="probability that the visiting policy first executes 1-3 steps",
    )
    p.add_argument(
        "--route-fraction",
        default="0.45:0.75",
        help="goal route length as a fraction of the cable, MIN:MAX (up to 0.9 puts fixtures "
        "near the loose end, as in the paper's scenarios)",
    )
    p.add_argument(
        "--distribution",
        choices=("random", "hard", "mixed"),
        default="random",
        help="scenarios: the random benchmark's generator (default), the hard generator's "
        "families, or both alternating by seed",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _fraction_range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(":", 1))
    except ValueError:
        raise CableRouteError(f"--route-fraction must be MIN:MAX, got {text!r}") from None
    if not 0.0 < lo <= hi < 1.0:
        raise CableRouteError(f"--route-fraction must satisfy 0 < MIN <= MAX < 1, got {text!r}")
    return lo, hi


def run_annotate(args: argparse.Namespace) -> int:
    """Run ``cableroute annotate``."""
    from cableroute.scenario.seeds import random_benchmark_overlap
    from cableroute.training.primitives.annotator import AnnotatorConfig, generate_dataset

    seeds = _seed_range(args.seeds)
    fractions = _fraction_range(args.route_fraction)
    shared = random_benchmark_overlap(seeds)
    if shared:
        print(
            f"warning: {len(shared)} of these seeds ({shared[0]}..{shared[-1]}) are scenarios of the "
            "random benchmark (gen:0-199); a policy trained on them is not measured there on "
            "unseen scenarios. Seeds 10000-999999 and from 2000000 up are free.",
            file=sys.stderr,
        )
    if args.visit_weights and args.visit_policy == "rule":
        raise CableRouteError(
            "--visit-weights is for a learned --visit-policy (heatmap or regression); the "
            "rule policy has no weights"
        )
    if args.workers is not None and args.ray_address not in (None, "local"):
        raise CableRouteError(
            f"--workers does not apply to the Ray cluster at --ray-address {args.ray_address} "
            "(it has its own CPUs; --ray-address local takes --workers)"
        )
    if args.visit_weights and not Path(args.visit_weights).is_dir():
        raise CableRouteError(f"--visit-weights {args.visit_weights}: no such folder")
    if args.visit_policy != "rule":
        from cableroute.primitives.registry import make_policy

        make_policy(args.visit_policy, args.visit_weights or None)  # unusable weights fail here
    argtypes.output_folder(args.out, "--out")
    cfg = AnnotatorConfig(
        n_stretch=args.n_stretch,
        n_route=args.n_route,
        advance_prob=args.advance_prob,
        route_fraction=fractions,
        visit_policy=args.visit_policy,
        visit_weights=str(Path(args.visit_weights).resolve()) if args.visit_weights else "",
        distribution=args.distribution,
    )
    t0 = time.perf_counter()
    res = generate_dataset(
        args.out,
        seeds,
        config=cfg,
        workers=DEFAULT_WORKERS if args.workers is None else args.workers,
        ray_address=args.ray_address,
        progress=not args.no_progress,
    )
    files = sum(len(r["files"]) for r in res)
    failed = [r for r in res if r["error"]]
    print(
        f"annotated {len(res)} seeds ({files} demonstrations, {len(failed)} errors) in "
        f"{time.perf_counter() - t0:.0f} s -> {args.out}"
    )
    for r in failed[:3]:
        reason = str(r["error"]).strip().splitlines()[0]
        print(f"seed {r['seed']}: {reason}", file=sys.stderr)
    if len(failed) > 3:
        print(f"... and {len(failed) - 3} more (each seed-<n>.json has its error)", file=sys.stderr)
    return 1 if failed else 0


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``cableroute train primitives``."""
    p.add_argument(
        "data",
        nargs="+",
        help="dataset folder(s) written by `cableroute annotate` (their seeds must not overlap)",
    )
    p.add_argument("--model", choices=("heatmap", "regression", "both"), default="both")
    p.add_argument(
        "--out", default="runs/primitives", help="output folder (one sub-folder per model)"
    )
    p.add_argument("--epochs", type=argtypes.positive, default=40)
    p.add_argument("--batch-size", type=argtypes.positive, default=32)
    p.add_argument(
        "--lr",
        type=argtypes.real(0.0, 10.0, low_open=True),
        default=None,
        help="default: 2e-3 heatmap, 5e-4 regression",
    )
    p.add_argument("--seed", type=argtypes.seed, default=0)
    p.add_argument(
        "--threads",
        type=argtypes.whole(1, 64),
        default=1,
        help="torch CPU threads (1 is fastest on a busy 2-core machine)",
    )
    p.add_argument(
        "--labels",
        choices=("rule-first", "best"),
        default="rule-first",
        help="label of a demonstration: the rule's action when it succeeded (default), or the "
        "best-scoring candidate",
    )
    p.add_argument(
        "--canvas-size",
        type=argtypes.whole(16, 512),
        default=None,
        help="canvas side in pixels, a multiple of 4 (the canvas covers 1 m; default 64, or "
        "that of the --init weights)",
    )
    p.add_argument(
        "--init",
        default="scratch",
        help="starting weights: scratch (default), shipped (fine-tune the package's weights on "
        "the new demonstrations) or a weights folder",
    )
    p.add_argument(
        "--frame",
        choices=("target", "table"),
        default="target",
        help="canvas frame: centred on the step's fixture and turned to the cable there "
        "(default), or the table seen from above (the paper's image)",
    )
    p.add_argument("--no-resume", action="store_true", help="ignore an existing checkpoint")
    p.add_argument(
        "--install", action="store_true", help="copy the final weights into cableroute/weights/"
    )
    p.add_argument("--no-progress", action="store_true")


def run_train(args: argparse.Namespace) -> int:
    """Run ``cableroute train primitives``."""
    from importlib import resources

    from cableroute.primitives.learned.canvas import size_problem
    from cableroute.training.primitives.train import init_canvas_size, train_primitives

    models = ("heatmap", "regression") if args.model == "both" else (args.model,)
    problem = "" if args.canvas_size is None else size_problem(args.canvas_size)
    if problem:
        raise CableRouteError(f"--canvas-size {problem}")
    argtypes.output_folder(args.out, "--out")
    argv = getattr(args, "_argv", None)
    if argv is None:  # under `cableroute train primitives ...`
        argv = sys.argv[3:] if sys.argv[1:3] == ["train", "primitives"] else sys.argv[1:]
    command = "cableroute train primitives " + " ".join(argv)
    for m in models:
        out = Path(args.out) / m
        desc = train_primitives(
            args.data,
            out,
            model=m,
            epochs=args.epochs,
            batch_size=args.batch_size,
            lr=args.lr,
            seed=args.seed,
            resume=not args.no_resume,
            progress=not args.no_progress,
            threads=args.threads,
            labels=args.labels,
            size=args.canvas_size or init_canvas_size(m, args.init, 64),
            frame=args.frame,
            init=args.init,
            command=command,
        )
        err = desc["val_errors_cm"].get("all", {})
        print(
            f"{m}: val pick {err.get('pick_mean', float('nan'))} cm, place "
            f"{err.get('place_mean', float('nan'))} cm ({desc['wall_time_s']} s) -> {out}"
        )
        if args.install:
            dest = Path(str(resources.files("cableroute") / "weights"))
            dest.mkdir(parents=True, exist_ok=True)
            for suffix in (".pt", ".json"):
                shutil.copy2(out / f"{m}{suffix}", dest / f"{m}{suffix}")
            print(f"installed {m} weights into {dest}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m cableroute.cli.primitives_cli annotate|train ...`` (same options as the
    ``cableroute annotate`` / ``cableroute train primitives`` subcommands)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m cableroute.cli.primitives_cli")
    sub = parser.add_subparsers(dest="command", required=True)
    add_annotate_arguments(sub.add_parser("annotate", help=ANNOTATE_HELP))
    add_train_arguments(sub.add_parser("train", help=TRAIN_HELP))
    args = parser.parse_args(argv)
    args._argv = argv[1:]
    try:
        return run_annotate(args) if args.command == "annotate" else run_train(args)
    except CableRouteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
