"""One inference per image pair, kept for the viewer: flows both ways, confidence, candidate sets.

:func:`inspect_pair` runs a model once on (source, target) and returns a :class:`PairInspection`
holding everything the viewer answers clicks from, in *input* pixels (the model's resolution
policy is applied exactly as :meth:`doduo.interface.CorrespondenceModel.flow` applies it).

The pair runs through :meth:`~doduo.interface.CorrespondenceModel.predict_bidirectional` (one
batched pass for Doduo, two :meth:`~doduo.interface.CorrespondenceModel.predict` calls by default).
A result with a coarse flow (Doduo and the semantic soft-argmax baselines) gives the query grid:
the network's 1/8 grid, and its ``matching`` the candidate sets (the semantic prior's kept targets
with their final matching probabilities). A result without one gets a stride-1 "grid" (its dense
flow) and no candidate sets. Point queries on the grid reproduce
:meth:`~doduo.interface.CorrespondenceModel.match` (see :mod:`doduo.viewer.query`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from ..interface import CorrespondenceModel
from ..results import FlowResult
from ..io import ImageLike, to_pair
from ..models.matching import Matching

MAX_CANDIDATE_ENTRIES = 50_000_000  # kept (source cell, target cell) pairs held in memory


@dataclass
class CandidateSet:
    """Kept candidates of every source cell in compressed-row form (N = h*w source cells).

    Attributes:
        offsets: [N + 1] int64; the candidates of cell n are entries ``offsets[n]:offsets[n+1]``.
        cells: [M] int32 target cell indices, row-major over the (h, w) target grid.
        prob: [M] float32 final matching probabilities (they sum to 1 per source cell).
    """

    offsets: np.ndarray
    cells: np.ndarray
    prob: np.ndarray

    def of(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(target cells [k], probabilities [k]) of source cell ``n``."""
        a, b = int(self.offsets[n]), int(self.offsets[n + 1])
        return self.cells[a:b], self.prob[a:b]


@dataclass
class PairInspection:
    """Cached results for one pair, in input pixels (H x W image, h x w query grid).

    Attributes:
        src, dst: [H, W, 3] uint8 RGB images as the model saw them (before resizing).
        flow, flow_bwd: [2, H, W] float32 dense flows src->dst and dst->src (x, y pixels).
        grid_fwd, grid_bwd: [2, h, w] float32 flows on the query grid (input pixels).
        confidence: [H, W] float32 the model's confidence per input pixel (:mod:`doduo.confidence`).
        stride: input pixels per grid cell along (x, y).
        padding: ``grid_sample`` padding used to sample the grid ("border" or "zeros").
        candidates: forward candidate sets, or None (no semantic prior / no sparse matching).
        working_size: (H', W') the network ran at.
        model: the model's display name.
    """

    src: np.ndarray
    dst: np.ndarray
    flow: np.ndarray
    flow_bwd: np.ndarray
    grid_fwd: np.ndarray
    grid_bwd: np.ndarray
    confidence: np.ndarray
    stride: tuple[float, float]
    padding: str
    candidates: Optional[CandidateSet]
    working_size: tuple[int, int]
    model: str

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of the input images."""
        return self.src.shape[0], self.src.shape[1]

    @property
    def grid(self) -> tuple[int, int]:
        """(h, w) of the query grid."""
        return self.grid_fwd.shape[1], self.grid_fwd.shape[2]


def _u8(x: torch.Tensor) -> np.ndarray:
    """[1, 3, H, W] float in [0, 1] -> [H, W, 3] uint8."""
    return (x[0].clamp(0, 1) * 255).round().to(torch.uint8).permute(1, 2, 0).cpu().numpy()


def candidate_set(m: Optional[Matching]) -> Optional[CandidateSet]:
    """Kept candidates of the first pair of a matching, or None without a semantic prior."""
    if m is None or m.index is None:
        return None
    keep = m.keep[0].cpu()  # [N, k]
    counts = keep.sum(1).numpy()  # [N]
    if int(counts.sum()) > MAX_CANDIDATE_ENTRIES:
        raise ValueError(f"{int(counts.sum())} candidate pairs are too many to cache; lower the resolution (--max-side)")
    offsets = np.zeros(len(counts) + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    cells = m.index[0].cpu()[keep].numpy().astype(np.int32)  # [M], row-major order of (cell, slot)
    prob = m.prob[0].float().cpu()[keep].numpy().astype(np.float32)  # [M]
    return CandidateSet(offsets=offsets, cells=cells, prob=prob)


def _grid(res: FlowResult, from_coarse: bool) -> tuple[np.ndarray, np.ndarray, tuple[float, float], str]:
    """(grid flow [2, h, w], confidence [H, W], stride, padding) of one result, as its ``match`` samples them.

    The coarse flow when the model matches from it (``matches_from_coarse_flow``) and the result has
    one, else the dense flow at stride 1; border clamping either way, as ``match``.
    """
    coarse = from_coarse and res.coarse_flow is not None
    grid = (res.coarse_flow if coarse else res.flow)[0].float().cpu().numpy()  # [2, h, w]
    stride = (float(res.stride[0]), float(res.stride[1])) if coarse else (1.0, 1.0)
    conf = res.confidence[0].float().clamp(0, 1).cpu().numpy()  # [H, W], per input pixel whatever the grid
    return grid, conf, stride, "border"


def inspect_pair(model: CorrespondenceModel, src: ImageLike, dst: ImageLike) -> PairInspection:
    """Run ``model`` once on the pair (both directions) and keep what the viewer needs.

    Args:
        model: any :class:`~doduo.interface.CorrespondenceModel`; one whose results carry a coarse
            flow and a ``matching`` (Doduo) also yields its 1/8 grid and semantic candidate sets.
        src, dst: the two images (paths, PIL, arrays or tensors, same size; first of a batch).
    Returns:
        :class:`PairInspection` in input pixels.
    """
    a, b = to_pair(src, dst)
    a, b = a[:1], b[:1]  # [1, 3, H, W]
    with torch.no_grad():
        rf, rb = model.predict_bidirectional(a, b)
    grid_fwd, conf, stride, padding = _grid(rf, model.matches_from_coarse_flow)
    grid_bwd = _grid(rb, model.matches_from_coarse_flow)[0]
    return PairInspection(
        src=_u8(a), dst=_u8(b), flow=rf.flow[0].float().cpu().numpy(), flow_bwd=rb.flow[0].float().cpu().numpy(),
        grid_fwd=grid_fwd, grid_bwd=grid_bwd, confidence=conf, stride=stride, padding=padding,
        candidates=candidate_set(rf.matching), working_size=tuple(int(s) for s in rf.working_size), model=str(model.name),
    )
