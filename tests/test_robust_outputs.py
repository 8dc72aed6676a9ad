"""Outputs of huge inputs are computed in blocks of rows (bounded memory); the blocks give the same values."""
from __future__ import annotations

import numpy as np
import torch

from doduo import pair_outputs, viz
from doduo.conventions import warp
from doduo.io import read_flo, write_flo


def _flow(h: int = 37, w: int = 29) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return torch.randn(1, 2, h, w, generator=g) * 6  # [1, 2, H, W]


def test_blockwise_warp_equals_whole_warp():
    img = torch.rand(1, 3, 37, 29, generator=torch.Generator().manual_seed(1))
    flow = _flow()
    assert torch.equal(warp(img, flow, rows=5), warp(img, flow))


def test_blockwise_colour_and_uint8_equal_whole(monkeypatch):
    flow = _flow()[0].numpy()
    flow[0, 3, 4] = np.nan  # non-finite vectors are black in both
    whole = viz.flow_to_color(flow)
    monkeypatch.setattr(viz, "ROW_BLOCK", 29 * 4)  # 4 rows per block
    assert np.array_equal(viz.flow_to_color(flow), whole)
    img = torch.rand(3, 37, 29, generator=torch.Generator().manual_seed(2))
    monkeypatch.setattr(pair_outputs, "BLOCK_ROWS", 5)
    want = (img.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    assert np.array_equal(pair_outputs._to_uint8(img), want)


def test_flo_written_in_blocks_round_trips(tmp_path):
    f = np.random.default_rng(0).normal(size=(2, 3, (1 << 19) + 7)).astype(np.float32)  # several blocks per file
    write_flo(tmp_path / "f.flo", f)
    np.testing.assert_array_equal(read_flo(tmp_path / "f.flo"), np.moveaxis(f, 0, -1))
