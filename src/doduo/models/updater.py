"""Learned local update of the 1/8 flow (a model option beyond the paper; off by default).

The paper's flow is the expectation of a masked softmax over the whole candidate set: where the
probability has two modes, or a wide one, it lands between them. The updater corrects it locally,
the way RAFT iterates: a few steps of a convolutional GRU, each reading the correlation of the
source's matching features with the target's around the current estimate (a pyramid of average-pooled
target features, so the reach grows with each level) and adding a flow update.

* Correlation (:func:`correlation_pyramid`, once per pair; :func:`local_correlation`, every step): for
  source cell ``p`` and estimate ``p + f``, the dot
  products ``<f_src(p), f_dst_l(p + f + d 2^l)> / sqrt(C)`` for offsets ``d`` in ``[-r, r]^2`` at each
  level ``l`` (level ``l`` pools ``2^l x 2^l`` cells). Sampling is bilinear, ``align_corners=False``
  (:mod:`doduo.conventions`): a flow-grid position ``x`` is ``(x + 0.5) / 2^l - 0.5`` at level ``l``, whose
  own size normalizes it. Outside the target the features are zero.
* The update head's last layer is zero-initialised, so a network given the updater starts with
  exactly the flow it had without one (training only moves away where it helps).
* The estimate is detached before each lookup (as RAFT does): the update learns from the
  correlation it reads, not through the sampling positions.

Parameter names live under ``updater.``; the authors' keys are untouched.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..conventions import coords_grid, normalize_coords

UPDATERS = ("none", "local")
UPDATER_PREFIX = "updater."  # state-dict keys of the learned local update (DoduoNet.updater)


def check_updater(name: str) -> str:
    """``name`` if it is a known updater, else a ValueError naming the choices."""
    if name not in UPDATERS:
        raise ValueError(f"unknown updater {name!r}; choose one of {', '.join(UPDATERS)}")
    return name


def window_offsets(radius: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``[(2r + 1)^2, 2]`` offsets (x, y) of a window, row-major (``dy``, then ``dx``): :func:`local_correlation`'s order."""
    d = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    dy, dx = torch.meshgrid(d, d, indexing="ij")
    return torch.stack([dx, dy], -1).reshape(-1, 2)


def correlation_pyramid(f_src: torch.Tensor, f_dst: torch.Tensor, levels: int) -> list[torch.Tensor]:
    """All-pairs correlation ``<f_src(p), f_dst(q)> / sqrt(C)``, pooled over ``q`` into ``levels`` maps.

    Args:
        f_src, f_dst: ``[B, C, h, w]`` and ``[B, C, hd, wd]`` matching features (the target's grid may differ).
        levels: ``L``; cell ``j`` of level ``l`` averages target cells ``2^l j .. 2^l (j + 1) - 1``
            (``ceil_mode``: an odd size keeps a last, narrower cell). Pooling the correlation is
            correlating with pooled target features (both are linear).

    Returns:
        ``L`` maps ``[B h w, 1, hd_l, wd_l]``, source cells row-major.
    """
    b, c, h, w = f_src.shape
    hd, wd = f_dst.shape[-2:]
    corr = torch.einsum("bcn,bcm->bnm", f_src.flatten(2), f_dst.flatten(2)) / c ** 0.5  # [B, h w, hd wd]
    out = [corr.reshape(b * h * w, 1, hd, wd)]
    for _ in range(levels - 1):
        out.append(F.avg_pool2d(out[-1], 2, ceil_mode=True))
    return out


def local_correlation(pyramid: list[torch.Tensor], target: torch.Tensor, radius: int) -> torch.Tensor:
    """Each source cell's correlation with the target around its estimate.

    Args:
        pyramid: :func:`correlation_pyramid` of the pair.
        target: ``[B, 2, h, w]`` estimated target positions (x, y) in flow-grid cells.
        radius: ``r``; ``(2r + 1)^2`` offsets per level, one cell of that level apart (``2^l`` flow-grid cells).

    Returns:
        ``[B, L (2r+1)^2, h, w]``, level-major, then the window row-major (``dy``, then ``dx``).
    """
    b, _, h, w = target.shape
    offsets = window_offsets(radius, target.device, target.dtype).view(1, 1, -1, 2)  # [1, 1, K, 2] (x, y)
    pts0 = target.permute(0, 2, 3, 1).reshape(b * h * w, 1, 1, 2)  # [Bhw, 1, 1, 2] flow-grid cells
    out = []
    for level, corr in enumerate(pyramid):
        scale = float(2 ** level)
        pts = (pts0 + 0.5) / scale - 0.5 + offsets  # [Bhw, 1, K, 2] cells of this level
        grid = normalize_coords(pts, *corr.shape[-2:])
        s = F.grid_sample(corr, grid.to(corr.dtype), mode="bilinear", padding_mode="zeros", align_corners=False)
        out.append(s.view(b, h, w, -1).permute(0, 3, 1, 2))  # [B, K, h, w]
    return torch.cat(out, 1)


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
    """

    def __init__(self, channels: int = 128, radius: int = 3, levels: int = 3, hidden: int = 96,
                 iterations: int = 4):
        super().__init__()
        self.radius, self.levels, self.iterations = radius, levels, iterations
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
        return flow
