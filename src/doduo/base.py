"""The user-facing correspondence interface shared by Doduo and every baseline.

A :class:`CorrespondenceModel` takes images in any supported form (see :mod:`doduo.io`), applies the
resolution policy, calls the subclass's :meth:`CorrespondenceModel.predict_batch` at the working
resolution and maps the result back to input pixels. Conventions: :mod:`doduo.conventions`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator, Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from .conventions import full_to_low_coords, sample
from .io import ImageLike, to_pair


@dataclass
class FlowResult:
    """Rich output of one forward pass.

    Attributes:
        flow: ``[B, 2, H, W]`` float32 flow in input pixels (x, y), ``target = source + flow``.
        flow_low: ``[B, 2, h, w]`` flow on the model's coarse grid in *input* pixels, or None.
        confidence: ``[B, h, w]`` max matching probability per coarse cell (or ``[B, H, W]``), or None.
        candidate_mask: ``[B, h*w, h*w]`` bool, True = excluded candidate, only when requested.
        stride: input pixels per coarse cell along (x, y).
        matching: the sparse candidate matching at the working resolution
            (:class:`doduo.models.matching.Matching`: candidate indices, probabilities, kept flags),
            for models with a semantic candidate set; None otherwise.
        working_size: the (H, W) the model ran at.
    """

    flow: torch.Tensor
    flow_low: Optional[torch.Tensor] = None
    confidence: Optional[torch.Tensor] = None
    candidate_mask: Optional[torch.Tensor] = None
    stride: tuple[float, float] = (1.0, 1.0)
    matching: Optional[object] = None
    working_size: Optional[tuple[int, int]] = None


@dataclass
class MatchResult:
    """Matches of query points: ``points`` [N, 2] (x, y) in target pixels, ``confidence`` [N] in [0, 1]."""

    points: torch.Tensor
    confidence: torch.Tensor


def _points_tensor(points) -> torch.Tensor:
    p = torch.as_tensor(np.asarray(points, dtype=np.float32) if not isinstance(points, torch.Tensor) else points)
    p = p.float()
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must be [N, 2] as (x, y), got shape {tuple(p.shape)}")
    if not torch.isfinite(p).all():
        raise ValueError("points contain NaN or infinite values")
    return p


class CorrespondenceModel:
    """Base class: input conversion, resolution policy, ``flow``/``predict``/``match``.

    Args:
        multiple: the working size must be a multiple of this (16 for Doduo, 1 for OpenCV flows).
        resolution: optional fixed working resolution ``(H, W)``. When None, inputs whose sides are
            multiples of ``multiple`` run at their own size; others are resized to the nearest
            multiples (at least ``multiple``) and the flow is rescaled back to input pixels.
        max_side: when set (and ``resolution`` is None), inputs whose longer side exceeds it are
            downscaled so that it fits, keeping the aspect ratio.
    """

    name: str = "model"

    def __init__(self, multiple: int = 1, resolution: Optional[Sequence[int]] = None, max_side: Optional[int] = None):
        self.multiple = int(multiple)
        self.resolution = tuple(int(r) for r in resolution) if resolution is not None else None
        if self.resolution is not None and (len(self.resolution) != 2 or any(r % self.multiple or r <= 0 for r in self.resolution)):
            raise ValueError(f"resolution must be (H, W) with positive multiples of {self.multiple}, got {resolution}")
        self.max_side = max_side
        self.device = torch.device("cpu")

    # ----------------------------------------------------------------- to implement
    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        """Run at the working size: ``src``/``dst`` [B, 3, H, W] float in [0, 1] on ``self.device``."""
        raise NotImplementedError

    # ----------------------------------------------------------------- policy
    def working_size(self, h: int, w: int) -> tuple[int, int]:
        """The (H, W) the network runs at for an input of size (h, w)."""
        if self.resolution is not None:
            return self.resolution
        m = self.multiple
        scale = 1.0
        if self.max_side is not None and max(h, w) > self.max_side:
            scale = self.max_side / max(h, w)
        return (max(m, int(round(h * scale / m)) * m), max(m, int(round(w * scale / m)) * m))

    def _resize(self, x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        if tuple(x.shape[-2:]) == size:
            return x
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)

    # ----------------------------------------------------------------- public API
    @torch.no_grad()
    def predict(self, src: ImageLike, dst: ImageLike, with_mask: bool = False) -> FlowResult:
        """Full output (flow, coarse flow, confidence, optional candidate mask) in input pixels."""
        a, b = to_pair(src, dst)
        h, w = a.shape[-2:]
        size = self.working_size(h, w)
        a, b = self._resize(a, size).to(self.device), self._resize(b, size).to(self.device)
        res = self._rescale(self.predict_batch(a, b, with_mask=with_mask), (h, w), size)
        res.flow = res.flow.float()
        res.working_size = size
        return res

    def _rescale(self, res: FlowResult, hw: tuple[int, int], size: tuple[int, int]) -> FlowResult:
        """Map a result computed at working ``size`` back to input size ``hw`` (flow in input pixels)."""
        sx, sy = hw[1] / size[1], hw[0] / size[0]
        if (sx, sy) == (1.0, 1.0):
            return res
        s = torch.tensor([sx, sy], device=res.flow.device).view(1, 2, 1, 1)
        res.flow = F.interpolate(res.flow, size=hw, mode="bilinear", align_corners=False) * s
        if res.flow_low is not None:
            res.flow_low = res.flow_low * s
        res.stride = (res.stride[0] * sx, res.stride[1] * sy)
        return res

    def flow(self, src: ImageLike, dst: ImageLike) -> torch.Tensor:
        """Dense flow ``[B, 2, H, W]`` float32 in input pixels (x, y); ``target = source + flow``."""
        return self.predict(src, dst).flow

    @torch.no_grad()
    def match(self, src: ImageLike, dst: ImageLike, points) -> MatchResult:
        """Match query points [N, 2] (x, y, source pixels) -> target points [N, 2] and confidence [N].

        The default samples the dense flow; models with a coarse grid override it with a sparse path.
        """
        p = _points_tensor(points)
        return self.match_from(self.predict(src, dst), p)

    def match_frames_with_backward(self, query: ImageLike, frames: Iterable[ImageLike],
                                   points) -> Iterator[tuple[MatchResult, MatchResult]]:
        """``(forward, backward)`` matches per frame: ``points`` of ``query`` into the frame, and those
        predictions matched back into ``query`` (the forward-backward check).

        The default takes the forward matches from :meth:`match_frames` (which may read frames ahead)
        and runs :meth:`match` back per frame; Doduo overrides it with one network pass per pair.
        """
        pending: list = []

        def remember(it: Iterable[ImageLike]) -> Iterator[ImageLike]:
            for f in it:
                pending.append(f)
                yield f

        for fwd in self.match_frames(query, remember(frames), points):
            frame = pending.pop(0)
            yield fwd, self.match(frame, query, fwd.points)

    def match_frames(self, query: ImageLike, frames: Iterable[ImageLike], points) -> Iterator[MatchResult]:
        """:meth:`match` of ``points`` of ``query`` into every frame, in order (models reuse per-image work)."""
        for frame in frames:
            yield self.match(query, frame, points)

    @torch.no_grad()
    def match_from(self, result: FlowResult, points) -> MatchResult:
        """The matches :meth:`match` gives, from a :meth:`predict` result of the same pair (no new pass).

        For writing several outputs of one pair (dense flow and sampled matches) from one network
        pass. The default samples the dense flow at the points.
        """
        p = _points_tensor(points)
        flow = result.flow[:1]
        f = sample(flow, p[None].to(flow.device), mode="bilinear")[0].cpu()  # [N, 2]
        conf = self._sample_confidence(result, p)
        return MatchResult(points=p + f, confidence=conf)

    def _sample_confidence(self, res: FlowResult, p: torch.Tensor) -> torch.Tensor:
        if res.confidence is None:
            return torch.ones(p.shape[0])
        c = res.confidence[:1, None].float()  # [1, 1, h', w']
        if c.shape[-2:] == res.flow.shape[-2:]:
            q = p
        else:
            q = torch.stack([full_to_low_coords(p[:, 0], res.stride[0]), full_to_low_coords(p[:, 1], res.stride[1])], 1)
        grid_conf = sample(c, q[None].to(c.device), mode="nearest")[0, :, 0].cpu()
        return grid_conf.clamp(0, 1)

    def to(self, device) -> "CorrespondenceModel":
        """Move to a device (no-op for CPU-only baselines)."""
        self.device = torch.device(device)
        return self
