"""One reproducible training pipeline: annotation -> training -> DAgger rounds -> evaluation.

``cableroute train pipeline --out DIR`` runs, in ``DIR``:

1. ``data/round-0``: the annotator labels ``seeds_per_round`` scenarios visited by the rule
   policy; ``weights/round-0``: the learned models trained on it;
2. for each DAgger round ``k >= 1``: ``data/round-k`` is labelled on states the round-``k-1``
   heatmap visits (:attr:`AnnotatorConfig.visit_policy`), and ``weights/round-k`` is trained on
   every round so far;
3. ``eval/<suite>``: the last round's weights evaluated on each suite.

Every stage resumes (the annotator skips finished seeds, training continues its checkpoint,
the evaluation skips finished trials), and a stage already finished with the same config is not
run again. ``DIR/manifest.json`` records every config, seed range, data fingerprint and weight
SHA-256, with each stage's wall time (and the annotation's episodes per minute), so the run can
be repeated and its weights traced: installed weights name their manifest.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from cableroute.core.errors import CableRouteError

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1
TRAIN_SEED_BASE = 2_000_000
"""First annotator seed of a pipeline: far from every evaluation suite's seeds."""

MODELS = ("heatmap", "regression")
"""The learned models a pipeline trains."""

EVAL_SUITES = ("table1", "table2", "random", "hard")
"""The evaluation suites a pipeline can end with (``custom`` needs a grid of its own)."""


@dataclass(frozen=True)
class PipelineConfig:
    """Options of one pipeline run (all recorded in the manifest).

    Attributes:
        seeds_per_round: annotator seeds per round.
        rounds: DAgger rounds after round 0 (0: annotate and train once).
        first_seed: the first annotator seed; round ``k`` uses the next ``seeds_per_round``.
        models: learned models to train (``heatmap``, ``regression``).
        epochs: training epochs per round.
        canvas_size: canvas side, px.
        distribution: the annotator's scenario source (see
            :class:`~cableroute.training.primitives.annotator.AnnotatorConfig`).
        advance_prob: probability that the visiting policy first executes planned steps.
        n_stretch, n_route: the annotator's stretch and cross/insert candidates per seed.
        suites: evaluation suites of the last round's weights.
        eval_count: scenarios of the generated suites (``random``, ``hard``).
        eval_trials: trials per configuration of the named suites (``table1``, ``table2``).
        workers: local worker processes of annotation and evaluation.
        ray_address: run annotation and evaluation on this Ray cluster instead.
        seed: training seed (split, initialisation, augmentation).
        init: ``scratch`` (random weights) or ``shipped``: every round fine-tunes the
            package's weights on the demonstrations so far, each model on the canvas size
            of its shipped weights (the demonstrations they were trained on need not be at
            hand).
    """

    seeds_per_round: int = 300
    rounds: int = 2
    first_seed: int = TRAIN_SEED_BASE
    models: tuple[str, ...] = ("heatmap", "regression")
    epochs: int = 40
    canvas_size: int = 96
    distribution: str = "mixed"
    advance_prob: float = 0.5
    n_stretch: int = 4
    n_route: int = 3
    suites: tuple[str, ...] = ("table1", "hard")
    eval_count: int = 200
    eval_trials: int = 5
    workers: int = 2
    ray_address: str | None = None
    seed: int = 0
    init: str = "scratch"

    def __post_init__(self) -> None:
        if self.init not in ("scratch", "shipped"):
            raise CableRouteError(f"--init must be scratch or shipped, got {self.init!r}")
        if self.seeds_per_round < 1 or self.rounds < 0 or self.epochs < 1 or self.workers < 1:
            raise CableRouteError(
                "--seeds-per-round, --epochs and --workers must be >= 1, --rounds >= 0"
            )
        unknown = [m for m in self.models if m not in MODELS]
        if unknown or not self.models:
            raise CableRouteError(
                f"--models: unknown {', '.join(map(repr, unknown)) or 'none given'}; "
                f"choose from {', '.join(MODELS)}"
            )
        if "heatmap" not in self.models and self.rounds:
            raise CableRouteError("DAgger rounds are visited by the heatmap: train it too")
        bad = [x for x in self.suites if x not in EVAL_SUITES]
        if bad:
            raise CableRouteError(
                f"--suites: unknown {', '.join(map(repr, bad))}; choose from {', '.join(EVAL_SUITES)}"
            )
        if self.eval_count < 1 or self.eval_trials < 1:
            raise CableRouteError("--eval-count and --eval-trials must be >= 1")
        from cableroute.primitives.learned.canvas import size_problem

        problem = size_problem(self.canvas_size)
        if problem:
            raise CableRouteError(f"--canvas-size {problem}")
        if self.first_seed < 0:
            raise CableRouteError(f"--first-seed must be >= 0, got {self.first_seed}")
        from cableroute.scenario.seeds import EVALUATION_SEED_RANGES

        last = self.first_seed + (self.rounds + 1) * self.seeds_per_round
        for suite, held in EVALUATION_SEED_RANGES.items():
            if self.first_seed < held.stop and held.start < last:
                raise CableRouteError(
                    f"annotator seeds {self.first_seed}..{last - 1} overlap the seeds held out "
                    f"for the {suite!r} evaluation ({held.start}..{held.stop - 1}); choose "
                    f"another --first-seed (default {TRAIN_SEED_BASE})"
                )

    def round_seeds(self, k: int) -> range:
        """Annotator seeds of round ``k``."""
        start = self.first_seed + k * self.seeds_per_round
        return range(start, start + self.seeds_per_round)


