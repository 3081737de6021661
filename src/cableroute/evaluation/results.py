"""Streaming evaluation results: one JSON line per finished trial, resumable.

File layout of an evaluation directory::

    DIR/results.jsonl    one line per finished trial (appended, flushed and fsync'ed at once)
    DIR/eval_info.json   protocol, suite, seeds, config, package version, machine, runs

A line of ``results.jsonl`` (``format_version`` :data:`RESULTS_FORMAT_VERSION`)::

    {"format_version": 1, "id": "<TrialSpec.id>", "status": "done" | "error",
     "spec": {TrialSpec.to_dict()}, "record": {EpisodeRecord.to_dict()} | null,
     "error": "" | "<why the harness could not run the trial>",
     "timing": {"wall_time": s, "started": unix s, "finished": unix s, "worker": "host:pid"}}

``status == "done"`` means the episode ran; its outcome (success, failure mode, or an episode
error such as an unstable simulation) is in ``record``. ``status == "error"`` means the harness
itself could not run the trial (an unexpected exception); such trials are run again when the
evaluation is resumed. A reader keeps the last line of each id.

Resuming: :func:`read_results` tolerates a truncated last line (a run killed while writing);
:class:`ResultsWriter` cuts such a line off before appending, so nothing finished is lost and no
finished trial is repeated.
"""

from __future__ import annotations

import gzip
import json
import os
import platform
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from cableroute.core.errors import CableRouteError

RESULTS_FORMAT_VERSION = 1
EVAL_INFO_FORMAT_VERSION = 2
RESULTS_NAME = "results.jsonl"
INFO_NAME = "eval_info.json"

# Fields that change from run to run (timing); everything else of a row is deterministic.
WALL_TIME_KEYS = ("wall_time",)


@dataclass(frozen=True)
class ReadResult:
    """What :func:`read_results` found.

    Attributes:
        rows: the last row of every id, in file order of first appearance.
        truncated: the file ended with an incomplete line (ignored).
        bad_lines: 1-based numbers of other lines that were not valid JSON rows (ignored).
    """

    rows: list[dict[str, Any]] = field(default_factory=list)
    truncated: bool = False
    bad_lines: list[int] = field(default_factory=list)

    @property
    def done_ids(self) -> set[str]:
        """Ids of the trials whose episode ran (``status == "done"``)."""
        return {r["id"] for r in self.rows if r.get("status") == "done"}


def results_path(path: str | Path) -> Path:
    """The results file of ``path``: the file itself, or ``DIR/results.jsonl`` for a directory
    (``DIR/results.jsonl.gz``, an archived evaluation, when only that exists)."""
    p = Path(path)
    if p.is_dir() or (not p.suffix and not p.exists()):
        plain = p / RESULTS_NAME
        archived = p / (RESULTS_NAME + ".gz")
        return archived if archived.exists() and not plain.exists() else plain
    return p


RESULTS_PREFIX = b'{"format_version":'
"""How every line :class:`ResultsWriter` writes begins (a partial first line is recognised by it)."""


def results_dir(out: str | Path) -> Path:
    """The evaluation folder an evaluation writes to for ``out`` (``--out``), checked.

    ``out`` is a folder (created later if missing); ``DIR/results.jsonl`` is accepted for
    ``DIR``. A folder that already holds ``results.jsonl`` or ``eval_info.json`` must hold
    cableroute's (:func:`check_results_file`, :func:`check_info_file`).

    Raises:
        CableRouteError: ``out`` is a file, or the folder holds files that are not an
            evaluation's.
    """
    p = Path(out)
    if p.name == RESULTS_NAME:
        p = p.parent
    if p.exists() and not p.is_dir():
        raise CableRouteError(
            f"{p} is a file; --out names a folder (it gets {RESULTS_NAME} and {INFO_NAME})"
        )
    if p.is_dir():
        check_results_file(p / RESULTS_NAME)
        check_info_file(p / INFO_NAME)
    return p


