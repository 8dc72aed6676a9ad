"""The interface every frozen semantic backbone implements."""
from __future__ import annotations

import torch
from torch import nn


class SemanticBackbone(nn.Module):
    """A frozen feature extractor whose token grid is aligned with the 1/8 flow grid.

    Attributes:
        name: registry name, e.g. ``"dino_vits8"``.
        embed_dim: channels ``C`` of the returned tokens.
        patch_size: the ViT patch size in pixels (8 or 14).
    """

    name: str = "backbone"
    embed_dim: int = 0
    patch_size: int = 0

    def forward_grid(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        """Dense tokens on a ``(h, w)`` grid.

        Args:
            x: ImageNet-normalized images ``[B, 3, H, W]``.
            grid: the token grid ``(h, w)`` wanted (the 1/8 flow grid, ``h = H / 8``).

        Returns:
            ``[B, h * w, C]`` raw (not L2-normalized) tokens after the final LayerNorm, CLS dropped,
            row-major over the grid.
        """
        raise NotImplementedError

    def freeze(self) -> "SemanticBackbone":
        """Set ``requires_grad=False`` on every parameter and switch to eval mode; returns self."""
        for p in self.parameters():
            p.requires_grad_(False)
        return self.eval()

