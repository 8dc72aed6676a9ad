"""A plain pre-norm Vision Transformer in the DINO / timm parameter layout (DINO ViT-S/8, DINOv2 ViT-S/14).

Parameter names follow the official DINO release (``cls_token``, ``pos_embed``,
``patch_embed.proj``, ``blocks.{i}.{norm1,attn.qkv,attn.proj,norm2,mlp.fc1,mlp.fc2}``, ``norm``), so a
DINO v1 state dict (or the ``dino.*`` tensors of an official Doduo checkpoint, prefix stripped) loads
with ``strict=True``. With ``layerscale=True`` each block also has ``ls1.gamma`` / ``ls2.gamma``
(DINOv2 naming).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .backbone import SemanticBackbone


@dataclass(frozen=True)
class ViTConfig:
    """Shape and conventions of one ViT.

    Attributes:
        name: registry name.
        patch_size: patch side in pixels.
        embed_dim: token channels.
        depth: number of blocks.
        num_heads: attention heads.
        mlp_dim: hidden width of the MLP.
        pos_grid: side of the square grid the position embedding was trained for (28 for DINO at
            224 px / patch 8, 37 for DINOv2 at 518 px / patch 14).
        layerscale: per-channel residual gammas (``ls1``, ``ls2``), as in DINOv2.
        pos_offset: the DINO "+0.1" trick: when > 0, the grid part of the position embedding is
            resized with ``scale_factor = (h + pos_offset) / pos_grid`` per axis; when 0, with
            ``size = (h, w)``.
        resize_input: resize the image to ``(patch_size * h, patch_size * w)`` (bilinear,
            ``align_corners=False``, no antialias) so the token grid equals the requested grid.
            When False the image must already be ``patch_size`` times the grid.
        eps: LayerNorm epsilon.
    """

    name: str
    patch_size: int = 8
    embed_dim: int = 384
    depth: int = 12
    num_heads: int = 6
    mlp_dim: int = 1536
    pos_grid: int = 28
    layerscale: bool = False
    pos_offset: float = 0.1
    resize_input: bool = False
    eps: float = 1e-6


DINO_VITS8 = ViTConfig(name="dino_vits8")


class PatchEmbed(nn.Module):
    """Non-overlapping patches -> tokens: ``[B, 3, H, W] -> [B, (H/p)*(W/p), C]``."""

    def __init__(self, patch_size: int, embed_dim: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(3, embed_dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)  # [B, h*w, C]


class Attention(nn.Module):
    """Multi-head self-attention with a fused qkv projection (with bias), via SDPA."""

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        if dim % num_heads:
            raise ValueError(f"embed_dim {dim} is not divisible by num_heads {num_heads}")
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def split_qkv(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``[B, N, C] -> 3 x [B, heads, N, C / heads]``."""
        b, n, c = x.shape
        qkv = self.qkv(x).reshape(b, n, 3, self.num_heads, c // self.num_heads)  # [B, N, 3, h, d]
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each [B, h, N, d]
        return q, k, v

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        q, k, v = self.split_qkv(x)
        out = F.scaled_dot_product_attention(q, k, v)  # [B, h, N, d], scale 1/sqrt(d)
        return self.proj(out.transpose(1, 2).reshape(b, n, c))  # [B, N, C]


class Mlp(nn.Module):
    """``fc1 -> exact GELU -> fc2``."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class LayerScale(nn.Module):
    """Per-channel residual scale ``x * gamma`` (DINOv2)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class Block(nn.Module):
    """Pre-norm transformer block: ``x + ls1(attn(norm1(x)))``, then ``x + ls2(mlp(norm2(x)))``."""

    def __init__(self, cfg: ViTConfig) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(cfg.embed_dim, eps=cfg.eps)
        self.attn = Attention(cfg.embed_dim, cfg.num_heads)
        self.ls1 = LayerScale(cfg.embed_dim) if cfg.layerscale else nn.Identity()
        self.norm2 = nn.LayerNorm(cfg.embed_dim, eps=cfg.eps)
        self.mlp = Mlp(cfg.embed_dim, cfg.mlp_dim)
        self.ls2 = LayerScale(cfg.embed_dim) if cfg.layerscale else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.ls1(self.attn(self.norm1(x)))  # [B, N, C]
        return x + self.ls2(self.mlp(self.norm2(x)))  # [B, N, C]


class VisionTransformer(SemanticBackbone):
    """ViT backbone returning dense tokens on the flow grid (see :class:`ViTConfig`).

    Example:
        >>> vit = VisionTransformer(DINO_VITS8)
        >>> vit.forward_grid(torch.zeros(1, 3, 64, 96), (8, 12)).shape
        torch.Size([1, 96, 384])
    """

    def __init__(self, cfg: ViTConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.name = cfg.name
        self.embed_dim = cfg.embed_dim
        self.patch_size = cfg.patch_size
        self.cls_token = nn.Parameter(torch.zeros(1, 1, cfg.embed_dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, cfg.pos_grid**2 + 1, cfg.embed_dim))
        self.patch_embed = PatchEmbed(cfg.patch_size, cfg.embed_dim)
        self.blocks = nn.ModuleList(Block(cfg) for _ in range(cfg.depth))
        self.norm = nn.LayerNorm(cfg.embed_dim, eps=cfg.eps)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.trunc_normal_(self.cls_token, std=0.02)

    def interpolate_pos_embed(self, h: int, w: int) -> torch.Tensor:
        """Position embedding for an ``(h, w)`` token grid: ``[1, 1 + h*w, C]`` (CLS first).

        Identity at the trained grid; otherwise the grid part is resized bicubically
        (``align_corners=False``), with the DINO ``+0.1`` scale-factor trick when
        ``cfg.pos_offset > 0``.
        """
        g = self.cfg.pos_grid
        if h == g and w == g:
            return self.pos_embed
        cls_pos = self.pos_embed[:, :1]  # [1, 1, C]
        grid_pos = self.pos_embed[:, 1:].reshape(1, g, g, -1).permute(0, 3, 1, 2)  # [1, C, g, g]
        if self.cfg.pos_offset > 0:
            scale = ((h + self.cfg.pos_offset) / g, (w + self.cfg.pos_offset) / g)
            grid_pos = F.interpolate(grid_pos, scale_factor=scale, mode="bicubic")  # [1, C, h, w]
        else:
            grid_pos = F.interpolate(grid_pos, size=(h, w), mode="bicubic", align_corners=False)
        if grid_pos.shape[-2:] != (h, w):
            raise RuntimeError(f"position embedding resized to {tuple(grid_pos.shape[-2:])}, expected {(h, w)}")
        grid_pos = grid_pos.permute(0, 2, 3, 1).reshape(1, h * w, -1)  # [1, h*w, C]
        return torch.cat([cls_pos, grid_pos], dim=1)  # [1, 1+h*w, C]

    def _prepare(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        """Resize/check the input and embed it: ``[B, 3, H, W] -> [B, 1 + h*w, C]``."""
        if x.ndim != 4 or x.shape[1] != 3:
            raise ValueError(f"expected images [B, 3, H, W], got shape {tuple(x.shape)}")
        h, w = int(grid[0]), int(grid[1])
        p = self.patch_size
        if self.cfg.resize_input:
            if (x.shape[2], x.shape[3]) != (p * h, p * w):
                x = F.interpolate(x, size=(p * h, p * w), mode="bilinear", align_corners=False, antialias=False)
        elif (x.shape[2], x.shape[3]) != (p * h, p * w):
            raise ValueError(
                f"{self.name}: image {x.shape[2]}x{x.shape[3]} does not match grid {h}x{w} "
                f"(need H = {p}*h, W = {p}*w); resize or crop the image to a multiple of {p}"
            )
        tokens = self.patch_embed(x)  # [B, h*w, C]
        cls = self.cls_token.expand(x.shape[0], -1, -1)  # [B, 1, C]
        tokens = torch.cat([cls, tokens], dim=1)  # [B, 1+h*w, C]
        return tokens + self.interpolate_pos_embed(h, w).to(tokens.dtype)

    def get_intermediate_layers(self, x: torch.Tensor, grid: tuple[int, int], n: int = 1) -> list[torch.Tensor]:
        """Outputs of the last ``n`` blocks, each after the final LayerNorm, CLS dropped.

        Args:
            x: ImageNet-normalized images ``[B, 3, H, W]``.
            grid: token grid ``(h, w)``.
            n: how many of the last blocks to return.

        Returns:
            ``n`` tensors ``[B, h*w, C]``, earliest block first.
        """
        if not 1 <= n <= len(self.blocks):
            raise ValueError(f"n must be in [1, {len(self.blocks)}], got {n}")
        t = self._prepare(x, grid)  # [B, 1+h*w, C]
        outs = []
        for i, blk in enumerate(self.blocks):
            t = blk(t)
            if i >= len(self.blocks) - n:
                outs.append(self.norm(t)[:, 1:])  # [B, h*w, C]
        return outs

    def forward_grid(self, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        """See :meth:`SemanticBackbone.forward_grid`: ``[B, 3, H, W] -> [B, h*w, C]``."""
        return self.get_intermediate_layers(x, grid, n=1)[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Tokens on the image's own patch grid: ``[B, 3, H, W] -> [B, (H/p)*(W/p), C]``."""
        return self.forward_grid(x, (x.shape[2] // self.patch_size, x.shape[3] // self.patch_size))


def build_dino_vits8() -> VisionTransformer:
    """A randomly initialised DINO ViT-S/8 (weights go in with :func:`doduo.weights.load_into`)."""
    return VisionTransformer(DINO_VITS8)