def check_results_file(path: str | Path) -> None:
    """Refuse to append to (or repair) a file that is not a results file cableroute wrote.

    A missing or empty file is fine; otherwise its first record must be a results row
    (``format_version``, ``id``, ``spec``), or, when the file is one incomplete line (a run
    killed while writing its first row), begin as :class:`ResultsWriter` begins every line.

    Raises:
        CableRouteError: not a regular file, or not a cableroute results file.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        return
    if not p.is_file():
        raise CableRouteError(f"{p} is not a regular file; use another --out folder")
    if p.suffix == ".gz":
        import gzip

        try:
            with gzip.open(p, "rb") as fh:
                head = fh.read(1 << 20)
        except (OSError, EOFError):
            head = b"not gzip"
    else:
        with open(p, "rb") as fh:
            head = fh.read(1 << 20)
    if not head:
        return
    first, newline, _ = head.partition(b"\n")
    if not newline and len(head) < (1 << 20):
        if first.startswith(RESULTS_PREFIX):
            return  # an interrupted first row: ResultsWriter cuts it off
    else:
        try:
            row = json.loads(first)
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            row = None
        if isinstance(row, dict) and {"format_version", "id", "spec"} <= set(row):
            return
    raise CableRouteError(
        f"{p} is not a cableroute results file (its first line is not a results record); "
        "it is left untouched: use another --out folder"
    )


def check_info_file(path: str | Path) -> None:
    """Refuse to rewrite an ``eval_info.json`` that cableroute did not write.

    Raises:
        CableRouteError: the file exists and is not an evaluation's info file.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        return
    raw = b""
    try:
        raw = p.read_bytes() if p.is_file() else b""
        info = json.loads(raw.decode("utf-8")) if p.is_file() else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        info = None
    if info is None and p.is_file() and _cut_short(raw):
        raise CableRouteError(
            f"{p} is damaged (empty or cut short: an interrupted write?); the finished trials "
            f"in {RESULTS_NAME} are kept: remove {p.name} to resume them (the folder's "
            "execution options then cannot be checked)"
        )
    if not (isinstance(info, dict) and "format_version" in info and "runs" in info):
        raise CableRouteError(
            f"{p} is not a cableroute {INFO_NAME}; it is left untouched: use another --out folder"
        )


INFO_PREFIX = b'{\n "format_version": '
"""How every ``eval_info.json`` :func:`write_info` writes begins."""


def _cut_short(raw: bytes) -> bool:
    """Whether unreadable ``eval_info.json`` bytes are an interrupted write of cableroute's:
    nothing (or only NUL bytes, as a crash can leave), or a prefix of what it writes."""
    text = raw.rstrip(b"\0")
    return not text.strip() or text.startswith(INFO_PREFIX) or INFO_PREFIX.startswith(text)


def info_path(results: str | Path) -> Path:
    """``eval_info.json`` next to a results file."""
    return results_path(results).parent / INFO_NAME


def read_results(path: str | Path) -> ReadResult:
    """Read a results file (missing file: no rows).

    Raises:
        CableRouteError: the file is not a results file (a newer format version).
    """
    p = results_path(path)
    if not p.exists():
        return ReadResult()
    data = gzip.decompress(p.read_bytes()) if p.suffix == ".gz" else p.read_bytes()
    lines = data.split(b"\n")
    truncated = False
    if lines and lines[-1] == b"":
        lines.pop()
    elif lines:
        # no newline at the end: the last line was being written when the run stopped
        truncated = True
        lines.pop()
    by_id: dict[str, dict[str, Any]] = {}
    bad: list[int] = []
    for no, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        try:
            row = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            bad.append(no)
            continue
        if row_problem(row):
            bad.append(no)
            continue
        version = int(row.get("format_version", 0))
        if version > RESULTS_FORMAT_VERSION:
            raise CableRouteError(
                f"{p}: line {no} has results format_version {version}; this cableroute reads "
                f"<= {RESULTS_FORMAT_VERSION} (upgrade cableroute)"
            )
        by_id.pop(row["id"], None)  # the last row of an id wins, at its latest position
        by_id[row["id"]] = row
    return ReadResult(rows=list(by_id.values()), truncated=truncated, bad_lines=bad)


