"""Mode seeking on the cost volume: mean shift from the soft-argmax flow to the nearest peak (beyond the paper).

The paper's flow is the expectation of the matching distribution over the whole candidate set; mass far from
the peak drags it (on pure shifts the network's flow comes out shorter than the shift). Mean shift on the same
cost corrects that without parameters: each step takes the softmax of the cost ``<f_src(p), f_dst(q)> / sqrt(C)``
(the network's own temperature) over a ``(2r + 1)^2`` window of target positions around the current estimate
(bilinearly sampled, :func:`doduo.models.local_correlation.local_correlation`) and moves the estimate to the window's
expectation. Outside the target the cost is 0, as in the updater's correlation.

A second support, ``"candidates"`` (:func:`mode_seek_candidates`), runs the mean shift on the network's own
matching distribution instead: the masked softmax over the semantic candidate set, with a flat kernel of half-width
``radius`` cells around the estimate. Targets the prior excluded carry no weight there, so the estimate can only
climb to a mode the prior offers.

An inference setting of :class:`doduo.models.doduo_net.DoduoNet` (``mode_seeking = (radius, steps)`` or
``(radius, steps, support)``, or None for the paper's flow); the weights do not change.
"""
from __future__ import annotations

from typing import Optional

import torch

from ..conventions import coords_grid
from .local_correlation import correlation_pyramid, local_correlation, window_offsets
from .matching import Matching


def mode_seek(f_src: torch.Tensor, f_dst: torch.Tensor, flow_cells: torch.Tensor, radius: int, steps: int,
              budget: int = 1 << 24) -> torch.Tensor:
    """Mean-shift steps from ``flow_cells`` on the cost volume of ``f_src`` and ``f_dst``.

    Args:
        f_src, f_dst: ``[B, C, h, w]`` matching features.
        flow_cells: ``[B, 2, h, w]`` flow in grid cells (the start).
        radius: window radius in cells.
        steps: mean-shift steps.
        budget: max elements of one chunk's cost rows ``[rows, h w]`` (bounds memory; each source cell's steps
            depend on its own row only, so chunks run all their steps alone).

    Returns:
        ``[B, 2, h, w]`` flow in grid cells.
    """
    b, c, h, w = f_src.shape
    offsets = window_offsets(radius, f_src.device).view(1, -1, 2, 1, 1)  # [1, K, 2, 1, 1]
    src = f_src.float().flatten(2)  # [B, C, N]
    dst = f_dst.float()
    base = coords_grid(1, h, w, f_src.device).flatten(2)  # [1, 2, N]
    flow = flow_cells.float().flatten(2)  # [B, 2, N]
    rows = max(1, budget // (h * w))
    out = []
    for r0 in range(0, h * w, rows):
        fs = src[:, :, r0:r0 + rows]  # [B, C, R]
        n = fs.shape[-1]
        # the chunk's source cells as a [B, C, 1, R] "image": its correlation rows and estimates share that layout
        pyramid = correlation_pyramid(fs[:, :, None], dst, 1)  # [B R, 1, h, w]
        f = flow[:, :, r0:r0 + n, None].transpose(2, 3)  # [B, 2, 1, R]
        p0 = base[:, :, r0:r0 + n, None].transpose(2, 3)  # [1, 2, 1, R]
        for _ in range(steps):
            prob = local_correlation(pyramid, p0 + f, radius).softmax(1)  # [B, K, 1, R]
            f = f + (prob[:, :, None] * offsets).sum(1)  # [B, 2, 1, R]
        out.append(f[:, :, 0])  # [B, 2, R]
    return torch.cat(out, -1).view(b, 2, h, w).to(flow_cells.dtype)


def mode_seek_candidates(position: torch.Tensor, prob: torch.Tensor, flow_cells: torch.Tensor, radius: int,
                         steps: int) -> torch.Tensor:
    """Mean-shift steps from ``flow_cells`` on the matching distribution over the candidate set (flat kernel).

    Args:
        position: ``[B, N, K, 2]`` the candidates' target cells (x, y), N = h w source cells row-major.
        prob: ``[B, N, K]`` their matching probabilities (0 for padded slots).
        flow_cells: ``[B, 2, h, w]`` flow in grid cells (the start).
        radius: the kernel's half-width in cells (Chebyshev distance).
        steps: mean-shift steps; a cell with no candidate inside the kernel keeps its estimate.

    Returns:
        ``[B, 2, h, w]`` flow in grid cells.
    """
    b, _, h, w = flow_cells.shape
    base = coords_grid(b, h, w, flow_cells.device).flatten(2).transpose(1, 2)  # [B, N, 2]
    target = base + flow_cells.float().flatten(2).transpose(1, 2)  # [B, N, 2]
    for _ in range(steps):
        near = ((position - target[:, :, None]).abs().amax(-1) <= radius).to(prob.dtype)  # [B, N, K]
        weight = prob * near  # [B, N, K]
        total = weight.sum(-1, keepdim=True)  # [B, N, 1]
        mean = torch.einsum("bnk,bnkd->bnd", weight, position) / total.clamp(min=1e-12)  # [B, N, 2]
        target = torch.where(total > 0, mean, target)
    return (target - base).transpose(1, 2).reshape(b, 2, h, w).to(flow_cells.dtype)


SUPPORTS = ("window", "candidates")


def seek_modes(setting: tuple, f_src: torch.Tensor, f_dst: torch.Tensor, flow_cells: torch.Tensor,
               matching: Matching) -> torch.Tensor:
    """The mean shift ``setting`` (:func:`check_mode_seeking`'s form) asks for, from ``flow_cells`` [B, 2, h, w].

    ``"candidates"`` runs on ``matching``'s candidate set; a network without a prior has none (every target is a
    candidate), so it runs on the cost volume's windows, as ``"window"`` does.
    """
    radius, steps, support = setting
    if support == "candidates" and matching.index is not None:
        grid = coords_grid(1, *f_src.shape[-2:], f_src.device)[0].flatten(1).t()  # [h*w, 2] (x, y)
        return mode_seek_candidates(grid[matching.index], matching.prob, flow_cells, radius, steps)
    return mode_seek(f_src, f_dst, flow_cells, radius, steps)


def check_mode_seeking(setting: Optional[tuple]) -> Optional[tuple[int, int, str]]:
    """``(radius, steps, support)`` from ``(radius, steps)`` or ``(radius, steps, support)`` (ints >= 1, a support of
    :data:`SUPPORTS`; ``"window"`` when left out), or None; anything else is a ValueError saying what is accepted."""
    if setting is None:
        return None
    try:
        radius, steps, *rest = setting
        support = rest[0] if rest else "window"
        ok = len(rest) <= 1 and support in SUPPORTS and all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (radius, steps))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"mode_seeking must be (radius, steps) or (radius, steps, support) with integers >= 1 and a "
                         f"support of {', '.join(SUPPORTS)}, or None; got {setting!r}")
    return int(radius), int(steps), support
