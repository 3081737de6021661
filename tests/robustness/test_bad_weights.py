"""Weights folders whose SHA-256 matches but whose content is bad: refused at load, in one line.

Each case copies the shipped weights into a folder, spoils them, and rewrites the JSON's
``sha256`` so the hash check passes: the load, shape and sanity checks must catch the rest.
``route`` then exits 2 with one line, and ``eval`` skips the policy ("not available") and runs
the others.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import assert_refused, changed, run_cli, snapshot

from cableroute.core.errors import PrimitiveError
from cableroute.primitives.learned.policy import load_learned_policy, weights_folder

Spoil = Callable[[Path, dict], None]


def _state(folder: Path, name: str) -> dict[str, torch.Tensor]:
    return torch.load(folder / f"{name}.pt", map_location="cpu", weights_only=True)


def _save(folder: Path, name: str, state: object) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    (folder / f"{name}.pt").write_bytes(buf.getvalue())


def truncate(folder: Path, desc: dict) -> None:
    pt = folder / "heatmap.pt"
    pt.write_bytes(pt.read_bytes()[: pt.stat().st_size // 2])


def other_architecture(folder: Path, desc: dict) -> None:
    shutil.copy(weights_folder() / "regression.pt", folder / "heatmap.pt")


def nan_tensor(folder: Path, desc: dict) -> None:
    state = _state(folder, "heatmap")
    key = next(k for k, v in state.items() if v.is_floating_point())
    state[key] = state[key].clone()
    state[key].view(-1)[0] = float("nan")
    _save(folder, "heatmap", state)


def overflowing(folder: Path, desc: dict) -> None:
    state = _state(folder, "heatmap")
    state["head.weight"] = torch.full_like(state["head.weight"], 3e38)
    _save(folder, "heatmap", state)


def random_bytes(folder: Path, desc: dict) -> None:
    (folder / "heatmap.pt").write_bytes(bytes(range(256)) * 40)


def empty_file(folder: Path, desc: dict) -> None:
    (folder / "heatmap.pt").write_bytes(b"")


def not_tensors(folder: Path, desc: dict) -> None:
    _save(folder, "heatmap", {"enc1.0.weight": [1, 2, 3]})


def narrower_net(folder: Path, desc: dict) -> None:
    desc["model_kwargs"] = {"width": 8}


def field(key: str, value: object) -> Spoil:
    def spoil(folder: Path, desc: dict) -> None:
        node = desc
        *path, last = key.split(".")
        for k in path:
            node = node.setdefault(k, {})
        node[last] = value

    return spoil


# (id, spoil, phrase in the one-line error)
CASES: list[tuple[str, Spoil, str]] = [
    ("truncated", truncate, "not a PyTorch state dict"),
    ("other-architecture", other_architecture, "does not fit the heatmap network"),
    ("in-channels-12", field("in_channels", 12), "in_channels is 12; the canvas has 11"),
    ("in-channels-text", field("in_channels", "eleven"), "in_channels is 'eleven'"),
    ("nan-tensor", nan_tensor, "holds NaN or inf values"),
    ("forward-overflows", overflowing, "non-finite values"),
    ("random-bytes", random_bytes, "not a PyTorch state dict"),
    ("empty-file", empty_file, "not a PyTorch state dict"),
    ("not-tensors", not_tensors, "not a state dict of tensors"),
    ("narrower-net", narrower_net, "does not fit the heatmap network"),
    ("kwargs-text", field("model_kwargs", {"width": "wide"}), "model_kwargs"),
    ("kwargs-unknown", field("model_kwargs", {"depth": 3}), "cannot build the heatmap network"),
    ("weights-file-path", field("weights_file", "../heatmap.pt"), "must be a file name"),
    ("canvas-size-0", field("canvas.size", 0), "canvas.size"),
    ("canvas-size-odd", field("canvas.size", 98), "canvas.size"),
    ("canvas-frame", field("canvas.frame", "polar"), "canvas.frame"),
    ("canvas-extent", field("canvas.extent", -1), "canvas.extent"),
    ("far-off-peak", field("far_off.min_peak", 5), "far_off.min_peak"),
    ("format-version", field("format_version", 9), "not format_version 1 heatmap weights"),
]


def make_folder(root: Path, spoil: Spoil | None) -> Path:
    """A copy of the shipped weights with heatmap spoiled and its sha256 rewritten to match."""
    folder = root / "weights"
    folder.mkdir()
    for name in ("heatmap", "regression"):
        for suffix in (".pt", ".json"):
            shutil.copy(weights_folder() / f"{name}{suffix}", folder / f"{name}{suffix}")
    js = folder / "heatmap.json"
    desc = json.loads(js.read_text())
    if spoil is not None:
        spoil(folder, desc)
    desc["sha256"] = hashlib.sha256((folder / "heatmap.pt").read_bytes()).hexdigest()
    js.write_text(json.dumps(desc))
    return folder


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_weights_refused_by_route(case, sandbox, capsys):
    _, spoil, phrase = case
    folder = make_folder(sandbox, spoil)
    before = snapshot(sandbox)
    argv = ["route", "default", "--policy", "heatmap", "--weights", folder, "--json", "ep.json"]
    assert_refused(run_cli(argv, capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []
    with pytest.raises(PrimitiveError) as info:
        load_learned_policy("heatmap", folder)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "content, phrase",
    [
        (b"[1, 2]", "expected a JSON object"),
        (b"{not json", "cannot read"),
        (b"\xff\xfe", "cannot read"),
    ],
    ids=["json-list", "json-broken", "json-binary"],
)
def test_bad_description_refused(content, phrase, sandbox, capsys):
    folder = make_folder(sandbox, None)
    (folder / "heatmap.json").write_bytes(content)
    argv = ["demo", "--policy", "heatmap", "--weights", folder, "--out", "out/demo"]
    assert_refused(run_cli(argv, capsys), phrase)


def test_eval_skips_a_policy_with_bad_weights(sandbox):
    """The "policy not available, skipping" path: heatmap's trials are skipped with the reason,
    the rule's run."""
    from robust_fakes import quick_episode

    from cableroute.evaluation.config import EvalConfig
    from cableroute.evaluation.harness import run_evaluation
    from cableroute.evaluation.results import read_results

    folder = make_folder(sandbox, nan_tensor)
    config = EvalConfig.for_suite(
        "custom",
        scenarios=("paper-1",),
        policies=("heatmap", "rule"),
        trials=2,
        weights=str(folder),
    )
    stream = io.StringIO()
    summary = run_evaluation(
        config,
        sandbox / "eval",
        backend="inline",
        episode_fn=quick_episode,
        progress=False,
        stream=stream,
    )
    assert set(summary.skipped) == {"heatmap"} and "NaN" in summary.skipped["heatmap"]
    assert summary.n_skipped == 2 and summary.n_run == 2
    assert "policy 'heatmap' is not available" in stream.getvalue()
    rows = read_results(summary.results).rows
    assert {r["spec"]["policy"] for r in rows} == {"rule"}


