"""The paper's DINO / DINOv2 baselines: Doduo's soft-argmax flow computed from frozen semantic features alone.

Cost volume = raw semantic tokens ``s1 · s2ᵀ / sqrt(C')``, restricted to the same semantic candidate
set (top 1% cosine affinity per source cell), masked softmax, soft-argmax, bilinear x8 upsampling.
"""
from __future__ import annotations

from typing import Optional

import torch
from torch import nn

from .doduo_net import DoduoNet, flow_from_features
from .matching import check_ratio
from .network import STRIDE, ImageState, NetOutput


class SemanticFlowNet(nn.Module):
    """Soft-argmax flow from a frozen semantic backbone (no trainable parameters; a
    :class:`doduo.models.network.FlowNetwork`, with bilinear upsampling: ``upsampler`` is None).

    Args:
        prior: a :class:`doduo.backbones.SemanticBackbone`.
        candidate_ratio: share of target cells kept per source cell; None = dense softmax.
    """

    def __init__(self, prior: nn.Module, candidate_ratio: Optional[float] = 0.01, chunk_budget: int = 1 << 24):
        super().__init__()
        self.dino = prior.requires_grad_(False)
        self.candidate_ratio = check_ratio(candidate_ratio, allow_none=True)
        self.chunk_budget = chunk_budget
        self.upsampler = None  # the 1/8 flow is upsampled bilinearly

    check_size = staticmethod(DoduoNet.check_size)

    @torch.no_grad()
    def semantic(self, image: torch.Tensor) -> torch.Tensor:
        """Raw semantic tokens [B, h*w, C'] of normalized images [B, 3, H, W]."""
        self.check_size(*image.shape[-2:])
        return self.dino.forward_grid(image, (image.shape[-2] // STRIDE, image.shape[-1] // STRIDE))

    @torch.no_grad()
    def encode_image(self, image: torch.Tensor, sem: Optional[torch.Tensor] = None) -> ImageState:
        """[B, 3, H, W] normalized -> ImageState(feat = tokens as a [B, C', h, w] map, sem = tokens)."""
        self.check_size(*image.shape[-2:])
        b, _, hh, ww = image.shape
        h, w = hh // STRIDE, ww // STRIDE
        if sem is None:
            sem = self.semantic(image)  # [B, h*w, C']
        return ImageState(feat=sem.transpose(1, 2).reshape(b, -1, h, w), sem=sem)

    def match_states(self, src: ImageState, dst: ImageState, upsample: bool = True,
                     bidirectional: bool = False) -> "NetOutput | tuple[NetOutput, NetOutput]":
        """Matching of two encoded batches; with ``bidirectional`` also dst->src."""
        dense = self.candidate_ratio is None

        def run(a: ImageState, b: ImageState) -> NetOutput:
            return flow_from_features(a.feat, b.feat, None if dense else a.sem, None if dense else b.sem,
                                      self.candidate_ratio or 0.0, self.chunk_budget, upsample)

        fwd = run(src, dst)
        return (fwd, run(dst, src)) if bidirectional else fwd
