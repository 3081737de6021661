"""Results folders: ``eval --out`` never harms a file it did not write, and one folder is never
run by two evaluations at once (lock file; stale locks taken over, others refused).

The evaluations here run fake episodes (``robust_fakes``); the process test kills a real
``run_evaluation`` with ``SIGKILL`` and checks that its pool workers and resource tracker end.
"""

from __future__ import annotations

import io
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_refused, changed, run_cli, snapshot
from robust_fakes import quick_episode

from cableroute.core.errors import CableRouteError
from cableroute.evaluation.config import EvalConfig
from cableroute.evaluation.harness import run_evaluation
from cableroute.evaluation.lock import LOCK_NAME, FolderLock, LockError, LockInfo
from cableroute.evaluation.results import (
    INFO_NAME,
    RESULTS_NAME,
    ResultsWriter,
    read_results,
)

CONFIG = EvalConfig.for_suite("custom", scenarios=("paper-1",), policies=("rule",), trials=3)
USER_LINE = b"a user's precious line without a newline"


def evaluate(out: Path, stream: io.StringIO | None = None, **kw):
    return run_evaluation(
        CONFIG,
        out,
        backend="inline",
        episode_fn=quick_episode,
        check_policies=False,
        progress=False,
        stream=stream or io.StringIO(),
        **kw,
    )


def write_lock(folder: Path, **fields) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    info = {"format_version": 1, "pid": os.getpid(), "host": platform.node(), "started": 0.0}
    info.update(fields)
    path = folder / LOCK_NAME
    path.write_text(json.dumps(info))
    return path


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# (id, set-up of the sandbox's "eval" folder or file, phrase of the refusal)
FOLDERS = [
    ("out-is-a-file", lambda p: p.write_bytes(USER_LINE), "is a file"),
    (
        "foreign-results-one-line",
        lambda p: (p.mkdir(), (p / RESULTS_NAME).write_bytes(USER_LINE)),
        "not a cableroute results file",
    ),
    (
        "foreign-results-jsonl",
        lambda p: (p.mkdir(), (p / RESULTS_NAME).write_text('{"a": 1}\n{"b": 2}')),
        "not a cableroute results file",
    ),
    (
        "foreign-eval-info",
        lambda p: (p.mkdir(), (p / INFO_NAME).write_text('{"mine": true}')),
        "not a cableroute eval_info.json",
    ),
    (
        "results-is-a-folder",
        lambda p: (p.mkdir(), (p / RESULTS_NAME).mkdir()),
        "is not a regular file",
    ),
    ("locked-live", lambda p: write_lock(p), "in use by another evaluation (pid"),
    ("locked-other-host", lambda p: write_lock(p, host="elsewhere-7"), "on elsewhere-7"),
    (
        "lock-garbage",
        lambda p: (p.mkdir(), (p / LOCK_NAME).write_text("x")),
        "not a cableroute lock",
    ),
]


@pytest.mark.parametrize("case", FOLDERS, ids=[c[0] for c in FOLDERS])
def test_eval_out_refused_and_untouched(case, sandbox, capsys):
    _, setup, phrase = case
    out = sandbox / "eval"
    setup(out)
    before = snapshot(sandbox)
    argv = ["eval", "custom", "--scenarios", "paper-1", "--policy", "rule", "--trials", "1"]
    argv += ["--backend", "inline", "--no-progress", "--out", str(out)]
    assert_refused(run_cli(argv, capsys), phrase)
    with pytest.raises(CableRouteError, match=phrase.replace("(", r"\(")):
        evaluate(out)
    assert changed(before, snapshot(sandbox), allowed=()) == []


def test_writer_never_cuts_a_foreign_file(sandbox):
    path = sandbox / "notes.jsonl"
    path.write_bytes(USER_LINE)
    with pytest.raises(CableRouteError, match="not a cableroute results file"):
        ResultsWriter(path)
    assert path.read_bytes() == USER_LINE


def test_report_refuses_a_foreign_results_file(sandbox, capsys):
    (sandbox / "eval").mkdir()
    (sandbox / "eval" / RESULTS_NAME).write_text('{"a": 1}\n')
    before = snapshot(sandbox)
    assert_refused(run_cli(["report", "eval", "--no-videos"], capsys), "not a cableroute results")
    assert changed(before, snapshot(sandbox), allowed=()) == []


