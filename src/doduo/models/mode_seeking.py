"""Mode seeking on the cost volume: mean shift from the soft-argmax flow to the nearest peak (beyond the paper).

The paper's flow is the expectation of the matching distribution over the whole candidate set; mass far from
the peak drags it (on pure shifts the network's flow comes out shorter than the shift). Mean shift on the same
cost corrects that without parameters: each step takes the softmax of the cost ``<f_src(p), f_dst(q)> / sqrt(C)``
(the network's own temperature) over a ``(2r + 1)^2`` window of target positions around the current estimate
(bilinearly sampled, :func:`doduo.models.updater.local_correlation`) and moves the estimate to the window's
expectation. Outside the target the cost is 0, as in the updater's correlation.

An inference setting of :class:`doduo.models.doduo_net.DoduoNet` (``mode_seeking = (radius, steps)``, or None
for the paper's flow); the weights do not change.
"""
from __future__ import annotations

from typing import Optional

import torch

from ..conventions import coords_grid
from .updater import correlation_pyramid, local_correlation, window_offsets


def mode_seek(f_src: torch.Tensor, f_dst: torch.Tensor, flow_cells: torch.Tensor, radius: int, steps: int) -> torch.Tensor:
    """Mean-shift steps from ``flow_cells`` on the cost volume of ``f_src`` and ``f_dst``.

    Args:
        f_src, f_dst: ``[B, C, h, w]`` matching features.
        flow_cells: ``[B, 2, h, w]`` flow in grid cells (the start).
        radius: window radius in cells.
        steps: mean-shift steps.

    Returns:
        ``[B, 2, h, w]`` flow in grid cells.
    """
    b, _, h, w = f_src.shape
    pyramid = correlation_pyramid(f_src.float(), f_dst.float(), 1)  # one level: [B h w, 1, h, w]
    offsets = window_offsets(radius, f_src.device).view(1, -1, 2, 1, 1)  # [1, K, 2, 1, 1]
    base = coords_grid(b, h, w, f_src.device)  # [B, 2, h, w]
    flow = flow_cells.float()
    for _ in range(steps):
        prob = local_correlation(pyramid, base + flow, radius).softmax(1)  # [B, K, h, w]
        flow = flow + (prob[:, :, None] * offsets).sum(1)  # [B, 2, h, w]
    return flow.to(flow_cells.dtype)


def check_mode_seeking(setting: Optional[tuple[int, int]]) -> Optional[tuple[int, int]]:
    """``(radius, steps)`` as ints (both >= 1), or None; anything else is a ValueError saying what is accepted."""
    if setting is None:
        return None
    try:
        radius, steps = setting
        ok = all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (radius, steps))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"mode_seeking must be (radius, steps) with integers >= 1, or None; got {setting!r}")
    return int(radius), int(steps)