@dataclass
class Manifest:
    """``DIR/manifest.json``: what the pipeline did, stage by stage."""

    config: dict[str, Any]
    stages: dict[str, dict[str, Any]] = field(default_factory=dict)
    created: float = field(default_factory=time.time)
    format_version: int = MANIFEST_VERSION

    def save(self, out: Path) -> Path:
        """Write atomically, paths inside ``out`` written relative to it (:func:`portable`)."""
        path = out / MANIFEST_NAME
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(portable(asdict(self), out), indent=1))
        os.replace(tmp, path)
        return path

    @classmethod
    def load_or_new(cls, out: Path, config: dict[str, Any]) -> Manifest:
        """The folder's manifest (its config must equal ``config``), or a new one."""
        path = out / MANIFEST_NAME
        if not path.exists():
            return cls(config=config)
        data = read_manifest(path)
        if data["config"] != json.loads(json.dumps(config)):  # tuples read back as lists
            raise CableRouteError(
                f"{out} holds a pipeline run with another configuration; use another --out"
            )
        return cls(
            config=data["config"],
            stages=data["stages"],
            created=data.get("created", time.time()),
            format_version=data.get("format_version", MANIFEST_VERSION),
        )


def read_manifest(path: Path) -> dict[str, Any]:
    """A manifest's JSON, checked: an object whose ``config`` and ``stages`` are objects and
    each stage an object.

    Raises:
        CableRouteError: the file cannot be read, is not JSON, or is not a manifest; it names
            the file and what is wrong. The folder's data and weights are untouched: with the
            manifest moved aside, a new run resumes each stage from the files it finds.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise CableRouteError(f"cannot read the pipeline manifest {path}: {exc}") from None
    problem = None
    if not isinstance(data, dict):
        problem = f"it holds a JSON {type(data).__name__}, not an object"
    elif not isinstance(data.get("config"), dict):
        problem = "it has no 'config' object"
    elif not isinstance(data.setdefault("stages", {}), dict):
        problem = "its 'stages' is not an object"
    else:
        bad = [k for k, v in data["stages"].items() if not isinstance(v, dict)]
        if bad:
            problem = f"its stage {bad[0]!r} is not an object"
    if problem:
        raise CableRouteError(f"{path} is not a pipeline manifest: {problem}")
    return data


def portable(value: Any, root: Path) -> Any:
    """``value`` with every string that names a path inside ``root`` (as given or absolute)
    rewritten relative to ``root``: a manifest or weights JSON then holds no machine-local
    path (``/home/me/run/weights/round-0`` -> ``weights/round-0``)."""
    if isinstance(value, dict):
        return {k: portable(v, root) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [portable(v, root) for v in value]
    if isinstance(value, str):
        for base in {str(root), str(root.resolve())}:
            if value == base:
                return "."
            if value.startswith(base + os.sep):
                return value[len(base) + 1 :]
    return value


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _annotator_config(cfg: PipelineConfig, k: int, out: Path):
    from cableroute.training.primitives.annotator import AnnotatorConfig

    base = AnnotatorConfig(
        advance_prob=cfg.advance_prob,
        distribution=cfg.distribution,
        n_stretch=cfg.n_stretch,
        n_route=cfg.n_route,
    )
    if k == 0:
        return base
    visitor = out / "weights" / f"round-{k - 1}" / "heatmap"
    return replace(base, visit_policy="heatmap", visit_weights=str(visitor))


def _annotate(cfg: PipelineConfig, k: int, out: Path, manifest: Manifest, progress: bool) -> Path:
    from cableroute.training.primitives.annotator import generate_dataset
    from cableroute.training.primitives.dataset import done_seeds

    name = f"annotate/round-{k}"
    folder = out / "data" / f"round-{k}"
    seeds = cfg.round_seeds(k)
    acfg = _annotator_config(cfg, k, out)
    if manifest.stages.get(name, {}).get("done"):
        return folder
    t0 = time.perf_counter()
    results = generate_dataset(
        folder,
        seeds,
        config=acfg,
        workers=cfg.workers,
        ray_address=cfg.ray_address,
        progress=progress,
    )
    wall = time.perf_counter() - t0
    finished = done_seeds(folder)
    missing = [s for s in seeds if s not in finished]
    if missing:
        raise CableRouteError(f"{folder}: {len(missing)} seeds not annotated; run again to resume")
    manifest.stages[name] = {
        "done": True,
        "folder": str(folder.relative_to(out)),
        "seeds": [seeds.start, seeds.stop],
        "annotator": acfg.to_dict(),
        "seeds_run_now": len(results),
        "errors": sum(bool(r.get("error")) for r in results),
        "wall_time_s": round(wall, 1),
        "seeds_per_minute": round(len(results) / wall * 60.0, 2) if results and wall else None,
    }
    manifest.save(out)
    return folder


def _train(cfg: PipelineConfig, k: int, out: Path, manifest: Manifest, progress: bool) -> Path:
    from cableroute.training.primitives.train import init_canvas_size, train_primitives

    folders = [out / "data" / f"round-{i}" for i in range(k + 1)]
    dest = out / "weights" / f"round-{k}"
    for model in cfg.models:
        name = f"train/round-{k}/{model}"
        if manifest.stages.get(name, {}).get("done"):
            continue
        t0 = time.perf_counter()
        desc = train_primitives(
            folders,
            dest / model,
            model=model,
            epochs=cfg.epochs,
            seed=cfg.seed,
            size=init_canvas_size(model, cfg.init, cfg.canvas_size),
            init=cfg.init,
            progress=progress,
            command=f"cableroute train pipeline (round {k}, {model})",
        )
        manifest.stages[name] = {
            "done": True,
            "folder": str((dest / model).relative_to(out)),
            "data": [str(f.relative_to(out)) for f in folders],
            "fingerprint": desc["data"]["fingerprint"],
            "sha256": desc["sha256"],
            "init": desc.get("init"),
            "val_errors_cm": desc.get("val_errors_cm", {}).get("all", {}),
            "wall_time_s": round(time.perf_counter() - t0, 1),
        }
        manifest.save(out)
    return dest


def _weights_folder(dest: Path, models: tuple[str, ...]) -> Path:
    """One folder with every model's ``.pt``/``.json`` (what ``--weights`` takes)."""
    flat = dest / "all"
    flat.mkdir(parents=True, exist_ok=True)
    for m in models:
        for suffix in (".pt", ".json"):
            shutil.copy2(dest / m / f"{m}{suffix}", flat / f"{m}{suffix}")
    return flat


