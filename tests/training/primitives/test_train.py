"""The training loop: it resumes an interrupted run, and only on the data it was made from."""

from __future__ import annotations

import numpy as np

from cableroute.training.primitives.dataset import save_demo, write_meta
from cableroute.training.primitives.train import train_primitives
from tests.training.primitives.test_annotator import TINY, _fake_demo


def _folder(path, seeds):
    write_meta(path, {"annotator": TINY.to_dict()})
    for s in seeds:
        for kind in ("stretch", "cross"):
            d = _fake_demo(s, kind)
            d["nodes"] = np.column_stack([np.linspace(-0.3, 0.3, 50), np.zeros(50), np.zeros(50)])
            d["fixtures"] = np.array([[0.0, 0.05], [0.1, -0.05]])
            d["pick"], d["place"] = np.array([0.05 * s % 0.2, 0.0]), np.array([0.0, -0.08])
            save_demo(path, d)
    return path


def test_training_resumes_on_its_own_data_and_starts_afresh_on_other_data(tmp_path, capsys):
    a = _folder(tmp_path / "a", [1, 2, 3, 4])
    b = _folder(tmp_path / "b", [5, 6])
    out = tmp_path / "run"
    opts = dict(model="regression", epochs=2, size=16, progress=False, command="test")
    first = train_primitives(a, out, **opts)
    assert first["resumed_from_epoch"] == 0 and len(first["history"]) == 2
    # the same run again: everything is in the checkpoint, no epoch is repeated
    again = train_primitives(a, out, **opts)
    assert again["resumed_from_epoch"] == 2 and again["history"] == first["history"]
    assert again["data"]["fingerprint"] == first["data"]["fingerprint"]
    # more data in the same folder: the old checkpoint must not be continued
    more = train_primitives([a, b], out, **opts)
    assert more["resumed_from_epoch"] == 0
    assert more["data"]["fingerprint"] != first["data"]["fingerprint"]
    assert "made with other demonstrations; training regression afresh" in capsys.readouterr().err


def test_fine_tuning_starts_from_the_shipped_weights_and_checks_their_canvas(tmp_path):
    import json

    import pytest
    import torch

    from cableroute.core.errors import PrimitiveError
    from cableroute.primitives.learned.policy import load_learned_policy, weights_folder

    data = _folder(tmp_path / "a", [1, 2, 3])
    shipped = json.loads((weights_folder() / "heatmap.json").read_text())
    opts = dict(model="heatmap", epochs=1, size=96, progress=False, command="test")
    desc = train_primitives(data, tmp_path / "ft", init="shipped", lr=1e-12, **opts)
    assert desc["init"] == {"from": "shipped", "sha256": shipped["sha256"]}
    assert desc["train_config"]["init"] == "shipped"
    tuned = load_learned_policy("heatmap", tmp_path / "ft").net.state_dict()
    start = load_learned_policy("heatmap").net.state_dict()
    assert all(torch.allclose(tuned[k], start[k], atol=1e-4) for k in start)  # lr ~ 0
    scratch = train_primitives(data, tmp_path / "s", **opts)
    assert scratch["init"] is None and scratch["train_config"]["init"] == "scratch"
    with pytest.raises(PrimitiveError, match="--canvas-size 96 --frame target"):
        train_primitives(data, tmp_path / "x", init="shipped", **{**opts, "size": 64})
    with pytest.raises(PrimitiveError, match="no such weights folder"):
        train_primitives(data, tmp_path / "y", init=tmp_path / "missing", **opts)
