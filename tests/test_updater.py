"""The learned local update (model option ``updater="local"``): its correlation, identity at init, training
and loading, and ``model.train_only``."""
from __future__ import annotations

import pytest
import torch

from doduo.conventions import coords_grid
from doduo.models.doduo_net import DoduoNet
from doduo.models.local_correlation import correlation_pyramid, local_correlation
from doduo.models.updater import LocalUpdater, check_updater
from doduo.train.network import train_only
from doduo.weights.meta import WeightsMeta
from doduo.weights.network import network_for


def shifted_pair(dx: int, dy: int, h: int = 12, w: int = 16, c: int = 16) -> tuple[torch.Tensor, torch.Tensor]:
    """Random source features and the target they become when the content moves by (dx, dy) cells."""
    torch.manual_seed(0)
    f = torch.randn(1, c, h, w)
    return f, torch.roll(f, shifts=(dy, dx), dims=(2, 3))


def test_correlation_peaks_at_the_shift():
    f, g = shifted_pair(2, 1, c=128)  # a feature's product with itself stands out of random ones
    base = coords_grid(1, 12, 16)
    corr = local_correlation(correlation_pyramid(f, g, 3), base.clone(), radius=3)  # [1, 3 * 49, 12, 16]
    assert corr.shape == (1, 147, 12, 16)
    inner = corr[0, :49, 2:9, 1:12]  # level 0, cells whose shifted match is inside the target
    assert set(inner.argmax(0).flatten().tolist()) == {(1 + 3) * 7 + (2 + 3)}  # offset (dx=2, dy=1), row-major window
    # started at the truth, the centre of the window is the match: dx, dy = 0
    at_truth = local_correlation(correlation_pyramid(f, g, 1), base + torch.tensor([2.0, 1.0]).view(1, 2, 1, 1), 3)
    assert set(at_truth[0, :, 2:9, 1:12].argmax(0).flatten().tolist()) == {3 * 7 + 3}


def test_correlation_is_the_dot_product_with_pooled_target_features():
    """Level l's window entry = <f_src(p), mean of the target's 2^l x 2^l block there> / sqrt(C) (no sampling blur at
    block centres)."""
    torch.manual_seed(1)
    f, g = torch.randn(1, 8, 8, 8), torch.randn(1, 8, 8, 8)
    pyr = correlation_pyramid(f, g, 2)
    # source cell (x=3, y=2), estimate at flow-grid (4.5, 2.5): the centre of level-1 cell (2, 1)
    target = coords_grid(1, 8, 8).clone()
    target[0, :, 2, 3] = torch.tensor([4.5, 2.5])
    corr = local_correlation(pyr, target, radius=1)  # [1, 2 * 9, 8, 8]
    block = g[0, :, 2:4, 4:6].mean((1, 2))  # level-1 cell (x=2, y=1)
    expected = (f[0, :, 2, 3] * block).sum() / 8 ** 0.5
    assert torch.allclose(corr[0, 9 + 4, 2, 3], expected, atol=1e-5)


def test_updater_starts_as_the_identity_and_learns():
    torch.manual_seed(0)
    r = LocalUpdater(channels=16, iterations=2)
    f1, f2, flow = torch.randn(2, 16, 6, 8), torch.randn(2, 16, 6, 8), torch.randn(2, 2, 6, 8)
    out = r(f1, f2, flow)
    assert out.shape == flow.shape and torch.equal(out, flow)
    out.square().mean().backward()
    assert r.head[-1].weight.grad.abs().sum() > 0  # the zero layer gets a gradient, so training moves it


def test_min_update_keeps_the_given_flow_where_the_update_is_short():
    """The head's bias set to a constant update of (0.3, 0.4) cells a step: two steps move every cell by 1.0 cell, kept
    at a gate of 0.99 and dropped whole at 1.01."""
    torch.manual_seed(0)
    r = LocalUpdater(channels=16, iterations=2)
    with torch.no_grad():
        r.head[-1].bias.copy_(torch.tensor([0.3, 0.4]))
    f1, f2, flow = torch.randn(1, 16, 6, 8), torch.randn(1, 16, 6, 8), torch.randn(1, 2, 6, 8)
    moved = flow + torch.tensor([0.6, 0.8]).view(1, 2, 1, 1)
    assert torch.allclose(r(f1, f2, flow), moved, atol=1e-6)
    r.min_update = 0.99
    assert torch.allclose(r(f1, f2, flow), moved, atol=1e-6)
    r.min_update = 1.01
    assert torch.equal(r(f1, f2, flow), flow)
    with pytest.raises(ValueError, match="min_update"):
        LocalUpdater(channels=16, min_update=-1)


def test_updater_corrects_a_shift_once_trained_a_little():
    """A few steps on one pair of shifted random features move a zero flow towards the shift (values, not shapes)."""
    f, g = shifted_pair(2, 1, c=16)
    torch.manual_seed(0)
    r = LocalUpdater(channels=16, iterations=3)
    opt = torch.optim.Adam(r.parameters(), lr=3e-3)
    truth = torch.tensor([2.0, 1.0]).view(1, 2, 1, 1).expand(1, 2, 12, 16)
    zero = torch.zeros(1, 2, 12, 16)
    with torch.no_grad():
        before = float((r(f, g, zero) - truth)[..., 2:9, 1:12].norm(dim=1).mean())
    for _ in range(60):
        opt.zero_grad()
        loss = (r(f, g, zero) - truth)[..., 2:9, 1:12].norm(dim=1).mean()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = float((r(f, g, zero) - truth)[..., 2:9, 1:12].norm(dim=1).mean())
    assert before == pytest.approx(5 ** 0.5, rel=1e-5) and after < 0.5 * before


def test_network_option_keys_flow_and_metadata():
    plain, updated = DoduoNet(None), DoduoNet(None, updater="local")
    extra = set(updated.state_dict()) - set(plain.state_dict())
    assert extra and all(k.startswith("updater.") for k in extra)
    updated.load_state_dict({**updated.state_dict(), **plain.state_dict()})
    x, y = torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        a, b = plain(x, y), updated(x, y)
    assert torch.allclose(a.flow, b.flow, atol=1e-5) and torch.allclose(a.flow_cells, b.flow_cells, atol=1e-6)
    # the metadata names the updater; a file's tensors imply it when the field is absent
    meta = WeightsMeta.from_dict({}, updated.state_dict())
    assert meta.updater == "local" and WeightsMeta.from_dict({}, plain.state_dict()).updater == "none"
    assert network_for(WeightsMeta(prior=None, updater="local")).updater is not None
    with pytest.raises(ValueError, match="unknown updater 'raft'; choose one of none, local"):
        check_updater("raft")


def test_train_only_freezes_the_rest():
    net = DoduoNet(None, updater="local")
    train_only(net, ["updater."])
    trained = {n for n, p in net.named_parameters() if p.requires_grad}
    assert trained and all(n.startswith("updater.") for n in trained)
    assert not any(p.requires_grad for p in net.unimatch.parameters())
    with pytest.raises(ValueError, match=r"model.train_only: no trainable parameter is named refinr\."):
        train_only(DoduoNet(None, updater="local"), ["refinr."])
