"""Pixel-precise flow: OpenCV's DIS started from another model's flow (``doduo.load(refine="dis")``).

Doduo's flow is the expected position over semantic candidates on a 1/8 grid: it finds large,
semantic displacements that coarse-to-fine optical flow misses, but it is not pixel-precise (an
identical pair gives about 1.5 px of flow). OpenCV's Dense Inverse Search (DIS) is pixel-precise but
loses large motions in its coarse-to-fine search. The refinement is a stage of the model
(:func:`add_refinement`; ``model.refiner``): the model's network runs at its own working size, then
:class:`DISRefiner` runs at the input resolution *initialised with that flow* (DIS takes an input flow
as its starting point at the coarsest scale), followed by DIS's variational refinement
(:func:`refine_result`; the stage's place in the model: :meth:`doduo.interface.CorrespondenceModel._staged`).
The network and its weights are unchanged; ``refine=None`` gives the network's own flow (the paper's method).

The refinement and its settings were chosen on the selection set (:mod:`doduo.train.validate`)
before any benchmark was run: see docs/training.md, "Refinement".
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Optional

import cv2
import numpy as np
import torch

from .io import to_gray_u8
from .results import FlowResult

DIS_PRESETS = {"ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST, "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
               "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}

REFINERS = ("dis",)  # the values of doduo.load's ``refine`` option (besides None)
# a refinement stage: (source grey uint8 [H, W], target grey uint8 [H, W], flow [H, W, 2]) -> refined flow [H, W, 2]
Refiner = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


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


def refine_result(refiner: Refiner, res: FlowResult, src: torch.Tensor, dst: torch.Tensor) -> FlowResult:
    """``res`` (``src`` -> ``dst``, images [B, 3, H, W] in [0, 1], flow at their size) with its flow refined.

    The coarse flow, peak probability, candidate mask, matching and working size stay the network's;
    ``refine_size`` is set to the images' size.
    """
    init = res.flow.detach().float().permute(0, 2, 3, 1).cpu().numpy()  # [B, H, W, 2]
    flows = [refiner(a, b, f) for a, b, f in zip(to_gray_u8(src), to_gray_u8(dst), init)]  # each [H, W, 2]
    flow = torch.from_numpy(np.stack(flows)).permute(0, 3, 1, 2).to(res.flow.device)  # [B, 2, H, W]
    return replace(res, flow=flow, refine_size=tuple(src.shape[-2:]))


def add_refinement(model, refine: Optional[str] = "dis"):
    """Give ``model`` (any :class:`doduo.interface.CorrespondenceModel`) the refinement stage ``refine``
    names (:func:`make_refiner`), in place; returns it, named ``NAME+dis``.

    Its flow is then refined at :meth:`~doduo.interface.CorrespondenceModel.refine_size` (the input size
    unless ``model.refine_max_side`` bounds it) and returned at the input size; the network's working
    size is its own policy applied to that size; the sparse paths sample the refined dense flow.
    """
    refiner = make_refiner(refine)
    if refiner is None or model.refiner is not None:
        raise ValueError(f"add_refinement: {model.name} " + ("already has a refinement stage" if refiner is not None
                                                             else "needs a refinement (refine='dis')"))
    model.refiner = refiner
    model.name = f"{model.name}+{refine}"
    return model
