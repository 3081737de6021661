"""On-disk format of the primitive demonstrations (written by the annotator, read by training).

A dataset is a folder::

    meta.json                      {"format_version": 1, "kind": "cableroute-primitive-demos",
                                    "annotator": {...config...}, "canvas": {...}, "created": ...}
    demo-<seed:06d>-<kind>.npz     one demonstration (kind: stretch | cross | insert)
    seed-<seed:06d>.json           per-seed summary, written LAST: its presence marks the seed as
                                   done (resume skips it); lists the demo files or the error

Every ``.npz`` holds (table frame, metres, radians):

=================  ==========  ===================================================================
key                shape       meaning
=================  ==========  ===================================================================
format_version     ()          :data:`FORMAT_VERSION`
kind               ()          str: stretch / cross / insert
seed               ()          annotator seed (scenario ``generate_scenario(seed)`` + ``perturb``)
nodes              (N, 3)      cable nodes from the fixed end when the primitive starts
fixtures           (K, 2)      fixture points in spatial-state order
fixture_kind       (K,)        str: single / channel
fixture_group      (K,)        int: which physical fixture each point belongs to (channel pairs)
target_index       ()          the step's fixture point
target_sign        ()          its sign after the step (+1: left of the cable)
holder_xy          (2,)        where robot 0 holds the cable; NaN when nobody holds
pick, place        (2,)        the label: best pick / place point found
pick_yaw           ()          yaw used at the pick (``pick_yaw_at`` of the nearest node)
pick_node          ()          node nearest to the pick
score              ()          the annotator's score of the label (see annotator)
valid              ()          bool: the label met every success condition
reached            ()          cross/insert: target sign reached; stretch: signs unchanged
candidates         (M, 5)      every tried action: pick x, y, place x, y, yaw
candidate_scores   (M,)        their scores (same order)
strain, force      ()          monitor maxima of the label's replay
start_state        (S,)        MuJoCo ``mjSTATE_INTEGRATION`` state at the primitive's start
held_vertices      (H,)        cable vertices robot 0 holds at the start (H = 0: none)
held_eq            (H, 3)      their grasp-anchor offsets (``model.eq_data[:, 0:3]``)
held_yaw           ()          robot 0's yaw while holding
scenario           ()          str: the trial scenario as JSON (``scenario_to_dict``)
step_json          ()          str: the planned step (``dataclasses.asdict(Step)``) as JSON
after_valid_stretch ()         bool: (cross/insert) the preceding stretch was valid
=================  ==========  ===================================================================
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cableroute.core.errors import PrimitiveError

FORMAT_VERSION = 1
DATASET_KIND = "cableroute-primitive-demos"


@dataclass(frozen=True, eq=False)
class Demo:
    """One demonstration as loaded from disk (arrays as in the module table)."""

    path: Path
    kind: str
    seed: int
    nodes: NDArray[np.float64]
    fixtures: NDArray[np.float64]
    fixture_kind: tuple[str, ...]
    fixture_group: NDArray[np.int64]
    target_index: int
    target_sign: int
    holder_xy: NDArray[np.float64]
    pick: NDArray[np.float64]
    place: NDArray[np.float64]
    pick_node: int
    score: float
    valid: bool
    reached: bool
    data: dict[str, Any]

    @property
    def has_holder(self) -> bool:
        """Whether robot 0 holds the cable at the start."""
        return bool(np.all(np.isfinite(self.holder_xy)))


def demo_filename(seed: int, kind: str) -> str:
    """File name of one demonstration."""
    return f"demo-{int(seed):06d}-{kind}.npz"


def summary_filename(seed: int) -> str:
    """File name of a seed's summary (its presence marks the seed as done)."""
    return f"seed-{int(seed):06d}.json"


def save_demo(folder: str | Path, arrays: dict[str, Any]) -> Path:
    """Write one demonstration (keys as in the module table); returns the path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / demo_filename(int(arrays["seed"]), str(arrays["kind"]))
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, format_version=FORMAT_VERSION, **arrays)
    tmp.replace(path)
    return path


def load_demo(path: str | Path) -> Demo:
    """Read one demonstration.

    Raises:
        PrimitiveError: not a demonstration of a supported format version.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, TypeError, zipfile.BadZipFile, zlib.error) as exc:
        # EOFError: an empty file; BadZipFile, zlib.error: cut short or damaged; TypeError:
        # a bare .npy array
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PrimitiveError(f"cannot read demonstration {path}: {why}") from None
    try:
        version = int(data.get("format_version", -1))
    except (TypeError, ValueError):
        version = -1
    if version != FORMAT_VERSION:
        raise PrimitiveError(
            f"{path}: demonstration format_version {version}, expected {FORMAT_VERSION}"
        )
    try:
        return _demo(path, data)
    except KeyError as exc:
        raise PrimitiveError(f"{path}: demonstration without {exc}") from None
    except (TypeError, ValueError) as exc:
        raise PrimitiveError(f"{path}: malformed demonstration ({exc})") from None


