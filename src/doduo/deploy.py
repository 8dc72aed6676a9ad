"""Export a Doduo model's flow network for deployment (``torch.export`` program or ONNX graph).

The exported graph maps two ImageNet-normalized images ``[1, 3, H, W]`` (fixed H, W, multiples of
16) to the flow ``[1, 2, H, W]`` (pixels) and the 1/8 flow ``[1, 2, H/8, W/8]`` (cells), prior included. Shapes are static: the candidate count per source
cell is ``N - floor(0.99 (N - 1))``; the eager model also widens it on exact affinity ties (a
data-dependent size that graphs cannot express), so the export differs from the eager model only
when such ties occur.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import torch
from torch import nn

from .model import DoduoModel


class _FlowGraph(nn.Module):
    """Graph-friendly wrapper: normalized images -> (flow [B, 2, H, W], flow_cells [B, 2, h, w] in cells).
    """

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, src: torch.Tensor, dst: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(src, dst)
        return out.flow, out.flow_cells


def export_model(model: DoduoModel, size: tuple[int, int], path: Union[str, os.PathLike], fmt: str = "onnx") -> Path:
    """Write ``model``'s flow network at working size ``(H, W)`` to ``path``.

    Args:
        model: a :class:`DoduoModel` (Doduo or a semantic baseline).
        size: (H, W), multiples of 16.
        path: output file (``.onnx`` for ONNX, ``.pt2`` for ``torch.export``).
        fmt: ``"onnx"`` or ``"torch"``.
    """
    h, w = size
    model.net.check_size(h, w)
    if fmt not in ("onnx", "torch"):
        raise ValueError(f"unknown export format {fmt!r}; use 'onnx' or 'torch'")
    net = model.net.cpu().eval()
    # off for the graph: tie widening (a data-dependent size), bf16 features (an autocast of the eager model)
    old = {k: getattr(net, k) for k in ("widen_ties", "features_bf16") if hasattr(net, k)}
    for k in old:
        setattr(net, k, False)
    try:
        graph = _FlowGraph(net).eval()
        x, y = torch.zeros(1, 3, h, w), torch.zeros(1, 3, h, w)  # two tensors: one object twice would be traced as aliased
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with torch.no_grad():
            if fmt == "torch":
                torch.export.save(torch.export.export(graph, (x, y)), str(path))
            else:
                torch.onnx.export(graph, (x, y), str(path), input_names=["src", "dst"], output_names=["flow", "flow_cells"],
                                  opset_version=17, dynamo=False)
    finally:
        for k, v in old.items():
            setattr(net, k, v)
        model.net.to(model.device)
    return path