def _evaluate(cfg: PipelineConfig, weights: Path, out: Path, manifest: Manifest, progress: bool):
    from cableroute.evaluation.config import EvalConfig
    from cableroute.evaluation.harness import run_evaluation

    for suite in cfg.suites:
        name = f"eval/{suite}"
        if manifest.stages.get(name, {}).get("done"):
            continue
        generated = suite in ("random", "hard")
        econfig = EvalConfig.for_suite(
            suite,
            policies=(*cfg.models, "rule"),
            trials=None if generated else cfg.eval_trials,
            n_random=cfg.eval_count if generated else None,
            weights=str(weights),
        )
        summary = run_evaluation(
            econfig,
            out / "eval" / suite,
            backend="ray" if cfg.ray_address else "local",
            workers=cfg.workers,
            ray_address=cfg.ray_address,
            progress=progress,
        )
        manifest.stages[name] = {
            "done": summary.n_errors == 0 and not summary.interrupted,
            "folder": str((out / "eval" / suite).relative_to(out)),
            "config": econfig.to_dict(),
            "n_trials": summary.n_trials,
            "episodes_per_minute": round(summary.episodes_per_minute, 2),
        }
        manifest.save(out)


def run_pipeline(
    out: str | Path, config: PipelineConfig | None = None, *, progress: bool = True
) -> Manifest:
    """Run (or resume) the whole pipeline into ``out`` (module doc).

    Returns:
        The finished manifest; ``manifest.stages["final"]`` names the final weights folder.

    Raises:
        CableRouteError: ``out`` holds a run with another configuration, or a stage failed.
    """
    cfg = config or PipelineConfig()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    manifest = Manifest.load_or_new(root, json.loads(json.dumps(asdict(cfg))))
    t0 = time.perf_counter()
    dest = root
    for k in range(cfg.rounds + 1):
        _annotate(cfg, k, root, manifest, progress)
        dest = _train(cfg, k, root, manifest, progress)
    weights = _weights_folder(dest, cfg.models)
    manifest.stages["final"] = {
        "weights": str(weights.relative_to(root)),
        "sha256": {m: _sha256(weights / f"{m}.pt") for m in cfg.models},
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()},
    }
    manifest.save(root)
    _evaluate(cfg, weights, root, manifest, progress)
    manifest.stages["final"]["wall_time_s"] = round(time.perf_counter() - t0, 1)
    manifest.save(root)
    return manifest


