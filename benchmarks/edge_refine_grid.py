"""Grid search of the guided edge refinement's parameters on held-out segmentation frames.

Reproduces the choice of :class:`cableroute.perception.edge_refine.GuidedEdges` (docs/decisions.md,
"Sharper edges"): the shipped U-Net's logits are computed once per frame, then every combination
of radius, eps, coefficient subsampling and threshold refines them; IoU (summed intersection over
summed union) is printed per set and their mean, best first. The net's own edges (no refinement)
at each threshold are printed as the reference rows.

Each set is a data-set folder with ``frames/`` and ``gt_masks/`` (``NNNNNN.png``), optionally
with ``:STRIDE`` to take every STRIDE-th frame. The sets the shipped choice was made on (none of
them used in training or in the evaluation figures)::

    MUJOCO_GL=egl .venv/bin/cableroute train synth-segmentation --out out/drval640 \\
        --frames 150 --seed 424242 --size 480 640
    .venv/bin/python benchmarks/edge_refine_grid.py out/drval640 out/segdata640:6

(``out/segdata640``: the simulator red-rope frames the net was trained on, against the
simulator's true masks, every sixth; ``cableroute train record-segmentation``, as in
docs/perception.md.) Ends with one ``name=value`` line: the best combination.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def _set(spec: str) -> tuple[str, Path, int]:
    path, _, stride = spec.partition(":")
    return Path(path).name, Path(path), int(stride or 1)


def _quick_set() -> Path:
    """Six domain-randomised 480x640 frames with exact masks in a temporary folder."""
    import tempfile

    from cableroute.training.segmentation.domain_random import (
        DomainRandomConfig,
        write_domain_random,
    )

    out = Path(tempfile.mkdtemp(prefix="edge_refine_quick_")) / "domain-random"
    write_domain_random(out, 6, seed=7, config=DomainRandomConfig(size=(480, 640)), progress=False)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("sets", nargs="*", help="data-set folders, DIR or DIR:STRIDE")
    p.add_argument("--radius", type=_floats, default=[2, 3, 4], help="px, comma-separated")
    p.add_argument("--eps", type=_floats, default=[1e-3, 3e-3])
    p.add_argument("--subsample", type=_floats, default=[1, 2])
    p.add_argument("--threshold", type=_floats, default=[0.3, 0.35, 0.4, 0.45, 0.5])
    p.add_argument("--weights", type=Path, default=None, help="U-Net weights (default: shipped)")
    p.add_argument("--top", type=int, default=12, help="rows printed")
    p.add_argument(
        "--quick",
        action="store_true",
        help="a small grid; without sets, on 6 fresh domain-randomised frames (make bench)",
    )
    args = p.parse_args(argv)
    if args.quick:
        args.radius, args.eps, args.subsample, args.threshold = [3], [1e-3], [1], [0.35, 0.5]
        if not args.sets:
            args.sets = [str(_quick_set())]
    if not args.sets:
        p.error("give at least one data-set folder (or --quick)")

    import cv2
    import torch

    from cableroute.perception.edge_refine import GuidedEdges, refine_edges
    from cableroute.perception.segmenter import Segmenter
    from cableroute.training.segmentation.data import frame_indices, read_mask, read_rgb

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    if args.weights is None:
        seg = Segmenter.default(edges="none")
    else:
        seg = Segmenter.from_checkpoint(args.weights, edges="none")
    grid = [
        GuidedEdges(radius=int(r), eps=e, subsample=int(s))
        for r, e, s in itertools.product(args.radius, args.eps, args.subsample)
    ]
    names: list[str] = []
    scores: dict[tuple[str, float], dict[str, float]] = {}
    for name, folder, stride in map(_set, args.sets):
        idx = frame_indices(folder)[::stride]
        if not idx:
            p.error(f"{folder}: no frames/NNNNNN.png")
        names.append(name)
        acc: dict[tuple[str, float], list[int]] = {}
        for i in idx:
            rgb = read_rgb(folder / "frames" / f"{i:06d}.png")
            gt = read_mask(folder / "gt_masks" / f"{i:06d}.png")
            z = seg.predict_logits(rgb)
            probs = {"none": 1.0 / (1.0 + np.exp(-z))}
            for g in grid:
                probs[f"r{g.radius} eps{g.eps:g} sub{g.subsample}"] = refine_edges(rgb, z, g)
            for label, q in probs.items():
                for t in args.threshold:
                    m = q > t
                    a = acc.setdefault((label, t), [0, 0])
                    a[0] += int((m & gt).sum())
                    a[1] += int((m | gt).sum())
        for key, (inter, union) in acc.items():
            scores.setdefault(key, {})[name] = inter / max(union, 1)
        print(f"{name}: {len(idx)} frames", flush=True)

    def mean(key: tuple[str, float]) -> float:
        return float(np.mean([scores[key][n] for n in names]))

    ranked = sorted(scores, key=mean, reverse=True)
    shown = ranked[: args.top] + [k for k in ranked if k[0] == "none"]
    print(f"{'refinement':<24} {'thr':>5} {'mean':>6} " + " ".join(f"{n:>12}" for n in names))
    for key in dict.fromkeys(shown):
        row = " ".join(f"{scores[key][n]:>12.3f}" for n in names)
        print(f"{key[0]:<24} {key[1]:>5g} {mean(key):>6.3f} {row}")
    best = ranked[0]
    print(f"best={best[0].replace(' ', '_')} threshold={best[1]:g} mean_iou={mean(best):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
