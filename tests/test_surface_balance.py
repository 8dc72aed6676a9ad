"""The surface-balanced flow loss (``loss.surface_balance``, :func:`doduo.train.losses.surface_weights`)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from doduo.train.config import load_config
from doduo.train.losses import flow_loss, surface_weights
from doduo.train.synthetic import MotionRanges, render_pair
from doduo.train.synthetic_data import pair_to_item


def _scene():
    """One 32x32 pair: background (id 0) and an 8x8 layer (id 2) in cells (1, 1); the bottom rows invalid."""
    surface = torch.zeros(1, 32, 32, dtype=torch.long)
    surface[:, 8:16, 8:16] = 2
    valid = torch.ones(1, 32, 32, dtype=torch.bool)
    valid[:, 24:] = False
    return surface, valid


def test_each_surface_gets_an_equal_share_with_mean_one():
    surface, valid = _scene()
    w, cells = surface_weights(surface, valid, 1.0)
    n = valid.sum()  # 768 valid pixels: 704 background, 64 layer
    assert float(w[valid].mean()) == pytest.approx(1.0)
    assert float(w[(surface == 2) & valid].sum()) == pytest.approx(float(w[(surface == 0) & valid].sum()))
    assert float(w[0, 10, 10]) == pytest.approx(float(n) / (2 * 64))  # N / (S n)
    assert float(w[~valid].abs().max()) == 0.0
    assert cells.shape == (1, 4, 4)
    assert float(cells[0, 1, 1]) == pytest.approx(float(w[0, 10, 10]))  # a cell inside the layer
    assert float(cells[0, 3, 0]) == 1.0  # no valid pixel: weight 1 (valid_cells masks it)


def test_balance_mixes_with_the_plain_mean():
    surface, valid = _scene()
    w0, c0 = surface_weights(surface, valid, 0.0)
    assert torch.equal(w0, valid.float()) and torch.equal(c0, torch.ones_like(c0))
    w1, _ = surface_weights(surface, valid, 1.0)
    half, _ = surface_weights(surface, valid, 0.5)
    assert torch.allclose(half, 0.5 * w0 + 0.5 * w1)


def test_an_error_on_the_small_layer_costs_its_share_not_its_area():
    surface, valid = _scene()
    gt = torch.zeros(1, 2, 32, 32)
    flow = gt.clone()
    flow[:, :, 8:16, 8:16] = 10.0  # wrong on the layer only
    cells_gt = torch.zeros(1, 2, 4, 4)
    vc = torch.zeros(1, 4, 4, dtype=torch.bool)  # full-resolution term only
    plain = float(flow_loss(flow, cells_gt, gt, valid, cells_gt, vc))
    balanced = float(flow_loss(flow, cells_gt, gt, valid, cells_gt, vc, weights=surface_weights(surface, valid, 1.0)))
    assert balanced / plain == pytest.approx((768 / 2) / 64, rel=1e-2)  # half the weight instead of 64/768 (psi(0) > 0)


def test_items_carry_the_surface_and_the_setting_is_checked():
    rng = np.random.default_rng(0)
    tex = (np.random.default_rng(1).random((80, 120, 3)) * 255).astype(np.uint8)
    pair = render_pair(rng, tex, [tex[::-1].copy()], (64, 96), MotionRanges(max_layers=1))
    item = pair_to_item(pair, 0)
    assert item["surface"].shape == (64, 96) and torch.equal(item["surface"], torch.from_numpy(pair.surface).long())
    with pytest.raises(ValueError, match="surface_balance must be in"):
        load_config(None, ["loss.surface_balance=1.5"])