def row_problem(row: Any) -> str:
    """What makes ``row`` unusable as a results row (``""``: nothing). Checked: an object with a
    string ``id``, an integer ``format_version``, a ``spec`` naming its scenario and policy, a
    known ``status``, and a ``record`` that is null or an object whose ``success``, ``steps``
    and ``failure_mode`` have their types."""
    if not isinstance(row, dict):
        return "not an object"
    version = row.get("format_version", 0)
    if (
        not isinstance(row.get("id"), str)
        or isinstance(version, bool)
        or not isinstance(version, int)
    ):
        return "no id or format_version"
    spec = row.get("spec")
    if not isinstance(spec, dict) or not all(
        isinstance(spec.get(k), str) for k in ("scenario", "policy")
    ):
        return "no trial spec"
    if row.get("status", "done") not in ("done", "error"):
        return "unknown status"
    rec = row.get("record")
    if rec is None:
        return "" if row.get("status") == "error" else "no record"
    if not isinstance(rec, dict):
        return "record is not an object"
    steps = rec.get("steps", [])
    if not isinstance(steps, list) or not all(isinstance(st, dict) for st in steps):
        return "steps are not objects"
    if not isinstance(rec.get("success", False), bool):
        return "success is not true/false"
    modes = [rec.get("failure_mode")] + [st.get("failure_mode") for st in steps]
    if not all(m is None or isinstance(m, str) for m in modes):
        return "a failure_mode is not a string"
    return ""


def load_rows(path: str | Path, *, done_only: bool = True) -> list[dict[str, Any]]:
    """Rows of a results file (by default only those whose episode ran), each with the
    folder's execution config (``row["execution"]``, from ``eval_info.json``; ``{}`` if none).

    Raises:
        CableRouteError: no such file.
    """
    p = results_path(path)
    if not p.exists():
        raise CableRouteError(f"no results file at {p}")
    check_results_file(p)
    rows = read_results(p).rows
    info = read_info(p) or {}
    execution = (info.get("config") or {}).get("execution") or {}
    for r in rows:
        r.setdefault("execution", execution)
    return [r for r in rows if r.get("status") == "done"] if done_only else rows


class ResultsWriter:
    """Appends rows to a results file, each flushed and fsync'ed before ``write`` returns.

    Opening it cuts off an incomplete last line left by an interrupted run, after checking that
    the file is a results file (:func:`check_results_file`).

    Raises:
        CableRouteError: the file exists and is not a results file.
    """

    def __init__(self, path: str | Path):
        self.path = results_path(path)
        if self.path.suffix == ".gz":
            raise CableRouteError(
                f"{self.path} is an archived (gzipped) evaluation; unpack it to add trials"
            )
        check_results_file(self.path)  # never append to or cut a file that is not ours
        self.path.parent.mkdir(parents=True, exist_ok=True)
        repair_tail(self.path)
        self._fh = open(self.path, "ab")  # noqa: SIM115 - closed by close()/__exit__
        self.count = 0  # rows written by this writer

    def write(self, row: dict[str, Any]) -> None:
        """Append one row as a JSON line and make it durable."""
        line = json.dumps(row, separators=(",", ":"), allow_nan=True).encode() + b"\n"
        self._fh.write(line)
        self._fh.flush()  # in the OS's hands now: survives a kill of this process
        self.count += 1
        os.fsync(self._fh.fileno())  # and a crash of the machine

    def close(self) -> None:
        """Close the file."""
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def repair_tail(path: str | Path) -> bool:
    """Cut an incomplete last line off ``path``; True if something was cut."""
    p = Path(path)
    if not p.exists() or p.stat().st_size == 0:
        return False
    with open(p, "rb+") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return False
        # find the last newline, scanning backwards in chunks
        pos = size
        keep = 0
        while pos > 0:
            step = min(65536, pos)
            pos -= step
            fh.seek(pos)
            chunk = fh.read(step)
            i = chunk.rfind(b"\n")
            if i >= 0:
                keep = pos + i + 1
                break
        fh.truncate(keep)
        fh.flush()
        os.fsync(fh.fileno())
    return True


