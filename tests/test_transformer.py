"""The split-window transformer against an independent formulation: dense attention over the whole
grid in natural token order, with -inf between windows and the official -100 between the wrapped
regions of a shifted window (no rolling, no window permutation)."""
from __future__ import annotations

import pytest
import torch

from doduo.models.transformer import FeatureTransformer, window_order


def dense_window_bias(h: int, w: int, splits: int, shift: bool) -> torch.Tensor:
    """[h*w, h*w] additive bias in natural order: -inf across windows, -100 across wrapped regions."""
    wh, ww = h // splits, w // splits
    sh, sw = (wh // 2, ww // 2) if shift else (0, 0)
    y, x = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    ry, rx = (y - sh) % h, (x - sw) % w  # position of each token in the rolled grid
    window = (ry // wh) * splits + rx // ww
    # the official regions of the rolled grid: [0, h - wh), [h - wh, h - sh), [h - sh, h)
    band_y = (ry >= h - wh).long() + (ry >= h - sh).long()
    band_x = (rx >= w - ww).long() + (rx >= w - sw).long()
    region = (band_y * 3 + band_x).flatten()
    window = window.flatten()
    bias = torch.zeros(h * w, h * w)
    if shift:
        bias[region[:, None] != region[None, :]] = -100.0
    bias[window[:, None] != window[None, :]] = float("-inf")
    return bias


def reference_layer(layer, source, target, bias):
    q, k, v = layer.q_proj(source), layer.k_proj(target), layer.v_proj(target)  # [B, N, C]
    attn = torch.softmax(q @ k.transpose(1, 2) / q.shape[-1] ** 0.5 + bias, -1)  # [B, N, N]
    msg = layer.norm1(layer.merge(attn @ v))
    if layer.ffn:
        msg = layer.norm2(layer.mlp(torch.cat([source, msg], -1)))
    return source + msg


def reference_transformer(tr: FeatureTransformer, f0, f1):
    b, c, h, w = f0.shape
    x0 = torch.cat([f0, f1], 0).flatten(2).transpose(1, 2)  # [2B, N, C]
    for i, block in enumerate(tr.layers):
        bias = dense_window_bias(h, w, tr.splits, shift=i % 2 == 1)
        x1 = torch.cat(x0.chunk(2, 0)[::-1], 0)
        x0 = reference_layer(block.self_attn, x0, x0, bias)
        x0 = reference_layer(block.cross_attn_ffn, x0, x1, bias)
    out = x0.transpose(1, 2).reshape(2 * b, c, h, w)
    return out[:b], out[b:]


@pytest.mark.parametrize("hw", [(8, 12), (12, 8), (4, 4)])
def test_split_window_transformer_matches_dense_formulation(hw):
    torch.manual_seed(0)
    h, w = hw
    tr = FeatureTransformer(num_layers=4, d_model=32).eval()
    f0, f1 = torch.randn(2, 32, h, w), torch.randn(2, 32, h, w)
    with torch.no_grad():
        a0, a1 = tr(f0, f1)
        r0, r1 = reference_transformer(tr, f0, f1)
    assert a0.shape == (2, 32, h, w)
    torch.testing.assert_close(a0, r0, atol=2e-5, rtol=0)
    torch.testing.assert_close(a1, r1, atol=2e-5, rtol=0)


def test_window_order_is_a_permutation_grouping_windows():
    h, w = 6, 8
    for shift in (False, True):
        order = window_order(h, w, 2, shift)
        assert sorted(order.tolist()) == list(range(h * w))
    # unshifted: the first window is the top-left 3x4 block, row-major
    first = window_order(h, w, 2, False)[:12].tolist()
    assert first == [y * w + x for y in range(3) for x in range(4)]
    # shifted: the first slot is the token half a window down and right of the origin
    assert window_order(h, w, 2, True)[0].item() == 1 * w + 2


def test_gradients_flow_through_the_permuted_layout():
    torch.manual_seed(0)
    tr = FeatureTransformer(num_layers=2, d_model=16)
    f0 = torch.randn(1, 16, 4, 8, requires_grad=True)
    f1 = torch.randn(1, 16, 4, 8)
    out0, _ = tr(f0, f1)
    out0.square().sum().backward()
    assert f0.grad is not None and torch.isfinite(f0.grad).all() and f0.grad.abs().sum() > 0
