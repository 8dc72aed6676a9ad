"""Unit behaviour of the training losses, visible-region selection and the cycle mask."""
from __future__ import annotations

import pytest
import torch

from doduo.conventions import warp
from doduo.train.config import LossConfig
from doduo.train.losses import (charbonnier, distance_consistency_loss, featuremetric_loss, photometric_loss,
                                smoothness_loss)
from doduo.train.objective import compute_losses, visible_region
from doduo.train.visible import cycle_consistency_mask, segment_scores, select_segments


def test_charbonnier_values():
    x = torch.tensor([0.0, 1.0, -2.0])
    want = (x**2 + 1e-6) ** 0.45
    assert torch.allclose(charbonnier(x), want)
    assert charbonnier(torch.tensor(0.0)).item() == pytest.approx(1e-6**0.45)


def test_photometric_masked_mean():
    a = torch.zeros(1, 3, 4, 4)
    b = torch.zeros(1, 3, 4, 4)
    b[..., :2] = 1.0  # error 1 on the left half
    left = torch.zeros(1, 4, 4)
    left[..., :2] = 1
    assert photometric_loss(a, b, left).item() == pytest.approx(charbonnier(torch.tensor(1.0)).item(), rel=1e-6)
    assert photometric_loss(a, b, 1 - left).item() == pytest.approx(charbonnier(torch.tensor(0.0)).item(), rel=1e-6)
    assert photometric_loss(a, b, torch.zeros(1, 4, 4)).item() == 0.0  # empty mask -> 0, not NaN


def test_featuremetric_downsamples_mask_nearest():
    feat = torch.zeros(1, 2, 2, 2)
    warped = torch.zeros(1, 2, 2, 2)
    warped[..., 0, 0] = 3.0
    mask = torch.zeros(1, 16, 16)
    mask[:, :8, :8] = 1  # only cell (0, 0) at 1/8
    assert featuremetric_loss(warped, feat, mask).item() == pytest.approx(charbonnier(torch.tensor(3.0)).item(), rel=1e-6)


def test_distance_consistency_translation_vs_scaling():
    segs = torch.ones(1, 1, 8, 8)
    shift = torch.zeros(1, 2, 8, 8)
    shift[:, 0] = 3.5
    base = charbonnier(torch.tensor(0.0)).item()
    assert distance_consistency_loss(shift, segs).item() == pytest.approx(base, rel=1e-4)
    ys, xs = torch.meshgrid(torch.arange(8.0), torch.arange(8.0), indexing="ij")
    zoom = torch.stack([xs, ys])[None] * 0.5  # distances grow by 1.5x
    # horizontal/vertical neighbours: |1 - 1.5| = 0.5; diagonals: |sqrt2 - 1.5 sqrt2|
    want = (2 * charbonnier(torch.tensor(0.5)) + 2 * charbonnier(torch.tensor(0.5 * 2**0.5))).item() / 4
    assert distance_consistency_loss(zoom, segs).item() == pytest.approx(want, rel=1e-4)


def test_distance_consistency_per_segment_average():
    flow = torch.zeros(1, 2, 8, 8)
    ys, xs = torch.meshgrid(torch.arange(8.0), torch.arange(8.0), indexing="ij")
    flow[:, 0, :, 4:] = xs[:, 4:]  # stretch the right half 2x horizontally
    left = torch.zeros(1, 1, 8, 8)
    left[..., :3] = 1
    right = torch.zeros(1, 1, 8, 8)
    right[..., 5:] = 1
    l_left = distance_consistency_loss(flow, left)
    l_right = distance_consistency_loss(flow, right)
    both = distance_consistency_loss(flow, torch.cat([left, right], 1))
    assert l_left.item() == pytest.approx(charbonnier(torch.tensor(0.0)).item(), rel=1e-4)
    assert l_right.item() > 0.1
    assert both.item() == pytest.approx((l_left + l_right).item() / 2, rel=1e-5)


