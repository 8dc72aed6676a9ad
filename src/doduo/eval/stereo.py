"""Middlebury 2014 Motorcycle stereo (shipped by scikit-image) as a correspondence benchmark.

Ground truth: the left pixel (x, y) is the right pixel (x - d, y) for disparity d; ``inf`` marks
pixels without ground truth. The pair (500 x 741) is resized to a working resolution (default
320 x 480, multiples of 16 so that every model runs at it as is); the predicted flow is brought back
to the original size (bilinear, rescaled per axis) and errors are measured in original pixels on
every pixel with a finite disparity whose match lies inside the right image.
"""
from __future__ import annotations

import time
from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F

from ..interface import CorrespondenceModel
from .pairs import epe_scores

WORKING_SIZE = (320, 480)


def load_motorcycle() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left, right uint8 ``[500, 741, 3]`` and disparity float ``[500, 741]`` (``inf`` = unknown)."""
    from skimage.data import stereo_motorcycle

    left, right, disp = stereo_motorcycle()
    return left, right, disp.astype(np.float64)


def _resize(image: np.ndarray, size: tuple[int, int]) -> torch.Tensor:
    t = torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255.0  # [1, 3, H, W]
    return F.interpolate(t, size=size, mode="bilinear", align_corners=False, antialias=True)


def dense_flow_at(model: CorrespondenceModel, src: np.ndarray, dst: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Flow ``[2, H, W]`` in original pixels, computed at working ``size = (h, w)``."""
    h0, w0 = src.shape[:2]
    flow = model.flow(_resize(src, size), _resize(dst, size))  # [1, 2, h, w] working pixels
    flow = F.interpolate(flow.cpu().float(), size=(h0, w0), mode="bilinear", align_corners=False)  # [1, 2, H, W]
    scale = torch.tensor([w0 / size[1], h0 / size[0]]).view(1, 2, 1, 1)
    return (flow * scale)[0].numpy()


def evaluate_motorcycle(model: CorrespondenceModel, size: Optional[tuple[int, int]] = None, data=None) -> dict:
    """Scores (see :func:`doduo.eval.pairs.epe_scores`) of ``model`` on Motorcycle left -> right.

    Args:
        model: any :class:`CorrespondenceModel`.
        size: working ``(h, w)`` (default :data:`WORKING_SIZE`).
        data: optional ``(left, right, disparity)`` (default: scikit-image's copy).
    """
    size = tuple(size or WORKING_SIZE)
    left, right, disp = data if data is not None else load_motorcycle()
    start = time.perf_counter()
    flow = dense_flow_at(model, left, right, size)  # [2, H, W]
    h, w = disp.shape
    xs = np.arange(w)[None].repeat(h, 0)
    valid = np.isfinite(disp) & (xs - np.nan_to_num(disp, posinf=0) >= -0.5)
    pred = flow[:, valid].T  # [N, 2]
    gt = np.stack([-disp[valid], np.zeros(valid.sum())], -1)  # [N, 2]
    out = epe_scores(pred, gt)
    out["seconds"] = round(time.perf_counter() - start, 3)
    out["working_size"] = list(size)
    return out
