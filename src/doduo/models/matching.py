"""Semantic candidate selection and masked soft-argmax matching (paper §III-A).

The official code builds a dense [h*w, h*w] affinity, thresholds each row at its 0.99
``torch.quantile`` and runs a dense masked softmax over the cost volume. This module computes
*exactly* the same thing on the candidate set only: the quantile with linear interpolation is
reconstructed from the two order statistics around its rank (``topk``), the kept targets are
gathered, and the softmax runs over them (excluded entries get probability exactly 0 in the dense
version, since exp(-65504 - max) underflows). Work is chunked over source rows so memory stays
bounded at any resolution.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn.functional as F

MASK_VALUE = -65504.0  # the official fill value for excluded candidates


@dataclass
class Matching:
    """Result of matching a source grid against a target grid (h x w cells each).

    Attributes:
        flow: [B, h*w, 2] soft-argmax flow in grid cells (x, y), row-major over the source grid.
        prob_max: [B, h*w] max matching probability per source cell.
        corr_max: [B, h*w] max of the masked cost volume per source cell.
        index: [B, h*w, k] candidate target indices (row-major), or None (dense, no prior).
        prob: [B, h*w, k] their matching probabilities (0 for padded slots), or None.
        keep: [B, h*w, k] bool, True where the slot is a kept candidate, or None.
    """

    flow: torch.Tensor
    prob_max: torch.Tensor
    corr_max: torch.Tensor
    index: Optional[torch.Tensor] = None
    prob: Optional[torch.Tensor] = None
    keep: Optional[torch.Tensor] = None


def quantile_rank(n: int, q: float, dtype=torch.float32) -> tuple[int, torch.Tensor]:
    """``torch.quantile``'s rank arithmetic: (index below, interpolation weight) for n values."""
    rank = torch.tensor(q, dtype=dtype) * (n - 1)
    lo = int(rank.long())
    return lo, rank - lo


def check_ratio(ratio: Optional[float], allow_none: bool = False) -> Optional[float]:
    """``ratio`` as a float in (0, 1] (None when allowed); else a ValueError saying what is accepted."""
    if ratio is None and allow_none:
        return None
    try:
        r = float(ratio)
    except (TypeError, ValueError):
        r = float("nan")
    if not 0.0 < r <= 1.0:  # also refuses NaN
        raise ValueError(f"candidate_ratio must be in (0, 1] (share of target cells kept, e.g. 0.01), got {ratio!r}")
    return r


def candidate_count(n: int, ratio: float) -> int:
    """Targets kept per source cell among ``n`` distinct affinities (the threshold of :func:`row_threshold`)."""
    lo, weight = quantile_rank(n, 1.0 - ratio)
    k = n - lo  # the threshold lies between the k-th and (k-1)-th largest values
    return k if float(weight) == 0.0 or k < 2 else k - 1


def min_grid_cells(ratio: float, candidates: int = 2) -> int:
    """The fewest 1/8 grid cells for which every source cell keeps at least ``candidates`` targets.

    Below it a soft-argmax over a single candidate gives confidence 1 and a flow that does not
    depend on the flow network (:attr:`doduo.interface.CorrespondenceModel.min_pixels`).
    """
    ratio = check_ratio(ratio)
    n = max(1, int((candidates - 1) / ratio) - 1)  # below the answer (kept is about ceil(ratio (n - 1)))
    while candidate_count(n, ratio) < candidates:
        n += 1
    return n


