"""The exact sparse candidate matching equals the paper's dense equations."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from skimage import data

from doduo.conventions import coords_grid
from doduo.models.matching import candidate_mask, dense_mask_from, match_candidates, match_dense_reference, row_threshold


@pytest.mark.parametrize("n", [7, 320, 1024, 1537])
def test_topk_threshold_equals_torch_quantile(n):
    g = torch.Generator().manual_seed(n)
    aff = torch.randn(3, 17, n, generator=g)
    aff[0, :, : n // 3] = aff[0, :, :1]  # ties
    thr, _, _ = row_threshold(aff, 0.99)
    torch.testing.assert_close(thr, torch.quantile(aff, 0.99, dim=-1, keepdim=True), rtol=0, atol=0)


def _grid(h, w):
    return coords_grid(1, h, w)[0].flatten(1).t()  # [h*w, 2]


@pytest.mark.parametrize("budget", [1 << 24, 1000])  # one chunk, many chunks
def test_sparse_matching_equals_dense_reference(budget):
    g = torch.Generator().manual_seed(0)
    h, w, c = 12, 16, 32
    f0, f1 = torch.randn(2, h * w, c, generator=g), torch.randn(2, h * w, c, generator=g)
    s0, s1 = torch.randn(2, h * w, 24, generator=g), torch.randn(2, h * w, 24, generator=g)
    grid = _grid(h, w)
    m = match_candidates(f0, f1, grid, s0, s1, ratio=0.05, budget=budget)
    mask = candidate_mask(s0, s1, 0.05)
    flow_ref, cost_ref = match_dense_reference(f0, f1, grid, mask)
    torch.testing.assert_close(m.flow, flow_ref, atol=1e-5, rtol=0)
    torch.testing.assert_close(m.corr_max, cost_ref.amax(-1), atol=1e-5, rtol=0)
    assert torch.equal(dense_mask_from(m, h * w), mask)
    # no prior: dense softmax over all targets
    m0 = match_candidates(f0, f1, grid, None, None, budget=budget)
    torch.testing.assert_close(m0.flow, match_dense_reference(f0, f1, grid, None)[0], atol=1e-5, rtol=0)


def _patch_features(img: np.ndarray, scale: float = 20.0) -> torch.Tensor:
    x = torch.from_numpy(img).float()[None, None] / 255  # [1, 1, H, W]
    f = F.unfold(x, 8, stride=8)  # [1, 64, h*w]
    f = f - f.mean(1, keepdim=True)
    return F.normalize(f, dim=1).transpose(1, 2) * scale  # [1, h*w, 64]


@pytest.mark.parametrize("shift", [(2, 1), (-3, 2), (0, -4)])
def test_known_integer_shift_recovered_with_identical_features(shift):
    """A real photograph and a copy shifted by whole cells: soft-argmax recovers the shift."""
    img = data.gravel()[:256, :320]  # a real, richly textured photograph
    dx, dy = shift
    moved = np.roll(img, (dy * 8, dx * 8), axis=(0, 1))  # content moves by (+dx, +dy) cells
    f0, f1 = _patch_features(img), _patch_features(moved)
    h, w = 32, 40
    for sem in (None, (f0, f1)):
        m = match_candidates(f0, f1, _grid(h, w), *(sem or (None, None)), ratio=0.01)
        flow = m.flow[0].view(h, w, 2)[4:-4, 5:-5]  # interior, away from the wrapped border
        err = (flow - torch.tensor([dx, dy], dtype=torch.float32)).abs()
        assert float(err.median()) < 0.01 and float((err < 0.25).float().mean()) > 0.95
