"""Learned manipulation primitives (paper Sec. IV-C2, V-B2).

Submodules (importing this package imports no torch and no simulator):

- :mod:`.canvas`: the synthesized input image, table frame (``render_canvas``);
- :mod:`.augment`: flips, rotations, node noise, resampling, labels transformed alike;
- :mod:`.annotator`: demonstrations found by trying actions in simulation;
- :mod:`.dataset`: the on-disk demonstration format;
- :mod:`.models`: the heatmap and regression networks (pure ``nn.Module``s);
- :mod:`.train`: labels, losses, decoding, the training loop;
- :mod:`.policy`: ``HeatmapPolicy``, ``RegressionPolicy``, ``load_learned_policy(name)``.
"""

from __future__ import annotations

__all__ = ["annotator", "augment", "canvas", "dataset", "models", "policy", "train"]
