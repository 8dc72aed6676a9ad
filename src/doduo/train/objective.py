"""The training objective: visible region + weighted sum of the self-supervised losses.

Each row of the paper's Table 2 is a switch of :class:`~doduo.train.config.LossConfig`:
``visible = "topk" | "none" | "cycle"``, a zero weight for ``photometric`` / ``featuremetric`` /
``distance``, ``smoothness > 0`` instead of ``distance``, and ``model.semantic_prior = false``.
"""
from __future__ import annotations

from typing import Optional

import torch

from ..conventions import warp
from .config import LossConfig
from .losses import distance_consistency_loss, featuremetric_loss, photometric_loss, smoothness_loss
from .visible import cycle_consistency_mask, select_segments


VISIBLE_MODES = ("topk", "topk+motion", "none", "cycle")


def visible_region(cfg: LossConfig, corr_max: torch.Tensor, segs: Optional[torch.Tensor], flow: torch.Tensor,
                   bwd_flow: Optional[torch.Tensor] = None,
                   moving: Optional[torch.Tensor] = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Regions where the losses apply.

    Args:
        cfg: loss configuration (``visible``, ``top_k``).
        corr_max: ``[B, h, w]`` per-source-cell max correlation.
        segs: ``[B, N, H, W]`` one-hot source segments (needed for ``visible="topk"``).
        flow: ``[B, 2, H, W]`` forward flow.
        bwd_flow: ``[B, 2, H, W]`` backward flow (needed for ``visible="cycle"``).
        moving: ``[B, H, W]`` moving-pixel mask (needed for ``visible="topk+motion"``, see
            :mod:`doduo.train.motion`): carved out of the segments and added as one more region.

    Returns:
        ``(regions [B, K, H, W], union [B, H, W])``: the regions of the flow regularizer and the
        mask of the photometric / feature-metric losses.
    """
    b, _, h, w = flow.shape
    if cfg.visible in ("topk", "topk+motion"):
        if segs is None:
            raise ValueError(f"loss.visible={cfg.visible!r} needs source segments; configure data.segments")
        if cfg.visible == "topk+motion" and moving is None:
            raise ValueError("loss.visible='topk+motion' needs the moving-pixel mask of the pair")
        return select_segments(corr_max, segs, cfg.top_k, moving=moving if cfg.visible == "topk+motion" else None)
    if cfg.visible == "none":
        union = flow.new_ones(b, h, w)
        return union[:, None], union
    if cfg.visible == "cycle":
        if bwd_flow is None:
            raise ValueError("loss.visible='cycle' needs the backward flow")
        union = cycle_consistency_mask(flow.detach(), bwd_flow.detach(), legacy=cfg.legacy_warp)
        return union[:, None], union
    raise ValueError(f"unknown loss.visible {cfg.visible!r}; use {', '.join(VISIBLE_MODES)}")


def compute_losses(cfg: LossConfig, src: torch.Tensor, dst: torch.Tensor, flow: torch.Tensor, flow_cells: torch.Tensor,
                   corr_max: torch.Tensor, segs: Optional[torch.Tensor], sem_src: Optional[torch.Tensor],
                   sem_dst: Optional[torch.Tensor], bwd_flow: Optional[torch.Tensor] = None,
                   moving: Optional[torch.Tensor] = None) -> dict[str, torch.Tensor]:
    """All loss terms (batch means) and their weighted sum under ``"loss"``.

    Args:
        cfg: weights and visible-region mode.
        src, dst: ImageNet-normalized frames ``[B, 3, H, W]``.
        flow: ``[B, 2, H, W]`` full-resolution flow (pixels).
        flow_cells: ``[B, 2, h, w]`` flow on the 1/8 grid (grid cells).
        corr_max: ``[B, h, w]``.
        segs: ``[B, N, H, W]`` or None.
        sem_src, sem_dst: raw semantic tokens ``[B, C', h, w]`` (needed when featuremetric > 0).
        bwd_flow: ``[B, 2, H, W]`` for the cycle mask.
        moving: ``[B, H, W]`` moving-pixel mask for ``visible="topk+motion"``.

    Returns:
        ``{"photometric", "featuremetric", "distance_consistency", "smoothness", "loss"}`` scalars;
        every term is computed (for logging) but only weighted terms enter ``loss``.
    """
    flow, flow_cells = flow.float(), flow_cells.float()
    src, dst = src.float(), dst.float()
    regions, union = visible_region(cfg, corr_max, segs, flow, bwd_flow, moving)
    terms = {
        "photometric": photometric_loss(warp(dst, flow, legacy=cfg.legacy_warp), src, union).mean(),
        "distance_consistency": distance_consistency_loss(flow, regions).mean(),
        "smoothness": smoothness_loss(flow, regions).mean(),
    }
    if sem_src is not None and sem_dst is not None:
        warped = warp(sem_dst.float(), flow_cells, legacy=cfg.legacy_warp)  # [B, C', h, w]
        terms["featuremetric"] = featuremetric_loss(warped, sem_src.float(), union).mean()
    elif cfg.featuremetric > 0:
        raise ValueError("loss.featuremetric > 0 needs semantic tokens; set model.backbone")
    weights = {"photometric": cfg.photometric, "featuremetric": cfg.featuremetric,
               "distance_consistency": cfg.distance, "smoothness": cfg.smoothness}
    total = flow.new_zeros(())
    for name, weight in weights.items():
        if weight > 0:
            total = total + weight * terms[name]
    terms["loss"] = total
    terms["visible_fraction"] = union.mean().detach()
    return terms
