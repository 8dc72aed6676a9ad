"""Trivial baselines."""
from __future__ import annotations

import torch

from ..interface import CorrespondenceModel
from ..results import FlowResult
from ..registry import register_model


@register_model("zero", "Zero flow (every pixel stays put)")
class ZeroFlow(CorrespondenceModel):
    """Every pixel maps to itself (the floor every method must beat); a module without parameters."""

    name = "zero"

    def __init__(self, device: str = "cpu", **kwargs):
        super().__init__(multiple=1, **kwargs)
        self.to(device)

    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        b, _, h, w = src.shape
        return FlowResult(flow=torch.zeros(b, 2, h, w, device=src.device))
