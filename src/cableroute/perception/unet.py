"""A small U-Net (Ronneberger et al., 2015) for binary cable segmentation; a pure ``nn.Module``.

Losses, labels and the training loop live in :mod:`cableroute.training.segmentation.train`; resizing
a camera frame to the network input and back lives in :mod:`cableroute.perception.segmenter`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

CABLE_PRIOR = 0.02
"""Initial cable probability of the output layer (fraction of cable pixels in a frame)."""


class ConvBlock(nn.Sequential):
    """Two (3x3 conv, batch norm, ReLU) layers; keeps the spatial size."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(
            nn.Conv2d(in_channels, out_channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.ReLU(inplace=True),
            nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.ReLU(inplace=True),
        )


class ConvLayer(nn.Sequential):
    """One (3x3 conv, batch norm, ReLU) layer; keeps the spatial size."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(
            nn.Conv2d(in_channels, out_channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.ReLU(inplace=True),
        )


class UNet(nn.Module):
    """Encoder-decoder with skip connections; channel widths ``base * 2**level``.

    Downsampling is 2x2 max pooling, upsampling is bilinear (cheaper than transposed
    convolutions and free of checkerboard artefacts) followed by concatenation with the skip
    and a :class:`ConvBlock`. Any input size works; sizes divisible by ``2**depth`` avoid
    resampling the skips.

    Args:
        in_channels: input channels (3 for RGB).
        out_channels: output logit channels (1 for cable / not cable).
        base: channels of the first level.
        depth: number of pooling steps.
        unshuffle: space-to-depth factor of the stem (1: none). With ``unshuffle = r`` the
            input is rearranged to ``r * r * in_channels`` channels at 1/r resolution
            (``pixel_unshuffle``), the U-Net runs there, and the head predicts ``r * r``
            sub-pixel logits per output channel that ``pixel_shuffle`` puts back at full
            resolution: the cost of a net at 1/r resolution, with full-resolution input and
            output, which keeps cables of 3-4 px (at 640x480) resolvable. H and W must then be
            multiples of r.
        decoder_convs: 3x3 conv layers per decoder level, 2 (the original U-Net) or 1 (a
            lighter decoder: the decoder is the costlier half, with concatenated inputs).
    """

    def __init__(
        self,
        in_channels: int = 3,
        out_channels: int = 1,
        base: int = 8,
        depth: int = 3,
        unshuffle: int = 1,
        decoder_convs: int = 2,
    ) -> None:
        super().__init__()
        if in_channels < 1 or out_channels < 1 or base < 1 or depth < 1 or unshuffle < 1:
            raise ValueError(
                f"UNet needs positive sizes, got in={in_channels} out={out_channels} "
                f"base={base} depth={depth} unshuffle={unshuffle}"
            )
        if decoder_convs not in (1, 2):
            raise ValueError(f"decoder_convs must be 1 or 2, got {decoder_convs}")
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.base = base
        self.depth = depth
        self.unshuffle = int(unshuffle)
        self.decoder_convs = int(decoder_convs)
        r2 = self.unshuffle**2
        widths = [base * 2**i for i in range(depth + 1)]
        self.inc = ConvBlock(in_channels * r2, widths[0])
        self.downs = nn.ModuleList(ConvBlock(widths[i], widths[i + 1]) for i in range(depth))
        up = ConvBlock if decoder_convs == 2 else ConvLayer
        self.ups = nn.ModuleList(
            up(widths[i + 1] + widths[i], widths[i]) for i in reversed(range(depth))
        )
        self.head = nn.Conv2d(widths[0], out_channels * r2, 1)
        # Start at the prior of a thin cable (~2 % of the pixels) rather than at 50 %, so the
        # first steps are not spent pushing the whole background down (Lin et al., 2017).
        nn.init.constant_(self.head.bias, math.log(CABLE_PRIOR / (1.0 - CABLE_PRIOR)))

    def arch_config(self) -> dict[str, Any]:
        """Constructor arguments, to rebuild the module from a checkpoint."""
        cfg: dict[str, Any] = {
            "name": "UNet",
            "in_channels": self.in_channels,
            "out_channels": self.out_channels,
            "base": self.base,
            "depth": self.depth,
        }
        if self.unshuffle != 1:
            cfg["unshuffle"] = self.unshuffle
        if self.decoder_convs != 2:
            cfg["decoder_convs"] = self.decoder_convs
        return cfg

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Per-pixel logits.

        Args:
            x: (B, in_channels, H, W) float image, RGB in [0, 1].

        Returns:
            (B, out_channels, H, W) logits (apply a sigmoid for probabilities).
        """
        r = self.unshuffle
        if r > 1 and (x.shape[-2] % r or x.shape[-1] % r):
            raise ValueError(f"input size {tuple(x.shape[-2:])} is not a multiple of {r}")
        # Centre the input; batch norm follows, but centring makes early training steadier.
        x = x - 0.5
        return self.forward_cells(F.pixel_unshuffle(x, r) if r > 1 else x)

    def forward_cells(self, cells: torch.Tensor) -> torch.Tensor:
        """Logits from input already centred (RGB - 0.5) and space-to-depth rearranged.

        :meth:`forward` is ``forward_cells(pixel_unshuffle(x - 0.5, unshuffle))``; inference
        can prepare ``cells`` more cheaply from the uint8 frame (see
        :func:`image_to_cells`).

        Args:
            cells: (B, in_channels * unshuffle**2, H / unshuffle, W / unshuffle) float.

        Returns:
            (B, out_channels, H, W) logits.
        """
        r = self.unshuffle
        out = self.head(self.features(cells))
        return F.pixel_shuffle(out, r) if r > 1 else out

    def features(self, cells: torch.Tensor) -> torch.Tensor:
        """The last decoder level's features, the input of the 1x1 ``head`` (see
        :meth:`forward_cells`): (B, base, H / unshuffle, W / unshuffle)."""
        h = self.inc(cells)
        skips = [h]
        for down in self.downs:
            h = down(F.max_pool2d(h, 2))
            skips.append(h)
        skips.pop()
        for up in self.ups:
            skip = skips.pop()
            h = F.interpolate(h, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            h = up(torch.cat([h, skip], dim=1))
        return h


def cell_logits_to_image(net: UNet, feats: torch.Tensor) -> np.ndarray:
    """(H, W) logits of the first image and output channel from :meth:`UNet.features`.

    The same as ``pixel_shuffle(net.head(feats), r)[0, 0]``, computed as one matrix product
    on channels-last features and one numpy rearrangement (1 ms cheaper per 640x480 frame on
    one thread than the 1x1 convolution and torch's pixel shuffle).
    """
    r = int(net.unshuffle)
    _, c, h, w = feats.shape
    weight = net.head.weight[: r * r, :, 0, 0]  # output channel 0: sub-pixels (i, j)
    rows = feats[0].permute(1, 2, 0).reshape(h * w, c)
    z = torch.addmm(net.head.bias[: r * r], rows, weight.t()).numpy()
    return z.reshape(h, w, r, r).transpose(0, 2, 1, 3).reshape(h * r, w * r)


CELL_ORDERS = ("cij", "ijc")
"""Channel order of a cell: ``cij`` is ``pixel_unshuffle``'s (colour, row, column), the order
:meth:`UNet.forward_cells` takes; ``ijc`` (row, column, colour) keeps each row of a cell's
pixels contiguous and is cheaper to build, for a net from :func:`pixel_major_stem`."""


def image_to_cells(rgb: np.ndarray, unshuffle: int, order: str = "cij") -> torch.Tensor:
    """(1, 3 r^2, H/r, W/r) float input of :meth:`UNet.forward_cells` from a uint8 frame.

    With ``order="cij"`` equal to ``pixel_unshuffle(x - 0.5, r)`` for ``x`` the frame as
    floats in [0, 1], but built with one numpy rearrangement of the uint8 pixels and one
    in-place scaling, as a channels-last tensor (torch's own ``pixel_unshuffle`` and the
    subtraction cost several milliseconds per 640x480 frame on one thread). ``"ijc"``: the
    same values with each cell's channels in (row, column, colour) order, 0.8 ms cheaper
    again at 640x480 (see :data:`CELL_ORDERS`).

    Args:
        rgb: (H, W, 3) uint8 RGB, H and W multiples of ``unshuffle``.
        unshuffle: the net's space-to-depth factor r.
        order: ``"cij"`` or ``"ijc"``.
    """
    h, w, c = rgb.shape
    r = int(unshuffle)
    if order == "ijc":
        view = rgb.reshape(h // r, r, w // r, r * c).transpose(0, 2, 1, 3)
    elif order == "cij":
        view = rgb.reshape(h // r, r, w // r, r, c).transpose(0, 2, 4, 1, 3)
    else:
        raise ValueError(f"order must be one of {CELL_ORDERS}, got {order!r}")
    cells = view.astype(np.float32, order="C").reshape(h // r, w // r, -1)
    cells *= np.float32(1.0 / 255.0)
    cells -= np.float32(0.5)
    return torch.from_numpy(cells).permute(2, 0, 1)[None]


def pixel_major_stem(model: UNet) -> UNet:
    """``model`` with its first convolution's inputs reordered to take ``"ijc"`` cells.

    The returned net (``model`` itself, changed in place) computes on
    ``image_to_cells(rgb, r, "ijc")`` exactly what ``model`` computed on the ``"cij"`` cells.
    """
    r, c = int(model.unshuffle), int(model.in_channels)
    perm = [ch * r * r + i * r + j for i in range(r) for j in range(r) for ch in range(c)]
    conv = model.inc[0]
    with torch.no_grad():
        conv.weight.copy_(conv.weight[:, perm].clone())
    return model


def build_unet(config: dict[str, Any]) -> UNet:
    """Rebuild a :class:`UNet` from :meth:`UNet.arch_config` output (extra keys ignored)."""
    name = config.get("name", "UNet")
    if name != "UNet":
        raise ValueError(f"unknown architecture {name!r}; expected 'UNet'")
    return UNet(
        in_channels=int(config.get("in_channels", 3)),
        out_channels=int(config.get("out_channels", 1)),
        base=int(config["base"]),
        depth=int(config["depth"]),
        unshuffle=int(config.get("unshuffle", 1)),
        decoder_convs=int(config.get("decoder_convs", 2)),
    )


def fold_batchnorm(model: UNet) -> UNet:
    """An inference copy of ``model`` with every batch norm folded into the conv before it.

    The copy computes the same function in eval mode (to float rounding) with one pass over
    each feature map fewer per layer; it must not be trained (its batch norms are gone).
    """
    import copy

    m = copy.deepcopy(model).eval()
    for mod in m.modules():
        if not isinstance(mod, nn.Sequential):
            continue
        for i in range(len(mod) - 1):
            conv, bn = mod[i], mod[i + 1]
            if not (isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d)):
                continue
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            fused = nn.Conv2d(
                conv.in_channels,
                conv.out_channels,
                conv.kernel_size,
                stride=conv.stride,
                padding=conv.padding,
                bias=True,
            )
            with torch.no_grad():
                fused.weight.copy_(conv.weight * scale[:, None, None, None])
                bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
                fused.bias.copy_((bias - bn.running_mean) * scale + bn.bias)
            mod[i] = fused
            mod[i + 1] = nn.Identity()
    return m
