"""The training losses reproduce the official implementation's `{a,b}_loss_*` reference values.

Recipe weights (tests/conftest.py) in DoduoNet with a random-init DINO ViT-S/8 prior, the 4-quadrant
source segmentation, top-2 segment selection: within 1e-4 relative (measured: < 4e-6).
"""
from __future__ import annotations

import pytest
import torch

from doduo.backbones import build_backbone
from doduo.models.doduo_net import DoduoNet
from doduo.train.config import LossConfig
from doduo.train.data import one_hot_segments, quadrant_ids
from doduo.train.objective import compute_losses

MEAN = torch.tensor([0.485, 0.456, 0.406], dtype=torch.float64).view(1, 3, 1, 1)
STD = torch.tensor([0.229, 0.224, 0.225], dtype=torch.float64).view(1, 3, 1, 1)
TERMS = ("photometric", "featuremetric", "distance_consistency", "smoothness")


@pytest.fixture(scope="module")
def recipe_net(recipe_sd) -> DoduoNet:
    net = DoduoNet(build_backbone("dino_vits8", pretrained=False), candidate_ratio=0.01)
    net.load_state_dict(recipe_sd, strict=True)
    return net.eval()


def _prep(u8) -> torch.Tensor:
    """uint8 [H, W, 3] -> [1, 3, H, W] normalized in float64 then cast (as the reference was made)."""
    x = torch.from_numpy(u8).permute(2, 0, 1)[None].double() / 255.0
    return ((x - MEAN) / STD).float()


@pytest.mark.parametrize("case", ["a", "b"])
def test_losses_match_reference(case, recipe_net, reference):
    src, dst = _prep(reference[f"{case}_src"]), _prep(reference[f"{case}_dst"])
    with torch.no_grad():
        out = recipe_net(src, dst)
    h, w = src.shape[-2:]
    segs = one_hot_segments(torch.from_numpy(quadrant_ids(h, w))[None], 4)  # [1, 4, H, W]
    terms = compute_losses(LossConfig(top_k=2), src, dst, out.flow, out.flow_cells, out.corr_max, segs,
                           out.sem_src, out.sem_dst)
    for name in TERMS:
        want = float(reference[f"{case}_loss_{name}"])
        got = float(terms[name])
        assert abs(got - want) <= 1e-4 * abs(want), f"{case} {name}: {got} vs reference {want}"
    # the official total: photometric + featuremetric + distance consistency (smoothness weight 0)
    total = sum(float(reference[f"{case}_loss_{n}"]) for n in TERMS[:3])
    assert abs(float(terms["loss"]) - total) <= 1e-4 * total
