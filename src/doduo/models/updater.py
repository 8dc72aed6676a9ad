"""Learned local update of the 1/8 flow (a model option beyond the paper; off by default).

The paper's flow is the expectation of a masked softmax over the whole candidate set: where the
probability has two modes, or a wide one, it lands between them. The updater corrects it locally,
the way RAFT iterates: a few steps of a convolutional GRU, each reading the correlation of the
source's matching features with the target's around the current estimate (a pyramid of average-pooled
target features, so the reach grows with each level) and adding a flow update.

* Correlation: for source cell ``p`` and estimate ``p + f``, the cost in a ``(2r + 1)^2`` window around ``p + f`` on
  each of ``L`` pooled levels of the target (:mod:`doduo.models.local_correlation`, where the conventions live).
* The update head's last layer is zero-initialised, so a network given the updater starts with
  exactly the flow it had without one (training only moves away where it helps).
* The estimate is detached before each lookup (as RAFT does): the update learns from the
  correlation it reads, not through the sampling positions.
* ``min_update`` (an inference setting, 0 = off): a cell whose whole update is shorter than this many cells
  keeps the flow it was given, so the update's error floor near zero motion is not added where it corrects
  nothing (docs/training.md, "Gating the local update").

Parameter names live under ``updater.``; the authors' keys are untouched.
"""
from __future__ import annotations

import torch
from torch import nn

from ..conventions import coords_grid
from .local_correlation import correlation_pyramid, local_correlation

UPDATERS = ("none", "local")
UPDATER_PREFIX = "updater."  # state-dict keys of the learned local update (DoduoNet.updater)


def check_updater(name: str) -> str:
    """``name`` if it is a known updater, else a ValueError naming the choices."""
    if name not in UPDATERS:
        raise ValueError(f"unknown updater {name!r}; choose one of {', '.join(UPDATERS)}")
    return name


class ConvGRU(nn.Module):
    """A 3x3 convolutional GRU cell: ``h' = (1 - z) h + z tanh(W [r h, x])``."""

    def __init__(self, hidden: int, inputs: int):
        super().__init__()
        self.zr = nn.Conv2d(hidden + inputs, 2 * hidden, 3, padding=1)
        self.q = nn.Conv2d(hidden + inputs, hidden, 3, padding=1)

    def forward(self, h: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """``h`` [B, hidden, h, w], ``x`` [B, inputs, h, w] -> the next ``h``."""
        z, r = torch.sigmoid(self.zr(torch.cat([h, x], 1))).chunk(2, 1)
        q = torch.tanh(self.q(torch.cat([r * h, x], 1)))
        return (1 - z) * h + z * q


class LocalUpdater(nn.Module):
    """Iterative local update of a 1/8 flow from the matching features.

    Args:
        channels: channels of the matching features (128 in Doduo).
        radius: correlation window radius per level.
        levels: pyramid levels of the target features (reach ``r 2^(L-1)`` cells).
        hidden: GRU state channels.
        iterations: update steps.
        min_update: cells whose whole update is shorter than this (in cells) keep their flow; 0: every update kept.
    """

    def __init__(self, channels: int = 128, radius: int = 3, levels: int = 3, hidden: int = 96,
                 iterations: int = 4, min_update: float = 0.0):
        super().__init__()
        if min_update < 0:
            raise ValueError(f"min_update must be >= 0 cells, got {min_update}")
        self.radius, self.levels, self.iterations, self.min_update = radius, levels, iterations, float(min_update)
        k = levels * (2 * radius + 1) ** 2
        self.corr_enc = nn.Sequential(nn.Conv2d(k, 96, 1), nn.ReLU(), nn.Conv2d(96, 64, 3, padding=1), nn.ReLU())
        self.flow_enc = nn.Sequential(nn.Conv2d(2, 32, 7, padding=3), nn.ReLU(), nn.Conv2d(32, 32, 3, padding=1), nn.ReLU())
        self.context = nn.Conv2d(channels, 2 * hidden, 3, padding=1)
        self.gru = ConvGRU(hidden, 64 + 32 + hidden)
        self.head = nn.Sequential(nn.Conv2d(hidden, 64, 3, padding=1), nn.ReLU(), nn.Conv2d(64, 2, 3, padding=1))
        nn.init.zeros_(self.head[-1].weight)  # starts as the identity: the flow it is given
        nn.init.zeros_(self.head[-1].bias)

    def forward(self, f_src: torch.Tensor, f_dst: torch.Tensor, flow_cells: torch.Tensor) -> torch.Tensor:
        """``f_src``, ``f_dst`` [B, C, h, w] matching features, ``flow_cells`` [B, 2, h, w] cells -> updated [B, 2, h, w]."""
        b, _, h, w = f_src.shape
        pyramid = correlation_pyramid(f_src, f_dst, self.levels)
        state, ctx = self.context(f_src).chunk(2, 1)
        state, ctx = torch.tanh(state), torch.relu(ctx)  # [B, hidden, h, w] each
        base = coords_grid(b, h, w, f_src.device, flow_cells.dtype)  # [B, 2, h, w]
        flow = flow_cells
        for _ in range(self.iterations):
            corr = local_correlation(pyramid, (base + flow).detach(), self.radius)  # [B, L K, h, w]
            x = torch.cat([self.corr_enc(corr.to(f_src.dtype)), self.flow_enc(flow.to(f_src.dtype)), ctx], 1)
            state = self.gru(state, x)
            flow = flow + self.head(state).to(flow.dtype)  # [B, 2, h, w]
        if self.min_update > 0:
            small = (flow - flow_cells).norm(dim=1, keepdim=True) < self.min_update  # [B, 1, h, w]
            flow = torch.where(small, flow_cells, flow)
        return flow
