"""What a correspondence model returns: :class:`FlowResult` (dense) and :class:`MatchResult` (per point).

Conventions: :mod:`doduo.conventions`; the confidence and visibility they carry: :mod:`doduo.confidence`.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Optional

import torch

from .conventions import sample
from .models.matching import Matching


@dataclass
class FlowResult:
    """Rich output of one forward pass.

    Attributes:
        flow: ``[B, 2, H, W]`` float32 flow in input pixels (x, y), ``target = source + flow``.
        coarse_flow: ``[B, 2, h, w]`` flow on the model's coarse grid (one vector per grid cell,
            ``stride`` input pixels apart) in *input* pixels, or None for models without a grid.
        confidence: ``[B, H, W]`` per pixel, the calibrated probability that the pixel is visible in
            the target and ``flow`` lands within ``tolerance_px`` of the truth (:mod:`doduo.confidence`);
            None where it was not asked for (``predict(..., with_confidence=False)``).
        visible: ``[B, H, W]`` bool, the model's call that the pixel is visible in the target (not
            occluded, not out of view), beside ``confidence``; None with it.
        peak_probability: ``[B, h, w]`` the network's largest candidate probability per grid cell (a
            cue of the confidence, not a probability of being right), or None for models without one.
        candidate_mask: ``[B, h*w, h*w]`` bool, True = excluded candidate, only when requested.
        stride: input pixels per coarse cell along (x, y).
        matching: the sparse candidate matching at the working resolution
            (:class:`doduo.models.matching.Matching`: candidate indices, probabilities, kept flags),
            for models with a semantic candidate set; None otherwise.
        working_size: the (H, W) the network ran at (a refined model's: its network's, as its candidate grid).
        refine_size: the (H, W) a refinement stage ran at (:mod:`doduo.refine`), or None without one.
        tolerance_px: the error bound (input pixels) that ``confidence`` refers to, or None with it.
    """

    flow: torch.Tensor
    coarse_flow: Optional[torch.Tensor] = None
    confidence: Optional[torch.Tensor] = None
    visible: Optional[torch.Tensor] = None
    peak_probability: Optional[torch.Tensor] = None
    candidate_mask: Optional[torch.Tensor] = None
    stride: tuple[float, float] = (1.0, 1.0)
    matching: Optional[Matching] = None
    working_size: Optional[tuple[int, int]] = None
    refine_size: Optional[tuple[int, int]] = None
    tolerance_px: Optional[float] = None

    def split(self) -> list["FlowResult"]:
        """One result per batch item (views of this one's tensors, the rest shared), in order."""
        return [_batch_item(self, i) for i in range(self.flow.shape[0])]


def _batch_item(obj, i: int):
    """A dataclass with every tensor field sliced to batch item ``i`` (nested dataclasses too), the rest as is."""
    def item(v):
        if isinstance(v, torch.Tensor):
            return v[i:i + 1]
        return _batch_item(v, i) if isinstance(v, Matching) else v

    return replace(obj, **{f.name: item(getattr(obj, f.name)) for f in fields(obj)})


@dataclass
class MatchResult:
    """Matches of query points.

    Attributes:
        points: ``[N, 2]`` (x, y) in target pixels.
        confidence: ``[N]`` the calibrated probability that the point is visible in the target and its
            match within the calibration's tolerance (:mod:`doduo.confidence`).
        visible: ``[N]`` bool, the model's call that the point is visible in the target.
    """

    points: torch.Tensor
    confidence: torch.Tensor
    visible: torch.Tensor


def sample_judgement(res: FlowResult, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A result's ``confidence`` [N] and ``visible`` [N] at points ``p`` [N, 2] (nearest pixel, border-clamped)."""
    if res.confidence is None or res.visible is None:
        raise ValueError("this result has no confidence: make it with predict(..., with_confidence=True)")
    c = torch.stack([res.confidence[:1].float(), res.visible[:1].float()], 1)  # [1, 2, H, W]
    v = sample(c, p[None].to(c.device), mode="nearest", padding="border")[0].cpu()  # [N, 2]
    return v[:, 0].clamp(0, 1), v[:, 1] > 0.5