# ------------------------------------------------------------------ segmentation weights


def _seg_state() -> dict[str, torch.Tensor]:
    from importlib import resources

    blob = resources.files("cableroute").joinpath("weights", "unet_seg.pt").read_bytes()
    return torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)


def _seg_desc() -> dict:
    from importlib import resources

    return json.loads(
        resources.files("cableroute").joinpath("weights", "unet_seg.json").read_text()
    )


def _saved(state: object) -> bytes:
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def _seg_field(key: str, value: object) -> Callable[[dict], object]:
    def edit(desc: dict) -> dict:
        node = desc
        *path, last = key.split(".")
        for k in path:
            node = node[k]
        node[last] = value
        return desc

    return edit


def _seg_nan(state: dict) -> dict:
    key = next(k for k, v in state.items() if v.is_floating_point())
    state[key] = state[key].clone()
    state[key].view(-1)[0] = float("nan")
    return state


# (id, edit of the json (dict -> dict, or bytes), edit of the state (dict -> object, or
# bytes), phrase of the refusal); the json's sha256 is rewritten to match
SEG_CASES: list[tuple[str, object, object, str]] = [
    ("json-list", lambda d: [1], None, "json must be an object"),
    ("json-binary", b"\xff\xfe", None, "cannot read"),
    ("json-deep", ("[" * 100_000 + "]" * 100_000).encode(), None, "invalid JSON"),
    ("pt-random-bytes", None, bytes(range(256)) * 10, "not a PyTorch state dict"),
    ("pt-empty", None, b"", "not a PyTorch state dict"),
    ("pt-list", None, lambda st: [1, 2], "not a state dict of tensors"),
    ("pt-nan", None, _seg_nan, "holds NaN or inf values"),
    ("arch-list", _seg_field("architecture", [1]), None, "architecture: expected an object"),
    ("arch-base-text", _seg_field("architecture.base", "x"), None, "architecture.base"),
    ("arch-base-huge", _seg_field("architecture.base", 100_000), None, "in 1..256"),
    ("arch-narrower", _seg_field("architecture.base", 8), None, "does not fit the U-Net"),
    ("input-size-text", _seg_field("input_size", "ab"), None, "input_size: expected"),
    ("input-size-0", _seg_field("input_size", [0, 0]), None, "input_size: expected"),
    ("input-size-huge", _seg_field("input_size", [10**5, 10**5]), None, "whole pixels in"),
    ("threshold-text", _seg_field("threshold", "x"), None, "threshold: expected a number"),
    ("width-one", _seg_field("train_cable_width_px", [5]), None, "train_cable_width_px"),
    ("width-nan", _seg_field("train_cable_width_px", [math.nan, 3]), None, "0 < min <= max"),
]