def row_threshold(aff: torch.Tensor, q: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-row ``torch.quantile(aff, q, dim=-1)`` (linear interpolation), via top-k.

    Args:
        aff: [..., R, N] affinities.
    Returns:
        threshold [..., R, 1], and the top-(N - lo) values/indices [..., R, K] in descending order.
    """
    n = aff.shape[-1]
    lo, weight = quantile_rank(n, q, aff.dtype)
    k = n - lo  # sorted[lo] is the k-th largest
    vals, idx = aff.topk(k, dim=-1)  # [..., R, K] descending
    below = vals[..., k - 1 : k]
    above = vals[..., k - 2 : k - 1] if k >= 2 else below
    thr = torch.lerp(below, above, weight.to(aff.device))  # [..., R, 1]
    return thr, vals, idx


def candidate_mask(sem_src: torch.Tensor, sem_dst: torch.Tensor, ratio: float = 0.01) -> torch.Tensor:
    """Dense candidate mask, True = excluded (official semantics; for inspection and tests).

    Args:
        sem_src, sem_dst: [B, N, C] semantic tokens (normalized here).
    Returns:
        [B, N, N] bool.
    """
    a = F.normalize(sem_src, dim=-1)
    b = F.normalize(sem_dst, dim=-1)
    aff = a @ b.transpose(1, 2)  # [B, N, N]
    thr, _, _ = row_threshold(aff, 1.0 - ratio)
    return aff < thr


def _chunk_rows(n_src: int, n_dst: int, budget: int) -> int:
    return max(1, min(n_src, budget // max(1, n_dst)))


def match_candidates(f_src: torch.Tensor, f_dst: torch.Tensor, grid: torch.Tensor,
                     sem_src: Optional[torch.Tensor], sem_dst: Optional[torch.Tensor],
                     ratio: float = 0.01, budget: int = 1 << 24, widen_ties: bool = True) -> Matching:
    """Masked soft-argmax matching on the semantic candidate set (or dense without a prior).

    Args:
        f_src, f_dst: [B, N, C] flow features (cost C = f_src f_dstᵀ / sqrt(C)).
        grid: [N, 2] target cell coordinates (x, y), row-major over the grid.
        sem_src, sem_dst: [B, N, C'] semantic tokens, or None for "no semantic prior".
        ratio: share of target cells kept per source cell (1 - quantile).
        budget: max elements of one [rows, N] chunk (bounds memory).
        widen_ties: include every target tied with the threshold (exact; data-dependent size, so
            graph export turns it off: then exactly N - floor(q (N-1)) slots are considered).
    Returns:
        :class:`Matching` (``flow`` [B, N, 2] in grid cells; callers reshape it onto the grid).
    """
    with torch.autocast(device_type=f_src.device.type, enabled=False):  # mask + softmax stay in fp32
        f_src, f_dst = f_src.float(), f_dst.float()
        if sem_src is not None:
            sem_src, sem_dst = sem_src.float(), sem_dst.float()
        return _match_fp32(f_src, f_dst, grid.float(), sem_src, sem_dst, ratio, budget, widen_ties)


def _match_fp32(f_src, f_dst, grid, sem_src, sem_dst, ratio, budget, widen_ties) -> Matching:
    b, n, c = f_src.shape
    rows = _chunk_rows(n, f_dst.shape[1], budget)
    if sem_src is not None:
        sem_src = F.normalize(sem_src, dim=-1)
        sem_dst = F.normalize(sem_dst, dim=-1)
    corr_out, pmax_out, pos_out, idx_out, prob_out, keep_out = [], [], [], [], [], []
    for r0 in range(0, n, rows):
        fs = f_src[:, r0 : r0 + rows]  # [B, R, C]
        if sem_src is None:
            cost = (fs @ f_dst.transpose(1, 2)) / c ** 0.5  # [B, R, N]
            prob = cost.softmax(-1)  # [B, R, N]
            pos_out.append(prob @ grid)  # [B, R, 2]
            corr_out.append(cost.amax(-1))
            pmax_out.append(prob.amax(-1))
            continue
        aff = sem_src[:, r0 : r0 + rows] @ sem_dst.transpose(1, 2)  # [B, R, N]
        thr, vals, idx = row_threshold(aff, 1.0 - ratio)  # [B, R, 1], [B, R, K]
        if widen_ties:
            n_keep = int((aff >= thr).sum(-1).max())
            if n_keep > idx.shape[-1]:  # ties beyond the k-th value: widen to include all kept targets
                vals, idx = aff.topk(n_keep, dim=-1)
        keep = vals >= thr  # [B, R, K]
        # the cost of a chunk of rows is cheap next to the affinity (C=128 vs C'=384); gathering from it
        # gives exactly the dense cost volume's entries
        cost = torch.gather((fs @ f_dst.transpose(1, 2)) / c ** 0.5, 2, idx)  # [B, R, K]
        cost = cost.masked_fill(~keep, MASK_VALUE)
        prob = cost.softmax(-1)  # [B, R, K]
        pos_out.append(torch.einsum("brk,brkd->brd", prob, grid[idx]))  # [B, R, 2]
        corr_out.append(cost.amax(-1))
        pmax_out.append(prob.amax(-1))
        idx_out.append(idx)
        prob_out.append(prob)
        keep_out.append(keep)
    pos = torch.cat(pos_out, 1)  # [B, N, 2]
    flow = pos - grid[None]  # [B, N, 2]
    index = prob = keep = None
    if idx_out:
        k = max(t.shape[-1] for t in idx_out)

        def pad_cat(ts: list[torch.Tensor]) -> torch.Tensor:
            return torch.cat([F.pad(t, (0, k - t.shape[-1])) for t in ts], 1)  # [B, N, k]

        index, prob, keep = pad_cat(idx_out), pad_cat(prob_out), pad_cat(keep_out)
    return Matching(flow=flow, prob_max=torch.cat(pmax_out, 1), corr_max=torch.cat(corr_out, 1),
                    index=index, prob=prob, keep=keep)


def dense_mask_from(m: Matching, n_dst: int) -> torch.Tensor:
    """Dense candidate mask [B, N, n_dst] (True = excluded) from a sparse :class:`Matching`."""
    b, n, _ = m.index.shape
    excluded = torch.ones(b, n, n_dst, dtype=torch.uint8, device=m.index.device)
    excluded.scatter_reduce_(2, m.index, (~m.keep).to(torch.uint8), reduce="amin")  # any kept slot -> 0
    return excluded.bool()


def match_dense_reference(f_src: torch.Tensor, f_dst: torch.Tensor, grid: torch.Tensor,
                          mask: Optional[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Straightforward dense version of the paper's equations (for tests and benchmarks).

    Returns flow [B, N, 2] and the masked cost volume [B, N, N].
    """
    c = f_src.shape[-1]
    cost = f_src @ f_dst.transpose(1, 2) / c ** 0.5  # [B, N, N]
    if mask is not None:
        cost = cost.masked_fill(mask, MASK_VALUE)
    prob = cost.softmax(-1)
    return prob @ grid - grid[None], cost
