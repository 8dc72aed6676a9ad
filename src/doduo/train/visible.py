"""Visible-region discovery (paper §III-B) and the forward-backward cycle mask of the ablation.

The network's cost volume says which source segments are likely visible in the target: each
source cell's best (masked) correlation ``corr_max`` is nearest-upsampled to full resolution,
averaged over each segment's pixels, and the ``k`` best segments are kept.

Project extension (not in the paper): ``select_segments(..., moving=mask)`` adds the source pixels
that move relative to the pair's global motion (:mod:`doduo.train.motion`) as one more region, so
small movers that the built-in segments drop (pedestrians under the area cut) enter the losses.
"""
from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F

from ..conventions import warp
from .motion import carve_moving


@torch.no_grad()
def segment_scores(corr_max: torch.Tensor, segs: torch.Tensor) -> torch.Tensor:
    """Mean of the nearest-upsampled per-cell max correlation inside each segment.

    Args:
        corr_max: ``[B, h, w]`` max over candidates of the masked correlation per source cell.
        segs: ``[B, N, H, W]`` one-hot source segments (0/1).

    Returns:
        ``[B, N]`` scores; an empty segment scores 0 (as in the official code).
    """
    up = F.interpolate(corr_max[:, None].float(), size=segs.shape[-2:], mode="nearest")  # [B, 1, H, W]
    segs = segs.float()
    return (up * segs).sum(dim=(-2, -1)) / (segs.sum(dim=(-2, -1)) + 1e-8)  # [B, N]


@torch.no_grad()
def select_segments(corr_max: torch.Tensor, segs: torch.Tensor, k: int = 2,
                    moving: Optional[torch.Tensor] = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Keep the ``k`` source segments with the highest :func:`segment_scores`.

    Args:
        corr_max: ``[B, h, w]``.
        segs: ``[B, N, H, W]`` with ``N >= k``.
        k: number of segments kept (the paper's top-k; 2 in the official recipe).
        moving: optional ``[B, H, W]`` 0/1 mask of the source pixels that move relative to the
            pair's global motion (:func:`doduo.train.motion.moving_masks_batch`). When given, its
            pixels are first carved out of ``segs``, the top-k are ranked on what is left, and the
            moving region is appended as one more region (channel ``k``; empty for a pair without
            movers). ``None`` (the default) is exactly the official selection.

    Returns:
        ``(selected [B, k, H, W], union [B, H, W])``, float 0/1: each selected segment (for the
        distance loss) and their union (the visible region of the photometric and feature losses).
        With ``moving``: ``selected`` is ``[B, k + 1, H, W]``.
    """
    if segs.shape[1] < k:
        raise ValueError(f"need at least k={k} segment channels, got {segs.shape[1]}; lower visible.top_k")
    if moving is not None:
        return _select_with_moving(corr_max, segs, k, moving)
    scores = segment_scores(corr_max, segs)  # [B, N]
    idx = scores.topk(k, dim=1).indices  # [B, k]
    batch = torch.arange(segs.shape[0], device=segs.device)[:, None]  # [B, 1]
    selected = segs[batch, idx].float()  # [B, k, H, W]
    union = (selected.sum(1) > 0).float()  # [B, H, W]
    return selected, union


@torch.no_grad()
def _select_with_moving(corr_max: torch.Tensor, segs: torch.Tensor, k: int,
                        moving: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Top-k of the segments without the moving pixels, plus the moving region as channel ``k``."""
    moving = (moving > 0).to(segs.dtype)  # [B, H, W]
    if moving.shape != (segs.shape[0], *segs.shape[-2:]):
        raise ValueError(f"moving mask {tuple(moving.shape)} does not fit segments {tuple(segs.shape)}")
    selected, _ = select_segments(corr_max, carve_moving(segs, moving), k)  # [B, k, H, W]
    selected = torch.cat([selected, moving[:, None].float()], 1)  # [B, k + 1, H, W]
    return selected, (selected.sum(1) > 0).float()


@torch.no_grad()
def cycle_consistency_mask(fwd: torch.Tensor, bwd: torch.Tensor, alpha: float = 0.01, beta: float = 0.5,
                           legacy: bool = True) -> torch.Tensor:
    """Forward-backward check: pixels whose round trip returns close to where they started.

    A source pixel p is kept when ``|F(p) + B(p + F(p))| <= alpha * (|F(p)| + |B(p)|) + beta``
    (the UnFlow rule with norms, as in UniMatch's ``forward_backward_consistency_check``).

    Args:
        fwd: source -> target flow ``[B, 2, H, W]``.
        bwd: target -> source flow ``[B, 2, H, W]``.
        alpha: relative tolerance.
        beta: absolute tolerance in pixels.
        legacy: use the official warp normalization (see :mod:`doduo.conventions`).

    Returns:
        ``[B, H, W]`` float 0/1, 1 = consistent (treated as visible).
    """
    bwd_at_target = warp(bwd, fwd, legacy=legacy)  # [B, 2, H, W]
    diff = (fwd + bwd_at_target).norm(dim=1)  # [B, H, W]
    threshold = alpha * (fwd.norm(dim=1) + bwd.norm(dim=1)) + beta  # [B, H, W]
    return (diff <= threshold).float()