def test_smoothness_zero_for_constant_flow_and_grows_with_gradient():
    segs = torch.ones(1, 1, 6, 6)
    const = torch.full((1, 2, 6, 6), 2.0)
    eps = charbonnier(torch.tensor(0.0)).item()
    assert smoothness_loss(const, segs).item() == pytest.approx(2 * eps, rel=1e-4)  # psi summed over 2 channels
    ramp = torch.zeros(1, 2, 6, 6)
    ramp[:, 0] = torch.arange(6.0).view(1, 6)
    assert smoothness_loss(ramp, segs).item() > smoothness_loss(const, segs).item() + 0.5


def test_select_segments_prefers_high_correlation():
    corr_max = torch.zeros(1, 2, 2)
    corr_max[0, 1, 1] = 5.0  # bottom-right cell
    corr_max[0, 0, 1] = 2.0  # top-right cell
    ids = torch.zeros(16, 16, dtype=torch.long)
    ids[:8, 8:] = 1
    ids[8:, :8] = 2
    ids[8:, 8:] = 3
    segs = torch.nn.functional.one_hot(ids, 4).permute(2, 0, 1)[None].float()  # [1, 4, 16, 16]
    scores = segment_scores(corr_max, segs)
    assert torch.allclose(scores, torch.tensor([[0.0, 2.0, 0.0, 5.0]]))
    selected, union = select_segments(corr_max, segs, k=2)
    assert torch.equal(selected[0, 0], segs[0, 3]) and torch.equal(selected[0, 1], segs[0, 1])
    assert union.sum().item() == 128 and union[0, :, 8:].all()
    with pytest.raises(ValueError, match="top_k"):
        select_segments(corr_max, segs[:, :1], k=2)


def test_cycle_mask_consistent_and_inconsistent():
    fwd = torch.zeros(1, 2, 16, 16)
    fwd[:, 0] = 2.0
    mask = cycle_consistency_mask(fwd, -fwd, legacy=False)
    assert mask[0, :, :13].all()  # round trip closes where the target stays inside the image
    bad = cycle_consistency_mask(fwd, fwd.clone(), legacy=False)
    assert bad.sum() == 0


def test_objective_switches():
    torch.manual_seed(0)
    b, h, w = 1, 16, 16
    src, dst = torch.randn(b, 3, h, w), torch.randn(b, 3, h, w)
    flow = torch.randn(b, 2, h, w, requires_grad=True)
    flow_cells = torch.randn(b, 2, 2, 2, requires_grad=True)
    corr = torch.randn(b, 2, 2)
    sem = torch.randn(b, 4, 2, 2), torch.randn(b, 4, 2, 2)
    segs = torch.ones(b, 2, h, w)
    full = compute_losses(LossConfig(), src, dst, flow, flow_cells, corr, segs, *sem)
    expect = full["photometric"] + full["featuremetric"] + full["distance_consistency"]
    assert torch.allclose(full["loss"], expect)
    smooth = compute_losses(LossConfig(distance=0, smoothness=1), src, dst, flow, flow_cells, corr, segs, *sem)
    assert torch.allclose(smooth["loss"], full["photometric"] + full["featuremetric"] + full["smoothness"])
    nophoto = compute_losses(LossConfig(photometric=0), src, dst, flow, flow_cells, corr, segs, *sem)
    assert torch.allclose(nophoto["loss"], full["featuremetric"] + full["distance_consistency"])
    regions, union = visible_region(LossConfig(visible="none"), corr, None, flow)
    assert union.all() and regions.shape == (b, 1, h, w)
    full["loss"].backward()
    assert flow.grad.abs().sum() > 0 and flow_cells.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="backward flow"):
        visible_region(LossConfig(visible="cycle"), corr, segs, flow)


def test_photometric_warp_is_legacy_by_default():
    img = torch.rand(1, 3, 8, 8)
    zero = torch.zeros(1, 2, 8, 8)
    # the official normalization does not reproduce the image under zero flow; the exact one does
    assert not torch.allclose(warp(img, zero, legacy=True), img, atol=1e-3)
    assert torch.allclose(warp(img, zero, legacy=False), img, atol=1e-5)
