"""The Doduo network: CNN + transformer flow features, semantic candidate mask, soft-argmax flow.

Parameter names follow the official release (``unimatch.backbone.*``, ``unimatch.transformer.*``,
``dino.*``) so an official ``state_dict`` loads with ``strict=True``.
"""
from __future__ import annotations

import contextlib
from typing import Optional

import torch
import torch.nn.functional as F
from torch import nn

from ..conventions import coords_grid, upsample_flow
from .encoder import CNNEncoder
from .matching import check_ratio, match_candidates
from .mode_seeking import check_mode_seeking, seek_modes
from .network import STRIDE, ImageState, NetOutput
from .position import add_window_position
from .updater import LocalUpdater, check_updater
from .transformer import FeatureTransformer
from .upsampler import ConvexUpsampler, check_upsampler


class FeatureNet(nn.Module):
    """The trainable part: CNN encoder + feature transformer (official name: ``unimatch``)."""

    def __init__(self, channels: int = 128, num_layers: int = 6, splits: int = 2):
        super().__init__()
        self.backbone = CNNEncoder(channels)
        self.transformer = FeatureTransformer(num_layers, channels, splits)

    def encode(self, image: torch.Tensor) -> torch.Tensor:
        """Per-image work: [B, 3, H, W] normalized -> [B, C, H/8, W/8] (position embedding added)."""
        return add_window_position(self.backbone(image), self.transformer.splits)

    def forward(self, image0: torch.Tensor, image1: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        f = self.encode(torch.cat([image0, image1], 0))  # [2B, C, h, w]
        return self.transformer(*f.chunk(2, 0))


class DoduoNet(nn.Module):
    """Semantic-aware flow (implements :class:`doduo.models.network.FlowNetwork`).

    Args:
        prior: frozen semantic backbone (``forward_grid(x, (h, w)) -> [B, h*w, C']``) or None
            for "no semantic prior" (dense softmax over all targets).
        candidate_ratio: share of target cells kept per source cell (paper: 1%).
        chunk_budget: max elements per [rows, h*w] matching chunk (bounds memory).
        upsampler: ``"bilinear"`` (the paper's and the authors' network) or ``"convex"`` (a learned
            convex upsampler of the 1/8 flow, :mod:`doduo.models.upsampler`, parameters ``upsampler.*``).
        updater: ``"none"`` (the paper's and the authors' network) or ``"local"`` (a learned iterative local
            update of the 1/8 flow, :mod:`doduo.models.updater`, parameters ``updater.*``; it runs before
            the upsampler).
        prior_stride: input pixels per token of the semantic prior: 8 (the paper's: one token per flow
            cell) or 16 (beyond the paper: the prior runs on a grid half as fine, a quarter of the tokens,
            and its tokens are upsampled bilinearly onto the flow grid, see :func:`coarse_prior_tokens`).
            An inference setting: the weights are the same.

    ``mode_seeking`` (an inference setting, None by default: the paper's flow): ``(radius, steps)`` or ``(radius, steps,
    support)`` of mean shift from the soft-argmax flow to its nearest peak, on the cost volume's windows or on the
    candidates' matching probabilities (:mod:`doduo.models.mode_seeking`), before the updater and the upsampler.

    ``features_bf16`` (an inference setting, off by default; ``DoduoModel``'s ``bf16="features"`` turns it on):
    the CNN encoder and the feature transformer run under bfloat16 autocast and hand float32 features on, so the
    semantic prior, the matching and the upsampler stay float32.
    """

    def __init__(self, prior: Optional[nn.Module] = None, candidate_ratio: float = 0.01, chunk_budget: int = 1 << 24,
                 upsampler: str = "bilinear", prior_stride: int = STRIDE, updater: str = "none"):
        super().__init__()
        self.unimatch = FeatureNet()
        self.dino = prior
        if prior is not None:
            prior.requires_grad_(False)
        self.upsampler = ConvexUpsampler() if check_upsampler(upsampler) == "convex" else None
        self.updater = LocalUpdater() if check_updater(updater) == "local" else None
        self.candidate_ratio = check_ratio(candidate_ratio)
        self.chunk_budget = chunk_budget
        self.widen_ties = True  # exact tie handling; graph export (doduo.deploy) turns it off
        self.prior_stride = check_prior_stride(prior_stride)
        self.features_bf16 = False
        self.mode_seeking: Optional[tuple[int, int]] = None

    def _features_precision(self, x: torch.Tensor):
        """bf16 autocast for the CNN encoder and the transformer when ``features_bf16``, else a no-op (so an outer
        autocast, e.g. training's ``amp``, still applies)."""
        if not self.features_bf16:
            return contextlib.nullcontext()
        return torch.autocast(device_type=x.device.type, dtype=torch.bfloat16)

    def train(self, mode: bool = True) -> "DoduoNet":
        super().train(mode)
        if self.dino is not None:
            self.dino.eval()  # the prior is frozen
        return self

    @staticmethod
    def check_size(h: int, w: int) -> None:
        """Raise a ValueError unless H and W are positive multiples of 16."""
        if h % 16 or w % 16 or h < 16 or w < 16:
            raise ValueError(f"image size {h}x{w}: H and W must be multiples of 16 (use the model's resolution policy)")

    @torch.no_grad()
    def semantic(self, image: torch.Tensor) -> Optional[torch.Tensor]:
        """Raw semantic tokens [B, h*w, C'] of normalized images [B, 3, H, W], or None."""
        if self.dino is None:
            return None
        h, w = image.shape[-2] // STRIDE, image.shape[-1] // STRIDE
        if self.prior_stride == STRIDE:
            return self.dino.forward_grid(image, (h, w))
        return coarse_prior_tokens(self.dino, image, (h, w), self.prior_stride // STRIDE)

    def match_features(self, f_src: torch.Tensor, f_dst: torch.Tensor, sem_src: Optional[torch.Tensor],
                       sem_dst: Optional[torch.Tensor], upsample: bool = True) -> NetOutput:
        """Cost volume, candidate mask and soft-argmax from transformer features [B, C, h, w]."""
        learned = upsample and self.upsampler is not None
        seek = check_mode_seeking(self.mode_seeking)
        changed = self.updater is not None or seek is not None  # the 1/8 flow changes after the matching
        out = flow_from_features(f_src, f_dst, sem_src, sem_dst, self.candidate_ratio, self.chunk_budget,
                                 upsample and not learned and not changed, widen_ties=self.widen_ties)
        if seek is not None:
            out.flow_cells = seek_modes(seek, f_src, f_dst, out.flow_cells, out.matching)  # [B, 2, h, w] cells
        if self.updater is not None:
            out.flow_cells = self.updater(f_src, f_dst, out.flow_cells)  # [B, 2, h, w] cells
        if changed and upsample and not learned:
            out.flow = upsample_flow(out.flow_cells, STRIDE)
        if learned:
            out.flow = self.upsampler(f_src, out.flow_cells)  # [B, 2, H, W] pixels
        return out

    def encode_image(self, image: torch.Tensor, sem: Optional[torch.Tensor] = None) -> ImageState:
        """Per-image work for normalized images [B, 3, H, W] (``sem``: precomputed tokens)."""
        self.check_size(*image.shape[-2:])
        if self.dino is None:
            sem = None  # "no semantic prior": dense matching, whatever tokens a caller passes
        elif sem is None:
            sem = self.semantic(image)
        with self._features_precision(image):
            feat = self.unimatch.encode(image)  # [B, C, h, w]
        return ImageState(feat=feat.float() if self.features_bf16 else feat, sem=sem)

    def match_states(self, src: ImageState, dst: ImageState, upsample: bool = True,
                     bidirectional: bool = False) -> "NetOutput | tuple[NetOutput, NetOutput]":
        """Transformer + matching for two encoded batches; with ``bidirectional`` also dst->src."""
        if src.feat.shape != dst.feat.shape:
            raise ValueError(f"source {tuple(src.feat.shape)} and target {tuple(dst.feat.shape)} feature shapes differ")
        with self._features_precision(src.feat):
            f0, f1 = self.unimatch.transformer(src.feat, dst.feat)  # [B, C, h, w] each
        if self.features_bf16:
            f0, f1 = f0.float(), f1.float()
        fwd = self.match_features(f0, f1, src.sem, dst.sem, upsample)
        if not bidirectional:
            return fwd
        return fwd, self.match_features(f1, f0, dst.sem, src.sem, upsample)

    def forward(self, src: torch.Tensor, dst: torch.Tensor, sem_src: Optional[torch.Tensor] = None,
                sem_dst: Optional[torch.Tensor] = None, upsample: bool = True) -> NetOutput:
        """Flow from ``src`` to ``dst``.

        Args:
            src, dst: [B, 3, H, W] ImageNet-normalized images, H and W multiples of 16.
            sem_src, sem_dst: optional precomputed raw semantic tokens [B, h*w, C'].
            upsample: also return the full-resolution flow (skip for sparse queries).
        """
        if src.shape != dst.shape:
            raise ValueError(f"source {tuple(src.shape)} and target {tuple(dst.shape)} shapes differ")
        b = src.shape[0]
        both = self.encode_image(torch.cat([src, dst], 0), _cat(sem_src, sem_dst))
        return self.match_states(both.take(0, b), both.take(b, 2 * b), upsample)


PRIOR_STRIDES = (STRIDE, 2 * STRIDE)  # the accepted values of DoduoNet's prior_stride


def check_prior_stride(stride: int) -> int:
    """``stride`` when it is one of :data:`PRIOR_STRIDES`, else a ValueError saying what is accepted."""
    if isinstance(stride, bool) or stride not in PRIOR_STRIDES:
        raise ValueError(f"prior_stride must be one of {', '.join(map(str, PRIOR_STRIDES))} (input pixels per "
                         f"semantic-prior token), got {stride!r}")
    return int(stride)


def coarse_prior_tokens(prior: nn.Module, image: torch.Tensor, grid: tuple[int, int], factor: int) -> torch.Tensor:
    """Semantic tokens [B, h*w, C'] on the flow grid ``(h, w)``, computed on a grid ``factor`` times coarser.

    The prior sees the image at ``patch * (h / factor)`` x ``patch * (w / factor)`` (antialiased
    bilinear resize) and returns ``(h / factor) x (w / factor)`` tokens; they are upsampled bilinearly
    (``align_corners=False``: cell centres stay aligned) onto the flow grid. ``h`` and ``w`` must be
    multiples of ``factor`` (true for factor 2: working sizes are multiples of 16).
    """
    h, w = grid
    if h % factor or w % factor:
        raise ValueError(f"a {h}x{w} flow grid cannot hold a prior grid {factor} times coarser; use prior_stride={STRIDE}")
    gh, gw = h // factor, w // factor
    p = prior.patch_size
    small = F.interpolate(image, size=(p * gh, p * gw), mode="bilinear", align_corners=False, antialias=True)
    tokens = prior.forward_grid(small, (gh, gw))  # [B, gh*gw, C']
    b, _, c = tokens.shape
    t = tokens.transpose(1, 2).reshape(b, c, gh, gw)  # [B, C', gh, gw]
    t = F.interpolate(t, size=(h, w), mode="bilinear", align_corners=False)  # [B, C', h, w]
    return t.flatten(2).transpose(1, 2)  # [B, h*w, C']


def _cat(a: Optional[torch.Tensor], b: Optional[torch.Tensor]) -> Optional[torch.Tensor]:
    if a is None or b is None:
        return None
    return torch.cat([a, b], 0)


def flow_from_features(f_src: torch.Tensor, f_dst: torch.Tensor, sem_src: Optional[torch.Tensor],
                       sem_dst: Optional[torch.Tensor], ratio: float = 0.01, budget: int = 1 << 24,
                       upsample: bool = True, widen_ties: bool = True) -> NetOutput:
    """Masked soft-argmax flow from matching features [B, C, h, w] and semantic tokens [B, h*w, C'].

    ``sem_* = None`` means no semantic prior (dense softmax over all target cells).
    """
    b, c, h, w = f_src.shape
    grid = coords_grid(1, h, w, f_src.device, f_src.dtype)[0].flatten(1).t()  # [h*w, 2]
    m = match_candidates(
        f_src.flatten(2).transpose(1, 2), f_dst.flatten(2).transpose(1, 2), grid, sem_src, sem_dst, ratio, budget, widen_ties,
    )  # m.flow [B, h*w, 2] cells
    flow_cells = m.flow.transpose(1, 2).reshape(b, 2, h, w)  # [B, 2, h, w]

    def grid_map(t: Optional[torch.Tensor]) -> Optional[torch.Tensor]:
        return None if t is None else t.transpose(1, 2).reshape(b, -1, h, w)  # [B, C', h, w]

    return NetOutput(
        flow=upsample_flow(flow_cells, STRIDE) if upsample else None,
        flow_cells=flow_cells,
        corr_max=m.corr_max.view(b, h, w),
        prob_max=m.prob_max.view(b, h, w),
        sem_src=grid_map(sem_src),
        sem_dst=grid_map(sem_dst),
        matching=m,
    )
