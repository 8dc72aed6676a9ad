"""Test stand-ins shared by several test files (and the training-run subprocess scripts)."""
from __future__ import annotations

import torch
from torch import nn

from doduo.backbones.base import SemanticBackbone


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
