"""Mode seeking on the cost volume (``DoduoNet.mode_seeking``): it climbs to the peak, and it is an inference setting."""
from __future__ import annotations

import pytest
import torch

from doduo.conventions import upsample_flow
from doduo.models.doduo_net import DoduoNet
from doduo.models.mode_seeking import check_mode_seeking, mode_seek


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


@pytest.mark.parametrize("bad", [(0, 1), (1,), "3,3", (1.5, 2), (True, 1)])
def test_bad_settings_say_what_is_accepted(bad):
    with pytest.raises(ValueError, match=r"mode_seeking must be \(radius, steps\) with integers >= 1, or None"):
        check_mode_seeking(bad)
    assert check_mode_seeking(None) is None and check_mode_seeking((3, 3)) == (3, 3)
