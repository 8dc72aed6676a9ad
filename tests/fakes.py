"""Test stand-ins shared by several test files (and the training-run subprocess scripts).

The one home of the fakes: import them (``from fakes import FixedFlowModel``; pytest puts tests/
on ``sys.path``) or take the fixtures of tests/conftest.py; do not define new copies in test files.
"""
from __future__ import annotations

from typing import Iterable, Iterator, Sequence, Union

import numpy as np
import torch
import torch.nn.functional as F
from skimage import data
from torch import nn

from doduo.backbones.backbone import SemanticBackbone
from doduo.baselines.opencv_flow import DISFlow
from doduo.interface import CorrespondenceModel
from doduo.results import FlowResult, MatchResult
from doduo.model import DoduoModel
from doduo.models.semantic_flow import SemanticFlowNet


class TinyBackbone(SemanticBackbone):
    """A frozen patch-8 convolution standing in for DINOv2 (fast, deterministic, no weights needed)."""

    name, embed_dim, patch_size = "tiny", 16, 8

    def __init__(self) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(0)
        self.proj = nn.Conv2d(3, 16, 8, 8)
        with torch.no_grad():
            self.proj.weight.copy_(torch.randn(self.proj.weight.shape, generator=g) * 0.1)
            self.proj.bias.zero_()
        self.freeze()

    def forward_grid(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        f = nn.functional.adaptive_avg_pool2d(self.proj(x), grid)  # [B, 16, h, w]
        return f.flatten(2).transpose(1, 2)  # [B, h*w, 16]


class PatchPrior(SemanticBackbone):
    """A parameter-free "semantic" backbone: normalized, mean-centred raw 8x8 colour patches (fast)."""

    name = "patch8"
    embed_dim = 192
    patch_size = 8

    def forward_grid(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        h, w = grid
        x = F.interpolate(x, size=(8 * h, 8 * w), mode="bilinear", align_corners=False) if x.shape[-2:] != (8 * h, 8 * w) else x
        f = F.unfold(x, 8, stride=8)  # [B, 192, h*w]
        f = F.normalize(f - f.mean(1, keepdim=True), dim=1) * 24.0  # cost = 576 cos / sqrt(192) ~ 42 cos
        return f.transpose(1, 2)  # [B, h*w, 192]


def tiny_model() -> DoduoModel:
    """A real DoduoModel (semantic soft-argmax with a 1% candidate set) that runs in milliseconds."""
    return DoduoModel(SemanticFlowNet(PatchPrior(), candidate_ratio=0.01), name="patch-softargmax")


def shifted_pair(h: int, w: int, shift: Sequence[int], origin: Sequence[int] = (30, 120)) -> tuple[np.ndarray, np.ndarray]:
    """A crop of a real photograph ``[h, w, 3]`` uint8 and the same scene moved by ``shift = (dx, dy)``
    whole pixels (the true flow is ``shift`` wherever the content stays in view); ``origin`` = (y0, x0)."""
    img = data.astronaut()
    dx, dy = int(shift[0]), int(shift[1])
    y0, x0 = int(origin[0]), int(origin[1])
    return img[y0:y0 + h, x0:x0 + w].copy(), img[y0 - dy:y0 - dy + h, x0 - dx:x0 - dx + w].copy()


class FixedFlowModel(CorrespondenceModel):
    """A correspondence model whose flow is given: a constant ``(dx, dy)`` at every pixel, or a whole
    ``[2, H, W]`` field (stands in for a network; inputs of that size only)."""

    name = "fixed"

    def __init__(self, flow: Union[Sequence[float], np.ndarray]):
        super().__init__(multiple=1)
        f = torch.as_tensor(np.asarray(flow, np.float32))
        self.field = f[None] if f.ndim == 3 else f.view(1, 2, 1, 1)  # [1, 2, H, W] or [1, 2, 1, 1]

    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        b, _, h, w = src.shape
        return FlowResult(flow=self.field.expand(b, 2, h, w).clone())


class ReadAheadDIS(DISFlow):
    """DIS whose ``match_frames`` reads frames ahead in batches of 3 (like Doduo's frame batching);
    ``batches`` counts them."""

    def __init__(self) -> None:
        super().__init__()
        self.batches = 0

    def match_frames(self, query, frames: Iterable, points) -> Iterator[MatchResult]:
        frames = iter(frames)
        while batch := [f for _, f in zip(range(3), frames)]:
            self.batches += 1
            yield from (self.match(query, f, points) for f in batch)
