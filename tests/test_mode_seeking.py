"""Mode seeking on the cost volume (``DoduoNet.mode_seeking``): it climbs to the peak, and it is an inference setting."""
from __future__ import annotations

import pytest
import torch

from doduo.conventions import upsample_flow
from doduo.models.doduo_net import DoduoNet
from doduo.models.mode_seeking import check_mode_seeking, mode_seek, mode_seek_candidates


def sharp_shifted_pair(dx: int, dy: int, h: int = 12, w: int = 16, c: int = 256) -> tuple[torch.Tensor, torch.Tensor]:
    """Source features and the target they become when the content moves by (dx, dy) cells; scaled so that the cost
    (dot product / sqrt(C)) peaks sharply at the match."""
    torch.manual_seed(0)
    f = torch.nn.functional.normalize(torch.randn(1, c, h, w), dim=1) * 12.0  # cost 9 at the match, ~0 elsewhere
    return f, torch.roll(f, shifts=(dy, dx), dims=(2, 3))


def test_mean_shift_climbs_from_a_biased_start_to_the_peak():
    f, g = sharp_shifted_pair(3, -2)
    truth = torch.tensor([3.0, -2.0]).view(1, 2, 1, 1)
    start = truth * 0.6  # the soft-argmax's pull towards zero: (1.8, -1.2) cells
    out = mode_seek(f, g, start.expand(1, 2, 12, 16).clone(), radius=2, steps=3)
    inner = out[..., 3:10, 1:12]  # cells whose match is inside the target
    err_before = float((start - truth).norm())
    err_after = (inner - truth).norm(dim=1)
    assert err_before == pytest.approx(0.4 * 13 ** 0.5, abs=1e-4)
    # most of the way in three steps: the window's other costs (bilinear blends of the peak) keep a quarter of a cell
    assert float(err_after.max()) < 0.35 and float(err_after.mean()) < 0.27


def test_a_start_at_the_peak_stays_there():
    f, g = sharp_shifted_pair(1, 1)
    truth = torch.tensor([1.0, 1.0]).view(1, 2, 1, 1).expand(1, 2, 12, 16).clone()
    out = mode_seek(f, g, truth, radius=1, steps=2)
    assert float((out - truth)[..., 2:10, 1:14].abs().max()) < 5e-3  # the other costs' weights nearly cancel


def test_candidate_mean_shift_climbs_to_the_nearer_mode_of_the_matching_distribution():
    """Two modes of the candidates' probabilities: x = 4 (two cells, 0.3 each) and x = 10 (0.4). From an estimate at
    6.5 a kernel of half-width 3 sees only the first, whose probability-weighted mean is x = 4.5; a cell whose kernel
    holds no candidate keeps its estimate."""
    position = torch.tensor([[4.0, 5.0], [5.0, 5.0], [10.0, 5.0]]).view(1, 1, 3, 2).expand(1, 2, 3, 2)  # [B, N=2, K, 2]
    prob = torch.tensor([0.3, 0.3, 0.4]).view(1, 1, 3).expand(1, 2, 3)
    # source cells (0, 0) and (1, 0) of a 1x2 grid: flows that put their estimates at (6.5, 5) and (20, 5)
    flow = torch.tensor([[6.5, 19.0], [5.0, 5.0]]).view(1, 2, 1, 2)
    out = mode_seek_candidates(position, prob, flow, radius=3, steps=3)
    assert torch.allclose(out[0, :, 0, 0], torch.tensor([4.5, 5.0]))  # target (4.5, 5) from source (0, 0)
    assert torch.equal(out[0, :, 0, 1], flow[0, :, 0, 1])  # nothing within 3 cells of (20, 5): unchanged
    net_flow = (position * prob[..., None]).sum(2)[0, 0]  # the soft-argmax: (6.7, 5), between the modes
    assert torch.allclose(net_flow, torch.tensor([6.7, 5.0]))


def test_network_setting_changes_the_flow_and_keeps_it_consistent():
    torch.manual_seed(0)
    net = DoduoNet(None).eval()
    x, y = torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        plain = net(x, y)
        net.mode_seeking = (2, 2)
        seek = net(x, y)
    assert not torch.allclose(plain.flow_cells, seek.flow_cells)
    assert torch.allclose(seek.flow, upsample_flow(seek.flow_cells, 8), atol=1e-5)  # the upsampled flow follows
    assert torch.equal(seek.prob_max, plain.prob_max)  # the matching itself is unchanged
    with torch.no_grad():
        net.mode_seeking = (2, 2, "candidates")  # no prior: every target is a candidate, the cost windows are used
        assert torch.equal(net(x, y).flow_cells, seek.flow_cells)


def test_candidate_support_uses_the_networks_candidates():
    """With a prior, the candidates' support weighs only the kept targets: its flow equals mode_seek_candidates on the
    network's own matching, and differs from the cost-window support."""
    from fakes import TinyBackbone

    torch.manual_seed(0)
    net = DoduoNet(TinyBackbone(), candidate_ratio=0.1).eval()
    x, y = torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        plain = net(x, y)
        net.mode_seeking = (2, 2, "candidates")
        cand = net(x, y)
        net.mode_seeking = (2, 2)
        window = net(x, y)
    grid = torch.stack(torch.meshgrid(torch.arange(12.0), torch.arange(8.0), indexing="xy"), -1).reshape(-1, 2)  # [96, 2]
    m = plain.matching
    expected = mode_seek_candidates(grid[m.index], m.prob, plain.flow_cells, 2, 2)
    assert torch.allclose(cand.flow_cells, expected, atol=1e-6)
    assert not torch.allclose(cand.flow_cells, window.flow_cells)


@pytest.mark.parametrize("bad", [(0, 1), (1,), "3,3", (1.5, 2), (True, 1), (3, 3, "grid"), (3, 3, "window", 1)])
def test_bad_settings_say_what_is_accepted(bad):
    with pytest.raises(ValueError, match=r"mode_seeking must be \(radius, steps\) or \(radius, steps, support\)"):
        check_mode_seeking(bad)
    assert check_mode_seeking(None) is None and check_mode_seeking((3, 3)) == (3, 3, "window")


def test_chunks_give_the_same_flow():
    torch.manual_seed(2)
    f, g, flow = torch.randn(2, 32, 6, 10), torch.randn(2, 32, 6, 10), torch.randn(2, 2, 6, 10) * 2
    whole = mode_seek(f, g, flow, radius=2, steps=3)
    chunked = mode_seek(f, g, flow, radius=2, steps=3, budget=7 * 60)  # 7 source cells a chunk (the last one short)
    assert torch.allclose(whole, chunked, atol=1e-6) and not torch.allclose(whole, flow)


def test_model_option_and_the_defaults():
    from fakes import PatchPrior, TinyBackbone

    import doduo
    from doduo.model import DoduoModel
    from doduo.models.semantic_flow import SemanticFlowNet
    model = DoduoModel(DoduoNet(TinyBackbone(), candidate_ratio=0.1), mode_seeking=(2, 3))
    assert model.net.mode_seeking == (2, 3)
    with pytest.raises(ValueError, match="mode_seeking needs a Doduo network"):
        DoduoModel(SemanticFlowNet(PatchPrior()), mode_seeking=(2, 3))
    assert doduo.load().net.mode_seeking is None  # the default runs the paper's flow (the rule did not ship it)
    assert doduo.load(refine=None, mode_seeking=(6, 8)).net.mode_seeking == (6, 8)  # opt-in, network alone too
