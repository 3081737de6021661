"""How a loaded network state dict fits the network it is meant for (torch-free checks).

The segmenter's and the learned primitives' weight loaders both refuse a file whose tensors do
not match the network its JSON describes, with the same one-line summary.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def state_dict_misfit(own: Mapping[str, Any], state: Any, network: str) -> str | None:
    """What keeps ``state`` from loading into a network whose own state dict is ``own``, in
    one phrase, or None when it fits (same keys, same shapes, finite floating-point values).

    Args:
        own: the network's ``state_dict()``.
        state: what was read from the weights file.
        network: the network's description in the phrase ("the U-Net its architecture
            describes").
    """
    if not isinstance(state, Mapping) or not all(
        hasattr(v, "shape") and hasattr(v, "dtype") for v in state.values()
    ):
        return "not a state dict of tensors"
    missing = sorted(own.keys() - state.keys())
    unexpected = sorted(state.keys() - own.keys())
    reshaped = sorted(
        k for k in own.keys() & state.keys() if tuple(own[k].shape) != tuple(state[k].shape)
    )
    if missing or unexpected or reshaped:
        example = (reshaped or missing or unexpected)[0]
        return (
            f"does not fit {network} ({len(missing)} tensors missing, {len(unexpected)} "
            f"unexpected, {len(reshaped)} of another shape, e.g. {example!r})"
        )
    for key, tensor in state.items():
        if tensor.is_floating_point() and not bool(tensor.isfinite().all()):
            return f"tensor {key!r} holds NaN or inf values"
    return None
