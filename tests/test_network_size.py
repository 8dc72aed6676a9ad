"""Two resolutions, one policy: the refined default runs its network at its own working size (and
optionally its semantic prior on a coarser grid) while the flow is refined and returned at the input size."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from skimage.data import coffee

import doduo
from doduo.cli import main
from doduo.models.doduo_net import DoduoNet, coarse_prior_tokens
from doduo.hub import get_spec

SHIFT = (12, -6)  # (x, y) px: a source pixel (x, y) is at (x + 12, y - 6) in the target


def shifted_pair(h: int = 144, w: int = 224) -> tuple[np.ndarray, np.ndarray]:
    """A real photo pair [h, w, 3] uint8 whose content moves by SHIFT."""
    img = coffee()
    y0, x0 = 60, 120
    src = img[y0:y0 + h, x0:x0 + w]
    dst = img[y0 - SHIFT[1]:y0 - SHIFT[1] + h, x0 - SHIFT[0]:x0 - SHIFT[0] + w]
    return np.ascontiguousarray(src), np.ascontiguousarray(dst)


class GridPrior(torch.nn.Module):
    """A stand-in prior whose token at cell (i, j) of any grid is the cell centre's image position
    (x, y) in [0, 1], so where a token lands after upsampling is exact arithmetic."""

    patch_size = 8

    def forward_grid(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        h, w = grid
        ys = (torch.arange(h) + 0.5) / h
        xs = (torch.arange(w) + 0.5) / w
        pos = torch.stack(torch.meshgrid(xs, ys, indexing="xy"), -1).reshape(1, h * w, 2)  # [1, h*w, 2] (x, y)
        return pos.expand(x.shape[0], -1, -1)


def test_coarse_prior_tokens_are_aligned_with_the_flow_grid():
    image = torch.zeros(1, 3, 64, 96)
    fine = GridPrior().forward_grid(image, (8, 12))  # [1, 96, 2] the flow grid's own centres
    coarse = coarse_prior_tokens(GridPrior(), image, (8, 12), 2)  # computed on 4x6, upsampled to 8x12
    inner = fine.reshape(8, 12, 2)[1:-1, 1:-1]
    assert torch.allclose(coarse.reshape(8, 12, 2)[1:-1, 1:-1], inner, atol=1e-6)  # bilinear is exact inside
    with pytest.raises(ValueError, match="prior_stride=8"):
        coarse_prior_tokens(GridPrior(), image, (7, 12), 2)
    for bad in (4, 12, 32, True):
        with pytest.raises(ValueError, match="prior_stride must be one of 8, 16"):
            DoduoNet(None, prior_stride=bad)


@pytest.fixture(scope="module")
def fast_default():
    return doduo.load()


def test_the_default_runs_its_network_at_its_own_size_and_refines_at_the_input_size(fast_default):
    opts = get_spec("doduo").refined_options
    assert set(opts) == {"max_side", "prior_stride", "bf16", "test_rotations", "rotation_gate", "rotation_margin"}
    m = fast_default
    assert m.max_side == opts["max_side"] and m.net.prior_stride == opts["prior_stride"]
    assert (m.test_rotations, m.rotation_gate, m.rotation_margin) == (8, 0.2, 0.05)  # docs/training.md's gated rotations
    assert doduo.load(refine=None).test_rotations == 1  # chosen for the refined default only
    for h, w in ((480, 848), (1080, 1920)):
        side = m.max_side(max(h, w))  # 256 up to 1024-px inputs, then a quarter of the side
        nh, nw = m.working_size(h, w)
        assert max(nh, nw) <= side + 8 and m.refine_size(h, w) == (h, w)
    assert m.working_size(480, 848) == (144, 256) and m.working_size(1080, 1920) == (272, 480)
    # the network alone (the paper's method) keeps its own size: the input under the pixel budget
    alone = doduo.load(refine=None)
    assert alone.max_side is None and alone.net.prior_stride == 8 and alone.working_size(480, 640) == (480, 640)
    # a caller's setting wins over the name's
    assert doduo.load(max_side=128, prior_stride=8).max_side == 128


def test_a_known_shift_is_recovered_through_the_small_network(fast_default):
    src, dst = shifted_pair()
    big = np.kron(src, np.ones((2, 2, 1), np.uint8)), np.kron(dst, np.ones((2, 2, 1), np.uint8))  # 288x448, shift doubled
    res = fast_default.predict(*big)
    assert res.refine_size == (288, 448) and res.working_size == (160, 256)
    flow = res.flow[0].numpy()  # [2, H, W] input pixels
    inner = flow[:, 24:-24, 24:-40]
    err = np.hypot(inner[0] - 2 * SHIFT[0], inner[1] - 2 * SHIFT[1])
    assert np.median(err) < 0.5 and (err < 1).mean() > 0.9


def test_the_coarse_prior_keeps_the_true_target_among_the_candidates():
    """prior_stride=16 changes the candidate sets, not the network: the true target cell stays offered."""
    src, dst = shifted_pair(160, 256)
    recalls = {}
    for ps in (8, 16):
        m = doduo.load(refine=None, prior_stride=ps)
        res = m.predict(src, dst)
        idx, keep = res.matching.index[0], res.matching.keep[0]  # [N, k]
        h, w = res.coarse_flow.shape[-2:]
        ii, jj = np.divmod(np.arange(h * w), w)
        target = (ii + round(SHIFT[1] / 8)).clip(0, h - 1) * w + (jj + round(SHIFT[0] / 8)).clip(0, w - 1)
        hit = ((idx == torch.from_numpy(target)[:, None]) & keep).any(1).numpy()
        recalls[ps] = hit.mean()
    assert recalls[8] > 0.6 and recalls[16] > recalls[8] - 0.15, recalls


def test_match_names_both_sizes(tmp_path, capsys):
    from PIL import Image

    src, dst = shifted_pair()
    Image.fromarray(src).save(tmp_path / "a.png")
    Image.fromarray(dst).save(tmp_path / "b.png")
    assert main(["match", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "-o", str(tmp_path / "out"),
                 "--max-side", "128"]) == 0
    captured = capsys.readouterr()
    assert "network at 128x80, refinement at 224x144" in captured.err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["working_size"] == [80, 128] and summary["refine_size"] == [144, 224]
    from doduo.precision import native_bf16

    mode = "features" if native_bf16("cpu") else False  # the default's "auto"
    assert summary["bf16"] == mode and (f"; bf16 {mode}" in captured.err) == bool(mode)


def test_a_growing_side_bounds_large_inputs_by_a_share_of_their_side():
    from doduo.baselines.simple import ZeroFlow
    from doduo.sizing import GrowingSide

    m = ZeroFlow()
    m.multiple, m.max_side = 16, GrowingSide(256, 0.25, 512)
    assert m.working_size(480, 848) == (144, 256)  # 848 / 4 < 256: the base bound
    assert m.working_size(1080, 1920) == (272, 480)  # 1920 / 4 = 480
    assert m.working_size(2160, 3840) == (288, 512)  # capped at the limit
    assert m.working_size(128, 160) == (128, 160)  # smaller than the bound: as is
    with pytest.raises(ValueError, match="GrowingSide needs"):
        GrowingSide(512, 0.25, 256)