MALFORMED_ROWS = [
    ("empty-spec", {"format_version": 1, "id": "x1", "spec": {}, "status": "done", "record": {}}),
    (
        "record-text",
        {
            "format_version": 1,
            "id": "x2",
            "spec": {"scenario": "a", "policy": "rule"},
            "status": "done",
            "record": "garbage",
        },
    ),
    ("spec-list", {"format_version": 1, "id": "x3", "spec": [1], "status": "done"}),
    ("id-list", {"format_version": 1, "id": [1], "spec": {}, "status": "done"}),
    ("version-text", {"format_version": "one", "id": "x4", "spec": {}}),
    (
        "success-text",
        {
            "format_version": 1,
            "id": "x5",
            "spec": {"scenario": "a", "policy": "rule"},
            "status": "done",
            "record": {"success": "yes", "steps": [{"failure_mode": 5}]},
        },
    ),
    ("not-an-object", [1, 2, 3]),
    ("nested-too-deeply", "[" * 100_000 + "]" * 100_000),
]


@pytest.mark.parametrize("case", MALFORMED_ROWS, ids=[c[0] for c in MALFORMED_ROWS])
def test_malformed_rows_are_ignored_with_a_note(case, sandbox, capsys):
    """A report of a results file with a malformed row counts the good rows and names the bad
    line; a resumed evaluation runs nothing again for it (its good trials are done)."""
    out = sandbox / "eval"
    evaluate(out)
    with open(out / RESULTS_NAME, "a") as fh:
        fh.write((case[1] if isinstance(case[1], str) else json.dumps(case[1])) + "\n")
    result = run_cli(["report", str(out), "--no-videos"], capsys)
    assert result.code == 0 and "Traceback" not in result.err
    assert "ignoring 1 unreadable line(s) (4)" in result.err
    assert evaluate(out).n_run == 0


def test_own_interrupted_first_row_is_repaired(sandbox):
    out = sandbox / "eval"
    out.mkdir()
    (out / RESULTS_NAME).write_bytes(b'{"format_version":1,"id":"paper-1|ru')  # killed mid-write
    summary = evaluate(out)
    assert summary.n_run == 3
    assert len(read_results(out).rows) == 3


def test_resume_adds_no_duplicate_and_releases_the_lock(sandbox):
    out = sandbox / "eval"
    first = evaluate(out)
    again = evaluate(out / RESULTS_NAME)  # a results.jsonl path names its folder
    assert (first.n_run, again.n_run, again.n_already) == (3, 0, 3)
    ids = [json.loads(line)["id"] for line in (out / RESULTS_NAME).read_text().splitlines()]
    assert len(ids) == len(set(ids)) == 3
    assert len(json.loads((out / INFO_NAME).read_text())["runs"]) == 2
    assert not (out / LOCK_NAME).exists()


def test_stale_lock_is_taken_over_with_a_message(sandbox):
    out = sandbox / "eval"
    write_lock(out, pid=dead_pid())
    stream = io.StringIO()
    summary = evaluate(out, stream)
    assert summary.n_run == 3
    assert "taking over the lock of an evaluation that is no longer running" in stream.getvalue()
    assert not (out / LOCK_NAME).exists()


def test_lock_of_a_reused_pid_is_stale():
    """A live pid whose process started after the lock was taken is not the holder (Linux)."""
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")
    me = LockInfo.mine()
    assert not me.stale()
    assert LockInfo(me.pid, me.host, me.started, (me.proc_start or 0) + 1).stale()


def test_lock_released_when_the_run_fails(sandbox):
    out = sandbox / "eval"

    def broken(spec):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_evaluation(
            CONFIG,
            out,
            backend="inline",
            episode_fn=broken,
            check_policies=False,
            progress=False,
            stream=io.StringIO(),
        )
    assert not (out / LOCK_NAME).exists()
    assert json.loads((out / INFO_NAME).read_text())["runs"][0]["interrupted"] is True


