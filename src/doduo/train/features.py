"""Frozen semantic tokens and built-in segments for a batch, computed or read from the cache."""
from __future__ import annotations

import warnings
from typing import Optional, Sequence

import numpy as np
import torch
from torch import nn

from .cache import CorruptCacheError, FeatureCache
from .segment import Segmenter

STRIDE = 8


class SemanticProvider:
    """Gives raw tokens ``[B, h*w, C']`` for source / target crops and source segment ids.

    Args:
        backbone: frozen :class:`doduo.backbones.SemanticBackbone` (``forward_grid``).
        bf16: compute tokens under bf16 autocast (cosine 0.9999 to fp32 on DINOv2; ~3x faster on CPU).
        cache: optional :class:`FeatureCache`; entries are keyed by the dataset's frame keys.
        segmenter: builds segment ids for sources without precomputed masks.
    """

    def __init__(self, backbone: nn.Module, cache: Optional[FeatureCache] = None, segmenter: Optional[Segmenter] = None,
                 bf16: bool = False) -> None:
        self.backbone = backbone
        self.bf16 = bf16
        self.cache = cache
        self.segmenter = segmenter
        self.hits = 0
        self.misses = 0

    @torch.no_grad()
    def compute(self, images_norm: torch.Tensor) -> torch.Tensor:
        """Tokens of normalized crops ``[N, 3, H, W]`` -> ``[N, h*w, C']`` float32 (fp32, or bf16 autocast with ``bf16``)."""
        h, w = images_norm.shape[-2] // STRIDE, images_norm.shape[-1] // STRIDE
        with torch.autocast(device_type=images_norm.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            return self.backbone.forward_grid(images_norm.float(), (h, w)).float()

    def _lookup(self, keys: Sequence[str], grid: tuple[int, int]) -> list[Optional[dict]]:
        if self.cache is None:
            return [None] * len(keys)
        found = []
        for k in keys:
            try:
                found.append(self.cache.get(k, grid))
            except CorruptCacheError as exc:
                warnings.warn(f"{exc}; recomputing it")
                found.append(None)
        return found

    @torch.no_grad()
    def tokens(self, keys: Sequence[str], images_norm: torch.Tensor) -> tuple[torch.Tensor, list[Optional[dict]]]:
        """Tokens for crops with cache ``keys``; misses are computed in one batch and stored.

        Returns:
            ``(tokens [N, h*w, C'] on the images' device, cache entries as found (None = miss))``.
        """
        grid = (images_norm.shape[-2] // STRIDE, images_norm.shape[-1] // STRIDE)
        entries = self._lookup(keys, grid)
        miss = [i for i, e in enumerate(entries) if e is None]
        self.misses += len(miss)
        self.hits += len(keys) - len(miss)
        out: list[Optional[torch.Tensor]] = [None if e is None else e["tokens"].float() for e in entries]
        if miss:
            computed = self.compute(images_norm[miss]).cpu()  # [M, h*w, C']
            for j, i in enumerate(miss):
                out[i] = computed[j]
                if self.cache is not None:
                    self.cache.put(keys[i], grid, {"tokens": computed[j]})
                    entries[i] = {"tokens": computed[j]}
        return torch.stack(out).to(images_norm.device), entries

    @torch.no_grad()
    def segments(self, keys: Sequence[str], images01: torch.Tensor, tokens: torch.Tensor,
                 entries: Sequence[Optional[dict]]) -> torch.Tensor:
        """Built-in segment ids ``[N, H, W]`` (int64) for crops, cached with their tokens."""
        if self.segmenter is None:
            raise ValueError("no segments for this batch: set data.segments to png/quadrants or enable the built-in segmenter")
        grid = (images01.shape[-2] // STRIDE, images01.shape[-1] // STRIDE)
        out = []
        for i, key in enumerate(keys):
            e = entries[i]
            if e is not None and "segments" in e:
                out.append(e["segments"].long())
                continue
            img = (images01[i].permute(1, 2, 0).cpu().numpy() * 255.0 + 0.5).astype(np.uint8)  # [H, W, 3]
            ids = torch.from_numpy(self.segmenter(img, tokens[i].cpu(), grid))
            if self.cache is not None:
                self.cache.put(key, grid, {"tokens": tokens[i].cpu().float(), "segments": ids.to(torch.int16)})
            out.append(ids)
        return torch.stack(out).to(images01.device)
