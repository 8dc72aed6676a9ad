"""The contract between :class:`doduo.model.DoduoModel` and the flow network it wraps.

A flow network encodes each image once (:class:`ImageState`) and matches two encoded batches on
the 1/8 grid (:class:`NetOutput`). :class:`FlowNetwork` declares what the wrapper calls and reads;
:class:`doduo.models.doduo_net.DoduoNet` (Doduo) and
:class:`doduo.models.semantic_flow.SemanticFlowNet` (the DINO / DINOv2 soft-argmax baselines)
implement it. Networks are also ``torch.nn.Module`` s (the wrapper moves and switches them).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, Union, runtime_checkable

import torch
from torch import nn

from .matching import Matching

STRIDE = 8  # input pixels per grid cell of every flow network's outputs


@dataclass
class NetOutput:
    """Network outputs for a batch of pairs (h = H/8, w = W/8).

    Attributes:
        flow: [B, 2, H, W] flow in pixels (x, y), or None when not upsampled (sparse queries).
        flow_cells: [B, 2, h, w] flow on the 1/8 grid, in grid cells.
        corr_max: [B, h, w] max of the masked cost volume per source cell.
        prob_max: [B, h, w] max matching probability per source cell (a confidence).
        sem_src, sem_dst: [B, C', h, w] raw semantic tokens, or None without a prior.
        matching: the :class:`Matching` (candidate indices and probabilities).
    """

    flow: Optional[torch.Tensor]
    flow_cells: torch.Tensor
    corr_max: torch.Tensor
    prob_max: torch.Tensor
    sem_src: Optional[torch.Tensor]
    sem_dst: Optional[torch.Tensor]
    matching: Matching


@dataclass
class ImageState:
    """Per-image work, computed once when one image is matched against many.

    Attributes:
        feat: [B, C, h, w] image features (Doduo: CNN features with position embedding, before the
            transformer; the semantic baselines: the tokens as a map), or None.
        sem: [B, h*w, C'] raw semantic tokens, or None without a prior.
    """

    feat: Optional[torch.Tensor]
    sem: Optional[torch.Tensor]

    def expand(self, n: int) -> "ImageState":
        """Repeat a batch-1 state n times along the batch (views, no copy)."""
        return ImageState(*(None if t is None else t.expand(n, *t.shape[1:]) for t in (self.feat, self.sem)))

    def take(self, i: int, j: int) -> "ImageState":
        """Batch items ``i:j`` (views, no copy)."""
        return ImageState(*(None if t is None else t[i:j] for t in (self.feat, self.sem)))


@runtime_checkable
class FlowNetwork(Protocol):
    """What :class:`doduo.model.DoduoModel` needs from a network (inputs ImageNet-normalized, [B, 3, H, W]).

    Attributes:
        dino: the frozen semantic backbone (the official parameter name), or None without a prior.
        candidate_ratio: share of target cells kept per source cell, or None (dense softmax).
        upsampler: the learned upsampler of the 1/8 flow (:mod:`doduo.models.upsampler`), or None
            for bilinear upsampling (the sparse path then samples the 1/8 flow directly).
    """

    dino: Optional[nn.Module]
    candidate_ratio: Optional[float]
    upsampler: Optional[nn.Module]

    def check_size(self, h: int, w: int) -> None:
        """Raise a ValueError unless the network can run at H x W."""

    def semantic(self, image: torch.Tensor) -> Optional[torch.Tensor]:
        """Raw semantic tokens [B, h*w, C'] of images [B, 3, H, W], or None without a prior."""

    def encode_image(self, image: torch.Tensor, sem: Optional[torch.Tensor] = None) -> ImageState:
        """Per-image work for images [B, 3, H, W] (``sem``: tokens from :meth:`semantic`, or None)."""

    def match_states(self, src: ImageState, dst: ImageState, upsample: bool = True,
                     bidirectional: bool = False) -> Union[NetOutput, tuple[NetOutput, NetOutput]]:
        """Match two encoded batches (``upsample``: also the full-resolution flow); with
        ``bidirectional`` the pair ``(src -> dst, dst -> src)``."""


_MEMBERS = (*FlowNetwork.__annotations__, *(k for k, v in vars(FlowNetwork).items() if callable(v) and not k.startswith("_")))


def check_network(net: object) -> None:
    """Raise a TypeError naming what is missing unless ``net`` is an ``nn.Module`` implementing :class:`FlowNetwork`."""
    missing = [m for m in _MEMBERS if not hasattr(net, m)]
    if not isinstance(net, nn.Module) or missing:
        what = f"lacks {', '.join(missing)}" if missing else "is not a torch.nn.Module"
        raise TypeError(f"{type(net).__name__} {what}: the network must be an nn.Module implementing "
                        "doduo.models.network.FlowNetwork")
