"""Pixel-precise flow: OpenCV's DIS started from another model's flow (``doduo.load(refine="dis")``).

Doduo's flow is the expected position over semantic candidates on a 1/8 grid: it finds large,
semantic displacements that coarse-to-fine optical flow misses, but it is not pixel-precise (an
identical pair gives about 1.5 px of flow). OpenCV's Dense Inverse Search (DIS) is pixel-precise but
loses large motions in its coarse-to-fine search. :class:`RefinedModel` runs the wrapped model, then
DIS at the input resolution *initialised with that flow* (DIS takes an input flow as its starting
point at the coarsest scale), followed by DIS's variational refinement. The network and its
weights are unchanged; ``refine=None`` gives the network's own flow (the paper's method).

The refinement and its settings were chosen on the selection set (:mod:`doduo.train.validate`)
before any benchmark was run: see docs/training.md, "Refinement".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator, Optional

import cv2
import numpy as np
import torch

from .baselines.opencv_flow import DIS_PRESETS, to_gray_u8
from .checks import check_frame_size, points_tensor, single_pair
from .interface import CorrespondenceModel
from .results import FlowResult, MatchResult
from .io import ImageLike, to_batch

REFINERS = ("dis",)  # the values of doduo.load's ``refine`` option (besides None)


@dataclass(frozen=True)
class DISRefiner:
    """OpenCV DIS from an initial flow.

    Attributes:
        preset: DIS preset (``'ultrafast'``, ``'fast'``, ``'medium'``).
        variational_iterations: fixed-point iterations of DIS's variational refinement (preset: 5).
        finest_scale, patch_size, patch_stride: DIS settings (None = the preset's: 1, 8, 3 for medium).
    """

    preset: str = "medium"
    variational_iterations: int = 10
    finest_scale: Optional[int] = None
    patch_size: Optional[int] = None
    patch_stride: Optional[int] = None

    def __post_init__(self):
        if self.preset not in DIS_PRESETS:
            raise ValueError(f"unknown DIS preset {self.preset!r}; use one of {', '.join(DIS_PRESETS)}")
        if not isinstance(self.variational_iterations, int) or self.variational_iterations < 0:
            raise ValueError(f"variational_iterations must be a non-negative integer, got {self.variational_iterations!r}")
        for name in ("finest_scale", "patch_size", "patch_stride"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < (0 if name == "finest_scale" else 1)):
                raise ValueError(f"{name} must be None or a {'non-negative' if name == 'finest_scale' else 'positive'} integer, got {v!r}")

    def __call__(self, src: np.ndarray, dst: np.ndarray, flow: np.ndarray) -> np.ndarray:
        """Refine ``flow`` [H, W, 2] (x, y; ``target = source + flow``) of grayscale uint8 ``src``/``dst`` [H, W].

        Returns the refined float32 flow [H, W, 2] in the same convention (OpenCV's is the same).
        """
        if src.shape != dst.shape or flow.shape != src.shape + (2,):
            raise ValueError(f"refine: images {src.shape}, {dst.shape} and flow {flow.shape} must be [H, W] and [H, W, 2]")
        dis = cv2.DISOpticalFlow_create(DIS_PRESETS[self.preset])  # fresh object: no state between pairs
        dis.setVariationalRefinementIterations(self.variational_iterations)
        if self.finest_scale is not None:
            dis.setFinestScale(self.finest_scale)
        if self.patch_size is not None:
            dis.setPatchSize(self.patch_size)
        if self.patch_stride is not None:
            dis.setPatchStride(self.patch_stride)
        init = np.array(flow, dtype=np.float32, order="C")  # a copy: DIS starts from it and writes its result into it
        return dis.calc(src, dst, init)


def make_refiner(refine: Optional[str]) -> Optional[DISRefiner]:
    """The refiner that ``doduo.load``'s ``refine`` option names (None / ``"none"``: no refinement)."""
    if refine is None or refine == "none":
        return None
    if refine == "dis":
        return DISRefiner()
    raise ValueError(f"unknown refine={refine!r}; use one of {', '.join(REFINERS)} or None")


class RefinedModel(CorrespondenceModel):
    """A model whose dense flow is refined by :class:`DISRefiner` at the input resolution.

    ``base`` keeps its own resolution policy (working size, pixel budget); its flow, in input pixels,
    starts DIS on the input images. The coarse flow, peak probability, candidate mask, matching and
    ``working_size`` of a result are the base's (the network's grid, before refinement); the confidence
    is of the refined flow (it uses how far the refinement moved the network's flow as a cue).
    The sparse paths (``match``, ``match_frames``) sample the refined dense flow (the generic defaults).

    Args:
        base: the model to refine (e.g. :class:`doduo.model.DoduoModel`).
        refiner: the refinement (default :class:`DISRefiner`'s defaults).
    """

    def __init__(self, base: CorrespondenceModel, refiner: Optional[DISRefiner] = None):
        super().__init__(multiple=1)  # inputs reach the base unresized: it applies its own policy
        self.base = base
        self.refiner = refiner or DISRefiner()
        self.name = f"{base.name}+dis"
        self.device = base.device

    def extra_repr(self) -> str:
        return f"name={self.name!r}, refiner={self.refiner}"

    # two resolutions, one policy: this model's own (where DIS runs and the flow is returned), then the network's
    def refine_size(self, h: int, w: int) -> tuple[int, int]:
        """The (H, W) the refinement runs at for an (h, w) input: the input size unless this model's own
        ``max_side`` / ``resolution`` (e.g. a tracker's working side) downscales it."""
        return CorrespondenceModel.working_size(self, h, w)

    def working_size(self, h: int, w: int) -> tuple[int, int]:
        """The (H, W) the network runs at for an (h, w) input (its own policy applied to :meth:`refine_size`)."""
        return self.base.working_size(*self.refine_size(h, w))

    def describe_sizes(self, h: int, w: int) -> str:
        """The network's working size and the refinement's, in words (status lines)."""
        rh, rw = self.refine_size(h, w)
        return f"{super().describe_sizes(h, w)}, refinement at {rw}x{rh}"

    def budget_notice(self, h: int, w: int) -> Optional[str]:
        """The network's pixel-budget notice for an (h, w) input (the refinement has no budget), else None."""
        return self.base.budget_notice(*self.refine_size(h, w))

    def plan(self, h: int, w: int) -> tuple[int, int]:
        """:meth:`refine_size`: the size inputs are resized to before the network's own policy applies."""
        return self.refine_size(h, w)

    def to(self, *args, **kwargs) -> "RefinedModel":
        self.base.to(*args, **kwargs)
        return super().to(*args, **kwargs)

    def _refined(self, res: FlowResult, src: torch.Tensor, dst: torch.Tensor) -> FlowResult:
        """``res`` with its flow [B, 2, H, W] refined on ``src``/``dst`` [B, 3, H, W] (the rest is the base's)."""
        init = res.flow.detach().float().permute(0, 2, 3, 1).cpu().numpy()  # [B, H, W, 2]
        flows = [self.refiner(a, b, f) for a, b, f in zip(to_gray_u8(src), to_gray_u8(dst), init)]  # each [H, W, 2]
        flow = torch.from_numpy(np.stack(flows)).permute(0, 3, 1, 2).to(res.flow.device)  # [B, 2, H, W]
        return FlowResult(flow=flow, coarse_flow=res.coarse_flow, peak_probability=res.peak_probability,
                          candidate_mask=res.candidate_mask, stride=res.stride, matching=res.matching,
                          working_size=res.working_size, refine_size=tuple(src.shape[-2:]))

    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        return self._refined(self.base._predict(src, dst, with_mask=with_mask), src, dst)

    def _predict_bidirectional(self, a: torch.Tensor, b: torch.Tensor) -> tuple[FlowResult, FlowResult]:
        """Both directions from the base's (one batched pass for Doduo), each refined."""
        h, w = a.shape[-2:]
        size = self.plan(h, w)  # this model's policy (e.g. a tracker's max_side), then the base's own
        a, b = self._resize(a, size).to(self.device), self._resize(b, size).to(self.device)
        return self._refined_both(*self.base._predict_bidirectional(a, b), a, b, (h, w))

    def _predict_frames_bidirectional(self, q: torch.Tensor, frames: Iterator[torch.Tensor]) -> Iterator[tuple[FlowResult, FlowResult]]:
        """Refined ``(forward, backward)`` of query ``q`` [1, 3, H, W] with each frame, in input pixels:
        the base's frames path (Doduo encodes the query once).

        This model's own policy first (e.g. a tracker's ``max_side``), then the base's.
        """
        h, w = q.shape[-2:]
        size = self.plan(h, w)
        qw = self._resize(q, size).to(self.device)
        resized: list[torch.Tensor] = []

        def working(it: Iterator[torch.Tensor]) -> Iterator[torch.Tensor]:
            for f in it:
                resized.append(self._resize(check_frame_size(f, (h, w)), size).to(self.device))
                yield resized[-1]

        for fwd, bwd in self.base._predict_frames_bidirectional(qw, working(frames)):
            yield self._refined_both(fwd, bwd, qw, resized.pop(0), (h, w))

    def _refined_both(self, fwd: FlowResult, bwd: FlowResult, a: torch.Tensor, b: torch.Tensor,
                      hw: tuple[int, int]) -> tuple[FlowResult, FlowResult]:
        """``fwd`` (a -> b) and ``bwd`` (b -> a) refined on the working-size images, then mapped to input size ``hw``."""
        size = tuple(a.shape[-2:])
        return self._rescale(self._refined(fwd, a, b), hw, size), self._rescale(self._refined(bwd, b, a), hw, size)

    def match_frames_with_backward(self, query: ImageLike, frames: Iterable[ImageLike],
                                   points) -> Iterator[tuple[MatchResult, MatchResult]]:
        """``(forward, backward)`` per frame from :meth:`predict_frames_bidirectional` (Doduo: the query
        encoded once, one pass per frame for both directions).

        The same matches as the generic default: forward at the points, backward at the forward
        predictions, clamped to the border.
        """
        q = single_pair(to_batch(query), "match_frames_with_backward")
        p = points_tensor(points, q.shape[-2:])
        for fwd, bwd in self.predict_frames_bidirectional(q, frames):
            there = self._match_from(fwd, p)
            yield there, self._match_from(bwd, there.points)

    def match_frames(self, query: ImageLike, frames: Iterable[ImageLike], points) -> Iterator[MatchResult]:
        """:meth:`match` of ``points`` into every frame, through :meth:`predict_frames_bidirectional` (the
        query encoded once; the backward flow it also gives costs less than encoding the query again)."""
        for there, _ in self.match_frames_with_backward(query, frames, points):
            yield there
