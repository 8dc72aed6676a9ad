"""Self-supervised losses of Doduo (paper §III-C), with the official implementation's semantics.

Every loss returns one value per batch element (``[B]``); the trainer averages over the batch.
Masked means divide by ``mask.sum() + 1e-8`` as the authors' code does, so an empty mask gives 0.

* :func:`charbonnier` — ``psi(x) = (x^2 + eps^2)^alpha``, alpha = 0.45, eps = 1e-3.
* :func:`photometric_loss` — psi of (warped target - source) in ImageNet-normalized space, mean over
  channels, masked mean over the visible region.
* :func:`featuremetric_loss` — the same on raw semantic tokens at 1/8, the mask nearest-downsampled.
* :func:`distance_consistency_loss` — psi(d_src - d_dst) of neighbour distances, 4 directions,
  masked mean per segment, averaged over segments and directions.
* :func:`smoothness_loss` — psi of flow differences between neighbours (first order), same masking.
"""
from __future__ import annotations

from typing import Iterator, Optional

import torch
import torch.nn.functional as F

from ..conventions import coords_grid

EPS_MASK = 1e-8
ALPHA, EPS = 0.45, 1e-3  # the Charbonnier penalty's exponent and epsilon (official values)


def charbonnier(x: torch.Tensor, alpha: float = ALPHA, eps: float = EPS) -> torch.Tensor:
    """Generalized Charbonnier penalty ``(x^2 + eps^2)^alpha``, element-wise, same shape as ``x``."""
    return torch.pow(torch.square(x) + eps**2, alpha)


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``values`` over the last two dims where ``mask`` is set.

    Args:
        values: ``[B, ..., H, W]``.
        mask: broadcastable to ``values``, 0/1 floats.

    Returns:
        ``[B, ...]``: ``sum(values * mask) / (sum(mask) + 1e-8)``.
    """
    return (values * mask).sum(dim=(-2, -1)) / (mask.sum(dim=(-2, -1)) + EPS_MASK)


def photometric_loss(warped: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Photometric Charbonnier loss inside the visible region.

    Args:
        warped: the target frame warped to the source, ``[B, 3, H, W]`` (ImageNet-normalized).
        target: the source frame, ``[B, 3, H, W]`` (ImageNet-normalized).
        mask: visible region ``[B, H, W]`` (0/1).

    Returns:
        ``[B]`` loss per pair.
    """
    per_pixel = charbonnier(warped - target).mean(1)  # [B, H, W]
    return masked_mean(per_pixel, mask)


