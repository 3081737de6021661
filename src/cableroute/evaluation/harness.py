"""Evaluation orchestration: trials -> backend -> streamed, resumable results.

:func:`run_evaluation` runs a list of :class:`~cableroute.evaluation.trials.TrialSpec` on a
backend, appends each finished trial to ``DIR/results.jsonl`` at once (flush + fsync), keeps
``DIR/eval_info.json`` up to date, shows a progress bar (trials done, success so far, ETA) and
reports the throughput in episodes per minute. Run it again on the same directory and it skips
the trials already there: an interrupted evaluation loses no finished trial and repeats none.

Policies that cannot be built here (learned weights missing) are reported in one line each and
their trials are **skipped, not recorded**: a later run, once the weights exist, adds them to
the same results file. Trials the harness could not run (an unexpected exception) are recorded
with ``status: "error"`` and run again on the next resume.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import IO, Any

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.backends import EpisodeFn, make_backend, simulate
from cableroute.evaluation.config import EvalConfig
from cableroute.evaluation.lock import FolderLock
from cableroute.evaluation.results import (
    RESULTS_NAME,
    ResultsWriter,
    info_path,
    new_info,
    read_info,
    read_results,
    results_dir,
    write_info,
)
from cableroute.evaluation.trials import TrialSpec, resolve_scenario
from cableroute.execution.config import ExecutionConfig


@dataclass(frozen=True)
class EvalSummary:
    """What one call of :func:`run_evaluation` did.

    Attributes:
        results: the results file.
        info: the ``eval_info.json`` file.
        n_trials: trials asked for (including those of unavailable policies).
        n_already: trials found finished in the results file (not run again).
        n_run: trials run by this call.
        n_success: successes among the trials run by this call.
        n_errors: trials of this call the harness could not run (``status: "error"``).
        skipped: unavailable policy -> reason; their trials were not run.
        n_skipped: trials not run because their policy is unavailable.
        elapsed: wall time of the run, s (backend start-up included).
        episodes_per_minute: ``n_run / elapsed * 60`` (0 when nothing ran).
        backend: backend name.
        workers: worker processes used.
        interrupted: the run was stopped before the end (Ctrl-C).
    """

    results: Path
    info: Path
    n_trials: int
    n_already: int
    n_run: int
    n_success: int
    n_errors: int
    skipped: dict[str, str] = field(default_factory=dict)
    n_skipped: int = 0
    elapsed: float = 0.0
    episodes_per_minute: float = 0.0
    backend: str = "local"
    workers: int = 1
    interrupted: bool = False


def policy_problems(names: Sequence[str], weights: str | None = None) -> dict[str, str]:
    """Policies of ``names`` that cannot be built here, with the reason (one line each)."""
    from cableroute.primitives.registry import policy_problem

    out = {}
    for name in dict.fromkeys(names):
        why = policy_problem(name, weights)
        if why:
            out[name] = why
    return out


def weights_in_use(policies: set[str], weights: str | None = None) -> dict[str, str]:
    """SHA-256 of the weights each learned policy of a run loads (so that results of different
    weights are told apart)."""
    from cableroute.primitives.learned.policy import load_description
    from cableroute.primitives.registry import policy_entry

    out: dict[str, str] = {}
    for name in sorted(policies):
        try:
            if policy_entry(name).learned:
                out[name] = str(load_description(name, weights).get("sha256"))
        except CableRouteError:
            continue
    return out


def _comparable(key: str, value: Any) -> Any:
    """A recorded setting in a form that compares across versions: an execution config read
    back through :meth:`ExecutionConfig.from_dict` (an option added since reads as its
    default, which is how the older trials ran)."""
    if key != "execution" or not isinstance(value, dict):
        return value
    try:
        return ExecutionConfig.from_dict(value).to_dict()
    except (CableRouteError, TypeError, ValueError):
        return value


def check_same_execution(info: dict[str, Any], settings: dict[str, Any], where: Path) -> None:
    """Refuse to add trials to a results folder made with another execution or other weights.

    Raises:
        CableRouteError: the folder's trials ran differently (one line saying what differs).
    """
    old = info.get("config") or {}
    if "execution" not in old:
        raise CableRouteError(
            f"{where}: made by an older cableroute (no execution config recorded); "
            "use another --out folder"
        )
    for key in ("execution", "weights"):
        if _comparable(key, old.get(key)) != _comparable(key, settings.get(key)):
            raise CableRouteError(
                f"{where}: its trials ran with another {key} setting; use another --out folder"
            )
    shared = set(old.get("weights_sha256", {})) & set(settings["weights_sha256"])
    for name in sorted(shared):
        if old["weights_sha256"][name] != settings["weights_sha256"][name]:
            raise CableRouteError(
                f"{where}: its {name} trials ran with other weights; use another --out folder"
            )


def check_scenarios(specs: Sequence[TrialSpec]) -> None:
    """Load every named (not generated) scenario once, so a typo fails before any trial runs.

    Raises:
        ScenarioError: unknown or malformed scenario.
    """
    seen: set[tuple[str, str | None]] = set()
    for spec in specs:
        key = (spec.scenario, spec.cable)
        if spec.generated or key in seen:
            continue
        seen.add(key)
        resolve_scenario(spec)


def _progress(total: int, desc: str, enabled: bool, stream: IO[str]):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total, desc=desc, unit="trial", file=stream, dynamic_ncols=True, smoothing=0.1
    )


def run_evaluation(
    config: EvalConfig,
    out: str | Path,
    *,
    specs: Sequence[TrialSpec] | None = None,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    episode_fn: EpisodeFn | None = None,
    check_policies: bool = True,
    progress: bool = True,
    stream: IO[str] | None = None,
) -> EvalSummary:
    """Run (or resume) an evaluation into ``out``.

    Args:
        config: the evaluation (its trials, execution and weights), recorded in
            ``eval_info.json`` exactly as run.
        out: the evaluation folder (it gets ``results.jsonl`` and ``eval_info.json``; a path
            ending in ``results.jsonl`` names its folder). Locked while the run lasts.
        specs: run only these trials of ``config`` (default: all of :meth:`EvalConfig.specs`).
        backend: ``local`` (process pool), ``inline`` or ``ray``.
        workers: worker processes (default: number of cores; Ray: CPUs of a local instance).
        ray_address: Ray cluster address (``ray`` backend).
        episode_fn: replaces the simulated episode (tests); must be picklable for ``local``/``ray``.
        check_policies: skip the trials of policies that cannot be built here.
        progress: show a tqdm progress bar.
        stream: where messages and the progress bar go (default stderr).

    Returns:
        The summary of this run.

    Raises:
        CableRouteError: bad options, an unknown scenario, Ray missing; ``out`` is a file,
            cannot be written, holds files that are not an evaluation's, or holds an
            evaluation that ran with another execution or other weights.
        LockError: another evaluation is running on ``out``.
    """
    stream = stream or sys.stderr
    t_start = time.time()
    folder = results_dir(out)
    results = folder / RESULTS_NAME
    specs = list(config.specs() if specs is None else specs)
    n_trials = len(specs)
    weights = config.weights
    if episode_fn is None:
        episode_fn = partial(simulate, execution=config.execution, weights=weights)
    settings = config.to_dict()
    settings["weights_sha256"] = weights_in_use({s.policy for s in specs}, weights)

    skipped: dict[str, str] = {}
    n_skipped = 0
    if check_policies:
        skipped = policy_problems([s.policy for s in specs], weights)
        for name, why in skipped.items():
            n = sum(s.policy == name for s in specs)
            print(
                f"policy {name!r} is not available ({why}): skipping its {n} trials; "
                "run again once it is to add them",
                file=stream,
            )
            n_skipped += n
        specs = [s for s in specs if s.policy not in skipped]
    if isinstance(episode_fn, partial) and episode_fn.func is simulate:
        check_scenarios(specs)
    be = make_backend(backend, workers=workers, ray_address=ray_address)

    try:
        lock = FolderLock(folder, say=lambda msg: print(msg, file=stream)).acquire()
    except OSError as exc:  # a folder that cannot be created or written
        raise CableRouteError(f"{folder}: cannot write there ({exc.strerror})") from None
    try:
        return _run_locked(
            config,
            results,
            specs,
            be,
            episode_fn,
            settings,
            skipped,
            n_skipped,
            n_trials,
            t_start,
            progress,
            stream,
        )
    finally:
        lock.release()


def _run_locked(
    config: EvalConfig,
    results: Path,
    specs: list[TrialSpec],
    be: Any,
    episode_fn: EpisodeFn,
    settings: dict[str, Any],
    skipped: dict[str, str],
    n_skipped: int,
    n_trials: int,
    t_start: float,
    progress: bool,
    stream: IO[str],
) -> EvalSummary:
    """The part of :func:`run_evaluation` that runs with the folder's lock held."""
    suite = config.suite
    backend = be.name
    found = read_results(results)
    if found.truncated:
        print(f"{results}: ignoring an incomplete last line (interrupted run)", file=stream)
    if found.bad_lines:
        print(
            f"{results}: ignoring {len(found.bad_lines)} unreadable line(s): {found.bad_lines[:5]}",
            file=stream,
        )
    done = found.done_ids
    todo = [s for s in specs if s.id not in done]
    n_already = len(specs) - len(todo)
    if n_already:
        print(
            f"resuming {results}: {n_already} of {len(specs)} trials already finished, {len(todo)} to run",
            file=stream,
        )

    info_file = info_path(results)
    info = read_info(results)
    grid_differs = info is not None and info.get("config") != settings
    if info is None:
        info = new_info(protocol=config.protocol(), seeds=[s.seed for s in specs], config=settings)
    else:
        check_same_execution(info, settings, info_file)
        if {s.seed for s in specs} >= set(info.get("seeds", [])):
            # this run's grid covers every recorded trial (a raised --count): it is what the
            # folder's records are a run of, so its protocol and config describe them
            info["protocol"], info["config"] = config.protocol(), settings
    info["seeds"] = sorted(set(info.get("seeds", [])) | {s.seed for s in specs})
    run_entry: dict[str, Any] = {
        "started": t_start,
        "config": settings,
        "protocol": config.protocol(),
        "backend": backend,
        "n_trials": n_trials,
        "n_already": n_already,
        "skipped_policies": skipped,
    }
    if grid_differs:
        run_entry["note"] = "this run's trial grid differs from the folder's"
    info.setdefault("runs", []).append(run_entry)
    write_info(info_file, info)

    n_run = n_success = n_errors = 0
    outcomes: Counter[str] = Counter()
    bar = _progress(len(todo), suite, progress and bool(todo), stream)
    interrupted = False
    t0 = time.perf_counter()
    writer: ResultsWriter | None = None

    def count(result: str) -> None:
        nonlocal n_run, n_success, n_errors
        n_run += 1
        outcomes[result] += 1
        n_success += result == "success"
        n_errors += result == "error"

    pending = ""
    try:
        with ResultsWriter(results) as writer:
            for row in be.run(todo, episode_fn):
                rec = row.get("record")
                if row["status"] != "done" or rec is None:
                    pending = "error"
                else:
                    pending = (
                        "success" if rec.get("success") else (rec.get("failure_mode") or "other")
                    )
                writer.write(row)
                count(pending)
                if pending == "error":
                    first = row.get("error", "").splitlines()[0] if row.get("error") else "?"
                    msg = f"trial {row['id']} could not run: {first}"
                    (bar.write(msg, file=stream) if bar is not None else print(msg, file=stream))
                if bar is not None:
                    modes = " ".join(
                        f"{k}:{v}" for k, v in sorted(outcomes.items()) if k != "success"
                    )
                    bar.set_postfix_str(
                        f"success {n_success}/{n_run} {modes}".rstrip(), refresh=False
                    )
                    bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        if writer is not None and writer.count > n_run:
            count(pending)  # interrupted between writing a row and counting it
        if bar is not None:
            bar.close()
        elapsed = time.perf_counter() - t0
        epm = n_run / elapsed * 60.0 if n_run and elapsed > 0 else 0.0
        run_entry.update(
            finished=time.time(),
            n_run=n_run,
            n_success=n_success,
            n_errors=n_errors,
            elapsed=round(elapsed, 3),
            episodes_per_minute=round(epm, 3),
            workers=be.workers,
            interrupted=interrupted,
        )
        write_info(info_file, info)
        if n_run:
            print(
                f"ran {n_run} trials in {elapsed:.1f} s on {be.workers} {be.name} worker(s): "
                f"{epm:.2f} episodes/min; success {n_success}/{n_run}"
                + (f", {n_errors} could not run" if n_errors else ""),
                file=stream,
            )
    return EvalSummary(
        results=results,
        info=info_file,
        n_trials=n_trials,
        n_already=n_already,
        n_run=n_run,
        n_success=n_success,
        n_errors=n_errors,
        skipped=skipped,
        n_skipped=n_skipped,
        elapsed=elapsed,
        episodes_per_minute=epm,
        backend=be.name,
        workers=be.workers,
        interrupted=interrupted,
    )


