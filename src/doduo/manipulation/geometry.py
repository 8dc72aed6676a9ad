"""Back-projection of chosen pixels into 3D with robust depth look-up.

Camera frame and pixel conventions are those of :mod:`doduo.camera`: x right, y down,
z forward; pixel (x, y) with centres at integers; intrinsics ``(fx, fy, cx, cy)``.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..camera import backproject


def depth_at(depth: np.ndarray, px: Sequence[float], window: int = 1, mask: Optional[np.ndarray] = None) -> float:
    """Depth at pixel ``px`` (x, y): the valid value nearest to it within ``window`` pixels.

    Args:
        depth: ``[H, W]`` z-depth, 0 (or non-finite) = no measurement.
        px: (x, y) pixel coordinates (rounded to the nearest pixel).
        window: search radius in pixels for a valid value when the pixel itself has none.
        mask: optional ``[H, W]`` bool; only pixels inside it count as valid.

    Returns:
        The depth in metres, or NaN when no valid pixel lies within the window.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be [H, W], got shape {depth.shape}")
    h, w = depth.shape
    x, y = int(round(float(px[0]))), int(round(float(px[1])))
    y0, y1, x0, x1 = max(0, y - window), min(h, y + window + 1), max(0, x - window), min(w, x + window + 1)
    if y0 >= y1 or x0 >= x1:
        return float("nan")
    patch = depth[y0:y1, x0:x1].astype(np.float64)
    ok = np.isfinite(patch) & (patch > 0)
    if mask is not None:
        ok &= np.asarray(mask)[y0:y1, x0:x1]
    if not ok.any():
        return float("nan")
    ys, xs = np.nonzero(ok)
    k = np.argmin((ys + y0 - y) ** 2 + (xs + x0 - x) ** 2)
    return float(patch[ys[k], xs[k]])


def lift(px: Sequence[float], z: float, intrinsics: Sequence[float]) -> np.ndarray:
    """Camera-frame 3D point ``[3]`` of pixel ``px`` (x, y) at z-depth ``z`` (metres)."""
    return backproject(np.asarray(px, np.float64).reshape(2), np.float64(z), intrinsics)