def install_weights(out: str | Path, dest: str | Path) -> list[Path]:
    """Copy a finished pipeline's final weights and its manifest into ``dest`` (the package's
    ``weights/`` folder); every weights JSON names the manifest it came from.

    Raises:
        CableRouteError: the pipeline has not finished, or its manifest, final weights folder
            or a weights description is missing or damaged (nothing is copied then).
    """
    root = Path(out)
    path = root / MANIFEST_NAME
    if not path.exists():
        raise CableRouteError(f"{root}: no {MANIFEST_NAME}; run the pipeline first")
    final = read_manifest(path)["stages"].get("final")
    if not final:
        raise CableRouteError(f"{root}: the pipeline has not finished training")
    if not isinstance(final.get("weights"), str):
        raise CableRouteError(f"{path}: its 'final' stage names no weights folder")
    src = root / final["weights"]
    weights = sorted(src.glob("*.pt"))
    if not weights:
        raise CableRouteError(f"{root}: the final weights folder {src} holds no .pt file")
    descriptions = {}
    for pt in weights:  # every description read before anything is copied
        js = pt.with_suffix(".json")
        try:
            descriptions[pt] = json.loads(js.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise CableRouteError(f"cannot read the weights description {js}: {exc}") from None
        if not isinstance(descriptions[pt], dict):
            raise CableRouteError(f"{js} is not a weights description (not a JSON object)")
    target = Path(dest)
    target.mkdir(parents=True, exist_ok=True)
    copied = []
    manifest_name = "training-manifest.json"
    shutil.copy2(path, target / manifest_name)
    for pt in weights:
        js = pt.with_suffix(".json")
        desc = portable(descriptions[pt], root)
        desc["manifest"] = manifest_name
        shutil.copy2(pt, target / pt.name)
        (target / js.name).write_text(json.dumps(desc, indent=1))
        copied += [target / pt.name, target / js.name]
    return copied
