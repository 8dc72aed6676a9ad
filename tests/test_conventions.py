"""Coordinate conventions (doduo.conventions): x before y, integer pixel centres, align_corners=False."""
from __future__ import annotations

import torch
import torch.nn.functional as F

from doduo.conventions import (coords_grid, full_to_low_coords, low_to_full_coords, nearest_pixel, normalize_coords,
                               round_trip_error, sample, upsample_flow, warp)


def test_sampling_at_pixel_centres_returns_the_pixels():
    img = torch.arange(2 * 3 * 5 * 7, dtype=torch.float32).view(2, 3, 5, 7)
    pts = coords_grid(2, 5, 7).flatten(2).transpose(1, 2)  # [B, 35, 2] (x, y)
    out = sample(img, pts)  # [B, 35, 3]
    torch.testing.assert_close(out, img.flatten(2).transpose(1, 2))
    # legacy (official 2x/(W-1)-1) normalization is exact with align_corners=True, not with False
    legacy = F.grid_sample(img, normalize_coords(pts, 5, 7, legacy=True)[:, :, None], align_corners=True)[..., 0]
    torch.testing.assert_close(legacy.transpose(1, 2), out)


def test_x_is_column_and_warp_follows_target_equals_source_plus_flow():
    img = torch.zeros(1, 1, 6, 8)
    img[0, 0, 2, 5] = 1.0  # row 2, column 5
    assert sample(img, torch.tensor([[[5.0, 2.0]]]))[0, 0, 0] == 1.0
    flow = torch.zeros(1, 2, 6, 8)
    flow[:, 0] = 2.0  # every source pixel goes 2 px right
    flow[:, 1] = -1.0  # and 1 px up
    out = warp(img, flow)
    assert out[0, 0, 3, 3] == 1.0 and out.sum() == 1.0  # source (3, 3) + (2, -1) = target (5, 2)


def test_upsampled_flow_scales_and_grid_mapping_round_trips():
    flow_cells = torch.randn(1, 2, 4, 6)
    up = upsample_flow(flow_cells, 8)
    assert up.shape == (1, 2, 32, 48)
    torch.testing.assert_close(up.mean((2, 3)), flow_cells.mean((2, 3)) * 8, atol=1e-5, rtol=1e-5)
    p = torch.tensor([[0.0, 0.0], [3.5, 7.0], [47.0, 31.0]])
    torch.testing.assert_close(low_to_full_coords(full_to_low_coords(p)), p)
    # the centre of 1/8 cell (0, 0) is the centre of the top-left 8x8 block: pixel 3.5
    assert low_to_full_coords(torch.tensor(0.0)) == 3.5


def test_round_trip_error_and_nearest_pixel():
    fwd = torch.zeros(1, 2, 6, 8)
    fwd[:, 0] = 2.0  # every pixel moves +2 in x
    assert torch.allclose(round_trip_error(fwd, -fwd), torch.zeros(1, 6, 8))  # a consistent pair: back home
    back = torch.zeros(1, 2, 6, 8)
    back[:, 1, :, 5] = 1.0  # the column the pixels of column 3 land on sends them 1 px down
    err = round_trip_error(fwd, back)
    assert torch.allclose(err[0, :, 3], torch.full((6,), (2.0 ** 2 + 1.0) ** 0.5)) and torch.allclose(err[0, :, 0], torch.full((6,), 2.0))
    pts = torch.tensor([[0.4, 0.6], [2.5, 3.5], [-3.0, 9.0], [7.6, 1.49]])
    assert nearest_pixel(pts, (6, 8)).tolist() == [[0.0, 1.0], [2.0, 4.0], [0.0, 5.0], [7.0, 1.0]]  # half to even, clamped
