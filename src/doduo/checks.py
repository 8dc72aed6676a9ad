"""Checks of what users pass in (points, batches, frame sizes, devices) and of what a model returns (finite
values): each a one-line ValueError or RuntimeError that says what to do."""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import torch

from .conventions import outside_image


def points_tensor(points, size: Optional[Sequence[int]] = None) -> torch.Tensor:
    """Query points as float32 ``[N, 2]`` (x, y); with ``size = (H, W)`` every point must lie in the image."""
    try:
        p = torch.as_tensor(np.asarray(points, dtype=np.float32) if not isinstance(points, torch.Tensor) else points)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"points must be a numeric [N, 2] array of (x, y): {exc}") from None
    p = p.float()
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must be [N, 2] as (x, y), got shape {tuple(p.shape)}")
    if not torch.isfinite(p).all():
        raise ValueError("points contain NaN or infinite values")
    if size is not None:
        check_inside(p, size)
    return p


def check_inside(p: torch.Tensor, size: Sequence[int]) -> None:
    """Raise a ValueError naming the first point [N, 2] outside an image of ``size = (H, W)``."""
    h, w = int(size[0]), int(size[1])
    bad = outside_image(p, (h, w))  # [N]
    if bool(bad.any()):
        i = int(torch.nonzero(bad)[0, 0])
        x, y = (float(v) for v in p[i])
        raise ValueError(f"point {i} ({x:g}, {y:g}) is outside the {w}x{h} source image: x must be in [-0.5, {w - 0.5}], "
                         f"y in [-0.5, {h - 0.5}] (pixel centres at integers)")


def single_pair(a: torch.Tensor, what: str = "match") -> torch.Tensor:
    """``a`` [1, 3, H, W] unchanged; a batch of several images raises (they would be answered in part)."""
    if a.shape[0] != 1:
        raise ValueError(f"{what} takes one image per input, got a batch of {a.shape[0]}; call it once per image")
    return a


def check_frame_size(frame: torch.Tensor, hw: Sequence[int]) -> torch.Tensor:
    """``frame`` [B, 3, H, W] unchanged when its size is the query frame's ``hw = (H, W)``, else a ValueError."""
    if tuple(frame.shape[-2:]) != tuple(hw):
        raise ValueError(f"frame size {tuple(frame.shape[-2:])} differs from the query frame's {tuple(hw)}")
    return frame


def check_finite(t: torch.Tensor, what: str) -> torch.Tensor:
    """``t`` unchanged when every value is finite; else a RuntimeError (a broken model, not a result)."""
    if not bool(torch.isfinite(t).all()):
        raise RuntimeError(f"{what} contains NaN or infinite values: the model weights are broken "
                           "(diverged training or a damaged file); use other weights")
    return t


def check_device(device) -> torch.device:
    """``torch.device(device)``, or a ValueError when it is malformed or this torch build cannot use it."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"bad device {device!r} ({exc}); use e.g. cpu, cuda or cuda:0") from None
    shown = str(dev)  # 'cuda:1' whether given as a string or a torch.device
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device {shown!r}: CUDA is not available in this torch build or machine; use cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ValueError(f"device {shown!r}: only {torch.cuda.device_count()} CUDA device(s); use cuda:0 ..")
    elif dev.type == "mps" and not (hasattr(torch.backends, "mps") and torch.backends.mps.is_available()):
        raise ValueError(f"device {shown!r}: MPS is not available here; use cpu")
    return dev