@pytest.mark.parametrize("case", SEG_CASES, ids=[c[0] for c in SEG_CASES])
def test_bad_segmentation_weights_refused(case, sandbox, capsys):
    import cv2

    from cableroute.core.errors import PerceptionError
    from cableroute.perception.segmenter import Segmenter

    _, edit_json, edit_state, phrase = case
    blob = _saved(_seg_state())
    if isinstance(edit_state, bytes):
        blob = edit_state
    elif edit_state is not None:
        blob = _saved(edit_state(_seg_state()))
    (sandbox / "w.pt").write_bytes(blob)
    if isinstance(edit_json, bytes):
        (sandbox / "w.json").write_bytes(edit_json)
    else:
        desc = _seg_desc()
        desc["sha256"] = hashlib.sha256(blob).hexdigest()
        (sandbox / "w.json").write_text(json.dumps(edit_json(desc) if edit_json else desc))
    cv2.imwrite(str(sandbox / "a.png"), np.zeros((48, 64, 3), np.uint8))
    before = snapshot(sandbox)
    argv = ["segment", "a.png", "--weights", "w.pt", "--out", "res"]
    assert_refused(run_cli(argv, capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []
    with pytest.raises(PerceptionError) as info:
        Segmenter.from_checkpoint(sandbox / "w.pt")
    assert "\n" not in str(info.value)


def _checkpoint(**change: object) -> dict:
    desc = _seg_desc()
    ck = {"model": _seg_state(), "arch": desc["architecture"], "config": {"image_size": [96, 128]}}
    ck.update(change)
    return ck


@pytest.mark.parametrize(
    "ck, phrase",
    [
        (_checkpoint(config=[1]), "config is not an object"),
        (_checkpoint(config={}), "config.image_size: expected"),
        (_checkpoint(arch="x"), "architecture: expected an object"),
        (_checkpoint(model="x"), "not a state dict of tensors"),
        (_checkpoint(weights_extra="x"), "config is not an object"),
        (_checkpoint(arch={**_seg_desc()["architecture"], "base": 8}), "does not fit the U-Net"),
    ],
    ids=["config-list", "no-image-size", "arch-text", "model-text", "extra-text", "arch-other"],
)
def test_bad_segmentation_checkpoint_refused(ck, phrase, tmp_path):
    from cableroute.core.errors import PerceptionError
    from cableroute.perception.segmenter import Segmenter

    torch.save(ck, tmp_path / "epoch_001.pt")
    with pytest.raises(PerceptionError, match=phrase) as info:
        Segmenter.from_checkpoint(tmp_path / "epoch_001.pt")
    assert "\n" not in str(info.value)


def test_good_segmentation_checkpoint_loads(tmp_path):
    from cableroute.perception.segmenter import Segmenter

    torch.save(_checkpoint(), tmp_path / "epoch_001.pt")
    seg = Segmenter.from_checkpoint(tmp_path / "epoch_001.pt")
    assert seg.predict(np.zeros((48, 64, 3), np.uint8)).shape == (48, 64)