THROUGHPUT_SCENARIOS = ("paper-1", "paper-2", "paper-3", "paper-4")


def throughput_config(policy: str = "rule", trials: int = 2, seed: int = 0) -> EvalConfig:
    """The small fixed set of :func:`measure_throughput`: paper-1..4 x ``trials`` seeds, ground
    truth, open loop."""
    return EvalConfig.for_suite(
        "custom",
        scenarios=THROUGHPUT_SCENARIOS,
        policies=(policy,),
        perception=("ground_truth",),
        loops=("open",),
        trials=trials,
        seed=seed,
    )


def measure_throughput(
    worker_counts: Sequence[int] = (1, 2),
    *,
    config: EvalConfig | None = None,
    backend: str = "local",
    episode_fn: EpisodeFn | None = None,
    stream: IO[str] | None = None,
) -> dict[int, float]:
    """Episodes per minute of the same trials with each worker count (fresh results each time).

    Returns:
        worker count -> episodes per minute (pool start-up included).
    """
    stream = stream or sys.stderr
    config = config or throughput_config()
    specs = config.specs()
    out: dict[int, float] = {}
    for w in worker_counts:
        with tempfile.TemporaryDirectory(prefix="cableroute-throughput-") as tmp:
            print(f"throughput: {len(specs)} episodes with {w} worker(s) ...", file=stream)
            summary = run_evaluation(
                config,
                Path(tmp),
                backend=backend,
                workers=w,
                episode_fn=episode_fn,
                progress=False,
                stream=stream,
            )
            out[w] = summary.episodes_per_minute
    return out


def default_out(suite: str) -> Path:
    """Default results directory of a suite: ``out/eval-<suite>`` under the current directory."""
    return Path("out") / f"eval-{suite}"


__all__ = [
    "EvalSummary",
    "THROUGHPUT_SCENARIOS",
    "check_scenarios",
    "default_out",
    "measure_throughput",
    "policy_problems",
    "run_evaluation",
    "throughput_config",
    "weights_in_use",
]