def test_second_lock_on_one_folder_refused(tmp_path):
    with FolderLock(tmp_path / "eval"):
        with pytest.raises(LockError, match=f"pid {os.getpid()}"):
            FolderLock(tmp_path / "eval").acquire()
    assert not (tmp_path / "eval" / LOCK_NAME).exists()


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        if int(text[text.rindex(")") + 2 :].split()[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2] != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killed_eval_leaves_no_process_and_its_folder_resumes(tmp_path):
    """Two evaluations on one folder: the second is refused while the first runs; killing the
    first (SIGKILL) ends its pool workers and resource tracker; the next run takes the stale
    lock over and finishes every trial exactly once."""
    out = tmp_path / "eval"
    script = tmp_path / "run.py"
    script.write_text(
        "import sys\n"
        "from robust_fakes import slow_episode\n"
        "from cableroute.evaluation.config import EvalConfig\n"
        "from cableroute.evaluation.harness import run_evaluation\n"
        "if __name__ == '__main__':\n"
        "    cfg = EvalConfig.for_suite('custom', scenarios=('paper-1',), policies=('rule',),"
        " trials=3)\n"
        "    run_evaluation(cfg, sys.argv[1], backend='local', workers=2,"
        " episode_fn=slow_episode, check_policies=False, progress=False)\n"
    )
    here = str(Path(__file__).resolve().parent)
    env = dict(os.environ, ROBUST_EPISODE_SLEEP="60")
    env["PYTHONPATH"] = os.pathsep.join([here, *sys.path])
    proc = subprocess.Popen([sys.executable, str(script), str(out)], env=env)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and len(_children(proc.pid)) < 3:
            time.sleep(0.2)  # two workers and the resource tracker
        kids = _children(proc.pid)
        assert len(kids) >= 3, kids
        assert (out / LOCK_NAME).exists()
        with pytest.raises(LockError, match=f"pid {proc.pid}"):
            evaluate(out)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    assert [k for k in kids if _alive(k)] == []
    stream = io.StringIO()
    summary = evaluate(out, stream)
    assert "taking over the lock" in stream.getvalue()
    ids = [json.loads(line)["id"] for line in (out / RESULTS_NAME).read_text().splitlines()]
    assert summary.n_run == 3 and sorted(ids) == sorted(set(ids)) and len(ids) == 3


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_stops_eval_like_ctrl_c():
    """``kill PID`` of ``cableroute eval`` unwinds as Ctrl-C does (lock released, pool stopped),
    and the previous handler is back afterwards."""
    from cableroute.cli.eval import _stop_on_sigterm

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with _stop_on_sigterm():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize(
    "content, phrase",
    [
        (b"\xff\xfe<!-- results:begin -->\n<!-- results:end -->\n", "not UTF-8 text"),
        (b"# no block here\n", "has no <!-- results:begin -->"),
    ],
    ids=["binary", "no-block"],
)
def test_summary_readme_refused_and_untouched(content, phrase, sandbox, capsys):
    evaluate(sandbox / "eval")
    (sandbox / "README.md").write_bytes(content)
    before = snapshot(sandbox)
    argv = ["report", "--summary", "eval", "--readme", "README.md"]
    assert_refused(run_cli(argv, capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []


def test_summary_keeps_a_crlf_readme_crlf(sandbox, capsys):
    evaluate(sandbox / "eval")
    readme = sandbox / "README.md"
    readme.write_bytes(
        b"# title\r\n<!-- results:begin -->\r\nOLD-TABLE-7\r\n<!-- results:end -->\r\ntail\r\n"
    )
    result = run_cli(["report", "--summary", "eval", "--readme", "README.md"], capsys)
    assert result.code == 0, result.err
    data = readme.read_bytes()
    assert b"OLD-TABLE-7" not in data and data.count(b"\n") == data.count(b"\r\n")
    assert data.startswith(b"# title\r\n") and data.endswith(b"<!-- results:end -->\r\ntail\r\n")


def test_dataset_folder_with_stray_seed_files(tmp_path):
    """Files named like a seed summary but without a number are not seeds (no traceback)."""
    from cableroute.training.primitives.dataset import done_seeds

    names = ("seed-12.json", "seed-x.json", "seed-.json", "seed-1-2.json", "seed-\u0663.json")
    for name in (*names, "seed-000013.json.tmp"):  # the last: a summary being written
        (tmp_path / name).write_text("{}")
    assert done_seeds(tmp_path) == {12}


# Damaged resume folders: a truncated, empty or foreign file where a resumed run reads its own.
# Each is named in one line, or skipped with a note; finished results are never lost.


def _cut(data: bytes) -> bytes:
    return data[: len(data) // 2]


# (id, how eval_info.json is spoiled)
DAMAGED_INFO = [
    ("empty", lambda b: b""),
    ("cut-short", _cut),
    ("nul-bytes", lambda b: b"\0" * len(b)),
    ("first-bytes", lambda b: b[:3]),
]


@pytest.mark.parametrize("case", DAMAGED_INFO, ids=[c[0] for c in DAMAGED_INFO])
def test_damaged_eval_info_is_named_and_the_results_are_kept(case, sandbox, capsys):
    """``eval --out`` of a folder whose ``eval_info.json`` an interrupted write left empty or cut
    short says so (not "use another --out folder", which would strand the finished trials),
    changes nothing, and resumes every finished trial once the file is removed."""
    out = sandbox / "eval"
    evaluate(out)
    info = out / INFO_NAME
    info.write_bytes(case[1](info.read_bytes()))
    before = snapshot(sandbox)
    argv = ["eval", "custom", "--scenarios", "paper-1", "--policy", "rule", "--trials", "1"]
    argv += ["--backend", "inline", "--no-progress", "--out", str(out)]
    assert_refused(run_cli(argv, capsys), "is damaged (empty or cut short")
    assert changed(before, snapshot(sandbox), allowed=()) == []
    info.unlink()
    assert (evaluate(out).n_already, len(read_results(out).rows)) == (3, 3)


def _demo_folder(path: Path, seeds: list[int]) -> Path:
    from tests.training.primitives.test_train import _folder

    return _folder(path, seeds)


def _torch_bytes(obj: object) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _without(key: str):
    def spoil(data: bytes) -> bytes:
        import torch

        ck = torch.load(io.BytesIO(data), weights_only=False)
        del ck[key]
        return _torch_bytes(ck)

    return spoil


# (id, how checkpoint.pt is spoiled, phrase of the note)
DAMAGED_PRIMITIVE_CHECKPOINTS = [
    ("empty", lambda b: b"", "checkpoint.pt: unreadable (EOFError"),
    ("cut-short", _cut, "checkpoint.pt: unreadable (RuntimeError"),
    ("text", lambda b: b"hello", "checkpoint.pt: unreadable"),
    ("a-list", lambda b: _torch_bytes([1, 2]), "checkpoint.pt: not a training checkpoint"),
    ("no-optimizer", _without("optimizer"), "checkpoint.pt: unusable (KeyError"),
    ("no-history", _without("history"), "checkpoint.pt: unusable (KeyError"),
    # a pickled object other than tensors and containers is never unpickled (it could run code)
    ("an-object", lambda b: _torch_bytes({"model": Path("x")}), "checkpoint.pt: unreadable"),
]


@pytest.fixture(scope="module")
def primitive_run(tmp_path_factory):
    """Demonstrations and a finished 2-epoch training run on them (its checkpoint)."""
    root = tmp_path_factory.mktemp("prim")
    data = _demo_folder(root / "data", [1, 2, 3, 4])
    opts = dict(model="regression", epochs=2, size=16, progress=False, command="test")
    from cableroute.training.primitives.train import train_primitives

    desc = train_primitives(data, root / "run", **opts)
    return data, root / "run", opts, desc


@pytest.mark.parametrize(
    "case", DAMAGED_PRIMITIVE_CHECKPOINTS, ids=[c[0] for c in DAMAGED_PRIMITIVE_CHECKPOINTS]
)
def test_damaged_primitive_checkpoint_trains_afresh_with_a_note(case, primitive_run, tmp_path):
    """``train primitives`` on a folder whose checkpoint is damaged names it on stderr and
    trains afresh, exactly as a first run (a partly loaded state is not kept)."""
    import contextlib

    from cableroute.training.primitives.train import train_primitives

    data, run, opts, first = primitive_run
    out = tmp_path / "run"
    shutil.copytree(run, out)
    ck = out / "checkpoint.pt"
    ck.write_bytes(case[1](ck.read_bytes()))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        desc = train_primitives(data, out, **opts)
    assert case[2] in err.getvalue() and "training regression afresh" in err.getvalue()
    assert desc["resumed_from_epoch"] == 0 and desc["sha256"] == first["sha256"]
    assert not list(out.glob("*.tmp"))


def _npy(path: Path) -> None:
    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    path.write_bytes(buf.getvalue())


def _npz_without_pick(path: Path) -> None:
    from tests.training.primitives.test_annotator import _fake_demo

    arrays = {k: v for k, v in _fake_demo(1).items() if k != "pick"}
    with open(path, "wb") as fh:
        np.savez(fh, format_version=1, **arrays)


# (id, how one demonstration file is spoiled, phrase of the refusal)
DAMAGED_DEMOS = [
    ("empty", lambda p: p.write_bytes(b""), "cannot read demonstration"),
    ("cut-short", lambda p: p.write_bytes(_cut(p.read_bytes())), "cannot read demonstration"),
    ("bare-npy", _npy, "cannot read demonstration"),
    ("no-pick", _npz_without_pick, "demonstration without 'pick'"),
]


@pytest.mark.parametrize("case", DAMAGED_DEMOS, ids=[c[0] for c in DAMAGED_DEMOS])
def test_damaged_demonstration_is_named(case, sandbox, capsys):
    """``train primitives`` on a dataset with a damaged ``demo-*.npz`` names the file (one
    line, exit 2) instead of a numpy or zipfile traceback; nothing is written."""
    data = _demo_folder(sandbox / "data", [1, 2, 3])
    bad = sorted(data.glob("demo-*.npz"))[0]
    case[1](bad)
    before = snapshot(sandbox)
    argv = ["train", "primitives", "data", "--model", "regression", "--epochs", "1"]
    argv += ["--canvas-size", "16", "--no-progress", "--out", "run"]
    result = run_cli(argv, capsys)
    assert_refused(result, case[2])
    assert bad.name in result.err
    assert changed(before, snapshot(sandbox), allowed=()) == []


SEG_TINY = dict(batch_size=4, lr=1e-2, image_size=(48, 64), base=4, depth=2, progress=False)


@pytest.fixture(scope="module")
def segmentation_run(tmp_path_factory):
    """A tiny segmentation data set and a 2-epoch run on it (``epoch_001.pt``, ``epoch_002.pt``)."""
    from cableroute.training.segmentation.data import generate_synthetic
    from cableroute.training.segmentation.train import train_segmentation

    root = tmp_path_factory.mktemp("seg")
    generate_synthetic(root / "data", 12, seed=0, shape=(72, 96))
    train_segmentation(root / "data", root / "run", epochs=2, seed=1, threads=1, **SEG_TINY)
    return root / "data", root / "run"


# (id, how the newest checkpoint epoch_002.pt is spoiled, phrase of the note)
DAMAGED_SEG_CHECKPOINTS = [
    ("empty", lambda b: b"", "cannot read checkpoint"),
    ("cut-short", _cut, "cannot read checkpoint"),
    ("no-config", _without("config"), "an incomplete segmentation checkpoint (missing"),
    ("history-list", lambda b: _torch_bytes({"format_version": 1, "history": []}), "incomplete"),
]


@pytest.mark.parametrize(
    "case", DAMAGED_SEG_CHECKPOINTS, ids=[c[0] for c in DAMAGED_SEG_CHECKPOINTS]
)
def test_damaged_segmentation_checkpoint_resumes_from_the_one_before(
    case, segmentation_run, tmp_path, capsys
):
    """``train segmentation`` whose newest checkpoint is damaged names it, skips it and
    resumes from the newest readable one (no ``KeyError`` or torch traceback)."""
    from cableroute.training.segmentation.train import train_segmentation

    data, run = segmentation_run
    out = tmp_path / "run"
    shutil.copytree(run, out)
    ck = out / "checkpoints" / "epoch_002.pt"
    ck.write_bytes(case[1](ck.read_bytes()))
    capsys.readouterr()
    rep = train_segmentation(data, out, epochs=3, seed=1, threads=1, **SEG_TINY)
    err = capsys.readouterr().err
    assert "skipping damaged checkpoint" in err and case[2] in err and "epoch_002.pt" in err
    assert rep.start_epoch == 1 and len(rep.train_loss) == 3
