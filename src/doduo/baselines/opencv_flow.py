"""OpenCV optical flow baselines (what a CPU user would reach for): DIS and Farneback.

Both run on grayscale uint8 frames at the input resolution (no resizing: ``multiple=1``) and
return ``target = source + flow`` in pixels, the doduo convention (OpenCV's ``prev -> next`` flow
is exactly that). Their confidence is the generic calibration's (:mod:`doduo.confidence`). They are ``torch.nn.Module`` s without parameters and answer the whole interface through its
generic defaults (dense flow sampled at the query points, ``predict_bidirectional`` = two passes).
"""
from __future__ import annotations

import cv2
import numpy as np
import torch

from ..interface import CorrespondenceModel
from ..io import to_gray_u8
from ..refine import DIS_PRESETS
from ..results import FlowResult
from ..registry import register_model


class _OpenCVFlow(CorrespondenceModel):
    """Shared plumbing: convert, run ``_pair_flow`` per batch item, stack."""

    def __init__(self, device: str = "cpu", **kwargs):
        super().__init__(multiple=1, **kwargs)
        self.to(device)

    def _pair_flow(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        flows = [self._pair_flow(a, b) for a, b in zip(to_gray_u8(src), to_gray_u8(dst))]  # each [H, W, 2]
        flow = torch.from_numpy(np.stack(flows)).permute(0, 3, 1, 2).float()  # [B, 2, H, W]
        return FlowResult(flow=flow.to(src.device))


@register_model("dis", "OpenCV DIS optical flow (medium preset)", license="Apache-2.0")
class DISFlow(_OpenCVFlow):
    """OpenCV's Dense Inverse Search flow.

    Args:
        device: torch device of the returned tensors (computation is on the CPU).
        preset: ``'ultrafast'``, ``'fast'`` or ``'medium'`` (default).
        **kwargs: resolution policy of :class:`CorrespondenceModel` (``resolution``, ``max_side``).
    """

    name = "dis"

    def __init__(self, device: str = "cpu", preset: str = "medium", **kwargs):
        if preset not in DIS_PRESETS:
            raise ValueError(f"unknown DIS preset {preset!r}; use one of {', '.join(DIS_PRESETS)}")
        super().__init__(device=device, **kwargs)
        self.preset = preset

    def _pair_flow(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        dis = cv2.DISOpticalFlow_create(DIS_PRESETS[self.preset])  # fresh object: no state between pairs
        return dis.calc(a, b, None)


@register_model("farneback", "OpenCV Farneback optical flow", license="Apache-2.0")
class FarnebackFlow(_OpenCVFlow):
    """OpenCV's Farneback polynomial-expansion flow (5-level pyramid, window 15).

    Args:
        device: torch device of the returned tensors (computation is on the CPU).
        levels, winsize, iterations: Farneback parameters.
        **kwargs: resolution policy of :class:`CorrespondenceModel`.
    """

    name = "farneback"

    def __init__(self, device: str = "cpu", levels: int = 5, winsize: int = 15, iterations: int = 3, **kwargs):
        super().__init__(device=device, **kwargs)
        self.levels, self.winsize, self.iterations = int(levels), int(winsize), int(iterations)

    def _pair_flow(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return cv2.calcOpticalFlowFarneback(a, b, None, pyr_scale=0.5, levels=self.levels, winsize=self.winsize,
                                            iterations=self.iterations, poly_n=7, poly_sigma=1.5, flags=0)
