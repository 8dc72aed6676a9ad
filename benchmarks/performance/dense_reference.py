"""A straightforward dense implementation of the paper's matching equations, kept for comparison.

Same encoder/transformer/ViT modules as doduo; the matching is the official code's: a dense
[h*w, h*w] cosine affinity thresholded at its row-wise ``torch.quantile(0.99)``, the dense cost
volume ``f1 f2ᵀ / sqrt(c)`` with excluded entries set to -65504, softmax, soft-argmax.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from doduo.conventions import coords_grid, upsample_flow
from doduo.models.matching import MASK_VALUE

QUANTILE_MAX = 1 << 24  # torch.quantile refuses larger inputs; rows are processed in blocks below that


@torch.no_grad()
def dense_flow(net, src: torch.Tensor, dst: torch.Tensor, ratio: float = 0.01) -> torch.Tensor:
    """Flow [B, 2, H, W] of ``net`` (a DoduoNet) computed densely."""
    b = src.shape[0]
    sem = net.semantic(torch.cat([src, dst]))  # [2B, N, C']
    f0, f1 = net.unimatch(src, dst)  # [B, C, h, w]
    _, c, h, w = f0.shape
    s0, s1 = F.normalize(sem[:b], dim=-1), F.normalize(sem[b:], dim=-1)
    aff = s0 @ s1.transpose(1, 2)  # [B, N, N]
    n = aff.shape[-1]
    rows = max(1, QUANTILE_MAX // n)
    thr = torch.cat([torch.quantile(aff[:, i : i + rows], 1 - ratio, dim=-1, keepdim=True) for i in range(0, n, rows)], 1)
    mask = aff < thr  # [B, N, N] True = excluded
    del aff
    a, bb = f0.flatten(2).transpose(1, 2), f1.flatten(2).transpose(1, 2)  # [B, N, C]
    cost = (a @ bb.transpose(1, 2)) / c ** 0.5  # [B, N, N]
    cost.masked_fill_(mask, MASK_VALUE)
    prob = cost.softmax(-1)
    grid = coords_grid(1, h, w)[0].flatten(1).t()  # [N, 2]
    flow = (prob @ grid - grid).transpose(1, 2).reshape(b, 2, h, w)  # [B, 2, h, w]
    return upsample_flow(flow, 8)