def downsample_mask(mask: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Nearest downsampling of a ``[B, H, W]`` mask to ``[B, h, w]`` (``F.interpolate`` 'nearest')."""
    return F.interpolate(mask[:, None].float(), size=size, mode="nearest")[:, 0]


def featuremetric_loss(warped_feat: torch.Tensor, feat: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Feature-metric Charbonnier loss on raw semantic tokens at the 1/8 grid.

    Args:
        warped_feat: target tokens warped with the 1/8 flow, ``[B, C', h, w]``.
        feat: source tokens, ``[B, C', h, w]``.
        mask: visible region at full resolution ``[B, H, W]``; nearest-downsampled to ``(h, w)``.

    Returns:
        ``[B]`` loss per pair.
    """
    mask_low = downsample_mask(mask, feat.shape[-2:])  # [B, h, w]
    per_cell = charbonnier(warped_feat - feat).mean(1)  # [B, h, w]
    return masked_mean(per_cell, mask_low)


def neighbour_pairs(x: torch.Tensor, segs: torch.Tensor) -> Iterator[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """The 4 neighbour directions of the official code: vertical, horizontal, diagonal, anti-diagonal.

    Args:
        x: ``[B, C, H, W]`` per-pixel quantity.
        segs: ``[B, N, H, W]`` masks.

    Yields:
        ``(a, b, mask)`` with ``a, b`` the two neighbours ``[B, C, H', W']`` and the segment mask
        cropped the way the official code crops it, ``[B, N, H', W']``.
    """
    yield x[:, :, 1:, :], x[:, :, :-1, :], segs[:, :, 1:, :]
    yield x[:, :, :, 1:], x[:, :, :, :-1], segs[:, :, :, 1:]
    yield x[:, :, 1:, 1:], x[:, :, :-1, :-1], segs[:, :, 1:, 1:]
    yield x[:, :, :-1, 1:], x[:, :, 1:, :-1], segs[:, :, :-1, 1:]


def _per_segment(penalty: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``penalty`` [B, C, H', W'] summed over C, masked mean per segment, mean over segments -> [B]."""
    return masked_mean(penalty.sum(1, keepdim=True), mask).mean(1)


def distance_consistency_loss(flow: torch.Tensor, segs: torch.Tensor) -> torch.Tensor:
    """Distance-consistency regularizer (the paper's L_d).

    For neighbouring pixels (p_i, p_j), ``d = sqrt(|p_j - p_i|^2 + 1e-8)`` before and after moving
    them by the flow; penalty ``psi(d_src - d_dst)``, masked mean inside each segment, averaged over
    segments and the 4 directions.

    Args:
        flow: full-resolution flow ``[B, 2, H, W]`` in pixels.
        segs: selected segments ``[B, K, H, W]`` (0/1).

    Returns:
        ``[B]`` loss per pair.
    """
    b, _, h, w = flow.shape
    src = coords_grid(b, h, w, flow.device, flow.dtype)  # [B, 2, H, W]
    dst = src + flow  # [B, 2, H, W]
    total = flow.new_zeros(b)
    for (s_a, s_b, mask), (d_a, d_b, _) in zip(neighbour_pairs(src, segs), neighbour_pairs(dst, segs)):
        d_src = torch.sqrt(((s_a - s_b) ** 2).sum(1, keepdim=True) + 1e-8)  # [B, 1, H', W']
        d_dst = torch.sqrt(((d_a - d_b) ** 2).sum(1, keepdim=True) + 1e-8)  # [B, 1, H', W']
        total = total + _per_segment(charbonnier(d_src - d_dst), mask)
    return total / 4.0


def smoothness_loss(flow: torch.Tensor, segs: torch.Tensor) -> torch.Tensor:
    """First-order smoothness (the ablation's regularizer): psi of neighbour flow differences.

    Args:
        flow: full-resolution flow ``[B, 2, H, W]``.
        segs: selected segments ``[B, K, H, W]`` (0/1).

    Returns:
        ``[B]``: psi summed over the 2 channels, masked mean per segment, averaged over segments and
        the 4 directions.
    """
    total = flow.new_zeros(flow.shape[0])
    for a, b, mask in neighbour_pairs(flow, segs):
        total = total + _per_segment(charbonnier(a - b), mask)
    return total / 4.0


def surface_weights(surface: torch.Tensor, valid: torch.Tensor, balance: float, stride: int = 8) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel weights that give each surface of a synthetic pair an equal share of the flow loss.

    A pixel of a surface with ``n`` valid pixels, in a pair with ``N`` valid pixels over ``S`` surfaces, weighs
    ``N / (S n)`` (mean 1 over the valid pixels), mixed with the plain mean: ``(1 - balance) + balance N / (S n)``.
    So a small layer that moved far counts as much as the background, not by its area.

    Args:
        surface: ``[B, H, W]`` integer surface ids (0 background, k layer k: :class:`doduo.train.synthetic.SyntheticPair`).
        valid: ``[B, H, W]`` bool.
        balance: in [0, 1]; 0 gives weights 1.
        stride: the flow grid's stride.

    Returns:
        ``([B, H, W], [B, H // stride, W // stride])``: pixel weights (0 where not valid) and cell weights (the mean
        of a cell's valid pixels' weights; 1 where none is valid).
    """
    b = surface.shape[0]
    ok = valid.bool()
    n_ids = int(surface.max()) + 1 if surface.numel() else 1
    ids = surface.long() + n_ids * torch.arange(b, device=surface.device).view(b, 1, 1)  # [B, H, W] unique per pair
    counts = torch.bincount(ids[ok], minlength=b * n_ids).view(b, n_ids).float()  # [B, S_max] valid pixels per surface
    present = (counts > 0).sum(1).clamp(min=1).float()  # [B]
    per_id = counts.sum(1, keepdim=True) / (present[:, None] * counts.clamp(min=1))  # [B, S_max]
    balanced = per_id.flatten()[ids]  # [B, H, W]
    w = ((1 - balance) + balance * balanced) * ok  # [B, H, W]
    h, wd = surface.shape[1] // stride, surface.shape[2] // stride
    pooled = F.avg_pool2d(w[:, None, :h * stride, :wd * stride], stride)[:, 0]  # [B, h, w]
    share = F.avg_pool2d(ok[:, None, :h * stride, :wd * stride].float(), stride)[:, 0]  # [B, h, w]
    cells = torch.where(share > 0, pooled / share.clamp(min=1e-8), torch.ones_like(pooled))
    return w, cells


def flow_loss(flow: torch.Tensor, flow_cells: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
              gt_cells: torch.Tensor, valid_cells: torch.Tensor, stride: int = 8,
              weights: Optional[tuple[torch.Tensor, torch.Tensor]] = None) -> torch.Tensor:
    """Supervised robust end-point error (synthetic pairs): full resolution + the 1/8 grid, in pixels.

    ``psi(|flow - gt|)`` (the Charbonnier penalty on the EPE) averaged over valid pixels, plus the same on
    the 1/8-grid flow (grid cells, scaled by ``stride`` to pixels) over valid cells.

    Args:
        flow: ``[B, 2, H, W]`` predicted flow (pixels); gt: the exact flow, same shape; valid: ``[B, H, W]``.
        flow_cells: ``[B, 2, h, w]`` predicted 1/8 flow (grid cells); gt_cells, valid_cells: its truth and mask.
        weights: optional ``([B, H, W], [B, h, w])`` pixel and cell weights (:func:`surface_weights`): weighted means.

    Returns:
        ``[B]`` loss per pair.
    """
    def psi_of_epe(sq_epe: torch.Tensor) -> torch.Tensor:  # charbonnier(|e|) from |e|^2: no norm gradient at 0
        return torch.pow(sq_epe + EPS**2, ALPHA)

    sq = (flow - gt).square().sum(1)  # [B, H, W]
    sq_cells = ((flow_cells - gt_cells) * stride).square().sum(1)  # [B, h, w]
    w, w_cells = weights if weights is not None else (1.0, 1.0)
    return (masked_mean(psi_of_epe(sq), valid.float() * w)
            + masked_mean(psi_of_epe(sq_cells), valid_cells.float() * w_cells))
