"""The resolution policy of a :class:`doduo.interface.CorrespondenceModel`: the two sizes a model runs at.

Two resolutions, one policy: a refinement stage (when set) runs at :meth:`SizePolicy.refine_size` (the
input size unless ``refine_max_side`` bounds it); the network runs at :meth:`SizePolicy.working_size`, its
own policy (``resolution``, ``max_side``, ``max_pixels``, ``multiple``, ``min_pixels``) applied to that size.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn.functional as F

DEFAULT_MAX_PIXELS = 1 << 19  # working pixels of models made by doduo.load (524,288: 854x480 runs as is)


@dataclass(frozen=True)
class GrowingSide:
    """A ``max_side`` that grows with large inputs: the longer side is bounded by
    ``clamp(L * fraction, base, limit)`` for an input whose longer side is L (inputs shorter than the
    bound keep their size).

    Example: ``GrowingSide(256, 0.25, 512)`` bounds inputs up to 1024 px at 256, a 1920-px input at 480.
    """

    base: int
    fraction: float
    limit: int

    def __post_init__(self):
        if not (0 < self.base <= self.limit) or not (0 < self.fraction <= 1):
            raise ValueError(f"GrowingSide needs 0 < base <= limit and 0 < fraction <= 1, got {self}")

    def __call__(self, longer: int) -> float:
        """The bound on the longer side for an input whose longer side is ``longer``."""
        return min(max(longer * self.fraction, self.base), self.limit)


class PixelBudgetWarning(UserWarning):
    """An input was downscaled to fit the model's pixel budget (``max_pixels``)."""


class SizePolicy:
    """The sizing methods of :class:`doduo.interface.CorrespondenceModel` (a mixin: the model holds the
    attributes ``resolution``, ``multiple``, ``max_side``, ``max_pixels``, ``min_pixels``, ``refiner`` and
    ``refine_max_side``, documented there)."""

    def refine_size(self, h: int, w: int) -> Optional[tuple[int, int]]:
        """The (H, W) the refinement stage runs at for an (h, w) input (None without a stage): the input size,
        or its longer side bounded by ``refine_max_side`` (e.g. a tracker's working side), aspect kept."""
        if self.refiner is None:
            return None
        bound = self.refine_max_side
        if bound is None or max(h, w) <= bound:
            return (h, w)
        scale = bound / max(h, w)
        return (max(1, int(round(h * scale))), max(1, int(round(w * scale))))

    def _stage_size(self, h: int, w: int) -> tuple[int, int]:
        """The size the network's flow is handed on at: :meth:`refine_size`, or the input size without a stage."""
        return self.refine_size(h, w) or (h, w)

    def working_size(self, h: int, w: int) -> tuple[int, int]:
        """The (H, W) the network runs at for an input of size (h, w)."""
        return self._working_size(*self._stage_size(h, w), self.max_pixels)

    def _working_size(self, h: int, w: int, budget: Optional[int]) -> tuple[int, int]:
        if self.resolution is not None:
            return self.resolution
        m = self.multiple
        scale = 1.0
        bound = self.max_side(max(h, w)) if isinstance(self.max_side, GrowingSide) else self.max_side
        if bound is not None and max(h, w) > bound:
            scale = bound / max(h, w)
        size = (max(m, int(round(h * scale / m)) * m), max(m, int(round(w * scale / m)) * m))
        if budget and size[0] * size[1] > budget:  # the largest multiples of m within the budget
            scale = min(scale, math.sqrt(budget / (h * w)))
            size = (max(m, int(h * scale / m) * m), max(m, int(w * scale / m) * m))
            while size[0] * size[1] > budget and max(size) > m:
                size = (size[0] - m, size[1]) if size[0] * w >= size[1] * h else (size[0], size[1] - m)
        if self.min_pixels and size[0] * size[1] < self.min_pixels:  # tiny inputs run upscaled
            up = math.sqrt(self.min_pixels / (h * w))
            size = (max(m, math.ceil(h * up / m) * m), max(m, math.ceil(w * up / m) * m))
        return size

    def describe_sizes(self, h: int, w: int) -> str:
        """Where the model runs for an (h, w) input, in words (status lines): ``"network at WxH"``."""
        nh, nw = self.working_size(h, w)
        if self.refiner is None:
            return f"network at {nw}x{nh}"
        rh, rw = self.refine_size(h, w)
        return f"network at {nw}x{nh}, refinement at {rw}x{rh}"

    def budget_notice(self, h: int, w: int) -> Optional[str]:
        """A one-line notice when the pixel budget downscales an (h, w) input, else None."""
        h, w = self._stage_size(h, w)
        size = self._working_size(h, w, self.max_pixels)
        if size == self._working_size(h, w, None):
            return None
        return (f"the {w}x{h} input is over the pixel budget of {self.max_pixels} working pixels: it runs at "
                f"{size[1]}x{size[0]} (flow reported in input pixels); raise the budget with max_pixels=N in "
                "doduo.load or --max-pixels N (0 = none)")

    def plan(self, h: int, w: int) -> tuple[int, int]:
        """:meth:`working_size`, warning (:class:`PixelBudgetWarning`) when the pixel budget downscales."""
        notice = self.budget_notice(h, w)
        if notice is not None:
            warnings.warn(notice, PixelBudgetWarning, stacklevel=3)
        return self.working_size(h, w)

    def _resize(self, x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        if tuple(x.shape[-2:]) == size:
            return x
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)
