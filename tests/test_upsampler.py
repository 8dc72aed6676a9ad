"""The learned convex upsampler (model option ``upsampler="convex"``): exact at init, trainable, loadable."""
from __future__ import annotations

import torch

from doduo.conventions import upsample_flow
from doduo.models.doduo_net import DoduoNet
from doduo.models.upsampler import ConvexUpsampler, bilinear_logits, convex_upsample


def test_initial_weights_reproduce_bilinear_upsampling():
    torch.manual_seed(0)
    flow_cells = torch.randn(2, 2, 5, 7) * 3  # [B, 2, h, w] cells, borders included
    up = ConvexUpsampler(channels=16)
    out = up(torch.randn(2, 16, 5, 7), flow_cells)
    ref = upsample_flow(flow_cells, 8)
    assert out.shape == (2, 2, 40, 56)
    assert torch.allclose(out, ref, atol=1e-5), float((out - ref).abs().max())


def test_convex_weights_select_taps():
    """A one-hot tap choice copies that neighbour's flow to every sub-pixel (layout of bilinear_logits)."""
    flow_cells = torch.arange(2 * 3 * 3, dtype=torch.float32).view(1, 2, 3, 3)
    logits = torch.full((1, 9 * 4, 3, 3), -50.0)
    k = 3 * 0 + 2  # tap (ky=0, kx=2): the neighbour up-right, offsets (-1, +1)
    logits[:, k * 4:(k + 1) * 4] = 0.0
    out = convex_upsample(flow_cells, logits, factor=2)  # [1, 2, 6, 6]
    # the centre cell (1, 1) takes cell (0, 2)'s flow, times the factor
    assert torch.allclose(out[0, :, 2:4, 2:4], 2 * flow_cells[0, :, 0, 2, None, None].expand(2, 2, 2))
    assert bilinear_logits(8).shape == (576,)


def test_network_option_keys_and_gradients():
    bil, cvx = DoduoNet(None), DoduoNet(None, upsampler="convex")
    extra = set(cvx.state_dict()) - set(bil.state_dict())
    assert extra and all(k.startswith("upsampler.") for k in extra)
    assert set(bil.state_dict()) <= set(cvx.state_dict())
    cvx.load_state_dict({**cvx.state_dict(), **bil.state_dict()})
    x, y = torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        a, b = bil(x, y), cvx(x, y)
    assert torch.allclose(a.flow, b.flow, atol=1e-4)  # same trunk, fresh head = bilinear
    cvx.upsampler.head.weight.data.normal_(0, 0.1)
    out = cvx(x, y)
    out.flow.square().mean().backward()
    assert cvx.upsampler.head.weight.grad.abs().sum() > 0