def _demo(path: Path, data: dict[str, Any]) -> Demo:
    """The :class:`Demo` of an archive's arrays (KeyError: a key is missing)."""
    return Demo(
        path=path,
        kind=str(data["kind"]),
        seed=int(data["seed"]),
        nodes=np.asarray(data["nodes"], dtype=np.float64),
        fixtures=np.asarray(data["fixtures"], dtype=np.float64).reshape(-1, 2),
        fixture_kind=tuple(str(v) for v in data["fixture_kind"]),
        fixture_group=np.asarray(data["fixture_group"], dtype=np.int64),
        target_index=int(data["target_index"]),
        target_sign=int(data["target_sign"]),
        holder_xy=np.asarray(data["holder_xy"], dtype=np.float64).reshape(2),
        pick=np.asarray(data["pick"], dtype=np.float64).reshape(2),
        place=np.asarray(data["place"], dtype=np.float64).reshape(2),
        pick_node=int(data["pick_node"]),
        score=float(data["score"]),
        valid=bool(data["valid"]),
        reached=bool(data["reached"]),
        data=data,
    )


LABEL_CHOICES: tuple[str, ...] = ("rule-first", "best")
"""How training reads a demonstration's label from its candidates (:func:`choose_label`)."""


def choose_label(demo: Demo, choice: str = "rule-first") -> Demo:
    """The demonstration with its label taken from its tried candidates.

    * ``"best"``: the annotator's stored label, the best-scoring candidate;
    * ``"rule-first"``: the rule policy's action (candidate 0) whenever it succeeded in the
      simulator (score >= 0), the best candidate otherwise. Many candidates succeed with scores
      millimetres apart, so the best one is close to a random draw among them, which a network
      can only learn as a blurred mean. ``rule-first`` keeps the label a function of the state,
      and the annotator's search still corrects the rule where it fails (measurements:
      docs/decisions.md, "Rule-first labels").

    Raises:
        PrimitiveError: unknown ``choice``.
    """
    if choice not in LABEL_CHOICES:
        raise PrimitiveError(f"unknown label choice {choice!r}; use one of {LABEL_CHOICES}")
    cands = demo.data.get("candidates")
    scores = demo.data.get("candidate_scores")
    if choice == "best" or cands is None or scores is None or len(scores) == 0:
        return demo
    if float(scores[0]) < 0.0:
        return demo
    first = np.asarray(cands[0], dtype=np.float64)
    pick, place = first[0:2], first[2:4]
    node = int(np.argmin(np.linalg.norm(demo.nodes[:, :2] - pick, axis=1)))
    return replace(demo, pick=pick, place=place, pick_node=node, score=float(scores[0]))


def _identity(annotator: Any) -> Any:
    """What must match for a dataset to be resumed: the annotator options, with a visiting
    policy's weights known by their SHA-256 rather than by the path they were read from (a
    moved pipeline folder resumes)."""
    if not isinstance(annotator, dict) or not annotator.get("visit_weights_sha256"):
        return annotator
    return {k: v for k, v in annotator.items() if k != "visit_weights"}


def write_meta(folder: str | Path, meta: dict[str, Any]) -> Path:
    """Write (or keep) the dataset's ``meta.json``; an existing one must be compatible."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "meta.json"
    full = {"format_version": FORMAT_VERSION, "kind": DATASET_KIND, **meta}
    if path.exists():
        old = read_meta(folder)
        if _identity(old.get("annotator")) != _identity(full.get("annotator")):
            raise PrimitiveError(
                f"{folder} holds a dataset made with another annotator configuration; "
                "use a new folder (or the same options) to resume"
            )
        return path
    write_json_atomic(path, full, indent=2, sort_keys=True)
    return path


def write_json_atomic(path: str | Path, obj: Any, **dumps: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` through a temporary file and a rename: a run killed
    while writing leaves no half-written file (``dumps``: :func:`json.dumps` options)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, **dumps))
    tmp.replace(path)
    return path


def read_meta(folder: str | Path) -> dict[str, Any]:
    """The dataset's ``meta.json``.

    Raises:
        PrimitiveError: missing, unreadable, or of another format version.
    """
    path = Path(folder) / "meta.json"
    if not path.is_file():
        raise PrimitiveError(f"{folder} is not a primitive dataset (no meta.json)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise PrimitiveError(f"cannot read {path}: {exc}") from None
    if not isinstance(meta, dict):
        raise PrimitiveError(f"{path}: expected a JSON object")
    if meta.get("format_version") != FORMAT_VERSION or meta.get("kind") != DATASET_KIND:
        raise PrimitiveError(
            f"{path}: not a format_version {FORMAT_VERSION} {DATASET_KIND} dataset"
        )
    return meta


def done_seeds(folder: str | Path) -> set[int]:
    """Seeds whose summary is on disk (resume skips them)."""
    folder = Path(folder)
    if not folder.is_dir():
        return set()
    return {
        int(p.stem[len("seed-") :])
        for p in folder.glob("seed-*.json")
        if p.stem[len("seed-") :].isascii() and p.stem[len("seed-") :].isdigit()
    }


def load_dataset(folder: str | Path, *, valid_only: bool = True) -> list[Demo]:
    """Every demonstration of a dataset folder, sorted by (seed, kind).

    Args:
        folder: the dataset folder.
        valid_only: keep only demonstrations whose label met every success condition.
    """
    read_meta(folder)
    demos = [load_demo(p) for p in sorted(Path(folder).glob("demo-*.npz")) if ".tmp" not in p.name]
    if valid_only:
        demos = [d for d in demos if d.valid]
    return demos