def make_row(
    spec_dict: dict[str, Any],
    trial_id: str,
    record: dict[str, Any] | None,
    *,
    error: str = "",
    started: float,
    finished: float,
    wall_time: float,
) -> dict[str, Any]:
    """One results line."""
    return {
        "format_version": RESULTS_FORMAT_VERSION,
        "id": trial_id,
        "status": "done" if record is not None else "error",
        "spec": spec_dict,
        "record": record,
        "error": error,
        "timing": {
            "wall_time": wall_time,
            "started": started,
            "finished": finished,
            "worker": f"{platform.node()}:{os.getpid()}",
        },
    }


def comparable(row: dict[str, Any]) -> dict[str, Any]:
    """A row without the fields that differ between two runs of one trial (timing, wall times).

    Two runs of the same trial on one machine give equal ``comparable`` rows.
    """

    def strip(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if k not in WALL_TIME_KEYS}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    out = {k: v for k, v in row.items() if k != "timing"}
    return json.loads(json.dumps(strip(out)))


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """Where an evaluation ran: OS, CPU count, Python and key package versions."""
    return {
        "hostname": platform.node(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "packages": {d: _version(d) for d in ("mujoco", "numpy", "torch", "ray")},
    }


def package_version() -> str:
    """cableroute's version."""
    from cableroute import __version__

    return __version__


def write_info(path: str | Path, info: dict[str, Any]) -> Path:
    """Write ``eval_info.json`` atomically (temporary file + rename)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(info, indent=1))
        fh.flush()
        os.fsync(fh.fileno())  # renamed only once on disk: a crash leaves the old one whole
    os.replace(tmp, p)
    return p


def read_info(path: str | Path) -> dict[str, Any] | None:
    """``eval_info.json`` next to a results file or in a directory, or None."""
    p = info_path(path)
    if not p.exists():
        return None
    try:
        info = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    return info if isinstance(info, dict) else None


def new_info(*, protocol: str, seeds: Iterable[int], config: dict[str, Any]) -> dict[str, Any]:
    """The content of a fresh ``eval_info.json``: the protocol, the seeds and the evaluation's
    config exactly as run (``EvalConfig.to_dict()``: trial grid, execution with the robot
    limits, weights), the package version and the machine."""
    from cableroute.sim.monitors import SUSTAIN_TIME

    return {
        "format_version": EVAL_INFO_FORMAT_VERSION,
        "results_format_version": RESULTS_FORMAT_VERSION,
        "protocol": protocol,
        "suite": config.get("suite"),
        "seeds": sorted(set(int(s) for s in seeds)),
        "config": config,
        "sustain_time": SUSTAIN_TIME,
        "package": {"name": "cableroute", "version": package_version()},
        "machine": machine_info(),
        "created": time.time(),
        "runs": [],
    }


__all__ = [
    "EVAL_INFO_FORMAT_VERSION",
    "INFO_NAME",
    "RESULTS_FORMAT_VERSION",
    "RESULTS_NAME",
    "ReadResult",
    "ResultsWriter",
    "check_info_file",
    "check_results_file",
    "comparable",
    "info_path",
    "load_rows",
    "machine_info",
    "make_row",
    "new_info",
    "read_info",
    "read_results",
    "repair_tail",
    "results_dir",
    "results_path",
    "row_problem",
    "write_info",
]
