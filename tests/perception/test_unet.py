"""U-Net: output shapes for any input size, gradients, rebuild from its config."""

from __future__ import annotations

import copy

import pytest
import torch

from cableroute.perception.unet import UNet, build_unet


@pytest.fixture(autouse=True)
def one_thread():
    # Two OpenMP threads on a busy 2-core machine are many times slower than one.
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.mark.parametrize("hw", [(64, 96), (50, 70), (120, 160)])
def test_forward_shape(hw: tuple[int, int]) -> None:
    net = UNet(base=4, depth=3).eval()
    with torch.inference_mode():
        y = net(torch.rand(2, 3, *hw))
    assert y.shape == (2, 1, *hw)
    assert torch.isfinite(y).all()


def test_default_size_is_small() -> None:
    n = sum(p.numel() for p in UNet().parameters())
    assert 50_000 < n < 1_000_000  # base 8, depth 4: ~0.5 M parameters, ~2 MB of weights


def test_gradients_reach_every_parameter() -> None:
    net = UNet(base=4, depth=2)
    net(torch.rand(1, 3, 32, 32)).mean().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())


def test_rebuild_from_arch_config() -> None:
    with torch.random.fork_rng():
        torch.manual_seed(0)
        net = UNet(base=4, depth=2).eval()
    copy = build_unet(net.arch_config()).eval()
    copy.load_state_dict(net.state_dict())
    x = torch.rand(1, 3, 40, 56)
    with torch.inference_mode():
        assert torch.equal(net(x), copy(x))
    with pytest.raises(ValueError):
        build_unet({"name": "ResNet", "base": 4, "depth": 2})
    with pytest.raises(ValueError):
        UNet(depth=0)


def test_output_starts_at_cable_prior() -> None:
    with torch.random.fork_rng():
        torch.manual_seed(0)
        net = UNet(base=4, depth=2).eval()
    with torch.inference_mode():
        p = torch.sigmoid(net(torch.rand(2, 3, 32, 48)))
    assert 0.005 < float(p.mean()) < 0.1


def test_unshuffle_stem_keeps_full_resolution() -> None:
    net = UNet(base=4, depth=2, unshuffle=2).eval()
    with torch.inference_mode():
        y = net(torch.rand(1, 3, 48, 64))
    assert y.shape == (1, 1, 48, 64)
    assert net.inc[0].in_channels == 12 and net.head.out_channels == 4
    cfg = net.arch_config()
    assert cfg["unshuffle"] == 2
    copy = build_unet(cfg).eval()
    copy.load_state_dict(net.state_dict())
    x = torch.rand(1, 3, 32, 32)
    with torch.inference_mode():
        assert torch.equal(net(x), copy(x))
        with pytest.raises(ValueError):
            net(torch.rand(1, 3, 33, 32))
    # configs without the key (older weights) build the plain U-Net
    assert build_unet({"base": 4, "depth": 2}).unshuffle == 1


@pytest.mark.parametrize("r", [1, 2, 4])
def test_cells_from_the_uint8_frame_match_forward(r: int) -> None:
    import numpy as np
    import torch.nn.functional as F

    from cableroute.perception.unet import (
        cell_logits_to_image,
        image_to_cells,
        pixel_major_stem,
    )

    rgb = (np.random.default_rng(r).random((16, 24, 3)) * 255).astype(np.uint8)
    x = torch.from_numpy(rgb.transpose(2, 0, 1).copy()).float()[None] / 255.0
    want = F.pixel_unshuffle(x - 0.5, r) if r > 1 else x - 0.5
    got = image_to_cells(rgb, r)
    assert got.shape == want.shape
    torch.testing.assert_close(got, want, atol=1e-6, rtol=0)
    net = UNet(base=4, depth=2, unshuffle=r).eval()
    with torch.inference_mode():
        torch.testing.assert_close(net.forward_cells(got), net(x), atol=1e-5, rtol=0)
        fast = pixel_major_stem(copy.deepcopy(net))
        torch.testing.assert_close(fast.forward_cells(image_to_cells(rgb, r, "ijc")), net(x))
        z = cell_logits_to_image(net, net.features(got))
        np.testing.assert_allclose(z, net.forward_cells(got)[0, 0].numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="order"):
        image_to_cells(rgb, r, "jic")
