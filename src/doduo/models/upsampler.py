"""Learned convex upsampling of the 1/8 flow (a model option beyond the paper; off by default).

Each full-resolution pixel's flow is a convex combination of the 3x3 coarse flows around its cell,
with weights predicted from the source's matching features and the coarse flow (the scheme of
RAFT / GMFlow). The head is initialised to reproduce bilinear x8 upsampling exactly
(``align_corners=False``, border clamping: the network's default upsampler), so weights trained
without it start from the same output and training only moves away where it helps.

Parameter names live under ``upsampler.``: the authors' keys (``unimatch.*``, ``dino.*``) are
untouched, and a network built without the option is identical to theirs.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

UPSAMPLERS = ("bilinear", "convex")
UPSAMPLER_PREFIX = "upsampler."  # state-dict keys of the learned upsampler (DoduoNet.upsampler)


def bilinear_logits(factor: int, floor: float = -30.0) -> torch.Tensor:
    """Log-weights ``[9 * factor * factor]`` whose softmax over the 9 taps is bilinear x``factor`` upsampling.

    Layout: tap ``k = 3 * ky + kx`` (offsets ``ky - 1``, ``kx - 1``), then sub-pixel ``(sy, sx)``;
    index ``k * factor**2 + sy * factor + sx``. Zero weights get ``floor`` (softmax weight ~1e-13).
    """
    d = (torch.arange(factor, dtype=torch.float64) + 0.5) / factor - 0.5  # [f] sub-pixel offset in cells
    taps = torch.stack([(-d).clamp(min=0), 1 - d.abs(), d.clamp(min=0)])  # [3, f] 1D weights of offsets -1, 0, +1
    w2 = taps[:, None, :, None] * taps[None, :, None, :]  # [3 (ky), 3 (kx), f (sy), f (sx)]
    logits = torch.where(w2 > 0, w2.clamp(min=1e-300).log(), torch.full_like(w2, floor))
    return logits.reshape(9 * factor * factor).float()


def convex_upsample(flow_cells: torch.Tensor, logits: torch.Tensor, factor: int) -> torch.Tensor:
    """Convex x``factor`` upsampling.

    Args:
        flow_cells: ``[B, 2, h, w]`` flow in grid cells.
        logits: ``[B, 9 * f * f, h, w]`` tap logits (layout of :func:`bilinear_logits`).
        factor: ``f``, pixels per cell.

    Returns:
        ``[B, 2, h * f, w * f]`` flow in pixels.
    """
    b, _, h, w = flow_cells.shape
    f = factor
    weights = logits.view(b, 1, 9, f, f, h, w).softmax(dim=2)  # [B, 1, 9, f, f, h, w]
    padded = F.pad(flow_cells * f, (1, 1, 1, 1), mode="replicate")  # [B, 2, h+2, w+2] pixels; border = clamping
    taps = F.unfold(padded, kernel_size=3).view(b, 2, 9, 1, 1, h, w)  # [B, 2, 9, 1, 1, h, w]
    up = (weights * taps).sum(dim=2)  # [B, 2, f, f, h, w]
    return up.permute(0, 1, 4, 2, 5, 3).reshape(b, 2, h * f, w * f)  # [B, 2, h*f, w*f]


class ConvexUpsampler(nn.Module):
    """Predicts the convex weights from ``[features, flow_cells]`` and upsamples.

    Args:
        channels: channels of the matching features (128 in Doduo).
        factor: pixels per grid cell (8).
        hidden: channels of the hidden layer.
    """

    def __init__(self, channels: int = 128, factor: int = 8, hidden: int = 256):
        super().__init__()
        self.factor = factor
        self.conv = nn.Conv2d(channels + 2, hidden, 3, padding=1)
        self.head = nn.Conv2d(hidden, 9 * factor * factor, 1)
        nn.init.kaiming_uniform_(self.conv.weight, a=math.sqrt(5))
        nn.init.zeros_(self.head.weight)  # starts as bilinear upsampling
        with torch.no_grad():
            self.head.bias.copy_(bilinear_logits(factor))

    def forward(self, feat: torch.Tensor, flow_cells: torch.Tensor) -> torch.Tensor:
        """``feat`` [B, C, h, w] source matching features, ``flow_cells`` [B, 2, h, w] cells -> [B, 2, H, W] pixels."""
        x = torch.cat([feat, flow_cells.to(feat.dtype)], 1)  # [B, C + 2, h, w]
        logits = self.head(F.relu(self.conv(x)))  # [B, 9 f f, h, w]
        return convex_upsample(flow_cells, logits.float(), self.factor)


def check_upsampler(name: str) -> str:
    """``name`` if it is a known upsampler, else a ValueError naming the choices."""
    if name not in UPSAMPLERS:
        raise ValueError(f"unknown upsampler {name!r}; choose one of {', '.join(UPSAMPLERS)}")
    return name
