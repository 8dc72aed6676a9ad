"""Per-click answers from a cached :class:`~doduo.viewer.inspect.PairInspection` (no inference).

A source point p (x, y, input pixels) maps to grid coordinates ``q = (p + 0.5) / stride - 0.5``
(:func:`doduo.conventions.full_to_low_coords`, per axis). Then, as in
:meth:`doduo.model.DoduoModel.match`:

* target = p + bilinear sample of the grid flow at q (``padding`` of the inspection),
* confidence = the confidence of the pixel nearest p (clamped to the image), as ``match`` gives it,
* the candidate set and heatmap shown are those of the nearest grid cell (clamped to the grid),
* forward-backward error = ``|f(p) + b(p + f(p))|``: the distance by which matching the target
  point back to the source misses p, in source pixels.

The static page's JavaScript (``static/viewer.js``) implements the same arithmetic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from ..conventions import full_to_low_coords, outside_image, sample
from .inspect import PairInspection

MAX_POINTS = 10_000  # per request


@dataclass
class PointAnswers:
    """Answers for N query points.

    Attributes:
        source: [N, 2] query points (x, y), source pixels.
        target: [N, 2] matched points (x, y), target pixels.
        confidence: [N] matching confidence in [0, 1].
        fb_error: [N] forward-backward round-trip error in source pixels.
        cell: [N] int index (row-major) of the nearest source grid cell.
    """

    source: np.ndarray
    target: np.ndarray
    confidence: np.ndarray
    fb_error: np.ndarray
    cell: np.ndarray


class PointQuery:
    """Answers point queries on one inspected pair; cheap, thread-safe (read-only tensors)."""

    def __init__(self, insp: PairInspection):
        self.insp = insp
        self._fwd = torch.from_numpy(np.ascontiguousarray(insp.grid_fwd))[None]  # [1, 2, h, w]
        self._bwd = torch.from_numpy(np.ascontiguousarray(insp.grid_bwd))[None]  # [1, 2, h, w]
        self._conf = torch.from_numpy(np.ascontiguousarray(insp.confidence))[None, None]  # [1, 1, H, W]
        self._stride = torch.tensor(insp.stride, dtype=torch.float32)  # [2] (sx, sy)

    def check(self, points: np.ndarray) -> np.ndarray:
        """Validate query points -> float32 [N, 2]; raises ValueError naming the bad input."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"points must be a list of [x, y] pairs, got shape {p.shape}")
        if len(p) > MAX_POINTS:
            raise ValueError(f"at most {MAX_POINTS} points per request, got {len(p)}")
        if not np.isfinite(p).all():
            raise ValueError("points must be finite numbers")
        h, w = self.insp.size
        bad = outside_image(p, (h, w))  # [N]
        if bad.any():
            x, y = p[np.argmax(bad)]
            raise ValueError(f"point ({x:g}, {y:g}) is outside the source image: x must be in [-0.5, {w - 0.5}], "
                             f"y in [-0.5, {h - 0.5}] (pixel centres at integers)")
        return p.astype(np.float32)

    def _grid_coords(self, p: torch.Tensor) -> torch.Tensor:
        return full_to_low_coords(p, self._stride)  # [N, 2] grid coordinates

    def answer(self, points: np.ndarray) -> PointAnswers:
        """Match points [N, 2] (x, y, source pixels) from the cache."""
        p = torch.from_numpy(self.check(points))  # [N, 2]
        pad = self.insp.padding
        q = self._grid_coords(p)[None]  # [1, N, 2]
        f = sample(self._fwd, q, mode="bilinear", padding=pad)[0]  # [N, 2]
        conf = sample(self._conf, p[None], mode="nearest", padding="border")[0, :, 0].clamp(0, 1)  # [N]
        target = p + f  # [N, 2]
        b = sample(self._bwd, self._grid_coords(target)[None], mode="bilinear", padding=pad)[0]  # [N, 2]
        fb = (f + b).norm(dim=1)  # [N]
        h, w = self.insp.grid
        qn = q[0].clamp(torch.zeros(2), torch.tensor([w - 1.0, h - 1.0])).round()  # [N, 2] (half to even)
        cell = (qn[:, 1] * w + qn[:, 0]).long()  # [N]
        return PointAnswers(source=p.numpy(), target=target.numpy(), confidence=conf.numpy(), fb_error=fb.numpy(),
                            cell=cell.numpy())

    def candidates(self, cell: int) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """(target cells [k], probabilities [k]) of a source grid cell, or None without candidate sets."""
        if self.insp.candidates is None:
            return None
        return self.insp.candidates.of(int(cell))

    def point_json(self, x: float, y: float) -> dict:
        """Everything the page shows for one point, JSON-ready (see docs/viewer.md)."""
        a = self.answer(np.array([[x, y]]))
        cell = int(a.cell[0])
        w = self.insp.grid[1]
        out = {
            "source": [float(a.source[0, 0]), float(a.source[0, 1])],
            "target": [float(a.target[0, 0]), float(a.target[0, 1])],
            "confidence": float(a.confidence[0]),
            "fb_error": float(a.fb_error[0]),
            "cell": [cell % w, cell // w],
            "candidates": None,
        }
        c = self.candidates(cell)
        if c is not None:
            out["candidates"] = {"cells": c[0].tolist(), "prob": [round(float(v), 6) for v in c[1]]}
        return out
