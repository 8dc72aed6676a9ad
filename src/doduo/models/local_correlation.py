"""Local windows of the all-pairs cost volume: the correlation read around an estimate, on pooled levels.

Shared by the learned local update (:mod:`doduo.models.updater`) and mode seeking (:mod:`doduo.models.mode_seeking`).
The cost is the network's, ``<f_src(p), f_dst(q)> / sqrt(C)``; level ``l`` averages ``2^l x 2^l`` target cells.
Sampling is bilinear with ``align_corners=False`` (:mod:`doduo.conventions`): a flow-grid position ``x`` is
``(x + 0.5) / 2^l - 0.5`` at level ``l``, whose own size normalizes it; outside the target the cost is 0.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from ..conventions import normalize_coords


def window_offsets(radius: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``[(2r + 1)^2, 2]`` offsets (x, y) of a window, row-major (``dy``, then ``dx``): :func:`local_correlation`'s order."""
    d = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    dy, dx = torch.meshgrid(d, d, indexing="ij")
    return torch.stack([dx, dy], -1).reshape(-1, 2)


def correlation_pyramid(f_src: torch.Tensor, f_dst: torch.Tensor, levels: int) -> list[torch.Tensor]:
    """All-pairs correlation ``<f_src(p), f_dst(q)> / sqrt(C)``, pooled over ``q`` into ``levels`` maps.

    Args:
        f_src, f_dst: ``[B, C, h, w]`` and ``[B, C, hd, wd]`` matching features (the target's grid may differ).
        levels: ``L``; cell ``j`` of level ``l`` averages target cells ``2^l j .. 2^l (j + 1) - 1``
            (``ceil_mode``: an odd size keeps a last, narrower cell). Pooling the correlation is
            correlating with pooled target features (both are linear).

    Returns:
        ``L`` maps ``[B h w, 1, hd_l, wd_l]``, source cells row-major.
    """
    b, c, h, w = f_src.shape
    hd, wd = f_dst.shape[-2:]
    corr = torch.einsum("bcn,bcm->bnm", f_src.flatten(2), f_dst.flatten(2)) / c ** 0.5  # [B, h w, hd wd]
    out = [corr.reshape(b * h * w, 1, hd, wd)]
    for _ in range(levels - 1):
        out.append(F.avg_pool2d(out[-1], 2, ceil_mode=True))
    return out


def local_correlation(pyramid: list[torch.Tensor], target: torch.Tensor, radius: int) -> torch.Tensor:
    """Each source cell's correlation with the target around its estimate.

    Args:
        pyramid: :func:`correlation_pyramid` of the pair.
        target: ``[B, 2, h, w]`` estimated target positions (x, y) in flow-grid cells.
        radius: ``r``; ``(2r + 1)^2`` offsets per level, one cell of that level apart (``2^l`` flow-grid cells).

    Returns:
        ``[B, L (2r+1)^2, h, w]``, level-major, then the window row-major (``dy``, then ``dx``).
    """
    b, _, h, w = target.shape
    offsets = window_offsets(radius, target.device, target.dtype).view(1, 1, -1, 2)  # [1, 1, K, 2] (x, y)
    pts0 = target.permute(0, 2, 3, 1).reshape(b * h * w, 1, 1, 2)  # [Bhw, 1, 1, 2] flow-grid cells
    out = []
    for level, corr in enumerate(pyramid):
        scale = float(2 ** level)
        pts = (pts0 + 0.5) / scale - 0.5 + offsets  # [Bhw, 1, K, 2] cells of this level
        grid = normalize_coords(pts, *corr.shape[-2:])
        s = F.grid_sample(corr, grid.to(corr.dtype), mode="bilinear", padding_mode="zeros", align_corners=False)
        out.append(s.view(b, h, w, -1).permute(0, 3, 1, 2))  # [B, K, h, w]
    return torch.cat(out, 1)
